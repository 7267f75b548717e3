//! The mission's phases: take off, navigate, land (UGV stopped or moving),
//! ride, hold — the logic that turns a mission and an observation into the
//! controller's goal and each vehicle's action.
//!
//! In, each control period: the mission time and what the vehicles report
//! (poses, the UAV's armed and landed state). Out: the UGV command, the UAV
//! action (arm, take off, a velocity setpoint, disarm, or nothing), the
//! formation variables, and whether the mission has ended. Pure: the same
//! [`Executor`] drives the in-process simulation and real vehicles.
//!
//! Landing: align with the phase's landing formation until the UAV is within
//! `landing_tolerance_m` of it for `landing_settle_s`, then an aligned
//! descent over the platform centre (horizontal offset held, rotating with
//! the UGV), touchdown when the UAV reports it is on the ground, then disarm.
//! A descent that drifts off the platform near touchdown climbs back and
//! aligns again (a missed approach) instead of landing beside the UGV.
pub mod identify;
pub mod outcome;

use crate::avoid::moving::{self, MoveChoice, MovingObstacle, Route, ROUTE_STEP_M};
use crate::avoid::planner::{self, Planner};
use crate::avoid::tracking::{Report, TrackParams, Tracker};
use crate::core::control::{
    self, ControlParams, ControlVars, Controller, LandedState, PathRef, ShapeGoal, StepInput,
    UavCommand, UavOutput, UavState, UavTrajectory, UgvCommand, UgvState,
};
use crate::core::frames::Enu;
use crate::core::path::{PathTracker, DEFAULT_HALF_WINDOW_M};
pub use crate::executor::outcome::{FailReason, Outcome, StopReason};
use crate::mission::{self, Mission, PhaseKind, PhaseTag, UgvMotion, Until};
use nalgebra::Vector2;

/// What the UAV reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavReport {
    pub state: UavState,
    pub armed: bool,
    pub landed: LandedState,
}

/// One observation of both vehicles, in the mission ENU frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Mission time (s): the simulation clock or the vehicles' timestamps.
    pub t_s: f64,
    pub ugv: UgvState,
    pub uav: UavReport,
    /// Obstacles the UGV's sensor reports this step.
    pub obstacles_seen: Vec<SeenObstacle>,
    /// How well the UAV's position relative to the UGV is known.
    pub offset: OffsetSense,
}

/// How well the offset between the two position sources is known
/// ([`crate::core::relative`]); the default is certain (motion capture, RTK).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OffsetSense {
    /// The estimated offset, UAV source minus UGV source (ENU, m).
    pub offset_m: Enu,
    /// Horizontal σ of the estimate (m).
    pub sigma_h_m: f64,
    /// Time since the landing target was last seen (s); `None`: never.
    pub target_age_s: Option<f64>,
}

/// An obstacle the UGV's sensor reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenObstacle {
    /// Centre in the mission frame.
    pub centre_m: Vector2<f64>,
    /// Mission time at which the sensor took it (s).
    pub t_s: f64,
    /// Its own avoidance radius when the sensor (or the world) tells it;
    /// `None` takes the mission's default `avoidance.r_avd_m`.
    pub r_avd_m: Option<f64>,
    /// The sensor measures the object's centre, so its motion means
    /// something; false for a ring of range sectors (OBSTACLE_DISTANCE),
    /// whose centre is guessed from the nearest return and shifts as the
    /// rover passes.
    pub may_move: bool,
    /// How far the UGV's turning may have swung its placement (m): motion
    /// within it is not told from the pose's skew.
    pub swing_m: f64,
}

/// What the UAV should do this step (its kind is what rows record:
/// [`UavActionKind`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UavAction {
    /// Nothing: no setpoint (taking off, landed, carried).
    None,
    Arm,
    TakeOff {
        altitude_m: f64,
    },
    Velocity(UavCommand),
    /// Position + velocity + acceleration targets (`uav.command = "trajectory"`).
    Trajectory(UavTrajectory),
    Disarm,
}

/// The kind of a [`UavAction`], for rows and plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UavActionKind {
    None,
    Arm,
    #[serde(rename = "takeoff")]
    TakeOff,
    Velocity,
    Trajectory,
    Disarm,
}

impl UavAction {
    pub fn kind(&self) -> UavActionKind {
        match self {
            UavAction::None => UavActionKind::None,
            UavAction::Arm => UavActionKind::Arm,
            UavAction::TakeOff { .. } => UavActionKind::TakeOff,
            UavAction::Velocity(_) => UavActionKind::Velocity,
            UavAction::Trajectory(_) => UavActionKind::Trajectory,
            UavAction::Disarm => UavActionKind::Disarm,
        }
    }

    /// True for a setpoint that steers the flying UAV.
    pub fn steers(&self) -> bool {
        matches!(self, UavAction::Velocity(_) | UavAction::Trajectory(_))
    }
}

/// One step's decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub ugv: UgvCommand,
    pub uav: UavAction,
    pub vars: ControlVars,
    pub phase_index: usize,
    pub phase: PhaseTag,
    pub stage: Stage,
    /// |h2 − desired h2| counted for the run summary (navigate phases, flying,
    /// not within [`SETTLE_AFTER_TAKEOFF_S`] of a take-off).
    pub uav_formation_error_m: Option<f64>,
    /// Distance from the virtual robot to the path being followed.
    pub path_error_m: f64,
    /// True when following an avoidance arc instead of the mission path.
    pub on_arc: bool,
    /// True on the step the UAV's contact with the platform is seen (it
    /// stopped descending at the platform's height): the touchdown.
    pub contact: bool,
    pub outcome: Option<Outcome>,
    /// What the planner against time chose (moving obstacles).
    pub moving: MoveChoice,
    /// The cap it put on Vd (m/s; `INFINITY`: none).
    pub speed_limit_mps: f64,
    /// Arc length of the virtual robot's closest point on the mission path
    /// (m): the formation's progress, for the space-time plot.
    pub progress_m: f64,
}

/// Where the executor is within the current phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    Arming,
    TakingOff,
    Flying,
    Aligning,
    Descending,
    /// Holding at `relative.safe_height_m` over the platform for the landing
    /// target: the offset is too uncertain to descend further.
    Searching,
    /// On the platform, waiting for the autopilot's land detector.
    TouchingDown,
    Disarming,
    Landed,
    Done,
}

