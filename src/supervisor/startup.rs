//! The start-up, as the firmware needs it: both HEARTBEATs (and the right
//! vehicle types), the streams the mission needs (a refused one fails the
//! start only if the mission needs it), both EKF origins, a *valid* position
//! (a LOCAL_POSITION_NED after the origin, and EKF_STATUS_REPORT saying the
//! absolute position is good when the vehicle sends it), arming possible
//! (SYS_STATUS's pre-arm bit, when reported) with the firmware's words shown
//! as they come, the pre-flight check, GUIDED on both, the UGV armed (an
//! arm refused for a reason that clears by itself is retried). Beside it,
//! never holding it up, the vehicles' GCS-failsafe parameters are read and
//! judged ([`super::param_check`]).
//!
//! In: the context, ticks and finished commands. Out: commands, events and,
//! when the vehicles are ready, [`Next::Fly`]; a [`StartError`] naming what
//! is missing when they are not within `startup_timeout_s`.

use super::commands::{CommandEnd, Finished};
use super::context::Context;
use super::events::{printable, EventKind};
use super::param_check::ParamCheck;
use super::view::VehicleView;
use super::{Next, Program, StartError, REFUSED_SIGNING_GRACE_S, SAID_MAX_CHARS};
use crate::core::control::{LandedState, UgvState};
use crate::executor::{self, outcome::Vehicle};
use crate::link::codec::{
    self, CommandRequest, CommandResult, CopterMode, RoverMode, TelemetryMessage, VehicleMode,
    VehicleType,
};
use crate::link::frame::MissionFrame;
use crate::mission::{Mission, OffsetEstimation, UavStart};

/// The start-up re-checks its list this often (vehicle s).
const STARTUP_TICK_S: f64 = 0.2;
/// GPS_GLOBAL_ORIGIN is asked for again this often until it comes (s).
const ORIGIN_REQUEST_PERIOD_S: f64 = 2.0;
/// A position older than this does not count as "valid now" at start-up (s).
const STARTUP_POSITION_FRESH_S: f64 = 2.0;
/// A needed stream refused and not seen for this long fails the start (s).
const REFUSED_STREAM_GRACE_S: f64 = 10.0;
/// A transient arming refusal is retried after this (vehicle s).
pub(super) const ARM_RETRY_S: f64 = 2.0;
/// The UGV's HEARTBEAT shows it armed within this after the ack (s).
const ARMED_HEARTBEAT_S: f64 = 3.0;
/// Telemetry streams asked for, as a multiple of the control rate: two
/// reports per period keep the observation at most half a period old.
const STREAMS_PER_PERIOD: f64 = 2.0;
/// Slow streams (Hz): states that change seldom.
const STATE_HZ: f64 = 5.0;
const STATUS_HZ: f64 = 2.0;
/// A position that jumped during the start-up must be steady this long
/// (vehicle s) before the mission starts.
pub const STARTUP_STEADY_S: f64 = 3.0;

/// Where the start-up is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StartStep {
    Checklist,
    Guided,
    ArmUgv,
    /// Arm accepted at this time: waiting for the HEARTBEAT to show it.
    ArmedWait(f64),
}

/// A stream a vehicle refused.
#[derive(Debug, Clone)]
struct RefusedStream {
    vehicle: Vehicle,
    message: TelemetryMessage,
    at_s: f64,
    error: String,
}

/// The start-up's progress.
#[derive(Debug, Clone)]
pub(super) struct Startup {
    began_s: f64,
    pub next_tick_s: f64,
    streams_asked: [bool; 2],
    refused: Vec<RefusedStream>,
    origin_asked_s: [Option<f64>; 2],
    step: StartStep,
    last_missing: Vec<String>,
    arm_after_s: f64,
    /// When both vehicles had been heard: the readiness deadline counts from it.
    heard_both_s: Option<f64>,
    /// The vehicles' GCS-failsafe parameters, read alongside.
    params: ParamCheck,
}

fn slot(v: Vehicle) -> usize {
    match v {
        Vehicle::Ugv => 0,
        Vehicle::Uav => 1,
    }
}

