//! Moving obstacles. GIVEN the moving-obstacle missions (a person crossing
//! at 0.5 and 1.2 m/s, one coming head-on, a cart overtaking, five random
//! walkers on the lemniscate), WHEN each is flown over 100 seeded
//! variations in lockstep (`tandem batch`'s: start pose, noise, the
//! obstacles' start moments and walks from the seed), THEN every run
//! completes, none collides, and the UGV body keeps at least 0.3 m from
//! every obstacle body (the world's truth).
//!
//! Each mission is also flown without its obstacles and with
//! `avoidance.moving = "stop_and_wait"` (the thesis' option alone). Lockstep
//! is deterministic for a seed, so the figures of README's table are
//! asserted as measured (`MEASURED`, within `CLEARANCE_MARGIN_M` and
//! `TIME_MARGIN_S`): `cargo test --test moving_missions -- --nocapture`
//! prints them.

mod common;

use tandem::avoid::moving::MovingMode;
use tandem::executor::outcome::{FailReason, Outcome, StopReason};
use tandem::report::summary::RunSummary;
use tandem::run::lockstep::{self, SimOptions};

/// Smallest UGV-body to obstacle-body clearance any planned run may have, m:
/// closer than this, a person walking by is brushed, not avoided.
const MIN_CLEARANCE_M: f64 = 0.3;
/// Seeded variations flown per mission and mode (README's table).
const RUNS: usize = 100;
/// The planned runs' UAV formation error stays under this, m (measured
/// 0.329 m at the worst, among the walkers).
const MAX_UAV_ERROR_M: f64 = 0.33;
/// A measured clearance is asserted within this, m (README rounds them to
/// the millimetre).
const CLEARANCE_MARGIN_M: f64 = 0.0005;
/// A measured time is asserted within this, s (README rounds to 0.1 s).
const TIME_MARGIN_S: f64 = 0.005;

/// What the 100 seeds of one mission measured.
struct Measured {
    file: &'static str,
    /// Planned: the smallest clearance over the runs, m.
    min_clearance_m: f64,
    /// Planned: mean duration less that of the mission without obstacles, s.
    time_lost_s: f64,
    /// Stop-and-wait: how its runs ended and what they hit.
    stop_and_wait: StopAndWait,
}

struct StopAndWait {
    completed: usize,
    /// Stopped after `avoidance.max_wait_s` for a moving obstacle.
    blocked: usize,
    /// Failed at `failsafe.max_mission_s`.
    out_of_time: usize,
    collisions: usize,
    /// Its smallest clearance, m, where README quotes it.
    min_clearance_m: Option<f64>,
    /// Its mean duration (completed runs) less the planned one, s, where
    /// README quotes it.
    slower_s: Option<f64>,
}

/// Stop-and-wait as measured: (completed, blocked, out of time, collisions),
/// and where README quotes them, its smallest clearance and how much slower
/// it is.
const fn stop_and_wait(
    ends: (usize, usize, usize, usize),
    min_clearance_m: Option<f64>,
    slower_s: Option<f64>,
) -> StopAndWait {
    StopAndWait {
        completed: ends.0,
        blocked: ends.1,
        out_of_time: ends.2,
        collisions: ends.3,
        min_clearance_m,
        slower_s,
    }
}

const fn measured(
    file: &'static str,
    min_clearance_m: f64,
    time_lost_s: f64,
    stop_and_wait: StopAndWait,
) -> Measured {
    Measured {
        file,
        min_clearance_m,
        time_lost_s,
        stop_and_wait,
    }
}

#[rustfmt::skip]
const MEASURED: [Measured; 5] = [
    measured("moving_crossing_0_5mps.toml", 0.4448, 4.372, stop_and_wait((RUNS, 0, 0, 0), Some(0.1390), Some(1.415))),
    measured("moving_crossing_1_2mps.toml", 0.3753, 2.480, stop_and_wait((RUNS, 0, 0, 14), None, None)),
    measured("moving_head_on.toml", 0.6478, 8.981, stop_and_wait((RUNS, 0, 0, 100), None, None)),
    measured("moving_overtaking.toml", 0.5146, 8.030, stop_and_wait((RUNS, 0, 0, 100), None, None)),
    measured("moving_walkers_lemniscate.toml", 0.3939, 67.082, stop_and_wait((92, 4, 4, 0), None, Some(120.017))),
];

