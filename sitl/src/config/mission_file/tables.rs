//! The `[world.*]` tables of a tandem mission that tandem-sitl reads
//! itself, each into the model it configures: `[world.uav]` → the copter's
//! [`CopterParams`] ([`uav_model`]), `[world.ugv]` → the rover's
//! [`RoverParams`] ([`ugv_model`]), `[world.gps]` → each vehicle's
//! [`GpsErrorModel`] ([`gps_models`]), `[world.landing_target]` → the UAV's
//! camera ([`landing_target_model`]).
//!
//! Unlike the rest of the lenient reader, an unknown key in these tables is
//! an error: it can only be a misspelt parameter. Every error names its key
//! (`world.gps.uav.sigma_m`); tandem's mission validation calls these same
//! functions, so both read a table alike.

use serde::Deserialize;

use crate::config::error::{key_error, physics_key_error};
use crate::config::{ConfigError, LandingTargetConfig};
use crate::physics::copter::TABLE_1_K;
use crate::physics::{
    ArduCopterParams, BatteryParams, CopterParams, GpsErrorModel, PhysicsError, RoverParams,
};

/// `[world.uav] dynamics`: the ArduCopter-like copter (default).
pub const DYNAMICS_ARDUCOPTER: &str = "arducopter";
/// `[world.uav] dynamics`: the thesis Bebop 2 model (2.8, Table 1).
pub const DYNAMICS_BEBOP: &str = "bebop";

/// `[world.uav]` keys that set [`CopterParams`] fields of either model.
const UAV_COMMON_KEYS: [&str; 6] = [
    "takeoff_climb_mps",
    "takeoff_spool_s",
    "land_descent_mps",
    "land_detect_s",
    "spool_down_s",
    "body_radius_m",
];

