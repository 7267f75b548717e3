//! The world a mission describes, as tandem-sitl builds it: the rover's and
//! the copter's models and start, the platform, the obstacles and their
//! motions, the vehicles' system ids, EKF origins, GPS and noise.
//!
//! In: a validated [`Mission`] and the run's seed. Out: tandem-sitl's
//! [`WorldConfig`] and [`SitlConfig`]. The controller never reads these:
//! they are the simulated world's truth, which judges a run.

use crate::mission::{Mission, UavStart};
use nalgebra::{Vector2, Vector3};
use tandem_sitl::config::{SimConfig, SitlConfig, VehicleSetup};
use tandem_sitl::physics::motion::{Motion, Track};
use tandem_sitl::physics::rover::{RoverParams, RoverState};
use tandem_sitl::physics::world::{CopterStart, Obstacle, Platform, World, WorldConfig};

/// Builds the simulated world a mission describes; `seed` is the run's
/// (moving obstacles' walks and start jitter draw from it).
pub fn world_for(m: &Mission, seed: u64) -> Result<World, tandem_sitl::physics::PhysicsError> {
    World::new(world_config_for(m, seed))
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
            motion: o.motion.clone(),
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

/// Where obstacle `index` of a run seeded `seed` is over mission time: the
/// same track the simulated world moves it on (for plots and checks).
pub fn obstacle_track(
    start_m: [f64; 2],
    motion: &Motion,
    seed: u64,
    index: usize,
) -> Result<Track, tandem_sitl::physics::PhysicsError> {
    Track::new(Vector2::new(start_m[0], start_m[1]), motion, seed, index)
}

/// The simulated vehicles a mission describes (system ids, sensor range,
/// noise, GPS errors, the landing-target camera) in its world; `seed` is
/// the run's. The mission frame is the UGV's EKF origin, put at the
/// world's origin so the mission's coordinates are the world's; the UAV
/// keeps its own origin where it starts (ArduPilot sets it at the first
/// fix).
pub fn sim_config(m: &Mission, seed: u64) -> SimConfig {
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
    sim.ugv.ekf_origin = Some(sim.datum);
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
    if let Some(battery) = m
        .world
        .uav_battery
        .as_ref()
        .and_then(|t| tandem_sitl::config::battery_model(t).ok())
    {
        sim.uav_battery = battery;
    }
    sim
}

/// The SITL a mission describes: its vehicles and world ([`sim_config`])
/// and its radio (`[sim] latency_ms`, `loss`), seeded with `seed`.
pub fn sitl_config(m: &Mission, seed: u64) -> SitlConfig {
    let mut config = SitlConfig {
        sim: sim_config(m, seed),
        ..SitlConfig::default()
    };
    config.link.uplink_latency_ms = m.sim.latency_ms;
    config.link.downlink_latency_ms = m.sim.latency_ms;
    config.link.loss = m.sim.loss;
    config
}