/// Take-offs are excluded from the UAV formation error for this long (DESIGN.md 7).
pub const SETTLE_AFTER_TAKEOFF_S: f64 = 5.0;
/// A descent whose horizontal offset exceeds this fraction of the platform
/// radius within [`MISSED_APPROACH_HEIGHT_M`] of the platform climbs back.
pub const MISSED_APPROACH_RADIUS_FRACTION: f64 = 0.6;
pub const MISSED_APPROACH_HEIGHT_M: f64 = 0.15;
/// The descending UAV has touched the platform when it is within this of the
/// platform's height (m, allows for GPS/baro height noise and landing gear)...
pub const CONTACT_HEIGHT_M: f64 = 0.12;
/// ... and moves up or down slower than this (m/s) ...
pub const CONTACT_SPEED_MPS: f64 = 0.08;
/// ... for this long (s).
pub const CONTACT_SETTLE_S: f64 = 0.2;
/// Above this (m) after a contact, the UAV has left the platform again.
pub const CONTACT_LOST_HEIGHT_M: f64 = 0.3;
/// The landing tolerance grows by its own size every this many seconds of
/// alignment (s)...
pub const ALIGN_WIDEN_S: f64 = 10.0;
/// ... up to this fraction of the platform radius.
pub const ALIGN_TOLERANCE_MAX_RADIUS_FRACTION: f64 = 0.4;
/// The descent pauses while the UAV moves over the ground faster than this
/// relative to the platform (m/s): it has not matched the UGV's motion.
pub const DESCENT_MATCH_SPEED_MPS: f64 = 0.3;
/// The landing-target guard acts this long of descent before the safe
/// height (s).
pub const GUARD_LOOKAHEAD_S: f64 = 1.0;
/// Holding for the landing target, the height above the platform returns
/// to `relative.safe_height_m` at this rate (1/s).
pub const SEARCH_HEIGHT_GAIN_PER_S: f64 = 1.0;
/// The descent pauses while the (filtered) horizontal offset from the
/// platform centre exceeds this many landing tolerances.
pub const DESCENT_PAUSE_TOLERANCE_FACTOR: f64 = 1.5;
/// Time constant of the landing-alignment error filter (s).
pub const ALIGN_FILTER_S: f64 = 0.5;
/// A moving landing waits at most this long for a gentle stretch of path (s).
pub const STRAIGHT_WAIT_S: f64 = 30.0;
const MIN_LOOKAHEAD_M: f64 = 0.5;
const LOOKAHEAD_STEP_M: f64 = 0.05;
/// The path ahead of a moving landing is looked at in at most this many
/// points (at [`LOOKAHEAD_STEP_M`]: 500 m, a descent of over 1000 s at
/// 0.5 m/s); a longer lookahead is sampled more coarsely, so that a
/// descent speed of 1e-300 m/s cannot make the check endless.
const MAX_LOOKAHEAD_SAMPLES: f64 = 10_000.0;
/// A take-off or landing that does not progress for this long fails the mission.
pub const STAGE_TIMEOUT_S: f64 = 30.0;

/// Converts the mission's controller section into the controller's parameters.
pub fn control_params(m: &Mission) -> ControlParams {
    let c = &m.controller;
    let mut p = ControlParams::thesis(c.vmax_mps);
    p.control_point_m = m.ugv.control_point_m;
    p.l1 = c.l1;
    p.l2 = c.l2;
    p.l3 = c.l3;
    p.l4 = c.l4;
    p.ld = c.ld;
    p.model_k = m.uav.model_k;
    p.speed_reduction = c.speed_reduction;
    p.speed_reduction_threshold_radps = c.speed_reduction_threshold_radps;
    p.lc = c.lc;
    p.corridor_m = c.corridor_m;
    p.priority = match c.priority {
        mission::Priority::None => control::Priority::None,
        mission::Priority::Shape => control::Priority::Shape,
        mission::Priority::Position => control::Priority::Position,
    };
    p.singularity = match c.singularity {
        mission::Singularity::Thesis => control::Singularity::Thesis,
        mission::Singularity::Cartesian => control::Singularity::Cartesian,
    };
    p.singular_band_rad = c.singular_band_rad;
    p.cartesian_gains = c.cartesian_gains;
    p.cartesian_l2 = c.cartesian_l2;
    p.limits = control::Limits {
        ugv_max_speed_mps: m.ugv.max_speed_mps,
        ugv_max_turn_rate_radps: m.ugv.max_turn_rate_radps,
        uav_max_speed_mps: m.uav.max_speed_mps,
        uav_max_climb_mps: m.uav.max_climb_mps,
        uav_max_yaw_rate_radps: m.uav.max_yaw_rate_radps,
        uav_max_accel_mps2: m.uav.max_accel_mps2,
    };
    p.uav_command = m.uav.command;
    p.trajectory_lead_s = m.uav.trajectory_lead_s;
    p.lag_correction_per_s = m.uav.lag_correction_per_s;
    p
}

/// The mission executor.
#[derive(Debug, Clone)]
pub struct Executor {
    mission: Mission,
    controller: Controller,
    tracker: PathTracker,
    /// Obstacles the chapter-3 planner goes round: static tracks (they stay
    /// known once seen), the mission's map, and a sidestep circle.
    known: Vec<planner::Obstacle>,
    planner: Option<Planner>,
    /// The perception source's reports as tracks (moving or not).
    obstacle_tracks: Tracker,
    /// The sidestep circle in force, if any.
    sidestep: Option<SidestepState>,
    /// Since when the planner against time has held the formation waiting.
    waiting_since_t_s: Option<f64>,
    /// The last choice of the planner against time (logged when it changes).
    last_move_choice: MoveChoice,
    /// Mission time since which the UGV has been held by an avoidance stop.
    stopped_since_t_s: Option<f64>,
    last_mission_closest: Option<crate::core::path::Closest>,
    /// The phase under way and its own state; `None` before the first step.
    phase: Option<PhaseRun>,
    last_takeoff_t_s: Option<f64>,
    last_t_s: Option<f64>,
    outcome: Option<Outcome>,
    current_arc: Option<u64>,
    /// The robot's closest point on the arc followed (its arc length, m).
    arc_closest_m: Option<f64>,
    /// Contact seen this step (reported once in the step).
    contact_seen: bool,
}

/// The phase under way: where it started, and the state only it has (its
/// timers and stage), dropped when it ends.
#[derive(Debug, Clone)]
struct PhaseRun {
    index: usize,
    start_t_s: f64,
    start_progress_m: f64,
    own: PhaseState,
}

#[derive(Debug, Clone)]
enum PhaseState {
    TakeOff(TakeOffState),
    /// Navigate and hold: the UAV flies the formation.
    Flying,
    Land(LandState),
    /// The UAV rides on the UGV.
    Ride,
}

