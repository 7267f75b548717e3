//! The mission's phases: take off, navigate, land (UGV stopped or moving),
//! ride, hold — the logic that turns a mission and an observation into the
//! controller's goal and each vehicle's action.
//!
//! In, each control period: the mission time and what the vehicles report
//! (poses, the UAV's armed and landed state, the obstacles seen). Out: the
//! UGV command, the UAV action (arm, take off, a velocity setpoint, disarm,
//! or nothing), the formation variables, and whether the mission has ended.
//! Pure: the same [`Executor`] drives the in-process simulation and real
//! vehicles.
//!
//! # Layout
//! - [`observation`](Observation): what a step reads.
//! - `decision`: what a step decides ([`Step`], [`UavAction`], [`Stage`]).
//! - `params`: the mission's controller settings as the controller's
//!   parameters ([`control_params`]).
//! - `phases`: the phase sequence, each phase's own state and end.
//! - `takeoff`: arm, climb, hand over.
//! - `landing`: align, descend, search for the target, touch down, disarm.
//! - `guidance`: the path reference (mission path, arc, hold point) and the
//!   formation goal.
//! - `avoidance`: the chapter-3 planner and planning against time, as the
//!   executor uses them.
//! - `operator`: pause, continue and recall.
//! - [`outcome`]: how a run ends; [`identify`]: `tandem identify`.
//!
//! This file holds [`Executor`] and its step: each job's module is asked in
//! turn, and the controller turns their answers into commands.
pub mod identify;
pub mod outcome;

mod avoidance;
mod decision;
mod guidance;
mod landing;
mod observation;
mod operator;
mod params;
mod phases;
mod takeoff;

pub use avoidance::{SAME_OBSTACLE_M, STOPPED_SPEED_MPS, STOP_SETTLE_S};
pub use decision::{Stage, Step, UavAction, UavActionKind};
pub use landing::{
    ALIGN_FILTER_S, ALIGN_TOLERANCE_MAX_RADIUS_FRACTION, ALIGN_WIDEN_S, CONTACT_HEIGHT_M,
    CONTACT_LOST_HEIGHT_M, CONTACT_SETTLE_S, CONTACT_SPEED_MPS, DESCENT_MATCH_SPEED_MPS,
    DESCENT_PAUSE_TOLERANCE_FACTOR, GUARD_LOOKAHEAD_S, MISSED_APPROACH_HEIGHT_M,
    MISSED_APPROACH_RADIUS_FRACTION, SEARCH_HEIGHT_GAIN_PER_S, STRAIGHT_WAIT_S,
};
pub use observation::{Observation, OffsetSense, SeenObstacle, UavReport};
pub use operator::Refused;
pub use outcome::{FailReason, Outcome, StopReason};
pub use params::{control_params, uav_setpoint_bounds};
pub use phases::SETTLE_AFTER_TAKEOFF_S;
pub use takeoff::STAGE_TIMEOUT_S;

use crate::avoid::moving::MoveChoice;
use crate::avoid::planner;
use crate::core::control::{
    Controller, LandedState, StepInput, UavCommand, UavOutput, UgvCommand, UgvState,
};
use crate::mission::Mission;
use avoidance::Avoidance;
use guidance::Guide;
use nalgebra::Vector2;
use phases::{PhaseOut, PhaseRun};

/// The mission executor.
#[derive(Debug, Clone)]
pub struct Executor {
    mission: Mission,
    controller: Controller,
    /// Where the virtual robot is on the paths it follows.
    guide: Guide,
    /// The obstacles and the planners round them.
    avoid: Avoidance,
    /// The phase under way and its own state; `None` before the first step.
    phase: Option<PhaseRun>,
    last_takeoff_t_s: Option<f64>,
    last_t_s: Option<f64>,
    outcome: Option<Outcome>,
    /// Mission time at which the operator paused the formation.
    paused_since_t_s: Option<f64>,
    /// The operator recalled the UAV: the next landing starts at the next step.
    recall_requested: bool,
}

