//! The domain types the codec decodes into and encodes from.

use super::*;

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
    DoSetHome,
    Other(u32),
}

impl MavCommand {
    pub(super) fn from_mav(cmd: apm::MavCmd) -> MavCommand {
        match cmd {
            apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => MavCommand::ComponentArmDisarm,
            apm::MavCmd::MAV_CMD_NAV_TAKEOFF => MavCommand::NavTakeoff,
            apm::MavCmd::MAV_CMD_DO_SET_MODE => MavCommand::DoSetMode,
            apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => MavCommand::SetMessageInterval,
            apm::MavCmd::MAV_CMD_REQUEST_MESSAGE => MavCommand::RequestMessage,
            apm::MavCmd::MAV_CMD_DO_SET_HOME => MavCommand::DoSetHome,
            other => MavCommand::Other(other as u32),
        }
    }

    pub(super) fn to_mav(self) -> Option<apm::MavCmd> {
        Some(match self {
            MavCommand::ComponentArmDisarm => apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavCommand::NavTakeoff => apm::MavCmd::MAV_CMD_NAV_TAKEOFF,
            MavCommand::DoSetMode => apm::MavCmd::MAV_CMD_DO_SET_MODE,
            MavCommand::SetMessageInterval => apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavCommand::RequestMessage => apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
            MavCommand::DoSetHome => apm::MavCmd::MAV_CMD_DO_SET_HOME,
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
            MavCommand::DoSetHome => "MAV_CMD_DO_SET_HOME".into(),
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
    pub(super) fn from_mav(r: apm::MavResult) -> CommandResult {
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
    /// PARAM_VALUE: one of the vehicle's parameters.
    ParamValue(ParamValue),
    /// HOME_POSITION: where the vehicle's RTL goes.
    Home(GeoPoint),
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SysStatus {
    /// MAV_SYS_STATUS_PREARM_CHECK: `Some(true)` when the autopilot's pre-arm
    /// checks pass, `Some(false)` while they fail, `None` when it does not
    /// report them (not every firmware sets the bit).
    pub prearm_ok: Option<bool>,
    /// The battery's charge left (%), when the autopilot knows it
    /// (battery_remaining = −1: unknown).
    pub battery_pct: Option<f64>,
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