#[derive(Debug, Clone)]
struct TakeOffState {
    /// Arming or TakingOff.
    stage: Stage,
    stage_start_t_s: f64,
}

#[derive(Debug, Clone)]
struct LandState {
    /// Aligning, Descending, TouchingDown or Disarming.
    stage: Stage,
    /// The landing's start (its timeout and the widening tolerance count from here).
    start_t_s: f64,
    aligned_since_t_s: Option<f64>,
    /// The low-passed distance to the landing formation while aligning.
    align_error_m: Option<f64>,
    /// Since when the descending UAV has rested at the platform's height.
    resting_since_t_s: Option<f64>,
    /// Since when the UAV has held for the landing target.
    searching_since_t_s: Option<f64>,
    /// The low-passed horizontal offset from the platform centre while
    /// descending.
    descent_offset_m: Option<f64>,
    /// The descent passed `relative.safe_height_m` with the offset certain:
    /// below it the marker may leave the camera's view (too close), and the
    /// estimate it left carries the touchdown.
    committed: bool,
}

/// A sidestep circle handed to the chapter-3 planner.
#[derive(Debug, Clone, Copy)]
struct SidestepState {
    obstacle_id: u32,
    since_t_s: f64,
    /// The planner took an arc round it.
    committed: bool,
}

/// What a landing step asks of the executor besides its goal and action.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LandNext {
    Stay,
    /// Landed and disarmed: the next phase.
    Done,
    Abort,
}

impl Executor {
    pub fn new(mission: Mission) -> Executor {
        let controller = Controller::new(control_params(&mission));
        let planner = mission.avoidance.enabled.then(|| {
            Planner::new(planner::AvoidanceParams {
                r_det_m: mission.avoidance.r_det_m,
                default_r_avd_m: mission.avoidance.r_avd_m,
                cluster: mission.avoidance.cluster,
            })
        });
        let mut known = Vec::new();
        for (i, o) in mission.avoidance.known_obstacles.iter().enumerate() {
            known.push(planner::Obstacle {
                centre_m: Vector2::new(o.x_m, o.y_m),
                r_avd_m: o.r_avd_m.unwrap_or(mission.avoidance.r_avd_m),
                id: KNOWN_ID_BASE + i as u32,
            });
        }
        Executor {
            controller,
            tracker: PathTracker::new(DEFAULT_HALF_WINDOW_M),
            known,
            planner,
            obstacle_tracks: Tracker::new(TrackParams::default()),
            sidestep: None,
            waiting_since_t_s: None,
            last_move_choice: MoveChoice::Clear,
            stopped_since_t_s: None,
            last_mission_closest: None,
            phase: None,
            last_takeoff_t_s: None,
            last_t_s: None,
            outcome: None,
            current_arc: None,
            arc_closest_m: None,
            contact_seen: false,
            mission,
        }
    }

    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    pub fn outcome(&self) -> Option<&Outcome> {
        self.outcome.as_ref()
    }

    /// Obstacles known to the planner so far.
    pub fn known_obstacles(&self) -> &[planner::Obstacle] {
        &self.known
    }

    /// The platform centre (world) for a UGV pose.
    pub fn platform_centre(&self, ugv: &UgvState) -> Vector2<f64> {
        platform_centre(&self.mission, ugv)
    }

    /// Ends the mission from outside (a failsafe, an interrupt).
    pub fn abort(&mut self, outcome: Outcome) {
        self.outcome = Some(outcome);
    }

    /// Where the executor is within the current phase.
    pub fn stage(&self) -> Stage {
        if self.outcome.is_some() {
            return Stage::Done;
        }
        match self.phase.as_ref().map(|p| &p.own) {
            None => Stage::Done,
            Some(PhaseState::TakeOff(t)) => t.stage,
            Some(PhaseState::Flying) => Stage::Flying,
            Some(PhaseState::Land(l)) => l.stage,
            Some(PhaseState::Ride) => Stage::Landed,
        }
    }

    fn phase_index(&self) -> usize {
        self.phase.as_ref().map_or(0, |p| p.index)
    }

