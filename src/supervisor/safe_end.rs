//! The safe end: the UGV to HOLD, the UAV to LAND or LOITER, each retried
//! until the vehicle confirms it or `SAFE_MODE_PERSIST_S` has passed; a
//! second signal does not skip it. Zero setpoints go out meanwhile, so a
//! vehicle still in GUIDED stands still.
//!
//! In: the context, ticks, finished mode changes. Out: mode requests,
//! setpoints, events, and [`Next::Finish`] with how the run ended.

use super::commands::{CommandEnd, Finished};
use super::context::Context;
use super::events::{EventKind, SafeAction};
use super::failsafe::uav_in_guided;
use super::{Next, RunEnd, SAFE_MODE_PERSIST_S};
use crate::core::control::LandedState;
use crate::executor::outcome::{Outcome, StopReason, Vehicle};
use crate::link::codec::{CommandRequest, CopterMode, RoverMode, VehicleMode};
use crate::mission::InterruptAction;

/// A failed safe-mode request is sent again after this (s).
const SAFE_MODE_RETRY_S: f64 = 0.5;

#[derive(Debug, Clone, Copy, PartialEq)]
enum SafeTask {
    NotNeeded,
    /// Still to confirm; a request goes out when the queue is free.
    Pending {
        action: SafeAction,
        retry_after_s: f64,
    },
    Done,
    GaveUp,
}

impl SafeTask {
    fn settled(self) -> bool {
        !matches!(self, SafeTask::Pending { .. })
    }
}

/// The safe end's progress.
#[derive(Debug, Clone)]
pub(super) struct SafeEnd {
    end: RunEnd,
    began_s: f64,
    pub next_tick_s: f64,
    ugv: SafeTask,
    uav: SafeTask,
}

impl SafeEnd {
    /// What each vehicle needs: the UGV in GUIDED goes to HOLD; the UAV
    /// flying in GUIDED lands (`land_uav`) or loiters (asked to, or
    /// interrupted with `failsafe.on_interrupt = "hold"`).
    pub fn new(cx: &Context, end: RunEnd, land_uav: bool) -> SafeEnd {
        let now = cx.now_s;
        let pending = |action| SafeTask::Pending {
            action,
            retry_after_s: now,
        };
        let ugv = if cx.uses(Vehicle::Ugv)
            && cx.view(Vehicle::Ugv).mode() == Some(VehicleMode::Rover(RoverMode::Guided))
        {
            pending(SafeAction::Hold)
        } else {
            SafeTask::NotNeeded
        };
        let uav_view = cx.view(Vehicle::Uav);
        let flying = matches!(
            uav_view.landed(),
            Some(LandedState::InAir | LandedState::Takeoff)
        );
        let interrupted = matches!(end, Ok(Outcome::Stopped(StopReason::Interrupted { .. })));
        let hold = interrupted && cx.mission.failsafe.on_interrupt == InterruptAction::Hold;
        let uav = if flying && uav_in_guided(uav_view) {
            pending(if land_uav && !hold {
                SafeAction::Land
            } else {
                SafeAction::Loiter
            })
        } else {
            SafeTask::NotNeeded
        };
        SafeEnd {
            end,
            began_s: now,
            next_tick_s: now,
            ugv,
            uav,
        }
    }

    fn task(&mut self, v: Vehicle) -> &mut SafeTask {
        match v {
            Vehicle::Ugv => &mut self.ugv,
            Vehicle::Uav => &mut self.uav,
        }
    }

    /// Finished once both vehicles are settled.
    fn finished(&self) -> Option<Next> {
        (self.ugv.settled() && self.uav.settled()).then(|| Next::Finish(self.end.clone()))
    }

    pub fn tick(&mut self, cx: &mut Context) -> Option<Next> {
        let now = cx.now_s;
        self.next_tick_s = now + cx.mission.controller.period_s;
        if cx.uses(Vehicle::Ugv)
            && (!self.ugv.settled()
                || cx.view(Vehicle::Ugv).mode() == Some(VehicleMode::Rover(RoverMode::Guided)))
        {
            cx.send_ugv_setpoint(0.0, 0.0);
        }
        if !self.uav.settled() {
            // Hover while the safe mode is requested.
            cx.send_uav_hover();
        }
        for v in Vehicle::BOTH {
            if let SafeTask::Pending {
                action,
                retry_after_s,
            } = *self.task(v)
            {
                if now >= retry_after_s && !cx.vehicles[v].commands.busy() {
                    cx.command(v, CommandRequest::SetMode(safe_mode(action)));
                }
            }
        }
        self.finished()
    }

    pub fn on_command(&mut self, cx: &mut Context, v: Vehicle, f: Finished) -> Option<Next> {
        let now = cx.now_s;
        let CommandRequest::SetMode(_) = f.request else {
            return None;
        };
        let began_s = self.began_s;
        let task = self.task(v);
        let SafeTask::Pending { action, .. } = *task else {
            return None;
        };
        *task = if f.end.is_accepted() {
            cx.event(EventKind::SafeState {
                vehicle: v,
                action,
                done: true,
                error: None,
            });
            SafeTask::Done
        } else if now - began_s > SAFE_MODE_PERSIST_S {
            let error = match &f.end {
                CommandEnd::NoAck { .. } => None,
                e => Some(e.to_string()),
            };
            cx.event(EventKind::SafeState {
                vehicle: v,
                action,
                done: false,
                error,
            });
            SafeTask::GaveUp
        } else {
            // Keep trying: the link may still be down (that may be why we are here).
            SafeTask::Pending {
                action,
                retry_after_s: now + SAFE_MODE_RETRY_S,
            }
        };
        self.finished()
    }
}

fn safe_mode(action: SafeAction) -> VehicleMode {
    match action {
        SafeAction::Hold => VehicleMode::Rover(RoverMode::Hold),
        SafeAction::Land => VehicleMode::Copter(CopterMode::Land),
        SafeAction::Loiter => VehicleMode::Copter(CopterMode::Loiter),
    }
}
