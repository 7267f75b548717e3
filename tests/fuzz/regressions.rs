//! Hand-written hostile missions, and what the fuzz targets found, as tests
//! of their own.
//!
//! The hostile missions live in `tests/fuzz_regressions/mission/issue10_*`
//! (the mission target replays them too). Each is refused at load naming
//! its key (the plausibility limits, `tandem keys`), or, where the input is
//! fine (`8e-1`), accepted and flown; nothing panics or hangs — loading,
//! setting up the supervisor and the simulator, and flying it in lockstep to
//! its end when the mission is accepted. The missions the fuzzing found
//! (`mission_flight/found_*`) are refused at load now too; the bugs they
//! found are tested below where they were (the encoder, the look ahead).

use crate::budget::regressions_dir;
use crate::flight::Flight;
use std::sync::mpsc;
use std::time::Duration;
use tandem::mission::Mission;

/// Wall time a flight may take before it counts as a hang, s (lockstep
/// flies a minute of sim time in about 10 ms).
const HANG_S: u64 = 120;

/// What became of a mission: refused (and why), or how its flight went.
fn survives(file: &str) -> String {
    survives_in(crate::mission::TARGET, file)
}

fn survives_in(target: &str, file: &str) -> String {
    survives_patched(target, file, None, |_| {})
}

/// As [`survives_in`], with the file's hostile line loaded with a plausible
/// value (`plausible`: the text to replace and its replacement) and
/// `past_validation` putting the hostile value back behind validation's
/// back, so the defence in depth the fuzzing added (the encoder, the look
/// ahead) is still flown now that validation refuses the value.
fn survives_patched(
    target: &str,
    file: &str,
    plausible: Option<(&str, &str)>,
    past_validation: impl FnOnce(&mut Mission),
) -> String {
    let path = regressions_dir(target).join(file);
    let mut text =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if let Some((from, to)) = plausible {
        assert!(text.contains(from), "{file} has {from}");
        text = text.replace(from, to);
    }
    let mut m = match Mission::from_toml_str(&text) {
        Err(e) => return format!("refused: {e}"),
        Ok(m) => m,
    };
    past_validation(&mut m);
    let (tx, rx) = mpsc::channel();
    let name = file.to_string();
    std::thread::spawn(move || {
        let outcome = match Flight::new(&m) {
            Err(e) => format!("accepted; the simulator refuses its world: {e}"),
            Ok(mut f) => match f.run_until(crate::mission::flight_s(&m), |f| f.end.is_some()) {
                Err(violation) => panic!("{name}: {violation}"),
                Ok(_) => format!(
                    "accepted; after {:.1} s of sim time the run {}",
                    f.sim.t_s(),
                    match &f.end {
                        Some(end) => format!("ended: {end:?}"),
                        None => format!(
                            "goes on (mission started: {})",
                            f.sup.mission_start_s().is_some()
                        ),
                    }
                ),
            },
        };
        let _ = tx.send(outcome);
    });
    match rx.recv_timeout(Duration::from_secs(HANG_S)) {
        Ok(outcome) => outcome,
        Err(mpsc::RecvTimeoutError::Timeout) => {
            panic!("{file}: the lockstep flight did not finish within {HANG_S} s of wall time")
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            panic!("{file}: the flight panicked (see above)")
        }
    }
}

/// The outcome is a refusal that names `key` (and shows its number short).
fn refused_naming(outcome: &str, key: &str) {
    assert!(outcome.starts_with("refused"), "{outcome}");
    assert!(outcome.contains(key), "names {key}: {outcome}");
    assert!(
        !outcome.contains("00000000000"),
        "numbers are written short: {outcome}"
    );
}

#[test]
fn waypoints_at_1e308() {
    refused_naming(
        &survives("issue10_waypoints_1e308.toml"),
        "path.waypoints[1]",
    );
}

#[test]
fn position_noise_of_1e308_m() {
    refused_naming(
        &survives("issue10_noise_sigma_1e308.toml"),
        "world.noise.position_sigma_m",
    );
}

#[test]
fn a_formation_of_1e6_m() {
    refused_naming(&survives("issue10_rho_1e6.toml"), "formations.cruise.rho_m");
}

#[test]
fn a_ugv_starting_at_x_1e308() {
    refused_naming(&survives("issue10_ugv_start_x_1e308.toml"), "ugv.start.x_m");
}

#[test]
fn a_control_period_of_1e_300_s() {
    refused_naming(
        &survives("issue10_period_1e-300.toml"),
        "controller.period_s",
    );
}

