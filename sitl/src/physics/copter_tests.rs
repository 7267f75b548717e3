//! Tests of [`super`]: the ArduCopter-like copter against the figures
//! measured on ArduCopter 4.7 SITL (`sitl/FIRMWARE.md`, from
//! `sitl/tools/measure_arducopter.py`), and the thesis Bebop model.

use super::*;
use crate::physics::response::{self, track_figure_eight, EightTargets};

/// The world's physics step, s.
const STEP_S: f64 = response::RUN_STEP_S;

// ---- ArduCopter 4.7 SITL, measured (FIRMWARE.md) ----------------------------
/// vx steps from hover, 63 % rise time, s (0.5, 1, 2 m/s).
const FW_RISE63_S: [f64; 3] = [0.632, 0.729, 0.859];
/// Their peak acceleration, m/s².
const FW_PEAK_ACCEL_MPS2: [f64; 3] = [0.761, 1.443, 2.588];
const STEP_SPEEDS_MPS: [f64; 3] = [0.5, 1.0, 2.0];
/// vz 0.5 m/s steps (up and down alike): 63 % in 0.50 s, peak 0.98 m/s²,
/// overshoot 10 %.
const FW_VZ_RISE63_S: f64 = 0.50;
const FW_VZ_PEAK_ACCEL_MPS2: f64 = 0.98;
const FW_VZ_OVERSHOOT_PCT: f64 = 10.0;
/// Yaw-rate step of 1 rad/s: 63 % in 0.351 s, peak yaw acceleration.
const FW_YAW_RISE63_S: f64 = 0.351;
const FW_YAW_PEAK_ACCEL_RADPS2: f64 = 3.35;
/// A 2 rad/s yaw-rate target turned at 1.05 rad/s (ATC_SLEW_YAW).
const FW_YAW_RATE_CAPPED_RADPS: f64 = 1.05;
/// Heading target 90° away: 63 % of the turn in 1.18 s.
const FW_HEADING_RISE63_S: f64 = 1.18;
/// Figure eight at 0.5 m/s, 50 s, targets at 10 Hz: rms / max error, m.
const FW_EIGHT_POS_VEL_RMS_M: f64 = 0.22;
const FW_EIGHT_POS_VEL_MAX_M: f64 = 0.37;
const FW_EIGHT_POS_VEL_ACC_RMS_M: f64 = 0.057;
const FW_EIGHT_POS_VEL_ACC_MAX_M: f64 = 0.246;
/// Take-off to 10 m: TAKEOFF 2.3 s after the command, IN_AIR 9.4 s after it,
/// fastest climb 2.53 m/s.
const FW_TAKEOFF_SPOOL_S: f64 = 2.3;
const FW_TAKEOFF_IN_AIR_S: f64 = 9.42;
const FW_TAKEOFF_MAX_CLIMB_MPS: f64 = 2.53;
/// Touchdown (SIM "Hit ground") to ON_GROUND, s.
const FW_TOUCHDOWN_TO_ON_GROUND_S: f64 = 1.6;
/// How far the model may be from the firmware: rise times 20 %, peak
/// accelerations 25 %, tracking errors a factor 1.5 either way.
const RISE_TOLERANCE: f64 = 0.2;
const ACCEL_TOLERANCE: f64 = 0.25;
const TRACKING_FACTOR: f64 = 1.5;

fn arducopter() -> CopterParams {
    CopterParams::default()
}

fn bebop() -> CopterParams {
    CopterParams::bebop(TABLE_1_K)
}

fn hovering(params: CopterParams, yaw_rad: f64) -> Copter {
    Copter::flying(
        params,
        Vector3::new(0.0, 0.0, 50.0),
        Vector3::zeros(),
        yaw_rad,
    )
    .expect("valid params")
}

fn velocity(x: f64, y: f64, z: f64, yaw_rate_radps: f64) -> CopterCommand {
    CopterCommand::Velocity {
        vel_mps: Vector3::new(x, y, z),
        yaw_rate_radps,
    }
}

/// 63 % time, peak rate and overshoot of a step (the measurement's way).
fn step_figures(samples: &[(f64, f64)], from: f64, to: f64) -> (f64, f64, f64) {
    let f = response::step_figures(samples, from, to).expect("the step reaches 63 %");
    (f.rise63_s, f.peak_rate, f.overshoot_pct)
}