/// The copter's model from a mission's `[world.uav]` table:
/// - `dynamics = "arducopter" | "bebop"` (default `"arducopter"`);
/// - `model_k = [K1, .., K8]`, Bebop only (default thesis Table 1);
/// - any [`ArduCopterParams`] field by its name (ArduCopter only), and the
///   take-off / landing fields of [`CopterParams`] (`takeoff_climb_mps`,
///   `takeoff_spool_s`, `land_descent_mps`, `land_detect_s`,
///   `spool_down_s`, `body_radius_m`) for either.
///
/// Unlike the rest of the lenient reader, an unknown key here is an error:
/// it can only be a misspelt model parameter. Every error names its key.
pub fn uav_model(table: &toml::Table) -> Result<CopterParams, ConfigError> {
    let bad = |key: &str, message: String| ConfigError::UavModel {
        key: if key.is_empty() {
            "world.uav".to_string()
        } else {
            format!("world.uav.{key}")
        },
        message,
    };
    let dynamics = match table.get("dynamics") {
        None => DYNAMICS_ARDUCOPTER,
        Some(toml::Value::String(name)) if name == DYNAMICS_ARDUCOPTER => DYNAMICS_ARDUCOPTER,
        Some(toml::Value::String(name)) if name == DYNAMICS_BEBOP => DYNAMICS_BEBOP,
        Some(other) => {
            return Err(bad(
                "dynamics",
                format!("is {other}; write \"{DYNAMICS_ARDUCOPTER}\" or \"{DYNAMICS_BEBOP}\""),
            ))
        }
    };
    let mut params = if dynamics == DYNAMICS_BEBOP {
        let k = match table.get("model_k") {
            None => TABLE_1_K,
            Some(value) => {
                let numbers: Option<Vec<f64>> = value
                    .as_array()
                    .map(|items| items.iter().map(toml_number).collect())
                    .unwrap_or(None);
                match numbers.as_deref().map(<[f64; 8]>::try_from) {
                    Some(Ok(k)) => k,
                    _ => {
                        return Err(bad(
                            "model_k",
                            format!("is {value}; give 8 numbers K1..K8 (thesis Table 1)"),
                        ))
                    }
                }
            }
        };
        CopterParams::bebop(k)
    } else {
        if table.contains_key("model_k") {
            return Err(bad(
                "model_k",
                format!("applies to dynamics = \"{DYNAMICS_BEBOP}\" only; this copter is \"{DYNAMICS_ARDUCOPTER}\""),
            ));
        }
        let mut overrides = toml::Table::new();
        for (key, value) in table {
            if key == "dynamics" || UAV_COMMON_KEYS.contains(&key.as_str()) {
                continue;
            }
            // ArduCopterParams wants floats; TOML may have written `2`.
            let value = match value {
                toml::Value::Integer(i) => toml::Value::Float(*i as f64),
                other => other.clone(),
            };
            overrides.insert(key.clone(), value);
        }
        let arducopter = ArduCopterParams::deserialize(toml::Value::Table(overrides))
            .map_err(|e| bad("", e.to_string().trim().to_string()))?;
        CopterParams::arducopter(arducopter)
    };
    for (key, value) in table {
        let field = match key.as_str() {
            "takeoff_climb_mps" => &mut params.takeoff_climb_mps,
            "takeoff_spool_s" => &mut params.takeoff_spool_s,
            "land_descent_mps" => &mut params.land_descent_mps,
            "land_detect_s" => &mut params.land_detect_s,
            "spool_down_s" => &mut params.spool_down_s,
            "body_radius_m" => &mut params.body_radius_m,
            "dynamics" | "model_k" => continue,
            other if dynamics == DYNAMICS_BEBOP => {
                return Err(bad(
                    other,
                    format!(
                    "is not a parameter of dynamics = \"{DYNAMICS_BEBOP}\" (only model_k and {})",
                    UAV_COMMON_KEYS.join(", ")
                ),
                ))
            }
            _ => continue,
        };
        *field =
            toml_number(value).ok_or_else(|| bad(key, format!("is {value}; give a number")))?;
    }
    params.validate().map_err(|e| {
        let (name, value) = match &e {
            PhysicsError::NotFinite { name, value }
            | PhysicsError::NotPositive { name, value }
            | PhysicsError::Negative { name, value }
            | PhysicsError::TooLarge { name, value, .. } => (*name, *value),
            PhysicsError::Inconsistent { name, why } => return bad(name, why.to_string()),
        };
        let key = name
            .trim_start_matches("copter.arducopter.")
            .trim_start_matches("copter.")
            .replace("k[", "model_k[");
        let why = e.to_string();
        let why = why.split("; ").nth(1).unwrap_or(&why).to_string();
        bad(&key, format!("is {value}; {why}"))
    })?;
    Ok(params)
}

/// `[world.gps.*] preset` names.
pub const GPS_PRESETS: [&str; 3] = ["none", "rtk", "gps"];

/// The number at `prefix.key`, or an error naming it.
fn number_at(prefix: &str, key: &str, value: &toml::Value) -> Result<f64, ConfigError> {
    toml_number(value).ok_or_else(|| {
        key_error(
            format!("{prefix}.{key}"),
            format!("is {value}; give a number"),
        )
    })
}

/// Sets every key of `table` that names one of `fields` (a number) into
/// it; the `others` keys are the caller's and skipped; any other key is an
/// error that lists them all. One place for the `[world.*]` number tables.
fn set_numbers(
    prefix: &str,
    table: &toml::Table,
    others: &[&str],
    fields: &mut [(&str, &mut f64)],
) -> Result<(), ConfigError> {
    for (key, value) in table {
        if others.contains(&key.as_str()) {
            continue;
        }
        match fields.iter_mut().find(|(name, _)| *name == key.as_str()) {
            Some((_, field)) => **field = number_at(prefix, key, value)?,
            None => {
                let mut known = others.to_vec();
                known.extend(fields.iter().map(|(name, _)| *name));
                return Err(unknown_key(prefix, key, &known));
            }
        }
    }
    Ok(())
}

/// An unknown key of `prefix`, with the keys it has.
fn unknown_key(prefix: &str, key: &str, known: &[&str]) -> ConfigError {
    key_error(
        format!("{prefix}.{key}"),
        format!(
            "is not a key of [{prefix}]; the keys are {}",
            known.join(", ")
        ),
    )
}