impl Startup {
    pub fn new() -> Startup {
        Startup {
            began_s: 0.0,
            next_tick_s: 0.0,
            streams_asked: [false; 2],
            refused: Vec::new(),
            origin_asked_s: [None; 2],
            step: StartStep::Checklist,
            last_missing: Vec::new(),
            arm_after_s: 0.0,
            heard_both_s: None,
            params: ParamCheck::default(),
        }
    }

    /// The start-up is over and the flight begins: the parameter check ends
    /// with what has answered.
    pub fn end(&mut self, cx: &mut Context) {
        self.params.conclude(cx);
    }

    pub fn tick(&mut self, cx: &mut Context) -> Option<Next> {
        let now = cx.now_s;
        self.next_tick_s = now + STARTUP_TICK_S;
        if let Some(next) = self.check_links(cx) {
            return Some(next);
        }
        self.params.tick(cx);
        let ugv_armed = cx.view(Vehicle::Ugv).armed() == Some(true);
        let next = match self.step {
            StartStep::Checklist => self.checklist(cx),
            StartStep::ArmUgv | StartStep::ArmedWait(_) if ugv_armed => Some(Next::Fly),
            StartStep::ArmUgv => {
                if now >= self.arm_after_s && !cx.vehicles.ugv.commands.busy() {
                    cx.command(Vehicle::Ugv, CommandRequest::Arm);
                }
                None
            }
            StartStep::ArmedWait(since) => {
                if now - since > ARMED_HEARTBEAT_S {
                    // Accepted but not shown: ask again.
                    self.step = StartStep::ArmUgv;
                }
                None
            }
            StartStep::Guided => None,
        };
        next.or_else(|| self.deadline(cx))
    }

    /// The vehicles are heard, are what they should be, and send what the
    /// mission needs.
    fn check_links(&mut self, cx: &mut Context) -> Option<Next> {
        let now = cx.now_s;
        for v in cx.used() {
            let Some(hb) = cx.view(v).heartbeat else {
                continue;
            };
            let (ok, expected) = match v {
                Vehicle::Ugv => (
                    hb.value.vehicle_type == VehicleType::Rover,
                    "a ground rover (ArduRover)",
                ),
                Vehicle::Uav => (
                    hb.value.vehicle_type == VehicleType::Copter,
                    "a multicopter (ArduCopter)",
                ),
            };
            if !ok {
                return Some(Next::Finish(Err(StartError::WrongVehicle {
                    vehicle: v,
                    found: format!("{:?}", hb.value.vehicle_type),
                    expected,
                    key: v.connection_key(),
                })));
            }
            if !self.streams_asked[slot(v)] {
                self.streams_asked[slot(v)] = true;
                for (message, rate_hz, _) in streams(&cx.mission, v) {
                    cx.command(v, CommandRequest::SetMessageInterval { message, rate_hz });
                }
                // The ground stations' map: tandem owns the stream rates (the
                // router keeps their rate requests from the vehicles).
                // Its home read back while it flies: does it follow the UGV?
                if v == Vehicle::Uav && cx.mission.failsafe.uav_home_follows_ugv {
                    let message = TelemetryMessage::HomePosition;
                    let rate_hz = HOME_READBACK_HZ;
                    cx.command(v, CommandRequest::SetMessageInterval { message, rate_hz });
                }
                if cx.operator.attached {
                    let message = TelemetryMessage::GlobalPositionInt;
                    let rate_hz = GCS_POSITION_HZ;
                    cx.command(v, CommandRequest::SetMessageInterval { message, rate_hz });
                }
            }
        }
        let unheard: Vec<Vehicle> = cx
            .used()
            .into_iter()
            .filter(|v| cx.view(*v).heartbeat.is_none())
            .collect();
        // Unheard because signing refuses all it sends: say so now.
        for v in &unheard {
            if let Some(r) = cx.refused.of(*v) {
                if now - r.first_s > REFUSED_SIGNING_GRACE_S {
                    return Some(Next::Finish(Err(StartError::SigningRefused {
                        vehicle: *v,
                        refusal: r.last,
                        count: r.count,
                    })));
                }
            }
        }
        match unheard.first() {
            None => {
                self.heard_both_s.get_or_insert(now);
            }
            Some(v) if now - self.began_s > cx.config.connect_timeout_s => {
                return Some(Next::Finish(Err(StartError::NoHeartbeat {
                    vehicle: *v,
                    timeout_s: cx.config.connect_timeout_s,
                    key: v.connection_key(),
                })));
            }
            Some(_) => {}
        }
        // A needed stream refused and still absent.
        for r in &self.refused {
            if needs(&cx.mission, r.vehicle, r.message)
                && !seen(cx, r.vehicle, r.message)
                && now - r.at_s > REFUSED_STREAM_GRACE_S
            {
                return Some(Next::Finish(Err(StartError::StreamRefused {
                    vehicle: r.vehicle,
                    message: r.message.name(),
                    error: r.error.clone(),
                    hint: stream_hint(r.message),
                })));
            }
        }
        None
    }

