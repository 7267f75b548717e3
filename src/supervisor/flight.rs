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
use super::events::{BatteryAction, EventKind};
use super::failsafe::{self, Staleness};
use super::startup::{arm_refusal_is_transient, needs_perception, ARM_RETRY_S};
use super::view::VehicleView;
use super::{Action, Next, Program, StepRecord};
use crate::avoid::trace::trace_arc;
use crate::core::control::LandedState;
use crate::executor::identify::{IdentifyAction, Sequence, SequenceEnd, UavSample};
use crate::executor::outcome::{CommandKind, FailReason, Outcome, PerVehicle, StopReason, Vehicle};
use crate::executor::{Executor, UavAction};
use crate::link::codec::{
    AckResult, CommandRequest, CopterMode, OperatorCommand, OperatorRequest, RoverMode, VehicleMode,
};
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
    /// What paused the formation, while it is paused.
    paused_by: Option<PausedBy>,
    /// Since when the operator's RTL flies the UAV (run time).
    uav_rtl_since_s: Option<f64>,
    /// The battery failsafe's recall happened.
    battery_recalled: bool,
    /// The UAV's home as last moved (mission frame), and when.
    home: HomeFollow,
    /// The phase whose touchdown was said.
    landed_said: Option<usize>,
}

/// What paused the formation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PausedBy {
    /// MAV_CMD_DO_PAUSE_CONTINUE: a continue resumes.
    Command,
    /// The UGV in HOLD: back in GUIDED resumes.
    UgvHold,
    /// The UAV's own RTL: back in GUIDED resumes.
    UavRtl,
}

/// The UAV's home following the UGV (`failsafe.uav_home_follows_ugv`).
#[derive(Debug, Clone, Default)]
struct HomeFollow {
    last: Option<(f64, nalgebra::Vector2<f64>)>,
    refused_said: bool,
}

