//! Run folders: what a run leaves behind for its user and their tools.
//!
//! A run folder holds
//! - `mission.toml`: the mission text as used,
//! - `steps.csv`: one [`Row`] per control step,
//! - `telemetry.tlog`: the MAVLink traffic (see [`crate::link::tlog`]),
//! - `summary.json`: the [`RunSummary`] (DESIGN.md section 7),
//! - `arcs.json`: the avoidance arcs taken and the world's obstacles,
//! - `plots/*.svg`: the plots of [`crate::report::plots`], rebuilt from the files above.
//!
//! In: a mission and a folder (the CLI picks the default name from the wall
//! clock with [`default_run_dir`]; this module never reads a clock). Out: the
//! files, and the [`SimRun`] with `summary.link` filled.
//!
//! Every mode writes its folder through [`FlightFolder`]; the `.tlog` holds
//! the frames that crossed the link (the virtual one of a lockstep run
//! too), written by the run itself.

use crate::link::tlog::TlogError;
use crate::mission::Mission;
use crate::report::summary::RunSummary;
use crate::run::lockstep::{self, Row, SimError, SimOptions, SimRun};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub use crate::report::record::{
    ArcRecord, ArcsFile, ObstacleRecord, ARCS_FILE, MISSION_FILE, PLOTS_DIR, STEPS_FILE,
    SUMMARY_FILE, TLOG_FILE,
};
/// Where the CLI puts run folders unless told otherwise.
pub const DEFAULT_RUNS_DIR: &str = "runs";

/// Why a run folder could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    #[error(
        "the run folder '{path}' already exists and is not empty: give another --out, or remove it"
    )]
    Exists { path: String },
    #[error("cannot write '{path}': {reason} (choose another folder with --out)")]
    Write {
        path: String,
        reason: std::io::Error,
    },
    #[error("cannot read '{path}': {reason} (is it a run folder written by `tandem sim`?)")]
    Read {
        path: String,
        reason: std::io::Error,
    },
    #[error("'{path}' is not valid JSON: {reason}")]
    Json {
        path: String,
        reason: serde_json::Error,
    },
    #[error("writing the steps CSV '{path}' failed: {reason}")]
    Csv { path: String, reason: csv::Error },
    #[error(transparent)]
    Tlog(#[from] TlogError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Plot(#[from] crate::report::plots::PlotError),
}

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunLogError + '_ {
    move |reason| RunLogError::Write {
        path: path.display().to_string(),
        reason,
    }
}

/// `runs/<mission-file-stem>-<YYYYmmdd-HHMMSS>` for a run started at
/// `unix_time_s` (UTC). The caller reads the clock.
pub fn default_run_dir(mission_file: &Path, unix_time_s: u64) -> PathBuf {
    let stem = mission_file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mission".to_string());
    PathBuf::from(DEFAULT_RUNS_DIR).join(format!("{stem}-{}", utc_stamp(unix_time_s)))
}

