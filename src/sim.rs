//! In-process lockstep simulation: the mission's [`Executor`] against the
//! `tandem-sitl` physics, one control period at a time, no sockets and no
//! wall clock — deterministic for a given seed.
//!
//! In: a mission (and an optional per-step observer for progress and CSV).
//! Out: the run summary and, per control step, a [`Row`] of the CSV.

use crate::control::{UavState, UgvState};
use crate::frames::Enu;
use crate::mission::{Mission, UavStart};
use crate::phases::{
    Executor, LandedState, Observation, Outcome, SeenObstacle, Stage, Step, UavAction, UavReport,
};
use crate::summary::{Recorder, RunSummary};
use nalgebra::{Vector2, Vector3};
use serde::Serialize;
use tandem_sitl::physics::copter::{CopterCommand, CopterParams, LandedState as SitlLanded};
use tandem_sitl::physics::noise::{Noise, NoiseModel};
use tandem_sitl::physics::rover::{RoverCommand, RoverParams, RoverState};
use tandem_sitl::physics::world::{CopterStart, Obstacle, Platform, World, WorldConfig};

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("the mission's world cannot be simulated: {0}")]
    World(String),
}

/// Options of a lockstep run.
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Overrides the mission's `sim.seed`.
    pub seed: Option<u64>,
}

/// One CSV row: one control step.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub t_s: f64,
    pub phase_index: usize,
    pub phase: &'static str,
    pub stage: Stage,
    pub ugv_x_m: f64,
    pub ugv_y_m: f64,
    pub ugv_yaw_rad: f64,
    pub ugv_speed_mps: f64,
    pub ugv_turn_rate_radps: f64,
    pub h1_x_m: f64,
    pub h1_y_m: f64,
    pub uav_x_m: f64,
    pub uav_y_m: f64,
    pub uav_z_m: f64,
    pub uav_yaw_rad: f64,
    pub uav_vx_mps: f64,
    pub uav_vy_mps: f64,
    pub uav_vz_mps: f64,
    pub uav_armed: bool,
    pub uav_landed: LandedState,
    pub cmd_ugv_speed_mps: f64,
    pub cmd_ugv_turn_rate_radps: f64,
    pub cmd_uav_vx_mps: f64,
    pub cmd_uav_vy_mps: f64,
    pub cmd_uav_vz_mps: f64,
    pub cmd_uav_yaw_rate_radps: f64,
    pub uav_action: &'static str,
    pub xf_m: f64,
    pub yf_m: f64,
    pub rho_m: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub xf_d_m: f64,
    pub yf_d_m: f64,
    pub rho_d_m: f64,
    pub alpha_d_rad: f64,
    pub beta_d_rad: f64,
    pub x_err_m: f64,
    pub y_err_m: f64,
    pub rho_err_m: f64,
    pub alpha_err_rad: f64,
    pub beta_err_rad: f64,
    pub vd_mps: f64,
    pub ve_mps: f64,
    pub path_error_m: f64,
    pub uav_error_m: f64,
    pub on_arc: bool,
}

impl Row {
    pub fn new(obs: &Observation, step: &Step, a_m: f64) -> Row {
        let h1 = obs.ugv.control_point(a_m);
        let (cmd_v, cmd_yaw, action) = match step.uav {
            UavAction::Velocity(c) => (c.velocity, c.yaw_rate_radps, "velocity"),
            UavAction::None => ([0.0; 3], 0.0, "none"),
            UavAction::Arm => ([0.0; 3], 0.0, "arm"),
            UavAction::TakeOff { .. } => ([0.0; 3], 0.0, "takeoff"),
            UavAction::Disarm => ([0.0; 3], 0.0, "disarm"),
        };
        let v = &step.vars;
        let u = &obs.uav.state;
        Row {
            t_s: obs.t_s,
            phase_index: step.phase_index,
            phase: step.phase,
            stage: step.stage,
            ugv_x_m: obs.ugv.position.east(),
            ugv_y_m: obs.ugv.position.north(),
            ugv_yaw_rad: obs.ugv.yaw_rad,
            ugv_speed_mps: obs.ugv.speed_mps,
            ugv_turn_rate_radps: obs.ugv.turn_rate_radps,
            h1_x_m: h1.east(),
            h1_y_m: h1.north(),
            uav_x_m: u.position.east(),
            uav_y_m: u.position.north(),
            uav_z_m: u.position.up(),
            uav_yaw_rad: u.yaw_rad,
            uav_vx_mps: u.velocity.east(),
            uav_vy_mps: u.velocity.north(),
            uav_vz_mps: u.velocity.up(),
            uav_armed: obs.uav.armed,
            uav_landed: obs.uav.landed,
            cmd_ugv_speed_mps: step.ugv.speed_mps,
            cmd_ugv_turn_rate_radps: step.ugv.turn_rate_radps,
            cmd_uav_vx_mps: cmd_v[0],
            cmd_uav_vy_mps: cmd_v[1],
            cmd_uav_vz_mps: cmd_v[2],
            cmd_uav_yaw_rate_radps: cmd_yaw,
            uav_action: action,
            xf_m: v.q[0],
            yf_m: v.q[1],
            rho_m: v.q[3],
            alpha_rad: v.q[4],
            beta_rad: v.q[5],
            xf_d_m: v.qd[0],
            yf_d_m: v.qd[1],
            rho_d_m: v.qd[3],
            alpha_d_rad: v.qd[4],
            beta_d_rad: v.qd[5],
            x_err_m: v.q_err[0],
            y_err_m: v.q_err[1],
            rho_err_m: v.q_err[3],
            alpha_err_rad: v.q_err[4],
            beta_err_rad: v.q_err[5],
            vd_mps: v.vd_mps,
            ve_mps: v.ve_mps,
            path_error_m: step.path_error_m,
            uav_error_m: v.uav_error_m,
            on_arc: step.on_arc,
        }
    }
}

