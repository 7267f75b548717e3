//! What a SITL run starts from, and the mission-file reader that fills it.
//! Plain values with their defaults and checks; nothing here runs a vehicle
//! or opens a socket, so the vehicles and the server build on it.
//!
//! # Layout
//! - `error`: what is wrong with a configuration or a mission file
//!   ([`ConfigError`]), each error naming its input.
//! - `sim`: the simulation ([`SimConfig`]): the world, each vehicle's
//!   identity, EKF origin and GPS error ([`VehicleSetup`], [`VehicleId`]),
//!   the datum ([`Geodetic`]), the firmware stand-in's parameters, what
//!   starts the mission clock ([`MissionClock`]).
//! - `sensors`: the settings of the UAV's landing-target camera
//!   ([`LandingTargetConfig`]) and of the rover's obstacle companion
//!   ([`CompanionReport`]).
//! - `link`: latency, loss and cut-outs of the MAVLink link ([`LinkConfig`],
//!   [`LinkCut`]).
//! - `sitl`: everything a server starts with ([`SitlConfig`]): simulation,
//!   link, speed-up, sockets, signing key.
//! - [`mission_file`]: the lenient reader of a tandem mission file
//!   ([`load_world_file`]), with the obstacle-motion reader ([`read_motion`])
//!   and the `[world.*]` table readers ([`uav_model`], [`ugv_model`],
//!   [`gps_models`], [`landing_target_model`]) that tandem's validation
//!   calls too.
//!
//! Units: metres, seconds, radians; latitudes and longitudes in degrees
//! (the only place degrees appear).

mod error;
mod link;
pub mod mission_file;
mod sensors;
mod sim;
mod sitl;

pub use error::ConfigError;
pub use link::{LinkConfig, LinkCut};
pub use mission_file::motion::{
    DEFAULT_WALK_LEG_S, MAX_OBSTACLE_EXTENT_M, MAX_OBSTACLE_SPEED_MPS, MAX_START_AFTER_S,
    MAX_START_JITTER_S, MAX_WALK_LEG_S, MIN_WALK_LEG_S,
};
pub use mission_file::tables::{DYNAMICS_ARDUCOPTER, DYNAMICS_BEBOP, GPS_PRESETS, UGV_PROFILES};
pub use mission_file::{
    apply_world_text, battery_model, gps_models, landing_target_model, load_world_file,
    read_motion, uav_model, ugv_model, MotionField, MotionKeys, MotionName,
};
pub use sensors::{
    CompanionReport, LandingTargetConfig, DEFAULT_ANGLE_SIGMA_RAD, DEFAULT_COMPANION_HZ,
    DEFAULT_DISTANCE_SIGMA_M, DEFAULT_FOV_RAD, DEFAULT_MARKER_SIZE_M, DEFAULT_MAX_RANGE_M,
    DEFAULT_MIN_RANGE_M, DEFAULT_RATE_HZ,
};
pub use sim::{
    GcsFailsafeAction, Geodetic, MissionClock, SimConfig, VehicleId, VehicleSetup, DEFAULT_DATUM,
    DEFAULT_DISARM_DELAY_S, DEFAULT_EKF_DELAY_S, DEFAULT_FS_GCS_TIMEOUT_S, DEFAULT_GCS_SYSTEM_ID,
    DEFAULT_GUIDED_TIMEOUT_S, DEFAULT_SENSOR_RANGE_M, EARTH_RADIUS_M, PHYSICS_STEP_S,
};
pub use sitl::{SitlConfig, DEFAULT_UAV_PORT, DEFAULT_UGV_PORT};
