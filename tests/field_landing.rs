//! Thesis 4.1.2 flown as in the field — two GPS receivers 1.5 m
//! horizontally and 1 m vertically apart drifting 0.3 m a minute, 50 ms of
//! latency and 5 % loss each way — in the three cases of
//! `missions/field_4_1_2_*.toml`, each a `tandem batch` over seeded runs,
//! judged by the simulated world's truth.
//!
//! The full figures are 100 runs each (`tandem batch
//! missions/field_4_1_2_target.toml`); these tests fly 25 seeds per case.

mod common;

use tandem::run::batch::{self, BatchReport};

const RUNS: usize = 25;

fn batch_of(file: &str) -> BatchReport {
    let m = common::mission(file);
    let report = batch::run_batch(&m, RUNS, 1, batch::default_jobs(), &|_| {})
        .unwrap_or_else(|e| panic!("{file}: {e}"));
    eprintln!("{file}: {}", report.aggregate.table());
    report
}

/// (touchdowns, on the platform) over the batch.
fn touchdowns(r: &BatchReport) -> (usize, usize) {
    r.rows.iter().fold((0, 0), |(n, on), row| {
        (n + row.landings, on + row.landings_on_platform)
    })
}

/// GIVEN the reports taken as they are, THEN no touchdown is on the
/// platform: why the offset must be estimated.
#[test]
fn without_an_estimate_no_landing_is_on_the_platform() {
    let r = batch_of("field_4_1_2_blind.toml");
    let (n, on) = touchdowns(&r);
    assert!(n >= RUNS, "{n} touchdowns");
    assert_eq!(on, 0, "{on} of {n} on the platform");
}

/// GIVEN the offset measured on the platform before take-off only, THEN
/// the drift in flight costs landings: fewer than four in five are on the
/// platform (the first landing comes 35 s after the measurement).
#[test]
fn a_preflight_estimate_alone_loses_landings_to_the_drift() {
    let r = batch_of("field_4_1_2_preflight.toml");
    let (n, on) = touchdowns(&r);
    assert!(on > 0, "some land: {on} of {n}");
    assert!((on as f64) < 0.8 * n as f64, "{on} of {n} on the platform");
}

/// GIVEN the landing-target camera too, THEN every run completes, every
/// touchdown is on the platform and none is more than 5 cm off its centre.
#[test]
fn with_the_landing_target_every_landing_is_on_the_platform() {
    let r = batch_of("field_4_1_2_target.toml");
    assert_eq!(r.rows.len(), RUNS);
    for row in &r.rows {
        assert!(row.completed, "seed {}: {}", row.seed, row.outcome);
        assert_eq!(row.landings, 2, "seed {}: {}", row.seed, row.outcome);
        assert_eq!(row.landings_on_platform, 2, "seed {}", row.seed);
        let worst = row.worst_landing_offset_m.expect("landings");
        assert!(worst <= 0.05, "seed {}: {worst:.3} m", row.seed);
    }
}

/// GIVEN the target case with a camera that never sees the marker (every
/// frame dropped), THEN the UAV never descends below `safe_height_m` over
/// the platform: it holds there searching, climbs back, and the landing
/// ends as a timeout (a safe end) with no touchdown.
#[test]
fn without_sightings_the_descent_never_goes_below_the_safe_height() {
    let path = common::missions_dir().join("field_4_1_2_target.toml");
    let text = std::fs::read_to_string(path).expect("mission file");
    let blind_camera = text.replace("dropout = 0.1", "dropout = 1.0");
    assert_ne!(blind_camera, text);
    let m = tandem::mission::Mission::from_toml_str(&blind_camera).expect("valid");
    let mut rows = Vec::new();
    let run = tandem::run::lockstep::run_lockstep(
        &m,
        &tandem::run::lockstep::SimOptions::default(),
        &mut |r| rows.push(r.clone()),
    )
    .unwrap_or_else(|e| panic!("{e:#}"));
    let s = &run.summary;
    common::assert_landing_timed_out(s);
    assert!(s.landings.is_empty(), "{}", s.human());
    let platform_m = m.world.platform.height_m;
    let landing: Vec<f64> = rows
        .iter()
        .filter(|r| r.phase == tandem::mission::PhaseTag::Land)
        .map(|r| r.uav_z_m - platform_m)
        .collect();
    assert!(!landing.is_empty(), "no step of the landing was flown");
    let lowest = landing.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!("lowest over the platform while landing: {lowest:.3} m");
    assert!(
        lowest >= m.relative.safe_height_m - 0.1,
        "descended to {lowest:.3} m without the marker"
    );
    assert!(
        rows.iter()
            .any(|r| r.stage == tandem::executor::Stage::Searching),
        "it held and searched"
    );
}