/// Each vehicle's GPS error from a mission's `[world.gps]` table:
/// `[world.gps.ugv]` and `[world.gps.uav]`, each with `preset = "none" |
/// "rtk" | "gps"` (default "none") and any of the [`GpsErrorModel`] number
/// fields (`bias_east_m`, …, `sigma_m`, in m), which replace the preset's value (see [`crate::physics::gps`] for their
/// meaning). Returns (ugv, uav); a vehicle without a table has none.
/// Unknown keys, non-numbers, negative spreads, NaN and absurd sizes are
/// errors naming the key (`world.gps.uav.sigma_m`).
pub fn gps_models(table: &toml::Table) -> Result<(GpsErrorModel, GpsErrorModel), ConfigError> {
    let mut out = [GpsErrorModel::default(); 2];
    for (key, value) in table {
        let index = match key.as_str() {
            "ugv" => 0,
            "uav" => 1,
            other => return Err(unknown_key("world.gps", other, &["ugv", "uav"])),
        };
        let prefix = format!("world.gps.{key}");
        let Some(t) = value.as_table() else {
            return Err(key_error(
                prefix,
                format!("is {value}; write a table [world.gps.{key}]"),
            ));
        };
        out[index] = gps_model(&prefix, t)?;
    }
    Ok((out[0], out[1]))
}

fn gps_model(prefix: &str, t: &toml::Table) -> Result<GpsErrorModel, ConfigError> {
    let mut m = match t.get("preset") {
        None => GpsErrorModel::default(),
        Some(toml::Value::String(name)) => GpsErrorModel::preset(name).ok_or_else(|| {
            key_error(
                format!("{prefix}.preset"),
                format!(
                    "is {name:?}; write one of {}",
                    GPS_PRESETS.map(|p| format!("\"{p}\"")).join(", ")
                ),
            )
        })?,
        Some(other) => {
            return Err(key_error(
                format!("{prefix}.preset"),
                format!("is {other}; write one of {}", GPS_PRESETS.join(", ")),
            ))
        }
    };
    set_numbers(
        prefix,
        t,
        &["preset"],
        &mut [
            ("bias_east_m", &mut m.bias_east_m),
            ("bias_north_m", &mut m.bias_north_m),
            ("bias_up_m", &mut m.bias_up_m),
            ("walk_m_per_min", &mut m.walk_m_per_min),
            ("sigma_m", &mut m.sigma_m),
        ],
    )?;
    m.validate()
        .map_err(|e| physics_key_error(prefix, "gps.", &e))?;
    Ok(m)
}

/// The UAV's landing-target camera from a mission's
/// `[world.landing_target]`: present means on (`enabled = false` turns it
/// off again), every [`LandingTargetConfig`] number field optional with the
/// [`crate::vehicle::precland`] defaults. Errors name the key.
pub fn landing_target_model(
    table: &toml::Table,
) -> Result<Option<LandingTargetConfig>, ConfigError> {
    const PREFIX: &str = "world.landing_target";
    let mut c = LandingTargetConfig::default();
    let enabled = match table.get("enabled") {
        None => true,
        Some(value) => value.as_bool().ok_or_else(|| {
            key_error(
                format!("{PREFIX}.enabled"),
                format!("is {value}; write true or false"),
            )
        })?,
    };
    set_numbers(
        PREFIX,
        table,
        &["enabled"],
        &mut [
            ("fov_rad", &mut c.fov_rad),
            ("max_range_m", &mut c.max_range_m),
            ("min_range_m", &mut c.min_range_m),
            ("rate_hz", &mut c.rate_hz),
            ("angle_sigma_rad", &mut c.angle_sigma_rad),
            ("distance_sigma_m", &mut c.distance_sigma_m),
            ("dropout", &mut c.dropout),
            ("marker_size_m", &mut c.marker_size_m),
        ],
    )?;
    c.check().map_err(|(field, value, expected)| {
        key_error(
            format!("{PREFIX}.{field}"),
            format!("is {value}; {expected}"),
        )
    })?;
    Ok(enabled.then_some(c))
}

