//! The flight: the executor (or `tandem identify`'s step sequence) stepped
//! every `controller.period_s` of vehicle time, its commands to the
//! vehicles, and the failsafes around it.
//!
//! Each tick: the mission's time limit; control lost (a vehicle out of
//! GUIDED or disarmed) ends the mission; stale or implausible telemetry
//! stops the UGV and holds the UAV (safe-state setpoints only, one per
//! period), resumes when fresh again within `failsafe.hold_then_land_s`,
//! else ends the mission and lands the UAV; otherwise one control step.
//!
//! In: the context, ticks, finished commands. Out: setpoints, commands,
//! [`StepRecord`]s, events, and [`Next::SafeEnd`] when the flight is over.

use super::commands::{CommandEnd, Finished};
use super::context::Context;
use super::events::EventKind;
use super::failsafe::{self, Staleness};
use super::startup::{arm_refusal_is_transient, needs_perception, ARM_RETRY_S};
use super::view::VehicleView;
use super::{Action, Next, Program, StepRecord};
use crate::avoid::trace::trace_arc;
use crate::core::control::LandedState;
use crate::executor::identify::{IdentifyAction, Sequence, SequenceEnd, UavSample};
use crate::executor::outcome::{CommandKind, FailReason, Outcome, PerVehicle, StopReason, Vehicle};
use crate::executor::{Executor, UavAction};
use crate::link::codec::CommandRequest;
use crate::link::frame::MissionFrame;

/// A UAV command is not re-sent within this (vehicle s) after it succeeded:
/// telemetry needs a moment to show its effect.
const COMMAND_COOLDOWN_S: f64 = 2.0;
/// A take-off is not asked for again within this (vehicle s): the copter
/// reports ON_GROUND while its motors spool up (2.3 s on ArduCopter 4.7).
const TAKEOFF_COOLDOWN_S: f64 = 5.0;

/// What flies once the vehicles are ready.
#[derive(Debug, Clone)]
enum FlightProgram {
    Mission(Box<Executor>),
    Identify(Box<Sequence>),
}

/// The flight's progress.
#[derive(Debug, Clone)]
pub(super) struct Flight {
    /// Run time of the mission's start (mission time 0).
    pub start_s: f64,
    pub next_tick_s: f64,
    program: FlightProgram,
    /// Since when, and what, is stale.
    stale_since: Option<(f64, Staleness)>,
    last_command_ok: Option<(CommandKind, f64)>,
    command_retry_after_s: f64,
    last_phase: Option<usize>,
    last_arc: Option<u64>,
}

impl Flight {
    pub fn new(cx: &Context) -> Flight {
        let now = cx.now_s;
        Flight {
            start_s: now,
            next_tick_s: now,
            program: match &cx.program {
                Program::Mission => {
                    FlightProgram::Mission(Box::new(Executor::new(cx.mission.clone())))
                }
                Program::Identify(plan) => {
                    FlightProgram::Identify(Box::new(Sequence::new(plan.clone())))
                }
            },
            stale_since: None,
            last_command_ok: None,
            command_retry_after_s: 0.0,
            last_phase: None,
            last_arc: None,
        }
    }

    /// The identification steps recorded so far (identify runs).
    pub fn identify_records(&self) -> Option<&[crate::executor::identify::Record]> {
        match &self.program {
            FlightProgram::Identify(seq) => Some(seq.records()),
            FlightProgram::Mission(_) => None,
        }
    }

    pub fn tick(&mut self, cx: &mut Context) -> Option<Next> {
        let now = cx.now_s;
        let period = cx.mission.controller.period_s;
        // Keep the period's grid; after a stall skip, never burst.
        self.next_tick_s = if now - self.next_tick_s > period {
            now + period
        } else {
            self.next_tick_s + period
        };
        let t_s = now - self.start_s;
        cx.estimate.predict(now);
        watch_landing_target(cx);
        let limit_s = cx.mission.failsafe.max_mission_s;
        if t_s > limit_s {
            return Some(Next::SafeEnd {
                end: Ok(Outcome::Failed(FailReason::MaxDuration { limit_s })),
                land_uav: true,
            });
        }
        // Someone else took a vehicle, or it disarmed under us.
        let unused = VehicleView::default();
        let ugv = if cx.uses(Vehicle::Ugv) {
            cx.view(Vehicle::Ugv)
        } else {
            &unused
        };
        if let Some(reason) = failsafe::control_lost(ugv, cx.view(Vehicle::Uav)) {
            return Some(Next::SafeEnd {
                end: Ok(Outcome::Failed(reason)),
                land_uav: failsafe::uav_in_guided(cx.view(Vehicle::Uav)),
            });
        }
        let views = PerVehicle::new(cx.view(Vehicle::Ugv), cx.view(Vehicle::Uav));
        let perception_silent = needs_perception(cx)
            && cx
                .perception
                .silent(now, cx.mission.failsafe.perception_timeout_s);
        let used = cx.used();
        if let Some(stale) =
            failsafe::staleness(&views, &used, perception_silent, &cx.mission.failsafe, now)
        {
            return self.hold_while_stale(cx, stale);
        }
        if let Some((since, _)) = self.stale_since.take() {
            cx.event(EventKind::TelemetryBack {
                after_s: now - since,
            });
            tracing::info!("telemetry back after {:.1} s; resuming", now - since);
        }
        let frame = cx.frame?;
        match &mut self.program {
            FlightProgram::Identify(seq) => {
                let action = identify_step(cx, seq, &frame, t_s)?;
                match action {
                    Ok(a) => self.uav_action(cx, a),
                    Err(end) => {
                        cx.identify_records = seq.records().to_vec();
                        return Some(end);
                    }
                }
                None
            }
            FlightProgram::Mission(_) => self.control_step(cx, &frame, t_s),
        }
    }

