//! MAVLink 2 signing between tandem and tandem-sitl over real UDP, and whom
//! the simulated vehicles listen to: a link anyone in radio range can
//! write to must refuse what tandem did not sign.
//!
//! - a signed flight of thesis 4.1.2 completes with nothing refused and
//!   every frame signed, both ways;
//! - frames captured on the wire and sent again are refused on both sides,
//!   an unsigned intruder is refused, a keyed intruder with system id 99 is
//!   ignored (SYSID_ENFORCE), garbage does not take the downlink, and the
//!   flight goes on;
//! - with `require_signed`, a vehicle that does not sign (or signs with
//!   another key) fails the start-up with an error that names signing.

mod common;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use tandem::executor::outcome::{Outcome, Signal, StopReason};
use tandem::link::signing::{LinkSigner, Refusal, SigningKey, SigningSetup};
use tandem::run::udp::{self, RunError, RunOptions, Shutdown};
use tandem::supervisor::events::EventKind;
use tandem::supervisor::{LinkId, StartError};
use tandem_sitl::server::{Sitl, SitlHandle};
use tokio::net::UdpSocket;

const SPEEDUP: f64 = common::UDP_TEST_SPEEDUP;
/// The passphrase the tests key the vehicles with.
const PASSPHRASE: &str = "tandem field key";

fn setup(passphrase: &str) -> SigningSetup {
    SigningSetup {
        key: SigningKey::from_text(passphrase).expect("a key"),
        require_signed: true,
    }
}

fn sitl_key(passphrase: &str) -> tandem_sitl::signing::SecretKey {
    tandem_sitl::signing::SecretKey::from_text(passphrase).expect("a key")
}

/// tandem-sitl for `m` keyed with `key` (or not), obeying only tandem's id.
async fn start_sitl(m: &tandem::mission::Mission, key: Option<&str>) -> SitlHandle {
    let mut config =
        tandem::run::lockstep::sitl_config_for(m, &tandem::run::lockstep::SimOptions::default());
    config.speedup = SPEEDUP;
    config.sim.enforce_gcs_system_id = true;
    config.signing_key = key.map(sitl_key);
    Sitl::start(config).await.expect("SITL starts on port 0")
}

fn udpout(addr: SocketAddr) -> tandem::link::Endpoint {
    format!("udpout:{addr}").parse().expect("an endpoint")
}

fn run_options(ugv: SocketAddr, uav: SocketAddr, signing: SigningSetup) -> RunOptions {
    let mut options = RunOptions::new(udpout(ugv), udpout(uav));
    options.signing = Some(signing);
    options.max_wall_s = Some(120.0);
    options
}

/// GIVEN both simulated vehicles and tandem keyed alike, WHEN thesis 4.1.2
/// flies over UDP, THEN it completes as unsigned, judged by the world,
/// nothing is refused on either side, every frame each way was signed and
/// verified, and the vehicles heard every frame tandem sent (counted once
/// they have read the last of them: the safe end's last frames may still be
/// on their way when the flight returns).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn signed_moving_landing_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_2.toml");
    let sitl = start_sitl(&m, Some(PASSPHRASE)).await;
    let options = run_options(sitl.ugv_addr, sitl.uav_addr, setup(PASSPHRASE));
    let (run, flown) = udp::fly(&m, &options, Shutdown::never(), &mut |_| {})
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    let link = run.summary.link.expect("link counts");
    wait_until("the vehicles to read every frame tandem sent", || {
        let stats = sitl.stats();
        stats.ugv.frames_in + stats.uav.frames_in >= link.sent
    })
    .await;
    let stats = sitl.stats();
    sitl.shutdown().await;
    // The world judges the flight, as `fly_on_sitl` has it judged: its
    // clocks are tandem-sitl's world time.
    let mut s = run.summary;
    let world_t0_s = flown.boot_at_zero_s.unwrap_or(0.0) + flown.mission_start_s.unwrap_or(0.0);
    s.judge_by_world(&tandem::report::truth::world_truth(
        &stats.truth,
        world_t0_s,
    ));
    assert!(s.completed, "{}", s.human());
    common::assert_judged_by_world(&s);
    common::assert_lands_every_time(&m, &s, 0.05);
    let signing = link.signing.expect("signing counts");
    eprintln!(
        "tandem: {link:?}\nSITL ugv: {:?}\nSITL uav: {:?}",
        stats.ugv, stats.uav
    );
    // tandem: all sent signed, all heard verified, nothing refused.
    assert_eq!(signing.signed_sent, link.sent, "{signing:?}");
    assert_eq!(signing.signed_received, link.received, "{signing:?}");
    let refused = signing.refused;
    assert_eq!(
        refused.ugv.total() + refused.uav.total() + refused.perception.total(),
        0,
        "{refused:?}"
    );
    // tandem-sitl: the same from its side.
    for l in [stats.ugv, stats.uav] {
        assert!(l.keyed && l.frames_in > 100, "{l:?}");
        assert_eq!(l.refused(), 0, "{l:?}");
        assert_eq!(l.signed_in, l.frames_in, "{l:?}");
        assert!(l.signed_out > 100, "{l:?}");
    }
    assert_eq!(
        stats.ugv.frames_in + stats.uav.frames_in,
        link.sent,
        "what tandem sent is what the vehicles heard"
    );
}

