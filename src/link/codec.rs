//! The codec: MAVLink messages (ardupilotmega dialect) ⇄ tandem's domain
//! types. Pure: no sockets, no clocks. Raw MAVLink integers (degE7, mm, cm/s,
//! cdeg, enum numbers, type-mask bits) appear only in this file.
//!
//! In (decode): a `MavMessage` received from a vehicle. Out: `Decoded`
//! (heartbeat, local position, attitude, global position, EKF origin, landed
//! state, command ack, status text, obstacle), `Ok(None)` for messages the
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

// ---------------------------------------------------------------- domain types

/// What kind of vehicle a HEARTBEAT describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleType {
    /// Ground rover or boat (ArduRover modes).
    Rover,
    /// Any multirotor or helicopter (ArduCopter modes).
    Copter,
    /// A ground station.
    Gcs,
    /// A companion computer or other onboard controller.
    OnboardController,
    /// Anything else (fixed wing, gimbal, camera, ...).
    Other,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autopilot {
    ArduPilot,
    Px4,
    /// MAV_AUTOPILOT_INVALID: the sender is not a flight controller.
    Invalid,
    Other,
}

/// ArduRover custom modes (ArduPilot `Rover/mode.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoverMode {
    Manual,
    Hold,
    Auto,
    Rtl,
    Guided,
}

/// ArduCopter custom modes (ArduPilot `ArduCopter/mode.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CopterMode {
    Stabilize,
    Auto,
    Guided,
    Loiter,
    Rtl,
    Land,
    Brake,
}

impl RoverMode {
    pub fn custom_mode(self) -> u32 {
        match self {
            RoverMode::Manual => 0,
            RoverMode::Hold => 4,
            RoverMode::Auto => 10,
            RoverMode::Rtl => 11,
            RoverMode::Guided => 15,
        }
    }
    pub fn from_custom_mode(custom_mode: u32) -> Option<RoverMode> {
        Some(match custom_mode {
            0 => RoverMode::Manual,
            4 => RoverMode::Hold,
            10 => RoverMode::Auto,
            11 => RoverMode::Rtl,
            15 => RoverMode::Guided,
            _ => return None,
        })
    }
    pub fn name(self) -> &'static str {
        match self {
            RoverMode::Manual => "MANUAL",
            RoverMode::Hold => "HOLD",
            RoverMode::Auto => "AUTO",
            RoverMode::Rtl => "RTL",
            RoverMode::Guided => "GUIDED",
        }
    }
}

impl CopterMode {
    pub fn custom_mode(self) -> u32 {
        match self {
            CopterMode::Stabilize => 0,
            CopterMode::Auto => 3,
            CopterMode::Guided => 4,
            CopterMode::Loiter => 5,
            CopterMode::Rtl => 6,
            CopterMode::Land => 9,
            CopterMode::Brake => 17,
        }
    }
    pub fn from_custom_mode(custom_mode: u32) -> Option<CopterMode> {
        Some(match custom_mode {
            0 => CopterMode::Stabilize,
            3 => CopterMode::Auto,
            4 => CopterMode::Guided,
            5 => CopterMode::Loiter,
            6 => CopterMode::Rtl,
            9 => CopterMode::Land,
            17 => CopterMode::Brake,
            _ => return None,
        })
    }
    pub fn name(self) -> &'static str {
        match self {
            CopterMode::Stabilize => "STABILIZE",
            CopterMode::Auto => "AUTO",
            CopterMode::Guided => "GUIDED",
            CopterMode::Loiter => "LOITER",
            CopterMode::Rtl => "RTL",
            CopterMode::Land => "LAND",
            CopterMode::Brake => "BRAKE",
        }
    }
}

/// A flight mode, tagged with the firmware family it belongs to (the same
/// number means different modes: 15 is Rover GUIDED but Copter AUTOTUNE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleMode {
    Rover(RoverMode),
    Copter(CopterMode),
    /// A mode this controller does not name (or a vehicle type it does not know).
    Unknown {
        custom_mode: u32,
    },
}

impl VehicleMode {
    /// The ArduPilot custom_mode number.
    pub fn custom_mode(self) -> u32 {
        match self {
            VehicleMode::Rover(m) => m.custom_mode(),
            VehicleMode::Copter(m) => m.custom_mode(),
            VehicleMode::Unknown { custom_mode } => custom_mode,
        }
    }

    /// Interprets a custom_mode number for a vehicle type.
    pub fn from_custom_mode(vehicle_type: VehicleType, custom_mode: u32) -> VehicleMode {
        let named = match vehicle_type {
            VehicleType::Rover => RoverMode::from_custom_mode(custom_mode).map(VehicleMode::Rover),
            VehicleType::Copter => {
                CopterMode::from_custom_mode(custom_mode).map(VehicleMode::Copter)
            }
            _ => None,
        };
        named.unwrap_or(VehicleMode::Unknown { custom_mode })
    }

    /// Whether this mode belongs to the firmware family of `vehicle_type`
    /// (an `Unknown` mode matches any vehicle: the caller chose the number).
    pub fn fits(self, vehicle_type: VehicleType) -> bool {
        match self {
            VehicleMode::Rover(_) => vehicle_type == VehicleType::Rover,
            VehicleMode::Copter(_) => vehicle_type == VehicleType::Copter,
            VehicleMode::Unknown { .. } => true,
        }
    }
}

impl From<RoverMode> for VehicleMode {
    fn from(m: RoverMode) -> Self {
        VehicleMode::Rover(m)
    }
}
impl From<CopterMode> for VehicleMode {
    fn from(m: CopterMode) -> Self {
        VehicleMode::Copter(m)
    }
}