#[test]
fn an_exponent_in_a_path_expression() {
    let outcome = survives("issue10_expression_8e-1.toml");
    assert!(outcome.starts_with("accepted"), "8e-1 is 0.8: {outcome}");
}

#[test]
fn ansi_escapes_in_the_name() {
    refused_naming(
        &survives("issue10_ansi_name.toml"),
        "name: contains the control character U+001B",
    );
}

/// Found: a moving landing with `uav.land_descent_mps = 1e-300` on a
/// straight path hung the supervisor (the check for a gentle stretch ahead
/// looped over an infinite lookahead, `phases::straight_ahead`).
#[test]
fn a_moving_landing_at_1e_300_mps_does_not_hang() {
    let file = "found_land_descent_1e-300.toml";
    let refused = survives_in(crate::mission::FLIGHT_TARGET, file);
    refused_naming(&refused, "uav.land_descent_mps");
    let outcome = survives_patched(
        crate::mission::FLIGHT_TARGET,
        file,
        Some(("land_descent_mps = 1e-300", "land_descent_mps = 0.3")),
        |m| m.uav.land_descent_mps = 1e-300,
    );
    assert!(outcome.contains("ended"), "{outcome}");
}

/// Found: with `uav.model_k` K6 = 1e-300 the UAV link limits are ~4e300
/// m/s, the controller asked for a 1e300 m/s climb, and the encoder, which
/// checked the f64, sent `vz = inf`: a finite f64 beyond f32's range.
#[test]
fn a_velocity_beyond_f32_is_refused_not_sent_as_infinity() {
    use tandem::core::frames::Enu;
    use tandem::link::codec::{encode_uav_velocity, EncodeError, SetpointLimits, Target};
    let huge = SetpointLimits {
        max_speed_mps: 4e300,
        max_turn_rate_radps: 4e300,
        max_climb_mps: 4e300,
        max_descent_mps: 4e300,
        max_altitude_m: 10.0,
        max_accel_mps2: 4e300,
    };
    let target = Target {
        system_id: 2,
        component_id: 1,
    };
    let v = Enu(nalgebra::Vector3::new(2.8, 3.7, 1e300));
    assert!(matches!(
        encode_uav_velocity(target, v, 0.0, &huge),
        Err(EncodeError::BeyondF32 {
            field: "velocity.up",
            ..
        })
    ));
    // AND the flight that found it sends nothing non-finite (every frame is
    // checked on its way out).
    let file = "found_model_k_1e-300.toml";
    refused_naming(
        &survives_in(crate::mission::FLIGHT_TARGET, file),
        "uav.model_k",
    );
    let outcome = survives_patched(
        crate::mission::FLIGHT_TARGET,
        file,
        Some(("3.966, 1e-300, 9.8524", "3.966, 4.001, 9.8524")),
        |m| m.uav.model_k[5] = 1e-300,
    );
    assert!(outcome.starts_with("accepted"), "{outcome}");
}

/// Found: `uav.takeoff_altitude_m = 1e-300` passed the encoder's "> 0"
/// (as f64) and went out as a take-off to 0 m (1e-300 as f32 is 0).
#[test]
fn a_take_off_altitude_that_is_zero_as_f32_is_refused() {
    use tandem::link::codec::{
        encode_command, CommandRequest, EncodeError, SetpointLimits, Target,
    };
    let limits = SetpointLimits {
        max_speed_mps: 1.0,
        max_turn_rate_radps: 1.0,
        max_climb_mps: 1.0,
        max_descent_mps: 1.0,
        max_altitude_m: 10.0,
        max_accel_mps2: 1.0,
    };
    let target = Target {
        system_id: 2,
        component_id: 1,
    };
    let takeoff = CommandRequest::Takeoff { altitude_m: 1e-300 };
    assert!(matches!(
        encode_command(target, &takeoff, 0, &limits),
        Err(EncodeError::NotPositive {
            field: "altitude_m",
            ..
        })
    ));
    let file = "found_takeoff_altitude_1e-300.toml";
    refused_naming(
        &survives_in(crate::mission::FLIGHT_TARGET, file),
        "uav.takeoff_altitude_m",
    );
    let outcome = survives_patched(
        crate::mission::FLIGHT_TARGET,
        file,
        Some(("takeoff_altitude_m = 1e-300", "takeoff_altitude_m = 1.0")),
        |m| m.uav.takeoff_altitude_m = 1e-300,
    );
    assert!(outcome.starts_with("accepted"), "{outcome}");
}