/// Datagrams between tandem and the UAV, passed on and recorded; on
/// demand one old datagram is sent again each way.
struct Relay {
    /// Where tandem sends (its `uav` endpoint).
    front_addr: SocketAddr,
    /// The relay's address as the UAV sees it (its peer).
    back_addr: SocketAddr,
    /// Datagrams passed on, tandem → UAV and UAV → tandem.
    passed: Arc<AtomicUsize>,
    replay: tokio::sync::oneshot::Sender<()>,
    task: tokio::task::JoinHandle<()>,
}

impl Relay {
    async fn start(uav: SocketAddr) -> Relay {
        let front = UdpSocket::bind("127.0.0.1:0").await.expect("bind");
        let back = UdpSocket::bind("127.0.0.1:0").await.expect("bind");
        let (front_addr, back_addr) = (
            front.local_addr().expect("addr"),
            back.local_addr().expect("addr"),
        );
        let passed = Arc::new(AtomicUsize::new(0));
        let (replay, mut replay_rx) = tokio::sync::oneshot::channel();
        let count = passed.clone();
        let task = tokio::spawn(async move {
            let (mut up, mut down) = (Vec::<Vec<u8>>::new(), Vec::<Vec<u8>>::new());
            let mut tandem: Option<SocketAddr> = None;
            let mut replayed = false;
            let (mut a, mut b) = (vec![0u8; 2048], vec![0u8; 2048]);
            loop {
                tokio::select! {
                    r = front.recv_from(&mut a) => if let Ok((n, from)) = r {
                        tandem = Some(from);
                        let _ = back.send_to(&a[..n], uav).await;
                        up.push(a[..n].to_vec());
                        count.fetch_add(1, Ordering::Relaxed);
                    },
                    r = back.recv_from(&mut b) => if let Ok((n, _)) = r {
                        if let Some(to) = tandem {
                            let _ = front.send_to(&b[..n], to).await;
                        }
                        down.push(b[..n].to_vec());
                        count.fetch_add(1, Ordering::Relaxed);
                    },
                    _ = &mut replay_rx, if !replayed => {
                        replayed = true;
                        // The tenth datagram each way, long since verified.
                        if let (Some(old_up), Some(old_down), Some(to)) = (up.get(9), down.get(9), tandem) {
                            let _ = back.send_to(old_up, uav).await;
                            let _ = front.send_to(old_down, to).await;
                        }
                    }
                }
            }
        });
        Relay {
            front_addr,
            back_addr,
            passed,
            replay,
            task,
        }
    }
}

