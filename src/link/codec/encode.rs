//! Setpoints and commands out: domain values within the vehicle's
//! [`SetpointLimits`] to the `MavMessage` to send, or an [`EncodeError`].

use super::*;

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
    #[error(
        "{name:?} is not a parameter id (1 to 16 printable ASCII characters); nothing was sent"
    )]
    BadParamName { name: String },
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
    HomePosition,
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
            TelemetryMessage::HomePosition => apm::HOME_POSITION_DATA::ID,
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
            TelemetryMessage::HomePosition => "HOME_POSITION",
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
    /// Move the UAV's home (its RTL's destination) to `at` (COMMAND_INT).
    SetHome {
        at: crate::link::frame::GeoPoint,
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
            CommandRequest::SetHome { .. } => MavCommand::DoSetHome,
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
        CommandRequest::SetHome { at } => {
            for (field, value) in [
                ("home latitude", at.lat_deg),
                ("home longitude", at.lon_deg),
                ("home altitude", at.alt_m),
            ] {
                if !value.is_finite() {
                    return Err(EncodeError::NonFinite { field, value });
                }
            }
            if at.lat_deg.abs() > 90.0 || at.lon_deg.abs() > 180.0 {
                return Err(EncodeError::OverLimit {
                    field: "home latitude/longitude",
                    value: at.lat_deg.abs().max(at.lon_deg.abs()),
                    limit_name: "90° / 180°",
                    limit: 180.0,
                });
            }
            return Ok(super::encode_set_home(target, at));
        }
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
