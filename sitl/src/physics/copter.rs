//! The multicopter: an ArduCopter 4.7-like GUIDED autopilot (the default)
//! or the thesis Bebop 2 model (2.8)–(2.11), with ArduCopter's arm /
//! take-off / land / landed-state machine.
//!
//! In: a [`CopterCommand`] (a GUIDED target — velocity, position + velocity
//! (+ acceleration), a yaw rate or heading —, a setpoint timeout, take-off,
//! land, or nothing new), `arm()` / `disarm()`, and `dt_s`.
//! Out: the [`CopterState`] (world ENU position / velocity, yaw, yaw rate,
//! armed, MAVLink-style landed state, what it touches).
//!
//! # ArduCopter-like dynamics ([`CopterDynamics::ArduCopter`], default)
//! As the firmware's GUIDED mode does (`ArduCopter/mode_guided.cpp`,
//! `AC_PosControl`, `AP_Math/control.cpp`, see [`super::shaping`]):
//! 1. the latched target is dead-reckoned between messages (its position
//!    moves on with its velocity, its velocity with its acceleration);
//! 2. a kinematic path (position, velocity, acceleration) is shaped towards
//!    it with WPNAV_ACCEL / PSC_JERK_XY horizontally and WPNAV_ACCEL_Z /
//!    PSC_JERK_Z vertically (velocity targets: `shape_vel_accel`; position
//!    targets: `shape_pos_vel_accel`, corrections up to WPNAV_SPEED,
//!    WPNAV_SPEED_UP / _DN);
//! 3. the position controller follows the path: velocity = path velocity +
//!    PSC_POSXY_P · position error, acceleration = path acceleration +
//!    PSC_VELXY_P / _I on the velocity error, at most g·tan(ANGLE_MAX);
//! 4. the airframe reaches that acceleration through a first-order lag,
//!    after a response delay (both measured on the firmware, per axis);
//! 5. yaw: the attitude target's rate is shaped with ATC_INPUT_TC and
//!    ATC_ACCEL_Y_MAX, at most ATC_SLEW_YAW; heading targets go through a
//!    square root on the heading error; the airframe follows the attitude
//!    target with ATC_ANG_YAW_P on the heading error through a rate lag.
//!    With neither a yaw nor a yaw rate it faces its travel once the path is
//!    faster than 5 % of WPNAV_SPEED (WP_YAW_BEHAVIOR 2).
//!
//! Take-off waits for the motors to spool up (ON_GROUND), then climbs as a
//! shaped altitude target at WPNAV_SPEED_UP (TAKEOFF), IN_AIR on arrival;
//! LAND descends at LAND_SPEED (WPNAV_SPEED_DN above LAND_ALT_LOW); the land
//! detector says ON_GROUND after `land_detect_s` of contact without climb.
//! Every default is a named constant below, with its ArduPilot parameter or
//! the measurement it comes from (`sitl/FIRMWARE.md`).
//!
//! # Bebop model ([`CopterDynamics::Bebop`], thesis Table 1)
//! Read as DESIGN.md §1 says: per body axis the normalised command is
//! u = v_sp_body·K_even/K_odd clamped to [−1, 1], and the body-frame
//! acceleration is K_odd·u − K_even·v_body; the body-to-world rotation by ψ
//! is K_b of (2.11). z uses K5, K6 and the yaw rate K7, K8. Position targets
//! become a velocity setpoint (P, capped) and headings a rate (P), as the
//! earlier stand-in did. [`CopterParams::bebop`] keeps the take-off / land
//! figures that came with it.
//!
//! Disarmed, the copter has no lift and falls ballistically. Alone,
//! [`Copter::step`] flies over flat ground at z = 0; the
//! [`super::world::World`] uses the same pieces to add the rover's platform.
//!
//! Its [`Copter::thrust_ratio`] drives the flight battery ([`super::battery`]),
//! which is the vehicle stand-in's to step.
//!
//! Known limitations: no wind, drag or attitude (the airframe is a
//! point whose acceleration lags the command; tilt is not modelled, so the
//! lean-angle limit is a limit on the horizontal acceleration); the
//! vertical velocity loop is one effective gain fitted to the firmware
//! (its throttle PID is not modelled); acceleration-only targets are not
//! handled here (the MAVLink stand-in stops the copter); within one ≤ 10 ms
//! sub-step the Bebop's body-to-world rotation is frozen; the copter is a
//! point for contact and sticks to a surface until it climbs away.

use std::collections::VecDeque;

use nalgebra::{Vector2, Vector3};

use super::shaping::{
    limit_length, shape_pos_vel_accel, shape_pos_vel_accel_2d, shape_vel_accel, shape_vel_accel_2d,
    sqrt_controller, sqrt_controller_2d,
};
use super::{finite, non_negative, positive, substeps, wrap_angle_rad, PhysicsError};

/// Standard gravity, m/s²: what a disarmed copter falls with.
pub const GRAVITY_MPS2: f64 = 9.80665;

/// A take-off ends (IN_AIR) once the copter is this close to its target
/// height, m (measured: IN_AIR came at 9.98 m of 10 m and 5.00 m of 5 m).
pub const TAKEOFF_DONE_TOLERANCE_M: f64 = 0.05;

/// Thesis Table 1: K1..K8 identified for a Bebop 2.
pub const TABLE_1_K: [f64; 8] = [
    0.8417, 0.18227, 0.8354, 0.17095, 3.966, 4.001, 9.8524, 4.7295,
];

// ---- ArduCopter parameters: name, default (read back from the firmware) ----

/// WPNAV_SPEED 1000 cm/s: fastest horizontal position correction and the
/// speed a position target is flown at.
pub const WPNAV_SPEED_MPS: f64 = 10.0;
/// WPNAV_SPEED_UP 250 cm/s: fastest climb to a position target and of a
/// take-off.
pub const WPNAV_SPEED_UP_MPS: f64 = 2.5;
/// WPNAV_SPEED_DN 150 cm/s: fastest descent to a position target (and of
/// LAND above LAND_ALT_LOW).
pub const WPNAV_SPEED_DN_MPS: f64 = 1.5;
/// WPNAV_ACCEL 250 cm/s²: horizontal acceleration of the shaped path.
pub const WPNAV_ACCEL_MPS2: f64 = 2.5;
/// WPNAV_ACCEL_Z 100 cm/s²: vertical acceleration of the shaped path.
pub const WPNAV_ACCEL_Z_MPS2: f64 = 1.0;
/// PSC_JERK_XY 5 m/s³.
pub const PSC_JERK_XY_MPS3: f64 = 5.0;
/// PSC_JERK_Z 5 m/s³.
pub const PSC_JERK_Z_MPS3: f64 = 5.0;
/// PSC_POSXY_P 1.
pub const PSC_POSXY_P_PER_S: f64 = 1.0;
/// PSC_VELXY_P 2.
pub const PSC_VELXY_P_PER_S: f64 = 2.0;
/// PSC_VELXY_I 1.
pub const PSC_VELXY_I_PER_S2: f64 = 1.0;
/// PSC_VELXY_IMAX 1000 cm/s² (source default, POSCONTROL_VEL_XY_IMAX).
pub const PSC_VELXY_IMAX_MPS2: f64 = 10.0;
/// PSC_POSZ_P 1.
pub const PSC_POSZ_P_PER_S: f64 = 1.0;
/// ANGLE_MAX 3000 cdeg: the horizontal acceleration is at most g·tan(30°).
pub const ANGLE_MAX_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;
/// ATC_INPUT_TC 0.15 s: time constant of the attitude target's shaping.
pub const ATC_INPUT_TC_S: f64 = 0.15;
/// ATC_ACCEL_Y_MAX 27000 cdeg/s².
pub const ATC_ACCEL_Y_MAX_RADPS2: f64 = 270.0 * std::f64::consts::PI / 180.0;
/// ATC_SLEW_YAW 6000 cdeg/s: fastest commanded yaw rate (a 2 rad/s rate
/// target gave 1.05 rad/s on the firmware).
pub const ATC_SLEW_YAW_RADPS: f64 = 60.0 * std::f64::consts::PI / 180.0;
/// ATC_ANG_YAW_P 4.5.
pub const ATC_ANG_YAW_P_PER_S: f64 = 4.5;
/// LAND_SPEED 50 cm/s (measured descent 0.498 m/s).
pub const LAND_SPEED_MPS: f64 = 0.5;
/// LAND_ALT_LOW 1000 cm: LAND descends at WPNAV_SPEED_DN above it.
pub const LAND_ALT_LOW_M: f64 = 10.0;
/// Face the travel only above 5 % of WPNAV_SPEED (AC_PosControl's
/// `calculate_yaw_and_rate_yaw`).
pub const FACE_TRAVEL_MIN_SPEED_MPS: f64 = 0.05 * WPNAV_SPEED_MPS;

