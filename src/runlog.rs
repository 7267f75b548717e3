//! Run folders: what a run leaves behind for its user and their tools.
//!
//! A run folder holds
//! - `mission.toml`: the mission text as used,
//! - `steps.csv`: one [`Row`] per control step,
//! - `telemetry.tlog`: the MAVLink traffic (see [`crate::tlog`]),
//! - `summary.json`: the [`RunSummary`] (DESIGN.md section 7),
//! - `arcs.json`: the avoidance arcs taken and the world's obstacles,
//! - `plots/*.svg`: the plots of [`crate::plots`], rebuilt from the files above.
//!
//! In: a mission and a folder (the CLI picks the default name from the wall
//! clock with [`default_run_dir`]; this module never reads a clock). Out: the
//! files, and the [`SimRun`] with `summary.link` filled.
//!
//! The lockstep sim has no wire, so [`VirtualLink`] logs what a MAVLink run
//! would have carried each control step: from each vehicle a HEARTBEAT at
//! 1 Hz, LOCAL_POSITION_NED and ATTITUDE (and the UAV's EXTENDED_SYS_STATE)
//! every step; from the controller its HEARTBEAT at 1 Hz and the
//! SET_POSITION_TARGET_LOCAL_NED setpoints (UGV body frame, mask 1511; UAV
//! local frame, mask 1479) built by the link's own encoders.
//!
//! Known limitations of the virtual log: both vehicles' local frames are the
//! mission frame (no EKF origin offset); the UAV's arm / take-off commands,
//! their acks and the telemetry requests are not logged (the lockstep sim
//! drives those directly); a setpoint the encoder refuses is counted as
//! dropped and not logged, as the real link would not send it.

use crate::frames::{wrap_pi, yaw_rate_enu_to_ned, Enu, YawEnu};
use crate::link::codec::{
    encode_controller_heartbeat, encode_uav_velocity, encode_ugv_setpoint, ControllerKind,
    CopterMode, RoverMode, SetpointLimits, Target, AUTOPILOT_COMPONENT_ID,
};
use crate::link::vehicle::{DEFAULT_OUR_COMPONENT_ID, DEFAULT_OUR_SYSTEM_ID};
use crate::mission::Mission;
use crate::phases::LandedState;
use crate::sim::{self, ArcTrace, ObstacleTrace, Row, SimError, SimOptions, SimRun};
use crate::summary::{LinkCounts, RunSummary};
use crate::tlog::{TlogError, TlogWriter};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const MISSION_FILE: &str = "mission.toml";
pub const STEPS_FILE: &str = "steps.csv";
pub const TLOG_FILE: &str = "telemetry.tlog";
pub const SUMMARY_FILE: &str = "summary.json";
pub const ARCS_FILE: &str = "arcs.json";
pub const PLOTS_DIR: &str = "plots";
/// Where the CLI puts run folders unless told otherwise.
pub const DEFAULT_RUNS_DIR: &str = "runs";
/// Vehicles and controller send HEARTBEAT at 1 Hz (DESIGN.md section 4).
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;

/// Why a run folder could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    #[error("cannot write '{path}': {source} (choose another folder with --out)")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot read '{path}': {source} (is it a run folder written by `tandem sim`?)")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("'{path}' is not valid JSON: {source}")]
    Json {
        path: String,
        source: serde_json::Error,
    },
    #[error("writing the steps CSV '{path}' failed: {source}")]
    Csv { path: String, source: csv::Error },
    #[error(transparent)]
    Tlog(#[from] TlogError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Plot(#[from] crate::plots::PlotError),
}

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunLogError + '_ {
    move |source| RunLogError::Write {
        path: path.display().to_string(),
        source,
    }
}

/// The contents of `arcs.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ArcsFile {
    pub arcs: Vec<ArcRecord>,
    pub obstacles: Vec<ObstacleRecord>,
}

/// An avoidance arc as `arcs.json` holds it (the sim's own trace type).
pub type ArcRecord = ArcTrace;
/// An obstacle as `arcs.json` holds it.
pub type ObstacleRecord = ObstacleTrace;

