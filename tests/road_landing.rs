//! Landings at road speed — the car-sized UGV (tandem-sitl's car
//! profile) drives a straight road at 2, 3 and 4.2 m/s and the
//! ArduCopter-like UAV lands on its roof while it drives, with the GPS
//! offset, the landing-target camera, 50 ms latency and 5 % loss
//! (`missions/road_landing_*.toml`). Judged by the world's truth.
//!
//! The figures of the note are 20 seeds per speed (`tandem batch
//! missions/road_landing_4_2mps.toml --runs 20`); these tests fly 10.

mod common;

use tandem::run::batch;
use tandem::run::lockstep::{self, SimOptions};

const RUNS: usize = 10;

fn lands_every_time_at_speed(file: &str, speed_mps: f64) {
    let m = common::mission(file);
    // One run: the touchdown is at road speed, on the platform.
    let run = lockstep::run_lockstep(&m, &SimOptions::default(), &mut |_| {})
        .unwrap_or_else(|e| panic!("{file}: {e:#}"));
    let s = &run.summary;
    assert!(s.completed, "{}", s.human());
    common::assert_judged_by_world(s);
    common::assert_lands_every_time(&m, s, 0.08);
    let l = &s.landings[0];
    assert!(
        (l.ugv_speed_mps - speed_mps).abs() < 0.1 * speed_mps,
        "touchdown at {:.2} m/s: {}",
        l.ugv_speed_mps,
        s.human()
    );
    assert!(l.on_platform && l.offset_m < 0.08, "{}", s.human());
    // Seeded variations: every one lands on the platform.
    let report = batch::run_batch(&m, RUNS, 1, batch::default_jobs(), &|_| {})
        .unwrap_or_else(|e| panic!("{file}: {e}"));
    eprintln!("{file}: {}", report.aggregate.table());
    assert_eq!(report.rows.len(), RUNS);
    for row in &report.rows {
        assert!(row.completed, "seed {}: {}", row.seed, row.outcome);
        assert_eq!(row.landings, 1, "seed {}", row.seed);
        assert_eq!(row.landings_on_platform, 1, "seed {}", row.seed);
        let worst = row.worst_landing_offset_m.expect("a landing");
        assert!(worst <= 0.08, "seed {}: {worst:.3} m", row.seed);
    }
}

#[test]
fn lands_on_the_car_at_2_mps() {
    lands_every_time_at_speed("road_landing_2mps.toml", 2.0);
}

#[test]
fn lands_on_the_car_at_4_2_mps() {
    lands_every_time_at_speed("road_landing_4_2mps.toml", 4.2);
}

/// GIVEN the 4.2 m/s road without the lag correction WHEN flown THEN the
/// UAV trails the roof by about 6 cm per m/s (latency and the autopilot's
/// response): it never gets close enough to descend, there is no
/// touchdown, and the landing times out.
#[test]
fn without_the_lag_correction_the_uav_trails_the_car() {
    let mut m = common::mission("road_landing_4_2mps.toml");
    m.uav.lag_correction_per_s = 0.0;
    let run = lockstep::run_lockstep(&m, &SimOptions::default(), &mut |_| {})
        .unwrap_or_else(|e| panic!("{e:#}"));
    let s = &run.summary;
    common::assert_landing_timed_out(s);
    assert!(s.landings.is_empty(), "it never descended: {}", s.human());
}
