//! What a run leaves behind, whatever flew it: one [`Row`] per control step
//! (the steps CSV), the avoidance arcs and obstacles for the plots, and the
//! [`StepRecorder`] that accumulates the run summary from the supervisor's
//! step records. Every mode (lockstep, the SITL over UDP, real vehicles)
//! records through this module.
//!
//! In: [`crate::supervisor::StepRecord`]s and events. Out: rows (to a
//! callback: progress, the CSV writer), the [`SimRun`] (summary, arcs,
//! obstacles), and the names and shapes of a run folder's files, which
//! `runlog` writes and `plots` reads. Pure.

use crate::avoid::moving::MoveChoice;
pub use crate::avoid::trace::{trace_arc, ArcTrace, EllipseTrace};
use crate::core::control::LandedState;
use crate::core::frames::Enu;
use crate::executor::{Observation, Stage, Step, UavAction, UavActionKind};
use crate::mission::{Mission, PhaseTag};
use crate::report::summary::RunSummary;
use serde::Deserialize;
use serde::Serialize;

// ---- the run folder's files ---------------------------------------------

pub const MISSION_FILE: &str = "mission.toml";
pub const STEPS_FILE: &str = "steps.csv";
pub const TLOG_FILE: &str = "telemetry.tlog";
pub const SUMMARY_FILE: &str = "summary.json";
pub const ARCS_FILE: &str = "arcs.json";
pub const PLOTS_DIR: &str = "plots";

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

/// One CSV row: one control step.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub t_s: f64,
    pub phase_index: usize,
    pub phase: PhaseTag,
    pub stage: Stage,
    pub ugv_x_m: f64,
    pub ugv_y_m: f64,
    pub ugv_yaw_rad: f64,
    pub ugv_speed_mps: f64,
    pub ugv_turn_rate_radps: f64,
    pub h1_x_m: f64,
    pub h1_y_m: f64,
    pub uav_x_m: f64,
    pub uav_y_m: f64,
    pub uav_z_m: f64,
    pub uav_yaw_rad: f64,
    pub uav_vx_mps: f64,
    pub uav_vy_mps: f64,
    pub uav_vz_mps: f64,
    pub uav_armed: bool,
    pub uav_landed: LandedState,
    pub cmd_ugv_speed_mps: f64,
    pub cmd_ugv_turn_rate_radps: f64,
    pub cmd_uav_vx_mps: f64,
    pub cmd_uav_vy_mps: f64,
    pub cmd_uav_vz_mps: f64,
    pub cmd_uav_yaw_rate_radps: f64,
    /// The trajectory target's position (mission ENU), when the UAV gets one.
    pub cmd_uav_x_m: Option<f64>,
    pub cmd_uav_y_m: Option<f64>,
    pub cmd_uav_z_m: Option<f64>,
    pub uav_action: UavActionKind,
    pub xf_m: f64,
    pub yf_m: f64,
    pub rho_m: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub xf_d_m: f64,
    pub yf_d_m: f64,
    pub rho_d_m: f64,
    pub alpha_d_rad: f64,
    pub beta_d_rad: f64,
    pub x_err_m: f64,
    pub y_err_m: f64,
    pub rho_err_m: f64,
    pub alpha_err_rad: f64,
    pub beta_err_rad: f64,
    pub vd_mps: f64,
    pub ve_mps: f64,
    pub path_error_m: f64,
    pub uav_error_m: f64,
    pub on_arc: bool,
    /// The estimated offset of the UAV's position source from the UGV's
    /// (ENU, m; [`crate::core::relative`]), its horizontal σ, and how long ago the
    /// landing target was seen (s; empty: never).
    pub offset_east_m: f64,
    pub offset_north_m: f64,
    pub offset_up_m: f64,
    pub offset_sigma_h_m: f64,
    pub target_age_s: Option<f64>,
    /// The true offset (simulation only: the simulated receivers' errors,
    /// UAV minus UGV; empty on real vehicles).
    pub true_offset_east_m: Option<f64>,
    pub true_offset_north_m: Option<f64>,
    pub true_offset_up_m: Option<f64>,
    /// The planner against time's choice (moving obstacles) and its cap on
    /// Vd (m/s; empty: no cap).
    pub moving: MoveChoice,
    pub speed_limit_mps: Option<f64>,
    /// The virtual robot's closest point on the mission path, as arc length (m).
    pub progress_m: f64,
}

