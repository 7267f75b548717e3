//! Moving obstacles. GIVEN the moving-obstacle missions (a person
//! crossing at 0.5 and 1.2 m/s, one coming head-on, a cart overtaking, five
//! random walkers on the lemniscate), WHEN each is flown over seeded
//! variations in lockstep (`tandem batch`'s: start pose, noise, the
//! obstacles' start moments and walks from the seed), THEN no run collides,
//! the UGV body keeps at least 0.3 m from every obstacle body (the world's
//! truth), and every run completes or stops safely with a reason.
//!
//! Each mission is also flown without its obstacles and with
//! `avoidance.moving = "stop_and_wait"` (the thesis' option alone), and the
//! time lost is printed: `TANDEM_MOVING_RUNS=100 cargo test --release --test
//! moving_missions -- --nocapture` gives the figures of the note (the
//! default is 20 runs each).

mod common;

use tandem::avoid::moving::MovingMode;
use tandem::mission::Mission;
use tandem::run::batch::{self, BatchRow};
use tandem::run::lockstep::{self, SimOptions};

/// Smallest UGV-body to obstacle-body clearance any run may have, m: closer
/// than this, a person walking by is brushed, not avoided.
const MIN_CLEARANCE_M: f64 = 0.3;

fn runs() -> usize {
    std::env::var("TANDEM_MOVING_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20)
}

/// The mission flown `runs()` times from seed 1.
fn batch_of(m: &Mission) -> Vec<BatchRow> {
    batch::run_batch(m, runs(), 1, batch::default_jobs(), &|_| {})
        .unwrap_or_else(|e| panic!("{}: {e}", m.name))
        .rows
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = values.collect();
    // NaN for none: "no completed run" must not read as 0 s.
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

/// A stop with a reason the operator can act on (not a failure).
fn stopped_safely(row: &BatchRow) -> bool {
    row.outcome.starts_with("stopped")
}

struct Figures {
    completed: usize,
    stopped: usize,
    collisions: usize,
    min_clearance_m: f64,
    mean_duration_s: f64,
    uav_rms_p_max_m: f64,
    uav_max_m: f64,
}

fn figures(rows: &[BatchRow]) -> Figures {
    Figures {
        completed: rows.iter().filter(|r| r.completed).count(),
        stopped: rows.iter().filter(|r| stopped_safely(r)).count(),
        collisions: rows.iter().map(|r| r.collisions).sum(),
        min_clearance_m: rows
            .iter()
            .filter_map(|r| r.min_obstacle_clearance_m)
            .fold(f64::INFINITY, f64::min),
        mean_duration_s: mean(rows.iter().filter(|r| r.completed).map(|r| r.duration_s)),
        uav_rms_p_max_m: rows
            .iter()
            .map(|r| r.uav_formation_error_rms_m)
            .fold(0.0, f64::max),
        uav_max_m: rows
            .iter()
            .map(|r| r.uav_formation_error_max_m)
            .fold(0.0, f64::max),
    }
}

fn show(label: &str, f: &Figures, n: usize) {
    eprintln!(
        "  {label:<15} completed {:>3}/{n}  stopped {:>3}  collisions {:>3}  min clearance {:>6.3} m  \
         mean duration {:>6.1} s  UAV rms ≤ {:.3} m, max {:.3} m",
        f.completed, f.stopped, f.collisions, f.min_clearance_m, f.mean_duration_s, f.uav_rms_p_max_m, f.uav_max_m
    );
}

/// Flies `file` with its obstacles (asserting the thresholds above), then
/// without them and with stop-and-wait only (printing the comparison).
fn flies_safely(file: &str) -> Figures {
    let m = common::mission(file);
    let n = runs();
    let planned = batch_of(&m);
    for row in &planned {
        assert_eq!(
            row.collisions, 0,
            "{file} seed {}: {}",
            row.seed, row.outcome
        );
        let clearance = row
            .min_obstacle_clearance_m
            .expect("obstacles in the world");
        assert!(
            clearance >= MIN_CLEARANCE_M,
            "{file} seed {}: clearance {clearance:.3} m < {MIN_CLEARANCE_M} m ({})",
            row.seed,
            row.outcome
        );
        assert!(
            row.completed || stopped_safely(row),
            "{file} seed {}: neither completed nor stopped safely: {}",
            row.seed,
            row.outcome
        );
    }
    let with = figures(&planned);

    let mut free = m.clone();
    free.world.obstacles.clear();
    let without = figures(&batch_of(&free));
    let mut thesis = m.clone();
    thesis.avoidance.moving.mode = MovingMode::StopAndWait;
    let stop_and_wait = figures(&batch_of(&thesis));

    eprintln!("{file} ({n} seeds):");
    show("planned", &with, n);
    show("no obstacle", &without, n);
    show("stop-and-wait", &stop_and_wait, n);
    eprintln!(
        "  time lost: {:.1} s against no obstacle, {:+.1} s against stop-and-wait (mean of completed runs)",
        with.mean_duration_s - without.mean_duration_s,
        with.mean_duration_s - stop_and_wait.mean_duration_s
    );
    with
}

#[test]
fn a_person_crossing_at_0_5_mps() {
    let f = flies_safely("moving_crossing_0_5mps.toml");
    assert_eq!(
        f.completed,
        runs(),
        "a crossing person never blocks the way for long"
    );
}

#[test]
fn a_person_crossing_at_1_2_mps_and_a_landing_on_the_moving_ugv_after_it() {
    let f = flies_safely("moving_crossing_1_2mps.toml");
    assert_eq!(f.completed, runs());
    // The landing after the encounter: on the platform, the UGV moving.
    let m = common::mission("moving_crossing_1_2mps.toml");
    let run = lockstep::run_lockstep(&m, &SimOptions::default(), &mut |_| {})
        .unwrap_or_else(|e| panic!("{e:#}"));
    let s = &run.summary;
    let l = s.landings.first().expect("a landing");
    assert!(l.on_platform && l.offset_m < 0.1, "{}", s.human());
    assert!(
        l.ugv_speed_mps > 0.2,
        "landed on a moving UGV: {}",
        s.human()
    );
}

#[test]
fn a_person_coming_head_on() {
    flies_safely("moving_head_on.toml");
}

#[test]
fn a_cart_overtaking_from_behind() {
    flies_safely("moving_overtaking.toml");
}

/// Five walkers who give way (they stand for a UGV in their way, then walk
/// round it) on the lemniscate: the thresholds of the others, and every run
/// completes, the UAV in formation through the crowd and the landing on the
/// moving UGV after it.
#[test]
fn five_random_walkers_on_the_lemniscate() {
    let f = flies_safely("moving_walkers_lemniscate.toml");
    assert_eq!(f.completed, runs(), "no walker blocks the way for good");
    assert!(
        f.uav_max_m < 0.5,
        "UAV formation error {:.3} m",
        f.uav_max_m
    );
}

/// The same missions over MAVLink/UDP against the in-process tandem-sitl
/// (the vehicles' clocks, the companion's OBSTACLE_DISTANCE_3D, the world's
/// mission clock started by the runner): a crossing with the landing on the
/// moving UGV after it, and the five walkers, each once, with the
/// thresholds of the lockstep runs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn moving_obstacles_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    // The crossing lands on a UGV at speed; among the walkers the UGV may
    // be waiting for one as the UAV touches down.
    for (file, ugv_moving) in [
        ("moving_crossing_1_2mps.toml", true),
        ("moving_walkers_lemniscate.toml", false),
    ] {
        let m = common::mission(file);
        let opts = tandem::run::udp::SitlRunOptions {
            speedup: common::UDP_TEST_SPEEDUP,
            ..tandem::run::udp::SitlRunOptions::default()
        };
        let (run, _) = tandem::run::udp::fly_on_sitl(
            &m,
            &opts,
            tandem::run::udp::Shutdown::never(),
            &mut |_| {},
        )
        .await
        .unwrap_or_else(|e| panic!("{file}: {e:#}"));
        let s = &run.summary;
        let l = s.landings.last();
        eprintln!(
            "{file} over UDP: {}; collisions {}, min clearance {:?} m, UAV formation error rms {:.3} / max {:.3} m, \
             touchdown {:?} m off centre at UGV {:?} m/s, {:.1} s",
            s.human(),
            s.collisions,
            s.min_obstacle_clearance_m,
            s.uav_formation_error_rms_m,
            s.uav_formation_error_max_m,
            l.map(|l| l.offset_m),
            l.map(|l| l.ugv_speed_mps),
            s.duration_s
        );
        assert!(s.completed, "{file}: {}", s.human());
        assert_eq!(s.collisions, 0, "{file}: {}", s.human());
        let clearance = s.min_obstacle_clearance_m.expect("obstacles in the world");
        assert!(
            clearance >= MIN_CLEARANCE_M,
            "{file}: clearance {clearance:.3} m"
        );
        assert!(s.uav_formation_error_max_m < 0.5, "{file}: {}", s.human());
        let l = s.landings.last().expect("a landing");
        assert!(l.on_platform && l.offset_m < 0.1, "{file}: {}", s.human());
        assert!(
            !ugv_moving || l.ugv_speed_mps > 0.2,
            "{file}: landed on a moving UGV: {}",
            s.human()
        );
    }
}
