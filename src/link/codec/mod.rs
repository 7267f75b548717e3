//! The codec: MAVLink messages (ardupilotmega dialect) ⇄ tandem's domain
//! types. Pure: no sockets, no clocks. Raw MAVLink integers (degE7, mm, cm/s,
//! cdeg, enum numbers, type-mask bits) appear only in this module:
//! [`types`] (the domain types), [`decode`] (messages in), [`encode`]
//! (setpoints and commands out), [`landing_target`] (a camera's sightings),
//! [`operator`] (a ground station's commands in, what tandem shows it out),
//! [`param`] (parameter reads out, PARAM_VALUE in).
//!
//! In (decode): a `MavMessage` received from a vehicle. Out: `Decoded`
//! (heartbeat, local position, attitude, global position, EKF origin, landed
//! state, command ack, status text, obstacle, parameter value), `Ok(None)` for messages the
//! controller does not use, or a `DecodeError` when a field is NaN or absurd
//! (such a message must not reach the telemetry; the link counts it).
//!
//! In (encode): domain setpoints and commands with the `SetpointLimits` of the
//! vehicle. Out: the `MavMessage` to send, or an `EncodeError`: an encoder
//! refuses non-finite and over-limit values instead of clamping them, so a
//! controller bug shows up as an error and never as a surprising command.
//!
//! ArduPilot behaviours relied on (DESIGN.md §4):
//! - ArduRover GUIDED takes speed + turn rate as SET_POSITION_TARGET_LOCAL_NED
//!   in MAV_FRAME_BODY_NED with vx = speed, vy = 0 and yaw_rate (NED, so
//!   −ω); it rejects a mask without the acceleration-ignore bits.
//! - ArduCopter GUIDED takes velocity + yaw rate in MAV_FRAME_LOCAL_NED with
//!   type_mask 1479; vz is positive down. type_mask 0 would be a position
//!   target and is never produced here.
//! - Custom mode numbers are ArduPilot's (Rover/Copter `mode.h`).
//! - GLOBAL_POSITION_INT with lat = lon = 0 means "no position yet".
//!
//! Known limitations: only the fields the controller uses are decoded;
//! OBSTACLE_DISTANCE_3D is accepted in MAV_FRAME_BODY_FRD (what ArduPilot's
//! AP_Proximity_MAV accepts) and MAV_FRAME_LOCAL_NED only.

use crate::core::control::LandedState;
use crate::core::frames::{yaw_rate_enu_to_ned, Enu, Frd, Ned, YawNed};
use crate::link::frame::GeoPoint;
use mavlink::dialects::ardupilotmega as apm;
use mavlink::MessageData;
use std::fmt;
use thiserror::Error;

/// The message type of the ardupilotmega dialect, for the connection layer.
pub type MavMessage = apm::MavMessage;

/// Local positions beyond this (m) from the EKF origin are not a field robot.
pub const MAX_LOCAL_POSITION_M: f64 = 100_000.0;
/// Speeds beyond this (m/s) are not a rover or a small multicopter.
pub const MAX_REPORTED_SPEED_MPS: f64 = 150.0;
/// Attitude angles beyond this (rad) are garbage (firmware reports ±π).
pub const MAX_ANGLE_RAD: f64 = 2.0 * std::f64::consts::PI;
/// Body rates beyond this (rad/s) are garbage.
pub const MAX_BODY_RATE_RADPS: f64 = 50.0;
/// Obstacle coordinates and distances beyond this (m) are garbage.
pub const MAX_OBSTACLE_RANGE_M: f64 = 1_000.0;
/// Highest telemetry rate the link will ask for (Hz); ArduRover runs at 50 Hz.
pub const MAX_MESSAGE_RATE_HZ: f64 = 100.0;

/// ArduPilot's magic number in param2 of MAV_CMD_COMPONENT_ARM_DISARM that
/// forces a disarm (also in flight): use only to stop a runaway vehicle.
const FORCE_DISARM_MAGIC: f32 = 21196.0;
/// MAV_COMP_ID_AUTOPILOT1: the component that owns the vehicle's state.
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;
/// HEARTBEAT `hdg` value for "unknown" (GLOBAL_POSITION_INT, cdeg).
const HEADING_UNKNOWN_CDEG: u16 = u16::MAX;

/// UGV speed + turn rate: ignore x, y, z, vz, the three accelerations and
/// yaw; use vx, vy and yaw_rate (= 1511, DESIGN.md §4).
pub fn ugv_type_mask() -> apm::PositionTargetTypemask {
    use apm::PositionTargetTypemask as M;
    M::POSITION_TARGET_TYPEMASK_X_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Z_IGNORE
        | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
}

/// UAV velocity + yaw rate: ignore position, accelerations and yaw (= 1479).
pub fn uav_type_mask() -> apm::PositionTargetTypemask {
    use apm::PositionTargetTypemask as M;
    M::POSITION_TARGET_TYPEMASK_X_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Z_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
}

mod decode;
mod encode;
mod landing_target;
mod operator;
mod param;
mod types;

pub use decode::*;
pub use encode::*;
pub use landing_target::*;
pub use operator::*;
pub use param::*;
pub use types::*;

#[cfg(test)]
mod tests;
