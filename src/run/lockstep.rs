//! In-process lockstep simulation: the mission's [`Supervisor`] — the same
//! control path as a flight over MAVLink — against tandem-sitl's sans-IO
//! ArduPilot stand-ins, in simulated time, with no sockets and no wall
//! clock: deterministic for a seed, as fast as the machine allows.
//!
//! In: a mission and [`SimOptions`] (seed, link impairments, EKF origins, a
//! simulated pre-arm failure); a per-step observer for progress and CSV.
//! Out: the run ([`SimRun`]: summary, arcs, obstacles) whose landing,
//! clearance and collision figures are the simulated world's truth, and —
//! when asked — the telemetry log of every frame that crossed the virtual
//! link (the frames a real run would carry, with their sequence numbers).
//!
//! Each 10 ms of sim time: frames due on the uplink reach the vehicles, the
//! physics steps, the vehicles' telemetry goes onto the downlink (latency,
//! loss and cuts as the UDP server has them, [`tandem_sitl::wire`]), frames
//! due on the downlink reach the supervisor, and the supervisor gets a tick
//! when its deadline has come.

use super::shell::{EventLog, Shell, TlogFrame, TlogOut, Todo};
use crate::executor::outcome::Vehicle;
use crate::link::codec::MavMessage;
use crate::mission::Mission;
pub use crate::report::record::{ArcTrace, ObstacleTrace, Row, SimRun};
use crate::report::truth::{trails_from_truth, world_truth};
use crate::supervisor::{Input, LinkId, RunEnd, Supervisor, SupervisorConfig};
use mavlink::MavHeader;
use nalgebra::Vector3;
use std::collections::VecDeque;
use tandem_sitl::config::{SitlConfig, VehicleId, PHYSICS_STEP_S};
use tandem_sitl::vehicle::companion::COMPANION_COMPONENT_ID;
use tandem_sitl::vehicle::precland::PRECLAND_COMPONENT_ID;
use tandem_sitl::vehicle::{Sim, COMPONENT_ID};
use tandem_sitl::wire::{Direction, Wire};

/// Why a simulation could not run.
/// The simulated operator's ground station speaks as this system (not
/// tandem's 255: README "Flying with a ground station").
pub const SIMULATED_GCS_SYSTEM_ID: u8 = 254;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("the mission's world cannot be simulated: {0}")]
    World(String),
    #[error("the run did not start: {0}")]
    Start(#[from] crate::supervisor::StartError),
    #[error("cannot write the telemetry log {path}: {error}")]
    Tlog { path: String, error: String },
}

/// Options of a simulated run (lockstep or over UDP).
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Overrides the mission's `sim.seed`.
    pub seed: Option<u64>,
    /// The link's impairments (latency, loss, cut-outs).
    pub link: tandem_sitl::config::LinkConfig,
    /// Different EKF origins per vehicle: the UAV's origin this far (m,
    /// east/north) from the world's, to test the mission-frame placement.
    pub uav_origin_offset_m: Option<[f64; 2]>,
    /// A pre-arm failure the simulated copter reports, to test a refused arm.
    pub uav_prearm_failure: Option<String>,
    /// Write every frame of the virtual link here (`.tlog`).
    pub tlog: Option<std::path::PathBuf>,
    /// Things that happen to the run from outside (lockstep only): another
    /// ground station's command, an operator's signal.
    pub script: Vec<Scripted>,
    /// Changes to the SITL's configuration after the mission's (a start pose
    /// the mission does not describe, a longer EKF start-up, ...).
    pub adjust: Option<fn(&mut SitlConfig)>,
    /// The rover's companion computer on a link of its own (the perception
    /// link) instead of the rover's.
    pub perception_link: bool,
}

/// Something from outside the run, at mission time `at_s` (lockstep).
// A MAVLink message by value: scripted and carried once, not worth a box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Scripted {
    /// A frame from another system reaches `vehicle` (e.g. a second ground
    /// station changing its mode).
    Foreign {
        at_s: f64,
        vehicle: Vehicle,
        header: MavHeader,
        msg: mavlink::dialects::ardupilotmega::MavMessage,
    },
    /// The operator sends `signal`.
    Signal {
        at_s: f64,
        signal: crate::executor::outcome::Signal,
    },
    /// The rover's companion computer (the perception source) sends nothing
    /// from `at_s` for `for_s`: a crashed obstacle detector.
    PerceptionSilent { at_s: f64, for_s: f64 },
    /// A GPS glitch: `vehicle` reports its position `by_enu_m` off from
    /// `at_s` on.
    PositionJump {
        at_s: f64,
        vehicle: Vehicle,
        by_enu_m: [f64; 3],
    },
    /// `vehicle`'s GPS error follows `model` from `at_s` on (an RTK fix
    /// lost or regained; a bias that appears after the start-up checks).
    GpsError {
        at_s: f64,
        vehicle: Vehicle,
        model: tandem_sitl::physics::GpsErrorModel,
    },
    /// `vehicle` announces an EKF origin `by_enu_m` away from its own.
    OriginMove {
        at_s: f64,
        vehicle: Vehicle,
        by_enu_m: [f64; 3],
    },
}