// ---- Fitted to the firmware's responses (sitl/FIRMWARE.md) ----------------

/// Horizontal response delay, s: vx steps start to move 0.07–0.1 s after
/// the setpoint; with the lag below it gives 63 % in 0.64 / 0.73 / 0.87 s
/// for 0.5 / 1 / 2 m/s (firmware 0.63 / 0.73 / 0.86 s).
pub const MEASURED_RESPONSE_DELAY_XY_S: f64 = 0.07;
/// Lag of the airframe's horizontal acceleration behind the command, s.
pub const MEASURED_ACCEL_LAG_XY_S: f64 = 0.06;
/// Vertical response delay, s (vz steps).
pub const MEASURED_RESPONSE_DELAY_Z_S: f64 = 0.03;
/// Lag of the vertical acceleration, s: with the gain below it gives the
/// firmware's 10 % overshoot of a 0.5 m/s climb or descent step.
pub const MEASURED_ACCEL_LAG_Z_S: f64 = 0.1;
/// Effective vertical velocity gain, 1/s (PSC_VELZ_P is 5, but the
/// firmware's throttle loop between makes the whole answer this slow).
pub const MEASURED_VEL_Z_GAIN_PER_S: f64 = 1.5;
/// Yaw response delay, s (1 rad/s yaw-rate step).
pub const MEASURED_YAW_DELAY_S: f64 = 0.06;
/// Lag of the airframe's yaw rate behind the attitude controller, s: 63 %
/// of a 1 rad/s step in 0.34 s with 20 % overshoot (firmware 0.35 s, 17 %).
pub const MEASURED_YAW_RATE_LAG_S: f64 = 0.2;
/// From MAV_CMD_NAV_TAKEOFF to leaving ON_GROUND, s: MOT_SPOOL_TIME 0.5 s
/// and TKOFF_SLEW_TIME 2 s of throttle ramp; the firmware said TAKEOFF
/// 2.3 s after the ack and left the ground 0.4 s later.
pub const MEASURED_TAKEOFF_SPOOL_S: f64 = 2.3;
/// Contact before the land detector says ON_GROUND, s (1.5–1.6 s after
/// touchdown, in GUIDED and in LAND).
pub const MEASURED_LAND_DETECT_S: f64 = 1.6;
/// From ON_GROUND to disarmed when a disarm is due, s (LAND disarmed 0.5 s
/// after ON_GROUND; GUIDED 10.5 s after, DISARM_DELAY being 10 s): the
/// motors spool down first (MOT_SPOOL_TIME 0.5 s).
pub const MEASURED_SPOOL_DOWN_S: f64 = 0.5;

// ---- The earlier, Bebop-era stand-in (kept with the Bebop model) ---------

/// Climb rate of a Bebop take-off, m/s.
pub const BEBOP_TAKEOFF_CLIMB_MPS: f64 = 0.8;
/// Descent rate of a Bebop LAND, m/s.
pub const BEBOP_LAND_DESCENT_MPS: f64 = 0.4;
/// Bebop land detector, s.
pub const BEBOP_LAND_DETECT_S: f64 = 0.4;
/// P gain turning a position error into a Bebop velocity setpoint, 1/s.
pub const BEBOP_POSITION_GAIN_PER_S: f64 = 1.0;
/// Caps of that setpoint, m/s.
pub const BEBOP_POSITION_MAX_SPEED_MPS: f64 = 2.0;
pub const BEBOP_POSITION_MAX_CLIMB_MPS: f64 = 1.0;
/// P gain turning a heading error into a Bebop yaw rate, 1/s.
pub const BEBOP_YAW_GAIN_PER_S: f64 = 2.0;
/// Below this commanded speed "face the travel" holds the Bebop's yaw, m/s.
pub const BEBOP_FACE_TRAVEL_MIN_SPEED_MPS: f64 = 0.2;
/// Radius of the copter's body, m.
pub const DEFAULT_BODY_RADIUS_M: f64 = 0.2;

/// The ArduCopter-like autopilot and airframe. Defaults: the firmware's
/// parameters and the fitted response (see the constants).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArduCopterParams {
    /// WPNAV_SPEED: position corrections and position targets, m/s.
    pub speed_xy_max_mps: f64,
    /// WPNAV_SPEED_UP, m/s.
    pub speed_up_max_mps: f64,
    /// WPNAV_SPEED_DN, m/s.
    pub speed_down_max_mps: f64,
    /// WPNAV_ACCEL, m/s².
    pub accel_xy_max_mps2: f64,
    /// WPNAV_ACCEL_Z, m/s².
    pub accel_z_max_mps2: f64,
    /// PSC_JERK_XY, m/s³.
    pub jerk_xy_max_mps3: f64,
    /// PSC_JERK_Z, m/s³.
    pub jerk_z_max_mps3: f64,
    /// PSC_POSXY_P, (m/s)/m.
    pub pos_xy_gain_per_s: f64,
    /// PSC_VELXY_P, (m/s²)/(m/s).
    pub vel_xy_gain_per_s: f64,
    /// PSC_VELXY_I, (m/s²)/m.
    pub vel_xy_integral_gain_per_s2: f64,
    /// PSC_VELXY_IMAX, m/s².
    pub vel_xy_integral_max_mps2: f64,
    /// ANGLE_MAX: horizontal acceleration ≤ g·tan(this), rad, in (0, π/2).
    pub lean_angle_max_rad: f64,
    /// PSC_POSZ_P, (m/s)/m.
    pub pos_z_gain_per_s: f64,
    /// Effective vertical velocity gain, (m/s²)/(m/s) (fitted).
    pub vel_z_gain_per_s: f64,
    /// Horizontal response delay, s (fitted).
    pub response_delay_xy_s: f64,
    /// Horizontal acceleration lag, s (fitted; 0 = none).
    pub accel_lag_xy_s: f64,
    /// Vertical response delay, s (fitted).
    pub response_delay_z_s: f64,
    /// Vertical acceleration lag, s (fitted; 0 = none).
    pub accel_lag_z_s: f64,
    /// ATC_INPUT_TC, s.
    pub yaw_input_tc_s: f64,
    /// ATC_ACCEL_Y_MAX, rad/s².
    pub yaw_accel_max_radps2: f64,
    /// ATC_SLEW_YAW, rad/s.
    pub yaw_rate_max_radps: f64,
    /// ATC_ANG_YAW_P, (rad/s)/rad.
    pub yaw_angle_gain_per_s: f64,
    /// Yaw response delay, s (fitted).
    pub yaw_response_delay_s: f64,
    /// Lag of the yaw rate, s (fitted; 0 = none).
    pub yaw_rate_lag_s: f64,
    /// Face the travel above this path speed, m/s (5 % of WPNAV_SPEED).
    pub face_travel_min_speed_mps: f64,
    /// LAND_ALT_LOW, m.
    pub land_alt_low_m: f64,
}