/// The simulated copter's battery from a mission's `[world.uav_battery]`:
/// `capacity_mah` (ArduPilot's BATT_CAPACITY; without it the pack never
/// runs down), `hover_current_a`, `idle_current_a`, `full_voltage_v`,
/// `empty_voltage_v` (defaults: [`BatteryParams::default`]).
pub fn battery_model(table: &toml::Table) -> Result<BatteryParams, ConfigError> {
    const PREFIX: &str = "world.uav_battery";
    let mut b = BatteryParams::default();
    let mut capacity_mah = f64::NAN;
    set_numbers(
        PREFIX,
        table,
        &[],
        &mut [
            ("capacity_mah", &mut capacity_mah),
            ("hover_current_a", &mut b.hover_current_a),
            ("idle_current_a", &mut b.idle_current_a),
            ("full_voltage_v", &mut b.full_voltage_v),
            ("empty_voltage_v", &mut b.empty_voltage_v),
        ],
    )?;
    if table.contains_key("capacity_mah") {
        b.capacity_mah = Some(capacity_mah);
    }
    b.validate()
        .map_err(|e| key_error(PREFIX.to_string(), e.to_string()))?;
    Ok(b)
}

/// `[world.ugv] profile` names.
pub const UGV_PROFILES: [&str; 2] = ["pioneer", "car"];

/// The simulated rover's dynamics from a mission's `[world.ugv]`:
/// `profile = "pioneer" | "car"` (default "pioneer", the thesis rover) and
/// any of the [`RoverParams`] dynamics fields replacing the profile's value. The geometry
/// (control point, body radius) is the profile's here; tandem takes it from
/// its `[ugv]` table. Errors name the key.
pub fn ugv_model(table: &toml::Table) -> Result<RoverParams, ConfigError> {
    const PREFIX: &str = "world.ugv";
    let mut p = match table.get("profile") {
        None => RoverParams::pioneer(),
        Some(toml::Value::String(name)) if name == "pioneer" => RoverParams::pioneer(),
        Some(toml::Value::String(name)) if name == "car" => RoverParams::car(),
        Some(other) => {
            return Err(key_error(
                format!("{PREFIX}.profile"),
                format!("is {other}; write \"pioneer\" or \"car\""),
            ))
        }
    };
    set_numbers(
        PREFIX,
        table,
        &["profile"],
        &mut [
            ("max_speed_mps", &mut p.max_speed_mps),
            ("max_turn_rate_radps", &mut p.max_turn_rate_radps),
            ("speed_tau_s", &mut p.speed_tau_s),
            ("turn_tau_s", &mut p.turn_tau_s),
            ("max_accel_mps2", &mut p.max_accel_mps2),
            ("max_decel_mps2", &mut p.max_decel_mps2),
            ("max_turn_accel_radps2", &mut p.max_turn_accel_radps2),
            ("min_turn_radius_m", &mut p.min_turn_radius_m),
        ],
    )?;
    for (name, value, max) in [
        ("max_speed_mps", p.max_speed_mps, 100.0),
        ("max_turn_rate_radps", p.max_turn_rate_radps, 100.0),
        ("speed_tau_s", p.speed_tau_s, 60.0),
        ("turn_tau_s", p.turn_tau_s, 60.0),
        ("max_accel_mps2", p.max_accel_mps2, 100.0),
        ("max_decel_mps2", p.max_decel_mps2, 100.0),
        ("max_turn_accel_radps2", p.max_turn_accel_radps2, 1000.0),
        ("min_turn_radius_m", p.min_turn_radius_m, 1000.0),
    ] {
        if value > max {
            return Err(key_error(
                format!("{PREFIX}.{name}"),
                format!("is {value}; it must be at most {max}"),
            ));
        }
    }
    p.validate()
        .map_err(|e| physics_key_error(PREFIX, "rover.", &e))?;
    Ok(p)
}

