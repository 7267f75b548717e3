//! Sans-IO vehicle physics: the ground truth that tandem is tested against.
//!
//! In: commands (rover speed / turn rate, copter velocity setpoints, take-off,
//! land, arm / disarm) and a time step `dt_s`. Out: the new vehicle states and
//! the events of the step (touchdowns, lift-offs, collisions). Nothing here
//! reads a clock, opens a socket or knows MAVLink: time is passed in, and the
//! MAVLink stand-in converts this module's world ENU frame (x east, y north,
//! z up, yaw counter-clockwise from east, radians) to NED at its boundary.
//!
//! # Layout
//! - [`rover`]: unicycle with speed / turn-rate lag, acceleration limits and
//!   the thesis control point (eq. 2.4).
//! - [`copter`]: an ArduCopter 4.7-like GUIDED autopilot and airframe
//!   (default) or the thesis Bebop 2 model (2.8)–(2.11), with ArduCopter's
//!   take-off / land / landed-state machine.
//! - [`response`]: step-response and figure-eight tracking figures of a
//!   copter, computed as the firmware measurement computes them.
//! - [`shaping`]: ArduPilot's jerk- and acceleration-limited input shaping
//!   (`sqrt_controller`, `shape_vel_accel`, `shape_pos_vel_accel`).
//! - [`world`]: the two vehicles, the landing platform that rides on the
//!   rover, obstacles, contact resolution and the rover's obstacle sensor.
//! - [`motion`]: where a moving obstacle is at a mission time (line, loop,
//!   seeded walk).
//! - [`noise`]: seeded Gaussian measurement noise.
//! - [`battery`]: the copter's flight battery (current growing with
//!   thrust^1.5, charge and energy drawn, voltage, charge left).
//! - [`gps`]: seeded GPS error of a vehicle's position estimate (bias,
//!   random walk, white noise; RTK and standalone presets).
//!
//! Known limitations: the rover has no battery; everything is planar for
//! the rover, the copter is a
//! point for contact, and bodies pass through each other (collisions are
//! measured and reported, not resolved).

pub mod rover;

pub use rover::{Rover, RoverCommand, RoverParams, RoverState};
pub mod noise;
pub use noise::{Noise, NoiseModel};
pub mod gps;
pub use gps::{GpsError, GpsErrorModel};
pub mod battery;
pub use battery::{Battery, BatteryParams};
pub mod copter;
pub use copter::{
    ArduCopterParams, Contact, Copter, CopterCommand, CopterDynamics, CopterParams, CopterRefusal,
    CopterState, GuidedTarget, LandedState, YawTarget,
};
pub mod motion;
pub use motion::{obstacle_seed, Motion, MotionKind, Track, WalkArea};
pub mod response;
pub mod shaping;
pub mod world;
pub use world::{
    Collision, CopterStart, LiftOff, Obstacle, ObstacleNow, ObstacleReading, Platform, SensorNoise,
    StepEvents, Touchdown, Truth, World, WorldConfig,
};

use std::f64::consts::PI;

/// Longest integration sub-step: a 100 ms control period is integrated in
/// ten pieces so the lags (τ down to 0.1 s) stay accurate.
pub const MAX_SUBSTEP_S: f64 = 0.01;

/// Bad parameters handed to a physics constructor.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PhysicsError {
    #[error("physics parameter `{name}` is {value}; give a finite number")]
    NotFinite { name: &'static str, value: f64 },
    #[error("physics parameter `{name}` is {value}; it must be greater than zero")]
    NotPositive { name: &'static str, value: f64 },
    #[error("physics parameter `{name}` is {value}; it must not be negative")]
    Negative { name: &'static str, value: f64 },
    #[error("physics parameter `{name}` is {value}; it must be below {max}")]
    TooLarge {
        name: &'static str,
        value: f64,
        max: f64,
    },
    #[error("physics parameter `{name}`: {why}")]
    Inconsistent {
        name: &'static str,
        why: &'static str,
    },
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, PhysicsError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PhysicsError::NotFinite { name, value })
    }
}

/// Checks that `value` is finite and > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, PhysicsError> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(PhysicsError::NotPositive { name, value })
    }
}

/// Checks that `value` is finite and ≥ 0.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, PhysicsError> {
    finite(name, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(PhysicsError::Negative { name, value })
    }
}

/// A command value that is not finite is read as 0: a simulator must never
/// go NaN because a caller sent garbage.
pub(crate) fn finite_or_zero(value: f64) -> f64 {
    if value.is_finite() {
        value
    } else {
        0.0
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle_rad(angle_rad: f64) -> f64 {
    if !angle_rad.is_finite() {
        return angle_rad;
    }
    let wrapped = (angle_rad + PI).rem_euclid(2.0 * PI) - PI;
    // rem_euclid maps +π to −π; the interval is closed at +π.
    if wrapped <= -PI {
        wrapped + 2.0 * PI
    } else {
        wrapped
    }
}

/// Splits `dt_s` into equal sub-steps of at most [`MAX_SUBSTEP_S`]. A
/// non-finite or non-positive `dt_s` gives no sub-steps (the step is a no-op).
pub(crate) fn substeps(dt_s: f64) -> (usize, f64) {
    if !dt_s.is_finite() || dt_s <= 0.0 {
        return (0, 0.0);
    }
    // Tolerance so that 0.1 s is 10 steps, not 11 because of rounding.
    let n = ((dt_s / MAX_SUBSTEP_S) - 1e-9).ceil().max(1.0);
    // Float to usize saturates; dt_s is finite so n is too.
    let n = n as usize;
    (n, dt_s / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_stays_in_half_open_interval() {
        assert_eq!(wrap_angle_rad(PI), PI);
        assert_eq!(wrap_angle_rad(-PI), PI);
        assert!((wrap_angle_rad(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle_rad(-7.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert_eq!(wrap_angle_rad(0.25), 0.25);
    }

    #[test]
    fn substeps_split_a_control_period_into_ten() {
        assert_eq!(substeps(0.1).0, 10);
        assert_eq!(substeps(0.005), (1, 0.005));
        assert_eq!(substeps(0.025).0, 3);
        assert_eq!(substeps(f64::NAN).0, 0);
        assert_eq!(substeps(-1.0).0, 0);
    }

    #[test]
    fn validators_name_the_parameter() {
        let err = positive("max_speed_mps", 0.0).unwrap_err();
        assert!(err.to_string().contains("max_speed_mps"));
        assert!(non_negative("tau", -1.0).is_err());
        assert!(finite("k", f64::INFINITY).is_err());
        assert_eq!(finite_or_zero(f64::NAN), 0.0);
    }
}