/// Asserts the flight ended as the test's Ctrl-C ended it, not before:
/// `why` says what that shows.
#[track_caller]
fn assert_interrupted(s: &tandem::report::summary::RunSummary, why: &str) {
    assert_eq!(
        s.outcome,
        Outcome::Stopped(StopReason::Interrupted {
            signal: Signal::Interrupt
        }),
        "{why}: {}",
        s.human()
    );
}

async fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    while !done() {
        assert!(
            tokio::time::Instant::now() < deadline,
            "timed out waiting: {what}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// GIVEN a signed flight of 4.1.2 whose UAV link goes through a relay,
/// WHEN, flying, the relay sends an old datagram again each way, and an
/// intruder sends garbage, an unsigned DO_SET_MODE BRAKE and a signed one
/// from system id 99, THEN both replays are refused (by tandem and by the
/// UAV), the intruder is refused or ignored and gets no answer, the UAV's
/// peer stays the relay, and the flight goes on in GUIDED until stopped.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replays_and_intruders_are_refused_in_flight() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_2.toml");
    let sitl = start_sitl(&m, Some(PASSPHRASE)).await;
    let relay = Relay::start(sitl.uav_addr).await;
    let options = run_options(sitl.ugv_addr, relay.front_addr, setup(PASSPHRASE));
    let (stop, shutdown) = Shutdown::channel();
    let steps = Arc::new(AtomicUsize::new(0));
    let counted = steps.clone();
    let uav_system_id = m.uav.system_id;
    let flight = tokio::spawn(async move {
        udp::fly(&m, &options, shutdown, &mut |_| {
            counted.fetch_add(1, Ordering::Relaxed);
        })
        .await
    });
    // Flying: 5 s of mission time at 20 Hz.
    wait_until("100 control steps", || steps.load(Ordering::Relaxed) >= 100).await;
    let _ = relay.replay.send(());
    let before = relay.passed.load(Ordering::Relaxed);
    wait_until("traffic after the replay", || {
        relay.passed.load(Ordering::Relaxed) > before + 50
    })
    .await;

    let intruder = UdpSocket::bind("127.0.0.1:0").await.expect("bind");
    let brake = |target: u8| {
        apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            command: apm::MavCmd::MAV_CMD_DO_SET_MODE,
            param1: 1.0,
            param2: 17.0,
            target_system: target,
            target_component: 1,
            ..apm::COMMAND_LONG_DATA::DEFAULT
        })
    };
    let header = MavHeader {
        system_id: 99,
        component_id: 190,
        sequence: 0,
    };
    let mut unsigned = Vec::new();
    mavlink::write_v2_msg(&mut unsigned, header, &brake(uav_system_id)).expect("in memory");
    let insider = LinkSigner::new(&setup(PASSPHRASE), 9);
    let signed = insider.sign(header, &brake(uav_system_id));
    for datagram in [
        &[0xFD, 0x09, 0x00, 0x00, 0x13, 0x37, 0xFE][..],
        &unsigned[..],
        signed.raw_bytes(),
    ] {
        intruder
            .send_to(datagram, sitl.uav_addr)
            .await
            .expect("send");
    }
    // The UAV has taken all three once it counts them (the garbage, the
    // unsigned frame refused, the keyed one not from its ground station);
    // it would have answered the intruder as it took them.
    let taken = |st: &tandem_sitl::server::ServerStats| {
        st.uav.garbage_datagrams >= 1
            && st.uav.refused_unsigned >= 1
            && st.uav_vehicle.not_from_gcs >= 1
    };
    wait_until("the UAV to take the intruder's datagrams", || {
        taken(&sitl.stats())
    })
    .await;
    let mid = sitl.stats();
    // What it sends after taking them goes to its peer: once it has sent
    // again, an answer to the intruder would have been queued before.
    wait_until("the UAV to send again", || {
        sitl.stats().uav.datagrams_out > mid.uav.datagrams_out
    })
    .await;
    let mut buf = [0u8; 512];
    let answer = intruder.try_recv_from(&mut buf);
    assert!(
        matches!(&answer, Err(e) if e.kind() == std::io::ErrorKind::WouldBlock),
        "the intruder got an answer: {answer:?}"
    );
    stop.send(Signal::Interrupt).expect("the run listens");
    let (run, _) = flight
        .await
        .expect("the flight task")
        .unwrap_or_else(|e| panic!("{e:#}"));
    relay.task.abort();
    let stats = sitl.stats();
    sitl.shutdown().await;

    let s = run.summary;
    assert_interrupted(&s, "the UAV stayed in GUIDED until stopped");
    // tandem refused the replayed UAV frame, once, and said so.
    let signing = s.link.and_then(|l| l.signing).expect("signing counts");
    eprintln!(
        "tandem: {signing:?}\nSITL uav: {:?}\nSITL uav vehicle: {:?}",
        stats.uav, stats.uav_vehicle
    );
    assert_eq!(signing.refused.uav.replayed, 1, "{signing:?}");
    assert_eq!(signing.refused.uav.total(), 1, "{signing:?}");
    assert_eq!(signing.refused.ugv.total(), 0, "{signing:?}");
    assert!(s.events.iter().any(|e| e.kind
        == EventKind::FramesRefused {
            link: LinkId::Uav,
            refusal: Refusal::Replayed
        }));
    // The UAV refused the replay and the unsigned intruder, ignored the
    // keyed one (system 99), and kept the relay as its peer.
    let l = mid.uav;
    assert_eq!(
        (
            l.refused_replayed,
            l.refused_unsigned,
            l.refused_bad_signature
        ),
        (1, 1, 0),
        "{l:?}"
    );
    assert_eq!(l.peer, Some(relay.back_addr), "{l:?}");
    assert!(l.not_from_peer >= 1, "{l:?}");
    assert_eq!(mid.uav_vehicle.not_from_gcs, 1, "{:?}", mid.uav_vehicle);
    assert!(l.garbage_datagrams >= 1, "{l:?}");
}