    /// Once both are heard, the vehicles have `startup_timeout_s` to get ready.
    fn deadline(&self, cx: &Context) -> Option<Next> {
        let heard_s = self.heard_both_s?;
        if cx.now_s - heard_s <= cx.config.startup_timeout_s {
            return None;
        }
        let mut missing = self.missing(cx);
        if missing.is_empty() {
            missing.push(match self.step {
                StartStep::Guided => "both vehicles in GUIDED".to_string(),
                _ => "the UGV armed".to_string(),
            });
        }
        Some(Next::Finish(Err(StartError::NotReady {
            timeout_s: cx.config.startup_timeout_s,
            missing,
        })))
    }

    /// Asks for what has not come, says what is still missing, and once
    /// nothing is: anchors the mission frame, checks, asks for GUIDED.
    /// `Some` only when the start-up ends here.
    fn checklist(&mut self, cx: &mut Context) -> Option<Next> {
        let now = cx.now_s;
        // Ask for each origin until it comes.
        for v in cx.used() {
            let view = cx.view(v);
            if view.heartbeat.is_none() || view.ekf_origin.is_some() {
                continue;
            }
            let request = CommandRequest::RequestMessage {
                message: TelemetryMessage::GpsGlobalOrigin,
            };
            let asked = self.origin_asked_s[slot(v)];
            if asked.is_none_or(|t| now - t >= ORIGIN_REQUEST_PERIOD_S)
                && !cx.vehicles[v].commands.has(&request)
            {
                self.origin_asked_s[slot(v)] = Some(now);
                cx.command(v, request);
            }
        }
        let missing = self.missing(cx);
        if missing != self.last_missing {
            self.last_missing = missing.clone();
            if !missing.is_empty() {
                cx.event(EventKind::StartupWaiting {
                    missing: missing.clone(),
                });
            }
        }
        if !missing.is_empty() {
            return None;
        }
        // A jump during the start-up that has been steady since is past:
        // the flight starts with a clean record (the count stays).
        for v in cx.used() {
            if let Some(why) = cx.vehicles[v].view.implausible.take() {
                cx.event(EventKind::TelemetryImplausible {
                    vehicle: v,
                    what: format!("{} during the start-up; steady since", why.value),
                });
            }
        }
        // Everything reported: anchor the frame (the UGV's origin, or the
        // UAV's when it flies alone), check, GUIDED.
        let anchor = if cx.uses(Vehicle::Ugv) {
            Vehicle::Ugv
        } else {
            Vehicle::Uav
        };
        let origin = cx.view(anchor).ekf_origin?;
        let frame = match MissionFrame::new(origin.value) {
            Ok(f) => f,
            Err(e) => return Some(Next::Finish(Err(StartError::Frame(e.to_string())))),
        };
        cx.frame = Some(frame);
        let check = match cx.program {
            Program::Mission => preflight_check(
                &cx.mission,
                cx.view(Vehicle::Ugv),
                cx.view(Vehicle::Uav),
                &frame,
            ),
            Program::Identify(_) => identify_preflight(cx.view(Vehicle::Uav)),
        };
        if let Err(why) = check {
            return Some(Next::Finish(Err(StartError::PreFlight(why))));
        }
        self.step = StartStep::Guided;
        for v in cx.used() {
            cx.command(v, CommandRequest::SetMode(guided_mode(v)));
        }
        None
    }

