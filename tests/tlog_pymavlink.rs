//! pymavlink reads tandem's .tlog with the message counts the run summary reports.

mod common;

use std::path::Path;
use tandem::mission::Mission;
use tandem::run::lockstep::SimOptions;

/// `tests/interop/read_tlog.py` on `tlog`: pymavlink's counts of what it
/// holds (total, bad data, by system, by type), as JSON.
fn read_with_pymavlink(tlog: &Path) -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new("python3")
        .arg(root.join("tests/interop/read_tlog.py"))
        .arg(tlog)
        .output()
        .expect("python3 runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() != Some(3),
        "pymavlink is missing: pip install pymavlink ({stderr})"
    );
    assert!(out.status.success(), "read_tlog.py failed: {stderr}");
    serde_json::from_slice(&out.stdout).expect("read_tlog.py prints JSON")
}

fn mission(name: &str) -> Mission {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    Mission::load(&root.join("missions").join(name)).expect("mission loads")
}

#[test]
fn pymavlink_reads_the_tlog_with_the_summary_counts() {
    // GIVEN a lockstep run of thesis 4.1.2 written to a run folder
    let m = mission("thesis_4_1_2.toml");
    let dir = std::env::temp_dir().join(format!("tandem-pymavlink-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = tandem::run::folder::sim_to_folder(&m, &SimOptions::default(), &dir, &mut |_| {})
        .expect("sim");
    let link = run.summary.link.expect("link counts");
    let tlog = dir.join(tandem::run::folder::TLOG_FILE);
    // WHEN pymavlink's mavlink_connection reads the log
    let counts = read_with_pymavlink(&tlog);
    // THEN it sees every frame, none bad, split by sender as the summary says
    assert_eq!(counts["bad_data"].as_u64(), Some(0));
    assert_eq!(counts["total"].as_u64(), Some(link.sent + link.received));
    assert_eq!(counts["by_system"]["255"].as_u64(), Some(link.sent));
    let from_vehicles: u64 = [m.ugv.system_id, m.uav.system_id]
        .iter()
        .filter_map(|id| counts["by_system"][id.to_string()].as_u64())
        .sum();
    assert_eq!(from_vehicles, link.received);
    // ... and the same counts per message type as tandem's own reader
    let ours = tandem::link::tlog::read_tlog(&tlog).expect("tlog reads back");
    for (kind, n) in ours.counts_by_type() {
        assert_eq!(counts["by_type"][&kind].as_u64(), Some(n), "{kind}");
    }
    assert_eq!(
        counts["by_type"].as_object().map(|o| o.len()),
        Some(ours.counts_by_type().len())
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// GIVEN a flight over MAVLink/UDP against the SITL (the real wire) WHEN its
/// run folder's .tlog is read by pymavlink THEN it holds exactly the frames
/// the summary counts as sent and received, and the folder is complete.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_reads_a_udp_flight_tlog_with_the_summary_counts() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = mission("thesis_4_1_1_vmax065.toml");
    let dir = std::env::temp_dir().join(format!("tandem-udp-tlog-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut folder = tandem::run::folder::FlightFolder::create(&dir, &m).expect("folder");
    let sim = SimOptions {
        tlog: Some(folder.tlog_path()),
        ..SimOptions::default()
    };
    let shutdown = tandem::run::udp::Shutdown::never();
    let (run, _) = common::fly_over_udp(&m, sim, shutdown, &mut |row| folder.row(row)).await;
    folder.finish(&run).expect("folder finishes");
    assert!(run.summary.completed, "{}", run.summary.human());
    for f in [
        "mission.toml",
        "steps.csv",
        "telemetry.tlog",
        "summary.json",
        "arcs.json",
        "plots/path.svg",
    ] {
        let len = std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{f} missing or empty");
    }
    let link = run.summary.link.expect("link counts");
    let counts = read_with_pymavlink(&dir.join(tandem::run::folder::TLOG_FILE));
    assert_eq!(counts["bad_data"].as_u64(), Some(0));
    assert_eq!(
        counts["total"].as_u64(),
        Some(link.sent + link.received),
        "{counts}"
    );
    assert_eq!(
        counts["by_system"]["255"].as_u64(),
        Some(link.sent),
        "{counts}"
    );
    // The real wire carries what the controller reads and sends.
    for kind in [
        "HEARTBEAT",
        "LOCAL_POSITION_NED",
        "ATTITUDE",
        "EXTENDED_SYS_STATE",
        "SET_POSITION_TARGET_LOCAL_NED",
        "COMMAND_LONG",
        "COMMAND_ACK",
    ] {
        assert!(
            counts["by_type"][kind].as_u64().unwrap_or(0) > 0,
            "no {kind} in {counts}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