impl Default for ArduCopterParams {
    fn default() -> Self {
        Self {
            speed_xy_max_mps: WPNAV_SPEED_MPS,
            speed_up_max_mps: WPNAV_SPEED_UP_MPS,
            speed_down_max_mps: WPNAV_SPEED_DN_MPS,
            accel_xy_max_mps2: WPNAV_ACCEL_MPS2,
            accel_z_max_mps2: WPNAV_ACCEL_Z_MPS2,
            jerk_xy_max_mps3: PSC_JERK_XY_MPS3,
            jerk_z_max_mps3: PSC_JERK_Z_MPS3,
            pos_xy_gain_per_s: PSC_POSXY_P_PER_S,
            vel_xy_gain_per_s: PSC_VELXY_P_PER_S,
            vel_xy_integral_gain_per_s2: PSC_VELXY_I_PER_S2,
            vel_xy_integral_max_mps2: PSC_VELXY_IMAX_MPS2,
            lean_angle_max_rad: ANGLE_MAX_RAD,
            pos_z_gain_per_s: PSC_POSZ_P_PER_S,
            vel_z_gain_per_s: MEASURED_VEL_Z_GAIN_PER_S,
            response_delay_xy_s: MEASURED_RESPONSE_DELAY_XY_S,
            accel_lag_xy_s: MEASURED_ACCEL_LAG_XY_S,
            response_delay_z_s: MEASURED_RESPONSE_DELAY_Z_S,
            accel_lag_z_s: MEASURED_ACCEL_LAG_Z_S,
            yaw_input_tc_s: ATC_INPUT_TC_S,
            yaw_accel_max_radps2: ATC_ACCEL_Y_MAX_RADPS2,
            yaw_rate_max_radps: ATC_SLEW_YAW_RADPS,
            yaw_angle_gain_per_s: ATC_ANG_YAW_P_PER_S,
            yaw_response_delay_s: MEASURED_YAW_DELAY_S,
            yaw_rate_lag_s: MEASURED_YAW_RATE_LAG_S,
            face_travel_min_speed_mps: FACE_TRAVEL_MIN_SPEED_MPS,
            land_alt_low_m: LAND_ALT_LOW_M,
        }
    }
}

/// Longest response delay accepted, s: the input history is kept this long.
pub const MAX_RESPONSE_DELAY_S: f64 = 1.0;

impl ArduCopterParams {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        for (name, v) in [
            ("copter.arducopter.speed_xy_max_mps", self.speed_xy_max_mps),
            ("copter.arducopter.speed_up_max_mps", self.speed_up_max_mps),
            (
                "copter.arducopter.speed_down_max_mps",
                self.speed_down_max_mps,
            ),
            (
                "copter.arducopter.accel_xy_max_mps2",
                self.accel_xy_max_mps2,
            ),
            ("copter.arducopter.accel_z_max_mps2", self.accel_z_max_mps2),
            ("copter.arducopter.jerk_xy_max_mps3", self.jerk_xy_max_mps3),
            ("copter.arducopter.jerk_z_max_mps3", self.jerk_z_max_mps3),
            (
                "copter.arducopter.pos_xy_gain_per_s",
                self.pos_xy_gain_per_s,
            ),
            (
                "copter.arducopter.vel_xy_gain_per_s",
                self.vel_xy_gain_per_s,
            ),
            (
                "copter.arducopter.lean_angle_max_rad",
                self.lean_angle_max_rad,
            ),
            ("copter.arducopter.pos_z_gain_per_s", self.pos_z_gain_per_s),
            ("copter.arducopter.vel_z_gain_per_s", self.vel_z_gain_per_s),
            (
                "copter.arducopter.yaw_accel_max_radps2",
                self.yaw_accel_max_radps2,
            ),
            (
                "copter.arducopter.yaw_rate_max_radps",
                self.yaw_rate_max_radps,
            ),
            (
                "copter.arducopter.yaw_angle_gain_per_s",
                self.yaw_angle_gain_per_s,
            ),
        ] {
            positive(name, v)?;
        }
        for (name, v) in [
            (
                "copter.arducopter.vel_xy_integral_gain_per_s2",
                self.vel_xy_integral_gain_per_s2,
            ),
            (
                "copter.arducopter.vel_xy_integral_max_mps2",
                self.vel_xy_integral_max_mps2,
            ),
            ("copter.arducopter.accel_lag_xy_s", self.accel_lag_xy_s),
            ("copter.arducopter.accel_lag_z_s", self.accel_lag_z_s),
            ("copter.arducopter.yaw_input_tc_s", self.yaw_input_tc_s),
            ("copter.arducopter.yaw_rate_lag_s", self.yaw_rate_lag_s),
            (
                "copter.arducopter.face_travel_min_speed_mps",
                self.face_travel_min_speed_mps,
            ),
            ("copter.arducopter.land_alt_low_m", self.land_alt_low_m),
        ] {
            non_negative(name, v)?;
        }
        for (name, v) in [
            (
                "copter.arducopter.response_delay_xy_s",
                self.response_delay_xy_s,
            ),
            (
                "copter.arducopter.response_delay_z_s",
                self.response_delay_z_s,
            ),
            (
                "copter.arducopter.yaw_response_delay_s",
                self.yaw_response_delay_s,
            ),
        ] {
            non_negative(name, v)?;
            if v > MAX_RESPONSE_DELAY_S {
                return Err(PhysicsError::TooLarge {
                    name,
                    value: v,
                    max: MAX_RESPONSE_DELAY_S,
                });
            }
        }
        if self.lean_angle_max_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(PhysicsError::TooLarge {
                name: "copter.arducopter.lean_angle_max_rad",
                value: self.lean_angle_max_rad,
                max: std::f64::consts::FRAC_PI_2,
            });
        }
        Ok(())
    }

    fn max_delay_s(&self) -> f64 {
        self.response_delay_xy_s
            .max(self.response_delay_z_s)
            .max(self.yaw_response_delay_s)
    }
}

/// How the copter answers its autopilot's targets.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CopterDynamics {
    /// ArduCopter 4.7 GUIDED: shaped, jerk- and acceleration-limited.
    #[serde(rename = "arducopter")]
    ArduCopter(ArduCopterParams),
    /// The thesis model (2.8): K1..K8, (K1, K2) body x, (K3, K4) body y,
    /// (K5, K6) z, (K7, K8) yaw; all > 0.
    Bebop { k: [f64; 8] },
}

impl Default for CopterDynamics {
    fn default() -> Self {
        Self::ArduCopter(ArduCopterParams::default())
    }
}

/// Copter model and autopilot parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CopterParams {
    pub dynamics: CopterDynamics,
    /// Climb rate of a take-off, m/s (ArduCopter: its limit, WPNAV_SPEED_UP;
    /// the climb is shaped with WPNAV_ACCEL_Z and PSC_JERK_Z).
    pub takeoff_climb_mps: f64,
    /// From the take-off command to leaving ON_GROUND (motor spool-up), s.
    pub takeoff_spool_s: f64,
    /// Descent rate of a LAND, m/s (LAND_SPEED).
    pub land_descent_mps: f64,
    /// Continuous contact with no climb demand before the landed state
    /// becomes ON_GROUND, s.
    pub land_detect_s: f64,
    /// From ON_GROUND to disarmed when the MAVLink stand-in disarms (LAND,
    /// or after DISARM_DELAY), s.
    pub spool_down_s: f64,
    /// Radius of the copter's body, m.
    pub body_radius_m: f64,
    /// Disarm after this long ON_GROUND, s; `None` = never (the MAVLink
    /// stand-in does ArduCopter's DISARM_DELAY itself).
    pub auto_disarm_s: Option<f64>,
}

impl Default for CopterParams {
    /// The ArduCopter-like copter, as measured on the firmware.
    fn default() -> Self {
        Self::arducopter(ArduCopterParams::default())
    }
}

const K_NAMES: [&str; 8] = [
    "copter.k[0] (K1)",
    "copter.k[1] (K2)",
    "copter.k[2] (K3)",
    "copter.k[3] (K4)",
    "copter.k[4] (K5)",
    "copter.k[5] (K6)",
    "copter.k[6] (K7)",
    "copter.k[7] (K8)",
];

