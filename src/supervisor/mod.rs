//! The supervisor: the whole of a run's control logic as a sans-IO state
//! machine (the shape of `quinn-proto`, and of tandem-sitl's vehicles).
//!
//! In: timestamped inputs — MAVLink frames received on each link, ticks, a
//! shutdown signal — with the run time `now_s` in vehicle seconds (the
//! vehicles' clock: a SITL at 10× runs it 10× the wall clock). Out, through
//! [`Supervisor::poll_action`]: frames to send on each link (our HEARTBEAT,
//! commands, setpoints), one [`StepRecord`] per control step, [`Event`]s,
//! and at last [`Action::Finished`]. [`Supervisor::next_deadline_s`] says
//! when it next needs a tick. It reads no clock and owns no socket: the
//! shells in `run` (real links, lockstep) and the tests drive the same code.
//!
//! A run goes through three stages, each a module that owns its progress
//! and its tick, and hands back what comes next ([`Next`]):
//! - [`startup`]: the vehicles heard, streaming, with origins and valid
//!   positions, checked, in GUIDED, the UGV armed; beside it, their
//!   GCS-failsafe parameters read and judged ([`param_check`]);
//! - [`flight`]: the executor stepped every control period, with the
//!   failsafes around it ([`failsafe`]'s verdicts);
//! - [`safe_end`]: the UGV to HOLD, the UAV to LAND or LOITER, confirmed.
//!
//! What outlives a stage is the [`context`]: each vehicle's [`view`] and
//! [`commands`] queue, the mission frame, the [`perception`] source, the
//! [`estimate`]s; frames reach it through [`intake`]. [`events`] are typed;
//! [`source_clock`] maps the perception source's clock to run time.
//!
//! Every mission setting is read from the [`Mission`] the supervisor holds;
//! [`SupervisorConfig`] holds only what no mission file says (our system
//! id, the link's timeouts), the same in every mode.

pub mod commands;
mod context;
mod estimate;
pub mod events;
mod failsafe;
mod flight;
mod intake;
mod operator;
mod param_check;
mod perception;
mod safe_end;
pub mod source_clock;
mod startup;
pub mod view;

use crate::executor::identify::{Plan, Record};
use crate::executor::outcome::{Outcome, PerVehicle, Signal, StopReason, Vehicle};
use crate::executor::{self, Observation, Step};
use crate::link::codec::{
    ControllerKind, MavMessage, SetpointLimits, Target, AUTOPILOT_COMPONENT_ID,
};
use crate::link::frame::MissionFrame;
use crate::link::signing::Refusal;
use crate::mission::{InterruptAction, Mission};
use commands::{CommandQueue, CommandTiming};
use context::{Context, RefusedByLink, VehicleLink};
use estimate::Estimate;
use events::{Event, EventKind};
use flight::Flight;
use mavlink::MavHeader;
use nalgebra::Vector2;
use perception::Perception;
pub use perception::PlacedObstacle;
use safe_end::SafeEnd;
use startup::Startup;
pub use startup::STARTUP_STEADY_S;
use std::collections::VecDeque;
use view::VehicleView;

/// Our HEARTBEAT period (vehicle s): ArduPilot's GCS failsafe counts them.
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;
/// How long both vehicles have to send a HEARTBEAT (vehicle s).
pub const DEFAULT_CONNECT_TIMEOUT_S: f64 = 30.0;
/// How long the start-up may take once both are heard (vehicle s): a cold
/// ArduCopter SITL has a valid position after about 41 s and transient
/// pre-arm failures for up to a minute after that.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 240.0;
/// A vehicle whose frames are all refused by signing for this long (three
/// of its heartbeat periods), with none of its HEARTBEATs through, fails
/// the start-up at once: it will not sign by itself (vehicle s).
pub const REFUSED_SIGNING_GRACE_S: f64 = 3.0;
/// Obstacle reports older than this (vehicle s) are not used: a body-frame
/// reading is placed with the UGV pose of the step that uses it, so an old
/// one would land where the UGV has moved since (0.75 m/s × 0.15 s ≈ 11 cm).
pub const OBSTACLE_FRESH_S: f64 = 0.15;
/// The UGV's yaw and a body-frame report may be this far apart in time
/// (s): they come in different messages (ATTITUDE 40 ms older than the
/// report, measured over UDP).
pub const POSE_SKEW_S: f64 = 0.05;
/// A report is carried forward to the tick at most this far (s).
const PREDICT_MAX_S: f64 = 0.2;
/// Obstacles from range sectors get ids from here on (one per sector).
pub const SECTOR_OBSTACLE_ID_BASE: u16 = 60_000;
/// Obstacles kept (latest report per id).
pub const MAX_TRACKED_OBSTACLES: usize = 64;
/// How long the safe end keeps trying to put a vehicle in its safe mode (s).
pub const SAFE_MODE_PERSIST_S: f64 = 15.0;
/// STATUSTEXTs are shown up to this many characters.
const SAID_MAX_CHARS: usize = 120;
/// Relative margin of the link limits over the controller's own bounds.
const LIMIT_MARGIN: f64 = 1.0 + 1e-6;