/// The CSV header, in [`Row`]'s field order (a test keeps the two the
/// same): written before the flight, so an unwritable file fails the start.
pub const CSV_COLUMNS: &[&str] = &[
    "t_s",
    "phase_index",
    "phase",
    "stage",
    "ugv_x_m",
    "ugv_y_m",
    "ugv_yaw_rad",
    "ugv_speed_mps",
    "ugv_turn_rate_radps",
    "h1_x_m",
    "h1_y_m",
    "uav_x_m",
    "uav_y_m",
    "uav_z_m",
    "uav_yaw_rad",
    "uav_vx_mps",
    "uav_vy_mps",
    "uav_vz_mps",
    "uav_armed",
    "uav_landed",
    "cmd_ugv_speed_mps",
    "cmd_ugv_turn_rate_radps",
    "cmd_uav_vx_mps",
    "cmd_uav_vy_mps",
    "cmd_uav_vz_mps",
    "cmd_uav_yaw_rate_radps",
    "cmd_uav_x_m",
    "cmd_uav_y_m",
    "cmd_uav_z_m",
    "uav_action",
    "xf_m",
    "yf_m",
    "rho_m",
    "alpha_rad",
    "beta_rad",
    "xf_d_m",
    "yf_d_m",
    "rho_d_m",
    "alpha_d_rad",
    "beta_d_rad",
    "x_err_m",
    "y_err_m",
    "rho_err_m",
    "alpha_err_rad",
    "beta_err_rad",
    "vd_mps",
    "ve_mps",
    "path_error_m",
    "uav_error_m",
    "on_arc",
    "offset_east_m",
    "offset_north_m",
    "offset_up_m",
    "offset_sigma_h_m",
    "target_age_s",
    "true_offset_east_m",
    "true_offset_north_m",
    "true_offset_up_m",
    "moving",
    "speed_limit_mps",
    "progress_m",
];

