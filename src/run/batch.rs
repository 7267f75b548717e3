//! Batches: one mission flown N times in-process with seeded variations, in
//! parallel, with each run's summary in a table and the aggregate.
//!
//! In: a validated mission, N, a base seed S and a number of worker threads.
//! Out: one [`BatchRow`] per run and an [`Aggregate`] (success rate; min /
//! p50 / p90 / p99 / max of each error figure over the runs that measured
//! it, and how many did not); [`write_batch`] writes them as `batch.csv` and
//! `aggregate.json`.
//!
//! Run i uses seed S + i, both for its variation and for the simulator's
//! noise. Each variation edits the validated mission:
//! - UGV start pose: ±[`START_JITTER_M`] in x and y, ±[`START_JITTER_RAD`] in yaw;
//!   a UAV that starts in the air likewise (x, y, z);
//! - obstacles of the world: ±[`OBSTACLE_JITTER_M`] in x and y each (a map
//!   of known obstacles is left as written: maps are never exact);
//! - position noise: the mission's, or [`DEFAULT_BATCH_NOISE_M`] σ when it has
//!   none (a batch without noise would fly N almost equal runs).
//!
//! Pure apart from the threads: no clocks, no I/O besides [`write_batch`].

use crate::core::frames::wrap_pi;
use crate::mission::{Mission, UavStart};
use crate::report::summary::{Figure, RunSummary};
use crate::run::lockstep::{self, SimOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// UGV (and flying UAV) start position jitter, m (uniform ±).
pub const START_JITTER_M: f64 = 0.1;
/// UGV start yaw jitter, rad (uniform ±).
pub const START_JITTER_RAD: f64 = 0.1;
/// Obstacle centre jitter, m (uniform ±, each axis).
pub const OBSTACLE_JITTER_M: f64 = 0.1;
/// Position noise σ added when the mission has none, m.
pub const DEFAULT_BATCH_NOISE_M: f64 = 0.005;

#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error("--runs must be at least 1 (got {0})")]
    NoRuns(usize),
    #[error("run {index} (seed {seed}) could not be simulated: {source}")]
    Sim {
        index: usize,
        seed: u64,
        source: lockstep::SimError,
    },
    #[error("cannot write '{path}': {source} (choose another folder with --out)")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("writing '{path}' failed: {source}")]
    Csv { path: String, source: csv::Error },
    #[error("run {index} (seed {seed}) could not be kept as a run folder: {source}")]
    Keep {
        index: usize,
        seed: u64,
        source: Box<crate::run::folder::RunLogError>,
    },
    #[error("a batch worker thread panicked")]
    Worker,
}

/// What a variation changed (for the batch's own record).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variation {
    pub seed: u64,
    pub ugv_dx_m: f64,
    pub ugv_dy_m: f64,
    pub ugv_dyaw_rad: f64,
    pub position_sigma_m: f64,
    /// True when the mission had no noise and the batch added [`DEFAULT_BATCH_NOISE_M`].
    pub noise_added: bool,
}

/// SplitMix64: a tiny seeded generator, enough for jitter (not cryptographic).
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [−half_width, half_width].
    pub fn symmetric(&mut self, half_width: f64) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (2.0 * unit - 1.0) * half_width
    }
}