impl ArcsFile {
    pub fn from_run(arcs: &[ArcTrace], obstacles: &[ObstacleTrace]) -> ArcsFile {
        ArcsFile {
            arcs: arcs.to_vec(),
            obstacles: obstacles.to_vec(),
        }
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

/// The MAVLink traffic a lockstep run would have carried, written to a tlog.
pub struct VirtualLink {
    tlog: TlogWriter,
    ugv: Target,
    uav: Target,
    ugv_limits: SetpointLimits,
    uav_limits: SetpointLimits,
    counts: LinkCounts,
    next_heartbeat_s: f64,
    last_uav_yaw: Option<(f64, f64)>,
    seq_controller: u8,
    seq_ugv: u8,
    seq_uav: u8,
    /// The first refusal of an encoder, for the run's events.
    pub first_refusal: Option<String>,
}

impl VirtualLink {
    pub fn new(tlog: TlogWriter, mission: &Mission) -> VirtualLink {
        let target = |system_id| Target {
            system_id,
            component_id: AUTOPILOT_COMPONENT_ID,
        };
        VirtualLink {
            tlog,
            ugv: target(mission.ugv.system_id),
            uav: target(mission.uav.system_id),
            // The same limits as the real link: what the controller may send.
            ugv_limits: crate::runner::link_limits(mission).0,
            uav_limits: crate::runner::link_limits(mission).1,
            counts: LinkCounts::default(),
            next_heartbeat_s: f64::NEG_INFINITY,
            last_uav_yaw: None,
            seq_controller: 0,
            seq_ugv: 0,
            seq_uav: 0,
            first_refusal: None,
        }
    }

    fn header(system_id: u8, component_id: u8, seq: &mut u8) -> MavHeader {
        let h = MavHeader {
            system_id: u32::from(system_id),
            component_id,
            sequence: *seq,
        };
        *seq = seq.wrapping_add(1);
        h
    }

    fn from_vehicle(
        &mut self,
        t_us: u64,
        ugv: bool,
        msg: &apm::MavMessage,
    ) -> Result<(), TlogError> {
        let (sys, seq) = if ugv {
            (self.ugv.system_id, &mut self.seq_ugv)
        } else {
            (self.uav.system_id, &mut self.seq_uav)
        };
        let h = Self::header(sys, AUTOPILOT_COMPONENT_ID, seq);
        self.tlog.write_message(t_us, &h, msg)?;
        self.counts.received += 1;
        Ok(())
    }

    fn from_controller(&mut self, t_us: u64, msg: &apm::MavMessage) -> Result<(), TlogError> {
        let h = Self::header(
            DEFAULT_OUR_SYSTEM_ID,
            DEFAULT_OUR_COMPONENT_ID,
            &mut self.seq_controller,
        );
        self.tlog.write_message(t_us, &h, msg)?;
        self.counts.sent += 1;
        Ok(())
    }

    /// Logs the traffic of one control step.
    pub fn record(&mut self, row: &Row) -> Result<(), TlogError> {
        let t_us = (row.t_s.max(0.0) * 1e6).round() as u64;
        let time_boot_ms = (row.t_s.max(0.0) * 1e3).round() as u32;
        if row.t_s >= self.next_heartbeat_s {
            self.next_heartbeat_s = if self.next_heartbeat_s.is_finite() {
                self.next_heartbeat_s + HEARTBEAT_PERIOD_S
            } else {
                row.t_s + HEARTBEAT_PERIOD_S
            };
            self.from_vehicle(
                t_us,
                true,
                &vehicle_heartbeat(true, true, RoverMode::Guided.custom_mode()),
            )?;
            let copter_mode = if row.uav_landed == LandedState::Landing {
                CopterMode::Land
            } else {
                CopterMode::Guided
            };
            self.from_vehicle(
                t_us,
                false,
                &vehicle_heartbeat(false, row.uav_armed, copter_mode.custom_mode()),
            )?;
            self.from_controller(t_us, &encode_controller_heartbeat(ControllerKind::Gcs))?;
        }
        // UGV telemetry: the axle midpoint, its velocity from speed and yaw.
        let (s, c) = row.ugv_yaw_rad.sin_cos();
        let ugv_vel = Enu::new(c * row.ugv_speed_mps, s * row.ugv_speed_mps, 0.0);
        self.from_vehicle(
            t_us,
            true,
            &local_position(
                time_boot_ms,
                Enu::new(row.ugv_x_m, row.ugv_y_m, 0.0),
                ugv_vel,
            ),
        )?;
        self.from_vehicle(
            t_us,
            true,
            &attitude(time_boot_ms, row.ugv_yaw_rad, row.ugv_turn_rate_radps),
        )?;
        // UAV telemetry; its yaw rate is not in the row, so difference the yaw.
        let uav_yaw_rate = match self.last_uav_yaw {
            Some((t0, y0)) if row.t_s > t0 => wrap_pi(row.uav_yaw_rad - y0) / (row.t_s - t0),
            _ => 0.0,
        };
        self.last_uav_yaw = Some((row.t_s, row.uav_yaw_rad));
        self.from_vehicle(
            t_us,
            false,
            &local_position(
                time_boot_ms,
                Enu::new(row.uav_x_m, row.uav_y_m, row.uav_z_m),
                Enu::new(row.uav_vx_mps, row.uav_vy_mps, row.uav_vz_mps),
            ),
        )?;
        self.from_vehicle(
            t_us,
            false,
            &attitude(time_boot_ms, row.uav_yaw_rad, uav_yaw_rate),
        )?;
        self.from_vehicle(t_us, false, &extended_sys_state(row.uav_landed))?;
        // Controller setpoints.
        match encode_ugv_setpoint(
            self.ugv,
            row.cmd_ugv_speed_mps,
            row.cmd_ugv_turn_rate_radps,
            &self.ugv_limits,
        ) {
            Ok(msg) => self.from_controller(t_us, &msg)?,
            Err(e) => self.refused(row.t_s, "UGV", &e.to_string()),
        }
        if row.uav_action == "velocity" {
            match encode_uav_velocity(
                self.uav,
                Enu::new(row.cmd_uav_vx_mps, row.cmd_uav_vy_mps, row.cmd_uav_vz_mps),
                row.cmd_uav_yaw_rate_radps,
                &self.uav_limits,
            ) {
                Ok(msg) => self.from_controller(t_us, &msg)?,
                Err(e) => self.refused(row.t_s, "UAV", &e.to_string()),
            }
        }
        Ok(())
    }

    fn refused(&mut self, t_s: f64, vehicle: &str, why: &str) {
        self.counts.dropped += 1;
        self.first_refusal
            .get_or_insert_with(|| format!("t={t_s:.1}s: {vehicle} setpoint not sent: {why}"));
    }

    /// What the log holds so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts
    }

    /// Flushes the log; returns the traffic counts.
    pub fn finish(self) -> std::io::Result<LinkCounts> {
        self.tlog.finish()?;
        Ok(self.counts)
    }
}

fn vehicle_heartbeat(rover: bool, armed: bool, custom_mode: u32) -> apm::MavMessage {
    let mut base_mode = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base_mode |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode,
        mavtype: if rover {
            apm::MavType::MAV_TYPE_GROUND_ROVER
        } else {
            apm::MavType::MAV_TYPE_QUADROTOR
        },
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode,
        system_status: if armed {
            apm::MavState::MAV_STATE_ACTIVE
        } else {
            apm::MavState::MAV_STATE_STANDBY
        },
        mavlink_version: 3,
    })
}