/// `YYYYmmdd-HHMMSS` (UTC) of a UNIX time, without a date library.
pub fn utc_stamp(unix_time_s: u64) -> String {
    let days = (unix_time_s / 86_400) as i64;
    let secs = unix_time_s % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

/// Days since 1970-01-01 to (year, month, day): H. Hinnant's `civil_from_days`.
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// Flies `mission` in lockstep and writes its run folder into `dir`
/// (created if missing). `on_row` still sees every step (progress bars).
pub fn sim_to_folder(
    mission: &Mission,
    options: &SimOptions,
    dir: &Path,
    on_row: &mut dyn FnMut(&Row),
) -> Result<SimRun, RunLogError> {
    sim_to_folder_with_csv(mission, options, dir, None, on_row)
}

/// [`sim_to_folder`], also writing the steps to `extra_csv`.
pub fn sim_to_folder_with_csv(
    mission: &Mission,
    options: &SimOptions,
    dir: &Path,
    extra_csv: Option<&Path>,
    on_row: &mut dyn FnMut(&Row),
) -> Result<SimRun, RunLogError> {
    let mut folder = FlightFolder::create_with_csv(dir, mission, extra_csv)?;
    let mut options = options.clone();
    options.tlog = Some(folder.tlog_path());
    let run = lockstep::run_lockstep(mission, &options, &mut |row: &Row| {
        folder.row(row);
        on_row(row);
    })?;
    folder.finish(&run)?;
    Ok(run)
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), RunLogError> {
    let text = serde_json::to_string_pretty(value).map_err(|reason| RunLogError::Json {
        path: path.display().to_string(),
        reason,
    })?;
    std::fs::write(path, text + "\n").map_err(write_err(path))
}

/// Reads a run folder's `summary.json` (as JSON: the summary type is write-only).
pub fn read_summary(dir: &Path) -> Result<serde_json::Value, RunLogError> {
    read_json(&dir.join(SUMMARY_FILE))
}

/// Reads a run folder's `arcs.json`.
pub fn read_arcs(dir: &Path) -> Result<ArcsFile, RunLogError> {
    read_json(&dir.join(ARCS_FILE))
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, RunLogError> {
    let text = std::fs::read_to_string(path).map_err(|reason| RunLogError::Read {
        path: path.display().to_string(),
        reason,
    })?;
    serde_json::from_str(&text).map_err(|reason| RunLogError::Json {
        path: path.display().to_string(),
        reason,
    })
}

/// The numeric figures of a summary, flattened (`link.sent`, `landings` as a
/// count, `worst_landing_offset_m` from the landings), in key order; a
/// figure that was not measured (`null`) is there as `None`.
pub fn summary_figures(summary: &serde_json::Value) -> Vec<(String, Option<f64>)> {
    let mut out = Vec::new();
    let Some(obj) = summary.as_object() else {
        return out;
    };
    for (key, value) in obj {
        match value {
            serde_json::Value::Number(n) => {
                if let Some(v) = n.as_f64() {
                    out.push((key.clone(), Some(v)));
                }
            }
            serde_json::Value::Null => out.push((key.clone(), None)),
            serde_json::Value::Bool(b) => out.push((key.clone(), Some(f64::from(u8::from(*b))))),
            serde_json::Value::Array(items) if key == "landings" => {
                out.push(("landings".to_string(), Some(items.len() as f64)));
                let offsets: Vec<f64> = items
                    .iter()
                    .filter_map(|l| l.get("offset_m").and_then(|v| v.as_f64()))
                    .collect();
                if let Some(worst) = offsets.iter().copied().reduce(f64::max) {
                    out.push(("worst_landing_offset_m".to_string(), Some(worst)));
                }
                let on = items
                    .iter()
                    .filter(|l| l.get("on_platform").and_then(|v| v.as_bool()) == Some(true))
                    .count();
                out.push(("landings_on_platform".to_string(), Some(on as f64)));
            }
            serde_json::Value::Object(inner) => {
                for (k, v) in inner {
                    if let Some(x) = v.as_f64() {
                        out.push((format!("{key}.{k}"), Some(x)));
                    }
                }
            }
            _ => {}
        }
    }
    out
}

/// A summary read from JSON, in the terminal's human form.
pub fn human_summary(summary: &serde_json::Value) -> String {
    let name = summary
        .get("mission")
        .and_then(|v| v.as_str())
        .unwrap_or("?");
    let outcome = match summary.get("outcome") {
        Some(serde_json::Value::String(s)) => s.clone(),
        // {"outcome": "failed", "reason": {...}}: the word, then the rest.
        Some(serde_json::Value::Object(o)) => {
            let word = o.get("outcome").and_then(|v| v.as_str()).unwrap_or("?");
            let rest: Vec<String> = o
                .iter()
                .filter(|(k, _)| *k != "outcome")
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            if rest.is_empty() {
                word.to_string()
            } else {
                format!("{word} ({})", rest.join(", "))
            }
        }
        Some(other) => other.to_string(),
        None => "?".to_string(),
    };
    let outcome = crate::supervisor::events::printable(&outcome, 400);
    let mut s = format!("mission {name}: {outcome}");
    for (key, value) in summary_figures(summary) {
        s += &format!("\n  {key:<28} {}", fmt_figure(value));
    }
    if let Some(landings) = summary.get("landings").and_then(|v| v.as_array()) {
        for l in landings {
            let f = |k: &str| l.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            s += &format!(
                "\n    landing at {:.1} s: UGV {:.2} m/s, offset {:.3} m, {}",
                f("t_s"),
                f("ugv_speed_mps"),
                f("offset_m"),
                if l.get("on_platform").and_then(|v| v.as_bool()) == Some(true) {
                    "on the platform"
                } else {
                    "MISSED the platform"
                }
            );
        }
    }
    if let Some(events) = summary.get("events").and_then(|v| v.as_array()) {
        for e in events {
            let t = e.get("t_s").and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            let kind = e.get("kind").and_then(|v| v.as_str()).unwrap_or("?");
            // The event's own fields, as `key value` pairs (text from a
            // vehicle or an edited file is printed without its controls).
            let fields: Vec<String> = e
                .as_object()
                .into_iter()
                .flatten()
                .filter(|(k, v)| *k != "t_s" && *k != "kind" && !v.is_null())
                .map(|(k, v)| match v {
                    serde_json::Value::String(text) => {
                        format!("{k} {}", crate::supervisor::events::printable(text, 200))
                    }
                    serde_json::Value::Number(n) => match n.as_f64() {
                        Some(x) if x.fract() != 0.0 => format!("{k} {x:.3}"),
                        _ => format!("{k} {n}"),
                    },
                    other => format!(
                        "{k} {}",
                        crate::supervisor::events::printable(&other.to_string(), 200)
                    ),
                })
                .collect();
            s += &format!(
                "\n  event t={t:.1}s: {}",
                crate::supervisor::events::printable(kind, 60)
            );
            if !fields.is_empty() {
                s += &format!(" ({})", fields.join(", "));
            }
        }
    }
    s
}

/// A figure for people: `none` when it was not measured.
fn fmt_figure(v: Option<f64>) -> String {
    let Some(v) = v else {
        return "none".to_string();
    };
    if v.fract() == 0.0 && v.abs() < 1e12 {
        format!("{v:.0}")
    } else {
        format!("{v:.4}")
    }
}

/// Two summaries side by side: each numeric figure, A, B and B − A.
pub fn compare_summaries(
    a_name: &str,
    a: &serde_json::Value,
    b_name: &str,
    b: &serde_json::Value,
) -> String {
    let fa = summary_figures(a);
    let fb = summary_figures(b);
    let mut keys: Vec<String> = fa.iter().map(|(k, _)| k.clone()).collect();
    for (k, _) in &fb {
        if !keys.contains(k) {
            keys.push(k.clone());
        }
    }
    // `None`: the summary has no such figure; `Some(None)`: not measured.
    let get =
        |f: &[(String, Option<f64>)], k: &str| f.iter().find(|(n, _)| n == k).map(|(_, v)| *v);
    let mut s = format!("A: {a_name}\nB: {b_name}\n");
    s += &format!("{:<28} {:>14} {:>14} {:>14}", "figure", "A", "B", "B - A");
    for k in keys {
        let (va, vb) = (get(&fa, &k), get(&fb, &k));
        let cell = |v: Option<Option<f64>>| v.map(fmt_figure).unwrap_or_else(|| "-".to_string());
        let diff = match (va.flatten(), vb.flatten()) {
            (Some(x), Some(y)) => fmt_figure(Some(y - x)),
            _ => "-".to_string(),
        };
        s += &format!("\n{k:<28} {:>14} {:>14} {:>14}", cell(va), cell(vb), diff);
    }
    s
}

/// The summary of a finished run (for callers holding one, not its JSON).
pub fn summary_json(summary: &RunSummary) -> serde_json::Value {
    serde_json::to_value(summary).unwrap_or(serde_json::Value::Null)
}

/// A run folder being written by a flight over MAVLink (`tandem run`, and
/// `tandem sim` over UDP): the mission and the steps as they come, the
/// `.tlog` by the runner itself (see [`FlightFolder::tlog_path`]), then the
/// summary, the arcs and the plots at the end.
pub struct FlightFolder {
    dir: std::path::PathBuf,
    /// Rows go to the writer thread: file I/O stays out of the control loop.
    rows: Option<std::sync::mpsc::Sender<Row>>,
    writer: Option<std::thread::JoinHandle<Result<(), RunLogError>>>,
}

/// One steps CSV being written.
struct CsvOut {
    path: PathBuf,
    writer: csv::Writer<std::fs::File>,
}

impl CsvOut {
    /// Opens `path` and writes the header at once: a file that cannot be
    /// written (a full disk, /dev/full, no permission) fails before the
    /// flight, not after it.
    fn create(path: &Path) -> Result<CsvOut, RunLogError> {
        let fail = |reason| RunLogError::Csv {
            path: path.display().to_string(),
            reason,
        };
        let mut writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_path(path)
            .map_err(fail)?;
        writer
            .write_record(crate::report::record::CSV_COLUMNS)
            .map_err(fail)?;
        writer.flush().map_err(|e| fail(csv::Error::from(e)))?;
        Ok(CsvOut {
            path: path.to_path_buf(),
            writer,
        })
    }

    fn fail(&self, reason: csv::Error) -> RunLogError {
        RunLogError::Csv {
            path: self.path.display().to_string(),
            reason,
        }
    }
}

impl FlightFolder {
    /// Creates the folder and writes `mission.toml`.
    pub fn create(dir: &Path, mission: &Mission) -> Result<FlightFolder, RunLogError> {
        FlightFolder::create_with_csv(dir, mission, None)
    }

    /// Like [`FlightFolder::create`], also writing the steps to `extra_csv`
    /// (`tandem sim --csv FILE`).
    pub fn create_with_csv(
        dir: &Path,
        mission: &Mission,
        extra_csv: Option<&Path>,
    ) -> Result<FlightFolder, RunLogError> {
        // A folder of an earlier run is not overwritten without a word.
        if std::fs::read_dir(dir).is_ok_and(|mut entries| entries.next().is_some()) {
            return Err(RunLogError::Exists {
                path: dir.display().to_string(),
            });
        }
        // The user's own CSV first: if it cannot be written, no folder is left.
        let extra = extra_csv.map(CsvOut::create).transpose()?;
        std::fs::create_dir_all(dir).map_err(write_err(dir))?;
        let mission_path = dir.join(MISSION_FILE);
        std::fs::write(&mission_path, &mission.source).map_err(write_err(&mission_path))?;
        let mut outs = vec![CsvOut::create(&dir.join(STEPS_FILE))?];
        outs.extend(extra);
        let (tx, rx) = std::sync::mpsc::channel::<Row>();
        let writer = std::thread::spawn(move || -> Result<(), RunLogError> {
            // Keep taking rows after a failure so the sender never blocks;
            // report the first error at the end.
            let mut first_error = None;
            while let Ok(first) = rx.recv() {
                // What has come, then a flush: a killed run keeps every row
                // written before its last moment.
                for row in std::iter::once(first).chain(rx.try_iter()) {
                    for out in &mut outs {
                        if first_error.is_none() {
                            if let Err(e) = out.writer.serialize(&row) {
                                first_error = Some(out.fail(e));
                            }
                        }
                    }
                }
                for out in &mut outs {
                    if first_error.is_none() {
                        if let Err(e) = out.writer.flush() {
                            first_error = Some(out.fail(csv::Error::from(e)));
                        }
                    }
                }
            }
            if let Some(e) = first_error {
                return Err(e);
            }
            for out in &mut outs {
                out.writer
                    .flush()
                    .map_err(|e| out.fail(csv::Error::from(e)))?;
            }
            Ok(())
        });
        Ok(FlightFolder {
            dir: dir.to_path_buf(),
            rows: Some(tx),
            writer: Some(writer),
        })
    }

    /// Where the runner writes the telemetry log.
    pub fn tlog_path(&self) -> std::path::PathBuf {
        self.dir.join(TLOG_FILE)
    }

    /// One control step (handed to the writer thread).
    pub fn row(&mut self, row: &Row) {
        if let Some(tx) = &self.rows {
            // A dead writer has an error for finish() to report.
            let _ = tx.send(row.clone());
        }
    }

    /// Waits for the steps to be written, then writes the summary, the arcs
    /// and the plots.
    /// Everything is attempted: a steps file that failed mid-run still
    /// leaves the summary and the arcs (the first error is returned).
    pub fn finish(mut self, run: &SimRun) -> Result<(), RunLogError> {
        drop(self.rows.take());
        let steps = match self.writer.take() {
            Some(writer) => writer.join().unwrap_or_else(|_| {
                Err(RunLogError::Write {
                    path: self.dir.join(STEPS_FILE).display().to_string(),
                    reason: std::io::Error::other("the steps writer panicked"),
                })
            }),
            None => Ok(()),
        };
        let summary = write_json(&self.dir.join(SUMMARY_FILE), &run.summary);
        let arcs = write_json(
            &self.dir.join(ARCS_FILE),
            &ArcsFile::from_run(&run.arcs, &run.obstacles),
        );
        steps?;
        summary?;
        arcs?;
        crate::report::plots::render_run_folder(&self.dir)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps_match_known_dates() {
        assert_eq!(utc_stamp(0), "19700101-000000");
        // 2000-02-29 12:34:56 UTC (a leap day).
        assert_eq!(utc_stamp(951_827_696), "20000229-123456");
        assert_eq!(utc_stamp(1_700_000_000), "20231114-221320");
    }

    #[test]
    fn default_run_dir_uses_the_mission_stem() {
        let d = default_run_dir(Path::new("missions/thesis_4_1_2.toml"), 0);
        assert_eq!(d, Path::new("runs/thesis_4_1_2-19700101-000000"));
    }

    #[test]
    fn figures_flatten_landings_and_link() {
        let v = serde_json::json!({
            "mission": "m", "completed": true, "path_error_rms_m": 0.5,
            "landings": [{"offset_m": 0.1, "on_platform": true}, {"offset_m": 0.3, "on_platform": false}],
            "link": {"sent": 10, "received": 20, "dropped": 0},
            "min_obstacle_clearance_m": null
        });
        let f = summary_figures(&v);
        let get = |k: &str| f.iter().find(|(n, _)| n == k).map(|(_, v)| *v);
        assert_eq!(get("completed"), Some(Some(1.0)));
        assert_eq!(get("landings"), Some(Some(2.0)));
        assert_eq!(get("worst_landing_offset_m"), Some(Some(0.3)));
        assert_eq!(get("landings_on_platform"), Some(Some(1.0)));
        assert_eq!(get("link.received"), Some(Some(20.0)));
        assert_eq!(get("min_obstacle_clearance_m"), Some(None));
        assert_eq!(get("uav_formation_error_rms_m"), None);
        let table = compare_summaries("a", &v, "b", &v);
        assert!(table.contains("path_error_rms_m"));
    }

    /// GIVEN a summary of a run that never navigated (its figures over
    /// samples are `null`) WHEN it is shown to people or compared THEN each
    /// reads "none", not 0 and not a blank.
    #[test]
    fn a_figure_not_measured_reads_none() {
        let v = serde_json::json!({
            "mission": "m", "completed": false, "path_error_rms_m": null,
            "uav_formation_error_max_m": null, "ugv_mean_speed_mps": 0.25,
        });
        let text = human_summary(&v);
        let line = |k: &str| {
            text.lines()
                .find(|l| l.trim_start().starts_with(k))
                .unwrap_or_else(|| panic!("no {k} in {text}"))
                .split_whitespace()
                .collect::<Vec<_>>()
        };
        assert_eq!(line("path_error_rms_m"), ["path_error_rms_m", "none"]);
        assert_eq!(line("uav_formation_error_max_m")[1], "none");
        assert_eq!(line("ugv_mean_speed_mps")[1], "0.2500");
        let table = compare_summaries("a", &v, "b", &v);
        let row = table
            .lines()
            .find(|l| l.starts_with("path_error_rms_m"))
            .expect("a row");
        assert!(
            row.split_whitespace()
                .eq(["path_error_rms_m", "none", "none", "-"]),
            "{row}"
        );
    }
}
