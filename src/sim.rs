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

use crate::mission::{Mission, ObstacleMotion, ObstacleMotionKind, UavStart};
use crate::outcome::{Outcome, Vehicle};
use crate::record::StepRecorder;
pub use crate::record::{ArcTrace, ObstacleTrace, Row, SimRun};
use crate::summary::{LinkCounts, WorldTouchdown, WorldTruth};
use crate::supervisor::{Action, Input, LinkId, Supervisor, SupervisorConfig};
use mavlink::MavHeader;
use nalgebra::{Vector2, Vector3};
use tandem_sitl::config::{SimConfig, SitlConfig, VehicleId, VehicleSetup, PHYSICS_STEP_S};
use tandem_sitl::physics::motion::{Motion, MotionKind, Track, WalkArea};
use tandem_sitl::physics::rover::{RoverParams, RoverState};
use tandem_sitl::physics::world::{CopterStart, Obstacle, Platform, World, WorldConfig};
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
        signal: crate::outcome::Signal,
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

/// Builds the simulated world a mission describes; `seed` is the run's
/// (moving obstacles' walks and start jitter draw from it).
pub fn world_for(m: &Mission, seed: u64) -> Result<World, SimError> {
    World::new(world_config_for(m, seed)).map_err(|e| SimError::World(e.to_string()))
}

/// The physics configuration a mission describes (also the SITL's world);
/// `seed` is the run's (`sim.seed` or `--seed`).
pub fn world_config_for(m: &Mission, seed: u64) -> WorldConfig {
    // The rover's dynamics are the simulator's to read ([world.ugv],
    // checked when the mission loaded: a profile such as "car" drives at its
    // own limits); without it, a Pioneer at the mission's [ugv] limits. The
    // geometry (control point, body) is always the mission's.
    let rover_params = match m
        .world
        .ugv_model
        .as_ref()
        .and_then(|t| tandem_sitl::config::ugv_model(t).ok())
    {
        Some(dynamics) => RoverParams {
            control_point_m: m.ugv.control_point_m,
            body_radius_m: m.ugv.body_radius_m,
            ..dynamics
        },
        None => RoverParams {
            control_point_m: m.ugv.control_point_m,
            max_speed_mps: m.ugv.max_speed_mps,
            max_turn_rate_radps: m.ugv.max_turn_rate_radps,
            body_radius_m: m.ugv.body_radius_m,
            ..RoverParams::default()
        },
    };
    let rover_start = RoverState::at_rest(
        Vector2::new(m.ugv.start.x_m, m.ugv.start.y_m),
        m.ugv.start.yaw_rad,
    );
    // The copter's model is the simulator's to read ([world.uav], checked
    // when the mission loaded): the ArduCopter-like default, or Bebop.
    let copter_params = m
        .world
        .uav_model
        .as_ref()
        .and_then(|t| tandem_sitl::config::uav_model(t).ok())
        .unwrap_or_default();
    let copter_start = match m.uav.start {
        UavStart::Platform => CopterStart::OnPlatform { armed: false },
        UavStart::At { x_m, y_m, z_m } if z_m > crate::mission::FLYING_ABOVE_M => {
            CopterStart::InAir {
                pos_m: Vector3::new(x_m, y_m, z_m),
                vel_mps: Vector3::zeros(),
                yaw_rad: m.ugv.start.yaw_rad,
            }
        }
        UavStart::At { x_m, y_m, .. } => CopterStart::OnGround {
            pos_m: Vector2::new(x_m, y_m),
            yaw_rad: m.ugv.start.yaw_rad,
            armed: false,
        },
    };
    let platform = Platform {
        height_m: m.world.platform.height_m,
        radius_m: m.world.platform.radius_m,
        offset_m: Vector2::new(m.world.platform.offset_forward_m, 0.0),
    };
    let obstacles = m
        .world
        .obstacles
        .iter()
        .map(|o| Obstacle {
            centre_m: Vector2::new(o.x_m, o.y_m),
            radius_m: o.radius_m,
            // Mission time: the world's mission clock is started when the
            // supervisor's mission starts (lockstep and UDP alike).
            appears_s: o.appears_after_s,
            disappears_s: o.disappears_after_s,
            motion: sitl_motion(&o.motion),
        })
        .collect();
    WorldConfig {
        rover_params,
        rover_start,
        copter_params,
        copter_start,
        platform,
        obstacles,
        obstacle_seed: seed,
        sensor_noise: None,
    }
}

/// A mission obstacle's motion as tandem-sitl's world runs it.
pub fn sitl_motion(m: &ObstacleMotion) -> Motion {
    let v = |p: &[f64; 2]| Vector2::new(p[0], p[1]);
    let (kind, seed) = match &m.kind {
        ObstacleMotionKind::Static => (MotionKind::Static, None),
        ObstacleMotionKind::Line { velocity_mps } => (
            MotionKind::Line {
                velocity_mps: v(velocity_mps),
            },
            None,
        ),
        ObstacleMotionKind::Loop {
            waypoints_m,
            speed_mps,
        } => (
            MotionKind::Loop {
                waypoints_m: waypoints_m.iter().map(v).collect(),
                speed_mps: *speed_mps,
            },
            None,
        ),
        ObstacleMotionKind::Walk {
            speed_mps,
            walk_leg_s,
            walk_area_m: [x0, y0, x1, y1],
            walk_seed,
        } => (
            MotionKind::Walk {
                speed_mps: *speed_mps,
                leg_mean_s: *walk_leg_s,
                area: WalkArea {
                    min_m: Vector2::new(*x0, *y0),
                    max_m: Vector2::new(*x1, *y1),
                },
            },
            *walk_seed,
        ),
    };
    Motion {
        kind,
        start_after_s: m.start_after_s,
        start_jitter_s: m.start_jitter_s,
        seed,
        gives_way: m.gives_way,
    }
}

