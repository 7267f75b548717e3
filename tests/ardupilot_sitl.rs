//! tandem against the real firmware: ArduRover and ArduCopter SITL
//! (`../shared/ardupilot`, found through `$TANDEM_ARDUPILOT_DIR`), started
//! cold by the test at 5× real time, flown by `tandem run`'s runner exactly
//! as real vehicles are. Without `TANDEM_ARDUPILOT_DIR` the tests skip
//! (`.ci/run` says so in its log); set to a folder that does not hold the
//! firmware they fail, naming what is missing.

#[macro_use]
mod common;

use common::ardupilot::{one_at_a_time, Firmware};
use tandem::mission::Mission;
use tandem::report::summary::RunSummary;
use tandem::run::udp::{self, RunOptions, Shutdown};

/// SITL speed-up. Six figure eights beside a CI run on 2 cores: at 10× UAV
/// formation error rms 0.084–0.095 m, max 0.19–0.30 m (bounds 0.10 / 0.30:
/// a correct build failed now and then); at 5× 0.078–0.088 m, max
/// 0.16–0.21 m, as at 1× (0.078 / 0.16): a scheduling hiccup of the host
/// lasts five times longer in vehicle time at 5×, ten times at 10×.
const SPEEDUP: f64 = 5.0;

/// GIVEN a folder with the copter's binary only, and one with every file
/// but a rover binary that cannot be run, WHEN the firmware tests look for
/// the firmware there THEN they refuse it, naming each file missing.
#[test]
fn a_folder_without_the_firmware_is_refused_naming_what_is_missing() {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("tandem-no-firmware-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("bin")).expect("a folder");
    let copter = dir.join("bin/arducopter");
    std::fs::write(&copter, "").expect("a file");
    std::fs::set_permissions(&copter, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let why = common::ardupilot::firmware_in(&dir).expect_err("no rover, no parameters");
    for f in &common::ardupilot::FIRMWARE_FILES[1..] {
        assert!(why.contains(f), "{f} not named: {why}");
    }
    assert!(!why.contains("bin/arducopter"), "{why}");
    std::fs::create_dir_all(dir.join("params")).expect("a folder");
    for f in &common::ardupilot::FIRMWARE_FILES[1..] {
        std::fs::write(dir.join(f), "").expect("a file");
    }
    let why = common::ardupilot::firmware_in(&dir).expect_err("a rover that cannot run");
    assert!(
        why.contains("bin/ardurover (not an executable file)"),
        "{why}"
    );
    std::fs::set_permissions(
        dir.join("bin/ardurover"),
        std::fs::Permissions::from_mode(0o755),
    )
    .expect("chmod");
    assert_eq!(common::ardupilot::firmware_in(&dir), Ok(dir.clone()));
    let _ = std::fs::remove_dir_all(&dir);
}

/// GIVEN ArduRover and ArduCopter SITL just launched, with the same home
/// WHEN `missions/ardupilot_figure_eight.toml` is flown (take-off from the
/// UGV, 60 s on the figure eight at Vmax 0.65 with speed reduction, landing
/// on the stopped UGV) THEN the start-up waits out the firmware's own
/// start-up (no valid position for ~41 s, transient pre-arm failures) with
/// no manual retry, and the mission completes with path error rms ≤ 3 cm,
/// UAV formation error rms ≤ 10 cm and max ≤ 30 cm (after the take-off
/// transient), and touchdown within 10 cm of the platform centre.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn figure_eight_on_ardurover_and_arducopter_from_a_cold_start() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let m = common::mission("ardupilot_figure_eight.toml");
    let s = fly_cold(&dir, &m).await;
    eprintln!("on the firmware:\n{}", s.human());
    assert_figure_eight_figures(&s);
}

/// A fresh pair of SITLs, then the mission on them.
async fn fly_cold(dir: &std::path::Path, m: &Mission) -> RunSummary {
    let fw = Firmware::start(dir, SPEEDUP);
    let mut options = RunOptions::new(fw.ugv_endpoint(), fw.uav_endpoint());
    // A cold start and the mission, at the speed-up, with room to spare.
    options.max_wall_s = Some(240.0);
    let (run, _) = udp::fly(m, &options, Shutdown::never(), &mut |_| {})
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    run.summary
}

/// The firmware thresholds: path error rms ≤ 3 cm, UAV formation error rms
/// ≤ 10 cm and max ≤ 30 cm, the one landing within 10 cm.
fn assert_figure_eight_figures(s: &RunSummary) {
    assert!(s.completed, "{}", s.human());
    common::assert_rms_at_most(s, (0.03, 0.10));
    common::assert_at_most(
        s,
        "UAV formation error max",
        s.uav_formation_error_max_m,
        0.30,
    );
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    assert!(s.landings[0].offset_m <= 0.10, "{}", s.human());
    // A real run's figures are the controller's view, and say so.
    assert_eq!(s.source, tandem::report::summary::FigureSource::Telemetry);
}

/// GIVEN ArduCopter SITL just launched WHEN `tandem identify` flies its
/// default steps on it THEN every axis is fitted, the horizontal
/// acceleration and jerk limits come out near the firmware's own
/// WPNAV_ACCEL (2.5 m/s²) and PSC_JERK_XY (5 m/s³), AND the mission with the
/// printed lines in it flies the figure eight on a fresh pair within the
/// thresholds of [`assert_figure_eight_figures`].
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn identify_on_arducopter_then_fly_its_model() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let m = common::mission("ardupilot_figure_eight.toml");
    let fw = Firmware::start(&dir, SPEEDUP);
    let mut options = RunOptions::new(fw.ugv_endpoint(), fw.uav_endpoint());
    options.ugv = None;
    options.max_wall_s = Some(240.0);
    let plan = tandem::executor::identify::Plan::default();
    let (run, records) = udp::identify(&m, &options, plan, Shutdown::never())
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    drop(fw);
    assert!(run.summary.completed, "{}", run.summary.human());
    let limits = tandem::executor::identify::axis_limits(&m);
    let fit = tandem::executor::identify::fit(&records, limits);
    eprintln!("{}", fit.mission_lines());
    assert_eq!(fit.axes.len(), 4, "{fit:?}");
    for axis in [
        tandem::executor::identify::Axis::X,
        tandem::executor::identify::Axis::Y,
    ] {
        let a = fit.axis(axis).expect("fitted");
        assert!((a.arducopter.accel_max - 2.5).abs() < 0.4, "{a:?}");
        assert!((a.arducopter.jerk_max - 5.0).abs() < 1.0, "{a:?}");
        assert!(a.nrmse_arducopter < 0.1, "{a:?}");
    }
    let merged = fit.merged_into(&m.source).expect("merges");
    let with_fit = Mission::from_toml_str(&merged).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        (with_fit.uav.max_accel_mps2
            - fit
                .axis(tandem::executor::identify::Axis::X)
                .map_or(0.0, |a| a.arducopter.accel_max))
        .abs()
            < 0.2
    );
    let s = fly_cold(&dir, &with_fit).await;
    eprintln!("with the identified model:\n{}", s.human());
    assert_figure_eight_figures(&s);
}

