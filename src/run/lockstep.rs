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

use crate::executor::outcome::{Outcome, Vehicle};
use crate::mission::Mission;
use crate::report::record::StepRecorder;
pub use crate::report::record::{ArcTrace, ObstacleTrace, Row, SimRun};
use crate::report::summary::LinkCounts;
use crate::report::truth::{trails_from_truth, world_truth};
use crate::supervisor::{Action, Input, LinkId, Supervisor, SupervisorConfig};
use mavlink::MavHeader;
use nalgebra::Vector3;
use tandem_sitl::config::{SitlConfig, VehicleId, PHYSICS_STEP_S};
use tandem_sitl::vehicle::companion::COMPANION_COMPONENT_ID;
use tandem_sitl::vehicle::precland::PRECLAND_COMPONENT_ID;
use tandem_sitl::vehicle::{Sim, COMPONENT_ID};
use tandem_sitl::wire::{Direction, Wire};

/// Why a simulation could not run.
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

/// The lockstep `.tlog`: the first write error is kept, later frames are
/// dropped, and the run goes on.
struct TlogSink {
    writer: Option<crate::link::tlog::TlogWriter>,
    error: Option<String>,
}

impl TlogSink {
    fn write(
        &mut self,
        t_s: f64,
        header: &MavHeader,
        msg: &mavlink::dialects::ardupilotmega::MavMessage,
    ) {
        if self.error.is_some() {
            return;
        }
        if let Some(w) = self.writer.as_mut() {
            if let Err(e) = w.write_message((t_s.max(0.0) * 1e6) as u64, header, msg) {
                self.error = Some(e.to_string());
            }
        }
    }