    /// One control period.
    pub fn step(&mut self, obs: &Observation) -> Step {
        let dt = match self.last_t_s {
            Some(t) => (obs.t_s - t).max(0.0),
            None => self.mission.controller.period_s,
        };
        self.last_t_s = Some(obs.t_s);
        if self.phase.is_none() && self.outcome.is_none() {
            // A UAV that starts in the air is still forming up: its first
            // seconds count like those after a take-off.
            if obs.uav.landed == LandedState::InAir {
                self.last_takeoff_t_s = Some(obs.t_s);
            }
            self.enter_phase(0, obs);
        }

        let a = self.mission.ugv.control_point_m;
        let h1 = obs.ugv.control_point(a);
        // Obstacles: accumulate detections, then ask the planner what to follow.
        self.remember_obstacles(obs.t_s, h1.xy(), &obs.obstacles_seen);
        let (guidance, mission_closest) = self.guidance(h1);
        let (path_ref, on_arc, stop_hold) = self.path_reference(guidance, h1, mission_closest);
        match (&stop_hold, self.stopped_since_t_s) {
            (Some(reason), None) => {
                tracing::warn!("avoidance: {reason}");
                self.stopped_since_t_s = Some(obs.t_s);
            }
            (Some(reason), Some(since)) => {
                // Once the UGV has come to rest, the mission ends stopped, short of its goal.
                let at_rest = obs.ugv.speed_mps.abs() < STOPPED_SPEED_MPS;
                if obs.t_s - since > STOP_SETTLE_S && at_rest && self.outcome.is_none() {
                    self.abort(Outcome::Stopped(StopReason::NoSafeWay {
                        cause: reason.clone(),
                    }));
                }
            }
            (None, _) => self.stopped_since_t_s = None,
        }

        let mut uav_action = UavAction::None;
        let mut shape = ShapeGoal::None;
        let mut ugv_moving = false;
        let mut counts_formation = false;

        if self.outcome.is_none() {
            let kind = self.mission.phases[self.phase_index()].kind.clone();
            let phase_t = obs.t_s - self.phase.as_ref().map_or(obs.t_s, |p| p.start_t_s);
            match kind {
                PhaseKind::TakeOff { ugv, .. } => {
                    ugv_moving = ugv == UgvMotion::Moving;
                    uav_action = self.take_off(obs);
                }
                PhaseKind::Navigate { formation, until } => {
                    ugv_moving = true;
                    shape = self.formation_goal(&formation, &obs.ugv);
                    counts_formation = self
                        .last_takeoff_t_s
                        .is_none_or(|t| obs.t_s - t >= SETTLE_AFTER_TAKEOFF_S);
                    if self.until_reached(until, phase_t, &mission_closest) {
                        self.next_phase(obs);
                    }
                }
                PhaseKind::Land { ugv, formation } => {
                    ugv_moving = ugv == UgvMotion::Moving;
                    let (goal, action, next) = self.land(obs, &formation, h1, dt);
                    shape = goal;
                    uav_action = action;
                    if next == LandNext::Done {
                        self.controller.reset_uav();
                        self.next_phase(obs);
                    }
                }
                PhaseKind::Ride { until } => {
                    ugv_moving = true;
                    if self.until_reached(until, phase_t, &mission_closest) {
                        self.next_phase(obs);
                    }
                }
                PhaseKind::Hold { until } => {
                    if obs.uav.landed == LandedState::InAir {
                        shape = self.hold_goal(obs);
                    }
                    if self.until_reached(until, phase_t, &mission_closest) {
                        self.next_phase(obs);
                    }
                }
            }
        }
        if stop_hold.is_some() {
            ugv_moving = false;
        }
        // Moving obstacles: when to be where on the path being followed.
        let decision = if ugv_moving && self.outcome.is_none() {
            self.plan_against_time(obs, mission_closest)
        } else {
            None
        };
        let speed_limit_mps = decision.map_or(f64::INFINITY, |d| d.speed_limit_mps);
        let move_choice = decision.map_or(MoveChoice::Clear, |d| d.choice);
        self.note_waiting(obs, decision.as_ref());

        let uav_flying = obs.uav.armed && obs.uav.landed == LandedState::InAir;
        let input = StepInput {
            ugv: obs.ugv,
            uav: uav_flying.then_some(obs.uav.state),
            path: path_ref,
            shape: if uav_flying { shape } else { ShapeGoal::None },
            ugv_moving,
            speed_limit_mps,
        };
        let out = self.controller.step(dt, &input);
        if uav_action == UavAction::None {
            match out.uav {
                Some(UavOutput::Velocity(cmd)) => uav_action = UavAction::Velocity(cmd),
                Some(UavOutput::Trajectory(t)) => uav_action = UavAction::Trajectory(t),
                None => {}
            }
        }
        let ugv_cmd = if self.outcome.is_some() {
            UgvCommand::default()
        } else {
            out.ugv
        };
        if self.outcome.is_some() && uav_flying {
            // Mission over with the UAV in the air: hover, never drift.
            uav_action = UavAction::Velocity(UavCommand {
                velocity: crate::core::frames::Enu::default(),
                yaw_rate_radps: 0.0,
            });
        }

        Step {
            ugv: ugv_cmd,
            uav: uav_action,
            vars: out.vars,
            phase_index: self.phase_index(),
            phase: self.mission.phases[self.phase_index()].kind.tag(),
            stage: self.stage(),
            uav_formation_error_m: (counts_formation && uav_flying).then_some(out.vars.uav_error_m),
            path_error_m: path_ref.distance_m,
            on_arc,
            contact: std::mem::take(&mut self.contact_seen),
            outcome: self.outcome.clone(),
            moving: move_choice,
            speed_limit_mps,
            progress_m: mission_closest.arc_m,
        }
    }

    /// Tracks the reports; a track that stands is a circle for the chapter-3
    /// planner (its first report's centre, as the thesis keeps the first
    /// detection; it stays known once seen), one that moves is the planner
    /// against time's and leaves the planner's circles.
    fn remember_obstacles(&mut self, now_s: f64, robot: Vector2<f64>, seen: &[SeenObstacle]) {
        let reports: Vec<Report> = seen
            .iter()
            .map(|o| Report {
                centre_m: o.centre_m,
                r_avd_m: o.r_avd_m,
                t_s: o.t_s,
                may_move: o.may_move,
                swing_m: o.swing_m,
            })
            .collect();
        self.obstacle_tracks.update(now_s, &reports);
        let default_r_avd_m = self.mission.avoidance.r_avd_m;
        for track in self.obstacle_tracks.tracks() {
            let index = self.known.iter().position(|k| k.id == track.id);
            match (track.moving, index) {
                (true, Some(_)) => {
                    if let Some(p) = self.planner.as_mut() {
                        forget_known(&mut self.known, p, track.id);
                    }
                    tracing::info!(
                        "avoidance: obstacle {} moves ({:.2} m/s): planned against in time",
                        track.id,
                        track.speed_mps()
                    );
                }
                (false, None) => {
                    // A person who stopped stands where they stopped; next
                    // to the robot they stay the planner against time's (a
                    // circle round the robot would stop it where it is).
                    let centre_m = if track.ever_moved {
                        track.position_m
                    } else {
                        track.first_position_m
                    };
                    let r_avd_m = track.r_avd_m.unwrap_or(default_r_avd_m);
                    if track.ever_moved && (centre_m - robot).norm() < r_avd_m + STILL_CLEAR_M {
                        continue;
                    }
                    let already = self
                        .known
                        .iter()
                        .any(|k| (k.centre_m - centre_m).norm() < SAME_OBSTACLE_M);
                    if !already {
                        self.known.push(planner::Obstacle {
                            centre_m,
                            r_avd_m: track.r_avd_m.unwrap_or(default_r_avd_m),
                            id: track.id,
                        });
                    }
                }
                _ => {}
            }
        }
    }