impl CopterParams {
    /// The ArduCopter-like copter with `params` and the measured take-off and
    /// landing figures.
    pub fn arducopter(params: ArduCopterParams) -> Self {
        Self {
            dynamics: CopterDynamics::ArduCopter(params),
            takeoff_climb_mps: WPNAV_SPEED_UP_MPS,
            takeoff_spool_s: MEASURED_TAKEOFF_SPOOL_S,
            land_descent_mps: LAND_SPEED_MPS,
            land_detect_s: MEASURED_LAND_DETECT_S,
            spool_down_s: MEASURED_SPOOL_DOWN_S,
            body_radius_m: DEFAULT_BODY_RADIUS_M,
            auto_disarm_s: None,
        }
    }

    /// The thesis Bebop 2 model with `k` (Table 1: [`TABLE_1_K`]) and the
    /// take-off / landing figures the stand-in had with it (climb 0.8 m/s,
    /// land 0.4 m/s, land detector 0.4 s, no spool-up or spool-down).
    pub fn bebop(k: [f64; 8]) -> Self {
        Self {
            dynamics: CopterDynamics::Bebop { k },
            takeoff_climb_mps: BEBOP_TAKEOFF_CLIMB_MPS,
            takeoff_spool_s: 0.0,
            land_descent_mps: BEBOP_LAND_DESCENT_MPS,
            land_detect_s: BEBOP_LAND_DETECT_S,
            spool_down_s: 0.0,
            body_radius_m: DEFAULT_BODY_RADIUS_M,
            auto_disarm_s: None,
        }
    }

    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        match &self.dynamics {
            CopterDynamics::ArduCopter(a) => a.validate()?,
            CopterDynamics::Bebop { k } => {
                for (name, k) in K_NAMES.iter().zip(k) {
                    positive(name, *k)?;
                }
            }
        }
        positive("copter.takeoff_climb_mps", self.takeoff_climb_mps)?;
        non_negative("copter.takeoff_spool_s", self.takeoff_spool_s)?;
        positive("copter.land_descent_mps", self.land_descent_mps)?;
        non_negative("copter.land_detect_s", self.land_detect_s)?;
        non_negative("copter.spool_down_s", self.spool_down_s)?;
        non_negative("copter.body_radius_m", self.body_radius_m)?;
        if let Some(t) = self.auto_disarm_s {
            non_negative("copter.auto_disarm_s", t)?;
        }
        Ok(())
    }
}

/// Steady-state rate per unit command of the Bebop model on each axis
/// (x, y, z, yaw): K_odd / K_even. A setpoint beyond this saturates |u| = 1.
pub fn bebop_max_rates(k: &[f64; 8]) -> [f64; 4] {
    [k[0] / k[1], k[2] / k[3], k[4] / k[5], k[6] / k[7]]
}

/// MAVLink MAV_LANDED_STATE; the discriminants are the MAVLink values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum LandedState {
    OnGround = 1,
    InAir = 2,
    Takeoff = 3,
    Landing = 4,
}

/// What the copter touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Contact {
    Airborne,
    Ground,
    /// The landing platform on the rover: the copter is carried.
    Platform,
}

/// Copter state in the world ENU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopterState {
    pub pos_m: Vector3<f64>,
    pub vel_mps: Vector3<f64>,
    /// Heading, counter-clockwise from east, in (−π, π].
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
    pub armed: bool,
    pub landed_state: LandedState,
    pub contact: Contact,
}

/// How GUIDED controls the heading (world ENU, counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawTarget {
    /// Turn at this rate, rad/s.
    Rate(f64),
    /// Turn to this heading, rad; the heading itself moves on at
    /// `rate_radps` (ArduCopter's yaw angle + yaw rate target).
    Angle { yaw_rad: f64, rate_radps: f64 },
    /// Face the direction of travel (no yaw, no yaw rate given).
    FaceTravel,
}

/// A GUIDED target in the world ENU frame, as the firmware keeps it: it is
/// dead-reckoned from the moment it is latched (the position moves on with
/// the velocity, the velocity with the acceleration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuidedTarget {
    /// Position to track, m; `None`: velocity control.
    pub pos_m: Option<Vector3<f64>>,
    pub vel_mps: Vector3<f64>,
    /// Acceleration feed-forward, m/s².
    pub accel_mps2: Vector3<f64>,
    pub yaw: YawTarget,
}

impl GuidedTarget {
    /// Velocity control with a yaw rate.
    pub fn velocity(vel_mps: Vector3<f64>, yaw_rate_radps: f64) -> Self {
        Self {
            pos_m: None,
            vel_mps,
            accel_mps2: Vector3::zeros(),
            yaw: YawTarget::Rate(yaw_rate_radps),
        }
    }

    /// Zero velocity, the heading held (what GUIDED's init does).
    pub fn hold() -> Self {
        Self {
            pos_m: None,
            vel_mps: Vector3::zeros(),
            accel_mps2: Vector3::zeros(),
            yaw: YawTarget::FaceTravel,
        }
    }

    fn is_finite(&self) -> bool {
        let vectors = self
            .pos_m
            .iter()
            .chain([&self.vel_mps, &self.accel_mps2])
            .all(|v| v.iter().all(|x| x.is_finite()));
        let yaw = match self.yaw {
            YawTarget::Rate(r) => r.is_finite(),
            YawTarget::Angle {
                yaw_rad,
                rate_radps,
            } => yaw_rad.is_finite() && rate_radps.is_finite(),
            YawTarget::FaceTravel => true,
        };
        vectors && yaw
    }

    /// The target `dt_s` after it was latched.
    fn advanced(&self, dt_s: f64) -> Self {
        let dt_s = dt_s.max(0.0);
        let yaw = match self.yaw {
            YawTarget::Angle {
                yaw_rad,
                rate_radps,
            } => YawTarget::Angle {
                yaw_rad: wrap_angle_rad(yaw_rad + rate_radps * dt_s),
                rate_radps,
            },
            other => other,
        };
        Self {
            pos_m: self
                .pos_m
                .map(|p| p + self.vel_mps * dt_s + self.accel_mps2 * (0.5 * dt_s * dt_s)),
            vel_mps: self.vel_mps + self.accel_mps2 * dt_s,
            accel_mps2: self.accel_mps2,
            yaw,
        }
    }

    /// What GUID_TIMEOUT leaves of it: no velocity or acceleration (a
    /// position target stays where it has got to), and rate-driven yaw
    /// holds (the firmware's AutoYaw HOLD, a zero rate target).
    fn timed_out(&self) -> Self {
        let yaw = match self.yaw {
            YawTarget::Rate(_) => YawTarget::Rate(0.0),
            YawTarget::Angle { rate_radps, .. } if rate_radps != 0.0 => YawTarget::Rate(0.0),
            other => other,
        };
        Self {
            pos_m: self.pos_m,
            vel_mps: Vector3::zeros(),
            accel_mps2: Vector3::zeros(),
            yaw,
        }
    }
}

/// One step's input to the copter's autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CopterCommand {
    /// Nothing new: keep doing what it does (climbing, landing, or tracking
    /// the last target, dead-reckoned).
    Idle,
    /// Track a world ENU velocity and a yaw rate (GUIDED velocity control):
    /// [`CopterCommand::Guided`] with [`GuidedTarget::velocity`].
    Velocity {
        vel_mps: Vector3<f64>,
        yaw_rate_radps: f64,
    },
    /// Track a GUIDED target. Ignored if any value is not finite, while
    /// disarmed, and on a surface once landed (it needs a take-off; a
    /// pending take-off is cancelled).
    Guided(GuidedTarget),
    /// The setpoint stream stopped for GUID_TIMEOUT: the target's velocity
    /// and acceleration go to zero (a position target stays where it has
    /// got to) and a commanded yaw rate stops.
    Timeout,
    /// Climb to `altitude_m` above the surface it rests on (NAV_TAKEOFF).
    /// Ignored unless [`Copter::check_takeoff`] accepts it.
    Takeoff { altitude_m: f64 },
    /// Descend at `land_descent_mps` with zero horizontal setpoint until
    /// touchdown (repeating it changes nothing).
    Land,
}

