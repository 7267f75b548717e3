//! Unit tests of mission validation: one per error class, each asserting the
//! dotted key and the line appear in the message.

use super::*;
use std::f64::consts::PI;

/// A small valid mission on the thesis figure eight (4.1).
const BASE: &str = r#"name = "unit"
description = "test mission"

[ugv]
max_speed_mps = 0.75

[uav]
start = "platform"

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

[formations.landing]
rho_m = 0.75
alpha_rad = "psi1 + pi"
beta_rad = "4*pi/9"

[[phases]]
kind = "takeoff"
ugv = "stopped"
formation = "cruise"

[[phases]]
kind = "navigate"
formation = "cruise"
duration_s = 30

[[phases]]
kind = "land"
ugv = "stopped"
formation = "landing"
"#;

/// 1-based line of the first line containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("test text has no line containing {needle:?}"))
}

fn error_of(text: &str) -> String {
    match Mission::from_toml_str(text) {
        Ok(_) => panic!("mission was accepted but should be refused:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// Asserts the error reads `line {line}: {key}: ...` and mentions `says`.
fn assert_refused(text: &str, key: &str, line: usize, says: &str) {
    let msg = error_of(text);
    assert!(
        msg.contains(&format!("line {line}")) && msg.contains(&format!("{key}: ")),
        "expected key {key} at line {line}, got: {msg}"
    );
    assert!(msg.contains(says), "expected {says:?} in: {msg}");
}

fn replace(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "BASE has no {from:?}");
    BASE.replacen(from, to, 1)
}

#[test]
fn base_mission_loads_with_defaults() {
    let m = Mission::from_toml_str(BASE).unwrap();
    assert_eq!(m.name, "unit");
    assert_eq!(m.ugv.system_id, DEFAULT_UGV_SYSTEM_ID);
    assert_eq!(m.uav.system_id, DEFAULT_UAV_SYSTEM_ID);
    assert_eq!(m.uav.model_k, DEFAULT_MODEL_K);
    assert_eq!(m.uav.start, UavStart::Platform);
    assert_eq!(m.controller.l1, DEFAULT_L1);
    assert_eq!(m.controller.ld, DEFAULT_LD);
    assert_eq!(m.controller.priority, Priority::None);
    assert_eq!(m.controller.singularity, Singularity::Cartesian);
    assert!(m.controller.speed_reduction);
    assert!(m.avoidance.enabled);
    assert_eq!(m.avoidance.r_det_m, DEFAULT_R_DET_M);
    assert_eq!(m.sim.seed, DEFAULT_SEED);
    assert_eq!(m.failsafe.on_interrupt, InterruptAction::Land);
    assert_eq!(m.source, BASE);
    assert!(m.path.is_closed());
    // Figure eight: starts at the origin heading atan2(1.2π/100, 1.6π/100).
    assert!(m.ugv.start.x_m.abs() < 1e-9 && m.ugv.start.y_m.abs() < 1e-9);
    assert!((m.ugv.start.yaw_rad - (1.2f64).atan2(1.6)).abs() < 1e-2);
    let kinds: Vec<&str> = m.phases.iter().map(|p| p.kind.name()).collect();
    assert_eq!(kinds, ["takeoff", "navigate", "land"]);
    assert_eq!(m.phases[0].line, line_of(BASE, "kind = \"takeoff\"") - 1);
    assert_eq!(
        m.phases[1].kind,
        PhaseKind::Navigate {
            formation: m.formation_id("cruise").unwrap(),
            until: Until::Duration { s: 30.0 }
        }
    );
}

#[test]
fn formation_angles_fixed_and_of_ugv_heading() {
    let m = Mission::from_toml_str(BASE).unwrap();
    let cruise = m.formation(&m.formation_id("cruise").unwrap());
    assert!((cruise.beta.at(0.3) - PI / 2.0).abs() < 1e-12);
    assert!(!cruise.alpha.depends_on_heading());
    let landing = m.formation(&m.formation_id("landing").unwrap());
    assert!(landing.alpha.depends_on_heading());
    assert!((landing.alpha.at(0.5) - (0.5 + PI)).abs() < 1e-12);
    // ψ1 is wrapped before evaluation: 0.5 + 2π reads as 0.5.
    assert!((landing.alpha.at(0.5 + 2.0 * PI) - (0.5 + PI)).abs() < 1e-9);
    assert!((landing.beta.at(0.0) - 4.0 * PI / 9.0).abs() < 1e-12);
}

#[test]
fn syntax_error_gives_line_and_column() {
    let text = replace("vmax_mps = 0.5", "vmax_mps = ");
    let msg = error_of(&text);
    let line = line_of(&text, "vmax_mps =");
    assert!(msg.starts_with(&format!("line {line}, column")), "{msg}");
}

#[test]
fn unknown_key_names_its_table() {
    let text = replace("max_speed_mps = 0.75", "max_sped_mps = 0.75");
    let msg = error_of(&text);
    let line = line_of(&text, "max_sped_mps");
    assert!(
        msg.contains(&format!(
            "line {line}, column 1: ugv.max_sped_mps: unknown field"
        )),
        "{msg}"
    );
    let text = replace("duration_s = 30", "duration_s = 30\nspeed = 3");
    let msg = error_of(&text);
    assert!(
        msg.contains(&format!("line {}", line_of(&text, "speed = 3"))),
        "{msg}"
    );
    assert!(msg.contains("phases[1].speed"), "{msg}");
    let text = format!("{BASE}\n[wrold]\nseed = 1\n");
    assert!(error_of(&text).contains("wrold"));
}

#[test]
fn wrong_value_type_names_the_key() {
    let text = replace("rho_m = 1.2", "rho_m = \"far\"");
    let msg = error_of(&text);
    assert!(
        msg.contains(&format!("line {}", line_of(&text, "\"far\""))),
        "{msg}"
    );
    assert!(msg.contains("formations.cruise.rho_m"), "{msg}");
}

#[test]
fn bad_expressions_are_refused() {
    let text = replace("y = \"1.2*sin(pi*s/100)\"", "y = \"1.2*sin(pi*t/100)\"");
    assert_refused(
        &text,
        "path.y",
        line_of(&text, "pi*t"),
        "unknown variable 't'",
    );
    let text = replace("beta_rad = \"pi/2\"", "beta_rad = \"pi/(2\"");
    assert_refused(
        &text,
        "formations.cruise.beta_rad",
        line_of(&text, "pi/(2"),
        "cannot parse",
    );
    // psi1 is a formation variable only.
    let text = replace(
        "[uav]",
        "[ugv.start]\nx_m = 0\ny_m = 0\nyaw_rad = \"psi1\"\n\n[uav]",
    )
    .replacen("[ugv]\nmax_speed_mps = 0.75\n", "", 1);
    assert_refused(
        &text,
        "ugv.start.yaw_rad",
        line_of(&text, "\"psi1\""),
        "psi1",
    );
}

#[test]
fn non_positive_quantities_are_refused() {
    let text = replace("rho_m = 0.75", "rho_m = 0");
    assert_refused(
        &text,
        "formations.landing.rho_m",
        line_of(&text, "rho_m = 0"),
        "greater than 0",
    );
    let text = replace("vmax_mps = 0.5", "vmax_mps = 0.5\nperiod_s = -0.1");
    assert_refused(
        &text,
        "controller.period_s",
        line_of(&text, "period_s"),
        "greater than 0",
    );
    let text = replace("max_speed_mps = 0.75", "max_speed_mps = -1");
    assert_refused(
        &text,
        "ugv.max_speed_mps",
        line_of(&text, "max_speed_mps"),
        "-1",
    );
    let text = format!("{BASE}\n[[world.obstacles]]\nx_m = 1\ny_m = 1\nradius_m = -0.2\n");
    assert_refused(
        &text,
        "world.obstacles[0].radius_m",
        line_of(&text, "radius_m = -0.2"),
        "-0.2",
    );
    let text = replace("duration_s = 30", "duration_s = 0");
    assert_refused(
        &text,
        "phases[1].duration_s",
        line_of(&text, "duration_s = 0"),
        "greater than 0",
    );
}

#[test]
fn vehicle_limits_must_be_finite_and_positive() {
    let text = replace(
        "start = \"platform\"",
        "start = \"platform\"\nmax_climb_mps = nan",
    );
    assert_refused(&text, "uav.max_climb_mps", line_of(&text, "nan"), "NaN");
    let text = replace(
        "max_speed_mps = 0.75",
        "max_speed_mps = 0.75\nmax_turn_rate_radps = inf",
    );
    assert_refused(
        &text,
        "ugv.max_turn_rate_radps",
        line_of(&text, "inf"),
        "finite",
    );
    let text = replace(
        "max_speed_mps = 0.75",
        "max_speed_mps = 0.75\nsystem_id = 0",
    );
    assert_refused(
        &text,
        "ugv.system_id",
        line_of(&text, "system_id"),
        "1..=255",
    );
}

#[test]
fn vmax_above_the_ugv_top_speed_is_refused() {
    let text = replace("vmax_mps = 0.5", "vmax_mps = 0.8");
    assert_refused(
        &text,
        "controller.vmax_mps",
        line_of(&text, "vmax_mps"),
        "ugv.max_speed_mps",
    );
    let text = replace("[controller]\nvmax_mps = 0.5\n", "");
    assert_refused(&text, "controller", 1, "vmax_mps");
}

#[test]
fn model_k_needs_eight_positive_numbers() {
    let text = replace(
        "start = \"platform\"",
        "start = \"platform\"\nmodel_k = [1, 2, 3]",
    );
    assert_refused(
        &text,
        "uav.model_k",
        line_of(&text, "model_k"),
        "has 3 values",
    );
    let text = replace(
        "start = \"platform\"",
        "start = \"platform\"\nmodel_k = [0.84, 0.18, 0.83, -0.17, 3.9, 4.0, 9.8, 4.7]",
    );
    assert_refused(&text, "uav.model_k", line_of(&text, "model_k"), "> 0");
}

#[test]
fn avoidance_radius_must_be_below_detection_radius() {
    let text = format!("{BASE}\n[avoidance]\nr_det_m = 1.0\nr_avd_m = 1.0\n");
    assert_refused(
        &text,
        "avoidance.r_avd_m",
        line_of(&text, "r_avd_m = 1.0"),
        "r_det_m",
    );
    let text =
        format!("{BASE}\n[[world.obstacles]]\nx_m = 1\ny_m = 1\nradius_m = 0.3\nr_avd_m = 1.5\n");
    assert_refused(
        &text,
        "world.obstacles[0].r_avd_m",
        line_of(&text, "r_avd_m = 1.5"),
        "r_det_m",
    );
    let text = format!("{BASE}\n[[avoidance.known_obstacles]]\nx_m = 1\ny_m = 1\nradius_m = 0.6\n");
    assert_refused(
        &text,
        "avoidance.known_obstacles[0].radius_m",
        line_of(&text, "[[avoidance.known_obstacles]]"),
        "UGV body radius",
    );
}

#[test]
fn empty_paths_are_refused() {
    let no_path = replace(
        "[path]\nx = \"0.8*sin(2*pi*s/100)\"\ny = \"1.2*sin(pi*s/100)\"\ns = [0, 200]\nclosed = true\n",
        "",
    );
    assert_refused(&no_path, "path", 1, "missing");
    let one = replace(
        "x = \"0.8*sin(2*pi*s/100)\"\ny = \"1.2*sin(pi*s/100)\"\ns = [0, 200]\nclosed = true",
        "waypoints = [[0, 0]]",
    );
    assert_refused(
        &one,
        "path.waypoints",
        line_of(&one, "waypoints"),
        "at least 2",
    );
    let same = replace(
        "x = \"0.8*sin(2*pi*s/100)\"\ny = \"1.2*sin(pi*s/100)\"\ns = [0, 200]\nclosed = true",
        "waypoints = [[1, 1], [1, 1]]",
    )
    .replace("duration_s = 30", "until = \"path_end\"");
    assert_refused(
        &same,
        "path.waypoints",
        line_of(&same, "waypoints"),
        "zero length",
    );
    let range = replace("s = [0, 200]", "s = [10, 10]");
    assert_refused(
        &range,
        "path.s",
        line_of(&range, "s = [10"),
        "s_end > s_start",
    );
    let zero = replace(
        "x = \"0.8*sin(2*pi*s/100)\"\ny = \"1.2*sin(pi*s/100)\"",
        "x = \"1\"\ny = \"2\"",
    );
    assert_refused(&zero, "path", line_of(&zero, "[path]"), "zero length");
}

#[test]
fn phases_must_name_defined_formations() {
    let text = replace("formation = \"landing\"", "formation = \"crusie\"");
    let msg = error_of(&text);
    let line = line_of(&text, "crusie");
    assert!(
        msg.ends_with(&format!("line {line}: phases[2].formation: unknown formation 'crusie' (defined: cruise, landing)")),
        "{msg}"
    );
}

#[test]
fn navigate_needs_exactly_one_end_condition() {
    let text = replace("duration_s = 30\n", "");
    let line = line_of(&text, "kind = \"navigate\"") - 1;
    assert_refused(&text, "phases[1]", line, "needs one end condition");
    let text = replace("duration_s = 30", "duration_s = 30\nlaps = 2");
    assert_refused(
        &text,
        "phases[1]",
        line,
        "several end conditions (duration_s, laps)",
    );
    let text = replace("duration_s = 30", "duration_s = 30\nugv = \"moving\"");
    assert_refused(
        &text,
        "phases[1].ugv",
        line_of(&text, "ugv = \"moving\""),
        "does not apply",
    );
}

#[test]
fn path_end_needs_an_open_path_and_laps_a_closed_one() {
    let text = replace("duration_s = 30", "until = \"path_end\"");
    assert_refused(
        &text,
        "phases[1].until",
        line_of(&text, "path_end"),
        "closed path has no end",
    );
    let text = replace("closed = true", "closed = false").replace("duration_s = 30", "laps = 1");
    assert_refused(
        &text,
        "phases[1].laps",
        line_of(&text, "laps = 1"),
        "closed path",
    );
    let text = replace("duration_s = 30", "laps = 1.5");
    let m = Mission::from_toml_str(&text).unwrap();
    assert_eq!(
        m.phases[1].kind,
        PhaseKind::Navigate {
            formation: m.formation_id("cruise").unwrap(),
            until: Until::Laps { n: 1.5 }
        }
    );
}

#[test]
fn impossible_phase_orders_are_refused() {
    // Navigate first: the UAV is still on the platform.
    let text = replace(
        "kind = \"takeoff\"\nugv = \"stopped\"\nformation = \"cruise\"",
        "kind = \"hold\"\nduration_s = 2",
    );
    let line = line_of(&text, "kind = \"navigate\"") - 1;
    assert_refused(
        &text,
        "phases[1].kind",
        line,
        "needs the UAV flying, but it is landed on the UGV",
    );
    // Ride while flying.
    let text = replace(
        "duration_s = 30",
        "duration_s = 30\n\n[[phases]]\nkind = \"ride\"\nduration_s = 5",
    );
    let line = line_of(&text, "kind = \"ride\"") - 1;
    assert_refused(
        &text,
        "phases[2].kind",
        line,
        "ride needs the UAV on the UGV's platform",
    );
    // Take-off while flying, from a flying start.
    let text = replace(
        "start = \"platform\"",
        "start = { x_m = 0, y_m = 0, z_m = 1.0 }",
    );
    assert_refused(
        &text,
        "phases[0].kind",
        line_of(&text, "kind = \"takeoff\"") - 1,
        "after uav.start",
    );
    // No phases at all.
    let cut = BASE.find("[[phases]]").unwrap();
    assert_refused(&BASE[..cut], "phases", 1, "no phases");
}

#[test]
fn a_full_moving_landing_sequence_is_accepted() {
    let text = replace(
        "formation = \"landing\"\n",
        "formation = \"landing\"\n\n[[phases]]\nkind = \"ride\"\ndistance_m = 3\n\n[[phases]]\nkind = \"takeoff\"\nugv = \"moving\"\nformation = \"cruise\"\n\n[[phases]]\nkind = \"hold\"\nduration_s = 2\n\n[[phases]]\nkind = \"land\"\nugv = \"moving\"\nformation = \"landing\"\n",
    );
    let m = Mission::from_toml_str(&text).unwrap();
    let kinds: Vec<&str> = m.phases.iter().map(|p| p.kind.name()).collect();
    assert_eq!(
        kinds,
        ["takeoff", "navigate", "land", "ride", "takeoff", "hold", "land"]
    );
    assert_eq!(
        m.phases[6].kind,
        PhaseKind::Land {
            ugv: UgvMotion::Moving,
            formation: m.formation_id("landing").unwrap()
        }
    );
    assert_eq!(m.phases[3].line, line_of(&text, "kind = \"ride\"") - 1);
}

#[test]
fn elevation_must_keep_the_uav_above_the_ugv() {
    let text = replace("beta_rad = \"4*pi/9\"", "beta_rad = \"-pi/4\"");
    assert_refused(
        &text,
        "formations.landing.beta_rad",
        line_of(&text, "-pi/4"),
        "(0, pi/2]",
    );
}

#[test]
fn load_names_the_file() {
    let dir = std::env::temp_dir().join(format!("tandem-mission-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        replace("formation = \"landing\"", "formation = \"crusie\""),
    )
    .unwrap();
    let msg = Mission::load(&file).unwrap_err().to_string();
    assert!(
        msg.starts_with(&format!("{}: line ", file.display())),
        "{msg}"
    );
    let missing = dir.join("absent.toml");
    let err = Mission::load(&missing).unwrap_err();
    assert!(matches!(err, MissionError::Io { .. }));
    assert!(err.to_string().contains("absent.toml"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn gains_accept_one_number_for_every_axis_and_obstacles_their_own_radius() {
    let text = replace(
        "vmax_mps = 0.5",
        "vmax_mps = 0.5\nl2 = 2\nld = [1, 1, 1, 1]",
    );
    let text = format!("{text}\n[[world.obstacles]]\nx_m = 1\ny_m = 1\nradius_m = 0.3\nr_avd_m = 0.9\n\n[[world.obstacles]]\nx_m = -1\ny_m = 0\nradius_m = 0.2\n");
    let m = Mission::from_toml_str(&text).unwrap();
    assert_eq!(m.controller.l2, [2.0; 6]);
    assert_eq!(m.controller.ld, [1.0; 4]);
    assert_eq!(m.world.obstacles.len(), 2);
    assert_eq!(m.world.obstacles[0].r_avd_m, Some(0.9));
    assert_eq!(m.world.obstacles[1].r_avd_m, None);
    let text = replace("vmax_mps = 0.5", "vmax_mps = 0.5\nl1 = [1, 2]");
    assert_refused(
        &text,
        "controller.l1",
        line_of(&text, "l1 = [1, 2]"),
        "needs 6",
    );
}

#[test]
fn one_connection_needs_two_system_ids() {
    let text = replace(
        "max_speed_mps = 0.75",
        "max_speed_mps = 0.75\nconnection = \"udpin:0.0.0.0:14550\"",
    )
    .replacen(
        "start = \"platform\"",
        "start = \"platform\"\nconnection = \"udpin:0.0.0.0:14550\"\nsystem_id = 1",
        1,
    );
    assert_refused(
        &text,
        "uav.system_id",
        line_of(&text, "system_id = 1"),
        "different system ids",
    );
    let text = replace(
        "max_speed_mps = 0.75",
        "max_speed_mps = 0.75\nconnection = \"14550\"",
    );
    assert_refused(
        &text,
        "ugv.connection",
        line_of(&text, "\"14550\""),
        "not a connection string",
    );
}

/// Values a careless user or an attacker gives (a formation 1000 km wide,
/// a period of 1e-300 s), each
/// refused at load with the key, the line and the plausible range.
#[test]
fn implausible_values_are_refused_with_their_range() {
    let cases: &[(&str, &str, &str, &str)] = &[
        // (from, to, key, what the message says)
        (
            "vmax_mps = 0.5",
            "vmax_mps = 0.5\nperiod_s = 1e-300",
            "controller.period_s",
            "[0.02, 0.5]",
        ),
        (
            "vmax_mps = 0.5",
            "vmax_mps = 0.5\nperiod_s = 1e-6",
            "controller.period_s",
            "50 Hz",
        ),
        (
            "rho_m = 1.2",
            "rho_m = 1e6",
            "formations.cruise.rho_m",
            "[0.3, 50]",
        ),
        (
            "rho_m = 1.2",
            "rho_m = 0.01",
            "formations.cruise.rho_m",
            "propellers",
        ),
        (
            "start = \"platform\"",
            "start = \"platform\"\ntakeoff_altitude_m = 1e308",
            "uav.takeoff_altitude_m",
            "120",
        ),
        (
            "start = \"platform\"",
            "start = \"platform\"\nmodel_k = [1e-300, 1, 1, 1, 1, 1, 1, 1]",
            "uav.model_k",
            "Table 1",
        ),
        (
            "vmax_mps = 0.5",
            "vmax_mps = 0.5\nl1 = 1e308",
            "controller.l1",
            "gain above 100",
        ),
        ("s = [0, 200]", "s = [0, 1e9]", "path.s", "±1e6"),
        (
            "vmax_mps = 0.5",
            "vmax_mps = 0.5\nl3 = 1e-300",
            "controller.l3",
            "[0.001, 100]",
        ),
        (
            "max_speed_mps = 0.75",
            "max_speed_mps = 0.75\nstart = { x_m = 1e308, y_m = 0 }",
            "ugv.start.x_m",
            "10 km",
        ),
    ];
    for (from, to, key, says) in cases {
        let text = replace(from, to);
        let line = line_of(&text, to.lines().last().unwrap_or(to));
        assert_refused(&text, key, line, says);
    }
}

/// An angle of 9e18 rad is a typo, and sin and cos of it are rounding
/// noise: refused beyond two turns, fixed or at any UGV heading, with the
/// number written short.
#[test]
fn angles_beyond_two_turns_are_refused() {
    for (to, says) in [
        ("alpha_rad = 9.2e18", "9.2e18 rad"),
        ("alpha_rad = -720", "-720 rad"),
        ("alpha_rad = \"1e300*pi\"", "rad is beyond"),
        ("alpha_rad = \"psi1*1e9\"", "at psi1"),
    ] {
        let text = replace("alpha_rad = 0", to);
        let line = line_of(&text, to);
        assert_refused(&text, "formations.cruise.alpha_rad", line, says);
    }
    let text = replace("alpha_rad = 0", "alpha_rad = \"2*pi + 0.5\"");
    assert!(Mission::from_toml_str(&text).is_ok(), "within two turns");
}

/// Waypoints 1e308 apart, and world noise of 1e308 m: numbers that overflow
/// the path's length and the simulator's noise.
#[test]
fn unbounded_waypoints_and_noise_are_refused() {
    let text = BASE.replace(
        "x = \"0.8*sin(2*pi*s/100)\"\ny = \"1.2*sin(pi*s/100)\"\ns = [0, 200]\nclosed = true",
        "waypoints = [[0, 0], [1e308, 0], [-1e308, 0]]",
    );
    assert_refused(
        &text,
        "path.waypoints[1]",
        line_of(&text, "waypoints"),
        "10 km",
    );
    let text = format!("{BASE}\n[world.noise]\nposition_sigma_m = 1e308\n");
    assert_refused(
        &text,
        "world.noise.position_sigma_m",
        line_of(&text, "position_sigma_m"),
        "[0, 10]",
    );
    let text = format!("{BASE}\n[world]\nplatform = {{ height_m = 1e6 }}\n");
    assert_refused(
        &text,
        "world.platform.height_m",
        line_of(&text, "height_m"),
        "ground vehicle",
    );
}

/// A landing formation under the platform's top, and a path that
/// reads as a point because an even grid sampled a sine at whole periods.
#[test]
fn a_formation_under_the_platform_and_an_aliased_path_are_refused() {
    let text = replace("beta_rad = \"4*pi/9\"", "beta_rad = \"pi/12\"");
    assert_refused(
        &text,
        "formations.landing",
        line_of(&text, "rho_m = 0.75"),
        "under the platform",
    );
    // 0.8 sin(2π s/100) over [0, 1e6]: 2000 even samples fall on whole
    // periods. The path is 32 km of wiggle in a 1.6 m box: too long to
    // sample, and said so, rather than "zero length".
    let msg = error_of(&replace("s = [0, 200]", "s = [0, 1e6]"));
    assert!(!msg.contains("zero length"), "{msg}");
    assert!(msg.contains("path"), "{msg}");
}

/// A connection that cannot be opened fails `check`, not take-off, when
/// the operator can still fix the file.
#[test]
fn connections_are_parsed_at_load() {
    for (conn, says) in [
        ("udpin:999.999.1.1:14550", "IPv4"),
        ("udpin:0.0.0.0:99999", "0..=65535"),
        ("serial:/dev/ttyUSB0:fast", "baud"),
    ] {
        let text = replace(
            "start = \"platform\"",
            &format!("start = \"platform\"\nconnection = \"{conn}\""),
        );
        assert_refused(
            &text,
            "uav.connection",
            line_of(&text, "connection ="),
            says,
        );
    }
    let text = replace(
        "start = \"platform\"",
        "start = \"platform\"\nconnection = \"udpin:localhost:14550\"",
    );
    assert!(Mission::from_toml_str(&text).is_ok(), "a host name is fine");
}

/// An escape sequence in the name or the description
/// would reach the operator's terminal raw.
#[test]
fn control_characters_in_names_are_refused() {
    let text = BASE.replacen("name = \"unit\"", "name = \"unit\\u001b[2J\"", 1);
    assert_refused(&text, "name", 1, "U+001B");
    let text = BASE.replacen(
        "description = \"test mission\"",
        "description = \"a\\u0007b\"",
        1,
    );
    assert_refused(&text, "description", 2, "U+0007");
    let text = BASE.replacen(
        "description = \"test mission\"",
        "description = \"two\\nlines\"",
        1,
    );
    assert!(Mission::from_toml_str(&text).is_ok());
}

#[test]
fn signing_names_where_the_key_is_never_the_key() {
    use crate::link::signing::KeySource;
    // No [signing]: unsigned.
    assert!(Mission::from_toml_str(BASE)
        .expect("valid")
        .signing
        .is_none());
    let with = |table: &str| format!("{BASE}\n[signing]\n{table}\n");
    let m = Mission::from_toml_str(&with("key_file = \"keys/field.key\"")).expect("valid");
    let s = m.signing.expect("signing");
    assert_eq!(s.key, KeySource::File("keys/field.key".into()));
    assert!(s.require_signed, "refusing unsigned frames is the default");
    assert_eq!(s.key_name(), "signing.key_file");
    let text = with("key_env = \"TANDEM_SIGNING_KEY\"\nrequire_signed = false");
    let s = Mission::from_toml_str(&text)
        .expect("valid")
        .signing
        .expect("signing");
    assert_eq!(s.key, KeySource::Env("TANDEM_SIGNING_KEY".into()));
    assert!(!s.require_signed);
    assert_eq!(s.line, line_of(&text, "key_env"));

    let text = with("require_signed = true");
    assert_refused(&text, "signing", line_of(&text, "[signing]"), "key_file");
    let text = with("key_file = \"a\"\nkey_env = \"B\"");
    assert_refused(
        &text,
        "signing.key_env",
        line_of(&text, "key_env"),
        "not both",
    );
    let key = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
    let text = with(&format!("key_env = \"{key}\""));
    assert_refused(
        &text,
        "signing.key_env",
        line_of(&text, "key_env"),
        "keep the key out",
    );
    let text = with("key_env = \"MY-KEY\"");
    assert_refused(
        &text,
        "signing.key_env",
        line_of(&text, "key_env"),
        "'MY-KEY'",
    );
    let text = with("key_file = \" \"");
    assert_refused(
        &text,
        "signing.key_file",
        line_of(&text, "key_file"),
        "empty",
    );
}

/// The simulator's field tables (two GPS receivers, a landing-target camera,
/// a car-like rover): `[world.gps.ugv]`,
/// `[world.gps.uav]`, `[world.landing_target]` and `[world.ugv]` load and
/// are kept for the simulator, and are absent by default.
#[test]
fn world_gps_landing_target_and_ugv_tables_load() {
    let m = Mission::from_toml_str(BASE).expect("base mission");
    assert!(m.world.gps.is_none() && m.world.landing_target.is_none());
    assert!(m.world.ugv_model.is_none());
    let text = format!(
        "{BASE}
[world.gps.ugv]
preset = \"rtk\"
[world.gps.uav]
bias_east_m = 1.5
bias_up_m = 1
walk_m_per_min = 0.5
sigma_m = 0.05
[world.landing_target]
fov_rad = 1.1
rate_hz = 20
dropout = 0.05
[world.ugv]
profile = \"car\"
"
    );
    let m = Mission::from_toml_str(&text).expect("valid field tables");
    let (ugv, uav) =
        tandem_sitl::config::gps_models(m.world.gps.as_ref().expect("gps")).expect("read");
    assert_eq!(
        ugv,
        tandem_sitl::physics::GpsErrorModel::preset("rtk").expect("rtk")
    );
    assert_eq!(
        (uav.bias_east_m, uav.bias_up_m, uav.sigma_m),
        (1.5, 1.0, 0.05)
    );
    let camera =
        tandem_sitl::config::landing_target_model(m.world.landing_target.as_ref().expect("camera"))
            .expect("read")
            .expect("on");
    assert_eq!((camera.fov_rad, camera.rate_hz), (1.1, 20.0));
    let rover =
        tandem_sitl::config::ugv_model(m.world.ugv_model.as_ref().expect("ugv")).expect("read");
    assert!(rover.max_speed_mps >= 5.0 && rover.min_turn_radius_m > 0.0);
}

/// Bad values in the simulator's field tables are refused naming the key:
/// beyond the plausible range of limits.rs (1e308, a 200 m bias), NaN,
/// negative spreads, unknown keys and names.
#[test]
fn bad_world_gps_landing_target_and_ugv_values_are_refused_by_key() {
    let cases: &[(&str, &str, &str)] = &[
        // (table and line, key, what the message says)
        (
            "[world.gps.uav]\nbias_east_m = 1e308",
            "world.gps.uav.bias_east_m",
            "[-100, 100]",
        ),
        (
            "[world.gps.ugv]\nbias_north_m = -200",
            "world.gps.ugv.bias_north_m",
            "wrong datum",
        ),
        (
            "[world.gps.uav]\nsigma_m = -0.5",
            "world.gps.uav.sigma_m",
            "[0, 10]",
        ),
        (
            "[world.gps.uav]\nwalk_m_per_min = nan",
            "world.gps.uav.walk_m_per_min",
            "finite",
        ),
        (
            "[world.gps.uav]\nbias_up_m = \"high\"",
            "world.gps.uav.bias_up_m",
            "number",
        ),
        (
            "[world.gps.uav]\npreset = \"dgps\"",
            "world.gps.uav.preset",
            "\"rtk\"",
        ),
        (
            "[world.gps.uav]\nbias_m = 1",
            "world.gps.uav.bias_m",
            "bias_east_m",
        ),
        (
            "[world.gps.rover]\nsigma_m = 1",
            "world.gps.rover",
            "ugv, uav",
        ),
        (
            "[world.landing_target]\nfov_rad = 1e308",
            "world.landing_target.fov_rad",
            "[0.01, 3]",
        ),
        (
            "[world.landing_target]\ndropout = 2",
            "world.landing_target.dropout",
            "[0, 1]",
        ),
        (
            "[world.landing_target]\nrate_hz = nan",
            "world.landing_target.rate_hz",
            "Hz",
        ),
        (
            "[world.landing_target]\nfps = 10",
            "world.landing_target.fps",
            "rate_hz",
        ),
        (
            "[world.ugv]\nmax_speed_mps = 1e308",
            "world.ugv.max_speed_mps",
            "[0.01, 50]",
        ),
        (
            "[world.ugv]\nmin_turn_radius_m = -1",
            "world.ugv.min_turn_radius_m",
            "[0, 50]",
        ),
        (
            "[world.ugv]\nprofile = \"tank\"",
            "world.ugv.profile",
            "\"car\"",
        ),
    ];
    for (table, key, says) in cases {
        let text = format!("{BASE}\n{table}\n");
        let msg = error_of(&text);
        assert!(
            msg.contains(&format!("{key}: ")),
            "{table}: expected {key} in: {msg}"
        );
        assert!(msg.contains("line "), "{table}: a line in: {msg}");
        assert!(msg.contains(says), "{table}: expected {says:?} in: {msg}");
    }
}

#[test]
fn phase_kinds_read_back_from_the_text_they_are_written_as() {
    for tag in PhaseTag::ALL {
        assert_eq!(tag.name().parse::<PhaseTag>(), Ok(tag));
        // A run's steps.csv writes the kind through serde: the same words.
        let written = serde_json::to_string(&tag).expect("serialises");
        assert_eq!(written, format!("\"{}\"", tag.name()));
    }
    assert!("landing".parse::<PhaseTag>().is_err());
}

#[test]
fn phases_read_as_the_mission_file_says_them() {
    let m = Mission::from_toml_str(BASE).unwrap();
    let cruise = m.formation_id("cruise").unwrap();
    let said = |kind: PhaseKind| kind.to_string();
    assert_eq!(
        said(PhaseKind::TakeOff {
            ugv: UgvMotion::Moving,
            formation: cruise.clone()
        }),
        "takeoff, UGV moving, formation \"cruise\""
    );
    for (until, words) in [
        (Until::Duration { s: 60.0 }, "for 60 s"),
        (Until::Distance { m: 12.5 }, "for 12.5 m"),
        (Until::Laps { n: 1.0 }, "for 1 lap"),
        (Until::Laps { n: 2.0 }, "for 2 laps"),
        (Until::PathEnd, "until the path end"),
    ] {
        assert_eq!(
            said(PhaseKind::Navigate {
                formation: cruise.clone(),
                until
            }),
            format!("navigate {words}, formation \"cruise\"")
        );
        assert_eq!(said(PhaseKind::Ride { until }), format!("ride {words}"));
    }
    assert_eq!(
        said(PhaseKind::Hold {
            until: Until::Duration { s: 5.0 }
        }),
        "hold for 5 s"
    );
    assert_eq!(
        said(PhaseKind::Land {
            ugv: UgvMotion::Stopped,
            formation: m.formation_id("landing").unwrap()
        }),
        "land on the stopped UGV (formation \"landing\")"
    );
}