/// The mean duration of the completed runs (there must be some), s.
fn mean_completed_duration_s(runs: &[RunSummary]) -> f64 {
    let done: Vec<f64> = runs
        .iter()
        .filter(|s| s.completed)
        .map(|s| s.duration_s)
        .collect();
    assert!(!done.is_empty(), "no run completed");
    done.iter().sum::<f64>() / done.len() as f64
}

/// The smallest world clearance over runs that each have one, m.
fn min_clearance_m(runs: &[RunSummary]) -> f64 {
    runs.iter()
        .map(|s| {
            s.min_obstacle_clearance_m
                .unwrap_or_else(|| panic!("seed {:?}: no clearance measured", s.seed))
        })
        .fold(f64::INFINITY, f64::min)
}

fn show(label: &str, runs: &[RunSummary]) {
    let collisions: usize = runs.iter().map(|s| s.collisions).sum();
    let clearance = runs
        .iter()
        .filter_map(|s| s.min_obstacle_clearance_m)
        .fold(f64::INFINITY, f64::min);
    let completed = runs.iter().filter(|s| s.completed).count();
    let mean_s = if completed > 0 {
        mean_completed_duration_s(runs)
    } else {
        f64::NAN
    };
    eprintln!(
        "  {label:<15} completed {completed:>3}/{}  collisions {collisions:>3}  \
         min clearance {clearance:>7.4} m  mean duration {mean_s:>8.3} s",
        runs.len()
    );
}

#[track_caller]
fn assert_near(what: &str, got: f64, measured: f64, margin: f64) {
    assert!(
        (got - measured).abs() <= margin,
        "{what}: {got:.4}, measured {measured} ± {margin}"
    );
}

/// Flies `file` planned, without its obstacles and with stop-and-wait only,
/// and asserts the thresholds and README's measured figures.
fn flies_as_measured(file: &str) -> Vec<RunSummary> {
    let want = MEASURED
        .iter()
        .find(|w| w.file == file)
        .unwrap_or_else(|| panic!("no measured figures for {file}"));
    let m = common::mission(file);
    // GIVEN the mission's 100 variations,
    // WHEN each is flown with planning against time,
    let planned = common::fly_variations(&m, RUNS, 1);
    let mut free = m.clone();
    free.world.obstacles.clear();
    let without = common::fly_variations(&free, RUNS, 1);
    let mut thesis = m.clone();
    thesis.avoidance.moving.mode = MovingMode::StopAndWait;
    let stop_and_wait = common::fly_variations(&thesis, RUNS, 1);
    eprintln!("{file} ({RUNS} seeds):");
    show("planned", &planned);
    show("no obstacle", &without);
    show("stop-and-wait", &stop_and_wait);

    // THEN every planned run completes, clear of everything, judged by the
    // world, the UAV in formation,
    assert_eq!(planned.len(), RUNS);
    for s in &planned {
        let seed = s.seed.expect("a seeded run");
        common::assert_judged_by_world(s);
        assert!(s.completed, "{file} seed {seed}: {}", s.human());
        assert_eq!(s.collisions, 0, "{file} seed {seed}: {}", s.human());
        let clearance = s
            .min_obstacle_clearance_m
            .unwrap_or_else(|| panic!("{file} seed {seed}: no clearance: {}", s.human()));
        assert!(
            clearance >= MIN_CLEARANCE_M,
            "{file} seed {seed}: clearance {clearance:.3} m < {MIN_CLEARANCE_M} m"
        );
        common::assert_at_most(
            s,
            "UAV formation error max",
            s.uav_formation_error_max_m,
            MAX_UAV_ERROR_M,
        );
    }
    // with the clearance and the time lost README quotes,
    let planned_s = mean_completed_duration_s(&planned);
    let lost_s = planned_s - mean_completed_duration_s(&without);
    eprintln!(
        "  planned min clearance {:.4} m, time lost {lost_s:.3} s",
        min_clearance_m(&planned)
    );
    assert_near(
        "planned min clearance",
        min_clearance_m(&planned),
        want.min_clearance_m,
        CLEARANCE_MARGIN_M,
    );
    assert_near(
        "time lost against no obstacle",
        lost_s,
        want.time_lost_s,
        TIME_MARGIN_S,
    );
    // and stop-and-wait ends and hits as README says.
    let w = &want.stop_and_wait;
    let count =
        |pred: fn(&Outcome) -> bool| stop_and_wait.iter().filter(|s| pred(&s.outcome)).count();
    let completed = count(|o| matches!(o, Outcome::Completed));
    let blocked = count(|o| matches!(o, Outcome::Stopped(StopReason::Blocked { .. })));
    let out_of_time = count(|o| matches!(o, Outcome::Failed(FailReason::MaxDuration { .. })));
    let collisions: usize = stop_and_wait.iter().map(|s| s.collisions).sum();
    assert_eq!(
        (completed, blocked, out_of_time, collisions),
        (w.completed, w.blocked, w.out_of_time, w.collisions),
        "{file} stop-and-wait: (completed, blocked, out of time, collisions)"
    );
    assert_eq!(
        completed + blocked + out_of_time,
        RUNS,
        "{file}: other ends"
    );
    if let Some(c) = w.min_clearance_m {
        assert_near(
            "stop-and-wait min clearance",
            min_clearance_m(&stop_and_wait),
            c,
            CLEARANCE_MARGIN_M,
        );
    }
    if let Some(slower_s) = w.slower_s {
        let got = mean_completed_duration_s(&stop_and_wait) - planned_s;
        eprintln!("  stop-and-wait slower by {got:.3} s");
        assert_near("stop-and-wait slower", got, slower_s, TIME_MARGIN_S);
    }
    planned
}

