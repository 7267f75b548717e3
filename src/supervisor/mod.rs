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
//! async runner (`runner`), the lockstep simulation (`sim`) and the tests
//! drive the same code.
//!
//! It owns:
//! - **start-up, as the firmware needs it**: both HEARTBEATs (and the right
//!   vehicle types), the streams the mission needs (a refused one fails the
//!   start only if the mission needs it), both EKF origins, a *valid*
//!   position (a LOCAL_POSITION_NED after the origin, and EKF_STATUS_REPORT
//!   saying the absolute position is good when the vehicle sends it), arming
//!   possible (SYS_STATUS's pre-arm bit, when reported) with the firmware's
//!   words shown as they come, the pre-flight check, GUIDED on both, the UGV
//!   armed (an arm refused for a reason that clears by itself is retried).
//!   One deadline, `startup_timeout_s`, whose error names what is missing.
//! - **the command lifecycle** ([`commands`]): acks, retries, mode changes
//!   confirmed by the HEARTBEAT.
//! - **freshness and the failsafes**: stale or implausible telemetry stops
//!   the UGV and holds the UAV (safe-state setpoints only, one per control
//!   period), resumes when fresh again within `failsafe.hold_then_land_s`,
//!   else ends the mission and lands the UAV; a vehicle leaving GUIDED or
//!   disarming ends it; a refused command ends it with the vehicle's words.
//! - **the executor** ([`crate::executor`]), stepped every `controller.period_s`
//!   of vehicle time.
//! - **the safe end**: UGV to HOLD, the UAV to LAND or LOITER, retried until
//!   confirmed; a second signal does not skip it.

pub mod commands;
pub mod events;
pub mod source_clock;
pub mod view;

use crate::avoid::trace::ArcTrace;
use crate::core::control::{LandedState, UavState, UgvState};
use crate::core::frames::Enu;
use crate::executor::outcome::{CommandKind, FailReason, Outcome, Signal, StopReason, Vehicle};
use crate::executor::{self, Executor, Observation, SeenObstacle, Step, UavAction, UavReport};
use crate::link::codec::{
    self, CommandRequest, CommandResult, ControllerKind, CopterMode, Decoded, MavMessage,
    ObstaclePosition, ObstacleReport, RoverMode, SetpointLimits, Target, TelemetryMessage,
    TrajectoryTarget, VehicleMode, VehicleType, AUTOPILOT_COMPONENT_ID,
};
use crate::link::frame::MissionFrame;
use crate::mission::{InterruptAction, Mission, UavStart};
use commands::{CommandEnd, CommandQueue, CommandTiming, Finished};
use events::{printable, severity_name, Event, EventKind, SafeAction};
use mavlink::MavHeader;
use nalgebra::Vector2;
use std::collections::VecDeque;
use view::{At, VehicleView};

/// Our HEARTBEAT period (vehicle s): ArduPilot's GCS failsafe counts them.
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;
/// How long both vehicles have to send a HEARTBEAT (vehicle s).
pub const DEFAULT_CONNECT_TIMEOUT_S: f64 = 30.0;
/// How long the start-up may take once both are heard (vehicle s): a cold
/// ArduCopter SITL has a valid position after about 41 s and transient
/// pre-arm failures for up to a minute after that.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 240.0;
/// The start-up re-checks its list this often (vehicle s).
const STARTUP_TICK_S: f64 = 0.2;
/// GPS_GLOBAL_ORIGIN is asked for again this often until it comes (s).
const ORIGIN_REQUEST_PERIOD_S: f64 = 2.0;
/// A position older than this does not count as "valid now" at start-up (s).
const STARTUP_POSITION_FRESH_S: f64 = 2.0;
/// A needed stream refused and not seen for this long fails the start (s).
const REFUSED_STREAM_GRACE_S: f64 = 10.0;
/// A vehicle whose frames are all refused by signing for this long (three
/// of its heartbeat periods), with none of its HEARTBEATs through, fails
/// the start-up at once: it will not sign by itself (vehicle s).
pub const REFUSED_SIGNING_GRACE_S: f64 = 3.0;
/// A transient arming refusal is retried after this (vehicle s).
const ARM_RETRY_S: f64 = 2.0;
/// The UGV's HEARTBEAT shows it armed within this after the ack (s).
const ARMED_HEARTBEAT_S: f64 = 3.0;
/// A UAV command is not re-sent within this (vehicle s) after it succeeded:
/// telemetry needs a moment to show its effect.
const COMMAND_COOLDOWN_S: f64 = 2.0;
/// A take-off is not asked for again within this (vehicle s): the copter
/// reports ON_GROUND while its motors spool up (2.3 s on ArduCopter 4.7).
const TAKEOFF_COOLDOWN_S: f64 = 5.0;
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
/// A failed safe-mode request is sent again after this (s).
const SAFE_MODE_RETRY_S: f64 = 0.5;
/// Telemetry streams asked for, as a multiple of the control rate: two
/// reports per period keep the observation at most half a period old.
const STREAMS_PER_PERIOD: f64 = 2.0;
/// Slow streams (Hz): states that change seldom.
const STATE_HZ: f64 = 5.0;
const STATUS_HZ: f64 = 2.0;
/// A position that jumped during the start-up must be steady this long
/// (vehicle s) before the mission starts.
pub const STARTUP_STEADY_S: f64 = 3.0;
/// STATUSTEXTs are shown up to this many characters.
const SAID_MAX_CHARS: usize = 120;

/// Which link a frame came on or goes out on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkId {
    Ugv,
    Uav,
    /// A perception source (a companion computer) on its own connection.
    Perception,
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
            LinkId::Perception => None,
        }
    }
}

/// Where obstacle reports are taken from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerceptionConfig {
    /// Reports from this system id are used on any link; reports from the
    /// UGV's own system id (any component: a companion computer shares it)
    /// always are. Body-frame reports are relative to the UGV.
    pub system_id: Option<u8>,
    /// OBSTACLE_DISTANCE sees surfaces: an obstacle's centre is taken this
    /// far beyond its nearest return (m).
    pub sector_obstacle_radius_m: f64,
}

/// How the supervisor talks and waits.
#[derive(Debug, Clone, PartialEq)]
pub struct SupervisorConfig {
    /// Our MAVLink system id (ArduPilot's GCS failsafe listens to SYSID_MYGCS, 255).
    pub our_system_id: u8,
    pub our_component_id: u8,
    pub controller_kind: ControllerKind,
    pub connect_timeout_s: f64,
    pub startup_timeout_s: f64,
    pub commands: CommandTiming,
    pub perception: PerceptionConfig,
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
            perception: PerceptionConfig {
                system_id: None,
                sector_obstacle_radius_m: crate::mission::DEFAULT_SECTOR_OBSTACLE_RADIUS_M,
            },
        }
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
    Refused {
        link: LinkId,
        refusal: crate::link::signing::Refusal,
    },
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
    pub new_arc: Option<ArcTrace>,
}

/// An obstacle report in the mission frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedObstacle {
    pub obstacle_id: u16,
    pub centre_m: Vector2<f64>,
    /// How far the UGV's turning may have swung it (m): its range × the
    /// turn rate × [`POSE_SKEW_S`].
    pub swing_m: f64,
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
        refusal: crate::link::signing::Refusal,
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
}

/// What to change when a vehicle's frames are refused by signing.
fn signing_hint(refusal: crate::link::signing::Refusal) -> &'static str {
    use crate::link::signing::Refusal;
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

