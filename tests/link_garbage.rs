//! The link layer against hostile input and against a fake vehicle.
//!
//! Garbage (random bytes, truncated frames, bad CRCs, frames from unknown
//! system ids, valid frames with NaN or absurd values, valid-CRC frames with
//! bad enum values) goes through a real UDP socket into a `VehicleLink` and
//! through `mavlink::MavlinkReader` on a byte buffer. Nothing may panic, the
//! telemetry must never hold a NaN or absurd value, and the counters count.
//!
//! A fake vehicle (its own UdpSocket speaking MAVLink 2) checks arming,
//! refusals, lost acks and the mode-change wait.

use mavlink::dialects::ardupilotmega as apm;
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader, MessageData};
use proptest::prelude::*;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tandem::link::codec::{self, CopterMode, Decoded, RoverMode, SetpointLimits, VehicleMode};
use tandem::link::connection::Endpoint;
use tandem::link::vehicle::{LinkConfig, LinkError, Telemetry, VehicleLink};
use tokio::net::UdpSocket;
use tokio::task::JoinHandle;

const VEHICLE_SYSID: u8 = 1;
/// Every wait in these tests ends within this.
const WAIT: Duration = Duration::from_secs(5);

fn limits() -> SetpointLimits {
    SetpointLimits {
        max_speed_mps: 1.0,
        max_turn_rate_radps: 1.5,
        max_climb_mps: 1.0,
        max_descent_mps: 0.5,
        max_altitude_m: 10.0,
    }
}

fn frame(system_id: u8, msg: &apm::MavMessage) -> Vec<u8> {
    let mut out = Vec::new();
    let header = MavHeader {
        system_id: u32::from(system_id),
        component_id: 1,
        sequence: 0,
    };
    mavlink::write_v2_msg(&mut out, header, msg).expect("writing to a Vec cannot fail");
    out
}

fn heartbeat(mavtype: apm::MavType, custom_mode: u32, armed: bool) -> apm::MavMessage {
    let mut base_mode = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base_mode |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode,
        mavtype,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode,
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn local_position(x: f32, y: f32, z: f32) -> apm::MavMessage {
    apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
        time_boot_ms: 1000,
        x,
        y,
        z,
        vx: 0.1,
        vy: 0.0,
        vz: 0.0,
    })
}

/// A HEARTBEAT frame whose MAV_TYPE byte is 200 (no such type) with a
/// correct CRC: rust-mavlink reports it as a parse error.
fn heartbeat_with_bad_enum(system_id: u8) -> Vec<u8> {
    let mut f = frame(
        system_id,
        &heartbeat(apm::MavType::MAV_TYPE_GROUND_ROVER, 15, false),
    );
    const HEADER_LEN: usize = 10;
    let payload_len = usize::from(f[1]);
    f[HEADER_LEN + 4] = 200; // custom_mode is 4 bytes, then type
    let crc = mavlink::calculate_crc(
        &f[1..HEADER_LEN + payload_len],
        apm::HEARTBEAT_DATA::EXTRA_CRC,
    );
    let crc_at = HEADER_LEN + payload_len;
    f[crc_at..crc_at + 2].copy_from_slice(&crc.to_le_bytes());
    f
}