/// Which link a frame came on or goes out on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkId {
    Ugv,
    Uav,
    /// A perception source (a companion computer) on its own connection.
    Perception,
    /// The operator's ground stations: frames from any of them come in on
    /// it, frames sent on it go to each.
    Gcs,
}

impl From<Vehicle> for LinkId {
    fn from(v: Vehicle) -> LinkId {
        match v {
            Vehicle::Ugv => LinkId::Ugv,
            Vehicle::Uav => LinkId::Uav,
        }
    }
}

impl LinkId {
    pub fn vehicle(self) -> Option<Vehicle> {
        match self {
            LinkId::Ugv => Some(Vehicle::Ugv),
            LinkId::Uav => Some(Vehicle::Uav),
            LinkId::Perception | LinkId::Gcs => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            LinkId::Ugv => "ugv",
            LinkId::Uav => "uav",
            LinkId::Perception => "perception",
            LinkId::Gcs => "gcs",
        }
    }
}

/// How the supervisor talks and waits: what no mission file says.
#[derive(Debug, Clone, PartialEq)]
pub struct SupervisorConfig {
    /// Our MAVLink system id (ArduPilot's GCS failsafe listens to SYSID_MYGCS, 255).
    pub our_system_id: u8,
    pub our_component_id: u8,
    pub controller_kind: ControllerKind,
    pub connect_timeout_s: f64,
    pub startup_timeout_s: f64,
    pub commands: CommandTiming,
    /// Ground stations are attached (the runner's `--gcs` / `[gcs]`, or a
    /// simulated operator): tandem shows itself to them and takes their
    /// commands.
    pub ground_stations: bool,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            our_system_id: crate::link::DEFAULT_OUR_SYSTEM_ID,
            our_component_id: crate::link::DEFAULT_OUR_COMPONENT_ID,
            controller_kind: ControllerKind::Gcs,
            connect_timeout_s: DEFAULT_CONNECT_TIMEOUT_S,
            startup_timeout_s: DEFAULT_STARTUP_TIMEOUT_S,
            commands: CommandTiming::default(),
            ground_stations: false,
        }
    }
}

impl SupervisorConfig {
    /// The longest a run can take in vehicle time before it must have
    /// ended: the connection and the start-up, then the mission's limit.
    pub fn longest_run_s(&self, m: &Mission) -> f64 {
        self.connect_timeout_s + self.startup_timeout_s + m.failsafe.max_mission_s
    }
}

/// One input.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// A frame arrived on `link`.
    Frame {
        link: LinkId,
        header: &'a MavHeader,
        msg: &'a MavMessage,
    },
    /// A valid-CRC frame on `link` that could not be parsed.
    Undecodable { link: LinkId },
    /// A frame on `link` refused by signing (the link layer checked it).
    Refused { link: LinkId, refusal: Refusal },
    /// Time passed (call at [`Supervisor::next_deadline_s`]; extra calls are harmless).
    Tick,
    /// The operator asked to stop.
    Shutdown(Signal),
}