    /// What the start-up still waits for, one phrase each.
    pub fn missing(&self, cx: &Context) -> Vec<String> {
        let mut missing: Vec<String> = self
            .refused
            .iter()
            .filter(|r| needs(&cx.mission, r.vehicle, r.message) && !seen(cx, r.vehicle, r.message))
            .map(|r| format!("{}: {} (refused)", r.vehicle, r.message.name()))
            .collect();
        if needs_perception(cx) && !cx.perception.ever_heard() {
            missing.push(
                "perception: no HEARTBEAT or obstacle report from the perception source yet \
                 (avoidance is on; set perception.required = false for a source that is silent \
                 while it sees nothing)"
                    .into(),
            );
        }
        for v in cx.used() {
            vehicle_missing(cx, v, &mut missing);
        }
        missing
    }

    pub fn on_command(&mut self, cx: &mut Context, v: Vehicle, f: Finished) -> Option<Next> {
        let now = cx.now_s;
        match (f.request, &f.end) {
            (CommandRequest::SetMessageInterval { .. }, CommandEnd::Accepted) => None,
            (CommandRequest::SetMessageInterval { message, .. }, end) => {
                let error = end.to_string();
                cx.event(EventKind::StreamRefused {
                    vehicle: v,
                    message: message.name().into(),
                    needed: needs(&cx.mission, v, message),
                    error: error.clone(),
                });
                self.refused.push(RefusedStream {
                    vehicle: v,
                    message,
                    at_s: now,
                    error,
                });
                None
            }
            // The origin request is repeated until the origin comes.
            (CommandRequest::RequestMessage { .. }, _) => None,
            (CommandRequest::SetMode(_), CommandEnd::Accepted) => {
                let both = cx
                    .used()
                    .iter()
                    .all(|w| cx.view(*w).mode() == Some(guided_mode(*w)));
                if !both || self.step != StartStep::Guided {
                    return None;
                }
                if !cx.uses(Vehicle::Ugv) || cx.view(Vehicle::Ugv).armed() == Some(true) {
                    return Some(Next::Fly);
                }
                self.step = StartStep::ArmUgv;
                cx.command(Vehicle::Ugv, CommandRequest::Arm);
                None
            }
            (CommandRequest::SetMode(mode), end) => Some(Next::Finish(Err(StartError::Command {
                vehicle: v,
                command: format!("GUIDED ({mode})"),
                error: end.to_string(),
            }))),
            (CommandRequest::Arm, CommandEnd::Accepted) => {
                self.step = StartStep::ArmedWait(now);
                None
            }
            (CommandRequest::Arm, end) if arm_refusal_is_transient(cx.view(v), end) => {
                cx.event(EventKind::ArmNotYet {
                    vehicle: v,
                    error: end.to_string(),
                });
                self.step = StartStep::ArmUgv;
                self.arm_after_s = now + ARM_RETRY_S;
                None
            }
            (CommandRequest::Arm, end) => Some(Next::Finish(Err(StartError::Command {
                vehicle: v,
                command: "arm".into(),
                error: end.to_string(),
            }))),
            _ => None,
        }
    }
}