impl fmt::Display for VehicleMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VehicleMode::Rover(m) => write!(f, "rover {} ({})", m.name(), m.custom_mode()),
            VehicleMode::Copter(m) => write!(f, "copter {} ({})", m.name(), m.custom_mode()),
            VehicleMode::Unknown { custom_mode } => write!(f, "custom mode {custom_mode}"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heartbeat {
    pub vehicle_type: VehicleType,
    pub autopilot: Autopilot,
    pub armed: bool,
    pub mode: VehicleMode,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPosition {
    /// The vehicle's own clock (ms since its boot).
    pub time_boot_ms: u32,
    /// Position relative to the vehicle's EKF origin (m, NED).
    pub position_ned: Ned,
    /// Velocity (m/s, NED).
    pub velocity_ned: Ned,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    pub time_boot_ms: u32,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_ned: YawNed,
    /// Body yaw rate, positive clockwise seen from above (rad/s).
    pub yaw_rate_ned_radps: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalPosition {
    pub time_boot_ms: u32,
    /// Latitude, longitude, altitude above mean sea level.
    pub point: GeoPoint,
    /// Altitude above home (m).
    pub relative_alt_m: f64,
    pub velocity_ned: Ned,
    /// Heading, when the vehicle knows it.
    pub heading_ned: Option<YawNed>,
}

/// The commands this controller sends (others appear as `Other`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MavCommand {
    ComponentArmDisarm,
    NavTakeoff,
    DoSetMode,
    SetMessageInterval,
    RequestMessage,
    Other(u32),
}

impl MavCommand {
    fn from_mav(cmd: apm::MavCmd) -> MavCommand {
        match cmd {
            apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => MavCommand::ComponentArmDisarm,
            apm::MavCmd::MAV_CMD_NAV_TAKEOFF => MavCommand::NavTakeoff,
            apm::MavCmd::MAV_CMD_DO_SET_MODE => MavCommand::DoSetMode,
            apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => MavCommand::SetMessageInterval,
            apm::MavCmd::MAV_CMD_REQUEST_MESSAGE => MavCommand::RequestMessage,
            other => MavCommand::Other(other as u32),
        }
    }

    fn to_mav(self) -> Option<apm::MavCmd> {
        Some(match self {
            MavCommand::ComponentArmDisarm => apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavCommand::NavTakeoff => apm::MavCmd::MAV_CMD_NAV_TAKEOFF,
            MavCommand::DoSetMode => apm::MavCmd::MAV_CMD_DO_SET_MODE,
            MavCommand::SetMessageInterval => apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavCommand::RequestMessage => apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
            MavCommand::Other(_) => return None,
        })
    }

    pub fn name(self) -> String {
        match self {
            MavCommand::ComponentArmDisarm => "MAV_CMD_COMPONENT_ARM_DISARM".into(),
            MavCommand::NavTakeoff => "MAV_CMD_NAV_TAKEOFF".into(),
            MavCommand::DoSetMode => "MAV_CMD_DO_SET_MODE".into(),
            MavCommand::SetMessageInterval => "MAV_CMD_SET_MESSAGE_INTERVAL".into(),
            MavCommand::RequestMessage => "MAV_CMD_REQUEST_MESSAGE".into(),
            MavCommand::Other(id) => format!("MAV_CMD {id}"),
        }
    }
}

/// COMMAND_ACK results (MAV_RESULT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandResult {
    Accepted,
    TemporarilyRejected,
    Denied,
    Unsupported,
    Failed,
    InProgress,
    Cancelled,
    /// Any other MAV_RESULT (COMMAND_INT_ONLY, NOT_IN_CONTROL, ...).
    Other(u32),
}

impl CommandResult {
    fn from_mav(r: apm::MavResult) -> CommandResult {
        use apm::MavResult as R;
        match r {
            R::MAV_RESULT_ACCEPTED => CommandResult::Accepted,
            R::MAV_RESULT_TEMPORARILY_REJECTED => CommandResult::TemporarilyRejected,
            R::MAV_RESULT_DENIED => CommandResult::Denied,
            R::MAV_RESULT_UNSUPPORTED => CommandResult::Unsupported,
            R::MAV_RESULT_FAILED => CommandResult::Failed,
            R::MAV_RESULT_IN_PROGRESS => CommandResult::InProgress,
            R::MAV_RESULT_CANCELLED => CommandResult::Cancelled,
            other => CommandResult::Other(other as u32),
        }
    }

    pub fn name(self) -> String {
        match self {
            CommandResult::Accepted => "ACCEPTED".into(),
            CommandResult::TemporarilyRejected => "TEMPORARILY_REJECTED".into(),
            CommandResult::Denied => "DENIED".into(),
            CommandResult::Unsupported => "UNSUPPORTED".into(),
            CommandResult::Failed => "FAILED".into(),
            CommandResult::InProgress => "IN_PROGRESS".into(),
            CommandResult::Cancelled => "CANCELLED".into(),
            CommandResult::Other(n) => format!("MAV_RESULT {n}"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandAck {
    pub command: MavCommand,
    pub result: CommandResult,
    /// The system the ack is addressed to, when the sender filled it in.
    pub target_system: Option<u8>,
}

/// STATUSTEXT severity (MAV_SEVERITY, most severe first); serialised and
/// shown by its MAVLink name (`"WARNING"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum Severity {
    Emergency,
    Alert,
    Critical,
    Error,
    Warning,
    Notice,
    Info,
    Debug,
}

impl Severity {
    /// MAV_SEVERITY's name.
    pub fn name(self) -> &'static str {
        match self {
            Severity::Emergency => "EMERGENCY",
            Severity::Alert => "ALERT",
            Severity::Critical => "CRITICAL",
            Severity::Error => "ERROR",
            Severity::Warning => "WARNING",
            Severity::Notice => "NOTICE",
            Severity::Info => "INFO",
            Severity::Debug => "DEBUG",
        }
    }

    /// EMERGENCY to ERROR: something is wrong, not just worth saying.
    pub fn is_error(self) -> bool {
        self <= Severity::Error
    }
}

impl fmt::Display for Severity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusText {
    pub severity: Severity,
    pub text: String,
}

/// Where an obstacle was seen, in the frame the vehicle reported it in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObstaclePosition {
    /// Body frame: x forward, y right, z down from the vehicle (m).
    BodyFrd(Frd),
    /// The vehicle's local NED frame, relative to its EKF origin (m).
    LocalNed(Ned),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleReport {
    pub time_boot_ms: u32,
    pub obstacle_id: u16,
    pub position: ObstaclePosition,
    /// The sensor's valid range (m).
    pub min_distance_m: f64,
    pub max_distance_m: f64,
}

/// One decoded, sanity-checked message.
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    Heartbeat(Heartbeat),
    LocalPosition(LocalPosition),
    Attitude(Attitude),
    GlobalPosition(GlobalPosition),
    /// GPS_GLOBAL_ORIGIN: the EKF origin of the vehicle's local frame.
    EkfOrigin(GeoPoint),
    /// EXTENDED_SYS_STATE's landed state; `None`: UNDEFINED (a rover
    /// always reports it).
    LandedState(Option<LandedState>),
    CommandAck(CommandAck),
    StatusText(StatusText),
    Obstacle(ObstacleReport),
    /// SYS_STATUS: what the autopilot says of its pre-arm checks.
    SysStatus(SysStatus),
    /// EKF_STATUS_REPORT: whether the position estimate is usable.
    EkfStatus(EkfStatus),
    /// OBSTACLE_DISTANCE: a ring of range sectors (a 2-D lidar, a sonar ring).
    ObstacleSectors(ObstacleSectors),
    /// LANDING_TARGET: the platform's marker seen by the UAV's camera.
    LandingTarget(LandingTargetReport),
}

/// OBSTACLE_DISTANCE: distances in sectors around the sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSectors {
    /// Sector angles count from north (MAV_FRAME_GLOBAL / LOCAL_NED) instead
    /// of from the vehicle's front (MAV_FRAME_BODY_FRD).
    pub north_aligned: bool,
    /// Angle of sector 0, clockwise (rad).
    pub angle_offset_rad: f64,
    /// Width of a sector, clockwise positive (rad).
    pub increment_rad: f64,
    /// The nearest thing seen in each sector (m); `None`: nothing in range
    /// or the sector is not covered.
    pub distances_m: Vec<Option<f64>>,
}

/// SYS_STATUS, the part the start-up reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SysStatus {
    /// MAV_SYS_STATUS_PREARM_CHECK: `Some(true)` when the autopilot's pre-arm
    /// checks pass, `Some(false)` while they fail, `None` when it does not
    /// report them (not every firmware sets the bit).
    pub prearm_ok: Option<bool>,
}

/// EKF_STATUS_REPORT, the part the start-up reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EkfStatus {
    /// The horizontal absolute position is good (EKF_POS_HORIZ_ABS) and the
    /// filter is not in constant-position mode (no GPS yet).
    pub position_ok: bool,
    /// The EKF believes its GPS input is faulty (EKF_GPS_GLITCHING).
    pub gps_glitching: bool,
}

