//! What the operator asks of the phases: pause, continue, recall.
//!
//! In: the operator's request at mission time `t_s`. Out: whether it is
//! taken, and why not ([`Refused`]); its effect on the next steps:
//! - pause: the UGV stops (the controller's `ugv_moving` off), the UAV
//!   keeps its place in the formation around the stopped UGV, and the
//!   phase's clock stops, so a timed phase resumes where it was;
//! - continue: the clock runs again from where it stopped;
//! - recall: the next landing phase of the mission starts now (its
//!   formation, and the UGV stopped or moving as it says), skipping what
//!   lies between; the phases after it run as planned (a ride, the end).
//!
//! A pause the operator asks for is not taken while the UAV takes off or
//! lands (it would change those under way); a pause forced by the UGV's
//! own HOLD is, and a landing then flies as onto a stopped UGV.

use super::phases::PhaseRun;
use super::Executor;
use crate::mission::PhaseKind;

/// Why the executor does not take a request now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refused {
    /// Not now, maybe later (a take-off under way).
    NotNow(String),
    /// Not in this mission or state.
    Never(String),
}

impl Executor {
    /// Whether the formation is paused.
    pub fn paused(&self) -> bool {
        self.paused_since_t_s.is_some()
    }

    /// The operator's pause at mission time `t_s`.
    pub fn pause(&mut self, t_s: f64) -> Result<(), Refused> {
        if self.outcome.is_some() {
            return Err(Refused::Never("the mission is over".into()));
        }
        match self
            .phase
            .as_ref()
            .map(|p| &self.mission.phases[p.index].kind)
        {
            Some(PhaseKind::TakeOff { .. }) => {
                return Err(Refused::NotNow(
                    "the UAV is taking off: pause once it flies".into(),
                ))
            }
            Some(PhaseKind::Land { .. }) => {
                return Err(Refused::NotNow(
                    "the UAV is landing: pause once it is down".into(),
                ))
            }
            _ => {}
        }
        self.pause_forced(t_s);
        Ok(())
    }

    /// A pause that cannot be refused (the UGV is in HOLD already).
    pub fn pause_forced(&mut self, t_s: f64) {
        if self.paused_since_t_s.is_none() {
            self.paused_since_t_s = Some(t_s);
        }
    }

    /// Continue after a pause: how long it lasted (s).
    pub fn resume(&mut self, t_s: f64) -> Result<f64, Refused> {
        let Some(since) = self.paused_since_t_s.take() else {
            return Err(Refused::Never("the formation is not paused".into()));
        };
        let paused_s = (t_s - since).max(0.0);
        // The phase's clock resumes where it stopped.
        if let Some(p) = self.phase.as_mut() {
            p.shift_start(paused_s);
        }
        Ok(paused_s)
    }

    /// The operator's recall: the mission's next landing, now.
    pub fn recall(&mut self) -> Result<(), Refused> {
        if self.outcome.is_some() {
            return Err(Refused::Never("the mission is over".into()));
        }
        let Some(index) = self.phase.as_ref().map(|p| p.index) else {
            return Err(Refused::NotNow("the mission has not started".into()));
        };
        match &self.mission.phases[index].kind {
            PhaseKind::TakeOff { .. } => {
                return Err(Refused::NotNow(
                    "the UAV is taking off: recall once it flies".into(),
                ))
            }
            PhaseKind::Land { .. } => return Ok(()),
            PhaseKind::Ride { .. } => {
                return Err(Refused::Never("the UAV is on the UGV already".into()))
            }
            PhaseKind::Navigate { .. } | PhaseKind::Hold { .. } => {}
        }
        if self.next_landing(index).is_none() {
            return Err(Refused::Never(
                "the mission has no landing after this phase to recall the UAV to: add a land phase".into(),
            ));
        }
        self.recall_requested = true;
        Ok(())
    }

    /// The first landing phase after `index`.
    pub(super) fn next_landing(&self, index: usize) -> Option<usize> {
        (index + 1..self.mission.phases.len())
            .find(|&i| matches!(self.mission.phases[i].kind, PhaseKind::Land { .. }))
    }
}

impl PhaseRun {
    /// The phase started `by_s` later than it did (its clock stood still).
    pub(super) fn shift_start(&mut self, by_s: f64) {
        self.start_t_s += by_s;
    }
}
