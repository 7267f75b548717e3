//! Shared helpers of the integration tests: load missions, fly them in-process.
#![allow(dead_code)]

/// The firmware's folder; without `TANDEM_ARDUPILOT_DIR` the test returns
/// (`.ci/run` says in its log that the firmware tests skipped, since the
/// harness captures this line); a folder set that lacks the firmware fails
/// the test, naming what is missing. (`#[macro_use] mod common;`)
#[allow(unused_macros)]
macro_rules! firmware_or_skip {
    () => {
        match common::ardupilot::firmware_dir() {
            Ok(Some(dir)) => dir,
            Ok(None) => {
                eprintln!("SKIPPED: the real-firmware test needs ArduPilot SITL: TANDEM_ARDUPILOT_DIR is not set (point it at a folder like ../shared/ardupilot)");
                return;
            }
            Err(why) => panic!("{why}"),
        }
    };
}

pub mod ardupilot;
pub mod mission_text;

pub use mission_text::MissionText;
use std::path::{Path, PathBuf};
use tandem::mission::{Mission, PhaseTag};
use tandem::report::summary::{Figure, FigureSource, RunSummary};
use tandem::run::lockstep::{self, Row, SimOptions, SimRun};

/// The run's events of one kind, as the summary serialises them.
pub fn events_of(s: &RunSummary, kind: &str) -> Vec<serde_json::Value> {
    let v = serde_json::to_value(&s.events).expect("events serialise");
    v.as_array()
        .into_iter()
        .flatten()
        .filter(|e| e["kind"] == kind)
        .cloned()
        .collect()
}

/// The repository's `missions/` folder.
pub fn missions_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("missions")
}

/// Loads `missions/<name>`, panicking with the loader's message if it fails.
pub fn mission(name: &str) -> Mission {
    let path = missions_dir().join(name);
    Mission::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Every mission file in `missions/`, sorted.
pub fn all_mission_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(missions_dir())
        .expect("missions/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// Flies a mission in lockstep and returns the whole run.
pub fn fly(m: &Mission) -> SimRun {
    lockstep::run_lockstep(m, &SimOptions::default(), &mut |_| {}).expect("mission simulates")
}

/// Flies a mission in lockstep and returns its summary and rows.
pub fn fly_rows(m: &Mission) -> (RunSummary, Vec<Row>) {
    let mut rows = Vec::new();
    let run = lockstep::run_lockstep(m, &SimOptions::default(), &mut |r| rows.push(r.clone()))
        .expect("mission simulates");
    (run.summary, rows)
}

/// A mission from a test's text, panicking with the loader's message and
/// the text if it is refused.
pub fn mission_from(text: &MissionText) -> Mission {
    let text = text.text();
    Mission::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// The value of a figure the run must have measured: a figure that is
/// none fails the test, naming it.
#[track_caller]
pub fn measured(s: &RunSummary, what: &str, figure: Figure) -> f64 {
    figure
        .value()
        .unwrap_or_else(|| panic!("{}: {what} was not measured:\n{}", s.mission, s.human()))
}

/// Asserts a figure was measured and is at most `bound`.
#[track_caller]
pub fn assert_at_most(s: &RunSummary, what: &str, figure: Figure, bound: f64) {
    assert!(
        figure.at_most(bound),
        "{}: {what} {figure:.4} m, bound {bound}:\n{}",
        s.mission,
        s.human()
    );
}

/// The thesis missions' error thresholds: path error rms ≤ 2 cm, UAV
/// formation error rms ≤ 8 cm.
pub const THESIS_RMS_M: (f64, f64) = (0.02, 0.08);

/// Asserts the run's path error rms and UAV formation error rms were
/// measured and are at most `(path, UAV)`, m.
#[track_caller]
pub fn assert_rms_at_most(s: &RunSummary, (path_m, uav_m): (f64, f64)) {
    assert_at_most(s, "path error rms", s.path_error_rms_m, path_m);
    assert_at_most(
        s,
        "UAV formation error rms",
        s.uav_formation_error_rms_m,
        uav_m,
    );
}

/// How many landings the mission's phases plan: one per land phase.
pub fn planned_landings(m: &Mission) -> usize {
    m.phases
        .iter()
        .filter(|p| p.kind.tag() == PhaseTag::Land)
        .count()
}

/// Asserts the run landed as often as its mission plans (at least once)
/// and every touchdown was on the platform within `max_offset_m`: a run
/// that landed less often than planned does not pass by having fewer
/// touchdowns to judge.
#[track_caller]
pub fn assert_lands_every_time(m: &Mission, s: &RunSummary, max_offset_m: f64) {
    let planned = planned_landings(m);
    assert!(planned > 0, "{}: the mission plans no landing", m.name);
    assert_eq!(
        s.landings.len(),
        planned,
        "{}: {} touchdowns for {planned} planned landings:\n{}",
        s.mission,
        s.landings.len(),
        s.human()
    );
    for l in &s.landings {
        assert!(
            l.on_platform && l.offset_m <= max_offset_m,
            "{}: landing at {:.1} s off the platform centre by {:.3} m (limit {max_offset_m} m)",
            s.mission,
            l.t_s,
            l.offset_m
        );
    }
}

/// Asserts the run failed because a landing did not complete in its time
/// (typed: `FailReason::LandingTimeout`), with no touchdown on the
/// platform.
#[track_caller]
pub fn assert_landing_timed_out(s: &RunSummary) {
    use tandem::executor::outcome::{FailReason, Outcome};
    assert!(
        matches!(
            &s.outcome,
            Outcome::Failed(FailReason::LandingTimeout { .. })
        ),
        "{}: not a landing timeout:\n{}",
        s.mission,
        s.human()
    );
    assert!(
        s.landings.iter().all(|l| !l.on_platform),
        "{}: a touchdown on the platform:\n{}",
        s.mission,
        s.human()
    );
}

/// Asserts a simulated run's figures are the simulated world's (where the
/// vehicles really were), not the controller's view (DESIGN.md section 7).
#[track_caller]
pub fn assert_judged_by_world(s: &RunSummary) {
    assert_eq!(
        s.source,
        FigureSource::World,
        "{}: a simulated run judged by {:?}",
        s.mission,
        s.source
    );
}

/// The runs `tandem batch` flies for `m` from `base_seed` (its seeded
/// variations of start pose, noise and obstacles, each flown with its
/// seed), on every core, as whole summaries: typed outcomes and figures,
/// where the batch's rows keep text.
pub fn fly_variations(m: &Mission, runs: usize, base_seed: u64) -> Vec<RunSummary> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let flown = std::sync::Mutex::new(vec![None; runs]);
    let worker = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= runs {
            break;
        }
        let seed = base_seed + i as u64;
        let (varied, _) = tandem::run::batch::vary_mission(m, seed);
        let options = SimOptions {
            seed: Some(seed),
            ..SimOptions::default()
        };
        let s = lockstep::run_lockstep(&varied, &options, &mut |_| {})
            .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", m.name))
            .summary;
        flown.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(s);
    };
    std::thread::scope(|scope| {
        for _ in 0..tandem::run::batch::default_jobs().clamp(1, runs.max(1)) {
            scope.spawn(worker);
        }
    });
    flown
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|s| s.expect("every run was flown"))
        .collect()
}