    /// The planner against time's decision for this step (`None`: avoidance
    /// off). Hands a sidestep circle to the chapter-3 planner when asked,
    /// and takes it back once its arc is done.
    fn plan_against_time(
        &mut self,
        obs: &Observation,
        mission_closest: crate::core::path::Closest,
    ) -> Option<moving::Decision> {
        let planner = self.planner.as_mut()?;
        let active = planner.active_arc().map(|a| a.obstacle_id);
        if let Some(s) = self.sidestep.as_mut() {
            if active == Some(s.obstacle_id) {
                s.committed = true;
            }
            let done = (s.committed && active != Some(s.obstacle_id))
                || (!s.committed && obs.t_s - s.since_t_s > SIDESTEP_TAKE_S);
            if done {
                forget_known(&mut self.known, planner, s.obstacle_id);
                self.sidestep = None;
            }
        }
        let cfg = &self.mission.avoidance;
        let known = &self.known;
        // Moving tracks, and people standing still who are not circles yet.
        let obstacles: Vec<MovingObstacle> = self
            .obstacle_tracks
            .tracks()
            .iter()
            .filter(|t| t.moving || (t.ever_moved && !known.iter().any(|k| k.id == t.id)))
            .map(|t| MovingObstacle::from_track(t, obs.t_s, cfg.r_avd_m))
            .collect();
        let params = crate::avoid::moving::MovingParams {
            control_point_m: self.mission.ugv.control_point_m,
            ..cfg.moving
        };
        let vmax_mps = self.controller.params().vmax_mps;
        let length_m = vmax_mps * params.horizon_s + 1.0;
        let decision = match self.route_ahead(mission_closest, length_m) {
            Some(route) => moving::decide(
                &params,
                &route,
                obs.ugv.speed_mps.max(0.0),
                vmax_mps,
                &obstacles,
            ),
            // No route (a degenerate path): nothing to plan along, stop if
            // anything moves.
            None if !obstacles.is_empty() => moving::Decision {
                choice: MoveChoice::Wait,
                speed_limit_mps: 0.0,
                track_id: None,
                worst_margin_m: f64::NEG_INFINITY,
                sidestep: None,
            },
            None => return None,
        };
        let mut decision = decision;
        if let (Some(side), None) = (decision.sidestep, self.sidestep) {
            let id = SIDESTEP_ID_BASE + side.track_id;
            let circle = planner::Obstacle {
                centre_m: side.centre_m,
                r_avd_m: side.r_avd_m,
                id,
            };
            self.known.retain(|k| k.id != id);
            self.known.push(circle);
            if let Some(p) = self.planner.as_mut() {
                p.insert(circle);
            }
            self.sidestep = Some(SidestepState {
                obstacle_id: id,
                since_t_s: obs.t_s,
                committed: false,
            });
            tracing::info!(
                "avoidance: obstacle {} comes at the formation: stepping aside round ({:.2}, {:.2}), r {:.2} m",
                side.track_id,
                side.centre_m.x,
                side.centre_m.y,
                side.r_avd_m
            );
            // Hold until the arc is taken on the next step: its entry is
            // just ahead and must not be driven past.
            decision.speed_limit_mps = 0.0;
        }
        if decision.choice != self.last_move_choice {
            tracing::debug!(
                "avoidance in time: {:?} (obstacle {:?}, margin {:.2} m, Vd ≤ {:.2} m/s)",
                decision.choice,
                decision.track_id,
                decision.worst_margin_m,
                decision.speed_limit_mps
            );
            self.last_move_choice = decision.choice;
        }
        Some(decision)
    }

    /// A wait that goes on too long ends the mission, stopped with its reason.
    fn note_waiting(&mut self, obs: &Observation, decision: Option<&moving::Decision>) {
        let waiting = decision.is_some_and(|d| d.speed_limit_mps <= 0.0);
        if !waiting {
            self.waiting_since_t_s = None;
            return;
        }
        let since = *self.waiting_since_t_s.get_or_insert(obs.t_s);
        let max_wait_s = self.mission.avoidance.max_wait_s;
        if obs.t_s - since > max_wait_s && self.outcome.is_none() {
            let track = decision.and_then(|d| d.track_id);
            self.abort(Outcome::Stopped(StopReason::Blocked {
                obstacle: track,
                waited_s: obs.t_s - since,
            }));
        }
    }

    /// The route ahead of the virtual robot: the path being followed from its
    /// closest point (an arc, then the mission where it rejoins).
    fn route_ahead(
        &self,
        mission_closest: crate::core::path::Closest,
        length_m: f64,
    ) -> Option<Route> {
        let n = (length_m / ROUTE_STEP_M).ceil().min(100_000.0) as usize + 1;
        let mission = &self.mission.path;
        let mut points = Vec::with_capacity(n);
        match (
            self.planner.as_ref().and_then(|p| p.active_arc()),
            self.arc_closest_m,
        ) {
            (Some(arc), Some(from_m)) => {
                let arc_left_m = (arc.path.length_m() - from_m).max(0.0);
                for i in 0..n {
                    let s = i as f64 * ROUTE_STEP_M;
                    if s <= arc_left_m {
                        points.push(arc.path.point_at(from_m + s));
                    } else if let planner::Rejoin::Mission { arc_m } = arc.rejoin {
                        points.push(mission.point_at(arc_m + (s - arc_left_m)));
                    } else {
                        // Rejoining an arc below: go on straight (the route's end).
                        break;
                    }
                }
            }
            _ => {
                for i in 0..n {
                    points.push(mission.point_at(mission_closest.arc_m + i as f64 * ROUTE_STEP_M));
                }
            }
        }
        Route::new(points)
    }

    /// What to follow, and the closest point on the mission path. While an
    /// avoidance arc is followed the mission tracker is frozen (the robot is
    /// off the path on purpose) and re-seeded at the rejoin point after it.
    fn guidance(&mut self, h1: Enu) -> (Guidance, crate::core::path::Closest) {
        let path = &self.mission.path;
        let Some(planner) = self.planner.as_mut() else {
            return (Guidance::FollowMission, self.tracker.update(path, h1.xy()));
        };
        let on_arc = planner.active_arc().is_some();
        let mission_closest = match (on_arc, self.last_mission_closest) {
            (true, Some(c)) => c,
            _ => self.tracker.update(path, h1.xy()),
        };
        let guidance = match planner.update(h1.xy(), &self.known, path, mission_closest.arc_m) {
            planner::Guidance::FollowMission { rejoin_arc_m } => {
                if let Some(arc) = rejoin_arc_m {
                    self.tracker.seed_at(path, arc);
                    let c = self.tracker.update(path, h1.xy());
                    self.last_mission_closest = Some(c);
                    return (Guidance::FollowMission, c);
                }
                Guidance::FollowMission
            }
            planner::Guidance::FollowArc { arc, closest } => Guidance::FollowArc {
                id: arc.seq,
                closest,
            },
            // A sidestep circle that leaves no way on is dropped, not
            // stopped for: it was only one way of letting an obstacle by.
            planner::Guidance::Stop { reason, .. }
                if self
                    .sidestep
                    .is_some_and(|s| reason.involves(s.obstacle_id)) =>
            {
                let id = self.sidestep.take().map_or(0, |s| s.obstacle_id);
                forget_known(&mut self.known, planner, id);
                tracing::debug!("avoidance: sidestep circle {id} dropped: {reason}");
                Guidance::FollowMission
            }
            planner::Guidance::Stop { reason, hold_point } => Guidance::Stop { reason, hold_point },
        };
        self.last_mission_closest = Some(mission_closest);
        (guidance, mission_closest)
    }