/// An avoidance arc the formation was given, for plots.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ArcTrace {
    pub seq: u64,
    pub obstacle_id: u32,
    pub centre_m: [f64; 2],
    pub r_avd_m: f64,
    /// The arc's points, thinned to about 5 cm.
    pub points_m: Vec<[f64; 2]>,
    /// Mission time when the formation started following it.
    pub t_s: f64,
}

/// An obstacle of the run: where it is and whether the formation knew of it.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ObstacleTrace {
    pub centre_m: [f64; 2],
    pub radius_m: f64,
    pub r_avd_m: f64,
}

/// Everything a lockstep run leaves besides its rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimRun {
    pub summary: RunSummary,
    pub arcs: Vec<ArcTrace>,
    pub obstacles: Vec<ObstacleTrace>,
}

/// Builds the simulated world a mission describes.
pub fn world_for(m: &Mission) -> Result<World, SimError> {
    World::new(world_config_for(m)).map_err(|e| SimError::World(e.to_string()))
}

/// The physics configuration a mission describes (also the SITL's world).
pub fn world_config_for(m: &Mission) -> WorldConfig {
    let rover_params = RoverParams {
        control_point_m: m.ugv.control_point_m,
        max_speed_mps: m.ugv.max_speed_mps,
        max_turn_rate_radps: m.ugv.max_turn_rate_radps,
        body_radius_m: m.ugv.body_radius_m,
        ..RoverParams::default()
    };
    let rover_start = RoverState::at_rest(
        Vector2::new(m.ugv.start.x_m, m.ugv.start.y_m),
        m.ugv.start.yaw_rad,
    );
    // The thesis Bebop model with the mission's K, as before tandem-sitl's
    // default became the ArduCopter-like copter.
    let copter_params = CopterParams::bebop(m.uav.model_k);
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
            // Mission time is world time here (both start at 0 in lockstep);
            // over UDP the SITL's clock runs ahead by its start-up delay.
            appears_s: o.appears_after_s,
            disappears_s: o.disappears_after_s,
        })
        .collect();
    WorldConfig {
        rover_params,
        rover_start,
        copter_params,
        copter_start,
        platform,
        obstacles,
        sensor_noise: None,
    }
}

/// Flies `mission` in lockstep; `on_row` sees every control step (progress, CSV).
pub fn run_lockstep(
    mission: &Mission,
    options: &SimOptions,
    on_row: &mut dyn FnMut(&Row),
) -> Result<SimRun, SimError> {
    let seed = options.seed.unwrap_or(mission.sim.seed);
    let mut world = world_for(mission)?;
    let mut noise = Noise::new(
        seed,
        NoiseModel {
            position_sigma_m: mission.world.noise.position_sigma_m,
            yaw_sigma_rad: mission.world.noise.yaw_sigma_rad,
        },
    )
    .map_err(|e| SimError::World(e.to_string()))?;
    let mut executor = Executor::new(mission.clone());
    let mut recorder = Recorder::new();
    let dt = mission.controller.period_s;
    let max_steps = (mission.sim.max_duration_s / dt).ceil() as usize;

    let r_avd: Vec<Option<f64>> = mission.world.obstacles.iter().map(|o| o.r_avd_m).collect();
    let mut outcome = None;
    let mut arcs: Vec<ArcTrace> = Vec::new();
    for _ in 0..=max_steps {
        let obs = observe(&world, &mut noise, mission.ugv.sensor_range_m, &r_avd);
        let step = executor.step(&obs);
        record_step(
            mission,
            &executor,
            &mut recorder,
            &mut arcs,
            &obs,
            &step,
            on_row,
        );
        if let Some(o) = step.outcome.clone() {
            outcome = Some(o);
            break;
        }
        let copter_cmd = match step.uav {
            UavAction::None => CopterCommand::Idle,
            UavAction::Arm => {
                if let Err(refusal) = world.arm_copter() {
                    recorder.event(obs.t_s, format!("arm refused: {refusal}"));
                }
                CopterCommand::Idle
            }
            UavAction::TakeOff { altitude_m } => CopterCommand::Takeoff { altitude_m },
            UavAction::Velocity(c) => CopterCommand::Velocity {
                vel_mps: Vector3::from(c.velocity),
                yaw_rate_radps: c.yaw_rate_radps,
            },
            UavAction::Disarm => {
                world.disarm_copter();
                CopterCommand::Idle
            }
        };
        let rover_cmd = RoverCommand {
            speed_mps: step.ugv.speed_mps,
            turn_rate_radps: step.ugv.turn_rate_radps,
        };
        let events = world.step(rover_cmd, copter_cmd, dt);
        recorder.record_clearance(events.min_clearance_m);
        for touchdown in &events.touchdowns {
            if !touchdown.on_platform {
                recorder.event(
                    touchdown.t_s,
                    format!(
                        "UAV touched the ground {:.2} m from the platform centre",
                        touchdown.offset_m
                    ),
                );
            }
        }
    }
    let outcome = outcome.unwrap_or_else(|| {
        Outcome::Failed(format!(
            "mission did not finish within sim.max_duration_s = {} s",
            mission.sim.max_duration_s
        ))
    });
    let obstacles = obstacle_traces(mission);
    Ok(SimRun {
        summary: recorder.finish(&mission.name, outcome, Some(seed), None),
        arcs,
        obstacles,
    })
}