/// A TOML integer or float as f64.
pub(super) fn toml_number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{apply_world_text, SimConfig};

    #[test]
    fn world_uav_selects_the_copter_model() {
        use crate::physics::CopterDynamics;
        // No [world.uav]: the ArduCopter-like default.
        let mut sim = SimConfig::default();
        apply_world_text("[world]\nobstacles = []", "t", &mut sim).expect("valid");
        assert_eq!(sim.world.copter_params, CopterParams::default());
        // Bebop with its own K.
        let text = r#"
[world.uav]
dynamics = "bebop"
model_k = [1, 0.2, 0.8, 0.2, 4, 4, 9, 5]
land_detect_s = 0.7
"#;
        let mut sim = SimConfig::default();
        apply_world_text(text, "t", &mut sim).expect("valid");
        let p = sim.world.copter_params;
        assert_eq!(
            p.dynamics,
            CopterDynamics::Bebop {
                k: [1.0, 0.2, 0.8, 0.2, 4.0, 4.0, 9.0, 5.0]
            }
        );
        assert_eq!(p.land_detect_s, 0.7);
        assert_eq!(p.takeoff_spool_s, 0.0, "the Bebop stand-in's figures");
        // Bebop without K: thesis Table 1.
        let mut sim = SimConfig::default();
        apply_world_text("[world.uav]\ndynamics = \"bebop\"", "t", &mut sim).expect("valid");
        assert_eq!(sim.world.copter_params, CopterParams::bebop(TABLE_1_K));
        // ArduCopter with overrides by field name (an integer is a number).
        let text = "[world.uav]\ndynamics = \"arducopter\"\naccel_xy_max_mps2 = 1.5\njerk_z_max_mps3 = 3\ntakeoff_climb_mps = 1.0";
        let mut sim = SimConfig::default();
        apply_world_text(text, "t", &mut sim).expect("valid");
        let p = sim.world.copter_params;
        let CopterDynamics::ArduCopter(a) = p.dynamics else {
            panic!("arducopter: {p:?}");
        };
        assert_eq!(a.accel_xy_max_mps2, 1.5);
        assert_eq!(a.jerk_z_max_mps3, 3.0);
        assert_eq!(
            a.jerk_xy_max_mps3,
            ArduCopterParams::default().jerk_xy_max_mps3
        );
        assert_eq!(p.takeoff_climb_mps, 1.0);
    }

    #[test]
    fn world_uav_errors_name_the_key() {
        for (text, key, hint) in [
            ("dynamics = \"px4\"", "world.uav.dynamics", "\"bebop\""),
            ("dynamics = 3", "world.uav.dynamics", "arducopter"),
            (
                "dynamics = \"bebop\"\nmodel_k = [1, 2, 3]",
                "world.uav.model_k",
                "8 numbers",
            ),
            (
                "model_k = [1, 1, 1, 1, 1, 1, 1, 1]",
                "world.uav.model_k",
                "bebop",
            ),
            (
                "accel_xy_max_mps2 = -1.0",
                "world.uav.accel_xy_max_mps2",
                "greater than zero",
            ),
            ("acel_xy_max_mps2 = 1.0", "world.uav", "acel_xy_max_mps2"),
            (
                "dynamics = \"bebop\"\njerk_xy_max_mps3 = 2.0",
                "world.uav.jerk_xy_max_mps3",
                "bebop",
            ),
            (
                "dynamics = \"bebop\"\nmodel_k = [1, 1, 1, 1, 1, 0, 1, 1]",
                "world.uav.model_k[5] (K6)",
                "greater than zero",
            ),
            (
                "land_detect_s = \"long\"",
                "world.uav.land_detect_s",
                "number",
            ),
        ] {
            let err = apply_world_text(
                &format!("[world.uav]\n{text}"),
                "t",
                &mut SimConfig::default(),
            )
            .unwrap_err();
            let message = err.to_string();
            assert!(
                message.starts_with(&format!("`{key}`")),
                "{text}: {message}"
            );
            assert!(message.contains(hint), "{text}: {message}");
        }
    }

    #[test]
    fn world_gps_landing_target_and_ugv_tables_are_read() {
        // Absent: nothing changes.
        let mut sim = SimConfig::default();
        apply_world_text("[world]\nobstacles = []", "t", &mut sim).expect("valid");
        assert_eq!(sim.ugv.gps, GpsErrorModel::default());
        assert_eq!(sim.uav.gps, GpsErrorModel::default());
        assert_eq!(sim.landing_target, None);
        assert_eq!(sim.world.rover_params, RoverParams::default());
        let text = r#"
[world.gps.ugv]
preset = "rtk"
bias_east_m = 0.02
[world.gps.uav]
bias_east_m = 1.5
bias_up_m = 1
walk_m_per_min = 0.3
sigma_m = 0.1
[world.landing_target]
fov_rad = 1.0
dropout = 0.1
[world.ugv]
profile = "car"
max_speed_mps = 6
"#;
        let mut sim = SimConfig::default();
        apply_world_text(text, "t", &mut sim).expect("valid");
        let rtk = GpsErrorModel::preset("rtk").expect("rtk");
        assert_eq!(
            sim.ugv.gps,
            GpsErrorModel {
                bias_east_m: 0.02,
                ..rtk
            }
        );
        assert_eq!(
            sim.uav.gps,
            GpsErrorModel {
                bias_east_m: 1.5,
                bias_north_m: 0.0,
                bias_up_m: 1.0,
                walk_m_per_min: 0.3,
                sigma_m: 0.1,
            }
        );
        let camera = sim.landing_target.expect("on");
        assert_eq!((camera.fov_rad, camera.dropout), (1.0, 0.1));
        assert_eq!(
            sim.world.rover_params,
            RoverParams {
                max_speed_mps: 6.0,
                ..RoverParams::car()
            }
        );
        let mut sim = SimConfig::default();
        apply_world_text("[world.landing_target]\nenabled = false", "t", &mut sim).expect("valid");
        assert_eq!(sim.landing_target, None);
    }

    #[test]
    fn world_gps_landing_target_and_ugv_errors_name_the_key() {
        for (text, key, hint) in [
            (
                "[world.gps.uav]\nsigma_m = -0.1",
                "world.gps.uav.sigma_m",
                "negative",
            ),
            (
                "[world.gps.uav]\nbias_east_m = nan",
                "world.gps.uav.bias_east_m",
                "finite",
            ),
            (
                "[world.gps.ugv]\nbias_up_m = 1e308",
                "world.gps.ugv.bias_up_m",
                "below",
            ),
            (
                "[world.gps.ugv]\nwalk_m_per_min = \"slow\"",
                "world.gps.ugv.walk_m_per_min",
                "number",
            ),
            (
                "[world.gps.ugv]\npreset = \"dgps\"",
                "world.gps.ugv.preset",
                "rtk",
            ),
            (
                "[world.gps.ugv]\nsigma = 1",
                "world.gps.ugv.sigma",
                "sigma_m",
            ),
            ("[world.gps.boat]\nsigma_m = 1", "world.gps.boat", "uav"),
            (
                "[world.landing_target]\nfov_rad = 4",
                "world.landing_target.fov_rad",
                "pi",
            ),
            (
                "[world.landing_target]\ndropout = -1",
                "world.landing_target.dropout",
                "probability",
            ),
            (
                "[world.landing_target]\nrate_hz = inf",
                "world.landing_target.rate_hz",
                "Hz",
            ),
            (
                "[world.landing_target]\nfps = 5",
                "world.landing_target.fps",
                "rate_hz",
            ),
            (
                "[world.ugv]\nprofile = \"tank\"",
                "world.ugv.profile",
                "car",
            ),
            (
                "[world.ugv]\nmax_decel_mps2 = 0",
                "world.ugv.max_decel_mps2",
                "greater than zero",
            ),
            (
                "[world.ugv]\nmin_turn_radius_m = 1e308",
                "world.ugv.min_turn_radius_m",
                "at most",
            ),
            (
                "[world.ugv]\nmin_turn_radius_m = -2",
                "world.ugv.min_turn_radius_m",
                "negative",
            ),
        ] {
            let err = apply_world_text(text, "t", &mut SimConfig::default()).unwrap_err();
            let message = err.to_string();
            assert!(
                message.starts_with(&format!("`{key}`")),
                "{text}: {message}"
            );
            assert!(message.contains(hint), "{text}: {message}");
        }
    }
}
