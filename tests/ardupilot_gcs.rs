//! The operator's ground station beside tandem, on the real firmware:
//! ArduRover and ArduCopter SITL (`$TANDEM_ARDUPILOT_DIR`, cold, at 5×),
//! tandem's runner with `--gcs` to a pymavlink ground station
//! (`tests/interop/gcs.py`, system 254). Without `TANDEM_ARDUPILOT_DIR`
//! the tests skip (`.ci/run` says so); set to a folder without the
//! firmware they fail.

#[macro_use]
mod common;

use common::ardupilot::{free_port, one_at_a_time, Extras, Firmware};
use common::events_of;
use std::io::{BufRead, Write};
use std::process::{Command, Stdio};
use tandem::mission::Mission;
use tandem::report::record::Row;
use tandem::report::summary::RunSummary;
use tandem::run::udp::{self, RunOptions, Shutdown};

/// As tests/ardupilot_sitl.rs (its speed-up's spread is measured there).
const SPEEDUP: f64 = 5.0;

/// The pymavlink ground station, listening on a free port; its JSON goes
/// to the returned path.
fn ground_station(args: &[String]) -> (std::process::Child, u16, std::path::PathBuf) {
    let port = free_port();
    let out = std::env::temp_dir().join(format!("tandem-gcs-{}-{port}.json", std::process::id()));
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/gcs.py");
    let child = Command::new("python3")
        .arg(script)
        .args(["--listen", &port.to_string(), "--out"])
        .arg(&out)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 runs (pymavlink: tests/interop/requirements.txt)");
    (child, port, out)
}

/// What the ground station wrote.
fn seen(mut child: std::process::Child, out: &std::path::Path) -> serde_json::Value {
    let status = child.wait().expect("the ground station ends");
    assert!(status.success(), "the ground station failed: {status}");
    let text = std::fs::read_to_string(out).expect("its JSON");
    let _ = std::fs::remove_file(out);
    serde_json::from_str(&text).expect("JSON")
}

/// Flies `m` on a fresh pair with the ground station at `gcs_port`.
async fn fly_with_gcs(fw: &Firmware, m: &Mission, gcs_port: u16) -> (RunSummary, Vec<Row>) {
    let mut options = RunOptions::new(fw.ugv_endpoint(), fw.uav_endpoint());
    options.max_wall_s = Some(300.0);
    options.gcs = vec![format!("udpout:127.0.0.1:{gcs_port}")
        .parse()
        .expect("endpoint")];
    let mut rows = Vec::new();
    let (run, _) = udp::fly(m, &options, Shutdown::never(), &mut |r| {
        rows.push(r.clone())
    })
    .await
    .unwrap_or_else(|e| panic!("{e:#}"));
    (run.summary, rows)
}