impl Scripted {
    fn at_s(&self) -> f64 {
        match self {
            Scripted::Foreign { at_s, .. }
            | Scripted::Signal { at_s, .. }
            | Scripted::PerceptionSilent { at_s, .. }
            | Scripted::PositionJump { at_s, .. }
            | Scripted::GpsError { at_s, .. }
            | Scripted::OriginMove { at_s, .. } => *at_s,
        }
    }
}

/// The SITL configuration of a simulated run: the mission's
/// ([`crate::mission::world::sim_config`]) with the options' changes (another
/// seed, the UAV's EKF origin moved, a pre-arm failure, link impairments).
pub fn sitl_config_for(m: &Mission, opts: &SimOptions) -> SitlConfig {
    let seed = opts.seed.unwrap_or(m.sim.seed);
    let mut sim = crate::mission::world::sim_config(m, seed);
    if let Some([e, n]) = opts.uav_origin_offset_m {
        sim.uav.ekf_origin = Some(sim.datum.offset(Vector3::new(e, n, 0.0)));
    }
    sim.prearm_failure = opts.uav_prearm_failure.clone();
    let mut link = opts.link.clone();
    if opts.seed.is_some() {
        link.seed = seed;
    }
    // The mission's radio, unless the options give one of their own.
    if link.uplink_latency_ms == 0.0 && link.downlink_latency_ms == 0.0 {
        link.uplink_latency_ms = m.sim.latency_ms;
        link.downlink_latency_ms = m.sim.latency_ms;
    }
    if link.loss == 0.0 {
        link.loss = m.sim.loss;
    }
    let mut config = SitlConfig {
        sim,
        link,
        ..SitlConfig::default()
    };
    if let Some(adjust) = opts.adjust {
        adjust(&mut config);
    }
    config
}

/// The lockstep `.tlog`: frames are written at once; the first write error
/// is kept, later frames are dropped, and the run goes on.
struct TlogSink {
    writer: Option<crate::link::tlog::TlogWriter>,
    error: Option<String>,
}

impl TlogOut for TlogSink {
    fn log(&mut self, t_s: f64, frame: TlogFrame) {
        let (Some(w), None) = (self.writer.as_mut(), &self.error) else {
            return;
        };
        if let Err(e) = w.write(t_s, &frame) {
            self.error = Some(e);
        }
    }

    fn close(mut self: Box<Self>) -> Option<String> {
        if let (None, Some(w)) = (&self.error, self.writer.take()) {
            if let Err(e) = w.finish() {
                self.error = Some(e.to_string());
            }
        }
        self.error
    }
}

fn sitl_vehicle(v: Vehicle) -> VehicleId {
    match v {
        Vehicle::Ugv => VehicleId::Ugv,
        Vehicle::Uav => VehicleId::Uav,
    }
}

/// Flies `mission` in lockstep; `on_row` sees every control step (progress, CSV).
pub fn run_lockstep(
    mission: &Mission,
    options: &SimOptions,
    on_row: &mut dyn FnMut(&Row),
) -> Result<SimRun, SimError> {
    let config = SupervisorConfig {
        // A simulated operator is a ground station.
        ground_stations: !mission.sim.operator.is_empty(),
        ..SupervisorConfig::default()
    };
    let sup = Supervisor::new(mission.clone(), config);
    drive(mission, options, sup, on_row).map(|(run, _)| run)
}

/// `tandem identify` in lockstep against tandem-sitl's copter: the records
/// of `plan`'s steps, and the run.
pub fn identify_lockstep(
    mission: &Mission,
    options: &SimOptions,
    plan: crate::executor::identify::Plan,
) -> Result<(SimRun, Vec<crate::executor::identify::Record>), SimError> {
    let sup = Supervisor::identify(mission.clone(), SupervisorConfig::default(), plan);
    let (run, sup) = drive(mission, options, sup, &mut |_| {})?;
    Ok((run, sup.identify_records().to_vec()))
}