#[derive(Debug, Error, PartialEq)]
pub enum DecodeError {
    #[error("{message}.{field} = {value} is not a finite number; the message was dropped")]
    NonFinite {
        message: &'static str,
        field: &'static str,
        value: f64,
    },
    #[error("{message}.{field} = {value} is outside ±{limit}; the message was dropped")]
    Absurd {
        message: &'static str,
        field: &'static str,
        value: f64,
        limit: f64,
    },
    #[error("{message}.{field} = {value} is not valid: {reason}; the message was dropped")]
    Invalid {
        message: &'static str,
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

impl DecodeError {
    /// The message that was dropped.
    pub fn message(&self) -> &'static str {
        match self {
            DecodeError::NonFinite { message, .. }
            | DecodeError::Absurd { message, .. }
            | DecodeError::Invalid { message, .. } => message,
        }
    }
}

/// A value checked to be finite and within ±limit.
fn bounded(
    message: &'static str,
    field: &'static str,
    value: f32,
    limit: f64,
) -> Result<f64, DecodeError> {
    let value = f64::from(value);
    if !value.is_finite() {
        return Err(DecodeError::NonFinite {
            message,
            field,
            value,
        });
    }
    if value.abs() > limit {
        return Err(DecodeError::Absurd {
            message,
            field,
            value,
            limit,
        });
    }
    Ok(value)
}

fn vehicle_type(t: apm::MavType) -> VehicleType {
    use apm::MavType as T;
    match t {
        T::MAV_TYPE_GROUND_ROVER | T::MAV_TYPE_SURFACE_BOAT => VehicleType::Rover,
        T::MAV_TYPE_QUADROTOR
        | T::MAV_TYPE_HEXAROTOR
        | T::MAV_TYPE_OCTOROTOR
        | T::MAV_TYPE_TRICOPTER
        | T::MAV_TYPE_COAXIAL
        | T::MAV_TYPE_HELICOPTER
        | T::MAV_TYPE_DODECAROTOR
        | T::MAV_TYPE_DECAROTOR
        | T::MAV_TYPE_GENERIC_MULTIROTOR => VehicleType::Copter,
        T::MAV_TYPE_GCS => VehicleType::Gcs,
        T::MAV_TYPE_ONBOARD_CONTROLLER => VehicleType::OnboardController,
        _ => VehicleType::Other,
    }
}

fn autopilot(a: apm::MavAutopilot) -> Autopilot {
    match a {
        apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Autopilot::ArduPilot,
        apm::MavAutopilot::MAV_AUTOPILOT_PX4 => Autopilot::Px4,
        apm::MavAutopilot::MAV_AUTOPILOT_INVALID => Autopilot::Invalid,
        _ => Autopilot::Other,
    }
}

fn severity(s: apm::MavSeverity) -> Severity {
    use apm::MavSeverity as S;
    match s {
        S::MAV_SEVERITY_EMERGENCY => Severity::Emergency,
        S::MAV_SEVERITY_ALERT => Severity::Alert,
        S::MAV_SEVERITY_CRITICAL => Severity::Critical,
        S::MAV_SEVERITY_ERROR => Severity::Error,
        S::MAV_SEVERITY_WARNING => Severity::Warning,
        S::MAV_SEVERITY_NOTICE => Severity::Notice,
        S::MAV_SEVERITY_INFO => Severity::Info,
        S::MAV_SEVERITY_DEBUG => Severity::Debug,
    }
}

/// degE7 → degrees.
fn deg_e7(v: i32) -> f64 {
    f64::from(v) * 1e-7
}

fn geo_point(
    message: &'static str,
    lat_e7: i32,
    lon_e7: i32,
    alt_mm: i32,
) -> Result<GeoPoint, DecodeError> {
    let p = GeoPoint {
        lat_deg: deg_e7(lat_e7),
        lon_deg: deg_e7(lon_e7),
        alt_m: f64::from(alt_mm) * 1e-3,
    };
    p.validated().map_err(|e| match e {
        crate::link::frame::FrameError::InvalidGeoPoint {
            field,
            value,
            expected,
        } => DecodeError::Invalid {
            message,
            field,
            value,
            reason: expected,
        },
    })
}

/// Decodes one message from a vehicle. `Ok(None)`: a message the controller
/// does not use. `Err`: a message with a NaN or absurd field, to be dropped.
pub fn decode(msg: &MavMessage) -> Result<Option<Decoded>, DecodeError> {
    use MavMessage as M;
    let decoded = match msg {
        M::HEARTBEAT(hb) => {
            let vt = vehicle_type(hb.mavtype);
            Decoded::Heartbeat(Heartbeat {
                vehicle_type: vt,
                autopilot: autopilot(hb.autopilot),
                armed: hb
                    .base_mode
                    .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
                mode: VehicleMode::from_custom_mode(vt, hb.custom_mode),
            })
        }
        M::LOCAL_POSITION_NED(p) => {
            const N: &str = "LOCAL_POSITION_NED";
            let pos = |f, v| bounded(N, f, v, MAX_LOCAL_POSITION_M);
            let vel = |f, v| bounded(N, f, v, MAX_REPORTED_SPEED_MPS);
            Decoded::LocalPosition(LocalPosition {
                time_boot_ms: p.time_boot_ms,
                position_ned: Ned::new(pos("x", p.x)?, pos("y", p.y)?, pos("z", p.z)?),
                velocity_ned: Ned::new(vel("vx", p.vx)?, vel("vy", p.vy)?, vel("vz", p.vz)?),
            })
        }
        M::ATTITUDE(a) => {
            const N: &str = "ATTITUDE";
            Decoded::Attitude(Attitude {
                time_boot_ms: a.time_boot_ms,
                roll_rad: bounded(N, "roll", a.roll, MAX_ANGLE_RAD)?,
                pitch_rad: bounded(N, "pitch", a.pitch, MAX_ANGLE_RAD)?,
                yaw_ned: YawNed(crate::core::frames::wrap_pi(bounded(
                    N,
                    "yaw",
                    a.yaw,
                    MAX_ANGLE_RAD,
                )?)),
                yaw_rate_ned_radps: bounded(N, "yawspeed", a.yawspeed, MAX_BODY_RATE_RADPS)?,
            })
        }
        M::GLOBAL_POSITION_INT(g) => {
            const N: &str = "GLOBAL_POSITION_INT";
            if g.lat == 0 && g.lon == 0 {
                // ArduPilot sends zeros until it has a position: not a fix.
                return Ok(None);
            }
            let heading_ned = match g.hdg {
                HEADING_UNKNOWN_CDEG => None,
                h if h < 36_000 => Some(YawNed(crate::core::frames::wrap_pi(
                    (f64::from(h) * 0.01).to_radians(),
                ))),
                h => {
                    return Err(DecodeError::Invalid {
                        message: N,
                        field: "hdg",
                        value: f64::from(h),
                        reason: "a heading in [0, 35999] cdeg or 65535 for unknown",
                    })
                }
            };
            let cm = |f, v: i16| bounded(N, f, f32::from(v) * 0.01, MAX_REPORTED_SPEED_MPS);
            Decoded::GlobalPosition(GlobalPosition {
                time_boot_ms: g.time_boot_ms,
                point: geo_point(N, g.lat, g.lon, g.alt)?,
                relative_alt_m: f64::from(g.relative_alt) * 1e-3,
                velocity_ned: Ned::new(cm("vx", g.vx)?, cm("vy", g.vy)?, cm("vz", g.vz)?),
                heading_ned,
            })
        }
        M::GPS_GLOBAL_ORIGIN(o) => Decoded::EkfOrigin(geo_point(
            "GPS_GLOBAL_ORIGIN",
            o.latitude,
            o.longitude,
            o.altitude,
        )?),
        M::EXTENDED_SYS_STATE(s) => {
            use apm::MavLandedState as L;
            Decoded::LandedState(match s.landed_state {
                L::MAV_LANDED_STATE_UNDEFINED => None,
                L::MAV_LANDED_STATE_ON_GROUND => Some(LandedState::OnGround),
                L::MAV_LANDED_STATE_IN_AIR => Some(LandedState::InAir),
                L::MAV_LANDED_STATE_TAKEOFF => Some(LandedState::Takeoff),
                L::MAV_LANDED_STATE_LANDING => Some(LandedState::Landing),
            })
        }
        M::COMMAND_ACK(a) => Decoded::CommandAck(CommandAck {
            command: MavCommand::from_mav(a.command),
            result: CommandResult::from_mav(a.result),
            target_system: (a.target_system != 0).then_some(a.target_system),
        }),
        M::STATUSTEXT(s) => {
            let bytes: &[u8] = &s.text[..];
            let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
            Decoded::StatusText(StatusText {
                severity: severity(s.severity),
                // A vehicle's words reach terminals and error messages:
                // control characters (ANSI escapes) never do.
                text: String::from_utf8_lossy(&bytes[..end])
                    .chars()
                    .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
                    .collect(),
            })
        }
        M::OBSTACLE_DISTANCE_3D(o) => {
            const N: &str = "OBSTACLE_DISTANCE_3D";
            let r = |f, v| bounded(N, f, v, MAX_OBSTACLE_RANGE_M);
            let (x, y, z) = (r("x", o.x)?, r("y", o.y)?, r("z", o.z)?);
            let position = match o.frame {
                apm::MavFrame::MAV_FRAME_BODY_FRD => ObstaclePosition::BodyFrd(Frd::new(x, y, z)),
                apm::MavFrame::MAV_FRAME_LOCAL_NED => ObstaclePosition::LocalNed(Ned::new(x, y, z)),
                other => {
                    return Err(DecodeError::Invalid {
                        message: N,
                        field: "frame",
                        value: f64::from(other as u32),
                        reason:
                            "only MAV_FRAME_BODY_FRD (12) or MAV_FRAME_LOCAL_NED (1) is understood",
                    })
                }
            };
            let min_distance_m = r("min_distance", o.min_distance)?;
            let max_distance_m = r("max_distance", o.max_distance)?;
            if min_distance_m < 0.0 || max_distance_m < min_distance_m {
                return Err(DecodeError::Invalid {
                    message: N,
                    field: "max_distance",
                    value: max_distance_m,
                    reason: "the sensor range must satisfy 0 <= min_distance <= max_distance",
                });
            }
            Decoded::Obstacle(ObstacleReport {
                time_boot_ms: o.time_boot_ms,
                obstacle_id: o.obstacle_id,
                position,
                min_distance_m,
                max_distance_m,
            })
        }
        M::OBSTACLE_DISTANCE(o) => {
            const N: &str = "OBSTACLE_DISTANCE";
            let north_aligned = match o.frame {
                apm::MavFrame::MAV_FRAME_BODY_FRD => false,
                apm::MavFrame::MAV_FRAME_GLOBAL | apm::MavFrame::MAV_FRAME_LOCAL_NED => true,
                other => {
                    return Err(DecodeError::Invalid {
                        message: N,
                        field: "frame",
                        value: f64::from(other as u32),
                        reason: "only MAV_FRAME_BODY_FRD (12), MAV_FRAME_GLOBAL (0) or MAV_FRAME_LOCAL_NED (1) is understood",
                    })
                }
            };
            let increment_deg = if o.increment_f != 0.0 {
                bounded(N, "increment_f", o.increment_f, 360.0)?
            } else {
                f64::from(o.increment)
            };
            if increment_deg == 0.0 {
                return Err(DecodeError::Invalid {
                    message: N,
                    field: "increment",
                    value: 0.0,
                    reason: "the sectors need a width (increment or increment_f)",
                });
            }
            let offset_deg = bounded(N, "angle_offset", o.angle_offset, 360.0)?;
            let (min_cm, max_cm) = (o.min_distance, o.max_distance);
            let distances_m = o
                .distances
                .iter()
                .map(|&d| {
                    (d != u16::MAX && d >= min_cm && d <= max_cm).then(|| f64::from(d) * 0.01)
                })
                .collect();
            Decoded::ObstacleSectors(ObstacleSectors {
                north_aligned,
                angle_offset_rad: offset_deg.to_radians(),
                increment_rad: increment_deg.to_radians(),
                distances_m,
            })
        }
        M::SYS_STATUS(st) => {
            let bit = apm::MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
            let present = st.onboard_control_sensors_present.contains(bit);
            Decoded::SysStatus(SysStatus {
                prearm_ok: present.then(|| st.onboard_control_sensors_health.contains(bit)),
            })
        }
        M::EKF_STATUS_REPORT(e) => {
            use apm::EkfStatusFlags as F;
            Decoded::EkfStatus(EkfStatus {
                position_ok: e.flags.contains(F::EKF_POS_HORIZ_ABS)
                    && !e.flags.contains(F::EKF_CONST_POS_MODE),
                gps_glitching: e.flags.contains(F::EKF_GPS_GLITCHING),
            })
        }
        M::LANDING_TARGET(_) => return Ok(decode_landing_target(msg)?.map(Decoded::LandingTarget)),
        _ => return Ok(None),
    };
    Ok(Some(decoded))
}

// ---------------------------------------------------------------- encoding

/// Whom a message is addressed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    pub system_id: u8,
    pub component_id: u8,
}

/// The command limits of one vehicle (from the mission file). Every encoder
/// refuses a value beyond them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointLimits {
    /// Horizontal speed, UGV forward/backward or UAV horizontal (m/s).
    pub max_speed_mps: f64,
    /// UGV turn rate and UAV yaw rate (rad/s).
    pub max_turn_rate_radps: f64,
    /// UAV climb speed (m/s, up).
    pub max_climb_mps: f64,
    /// UAV descent speed (m/s, down).
    pub max_descent_mps: f64,
    /// Highest take-off altitude above home (m), and the highest position
    /// target above the vehicle's EKF origin.
    pub max_altitude_m: f64,
    /// UAV acceleration feed-forward of a trajectory target (m/s²).
    pub max_accel_mps2: f64,
}