    /// Flushes; the first error, if any.
    fn finish(mut self) -> Option<String> {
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
    let sup = Supervisor::new(mission.clone(), SupervisorConfig::default());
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

fn drive(
    mission: &Mission,
    options: &SimOptions,
    mut sup: Supervisor,
    on_row: &mut dyn FnMut(&Row),
) -> Result<(SimRun, Supervisor), SimError> {
    let seed = options.seed.unwrap_or(mission.sim.seed);
    let config = sitl_config_for(mission, options);
    let mut sim = Sim::new(&config.sim).map_err(|e| SimError::World(e.to_string()))?;
    let mut wire: Wire<(MavHeader, mavlink::dialects::ardupilotmega::MavMessage)> =
        Wire::new(config.link.clone());
    let our = MavHeader {
        system_id: u32::from(sup.config().our_system_id),
        component_id: sup.config().our_component_id,
        sequence: 0,
    };
    let mut tlog =
        TlogSink {
            writer: match &options.tlog {
                Some(path) => Some(crate::link::tlog::TlogWriter::create(path).map_err(|e| {
                    SimError::Tlog {
                        path: path.display().to_string(),
                        error: e.to_string(),
                    }
                })?),
                None => None,
            },
            error: None,
        };
    let mut sequences = SequenceCounters::default();
    let mut recorder = StepRecorder::new(mission);
    let mut truth = tandem_sitl::physics::Truth::default();
    let mut counts = LinkCounts::default();
    // Start-up (the SITL's EKF delay, arming) plus the mission's own limit.
    let give_up_s = sup.config().longest_run_s(mission);
    let mut end = None;
    let mut script: Vec<Scripted> = options.script.clone();
    script.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
    let mut script = std::collections::VecDeque::from(script);
    // Until when (sim time) the companion computer is silent.
    let mut perception_silent_until_s = f64::NEG_INFINITY;
    sup.handle(0.0, Input::Tick);
    while end.is_none() {
        let t = sim.t_s();
        // What the script says happens now (mission time).
        while let (Some(next), Some(t0)) = (script.front(), sup.mission_start_s()) {
            if t - t0 < next.at_s() {
                break;
            }
            match script.pop_front() {
                Some(Scripted::Foreign {
                    vehicle,
                    header,
                    msg,
                    ..
                }) => sim.receive(sitl_vehicle(vehicle), &header, &msg),
                Some(Scripted::Signal { signal, .. }) => sup.handle(t, Input::Shutdown(signal)),
                Some(Scripted::PerceptionSilent { for_s, .. }) => {
                    perception_silent_until_s = t + for_s;
                }
                Some(Scripted::PositionJump {
                    vehicle, by_enu_m, ..
                }) => sim.glitch_position(sitl_vehicle(vehicle), by_enu_m),
                Some(Scripted::OriginMove {
                    vehicle, by_enu_m, ..
                }) => sim.move_origin(sitl_vehicle(vehicle), by_enu_m),
                Some(Scripted::GpsError { vehicle, model, .. }) => sim
                    .set_gps_error(sitl_vehicle(vehicle), model)
                    .map_err(|e| SimError::World(e.to_string()))?,
                None => {}
            }
        }
        // The supervisor's actions at t.
        while let Some(action) = sup.poll_action() {
            match action {
                Action::Send { link, msg } => {
                    let Some(v) = link.vehicle() else { continue };
                    let header = MavHeader {
                        sequence: sequences.next(link),
                        ..our
                    };
                    counts.sent += 1;
                    tlog.write(t, &header, &msg);
                    wire.push(sitl_vehicle(v), Direction::Up, t, (header, msg));
                }
                Action::Step(rec) => {
                    // The world's truth of the offset the controller estimates.
                    let d = sim.report_error_m(VehicleId::Uav) - sim.report_error_m(VehicleId::Ugv);
                    recorder.step(&rec, &mut |row: &Row| {
                        let mut row = row.clone();
                        row.true_offset_east_m = Some(d.x);
                        row.true_offset_north_m = Some(d.y);
                        row.true_offset_up_m = Some(d.z);
                        on_row(&row)
                    })
                }
                Action::Event(e) => {
                    tracing::debug!("{e}");
                    recorder.event(&e);
                }
                Action::Finished(e) => end = Some(e),
            }
        }
        if end.is_some() {
            break;
        }
        if t > give_up_s {
            end = Some(Ok(Outcome::Failed(
                crate::executor::outcome::FailReason::MaxDuration {
                    limit_s: mission.failsafe.max_mission_s,
                },
            )));
            break;
        }
        // Uplink, physics, downlink.
        for v in Vehicle::BOTH {
            let id = sitl_vehicle(v);
            while let Some((header, msg)) = wire.pop_due(id, Direction::Up, t) {
                sim.receive(id, &header, &msg);
            }
        }
        let events = sim.step(PHYSICS_STEP_S);
        truth.record(&events);
        let t = sim.t_s();
        let companion_silent = t < perception_silent_until_s;
        for v in Vehicle::BOTH {
            let id = sitl_vehicle(v);
            // The rover's companion computer talks on the rover's link
            // (or on its own, below).
            let mut companion = match v {
                Vehicle::Ugv if !options.perception_link => sim.drain_companion(),
                _ => Vec::new(),
            };
            if companion_silent {
                companion.clear();
            }
            let from_vehicle = sim.drain(id).into_iter().map(|m| (COMPONENT_ID, m));
            let from_companion = companion.into_iter().map(|m| (COMPANION_COMPONENT_ID, m));
            // The UAV's landing-target camera talks on the UAV's link.
            let from_camera = match v {
                Vehicle::Uav => sim.drain_landing_target(),
                Vehicle::Ugv => Vec::new(),
            }
            .into_iter()
            .map(|m| (PRECLAND_COMPONENT_ID, m));
            for (component_id, msg) in from_vehicle.chain(from_companion).chain(from_camera) {
                let header = MavHeader {
                    system_id: u32::from(sim.system_id(id)),
                    component_id,
                    sequence: sequences.next_vehicle(v),
                };
                wire.push(id, Direction::Down, t, (header, msg));
            }
        }
        if options.perception_link {
            let mut companion = sim.drain_companion();
            if companion_silent {
                companion.clear();
            }
            for msg in companion {
                let header = MavHeader {
                    system_id: u32::from(sim.system_id(VehicleId::Ugv)),
                    component_id: COMPANION_COMPONENT_ID,
                    sequence: sequences.next(LinkId::Perception),
                };
                counts.received += 1;
                tlog.write(t, &header, &msg);
                sup.handle(
                    t,
                    Input::Frame {
                        link: LinkId::Perception,
                        header: &header,
                        msg: &msg,
                    },
                );
            }
        }
        for v in Vehicle::BOTH {
            let id = sitl_vehicle(v);
            while let Some((header, msg)) = wire.pop_due(id, Direction::Down, t) {
                counts.received += 1;
                tlog.write(t, &header, &msg);
                sup.handle(
                    t,
                    Input::Frame {
                        link: v.into(),
                        header: &header,
                        msg: &msg,
                    },
                );
            }
        }
        if t >= sup.next_deadline_s() {
            sup.handle(t, Input::Tick);
        }
        // The world's obstacles run in mission time: start its clock at the
        // supervisor's mission start (sim time is the supervisor's time).
        if let (None, Some(t0)) = (sim.world().mission_clock_start_s(), sup.mission_start_s()) {
            sim.start_mission_clock_at(t0);
        }
    }
    if let Some(error) = tlog.finish() {
        // The flight is judged all the same; the log says where it stops.
        recorder.event(&crate::supervisor::events::Event {
            t_s: recorder.last_t_s(),
            kind: crate::supervisor::events::EventKind::LogIncomplete {
                file: crate::report::record::TLOG_FILE.into(),
                error,
            },
        });
    }
    counts.dropped = wire.stats.lost + wire.stats.cut;
    let outcome = match end {
        Some(Ok(o)) => o,
        Some(Err(e)) => return Err(SimError::Start(e)),
        None => unreachable!("the loop ends with an end"),
    };
    let mut run = recorder.finish(mission, outcome, Some(seed), Some(counts));
    // Lockstep: sim time is the supervisor's run time.
    let t0 = sup.mission_start_s().unwrap_or(0.0);
    run.summary.judge_by_world(&world_truth(&truth, t0));
    trails_from_truth(&mut run, &truth);
    Ok((run, sup))
}

/// MAVLink sequence numbers, per sender and link.
#[derive(Debug, Default)]
struct SequenceCounters {
    ours: [u8; 3],
    vehicles: [u8; 2],
}

impl SequenceCounters {
    fn next(&mut self, link: LinkId) -> u8 {
        let i = match link {
            LinkId::Ugv => 0,
            LinkId::Uav => 1,
            LinkId::Perception => 2,
        };
        let s = self.ours[i];
        self.ours[i] = s.wrapping_add(1);
        s
    }
    fn next_vehicle(&mut self, v: Vehicle) -> u8 {
        let i = match v {
            Vehicle::Ugv => 0,
            Vehicle::Uav => 1,
        };
        let s = self.vehicles[i];
        self.vehicles[i] = s.wrapping_add(1);
        s
    }
}