    /// Stale telemetry: the UGV stopped, the UAV holding, until it is fresh
    /// again or `failsafe.hold_then_land_s` has passed.
    fn hold_while_stale(&mut self, cx: &mut Context, stale: Staleness) -> Option<Next> {
        let now = cx.now_s;
        if self.stale_since.is_none() {
            say_stale(cx, &stale);
            self.stale_since = Some((now, stale.clone()));
        }
        let since = self.stale_since.as_ref().map_or(now, |s| s.0);
        // Safe-state setpoints only, one per period.
        if cx.uses(Vehicle::Ugv) {
            cx.send_ugv_setpoint(0.0, 0.0);
        }
        if cx.view(Vehicle::Uav).landed() == Some(LandedState::InAir) {
            cx.send_uav_hover();
        }
        let stale_for = now - since;
        if stale_for <= cx.mission.failsafe.hold_then_land_s {
            return None;
        }
        let views = PerVehicle::new(cx.view(Vehicle::Ugv), cx.view(Vehicle::Uav));
        let reason = stale.reason(&views, stale_for, &cx.mission.failsafe);
        Some(Next::SafeEnd {
            end: Ok(Outcome::Failed(reason)),
            land_uav: true,
        })
    }

    /// One step of the mission's executor, recorded, and its commands sent.
    fn control_step(&mut self, cx: &mut Context, frame: &MissionFrame, t_s: f64) -> Option<Next> {
        let obs = cx.observe(frame, t_s)?;
        let FlightProgram::Mission(executor) = &mut self.program else {
            return None;
        };
        let step = executor.step(&obs);
        let platform_centre_m = executor.platform_centre(&obs.ugv);
        let new_arc = match executor.active_arc() {
            Some(arc) if self.last_arc != Some(arc.seq) => {
                self.last_arc = Some(arc.seq);
                Some(trace_arc(arc, t_s))
            }
            _ => None,
        };
        if self.last_phase != Some(step.phase_index) {
            self.last_phase = Some(step.phase_index);
            cx.event(EventKind::Phase {
                index: step.phase_index,
                phase: step.phase,
            });
        }
        let outcome = step.outcome.clone();
        let (ugv, uav) = (step.ugv, step.uav);
        cx.actions.push_back(Action::Step(Box::new(StepRecord {
            obs,
            step,
            platform_centre_m,
            new_arc,
        })));
        if let Some(o) = outcome {
            return Some(Next::SafeEnd {
                end: Ok(o),
                land_uav: false,
            });
        }
        cx.send_ugv_setpoint(ugv.speed_mps, ugv.turn_rate_radps);
        self.uav_action(cx, uav);
        None
    }

    /// A UAV action: a setpoint goes out at once; a command is queued
    /// unless one is in flight or the same one just succeeded.
    fn uav_action(&mut self, cx: &mut Context, action: UavAction) {
        let request = match action {
            UavAction::None => return,
            UavAction::Velocity(c) => return cx.send_uav_velocity(c.velocity, c.yaw_rate_radps),
            UavAction::Trajectory(t) => return cx.send_uav_trajectory(&t),
            UavAction::Arm => CommandRequest::Arm,
            UavAction::TakeOff { altitude_m } => CommandRequest::Takeoff { altitude_m },
            UavAction::Disarm => CommandRequest::Disarm { force: false },
        };
        let Some(kind) = command_kind(&request) else {
            return;
        };
        if cx.vehicles.uav.commands.busy() || self.cooling(cx.now_s, kind) {
            return;
        }
        cx.command(Vehicle::Uav, request);
    }

    /// Whether `kind` succeeded too recently to ask again, or a refused
    /// arm waits for its retry.
    fn cooling(&self, now_s: f64, kind: CommandKind) -> bool {
        let cooldown_s = match kind {
            // ArduCopter stays ON_GROUND for its 2.3 s motor spool-up after
            // accepting a take-off (measured).
            CommandKind::TakeOff => TAKEOFF_COOLDOWN_S,
            _ => COMMAND_COOLDOWN_S,
        };
        self.last_command_ok
            .is_some_and(|(k, t)| k == kind && now_s - t < cooldown_s)
            || now_s < self.command_retry_after_s
    }

