//! tandem-sitl over real UDP on 127.0.0.1 port 0, with a tiny client built on
//! `write_v2_msg` / `MavlinkReader`. Every wait has a timeout; the speed-up
//! keeps sim-time waits short in wall time.
#![allow(deprecated)]

use std::net::SocketAddr;
use std::time::Duration;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MavHeader, Message, MessageData};
use nalgebra::Vector2;
use tandem_sitl::config::{LinkCut, SitlConfig, VehicleId};
use tandem_sitl::physics::CopterStart;
use tandem_sitl::server::{decode, frames, Sitl, SitlHandle};
use tandem_sitl::signing::{ticks_since_signing_epoch, SecretKey, Signing};
use tandem_sitl::vehicle::{ROVER_ACC_IGNORE_TEXT, SETUP_SIGNING_ARMED};
use tokio::net::UdpSocket;
use tokio::time::{timeout, Instant};

const SPEEDUP: f64 = 20.0;
const WAIT: Duration = Duration::from_secs(10);

struct Client {
    socket: UdpSocket,
    to: SocketAddr,
    seq: u8,
    system_id: u32,
    /// Signs what it sends when keyed.
    signing: Signing,
    /// The bytes of the last frame sent (to replay them).
    last_sent: Vec<u8>,
}

/// The signing clock now (wall clock).
fn ticks_now() -> u64 {
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("after 1970");
    ticks_since_signing_epoch(unix)
}

fn key(text: &str) -> SecretKey {
    SecretKey::from_text(text).expect("a key")
}