    /// The active avoidance arc, for plots and logs.
    pub fn active_arc(&self) -> Option<&planner::ArcPath> {
        self.planner.as_ref().and_then(|p| p.active_arc())
    }

    /// The reference on the path being followed: the mission path, an
    /// avoidance arc, or a hold point when no safe arc exists.
    fn path_reference(
        &mut self,
        guidance: Guidance,
        h1: Enu,
        mission_closest: crate::core::path::Closest,
    ) -> (PathRef, bool, Option<planner::StopCause>) {
        let mission_ref = PathRef {
            closest: mission_closest.point,
            distance_m: mission_closest.distance_m,
            heading_rad: mission_closest.heading_rad,
        };
        match guidance {
            Guidance::FollowMission => {
                self.current_arc = None;
                self.arc_closest_m = None;
                (mission_ref, false, None)
            }
            Guidance::FollowArc { id, closest: c } => {
                self.current_arc = Some(id);
                self.arc_closest_m = Some(c.arc_m);
                (
                    PathRef {
                        closest: c.point,
                        distance_m: c.distance_m,
                        heading_rad: c.heading_rad,
                    },
                    true,
                    None,
                )
            }
            Guidance::Stop { reason, hold_point } => (
                PathRef {
                    closest: hold_point,
                    distance_m: (hold_point - h1.xy()).norm(),
                    heading_rad: mission_closest.heading_rad,
                },
                false,
                Some(reason),
            ),
        }
    }

    fn formation_goal(&self, name: &str, ugv: &UgvState) -> ShapeGoal {
        match self.mission.formation(name) {
            Some(f) => ShapeGoal::Formation {
                rho_m: f.rho_m,
                alpha_rad: f.alpha.at(ugv.yaw_rad),
                beta_rad: f.beta.at(ugv.yaw_rad),
                alpha_rate_radps: if f.alpha.depends_on_heading() {
                    ugv.turn_rate_radps
                } else {
                    0.0
                },
            },
            // Validation refuses unknown formations; hold where it is otherwise.
            None => ShapeGoal::None,
        }
    }

    /// Hold: keep the last navigate formation if any, else the UAV's offset now.
    fn hold_goal(&self, obs: &Observation) -> ShapeGoal {
        let last = self.mission.phases[..self.phase_index()]
            .iter()
            .rev()
            .find_map(|p| match &p.kind {
                PhaseKind::Navigate { formation, .. } => Some(formation.clone()),
                _ => None,
            });
        match last {
            Some(name) => self.formation_goal(&name, &obs.ugv),
            None => ShapeGoal::None,
        }
    }

    fn take_off(&mut self, obs: &Observation) -> UavAction {
        let uav = &obs.uav;
        let Some(PhaseRun {
            own: PhaseState::TakeOff(state),
            ..
        }) = self.phase.as_mut()
        else {
            return UavAction::None;
        };
        let mut stage = |s: Stage| {
            if state.stage != s {
                state.stage = s;
                state.stage_start_t_s = obs.t_s;
            }
        };
        let action = match (uav.armed, uav.landed) {
            (_, LandedState::InAir) => {
                self.last_takeoff_t_s = Some(obs.t_s);
                self.controller.reset_uav();
                self.next_phase(obs);
                return UavAction::None;
            }
            (false, LandedState::OnGround) => {
                stage(Stage::Arming);
                UavAction::Arm
            }
            (true, LandedState::OnGround) => {
                stage(Stage::TakingOff);
                UavAction::TakeOff {
                    altitude_m: self.mission.uav.takeoff_altitude_m,
                }
            }
            // Climbing: send nothing, a setpoint would cancel the take-off.
            (_, LandedState::Takeoff) => {
                stage(Stage::TakingOff);
                UavAction::None
            }
            (_, LandedState::Landing) => UavAction::None,
        };
        if obs.t_s - state.stage_start_t_s > STAGE_TIMEOUT_S {
            self.abort(Outcome::Failed(FailReason::TakeoffTimeout {
                timeout_s: STAGE_TIMEOUT_S,
                armed: uav.armed,
                landed: format!("{:?}", uav.landed),
            }));
        }
        action
    }

    /// A moving landing descends only where the UGV will not slow down for a
    /// curve before touchdown: over the path ahead that the UGV covers during
    /// the descent (plus a second), the curvature stays below what would make
    /// the speed reduction (2.37) act at Vmax. Touchdown then happens at speed
    /// on a gentle stretch, not in the middle of a sharp turn.
    fn straight_ahead(&self, uav: &UavReport) -> bool {
        let c = &self.mission.controller;
        let Some(arc) = self.tracker.arc_m() else {
            return false;
        };
        let height_m = (uav.state.position.up() - self.mission.world.platform.height_m).max(0.0);
        let descent_s = height_m / self.mission.uav.land_descent_mps + 1.0;
        let lookahead_m = (c.vmax_mps * descent_s).max(MIN_LOOKAHEAD_M);
        if !lookahead_m.is_finite() {
            return false;
        }
        let max_curvature = c.speed_reduction_threshold_radps / c.vmax_mps.max(1e-3);
        let step_m = LOOKAHEAD_STEP_M.max(lookahead_m / MAX_LOOKAHEAD_SAMPLES);
        let samples = (lookahead_m / step_m).ceil() as usize;
        (0..=samples).all(|i| {
            let at = arc + i as f64 * step_m;
            self.mission.path.curvature_at(at).abs() <= max_curvature
        })
    }