/// Where obstacle `index` of a run seeded `seed` is over mission time: the
/// same track the simulated world moves it on (for plots and checks).
pub fn obstacle_track(
    start_m: [f64; 2],
    motion: &ObstacleMotion,
    seed: u64,
    index: usize,
) -> Result<Track, tandem_sitl::physics::PhysicsError> {
    Track::new(
        Vector2::new(start_m[0], start_m[1]),
        &sitl_motion(motion),
        seed,
        index,
    )
}

/// The SITL configuration a mission describes (world, vehicles, noise, link).
pub fn sitl_config_for(m: &Mission, opts: &SimOptions) -> SitlConfig {
    let seed = opts.seed.unwrap_or(m.sim.seed);
    let mut sim = SimConfig {
        ugv: VehicleSetup {
            system_id: m.ugv.system_id,
            ..VehicleSetup::default()
        },
        uav: VehicleSetup {
            system_id: m.uav.system_id,
            ..VehicleSetup::default()
        },
        sensor_range_m: m.ugv.sensor_range_m,
        noise: tandem_sitl::physics::noise::NoiseModel {
            position_sigma_m: m.world.noise.position_sigma_m,
            yaw_sigma_rad: m.world.noise.yaw_sigma_rad,
        },
        noise_seed: seed,
        ..SimConfig::default()
    };
    sim.world = world_config_for(m, seed);
    // tandem starts the world's mission clock when its mission starts.
    sim.mission_clock = tandem_sitl::config::MissionClock::External;
    // The mission frame is the UGV's EKF origin: put it at the world's
    // origin, so the mission's coordinates are the world's. The UAV keeps
    // its own origin where it starts (ArduPilot sets it at the first fix),
    // or one offset from the world's origin by the option.
    sim.ugv.ekf_origin = Some(sim.datum);
    if let Some([e, n]) = opts.uav_origin_offset_m {
        sim.uav.ekf_origin = Some(sim.datum.offset(Vector3::new(e, n, 0.0)));
    }
    // Each vehicle's GPS error and the UAV's landing-target camera
    // ([world.gps.*], [world.landing_target], checked when the mission loaded).
    if let Some((ugv, uav)) = m
        .world
        .gps
        .as_ref()
        .and_then(|t| tandem_sitl::config::gps_models(t).ok())
    {
        sim.ugv.gps = ugv;
        sim.uav.gps = uav;
    }
    sim.landing_target = m
        .world
        .landing_target
        .as_ref()
        .and_then(|t| tandem_sitl::config::landing_target_model(t).ok())
        .flatten();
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
    writer: Option<crate::tlog::TlogWriter>,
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
    plan: crate::identify::Plan,
) -> Result<(SimRun, Vec<crate::identify::Record>), SimError> {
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
        system_id: u32::from(SupervisorConfig::default().our_system_id),
        component_id: SupervisorConfig::default().our_component_id,
        sequence: 0,
    };
    let mut tlog = TlogSink {
        writer: match &options.tlog {
            Some(path) => {
                Some(
                    crate::tlog::TlogWriter::create(path).map_err(|e| SimError::Tlog {
                        path: path.display().to_string(),
                        error: e.to_string(),
                    })?,
                )
            }
            None => None,
        },
        error: None,
    };
    let mut sequences = SequenceCounters::default();
    let mut recorder = StepRecorder::new(mission);
    let mut truth = tandem_sitl::physics::Truth::default();
    let mut counts = LinkCounts::default();
    // Start-up (the SITL's EKF delay, arming) plus the mission's own limit.
    let give_up_s = mission.sim.max_duration_s
        + crate::supervisor::DEFAULT_STARTUP_TIMEOUT_S
        + crate::supervisor::DEFAULT_CONNECT_TIMEOUT_S;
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
                crate::outcome::FailReason::MaxDuration {
                    limit_s: mission.sim.max_duration_s,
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
                file: crate::record::TLOG_FILE.into(),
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

/// The moving obstacles' trails as the world moved them (an obstacle that
/// gives way leaves its computed track), to the run's end.
pub fn trails_from_truth(run: &mut SimRun, truth: &tandem_sitl::physics::Truth) {
    let end_s = run.summary.duration_s;
    for (trace, trail) in run.obstacles.iter_mut().zip(&truth.obstacle_trails) {
        if !trail.is_empty() {
            trace.trail = trail
                .iter()
                .copied()
                .filter(|p| p[0] <= end_s + 1e-9)
                .collect();
        }
    }
}

/// The world's record in mission time; `world_t0_s` is the world time the
/// mission started at.
pub fn world_truth(truth: &tandem_sitl::physics::Truth, world_t0_s: f64) -> WorldTruth {
    WorldTruth {
        touchdowns: truth
            .touchdowns
            .iter()
            // A touchdown before the mission is the start-up's, not a landing.
            .filter(|td| td.t_s >= world_t0_s)
            .map(|td| WorldTouchdown {
                t_s: td.t_s - world_t0_s,
                ugv_speed_mps: td.rover_speed_mps,
                offset_m: td.offset_m,
                on_platform: td.on_platform,
            })
            .collect(),
        min_clearance_m: truth.min_clearance_m,
        collisions: truth.collisions,
    }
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