/// What one vehicle still lacks before the mission can start.
fn vehicle_missing(cx: &Context, v: Vehicle, missing: &mut Vec<String>) {
    let now = cx.now_s;
    let view = cx.view(v);
    if view.heartbeat.is_none() {
        missing.push(format!("{v}: no HEARTBEAT yet"));
        return;
    }
    // A position source that teleports (GPS glitch, hostile link) is not
    // flown on until it has been steady a while.
    if let Some(why) = view
        .implausible
        .as_ref()
        .filter(|w| now - w.at_s < STARTUP_STEADY_S)
    {
        missing.push(format!(
            "{v}: telemetry not plausible: {} (waiting for {STARTUP_STEADY_S} s of steady reports)",
            why.value
        ));
        return;
    }
    let Some(origin) = view.ekf_origin else {
        // An origin that came but was refused is not "not yet".
        match view.rejected.get(&TelemetryMessage::GpsGlobalOrigin.id()) {
            Some(r) => missing.push(format!(
                "{v}: its EKF origin was refused: {} (check the vehicle's GPS and EKF origin)",
                r.value
            )),
            None => missing.push(format!(
                "{v}: no EKF origin yet (GPS_GLOBAL_ORIGIN; it needs a GPS fix)"
            )),
        }
        return;
    };
    match view.local_position {
        None => missing.push(format!(
            "{v}: no position yet (LOCAL_POSITION_NED; the EKF is not using GPS yet)"
        )),
        Some(p) if p.at_s < origin.at_s || now - p.at_s > STARTUP_POSITION_FRESH_S => {
            missing.push(format!("{v}: no fresh position since its origin was set"))
        }
        Some(_) => {}
    }
    if view.ekf_status.is_some_and(|e| !e.value.position_ok) {
        missing.push(format!(
            "{v}: EKF_STATUS_REPORT says the absolute position is not good yet"
        ));
    }
    if must_arm_at_start(cx, v)
        && view.armed() != Some(true)
        && view.sys_status.and_then(|s| s.value.prearm_ok) == Some(false)
    {
        let words = view
            .arming_words()
            .map(|s| format!(" ({:?})", printable(&s.text, SAID_MAX_CHARS)))
            .unwrap_or_default();
        missing.push(format!("{v}: pre-arm checks failing{words}"));
    }
}

/// HOME_POSITION from the UAV (Hz), to see its home follow the UGV.
pub const HOME_READBACK_HZ: f64 = 1.0;
/// GLOBAL_POSITION_INT for the ground stations' map, per vehicle (Hz).
pub const GCS_POSITION_HZ: f64 = 5.0;

/// The streams a mission needs from a vehicle (`true`) and the ones that help.
fn streams(m: &Mission, v: Vehicle) -> Vec<(TelemetryMessage, f64, bool)> {
    let fast = (STREAMS_PER_PERIOD / m.controller.period_s).min(codec::MAX_MESSAGE_RATE_HZ / 2.0);
    let mut s = vec![
        (TelemetryMessage::LocalPositionNed, fast, true),
        (TelemetryMessage::Attitude, fast, true),
        (TelemetryMessage::SysStatus, STATUS_HZ, false),
        (TelemetryMessage::EkfStatusReport, STATUS_HZ, false),
    ];
    if v == Vehicle::Uav {
        s.push((TelemetryMessage::ExtendedSysState, STATE_HZ, true));
    }
    s
}

/// Whether the mission needs stream `message` from `v`.
fn needs(m: &Mission, v: Vehicle, message: TelemetryMessage) -> bool {
    streams(m, v).iter().any(|(s, _, n)| *s == message && *n)
}

/// Whether a message of `kind` has come from `v`.
fn seen(cx: &Context, v: Vehicle, kind: TelemetryMessage) -> bool {
    let view = cx.view(v);
    match kind {
        TelemetryMessage::LocalPositionNed => view.local_position.is_some(),
        TelemetryMessage::Attitude => view.attitude.is_some(),
        TelemetryMessage::ExtendedSysState => view.landed_state.is_some(),
        TelemetryMessage::SysStatus => view.sys_status.is_some(),
        TelemetryMessage::EkfStatusReport => view.ekf_status.is_some(),
        TelemetryMessage::HomePosition => view.home.is_some(),
        TelemetryMessage::GpsGlobalOrigin => view.ekf_origin.is_some(),
        TelemetryMessage::GlobalPositionInt => view.global_position.is_some(),
        TelemetryMessage::Heartbeat => view.heartbeat.is_some(),
        TelemetryMessage::ObstacleDistance3d => cx.perception.any_report(),
    }
}

/// Whether the run needs a live perception source.
pub(super) fn needs_perception(cx: &Context) -> bool {
    cx.program == Program::Mission && cx.mission.perception.required
}

/// Whether arming `v` is needed before the mission can start.
fn must_arm_at_start(cx: &Context, v: Vehicle) -> bool {
    match (&cx.program, v) {
        (Program::Identify(_), v) => v == Vehicle::Uav,
        (Program::Mission, Vehicle::Ugv) => true,
        // A UAV on the ground arms for its first take-off: do not start the
        // mission while it could not.
        (Program::Mission, Vehicle::Uav) => !cx.mission.uav.start.is_flying(),
    }
}