    fn land(
        &mut self,
        obs: &Observation,
        formation: &str,
        h1: Enu,
        dt_s: f64,
    ) -> (ShapeGoal, UavAction, LandNext) {
        let uav = &obs.uav;
        let index = self.phase_index();
        let moving = matches!(
            self.mission.phases[index].kind,
            PhaseKind::Land {
                ugv: UgvMotion::Moving,
                ..
            }
        );
        let goal_formation = self.formation_goal(formation, &obs.ugv);
        let centre = self.platform_centre(&obs.ugv);
        let straight = moving && self.straight_ahead(uav);
        let m = &self.mission;
        let c = &m.controller;
        let platform = m.world.platform;
        let rel = m.relative;
        // With a landing target, the last metres need the offset certain.
        let guarded = rel.uses_target();
        let precise = obs.offset.sigma_h_m <= rel.landing_sigma_m;
        let certain = precise
            && obs
                .offset
                .target_age_s
                .is_some_and(|a| a <= rel.target_lost_s);
        let Some(PhaseRun {
            own: PhaseState::Land(st),
            ..
        }) = self.phase.as_mut()
        else {
            return (ShapeGoal::None, UavAction::None, LandNext::Stay);
        };
        if st.start_t_s + STAGE_TIMEOUT_S * 2.0 < obs.t_s {
            let stage = format!("{:?}", st.stage);
            self.abort(Outcome::Failed(FailReason::LandingTimeout {
                timeout_s: STAGE_TIMEOUT_S * 2.0,
                stage,
            }));
            return (ShapeGoal::None, UavAction::None, LandNext::Abort);
        }
        match st.stage {
            Stage::Aligning | Stage::Flying => {
                st.stage = Stage::Aligning;
                if let ShapeGoal::Formation {
                    rho_m,
                    alpha_rad,
                    beta_rad,
                    ..
                } = goal_formation
                {
                    let desired =
                        h1.0 + crate::core::formation::shape_offset(rho_m, alpha_rad, beta_rad);
                    // Low-passed, so position noise does not keep resetting
                    // the settle timer; the descent still waits for a steady fit.
                    let raw = (desired - uav.state.position.0).norm();
                    let k = (dt_s / ALIGN_FILTER_S).min(1.0);
                    let error = match st.align_error_m {
                        Some(e) => e + k * (raw - e),
                        None => raw,
                    };
                    st.align_error_m = Some(error);
                    // A noisy or late link may never hold the UAV within the
                    // tolerance: widen it the longer the alignment takes, up
                    // to a fraction of the platform radius (the descent's
                    // missed-approach check still guards the touchdown).
                    let waited_s = obs.t_s - st.start_t_s;
                    let widest = ALIGN_TOLERANCE_MAX_RADIUS_FRACTION * platform.radius_m;
                    let tolerance = (c.landing_tolerance_m * (1.0 + waited_s / ALIGN_WIDEN_S))
                        .min(widest.max(c.landing_tolerance_m));
                    if error <= tolerance {
                        let since = *st.aligned_since_t_s.get_or_insert(obs.t_s);
                        let settled = obs.t_s - since >= c.landing_settle_s;
                        if settled && (!moving || waited_s > STRAIGHT_WAIT_S || straight) {
                            st.stage = Stage::Descending;
                        }
                    } else {
                        st.aligned_since_t_s = None;
                    }
                }
                (goal_formation, UavAction::None, LandNext::Stay)
            }
            Stage::Descending => {
                let offset = centre - uav.state.position.xy();
                let height = uav.state.position.up() - platform.height_m;
                if guarded && height <= rel.safe_height_m && certain {
                    st.committed = true;
                }
                // Above the commitment the marker must be in sight; below
                // it, the estimate precise enough.
                let holds = if st.committed { !precise } else { !certain };
                // Looked at a second of descent ahead: the reference runs up
                // to a carrot below the UAV, which must not pass the safe
                // height before the UAV stops.
                let ahead_m = height - m.uav.land_descent_mps * GUARD_LOOKAHEAD_S;
                if guarded && holds && ahead_m <= rel.safe_height_m {
                    tracing::warn!(
                        "landing: the offset is uncertain (σ {:.2} m, target {}) at {height:.2} m: holding for the landing target",
                        obs.offset.sigma_h_m,
                        match obs.offset.target_age_s {
                            Some(a) => format!("last seen {a:.1} s ago"),
                            None => "never seen".into(),
                        }
                    );
                    st.stage = Stage::Searching;
                    st.searching_since_t_s = Some(obs.t_s);
                    st.resting_since_t_s = None;
                    st.committed = false;
                }
                if uav.landed == LandedState::OnGround {
                    self.contact_seen = true;
                    st.stage = Stage::Disarming;
                    return (ShapeGoal::None, UavAction::Disarm, LandNext::Stay);
                }
                // Contact: no longer descending, at the platform's height. The
                // autopilot's land detector takes a second or two more to say
                // ON_GROUND; until then the UAV holds where it touched.
                let resting =
                    height < CONTACT_HEIGHT_M && uav.state.velocity.up().abs() < CONTACT_SPEED_MPS;
                if resting {
                    let since = *st.resting_since_t_s.get_or_insert(obs.t_s);
                    if obs.t_s - since >= CONTACT_SETTLE_S {
                        self.contact_seen = true;
                        st.stage = Stage::TouchingDown;
                    }
                } else {
                    st.resting_since_t_s = None;
                }
                if height < MISSED_APPROACH_HEIGHT_M
                    && offset.norm() > MISSED_APPROACH_RADIUS_FRACTION * platform.radius_m
                {
                    tracing::warn!(
                        "missed approach: {:.3} m off the platform centre at {:.2} m; aligning again",
                        offset.norm(),
                        height
                    );
                    st.stage = Stage::Aligning;
                    st.aligned_since_t_s = None;
                }
                // Off the centre by more than the landing tolerance (filtered
                // as the alignment is), the descent pauses while the UAV
                // centres: a touchdown goes where the UAV is, not where it
                // should be.
                let k = (dt_s / ALIGN_FILTER_S).min(1.0);
                let off = match st.descent_offset_m {
                    Some(e) => e + k * (offset.norm() - e),
                    None => offset.norm(),
                };
                st.descent_offset_m = Some(off);
                // The platform's own motion: the UAV must move with it (a
                // car at road speed) before it comes down onto it.
                let (s_yaw, c_yaw) = obs.ugv.yaw_rad.sin_cos();
                let f = platform.offset_forward_m;
                let w = obs.ugv.turn_rate_radps;
                let platform_vel = Vector2::new(
                    obs.ugv.speed_mps * c_yaw - f * w * s_yaw,
                    obs.ugv.speed_mps * s_yaw + f * w * c_yaw,
                );
                let slip = (uav.state.velocity.xy() - platform_vel).norm();
                let pause = (off > DESCENT_PAUSE_TOLERANCE_FACTOR * c.landing_tolerance_m
                    || slip > DESCENT_MATCH_SPEED_MPS)
                    && height > CONTACT_HEIGHT_M;
                (
                    ShapeGoal::Descend {
                        offset_xy_m: centre - h1.xy(),
                        offset_rate_radps: obs.ugv.turn_rate_radps,
                        descent_mps: if pause { 0.0 } else { m.uav.land_descent_mps },
                    },
                    UavAction::None,
                    LandNext::Stay,
                )
            }
            Stage::Searching => {
                let since = *st.searching_since_t_s.get_or_insert(obs.t_s);
                if certain {
                    st.stage = Stage::Descending;
                    st.searching_since_t_s = None;
                } else if obs.t_s - since > rel.search_s {
                    tracing::warn!(
                        "landing: no landing target for {:.1} s: climbing back to the landing formation",
                        rel.search_s
                    );
                    st.stage = Stage::Aligning;
                    st.aligned_since_t_s = None;
                    st.searching_since_t_s = None;
                }
                // Back up to the safe height over the platform centre (by the
                // estimate) and hold there: the descending reference may be
                // below it.
                let height = uav.state.position.up() - platform.height_m;
                let descent = m.uav.land_descent_mps;
                (
                    ShapeGoal::Descend {
                        offset_xy_m: centre - h1.xy(),
                        offset_rate_radps: obs.ugv.turn_rate_radps,
                        descent_mps: ((height - rel.safe_height_m) * SEARCH_HEIGHT_GAIN_PER_S)
                            .clamp(-descent, descent),
                    },
                    UavAction::None,
                    LandNext::Stay,
                )
            }
            Stage::TouchingDown => {
                let height = uav.state.position.up() - platform.height_m;
                if uav.landed == LandedState::OnGround {
                    st.stage = Stage::Disarming;
                    return (ShapeGoal::None, UavAction::Disarm, LandNext::Stay);
                }
                if height > CONTACT_LOST_HEIGHT_M {
                    // It bounced or climbed away: descend again.
                    st.stage = Stage::Descending;
                    st.resting_since_t_s = None;
                }
                // Hold where it touched (relative to the UGV, which carries
                // it), pushing down so the land detector sees low thrust.
                (
                    ShapeGoal::Descend {
                        offset_xy_m: uav.state.position.xy() - h1.xy(),
                        offset_rate_radps: obs.ugv.turn_rate_radps,
                        descent_mps: m.uav.land_descent_mps,
                    },
                    UavAction::None,
                    LandNext::Stay,
                )
            }
            Stage::Disarming => {
                if !uav.armed {
                    (ShapeGoal::None, UavAction::None, LandNext::Done)
                } else {
                    (ShapeGoal::None, UavAction::Disarm, LandNext::Stay)
                }
            }
            _ => (ShapeGoal::None, UavAction::None, LandNext::Stay),
        }
    }