/// GIVEN the figure eight on the firmware with a pymavlink ground station
/// on `--gcs` that pauses 20 s into the navigation and continues at 30 s
/// WHEN flown THEN the ground station saw both vehicles' positions at
/// ≥ 4 Hz and their HEARTBEATs, tandem's HEARTBEAT, a STATUSTEXT for every
/// phase and the NAMED_VALUE_FLOATs; both commands ACCEPTED; the UGV below
/// 0.05 m/s within 2 s of the pause, the UAV within 0.15 m of its formation
/// while paused; the mission completed within the firmware thresholds (path
/// ≤ 0.03 m rms, UAV ≤ 0.10 m rms); and the UAV's home read back from the
/// copter (HOME_POSITION) within 1 m of the UGV while it flew.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_ground_station_sees_both_and_pauses_and_continues_the_formation() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let m = common::mission("ardupilot_figure_eight.toml");
    let (gcs, port, out) = ground_station(&[
        "--at".into(),
        "20:pause".into(),
        "--at".into(),
        "30:continue".into(),
    ]);
    let fw = Firmware::start(&dir, SPEEDUP);
    let (s, rows) = fly_with_gcs(&fw, &m, port).await;
    drop(fw);
    let g = seen(gcs, &out);
    eprintln!("on the firmware:\n{}", s.human());
    assert!(s.completed, "{}", s.human());
    common::assert_rms_at_most(&s, (0.03, 0.10));
    for (sysid, name) in [("1", "ugv"), ("2", "uav")] {
        let r = &g["rates"][sysid];
        let hz = r["global_position_hz"]
            .as_f64()
            .unwrap_or(0.0)
            .max(r["local_position_hz"].as_f64().unwrap_or(0.0));
        assert!(
            hz >= 4.0,
            "{name}: position at {hz:.1} Hz: {r} {}",
            g["counts"]
        );
        assert!(
            r["heartbeats"].as_u64().unwrap_or(0) > 0,
            "{name}: no HEARTBEAT"
        );
    }
    assert!(
        g["tandem_heartbeats"].as_u64().unwrap_or(0) > 10,
        "{}",
        g["counts"]
    );
    let texts: Vec<String> = g["statustexts"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|t| t["text"].as_str().map(str::to_string))
        .collect();
    for i in 1..=m.phases.len() {
        assert!(
            texts.iter().any(|t| t.contains(&format!("phase {i}:"))),
            "no STATUSTEXT for phase {i}: {texts:?}"
        );
    }
    for name in ["form_err", "path_err", "ugv_speed", "phase"] {
        assert!(
            g["named"][name].as_u64().unwrap_or(0) > 0,
            "no {name}: {}",
            g["named"]
        );
    }
    let accepted = g["acks"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|a| a["command"] == 193 && a["result"] == 0)
        .count();
    assert_eq!(accepted, 2, "{}", g["acks"]);
    let (paused, resumed) = (events_of(&s, "paused"), events_of(&s, "resumed"));
    assert_eq!((paused.len(), resumed.len()), (1, 1), "{:?}", s.events);
    let t0 = paused[0]["t_s"].as_f64().expect("t");
    let t1 = resumed[0]["t_s"].as_f64().expect("t");
    let during = |from: f64, to: f64| rows.iter().filter(move |r| r.t_s >= from && r.t_s < to);
    let fastest = during(t0 + 2.0, t1)
        .map(|r| r.ugv_speed_mps.abs())
        .fold(0.0, f64::max);
    assert!(
        fastest < 0.05,
        "UGV at {fastest:.3} m/s 2 s after the pause"
    );
    let uav_max = during(t0, t1).map(|r| r.uav_error_m).fold(0.0, f64::max);
    assert!(
        uav_max <= 0.15,
        "UAV {uav_max:.3} m from its formation while paused"
    );
    let flying: Vec<f64> = g["home"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|h| h["uav_alt_m"].as_f64().unwrap_or(0.0) > 0.5)
        .filter_map(|h| h["distance_m"].as_f64())
        .collect();
    assert!(
        flying.len() >= 10,
        "HOME_POSITION read back {} times in flight",
        flying.len()
    );
    let worst = flying.iter().cloned().fold(0.0, f64::max);
    assert!(worst <= 1.0, "the UAV's home {worst:.2} m from the UGV");
    // tandem's own readback says the same.
    let home = events_of(&s, "home_followed");
    assert_eq!(home.len(), 1, "{:?}", s.events);
    let tandem_worst = home[0]["max_offset_m"].as_f64().unwrap_or(f64::NAN);
    assert!(
        tandem_worst <= 1.0,
        "tandem saw the home {tandem_worst:.2} m from the platform"
    );
    eprintln!(
        "home within {worst:.2} m of the UGV over {} readings; UAV {uav_max:.3} m while paused",
        flying.len()
    );
}

/// GIVEN the figure eight on the firmware WHEN the ground station sends
/// NAV_RETURN_TO_LAUNCH to tandem 20 s into the navigation THEN it is
/// ACCEPTED and the UAV lands on the platform (in the two-SITL world: on
/// the ground at the UGV's position) within 0.10 m.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recall_from_the_ground_station_lands_the_uav_on_the_ugv() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let m = common::mission("ardupilot_figure_eight.toml");
    let (gcs, port, out) = ground_station(&["--at".into(), "20:recall".into()]);
    let fw = Firmware::start(&dir, SPEEDUP);
    let (s, _) = fly_with_gcs(&fw, &m, port).await;
    drop(fw);
    let g = seen(gcs, &out);
    eprintln!("on the firmware:\n{}", s.human());
    assert!(s.completed, "{}", s.human());
    let acks = g["acks"].as_array().cloned().unwrap_or_default();
    assert!(
        acks.iter().any(|a| a["command"] == 20 && a["result"] == 0),
        "{acks:?}"
    );
    assert_eq!(events_of(&s, "recalled").len(), 1);
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    assert!(s.landings[0].offset_m <= 0.10, "{}", s.human());
    assert!(s.duration_s < 60.0, "the navigation was not cut short");
}

/// GIVEN ArduCopter with a 500 mAh BATT_CAPACITY (its percentage is the
/// charge drawn against it: 28 A in hover, 92 %/min) WHEN the figure eight
/// is flown THEN the battery's return level (30 %) recalls the UAV before
/// the navigation's end and it lands on the platform within 0.10 m.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_battery_at_its_return_level_recalls_the_uav_on_the_firmware() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let m = common::mission("ardupilot_figure_eight.toml");
    let extras = Extras {
        params: vec![("BATT_CAPACITY".into(), 500.0)],
        telemetry: false,
    };
    let fw = Firmware::start_with(&dir, SPEEDUP, &extras);
    let mut options = RunOptions::new(fw.ugv_endpoint(), fw.uav_endpoint());
    options.max_wall_s = Some(300.0);
    let (run, _) = udp::fly(&m, &options, Shutdown::never(), &mut |_| {})
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    drop(fw);
    let s = run.summary;
    eprintln!("on the firmware:\n{}", s.human());
    let low = events_of(&s, "battery_low");
    assert_eq!(low.len(), 1, "{:?}", s.events);
    assert_eq!(low[0]["action"], "return");
    assert!(s.completed, "{}", s.human());
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    assert!(s.landings[0].offset_m <= 0.10, "{}", s.human());
}