/// The mission of run `seed`: the start poses, obstacles and noise varied.
pub fn vary_mission(base: &Mission, seed: u64) -> (Mission, Variation) {
    let mut m = base.clone();
    let mut rng = SplitMix64::new(seed);
    let (dx, dy, dyaw) = (
        rng.symmetric(START_JITTER_M),
        rng.symmetric(START_JITTER_M),
        rng.symmetric(START_JITTER_RAD),
    );
    m.ugv.start.x_m += dx;
    m.ugv.start.y_m += dy;
    m.ugv.start.yaw_rad = wrap_pi(m.ugv.start.yaw_rad + dyaw);
    if let UavStart::At { x_m, y_m, z_m } = m.uav.start {
        if m.uav.start.is_flying() {
            m.uav.start = UavStart::At {
                x_m: x_m + rng.symmetric(START_JITTER_M),
                y_m: y_m + rng.symmetric(START_JITTER_M),
                // Stay in the air: a jitter must not turn a flying start into a landed one.
                z_m: (z_m + rng.symmetric(START_JITTER_M))
                    .max(crate::mission::FLYING_ABOVE_M + START_JITTER_M),
            };
        }
    }
    for o in &mut m.world.obstacles {
        o.x_m += rng.symmetric(OBSTACLE_JITTER_M);
        o.y_m += rng.symmetric(OBSTACLE_JITTER_M);
        // A walk starts inside its area: a start jittered out is put back.
        if let tandem_sitl::physics::motion::MotionKind::Walk { area, .. } = &o.motion.kind {
            o.x_m = o.x_m.clamp(area.min_m.x, area.max_m.x);
            o.y_m = o.y_m.clamp(area.min_m.y, area.max_m.y);
        }
    }
    let noise_added = m.world.noise.position_sigma_m <= 0.0;
    if noise_added {
        m.world.noise.position_sigma_m = DEFAULT_BATCH_NOISE_M;
    }
    let variation = Variation {
        seed,
        ugv_dx_m: dx,
        ugv_dy_m: dy,
        ugv_dyaw_rad: dyaw,
        position_sigma_m: m.world.noise.position_sigma_m,
        noise_added,
    };
    (m, variation)
}

/// One run of a batch: its seed and the figures of its summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BatchRow {
    pub seed: u64,
    pub completed: bool,
    pub duration_s: f64,
    /// The run summary's figures: empty in the CSV where none was measured.
    pub path_error_rms_m: Figure,
    pub path_error_max_m: Figure,
    pub uav_formation_error_rms_m: Figure,
    pub uav_formation_error_max_m: Figure,
    pub ugv_mean_speed_mps: Figure,
    pub takeoffs: usize,
    pub landings: usize,
    pub landings_on_platform: usize,
    /// Smallest / largest touchdown offset from the platform centre, m (empty without landings).
    pub min_landing_offset_m: Option<f64>,
    pub worst_landing_offset_m: Option<f64>,
    pub min_obstacle_clearance_m: Option<f64>,
    pub collisions: usize,
    pub avoidance_steps: usize,
    pub steps: usize,
    pub outcome: String,
}

impl BatchRow {
    pub fn from_summary(seed: u64, s: &RunSummary) -> BatchRow {
        let offsets = s.landings.iter().map(|l| l.offset_m);
        BatchRow {
            seed,
            completed: s.completed,
            duration_s: s.duration_s,
            path_error_rms_m: s.path_error_rms_m,
            path_error_max_m: s.path_error_max_m,
            uav_formation_error_rms_m: s.uav_formation_error_rms_m,
            uav_formation_error_max_m: s.uav_formation_error_max_m,
            ugv_mean_speed_mps: s.ugv_mean_speed_mps,
            takeoffs: s.takeoffs,
            landings: s.landings.len(),
            landings_on_platform: s.landings.iter().filter(|l| l.on_platform).count(),
            min_landing_offset_m: offsets.clone().reduce(f64::min),
            worst_landing_offset_m: offsets.reduce(f64::max),
            min_obstacle_clearance_m: s.min_obstacle_clearance_m,
            collisions: s.collisions,
            avoidance_steps: s.avoidance_steps,
            steps: s.steps,
            outcome: match &s.outcome {
                crate::executor::Outcome::Completed => "completed".to_string(),
                crate::executor::Outcome::Stopped(r) => format!("stopped: {r}"),
                crate::executor::Outcome::Failed(r) => format!("failed: {r}"),
            },
        }
    }

    /// A run whose vehicles never got ready (a lost GUIDED ack over a
    /// lossy radio, say): a failed run with no figures, not the batch's end.
    pub fn not_started(seed: u64, why: &str) -> BatchRow {
        BatchRow {
            seed,
            completed: false,
            duration_s: f64::NAN,
            path_error_rms_m: Figure::NONE,
            path_error_max_m: Figure::NONE,
            uav_formation_error_rms_m: Figure::NONE,
            uav_formation_error_max_m: Figure::NONE,
            ugv_mean_speed_mps: Figure::NONE,
            takeoffs: 0,
            landings: 0,
            landings_on_platform: 0,
            min_landing_offset_m: None,
            worst_landing_offset_m: None,
            min_obstacle_clearance_m: None,
            collisions: 0,
            avoidance_steps: 0,
            steps: 0,
            outcome: format!(
                "did not start: {}",
                crate::supervisor::events::printable(why, 300)
            ),
        }
    }