/// A test's turn: held for the whole of an async test on purpose (each test
/// has its own runtime, so holding it across awaits blocks no other task).
pub struct OneAtATime(#[allow(dead_code)] std::sync::MutexGuard<'static, ()>);

/// Flights over UDP run against the wall clock (the SITL at a speed-up):
/// one at a time per test binary, so two of them never share the two cores
/// and starve each other's telemetry into a failsafe.
pub fn udp_flight_lock() -> OneAtATime {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    OneAtATime(LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner()))
}

/// Simulated seconds per wall second in the UDP tests: at 5x the 0.5 s
/// stale-telemetry timeout is 100 ms of wall time, a margin over scheduling
/// hiccups of a loaded 2-core machine.
pub const UDP_TEST_SPEEDUP: f64 = 5.0;

/// Flies `m` over MAVLink/UDP against the in-process tandem-sitl at
/// [`UDP_TEST_SPEEDUP`] with `sim`'s options (`on_row` sees every step),
/// panicking with the runner's error; asserts the run is judged by the
/// world, as every simulated run must be. Returns the run and the SITL's
/// counters.
pub async fn fly_over_udp(
    m: &Mission,
    sim: SimOptions,
    shutdown: tandem::run::udp::Shutdown,
    on_row: &mut (dyn FnMut(&Row) + Send),
) -> (SimRun, tandem_sitl::server::ServerStats) {
    let opts = tandem::run::udp::SitlRunOptions {
        speedup: UDP_TEST_SPEEDUP,
        sim,
        ..tandem::run::udp::SitlRunOptions::default()
    };
    let (run, stats) = tandem::run::udp::fly_on_sitl(m, &opts, shutdown, on_row)
        .await
        .unwrap_or_else(|e| panic!("{}: {e:#}", m.name));
    assert_judged_by_world(&run.summary);
    (run, stats)
}

/// SplitMix64: a tiny deterministic generator, so the cases are the same on
/// every run and a failure names its seed.
pub struct SplitMix(pub u64);
impl SplitMix {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}
