//! Shared helpers of the integration tests: load missions, fly them in-process.
#![allow(dead_code)]

pub mod ardupilot;
pub mod mission_text;

pub use mission_text::MissionText;
use std::path::{Path, PathBuf};
use tandem::mission::Mission;
use tandem::report::summary::RunSummary;
use tandem::run::lockstep::{self, Row, SimOptions, SimRun};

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

/// Asserts every landing of a run is on the platform within `max_offset_m`.
pub fn assert_landings_on_platform(s: &RunSummary, max_offset_m: f64) {
    assert!(
        !s.landings.is_empty(),
        "{}: no landing at all: {s:#?}",
        s.mission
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
