//! `tandem identify` against tandem-sitl's copters (lockstep through the
//! supervisor, as a real run): the fit recovers the simulated airframe's own
//! parameters, for the ArduCopter-like copter and for the thesis Bebop.

mod common;

use tandem::executor::identify::{self, Axis, Plan};
use tandem::mission::Mission;
use tandem::run::lockstep::{self, SimOptions};

fn within(got: f64, want: f64, rel: f64) -> bool {
    (got / want - 1.0).abs() <= rel
}

/// GIVEN tandem-sitl's default (ArduCopter-like) copter WHEN identify flies
/// its default steps THEN the fit gives back the model's acceleration and
/// jerk limits, its vertical velocity gain, its yaw acceleration and input
/// time constant within 10 %, and each axis' response time (dead time +
/// lag, which trade off against each other) within 10 %.
#[test]
fn identify_recovers_the_arducopter_like_copter() {
    let m = common::mission("ardupilot_figure_eight.toml");
    let (run, records) =
        lockstep::identify_lockstep(&m, &SimOptions::default(), Plan::default()).expect("flies");
    assert!(run.summary.completed, "{}", run.summary.human());
    let limits = tandem::executor::identify::axis_limits(&m);
    let f = identify::fit(&records, limits);
    let truth = match tandem_sitl::physics::copter::CopterParams::default().dynamics {
        tandem_sitl::physics::copter::CopterDynamics::ArduCopter(a) => a,
        other => panic!("the default copter is ArduCopter-like, not {other:?}"),
    };
    for axis in [Axis::X, Axis::Y] {
        let a = f.axis(axis).expect("flown").arducopter;
        assert!(
            within(a.accel_max, truth.accel_xy_max_mps2, 0.1),
            "{axis:?} {a:?}"
        );
        assert!(
            within(a.jerk_max, truth.jerk_xy_max_mps3, 0.1),
            "{axis:?} {a:?}"
        );
        let response = truth.response_delay_xy_s + truth.accel_lag_xy_s;
        assert!(within(a.delay_s + a.lag_s, response, 0.1), "{axis:?} {a:?}");
    }
    let z = f.axis(Axis::Z).expect("flown").arducopter;
    assert!(within(z.accel_max, truth.accel_z_max_mps2, 0.1), "{z:?}");
    assert!(within(z.jerk_max, truth.jerk_z_max_mps3, 0.1), "{z:?}");
    assert!(
        within(z.vel_gain_per_s, truth.vel_z_gain_per_s, 0.1),
        "{z:?}"
    );
    assert!(
        within(
            z.delay_s + z.lag_s,
            truth.response_delay_z_s + truth.accel_lag_z_s,
            0.1
        ),
        "{z:?}"
    );
    let yaw = f.axis(Axis::Yaw).expect("flown").arducopter;
    assert!(
        within(yaw.accel_max, truth.yaw_accel_max_radps2, 0.1),
        "{yaw:?}"
    );
    assert!(within(yaw.jerk_max, truth.yaw_input_tc_s, 0.1), "{yaw:?}");
    assert!(
        within(
            yaw.delay_s + yaw.lag_s,
            truth.yaw_response_delay_s + truth.yaw_rate_lag_s,
            0.1
        ),
        "{yaw:?}"
    );
    for a in &f.axes {
        assert!(a.nrmse_arducopter < 0.02, "{a:?}");
    }
}

/// GIVEN tandem-sitl flying the thesis Bebop model (Table 1) WHEN identify
/// flies steps that reach each axis' saturation THEN K1..K8 come back within
/// 10 %, and the lines it prints, put into the mission, carry them.
#[test]
fn identify_recovers_the_thesis_model_k() {
    let text = std::fs::read_to_string(common::missions_dir().join("ardupilot_figure_eight.toml"))
        .expect("mission")
        .replace(
            "max_speed_mps = 2.0",
            "max_speed_mps = 6.0\nmax_yaw_rate_radps = 3.0",
        )
        .replace("max_climb_mps = 1.0", "max_climb_mps = 2.0")
        .replace("max_mission_s = 300", "max_mission_s = 900")
        .replace("[sim]", "[world.uav]\ndynamics = \"bebop\"\n\n[sim]");
    let m = Mission::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}"));
    let plan = Plan {
        // Past Table 1's saturation: x 4.6, y 4.9, z 0.99 m/s, yaw 2.08 rad/s.
        amplitudes_mps: vec![1.0, 5.5],
        vertical_mps: 1.5,
        yaw_rate_radps: 2.5,
        // The Bebop's slowest axis settles in ~5 s (1/K2).
        hold_s: 12.0,
        max_distance_m: 80.0,
        altitude_m: 10.0,
        ..Plan::default()
    };
    let (run, records) =
        lockstep::identify_lockstep(&m, &SimOptions::default(), plan).expect("flies");
    assert!(run.summary.completed, "{}", run.summary.human());
    let f = identify::fit(&records, [6.0, 6.0, 2.0, 3.0]);
    let got = f.model_k().expect("every axis");
    let table_1 = [
        0.8417, 0.18227, 0.8354, 0.17095, 3.966, 4.001, 9.8524, 4.7295,
    ];
    for (i, (g, t)) in got.iter().zip(table_1).enumerate() {
        assert!(within(*g, t, 0.1), "K{}: {g} for {t} ({f:?})", i + 1);
    }
    assert!(f.axes.iter().all(|a| a.k_odd_identified), "{f:?}");
    let merged = f.merged_into(&m.source).expect("merges");
    let again = Mission::from_toml_str(&merged).unwrap_or_else(|e| panic!("{e}"));
    assert!(again
        .uav
        .model_k
        .iter()
        .zip(got)
        .all(|(a, b)| (a - b).abs() < 1e-3));
}