/// GIVEN `require_signed` and a UAV that does not sign (then one that signs
/// with another key), WHEN tandem starts, THEN it fails with the start-up
/// error that names signing and says what to change, after a few refused
/// frames (not the connect timeout's error, which waiting it out would give).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_that_does_not_sign_fails_the_start_naming_signing() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    for (vehicle_key, expected) in [
        (None, Refusal::Unsigned),
        (Some("another key"), Refusal::BadSignature),
    ] {
        let sitl = start_sitl(&m, vehicle_key).await;
        let options = run_options(sitl.ugv_addr, sitl.uav_addr, setup(PASSPHRASE));
        let result = udp::fly(&m, &options, Shutdown::never(), &mut |_| {}).await;
        sitl.shutdown().await;
        let Err(RunError::Start(e @ StartError::SigningRefused { refusal, count, .. })) = &result
        else {
            panic!(
                "expected a signing start-up error, got {:?}",
                result.map(|(r, _)| r.summary.outcome)
            );
        };
        let message = e.to_string();
        eprintln!("{message}");
        assert_eq!(*refusal, expected);
        assert!(*count >= 3, "{message}");
        assert!(message.contains("signing"), "{message}");
    }
}

/// The raw frame of a `.tlog` entry, as a signing check takes it.
fn raw_frame(entry: &tandem::link::tlog::TlogEntry) -> mavlink::MAVLinkMessageRaw {
    mavlink::MavlinkReader::new(&entry.frame[..])
        .read_any_raw_message::<apm::MavMessage>()
        .expect("a logged frame reads back")
}

/// A signed frame's link id (the first signature byte).
fn signature_link_id(entry: &tandem::link::tlog::TlogEntry) -> u8 {
    entry.frame[entry.frame.len() - 13]
}