/// One lockstep run: the supervisor, tandem-sitl's vehicles and the virtual
/// link between them, in sim time.
struct Lockstep<'a> {
    sup: Supervisor,
    sim: Sim,
    wire: Wire<(MavHeader, MavMessage)>,
    shell: Shell<'a, dyn FnMut(&Row) + 'a>,
    truth: tandem_sitl::physics::Truth,
    /// The vehicles' own sequence numbers (UGV, UAV), and the companion's
    /// on its own link.
    vehicle_sequences: [u8; 2],
    perception_sequence: u8,
    /// What happens from outside, in mission-time order.
    script: VecDeque<Scripted>,
    /// The simulated operator's actions to come (`[[sim.operator]]`).
    operator: VecDeque<crate::mission::OperatorAction>,
    gcs_sequence: u8,
    /// Until when (sim time) the companion computer is silent.
    perception_silent_until_s: f64,
    perception_link: bool,
}

fn drive(
    mission: &Mission,
    options: &SimOptions,
    sup: Supervisor,
    on_row: &mut dyn FnMut(&Row),
) -> Result<(SimRun, Supervisor), SimError> {
    let seed = options.seed.unwrap_or(mission.sim.seed);
    let config = sitl_config_for(mission, options);
    let sim = Sim::new(&config.sim).map_err(|e| SimError::World(e.to_string()))?;
    let tlog: Option<Box<dyn TlogOut>> = match &options.tlog {
        Some(path) => Some(Box::new(TlogSink {
            writer: Some(crate::link::tlog::TlogWriter::create(path).map_err(|e| {
                SimError::Tlog {
                    path: path.display().to_string(),
                    error: e.to_string(),
                }
            })?),
            error: None,
        })),
        None => None,
    };
    let mut script: Vec<Scripted> = options.script.clone();
    script.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
    let mut shell = Shell::new(mission, sup.config(), tlog, EventLog::Debug, on_row);
    if sup.config().ground_stations {
        shell.counts_mut().gcs = Some(crate::report::summary::GcsCounts {
            endpoints: 1,
            ..Default::default()
        });
    }
    let mut run = Lockstep {
        sup,
        sim,
        wire: Wire::new(config.link.clone()),
        shell,
        truth: tandem_sitl::physics::Truth::default(),
        vehicle_sequences: [0; 2],
        perception_sequence: 0,
        script: VecDeque::from(script),
        operator: mission.sim.operator.iter().copied().collect(),
        gcs_sequence: 0,
        perception_silent_until_s: f64::NEG_INFINITY,
        perception_link: options.perception_link,
    };
    let end = run.fly(mission)?;
    let Lockstep {
        sup,
        wire,
        mut shell,
        truth,
        ..
    } = run;
    let log_error = shell.take_tlog().and_then(|t| t.close());
    shell.counts_mut().dropped = wire.stats.lost + wire.stats.cut;
    let mut run = shell
        .finish(mission, end, Some(seed), log_error)
        .map_err(SimError::Start)?;
    // Lockstep: sim time is the supervisor's run time.
    let t0 = sup.mission_start_s().unwrap_or(0.0);
    run.summary.judge_by_world(&world_truth(&truth, t0));
    trails_from_truth(&mut run, &truth);
    Ok((run, sup))
}