/// Deterministic pseudo-random bytes (xorshift), so a failure replays.
fn random_bytes(seed: u64, len: usize) -> Vec<u8> {
    let mut s = seed.max(1);
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

fn telemetry_is_sane(t: &Telemetry) {
    if let Some(p) = t.local_position {
        assert!(p.value.position_ned.is_finite(), "{p:?}");
        assert!(p.value.velocity_ned.is_finite(), "{p:?}");
        assert!(p.value.position_ned.0.norm() < 1.0e5, "{p:?}");
    }
    if let Some(a) = t.attitude {
        assert!(a.value.yaw_ned.0.is_finite() && a.value.roll_rad.is_finite());
    }
}

async fn udpin_link(config: LinkConfig) -> (VehicleLink, SocketAddr) {
    let endpoint: Endpoint = "udpin:127.0.0.1:0".parse().expect("valid endpoint");
    let link = VehicleLink::connect_with(&endpoint, config)
        .await
        .expect("bind 127.0.0.1:0");
    let addr = link.local_addr().expect("udpin has a local address");
    (link, addr)
}

#[tokio::test]
async fn udp_garbage_is_counted_and_never_reaches_the_telemetry() {
    // GIVEN a link listening for system 1
    let (link, addr) = udpin_link(LinkConfig::new("ugv", VEHICLE_SYSID, limits())).await;
    let tx = UdpSocket::bind("127.0.0.1:0").await.expect("bind sender");
    tx.connect(addr).await.expect("connect");
    let good = frame(VEHICLE_SYSID, &local_position(1.0, 2.0, -0.5));

    // WHEN it receives every kind of garbage
    for seed in 1..=20 {
        tx.send(&random_bytes(seed, 120)).await.expect("send");
    }
    tx.send(&good[..good.len() / 2])
        .await
        .expect("send truncated");
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0xFF;
    tx.send(&bad_crc).await.expect("send bad crc");
    let stranger = frame(42, &local_position(999.0, 999.0, 0.0));
    tx.send(&stranger).await.expect("send stranger");
    let nan = frame(VEHICLE_SYSID, &local_position(f32::NAN, 0.0, 0.0));
    let huge = frame(VEHICLE_SYSID, &local_position(0.0, 3.0e9, 0.0));
    let inf_attitude = frame(
        VEHICLE_SYSID,
        &apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            yaw: f32::INFINITY,
            ..apm::ATTITUDE_DATA::DEFAULT
        }),
    );
    for f in [&nan, &huge, &inf_attitude] {
        tx.send(f).await.expect("send absurd");
    }
    tx.send(&heartbeat_with_bad_enum(VEHICLE_SYSID))
        .await
        .expect("send bad enum");

    // ... followed by good frames (resent: garbage may hold back a few bytes)
    let mut resend = tokio::time::interval(Duration::from_millis(50));
    let done = tokio::time::timeout(WAIT, async {
        loop {
            resend.tick().await;
            tx.send(&good).await.expect("send good");
            let t = link.telemetry();
            telemetry_is_sane(&t);
            let c = t.counters;
            if t.local_position.is_some()
                && c.dropped_unknown_sysid >= 1
                && c.rejected_values >= 3
                && c.decode_errors >= 1
            {
                return t;
            }
        }
    })
    .await;

    // THEN the good position is there, the rest was dropped and counted
    let t = done.unwrap_or_else(|_| panic!("counters never got there: {:?}", link.telemetry()));
    let p = t.local_position.expect("good position").value.position_ned;
    assert_eq!((p.north(), p.east(), p.down()), (1.0, 2.0, -0.5));
    assert!(t.attitude.is_none(), "an infinite yaw must not be stored");
    assert!(t.counters.received >= t.counters.accepted + 4);
}

#[test]
fn byte_buffer_garbage_resyncs_and_decodes_only_sane_values() {
    // GIVEN a byte stream mixing garbage and frames
    let good = frame(VEHICLE_SYSID, &local_position(4.0, 5.0, -1.0));
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0x55;
    let mut stream = Vec::new();
    stream.extend(random_bytes(7, 300));
    stream.extend(&good);
    stream.extend(&good[..good.len() - 5]); // truncated
    stream.extend(&good);
    stream.extend(&bad_crc);
    stream.extend(frame(VEHICLE_SYSID, &local_position(f32::NAN, 0.0, 0.0)));
    stream.extend(heartbeat_with_bad_enum(VEHICLE_SYSID));
    stream.extend(frame(VEHICLE_SYSID, &local_position(0.0, -1.0e12, 0.0)));
    stream.extend(&good);
    stream.extend(random_bytes(8, 50));

    // WHEN it is read frame by frame and decoded
    let mut reader = MavlinkReader::new(stream.as_slice());
    let (mut sane, mut rejected, mut parse_errors) = (0, 0, 0);
    for _ in 0..1000 {
        match reader.read_any_message::<apm::MavMessage>() {
            Ok((_, msg)) => match codec::decode(&msg) {
                Ok(Some(Decoded::LocalPosition(p))) => {
                    assert_eq!(p.position_ned.north(), 4.0);
                    sane += 1;
                }
                Ok(other) => panic!("unexpected message {other:?}"),
                Err(_) => rejected += 1,
            },
            Err(MessageReadError::Parse(_)) => parse_errors += 1,
            Err(MessageReadError::Io(_)) => break,
        }
    }

    // THEN the truncated frame may take the next good one with it (its
    // claimed length reaches into it), but the stream resynchronises.
    assert!((2..=3).contains(&sane), "decoded {sane} good frames");
    assert_eq!(rejected, 2, "NaN and 1e12 m positions are rejected");
    assert_eq!(parse_errors, 1, "the bad-enum heartbeat is a parse error");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn random_streams_never_panic_or_decode_nan(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let mut reader = MavlinkReader::new(bytes.as_slice());
        for _ in 0..2048 {
            match reader.read_any_message::<apm::MavMessage>() {
                Ok((_, msg)) => {
                    if let Ok(Some(Decoded::LocalPosition(p))) = codec::decode(&msg) {
                        prop_assert!(p.position_ned.is_finite());
                    }
                }
                Err(MessageReadError::Parse(_)) => {}
                Err(MessageReadError::Io(_)) => break,
            }
        }
    }
}

