//! `tandem batch`: seeded variations in parallel, a row per run and the aggregate.

use std::path::Path;
use tandem::batch::{self, AGGREGATE_JSON, BATCH_CSV};
use tandem::mission::Mission;

fn mission_file() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/thesis_4_1_2.toml")
}

#[test]
fn batch_of_four_gives_four_rows_and_a_success_rate() {
    let dir = std::env::temp_dir().join(format!("tandem-batch-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // WHEN `tandem batch` flies 4 variations of thesis 4.1.2 on 2 threads
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("batch")
        .arg(mission_file())
        .args(["--runs", "4", "--seed", "10", "--jobs", "2", "--out"])
        .arg(&dir)
        .output()
        .expect("tandem runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