/// The next COMMAND_ACK on `socket` within `limit_ms` of wall time, raw.
async fn next_ack(
    socket: &tokio::net::UdpSocket,
    limit_ms: u64,
) -> Option<(mavlink::MAVLinkMessageRaw, std::net::SocketAddr)> {
    use mavlink::dialects::ardupilotmega as apm;
    use mavlink::MessageData;
    let deadline = tokio::time::Instant::now() + std::time::Duration::from_millis(limit_ms);
    let mut buf = vec![0u8; 2048];
    loop {
        let left = deadline.checked_duration_since(tokio::time::Instant::now())?;
        let (n, from) = tokio::time::timeout(left, socket.recv_from(&mut buf))
            .await
            .ok()?
            .ok()?;
        let mut reader = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok(raw) = reader.read_any_raw_message::<apm::MavMessage>() {
            if raw.message_id() == apm::COMMAND_ACK_DATA::ID {
                return Some((raw, from));
            }
        }
    }
}

/// GIVEN ArduCopter just launched, on its telemetry port SERIAL1, WHEN a
/// SETUP_SIGNING keys it (as MAVProxy's `signing setup` does) THEN an
/// unsigned command goes unanswered, one signed by tandem's link signer is
/// answered with a frame tandem verifies with the key, and the same signed
/// frame sent again (a replay) goes unanswered: tandem and the firmware
/// sign and check alike.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tandem_and_arducopter_sign_and_check_alike() {
    use mavlink::dialects::ardupilotmega as apm;
    use mavlink::{MAVLinkMessageRaw, MavHeader};
    use tandem::link::signing::{LinkSigner, SigningKey, SigningSetup};

    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let (_fw, port) = Firmware::start_copter_with_telemetry(&dir, SPEEDUP);
    let socket = tokio::net::UdpSocket::bind(("127.0.0.1", port))
        .await
        .expect("the telemetry port");
    let mut buf = vec![0u8; 2048];
    // The vehicle sends to us: learn its address from its first datagram.
    let (_, vehicle) = tokio::time::timeout(
        std::time::Duration::from_secs(30),
        socket.recv_from(&mut buf),
    )
    .await
    .expect("the copter talks on SERIAL1 within 30 s")
    .expect("a datagram");
    let header = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let request = apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        command: apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
        param1: 148.0, // AUTOPILOT_VERSION
        target_system: 2,
        target_component: 1,
        ..apm::COMMAND_LONG_DATA::DEFAULT
    });
    let unsigned = |msg: &apm::MavMessage| {
        let mut bytes = Vec::new();
        mavlink::write_v2_msg(&mut bytes, header, msg).expect("in memory");
        bytes
    };
    let setup = SigningSetup {
        key: SigningKey::from_text("tandem field key").expect("a key"),
        require_signed: true,
    };
    // The signing clock: 10 µs since 2015-01-01 (Unix 1420070400 s).
    let now_ticks = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("after 1970")
        .as_micros() as u64
        / 10
        - 1_420_070_400 * 100_000;
    let key_it = apm::MavMessage::SETUP_SIGNING(apm::SETUP_SIGNING_DATA {
        initial_timestamp: now_ticks,
        target_system: 2,
        target_component: 1,
        secret_key: *setup.key.bytes(),
    });
    socket
        .send_to(&unsigned(&key_it), vehicle)
        .await
        .expect("send");
    // Keyed once it signs what it sends (MAVLink 2, incompat flag 1).
    let deadline = tokio::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        let left = deadline
            .checked_duration_since(tokio::time::Instant::now())
            .expect("ArduCopter signs its frames within 10 s of SETUP_SIGNING");
        if let Ok(Ok((n, _))) = tokio::time::timeout(left, socket.recv_from(&mut buf)).await {
            if n > 2 && buf[0] == 0xFD && buf[2] & 0x01 != 0 {
                break;
            }
        }
    }

    socket
        .send_to(&unsigned(&request), vehicle)
        .await
        .expect("send");
    assert!(
        next_ack(&socket, 1500).await.is_none(),
        "a keyed ArduCopter answered an unsigned command on SERIAL1"
    );
    let signer = LinkSigner::new(&setup, 0);
    let signed = signer.sign(header, &request);
    socket
        .send_to(signed.raw_bytes(), vehicle)
        .await
        .expect("send");
    let (ack, _) = next_ack(&socket, 3000)
        .await
        .expect("ArduCopter answers a command tandem signed");
    assert_eq!(
        signer.check(&ack),
        Ok(true),
        "tandem verifies ArduCopter's signature"
    );
    assert!(matches!(ack, MAVLinkMessageRaw::V2(_)));
    socket
        .send_to(signed.raw_bytes(), vehicle)
        .await
        .expect("send");
    assert!(
        next_ack(&socket, 1500).await.is_none(),
        "ArduCopter answered a replayed frame"
    );
}