/// The start-up's progress.
#[derive(Debug, Clone)]
struct Startup {
    began_s: f64,
    next_tick_s: f64,
    streams_asked: [bool; 2],
    /// (vehicle, message, refused at, error) of refused streams.
    refused: Vec<(Vehicle, TelemetryMessage, f64, String)>,
    origin_asked_s: [Option<f64>; 2],
    step: StartStep,
    last_missing: Vec<String>,
    arm_after_s: f64,
    /// The heartbeat deadline once passed becomes the readiness deadline.
    heard_both_s: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum StartStep {
    Checklist,
    Guided,
    ArmUgv,
    /// Arm accepted at this time: waiting for the HEARTBEAT to show it.
    ArmedWait(f64),
}

/// What flies once the vehicles are ready.
#[derive(Debug, Clone)]
enum FlightProgram {
    Mission(Box<Executor>),
    Identify(Box<crate::executor::identify::Sequence>),
}

#[derive(Debug, Clone)]
struct Flight {
    start_s: f64,
    next_tick_s: f64,
    program: FlightProgram,
    stale_since: Option<(f64, Vec<Vehicle>)>,
    last_command_ok: Option<(CommandKind, f64)>,
    command_retry_after_s: f64,
    last_phase: Option<usize>,
    last_arc: Option<u64>,
}

fn command_kind(request: &CommandRequest) -> Option<CommandKind> {
    match request {
        CommandRequest::Arm => Some(CommandKind::Arm),
        CommandRequest::Takeoff { .. } => Some(CommandKind::TakeOff),
        CommandRequest::Disarm { .. } => Some(CommandKind::Disarm),
        _ => None,
    }
}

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

#[derive(Debug, Clone)]
struct SafeEnd {
    end: RunEnd,
    began_s: f64,
    next_tick_s: f64,
    ugv: SafeTask,
    uav: SafeTask,
    /// Mission time of the events it records.
    t0_s: f64,
}

#[derive(Debug, Clone)]
enum Stage {
    Startup(Box<Startup>),
    Flying(Box<Flight>),
    SafeEnd(Box<SafeEnd>),
    Done,
}

/// What the flight does once the vehicles are ready.
#[derive(Debug, Clone, PartialEq)]
pub enum Program {
    /// The mission's phases (both vehicles).
    Mission,
    /// `tandem identify`: velocity steps on the UAV alone.
    Identify(crate::executor::identify::Plan),
}

/// The supervisor of one run.
#[derive(Debug, Clone)]
pub struct Supervisor {
    program: Program,
    mission: Mission,
    config: SupervisorConfig,
    views: [VehicleView; 2],
    commands: [CommandQueue; 2],
    limits: [SetpointLimits; 2],
    targets: [Target; 2],
    frame: Option<MissionFrame>,
    /// The newest report per obstacle id, placed in the mission frame when
    /// it arrived (with the UGV pose of that moment: a body-frame reading
    /// placed later would move with the UGV).
    obstacles: Vec<At<PlacedObstacle>>,
    perception_counters: view::LinkCounters,
    stage: Stage,
    actions: VecDeque<Action>,
    now_s: f64,
    next_heartbeat_s: f64,
    /// Run time of the first control step, once flying began.
    mission_start_s: Option<f64>,
    /// An identification's records, kept once the flight is over.
    identify_records: Vec<crate::executor::identify::Record>,
    /// When the perception source was last heard (a report or its HEARTBEAT).
    perception_heard_s: Option<f64>,
    /// The perception source's clock (OBSTACLE_DISTANCE_3D's
    /// `time_boot_ms`) in run time: reports are tracked at the time they
    /// were measured, not read.
    perception_clock: source_clock::SourceClock,
    /// Per link (UGV, UAV, perception): when signing first refused a frame,
    /// the last refusal and how many.
    refused: [Option<RefusedFrames>; 3],
    /// The offset between the UAV's and the UGV's position sources.
    relative: crate::core::relative::OffsetEstimate,
    /// The UAV report last taken as a pre-flight measurement (its time).
    preflight_sampled_s: Option<f64>,
    /// The pre-flight measurements end when the UAV first arms.
    preflight_open: bool,
    /// Whether the landing target was in sight at the last sighting check.
    target_in_sight: bool,
    /// Each vehicle's position smoothed with its velocity
    /// (`relative.smoothing_s`), and the report time it is of.
    smoothers: [crate::core::relative::PositionSmoother; 2],
    smoothed: [Option<At<Enu>>; 2],
}

/// Frames a link's signing refused.
#[derive(Debug, Clone, Copy)]
struct RefusedFrames {
    first_s: f64,
    last: crate::link::signing::Refusal,
    count: u64,
}

fn link_index(link: LinkId) -> usize {
    match link {
        LinkId::Ugv => 0,
        LinkId::Uav => 1,
        LinkId::Perception => 2,
    }
}

fn idx(v: Vehicle) -> usize {
    match v {
        Vehicle::Ugv => 0,
        Vehicle::Uav => 1,
    }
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

/// Relative margin of the link limits over the controller's own bounds.
const LIMIT_MARGIN: f64 = 1.0 + 1e-6;

impl Supervisor {
    pub fn new(mission: Mission, config: SupervisorConfig) -> Supervisor {
        let (ugv_limits, uav_limits) = link_limits(&mission);
        let targets = [
            Target {
                system_id: mission.ugv.system_id,
                component_id: AUTOPILOT_COMPONENT_ID,
            },
            Target {
                system_id: mission.uav.system_id,
                component_id: AUTOPILOT_COMPONENT_ID,
            },
        ];
        let commands = [
            CommandQueue::new(targets[0], ugv_limits, config.commands),
            CommandQueue::new(targets[1], uav_limits, config.commands),
        ];
        let mission_relative_model = mission.relative.model;
        let mission_smoothing_s = mission.relative.smoothing_s;
        Supervisor {
            program: Program::Mission,
            stage: Stage::Startup(Box::new(Startup {
                began_s: 0.0,
                next_tick_s: 0.0,
                streams_asked: [false; 2],
                refused: Vec::new(),
                origin_asked_s: [None; 2],
                step: StartStep::Checklist,
                last_missing: Vec::new(),
                arm_after_s: 0.0,
                heard_both_s: None,
            })),
            mission,
            config,
            views: [VehicleView::default(), VehicleView::default()],
            commands,
            limits: [ugv_limits, uav_limits],
            targets,
            frame: None,
            obstacles: Vec::new(),
            perception_counters: view::LinkCounters::default(),
            actions: VecDeque::new(),
            now_s: 0.0,
            next_heartbeat_s: 0.0,
            mission_start_s: None,
            identify_records: Vec::new(),
            perception_heard_s: None,
            perception_clock: source_clock::SourceClock::default(),
            refused: [None; 3],
            relative: crate::core::relative::OffsetEstimate::new(mission_relative_model),
            preflight_sampled_s: None,
            preflight_open: true,
            target_in_sight: false,
            smoothers: [crate::core::relative::PositionSmoother::new(mission_smoothing_s); 2],
            smoothed: [None; 2],
        }
    }

    /// A supervisor that flies `tandem identify`'s steps with the UAV of
    /// `mission` (its link, limits and failsafes; the UGV is not used).
    pub fn identify(
        mission: Mission,
        config: SupervisorConfig,
        plan: crate::executor::identify::Plan,
    ) -> Supervisor {
        let mut s = Supervisor::new(mission, config);
        s.program = Program::Identify(plan);
        s
    }

    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    /// Whether the run uses vehicle `v`.
    pub fn uses(&self, v: Vehicle) -> bool {
        v == Vehicle::Uav || self.program == Program::Mission
    }

    /// The vehicles the run uses.
    fn used(&self) -> Vec<Vehicle> {
        Vehicle::BOTH
            .into_iter()
            .filter(|v| self.uses(*v))
            .collect()
    }

    /// The identification steps recorded so far (identify runs only).
    pub fn identify_records(&self) -> &[crate::executor::identify::Record] {
        match &self.stage {
            Stage::Flying(f) => match &f.program {
                FlightProgram::Identify(seq) => seq.records(),
                FlightProgram::Mission { .. } => &[],
            },
            _ => &self.identify_records,
        }
    }

    /// What is known of a vehicle.
    pub fn view(&self, v: Vehicle) -> &VehicleView {
        &self.views[idx(v)]
    }

    /// The counters of the perception link.
    pub fn perception_counters(&self) -> view::LinkCounters {
        self.perception_counters
    }

    /// The mission frame, once the UGV's origin is known.
    pub fn frame(&self) -> Option<&MissionFrame> {
        self.frame.as_ref()
    }

    /// True once [`Action::Finished`] has been handed out.
    pub fn is_done(&self) -> bool {
        matches!(self.stage, Stage::Done)
    }

    /// Run time at which the mission (the first control step) started.
    pub fn mission_start_s(&self) -> Option<f64> {
        self.mission_start_s
    }

    /// The next action to carry out.
    pub fn poll_action(&mut self) -> Option<Action> {
        self.actions.pop_front()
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
            .commands
            .iter()
            .filter_map(|c| c.next_deadline_s())
            .fold(f64::INFINITY, f64::min);
        stage.min(commands).min(self.next_heartbeat_s)
    }

    /// Feeds one input at run time `now_s` (vehicle seconds, never decreasing).
    pub fn handle(&mut self, now_s: f64, input: Input<'_>) {
        if matches!(self.stage, Stage::Done) {
            return;
        }
        self.now_s = self.now_s.max(now_s);
        match input {
            Input::Frame { link, header, msg } => {
                self.on_frame(link, header, msg);
                self.smooth_positions();
                self.sample_preflight_offset();
            }
            Input::Undecodable { link } => match link.vehicle() {
                Some(v) => self.views[idx(v)].counters.undecodable += 1,
                None => self.perception_counters.undecodable += 1,
            },
            Input::Refused { link, refusal } => self.on_refused(link, refusal),
            Input::Tick => {}
            Input::Shutdown(signal) => self.on_shutdown(signal),
        }
        self.run();
    }

    // ---- inputs ----------------------------------------------------------

    fn vehicle_of_sysid(&self, sysid: u32) -> Option<Vehicle> {
        let (u, a) = (
            u32::from(self.mission.ugv.system_id),
            u32::from(self.mission.uav.system_id),
        );
        if sysid == u {
            Some(Vehicle::Ugv)
        } else if sysid == a {
            Some(Vehicle::Uav)
        } else {
            None
        }
    }

    fn on_refused(&mut self, link: LinkId, refusal: crate::link::signing::Refusal) {
        match link.vehicle() {
            Some(v) => self.views[idx(v)].counters.refused_by_signing += 1,
            None => self.perception_counters.refused_by_signing += 1,
        }
        let now = self.now_s;
        let slot = &mut self.refused[link_index(link)];
        match slot {
            Some(r) => {
                r.count += 1;
                r.last = refusal;
            }
            None => {
                *slot = Some(RefusedFrames {
                    first_s: now,
                    last: refusal,
                    count: 1,
                });
                self.event(EventKind::FramesRefused { link, refusal });
            }
        }
    }

    fn on_frame(&mut self, link: LinkId, header: &MavHeader, msg: &MavMessage) {
        let now = self.now_s;
        let sender = self.vehicle_of_sysid(header.system_id);
        // Both vehicles on one shared link are told apart by system id; on
        // its own link a vehicle is the one with that link's id.
        let counted = link.vehicle();
        match counted {
            Some(v) => self.views[idx(v)].counters.received += 1,
            None => self.perception_counters.received += 1,
        }
        let decoded = codec::decode(msg);
        // Obstacles: from the perception source's id, or the UGV's (a
        // companion on the UGV shares its system id).
        let from_perception = self
            .config
            .perception
            .system_id
            .is_some_and(|id| u32::from(id) == header.system_id)
            || sender == Some(Vehicle::Ugv)
            || link == LinkId::Perception;
        match &decoded {
            // A companion's own HEARTBEAT says the perception source is alive.
            Ok(Some(Decoded::Heartbeat(hb)))
                if from_perception
                    && (header.component_id != AUTOPILOT_COMPONENT_ID
                        || link == LinkId::Perception
                        || hb.autopilot == codec::Autopilot::Invalid) =>
            {
                self.perception_heard_s = Some(now);
                if sender != Some(Vehicle::Ugv) || header.component_id != AUTOPILOT_COMPONENT_ID {
                    self.count_accepted(counted);
                    return;
                }
            }
            Ok(Some(Decoded::Obstacle(o))) if from_perception => {
                self.perception_heard_s = Some(now);
                let measured_s = self
                    .perception_clock
                    .measured_at(f64::from(o.time_boot_ms) / 1000.0, now);
                if let Some(p) = self.place(o) {
                    self.remember_obstacle(p, measured_s);
                }
                self.count_accepted(counted);
                return;
            }
            Ok(Some(Decoded::ObstacleSectors(o))) if from_perception => {
                self.perception_heard_s = Some(now);
                for p in self.place_sectors(o) {
                    self.remember_obstacle(p, now);
                }
                self.count_accepted(counted);
                return;
            }
            _ => {}
        }
        let Some(vehicle) = sender else {
            match counted {
                Some(v) => self.views[idx(v)].counters.foreign += 1,
                None => self.perception_counters.foreign += 1,
            }
            return;
        };
        let decoded = match decoded {
            Ok(Some(d)) => d,
            Ok(None) => {
                self.views[idx(vehicle)].counters.ignored += 1;
                return;
            }
            Err(e) => {
                tracing::debug!(error = %e, %vehicle, "dropped a message");
                let view = &mut self.views[idx(vehicle)];
                view.counters.rejected_values += 1;
                view.rejected.insert(
                    mavlink::Message::message_id(msg),
                    At {
                        value: printable(&e.to_string(), 200),
                        at_s: now,
                    },
                );
                return;
            }
        };
        if let Decoded::LandingTarget(report) = &decoded {
            // The UAV's camera (a companion sharing its system id).
            let view = &mut self.views[idx(vehicle)];
            if vehicle == Vehicle::Uav {
                view.counters.accepted += 1;
                self.on_landing_target(report);
            } else {
                view.counters.ignored += 1;
            }
            return;
        }
        let max_speed = match vehicle {
            Vehicle::Ugv => self.mission.ugv.max_speed_mps,
            Vehicle::Uav => self
                .mission
                .uav
                .max_speed_mps
                .max(self.mission.uav.max_climb_mps),
        };
        let our_id = self.config.our_system_id;
        // Once the vehicles fly, a teleport is lost telemetry for good.
        let in_flight = !matches!(self.stage, Stage::Startup(_));
        let view = &mut self.views[idx(vehicle)];
        view.counters.accepted += 1;
        match decoded {
            Decoded::Heartbeat(hb) => {
                // A companion or gimbal shares the id: only the autopilot's
                // heartbeat says the mode.
                if hb.autopilot == codec::Autopilot::Invalid
                    || header.component_id != AUTOPILOT_COMPONENT_ID
                {
                    view.counters.ignored += 1;
                    view.counters.accepted -= 1;
                    return;
                }
                view.heartbeat = Some(At {
                    value: hb,
                    at_s: now,
                });
            }
            Decoded::LocalPosition(p) => view.apply_local_position(p, now, max_speed, in_flight),
            Decoded::Attitude(a) => {
                view.attitude = Some(At {
                    value: a,
                    at_s: now,
                })
            }
            Decoded::GlobalPosition(g) => {
                view.global_position = Some(At {
                    value: g,
                    at_s: now,
                })
            }
            Decoded::EkfOrigin(o) => view.apply_origin(o, now),
            Decoded::LandedState(l) => {
                view.landed_state = Some(At {
                    value: l,
                    at_s: now,
                })
            }
            Decoded::SysStatus(s) => {
                view.sys_status = Some(At {
                    value: s,
                    at_s: now,
                })
            }
            Decoded::EkfStatus(s) => {
                view.ekf_status = Some(At {
                    value: s,
                    at_s: now,
                })
            }
            Decoded::CommandAck(a) => {
                if a.target_system.is_some_and(|id| id != our_id) {
                    return;
                }
                let view = &self.views[idx(vehicle)];
                self.commands[idx(vehicle)].on_ack(&a, now, view);
            }
            Decoded::StatusText(s) => {
                let text = printable(&s.text, SAID_MAX_CHARS);
                let severity = s.severity;
                view.push_status_text(s, now);
                let t = self.event_time();
                self.event_at(
                    t,
                    EventKind::VehicleSaid {
                        vehicle,
                        severity: severity_name(severity).into(),
                        text,
                    },
                );
            }
            // Landing targets were taken above.
            Decoded::Obstacle(_) | Decoded::ObstacleSectors(_) | Decoded::LandingTarget(_) => {}
        }
    }

    fn count_accepted(&mut self, link_vehicle: Option<Vehicle>) {
        match link_vehicle {
            Some(v) => self.views[idx(v)].counters.accepted += 1,
            None => self.perception_counters.accepted += 1,
        }
    }

    /// Places a report in the mission frame with the UGV's pose now; `None`
    /// before the frame or the UGV's pose is known. The pose comes in other
    /// messages, at other instants: a yaw 40 ms older than the report on a
    /// UGV turning at 1 rad/s swings a box 1.2 m away by 5 cm a report
    /// (measured over UDP), which the tracker must not read as walking.
    fn place(&self, o: &ObstacleReport) -> Option<PlacedObstacle> {
        let frame = self.frame.as_ref()?;
        let ugv = &self.views[0];
        let mut swing_m = 0.0;
        let centre_m = match o.position {
            ObstaclePosition::BodyFrd {
                forward_m, right_m, ..
            } => {
                let turn = ugv.yaw_rate_enu_radps().unwrap_or(0.0).abs();
                swing_m = turn * forward_m.hypot(right_m) * POSE_SKEW_S;
                let pos = ugv.position_in(frame)?;
                let (s, c) = ugv.yaw_enu()?.0.sin_cos();
                // FRD: y is to the right, ENU's left is +y.
                let left = -right_m;
                Vector2::new(
                    pos.0.x + c * forward_m - s * left,
                    pos.0.y + s * forward_m + c * left,
                )
            }
            // Local NED positions are relative to the UGV's EKF origin.
            ObstaclePosition::LocalNed(ned) => {
                frame.local_to_mission(&ugv.ekf_origin?.value, ned).xy()
            }
        };
        Some(PlacedObstacle {
            obstacle_id: o.obstacle_id,
            centre_m,
            swing_m,
        })
    }

    /// A ring of range sectors as obstacles: each run of neighbouring
    /// sectors that see something is one obstacle, centred
    /// `perception.sector_obstacle_radius_m` beyond the nearest return along
    /// its ray (a range sensor sees a surface, the planner wants a centre).
    fn place_sectors(&self, o: &codec::ObstacleSectors) -> Vec<PlacedObstacle> {
        let (Some(frame), ugv) = (self.frame.as_ref(), &self.views[0]) else {
            return Vec::new();
        };
        let (Some(pos), Some(yaw)) = (ugv.position_in(frame), ugv.yaw_enu()) else {
            return Vec::new();
        };
        let n = o.distances_m.len();
        // Start the scan after an empty sector so a run across index 0 stays whole.
        let Some(start) = (0..n).find(|&i| o.distances_m[i].is_none()) else {
            return Vec::new();
        };
        let radius = self.config.perception.sector_obstacle_radius_m;
        let mut out = Vec::new();
        let mut run: Option<(usize, f64)> = None;
        for k in 1..=n {
            let i = (start + k) % n;
            match (o.distances_m[i], run) {
                (Some(d), None) => run = Some((i, d)),
                (Some(d), Some((_, best))) if d < best => run = Some((i, d)),
                (Some(_), Some(_)) | (None, None) => {}
                (None, Some((nearest, d))) => {
                    // Clockwise angle from the front (or north) → ENU.
                    let cw = o.angle_offset_rad + o.increment_rad * nearest as f64;
                    let heading = if o.north_aligned {
                        std::f64::consts::FRAC_PI_2 - cw
                    } else {
                        yaw.0 - cw
                    };
                    let (s, c) = heading.sin_cos();
                    let reach = d + radius;
                    out.push(PlacedObstacle {
                        obstacle_id: SECTOR_OBSTACLE_ID_BASE.saturating_add(nearest as u16),
                        centre_m: Vector2::new(pos.0.x + c * reach, pos.0.y + s * reach),
                        // A sector ring's centre never counts as moving.
                        swing_m: 0.0,
                    });
                    run = None;
                }
            }
        }
        out
    }

    fn remember_obstacle(&mut self, o: PlacedObstacle, at_s: f64) {
        let report = At { value: o, at_s };
        if let Some(old) = self
            .obstacles
            .iter_mut()
            .find(|r| r.value.obstacle_id == o.obstacle_id)
        {
            *old = report;
        } else {
            if self.obstacles.len() >= MAX_TRACKED_OBSTACLES {
                self.obstacles.remove(0);
            }
            self.obstacles.push(report);
        }
    }

    fn on_shutdown(&mut self, signal: Signal) {
        let t = self.event_time();
        match &self.stage {
            Stage::SafeEnd(_) => {
                self.event_at(t, EventKind::SignalDuringSafeEnd { signal });
            }
            Stage::Startup(_) => {
                self.event_at(t, EventKind::Interrupted { signal });
                self.begin_safe_end(Err(StartError::Interrupted(signal)), false);
            }
            Stage::Flying(_) => {
                self.event_at(t, EventKind::Interrupted { signal });
                let land = self.mission.failsafe.on_interrupt == InterruptAction::Land;
                self.begin_safe_end(
                    Ok(Outcome::Stopped(StopReason::Interrupted { signal })),
                    land,
                );
            }
            Stage::Done => {}
        }
    }

    // ---- the loop --------------------------------------------------------

    /// Everything time-driven, after any input.
    fn run(&mut self) {
        let now = self.now_s;
        if now >= self.next_heartbeat_s {
            self.next_heartbeat_s = now + HEARTBEAT_PERIOD_S;
            let hb = codec::encode_controller_heartbeat(self.config.controller_kind);
            for v in self.used() {
                self.send(v, hb.clone());
            }
        }
        self.poll_commands();
        match &self.stage {
            Stage::Startup(s) if now >= s.next_tick_s => self.startup_tick(),
            Stage::Flying(f) if now >= f.next_tick_s => self.flight_tick(),
            Stage::SafeEnd(s) if now >= s.next_tick_s => self.safe_end_tick(),
            _ => {}
        }
        self.poll_commands();
        self.take_finished_commands();
    }

    fn poll_commands(&mut self) {
        for v in Vehicle::BOTH {
            let i = idx(v);
            if let Some(msg) = self.commands[i].poll(self.now_s, &self.views[i]) {
                self.send(v, msg);
            }
        }
    }

    fn send(&mut self, v: Vehicle, msg: MavMessage) {
        self.views[idx(v)].counters.sent += 1;
        self.actions.push_back(Action::Send {
            link: v.into(),
            msg,
        });
    }

    /// Run time of events: mission time once flying.
    fn event_time(&self) -> f64 {
        match &self.stage {
            Stage::Flying(f) => self.now_s - f.start_s,
            Stage::SafeEnd(s) => self.now_s - s.t0_s,
            _ => self.now_s,
        }
    }

    fn event_at(&mut self, t_s: f64, kind: EventKind) {
        self.actions.push_back(Action::Event(Event { t_s, kind }));
    }

    fn event(&mut self, kind: EventKind) {
        let t = self.event_time();
        self.event_at(t, kind);
    }

    fn take_finished_commands(&mut self) {
        for v in Vehicle::BOTH {
            while let Some(f) = self.commands[idx(v)].take_finished() {
                self.on_command_finished(v, f);
            }
        }
    }

    fn on_command_finished(&mut self, v: Vehicle, f: Finished) {
        match &self.stage {
            Stage::Startup(_) => self.startup_command(v, f),
            Stage::Flying(_) => self.flight_command(v, f),
            Stage::SafeEnd(_) => self.safe_end_command(v, f),
            Stage::Done => {}
        }
    }

    // ---- start-up --------------------------------------------------------

    fn startup(&mut self) -> &mut Startup {
        match &mut self.stage {
            Stage::Startup(s) => s,
            _ => unreachable!("start-up only"),
        }
    }

    /// The streams a mission needs from a vehicle, and the ones that help.
    fn streams(&self, v: Vehicle) -> Vec<(TelemetryMessage, f64, bool)> {
        let fast = (STREAMS_PER_PERIOD / self.mission.controller.period_s)
            .min(codec::MAX_MESSAGE_RATE_HZ / 2.0);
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

    fn startup_tick(&mut self) {
        let now = self.now_s;
        {
            let s = self.startup();
            s.next_tick_s = now + STARTUP_TICK_S;
        }
        // Heartbeats, and the right vehicles.
        for v in self.used() {
            if let Some(hb) = self.views[idx(v)].heartbeat {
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
                    return self.finish(Err(StartError::WrongVehicle {
                        vehicle: v,
                        found: format!("{:?}", hb.value.vehicle_type),
                        expected,
                        key: v.connection_key(),
                    }));
                }
                if !self.startup().streams_asked[idx(v)] {
                    self.startup().streams_asked[idx(v)] = true;
                    for (message, rate_hz, _) in self.streams(v) {
                        self.commands[idx(v)]
                            .push(CommandRequest::SetMessageInterval { message, rate_hz });
                    }
                }
            }
        }
        let unheard: Vec<Vehicle> = self
            .used()
            .into_iter()
            .filter(|v| self.views[idx(*v)].heartbeat.is_none())
            .collect();
        // Unheard because signing refuses all it sends: say so now.
        for v in &unheard {
            if let Some(r) = self.refused[link_index((*v).into())] {
                if now - r.first_s > REFUSED_SIGNING_GRACE_S {
                    return self.finish(Err(StartError::SigningRefused {
                        vehicle: *v,
                        refusal: r.last,
                        count: r.count,
                    }));
                }
            }
        }
        if unheard.is_empty() {
            self.startup().heard_both_s.get_or_insert(now);
        } else {
            let began = self.startup().began_s;
            if now - began > self.config.connect_timeout_s {
                let v = unheard[0];
                return self.finish(Err(StartError::NoHeartbeat {
                    vehicle: v,
                    timeout_s: self.config.connect_timeout_s,
                    key: v.connection_key(),
                }));
            }
        }
        // A needed stream refused and still absent.
        let refused: Vec<_> = self.startup().refused.clone();
        for (v, message, at_s, error) in refused {
            let needed = self.streams(v).iter().any(|(m, _, n)| *m == message && *n);
            if needed && !self.seen(v, message) && now - at_s > REFUSED_STREAM_GRACE_S {
                return self.finish(Err(StartError::StreamRefused {
                    vehicle: v,
                    message: message.name(),
                    error,
                    hint: stream_hint(message),
                }));
            }
        }
        match self.startup().step {
            StartStep::Checklist => {
                self.startup_checklist();
                if !matches!(self.stage, Stage::Startup(_)) {
                    return;
                }
            }
            StartStep::ArmUgv => {
                if self.views[0].armed() == Some(true) {
                    return self.begin_flight();
                }
                let after = self.startup().arm_after_s;
                if now >= after && !self.commands[0].busy() {
                    self.commands[0].push(CommandRequest::Arm);
                }
            }
            StartStep::ArmedWait(since) => {
                if self.views[0].armed() == Some(true) {
                    return self.begin_flight();
                }
                if now - since > ARMED_HEARTBEAT_S {
                    // Accepted but not shown: ask again.
                    self.startup().step = StartStep::ArmUgv;
                }
            }
            StartStep::Guided => {}
        }
        let deadline_from = self.startup().heard_both_s;
        if let Some(heard_s) = deadline_from {
            if now - heard_s > self.config.startup_timeout_s {
                let mut missing = self.missing();
                if missing.is_empty() {
                    missing.push(match self.startup().step {
                        StartStep::Guided => "both vehicles in GUIDED".to_string(),
                        _ => "the UGV armed".to_string(),
                    });
                }
                self.finish(Err(StartError::NotReady {
                    timeout_s: self.config.startup_timeout_s,
                    missing,
                }));
            }
        }
    }

    /// Whether a message of `kind` has come from `v`.
    fn seen(&self, v: Vehicle, kind: TelemetryMessage) -> bool {
        let view = &self.views[idx(v)];
        match kind {
            TelemetryMessage::LocalPositionNed => view.local_position.is_some(),
            TelemetryMessage::Attitude => view.attitude.is_some(),
            TelemetryMessage::ExtendedSysState => view.landed_state.is_some(),
            TelemetryMessage::SysStatus => view.sys_status.is_some(),
            TelemetryMessage::EkfStatusReport => view.ekf_status.is_some(),
            TelemetryMessage::GpsGlobalOrigin => view.ekf_origin.is_some(),
            TelemetryMessage::GlobalPositionInt => view.global_position.is_some(),
            TelemetryMessage::Heartbeat => view.heartbeat.is_some(),
            TelemetryMessage::ObstacleDistance3d => !self.obstacles.is_empty(),
        }
    }

    /// Whether the run needs a live perception source.
    fn needs_perception(&self) -> bool {
        self.program == Program::Mission && self.mission.perception.required
    }

    /// Whether the perception source has been silent too long.
    fn perception_stale(&self) -> bool {
        self.needs_perception()
            && self
                .perception_heard_s
                .is_none_or(|t| self.now_s - t > self.mission.failsafe.perception_timeout_s)
    }

    /// Whether arming `v` is needed before the mission can start.
    fn must_arm_at_start(&self, v: Vehicle) -> bool {
        if let Program::Identify(_) = self.program {
            return v == Vehicle::Uav;
        }
        match v {
            Vehicle::Ugv => true,
            // A UAV on the ground arms for its first take-off: do not start
            // the mission while it could not.
            Vehicle::Uav => !self.mission.uav.start.is_flying(),
        }
    }

    /// What the start-up still waits for, one phrase each.
    fn missing(&self) -> Vec<String> {
        let now = self.now_s;
        let mut missing = Vec::new();
        if let Stage::Startup(st) = &self.stage {
            for (v, message, _, _) in &st.refused {
                let needed = self.streams(*v).iter().any(|(m, _, n)| m == message && *n);
                if needed && !self.seen(*v, *message) {
                    missing.push(format!("{v}: {} (refused)", message.name()));
                }
            }
        }
        if self.needs_perception() && self.perception_heard_s.is_none() {
            missing.push(
                "perception: no HEARTBEAT or obstacle report from the perception source yet \
                 (avoidance is on; set perception.required = false for a source that is silent \
                 while it sees nothing)"
                    .into(),
            );
        }
        for v in self.used() {
            let view = &self.views[idx(v)];
            if view.heartbeat.is_none() {
                missing.push(format!("{v}: no HEARTBEAT yet"));
                continue;
            }
            // A position source that teleports (GPS glitch, hostile link)
            // is not flown on until it has been steady a while.
            if let Some(why) = view
                .implausible
                .as_ref()
                .filter(|w| now - w.at_s < STARTUP_STEADY_S)
            {
                missing.push(format!(
                    "{v}: telemetry not plausible: {} (waiting for {STARTUP_STEADY_S} s of steady reports)",
                    why.value
                ));
                continue;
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
                continue;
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
            if self.must_arm_at_start(v)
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
        missing
    }

    fn startup_checklist(&mut self) {
        let now = self.now_s;
        // Ask for each origin until it comes.
        for v in self.used() {
            let i = idx(v);
            if self.views[i].heartbeat.is_some() && self.views[i].ekf_origin.is_none() {
                let asked = self.startup().origin_asked_s[i];
                let request = CommandRequest::RequestMessage {
                    message: TelemetryMessage::GpsGlobalOrigin,
                };
                if asked.is_none_or(|t| now - t >= ORIGIN_REQUEST_PERIOD_S)
                    && !self.commands[i].has(&request)
                {
                    self.startup().origin_asked_s[i] = Some(now);
                    self.commands[i].push(request);
                }
            }
        }
        let missing = self.missing();
        if missing != self.startup().last_missing {
            self.startup().last_missing = missing.clone();
            if !missing.is_empty() {
                self.event(EventKind::StartupWaiting {
                    missing: missing.clone(),
                });
            }
        }
        if !missing.is_empty() {
            return;
        }
        // A jump during the start-up that has been steady since is past:
        // the flight starts with a clean record (the count stays).
        for v in self.used() {
            if let Some(why) = self.views[idx(v)].implausible.take() {
                self.event(EventKind::TelemetryImplausible {
                    vehicle: v,
                    what: format!("{} during the start-up; steady since", why.value),
                });
            }
        }
        // Everything reported: anchor the frame (the UGV's origin, or the
        // UAV's when it flies alone), check, GUIDED.
        let anchor = if self.uses(Vehicle::Ugv) { 0 } else { 1 };
        let Some(origin) = self.views[anchor].ekf_origin else {
            return;
        };
        let frame = match MissionFrame::new(origin.value) {
            Ok(f) => f,
            Err(e) => return self.finish(Err(StartError::Frame(e.to_string()))),
        };
        self.frame = Some(frame);
        let check = match self.program {
            Program::Mission => {
                preflight_check(&self.mission, &self.views[0], &self.views[1], &frame)
            }
            Program::Identify(_) => identify_preflight(&self.views[1]),
        };
        if let Err(why) = check {
            return self.finish(Err(StartError::PreFlight(why)));
        }
        self.startup().step = StartStep::Guided;
        for v in self.used() {
            self.commands[idx(v)].push(CommandRequest::SetMode(guided_mode(v)));
        }
    }

    fn startup_command(&mut self, v: Vehicle, f: Finished) {
        let now = self.now_s;
        match (f.request, &f.end) {
            (CommandRequest::SetMessageInterval { message, .. }, CommandEnd::Accepted) => {
                let _ = message;
            }
            (CommandRequest::SetMessageInterval { message, .. }, end) => {
                let needed = self.streams(v).iter().any(|(m, _, n)| *m == message && *n);
                let error = end.to_string();
                self.event(EventKind::StreamRefused {
                    vehicle: v,
                    message: message.name().into(),
                    needed,
                    error: error.clone(),
                });
                self.startup().refused.push((v, message, now, error));
            }
            // The origin request is repeated until the origin comes.
            (CommandRequest::RequestMessage { .. }, _) => {}
            (CommandRequest::SetMode(_), CommandEnd::Accepted) => {
                let both = self
                    .used()
                    .iter()
                    .all(|w| self.views[idx(*w)].mode() == Some(guided_mode(*w)));
                if both && self.startup().step == StartStep::Guided {
                    if !self.uses(Vehicle::Ugv) || self.views[0].armed() == Some(true) {
                        self.begin_flight();
                    } else {
                        self.startup().step = StartStep::ArmUgv;
                        self.commands[0].push(CommandRequest::Arm);
                    }
                }
            }
            (CommandRequest::SetMode(mode), end) => {
                let error = end.to_string();
                self.finish(Err(StartError::Command {
                    vehicle: v,
                    command: format!("GUIDED ({mode})"),
                    error,
                }))
            }
            (CommandRequest::Arm, CommandEnd::Accepted) => {
                self.startup().step = StartStep::ArmedWait(now);
            }
            (CommandRequest::Arm, end) => {
                if self.arm_refusal_is_transient(v, end) {
                    self.event(EventKind::ArmNotYet {
                        vehicle: v,
                        error: end.to_string(),
                    });
                    let s = self.startup();
                    s.step = StartStep::ArmUgv;
                    s.arm_after_s = now + ARM_RETRY_S;
                } else {
                    let error = end.to_string();
                    self.finish(Err(StartError::Command {
                        vehicle: v,
                        command: "arm".into(),
                        error,
                    }))
                }
            }
            _ => {}
        }
    }

    /// An arming refusal that clears by itself: the vehicle says its
    /// pre-arm checks fail (SYS_STATUS), says TEMPORARILY_REJECTED, or does
    /// not report its pre-arm state at all (then only the words tell, and a
    /// fresh firmware says "Arm: …" for a minute). Not a lost ack.
    fn arm_refusal_is_transient(&self, v: Vehicle, end: &CommandEnd) -> bool {
        let CommandEnd::Refused { result, .. } = end else {
            return false;
        };
        let prearm = self.views[idx(v)]
            .sys_status
            .and_then(|s| s.value.prearm_ok);
        *result == CommandResult::TemporarilyRejected
            || prearm == Some(false)
            || (prearm.is_none() && *result == CommandResult::Failed)
    }

    fn begin_flight(&mut self) {
        let now = self.now_s;
        self.event_at(0.0, EventKind::Ready { after_s: now });
        if self.mission.relative.estimates() && self.relative.measurements() > 0 {
            let d = self.relative.offset();
            let kind = EventKind::OffsetEstimated {
                east_m: d.east(),
                north_m: d.north(),
                up_m: d.up(),
                sigma_h_m: self.relative.sigma_h_m(),
                measurements: self.relative.measurements(),
            };
            self.event_at(0.0, kind);
        }
        self.mission_start_s = Some(now);
        tracing::info!("both vehicles ready; flying '{}'", self.mission.name);
        self.stage = Stage::Flying(Box::new(Flight {
            start_s: now,
            next_tick_s: now,
            program: match &self.program {
                Program::Mission => {
                    FlightProgram::Mission(Box::new(Executor::new(self.mission.clone())))
                }
                Program::Identify(plan) => FlightProgram::Identify(Box::new(
                    crate::executor::identify::Sequence::new(plan.clone()),
                )),
            },
            stale_since: None,
            last_command_ok: None,
            command_retry_after_s: 0.0,
            last_phase: None,
            last_arc: None,
        }));
    }

    // ---- flight ----------------------------------------------------------

    fn flight(&mut self) -> &mut Flight {
        match &mut self.stage {
            Stage::Flying(f) => f,
            _ => unreachable!("flight only"),
        }
    }

    fn flight_tick(&mut self) {
        let now = self.now_s;
        let period = self.mission.controller.period_s;
        let (start_s, next) = {
            let f = self.flight();
            // Keep the period's grid; after a stall skip, never burst.
            f.next_tick_s = if now - f.next_tick_s > period {
                now + period
            } else {
                f.next_tick_s + period
            };
            (f.start_s, f.next_tick_s)
        };
        let _ = next;
        let t_s = now - start_s;
        self.relative.predict(now);
        if self.mission.relative.uses_target() {
            let lost_s = self.mission.relative.target_lost_s;
            let in_sight = self
                .relative
                .last_target_t_s()
                .is_some_and(|t| now - t <= lost_s);
            if in_sight != self.target_in_sight {
                self.target_in_sight = in_sight;
                let sigma_h_m = self.relative.sigma_h_m();
                self.event(EventKind::LandingTarget {
                    seen: in_sight,
                    sigma_h_m,
                });
            }
        }
        if t_s > self.mission.sim.max_duration_s {
            return self.begin_safe_end(
                Ok(Outcome::Failed(FailReason::MaxDuration {
                    limit_s: self.mission.sim.max_duration_s,
                })),
                true,
            );
        }
        // Someone else took a vehicle, or it disarmed under us.
        let lost = if self.uses(Vehicle::Ugv) {
            control_lost(&self.views[0], &self.views[1])
        } else {
            control_lost(&VehicleView::default(), &self.views[1])
        };
        if let Some(reason) = lost {
            let land = uav_in_guided(&self.views[1]);
            return self.begin_safe_end(Ok(Outcome::Failed(reason)), land);
        }
        // Freshness and plausibility.
        let timeout_s = self.mission.failsafe.telemetry_timeout_s;
        let mut stale = Vec::new();
        for v in self.used() {
            let view = &self.views[idx(v)];
            if view.implausible.is_some() || view.position_age_s(now) > timeout_s {
                stale.push(v);
            }
        }
        let perception_stale = self.perception_stale();
        if !stale.is_empty() || perception_stale {
            let first = self.flight().stale_since.is_none();
            if first {
                for v in &stale {
                    if let Some(what) = self.views[idx(*v)].implausible.as_ref() {
                        let what = what.value.clone();
                        self.event(EventKind::TelemetryImplausible { vehicle: *v, what });
                    }
                }
                if perception_stale {
                    self.event(EventKind::PerceptionStale);
                    tracing::warn!(
                        "the perception source is silent: stopping the UGV, holding the UAV"
                    );
                }
                if !stale.is_empty() {
                    self.event(EventKind::TelemetryStale {
                        vehicles: stale.clone(),
                    });
                    tracing::warn!(
                        "telemetry stale from {}: stopping the UGV, holding the UAV",
                        crate::executor::outcome::join(&stale)
                    );
                }
                self.flight().stale_since = Some((now, stale.clone()));
            }
            let since = self.flight().stale_since.as_ref().map_or(now, |s| s.0);
            // Safe-state setpoints only, one per period.
            if self.uses(Vehicle::Ugv) {
                self.send_ugv_setpoint(0.0, 0.0);
            }
            if self.views[1].landed() == Some(LandedState::InAir) {
                self.send_uav_hover();
            }
            let stale_for = now - since;
            if stale_for > self.mission.failsafe.hold_then_land_s {
                let reason = match stale.iter().find_map(|v| {
                    self.views[idx(*v)]
                        .implausible
                        .as_ref()
                        .map(|w| (*v, w.value.clone()))
                }) {
                    Some((vehicle, what)) => FailReason::TelemetryImplausible { vehicle, what },
                    None if stale.is_empty() => FailReason::PerceptionLost {
                        lost_for_s: stale_for,
                        timeout_s: self.mission.failsafe.perception_timeout_s,
                    },
                    None => FailReason::TelemetryLost {
                        vehicles: stale,
                        lost_for_s: stale_for,
                        timeout_s,
                    },
                };
                return self.begin_safe_end(Ok(Outcome::Failed(reason)), true);
            }
            return;
        }
        if let Some((since, _)) = self.flight().stale_since.take() {
            self.event(EventKind::TelemetryBack {
                after_s: now - since,
            });
            tracing::info!("telemetry back after {:.1} s; resuming", now - since);
        }
        let Some(frame) = self.frame else {
            return;
        };
        if matches!(self.flight().program, FlightProgram::Identify(_)) {
            return self.identify_tick(&frame, t_s);
        }
        let Some(obs) = self.observe(&frame, t_s) else {
            return;
        };
        let (step, centre, new_arc) = {
            let f = self.flight();
            let FlightProgram::Mission(executor) = &mut f.program else {
                return;
            };
            let step = executor.step(&obs);
            let centre = executor.platform_centre(&obs.ugv);
            let new_arc = match executor.active_arc() {
                Some(arc) if f.last_arc != Some(arc.seq) => {
                    f.last_arc = Some(arc.seq);
                    Some(crate::avoid::trace::trace_arc(arc, t_s))
                }
                _ => None,
            };
            (step, centre, new_arc)
        };
        if self.flight().last_phase != Some(step.phase_index) {
            self.flight().last_phase = Some(step.phase_index);
            self.event(EventKind::Phase {
                index: step.phase_index,
                phase: step.phase.name().into(),
            });
        }
        let outcome = step.outcome.clone();
        let ugv = step.ugv;
        let uav = step.uav;
        self.actions.push_back(Action::Step(Box::new(StepRecord {
            obs,
            step,
            platform_centre_m: centre,
            new_arc,
        })));
        if let Some(o) = outcome {
            return self.begin_safe_end(Ok(o), false);
        }
        self.send_ugv_setpoint(ugv.speed_mps, ugv.turn_rate_radps);
        self.uav_action(uav, t_s);
    }

    /// One period of `tandem identify`: the UAV's state to the step
    /// sequence, its action to the UAV.
    fn identify_tick(&mut self, frame: &MissionFrame, t_s: f64) {
        use crate::executor::identify::{IdentifyAction, SequenceEnd, UavSample};
        let uav = &self.views[1];
        let (Some(position), Some(yaw)) = (uav.position_in(frame), uav.yaw_enu()) else {
            return;
        };
        let velocity = uav.velocity_enu().unwrap_or_default();
        let landed = uav.landed().unwrap_or(LandedState::OnGround);
        let sample = UavSample {
            t_s,
            position: [position.0.x, position.0.y, position.0.z],
            velocity: [velocity.0.x, velocity.0.y, velocity.0.z],
            yaw_rad: yaw.0,
            yaw_rate_radps: uav.yaw_rate_enu_radps().unwrap_or(0.0),
            armed: uav.armed() == Some(true),
            landed,
        };
        let action = {
            let f = self.flight();
            let FlightProgram::Identify(seq) = &mut f.program else {
                return;
            };
            let before = seq.stage_name();
            let action = seq.step(&sample);
            (action, before != seq.stage_name(), seq.stage_name())
        };
        if action.1 {
            self.event(EventKind::Phase {
                index: 0,
                phase: format!("identify: {}", action.2),
            });
        }
        let uav_action = match action.0 {
            IdentifyAction::Nothing => UavAction::None,
            IdentifyAction::Arm => UavAction::Arm,
            IdentifyAction::TakeOff { altitude_m } => UavAction::TakeOff { altitude_m },
            IdentifyAction::Velocity {
                velocity,
                yaw_rate_radps,
            } => UavAction::Velocity(crate::core::control::UavCommand {
                velocity,
                yaw_rate_radps,
            }),
            IdentifyAction::Done(end) => {
                if let FlightProgram::Identify(seq) = &self.flight().program {
                    self.identify_records = seq.records().to_vec();
                }
                let outcome = match end {
                    SequenceEnd::Completed => Outcome::Completed,
                    SequenceEnd::Stopped { why } => Outcome::Stopped(StopReason::Limit { why }),
                };
                return self.begin_safe_end(Ok(outcome), true);
            }
        };
        self.uav_action(uav_action, t_s);
    }

    fn uav_action(&mut self, action: UavAction, t_s: f64) {
        let now = self.now_s;
        let cooling = |f: &Flight, kind: CommandKind| {
            let cooldown = match kind {
                // ArduCopter stays ON_GROUND for its 2.3 s motor spool-up
                // after accepting a take-off (measured).
                CommandKind::TakeOff => TAKEOFF_COOLDOWN_S,
                _ => COMMAND_COOLDOWN_S,
            };
            f.last_command_ok
                .is_some_and(|(k, t)| k == kind && now - t < cooldown)
                || now < f.command_retry_after_s
        };
        let request = match action {
            UavAction::None => return,
            UavAction::Velocity(c) => {
                let v = Enu::new(c.velocity[0], c.velocity[1], c.velocity[2]);
                return self.send_uav_velocity(v, c.yaw_rate_radps);
            }
            UavAction::Trajectory(t) => return self.send_uav_trajectory(&t),
            UavAction::Arm => CommandRequest::Arm,
            UavAction::TakeOff { altitude_m } => CommandRequest::Takeoff { altitude_m },
            UavAction::Disarm => CommandRequest::Disarm { force: false },
        };
        let _ = t_s;
        let Some(kind) = command_kind(&request) else {
            return;
        };
        if self.commands[1].busy() || cooling(self.flight(), kind) {
            return;
        }
        self.commands[1].push(request);
    }

    fn flight_command(&mut self, v: Vehicle, f: Finished) {
        let now = self.now_s;
        let Some(kind) = command_kind(&f.request) else {
            return;
        };
        if f.end.is_accepted() {
            self.flight().last_command_ok = Some((kind, now));
            return;
        }
        if f.end == CommandEnd::Abandoned {
            return;
        }
        // A retry whose first attempt worked but whose ack was lost is
        // refused by the vehicle (it already took off): the telemetry, not
        // the last ack, says what happened.
        if already_done(kind, &self.views[idx(v)]) {
            self.event(EventKind::DoneDespiteError {
                vehicle: v,
                command: kind,
                error: f.end.to_string(),
            });
            self.flight().last_command_ok = Some((kind, now));
            return;
        }
        if kind == CommandKind::Arm && self.arm_refusal_is_transient(v, &f.end) {
            self.event(EventKind::ArmNotYet {
                vehicle: v,
                error: f.end.to_string(),
            });
            self.flight().command_retry_after_s = now + ARM_RETRY_S;
            return;
        }
        let land = uav_in_guided(&self.views[1]);
        self.begin_safe_end(
            Ok(Outcome::Failed(FailReason::Command {
                vehicle: v,
                command: kind,
                error: f.end.to_string(),
            })),
            land,
        );
    }

    /// The telemetry as the executor's observation, in the mission frame.
    fn observe(&self, frame: &MissionFrame, t_s: f64) -> Option<Observation> {
        let uav = &self.views[1];
        let now = self.now_s;
        // Each report is up to a stream period old at the tick: carry it to
        // now at its own velocity (never further than PREDICT_MAX_S; older
        // reports are the freshness failsafe's).
        let age = |at_s: f64| (now - at_s).clamp(0.0, PREDICT_MAX_S);
        let ugv = self.ugv_now(frame)?;
        let uav_vel = uav.velocity_enu().unwrap_or_default();
        let uav_rate = uav.yaw_rate_enu_radps().unwrap_or(0.0);
        let uav_reported =
            Enu(self.position_of(1, frame)?.0 + uav_vel.0 * age(uav.local_position?.at_s));
        // In the UGV's frame: the offset between the two sources taken off.
        let uav_pos = if self.mission.relative.estimates() {
            self.relative.correct(uav_reported)
        } else {
            uav_reported
        };
        let uav_yaw =
            crate::core::frames::wrap_pi(uav.yaw_enu()?.0 + uav_rate * age(uav.attitude?.at_s));
        let landed = match uav.landed() {
            Some(l) => l,
            // Without EXTENDED_SYS_STATE: armed and above 0.5 m counts as flying.
            None => {
                if uav.armed() == Some(true) && uav_pos.up() > 0.5 {
                    LandedState::InAir
                } else {
                    LandedState::OnGround
                }
            }
        };
        let obstacles_seen = self
            .obstacles
            .iter()
            .filter(|o| now - o.at_s < OBSTACLE_FRESH_S)
            .map(|o| SeenObstacle {
                centre_m: o.value.centre_m,
                // Mission time of the report: its age before this observation.
                t_s: t_s - (now - o.at_s),
                r_avd_m: None,
                may_move: o.value.obstacle_id < SECTOR_OBSTACLE_ID_BASE,
                swing_m: o.value.swing_m,
            })
            .collect();
        Some(Observation {
            t_s,
            ugv,
            uav: UavReport {
                state: UavState {
                    position: uav_pos,
                    velocity: uav_vel,
                    yaw_rad: uav_yaw,
                    yaw_rate_radps: uav_rate,
                },
                armed: uav.armed() == Some(true),
                landed,
            },
            obstacles_seen,
            offset: if !self.mission.relative.estimates() {
                Default::default()
            } else {
                crate::executor::OffsetSense {
                    offset_m: self.relative.offset(),
                    sigma_h_m: self.relative.sigma_h_m(),
                    target_age_s: self.relative.last_target_t_s().map(|t| now - t),
                }
            },
        })
    }

    /// Each new position report through its vehicle's smoother.
    fn smooth_positions(&mut self) {
        let Some(frame) = self.frame_or_provisional() else {
            return;
        };
        for i in 0..2 {
            let view = &self.views[i];
            let (Some(report), Some(pos), Some(vel)) = (
                view.local_position,
                view.position_in(&frame),
                view.velocity_enu(),
            ) else {
                continue;
            };
            if self.smoothed[i].is_some_and(|s| s.at_s == report.at_s) {
                continue;
            }
            let value = self.smoothers[i].report(report.at_s, pos, vel);
            self.smoothed[i] = Some(At {
                value,
                at_s: report.at_s,
            });
        }
    }

    /// A vehicle's position in the mission frame: smoothed when the mission
    /// smooths and the smoother has the newest report.
    fn position_of(&self, i: usize, frame: &MissionFrame) -> Option<Enu> {
        let view = &self.views[i];
        let at_s = view.local_position?.at_s;
        match self.smoothed[i] {
            Some(s) if s.at_s == at_s && self.mission.relative.smoothing_s > 0.0 => Some(s.value),
            _ => view.position_in(frame),
        }
    }

    /// The UGV's report carried to now, in the mission frame: pose, speed
    /// along its heading and turn rate.
    fn ugv_now(&self, frame: &MissionFrame) -> Option<UgvState> {
        let ugv = &self.views[0];
        let now = self.now_s;
        let age = |at_s: f64| (now - at_s).clamp(0.0, PREDICT_MAX_S);
        let vel = ugv.velocity_enu().unwrap_or_default();
        let turn = ugv.yaw_rate_enu_radps().unwrap_or(0.0);
        let pos = Enu(self.position_of(0, frame)?.0 + vel.0 * age(ugv.local_position?.at_s));
        let yaw = crate::core::frames::wrap_pi(ugv.yaw_enu()?.0 + turn * age(ugv.attitude?.at_s));
        Some(UgvState {
            position: Enu::new(pos.0.x, pos.0.y, 0.0),
            yaw_rad: yaw,
            speed_mps: vel.0.x * yaw.cos() + vel.0.y * yaw.sin(),
            turn_rate_radps: turn,
        })
    }

    /// The mission frame, or before it is anchored the UGV's origin's.
    fn frame_or_provisional(&self) -> Option<MissionFrame> {
        self.frame
            .or_else(|| MissionFrame::new(self.views[0].ekf_origin?.value).ok())
    }

    /// Where the platform's top is by the UGV's report (mission frame).
    fn platform_top_by_ugv(&self, frame: &MissionFrame) -> Option<Enu> {
        let ugv = self.ugv_now(frame)?;
        let c = executor::platform_centre(&self.mission, &ugv);
        Some(Enu::new(c.x, c.y, self.mission.world.platform.height_m))
    }

    /// Before the UAV first arms, with it on the platform: each new UAV
    /// report is a measurement of the offset between the two sources.
    fn sample_preflight_offset(&mut self) {
        if !self.mission.relative.estimates()
            || self.mission.uav.start != UavStart::Platform
            || !self.uses(Vehicle::Ugv)
        {
            return;
        }
        let uav = &self.views[1];
        if uav.armed() == Some(true) {
            self.preflight_open = false;
        }
        if !self.preflight_open
            || matches!(
                uav.landed(),
                Some(LandedState::InAir | LandedState::Takeoff)
            )
        {
            return;
        }
        let Some(report) = uav.local_position else {
            return;
        };
        if self.preflight_sampled_s == Some(report.at_s) || uav.implausible.is_some() {
            return;
        }
        let Some(frame) = self.frame_or_provisional() else {
            return;
        };
        let (Some(uav_pos), Some(top)) =
            (uav.position_in(&frame), self.platform_top_by_ugv(&frame))
        else {
            return;
        };
        self.preflight_sampled_s = Some(report.at_s);
        self.relative.preflight(self.now_s, uav_pos, top);
    }

    /// A LANDING_TARGET from the UAV (its camera or companion): the
    /// platform's marker seen from the UAV is a measurement of the offset.
    fn on_landing_target(&mut self, t: &codec::LandingTargetReport) {
        if !self.mission.relative.uses_target() {
            return;
        }
        let sighting = match t.position_body_frd_m {
            Some(p) => Some(p),
            None if t.frame == codec::LandingTargetFrame::BodyFrd => {
                crate::core::relative::sighting_body_frd(
                    false,
                    true,
                    [0.0; 3],
                    t.angle_x_rad,
                    t.angle_y_rad,
                    t.distance_m,
                )
            }
            None => None,
        };
        let Some(sighting) = sighting else {
            return;
        };
        let Some(frame) = self.frame else {
            return;
        };
        let now = self.now_s;
        let uav = &self.views[1];
        let (Some(att), Some(pos), Some(lp)) = (
            uav.attitude,
            self.position_of(1, &frame),
            uav.local_position,
        ) else {
            return;
        };
        let vel = uav.velocity_enu().unwrap_or_default();
        let uav_now = Enu(pos.0 + vel.0 * (now - lp.at_s).clamp(0.0, PREDICT_MAX_S));
        let from_uav = crate::core::relative::body_frd_to_enu(
            sighting,
            att.value.roll_rad,
            att.value.pitch_rad,
            att.value.yaw_ned.0,
        );
        let Some(platform) = self.platform_top_by_ugv(&frame) else {
            return;
        };
        self.relative.target(now, uav_now, from_uav, platform);
    }

    fn send_ugv_setpoint(&mut self, speed_mps: f64, turn_rate_radps: f64) {
        match codec::encode_ugv_setpoint(
            self.targets[0],
            speed_mps,
            turn_rate_radps,
            &self.limits[0],
        ) {
            Ok(msg) => self.send(Vehicle::Ugv, msg),
            Err(e) => self.refused_setpoint(Vehicle::Ugv, e),
        }
    }

    fn send_uav_velocity(&mut self, velocity: Enu, yaw_rate_radps: f64) {
        match codec::encode_uav_velocity(self.targets[1], velocity, yaw_rate_radps, &self.limits[1])
        {
            Ok(msg) => self.send(Vehicle::Uav, msg),
            Err(e) => self.refused_setpoint(Vehicle::Uav, e),
        }
    }

    fn send_uav_hover(&mut self) {
        self.send_uav_velocity(Enu::default(), 0.0);
    }

    fn send_uav_trajectory(&mut self, t: &crate::core::control::UavTrajectory) {
        let (Some(frame), Some(origin)) = (self.frame, self.views[1].ekf_origin) else {
            return self.send_uav_hover();
        };
        // The target is where the UAV should really be (the UGV's frame);
        // its autopilot reads it in its own source's frame, the offset on.
        let in_uav_source = if self.mission.relative.estimates() {
            Enu(t.position_enu().0 + self.relative.offset().0)
        } else {
            t.position_enu()
        };
        let target = TrajectoryTarget {
            position_ned: frame.mission_to_local(&origin.value, in_uav_source),
            velocity: t.velocity_enu(),
            acceleration: t.acceleration_enu(),
            yaw_enu_rad: t.yaw_rad,
            yaw_rate_enu_radps: t.yaw_rate_radps,
        };
        match codec::encode_uav_trajectory(self.targets[1], &target, &self.limits[1]) {
            Ok(msg) => self.send(Vehicle::Uav, msg),
            Err(e) => {
                self.refused_setpoint(Vehicle::Uav, e);
                self.send_uav_hover();
            }
        }
    }

    fn refused_setpoint(&mut self, v: Vehicle, e: codec::EncodeError) {
        self.views[idx(v)].counters.refused_by_encoder += 1;
        self.event(EventKind::SetpointRefused {
            vehicle: v,
            error: e.to_string(),
        });
    }

    // ---- the safe end ----------------------------------------------------

    fn begin_safe_end(&mut self, end: RunEnd, land_uav: bool) {
        let now = self.now_s;
        let t0 = match &self.stage {
            Stage::Flying(f) => f.start_s,
            _ => now,
        };
        for c in &mut self.commands {
            c.clear();
        }
        // Abandoned commands are of the old stage.
        for c in &mut self.commands {
            while c.take_finished().is_some() {}
        }
        let ugv = if self.uses(Vehicle::Ugv)
            && self.views[0].mode() == Some(VehicleMode::Rover(RoverMode::Guided))
        {
            SafeTask::Pending {
                action: SafeAction::Hold,
                retry_after_s: now,
            }
        } else {
            SafeTask::NotNeeded
        };
        let uav_view = &self.views[1];
        let flying = matches!(
            uav_view.landed(),
            Some(LandedState::InAir | LandedState::Takeoff)
        );
        let interrupted = matches!(end, Ok(Outcome::Stopped(StopReason::Interrupted { .. })));
        let hold = interrupted && self.mission.failsafe.on_interrupt == InterruptAction::Hold;
        let uav = if flying && uav_in_guided(uav_view) {
            SafeTask::Pending {
                action: if land_uav && !hold {
                    SafeAction::Land
                } else {
                    SafeAction::Loiter
                },
                retry_after_s: now,
            }
        } else {
            SafeTask::NotNeeded
        };
        self.stage = Stage::SafeEnd(Box::new(SafeEnd {
            end,
            began_s: now,
            next_tick_s: now,
            ugv,
            uav,
            t0_s: t0,
        }));
        self.safe_end_tick();
    }

    fn safe_end(&mut self) -> &mut SafeEnd {
        match &mut self.stage {
            Stage::SafeEnd(s) => s,
            _ => unreachable!("safe end only"),
        }
    }

    fn safe_end_tick(&mut self) {
        let now = self.now_s;
        let period = self.mission.controller.period_s;
        self.safe_end().next_tick_s = now + period;
        let (ugv, uav) = (self.safe_end().ugv, self.safe_end().uav);
        if self.uses(Vehicle::Ugv)
            && (!ugv.settled()
                || self.views[0].mode() == Some(VehicleMode::Rover(RoverMode::Guided)))
        {
            self.send_ugv_setpoint(0.0, 0.0);
        }
        if !uav.settled() {
            // Hover while the safe mode is requested.
            self.send_uav_hover();
        }
        for (v, task) in [(Vehicle::Ugv, ugv), (Vehicle::Uav, uav)] {
            if let SafeTask::Pending {
                action,
                retry_after_s,
            } = task
            {
                if now >= retry_after_s && !self.commands[idx(v)].busy() {
                    self.commands[idx(v)].push(CommandRequest::SetMode(safe_mode(action)));
                }
            }
        }
        let (ugv, uav) = (self.safe_end().ugv, self.safe_end().uav);
        if ugv.settled() && uav.settled() {
            let end = self.safe_end().end.clone();
            self.finish(end);
        }
    }

    fn safe_end_command(&mut self, v: Vehicle, f: Finished) {
        let now = self.now_s;
        let CommandRequest::SetMode(_) = f.request else {
            return;
        };
        let began = self.safe_end().began_s;
        let task = match v {
            Vehicle::Ugv => self.safe_end().ugv,
            Vehicle::Uav => self.safe_end().uav,
        };
        let SafeTask::Pending { action, .. } = task else {
            return;
        };
        let new = if f.end.is_accepted() {
            self.event(EventKind::SafeState {
                vehicle: v,
                action,
                done: true,
                error: None,
            });
            SafeTask::Done
        } else if now - began > SAFE_MODE_PERSIST_S {
            let error = match &f.end {
                CommandEnd::NoAck { .. } => None,
                e => Some(e.to_string()),
            };
            self.event(EventKind::SafeState {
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
        match v {
            Vehicle::Ugv => self.safe_end().ugv = new,
            Vehicle::Uav => self.safe_end().uav = new,
        }
        let s = self.safe_end();
        if s.ugv.settled() && s.uav.settled() {
            let end = s.end.clone();
            self.finish(end);
        }
    }

    fn finish(&mut self, end: RunEnd) {
        for c in &mut self.commands {
            c.clear();
            while c.take_finished().is_some() {}
        }
        self.stage = Stage::Done;
        self.actions.push_back(Action::Finished(end));
    }
}

fn guided_mode(v: Vehicle) -> VehicleMode {
    match v {
        Vehicle::Ugv => VehicleMode::Rover(RoverMode::Guided),
        Vehicle::Uav => VehicleMode::Copter(CopterMode::Guided),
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

fn safe_mode(action: SafeAction) -> VehicleMode {
    match action {
        SafeAction::Hold => VehicleMode::Rover(RoverMode::Hold),
        SafeAction::Land => VehicleMode::Copter(CopterMode::Land),
        SafeAction::Loiter => VehicleMode::Copter(CopterMode::Loiter),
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

fn uav_in_guided(v: &VehicleView) -> bool {
    v.mode() == Some(VehicleMode::Copter(CopterMode::Guided))
}

/// A vehicle out of GUIDED, or disarmed while it should be armed.
fn control_lost(ugv: &VehicleView, uav: &VehicleView) -> Option<FailReason> {
    if let Some(mode) = ugv.mode() {
        if mode != VehicleMode::Rover(RoverMode::Guided) {
            return Some(FailReason::LeftGuided {
                vehicle: Vehicle::Ugv,
                mode: mode.to_string(),
            });
        }
    }
    if ugv.armed() == Some(false) {
        return Some(FailReason::Disarmed {
            vehicle: Vehicle::Ugv,
        });
    }
    if let Some(mode) = uav.mode() {
        if mode != VehicleMode::Copter(CopterMode::Guided) {
            return Some(FailReason::LeftGuided {
                vehicle: Vehicle::Uav,
                mode: mode.to_string(),
            });
        }
    }
    let flying = uav.landed() == Some(LandedState::InAir);
    if flying && uav.armed() == Some(false) {
        return Some(FailReason::Disarmed {
            vehicle: Vehicle::Uav,
        });
    }
    None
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
                    crate::mission::OffsetEstimation::None => "put it on the platform, set uav.start to where it is, or let tandem estimate the offset between the two GPS (relative.estimate = \"preflight\")",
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
