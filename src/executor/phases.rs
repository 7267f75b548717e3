//! The phase sequence: which phase is under way, the state only it has,
//! when it ends, and what it asks of the controller this step.
//!
//! In, each step: the observation, the UGV's control point, the period and
//! the closest point on the mission path. Out ([`PhaseOut`]): the UAV
//! action the phase sends, the formation goal, whether the UGV drives on,
//! whether the UAV's formation error counts for the summary, and whether
//! contact with the platform was seen; the phase moves on when its end
//! condition holds (the mission is complete after the last one) and the
//! mission fails when a take-off or landing times out.

use super::decision::{Stage, UavAction};
use super::guidance::{formation_goal, hold_goal};
use super::landing::{straight_ahead, LandInput, LandNext, Landing};
use super::observation::Observation;
use super::outcome::Outcome;
use super::takeoff::{TakeOff, TakeOffNext};
use super::{platform_centre, Executor};
use crate::core::control::{LandedState, ShapeGoal};
use crate::core::frames::Enu;
use crate::core::path::Closest;
use crate::mission::{FormationId, Mission, PhaseKind, UgvMotion, Until};

/// Take-offs are excluded from the UAV formation error for this long (DESIGN.md 7).
pub const SETTLE_AFTER_TAKEOFF_S: f64 = 5.0;

/// The phase under way: where it started, and the state only it has (its
/// timers and stage), dropped when it ends.
#[derive(Debug, Clone)]
pub(super) struct PhaseRun {
    pub(super) index: usize,
    pub(super) start_t_s: f64,
    /// The formation's progress along the mission path at the start (m).
    start_progress_m: f64,
    own: PhaseState,
}

#[derive(Debug, Clone)]
enum PhaseState {
    TakeOff(TakeOff),
    /// Navigate and hold: the UAV flies the formation.
    Flying,
    Land(Landing),
    /// The UAV rides on the UGV.
    Ride,
}

/// What this step's phase asks of the controller.
#[derive(Debug, Clone)]
pub(super) struct PhaseOut {
    pub uav: UavAction,
    pub shape: ShapeGoal,
    pub ugv_moving: bool,
    /// The UAV's formation error counts for the run summary.
    pub counts_formation: bool,
    /// The UAV's contact with the platform was seen on this step.
    pub contact: bool,
}

impl PhaseOut {
    /// Nothing asked: the mission is over.
    pub(super) fn idle() -> PhaseOut {
        PhaseOut {
            uav: UavAction::None,
            shape: ShapeGoal::None,
            ugv_moving: false,
            counts_formation: false,
            contact: false,
        }
    }
}

impl PhaseRun {
    fn start(index: usize, kind: &PhaseKind, t_s: f64, progress_m: f64) -> PhaseRun {
        let own = match kind {
            PhaseKind::TakeOff { .. } => PhaseState::TakeOff(TakeOff::new(t_s)),
            PhaseKind::Navigate { .. } | PhaseKind::Hold { .. } => PhaseState::Flying,
            PhaseKind::Land { .. } => PhaseState::Land(Landing::new(t_s)),
            PhaseKind::Ride { .. } => PhaseState::Ride,
        };
        PhaseRun {
            index,
            start_t_s: t_s,
            start_progress_m: progress_m,
            own,
        }
    }

    /// Where the phase is.
    pub(super) fn stage(&self) -> Stage {
        match &self.own {
            PhaseState::TakeOff(t) => t.stage(),
            PhaseState::Flying => Stage::Flying,
            PhaseState::Land(l) => l.stage(),
            PhaseState::Ride => Stage::Landed,
        }
    }

    /// Whether `until` holds `phase_t_s` into the phase, with the formation
    /// at `progress_m` along the mission path and `closest` its closest point.
    fn until_reached(
        &self,
        mission: &Mission,
        until: Until,
        phase_t_s: f64,
        progress_m: f64,
        closest: &Closest,
    ) -> bool {
        let progress = progress_m - self.start_progress_m;
        match until {
            Until::Duration { s } => phase_t_s >= s,
            Until::Distance { m } => progress >= m,
            Until::Laps { n } => progress >= n * mission.path.length_m(),
            Until::PathEnd => closest.at_end && closest.distance_m <= mission.controller.corridor_m,
        }
    }
}