impl Client {
    async fn new(to: SocketAddr) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").await.expect("client socket");
        Self {
            socket,
            to,
            seq: 0,
            system_id: 255,
            signing: Signing::off(7),
            last_sent: Vec::new(),
        }
    }

    /// A client with its own system id and, if given, a signing key.
    async fn with(to: SocketAddr, system_id: u32, key: Option<SecretKey>) -> Self {
        let mut c = Client::new(to).await;
        c.system_id = system_id;
        if let Some(k) = key {
            c.signing = Signing::with_key(k, 7);
        }
        c
    }

    fn addr(&self) -> SocketAddr {
        self.socket.local_addr().expect("bound")
    }

    async fn send(&mut self, msg: apm::MavMessage) {
        let header = MavHeader {
            system_id: self.system_id,
            component_id: 190,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        let bytes = self.signing.frame(header, &msg, ticks_now());
        self.socket.send_to(&bytes, self.to).await.expect("send");
        self.last_sent = bytes;
    }

    async fn raw(&self, bytes: &[u8]) {
        self.socket.send_to(bytes, self.to).await.expect("send");
    }

    async fn heartbeat(&mut self) {
        self.send(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            mavtype: apm::MavType::MAV_TYPE_GCS,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
            ..Default::default()
        }))
        .await;
    }

    /// Next message, or None after `limit`.
    async fn recv(&self, limit: Duration) -> Option<apm::MavMessage> {
        let deadline = Instant::now() + limit;
        let mut buf = vec![0u8; 65_536];
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            let (n, _) = timeout(left, self.socket.recv_from(&mut buf))
                .await
                .ok()?
                .ok()?;
            if let Some((_, m)) = decode(&buf[..n]).0.into_iter().next() {
                return Some(m);
            }
        }
    }

    /// Frames of the next datagrams within `limit`, each with whether the
    /// client's key verified its signature (`Ok(true)`), or why not.
    async fn verified(
        &mut self,
        limit: Duration,
    ) -> Vec<Result<bool, tandem_sitl::signing::Refusal>> {
        let deadline = Instant::now() + limit;
        let mut buf = vec![0u8; 65_536];
        let mut out = Vec::new();
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            let Ok(Ok((n, _))) = timeout(left, self.socket.recv_from(&mut buf)).await else {
                break;
            };
            for raw in frames(&buf[..n]) {
                out.push(self.signing.check(&raw, ticks_now()));
            }
        }
        out
    }

    /// Waits for a message `pick` accepts.
    async fn wait_for<T>(
        &self,
        what: &str,
        mut pick: impl FnMut(&apm::MavMessage) -> Option<T>,
    ) -> T {
        let deadline = Instant::now() + WAIT;
        loop {
            let left = deadline
                .checked_duration_since(Instant::now())
                .unwrap_or_else(|| panic!("timed out waiting for {what}"));
            let m = self
                .recv(left)
                .await
                .unwrap_or_else(|| panic!("timed out waiting for {what}"));
            if let Some(t) = pick(&m) {
                return t;
            }
        }
    }

    async fn command(&mut self, command: apm::MavCmd, params: [f32; 7]) -> apm::MavResult {
        self.send_command(command, params).await;
        self.wait_for("COMMAND_ACK", |m| match m {
            apm::MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .await
    }

    /// The ack of what was just sent, if one comes within `limit`.
    async fn ack_within(&self, command: apm::MavCmd, limit: Duration) -> Option<apm::MavResult> {
        let deadline = Instant::now() + limit;
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            match self.recv(left).await? {
                apm::MavMessage::COMMAND_ACK(a) if a.command == command => return Some(a.result),
                _ => {}
            }
        }
    }

    async fn send_command(&mut self, command: apm::MavCmd, params: [f32; 7]) {
        self.send(apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            param5: params[4],
            param6: params[5],
            param7: params[6],
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        }))
        .await;
    }

    async fn interval(&mut self, msg_id: u32, hz: f32) -> apm::MavResult {
        self.command(
            apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [msg_id as f32, 1e6 / hz, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
    }

    async fn mode(&mut self, mode: u32) -> apm::MavResult {
        self.command(apm::MavCmd::MAV_CMD_DO_SET_MODE, mode_params(mode))
            .await
    }

    /// A DO_SET_MODE, and its ack if one comes within `limit`.
    async fn try_mode(&mut self, mode: u32, limit: Duration) -> Option<apm::MavResult> {
        self.send_command(apm::MavCmd::MAV_CMD_DO_SET_MODE, mode_params(mode))
            .await;
        self.ack_within(apm::MavCmd::MAV_CMD_DO_SET_MODE, limit)
            .await
    }

    /// The custom mode the vehicle's next autopilot HEARTBEAT reports.
    async fn reported_mode(&self) -> u32 {
        self.wait_for("HEARTBEAT", |m| match m {
            apm::MavMessage::HEARTBEAT(h) => Some(h.custom_mode),
            _ => None,
        })
        .await
    }

    async fn arm(&mut self) -> apm::MavResult {
        self.command(
            apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
    }

    async fn local_position(&self) -> [f32; 3] {
        self.wait_for("LOCAL_POSITION_NED", |m| match m {
            apm::MavMessage::LOCAL_POSITION_NED(p) => Some([p.x, p.y, p.z]),
            _ => None,
        })
        .await
    }

    async fn body_velocity(&mut self, frame: apm::MavFrame, mask: u16, vx: f32, yaw_rate: f32) {
        self.send(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
                vx,
                yaw_rate,
                type_mask: apm::PositionTargetTypemask::from_bits_truncate(mask),
                target_system: 1,
                target_component: 1,
                coordinate_frame: frame,
                ..Default::default()
            },
        ))
        .await;
    }
}

fn mode_params(mode: u32) -> [f32; 7] {
    [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0]
}

fn config() -> SitlConfig {
    let mut c = SitlConfig {
        speedup: SPEEDUP,
        ..SitlConfig::default()
    };
    c.sim.ekf_delay_s = 1.0;
    c
}

async fn start(config: SitlConfig) -> SitlHandle {
    Sitl::start(config).await.expect("SITL starts on port 0")
}