/// One control step, for the recorder.
#[derive(Debug, Clone)]
pub struct StepRecord {
    pub obs: Observation,
    pub step: Step,
    /// The platform centre for the observed UGV pose.
    pub platform_centre_m: Vector2<f64>,
    /// An avoidance arc the formation started following this step.
    pub new_arc: Option<crate::avoid::trace::ArcTrace>,
}

/// Why a run could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StartError {
    #[error("{vehicle}: no HEARTBEAT within {timeout_s:.0} s of vehicle time; check the connection and the system id ({key})")]
    NoHeartbeat {
        vehicle: Vehicle,
        timeout_s: f64,
        key: &'static str,
    },
    #[error(
        "{vehicle} is a {found}, expected {expected}: check the connection and system id ({key})"
    )]
    WrongVehicle {
        vehicle: Vehicle,
        found: String,
        expected: &'static str,
        key: &'static str,
    },
    #[error("the vehicles were not ready within {timeout_s:.0} s of vehicle time (start-up timeout); still missing: {}", missing.join("; "))]
    NotReady {
        timeout_s: f64,
        missing: Vec<String>,
    },
    #[error("{vehicle} refused the {message} stream, which the mission needs ({error}); {hint}")]
    StreamRefused {
        vehicle: Vehicle,
        message: &'static str,
        error: String,
        hint: &'static str,
    },
    #[error("{vehicle}: {count} frames refused as {refusal} and none of its HEARTBEATs got through; {}", signing_hint(*.refusal))]
    SigningRefused {
        vehicle: Vehicle,
        refusal: Refusal,
        count: u64,
    },
    #[error("pre-flight check: {0}")]
    PreFlight(String),
    #[error("{vehicle} {command}: {error}")]
    Command {
        vehicle: Vehicle,
        command: String,
        error: String,
    },
    #[error("the UGV's EKF origin cannot anchor the mission frame: {0}")]
    Frame(String),
    #[error("interrupted by the operator ({0}) before the mission started")]
    Interrupted(Signal),
    #[error("ended by the operator's ground station ({0}) before the mission started")]
    Operator(String),
}

/// What to change when a vehicle's frames are refused by signing.
fn signing_hint(refusal: Refusal) -> &'static str {
    match refusal {
        Refusal::Unsigned => "the vehicle does not sign: put the mission's signing key on it (MAVProxy `signing setup`, Mission Planner's MAVLink Signing, or SETUP_SIGNING; see the README), or set signing.require_signed = false to fly unsigned",
        Refusal::BadSignature => "the vehicle signs with another key: give tandem the vehicle's key (signing.key_file / signing.key_env, or --signing-key-file) or put the mission's key on the vehicle",
        Refusal::Replayed => "the vehicle's signing clock is more than a minute behind this computer's (no GPS time yet?): wait for its GPS fix, or check this computer's clock",
    }
}

/// How the run ended.
pub type RunEnd = Result<Outcome, StartError>;

/// What to do.
// Frames by value: each is carried once; a box would allocate per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Action {
    /// Send `msg` on `link` (our header).
    Send {
        link: LinkId,
        msg: MavMessage,
    },
    /// One control step happened.
    Step(Box<StepRecord>),
    Event(Event),
    /// The run is over (nothing follows).
    Finished(RunEnd),
}

/// What flies once the vehicles are ready.
#[derive(Debug, Clone, PartialEq)]
pub enum Program {
    /// The mission's phases (both vehicles).
    Mission,
    /// `tandem identify`: velocity steps on the UAV alone.
    Identify(Plan),
}

/// Frames a link's signing refused.
#[derive(Debug, Clone, Copy)]
struct RefusedFrames {
    first_s: f64,
    last: Refusal,
    count: u64,
}

/// What a stage hands back when it is over.
#[derive(Debug, Clone)]
enum Next {
    /// The vehicles are ready: fly.
    Fly,
    /// Make the vehicles safe, then end with `end`.
    SafeEnd { end: RunEnd, land_uav: bool },
    /// The run is over.
    Finish(RunEnd),
}

/// Where the run is; each stage owns its progress.
#[derive(Debug, Clone)]
enum Stage {
    Startup(Box<Startup>),
    Flying(Box<Flight>),
    SafeEnd(Box<SafeEnd>),
    Done,
}