/// Why the autopilot refuses a request (the MAVLink layer turns these into
/// COMMAND_ACK results).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CopterRefusal {
    #[error("arming refused: the copter is airborne at z = {z_m:.2} m; land it first")]
    ArmWhileAirborne { z_m: f64 },
    #[error("take-off refused: the copter is disarmed; arm it first")]
    TakeoffDisarmed,
    #[error("take-off refused: the copter is already flying at z = {z_m:.2} m")]
    TakeoffWhileFlying { z_m: f64 },
    #[error("take-off refused: altitude {altitude_m} m; give a finite height above 0 m")]
    TakeoffAltitude { altitude_m: f64 },
}

/// A target and the copter-clock time it was latched at.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Latched {
    t_s: f64,
    target: GuidedTarget,
}

/// A take-off in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Takeoff {
    target_z_m: f64,
    /// Spool-up left before it leaves ON_GROUND, s.
    spool_left_s: f64,
}

/// The ArduCopter-like autopilot's inner states (world ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Loops {
    /// The shaped kinematic path (AC_PosControl's desired position,
    /// velocity and acceleration).
    path_pos_m: Vector3<f64>,
    path_vel_mps: Vector3<f64>,
    path_accel_mps2: Vector3<f64>,
    /// PSC_VELXY_I's integrator, m/s².
    vel_integral_mps2: Vector2<f64>,
    /// The airframe's acceleration, lagging the command, m/s².
    accel_mps2: Vector3<f64>,
    /// The attitude target's heading and rate.
    yaw_target_rad: f64,
    yaw_target_rate_radps: f64,
    /// Heading "face the travel" holds while the path is slow, rad.
    travel_heading_rad: f64,
}

impl Loops {
    /// Everything settled on the vehicle's state.
    fn at(state: &CopterState) -> Self {
        Self {
            path_pos_m: state.pos_m,
            path_vel_mps: state.vel_mps,
            path_accel_mps2: Vector3::zeros(),
            vel_integral_mps2: Vector2::zeros(),
            accel_mps2: Vector3::zeros(),
            yaw_target_rad: state.yaw_rad,
            yaw_target_rate_radps: state.yaw_rate_radps,
            travel_heading_rad: state.yaw_rad,
        }
    }
}

/// A simulated multicopter.
#[derive(Debug, Clone, PartialEq)]
pub struct Copter {
    pub params: CopterParams,
    pub state: CopterState,
    /// Latched targets, oldest first, kept as long as a response delay
    /// reaches back; never empty.
    inputs: VecDeque<Latched>,
    /// The copter's own clock, s (advanced per sub-step).
    clock_s: f64,
    takeoff: Option<Takeoff>,
    loops: Loops,
    /// Continuous contact without climb demand, s (land detector).
    contact_s: f64,
    /// Time spent armed and ON_GROUND, s (auto-disarm).
    on_ground_s: f64,
    /// The airframe's acceleration over the last sub-step of flight
    /// (world ENU, m/s²): what the rotors' thrust makes with gravity.
    flight_accel_mps2: Vector3<f64>,
}

impl Copter {
    /// A copter from a full state; the state must be finite.
    pub fn new(params: CopterParams, state: CopterState) -> Result<Self, PhysicsError> {
        params.validate()?;
        for (name, v) in [
            ("copter.pos_m.x", state.pos_m.x),
            ("copter.pos_m.y", state.pos_m.y),
            ("copter.pos_m.z", state.pos_m.z),
            ("copter.vel_mps.x", state.vel_mps.x),
            ("copter.vel_mps.y", state.vel_mps.y),
            ("copter.vel_mps.z", state.vel_mps.z),
            ("copter.yaw_rad", state.yaw_rad),
            ("copter.yaw_rate_radps", state.yaw_rate_radps),
        ] {
            finite(name, v)?;
        }
        let state = CopterState {
            yaw_rad: wrap_angle_rad(state.yaw_rad),
            ..state
        };
        Ok(Self {
            params,
            state,
            inputs: VecDeque::from([Latched {
                t_s: 0.0,
                target: GuidedTarget::hold(),
            }]),
            clock_s: 0.0,
            takeoff: None,
            loops: Loops::at(&state),
            contact_s: 0.0,
            on_ground_s: 0.0,
            flight_accel_mps2: Vector3::zeros(),
        })
    }

    /// A disarmed copter resting at `pos_m` on a surface of kind `contact`
    /// (Ground or Platform; Airborne is read as Ground).
    pub fn landed(
        params: CopterParams,
        pos_m: Vector3<f64>,
        yaw_rad: f64,
        contact: Contact,
    ) -> Result<Self, PhysicsError> {
        let contact = match contact {
            Contact::Airborne => Contact::Ground,
            other => other,
        };
        Self::new(
            params,
            CopterState {
                pos_m,
                vel_mps: Vector3::zeros(),
                yaw_rad,
                yaw_rate_radps: 0.0,
                armed: false,
                landed_state: LandedState::OnGround,
                contact,
            },
        )
    }

    /// An armed copter flying (IN_AIR) at `pos_m` with `vel_mps`, holding
    /// that velocity as its setpoint.
    pub fn flying(
        params: CopterParams,
        pos_m: Vector3<f64>,
        vel_mps: Vector3<f64>,
        yaw_rad: f64,
    ) -> Result<Self, PhysicsError> {
        let mut copter = Self::new(
            params,
            CopterState {
                pos_m,
                vel_mps,
                yaw_rad,
                yaw_rate_radps: 0.0,
                armed: true,
                landed_state: LandedState::InAir,
                contact: Contact::Airborne,
            },
        )?;
        copter.latch(GuidedTarget::velocity(vel_mps, 0.0));
        Ok(copter)
    }

    /// Whether a take-off is under way (spooling up or climbing).
    pub fn taking_off(&self) -> bool {
        self.takeoff.is_some()
    }

    /// The target latched last (not dead-reckoned).
    pub fn target(&self) -> GuidedTarget {
        self.latest().target
    }

    /// The velocity (world ENU, m/s) and yaw rate of the target latched last
    /// (the rate is 0 unless a rate or a moving heading is commanded).
    pub fn setpoint(&self) -> (Vector3<f64>, f64) {
        let t = self.target();
        let rate = match t.yaw {
            YawTarget::Rate(r) => r,
            YawTarget::Angle { rate_radps, .. } => rate_radps,
            YawTarget::FaceTravel => 0.0,
        };
        (t.vel_mps, rate)
    }

    /// The rotors' thrust as a fraction of hover thrust: 0 disarmed,
    /// [`super::battery::GROUND_IDLE_THRUST_RATIO`] armed on a surface,
    /// and in flight |a + g| / g of the airframe's acceleration a (no
    /// drag, so thrust is what holds it up and accelerates it).
    pub fn thrust_ratio(&self) -> f64 {
        if !self.state.armed {
            return 0.0;
        }
        if self.state.contact != Contact::Airborne {
            return super::battery::GROUND_IDLE_THRUST_RATIO;
        }
        (self.flight_accel_mps2 + Vector3::z() * GRAVITY_MPS2).norm() / GRAVITY_MPS2
    }

    /// Arms the motors; refused while airborne. Arming an armed copter is a
    /// no-op.
    pub fn arm(&mut self) -> Result<(), CopterRefusal> {
        if self.state.contact == Contact::Airborne && !self.state.armed {
            return Err(CopterRefusal::ArmWhileAirborne {
                z_m: self.state.pos_m.z,
            });
        }
        if !self.state.armed {
            self.state.armed = true;
            self.state.landed_state = LandedState::OnGround;
            self.clear_target();
            self.loops = Loops::at(&self.state);
            self.on_ground_s = 0.0;
        }
        Ok(())
    }