// ------------------------------------------------------------ fake vehicle

#[derive(Debug, Clone, Copy)]
enum Answer {
    Accept,
    Reject(apm::MavResult),
    Silent,
    InProgressThenAccept,
    /// Acks a different command than the one sent (then nothing).
    AckAnotherCommand,
}

struct FakeVehicle {
    /// (command, confirmation) of every COMMAND_LONG received.
    commands: Arc<Mutex<Vec<(apm::MavCmd, u8)>>>,
    task: JoinHandle<()>,
}

impl Drop for FakeVehicle {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl FakeVehicle {
    fn commands(&self) -> Vec<(apm::MavCmd, u8)> {
        self.commands.lock().map(|c| c.clone()).unwrap_or_default()
    }
}

/// A vehicle that sends HEARTBEATs every 100 ms to `link_addr` and answers
/// COMMAND_LONGs with `answer`. With `obey_mode`, an accepted DO_SET_MODE
/// changes the mode its next HEARTBEAT shows.
async fn fake_vehicle(
    link_addr: SocketAddr,
    mavtype: apm::MavType,
    initial_mode: u32,
    answer: Answer,
    obey_mode: bool,
) -> FakeVehicle {
    let socket = UdpSocket::bind("127.0.0.1:0").await.expect("bind fake");
    socket.connect(link_addr).await.expect("connect fake");
    let commands = Arc::new(Mutex::new(Vec::new()));
    let log = commands.clone();
    let task = tokio::spawn(async move {
        let send = |msg: apm::MavMessage| frame(VEHICLE_SYSID, &msg);
        let mut mode = initial_mode;
        let mut armed = false;
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        let mut buf = vec![0u8; 4096];
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    let _ = socket.send(&send(heartbeat(mavtype, mode, armed))).await;
                }
                received = socket.recv(&mut buf) => {
                    let Ok(n) = received else { continue };
                    let mut reader = MavlinkReader::new(&buf[..n]);
                    while let Ok((_, msg)) = reader.read_any_message::<apm::MavMessage>() {
                        let apm::MavMessage::COMMAND_LONG(c) = msg else { continue };
                        if let Ok(mut l) = log.lock() {
                            l.push((c.command, c.confirmation));
                        }
                        let ack = |command, result| apm::MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
                            command,
                            result,
                            progress: 0,
                            result_param2: 0,
                            target_system: 255,
                            target_component: 190,
                        });
                        let replies = match answer {
                            Answer::Silent => vec![],
                            Answer::Accept => vec![ack(c.command, apm::MavResult::MAV_RESULT_ACCEPTED)],
                            Answer::InProgressThenAccept => vec![
                                ack(c.command, apm::MavResult::MAV_RESULT_IN_PROGRESS),
                                ack(c.command, apm::MavResult::MAV_RESULT_ACCEPTED),
                            ],
                            Answer::Reject(result) => vec![
                                apm::MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
                                    severity: apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                                    text: "PreArm: EKF origin not set".into(),
                                    id: 0,
                                    chunk_seq: 0,
                                }),
                                ack(c.command, result),
                            ],
                            Answer::AckAnotherCommand => vec![ack(
                                apm::MavCmd::MAV_CMD_NAV_LAND,
                                apm::MavResult::MAV_RESULT_ACCEPTED,
                            )],
                        };
                        let accepted = matches!(answer, Answer::Accept | Answer::InProgressThenAccept);
                        if accepted {
                            match c.command {
                                apm::MavCmd::MAV_CMD_DO_SET_MODE if obey_mode => mode = c.param2 as u32,
                                apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => armed = c.param1 == 1.0,
                                _ => {}
                            }
                        }
                        for r in replies {
                            // Between the replies: IN_PROGRESS comes first, alone.
                            let _ = socket.send(&send(r)).await;
                            tokio::time::sleep(Duration::from_millis(20)).await;
                        }
                    }
                }
            }
        }
    });
    FakeVehicle { commands, task }
}

fn fast_config() -> LinkConfig {
    let mut c = LinkConfig::new("ugv", VEHICLE_SYSID, limits());
    c.command_timeout = Duration::from_millis(200);
    c.mode_change_timeout = Duration::from_millis(600);
    c.heartbeat_period = Duration::from_millis(200);
    c
}