fn local_position(time_boot_ms: u32, position: Enu, velocity: Enu) -> apm::MavMessage {
    let p = position.to_ned();
    let v = velocity.to_ned();
    apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
        time_boot_ms,
        x: p.north() as f32,
        y: p.east() as f32,
        z: p.down() as f32,
        vx: v.north() as f32,
        vy: v.east() as f32,
        vz: v.down() as f32,
    })
}

fn attitude(time_boot_ms: u32, yaw_enu_rad: f64, yaw_rate_enu_radps: f64) -> apm::MavMessage {
    apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
        time_boot_ms,
        roll: 0.0,
        pitch: 0.0,
        yaw: YawEnu(yaw_enu_rad).to_ned().0 as f32,
        rollspeed: 0.0,
        pitchspeed: 0.0,
        yawspeed: yaw_rate_enu_to_ned(yaw_rate_enu_radps) as f32,
    })
}

fn extended_sys_state(landed: LandedState) -> apm::MavMessage {
    apm::MavMessage::EXTENDED_SYS_STATE(apm::EXTENDED_SYS_STATE_DATA {
        vtol_state: apm::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: match landed {
            LandedState::OnGround => apm::MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            LandedState::Takeoff => apm::MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            LandedState::InAir => apm::MavLandedState::MAV_LANDED_STATE_IN_AIR,
            LandedState::Landing => apm::MavLandedState::MAV_LANDED_STATE_LANDING,
        },
    })
}

