//! The lenient reader of a tandem mission file: its `[world]` (obstacles,
//! platform, noise and the tables of [`tables`]), `[ugv] start/system_id`
//! and `[uav] start/system_id`, read into a [`SimConfig`] by
//! [`load_world_file`] / [`apply_world_text`]. Other sections and keys are
//! ignored: the SITL must not depend on tandem's mission schema.
//!
//! In: TOML text. Out: the [`SimConfig`] changed in place, or a
//! [`ConfigError`] naming the key.
//!
//! # Layout
//! - this file: the file's sections and where each goes in the [`SimConfig`];
//! - [`motion`]: an obstacle's motion keys → [`crate::physics::Motion`], the
//!   one reader of them (tandem's validation calls it too);
//! - [`tables`]: the `[world.uav]`, `[world.ugv]`, `[world.gps]` and
//!   `[world.landing_target]` tables → the models they configure.
//!
//! Known limitations: angles take numbers or the forms `pi`, `pi/N`, `K*pi`,
//! `K*pi/N` (optionally negative) and nothing else; the mission loader of
//! `tandem` remains the strict one.

use std::path::Path;

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

use crate::config::{ConfigError, SimConfig};
use crate::physics::{CopterStart, NoiseModel, Obstacle, Platform, RoverState};

pub mod motion;
pub mod tables;

pub use motion::{read_motion, MotionField, MotionKeys, MotionName};
pub use tables::{battery_model, gps_models, landing_target_model, uav_model, ugv_model};

#[derive(Debug, Default, Deserialize)]
struct FileRoot {
    #[serde(default)]
    world: Option<FileWorld>,
    #[serde(default)]
    ugv: Option<FileUgv>,
    #[serde(default)]
    uav: Option<FileUav>,
}

#[derive(Debug, Default, Deserialize)]
struct FileWorld {
    /// Each read twice ([`obstacle`]): as a [`FileObstacle`] and as its
    /// [`MotionKeys`].
    #[serde(default)]
    obstacles: Vec<toml::Table>,
    platform: Option<FilePlatform>,
    noise: Option<FileNoise>,
    /// The copter's model: read by [`uav_model`].
    uav: Option<toml::Table>,
    /// The rover's dynamics: read by [`ugv_model`].
    ugv: Option<toml::Table>,
    /// Each vehicle's GPS error: read by [`gps_models`].
    gps: Option<toml::Table>,
    /// The UAV's landing-target camera: read by [`landing_target_model`].
    landing_target: Option<toml::Table>,
}