/// The home moves when the platform has moved this far from it (m; the
/// issue asked for 1 m: the copter's home read back was then 0.88 m from
/// the UGV at worst, too near the 1 m it must keep) …
pub const HOME_MOVE_M: f64 = 0.5;
/// … at most this often (vehicle s).
pub const HOME_PERIOD_S: f64 = 1.0;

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
            paused_by: None,
            uav_rtl_since_s: None,
            battery_recalled: false,
            home: HomeFollow::default(),
            landed_said: None,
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
        // Someone else took a vehicle, or it disarmed under us; the
        // operator's HOLD on the UGV pauses, an RTL on the UAV recalls it.
        let unused = VehicleView::default();
        let ugv = if cx.uses(Vehicle::Ugv) {
            cx.view(Vehicle::Ugv)
        } else {
            &unused
        };
        let flies_mission = matches!(self.program, FlightProgram::Mission(_));
        let (ugv_hold, uav_rtl) = match flies_mission {
            true => failsafe::operator_modes(ugv, cx.view(Vehicle::Uav)),
            false => (false, false),
        };
        let mut allowed = Vec::new();
        if ugv_hold {
            allowed.push(failsafe::OperatorMode::UgvHold);
        }
        if uav_rtl || self.uav_rtl_since_s.is_some() {
            allowed.push(failsafe::OperatorMode::UavRtl);
        }
        if let Some(mut reason) = failsafe::control_lost(ugv, cx.view(Vehicle::Uav), &allowed) {
            if let FailReason::LeftGuided { vehicle, by, .. } = &mut reason {
                *by = cx.taken_by(*vehicle);
            }
            return Some(Next::SafeEnd {
                end: Ok(Outcome::Failed(reason)),
                land_uav: failsafe::uav_in_guided(cx.view(Vehicle::Uav)),
            });
        }
        // A ground station's setpoint, arm/disarm or sticks: two pilots at once.
        for v in cx.used() {
            if let Some(by) = cx.fought_by(v) {
                return Some(Next::SafeEnd {
                    end: Ok(Outcome::Failed(FailReason::TakenByGroundStation {
                        vehicle: v,
                        by,
                    })),
                    land_uav: failsafe::uav_in_guided(cx.view(Vehicle::Uav)),
                });
            }
        }
        if flies_mission {
            if let Some(next) = self.operator_modes(cx, t_s, ugv_hold, uav_rtl) {
                return Some(next);
            }
            if let Some(next) = self.battery(cx, t_s) {
                return Some(next);
            }
            self.follow_home(cx);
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
        if step.contact && self.landed_said != Some(step.phase_index) {
            self.landed_said = Some(step.phase_index);
            let uav = obs.uav.state.position.0.xy();
            cx.event(EventKind::Landed {
                offset_m: (uav - platform_centre_m).norm(),
                ugv_speed_mps: obs.ugv.speed_mps.abs(),
            });
        }
        cx.operator.figures = Some(super::operator::Figures {
            formation_error_m: step.uav_formation_error_m,
            path_error_m: step.path_error_m,
            ugv_speed_mps: obs.ugv.speed_mps,
            phase_number: step.phase_index + 1,
        });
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
        // In its own RTL the UAV is the firmware's, not ours.
        if self.uav_rtl_since_s.is_none() {
            self.uav_action(cx, uav);
        }
        None
    }

    /// A ground station's command to tandem, answered; the mission's end
    /// when it was a NAV_LAND.
    pub fn on_operator(
        &mut self,
        cx: &mut Context,
        request: &OperatorRequest,
        command: OperatorCommand,
    ) -> Option<Next> {
        use crate::executor::Refused;
        let t_s = cx.now_s - self.start_s;
        let who = format!("the ground station of system {}", request.from_system);
        let FlightProgram::Mission(ex) = &mut self.program else {
            let why = "tandem identify takes no operator commands: Ctrl-C ends it safely";
            cx.answer(request, AckResult::Denied, Some(why.into()));
            return None;
        };
        let refused = |cx: &mut Context, r: Refused| match r {
            Refused::NotNow(why) => cx.answer(request, AckResult::TemporarilyRejected, Some(why)),
            Refused::Never(why) => cx.answer(request, AckResult::Denied, Some(why)),
        };
        match command {
            OperatorCommand::Pause => match ex.pause(t_s) {
                Ok(()) => {
                    cx.answer(request, AckResult::Accepted, None);
                    if self.paused_by.is_none() {
                        self.paused_by = Some(PausedBy::Command);
                        cx.event(EventKind::Paused { by: who });
                    }
                }
                Err(r) => refused(cx, r),
            },
            OperatorCommand::Continue => match self.paused_by {
                Some(PausedBy::UgvHold) => refused(
                    cx,
                    Refused::NotNow(
                        "the UGV is in HOLD: switch it back to GUIDED to continue".into(),
                    ),
                ),
                Some(PausedBy::UavRtl) => refused(
                    cx,
                    Refused::NotNow(
                        "the UAV flies its own RTL: switch it back to GUIDED to continue".into(),
                    ),
                ),
                Some(PausedBy::Command) | None => match ex.resume(t_s) {
                    Ok(after_s) => {
                        self.paused_by = None;
                        cx.answer(request, AckResult::Accepted, None);
                        cx.event(EventKind::Resumed { after_s, by: who });
                    }
                    Err(r) => refused(cx, r),
                },
            },
            OperatorCommand::Recall => match ex.recall() {
                Ok(()) => {
                    cx.answer(request, AckResult::Accepted, None);
                    cx.event(EventKind::Recalled { by: who });
                }
                Err(r) => refused(cx, r),
            },
            OperatorCommand::Land => {
                cx.answer(request, AckResult::Accepted, None);
                return Some(Next::SafeEnd {
                    end: Ok(Outcome::Stopped(StopReason::Operator {
                        what: format!("NAV_LAND from {who}"),
                    })),
                    land_uav: true,
                });
            }
        }
        None
    }

    /// The operator's modes: the UGV's HOLD pauses the formation and
    /// GUIDED continues it; the UAV's RTL stops the UGV (its home is the
    /// UGV's place) and ends the mission once the UAV is down, and GUIDED
    /// in the air takes it back.
    fn operator_modes(
        &mut self,
        cx: &mut Context,
        t_s: f64,
        ugv_hold: bool,
        uav_rtl: bool,
    ) -> Option<Next> {
        let FlightProgram::Mission(ex) = &mut self.program else {
            return None;
        };
        let ugv_guided =
            cx.view(Vehicle::Ugv).mode() == Some(VehicleMode::Rover(RoverMode::Guided));
        if ugv_hold && self.paused_by.is_none() {
            self.paused_by = Some(PausedBy::UgvHold);
            ex.pause_forced(t_s);
            let by = match cx.taken_by(Vehicle::Ugv) {
                Some(who) => format!("the UGV's HOLD ({who})"),
                None => "the UGV's HOLD".into(),
            };
            cx.event(EventKind::Paused { by });
        } else if ugv_guided && self.paused_by == Some(PausedBy::UgvHold) {
            self.paused_by = None;
            if let Ok(after_s) = ex.resume(t_s) {
                let by = "the UGV back in GUIDED".into();
                cx.event(EventKind::Resumed { after_s, by });
            }
        }
        let uav = cx.view(Vehicle::Uav);
        if uav_rtl && self.uav_rtl_since_s.is_none() {
            self.uav_rtl_since_s = Some(cx.now_s);
            if self.paused_by.is_none() {
                self.paused_by = Some(PausedBy::UavRtl);
            }
            ex.pause_forced(t_s);
            let by = match cx.taken_by(Vehicle::Uav) {
                Some(who) => format!("its RTL ({who})"),
                None => "its RTL (the operator's switch or its own failsafe)".into(),
            };
            cx.event(EventKind::Recalled { by });
        } else if let Some(since) = self.uav_rtl_since_s {
            let back_in_guided = uav.mode() == Some(VehicleMode::Copter(CopterMode::Guided))
                && uav.landed() == Some(LandedState::InAir);
            let down = uav.armed() == Some(false) || uav.landed() == Some(LandedState::OnGround);
            if back_in_guided {
                self.uav_rtl_since_s = None;
                if self.paused_by == Some(PausedBy::UavRtl) {
                    self.paused_by = None;
                    if let FlightProgram::Mission(ex) = &mut self.program {
                        if let Ok(after_s) = ex.resume(t_s) {
                            let by = "the UAV back in GUIDED".into();
                            cx.event(EventKind::Resumed { after_s, by });
                        }
                    }
                }
            } else if down {
                let what = format!(
                    "the UAV's RTL brought it down after {:.1} s",
                    cx.now_s - since
                );
                return Some(Next::SafeEnd {
                    end: Ok(Outcome::Stopped(StopReason::Operator { what })),
                    land_uav: false,
                });
            }
        }
        None
    }

    /// The battery failsafe: at `uav_battery_return_pct` the UAV is
    /// recalled once, at `uav_battery_land_pct` it lands where it is.
    fn battery(&mut self, cx: &mut Context, _t_s: f64) -> Option<Next> {
        let uav = cx.view(Vehicle::Uav);
        let flying = uav.landed() == Some(LandedState::InAir);
        let pct = uav.sys_status.as_ref().and_then(|s| s.value.battery_pct)?;
        if !flying {
            return None;
        }
        let f = cx.mission.failsafe;
        if pct <= f.uav_battery_land_pct {
            cx.event(EventKind::BatteryLow {
                remaining_pct: pct,
                action: BatteryAction::Land,
            });
            return Some(Next::SafeEnd {
                end: Ok(Outcome::Failed(FailReason::UavBattery {
                    remaining_pct: pct,
                    land_pct: f.uav_battery_land_pct,
                })),
                land_uav: true,
            });
        }
        if pct <= f.uav_battery_return_pct && !self.battery_recalled {
            self.battery_recalled = true;
            cx.event(EventKind::BatteryLow {
                remaining_pct: pct,
                action: BatteryAction::Return,
            });
            let FlightProgram::Mission(ex) = &mut self.program else {
                return None;
            };
            match ex.recall() {
                Ok(()) => cx.event(EventKind::Recalled {
                    by: format!("its battery ({pct:.0} %)"),
                }),
                // No landing to go to: land where it is rather than fly on.
                Err(_) => {
                    return Some(Next::SafeEnd {
                        end: Ok(Outcome::Failed(FailReason::UavBattery {
                            remaining_pct: pct,
                            land_pct: f.uav_battery_return_pct,
                        })),
                        land_uav: true,
                    })
                }
            }
        }
        None
    }

    /// While the UAV flies, its home follows the platform (moved by more
    /// than [`HOME_MOVE_M`], at most every [`HOME_PERIOD_S`]), so that the
    /// copter's own RTL goes to the UGV.
    fn follow_home(&mut self, cx: &mut Context) {
        if !cx.mission.failsafe.uav_home_follows_ugv
            || cx.view(Vehicle::Uav).landed() != Some(LandedState::InAir)
            || cx.vehicles.uav.commands.busy()
        {
            return;
        }
        let Some(frame) = cx.frame else { return };
        let Some(ugv) = cx.ugv_now(&frame) else {
            return;
        };
        let centre = crate::executor::platform_centre(&cx.mission, &ugv);
        let now = cx.now_s;
        if let Some((at_s, last)) = self.home.last {
            if now - at_s < HOME_PERIOD_S || (centre - last).norm() <= HOME_MOVE_M {
                return;
            }
        }
        // At the UGV's EKF origin's altitude: the ground the UGV stands on.
        let at = frame.enu_to_geo(crate::core::frames::Enu::new(centre.x, centre.y, 0.0));
        self.home.last = Some((now, centre));
        cx.command(Vehicle::Uav, CommandRequest::SetHome { at });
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
        if matches!(f.request, CommandRequest::SetHome { .. }) {
            // A refused home costs the firmware's RTL its target, not the mission.
            if !f.end.is_accepted() && f.end != CommandEnd::Abandoned && !self.home.refused_said {
                self.home.refused_said = true;
                cx.event(EventKind::HomeNotMoved {
                    error: f.end.to_string(),
                });
            }
            return None;
        }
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