    /// Stops the motors: on a surface it stays there (ON_GROUND); in the air
    /// it falls.
    pub fn disarm(&mut self) {
        self.state.armed = false;
        self.takeoff = None;
        self.clear_target();
        if self.state.contact != Contact::Airborne {
            self.state.landed_state = LandedState::OnGround;
        }
    }

    /// Whether a take-off to `altitude_m` would be accepted now.
    pub fn check_takeoff(&self, altitude_m: f64) -> Result<(), CopterRefusal> {
        if !self.state.armed {
            return Err(CopterRefusal::TakeoffDisarmed);
        }
        if self.state.contact == Contact::Airborne {
            return Err(CopterRefusal::TakeoffWhileFlying {
                z_m: self.state.pos_m.z,
            });
        }
        if !altitude_m.is_finite() || altitude_m <= 0.0 {
            return Err(CopterRefusal::TakeoffAltitude { altitude_m });
        }
        Ok(())
    }

    /// Advances the copter by `dt_s` over flat ground at z = 0 (sub-steps
    /// ≤ 10 ms). A non-finite or non-positive `dt_s` only latches `cmd`.
    pub fn step(&mut self, cmd: CopterCommand, dt_s: f64) {
        self.apply_command(cmd);
        let (n, h_s) = substeps(dt_s);
        for _ in 0..n {
            self.begin_substep(h_s);
            match self.state.contact {
                Contact::Airborne => {
                    self.fly(h_s);
                    if self.state.pos_m.z <= 0.0 {
                        self.touch_down(Contact::Ground, 0.0);
                        self.rest(h_s, Vector3::zeros(), 0.0);
                    }
                }
                _ => {
                    if self.wants_to_climb() {
                        self.fly(h_s);
                    }
                    if self.state.pos_m.z > 0.0 {
                        self.state.contact = Contact::Airborne;
                    } else {
                        self.state.pos_m.z = 0.0;
                        self.rest(h_s, Vector3::zeros(), 0.0);
                    }
                }
            }
        }
    }

    /// Latches a command into the autopilot (see [`CopterCommand`]).
    pub(crate) fn apply_command(&mut self, cmd: CopterCommand) {
        match cmd {
            CopterCommand::Idle => {}
            CopterCommand::Velocity {
                vel_mps,
                yaw_rate_radps,
            } => self.apply_target(GuidedTarget::velocity(vel_mps, yaw_rate_radps)),
            CopterCommand::Guided(target) => self.apply_target(target),
            CopterCommand::Timeout => {
                if self.state.armed && self.state.landed_state == LandedState::InAir {
                    let now = self.target_at(self.clock_s).timed_out();
                    self.latch(now);
                }
            }
            CopterCommand::Takeoff { altitude_m } => {
                if self.check_takeoff(altitude_m).is_err() {
                    return;
                }
                let target_z_m = self.state.pos_m.z + altitude_m;
                // A take-off repeated while the motors spool up does not
                // start the spool-up again: the spool state is the motors'.
                let spool_left_s = self
                    .takeoff
                    .map_or(self.params.takeoff_spool_s, |t| t.spool_left_s);
                self.takeoff = Some(Takeoff {
                    target_z_m,
                    spool_left_s,
                });
                // Until the motors have spooled up it is still ON_GROUND.
                self.state.landed_state = if spool_left_s > 0.0 {
                    LandedState::OnGround
                } else {
                    LandedState::Takeoff
                };
                let target = match self.params.dynamics {
                    // A shaped altitude target; horizontally the climb
                    // only brakes (its x, y are not flown to, see
                    // `fly_arducopter`).
                    CopterDynamics::ArduCopter(_) => GuidedTarget {
                        pos_m: Some(Vector3::new(
                            self.state.pos_m.x,
                            self.state.pos_m.y,
                            target_z_m,
                        )),
                        vel_mps: Vector3::zeros(),
                        accel_mps2: Vector3::zeros(),
                        yaw: YawTarget::Rate(0.0),
                    },
                    CopterDynamics::Bebop { .. } => GuidedTarget::velocity(
                        Vector3::new(0.0, 0.0, self.params.takeoff_climb_mps),
                        0.0,
                    ),
                };
                self.latch(target);
                self.contact_s = 0.0;
                self.on_ground_s = 0.0;
            }
            CopterCommand::Land => {
                if !self.state.armed
                    || matches!(
                        self.state.landed_state,
                        LandedState::OnGround | LandedState::Landing
                    )
                {
                    return;
                }
                self.state.landed_state = LandedState::Landing;
                self.takeoff = None;
                // The descent rate itself is chosen while flying (LAND_ALT_LOW).
                self.latch(GuidedTarget::velocity(
                    Vector3::new(0.0, 0.0, -self.params.land_descent_mps),
                    0.0,
                ));
            }
        }
    }

    fn apply_target(&mut self, target: GuidedTarget) {
        if !target.is_finite() || !self.state.armed {
            return;
        }
        let on_surface = self.state.contact != Contact::Airborne;
        let spooling = self.takeoff.is_some_and(|t| t.spool_left_s > 0.0);
        match self.state.landed_state {
            // ArduCopter needs a take-off to leave the ground, and targets
            // before lift-off cancel it.
            LandedState::OnGround | LandedState::Takeoff if on_surface || spooling => {
                self.state.landed_state = LandedState::OnGround;
                self.takeoff = None;
                self.clear_target();
            }
            _ => {
                self.state.landed_state = LandedState::InAir;
                self.takeoff = None;
                self.latch(target);
            }
        }
    }

    /// Starts a sub-step of `h_s`: the copter's clock moves on and input
    /// history no delay reaches any more is dropped.
    pub(crate) fn begin_substep(&mut self, h_s: f64) {
        self.clock_s += h_s;
        let keep_s = match &self.params.dynamics {
            CopterDynamics::ArduCopter(a) => a.max_delay_s(),
            CopterDynamics::Bebop { .. } => 0.0,
        };
        let horizon_s = self.clock_s - keep_s - h_s;
        while self.inputs.len() > 1 && self.inputs[1].t_s <= horizon_s {
            self.inputs.pop_front();
        }
    }

    /// Whether the autopilot is pushing up (the only way off a surface).
    pub(crate) fn wants_to_climb(&self) -> bool {
        if !self.state.armed || self.state.landed_state == LandedState::OnGround {
            return false;
        }
        let t = self.target();
        t.vel_mps.z > 0.0 || t.pos_m.is_some_and(|p| p.z > self.state.pos_m.z)
    }

    /// One sub-step of free flight: the autopilot and airframe when armed,
    /// a fall without lift when not.
    pub(crate) fn fly(&mut self, h_s: f64) {
        let vel_before_mps = self.state.vel_mps;
        if self.state.armed {
            match self.params.dynamics {
                CopterDynamics::ArduCopter(a) => self.fly_arducopter(&a, h_s),
                CopterDynamics::Bebop { k } => self.fly_bebop(&k, h_s),
            }
        } else {
            let s = &mut self.state;
            s.pos_m += s.vel_mps * h_s - Vector3::z() * (0.5 * GRAVITY_MPS2 * h_s * h_s);
            s.vel_mps.z -= GRAVITY_MPS2 * h_s;
            s.yaw_rad = wrap_angle_rad(s.yaw_rad + s.yaw_rate_radps * h_s);
        }
        if h_s > 0.0 {
            self.flight_accel_mps2 = (self.state.vel_mps - vel_before_mps) / h_s;
        }
        if self.state.landed_state == LandedState::Takeoff {
            if let Some(takeoff) = self.takeoff {
                if self.state.pos_m.z >= takeoff.target_z_m - TAKEOFF_DONE_TOLERANCE_M {
                    self.state.landed_state = LandedState::InAir;
                    self.takeoff = None;
                    // ArduCopter holds there (zero velocity keeps the path
                    // where the climb ended); the Bebop stand-in stopped
                    // climbing.
                    match self.params.dynamics {
                        CopterDynamics::ArduCopter(_) => {
                            self.latch(GuidedTarget::velocity(Vector3::zeros(), 0.0))
                        }
                        CopterDynamics::Bebop { .. } => self.clear_target(),
                    }
                }
            }
        }
    }