/// What every runner does with a step: the summary, the row, a new arc.
pub(crate) fn record_step(
    mission: &Mission,
    executor: &Executor,
    recorder: &mut Recorder,
    arcs: &mut Vec<ArcTrace>,
    obs: &Observation,
    step: &Step,
    on_row: &mut dyn FnMut(&Row),
) {
    recorder.record(
        obs,
        step,
        mission.controller.corridor_m,
        executor.platform_centre(&obs.ugv),
        mission.world.platform.radius_m,
    );
    on_row(&Row::new(obs, step, mission.ugv.control_point_m));
    if let Some(arc) = executor.active_arc() {
        if arcs.last().is_none_or(|last| last.seq != arc.seq) {
            arcs.push(trace_arc(arc, obs.t_s));
        }
    }
}

/// The world's obstacles, for plots.
pub fn obstacle_traces(mission: &Mission) -> Vec<ObstacleTrace> {
    mission
        .world
        .obstacles
        .iter()
        .map(|o| ObstacleTrace {
            centre_m: [o.x_m, o.y_m],
            radius_m: o.radius_m,
            r_avd_m: o.r_avd_m.unwrap_or(mission.avoidance.r_avd_m),
        })
        .collect()
}

/// Keeps about one point every 5 cm of an arc.
pub fn trace_arc(arc: &crate::avoidance::ArcPath, t_s: f64) -> ArcTrace {
    let pts = arc.path.points();
    let every = ((0.05 / crate::path::MAX_SAMPLE_SPACING_M) as usize).max(1);
    let mut points_m: Vec<[f64; 2]> = pts.iter().step_by(every).map(|p| [p.x, p.y]).collect();
    if let Some(last) = pts.last() {
        points_m.push([last.x, last.y]);
    }
    ArcTrace {
        seq: arc.seq,
        obstacle_id: arc.obstacle_id,
        centre_m: [arc.centre_m.x, arc.centre_m.y],
        r_avd_m: arc.r_avd_m,
        points_m,
        t_s,
    }
}

/// What the controller sees of the world: positions with the mission's noise.
fn observe(
    world: &World,
    noise: &mut Noise,
    sensor_range_m: f64,
    mission_r_avd: &[Option<f64>],
) -> Observation {
    let rover = &world.rover().state;
    let rover_pos = noise.measure_position(Vector3::new(rover.pos_m.x, rover.pos_m.y, 0.0));
    let copter = &world.copter().state;
    let copter_pos = noise.measure_position(copter.pos_m);
    Observation {
        t_s: world.t_s(),
        ugv: UgvState {
            position: Enu::new(rover_pos.x, rover_pos.y, 0.0),
            yaw_rad: noise.measure_yaw(rover.yaw_rad),
            speed_mps: rover.speed_mps,
            turn_rate_radps: rover.turn_rate_radps,
        },
        uav: UavReport {
            state: UavState {
                position: Enu(copter_pos),
                velocity: Enu(copter.vel_mps),
                yaw_rad: noise.measure_yaw(copter.yaw_rad),
                yaw_rate_radps: copter.yaw_rate_radps,
            },
            armed: copter.armed,
            landed: match copter.landed_state {
                SitlLanded::OnGround => LandedState::OnGround,
                SitlLanded::Takeoff => LandedState::Takeoff,
                SitlLanded::InAir => LandedState::InAir,
                SitlLanded::Landing => LandedState::Landing,
            },
        },
        obstacles_seen: world
            .obstacles_in_range(sensor_range_m)
            .iter()
            .map(|r| SeenObstacle {
                centre_m: r.measured_centre_m,
                // The simulated sensor knows which world obstacle it sees,
                // so an obstacle's own avoidance radius reaches the planner.
                r_avd_m: mission_r_avd.get(r.obstacle_index).copied().flatten(),
            })
            .collect(),
    }
}