impl Row {
    pub fn new(obs: &Observation, step: &Step, a_m: f64) -> Row {
        let h1 = obs.ugv.control_point(a_m);
        let (cmd_v, cmd_yaw) = match step.uav {
            UavAction::Velocity(c) => (c.velocity, c.yaw_rate_radps),
            UavAction::Trajectory(t) => (t.velocity_enu(), t.yaw_rate_radps),
            _ => (Enu::default(), 0.0),
        };
        let action = step.uav.kind();
        let target = match step.uav {
            UavAction::Trajectory(t) => Some(t.position),
            _ => None,
        };
        let v = &step.vars;
        let u = &obs.uav.state;
        Row {
            t_s: obs.t_s,
            phase_index: step.phase_index,
            phase: step.phase,
            stage: step.stage,
            ugv_x_m: obs.ugv.position.east(),
            ugv_y_m: obs.ugv.position.north(),
            ugv_yaw_rad: obs.ugv.yaw_rad,
            ugv_speed_mps: obs.ugv.speed_mps,
            ugv_turn_rate_radps: obs.ugv.turn_rate_radps,
            h1_x_m: h1.east(),
            h1_y_m: h1.north(),
            uav_x_m: u.position.east(),
            uav_y_m: u.position.north(),
            uav_z_m: u.position.up(),
            uav_yaw_rad: u.yaw_rad,
            uav_vx_mps: u.velocity.east(),
            uav_vy_mps: u.velocity.north(),
            uav_vz_mps: u.velocity.up(),
            uav_armed: obs.uav.armed,
            uav_landed: obs.uav.landed,
            cmd_ugv_speed_mps: step.ugv.speed_mps,
            cmd_ugv_turn_rate_radps: step.ugv.turn_rate_radps,
            cmd_uav_vx_mps: cmd_v.east(),
            cmd_uav_vy_mps: cmd_v.north(),
            cmd_uav_vz_mps: cmd_v.up(),
            cmd_uav_yaw_rate_radps: cmd_yaw,
            cmd_uav_x_m: target.map(|p| p[0]),
            cmd_uav_y_m: target.map(|p| p[1]),
            cmd_uav_z_m: target.map(|p| p[2]),
            uav_action: action,
            xf_m: v.q[0],
            yf_m: v.q[1],
            rho_m: v.q[3],
            alpha_rad: v.q[4],
            beta_rad: v.q[5],
            xf_d_m: v.qd[0],
            yf_d_m: v.qd[1],
            rho_d_m: v.qd[3],
            alpha_d_rad: v.qd[4],
            beta_d_rad: v.qd[5],
            x_err_m: v.q_err[0],
            y_err_m: v.q_err[1],
            rho_err_m: v.q_err[3],
            alpha_err_rad: v.q_err[4],
            beta_err_rad: v.q_err[5],
            vd_mps: v.vd_mps,
            ve_mps: v.ve_mps,
            path_error_m: step.path_error_m,
            uav_error_m: v.uav_error_m,
            on_arc: step.on_arc,
            offset_east_m: obs.offset.offset_m.east(),
            offset_north_m: obs.offset.offset_m.north(),
            offset_up_m: obs.offset.offset_m.up(),
            offset_sigma_h_m: obs.offset.sigma_h_m,
            target_age_s: obs.offset.target_age_s,
            true_offset_east_m: None,
            true_offset_north_m: None,
            true_offset_up_m: None,
            moving: step.moving,
            speed_limit_mps: step
                .speed_limit_mps
                .is_finite()
                .then_some(step.speed_limit_mps),
            progress_m: step.progress_m,
        }
    }
}

/// An obstacle of the run: where it is (a moving one: where it starts, and
/// its trail) and its avoidance radius.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ObstacleTrace {
    pub centre_m: [f64; 2],
    pub radius_m: f64,
    pub r_avd_m: f64,
    /// A moving obstacle's centre over the run, `[t_s, x_m, y_m]` in mission
    /// time from 0 to the run's end (the world's truth: the simulated world
    /// moves it on the same track); empty for a static one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trail: Vec<[f64; 3]>,
}

impl ObstacleTrace {
    /// Its centre at mission time `t_s`, from its trail (linear between
    /// samples, held before the first and after the last); a static one's
    /// centre. `None` for a non-finite time.
    pub fn centre_at(&self, t_s: f64) -> Option<[f64; 2]> {
        if !t_s.is_finite() {
            return None;
        }
        let (Some(first), Some(last)) = (self.trail.first(), self.trail.last()) else {
            return Some(self.centre_m);
        };
        if t_s <= first[0] {
            return Some([first[1], first[2]]);
        }
        if t_s >= last[0] {
            return Some([last[1], last[2]]);
        }
        let i = self.trail.partition_point(|p| p[0] <= t_s).max(1);
        let (a, b) = (self.trail[i - 1], self.trail[i]);
        let span = b[0] - a[0];
        let u = if span > 0.0 { (t_s - a[0]) / span } else { 0.0 };
        Some([a[1] + u * (b[1] - a[1]), a[2] + u * (b[2] - a[2])])
    }

    /// Whether it moves during the run.
    pub fn moves(&self) -> bool {
        !self.trail.is_empty()
    }
}

/// Everything a lockstep run leaves besides its rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimRun {
    pub summary: RunSummary,
    pub arcs: Vec<ArcTrace>,
    pub obstacles: Vec<ObstacleTrace>,
}

/// A trail's sample period, s (a walking person moves a dozen cm in it).
pub const TRAIL_STEP_S: f64 = 0.1;
/// A trail holds at most this many samples (a long run is sampled coarser).
pub const MAX_TRAIL_SAMPLES: usize = 5_000;