#[derive(Debug, Error, PartialEq)]
pub enum EncodeError {
    #[error("{field} = {value} is not a finite number; nothing was sent")]
    NonFinite { field: &'static str, value: f64 },
    #[error("{field} = {value} does not fit in a MAVLink float (f32); nothing was sent")]
    BeyondF32 { field: &'static str, value: f64 },
    #[error("{field} = {value} exceeds the limit {limit_name} = {limit}; nothing was sent (lower the command or raise {limit_name})")]
    OverLimit {
        field: &'static str,
        value: f64,
        limit_name: &'static str,
        limit: f64,
    },
    #[error("limit {limit_name} = {value} must be finite and greater than 0; fix it in the vehicle's limits")]
    BadLimit {
        limit_name: &'static str,
        value: f64,
    },
    #[error("{field} = {value} must be greater than 0; nothing was sent")]
    NotPositive { field: &'static str, value: f64 },
    #[error("{command} is not a command this controller sends")]
    UnknownCommand { command: String },
}

fn check_limit(limit_name: &'static str, value: f64) -> Result<f64, EncodeError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(EncodeError::BadLimit { limit_name, value })
    }
}

fn finite(field: &'static str, value: f64) -> Result<f64, EncodeError> {
    if !value.is_finite() {
        Err(EncodeError::NonFinite { field, value })
    } else if !(value as f32).is_finite() {
        // MAVLink carries f32: beyond its range a finite value goes out as
        // infinity (a 1e300 m/s velocity did, found by fuzzing).
        Err(EncodeError::BeyondF32 { field, value })
    } else {
        Ok(value)
    }
}

fn within(
    field: &'static str,
    value: f64,
    limit_name: &'static str,
    limit: f64,
) -> Result<f64, EncodeError> {
    let value = finite(field, value)?;
    let limit = check_limit(limit_name, limit)?;
    if value.abs() > limit {
        return Err(EncodeError::OverLimit {
            field,
            value,
            limit_name,
            limit,
        });
    }
    Ok(value)
}

fn position_target(
    target: Target,
    frame: apm::MavFrame,
    type_mask: apm::PositionTargetTypemask,
    velocity: Ned,
    yaw_rate_ned_radps: f64,
) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        // ArduPilot ignores time_boot_ms of setpoints.
        time_boot_ms: 0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
        vx: velocity.north() as f32,
        vy: velocity.east() as f32,
        vz: velocity.down() as f32,
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: 0.0,
        yaw_rate: yaw_rate_ned_radps as f32,
        type_mask,
        target_system: target.system_id,
        target_component: target.component_id,
        coordinate_frame: frame,
    })
}

/// The UGV setpoint: forward speed (m/s, negative = reverse) and turn rate
/// ω (rad/s, ENU: positive counter-clockwise, as in the thesis).
/// MAV_FRAME_BODY_NED, vx = speed, vy = 0, yaw_rate = −ω, type_mask 1511.
pub fn encode_ugv_setpoint(
    target: Target,
    speed_mps: f64,
    turn_rate_enu_radps: f64,
    limits: &SetpointLimits,
) -> Result<MavMessage, EncodeError> {
    let speed_mps = within(
        "speed_mps",
        speed_mps,
        "max_speed_mps",
        limits.max_speed_mps,
    )?;
    let turn_rate_enu_radps = within(
        "turn_rate_radps",
        turn_rate_enu_radps,
        "max_turn_rate_radps",
        limits.max_turn_rate_radps,
    )?;
    // In the body frame "north" is forward: vx = speed. MAVLink deprecates
    // BODY_NED for BODY_FRD, but ArduRover's GUIDED handler accepts only
    // frames 1, 7, 8 and 9, so 8 it is.
    #[allow(deprecated)]
    let frame = apm::MavFrame::MAV_FRAME_BODY_NED;
    Ok(position_target(
        target,
        frame,
        ugv_type_mask(),
        Ned::new(speed_mps, 0.0, 0.0),
        yaw_rate_enu_to_ned(turn_rate_enu_radps),
    ))
}

/// A UAV velocity (mission ENU) within the horizontal, climb and descent limits.
fn check_velocity(velocity: Enu, limits: &SetpointLimits) -> Result<(), EncodeError> {
    finite("velocity.east", velocity.east())?;
    finite("velocity.north", velocity.north())?;
    finite("velocity.up", velocity.up())?;
    within(
        "horizontal speed",
        velocity.xy().norm(),
        "max_speed_mps",
        limits.max_speed_mps,
    )?;
    if velocity.up() > 0.0 {
        within(
            "climb speed",
            velocity.up(),
            "max_climb_mps",
            limits.max_climb_mps,
        )?;
    } else {
        within(
            "descent speed",
            velocity.up(),
            "max_descent_mps",
            limits.max_descent_mps,
        )?;
    }
    Ok(())
}

/// The UAV setpoint: velocity in the mission ENU frame (m/s) and yaw rate
/// (rad/s, ENU). MAV_FRAME_LOCAL_NED, type_mask 1479, vz positive down.
pub fn encode_uav_velocity(
    target: Target,
    velocity: Enu,
    yaw_rate_enu_radps: f64,
    limits: &SetpointLimits,
) -> Result<MavMessage, EncodeError> {
    check_velocity(velocity, limits)?;
    let yaw_rate_enu_radps = within(
        "yaw_rate_radps",
        yaw_rate_enu_radps,
        "max_turn_rate_radps",
        limits.max_turn_rate_radps,
    )?;
    Ok(position_target(
        target,
        apm::MavFrame::MAV_FRAME_LOCAL_NED,
        uav_type_mask(),
        velocity.to_ned(),
        yaw_rate_enu_to_ned(yaw_rate_enu_radps),
    ))
}

/// A UAV trajectory target: where the UAV should be now, how it should be
/// moving and accelerating, and which way it should face, for ArduCopter's
/// GUIDED position controller (which tracks position with velocity and
/// acceleration feed-forward, so the command does not depend on a model of
/// the vehicle). MAV_FRAME_LOCAL_NED relative to the vehicle's own EKF
/// origin; type_mask 0: position, velocity, acceleration, yaw and yaw rate
/// all used (the FORCE bit clear: the acceleration is an acceleration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryTarget {
    /// Position in the vehicle's local frame (m, NED from its EKF origin).
    pub position_ned: Ned,
    /// Velocity (m/s, mission ENU).
    pub velocity: Enu,
    /// Acceleration (m/s², mission ENU).
    pub acceleration: Enu,
    /// Heading to hold (ENU, counter-clockwise from east).
    pub yaw_enu_rad: f64,
    /// Yaw rate feed-forward (rad/s, ENU).
    pub yaw_rate_enu_radps: f64,
}

/// Encodes a [`TrajectoryTarget`]; refuses non-finite values, positions
/// beyond [`MAX_LOCAL_POSITION_M`] or above `max_altitude_m`, and velocities
/// or accelerations beyond the limits.
pub fn encode_uav_trajectory(
    target: Target,
    t: &TrajectoryTarget,
    limits: &SetpointLimits,
) -> Result<MavMessage, EncodeError> {
    let p = t.position_ned;
    within(
        "position.north",
        p.north(),
        "MAX_LOCAL_POSITION_M",
        MAX_LOCAL_POSITION_M,
    )?;
    within(
        "position.east",
        p.east(),
        "MAX_LOCAL_POSITION_M",
        MAX_LOCAL_POSITION_M,
    )?;
    finite("position.down", p.down())?;
    if -p.down() > limits.max_altitude_m {
        return Err(EncodeError::OverLimit {
            field: "position.up",
            value: -p.down(),
            limit_name: "max_altitude_m",
            limit: check_limit("max_altitude_m", limits.max_altitude_m)?,
        });
    }
    check_velocity(t.velocity, limits)?;
    let a = t.acceleration;
    finite("acceleration.east", a.east())?;
    finite("acceleration.north", a.north())?;
    finite("acceleration.up", a.up())?;
    within(
        "acceleration",
        a.0.norm(),
        "max_accel_mps2",
        limits.max_accel_mps2,
    )?;
    let yaw = finite("yaw_rad", t.yaw_enu_rad)?;
    let yaw_rate = within(
        "yaw_rate_radps",
        t.yaw_rate_enu_radps,
        "max_turn_rate_radps",
        limits.max_turn_rate_radps,
    )?;
    let v = t.velocity.to_ned();
    let a = t.acceleration.to_ned();
    let yaw_ned = crate::core::frames::YawEnu(yaw).to_ned().0;
    Ok(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
        apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: 0,
            x: p.north() as f32,
            y: p.east() as f32,
            z: p.down() as f32,
            vx: v.north() as f32,
            vy: v.east() as f32,
            vz: v.down() as f32,
            afx: a.north() as f32,
            afy: a.east() as f32,
            afz: a.down() as f32,
            yaw: crate::core::frames::wrap_pi(yaw_ned) as f32,
            yaw_rate: yaw_rate_enu_to_ned(yaw_rate) as f32,
            type_mask: apm::PositionTargetTypemask::empty(),
            target_system: target.system_id,
            target_component: target.component_id,
            coordinate_frame: apm::MavFrame::MAV_FRAME_LOCAL_NED,
        },
    ))
}

/// Telemetry messages the controller asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TelemetryMessage {
    Heartbeat,
    Attitude,
    LocalPositionNed,
    GlobalPositionInt,
    GpsGlobalOrigin,
    ExtendedSysState,
    ObstacleDistance3d,
    SysStatus,
    EkfStatusReport,
}

