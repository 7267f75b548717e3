//! Stage one: the mission file exactly as written. Every table refuses unknown
//! keys, every value keeps its byte span (so stage two can name the line), and
//! almost every key is optional here: defaults and "required" are decided in
//! `validate`, where the error can say which key and which line.

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use toml::Spanned;

pub(crate) type S<T> = Spanned<T>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMission {
    pub name: Option<S<String>>,
    pub description: Option<S<String>>,
    pub ugv: Option<S<RawUgv>>,
    pub uav: Option<S<RawUav>>,
    pub path: Option<S<RawPath>>,
    pub controller: Option<S<RawController>>,
    pub formations: Option<S<BTreeMap<String, S<RawFormation>>>>,
    pub phases: Option<S<Vec<S<RawPhase>>>>,
    pub avoidance: Option<S<RawAvoidance>>,
    pub world: Option<S<RawWorld>>,
    pub sim: Option<S<RawSim>>,
    pub failsafe: Option<S<RawFailsafe>>,
    pub perception: Option<S<RawPerception>>,
    pub signing: Option<S<RawSigning>>,
    pub relative: Option<S<RawRelative>>,
    pub gcs: Option<S<RawGcs>>,
}

/// `[gcs]`: the operator's ground stations, forwarded both vehicles' frames.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGcs {
    pub endpoints: Option<S<Vec<S<String>>>>,
}

/// `[[sim.operator]]`: what a simulated operator does, and when.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawOperatorAction {
    pub at_s: Option<S<f64>>,
    #[serde(rename = "do")]
    pub action: Option<S<String>>,
}

/// `[relative]`: the offset between the two vehicles' position sources.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRelative {
    pub estimate: Option<S<String>>,
    pub prior_sigma_m: Option<S<f64>>,
    pub walk_m_per_min: Option<S<f64>>,
    pub report_sigma_m: Option<S<f64>>,
    pub target_sigma_m: Option<S<f64>>,
    pub max_preflight_offset_m: Option<S<f64>>,
    pub safe_height_m: Option<S<f64>>,
    pub landing_sigma_m: Option<S<f64>>,
    pub target_lost_s: Option<S<f64>>,
    pub search_s: Option<S<f64>>,
    pub smoothing_s: Option<S<f64>>,
}

/// `[signing]`: where the MAVLink 2 signing key is (never the key itself).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSigning {
    pub key_file: Option<S<String>>,
    pub key_env: Option<S<String>>,
    pub require_signed: Option<S<bool>>,
}