#[derive(Debug, Deserialize)]
struct FileObstacle {
    x_m: f64,
    y_m: f64,
    radius_m: f64,
    /// Mission time (the world's mission clock, see [`apply_world_text`]).
    appears_after_s: Option<f64>,
    disappears_after_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct FilePlatform {
    height_m: Option<f64>,
    radius_m: Option<f64>,
    offset_forward_m: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct FileNoise {
    position_sigma_m: Option<f64>,
    yaw_sigma_rad: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct FileUgv {
    system_id: Option<u8>,
    start: Option<FilePose>,
}

#[derive(Debug, Deserialize)]
struct FilePose {
    x_m: Option<f64>,
    y_m: Option<f64>,
    yaw_rad: Option<toml::Value>,
}

#[derive(Debug, Deserialize)]
struct FileUav {
    system_id: Option<u8>,
    start: Option<FileUavStart>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum FileUavStart {
    Named(String),
    Point {
        x_m: Option<f64>,
        y_m: Option<f64>,
        z_m: Option<f64>,
    },
}

/// Reads the `[world]` (with the copter's model in `[world.uav]`, see
/// [`uav_model`]), `[ugv] start/system_id` and `[uav] start/system_id` of a
/// tandem mission file into `sim` (other sections and keys are ignored: the
/// SITL must not depend on tandem's mission schema).
///
/// An obstacle's `appears_after_s` / `disappears_after_s` and its motion
/// ([`read_motion`]) are in mission time: the world's mission clock
/// starts with the first HEARTBEAT that shows a vehicle armed
/// ([`crate::config::MissionClock::FirstArm`]) unless
/// whoever runs the SITL starts it ([`crate::config::MissionClock::External`]).
pub fn load_world_file(path: &Path, sim: &mut SimConfig) -> Result<(), ConfigError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: shown.clone(),
        source,
    })?;
    apply_world_text(&text, &shown, sim)
}

/// [`load_world_file`] on text already read; `origin` names it in errors.
pub fn apply_world_text(text: &str, origin: &str, sim: &mut SimConfig) -> Result<(), ConfigError> {
    let root: FileRoot = toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: origin.to_string(),
        message: e.to_string(),
    })?;
    if let Some(world) = root.world {
        sim.world.obstacles = world
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, table)| obstacle(origin, i, table))
            .collect::<Result<_, ConfigError>>()?;
        if let Some(p) = world.platform {
            let d = Platform::default();
            sim.world.platform = Platform {
                height_m: p.height_m.unwrap_or(d.height_m),
                radius_m: p.radius_m.unwrap_or(d.radius_m),
                offset_m: Vector2::new(p.offset_forward_m.unwrap_or(0.0), 0.0),
            };
        }
        if let Some(n) = world.noise {
            sim.noise = NoiseModel {
                position_sigma_m: n.position_sigma_m.unwrap_or(0.0),
                yaw_sigma_rad: n.yaw_sigma_rad.unwrap_or(0.0),
            };
        }
        if let Some(uav) = &world.uav {
            sim.world.copter_params = uav_model(uav)?;
        }
        if let Some(ugv) = &world.ugv {
            sim.world.rover_params = ugv_model(ugv)?;
        }
        if let Some(gps) = &world.gps {
            (sim.ugv.gps, sim.uav.gps) = gps_models(gps)?;
        }
        if let Some(camera) = &world.landing_target {
            sim.landing_target = landing_target_model(camera)?;
        }
    }
    // tandem's mission frame is the rover's EKF origin: anchor it at the
    // world origin so the mission's coordinates are the world's (the copter
    // keeps its own origin where it starts, as ArduPilot would set it).
    if sim.ugv.ekf_origin.is_none() {
        sim.ugv.ekf_origin = Some(sim.datum);
    }
    if let Some(ugv) = root.ugv {
        if let Some(id) = ugv.system_id {
            sim.ugv.system_id = id;
        }
        if let Some(start) = ugv.start {
            let yaw_rad = match start.yaw_rad {
                None => 0.0,
                Some(v) => angle("ugv.start.yaw_rad", &v)?,
            };
            sim.world.rover_start = RoverState::at_rest(
                Vector2::new(start.x_m.unwrap_or(0.0), start.y_m.unwrap_or(0.0)),
                yaw_rad,
            );
        }
    }
    // A tandem mission's UAV is system 2 unless it says otherwise
    // (tandem's `uav.system_id` default), its UGV system 1.
    sim.uav.system_id = 2;
    if let Some(uav) = root.uav {
        if let Some(id) = uav.system_id {
            sim.uav.system_id = id;
        }
        match uav.start {
            None => {}
            Some(FileUavStart::Named(name)) if name == "platform" => {
                sim.world.copter_start = CopterStart::OnPlatform { armed: false };
            }
            Some(FileUavStart::Named(name)) => {
                return Err(ConfigError::Parse {
                    path: origin.to_string(),
                    message: format!(
                        "uav.start is {name:?}; write \"platform\" or {{ x_m, y_m, z_m }}"
                    ),
                })
            }
            Some(FileUavStart::Point { x_m, y_m, z_m }) => {
                let pos = Vector2::new(x_m.unwrap_or(0.0), y_m.unwrap_or(0.0));
                let z_m = z_m.unwrap_or(0.0);
                sim.world.copter_start = if z_m > 0.0 {
                    CopterStart::InAir {
                        pos_m: Vector3::new(pos.x, pos.y, z_m),
                        vel_mps: Vector3::zeros(),
                        yaw_rad: 0.0,
                    }
                } else {
                    CopterStart::OnGround {
                        pos_m: pos,
                        yaw_rad: 0.0,
                        armed: false,
                    }
                };
            }
        }
    }
    Ok(())
}

