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
        assert!(
            !mask.contains(apm::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
        );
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
    let Decoded::GlobalPosition(p) = decoded(&MavMessage::GLOBAL_POSITION_INT(g.clone())) else {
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

fn param_value(name: &str, value: f32, param_type: apm::MavParamType) -> MavMessage {
    MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
        param_value: value,
        param_count: 1354,
        param_index: 7,
        param_id: name.into(),
        param_type,
    })
}

#[test]
fn a_parameter_is_asked_for_by_name() {
    let Ok(MavMessage::PARAM_REQUEST_READ(r)) = encode_param_request_read(TARGET, "MAV_GCS_SYSID")
    else {
        panic!("not encoded");
    };
    assert_eq!(r.param_index, -1);
    assert_eq!(
        (r.target_system, r.target_component),
        (1, AUTOPILOT_COMPONENT_ID)
    );
    assert_eq!(r.param_id.to_str(), Ok("MAV_GCS_SYSID"));
    // 16 characters fill the id without a NUL; 17 do not fit.
    let Ok(MavMessage::PARAM_REQUEST_READ(r)) =
        encode_param_request_read(TARGET, "ABCDEFGHIJKLMNOP")
    else {
        panic!("not encoded");
    };
    assert_eq!(&r.param_id[..], b"ABCDEFGHIJKLMNOP");
    for bad in ["", "ABCDEFGHIJKLMNOPQ", "FS GCS", "FS_\u{1b}"] {
        assert!(
            matches!(
                encode_param_request_read(TARGET, bad),
                Err(EncodeError::BadParamName { .. })
            ),
            "{bad:?}"
        );
    }
}

#[test]
fn parameter_values_decode_typed() {
    use apm::MavParamType as T;
    // ArduPilot sends an integer parameter as the float of the integer.
    let d = decode(&param_value(
        "MAV_GCS_SYSID",
        255.0,
        T::MAV_PARAM_TYPE_INT16,
    ));
    assert_eq!(
        d,
        Ok(Some(Decoded::ParamValue(ParamValue {
            name: "MAV_GCS_SYSID".into(),
            value: ParamNumber::Integer(255),
        })))
    );
    let d = decode(&param_value(
        "FS_GCS_TIMEOUT",
        5.5,
        T::MAV_PARAM_TYPE_REAL32,
    ));
    assert_eq!(
        d,
        Ok(Some(Decoded::ParamValue(ParamValue {
            name: "FS_GCS_TIMEOUT".into(),
            value: ParamNumber::Real(5.5),
        })))
    );
    // A full 16-character id has no NUL.
    let Ok(Some(Decoded::ParamValue(p))) = decode(&param_value(
        "ABCDEFGHIJKLMNOP",
        1.0,
        T::MAV_PARAM_TYPE_UINT8,
    )) else {
        panic!("not decoded");
    };
    assert_eq!(p.name, "ABCDEFGHIJKLMNOP");
    assert_eq!(p.value.integer(), Some(1));
}

#[test]
fn absurd_parameter_values_are_refused() {
    use apm::MavParamType as T;
    for (name, value, t) in [
        ("FS_GCS_TIMEOUT", f32::NAN, T::MAV_PARAM_TYPE_REAL32),
        ("FS_GCS_ENABLE", f32::INFINITY, T::MAV_PARAM_TYPE_INT8),
        // Not a whole number, or beyond its type.
        ("FS_GCS_ENABLE", 1.5, T::MAV_PARAM_TYPE_INT8),
        ("FS_GCS_ENABLE", 300.0, T::MAV_PARAM_TYPE_INT8),
        ("MAV_GCS_SYSID", -1.0, T::MAV_PARAM_TYPE_UINT8),
        // A byte-wise integer 1 (PX4's encoding) is a denormal float.
        ("MAV_OPTIONS", f32::from_bits(1), T::MAV_PARAM_TYPE_INT32),
        ("", 1.0, T::MAV_PARAM_TYPE_INT8),
        ("FS\u{1b}[31m", 1.0, T::MAV_PARAM_TYPE_INT8),
    ] {
        let d = decode(&param_value(name, value, t));
        assert!(d.is_err(), "{name:?} = {value} ({t:?}): {d:?}");
    }
}
