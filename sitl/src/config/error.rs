//! [`ConfigError`]: what is wrong with a SITL configuration or the mission
//! file it was read from, raised by the configuration types' checks, the
//! mission-file reader and [`crate::vehicle::Sim::new`]. Each message names
//! the input and what to write instead.

use crate::physics::PhysicsError;

use super::mission_file::MotionField;

/// Bad SITL configuration; each message names the input and what to change.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read world file {path:?}: {source}; check the path")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("world file {path:?} is not valid TOML for the SITL: {message}")]
    Parse { path: String, message: String },
    #[error("`{key}` is {value:?}; give a number of radians or a form like `pi/2`")]
    Angle { key: String, value: String },
    #[error("`{key}` is {value}; {expected}")]
    OutOfRange {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("link cut {value:?}; write VEHICLE:START_S:DURATION_S, e.g. `uav:10:2.5`")]
    Cut { value: String },
    #[error("vehicle {value:?}; write `ugv` or `uav`")]
    Vehicle { value: String },
    #[error("`{key}` {message}")]
    UavModel { key: String, message: String },
    /// A key of a `[world.*]` table tandem-sitl reads itself
    /// (`world.gps.uav.sigma_m`, `world.landing_target.fov_rad`, ...).
    #[error("`{key}` {message}")]
    WorldKey { key: String, message: String },
    /// A motion key of an obstacle ([`super::read_motion`]): `key` is the
    /// full key (`world.obstacles[2].walk_area_m`;
    /// `world.obstacles[2].waypoints[1]` for one waypoint, `waypoint` then
    /// being `Some(1)`), `field` the key by type.
    #[error("`{key}` {message}")]
    Motion {
        key: String,
        field: MotionField,
        waypoint: Option<usize>,
        message: String,
    },
    #[error("physics: {0}")]
    Physics(#[from] PhysicsError),
}

/// A [`ConfigError::WorldKey`].
pub(super) fn key_error(key: String, message: String) -> ConfigError {
    ConfigError::WorldKey { key, message }
}

/// A physics parameter error as a key error: `prefix.field` where the
/// physics name is `strip` + field.
pub(super) fn physics_key_error(prefix: &str, strip: &str, e: &PhysicsError) -> ConfigError {
    let (name, value) = match e {
        PhysicsError::NotFinite { name, value }
        | PhysicsError::NotPositive { name, value }
        | PhysicsError::Negative { name, value }
        | PhysicsError::TooLarge { name, value, .. } => (*name, *value),
        PhysicsError::Inconsistent { name, why } => {
            return key_error(
                format!("{prefix}.{}", name.trim_start_matches(strip)),
                why.to_string(),
            )
        }
    };
    let why = e.to_string();
    let why = why.split("; ").nth(1).unwrap_or(&why).to_string();
    key_error(
        format!("{prefix}.{}", name.trim_start_matches(strip)),
        format!("is {value}; {why}"),
    )
}