/// Obstacle `index` of `[world]`: its place, radius and window
/// ([`FileObstacle`]) and its motion ([`MotionKeys`], [`read_motion`]).
/// The two are read from the same table, each ignoring the other's keys
/// (serde's `flatten` would lose the name of a key of the wrong type).
fn obstacle(origin: &str, index: usize, table: &toml::Table) -> Result<Obstacle, ConfigError> {
    let prefix = format!("world.obstacles[{index}]");
    let parse = |e: toml::de::Error| ConfigError::Parse {
        path: origin.to_string(),
        message: format!("{prefix}: {}", e.to_string().trim_end().replace('\n', " ")),
    };
    let o = FileObstacle::deserialize(table.clone()).map_err(parse)?;
    let keys = MotionKeys::deserialize(table.clone()).map_err(parse)?;
    Ok(Obstacle {
        centre_m: Vector2::new(o.x_m, o.y_m),
        radius_m: o.radius_m,
        appears_s: o.appears_after_s.unwrap_or(0.0),
        disappears_s: o.disappears_after_s,
        motion: read_motion(&prefix, &keys, [o.x_m, o.y_m])?,
    })
}

/// A number, or `[-][K*]pi[/N]`.
fn angle(key: &str, value: &toml::Value) -> Result<f64, ConfigError> {
    let bad = || ConfigError::Angle {
        key: key.to_string(),
        value: value.to_string(),
    };
    match value {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::String(s) => parse_pi_expr(s).ok_or_else(bad),
        _ => Err(bad()),
    }
}