#[test]
fn a_person_crossing_at_0_5_mps() {
    flies_as_measured("moving_crossing_0_5mps.toml");
}

/// The crossing at 1.2 m/s, then (one run) the landing after it: on the
/// platform, on the moving UGV.
#[test]
fn a_person_crossing_at_1_2_mps_and_a_landing_on_the_moving_ugv_after_it() {
    flies_as_measured("moving_crossing_1_2mps.toml");
    let m = common::mission("moving_crossing_1_2mps.toml");
    let run = lockstep::run_lockstep(&m, &SimOptions::default(), &mut |_| {})
        .unwrap_or_else(|e| panic!("{e:#}"));
    let s = &run.summary;
    common::assert_lands_every_time(&m, s, 0.1);
    assert!(
        s.landings[0].ugv_speed_mps > 0.2,
        "landed on a moving UGV: {}",
        s.human()
    );
}

#[test]
fn a_person_coming_head_on() {
    flies_as_measured("moving_head_on.toml");
}

#[test]
fn a_cart_overtaking_from_behind() {
    flies_as_measured("moving_overtaking.toml");
}

/// Five walkers who give way (they stand for a UGV in their way, then walk
/// round it) on the lemniscate: every run completes, the UAV in formation
/// through the crowd and landing after it as planned.
#[test]
fn five_random_walkers_on_the_lemniscate() {
    let m = common::mission("moving_walkers_lemniscate.toml");
    for s in flies_as_measured("moving_walkers_lemniscate.toml") {
        common::assert_lands_every_time(&m, &s, 0.1);
    }
}

/// The same missions over MAVLink/UDP against the in-process tandem-sitl
/// (the vehicles' clocks, the companion's OBSTACLE_DISTANCE_3D, the world's
/// mission clock started by the runner): a crossing with the landing on the
/// moving UGV after it, and the five walkers, each once, with the
/// thresholds of the lockstep runs, judged by the world.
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
        let (run, _) = common::fly_over_udp(
            &m,
            SimOptions::default(),
            tandem::run::udp::Shutdown::never(),
            &mut |_| {},
        )
        .await;
        let s = &run.summary;
        eprintln!("{file} over UDP: {}", s.human());
        assert!(s.completed, "{file}: {}", s.human());
        assert_eq!(s.collisions, 0, "{file}: {}", s.human());
        let clearance = s.min_obstacle_clearance_m.expect("obstacles in the world");
        assert!(
            clearance >= MIN_CLEARANCE_M,
            "{file}: clearance {clearance:.3} m"
        );
        common::assert_at_most(
            s,
            "UAV formation error max",
            s.uav_formation_error_max_m,
            0.5,
        );
        common::assert_lands_every_time(&m, s, 0.1);
        let l = s.landings.last().expect("a landing");
        assert!(
            !ugv_moving || l.ugv_speed_mps > 0.2,
            "{file}: landed on a moving UGV: {}",
            s.human()
        );
    }
}

#[test]
fn every_moving_mission_has_its_measured_figures() {
    // GIVEN the moving-obstacle missions in missions/ THEN each has its
    // measured figures here (a new one is not flown without them).
    let mut files: Vec<String> = common::all_mission_files()
        .iter()
        .filter_map(|p| p.file_name()?.to_str().map(str::to_string))
        .filter(|n| n.starts_with("moving_"))
        .collect();
    files.sort();
    let mut measured: Vec<String> = MEASURED.iter().map(|w| w.file.to_string()).collect();
    measured.sort();
    assert_eq!(files, measured);
}