async fn link_and_fake(answer: Answer, obey_mode: bool) -> (VehicleLink, FakeVehicle) {
    let (link, addr) = udpin_link(fast_config()).await;
    let fake = fake_vehicle(
        addr,
        apm::MavType::MAV_TYPE_GROUND_ROVER,
        RoverMode::Hold.custom_mode(),
        answer,
        obey_mode,
    )
    .await;
    link.wait_heartbeat(WAIT)
        .await
        .expect("the fake vehicle beats");
    (link, fake)
}

#[tokio::test]
async fn arm_accepted() {
    let (link, fake) = link_and_fake(Answer::Accept, true).await;
    link.arm().await.expect("the vehicle accepts");
    let armed = link.wait_for(WAIT, |t| t.armed() == Some(true)).await;
    assert!(armed.is_some(), "the heartbeat shows armed");
    assert_eq!(
        fake.commands(),
        vec![(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0)]
    );
}

#[tokio::test]
async fn arm_refused_says_what_the_vehicle_answered() {
    let (link, fake) = link_and_fake(
        Answer::Reject(apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED),
        true,
    )
    .await;
    let err = link.arm().await.expect_err("the vehicle refuses");
    let text = err.to_string();
    assert!(
        text.starts_with("ugv (sysid 1) refused MAV_CMD_COMPONENT_ARM_DISARM: TEMPORARILY_REJECTED; is it in GUIDED with an EKF origin?"),
        "{text}"
    );
    assert!(text.contains("PreArm: EKF origin not set"), "{text}");
    // A refusal is an answer: no retry.
    assert_eq!(fake.commands().len(), 1);
}

#[tokio::test]
async fn a_command_without_ack_times_out_after_the_retries() {
    let (link, fake) = link_and_fake(Answer::Silent, true).await;
    let err = link.takeoff(2.0).await.expect_err("no ack ever");
    assert!(matches!(err, LinkError::NoAck { attempts: 3, .. }), "{err}");
    assert!(err.to_string().contains("MAV_CMD_NAV_TAKEOFF"));
    let sent = fake.commands();
    assert_eq!(
        sent.iter().map(|(_, c)| *c).collect::<Vec<_>>(),
        vec![0, 1, 2],
        "confirmation counts the retransmissions"
    );
}

#[tokio::test]
async fn an_ack_for_another_command_is_not_ours() {
    let (link, _fake) = link_and_fake(Answer::AckAnotherCommand, true).await;
    let err = link.arm().await.expect_err("only a NAV_LAND ack came");
    assert!(matches!(err, LinkError::NoAck { .. }), "{err}");
}

#[tokio::test]
async fn in_progress_then_accepted_is_success() {
    let (link, fake) = link_and_fake(Answer::InProgressThenAccept, true).await;
    link.request_message(codec::TelemetryMessage::GpsGlobalOrigin)
        .await
        .expect("accepted after in progress");
    assert_eq!(fake.commands().len(), 1, "IN_PROGRESS is not retried");
}

#[tokio::test]
async fn set_mode_waits_for_the_heartbeat() {
    let (link, _fake) = link_and_fake(Answer::Accept, true).await;
    assert_eq!(
        link.telemetry().mode(),
        Some(VehicleMode::Rover(RoverMode::Hold))
    );
    link.set_mode(RoverMode::Guided)
        .await
        .expect("mode reached");
    assert_eq!(
        link.telemetry().mode(),
        Some(VehicleMode::Rover(RoverMode::Guided))
    );
    // A copter mode on a rover is refused before anything is sent.
    let err = link
        .set_mode(CopterMode::Land)
        .await
        .expect_err("wrong family");
    assert!(matches!(err, LinkError::WrongModeFamily { .. }), "{err}");
}

#[tokio::test]
async fn set_mode_acked_but_never_shown_is_an_error() {
    let (link, _fake) = link_and_fake(Answer::Accept, false).await;
    let err = link
        .set_mode(RoverMode::Guided)
        .await
        .expect_err("the heartbeat keeps HOLD");
    let text = err.to_string();
    assert!(matches!(err, LinkError::ModeNotReached { .. }), "{text}");
    assert!(text.contains("rover HOLD (4)"), "{text}");
}

#[tokio::test]
async fn setpoints_are_refused_before_sending() {
    let (link, _fake) = link_and_fake(Answer::Accept, true).await;
    let err = link
        .send_ugv_setpoint(f64::NAN, 0.0)
        .await
        .expect_err("NaN speed");
    assert!(err.to_string().contains("speed_mps = NaN"), "{err}");
    assert!(link.send_ugv_setpoint(0.5, 5.0).await.is_err());
    link.send_ugv_setpoint(0.5, 0.2)
        .await
        .expect("within the limits");
}