fn response(
    copter: &mut Copter,
    cmd: CopterCommand,
    duration_s: f64,
    measure: impl Fn(&CopterState) -> f64,
) -> Vec<(f64, f64)> {
    response::step_response(copter, cmd, duration_s, measure)
}

fn within(value: f64, reference: f64, tolerance: f64) -> bool {
    (value - reference).abs() <= tolerance * reference.abs()
}

#[test]
fn arducopter_velocity_steps_rise_like_the_firmware() {
    for ((speed, fw_rise), fw_accel) in STEP_SPEEDS_MPS
        .iter()
        .zip(FW_RISE63_S)
        .zip(FW_PEAK_ACCEL_MPS2)
    {
        // GIVEN a hovering ArduCopter-like copter, WHEN a vx step arrives
        let mut c = hovering(arducopter(), 0.0);
        let samples = response(&mut c, velocity(*speed, 0.0, 0.0, 0.0), 8.0, |s| {
            s.vel_mps.x
        });
        let (rise, accel, overshoot) = step_figures(&samples, 0.0, *speed);
        // THEN it reaches 63 % and accelerates as the firmware does
        assert!(
            within(rise, fw_rise, RISE_TOLERANCE),
            "{speed} m/s: 63 % in {rise:.3} s, firmware {fw_rise} s"
        );
        assert!(
            within(accel, fw_accel, ACCEL_TOLERANCE),
            "{speed} m/s: peak {accel:.3} m/s², firmware {fw_accel} m/s²"
        );
        // The firmware overshoots by 2 % at most.
        assert!(overshoot < 5.0, "{speed} m/s: overshoot {overshoot:.1} %");
    }
}

#[test]
fn arducopter_steps_back_to_zero_and_sideways_alike() {
    // The firmware's 1 m/s step down (0.72 s) and vy step (0.715 s) match
    // the vx step up (0.73 s).
    let fw_rise = FW_RISE63_S[1];
    let mut c = hovering(arducopter(), 0.7);
    let up = response(&mut c, velocity(0.0, 1.0, 0.0, 0.0), 8.0, |s| s.vel_mps.y);
    let (rise_y, _, _) = step_figures(&up, 0.0, 1.0);
    let down = response(&mut c, velocity(0.0, 0.0, 0.0, 0.0), 8.0, |s| s.vel_mps.y);
    let (rise_down, accel_down, _) = step_figures(&down, 1.0, 0.0);
    for rise in [rise_y, rise_down] {
        assert!(within(rise, fw_rise, RISE_TOLERANCE), "{rise}");
    }
    assert!(within(accel_down, FW_PEAK_ACCEL_MPS2[1], ACCEL_TOLERANCE));
    // The heading does not matter: no yaw was asked for.
    assert!((c.state.yaw_rad - 0.7).abs() < 1e-9);
}

#[test]
fn arducopter_settles_on_the_setpoint_without_drift() {
    // GIVEN a 1 m/s step held for 30 s
    let mut c = hovering(arducopter(), 0.0);
    let samples = response(&mut c, velocity(1.0, 0.0, 0.0, 0.0), 30.0, |s| s.vel_mps.x);
    // THEN after 6 s it is on the setpoint and stays there
    for (t, v) in samples.iter().filter(|(t, _)| *t >= 6.0) {
        assert!((v - 1.0).abs() < 0.01, "at {t} s: {v}");
    }
    assert!(c.state.vel_mps.y.abs() < 1e-9 && c.state.vel_mps.z.abs() < 1e-9);
    assert!((c.state.pos_m.z - 50.0).abs() < 1e-9, "no height change");
    // AND a zero setpoint holds it in place: no creep over a minute
    response(&mut c, velocity(0.0, 0.0, 0.0, 0.0), 10.0, |s| s.vel_mps.x);
    let here = c.state.pos_m;
    response(&mut c, CopterCommand::Idle, 60.0, |s| s.vel_mps.x);
    assert!(
        (c.state.pos_m - here).norm() < 1e-3,
        "{:?}",
        c.state.pos_m - here
    );
}

