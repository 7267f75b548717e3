//! A run folder is complete, and its telemetry log holds what the summary says.

use std::path::{Path, PathBuf};
use tandem::mission::Mission;
use tandem::run::folder::{
    self, ARCS_FILE, MISSION_FILE, PLOTS_DIR, STEPS_FILE, SUMMARY_FILE, TLOG_FILE,
};
use tandem::run::lockstep::SimOptions;

/// The last frame of 4.1.2's log comes this long after its mission's end
/// (the safe end's frames), s, measured ...
const SAFE_END_S: f64 = 0.9;
/// ... to within this (lockstep time is exact; float sums are not).
const SAFE_END_MARGIN_S: f64 = 0.001;

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tandem-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn mission_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/thesis_4_1_2.toml")
}

#[test]
fn a_sim_run_folder_has_every_file_and_consistent_counts() {
    // GIVEN the thesis 4.1.2 mission
    let m = Mission::load(&mission_file()).expect("mission loads");
    let dir = fresh_dir("run-folder");
    // WHEN it is flown into a run folder
    let run = folder::sim_to_folder(&m, &SimOptions::default(), &dir, &mut |_| {}).expect("sim");
    // THEN every file is there and not empty
    for f in [MISSION_FILE, STEPS_FILE, TLOG_FILE, SUMMARY_FILE, ARCS_FILE] {
        let len = std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{f} is missing or empty");
    }
    for f in ["path.svg", "errors.svg", "ugv_speed.svg", "height.svg"] {
        let len = std::fs::metadata(dir.join(PLOTS_DIR).join(f))
            .map(|m| m.len())
            .unwrap_or(0);
        assert!(len > 0, "plots/{f} is missing or empty");
    }
    // ... the mission is the one flown, the summary parses, one CSV row per step
    assert_eq!(
        std::fs::read_to_string(dir.join(MISSION_FILE)).expect("mission"),
        m.source
    );
    let summary = folder::read_summary(&dir).expect("summary.json parses");
    let steps = summary["steps"].as_u64().expect("steps");
    assert_eq!(steps as usize, run.summary.steps);
    let mut rows = csv::Reader::from_path(dir.join(STEPS_FILE)).expect("csv");
    assert_eq!(rows.records().count() as u64, steps);
    // ... and the tlog read back has the link counts of the summary
    let link = run
        .summary
        .link
        .expect("the virtual link fills link counts");
    assert_eq!(summary["link"]["sent"].as_u64(), Some(link.sent));
    let log = tandem::link::tlog::read_tlog(&dir.join(TLOG_FILE)).expect("tlog reads back");
    assert_eq!(log.undecoded_frames, 0);
    let by_system = log.counts_by_system();
    let controller = by_system.get(&255).copied().unwrap_or(0);
    assert_eq!(
        controller, link.sent,
        "frames from the controller (system 255)"
    );
    assert_eq!(log.entries.len() as u64 - controller, link.received);
    assert_eq!(
        by_system
            .get(&u32::from(m.ugv.system_id))
            .copied()
            .unwrap_or(0)
            + by_system
                .get(&u32::from(m.uav.system_id))
                .copied()
                .unwrap_or(0),
        link.received,
        "received frames come from the mission's vehicle system ids"
    );
    // ... with the streams the supervisor asked for (positions twice per
    // control period from each vehicle) and setpoints as the codec builds them
    let types = log.counts_by_type();
    let positions = types.get("LOCAL_POSITION_NED").copied().unwrap_or(0);
    assert!(
        positions >= 2 * 2 * steps,
        "{positions} positions for {steps} steps"
    );
    assert!(types.get("EXTENDED_SYS_STATE").copied().unwrap_or(0) >= steps / 2);
    for kind in [
        "COMMAND_LONG",
        "COMMAND_ACK",
        "HEARTBEAT",
        "GPS_GLOBAL_ORIGIN",
        "SYS_STATUS",
    ] {
        assert!(
            types.get(kind).copied().unwrap_or(0) > 0,
            "no {kind} in the log: {types:?}"
        );
    }
    let setpoints: Vec<_> = log
        .entries
        .iter()
        .filter_map(|e| match &e.message {
            mavlink::dialects::ardupilotmega::MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => {
                Some(d)
            }
            _ => None,
        })
        .collect();
    let ugv: Vec<_> = setpoints
        .iter()
        .filter(|d| d.target_system == m.ugv.system_id)
        .collect();
    let uav: Vec<_> = setpoints
        .iter()
        .filter(|d| d.target_system == m.uav.system_id)
        .collect();
    assert_eq!(
        ugv.len() + uav.len(),
        setpoints.len(),
        "setpoints go to the two vehicles only"
    );
    assert!(ugv
        .iter()
        .all(|d| d.type_mask.bits() == 1511 && d.coordinate_frame as u32 == 8));
    assert!(uav
        .iter()
        .all(|d| d.type_mask.bits() == 1479 && d.coordinate_frame as u32 == 1));
    // The UGV gets a setpoint every control step (its commands are within
    // limits), and the zero setpoints of the safe end.
    assert!(
        ugv.len() as u64 >= steps,
        "{} UGV setpoints, {steps} steps",
        ugv.len()
    );
    // Run time comes back from the stamps: the log spans the start-up, the
    // mission and the safe end (lockstep: the same every run; measured
    // `SAFE_END_S` after the mission's end).
    let last_t_s = log.entries.last().map_or(0.0, |e| e.t_us as f64 / 1e6);
    let start_s = run
        .summary
        .events
        .iter()
        .find_map(|e| match e.kind {
            tandem::supervisor::events::EventKind::Ready { after_s } => Some(after_s),
            _ => None,
        })
        .expect("the mission started");
    let safe_end_s = last_t_s - start_s - run.summary.duration_s;
    assert!(
        (safe_end_s - SAFE_END_S).abs() <= SAFE_END_MARGIN_S,
        "last frame at {last_t_s} s: {safe_end_s:.3} s after a {:.1} s mission that started at {start_s:.1} s (measured {SAFE_END_S} s)",
        run.summary.duration_s
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_cli_writes_the_folder_and_report_compares_two_runs() {
    let bin = env!("CARGO_BIN_EXE_tandem");
    let a = fresh_dir("cli-a");
    let b = fresh_dir("cli-b");
    // GIVEN two runs of the same mission with different seeds
    for (dir, seed) in [(&a, "1"), (&b, "2")] {
        let out = std::process::Command::new(bin)
            .args([
                "sim",
                mission_file().to_str().expect("utf-8 path"),
                "--seed",
                seed,
                "--out",
            ])
            .arg(dir)
            .output()
            .expect("tandem runs");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            stdout.contains(&format!("run folder: {}", dir.display())),
            "{stdout}"
        );
        assert!(dir.join(SUMMARY_FILE).is_file());
    }
    // WHEN the plots are removed and `tandem report A` runs, THEN they are rebuilt
    std::fs::remove_dir_all(a.join(PLOTS_DIR)).expect("remove plots");
    let out = std::process::Command::new(bin)
        .arg("report")
        .arg(&a)
        .output()
        .expect("report");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(a.join(PLOTS_DIR).join("path.svg").is_file());
    assert!(String::from_utf8_lossy(&out.stdout).contains("path_error_rms_m"));
    // WHEN `tandem report A B` runs, THEN both columns and the difference are printed
    let out = std::process::Command::new(bin)
        .arg("report")
        .arg(&a)
        .arg(&b)
        .output()
        .expect("report A B");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(table.contains(&a.display().to_string()) && table.contains(&b.display().to_string()));
    let line = table
        .lines()
        .find(|l| l.starts_with("path_error_rms_m"))
        .expect("a row per figure");
    assert_eq!(
        line.split_whitespace().count(),
        4,
        "figure, A, B, B - A: {line}"
    );
    let seed_row = table
        .lines()
        .find(|l| l.starts_with("seed"))
        .expect("seed row");
    assert!(
        seed_row.split_whitespace().eq(["seed", "1", "2", "1"]),
        "{seed_row}"
    );
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}