/// GIVEN both vehicles with the README's parameters (MAV_GCS_SYSID = 255,
/// tandem's id; FS_GCS_ENABLE = 1; FS_GCS_TIMEOUT = 5) and a ground station
/// at 254 heart-beating on tandem's `--gcs` AND on radios of its own to
/// each vehicle (their SERIAL1) WHEN `tandem run` is killed (`kill -9`) in
/// the navigation THEN the rover is in HOLD and the copter in RTL or LAND
/// within the configured timeout plus 1 s (the rover's is FS_GCS_TIMEOUT +
/// FS_TIMEOUT, 1.5 s, as Rover's failsafe_trigger adds them), in vehicle
/// time from the kill.
#[test]
fn killing_tandem_leaves_the_vehicles_to_their_own_failsafes() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    const FS_GCS_TIMEOUT_S: f64 = 5.0;
    const ROVER_FS_TIMEOUT_S: f64 = 1.5;
    let extras = Extras {
        params: vec![
            ("MAV_GCS_SYSID".into(), 255.0),
            ("FS_GCS_ENABLE".into(), 1.0),
            ("FS_GCS_TIMEOUT".into(), FS_GCS_TIMEOUT_S),
        ],
        telemetry: true,
    };
    let fw = Firmware::start_with(&dir, SPEEDUP, &extras);
    let (mut gcs, port, out) = ground_station(&[
        "--direct".into(),
        fw.ugv_telemetry_port.to_string(),
        "--direct".into(),
        fw.uav_telemetry_port.to_string(),
        "--after-kill-s".into(),
        "6".into(),
    ]);
    let mission = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("missions/ardupilot_figure_eight.toml");
    let run_dir = std::env::temp_dir().join(format!("tandem-kill-{}", std::process::id()));
    let mut tandem = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("run")
        .arg(&mission)
        .args([
            "--ugv",
            &fw.ugv_endpoint().to_string(),
            "--uav",
            &fw.uav_endpoint().to_string(),
        ])
        .args(["--gcs", &format!("udpout:127.0.0.1:{port}")])
        .arg("--out")
        .arg(&run_dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("tandem runs");
    // Kill it 15 s (vehicle) into the navigation, as the ground station reports.
    let mut lines = std::io::BufReader::new(gcs.stdout.take().expect("stdout")).lines();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(240);
    let mut nav_at_s = None;
    let mut modes = Vec::new();
    while let Some(Ok(line)) = lines.next() {
        assert!(
            std::time::Instant::now() < deadline,
            "no navigation within 240 s"
        );
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["PHASE", "2", t] => nav_at_s = t.parse::<f64>().ok(),
            ["PHASE", _, t] if nav_at_s.is_some() => {
                panic!("tandem left the navigation at {t} s before it was killed")
            }
            _ => {}
        }
        if nav_at_s.is_some() {
            break;
        }
    }
    assert!(nav_at_s.is_some(), "tandem never reached its navigation");
    std::thread::sleep(std::time::Duration::from_secs_f64(15.0 / SPEEDUP));
    tandem.kill().expect("kill -9");
    let _ = tandem.wait();
    let mut stdin = gcs.stdin.take().expect("stdin");
    writeln!(stdin, "killed").expect("tell the ground station");
    drop(stdin);
    for line in lines.map_while(Result::ok) {
        modes.push(line);
    }
    let g = seen(gcs, &out);
    drop(fw);
    let _ = std::fs::remove_dir_all(&run_dir);
    let killed = &g["killed_at_ms"];
    let safe_after_s = |sysid: u64, wanted: &[u64]| -> Option<f64> {
        let at_kill = killed[sysid.to_string()].as_f64()?;
        g["modes"].as_array()?.iter().find_map(|m| {
            let t = m["time_boot_ms"].as_f64()?;
            (m["sysid"] == sysid && t >= at_kill && wanted.contains(&m["custom_mode"].as_u64()?))
                .then(|| (t - at_kill) / 1000.0)
        })
    };
    let rover = safe_after_s(1, &[4]);
    let copter = safe_after_s(2, &[6, 9]);
    eprintln!("after kill -9: rover HOLD after {rover:?} s, copter RTL/LAND after {copter:?} s; {modes:?}");
    let rover_s = rover.unwrap_or_else(|| panic!("the rover never held: {}", g["modes"]));
    let copter_s = copter.unwrap_or_else(|| panic!("the copter never RTL/LANDed: {}", g["modes"]));
    assert!(
        rover_s <= FS_GCS_TIMEOUT_S + ROVER_FS_TIMEOUT_S + 1.0,
        "rover HOLD after {rover_s:.2} s"
    );
    assert!(
        copter_s <= FS_GCS_TIMEOUT_S + 1.0,
        "copter RTL/LAND after {copter_s:.2} s"
    );
}