    /// The figures the aggregate takes percentiles of (a run that did not
    /// start has none; a run that never navigated has no path error).
    fn figures(&self) -> [(&'static str, Option<f64>); 8] {
        [
            ("path_error_rms_m", self.path_error_rms_m.value()),
            ("path_error_max_m", self.path_error_max_m.value()),
            (
                "uav_formation_error_rms_m",
                self.uav_formation_error_rms_m.value(),
            ),
            (
                "uav_formation_error_max_m",
                self.uav_formation_error_max_m.value(),
            ),
            ("worst_landing_offset_m", self.worst_landing_offset_m),
            ("min_obstacle_clearance_m", self.min_obstacle_clearance_m),
            ("ugv_mean_speed_mps", self.ugv_mean_speed_mps.value()),
            (
                "duration_s",
                Some(self.duration_s).filter(|d| d.is_finite()),
            ),
        ]
    }
}

/// Percentiles of one figure over the runs that have it (nearest rank),
/// its smallest value (for a clearance, the one that matters), and how many
/// runs have none (never measured, or not a finite number): those are
/// counted apart, never taken as 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Runs with the figure.
    pub n: usize,
    /// Runs without it.
    pub missing: usize,
    pub min: f64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub max: f64,
}

/// Nearest-rank percentile `p` (0..=100) of sorted values (not empty).
fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl Percentiles {
    /// Over one value per run, `None` where the run has none; `None` when
    /// no run has one.
    pub fn of(values: &[Option<f64>]) -> Option<Percentiles> {
        let mut v: Vec<f64> = values
            .iter()
            .flatten()
            .copied()
            .filter(|x| x.is_finite())
            .collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(Percentiles {
            n: v.len(),
            missing: values.len() - v.len(),
            min: v[0],
            p50: nearest_rank(&v, 50.0),
            p90: nearest_rank(&v, 90.0),
            p99: nearest_rank(&v, 99.0),
            max: nearest_rank(&v, 100.0),
        })
    }
}

/// The batch in a few numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aggregate {
    pub mission: String,
    pub runs: usize,
    pub base_seed: u64,
    pub completed: usize,
    pub success_rate: f64,
    pub landings: usize,
    pub landings_on_platform: usize,
    pub collisions: usize,
    /// Position noise σ used, m, and whether the batch added it.
    pub position_sigma_m: f64,
    pub noise_added: bool,
    pub figures: BTreeMap<String, Percentiles>,
}

impl Aggregate {
    pub fn of(
        mission: &str,
        base_seed: u64,
        rows: &[BatchRow],
        variation: &Variation,
    ) -> Aggregate {
        let completed = rows.iter().filter(|r| r.completed).count();
        let mut figures = BTreeMap::new();
        if let Some(first) = rows.first() {
            for (k, (name, _)) in first.figures().iter().enumerate() {
                let values: Vec<Option<f64>> = rows.iter().map(|r| r.figures()[k].1).collect();
                if let Some(p) = Percentiles::of(&values) {
                    figures.insert(name.to_string(), p);
                }
            }
        }
        Aggregate {
            mission: mission.to_string(),
            runs: rows.len(),
            base_seed,
            completed,
            success_rate: if rows.is_empty() {
                0.0
            } else {
                completed as f64 / rows.len() as f64
            },
            landings: rows.iter().map(|r| r.landings).sum(),
            landings_on_platform: rows.iter().map(|r| r.landings_on_platform).sum(),
            collisions: rows.iter().map(|r| r.collisions).sum(),
            position_sigma_m: variation.position_sigma_m,
            noise_added: variation.noise_added,
            figures,
        }
    }