/// The supervisor of one run.
#[derive(Debug, Clone)]
pub struct Supervisor {
    cx: Context,
    stage: Stage,
}

/// The link limits of each vehicle for a mission: what the controller may send.
pub fn link_limits(m: &Mission) -> (SetpointLimits, SetpointLimits) {
    // A hair above the bounds: a setpoint exactly at them must pass the
    // encoder's check despite rounding.
    let b = executor::uav_setpoint_bounds(m).map(|v| v * LIMIT_MARGIN);
    let ugv = SetpointLimits {
        max_speed_mps: m.ugv.max_speed_mps * LIMIT_MARGIN,
        max_turn_rate_radps: m.ugv.max_turn_rate_radps * LIMIT_MARGIN,
        max_climb_mps: 0.0,
        max_descent_mps: 0.0,
        max_altitude_m: 0.0,
        max_accel_mps2: 0.0,
    };
    let uav = SetpointLimits {
        max_speed_mps: b[0].hypot(b[1]).max(m.uav.max_speed_mps) * LIMIT_MARGIN,
        max_turn_rate_radps: b[3].max(m.uav.max_yaw_rate_radps) * LIMIT_MARGIN,
        max_climb_mps: b[2].max(m.uav.max_climb_mps) * LIMIT_MARGIN,
        max_descent_mps: b[2].max(m.uav.max_climb_mps).max(m.uav.land_descent_mps) * LIMIT_MARGIN,
        max_altitude_m: (m.uav.takeoff_altitude_m * 2.0).max(10.0),
        max_accel_mps2: m.uav.max_accel_mps2 * LIMIT_MARGIN,
    };
    (ugv, uav)
}

impl Supervisor {
    pub fn new(mission: Mission, config: SupervisorConfig) -> Supervisor {
        let ground_stations = config.ground_stations;
        let (ugv_limits, uav_limits) = link_limits(&mission);
        let link = |system_id: u8, limits: SetpointLimits| {
            let target = Target {
                system_id,
                component_id: AUTOPILOT_COMPONENT_ID,
            };
            VehicleLink {
                view: VehicleView::default(),
                commands: CommandQueue::new(target, limits, config.commands),
                limits,
                target,
            }
        };
        let vehicles = PerVehicle::new(
            link(mission.ugv.system_id, ugv_limits),
            link(mission.uav.system_id, uav_limits),
        );
        Supervisor {
            cx: Context {
                program: Program::Mission,
                estimate: Estimate::new(&mission),
                mission,
                config,
                vehicles,
                frame: None,
                perception: Perception::default(),
                refused: RefusedByLink::default(),
                actions: VecDeque::new(),
                now_s: 0.0,
                next_heartbeat_s: 0.0,
                events_zero_s: 0.0,
                mission_start_s: None,
                identify_records: Vec::new(),
                operator: operator::Operator {
                    attached: ground_stations,
                    ..Default::default()
                },
            },
            stage: Stage::Startup(Box::new(Startup::new())),
        }
    }

    /// A supervisor that flies `tandem identify`'s steps with the UAV of
    /// `mission` (its link, limits and failsafes; the UGV is not used).
    pub fn identify(mission: Mission, config: SupervisorConfig, plan: Plan) -> Supervisor {
        let mut s = Supervisor::new(mission, config);
        s.cx.program = Program::Identify(plan);
        s
    }

    pub fn mission(&self) -> &Mission {
        &self.cx.mission
    }

    pub fn config(&self) -> &SupervisorConfig {
        &self.cx.config
    }

    /// Whether the run uses vehicle `v`.
    pub fn uses(&self, v: Vehicle) -> bool {
        self.cx.uses(v)
    }

    /// The identification steps recorded so far (identify runs only).
    pub fn identify_records(&self) -> &[Record] {
        match &self.stage {
            Stage::Flying(f) => f.identify_records().unwrap_or(&[]),
            _ => &self.cx.identify_records,
        }
    }

    /// What is known of a vehicle.
    pub fn view(&self, v: Vehicle) -> &VehicleView {
        self.cx.view(v)
    }

    /// The counters of the perception link.
    pub fn perception_counters(&self) -> view::LinkCounters {
        self.cx.perception.counters
    }