/// Flies `mission` in lockstep and writes its run folder into `dir`
/// (created if missing). `on_row` still sees every step (progress bars).
pub fn sim_to_folder(
    mission: &Mission,
    options: &SimOptions,
    dir: &Path,
    on_row: &mut dyn FnMut(&Row),
) -> Result<SimRun, RunLogError> {
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let mission_path = dir.join(MISSION_FILE);
    std::fs::write(&mission_path, &mission.source).map_err(write_err(&mission_path))?;

    let steps_path = dir.join(STEPS_FILE);
    let mut steps = csv::Writer::from_path(&steps_path).map_err(|source| RunLogError::Csv {
        path: steps_path.display().to_string(),
        source,
    })?;
    let tlog_path = dir.join(TLOG_FILE);
    let tlog = TlogWriter::create(&tlog_path).map_err(write_err(&tlog_path))?;
    let mut link = VirtualLink::new(tlog, mission);

    // The row callback cannot fail: keep the first error and report it after.
    let mut csv_error: Option<csv::Error> = None;
    let mut tlog_error: Option<TlogError> = None;
    let mut run = sim::run_lockstep(mission, options, &mut |row: &Row| {
        if csv_error.is_none() {
            if let Err(e) = steps.serialize(row) {
                csv_error = Some(e);
            }
        }
        if tlog_error.is_none() {
            if let Err(e) = link.record(row) {
                tlog_error = Some(e);
            }
        }
        on_row(row);
    })?;
    let csv_fail = |source| RunLogError::Csv {
        path: steps_path.display().to_string(),
        source,
    };
    if let Some(e) = csv_error {
        return Err(csv_fail(e));
    }
    steps.flush().map_err(|e| csv_fail(csv::Error::from(e)))?;
    if let Some(e) = tlog_error {
        return Err(e.into());
    }
    if let Some(refusal) = link.first_refusal.clone() {
        run.summary.events.push(refusal);
    }
    let counts = link.finish().map_err(write_err(&tlog_path))?;
    run.summary.link = Some(counts);

    write_json(&dir.join(SUMMARY_FILE), &run.summary)?;
    write_json(
        &dir.join(ARCS_FILE),
        &ArcsFile::from_run(&run.arcs, &run.obstacles),
    )?;
    crate::plots::render_run_folder(dir)?;
    Ok(run)
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), RunLogError> {
    let text = serde_json::to_string_pretty(value).map_err(|source| RunLogError::Json {
        path: path.display().to_string(),
        source,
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
    let text = std::fs::read_to_string(path).map_err(|source| RunLogError::Read {
        path: path.display().to_string(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| RunLogError::Json {
        path: path.display().to_string(),
        source,
    })
}

/// The numeric figures of a summary, flattened (`link.sent`, `landings` as a
/// count, `worst_landing_offset_m` from the landings), in key order.
pub fn summary_figures(summary: &serde_json::Value) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let Some(obj) = summary.as_object() else {
        return out;
    };
    for (key, value) in obj {
        match value {
            serde_json::Value::Number(n) => {
                if let Some(v) = n.as_f64() {
                    out.push((key.clone(), v));
                }
            }
            serde_json::Value::Bool(b) => out.push((key.clone(), f64::from(u8::from(*b)))),
            serde_json::Value::Array(items) if key == "landings" => {
                out.push(("landings".to_string(), items.len() as f64));
                let offsets: Vec<f64> = items
                    .iter()
                    .filter_map(|l| l.get("offset_m").and_then(|v| v.as_f64()))
                    .collect();
                if let Some(worst) = offsets.iter().copied().reduce(f64::max) {
                    out.push(("worst_landing_offset_m".to_string(), worst));
                }
                let on = items
                    .iter()
                    .filter(|l| l.get("on_platform").and_then(|v| v.as_bool()) == Some(true))
                    .count();
                out.push(("landings_on_platform".to_string(), on as f64));
            }
            serde_json::Value::Object(inner) => {
                for (k, v) in inner {
                    if let Some(x) = v.as_f64() {
                        out.push((format!("{key}.{k}"), x));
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
        Some(other) => other.to_string(),
        None => "?".to_string(),
    };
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
        for e in events.iter().filter_map(|e| e.as_str()) {
            s += &format!("\n  event {e}");
        }
    }
    s
}

fn fmt_figure(v: f64) -> String {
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
    let get = |f: &[(String, f64)], k: &str| f.iter().find(|(n, _)| n == k).map(|(_, v)| *v);
    let mut s = format!("A: {a_name}\nB: {b_name}\n");
    s += &format!("{:<28} {:>14} {:>14} {:>14}", "figure", "A", "B", "B - A");
    for k in keys {
        let (va, vb) = (get(&fa, &k), get(&fb, &k));
        let cell = |v: Option<f64>| v.map(fmt_figure).unwrap_or_else(|| "-".to_string());
        let diff = match (va, vb) {
            (Some(x), Some(y)) => fmt_figure(y - x),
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
        assert_eq!(get("completed"), Some(1.0));
        assert_eq!(get("landings"), Some(2.0));
        assert_eq!(get("worst_landing_offset_m"), Some(0.3));
        assert_eq!(get("landings_on_platform"), Some(1.0));
        assert_eq!(get("link.received"), Some(20.0));
        assert_eq!(get("min_obstacle_clearance_m"), None);
        let table = compare_summaries("a", &v, "b", &v);
        assert!(table.contains("path_error_rms_m"));
    }
}

/// A run folder being written by a flight over MAVLink (`tandem run`, and
/// `tandem sim` over UDP): the mission and the steps as they come, the
/// `.tlog` by the runner itself (see [`FlightFolder::tlog_path`]), then the
/// summary, the arcs and the plots at the end.
pub struct FlightFolder {
    dir: std::path::PathBuf,
    steps: csv::Writer<std::fs::File>,
    csv_error: Option<csv::Error>,
}

impl FlightFolder {
    /// Creates the folder and writes `mission.toml`.
    pub fn create(dir: &Path, mission: &Mission) -> Result<FlightFolder, RunLogError> {
        std::fs::create_dir_all(dir).map_err(write_err(dir))?;
        let mission_path = dir.join(MISSION_FILE);
        std::fs::write(&mission_path, &mission.source).map_err(write_err(&mission_path))?;
        let steps_path = dir.join(STEPS_FILE);
        let steps = csv::Writer::from_path(&steps_path).map_err(|source| RunLogError::Csv {
            path: steps_path.display().to_string(),
            source,
        })?;
        Ok(FlightFolder {
            dir: dir.to_path_buf(),
            steps,
            csv_error: None,
        })
    }

    /// Where the runner writes the telemetry log.
    pub fn tlog_path(&self) -> std::path::PathBuf {
        self.dir.join(TLOG_FILE)
    }

    /// One control step; the first write error is kept for [`FlightFolder::finish`].
    pub fn row(&mut self, row: &Row) {
        if self.csv_error.is_none() {
            if let Err(e) = self.steps.serialize(row) {
                self.csv_error = Some(e);
            }
        }
    }

    /// Writes the summary, the arcs and the plots.
    pub fn finish(mut self, run: &SimRun) -> Result<(), RunLogError> {
        let steps_path = self.dir.join(STEPS_FILE);
        let csv_fail = |source| RunLogError::Csv {
            path: steps_path.display().to_string(),
            source,
        };
        if let Some(e) = self.csv_error.take() {
            return Err(csv_fail(e));
        }
        self.steps
            .flush()
            .map_err(|e| csv_fail(csv::Error::from(e)))?;
        write_json(&self.dir.join(SUMMARY_FILE), &run.summary)?;
        write_json(
            &self.dir.join(ARCS_FILE),
            &ArcsFile::from_run(&run.arcs, &run.obstacles),
        )?;
        crate::plots::render_run_folder(&self.dir)?;
        Ok(())
    }
}