/// Waits (wall, bounded) until sim time reaches `t_s`.
async fn until_sim(sitl: &SitlHandle, t_s: f64) {
    let deadline = Instant::now() + WAIT;
    while sitl.stats().sim_time_s < t_s {
        assert!(
            Instant::now() < deadline,
            "sim time stuck at {}",
            sitl.stats().sim_time_s
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[tokio::test]
async fn streams_only_after_request_and_arming_refused_before_origin() {
    let sitl = start(config()).await;
    let mut uav = Client::new(sitl.uav_addr).await;
    uav.heartbeat().await;
    // GIVEN a client that asked for nothing: only heartbeats for 1 s of sim
    let deadline = Instant::now() + Duration::from_secs_f64(1.0 / SPEEDUP * 10.0);
    let mut kinds = Vec::new();
    while let Some(m) = uav
        .recv(deadline.saturating_duration_since(Instant::now()))
        .await
    {
        kinds.push(m.message_name());
    }
    assert!(kinds.contains(&"HEARTBEAT"), "{kinds:?}");
    assert!(!kinds.contains(&"LOCAL_POSITION_NED"), "{kinds:?}");
    // WHEN it arms before the EKF origin THEN it fails
    let sitl_t = sitl.stats().sim_time_s;
    if sitl_t < 0.9 {
        assert_eq!(uav.arm().await, apm::MavResult::MAV_RESULT_FAILED);
    }
    // AND after requesting, LOCAL_POSITION_NED comes once the origin exists
    assert_eq!(
        uav.interval(apm::LOCAL_POSITION_NED_DATA::ID, 10.0).await,
        apm::MavResult::MAV_RESULT_ACCEPTED
    );
    uav.local_position().await;
    assert!(sitl.stats().sim_time_s >= 1.0);
    sitl.shutdown().await;
}

#[tokio::test]
async fn rover_arming_refused_before_origin() {
    let mut c = config();
    c.sim.ekf_delay_s = 1000.0;
    let sitl = start(c).await;
    let mut ugv = Client::new(sitl.ugv_addr).await;
    ugv.heartbeat().await;
    assert_eq!(ugv.arm().await, apm::MavResult::MAV_RESULT_FAILED);
    sitl.shutdown().await;
}

#[tokio::test]
async fn copter_takeoff_ack_and_climb_then_setpoint_timeout() {
    // The default, ArduCopter-like copter: the stop after the timeout shows
    // within a second of it.
    let sitl = start(config()).await;
    let mut uav = Client::new(sitl.uav_addr).await;
    uav.heartbeat().await;
    // GIVEN STABILIZE: LAND cannot arm, GUIDED can
    assert_eq!(uav.mode(9).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    until_sim(&sitl, 1.1).await;
    assert_eq!(uav.arm().await, apm::MavResult::MAV_RESULT_FAILED);
    assert_eq!(uav.mode(4).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(uav.arm().await, apm::MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(
        uav.interval(apm::EXTENDED_SYS_STATE_DATA::ID, 10.0).await,
        apm::MavResult::MAV_RESULT_ACCEPTED
    );
    // WHEN it takes off THEN ACCEPTED and landed_state reaches IN_AIR
    let takeoff = apm::MavCmd::MAV_CMD_NAV_TAKEOFF;
    assert_eq!(
        uav.command(takeoff, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5])
            .await,
        apm::MavResult::MAV_RESULT_ACCEPTED
    );
    uav.wait_for("IN_AIR", |m| match m {
        apm::MavMessage::EXTENDED_SYS_STATE(e)
            if e.landed_state == apm::MavLandedState::MAV_LANDED_STATE_IN_AIR =>
        {
            Some(())
        }
        _ => None,
    })
    .await;
    assert!(
        sitl.stats().uav_pos_m[2] > 1.5,
        "{:?}",
        sitl.stats().uav_pos_m
    );
    // AND a second take-off fails
    assert_eq!(
        uav.command(takeoff, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5])
            .await,
        apm::MavResult::MAV_RESULT_FAILED
    );
    // WHEN one velocity setpoint east is sent and then nothing for > 3 s
    uav.body_velocity(apm::MavFrame::MAV_FRAME_LOCAL_NED, 1479, 0.0, 0.0)
        .await;
    let t0 = sitl.stats().sim_time_s;
    uav.send(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(
        apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            vy: 1.0,
            type_mask: apm::PositionTargetTypemask::from_bits_truncate(1479),
            target_system: 1,
            target_component: 1,
            coordinate_frame: apm::MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        },
    ))
    .await;
    until_sim(&sitl, t0 + 2.5).await;
    let x_moving = sitl.stats().uav_pos_m[0];
    until_sim(&sitl, t0 + 12.0).await;
    let x_a = sitl.stats().uav_pos_m[0];
    until_sim(&sitl, t0 + 20.0).await;
    let x_b = sitl.stats().uav_pos_m[0];
    // THEN it moved east, and well after the timeout it has stopped
    assert!(x_moving > 0.05, "moving east: {x_moving}");
    assert!((x_b - x_a).abs() < 0.2, "stopped: {x_a} → {x_b}");
    sitl.shutdown().await;
}

#[tokio::test]
async fn rover_mask_rejection_and_drive() {
    let sitl = start(config()).await;
    let mut ugv = Client::new(sitl.ugv_addr).await;
    ugv.heartbeat().await;
    assert_eq!(ugv.mode(15).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    until_sim(&sitl, 1.1).await;
    assert_eq!(ugv.arm().await, apm::MavResult::MAV_RESULT_ACCEPTED);
    // WHEN the mask lacks ACC_IGNORE THEN the firmware's STATUSTEXT comes
    ugv.body_velocity(apm::MavFrame::MAV_FRAME_BODY_NED, 1511 & !448, 0.5, 0.0)
        .await;
    let mut text = String::new();
    while !text.contains("in mask") {
        let chunk = ugv
            .wait_for("STATUSTEXT", |m| match m {
                apm::MavMessage::STATUSTEXT(s) => {
                    let raw: [u8; 50] = s.text.into();
                    Some(
                        raw.iter()
                            .take_while(|b| **b != 0)
                            .map(|b| *b as char)
                            .collect::<String>(),
                    )
                }
                _ => None,
            })
            .await;
        text.push_str(&chunk);
    }
    assert!(text.contains(ROVER_ACC_IGNORE_TEXT), "{text}");
    assert_eq!(sitl.stats().ugv_pos_m, [0.0, 0.0]);
    // AND with 1511 it drives
    for _ in 0..20 {
        ugv.body_velocity(apm::MavFrame::MAV_FRAME_BODY_NED, 1511, 0.5, 0.0)
            .await;
        tokio::time::sleep(Duration::from_secs_f64(0.1 / SPEEDUP)).await;
    }
    until_sim(&sitl, sitl.stats().sim_time_s + 0.5).await;
    let p = sitl.stats().ugv_pos_m;
    assert!(Vector2::new(p[0], p[1]).norm() > 0.3, "{p:?}");
    sitl.shutdown().await;
}

#[tokio::test]
async fn local_positions_relative_to_different_origins() {
    // GIVEN the copter on the ground 11 m east of the rover
    let mut c = config();
    c.sim.world.copter_start = CopterStart::OnGround {
        pos_m: Vector2::new(11.0, 0.0),
        yaw_rad: 0.0,
        armed: false,
    };
    // AND the copter's EKF origin put at the rover's start
    c.sim.uav.ekf_origin = Some(c.sim.datum);
    let sitl = start(c).await;
    let mut ugv = Client::new(sitl.ugv_addr).await;
    let mut uav = Client::new(sitl.uav_addr).await;
    for cl in [&mut ugv, &mut uav] {
        cl.heartbeat().await;
        cl.interval(apm::LOCAL_POSITION_NED_DATA::ID, 10.0).await;
    }
    // THEN the rover is at its own origin, the copter 11 m east of its origin
    let p_ugv = ugv.local_position().await;
    let p_uav = uav.local_position().await;
    assert!(p_ugv[0].abs() < 1e-3 && p_ugv[1].abs() < 1e-3, "{p_ugv:?}");
    assert!(
        (p_uav[1] - 11.0).abs() < 1e-3 && p_uav[0].abs() < 1e-3,
        "NED east: {p_uav:?}"
    );
    sitl.shutdown().await;
}

#[tokio::test]
async fn garbage_is_survived_and_counted() {
    let sitl = start(config()).await;
    let mut ugv = Client::new(sitl.ugv_addr).await;
    // Random bytes, a truncated frame, a bad CRC, a NaN setpoint.
    ugv.raw(&[0x00, 0xFF, 0x13, 0x37, 0xFD, 0xFD]).await;
    let mut frame = Vec::new();
    let hb = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default());
    mavlink::write_v2_msg(&mut frame, MavHeader::default(), &hb).expect("in memory");
    ugv.raw(&frame[..frame.len() / 2]).await;
    let mut bad = frame.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0x55;
    ugv.raw(&bad).await;
    ugv.body_velocity(apm::MavFrame::MAV_FRAME_BODY_NED, 1511, f32::NAN, 0.0)
        .await;
    // THEN the SITL still answers commands
    assert_eq!(ugv.mode(15).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    let s = sitl.stats();
    assert_eq!(s.ugv.garbage_datagrams, 3, "{s:?}");
    assert!(s.ugv.frames_in >= 2);
    sitl.shutdown().await;
}

#[tokio::test]
async fn loss_latency_and_cuts_are_observable() {
    // Latency: 500 ms each way = 1 s of sim time for a command round trip.
    let mut c = config();
    c.link.uplink_latency_ms = 500.0;
    c.link.downlink_latency_ms = 500.0;
    let sitl = start(c).await;
    let mut uav = Client::new(sitl.uav_addr).await;
    uav.heartbeat().await;
    let t0 = sitl.stats().sim_time_s;
    assert_eq!(uav.mode(4).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    let rtt_s = sitl.stats().sim_time_s - t0;
    assert!(rtt_s >= 0.95, "round trip {rtt_s} s of sim time");
    sitl.shutdown().await;

    // Loss: half the datagrams in each direction.
    let mut c = config();
    c.link.loss = 0.5;
    c.link.seed = 7;
    let sitl = start(c).await;
    let mut ugv = Client::new(sitl.ugv_addr).await;
    for _ in 0..40 {
        ugv.heartbeat().await;
    }
    until_sim(&sitl, 0.5).await;
    let s = sitl.stats();
    assert_eq!(s.ugv.datagrams_in, 40);
    assert!(s.ugv.lost_in > 8 && s.ugv.lost_in < 32, "{s:?}");
    sitl.shutdown().await;

    // Cut: nothing from the copter during 1 s..3 s of sim time.
    let mut c = config();
    c.link.cuts = vec![LinkCut {
        vehicle: VehicleId::Uav,
        start_s: 1.0,
        duration_s: 2.0,
    }];
    let sitl = start(c).await;
    let mut uav = Client::new(sitl.uav_addr).await;
    uav.heartbeat().await;
    uav.interval(apm::ATTITUDE_DATA::ID, 20.0).await;
    until_sim(&sitl, 1.2).await;
    // THEN no ATTITUDE stamped inside the cut arrives, and they resume after
    let resumed_ms = uav
        .wait_for("ATTITUDE after the cut", |m| match m {
            apm::MavMessage::ATTITUDE(a) => {
                assert!(
                    !(1000..3000).contains(&a.time_boot_ms),
                    "received during the cut: {a:?}"
                );
                (a.time_boot_ms >= 3000).then_some(a.time_boot_ms)
            }
            _ => None,
        })
        .await;
    assert!(resumed_ms < 3500, "{resumed_ms}");
    assert!(sitl.stats().uav.cut_out > 0);
    sitl.shutdown().await;
}

/// Long enough for an ack to come back (many physics steps at the speed-up).
const NO_ACK_WAIT: Duration = Duration::from_millis(400);

#[tokio::test]
async fn a_keyed_vehicle_refuses_unsigned_wrongly_signed_and_replayed_frames() {
    // GIVEN both vehicles keyed with the field key
    let mut c = config();
    c.signing_key = Some(key("field key"));
    let sitl = start(c).await;
    // WHEN a GCS without the key asks for GUIDED
    let mut plain = Client::new(sitl.uav_addr).await;
    plain.heartbeat().await;
    assert_eq!(
        plain.try_mode(4, NO_ACK_WAIT).await,
        None,
        "unsigned: no answer"
    );
    // AND one with another key does
    let mut wrong = Client::with(sitl.uav_addr, 255, Some(key("guess"))).await;
    wrong.heartbeat().await;
    assert_eq!(
        wrong.try_mode(4, NO_ACK_WAIT).await,
        None,
        "wrong key: no answer"
    );
    let s = sitl.stats().uav;
    assert_eq!(
        (s.refused_unsigned, s.refused_bad_signature),
        (2, 2),
        "{s:?}"
    );
    // (the first sender gets the downlink until an accepted frame comes)
    assert_eq!(s.peer, Some(plain.addr()), "{s:?}");
    // THEN one with the key is answered at once, and the vehicle signs what
    // it sends
    let mut gcs = Client::with(sitl.uav_addr, 255, Some(key("field key"))).await;
    gcs.heartbeat().await;
    assert_eq!(gcs.mode(4).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    let heard = gcs.verified(Duration::from_millis(200)).await;
    assert!(
        !heard.is_empty() && heard.iter().all(|v| *v == Ok(true)),
        "{heard:?}"
    );
    // AND the same signed frame sent again is refused, unanswered
    assert_eq!(gcs.mode(0).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    let stabilize = gcs.last_sent.clone();
    assert_eq!(gcs.mode(4).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    gcs.raw(&stabilize).await;
    assert_eq!(
        gcs.ack_within(apm::MavCmd::MAV_CMD_DO_SET_MODE, NO_ACK_WAIT)
            .await,
        None
    );
    assert_eq!(
        gcs.reported_mode().await,
        4,
        "the replay did not switch to STABILIZE"
    );
    let s = sitl.stats().uav;
    assert_eq!(s.refused_replayed, 1, "{s:?}");
    assert_eq!(s.signed_in, s.frames_in, "{s:?}");
    assert_eq!(s.peer, Some(gcs.addr()));
    assert!(s.keyed && s.signed_out > 0);
    sitl.shutdown().await;
}

#[tokio::test]
async fn setup_signing_keys_a_vehicle_but_not_while_armed() {
    // GIVEN an unkeyed rover
    let sitl = start(config()).await;
    let mut gcs = Client::new(sitl.ugv_addr).await;
    gcs.heartbeat().await;
    assert_eq!(gcs.mode(15).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    // WHEN SETUP_SIGNING gives it a key (MAVProxy's `signing setup`)
    let field = key("field key");
    let setup = |k: &SecretKey| {
        apm::MavMessage::SETUP_SIGNING(apm::SETUP_SIGNING_DATA {
            initial_timestamp: ticks_now(),
            target_system: 1,
            target_component: 1,
            secret_key: k.0,
        })
    };
    gcs.send(setup(&field)).await;
    // THEN unsigned commands go unanswered, signed ones are obeyed
    assert_eq!(gcs.try_mode(4, NO_ACK_WAIT).await, None);
    assert!(sitl.stats().ugv.keyed);
    gcs.signing = Signing::with_key(field.clone(), 7);
    until_sim(&sitl, 1.1).await;
    assert_eq!(gcs.arm().await, apm::MavResult::MAV_RESULT_ACCEPTED);
    // AND armed, a new key is refused with ArduPilot's words
    gcs.send(setup(&key("other key"))).await;
    let said = gcs
        .wait_for("STATUSTEXT", |m| match m {
            apm::MavMessage::STATUSTEXT(t) => Some(t.text.to_str().unwrap_or_default().to_string()),
            _ => None,
        })
        .await;
    assert_eq!(said, SETUP_SIGNING_ARMED);
    assert_eq!(
        gcs.mode(4).await,
        apm::MavResult::MAV_RESULT_ACCEPTED,
        "the old key still works"
    );
    sitl.shutdown().await;
}

#[tokio::test]
async fn garbage_from_a_new_address_does_not_take_the_downlink() {
    // GIVEN a GCS talking to the rover
    let sitl = start(config()).await;
    let mut gcs = Client::new(sitl.ugv_addr).await;
    gcs.heartbeat().await;
    assert_eq!(
        gcs.interval(apm::ATTITUDE_DATA::ID, 20.0).await,
        apm::MavResult::MAV_RESULT_ACCEPTED
    );
    // WHEN another address sends garbage and a truncated frame
    let mut other = Client::new(sitl.ugv_addr).await;
    other.raw(&[0xFD, 0x09, 0x00, 0x13, 0x37, 0xFE, 0x01]).await;
    let mut hb = Vec::new();
    mavlink::write_v2_msg(
        &mut hb,
        MavHeader::default(),
        &apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default()),
    )
    .expect("in memory");
    other.raw(&hb[..hb.len() - 4]).await;
    // THEN the downlink stays with the GCS (silent for seconds of sim time
    // by now), and nothing goes to the other
    assert!(other.recv(Duration::from_millis(300)).await.is_none());
    assert!(gcs.recv(Duration::from_millis(300)).await.is_some());
    assert_eq!(sitl.stats().ugv.peer, Some(gcs.addr()));
    // AND a valid frame from the other while the GCS talks does not either
    gcs.heartbeat().await;
    other.heartbeat().await;
    assert!(other.recv(Duration::from_millis(100)).await.is_none());
    assert!(sitl.stats().ugv.not_from_peer >= 1);
    // BUT after the GCS has been silent for 3 s of sim time, it does
    let t = sitl.stats().sim_time_s;
    until_sim(&sitl, t + tandem_sitl::server::PEER_SILENT_S + 0.5).await;
    other.heartbeat().await;
    assert!(other.recv(Duration::from_millis(500)).await.is_some());
    assert_eq!(sitl.stats().ugv.peer, Some(other.addr()));
    sitl.shutdown().await;
}

#[tokio::test]
async fn with_sysid_enforce_only_the_gcs_is_obeyed() {
    // GIVEN a copter in GUIDED whose GCS is system 255
    let mut c = config();
    c.sim.enforce_gcs_system_id = true;
    let sitl = start(c).await;
    let mut gcs = Client::new(sitl.uav_addr).await;
    gcs.heartbeat().await;
    assert_eq!(gcs.mode(4).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    // WHEN system 99 asks for BRAKE (17) from the same address
    let mut intruder = Client::with(sitl.uav_addr, 99, None).await;
    intruder.socket = gcs.socket;
    assert_eq!(
        intruder.try_mode(17, NO_ACK_WAIT).await,
        None,
        "no ack, as ArduPilot"
    );
    // THEN the copter stays in GUIDED and the drop is counted
    assert_eq!(intruder.reported_mode().await, 4);
    assert_eq!(sitl.stats().uav_vehicle.not_from_gcs, 1);
    sitl.shutdown().await;

    // AND without enforcement (ArduPilot's default) system 99 is obeyed
    let sitl = start(config()).await;
    let mut intruder = Client::with(sitl.uav_addr, 99, None).await;
    intruder.heartbeat().await;
    assert_eq!(intruder.mode(17).await, apm::MavResult::MAV_RESULT_ACCEPTED);
    sitl.shutdown().await;
}

/// GIVEN the UAV's landing-target camera on and the copter hovering 2 m
/// over the platform WHEN a client talks to the UAV's port THEN
/// LANDING_TARGET arrives there unasked, from the UAV's system id and
/// component 191 (MAV_COMP_ID_ONBOARD_COMPUTER), in MAV_FRAME_BODY_FRD.
#[tokio::test]
async fn landing_target_comes_on_the_uav_link_from_the_onboard_computer() {
    let mut c = config();
    c.sim.landing_target = Some(tandem_sitl::vehicle::precland::LandingTargetConfig::default());
    c.sim.world.copter_start = CopterStart::InAir {
        pos_m: nalgebra::Vector3::new(0.0, 0.0, 2.3),
        vel_mps: nalgebra::Vector3::zeros(),
        yaw_rad: 0.0,
    };
    let sitl = start(c).await;
    let mut uav = Client::new(sitl.uav_addr).await;
    uav.heartbeat().await;
    let deadline = Instant::now() + WAIT;
    let mut buf = vec![0u8; 65_536];
    let (header, target) = loop {
        let left = deadline
            .checked_duration_since(Instant::now())
            .expect("a LANDING_TARGET in time");
        let (n, _) = timeout(left, uav.socket.recv_from(&mut buf))
            .await
            .expect("a datagram in time")
            .expect("recv");
        let found = decode(&buf[..n]).0.into_iter().find_map(|(h, m)| match m {
            apm::MavMessage::LANDING_TARGET(t) => Some((h, t)),
            _ => None,
        });
        if let Some(found) = found {
            break found;
        }
    };
    assert_eq!(header.system_id, 1);
    assert_eq!(header.component_id, 191);
    assert_eq!(target.frame, apm::MavFrame::MAV_FRAME_BODY_FRD);
    assert!((target.z - 2.0).abs() < 0.2, "{target:?}");
    sitl.shutdown().await;
}