/// An arming refusal that clears by itself: the vehicle says its pre-arm
/// checks fail (SYS_STATUS), says TEMPORARILY_REJECTED, or does not report
/// its pre-arm state at all (then only the words tell, and a fresh firmware
/// says "Arm: …" for a minute). Not a lost ack.
pub(super) fn arm_refusal_is_transient(view: &VehicleView, end: &CommandEnd) -> bool {
    let CommandEnd::Refused { result, .. } = end else {
        return false;
    };
    let prearm = view.sys_status.and_then(|s| s.value.prearm_ok);
    *result == CommandResult::TemporarilyRejected
        || prearm == Some(false)
        || (prearm.is_none() && *result == CommandResult::Failed)
}

pub(super) fn guided_mode(v: Vehicle) -> VehicleMode {
    match v {
        Vehicle::Ugv => VehicleMode::Rover(RoverMode::Guided),
        Vehicle::Uav => VehicleMode::Copter(CopterMode::Guided),
    }
}

/// What to configure when a needed stream is refused.
fn stream_hint(message: TelemetryMessage) -> &'static str {
    match message {
        TelemetryMessage::LocalPositionNed => {
            "the vehicle must have a position estimate and send LOCAL_POSITION_NED (ArduPilot: SRn_POSITION on its telemetry port)"
        }
        TelemetryMessage::Attitude => "send ATTITUDE (ArduPilot: SRn_EXTRA1)",
        TelemetryMessage::ExtendedSysState => {
            "the copter must send EXTENDED_SYS_STATE (ArduCopter 3.6 or newer); tandem reads the landed state from it"
        }
        _ => "check the firmware version and the stream rate parameters (SRn_*)",
    }
}

/// `tandem identify` starts with the UAV on the ground (it takes off itself).
fn identify_preflight(uav: &VehicleView) -> Result<(), String> {
    if matches!(
        uav.landed(),
        Some(LandedState::InAir | LandedState::Takeoff)
    ) {
        return Err("the uav is flying: `tandem identify` takes off itself; land it first".into());
    }
    Ok(())
}

/// The vehicles are where the mission's first phase expects them: a UAV that
/// starts on the platform is landed and on the UGV's platform; one that
/// starts flying is in the air.
fn preflight_check(
    m: &Mission,
    ugv: &VehicleView,
    uav: &VehicleView,
    frame: &MissionFrame,
) -> Result<(), String> {
    let flying = matches!(
        uav.landed(),
        Some(LandedState::InAir | LandedState::Takeoff)
    );
    match m.uav.start {
        UavStart::Platform => {
            if flying {
                return Err("the uav is flying, but the mission starts with it on the platform (uav.start = \"platform\"): land it on the UGV first".into());
            }
            let (Some(ugv_pos), Some(ugv_yaw), Some(uav_pos)) = (
                ugv.position_in(frame),
                ugv.yaw_enu(),
                uav.position_in(frame),
            ) else {
                return Ok(());
            };
            let state = UgvState {
                position: ugv_pos,
                yaw_rad: ugv_yaw.0,
                speed_mps: 0.0,
                turn_rate_radps: 0.0,
            };
            let offset = (executor::platform_centre(m, &state) - uav_pos.xy()).norm();
            if offset > m.relative.max_preflight_offset_m {
                let hint = match m.relative.estimate {
                    OffsetEstimation::None => "put it on the platform, set uav.start to where it is, or let tandem estimate the offset between the two GPS (relative.estimate = \"preflight\")",
                    _ => "put it on the platform, set uav.start to where it is, or raise relative.max_preflight_offset_m if the two GPS disagree that much",
                };
                return Err(format!(
                    "the uav is {offset:.2} m from the UGV's platform centre (radius {:.2} m; accepted: {:.2} m): {hint}",
                    m.world.platform.radius_m, m.relative.max_preflight_offset_m
                ));
            }
        }
        UavStart::At { .. } if m.uav.start.is_flying() && !flying => {
            return Err("the mission starts with the uav flying (uav.start has z_m > 0), but it reports it is on the ground: take it off first or set uav.start = \"platform\"".into());
        }
        UavStart::At { .. } => {}
    }
    Ok(())
}