    fn until_reached(
        &self,
        until: Until,
        phase_t_s: f64,
        closest: &crate::core::path::Closest,
    ) -> bool {
        let start = self.phase.as_ref().map_or(0.0, |p| p.start_progress_m);
        let progress = self.tracker.progress_m() - start;
        match until {
            Until::Duration { s } => phase_t_s >= s,
            Until::Distance { m } => progress >= m,
            Until::Laps { n } => progress >= n * self.mission.path.length_m(),
            Until::PathEnd => {
                closest.at_end && closest.distance_m <= self.mission.controller.corridor_m
            }
        }
    }

    fn next_phase(&mut self, obs: &Observation) {
        let next = self.phase_index() + 1;
        if next >= self.mission.phases.len() {
            self.outcome = Some(Outcome::Completed);
        } else {
            self.enter_phase(next, obs);
        }
    }

    fn enter_phase(&mut self, index: usize, obs: &Observation) {
        let own = match self.mission.phases[index].kind {
            PhaseKind::TakeOff { .. } => PhaseState::TakeOff(TakeOffState {
                stage: Stage::Arming,
                stage_start_t_s: obs.t_s,
            }),
            PhaseKind::Navigate { .. } | PhaseKind::Hold { .. } => PhaseState::Flying,
            PhaseKind::Land { .. } => PhaseState::Land(LandState {
                stage: Stage::Aligning,
                start_t_s: obs.t_s,
                aligned_since_t_s: None,
                align_error_m: None,
                resting_since_t_s: None,
                searching_since_t_s: None,
                descent_offset_m: None,
                committed: false,
            }),
            PhaseKind::Ride { .. } => PhaseState::Ride,
        };
        // The previous phase's state goes with it.
        self.phase = Some(PhaseRun {
            index,
            start_t_s: obs.t_s,
            start_progress_m: self.tracker.progress_m(),
            own,
        });
        tracing::debug!(
            t_s = obs.t_s,
            "phase {}: {} (mission line {})",
            index + 1,
            self.mission.phases[index].kind.name(),
            self.mission.phases[index].line
        );
    }
}

/// What the virtual robot follows this step.
#[derive(Debug, Clone)]
enum Guidance {
    FollowMission,
    FollowArc {
        id: u64,
        closest: crate::core::path::Closest,
    },
    Stop {
        reason: planner::StopCause,
        hold_point: Vector2<f64>,
    },
}

/// An avoidance stop ends the mission once the UGV has been held this long (s)...
pub const STOP_SETTLE_S: f64 = 2.0;
/// ... and is slower than this (m/s).
pub const STOPPED_SPEED_MPS: f64 = 0.02;

/// Two detections closer than this are the same obstacle (m).
pub const SAME_OBSTACLE_M: f64 = 0.3;
/// Known obstacles from the mission file get ids from here on.
const KNOWN_ID_BASE: u32 = 1_000_000;
/// Sidestep circles get ids from here on (plus the track's id).
const SIDESTEP_ID_BASE: u32 = 2_000_000;
/// A still track whose circle would come this close to the robot (beyond
/// r_avd) stays with the planner against time, m.
const STILL_CLEAR_M: f64 = 0.3;
/// A sidestep circle whose arc is not taken within this long is dropped (s).
const SIDESTEP_TAKE_S: f64 = 1.0;

/// Drops obstacle `id` from the executor's circles and the planner's alike
/// (the two lists must agree: the planner takes its circles from `known`).
fn forget_known(known: &mut Vec<planner::Obstacle>, planner: &mut Planner, id: u32) {
    known.retain(|k| k.id != id);
    planner.forget(id);
}

/// The platform centre (world) for a UGV pose: the axle midpoint plus the
/// platform's forward offset.
pub fn platform_centre(m: &Mission, ugv: &UgvState) -> Vector2<f64> {
    let f = m.world.platform.offset_forward_m;
    Vector2::new(
        ugv.position.0.x + f * ugv.yaw_rad.cos(),
        ugv.position.0.y + f * ugv.yaw_rad.sin(),
    )
}

/// The largest UAV setpoint (x, y, z, yaw rate) the mission's controller can
/// send: the link's limits must admit these, or it would refuse setpoints
/// the compensator needs (see [`Controller::setpoint_bounds`]).
pub fn uav_setpoint_bounds(m: &Mission) -> [f64; 4] {
    Controller::new(control_params(m)).setpoint_bounds()
}