#[test]
fn arducopter_vertical_steps_overshoot_like_the_firmware() {
    for vz in [0.5, -0.5] {
        let mut c = hovering(arducopter(), 0.0);
        let samples = response(&mut c, velocity(0.0, 0.0, vz, 0.0), 8.0, |s| s.vel_mps.z);
        let (rise, accel, overshoot) = step_figures(&samples, 0.0, vz);
        assert!(within(rise, FW_VZ_RISE63_S, RISE_TOLERANCE), "{vz}: {rise}");
        assert!(
            within(accel, FW_VZ_PEAK_ACCEL_MPS2, ACCEL_TOLERANCE),
            "{vz}: {accel}"
        );
        // Overshoots as the firmware does (10 %), give or take 5 points.
        assert!(
            (overshoot - FW_VZ_OVERSHOOT_PCT).abs() < 5.0,
            "{vz}: {overshoot} %"
        );
        assert!((c.state.vel_mps.z - vz).abs() < 0.01);
    }
}

#[test]
fn arducopter_yaw_rate_step_and_its_cap() {
    let mut c = hovering(arducopter(), 0.0);
    let samples = response(&mut c, velocity(0.0, 0.0, 0.0, 1.0), 4.0, |s| {
        s.yaw_rate_radps
    });
    let (rise, accel, _) = step_figures(&samples, 0.0, 1.0);
    assert!(within(rise, FW_YAW_RISE63_S, RISE_TOLERANCE), "{rise}");
    assert!(
        within(accel, FW_YAW_PEAK_ACCEL_RADPS2, ACCEL_TOLERANCE),
        "{accel}"
    );
    assert!((c.state.yaw_rate_radps - 1.0).abs() < 0.01);
    // A faster rate is capped at ATC_SLEW_YAW, as the firmware's was.
    let mut c = hovering(arducopter(), 0.0);
    response(&mut c, velocity(0.0, 0.0, 0.0, -2.0), 4.0, |s| {
        s.yaw_rate_radps
    });
    assert!(
        within(-c.state.yaw_rate_radps, FW_YAW_RATE_CAPPED_RADPS, 0.05),
        "{}",
        c.state.yaw_rate_radps
    );
}

#[test]
fn arducopter_turns_to_a_heading_like_the_firmware() {
    // GIVEN a copter facing east, WHEN told to face south (90° clockwise)
    let mut c = hovering(arducopter(), 0.0);
    let target = GuidedTarget {
        yaw: YawTarget::Angle {
            yaw_rad: -std::f64::consts::FRAC_PI_2,
            rate_radps: 0.0,
        },
        ..GuidedTarget::hold()
    };
    let samples = response(&mut c, CopterCommand::Guided(target), 6.0, |s| -s.yaw_rad);
    let (rise, _, _) = step_figures(&samples, 0.0, std::f64::consts::FRAC_PI_2);
    // THEN it gets there as fast as the firmware, and stays
    assert!(within(rise, FW_HEADING_RISE63_S, RISE_TOLERANCE), "{rise}");
    assert!((c.state.yaw_rad + std::f64::consts::FRAC_PI_2).abs() < 0.01);
}