    /// The copter comes down on a surface at height `surface_z_m`.
    pub(crate) fn touch_down(&mut self, contact: Contact, surface_z_m: f64) {
        self.state.contact = contact;
        self.state.pos_m.z = surface_z_m;
        self.state.vel_mps.z = 0.0;
        self.contact_s = 0.0;
    }

    /// One sub-step resting on a surface that moves with `surface_vel_mps`
    /// and turns at `surface_yaw_rate_radps`; runs the spool-up, the land
    /// detector and the auto-disarm timer. The caller places the position.
    pub(crate) fn rest(
        &mut self,
        h_s: f64,
        surface_vel_mps: Vector3<f64>,
        surface_yaw_rate_radps: f64,
    ) {
        self.state.vel_mps = surface_vel_mps;
        self.state.yaw_rate_radps = surface_yaw_rate_radps;
        // On the ground the controllers relax onto the vehicle.
        self.loops = Loops::at(&self.state);
        if let Some(takeoff) = &mut self.takeoff {
            if takeoff.spool_left_s > 0.0 && self.state.armed {
                takeoff.spool_left_s -= h_s;
                if takeoff.spool_left_s <= 0.0 {
                    self.state.landed_state = LandedState::Takeoff;
                }
            }
        }
        if self.wants_to_climb() {
            self.contact_s = 0.0;
        } else {
            self.contact_s += h_s;
        }
        if !matches!(self.state.landed_state, LandedState::OnGround)
            && self.contact_s >= self.params.land_detect_s
        {
            self.state.landed_state = LandedState::OnGround;
            self.takeoff = None;
            self.clear_target();
            self.on_ground_s = 0.0;
        }
        if self.state.armed && self.state.landed_state == LandedState::OnGround {
            self.on_ground_s += h_s;
            if let Some(limit_s) = self.params.auto_disarm_s {
                if self.on_ground_s >= limit_s {
                    self.disarm();
                }
            }
        }
    }

    // ---- internals ---------------------------------------------------------

    fn latest(&self) -> &Latched {
        self.inputs
            .back()
            .expect("the input history is never empty")
    }

    fn latch(&mut self, target: GuidedTarget) {
        // A new "face the travel" starts from the heading it has.
        if target.yaw == YawTarget::FaceTravel && self.target().yaw != YawTarget::FaceTravel {
            self.loops.travel_heading_rad = self.loops.yaw_target_rad;
        }
        self.inputs.push_back(Latched {
            t_s: self.clock_s,
            target,
        });
    }

    fn clear_target(&mut self) {
        self.latch(GuidedTarget::hold());
    }

    /// The target the autopilot saw at copter time `t_s`, dead-reckoned.
    fn target_at(&self, t_s: f64) -> GuidedTarget {
        let latched = self
            .inputs
            .iter()
            .rev()
            .find(|l| l.t_s <= t_s)
            .unwrap_or_else(|| self.inputs.front().expect("never empty"));
        latched.target.advanced(t_s - latched.t_s)
    }

    /// One sub-step of the ArduCopter-like autopilot and airframe.
    fn fly_arducopter(&mut self, a: &ArduCopterParams, h_s: f64) {
        let now_s = self.clock_s;
        let t_xy = self.target_at(now_s - a.response_delay_xy_s);
        let t_z = self.target_at(now_s - a.response_delay_z_s);
        let t_yaw = self.target_at(now_s - a.yaw_response_delay_s);
        let landing = self.state.landed_state == LandedState::Landing;
        let taking_off = self.takeoff.is_some();
        let climb_max_mps = if taking_off {
            self.params.takeoff_climb_mps.min(a.speed_up_max_mps)
        } else {
            a.speed_up_max_mps
        };
        let land_descent_mps = if self.state.pos_m.z > a.land_alt_low_m {
            a.speed_down_max_mps
        } else {
            self.params.land_descent_mps
        };
        let s = &mut self.state;
        let l = &mut self.loops;

        // The shaped path moves on, then its acceleration is shaped.
        l.path_pos_m += l.path_vel_mps * h_s + l.path_accel_mps2 * (0.5 * h_s * h_s);
        l.path_vel_mps += l.path_accel_mps2 * h_s;
        let mut path_accel_xy = l.path_accel_mps2.xy();
        // A take-off climbs to an altitude but only brakes horizontally
        // (AC_AutoTakeoff asks for zero horizontal velocity).
        let pos_xy = if taking_off { None } else { t_xy.pos_m };
        match pos_xy {
            Some(p) => shape_pos_vel_accel_2d(
                p.xy(),
                t_xy.vel_mps.xy(),
                t_xy.accel_mps2.xy(),
                l.path_pos_m.xy(),
                l.path_vel_mps.xy(),
                &mut path_accel_xy,
                a.speed_xy_max_mps,
                a.accel_xy_max_mps2,
                a.jerk_xy_max_mps3,
                h_s,
            ),
            None => shape_vel_accel_2d(
                t_xy.vel_mps.xy(),
                t_xy.accel_mps2.xy(),
                l.path_vel_mps.xy(),
                &mut path_accel_xy,
                a.accel_xy_max_mps2,
                a.jerk_xy_max_mps3,
                h_s,
            ),
        }
        l.path_accel_mps2.x = path_accel_xy.x;
        l.path_accel_mps2.y = path_accel_xy.y;
        let mut path_accel_z = l.path_accel_mps2.z;
        match (landing, t_z.pos_m) {
            (true, _) => shape_vel_accel(
                -land_descent_mps,
                0.0,
                l.path_vel_mps.z,
                &mut path_accel_z,
                a.accel_z_max_mps2,
                a.jerk_z_max_mps3,
                h_s,
            ),
            (false, Some(p)) => shape_pos_vel_accel(
                p.z,
                t_z.vel_mps.z,
                t_z.accel_mps2.z,
                l.path_pos_m.z,
                l.path_vel_mps.z,
                &mut path_accel_z,
                -a.speed_down_max_mps,
                climb_max_mps,
                a.accel_z_max_mps2,
                a.jerk_z_max_mps3,
                h_s,
            ),
            (false, None) => shape_vel_accel(
                t_z.vel_mps.z,
                t_z.accel_mps2.z,
                l.path_vel_mps.z,
                &mut path_accel_z,
                a.accel_z_max_mps2,
                a.jerk_z_max_mps3,
                h_s,
            ),
        }
        l.path_accel_mps2.z = path_accel_z;

        // Position controller: follow the path.
        let vel_target_xy = l.path_vel_mps.xy()
            + limit_length(
                sqrt_controller_2d(
                    l.path_pos_m.xy() - s.pos_m.xy(),
                    a.pos_xy_gain_per_s,
                    a.accel_xy_max_mps2,
                    h_s,
                ),
                a.speed_xy_max_mps,
            );
        let vel_error_xy = vel_target_xy - s.vel_mps.xy();
        let integral = limit_length(
            l.vel_integral_mps2 + vel_error_xy * (a.vel_xy_integral_gain_per_s2 * h_s),
            a.vel_xy_integral_max_mps2,
        );
        let mut accel_cmd_xy =
            l.path_accel_mps2.xy() + vel_error_xy * a.vel_xy_gain_per_s + integral;
        let lean_accel_max_mps2 = GRAVITY_MPS2 * a.lean_angle_max_rad.tan();
        if accel_cmd_xy.norm() > lean_accel_max_mps2 {
            // At the lean limit the integrator holds (no wind-up).
            accel_cmd_xy = limit_length(accel_cmd_xy, lean_accel_max_mps2);
        } else {
            l.vel_integral_mps2 = integral;
        }
        let vel_target_z = l.path_vel_mps.z
            + sqrt_controller(
                l.path_pos_m.z - s.pos_m.z,
                a.pos_z_gain_per_s,
                a.accel_z_max_mps2,
                h_s,
            )
            .clamp(-a.speed_down_max_mps, a.speed_up_max_mps);
        let accel_cmd_z = l.path_accel_mps2.z + (vel_target_z - s.vel_mps.z) * a.vel_z_gain_per_s;

        // The airframe gets there through its lags.
        let accel_cmd = Vector3::new(accel_cmd_xy.x, accel_cmd_xy.y, accel_cmd_z);
        let k_xy = lag_factor(h_s, a.accel_lag_xy_s);
        let k_z = lag_factor(h_s, a.accel_lag_z_s);
        l.accel_mps2.x += (accel_cmd.x - l.accel_mps2.x) * k_xy;
        l.accel_mps2.y += (accel_cmd.y - l.accel_mps2.y) * k_xy;
        l.accel_mps2.z += (accel_cmd.z - l.accel_mps2.z) * k_z;
        s.pos_m += s.vel_mps * h_s + l.accel_mps2 * (0.5 * h_s * h_s);
        s.vel_mps += l.accel_mps2 * h_s;

        // Yaw: shape the attitude target, then the airframe follows it.
        let yaw_cmd = match t_yaw.yaw {
            YawTarget::FaceTravel => {
                let v = l.path_vel_mps.xy();
                let speed = v.norm();
                if speed > a.face_travel_min_speed_mps {
                    l.travel_heading_rad = v.y.atan2(v.x);
                    // The turn rate of the path (AC_PosControl's yaw rate).
                    let turn = v.perp(&l.path_accel_mps2.xy()) / (speed * speed);
                    YawTarget::Angle {
                        yaw_rad: l.travel_heading_rad,
                        rate_radps: turn,
                    }
                } else {
                    YawTarget::Angle {
                        yaw_rad: l.travel_heading_rad,
                        rate_radps: 0.0,
                    }
                }
            }
            other => other,
        };
        let max_rate = a.yaw_rate_max_radps;
        let desired_rate = match yaw_cmd {
            YawTarget::Rate(r) => {
                let r = r.clamp(-max_rate, max_rate);
                // ATC_INPUT_TC smooths a rate step before the accel limit.
                let k = if a.yaw_input_tc_s > 0.0 {
                    (h_s / a.yaw_input_tc_s).min(1.0)
                } else {
                    1.0
                };
                l.yaw_target_rate_radps + (r - l.yaw_target_rate_radps) * k
            }
            YawTarget::Angle {
                yaw_rad,
                rate_radps,
            } => {
                let error = wrap_angle_rad(yaw_rad - l.yaw_target_rad);
                let p = if a.yaw_input_tc_s > 0.0 {
                    1.0 / a.yaw_input_tc_s
                } else {
                    0.0
                };
                (rate_radps + sqrt_controller(error, p, a.yaw_accel_max_radps2, h_s))
                    .clamp(-max_rate, max_rate)
            }
            YawTarget::FaceTravel => 0.0,
        };
        let step = a.yaw_accel_max_radps2 * h_s;
        l.yaw_target_rate_radps += (desired_rate - l.yaw_target_rate_radps).clamp(-step, step);
        l.yaw_target_rad = wrap_angle_rad(l.yaw_target_rad + l.yaw_target_rate_radps * h_s);
        let rate_cmd = l.yaw_target_rate_radps
            + a.yaw_angle_gain_per_s * wrap_angle_rad(l.yaw_target_rad - s.yaw_rad);
        s.yaw_rate_radps += (rate_cmd - s.yaw_rate_radps) * lag_factor(h_s, a.yaw_rate_lag_s);
        s.yaw_rad = wrap_angle_rad(s.yaw_rad + s.yaw_rate_radps * h_s);
    }

