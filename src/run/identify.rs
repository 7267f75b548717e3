//! `tandem identify` into its folder: the UAV flies the plan's velocity
//! steps (tandem-sitl's copter in lockstep, or a real vehicle), each axis is
//! fitted, and the folder gets the records, the fit, the mission lines to
//! paste and the mission with them in it.
//!
//! In: the mission file, the plan, where the UAV is, the folder. Out: the
//! run and the fit ([`Identified`]); files `records.csv`, `fit.json`,
//! `mission_lines.toml`, `mission.toml`, `telemetry.tlog`.

use super::flight::{endpoint, FlightError, RealLinks};
use super::folder::{MISSION_FILE, TLOG_FILE};
use super::lockstep::{self, SimOptions};
use super::udp::{self, RunOptions, Shutdown};
use crate::executor::identify::{axis_limits, fit, FitReport, Plan, Record};
use crate::mission::signing::mission_signing;
use crate::mission::Mission;
use crate::report::record::SimRun;
use std::path::Path;

/// Why an identification did not fly or could not be written.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error(transparent)]
    Flight(#[from] FlightError),
    #[error("the identification steps do not fit the mission's [uav] limits: {0}")]
    Plan(String),
    #[error("cannot write {path}: {reason}")]
    Write { path: String, reason: String },
}

impl From<crate::mission::MissionError> for IdentifyError {
    fn from(e: crate::mission::MissionError) -> Self {
        IdentifyError::Flight(e.into())
    }
}

/// An identification that flew.
#[derive(Debug)]
pub struct Identified {
    pub mission: Mission,
    pub run: SimRun,
    pub report: FitReport,
    /// The lines to paste into the mission's `[world.uav]` / `[uav.model]`.
    pub mission_lines: String,
}

/// Flies `plan` with the UAV of `mission_file` (`uav: None`: tandem-sitl's
/// copter in lockstep; `Some`: a real vehicle) and writes `dir`.
pub async fn identify(
    mission_file: &Path,
    plan: Plan,
    uav: Option<RealLinks>,
    dir: &Path,
    shutdown: Shutdown,
) -> Result<Identified, IdentifyError> {
    let m = Mission::load(mission_file)?;
    plan.validate(
        m.uav.max_speed_mps,
        m.uav.max_climb_mps,
        m.uav.max_yaw_rate_radps,
    )
    .map_err(|e| IdentifyError::Plan(e.to_string()))?;
    std::fs::create_dir_all(dir).map_err(|e| write_error(dir, e))?;
    let tlog = dir.join(TLOG_FILE);
    tracing::info!(
        "identify: {} steps of {:.0} s each ({:.0} s of steps)",
        plan.segments().len(),
        plan.hold_s,
        plan.duration_s()
    );
    let (run, records) = match uav {
        None => {
            let options = SimOptions {
                tlog: Some(tlog),
                ..SimOptions::default()
            };
            lockstep::identify_lockstep(&m, &options, plan).map_err(FlightError::from)?
        }
        Some(links) => {
            let uav = endpoint("uav", links.uav.as_ref().or(m.uav.connection.as_ref()))?;
            let mut options = RunOptions::new(uav.clone(), uav);
            options.ugv = None;
            options.signing = mission_signing(&m, mission_file)?;
            options.supervisor.our_system_id = links.our_system_id;
            options.supervisor.startup_timeout_s = links.startup_timeout_s;
            options.tlog = Some(tlog);
            udp::identify(&m, &options, plan, shutdown)
                .await
                .map_err(FlightError::from)?
        }
    };
    let report = fit(&records, axis_limits(&m));
    write_records(&dir.join("records.csv"), &records)?;
    let fit_json = serde_json::to_string_pretty(&report).map_err(|e| IdentifyError::Write {
        path: dir.join("fit.json").display().to_string(),
        reason: e.to_string(),
    })?;
    write(&dir.join("fit.json"), &(fit_json + "\n"))?;
    let mission_lines = report.mission_lines();
    write(&dir.join("mission_lines.toml"), &mission_lines)?;
    // The mission with the lines in it, ready to fly.
    if let Ok(merged) = report.merged_into(&m.source) {
        write(&dir.join(MISSION_FILE), &merged)?;
    }
    Ok(Identified {
        mission: m,
        run,
        report,
        mission_lines,
    })
}

/// One row per step period: time, segment, axis, setpoint and measured (x,
/// y, z, yaw).
fn write_records(path: &Path, records: &[Record]) -> Result<(), IdentifyError> {
    let err = |e: csv::Error| IdentifyError::Write {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let mut csv = csv::Writer::from_path(path).map_err(err)?;
    for r in records {
        csv.serialize((
            r.t_s,
            r.segment,
            r.axis,
            r.setpoint[0],
            r.setpoint[1],
            r.setpoint[2],
            r.setpoint[3],
            r.measured[0],
            r.measured[1],
            r.measured[2],
            r.measured[3],
        ))
        .map_err(err)?;
    }
    csv.flush().map_err(|e| write_error(path, e))
}

fn write(path: &Path, text: &str) -> Result<(), IdentifyError> {
    std::fs::write(path, text).map_err(|e| write_error(path, e))
}

fn write_error(path: &Path, e: std::io::Error) -> IdentifyError {
    IdentifyError::Write {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}