/// The world's obstacles, for plots: a moving one with its trail over
/// mission time [0, `end_s`] in a run seeded `seed` (its walk and start
/// jitter are the seed's).
pub fn obstacle_traces(mission: &Mission, seed: u64, end_s: f64) -> Vec<ObstacleTrace> {
    mission
        .world
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| ObstacleTrace {
            centre_m: [o.x_m, o.y_m],
            radius_m: o.radius_m,
            r_avd_m: o.r_avd_m.unwrap_or(mission.avoidance.r_avd_m),
            trail: trail(o, seed, i, end_s),
        })
        .collect()
}

fn trail(o: &crate::mission::Obstacle, seed: u64, index: usize, end_s: f64) -> Vec<[f64; 3]> {
    if o.motion.is_static() || !end_s.is_finite() {
        return Vec::new();
    }
    // A motion the mission validated always builds; none drawn otherwise.
    let Ok(track) = crate::mission::world::obstacle_track([o.x_m, o.y_m], &o.motion, seed, index)
    else {
        return Vec::new();
    };
    let end_s = end_s.max(0.0);
    let step_s = TRAIL_STEP_S.max(end_s / MAX_TRAIL_SAMPLES as f64);
    let n = (end_s / step_s).ceil() as usize;
    (0..=n)
        .map(|k| {
            let t_s = (k as f64 * step_s).min(end_s);
            let c = track.centre_at(t_s);
            [t_s, c.x, c.y]
        })
        .collect()
}

/// Accumulates a run from the supervisor's step records and events.
#[derive(Debug, Clone)]
pub struct StepRecorder {
    recorder: crate::report::summary::Recorder,
    arcs: Vec<ArcTrace>,
    corridor_m: f64,
    platform_radius_m: f64,
    control_point_m: f64,
}

impl StepRecorder {
    pub fn new(mission: &Mission) -> StepRecorder {
        StepRecorder {
            recorder: crate::report::summary::Recorder::new(),
            arcs: Vec::new(),
            corridor_m: mission.controller.corridor_m,
            platform_radius_m: mission.world.platform.radius_m,
            control_point_m: mission.ugv.control_point_m,
        }
    }

    /// One control step; `on_row` sees its CSV row.
    pub fn step(&mut self, rec: &crate::supervisor::StepRecord, on_row: &mut dyn FnMut(&Row)) {
        self.recorder.record(
            &rec.obs,
            &rec.step,
            self.corridor_m,
            rec.platform_centre_m,
            self.platform_radius_m,
        );
        on_row(&Row::new(&rec.obs, &rec.step, self.control_point_m));
        if let Some(arc) = &rec.new_arc {
            self.arcs.push(arc.clone());
        }
    }

    /// Mission time of the last step recorded.
    pub fn last_t_s(&self) -> f64 {
        self.recorder.last_t_s()
    }

    /// An event: kept in the summary unless it is start-up progress or a
    /// vehicle's routine words (those go to the log).
    pub fn event(&mut self, event: &crate::supervisor::events::Event) {
        use crate::link::codec::Severity;
        use crate::supervisor::events::EventKind;
        let keep = match &event.kind {
            EventKind::StartupWaiting { .. } => false,
            EventKind::VehicleSaid { severity, .. } => *severity <= Severity::Warning,
            _ => true,
        };
        if keep {
            self.recorder.event(event.clone());
        }
    }

    /// UGV-body to obstacle-body clearance seen (m).
    pub fn clearance(&mut self, clearance_m: f64) {
        self.recorder.record_clearance(clearance_m);
    }

    pub fn finish(
        self,
        mission: &Mission,
        outcome: crate::executor::outcome::Outcome,
        seed: Option<u64>,
        link: Option<crate::report::summary::LinkCounts>,
    ) -> SimRun {
        let summary = self.recorder.finish(&mission.name, outcome, seed, link);
        let obstacles = obstacle_traces(
            mission,
            seed.unwrap_or(mission.sim.seed),
            summary.duration_s,
        );
        SimRun {
            summary,
            arcs: self.arcs,
            obstacles,
        }
    }
}