    /// One sub-step of the Bebop model (2.8) under a velocity setpoint.
    fn fly_bebop(&mut self, k: &[f64; 8], h_s: f64) {
        let target = self.target_at(self.clock_s);
        let s = &mut self.state;
        let setpoint_vel = match target.pos_m {
            None => target.vel_mps,
            Some(p) => {
                let error = (p - s.pos_m) * BEBOP_POSITION_GAIN_PER_S;
                let xy = limit_length(error.xy(), BEBOP_POSITION_MAX_SPEED_MPS);
                let z = error
                    .z
                    .clamp(-BEBOP_POSITION_MAX_CLIMB_MPS, BEBOP_POSITION_MAX_CLIMB_MPS);
                target.vel_mps + Vector3::new(xy.x, xy.y, z)
            }
        };
        let max_yaw_rate = bebop_max_rates(k)[3];
        let setpoint_yaw_rate = match target.yaw {
            YawTarget::Rate(r) => r,
            YawTarget::Angle {
                yaw_rad,
                rate_radps,
            } => rate_radps + BEBOP_YAW_GAIN_PER_S * wrap_angle_rad(yaw_rad - s.yaw_rad),
            YawTarget::FaceTravel => {
                if setpoint_vel.xy().norm() > BEBOP_FACE_TRAVEL_MIN_SPEED_MPS {
                    let heading = setpoint_vel.y.atan2(setpoint_vel.x);
                    BEBOP_YAW_GAIN_PER_S * wrap_angle_rad(heading - s.yaw_rad)
                } else {
                    0.0
                }
            }
        }
        .clamp(-max_yaw_rate, max_yaw_rate);
        let (sin, cos) = s.yaw_rad.sin_cos();
        // World → body (K_bᵀ of 2.11) for the horizontal axes.
        let to_body = |w: Vector2<f64>| Vector2::new(cos * w.x + sin * w.y, -sin * w.x + cos * w.y);
        let v_body = to_body(s.vel_mps.xy());
        let sp_body = to_body(setpoint_vel.xy());
        let (vx, dx) = axis_step(v_body.x, sp_body.x, k[0], k[1], h_s);
        let (vy, dy) = axis_step(v_body.y, sp_body.y, k[2], k[3], h_s);
        let (vz, dz) = axis_step(s.vel_mps.z, setpoint_vel.z, k[4], k[5], h_s);
        let (wz, dyaw) = axis_step(s.yaw_rate_radps, setpoint_yaw_rate, k[6], k[7], h_s);
        let to_world = |b: Vector2<f64>| Vector2::new(cos * b.x - sin * b.y, sin * b.x + cos * b.y);
        let v_world = to_world(Vector2::new(vx, vy));
        let d_world = to_world(Vector2::new(dx, dy));
        s.vel_mps = Vector3::new(v_world.x, v_world.y, vz);
        s.pos_m += Vector3::new(d_world.x, d_world.y, dz);
        s.yaw_rate_radps = wz;
        s.yaw_rad = wrap_angle_rad(s.yaw_rad + dyaw);
    }
}

/// Fraction of the way a first-order lag of time constant `tau_s` moves in
/// `h_s` (exact, so stable for any step; `tau_s = 0` is no lag).
fn lag_factor(h_s: f64, tau_s: f64) -> f64 {
    if tau_s > 0.0 {
        1.0 - (-h_s / tau_s).exp()
    } else {
        1.0
    }
}

/// One axis of (2.8) over `h_s` with the command held: u = sp·k_even/k_odd
/// clamped to [−1, 1], v̇ = k_odd·u − k_even·v, solved exactly (stable for
/// any K). Returns (new rate, distance covered).
fn axis_step(v: f64, setpoint: f64, k_odd: f64, k_even: f64, h_s: f64) -> (f64, f64) {
    let u = (setpoint * k_even / k_odd).clamp(-1.0, 1.0);
    let v_ss = k_odd * u / k_even;
    let decay = (-k_even * h_s).exp();
    let v_new = v_ss + (v - v_ss) * decay;
    let distance = v_ss * h_s + (v - v_ss) * (1.0 - decay) / k_even;
    (v_new, distance)
}

#[cfg(test)]
#[path = "copter_tests.rs"]
mod tests;