impl TelemetryMessage {
    /// The MAVLink message id.
    pub fn id(self) -> u32 {
        match self {
            TelemetryMessage::Heartbeat => apm::HEARTBEAT_DATA::ID,
            TelemetryMessage::Attitude => apm::ATTITUDE_DATA::ID,
            TelemetryMessage::LocalPositionNed => apm::LOCAL_POSITION_NED_DATA::ID,
            TelemetryMessage::GlobalPositionInt => apm::GLOBAL_POSITION_INT_DATA::ID,
            TelemetryMessage::GpsGlobalOrigin => apm::GPS_GLOBAL_ORIGIN_DATA::ID,
            TelemetryMessage::ExtendedSysState => apm::EXTENDED_SYS_STATE_DATA::ID,
            TelemetryMessage::ObstacleDistance3d => apm::OBSTACLE_DISTANCE_3D_DATA::ID,
            TelemetryMessage::SysStatus => apm::SYS_STATUS_DATA::ID,
            TelemetryMessage::EkfStatusReport => apm::EKF_STATUS_REPORT_DATA::ID,
        }
    }

    /// The MAVLink message name, for people.
    pub fn name(self) -> &'static str {
        match self {
            TelemetryMessage::Heartbeat => "HEARTBEAT",
            TelemetryMessage::Attitude => "ATTITUDE",
            TelemetryMessage::LocalPositionNed => "LOCAL_POSITION_NED",
            TelemetryMessage::GlobalPositionInt => "GLOBAL_POSITION_INT",
            TelemetryMessage::GpsGlobalOrigin => "GPS_GLOBAL_ORIGIN",
            TelemetryMessage::ExtendedSysState => "EXTENDED_SYS_STATE",
            TelemetryMessage::ObstacleDistance3d => "OBSTACLE_DISTANCE_3D",
            TelemetryMessage::SysStatus => "SYS_STATUS",
            TelemetryMessage::EkfStatusReport => "EKF_STATUS_REPORT",
        }
    }
}

/// A COMMAND_LONG the controller can send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandRequest {
    Arm,
    /// `force` uses ArduPilot's magic number: disarms even in flight.
    Disarm {
        force: bool,
    },
    /// Take off to `altitude_m` above home (ArduCopter, armed in GUIDED).
    Takeoff {
        altitude_m: f64,
    },
    SetMode(VehicleMode),
    SetMessageInterval {
        message: TelemetryMessage,
        rate_hz: f64,
    },
    RequestMessage {
        message: TelemetryMessage,
    },
}

impl CommandRequest {
    /// The command id its COMMAND_ACK will carry.
    pub fn command(&self) -> MavCommand {
        match self {
            CommandRequest::Arm | CommandRequest::Disarm { .. } => MavCommand::ComponentArmDisarm,
            CommandRequest::Takeoff { .. } => MavCommand::NavTakeoff,
            CommandRequest::SetMode(_) => MavCommand::DoSetMode,
            CommandRequest::SetMessageInterval { .. } => MavCommand::SetMessageInterval,
            CommandRequest::RequestMessage { .. } => MavCommand::RequestMessage,
        }
    }
}

/// A COMMAND_LONG. `confirmation` is 0 for the first transmission and counts
/// the retransmissions (MAVLink command protocol).
pub fn encode_command(
    target: Target,
    request: &CommandRequest,
    confirmation: u8,
    limits: &SetpointLimits,
) -> Result<MavMessage, EncodeError> {
    let mut p = [0.0f32; 7];
    match *request {
        CommandRequest::Arm => p[0] = 1.0,
        CommandRequest::Disarm { force } => {
            p[0] = 0.0;
            if force {
                p[1] = FORCE_DISARM_MAGIC;
            }
        }
        CommandRequest::Takeoff { altitude_m } => {
            let altitude_m = within(
                "altitude_m",
                altitude_m,
                "max_altitude_m",
                limits.max_altitude_m,
            )?;
            // As f32 (what MAVLink carries) 1e-300 m is 0 m.
            if altitude_m <= 0.0 || altitude_m as f32 <= 0.0 {
                return Err(EncodeError::NotPositive {
                    field: "altitude_m",
                    value: altitude_m,
                });
            }
            p[6] = altitude_m as f32;
        }
        CommandRequest::SetMode(mode) => {
            p[0] = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32;
            p[1] = mode.custom_mode() as f32;
        }
        CommandRequest::SetMessageInterval { message, rate_hz } => {
            let rate_hz = within(
                "rate_hz",
                rate_hz,
                "MAX_MESSAGE_RATE_HZ",
                MAX_MESSAGE_RATE_HZ,
            )?;
            if rate_hz <= 0.0 {
                return Err(EncodeError::NotPositive {
                    field: "rate_hz",
                    value: rate_hz,
                });
            }
            p[0] = message.id() as f32;
            // The interval is in microseconds.
            p[1] = (1e6 / rate_hz).round() as f32;
        }
        CommandRequest::RequestMessage { message } => p[0] = message.id() as f32,
    }
    let command = request.command();
    let mav_cmd = command
        .to_mav()
        .ok_or_else(|| EncodeError::UnknownCommand {
            command: command.name(),
        })?;
    Ok(MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command: mav_cmd,
        target_system: target.system_id,
        target_component: target.component_id,
        confirmation,
    }))
}

/// What the controller says it is in its HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    OnboardController,
    Gcs,
}

/// The controller's own 1 Hz HEARTBEAT: not an autopilot (INVALID), active.
pub fn encode_controller_heartbeat(kind: ControllerKind) -> MavMessage {
    MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: match kind {
            ControllerKind::OnboardController => apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            ControllerKind::Gcs => apm::MavType::MAV_TYPE_GCS,
        },
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: apm::MavModeFlag::empty(),
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// Farthest a landing-target report may say the target is, m.
pub const MAX_LANDING_TARGET_RANGE_M: f64 = 1000.0;

/// The frame a LANDING_TARGET's position is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandingTargetFrame {
    /// MAV_FRAME_BODY_FRD (12): forward, right, down from the vehicle,
    /// what ArduPilot's precision landing accepts.
    BodyFrd,
    /// Any other MAV_FRAME, by number (its position is not used).
    Other(u32),
}

/// One LANDING_TARGET (149) as a companion computer's camera sends it.
///
/// Conventions (ArduPilot `AC_PrecLand_Companion::handle_msg`): the line of
/// sight in body FRD is `normalize(−tan(angle_y), tan(angle_x), 1)`, so
/// `angle_x` > 0 is a target to the right and `angle_y` > 0 one behind;
/// with a valid position in body FRD it is `position / distance`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingTargetReport {
    /// The sender's timestamp, µs (since its boot, or Unix time).
    pub time_usec: u64,
    /// Angle from the camera axis along the image x (right), rad.
    pub angle_x_rad: f64,
    /// Angle from the camera axis along the image y (towards the tail), rad.
    pub angle_y_rad: f64,
    /// Line-of-sight distance, m (0: unknown).
    pub distance_m: f64,
    /// The target in body FRD (forward, right, down), m, when the report
    /// says its position is valid and in MAV_FRAME_BODY_FRD.
    pub position_body_frd_m: Option<[f64; 3]>,
    pub frame: LandingTargetFrame,
}

/// Decodes a LANDING_TARGET; `Ok(None)` for any other message. Refuses
/// non-finite values, angles beyond ±π/2 (behind the camera), a negative or
/// absurd distance and, with a valid position, a position beyond
/// ±[`MAX_LANDING_TARGET_RANGE_M`] or a distance of 0 (ArduPilot drops those).
pub fn decode_landing_target(msg: &MavMessage) -> Result<Option<LandingTargetReport>, DecodeError> {
    const N: &str = "LANDING_TARGET";
    let MavMessage::LANDING_TARGET(t) = msg else {
        return Ok(None);
    };
    let angle_x_rad = bounded(N, "angle_x", t.angle_x, std::f64::consts::FRAC_PI_2)?;
    let angle_y_rad = bounded(N, "angle_y", t.angle_y, std::f64::consts::FRAC_PI_2)?;
    let distance_m = bounded(N, "distance", t.distance, MAX_LANDING_TARGET_RANGE_M)?;
    if distance_m < 0.0 {
        return Err(DecodeError::Invalid {
            message: N,
            field: "distance",
            value: distance_m,
            reason: "a distance is 0 (unknown) or more",
        });
    }
    let frame = match t.frame {
        apm::MavFrame::MAV_FRAME_BODY_FRD => LandingTargetFrame::BodyFrd,
        other => LandingTargetFrame::Other(other as u32),
    };
    let position_valid = t.position_valid.contains(apm::MavBool::MAV_BOOL_TRUE);
    let position_body_frd_m = if position_valid && frame == LandingTargetFrame::BodyFrd {
        let r = |f, v| bounded(N, f, v, MAX_LANDING_TARGET_RANGE_M);
        let p = [r("x", t.x)?, r("y", t.y)?, r("z", t.z)?];
        if distance_m <= 0.0 {
            return Err(DecodeError::Invalid {
                message: N,
                field: "distance",
                value: distance_m,
                reason: "a valid position needs its distance above 0",
            });
        }
        Some(p)
    } else {
        None
    };
    Ok(Some(LandingTargetReport {
        time_usec: t.time_usec,
        angle_x_rad,
        angle_y_rad,
        distance_m,
        position_body_frd_m,
        frame,
    }))
}

#[cfg(test)]
mod landing_target_tests {
    use super::*;