    pub fn on_command(&mut self, cx: &mut Context, v: Vehicle, f: Finished) -> Option<Next> {
        let now = cx.now_s;
        let kind = command_kind(&f.request)?;
        if f.end.is_accepted() {
            self.last_command_ok = Some((kind, now));
            return None;
        }
        if f.end == CommandEnd::Abandoned {
            return None;
        }
        // A retry whose first attempt worked but whose ack was lost is
        // refused by the vehicle (it already took off): the telemetry, not
        // the last ack, says what happened.
        if already_done(kind, cx.view(v)) {
            cx.event(EventKind::DoneDespiteError {
                vehicle: v,
                command: kind,
                error: f.end.to_string(),
            });
            self.last_command_ok = Some((kind, now));
            return None;
        }
        if kind == CommandKind::Arm && arm_refusal_is_transient(cx.view(v), &f.end) {
            cx.event(EventKind::ArmNotYet {
                vehicle: v,
                error: f.end.to_string(),
            });
            self.command_retry_after_s = now + ARM_RETRY_S;
            return None;
        }
        Some(Next::SafeEnd {
            end: Ok(Outcome::Failed(FailReason::Command {
                vehicle: v,
                command: kind,
                error: f.end.to_string(),
            })),
            land_uav: failsafe::uav_in_guided(cx.view(Vehicle::Uav)),
        })
    }
}

/// The first moment of staleness, said as events and in the log.
fn say_stale(cx: &mut Context, stale: &Staleness) {
    for v in &stale.vehicles {
        if let Some(what) = cx.view(*v).implausible.as_ref() {
            let what = what.value.clone();
            cx.event(EventKind::TelemetryImplausible { vehicle: *v, what });
        }
    }
    if stale.perception {
        cx.event(EventKind::PerceptionStale);
        tracing::warn!("the perception source is silent: stopping the UGV, holding the UAV");
    }
    if !stale.vehicles.is_empty() {
        cx.event(EventKind::TelemetryStale {
            vehicles: stale.vehicles.clone(),
        });
        tracing::warn!(
            "telemetry stale from {}: stopping the UGV, holding the UAV",
            crate::executor::outcome::join(&stale.vehicles)
        );
    }
}

/// An event when the landing target comes into sight or is lost.
fn watch_landing_target(cx: &mut Context) {
    if !cx.mission.relative.uses_target() {
        return;
    }
    let lost_s = cx.mission.relative.target_lost_s;
    let relative = cx.estimate.relative();
    let in_sight = relative
        .last_target_t_s()
        .is_some_and(|t| cx.now_s - t <= lost_s);
    if in_sight != cx.estimate.target_in_sight {
        let sigma_h_m = relative.sigma_h_m();
        cx.estimate.target_in_sight = in_sight;
        cx.event(EventKind::LandingTarget {
            seen: in_sight,
            sigma_h_m,
        });
    }
}

/// One period of `tandem identify`: the UAV's state to the step sequence.
/// `None`: no state yet; `Some(Ok)`: the UAV's action; `Some(Err)`: the
/// sequence is over.
fn identify_step(
    cx: &mut Context,
    seq: &mut Sequence,
    frame: &MissionFrame,
    t_s: f64,
) -> Option<Result<UavAction, Next>> {
    let uav = cx.view(Vehicle::Uav);
    let (Some(position), Some(yaw)) = (uav.position_in(frame), uav.yaw_enu()) else {
        return None;
    };
    let sample = UavSample {
        t_s,
        position,
        velocity: uav.velocity_enu().unwrap_or_default(),
        yaw_rad: yaw.0,
        yaw_rate_radps: uav.yaw_rate_enu_radps().unwrap_or(0.0),
        armed: uav.armed() == Some(true),
        landed: uav.landed().unwrap_or(LandedState::OnGround),
    };
    let before = seq.stage();
    let action = seq.step(&sample);
    if seq.stage() != before {
        cx.event(EventKind::IdentifyStage { stage: seq.stage() });
    }
    Some(match action {
        IdentifyAction::Nothing => Ok(UavAction::None),
        IdentifyAction::Arm => Ok(UavAction::Arm),
        IdentifyAction::TakeOff { altitude_m } => Ok(UavAction::TakeOff { altitude_m }),
        IdentifyAction::Velocity(command) => Ok(UavAction::Velocity(command)),
        IdentifyAction::Done(end) => Err(Next::SafeEnd {
            end: Ok(match end {
                SequenceEnd::Completed => Outcome::Completed,
                SequenceEnd::Stopped { why } => Outcome::Stopped(StopReason::Limit { why }),
            }),
            land_uav: true,
        }),
    })
}

fn command_kind(request: &CommandRequest) -> Option<CommandKind> {
    match request {
        CommandRequest::Arm => Some(CommandKind::Arm),
        CommandRequest::Takeoff { .. } => Some(CommandKind::TakeOff),
        CommandRequest::Disarm { .. } => Some(CommandKind::Disarm),
        _ => None,
    }
}

/// Whether the UAV's telemetry shows the effect of a command already.
fn already_done(kind: CommandKind, uav: &VehicleView) -> bool {
    match kind {
        CommandKind::Arm => uav.armed() == Some(true),
        CommandKind::TakeOff => matches!(
            uav.landed(),
            Some(LandedState::Takeoff | LandedState::InAir)
        ),
        CommandKind::Disarm => uav.armed() == Some(false),
    }
}