    /// The printed table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{}: {} runs from seed {}, {} completed (success rate {:.1} %), {} landings ({} on the platform), {} collisions{}",
            self.mission,
            self.runs,
            self.base_seed,
            self.completed,
            100.0 * self.success_rate,
            self.landings,
            self.landings_on_platform,
            self.collisions,
            if self.noise_added {
                format!(
                    "\n  (the mission has no position noise: the batch added sigma = {} m)",
                    self.position_sigma_m
                )
            } else {
                String::new()
            }
        );
        s += &format!(
            "\n{:<28} {:>5} {:>5} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "figure", "n", "none", "min", "p50", "p90", "p99", "max"
        );
        for (name, p) in &self.figures {
            s += &format!(
                "\n{name:<28} {:>5} {:>5} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
                p.n, p.missing, p.min, p.p50, p.p90, p.p99, p.max
            );
        }
        s
    }
}

/// The result of a batch.
#[derive(Debug, Clone)]
pub struct BatchReport {
    /// In seed order.
    pub rows: Vec<BatchRow>,
    pub aggregate: Aggregate,
}

/// Worker threads to use when none are asked for: every available core.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Flies `runs` variations of `mission` on `jobs` threads; `on_done` sees each
/// finished run (progress bars), from any worker thread.
pub fn run_batch(
    mission: &Mission,
    runs: usize,
    base_seed: u64,
    jobs: usize,
    on_done: &(dyn Fn(&BatchRow) + Sync),
) -> Result<BatchReport, BatchError> {
    run_batch_keeping(mission, runs, base_seed, jobs, None, on_done)
}

/// The run folder [`run_batch_keeping`] writes run `seed` to, in `dir`.
pub fn kept_run_dir(dir: &Path, seed: u64) -> std::path::PathBuf {
    dir.join(format!("seed-{seed}"))
}

/// [`run_batch`], and with `keep_in` each run's whole run folder (rows,
/// telemetry, plots: what `tandem sim` writes) in [`kept_run_dir`] of it,
/// to look at the runs that failed.
pub fn run_batch_keeping(
    mission: &Mission,
    runs: usize,
    base_seed: u64,
    jobs: usize,
    keep_in: Option<&Path>,
    on_done: &(dyn Fn(&BatchRow) + Sync),
) -> Result<BatchReport, BatchError> {
    if runs == 0 {
        return Err(BatchError::NoRuns(runs));
    }
    let jobs = jobs.clamp(1, runs);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<BatchRow, BatchError>>>> =
        Mutex::new((0..runs).map(|_| None).collect());
    let worker = || {
        let base = mission;
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= runs {
                break;
            }
            let seed = base_seed.wrapping_add(i as u64);
            let (varied, _) = vary_mission(base, seed);
            let options = SimOptions {
                seed: Some(seed),
                ..SimOptions::default()
            };
            let not_started = |source: lockstep::SimError| match source {
                lockstep::SimError::Start(e) => Ok(BatchRow::not_started(seed, &e.to_string())),
                source => Err(BatchError::Sim {
                    index: i,
                    seed,
                    source,
                }),
            };
            let result = match keep_in {
                None => lockstep::run_lockstep(&varied, &options, &mut |_| {})
                    .map(|run| BatchRow::from_summary(seed, &run.summary))
                    .or_else(not_started),
                Some(dir) => crate::run::folder::sim_to_folder(
                    &varied,
                    &options,
                    &kept_run_dir(dir, seed),
                    &mut |_| {},
                )
                .map(|run| BatchRow::from_summary(seed, &run.summary))
                .or_else(|e| match e {
                    crate::run::folder::RunLogError::Sim(source) => not_started(source),
                    e => Err(BatchError::Keep {
                        index: i,
                        seed,
                        source: Box::new(e),
                    }),
                }),
            };
            if let Ok(row) = &result {
                on_done(row);
            }
            if let Ok(mut slots) = results.lock() {
                slots[i] = Some(result);
            }
        }
    };
    let panicked = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..jobs).map(|_| scope.spawn(worker)).collect();
        handles.into_iter().any(|h| h.join().is_err())
    });
    if panicked {
        return Err(BatchError::Worker);
    }
    let slots = results.into_inner().map_err(|_| BatchError::Worker)?;
    let mut rows = Vec::with_capacity(runs);
    for slot in slots {
        rows.push(slot.ok_or(BatchError::Worker)??);
    }
    let (_, variation) = vary_mission(mission, base_seed);
    let aggregate = Aggregate::of(&mission.name, base_seed, &rows, &variation);
    Ok(BatchReport { rows, aggregate })
}