    fn target() -> apm::LANDING_TARGET_DATA {
        apm::LANDING_TARGET_DATA {
            time_usec: 12_345_000,
            angle_x: -0.2,
            angle_y: 0.1,
            distance: 2.0,
            size_x: 0.1,
            size_y: 0.1,
            target_num: 0,
            frame: apm::MavFrame::MAV_FRAME_BODY_FRD,
            x: -0.2,
            y: -0.4,
            z: 1.94,
            q: [1.0, 0.0, 0.0, 0.0],
            mavtype: apm::LandingTargetType::LANDING_TARGET_TYPE_VISION_FIDUCIAL,
            position_valid: apm::MavBool::MAV_BOOL_TRUE,
        }
    }

    #[test]
    fn a_landing_target_decodes_with_its_position_in_body_frd() {
        let r = decode_landing_target(&MavMessage::LANDING_TARGET(target()))
            .expect("valid")
            .expect("a landing target");
        assert_eq!(r.time_usec, 12_345_000);
        assert_eq!(r.frame, LandingTargetFrame::BodyFrd);
        assert!((r.angle_x_rad + 0.2).abs() < 1e-6 && (r.angle_y_rad - 0.1).abs() < 1e-6);
        assert!((r.distance_m - 2.0).abs() < 1e-6);
        let p = r.position_body_frd_m.expect("valid position");
        assert!(
            (p[0] + 0.2).abs() < 1e-6 && (p[1] + 0.4).abs() < 1e-6 && (p[2] - 1.94).abs() < 1e-6
        );
        // Not valid, or in another frame: angles only.
        let mut t = target();
        t.position_valid = apm::MavBool::MAV_BOOL_FALSE;
        let r = decode_landing_target(&MavMessage::LANDING_TARGET(t))
            .expect("valid")
            .expect("some");
        assert_eq!(r.position_body_frd_m, None);
        let mut t = target();
        t.frame = apm::MavFrame::MAV_FRAME_LOCAL_NED;
        let r = decode_landing_target(&MavMessage::LANDING_TARGET(t))
            .expect("valid")
            .expect("some");
        assert_eq!(
            (r.frame, r.position_body_frd_m),
            (LandingTargetFrame::Other(1), None)
        );
        // Any other message is not one.
        let hb = MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default());
        assert_eq!(decode_landing_target(&hb).expect("fine"), None);
    }

    #[test]
    fn a_landing_target_with_nan_or_absurd_values_is_refused_by_field() {
        type Spoil = fn(&mut apm::LANDING_TARGET_DATA);
        let cases: [(Spoil, &str); 7] = [
            (|t| t.angle_x = f32::NAN, "angle_x"),
            (|t| t.angle_y = 2.0, "angle_y"),
            (|t| t.distance = f32::INFINITY, "distance"),
            (|t| t.distance = -1.0, "distance"),
            (|t| t.x = f32::NAN, "x"),
            (|t| t.z = 1e30, "z"),
            (|t| t.distance = 0.0, "distance"),
        ];
        for (spoil, field) in cases {
            let mut t = target();
            spoil(&mut t);
            let err = decode_landing_target(&MavMessage::LANDING_TARGET(t)).unwrap_err();
            assert_eq!(err.message(), "LANDING_TARGET");
            assert!(
                err.to_string()
                    .starts_with(&format!("LANDING_TARGET.{field} = ")),
                "{err}"
            );
        }
        // NaN in the position is fine when the position is not valid.
        let mut t = target();
        t.position_valid = apm::MavBool::MAV_BOOL_FALSE;
        t.x = f32::NAN;
        assert!(decode_landing_target(&MavMessage::LANDING_TARGET(t)).is_ok());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const TARGET: Target = Target {
        system_id: 1,
        component_id: AUTOPILOT_COMPONENT_ID,
    };
    const LIMITS: SetpointLimits = SetpointLimits {
        max_speed_mps: 1.0,
        max_turn_rate_radps: 1.5,
        max_climb_mps: 1.0,
        max_descent_mps: 0.5,
        max_altitude_m: 10.0,
        max_accel_mps2: 2.0,
    };

    #[test]
    fn obstacle_sectors_decode_returns_unknowns_and_frames() {
        let mut distances = [u16::MAX; 72];
        distances[0] = 150; // 1.5 m straight ahead
        distances[1] = 1001; // beyond max_distance: nothing there
        distances[2] = 5; // under min_distance: not a reading
        let msg = |frame| {
            MavMessage::OBSTACLE_DISTANCE(apm::OBSTACLE_DISTANCE_DATA {
                time_usec: 0,
                distances,
                min_distance: 10,
                max_distance: 1000,
                sensor_type: apm::MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
                increment: 5,
                increment_f: 0.0,
                angle_offset: -10.0,
                frame,
            })
        };
        let Ok(Some(Decoded::ObstacleSectors(o))) = decode(&msg(apm::MavFrame::MAV_FRAME_BODY_FRD))
        else {
            panic!("not decoded");
        };
        assert!(!o.north_aligned);
        assert_eq!(o.distances_m[0], Some(1.5));
        assert_eq!(&o.distances_m[1..4], &[None, None, None]);
        assert!((o.increment_rad - 5f64.to_radians()).abs() < 1e-12);
        assert!((o.angle_offset_rad + 10f64.to_radians()).abs() < 1e-9);
        assert!(matches!(
            decode(&msg(apm::MavFrame::MAV_FRAME_GLOBAL)),
            Ok(Some(Decoded::ObstacleSectors(ObstacleSectors {
                north_aligned: true,
                ..
            })))
        ));
        assert!(decode(&msg(apm::MavFrame::MAV_FRAME_LOCAL_ENU)).is_err());
    }

    #[test]
    fn trajectory_targets_are_local_ned_with_every_field_used() {
        let t = TrajectoryTarget {
            position_ned: Ned::new(1.0, 2.0, -3.0),
            velocity: Enu::new(0.5, -0.25, 0.1),
            acceleration: Enu::new(0.2, 0.3, 0.0),
            yaw_enu_rad: 0.0,
            yaw_rate_enu_radps: 0.5,
        };
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) =
            encode_uav_trajectory(TARGET, &t, &LIMITS).expect("within limits")
        else {
            panic!("not a position target");
        };
        assert_eq!(sp.coordinate_frame, apm::MavFrame::MAV_FRAME_LOCAL_NED);
        assert!(
            sp.type_mask.is_empty(),
            "position, velocity, acceleration, yaw and yaw rate"
        );
        assert_eq!((sp.x, sp.y, sp.z), (1.0, 2.0, -3.0));
        // ENU (e, n, u) velocity → NED (n, e, −u).
        assert_eq!((sp.vx, sp.vy, sp.vz), (-0.25, 0.5, -0.1));
        assert_eq!((sp.afx, sp.afy, sp.afz), (0.3, 0.2, 0.0));
        // Facing east (ENU 0) is NED yaw π/2; an ENU (left) turn is NED negative.
        assert!((f64::from(sp.yaw) - PI / 2.0).abs() < 1e-6);
        assert!((f64::from(sp.yaw_rate) + 0.5).abs() < 1e-6);
        // Refusals: NaN anywhere, too high, too fast, accelerating too hard.
        let bad = |f: &dyn Fn(&mut TrajectoryTarget)| {
            let mut b = t;
            f(&mut b);
            encode_uav_trajectory(TARGET, &b, &LIMITS).is_err()
        };
        assert!(bad(&|b| b.position_ned = Ned::new(f64::NAN, 0.0, 0.0)));
        assert!(bad(&|b| b.position_ned = Ned::new(0.0, 0.0, -11.0)));
        assert!(bad(&|b| b.velocity = Enu::new(2.0, 0.0, 0.0)));
        assert!(bad(&|b| b.acceleration = Enu::new(0.0, 0.0, 2.5)));
        assert!(bad(&|b| b.yaw_enu_rad = f64::INFINITY));
    }

    fn heartbeat(mavtype: apm::MavType, custom_mode: u32, armed: bool) -> MavMessage {
        let mut base_mode = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base_mode |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode,
            mavtype,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode,
            system_status: apm::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn decoded(msg: &MavMessage) -> Decoded {
        match decode(msg) {
            Ok(Some(d)) => d,
            other => panic!("expected a decoded message, got {other:?}"),
        }
    }

    fn set_position_target(msg: &MavMessage) -> &apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => d,
            other => panic!("expected SET_POSITION_TARGET_LOCAL_NED, got {other:?}"),
        }
    }

    fn command_long(msg: &MavMessage) -> &apm::COMMAND_LONG_DATA {
        match msg {
            MavMessage::COMMAND_LONG(d) => d,
            other => panic!("expected COMMAND_LONG, got {other:?}"),
        }
    }

    #[test]
    fn type_masks_are_the_documented_numbers() {
        // 1511 = x,y,z (1+2+4) + vz (32) + ax,ay,az (64+128+256) + yaw (1024).
        assert_eq!(
            ugv_type_mask().bits(),
            1 + 2 + 4 + 32 + 64 + 128 + 256 + 1024
        );
        assert_eq!(ugv_type_mask().bits(), 1511);
        // 1479 = x,y,z + ax,ay,az + yaw: vx, vy, vz and yaw_rate are used.
        assert_eq!(uav_type_mask().bits(), 1 + 2 + 4 + 64 + 128 + 256 + 1024);
        assert_eq!(uav_type_mask().bits(), 1479);
        for mask in [ugv_type_mask(), uav_type_mask()] {
            // ArduRover refuses a mask without the acceleration-ignore bits.
            assert!(mask.contains(
                apm::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE
                    | apm::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE
                    | apm::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            ));
            assert!(!mask
                .contains(apm::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE));
        }
    }

    #[test]
    fn heartbeat_decodes_modes_per_vehicle_family() {
        let rover = decoded(&heartbeat(apm::MavType::MAV_TYPE_GROUND_ROVER, 15, true));
        assert_eq!(
            rover,
            Decoded::Heartbeat(Heartbeat {
                vehicle_type: VehicleType::Rover,
                autopilot: Autopilot::ArduPilot,
                armed: true,
                mode: VehicleMode::Rover(RoverMode::Guided),
            })
        );
        // The same number 15 is not GUIDED on a copter.
        let Decoded::Heartbeat(copter) =
            decoded(&heartbeat(apm::MavType::MAV_TYPE_QUADROTOR, 15, false))
        else {
            panic!("not a heartbeat");
        };
        assert_eq!(copter.mode, VehicleMode::Unknown { custom_mode: 15 });
        assert!(!copter.armed);
        for (n, m) in [
            (0, CopterMode::Stabilize),
            (3, CopterMode::Auto),
            (4, CopterMode::Guided),
            (5, CopterMode::Loiter),
            (6, CopterMode::Rtl),
            (9, CopterMode::Land),
            (17, CopterMode::Brake),
        ] {
            assert_eq!(CopterMode::from_custom_mode(n), Some(m));
            assert_eq!(m.custom_mode(), n);
        }
        for (n, m) in [
            (0, RoverMode::Manual),
            (4, RoverMode::Hold),
            (10, RoverMode::Auto),
            (11, RoverMode::Rtl),
            (15, RoverMode::Guided),
        ] {
            assert_eq!(RoverMode::from_custom_mode(n), Some(m));
            assert_eq!(m.custom_mode(), n);
        }
        assert!(VehicleMode::Rover(RoverMode::Guided).fits(VehicleType::Rover));
        assert!(!VehicleMode::Rover(RoverMode::Guided).fits(VehicleType::Copter));
    }

    #[test]
    fn local_position_keeps_ned_and_rejects_nan_or_huge() {
        let mut d = apm::LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1234,
            x: 1.0,
            y: 2.0,
            z: -3.0,
            vx: 0.1,
            vy: 0.2,
            vz: -0.3,
        };
        let ok = decoded(&MavMessage::LOCAL_POSITION_NED(d.clone()));
        let Decoded::LocalPosition(p) = ok else {
            panic!("not a local position")
        };
        assert_eq!(p.time_boot_ms, 1234);
        assert_eq!(p.position_ned, Ned::new(1.0, 2.0, -3.0));
        assert!((p.velocity_ned.down() + 0.3).abs() < 1e-6);
        d.y = f32::NAN;
        let err = decode(&MavMessage::LOCAL_POSITION_NED(d.clone())).expect_err("NaN y");
        assert!(matches!(err, DecodeError::NonFinite { field: "y", .. }));
        d.y = 3.0e7;
        let err = decode(&MavMessage::LOCAL_POSITION_NED(d.clone())).expect_err("huge y");
        assert!(err.to_string().contains("LOCAL_POSITION_NED.y"));
        d.y = 0.0;
        d.vz = f32::INFINITY;
        assert!(decode(&MavMessage::LOCAL_POSITION_NED(d)).is_err());
    }

    #[test]
    fn attitude_wraps_yaw_and_rejects_garbage() {
        let mut a = apm::ATTITUDE_DATA {
            time_boot_ms: 5,
            roll: 0.1,
            pitch: -0.2,
            yaw: 3.0 * std::f32::consts::FRAC_PI_2,
            rollspeed: 0.0,
            pitchspeed: 0.0,
            yawspeed: 0.4,
        };
        let Decoded::Attitude(att) = decoded(&MavMessage::ATTITUDE(a.clone())) else {
            panic!("not an attitude")
        };
        assert!((att.yaw_ned.0 + PI / 2.0).abs() < 1e-6);
        assert!((att.yaw_rate_ned_radps - 0.4).abs() < 1e-6);
        a.yaw = f32::NAN;
        assert!(decode(&MavMessage::ATTITUDE(a.clone())).is_err());
        a.yaw = 0.0;
        a.yawspeed = 1.0e6;
        assert!(decode(&MavMessage::ATTITUDE(a)).is_err());
    }

    #[test]
    fn global_position_and_origin_convert_dege7_and_mm() {
        let g = apm::GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 9,
            lat: -229_000_000,
            lon: -432_000_000,
            alt: 12_345,
            relative_alt: 2_500,
            vx: 150,
            vy: -50,
            vz: 10,
            hdg: 9_000,
        };
        let Decoded::GlobalPosition(p) = decoded(&MavMessage::GLOBAL_POSITION_INT(g.clone()))
        else {
            panic!("not a global position")
        };
        assert!((p.point.lat_deg + 22.9).abs() < 1e-9);
        assert!((p.point.lon_deg + 43.2).abs() < 1e-9);
        assert!((p.point.alt_m - 12.345).abs() < 1e-9);
        assert!((p.relative_alt_m - 2.5).abs() < 1e-9);
        assert!((p.velocity_ned.north() - 1.5).abs() < 1e-6);
        assert!((p.heading_ned.map(|h| h.0).unwrap_or(0.0) - PI / 2.0).abs() < 1e-9);
        let unknown = apm::GLOBAL_POSITION_INT_DATA {
            hdg: u16::MAX,
            ..g.clone()
        };
        let Decoded::GlobalPosition(u) = decoded(&MavMessage::GLOBAL_POSITION_INT(unknown)) else {
            panic!("not a global position")
        };
        assert_eq!(u.heading_ned, None);
        // lat = lon = 0: ArduPilot has no position yet.
        let none = apm::GLOBAL_POSITION_INT_DATA {
            lat: 0,
            lon: 0,
            ..g.clone()
        };
        assert_eq!(decode(&MavMessage::GLOBAL_POSITION_INT(none)), Ok(None));
        let bad = apm::GLOBAL_POSITION_INT_DATA {
            lat: 1_000_000_000,
            ..g
        };
        assert!(decode(&MavMessage::GLOBAL_POSITION_INT(bad)).is_err());

        let o = apm::GPS_GLOBAL_ORIGIN_DATA {
            latitude: 473_977_420,
            longitude: 85_455_940,
            altitude: 488_000,
            time_usec: 0,
        };
        let Decoded::EkfOrigin(origin) = decoded(&MavMessage::GPS_GLOBAL_ORIGIN(o)) else {
            panic!("not an origin")
        };
        assert!((origin.lat_deg - 47.397742).abs() < 1e-9);
        assert!((origin.lon_deg - 8.545594).abs() < 1e-9);
        assert!((origin.alt_m - 488.0).abs() < 1e-9);
    }

    #[test]
    fn statustext_loses_its_escape_sequences() {
        let mut text = [0u8; 50];
        let raw = b"PreArm: \x1b[2J\x1b[31mcleared";
        text[..raw.len()].copy_from_slice(raw);
        let msg = MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
            severity: apm::MavSeverity::MAV_SEVERITY_EMERGENCY,
            text: text.into(),
            ..Default::default()
        });
        let Decoded::StatusText(s) = decoded(&msg) else {
            panic!("not a statustext")
        };
        assert!(!s.text.chars().any(char::is_control), "{:?}", s.text);
        assert!(s.text.starts_with("PreArm: "), "{:?}", s.text);
        assert_eq!(s.severity, Severity::Emergency);
    }

    #[test]
    fn landed_state_ack_and_statustext() {
        let s = apm::EXTENDED_SYS_STATE_DATA {
            vtol_state: apm::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: apm::MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        };
        assert_eq!(
            decoded(&MavMessage::EXTENDED_SYS_STATE(s)),
            Decoded::LandedState(Some(LandedState::Takeoff))
        );
        let ack = apm::COMMAND_ACK_DATA {
            command: apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            result: apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            progress: 0,
            result_param2: 0,
            target_system: 255,
            target_component: 190,
        };
        assert_eq!(
            decoded(&MavMessage::COMMAND_ACK(ack)),
            Decoded::CommandAck(CommandAck {
                command: MavCommand::ComponentArmDisarm,
                result: CommandResult::TemporarilyRejected,
                target_system: Some(255),
            })
        );
        let text = apm::STATUSTEXT_DATA {
            severity: apm::MavSeverity::MAV_SEVERITY_CRITICAL,
            text: "PreArm: EKF origin not set".into(),
            id: 0,
            chunk_seq: 0,
        };
        assert_eq!(
            decoded(&MavMessage::STATUSTEXT(text)),
            Decoded::StatusText(StatusText {
                severity: Severity::Critical,
                text: "PreArm: EKF origin not set".into(),
            })
        );
    }

    #[test]
    fn obstacle_frames_and_ranges() {
        let o = apm::OBSTACLE_DISTANCE_3D_DATA {
            time_boot_ms: 3,
            x: 2.0,
            y: -0.5,
            z: 0.0,
            min_distance: 0.2,
            max_distance: 10.0,
            obstacle_id: 7,
            sensor_type: apm::MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
            frame: apm::MavFrame::MAV_FRAME_BODY_FRD,
        };
        let Decoded::Obstacle(r) = decoded(&MavMessage::OBSTACLE_DISTANCE_3D(o.clone())) else {
            panic!("not an obstacle")
        };
        assert_eq!(r.obstacle_id, 7);
        assert_eq!(
            r.position,
            ObstaclePosition::BodyFrd(Frd::new(2.0, -0.5, 0.0))
        );
        let local = apm::OBSTACLE_DISTANCE_3D_DATA {
            frame: apm::MavFrame::MAV_FRAME_LOCAL_NED,
            ..o.clone()
        };
        let Decoded::Obstacle(l) = decoded(&MavMessage::OBSTACLE_DISTANCE_3D(local)) else {
            panic!("not an obstacle")
        };
        assert_eq!(
            l.position,
            ObstaclePosition::LocalNed(Ned::new(2.0, -0.5, 0.0))
        );
        let global = apm::OBSTACLE_DISTANCE_3D_DATA {
            frame: apm::MavFrame::MAV_FRAME_GLOBAL,
            ..o.clone()
        };
        assert!(decode(&MavMessage::OBSTACLE_DISTANCE_3D(global)).is_err());
        let nan = apm::OBSTACLE_DISTANCE_3D_DATA {
            x: f32::NAN,
            ..o.clone()
        };
        assert!(decode(&MavMessage::OBSTACLE_DISTANCE_3D(nan)).is_err());
        let inverted = apm::OBSTACLE_DISTANCE_3D_DATA {
            min_distance: 5.0,
            max_distance: 1.0,
            ..o
        };
        assert!(decode(&MavMessage::OBSTACLE_DISTANCE_3D(inverted)).is_err());
    }

    #[test]
    fn unused_messages_are_not_errors() {
        let msg = MavMessage::SYSTEM_TIME(apm::SYSTEM_TIME_DATA::DEFAULT);
        assert_eq!(decode(&msg), Ok(None));
    }

    #[test]
    fn ugv_setpoint_is_body_frame_speed_and_negated_turn_rate() {
        let msg = encode_ugv_setpoint(TARGET, 0.4, 0.3, &LIMITS).expect("within limits");
        let d = set_position_target(&msg);
        assert_eq!(d.coordinate_frame as u32, 8);
        assert_eq!(d.type_mask.bits(), 1511);
        assert_eq!((d.vx, d.vy, d.vz), (0.4, 0.0, 0.0));
        // ω = +0.3 rad/s counter-clockwise is −0.3 rad/s in NED.
        assert_eq!(d.yaw_rate, -0.3);
        assert_eq!((d.target_system, d.target_component), (1, 1));
        // Reverse is a negative speed, not a refusal.
        let back = encode_ugv_setpoint(TARGET, -0.4, 0.0, &LIMITS).expect("reverse");
        assert_eq!(set_position_target(&back).vx, -0.4);
    }

    #[test]
    fn ugv_setpoint_refusals() {
        let e = encode_ugv_setpoint(TARGET, f64::NAN, 0.0, &LIMITS).expect_err("NaN speed");
        assert!(matches!(
            e,
            EncodeError::NonFinite {
                field: "speed_mps",
                ..
            }
        ));
        let e = encode_ugv_setpoint(TARGET, 1.5, 0.0, &LIMITS).expect_err("too fast");
        assert!(e.to_string().contains("max_speed_mps = 1"), "{e}");
        let e = encode_ugv_setpoint(TARGET, 0.1, -2.0, &LIMITS).expect_err("turns too fast");
        assert!(matches!(
            e,
            EncodeError::OverLimit {
                field: "turn_rate_radps",
                ..
            }
        ));
        let e = encode_ugv_setpoint(TARGET, 0.1, f64::INFINITY, &LIMITS).expect_err("inf");
        assert!(matches!(e, EncodeError::NonFinite { .. }));
        let broken = SetpointLimits {
            max_speed_mps: f64::NAN,
            ..LIMITS
        };
        let e = encode_ugv_setpoint(TARGET, 0.1, 0.0, &broken).expect_err("NaN limit");
        assert!(matches!(
            e,
            EncodeError::BadLimit {
                limit_name: "max_speed_mps",
                ..
            }
        ));
    }

    #[test]
    fn uav_velocity_is_local_ned_with_z_down() {
        let msg = encode_uav_velocity(TARGET, Enu::new(0.5, -0.25, 0.8), -0.2, &LIMITS)
            .expect("within limits");
        let d = set_position_target(&msg);
        assert_eq!(d.coordinate_frame as u32, 1);
        assert_eq!(d.type_mask.bits(), 1479);
        // NED: north = ENU y, east = ENU x, down = −up.
        assert_eq!((d.vx, d.vy, d.vz), (-0.25, 0.5, -0.8));
        assert_eq!(d.yaw_rate, 0.2);
    }

    #[test]
    fn uav_velocity_refusals() {
        let fast = Enu::new(0.8, 0.8, 0.0); // 1.13 m/s horizontal > 1.0
        assert!(matches!(
            encode_uav_velocity(TARGET, fast, 0.0, &LIMITS),
            Err(EncodeError::OverLimit {
                limit_name: "max_speed_mps",
                ..
            })
        ));
        assert!(matches!(
            encode_uav_velocity(TARGET, Enu::new(0.0, 0.0, 1.2), 0.0, &LIMITS),
            Err(EncodeError::OverLimit {
                limit_name: "max_climb_mps",
                ..
            })
        ));
        assert!(matches!(
            encode_uav_velocity(TARGET, Enu::new(0.0, 0.0, -0.6), 0.0, &LIMITS),
            Err(EncodeError::OverLimit {
                limit_name: "max_descent_mps",
                ..
            })
        ));
        assert!(matches!(
            encode_uav_velocity(TARGET, Enu::new(f64::NAN, 0.0, 0.0), 0.0, &LIMITS),
            Err(EncodeError::NonFinite {
                field: "velocity.east",
                ..
            })
        ));
        assert!(matches!(
            encode_uav_velocity(TARGET, Enu::default(), 3.0, &LIMITS),
            Err(EncodeError::OverLimit {
                field: "yaw_rate_radps",
                ..
            })
        ));
        assert!(encode_uav_velocity(TARGET, Enu::default(), f64::NAN, &LIMITS).is_err());
    }

    #[test]
    fn arm_disarm_and_takeoff_commands() {
        let arm = encode_command(TARGET, &CommandRequest::Arm, 0, &LIMITS).expect("arm");
        let c = command_long(&arm);
        assert_eq!(c.command as u32, 400);
        assert_eq!((c.param1, c.param2, c.confirmation), (1.0, 0.0, 0));
        let disarm = encode_command(TARGET, &CommandRequest::Disarm { force: false }, 2, &LIMITS)
            .expect("disarm");
        assert_eq!(command_long(&disarm).param1, 0.0);
        assert_eq!(command_long(&disarm).confirmation, 2);
        let forced = encode_command(TARGET, &CommandRequest::Disarm { force: true }, 0, &LIMITS)
            .expect("force disarm");
        assert_eq!(command_long(&forced).param2, 21196.0);

        let takeoff = CommandRequest::Takeoff { altitude_m: 2.5 };
        let t = encode_command(TARGET, &takeoff, 0, &LIMITS).expect("takeoff");
        assert_eq!(command_long(&t).command as u32, 22);
        assert_eq!(command_long(&t).param7, 2.5);
        for bad in [f64::NAN, 0.0, -1.0, 11.0] {
            let r = encode_command(
                TARGET,
                &CommandRequest::Takeoff { altitude_m: bad },
                0,
                &LIMITS,
            );
            assert!(r.is_err(), "takeoff to {bad} m must be refused");
        }
    }

    #[test]
    fn set_mode_and_message_interval_commands() {
        let m = CommandRequest::SetMode(CopterMode::Land.into());
        let c = encode_command(TARGET, &m, 0, &LIMITS).expect("set mode");
        let c = command_long(&c);
        assert_eq!(c.command as u32, 176);
        // param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 = custom mode.
        assert_eq!((c.param1, c.param2), (1.0, 9.0));

        let i = CommandRequest::SetMessageInterval {
            message: TelemetryMessage::LocalPositionNed,
            rate_hz: 20.0,
        };
        let c = encode_command(TARGET, &i, 0, &LIMITS).expect("interval");
        let c = command_long(&c);
        assert_eq!(c.command as u32, 511);
        assert_eq!((c.param1, c.param2), (32.0, 50_000.0));
        for bad in [0.0, -5.0, f64::NAN, 1000.0] {
            let r = encode_command(
                TARGET,
                &CommandRequest::SetMessageInterval {
                    message: TelemetryMessage::Attitude,
                    rate_hz: bad,
                },
                0,
                &LIMITS,
            );
            assert!(r.is_err(), "rate {bad} Hz must be refused");
        }

        let r = CommandRequest::RequestMessage {
            message: TelemetryMessage::GpsGlobalOrigin,
        };
        let c = encode_command(TARGET, &r, 0, &LIMITS).expect("request");
        assert_eq!(command_long(&c).command as u32, 512);
        assert_eq!(command_long(&c).param1, 49.0);
        assert_eq!(TelemetryMessage::ExtendedSysState.id(), 245);
        assert_eq!(TelemetryMessage::ObstacleDistance3d.id(), 11037);
    }

    #[test]
    fn controller_heartbeat_is_not_an_autopilot() {
        for (kind, mavtype) in [
            (ControllerKind::Gcs, 6),
            (ControllerKind::OnboardController, 18),
        ] {
            let MavMessage::HEARTBEAT(hb) = encode_controller_heartbeat(kind) else {
                panic!("not a heartbeat")
            };
            assert_eq!(hb.mavtype as u32, mavtype);
            assert_eq!(hb.autopilot as u32, 8);
            assert!(hb.base_mode.is_empty());
        }
    }
}