#[test]
fn arducopter_faces_its_travel_only_when_moving_fast_enough() {
    let slow = GuidedTarget {
        vel_mps: Vector3::new(0.0, 0.3, 0.0),
        ..GuidedTarget::hold()
    };
    let mut c = hovering(arducopter(), 0.0);
    response(&mut c, CopterCommand::Guided(slow), 5.0, |s| s.yaw_rad);
    assert!(c.state.yaw_rad.abs() < 1e-9, "0.3 m/s < 5 % of WPNAV_SPEED");
    let fast = GuidedTarget {
        vel_mps: Vector3::new(0.0, 1.0, 0.0),
        ..GuidedTarget::hold()
    };
    response(&mut c, CopterCommand::Guided(fast), 5.0, |s| s.yaw_rad);
    assert!(
        (c.state.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 0.01,
        "faces north: {}",
        c.state.yaw_rad
    );
}

fn track_eight(params: CopterParams, with_accel: bool) -> (f64, f64) {
    let targets = if with_accel {
        EightTargets::PositionVelocityAccel
    } else {
        EightTargets::PositionVelocity
    };
    let f = track_figure_eight(params, targets, 50.0).expect("valid");
    assert!(f.height_change_max_m < 0.01, "height held: {f:?}");
    (f.rms_m, f.max_m)
}

#[test]
fn arducopter_tracks_the_figure_eight_like_the_firmware() {
    // GIVEN position + velocity targets, THEN the lag of the firmware
    let (rms, max) = track_eight(arducopter(), false);
    for (model, fw) in [(rms, FW_EIGHT_POS_VEL_RMS_M), (max, FW_EIGHT_POS_VEL_MAX_M)] {
        assert!(
            model <= fw * TRACKING_FACTOR && model >= fw / TRACKING_FACTOR,
            "pos+vel: {model:.3} m, firmware {fw} m"
        );
    }
    // AND with the acceleration too, the firmware's much smaller error
    let (rms, max) = track_eight(arducopter(), true);
    for (model, fw) in [
        (rms, FW_EIGHT_POS_VEL_ACC_RMS_M),
        (max, FW_EIGHT_POS_VEL_ACC_MAX_M),
    ] {
        assert!(
            model <= fw * TRACKING_FACTOR && model >= fw / TRACKING_FACTOR,
            "pos+vel+acc: {model:.3} m, firmware {fw} m"
        );
    }
}

#[test]
fn arducopter_takeoff_spools_up_climbs_and_reports_like_the_firmware() {
    // GIVEN an armed copter on the ground
    let mut c = Copter::landed(
        arducopter(),
        Vector3::new(1.0, 2.0, 0.0),
        0.0,
        Contact::Ground,
    )
    .expect("valid");
    c.arm().expect("on the ground");
    // WHEN it is told to take off to 10 m
    c.step(CopterCommand::Takeoff { altitude_m: 10.0 }, 0.0);
    let mut t_s = 0.0;
    let (mut t_takeoff, mut t_in_air, mut max_climb) = (None, None, 0.0f64);
    while t_s < 20.0 {
        c.step(CopterCommand::Idle, STEP_S);
        t_s += STEP_S;
        max_climb = max_climb.max(c.state.vel_mps.z);
        match c.state.landed_state {
            LandedState::Takeoff if t_takeoff.is_none() => t_takeoff = Some(t_s),
            LandedState::InAir if t_in_air.is_none() => t_in_air = Some(t_s),
            _ => {}
        }
    }
    // THEN ON_GROUND while spooling, TAKEOFF, IN_AIR on arrival, as measured
    let t_takeoff = t_takeoff.expect("TAKEOFF");
    let t_in_air = t_in_air.expect("IN_AIR");
    assert!(within(t_takeoff, FW_TAKEOFF_SPOOL_S, 0.05), "{t_takeoff}");
    assert!(within(t_in_air, FW_TAKEOFF_IN_AIR_S, 0.1), "{t_in_air}");
    assert!(
        within(max_climb, FW_TAKEOFF_MAX_CLIMB_MPS, 0.1),
        "{max_climb}"
    );
    // AND it holds 10 m over the spot it left
    assert!((c.state.pos_m.z - 10.0).abs() < 0.05, "{}", c.state.pos_m.z);
    assert!((c.state.pos_m.xy() - Vector2::new(1.0, 2.0)).norm() < 1e-6);
    assert!(c.check_takeoff(1.0).is_err(), "already flying");
}

#[test]
fn a_takeoff_repeated_while_spooling_up_does_not_start_the_spool_again() {
    // GIVEN an armed copter that was told to take off
    let mut c =
        Copter::landed(arducopter(), Vector3::zeros(), 0.0, Contact::Ground).expect("valid");
    c.arm().expect("on the ground");
    c.step(CopterCommand::Takeoff { altitude_m: 5.0 }, 0.0);
    // WHEN the take-off is asked for again every second (a GCS retrying)
    let mut t_s = 0.0;
    let mut left_ground = None;
    while t_s < 10.0 {
        let cmd = if (t_s % 1.0) < STEP_S / 2.0 {
            CopterCommand::Takeoff { altitude_m: 5.0 }
        } else {
            CopterCommand::Idle
        };
        c.step(cmd, STEP_S);
        t_s += STEP_S;
        if c.state.landed_state != LandedState::OnGround && left_ground.is_none() {
            left_ground = Some(t_s);
        }
    }
    // THEN it still leaves the ground after one spool-up
    let t = left_ground.expect("it took off");
    assert!(within(t, FW_TAKEOFF_SPOOL_S, 0.1), "{t}");
}

#[test]
fn arducopter_descending_onto_the_ground_is_detected_as_measured() {
    // GIVEN a copter 2 m up, WHEN a descent setpoint is streamed
    let mut c = Copter::flying(
        arducopter(),
        Vector3::new(0.0, 0.0, 2.0),
        Vector3::zeros(),
        0.0,
    )
    .expect("valid");
    let mut t_s = 0.0;
    let (mut touchdown, mut on_ground) = (None, None);
    while t_s < 10.0 {
        c.step(velocity(0.0, 0.0, -0.5, 0.0), STEP_S);
        t_s += STEP_S;
        if touchdown.is_none() && c.state.contact == Contact::Ground {
            touchdown = Some(t_s);
        }
        if on_ground.is_none() && c.state.landed_state == LandedState::OnGround {
            on_ground = Some(t_s);
        }
    }
    // THEN ON_GROUND comes 1.6 s after touchdown, and it stays down armed
    let delay = on_ground.expect("ON_GROUND") - touchdown.expect("touchdown");
    assert!(within(delay, FW_TOUCHDOWN_TO_ON_GROUND_S, 0.05), "{delay}");
    assert!(c.state.armed && c.state.pos_m.z == 0.0);
}

#[test]
fn arducopter_land_descends_at_land_speed() {
    let mut c = Copter::flying(
        arducopter(),
        Vector3::new(0.0, 0.0, 3.0),
        Vector3::zeros(),
        0.0,
    )
    .expect("valid");
    let samples = response(&mut c, CopterCommand::Land, 4.0, |s| s.vel_mps.z);
    let late: Vec<f64> = samples
        .iter()
        .filter(|(t, _)| *t > 2.0)
        .map(|s| s.1)
        .collect();
    for v in late {
        assert!((v + LAND_SPEED_MPS).abs() < 0.02, "{v}");
    }
    response(&mut c, CopterCommand::Land, 6.0, |s| s.vel_mps.z);
    assert_eq!(c.state.landed_state, LandedState::OnGround);
}

#[test]
fn arducopter_timeout_stops_a_moving_position_target_where_it_got_to() {
    // GIVEN a position + velocity target moving north at 1 m/s
    let mut c = hovering(arducopter(), 0.0);
    let target = GuidedTarget {
        pos_m: Some(c.state.pos_m),
        vel_mps: Vector3::new(0.0, 1.0, 0.0),
        accel_mps2: Vector3::zeros(),
        yaw: YawTarget::Rate(0.5),
    };
    response(&mut c, CopterCommand::Guided(target), 3.0, |s| s.pos_m.y);
    // WHEN the stream times out
    response(&mut c, CopterCommand::Timeout, 10.0, |s| s.pos_m.y);
    // THEN it stops where the dead-reckoned target was, and stops turning
    assert!((c.state.pos_m.y - 3.0).abs() < 0.05, "{}", c.state.pos_m.y);
    assert!(c.state.vel_mps.norm() < 0.01 && c.state.yaw_rate_radps.abs() < 0.01);
    assert_eq!(c.setpoint(), (Vector3::zeros(), 0.0));
}

#[test]
fn arducopter_is_stable_and_finite_for_any_time_step() {
    // The same 2 m/s step with world steps from 1 ms to 0.5 s ends within
    // centimetres; a huge step and garbage never give NaN.
    let mut ends = Vec::new();
    for dt in [0.001, 0.01, 0.05, 0.1, 0.5] {
        let mut c = hovering(arducopter(), 0.0);
        c.step(velocity(2.0, -1.0, 0.5, 0.3), 0.0);
        for _ in 0..(10.0 / dt) as usize {
            c.step(CopterCommand::Idle, dt);
        }
        ends.push(c.state.pos_m);
    }
    for e in &ends {
        assert!((e - ends[0]).norm() < 0.05, "{e:?} vs {:?}", ends[0]);
    }
    let mut c = hovering(arducopter(), 0.0);
    c.step(velocity(1e6, -1e6, 1e3, 1e3), 1000.0);
    c.step(velocity(f64::NAN, 0.0, 0.0, 0.0), 1.0);
    c.step(CopterCommand::Idle, f64::INFINITY);
    let s = c.state;
    assert!(s
        .pos_m
        .iter()
        .chain(s.vel_mps.iter())
        .all(|v| v.is_finite()));
    assert!(s.yaw_rad.is_finite() && s.yaw_rate_radps.is_finite());
}

#[test]
fn arducopter_params_are_refused_by_name() {
    let a = ArduCopterParams {
        jerk_xy_max_mps3: 0.0,
        ..ArduCopterParams::default()
    };
    let err = Copter::landed(
        CopterParams::arducopter(a),
        Vector3::zeros(),
        0.0,
        Contact::Ground,
    )
    .unwrap_err();
    assert!(err.to_string().contains("jerk_xy_max_mps3"), "{err}");
    let a = ArduCopterParams {
        response_delay_xy_s: 5.0,
        ..ArduCopterParams::default()
    };
    let err = CopterParams::arducopter(a).validate().unwrap_err();
    assert!(err.to_string().contains("response_delay_xy_s"), "{err}");
}

// ---- both models -------------------------------------------------------------

#[test]
fn nan_commands_are_ignored() {
    for params in [arducopter(), bebop()] {
        let mut c = hovering(params, 0.0);
        c.step(velocity(0.5, 0.0, 0.0, 0.0), 1.0);
        let before = c.setpoint();
        c.step(velocity(f64::NAN, 0.0, 0.0, 0.0), 1.0);
        c.step(velocity(0.0, 0.0, 0.0, f64::INFINITY), 1.0);
        c.step(
            CopterCommand::Guided(GuidedTarget {
                pos_m: Some(Vector3::new(f64::NAN, 0.0, 0.0)),
                ..GuidedTarget::hold()
            }),
            1.0,
        );
        c.step(
            CopterCommand::Takeoff {
                altitude_m: f64::NAN,
            },
            1.0,
        );
        c.step(CopterCommand::Idle, f64::NAN);
        assert_eq!(c.setpoint(), before);
        let s = c.state;
        assert!(s
            .pos_m
            .iter()
            .chain(s.vel_mps.iter())
            .all(|v| v.is_finite()));
        assert!(s.yaw_rad.is_finite() && s.yaw_rate_radps.is_finite());
        assert!(c.state.vel_mps.x > 0.0);
    }
}

#[test]
fn setpoints_on_the_ground_cancel_a_takeoff() {
    for params in [arducopter(), bebop()] {
        let mut c = Copter::landed(params, Vector3::zeros(), 0.0, Contact::Ground).expect("valid");
        c.arm().expect("on the ground");
        c.step(velocity(0.0, 0.0, 1.0, 0.0), 1.0);
        assert_eq!(c.state.pos_m.z, 0.0);
        c.step(CopterCommand::Takeoff { altitude_m: 2.0 }, 0.0);
        // A setpoint before lift-off (ArduCopter: while spooling up).
        c.step(velocity(1.0, 0.0, 0.0, 0.0), STEP_S);
        c.step(CopterCommand::Idle, 5.0);
        assert_eq!(c.state.pos_m, Vector3::zeros());
        assert_eq!(c.state.landed_state, LandedState::OnGround);
    }
}

#[test]
fn land_descends_to_touchdown_and_detects_on_ground() {
    for params in [arducopter(), bebop()] {
        let mut c = Copter::flying(params, Vector3::new(0.0, 0.0, 1.0), Vector3::zeros(), 0.0)
            .expect("valid");
        c.step(CopterCommand::Land, 0.1);
        assert_eq!(c.state.landed_state, LandedState::Landing);
        for _ in 0..60 {
            c.step(CopterCommand::Idle, 0.1);
        }
        assert_eq!(c.state.contact, Contact::Ground);
        assert_eq!(c.state.pos_m.z, 0.0);
        assert_eq!(c.state.landed_state, LandedState::OnGround);
        assert!(c.state.armed, "no auto-disarm by default");
    }
}

#[test]
fn auto_disarm_after_touchdown_when_configured() {
    for params in [arducopter(), bebop()] {
        let params = CopterParams {
            auto_disarm_s: Some(1.0),
            ..params
        };
        let mut c = Copter::flying(params, Vector3::new(0.0, 0.0, 0.2), Vector3::zeros(), 0.0)
            .expect("valid");
        c.step(CopterCommand::Land, 5.0);
        assert_eq!(c.state.landed_state, LandedState::OnGround);
        assert!(!c.state.armed);
    }
}

#[test]
fn disarmed_in_the_air_it_falls() {
    for params in [arducopter(), bebop()] {
        // GIVEN a hovering copter at 50 m
        let mut c = hovering(params, 0.0);
        // WHEN the motors stop
        c.disarm();
        c.step(CopterCommand::Idle, 1.0);
        // THEN it falls freely, and arming is refused on the way down
        assert!((c.state.pos_m.z - (50.0 - 0.5 * GRAVITY_MPS2)).abs() < 1e-6);
        assert!((c.state.vel_mps.z + GRAVITY_MPS2).abs() < 1e-6);
        assert!(matches!(
            c.arm(),
            Err(CopterRefusal::ArmWhileAirborne { .. })
        ));
        c.step(velocity(0.0, 0.0, 1.0, 0.0), 5.0);
        assert_eq!(c.state.contact, Contact::Ground);
        assert_eq!(c.state.pos_m.z, 0.0);
    }
}

#[test]
fn landed_state_has_mavlink_values() {
    assert_eq!(LandedState::OnGround as u8, 1);
    assert_eq!(LandedState::InAir as u8, 2);
    assert_eq!(LandedState::Takeoff as u8, 3);
    assert_eq!(LandedState::Landing as u8, 4);
}

#[test]
fn the_default_copter_is_the_arducopter_like_one() {
    assert!(matches!(
        CopterParams::default().dynamics,
        CopterDynamics::ArduCopter(a) if a == ArduCopterParams::default()
    ));
    assert!(matches!(
        bebop().dynamics,
        CopterDynamics::Bebop { k } if k == TABLE_1_K
    ));
}

// ---- the thesis Bebop model (Table 1), as before -----------------------------

#[test]
fn bebop_steady_state_speed_equals_the_setpoint_on_each_axis() {
    // Slowest axis: 1/K2 ≈ 5.5 s; 80 s is ~15 time constants.
    for (check, wanted) in [
        [0.5, 0.0, 0.0, 0.0],
        [0.0, -0.4, 0.0, 0.0],
        [0.0, 0.0, 0.3, 0.0],
        [0.0, 0.0, 0.0, 0.7],
    ]
    .into_iter()
    .enumerate()
    {
        let mut c = hovering(bebop(), 0.0);
        let cmd = velocity(wanted[0], wanted[1], wanted[2], wanted[3]);
        for _ in 0..800 {
            c.step(cmd, 0.1);
        }
        let actual = [
            c.state.vel_mps.x,
            c.state.vel_mps.y,
            c.state.vel_mps.z,
            c.state.yaw_rate_radps,
        ];
        for axis in 0..4 {
            assert!(
                (actual[axis] - wanted[axis]).abs() < 1e-4,
                "axis {axis} of test {check}: {} vs {}",
                actual[axis],
                wanted[axis]
            );
        }
    }
}

#[test]
fn bebop_acceleration_never_exceeds_k_odd() {
    // GIVEN a copter at rest at a skewed heading, WHEN asked for far
    // more than it can do on every axis, THEN |u| = 1 bounds the
    // body-frame acceleration by K_odd.
    let yaw_rad = 0.6;
    let mut c = hovering(bebop(), yaw_rad);
    let k = TABLE_1_K;
    let cmd = velocity(100.0, -100.0, 100.0, 0.0);
    let h_s = 0.01;
    let mut last = c.state.vel_mps;
    let mut max_seen = [0.0f64; 3];
    for _ in 0..300 {
        c.step(cmd, h_s);
        let a = (c.state.vel_mps - last) / h_s;
        last = c.state.vel_mps;
        let (sin, cos) = yaw_rad.sin_cos();
        let a_body = [cos * a.x + sin * a.y, -sin * a.x + cos * a.y, a.z];
        for axis in 0..3 {
            max_seen[axis] = max_seen[axis].max(a_body[axis].abs());
        }
    }
    assert!(
        max_seen[0] <= k[0] + 1e-9 && max_seen[0] > 0.9 * k[0],
        "{max_seen:?}"
    );
    assert!(
        max_seen[1] <= k[2] + 1e-9 && max_seen[1] > 0.9 * k[2],
        "{max_seen:?}"
    );
    assert!(
        max_seen[2] <= k[4] + 1e-9 && max_seen[2] > 0.5 * k[4],
        "{max_seen:?}"
    );
    // And the speed saturates at K_odd/K_even.
    for _ in 0..800 {
        c.step(cmd, 0.1);
    }
    assert!((c.state.vel_mps.z - k[4] / k[5]).abs() < 1e-6);
    let mut y = hovering(bebop(), 0.0);
    let mut last_rate = 0.0;
    for _ in 0..100 {
        y.step(velocity(0.0, 0.0, 0.0, 50.0), h_s);
        assert!((y.state.yaw_rate_radps - last_rate) / h_s <= k[6] + 1e-9);
        last_rate = y.state.yaw_rate_radps;
    }
}

#[test]
fn bebop_world_setpoint_gives_the_same_world_velocity_at_any_heading() {
    let cmd = velocity(0.3, 0.4, -0.1, 0.0);
    let mut finals = Vec::new();
    for yaw_rad in [0.0, 1.0, -2.5, std::f64::consts::PI] {
        let mut c = hovering(bebop(), yaw_rad);
        for _ in 0..800 {
            c.step(cmd, 0.1);
        }
        assert!((c.state.yaw_rad - wrap_angle_rad(yaw_rad)).abs() < 1e-12);
        finals.push(c.state.vel_mps);
    }
    for v in &finals {
        assert!((v - Vector3::new(0.3, 0.4, -0.1)).norm() < 1e-4, "{v:?}");
    }
}

#[test]
fn bebop_takeoff_climbs_to_the_target_and_reports_in_air() {
    // GIVEN an armed copter on the ground
    let mut c = Copter::landed(bebop(), Vector3::new(1.0, 2.0, 0.0), 0.0, Contact::Ground)
        .expect("default params");
    assert!(c.check_takeoff(1.0).is_err(), "disarmed");
    c.arm().expect("on the ground");
    // WHEN a velocity setpoint arrives first, THEN it stays down
    c.step(velocity(0.0, 0.0, 1.0, 0.0), 1.0);
    assert_eq!(c.state.pos_m.z, 0.0);
    assert_eq!(c.state.landed_state, LandedState::OnGround);
    // WHEN it is told to take off to 2 m
    c.step(CopterCommand::Takeoff { altitude_m: 2.0 }, 0.1);
    assert_eq!(c.state.landed_state, LandedState::Takeoff);
    assert_eq!(c.state.contact, Contact::Airborne);
    let mut steps = 0;
    while c.state.landed_state == LandedState::Takeoff && steps < 200 {
        c.step(CopterCommand::Idle, 0.1);
        steps += 1;
    }
    // THEN it is IN_AIR within 5 cm of 2 m, having gone straight up
    assert_eq!(c.state.landed_state, LandedState::InAir);
    assert!(c.state.pos_m.z >= 1.95, "z {}", c.state.pos_m.z);
    assert!((c.state.pos_m.xy() - Vector2::new(1.0, 2.0)).norm() < 1e-9);
    assert!(c.check_takeoff(1.0).is_err(), "already flying");
}

#[test]
fn bebop_position_targets_become_capped_velocity_setpoints() {
    let mut c = hovering(bebop(), 0.0);
    let goal = c.state.pos_m + Vector3::new(30.0, 0.0, 0.0);
    c.step(
        CopterCommand::Guided(GuidedTarget {
            pos_m: Some(goal),
            ..GuidedTarget::hold()
        }),
        0.0,
    );
    for _ in 0..300 {
        c.step(CopterCommand::Idle, 0.1);
    }
    // 2 m/s cap; and ~15 time constants (1/K2) later it is there.
    assert!(c.state.vel_mps.norm() <= BEBOP_POSITION_MAX_SPEED_MPS + 1e-9);
    for _ in 0..1200 {
        c.step(CopterCommand::Idle, 0.1);
    }
    assert!((c.state.pos_m - goal).norm() < 0.05, "{:?}", c.state.pos_m);
}

#[test]
fn bebop_params_are_refused_by_name() {
    let mut k = TABLE_1_K;
    k[5] = 0.0;
    let err = Copter::landed(
        CopterParams::bebop(k),
        Vector3::zeros(),
        0.0,
        Contact::Ground,
    )
    .unwrap_err();
    assert!(err.to_string().contains("K6"), "{err}");
}