impl Executor {
    pub fn new(mission: Mission) -> Executor {
        Executor {
            controller: Controller::new(control_params(&mission)),
            guide: Guide::new(),
            avoid: Avoidance::new(&mission),
            phase: None,
            last_takeoff_t_s: None,
            last_t_s: None,
            outcome: None,
            paused_since_t_s: None,
            recall_requested: false,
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
        self.avoid.known()
    }

    /// The platform centre (world) for a UGV pose.
    pub fn platform_centre(&self, ugv: &UgvState) -> Vector2<f64> {
        platform_centre(&self.mission, ugv)
    }

    /// The active avoidance arc, for plots and logs.
    pub fn active_arc(&self) -> Option<&planner::ArcPath> {
        self.avoid.active_arc()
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
        self.phase.as_ref().map_or(Stage::Done, PhaseRun::stage)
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
        if std::mem::take(&mut self.recall_requested) && self.outcome.is_none() {
            if let Some(land) = self.next_landing(self.phase_index()) {
                self.enter_phase(land, obs);
            }
        }

        let h1 = obs.ugv.control_point(self.mission.ugv.control_point_m);
        // Obstacles: accumulate detections, then ask the planner what to follow.
        let r_avd_m = self.mission.avoidance.r_avd_m;
        self.avoid
            .remember(obs.t_s, h1.xy(), &obs.obstacles_seen, r_avd_m);
        let (follow, mission_closest) = self.guide.update(&self.mission.path, h1, &mut self.avoid);
        let (path_ref, on_arc, stop_hold) = self.guide.reference(follow, h1, mission_closest);
        if let Some(reason) = self.avoid.note_stop(obs, stop_hold.as_ref()) {
            if self.outcome.is_none() {
                self.abort(Outcome::Stopped(reason));
            }
        }

        let mut phase = if self.outcome.is_none() {
            self.run_phase(obs, h1, dt, &mission_closest)
        } else {
            PhaseOut::idle()
        };
        if stop_hold.is_some() || self.paused() {
            phase.ugv_moving = false;
        }
        // Moving obstacles: when to be where on the path being followed.
        let decision = if phase.ugv_moving && self.outcome.is_none() {
            let arc_closest_m = self.guide.arc_closest_m();
            let vmax_mps = self.controller.params().vmax_mps;
            self.avoid.plan_against_time(
                obs,
                &self.mission,
                mission_closest,
                arc_closest_m,
                vmax_mps,
            )
        } else {
            None
        };
        let speed_limit_mps = decision.map_or(f64::INFINITY, |d| d.speed_limit_mps);
        let move_choice = decision.map_or(MoveChoice::Clear, |d| d.choice);
        let max_wait_s = self.mission.avoidance.max_wait_s;
        if let Some(reason) = self.avoid.note_waiting(obs, decision.as_ref(), max_wait_s) {
            if self.outcome.is_none() {
                self.abort(Outcome::Stopped(reason));
            }
        }

        let uav_flying = obs.uav.armed && obs.uav.landed == LandedState::InAir;
        let input = StepInput {
            ugv: obs.ugv,
            uav: uav_flying.then_some(obs.uav.state),
            path: path_ref,
            shape: if uav_flying {
                phase.shape
            } else {
                crate::core::control::ShapeGoal::None
            },
            ugv_moving: phase.ugv_moving,
            speed_limit_mps,
        };
        let out = self.controller.step(dt, &input);
        let mut uav_action = phase.uav;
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
            uav_formation_error_m: (phase.counts_formation && uav_flying)
                .then_some(out.vars.uav_error_m),
            path_error_m: path_ref.distance_m,
            on_arc,
            contact: phase.contact,
            outcome: self.outcome.clone(),
            moving: move_choice,
            speed_limit_mps,
            progress_m: mission_closest.arc_m,
        }
    }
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