impl Executor {
    /// This step of the phase under way (the mission is not over).
    pub(super) fn run_phase(
        &mut self,
        obs: &Observation,
        h1: Enu,
        dt_s: f64,
        mission_closest: &Closest,
    ) -> PhaseOut {
        let mut out = PhaseOut::idle();
        let kind = self.mission.phases[self.phase_index()].kind.clone();
        // A paused phase's clock stands at the pause.
        let now_t_s = self.paused_since_t_s.unwrap_or(obs.t_s);
        let phase_t = now_t_s - self.phase.as_ref().map_or(obs.t_s, |p| p.start_t_s);
        let until = match kind {
            PhaseKind::TakeOff { ugv, .. } => {
                out.ugv_moving = ugv == UgvMotion::Moving;
                out.uav = self.take_off(obs);
                None
            }
            PhaseKind::Navigate { formation, until } => {
                out.ugv_moving = true;
                out.shape = formation_goal(&self.mission, &formation, &obs.ugv);
                out.counts_formation = self
                    .last_takeoff_t_s
                    .is_none_or(|t| obs.t_s - t >= SETTLE_AFTER_TAKEOFF_S);
                Some(until)
            }
            PhaseKind::Land { ugv, formation } => {
                // Paused (the UGV in HOLD), a moving landing lands on the stopped UGV.
                let moving = ugv == UgvMotion::Moving && !self.paused();
                out.ugv_moving = moving;
                (out.shape, out.uav, out.contact) = self.land(obs, &formation, moving, h1, dt_s);
                None
            }
            PhaseKind::Ride { until } => {
                out.ugv_moving = true;
                Some(until)
            }
            PhaseKind::Hold { until } => {
                if obs.uav.landed == LandedState::InAir {
                    out.shape = hold_goal(&self.mission, self.phase_index(), &obs.ugv);
                }
                Some(until)
            }
        };
        if let Some(until) = until {
            let reached = self.phase.as_ref().is_some_and(|p| {
                p.until_reached(
                    &self.mission,
                    until,
                    phase_t,
                    self.guide.progress_m(),
                    mission_closest,
                )
            });
            if reached {
                self.next_phase(obs);
            }
        }
        out
    }

    /// A take-off step; once the UAV is in the air, the next phase.
    fn take_off(&mut self, obs: &Observation) -> UavAction {
        let altitude_m = self.mission.uav.takeoff_altitude_m;
        let Some(PhaseRun {
            own: PhaseState::TakeOff(state),
            ..
        }) = self.phase.as_mut()
        else {
            return UavAction::None;
        };
        match state.step(obs, altitude_m) {
            TakeOffNext::Stay(action) => action,
            TakeOffNext::Airborne => {
                self.last_takeoff_t_s = Some(obs.t_s);
                self.controller.reset_uav();
                self.next_phase(obs);
                UavAction::None
            }
            TakeOffNext::TimedOut(action, reason) => {
                self.abort(Outcome::Failed(reason));
                action
            }
        }
    }

    /// A landing step onto the platform (`moving`: the UGV drives on);
    /// once landed and disarmed, the next phase. Hands back the shape goal,
    /// the UAV action and whether contact was seen.
    fn land(
        &mut self,
        obs: &Observation,
        formation: &FormationId,
        moving: bool,
        h1: Enu,
        dt_s: f64,
    ) -> (ShapeGoal, UavAction, bool) {
        let m = &self.mission;
        let input = LandInput {
            obs,
            mission: m,
            formation: formation_goal(m, formation, &obs.ugv),
            centre: platform_centre(m, &obs.ugv),
            h1,
            dt_s,
            moving,
            straight: moving && straight_ahead(m, self.guide.mission_arc_m(), &obs.uav),
        };
        let Some(PhaseRun {
            own: PhaseState::Land(landing),
            ..
        }) = self.phase.as_mut()
        else {
            return (ShapeGoal::None, UavAction::None, false);
        };
        let out = landing.step(&input);
        match out.next {
            LandNext::Stay => {}
            LandNext::Done => {
                self.controller.reset_uav();
                self.next_phase(obs);
            }
            LandNext::Abort(reason) => self.abort(Outcome::Failed(reason)),
        }
        (out.goal, out.action, out.contact)
    }

    /// The phase after this one, or the mission complete after the last.
    pub(super) fn next_phase(&mut self, obs: &Observation) {
        let next = self.phase_index() + 1;
        if next >= self.mission.phases.len() {
            self.outcome = Some(Outcome::Completed);
        } else {
            self.enter_phase(next, obs);
        }
    }

    /// Starts phase `index`; the previous phase's state goes with it.
    pub(super) fn enter_phase(&mut self, index: usize, obs: &Observation) {
        let phase = &self.mission.phases[index];
        self.phase = Some(PhaseRun::start(
            index,
            &phase.kind,
            obs.t_s,
            self.guide.progress_m(),
        ));
        tracing::debug!(
            t_s = obs.t_s,
            "phase {}: {} (mission line {})",
            index + 1,
            phase.kind.name(),
            phase.line
        );
    }
}