/// `[perception]`: where obstacle reports come from.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPerception {
    pub connection: Option<S<String>>,
    pub system_id: Option<S<i64>>,
    pub obstacle_radius_m: Option<S<f64>>,
    pub required: Option<S<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPose {
    pub x_m: Option<S<f64>>,
    pub y_m: Option<S<f64>>,
    pub yaw_rad: Option<S<RawAngle>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawUgv {
    pub connection: Option<S<String>>,
    pub system_id: Option<S<i64>>,
    pub control_point_m: Option<S<f64>>,
    pub max_speed_mps: Option<S<f64>>,
    pub max_turn_rate_radps: Option<S<f64>>,
    pub body_radius_m: Option<S<f64>>,
    pub sensor_range_m: Option<S<f64>>,
    pub start: Option<S<RawPose>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPoint3 {
    pub x_m: Option<S<f64>>,
    pub y_m: Option<S<f64>>,
    pub z_m: Option<S<f64>>,
}

/// `start = "platform"` or `start = { x_m, y_m, z_m }`.
#[derive(Debug)]
pub(crate) enum RawUavStart {
    Named(String),
    At(RawPoint3),
}

impl<'de> Deserialize<'de> for RawUavStart {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct StartVisitor;
        impl<'de> Visitor<'de> for StartVisitor {
            type Value = RawUavStart;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("\"platform\" or a table { x_m, y_m, z_m }")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawUavStart, E> {
                Ok(RawUavStart::Named(v.to_string()))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawUavStart, A::Error> {
                RawPoint3::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(RawUavStart::At)
            }
        }
        deserializer.deserialize_any(StartVisitor)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawUav {
    pub connection: Option<S<String>>,
    pub system_id: Option<S<i64>>,
    pub model_k: Option<S<Vec<f64>>>,
    pub max_speed_mps: Option<S<f64>>,
    pub max_climb_mps: Option<S<f64>>,
    pub max_yaw_rate_radps: Option<S<f64>>,
    pub takeoff_altitude_m: Option<S<f64>>,
    pub land_descent_mps: Option<S<f64>>,
    pub start: Option<S<RawUavStart>>,
    pub command: Option<S<String>>,
    pub max_accel_mps2: Option<S<f64>>,
    pub trajectory_lead_s: Option<S<f64>>,
    pub lag_correction_per_s: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPath {
    pub x: Option<S<String>>,
    pub y: Option<S<String>>,
    pub s: Option<S<Vec<f64>>>,
    pub waypoints: Option<S<Vec<S<Vec<f64>>>>>,
    pub closed: Option<S<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawController {
    pub period_s: Option<S<f64>>,
    pub vmax_mps: Option<S<f64>>,
    pub speed_reduction: Option<S<bool>>,
    pub speed_reduction_threshold_radps: Option<S<f64>>,
    pub lc: Option<S<f64>>,
    pub corridor_m: Option<S<f64>>,
    pub l1: Option<S<RawGains>>,
    pub l2: Option<S<RawGains>>,
    pub l3: Option<S<f64>>,
    pub l4: Option<S<f64>>,
    pub ld: Option<S<RawGains>>,
    pub priority: Option<S<String>>,
    pub singularity: Option<S<String>>,
    pub singular_band_rad: Option<S<f64>>,
    pub cartesian_gains: Option<S<RawGains>>,
    pub cartesian_l2: Option<S<RawGains>>,
    pub landing_tolerance_m: Option<S<f64>>,
    pub landing_settle_s: Option<S<f64>>,
}

/// A gain written either as one number for every axis (`l2 = 1`, the thesis
/// writes L2 = I) or as one number per axis.
#[derive(Debug)]
pub(crate) enum RawGains {
    All(f64),
    Each(Vec<f64>),
}

impl<'de> Deserialize<'de> for RawGains {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct GainsVisitor;
        impl<'de> Visitor<'de> for GainsVisitor {
            type Value = RawGains;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a list of numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawGains, E> {
                Ok(RawGains::All(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawGains, E> {
                Ok(RawGains::All(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawGains, E> {
                Ok(RawGains::All(v as f64))
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, mut seq: A) -> Result<RawGains, A::Error> {
                let mut values = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    values.push(v);
                }
                Ok(RawGains::Each(values))
            }
        }
        deserializer.deserialize_any(GainsVisitor)
    }
}

/// An angle: a number in radians or an expression string (`"pi/2"`,
/// `"psi1 + pi"` where the context allows `psi1`).
#[derive(Debug, Clone)]
pub(crate) enum RawAngle {
    Radians(f64),
    Text(String),
}

impl<'de> Deserialize<'de> for RawAngle {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct AngleVisitor;
        impl<'de> Visitor<'de> for AngleVisitor {
            type Value = RawAngle;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number in radians or an expression string such as \"pi/2\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawAngle, E> {
                Ok(RawAngle::Radians(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawAngle, E> {
                Ok(RawAngle::Radians(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawAngle, E> {
                Ok(RawAngle::Radians(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawAngle, E> {
                Ok(RawAngle::Text(v.to_string()))
            }
        }
        deserializer.deserialize_any(AngleVisitor)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFormation {
    pub rho_m: Option<S<f64>>,
    pub alpha_rad: Option<S<RawAngle>>,
    pub beta_rad: Option<S<RawAngle>>,
}

/// One `[[phases]]` table. All kinds share one flat table so that each value
/// keeps its span (serde's tagged enums buffer values and lose spans); which
/// keys a kind accepts is checked in `validate`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPhase {
    pub kind: Option<S<String>>,
    pub ugv: Option<S<String>>,
    pub formation: Option<S<String>>,
    pub duration_s: Option<S<f64>>,
    pub distance_m: Option<S<f64>>,
    pub laps: Option<S<f64>>,
    pub until: Option<S<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawObstacle {
    pub x_m: Option<S<f64>>,
    pub y_m: Option<S<f64>>,
    pub radius_m: Option<S<f64>>,
    pub r_avd_m: Option<S<f64>>,
    pub appears_after_s: Option<S<f64>>,
    pub disappears_after_s: Option<S<f64>>,
    pub motion: Option<S<String>>,
    pub velocity_mps: Option<S<Vec<f64>>>,
    pub waypoints: Option<S<Vec<S<Vec<f64>>>>>,
    pub speed_mps: Option<S<f64>>,
    pub walk_leg_s: Option<S<f64>>,
    pub walk_area_m: Option<S<Vec<f64>>>,
    pub walk_seed: Option<S<i64>>,
    pub start_after_s: Option<S<f64>>,
    pub start_jitter_s: Option<S<f64>>,
    pub gives_way: Option<S<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAvoidance {
    pub enabled: Option<S<bool>>,
    pub r_det_m: Option<S<f64>>,
    pub r_avd_m: Option<S<f64>>,
    pub known_obstacles: Option<S<Vec<S<RawObstacle>>>>,
    pub moving: Option<S<String>>,
    pub moving_horizon_s: Option<S<f64>>,
    pub moving_margin_m: Option<S<f64>>,
    pub max_wait_s: Option<S<f64>>,
    pub cluster: Option<S<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPlatform {
    pub height_m: Option<S<f64>>,
    pub radius_m: Option<S<f64>>,
    pub offset_forward_m: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNoise {
    pub position_sigma_m: Option<S<f64>>,
    pub yaw_sigma_rad: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawWorld {
    pub obstacles: Option<S<Vec<S<RawObstacle>>>>,
    pub platform: Option<S<RawPlatform>>,
    pub noise: Option<S<RawNoise>>,
    /// `[world.uav]`: tandem-sitl's own keys, passed through (checked by it).
    pub uav: Option<S<toml::Table>>,
    /// `[world.ugv]`: the simulated rover's dynamics, tandem-sitl's keys.
    pub ugv: Option<S<toml::Table>>,
    /// `[world.gps.ugv]`, `[world.gps.uav]`: each simulated vehicle's GPS
    /// error, tandem-sitl's keys.
    pub gps: Option<S<toml::Table>>,
    /// `[world.landing_target]`: the simulated UAV's landing-target camera,
    /// tandem-sitl's keys.
    pub landing_target: Option<S<toml::Table>>,
    /// `[world.uav_battery]`: the simulated UAV's battery, tandem-sitl's keys.
    pub uav_battery: Option<S<toml::Table>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSim {
    pub seed: Option<S<i64>>,
    /// Moved to `failsafe.max_mission_s`: read only to say so.
    pub max_duration_s: Option<S<f64>>,
    pub latency_ms: Option<S<f64>>,
    pub loss: Option<S<f64>>,
    pub operator: Option<S<Vec<S<RawOperatorAction>>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFailsafe {
    pub telemetry_timeout_s: Option<S<f64>>,
    pub hold_then_land_s: Option<S<f64>>,
    pub on_interrupt: Option<S<String>>,
    pub perception_timeout_s: Option<S<f64>>,
    pub max_mission_s: Option<S<f64>>,
    pub uav_battery_return_pct: Option<S<f64>>,
    pub uav_battery_land_pct: Option<S<f64>>,
    pub uav_home_follows_ugv: Option<S<bool>>,
}