/// Writes `batch.csv` and `aggregate.json` into `dir` (created if missing).
pub fn write_batch(dir: &Path, report: &BatchReport) -> Result<(), BatchError> {
    let write_err = |path: &Path| {
        let path = path.display().to_string();
        move |source| BatchError::Write { path, source }
    };
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let csv_path = dir.join(BATCH_CSV);
    let csv_err = |source| BatchError::Csv {
        path: csv_path.display().to_string(),
        source,
    };
    let mut w = csv::Writer::from_path(&csv_path).map_err(csv_err)?;
    for row in &report.rows {
        w.serialize(row).map_err(csv_err)?;
    }
    w.flush().map_err(|e| csv_err(csv::Error::from(e)))?;
    let json_path = dir.join(AGGREGATE_JSON);
    let text = serde_json::to_string_pretty(&report.aggregate).map_err(|e| BatchError::Write {
        path: json_path.display().to_string(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(&json_path, text + "\n").map_err(write_err(&json_path))
}

pub const BATCH_CSV: &str = "batch.csv";
pub const AGGREGATE_JSON: &str = "aggregate.json";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_stays_within_bounds_and_depends_on_the_seed() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        let mut c = SplitMix64::new(8);
        let xs: Vec<f64> = (0..1000).map(|_| a.symmetric(0.1)).collect();
        assert!(xs.iter().all(|x| x.abs() <= 0.1));
        assert!(xs.iter().any(|x| *x > 0.05) && xs.iter().any(|x| *x < -0.05));
        assert_eq!(xs[0], b.symmetric(0.1));
        assert_ne!(xs[0], c.symmetric(0.1));
    }

    #[test]
    fn percentiles_use_nearest_rank() {
        let v: Vec<Option<f64>> = (1..=100).map(|i| Some(f64::from(i))).collect();
        let p = Percentiles::of(&v).expect("values");
        assert_eq!(
            (p.min, p.p50, p.p90, p.p99, p.max),
            (1.0, 50.0, 90.0, 99.0, 100.0)
        );
        let one = Percentiles::of(&[Some(3.0)]).expect("one value");
        assert_eq!((one.p50, one.max, one.missing), (3.0, 3.0, 0));
        assert!(Percentiles::of(&[Some(f64::NAN), None]).is_none());
    }

    /// GIVEN four runs of which one never navigated (no path error) and one
    /// did not start WHEN the aggregate is made THEN the path error's
    /// percentiles are over the two runs that measured it, with two
    /// missing: a missing figure is neither a 0 nor left out unsaid.
    #[test]
    fn percentiles_count_runs_without_a_figure_apart() {
        let row = |seed: u64, rms: Figure| BatchRow {
            path_error_rms_m: rms,
            ..BatchRow::not_started(seed, "x")
        };
        let rows = [
            row(1, Figure::measured(0.02)),
            row(2, Figure::NONE),
            row(3, Figure::measured(0.04)),
            BatchRow::not_started(4, "a lost GUIDED ack"),
        ];
        let variation = Variation {
            seed: 1,
            ugv_dx_m: 0.0,
            ugv_dy_m: 0.0,
            ugv_dyaw_rad: 0.0,
            position_sigma_m: DEFAULT_BATCH_NOISE_M,
            noise_added: true,
        };
        let a = Aggregate::of("m", 1, &rows, &variation);
        let p = a.figures["path_error_rms_m"];
        assert_eq!((p.n, p.missing), (2, 2), "{p:?}");
        assert_eq!((p.min, p.max), (0.02, 0.04), "{p:?}");
        assert!(!a.figures.contains_key("uav_formation_error_rms_m"));
        let table = a.table();
        let line = table
            .lines()
            .find(|l| l.starts_with("path_error_rms_m"))
            .expect("a line per figure");
        let cells: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(cells[1..3], ["2", "2"], "n and none: {table}");
    }
}