    /// The mission frame, once the UGV's origin is known.
    pub fn frame(&self) -> Option<&MissionFrame> {
        self.cx.frame.as_ref()
    }

    /// True once [`Action::Finished`] has been handed out.
    pub fn is_done(&self) -> bool {
        matches!(self.stage, Stage::Done)
    }

    /// Run time at which the mission (the first control step) started.
    pub fn mission_start_s(&self) -> Option<f64> {
        self.cx.mission_start_s
    }

    /// The next action to carry out.
    pub fn poll_action(&mut self) -> Option<Action> {
        self.cx.actions.pop_front()
    }

    /// When the supervisor next needs a [`Input::Tick`] (run time, s).
    pub fn next_deadline_s(&self) -> f64 {
        let stage = match &self.stage {
            Stage::Startup(s) => s.next_tick_s,
            Stage::Flying(f) => f.next_tick_s,
            Stage::SafeEnd(s) => s.next_tick_s,
            Stage::Done => f64::INFINITY,
        };
        let commands = self
            .cx
            .vehicles
            .iter()
            .filter_map(|(_, l)| l.commands.next_deadline_s())
            .fold(f64::INFINITY, f64::min);
        stage.min(commands).min(self.cx.next_heartbeat_s)
    }

    /// Feeds one input at run time `now_s` (vehicle seconds, never decreasing).
    pub fn handle(&mut self, now_s: f64, input: Input<'_>) {
        if matches!(self.stage, Stage::Done) {
            return;
        }
        self.cx.now_s = self.cx.now_s.max(now_s);
        match input {
            Input::Frame { link, header, msg } => self.cx.on_frame(link, header, msg),
            Input::Undecodable { link } => self.cx.on_undecodable(link),
            Input::Refused { link, refusal } => self.cx.on_refused(link, refusal),
            Input::Tick => {}
            Input::Shutdown(signal) => self.on_shutdown(signal),
        }
        self.run();
    }

    fn on_shutdown(&mut self, signal: Signal) {
        let next = match &self.stage {
            Stage::SafeEnd(_) => {
                self.cx.event(EventKind::SignalDuringSafeEnd { signal });
                return;
            }
            Stage::Done => return,
            Stage::Startup(_) => Next::SafeEnd {
                end: Err(StartError::Interrupted(signal)),
                land_uav: false,
            },
            Stage::Flying(_) => Next::SafeEnd {
                end: Ok(Outcome::Stopped(StopReason::Interrupted { signal })),
                land_uav: self.cx.mission.failsafe.on_interrupt == InterruptAction::Land,
            },
        };
        self.cx.event(EventKind::Interrupted { signal });
        self.go(next);
    }

    /// Everything time-driven, after any input: our heartbeat, the command
    /// queues, the stage's tick and what finished of the commands.
    fn run(&mut self) {
        let now = self.cx.now_s;
        self.cx.heartbeat();
        self.cx.poll_commands();
        let cx = &mut self.cx;
        let next = match &mut self.stage {
            Stage::Startup(s) if now >= s.next_tick_s => s.tick(cx),
            Stage::Flying(f) if now >= f.next_tick_s => f.tick(cx),
            Stage::SafeEnd(s) if now >= s.next_tick_s => s.tick(cx),
            _ => None,
        };
        if let Some(next) = next {
            self.go(next);
        }
        self.answer_operator();
        self.cx.show_figures();
        self.cx.poll_commands();
        self.take_finished_commands();
    }

