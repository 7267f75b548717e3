//! `tandem batch`: seeded variations in parallel, a row per run and the aggregate.

use std::path::Path;
use tandem::mission::Mission;
use tandem::run::batch::{self, AGGREGATE_JSON, BATCH_CSV};

fn mission_file() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/thesis_4_1_2.toml")
}

/// `tandem batch` on thesis 4.1.2 with `args`, into `dir` (emptied first):
/// its standard output, once it has succeeded.
fn batch_cli(args: &[&str], dir: &Path) -> String {
    let _ = std::fs::remove_dir_all(dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("batch")
        .arg(mission_file())
        .args(args)
        .arg("--out")
        .arg(dir)
        .output()
        .expect("tandem runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn batch_of_four_gives_four_rows_and_a_success_rate() {
    let dir = std::env::temp_dir().join(format!("tandem-batch-{}", std::process::id()));
    // WHEN `tandem batch` flies 4 variations of thesis 4.1.2 on 2 threads
    let stdout = batch_cli(&["--runs", "4", "--seed", "10", "--jobs", "2"], &dir);
    // THEN batch.csv has one row per run, seeds S..S+3
    let mut csv = csv::Reader::from_path(dir.join(BATCH_CSV)).expect("batch.csv");
    let headers = csv.headers().expect("headers").clone();
    let seed_col = headers
        .iter()
        .position(|h| h == "seed")
        .expect("seed column");
    let seeds: Vec<String> = csv
        .records()
        .map(|r| r.expect("row")[seed_col].to_string())
        .collect();
    assert_eq!(seeds, ["10", "11", "12", "13"]);
    for h in [
        "completed",
        "path_error_rms_m",
        "landings",
        "min_landing_offset_m",
        "worst_landing_offset_m",
        "collisions",
    ] {
        assert!(headers.iter().any(|x| x == h), "column {h}");
    }
    // ... and aggregate.json and the table give the success rate and percentiles
    let text = std::fs::read_to_string(dir.join(AGGREGATE_JSON)).expect("aggregate.json");
    let agg: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    assert_eq!(agg["runs"].as_u64(), Some(4));
    let rate = agg["success_rate"].as_f64().expect("success rate");
    assert!((0.0..=1.0).contains(&rate));
    assert_eq!(
        agg["noise_added"].as_bool(),
        Some(true),
        "4.1.2 has no noise"
    );
    let p = &agg["figures"]["path_error_rms_m"];
    assert!(
        p["min"].as_f64() <= p["p50"].as_f64()
            && p["p50"].as_f64() <= p["p90"].as_f64()
            && p["p90"].as_f64() <= p["max"].as_f64()
    );
    assert!(stdout.contains("success rate"), "{stdout}");
    assert!(stdout.contains("uav_formation_error_max_m"), "{stdout}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn variations_are_seeded_and_threads_do_not_change_results() {
    let m = Mission::load(&mission_file()).expect("mission loads");
    // GIVEN the same base seed, one thread or three give the same rows
    let one = batch::run_batch(&m, 3, 5, 1, &|_| {}).expect("batch");
    let three = batch::run_batch(&m, 3, 5, 3, &|_| {}).expect("batch");
    assert_eq!(one.rows, three.rows);
    // ... and different seeds vary the start pose within the stated bounds
    let (a, va) = batch::vary_mission(&m, 1);
    let (b, _) = batch::vary_mission(&m, 2);
    assert_ne!(a.ugv.start, b.ugv.start);
    assert!(va.ugv_dx_m.abs() <= batch::START_JITTER_M);
    assert!(va.ugv_dyaw_rad.abs() <= batch::START_JITTER_RAD);
    assert_eq!(a.world.noise.position_sigma_m, batch::DEFAULT_BATCH_NOISE_M);
    assert!(matches!(
        batch::run_batch(&m, 0, 1, 1, &|_| {}),
        Err(batch::BatchError::NoRuns(0))
    ));
}

/// GIVEN a batch of two runs WHEN flown with `--keep-runs` THEN each run
/// has its run folder, seed-<N>, whose summary is the run's row (the same
/// variation, flown the same), and the output says where they are.
#[test]
fn keep_runs_writes_each_runs_folder_with_the_same_figures() {
    let dir = std::env::temp_dir().join(format!("tandem-batch-keep-{}", std::process::id()));
    let stdout = batch_cli(&["--runs", "2", "--seed", "7", "--keep-runs"], &dir);
    assert!(stdout.contains("seed-7"), "{stdout}");
    let mut csv = csv::Reader::from_path(dir.join(BATCH_CSV)).expect("batch.csv");
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.expect("a row")).collect();
    let header = csv.headers().expect("header").clone();
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    assert_eq!(rows.len(), 2);
    for row in &rows {
        let seed = &row[col("seed")];
        let folder = batch::kept_run_dir(&dir, seed.parse().expect("a seed"));
        for file in [
            "summary.json",
            "steps.csv",
            "telemetry.tlog",
            "plots/path.svg",
        ] {
            assert!(folder.join(file).is_file(), "{}/{file}", folder.display());
        }
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(folder.join("summary.json")).expect("read"),
        )
        .expect("json");
        let rms: f64 = row[col("path_error_rms_m")].parse().expect("a number");
        let kept = summary["path_error_rms_m"].as_f64().expect("a figure");
        assert!(
            (rms - kept).abs() < 1e-12,
            "seed {seed}: row {rms}, folder {kept}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