fn parse_pi_expr(text: &str) -> Option<f64> {
    let s: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    if let Ok(v) = s.parse::<f64>() {
        return Some(v);
    }
    let (sign, s) = match s.strip_prefix('-') {
        Some(rest) => (-1.0, rest),
        None => (1.0, s.as_str()),
    };
    let (num, den) = match s.split_once('/') {
        Some((n, d)) => (n, d.parse::<f64>().ok()?),
        None => (s, 1.0),
    };
    let k = match num.split_once('*') {
        Some((k, "pi")) => k.parse::<f64>().ok()?,
        None if num == "pi" => 1.0,
        _ => return None,
    };
    let v = sign * k * std::f64::consts::PI / den;
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{MotionKind, WalkArea};
    use motion::DEFAULT_WALK_LEG_S;
    use std::f64::consts::PI;

    #[test]
    fn mission_world_sections_are_read_and_the_rest_ignored() {
        let text = r#"
name = "x"
[ugv]
system_id = 3
connection = "udpin:0.0.0.0:14551"
start = { x_m = 1.0, y_m = 2.0, yaw_rad = "pi/2" }
[uav]
system_id = 4
start = { x_m = 5.0, y_m = 0.0, z_m = 0.0 }
[path]
x = "s"
[world]
platform = { height_m = 0.4, radius_m = 0.3, offset_forward_m = -0.1 }
obstacles = [{ x_m = 3.0, y_m = 1.0, radius_m = 0.2, r_avd_m = 0.9 },
  { x_m = 0.0, y_m = 4.0, radius_m = 0.2, appears_after_s = 30.0, disappears_after_s = 60.5 }]
"#;
        let mut sim = SimConfig::default();
        apply_world_text(text, "test", &mut sim).expect("lenient read");
        assert_eq!(sim.ugv.system_id, 3);
        assert_eq!(sim.uav.system_id, 4);
        assert!((sim.world.rover_start.yaw_rad - PI / 2.0).abs() < 1e-12);
        assert_eq!(sim.world.obstacles.len(), 2);
        assert_eq!(sim.world.obstacles[0].appears_s, 0.0);
        assert_eq!(sim.world.obstacles[0].disappears_s, None);
        assert_eq!(sim.world.obstacles[1].appears_s, 30.0);
        assert_eq!(sim.world.obstacles[1].disappears_s, Some(60.5));
        assert_eq!(sim.world.platform.height_m, 0.4);
        assert!(matches!(
            sim.world.copter_start,
            CopterStart::OnGround { .. }
        ));
        let err = apply_world_text(
            "[ugv]\nstart = { yaw_rad = \"psi1\" }",
            "t",
            &mut SimConfig::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("ugv.start.yaw_rad"), "{err}");
    }

    #[test]
    fn obstacle_motions_are_read_from_the_world() {
        let text = r#"
[[world.obstacles]]
x_m = 1.0
y_m = 2.0
radius_m = 0.3
motion = "line"
velocity_mps = [0.5, -0.5]
start_after_s = 3

[[world.obstacles]]
x_m = 0.0
y_m = 0.0
radius_m = 0.3
motion = "loop"
waypoints = [[4, 0], [4, 4]]
speed_mps = 1.2
start_jitter_s = 2

[[world.obstacles]]
x_m = 0.0
y_m = 0.0
radius_m = 0.3
motion = "walk"
speed_mps = 0.8
walk_area_m = [-5, -5, 5, 5]
walk_seed = 9

[[world.obstacles]]
x_m = 7.0
y_m = 0.0
radius_m = 0.3
"#;
        let mut sim = SimConfig::default();
        apply_world_text(text, "t", &mut sim).expect("valid");
        let o = &sim.world.obstacles;
        assert_eq!(
            o[0].motion.kind,
            MotionKind::Line {
                velocity_mps: Vector2::new(0.5, -0.5)
            }
        );
        assert_eq!(o[0].motion.start_after_s, 3.0);
        assert_eq!(
            o[1].motion.kind,
            MotionKind::Loop {
                waypoints_m: vec![Vector2::new(4.0, 0.0), Vector2::new(4.0, 4.0)],
                speed_mps: 1.2
            }
        );
        assert_eq!(o[1].motion.start_jitter_s, 2.0);
        assert_eq!(
            o[2].motion.kind,
            MotionKind::Walk {
                speed_mps: 0.8,
                leg_mean_s: DEFAULT_WALK_LEG_S,
                area: WalkArea {
                    min_m: Vector2::new(-5.0, -5.0),
                    max_m: Vector2::new(5.0, 5.0)
                }
            }
        );
        assert_eq!(o[2].motion.seed, Some(9));
        assert!(o[3].motion.is_static());
    }

    #[test]
    fn obstacle_motion_errors_name_the_key() {
        let refused = |keys: &str| {
            let text = format!("[[world.obstacles]]\nx_m = 0\ny_m = 0\nradius_m = 0.3\n{keys}");
            apply_world_text(&text, "t", &mut SimConfig::default())
                .unwrap_err()
                .to_string()
        };
        for (keys, key, words) in [
            (
                "motion = \"line\"\nvelocity_mps = [1, 0]\nwaypoints = [[1, 1]]",
                "world.obstacles[0].waypoints",
                "is a key of motion = \"loop\", not of motion = \"line\"",
            ),
            (
                "start_after_s = 3",
                "world.obstacles[0].start_after_s",
                "not of motion = \"static\"",
            ),
            ("motion = \"run\"", "world.obstacles[0].motion", "\"walk\""),
            (
                "motion = \"line\"",
                "world.obstacles[0].velocity_mps",
                "missing",
            ),
            (
                "motion = \"line\"\nvelocity_mps = [20, 0]",
                "world.obstacles[0].velocity_mps",
                "at most 10 m/s",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[1, 1]]",
                "world.obstacles[0].speed_mps",
                "missing",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[0, 0]]\nspeed_mps = 1",
                "world.obstacles[0].waypoints",
                "no length",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[1, 20000]]\nspeed_mps = 1",
                "world.obstacles[0].waypoints[0]",
                "-10000 to 10000 m",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 1\nwalk_area_m = [1, 1, 5, 5]",
                "world.obstacles[0].walk_area_m",
                "starts inside its area",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[1, 1]]\nspeed_mps = \"fast\"",
                "world.obstacles[0]",
                "`speed_mps`",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 1\nwalk_area_m = [-1, -1, 1]",
                "world.obstacles[0].walk_area_m",
                "x_min, y_min, x_max, y_max",
            ),
        ] {
            let e = refused(keys);
            assert!(e.contains(key) && e.contains(words), "{keys:?}: {e}");
        }
    }

    #[test]
    fn pi_forms() {
        assert_eq!(parse_pi_expr("pi"), Some(PI));
        assert_eq!(parse_pi_expr("-pi/2"), Some(-PI / 2.0));
        assert_eq!(parse_pi_expr("4*pi/9"), Some(4.0 * PI / 9.0));
        assert_eq!(parse_pi_expr("0.5"), Some(0.5));
        assert_eq!(parse_pi_expr("psi1 + pi"), None);
    }
}
