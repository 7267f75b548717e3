//! Messages in: a `MavMessage` from a vehicle to a [`Decoded`] value, or a
//! [`DecodeError`] when a field is NaN or absurd.

use super::*;

/// A value checked to be finite and within ±limit.
pub(super) fn bounded(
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
        M::HOME_POSITION(h) => Decoded::Home(geo_point(
            "HOME_POSITION",
            h.latitude,
            h.longitude,
            h.altitude,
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
                battery_pct: (0..=100)
                    .contains(&st.battery_remaining)
                    .then_some(f64::from(st.battery_remaining)),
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
        M::PARAM_VALUE(_) => return Ok(decode_param_value(msg)?.map(Decoded::ParamValue)),
        _ => return Ok(None),
    };
    Ok(Some(decoded))
}
