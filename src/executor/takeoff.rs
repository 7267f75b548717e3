//! The take-off phase: arm the UAV on the ground, ask its autopilot to
//! climb, and hand over to the next phase once it reports being in the air.
//!
//! In, each step: the UAV's armed and landed state, the mission time and
//! the take-off height. Out: the UAV action (arm, take off, or nothing while
//! it climbs: a setpoint would cancel the take-off), the stage (arming,
//! taking off) and whether the phase is over: airborne, or stuck in one
//! stage for [`STAGE_TIMEOUT_S`] (the mission then fails).

use super::decision::{Stage, UavAction};
use super::observation::Observation;
use super::outcome::FailReason;
use crate::core::control::LandedState;

/// A take-off or landing that does not progress for this long fails the mission.
pub const STAGE_TIMEOUT_S: f64 = 30.0;

/// A take-off under way.
#[derive(Debug, Clone)]
pub(super) struct TakeOff {
    /// Arming or TakingOff.
    stage: Stage,
    stage_start_t_s: f64,
}

/// How a take-off step ends.
#[derive(Debug, Clone)]
pub(super) enum TakeOffNext {
    /// Still arming or climbing: send the action.
    Stay(UavAction),
    /// The UAV reports it is in the air: the next phase.
    Airborne,
    /// One stage took longer than [`STAGE_TIMEOUT_S`]; the action is still sent.
    TimedOut(UavAction, FailReason),
}

impl TakeOff {
    pub(super) fn new(t_s: f64) -> TakeOff {
        TakeOff {
            stage: Stage::Arming,
            stage_start_t_s: t_s,
        }
    }

    pub(super) fn stage(&self) -> Stage {
        self.stage
    }

    /// One step of the take-off to `altitude_m` above the platform.
    pub(super) fn step(&mut self, obs: &Observation, altitude_m: f64) -> TakeOffNext {
        let uav = &obs.uav;
        let action = match (uav.armed, uav.landed) {
            (_, LandedState::InAir) => return TakeOffNext::Airborne,
            (false, LandedState::OnGround) => {
                self.enter(Stage::Arming, obs.t_s);
                UavAction::Arm
            }
            (true, LandedState::OnGround) => {
                self.enter(Stage::TakingOff, obs.t_s);
                UavAction::TakeOff { altitude_m }
            }
            // Climbing: send nothing, a setpoint would cancel the take-off.
            (_, LandedState::Takeoff) => {
                self.enter(Stage::TakingOff, obs.t_s);
                UavAction::None
            }
            (_, LandedState::Landing) => UavAction::None,
        };
        if obs.t_s - self.stage_start_t_s > STAGE_TIMEOUT_S {
            return TakeOffNext::TimedOut(
                action,
                FailReason::TakeoffTimeout {
                    timeout_s: STAGE_TIMEOUT_S,
                    armed: uav.armed,
                    landed: format!("{:?}", uav.landed),
                },
            );
        }
        TakeOffNext::Stay(action)
    }

    /// A new stage restarts the stage's timeout.
    fn enter(&mut self, stage: Stage, t_s: f64) {
        if self.stage != stage {
            self.stage = stage;
            self.stage_start_t_s = t_s;
        }
    }
}