    /// The ground stations' commands to tandem, each answered by the stage
    /// under way: only the flight takes them.
    fn answer_operator(&mut self) {
        use crate::link::codec::AckResult;
        while let Some(request) = self.cx.operator.requests.pop_front() {
            let Ok(command) = request.command else {
                self.cx.answer(
                    &request,
                    AckResult::Unsupported,
                    Some(
                        "tandem takes DO_PAUSE_CONTINUE, NAV_RETURN_TO_LAUNCH and NAV_LAND".into(),
                    ),
                );
                continue;
            };
            let cx = &mut self.cx;
            let next = match &mut self.stage {
                Stage::Flying(f) => f.on_operator(cx, &request, command),
                Stage::Startup(_) if command == crate::link::codec::OperatorCommand::Land => {
                    cx.answer(&request, AckResult::Accepted, None);
                    Some(Next::SafeEnd {
                        end: Err(StartError::Operator(format!(
                            "NAV_LAND from system {}",
                            request.from_system
                        ))),
                        land_uav: false,
                    })
                }
                Stage::Startup(_) => {
                    cx.answer(
                        &request,
                        AckResult::TemporarilyRejected,
                        Some("the vehicles are still starting up".into()),
                    );
                    None
                }
                Stage::SafeEnd(_) | Stage::Done => {
                    cx.answer(
                        &request,
                        AckResult::Denied,
                        Some("the mission is ending: the vehicles are being made safe".into()),
                    );
                    None
                }
            };
            if let Some(next) = next {
                self.go(next);
            }
        }
    }

    fn take_finished_commands(&mut self) {
        for v in Vehicle::BOTH {
            while let Some(f) = self.cx.vehicles[v].commands.take_finished() {
                let cx = &mut self.cx;
                let next = match &mut self.stage {
                    Stage::Startup(s) => s.on_command(cx, v, f),
                    Stage::Flying(fl) => fl.on_command(cx, v, f),
                    Stage::SafeEnd(s) => s.on_command(cx, v, f),
                    Stage::Done => None,
                };
                if let Some(next) = next {
                    self.go(next);
                }
            }
        }
    }

    /// Moves to the next stage.
    fn go(&mut self, next: Next) {
        match next {
            Next::Fly => self.begin_flight(),
            Next::SafeEnd { end, land_uav } => {
                // Events of the safe end count from the mission's start, or
                // from now when it never started.
                if !matches!(self.stage, Stage::Flying(_)) {
                    self.cx.events_zero_s = self.cx.now_s;
                }
                if matches!(self.stage, Stage::Flying(_)) && self.cx.operator.home_readbacks > 0 {
                    let kind = EventKind::HomeFollowed {
                        readbacks: self.cx.operator.home_readbacks,
                        max_offset_m: self.cx.operator.home_offset_max_m,
                    };
                    self.cx.event(kind);
                }
                // Commands still queued are of the old stage.
                self.cx.clear_commands();
                let mut safe_end = SafeEnd::new(&self.cx, end, land_uav);
                let next = safe_end.tick(&mut self.cx);
                self.stage = Stage::SafeEnd(Box::new(safe_end));
                if let Some(next) = next {
                    self.go(next);
                }
            }
            Next::Finish(end) => {
                self.cx.clear_commands();
                let (text, severity) = match &end {
                    Ok(o @ Outcome::Completed) => {
                        (format!("mission {o}"), crate::link::codec::Severity::Info)
                    }
                    Ok(o) => (
                        format!("mission {o}"),
                        crate::link::codec::Severity::Warning,
                    ),
                    Err(e) => (
                        format!("mission did not start: {e}"),
                        crate::link::codec::Severity::Error,
                    ),
                };
                self.cx.show_end(&text, severity);
                self.stage = Stage::Done;
                self.cx.actions.push_back(Action::Finished(end));
            }
        }
    }

    fn begin_flight(&mut self) {
        let cx = &mut self.cx;
        if let Stage::Startup(s) = &mut self.stage {
            s.end(cx);
        }
        let now = cx.now_s;
        cx.events_zero_s = now;
        cx.event_at(0.0, EventKind::Ready { after_s: now });
        let relative = cx.estimate.relative();
        if cx.mission.relative.estimates() && relative.measurements() > 0 {
            let d = relative.offset();
            let kind = EventKind::OffsetEstimated {
                east_m: d.east(),
                north_m: d.north(),
                up_m: d.up(),
                sigma_h_m: relative.sigma_h_m(),
                measurements: relative.measurements(),
            };
            cx.event_at(0.0, kind);
        }
        cx.mission_start_s = Some(now);
        tracing::info!("both vehicles ready; flying '{}'", cx.mission.name);
        self.stage = Stage::Flying(Box::new(Flight::new(cx)));
    }
}
