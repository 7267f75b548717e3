//! GIVEN random start poses of the UGV and UAV positions within 3 m,
//! WHEN the formation navigates the thesis figure eight,
//! THEN the virtual robot enters the corridor and the UAV reaches the
//! formation, from every start (the thesis flies from one start only).

mod common;

use common::SplitMix;

use tandem::mission::Mission;

fn mission_from(ugv: (f64, f64, f64), uav: (f64, f64, f64)) -> Mission {
    let text = format!(
        r#"
name = "random start"
[ugv]
start = {{ x_m = {}, y_m = {}, yaw_rad = {} }}
[uav]
start = {{ x_m = {}, y_m = {}, z_m = {} }}
[path]
x = "0.8*sin(2*pi*s/100)"
y = "1.2*sin(pi*s/100)"
s = [0, 200]
closed = true
[controller]
vmax_mps = 0.5
[formations.cruise]
rho_m = 1.2
alpha_rad = 0
beta_rad = "pi/2"
[[phases]]
kind = "navigate"
formation = "cruise"
duration_s = 40
[avoidance]
enabled = false
"#,
        ugv.0, ugv.1, ugv.2, uav.0, uav.1, uav.2
    );
    Mission::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn formation_converges_from_random_starts() {
    let mut rng = SplitMix(20261214);
    for case in 0..24 {
        let ugv = (
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
            rng.range(-3.1, 3.1),
        );
        // The UAV anywhere within 3 m of the UGV, flying.
        let (r, bearing) = (rng.range(0.0, 3.0), rng.range(-3.1, 3.1));
        let uav = (
            ugv.0 + r * bearing.cos() * 0.8,
            ugv.1 + r * bearing.sin() * 0.8,
            rng.range(0.5, 1.0 + 0.6 * r),
        );
        let m = mission_from(ugv, uav);
        let (summary, rows) = common::fly_rows(&m);
        assert!(summary.completed, "case {case}: {}", summary.human());
        let corridor = m.controller.corridor_m;
        let entered = rows
            .iter()
            .position(|row| row.path_error_m <= corridor)
            .unwrap_or_else(|| panic!("case {case} {ugv:?} {uav:?}: never entered the corridor"));
        // Once inside, it settles on the path within 10 s and stays there.
        let settle = entered + 100;
        assert!(
            settle < rows.len() - 50,
            "case {case}: entered the corridor too late ({entered} steps)"
        );
        let worst_after = rows[settle..]
            .iter()
            .map(|row| row.path_error_m)
            .fold(0.0, f64::max);
        assert!(
            worst_after < 0.05,
            "case {case} {ugv:?}: {worst_after:.3} m off the path 10 s after entering the corridor"
        );
        // The UAV has reached the formation by the end and holds it.
        let tail = &rows[rows.len() - 50..];
        let worst_uav = tail.iter().map(|row| row.uav_error_m).fold(0.0, f64::max);
        assert!(
            worst_uav < 0.1,
            "case {case} {ugv:?} {uav:?}: UAV {worst_uav:.3} m from the formation at the end"
        );
    }
}