/// GIVEN a signed flight of 4.1.2 with its `.tlog`, WHEN, flying, every
/// frame tandem sent the UAV in the log so far is sent to the UAV again
/// (the attack: replay a captured log), THEN the log holds the frames as
/// they crossed the links, signed; the UAV refuses every replayed frame as
/// replayed and the flight goes on; and tandem's own check refuses a UAV
/// frame of the log a second time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_replayed_from_the_tlog_are_refused() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_2.toml");
    let dir = std::env::temp_dir().join(format!("tandem-signing-tlog-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let tlog_path = dir.join("flight.tlog");
    let sitl = start_sitl(&m, Some(PASSPHRASE)).await;
    let mut options = run_options(sitl.ugv_addr, sitl.uav_addr, setup(PASSPHRASE));
    options.tlog = Some(tlog_path.clone());
    let (stop, shutdown) = Shutdown::channel();
    let steps = Arc::new(AtomicUsize::new(0));
    let counted = steps.clone();
    let (ugv_id, uav_id) = (m.ugv.system_id, m.uav.system_id);
    let flight = tokio::spawn(async move {
        udp::fly(&m, &options, shutdown, &mut |_| {
            counted.fetch_add(1, Ordering::Relaxed);
        })
        .await
    });
    wait_until("100 control steps", || steps.load(Ordering::Relaxed) >= 100).await;

    // The log so far (it is flushed as frames come).
    let log = tandem::link::tlog::read_tlog(&tlog_path).expect("the tlog reads");
    let ours = tandem::link::DEFAULT_OUR_SYSTEM_ID;
    let unsigned = log.entries.iter().filter(|e| !e.is_signed()).count();
    assert_eq!(unsigned, 0, "every logged frame keeps its signature");
    let to_uav: Vec<_> = log
        .entries
        .iter()
        .filter(|e| e.header.system_id == u32::from(ours) && signature_link_id(e) == 1)
        .collect();
    assert!(to_uav.len() > 50, "{} frames to the UAV", to_uav.len());
    assert!(
        to_uav
            .iter()
            .any(|e| matches!(e.message, apm::MavMessage::COMMAND_LONG(_))),
        "the log has the commands (arm, take-off) to replay"
    );

    let before = sitl.stats().uav;
    let attacker = UdpSocket::bind("127.0.0.1:0").await.expect("bind");
    for e in &to_uav {
        attacker
            .send_to(&e.frame, sitl.uav_addr)
            .await
            .expect("send");
    }
    let expected = before.refused_replayed + to_uav.len() as u64;
    wait_until("the UAV to refuse every replayed frame", || {
        sitl.stats().uav.refused_replayed >= expected
    })
    .await;
    let after = sitl.stats().uav;
    assert_eq!(after.refused_replayed, expected, "{after:?}");
    assert_eq!(after.refused_bad_signature, before.refused_bad_signature);
    assert_eq!(
        after.signed_in - before.signed_in,
        after.frames_in - before.frames_in,
        "only tandem's live frames were taken: {after:?}"
    );

    // tandem's check, as its reader runs it, on the UAV's frames of the log.
    let signer = LinkSigner::new(&setup(PASSPHRASE), 1);
    let from_uav: Vec<_> = log
        .entries
        .iter()
        .filter(|e| e.header.system_id == u32::from(uav_id))
        .collect();
    assert!(
        from_uav.len() > 50,
        "{} frames from the UAV",
        from_uav.len()
    );
    for e in &from_uav {
        assert_eq!(
            signer.check(&raw_frame(e)),
            Ok(true),
            "first time: verified"
        );
    }
    assert_eq!(
        signer.check(&raw_frame(from_uav[0])),
        Err(Refusal::Replayed),
        "a frame of the log seen again"
    );
    assert!(log
        .entries
        .iter()
        .any(|e| e.header.system_id == u32::from(ugv_id)));

    stop.send(Signal::Interrupt).expect("the run listens");
    let (run, _) = flight
        .await
        .expect("the flight task")
        .unwrap_or_else(|e| panic!("{e:#}"));
    sitl.shutdown().await;
    let _ = std::fs::remove_dir_all(&dir);
    let s = run.summary;
    assert_interrupted(&s, "the replay did not end the flight");
    eprintln!(
        "replayed {} logged frames to the UAV: {} refused as replayed; {} UAV frames checked again by tandem",
        to_uav.len(),
        after.refused_replayed - before.refused_replayed,
        from_uav.len()
    );
}