impl Lockstep<'_> {
    /// Each physics step until the supervisor finishes: the script, the
    /// supervisor's actions, the uplink, the physics, the downlink, a tick
    /// when due.
    fn fly(&mut self, mission: &Mission) -> Result<RunEnd, SimError> {
        self.sup.handle(0.0, Input::Tick);
        loop {
            let t = self.sim.t_s();
            self.play_script(t)?;
            if let Some(end) = self.carry_actions(t) {
                return Ok(end);
            }
            if self.shell.given_up(t) {
                return Ok(Shell::<dyn FnMut(&Row)>::gave_up(mission));
            }
            for v in Vehicle::BOTH {
                let id = sitl_vehicle(v);
                while let Some((header, msg)) = self.wire.pop_due(id, Direction::Up, t) {
                    self.sim.receive(id, &header, &msg);
                }
            }
            let events = self.sim.step(PHYSICS_STEP_S);
            self.truth.record(&events);
            let t = self.sim.t_s();
            self.downlink(t);
            if t >= self.sup.next_deadline_s() {
                self.sup.handle(t, Input::Tick);
            }
            // The world's obstacles run in mission time: start its clock at
            // the supervisor's mission start (sim time is the supervisor's).
            if let (None, Some(t0)) = (
                self.sim.world().mission_clock_start_s(),
                self.sup.mission_start_s(),
            ) {
                self.sim.start_mission_clock_at(t0);
            }
        }
    }

    /// What the script says happens by now (mission time).
    /// The simulated operator: at each action's mission time, its frame
    /// from the ground station (system [`SIMULATED_GCS_SYSTEM_ID`]) to
    /// tandem or, through tandem's router, to a vehicle.
    // ArduRover's speed setpoints are in MAV_FRAME_BODY_NED, superseded or not.
    #[allow(deprecated)]
    fn play_operator(&mut self, t: f64) {
        use crate::mission::OperatorDoes;
        use mavlink::dialects::ardupilotmega as apm;
        while let (Some(next), Some(t0)) = (self.operator.front(), self.sup.mission_start_s()) {
            if t - t0 < next.at_s {
                break;
            }
            let what = next.what;
            self.operator.pop_front();
            let config = self.sup.config();
            let mission = self.sup.mission();
            let (target, command, param1, param2) = match what {
                OperatorDoes::Command(c) => (
                    (config.our_system_id, config.our_component_id),
                    c.mav_cmd(),
                    if c == crate::link::codec::OperatorCommand::Continue {
                        1.0
                    } else {
                        0.0
                    },
                    0.0,
                ),
                OperatorDoes::UgvMode(m) => (
                    (mission.ugv.system_id, 1),
                    apm::MavCmd::MAV_CMD_DO_SET_MODE,
                    1.0,
                    m.custom_mode() as f32,
                ),
                OperatorDoes::UavMode(m) => (
                    (mission.uav.system_id, 1),
                    apm::MavCmd::MAV_CMD_DO_SET_MODE,
                    1.0,
                    m.custom_mode() as f32,
                ),
                OperatorDoes::UgvSetpoint => (
                    (mission.ugv.system_id, 1),
                    apm::MavCmd::MAV_CMD_DO_SET_MODE,
                    0.0,
                    0.0,
                ),
            };
            let msg = match what {
                // A second pilot's 0.3 m/s forward, as a ground station's joystick would send it.
                OperatorDoes::UgvSetpoint => MavMessage::SET_POSITION_TARGET_LOCAL_NED(
                    apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
                        vx: 0.3,
                        type_mask: crate::link::codec::ugv_type_mask(),
                        target_system: target.0,
                        target_component: target.1,
                        coordinate_frame: apm::MavFrame::MAV_FRAME_BODY_NED,
                        ..Default::default()
                    },
                ),
                _ => MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
                    param1,
                    param2,
                    command,
                    target_system: target.0,
                    target_component: target.1,
                    ..Default::default()
                }),
            };
            let header = MavHeader {
                system_id: u32::from(SIMULATED_GCS_SYSTEM_ID),
                component_id: 190,
                sequence: self.gcs_sequence,
            };
            self.gcs_sequence = self.gcs_sequence.wrapping_add(1);
            self.shell.from_gcs(t, &header, &msg, None);
            let vehicle = match what {
                OperatorDoes::Command(_) => None,
                OperatorDoes::UgvMode(_) | OperatorDoes::UgvSetpoint => Some(Vehicle::Ugv),
                OperatorDoes::UavMode(_) => Some(Vehicle::Uav),
            };
            // The router forwards it to the vehicle, and shows it to tandem.
            if let Some(v) = vehicle {
                self.sim.receive(sitl_vehicle(v), &header, &msg);
            }
            self.sup.handle(
                t,
                Input::Frame {
                    link: LinkId::Gcs,
                    header: &header,
                    msg: &msg,
                },
            );
        }
    }

    fn play_script(&mut self, t: f64) -> Result<(), SimError> {
        self.play_operator(t);
        while let (Some(next), Some(t0)) = (self.script.front(), self.sup.mission_start_s()) {
            if t - t0 < next.at_s() {
                break;
            }
            let Some(s) = self.script.pop_front() else {
                break;
            };
            match s {
                Scripted::Foreign {
                    vehicle,
                    header,
                    msg,
                    ..
                } => self.sim.receive(sitl_vehicle(vehicle), &header, &msg),
                Scripted::Signal { signal, .. } => self.sup.handle(t, Input::Shutdown(signal)),
                Scripted::PerceptionSilent { for_s, .. } => {
                    self.perception_silent_until_s = t + for_s;
                }
                Scripted::PositionJump {
                    vehicle, by_enu_m, ..
                } => self.sim.glitch_position(sitl_vehicle(vehicle), by_enu_m),
                Scripted::OriginMove {
                    vehicle, by_enu_m, ..
                } => self.sim.move_origin(sitl_vehicle(vehicle), by_enu_m),
                Scripted::GpsError { vehicle, model, .. } => self
                    .sim
                    .set_gps_error(sitl_vehicle(vehicle), model)
                    .map_err(|e| SimError::World(e.to_string()))?,
            }
        }
        Ok(())
    }

    /// The supervisor's actions at `t`: frames onto the uplink; its end.
    fn carry_actions(&mut self, t: f64) -> Option<RunEnd> {
        // The world's truth of the offset the controller estimates.
        let d = self.sim.report_error_m(VehicleId::Uav) - self.sim.report_error_m(VehicleId::Ugv);
        self.shell.set_true_offset([d.x, d.y, d.z]);
        while let Some(todo) = self.shell.next(&mut self.sup) {
            match todo {
                // The simulated operator reads nothing: counted, logged.
                Todo::Send {
                    link: LinkId::Gcs,
                    header,
                    msg,
                } => self.shell.shown(t, &header, &msg),
                Todo::Send { link, header, msg } => {
                    // Nothing listens on a perception link in lockstep.
                    let Some(v) = link.vehicle() else { continue };
                    self.shell.sent(t, &header, &msg, None);
                    self.wire
                        .push(sitl_vehicle(v), Direction::Up, t, (header, msg));
                }
                Todo::Finished(end) => return Some(end),
            }
        }
        None
    }

    /// The vehicles' telemetry (and the companion's and the camera's) onto
    /// the downlink, and what is due of it to the supervisor.
    fn downlink(&mut self, t: f64) {
        let companion_silent = t < self.perception_silent_until_s;
        for v in Vehicle::BOTH {
            let id = sitl_vehicle(v);
            // The rover's companion computer talks on the rover's link (or
            // on its own, below); the UAV's landing-target camera on the
            // UAV's.
            let companion = match v {
                Vehicle::Ugv if !self.perception_link && !companion_silent => {
                    self.sim.drain_companion()
                }
                Vehicle::Ugv if !self.perception_link => {
                    self.sim.drain_companion();
                    Vec::new()
                }
                _ => Vec::new(),
            };
            let camera = match v {
                Vehicle::Uav => self.sim.drain_landing_target(),
                Vehicle::Ugv => Vec::new(),
            };
            let from_vehicle = self.sim.drain(id).into_iter().map(|m| (COMPONENT_ID, m));
            let from_companion = companion.into_iter().map(|m| (COMPANION_COMPONENT_ID, m));
            let from_camera = camera.into_iter().map(|m| (PRECLAND_COMPONENT_ID, m));
            for (component_id, msg) in from_vehicle.chain(from_companion).chain(from_camera) {
                let slot = &mut self.vehicle_sequences[vehicle_slot(v)];
                let header = MavHeader {
                    system_id: u32::from(self.sim.system_id(id)),
                    component_id,
                    sequence: *slot,
                };
                *slot = slot.wrapping_add(1);
                self.wire.push(id, Direction::Down, t, (header, msg));
            }
        }
        if self.perception_link {
            let companion = self.sim.drain_companion();
            if !companion_silent {
                let system_id = u32::from(self.sim.system_id(VehicleId::Ugv));
                for msg in companion {
                    let header = MavHeader {
                        system_id,
                        component_id: COMPANION_COMPONENT_ID,
                        sequence: self.perception_sequence,
                    };
                    self.perception_sequence = self.perception_sequence.wrapping_add(1);
                    self.deliver(LinkId::Perception, t, &header, &msg);
                }
            }
        }
        for v in Vehicle::BOTH {
            let id = sitl_vehicle(v);
            while let Some((header, msg)) = self.wire.pop_due(id, Direction::Down, t) {
                self.deliver(v.into(), t, &header, &msg);
            }
        }
    }

    fn deliver(&mut self, link: LinkId, t: f64, header: &MavHeader, msg: &MavMessage) {
        self.shell.received(t, header, msg, None);
        self.sup.handle(t, Input::Frame { link, header, msg });
    }
}

fn vehicle_slot(v: Vehicle) -> usize {
    match v {
        Vehicle::Ugv => 0,
        Vehicle::Uav => 1,
    }
}
