//! What the simulation is configured with ([`SimConfig`]): the world, each
//! vehicle's identity, EKF origin and GPS error ([`VehicleSetup`]), the
//! geodetic datum ([`Geodetic`]), the firmware stand-in's parameters and
//! what starts the mission clock ([`MissionClock`]).
//!
//! Units: metres, seconds, radians; latitudes and longitudes in degrees
//! (the only place degrees appear). Every field has a default that gives an
//! ArduPilot-like run; the defaults are named constants.

use std::str::FromStr;

use nalgebra::Vector3;

use super::error::physics_key_error;
use super::sensors::{CompanionReport, LandingTargetConfig, DEFAULT_COMPANION_HZ};
use super::ConfigError;
use crate::physics::{BatteryParams, GpsErrorModel, NoiseModel, WorldConfig};

/// ArduPilot SITL's default home (CMAC, Canberra): the geodetic datum of the
/// world frame unless configured.
pub const DEFAULT_DATUM: Geodetic = Geodetic {
    lat_deg: -35.363_261,
    lon_deg: 149.165_230,
    alt_m: 584.0,
};
/// Sim time without an EKF origin after start-up, s. ArduPilot SITL takes
/// about 40 s; short here so tests stay fast.
pub const DEFAULT_EKF_DELAY_S: f64 = 2.0;
/// ArduCopter / ArduRover GUID_TIMEOUT default, s.
pub const DEFAULT_GUIDED_TIMEOUT_S: f64 = 3.0;
/// ArduCopter DISARM_DELAY default, s: armed and landed this long → disarm.
pub const DEFAULT_DISARM_DELAY_S: f64 = 10.0;
/// Range of the rover's obstacle sensor, m.
pub const DEFAULT_SENSOR_RANGE_M: f64 = 5.0;
/// Physics step, s of sim time.
pub const PHYSICS_STEP_S: f64 = 0.01;
/// ArduPilot's default SYSID_MYGCS (MAV_GCS_SYSID from 4.7): the ground
/// station's system id.
pub const DEFAULT_GCS_SYSTEM_ID: u8 = 255;

/// ArduPilot's default FS_GCS_TIMEOUT, s: the ground station's HEARTBEAT
/// missing this long is a GCS failsafe.
pub const DEFAULT_FS_GCS_TIMEOUT_S: f64 = 5.0;

/// What the flying copter does on a GCS failsafe (ArduCopter FS_GCS_ENABLE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GcsFailsafeAction {
    /// FS_GCS_ENABLE = 1: RTL.
    #[default]
    Rtl,
    /// FS_GCS_ENABLE = 5: LAND.
    Land,
}

impl FromStr for GcsFailsafeAction {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rtl" => Ok(Self::Rtl),
            "land" => Ok(Self::Land),
            _ => Err(ConfigError::WorldKey {
                key: "fs_gcs_action".into(),
                message: format!("is {s:?}; write `rtl` or `land`"),
            }),
        }
    }
}

/// Which simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VehicleId {
    /// The rover (ArduRover stand-in).
    Ugv,
    /// The multicopter (ArduCopter stand-in).
    Uav,
}

impl FromStr for VehicleId {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ugv" | "rover" => Ok(Self::Ugv),
            "uav" | "copter" => Ok(Self::Uav),
            _ => Err(ConfigError::Vehicle {
                value: s.to_string(),
            }),
        }
    }
}

/// A geodetic position (WGS-84 degrees, altitude above mean sea level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

/// Mean equatorial radius used by the flat-earth conversion, m.
pub const EARTH_RADIUS_M: f64 = 6_378_137.0;

impl Geodetic {
    /// The point `enu_m` (east, north, up) away from `self`, flat earth:
    /// exact enough over the few hundred metres of a field test.
    pub fn offset(&self, enu_m: Vector3<f64>) -> Geodetic {
        let lat0_rad = self.lat_deg.to_radians();
        Geodetic {
            lat_deg: self.lat_deg + (enu_m.y / EARTH_RADIUS_M).to_degrees(),
            lon_deg: self.lon_deg + (enu_m.x / (EARTH_RADIUS_M * lat0_rad.cos())).to_degrees(),
            alt_m: self.alt_m + enu_m.z,
        }
    }

    /// East, north, up of `other` from `self` (inverse of [`Self::offset`]).
    pub fn enu_to(&self, other: &Geodetic) -> Vector3<f64> {
        let lat0_rad = self.lat_deg.to_radians();
        Vector3::new(
            (other.lon_deg - self.lon_deg).to_radians() * EARTH_RADIUS_M * lat0_rad.cos(),
            (other.lat_deg - self.lat_deg).to_radians() * EARTH_RADIUS_M,
            other.alt_m - self.alt_m,
        )
    }
}

/// One vehicle's identity and EKF origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleSetup {
    /// MAVLink system id (ArduPilot SYSID_THISMAV, default 1).
    pub system_id: u8,
    /// Where its local frame (LOCAL_POSITION_NED) starts. `None`: where the
    /// vehicle stands at start-up, as the EKF sets it on the first GPS fix.
    pub ekf_origin: Option<Geodetic>,
    /// A constant error of its reported position (world ENU, m), on the
    /// reports only (its position targets are not shifted by it): a
    /// reporting fault. For a GPS error that the vehicle's own position
    /// control also sees, as in the field, use `gps`.
    pub position_bias_m: [f64; 3],
    /// The error of its GPS-fed EKF position (bias, random walk, white
    /// noise; [`crate::physics::gps`]): on everything it reports as its
    /// position and on the position targets it is given. Default: none.
    pub gps: GpsErrorModel,
}

impl Default for VehicleSetup {
    fn default() -> Self {
        Self {
            system_id: 1,
            ekf_origin: None,
            position_bias_m: [0.0; 3],
            gps: GpsErrorModel::default(),
        }
    }
}

/// The simulation: world physics plus the firmware stand-in's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    pub world: WorldConfig,
    /// Geodetic position of the world frame's origin (ground level).
    pub datum: Geodetic,
    pub ugv: VehicleSetup,
    pub uav: VehicleSetup,
    /// Sim time before the EKF origin exists, s (≥ 0).
    pub ekf_delay_s: f64,
    /// GUID_TIMEOUT, s (> 0).
    pub guided_timeout_s: f64,
    /// DISARM_DELAY, s (≥ 0).
    pub disarm_delay_s: f64,
    /// Rover obstacle sensor range, m (> 0).
    pub sensor_range_m: f64,
    /// Measurement noise on reported positions and yaw.
    pub noise: NoiseModel,
    /// Seed of the measurement noise.
    pub noise_seed: u64,
    /// A failing pre-arm check of the copter ("Battery below minimum"): every
    /// arm is refused with STATUSTEXT `"PreArm: <text>"`, as ArduCopter does
    /// when a check fails. `None`: all checks pass.
    pub prearm_failure: Option<String>,
    /// After the EKF origin is set, the pre-arm checks keep failing this
    /// long with [`crate::vehicle::PREARM_SETTLING`] (a cold firmware says
    /// "Arm: Gyros inconsistent" for up to a minute), s (≥ 0).
    pub prearm_settle_s: f64,
    /// The rover's companion computer reports the obstacles in range this
    /// often (Hz, ≥ 0; 0: no companion).
    pub companion_hz: f64,
    /// What the companion sends: OBSTACLE_DISTANCE_3D or range sectors.
    pub companion_report: CompanionReport,
    /// Message ids both vehicles do not produce (an older or cut-down
    /// firmware): asking for them is DENIED.
    pub unsupported_messages: Vec<u32>,
    /// The ground station's system id (SYSID_MYGCS; MAV_GCS_SYSID in 4.7).
    pub gcs_system_id: u8,
    /// Handle only what comes from `gcs_system_id`, the vehicle's own system
    /// id (its companion) and radios (SYSID_ENFORCE = 1; MAV_OPTIONS bit 0
    /// in 4.7). ArduPilot's default is off: any system id is obeyed.
    pub enforce_gcs_system_id: bool,
    /// The UAV's landing-target camera ([`crate::vehicle::precland`]);
    /// `None` (the default): no camera, no LANDING_TARGET.
    pub landing_target: Option<LandingTargetConfig>,
    /// What starts the world's mission clock (obstacle windows and motions
    /// run in mission time).
    pub mission_clock: MissionClock,
    /// The UAV's flight battery ([`crate::physics::battery`]), reported in
    /// SYS_STATUS and BATTERY_STATUS. Default: an endless 12.6 V pack
    /// (`capacity_mah = None`) drawing 15 A at hover.
    pub uav_battery: BatteryParams,
    /// FS_GCS_TIMEOUT, s (> 0): once a HEARTBEAT from `gcs_system_id` has
    /// been heard, none for this long is a GCS failsafe (the rover HOLDs,
    /// the flying copter does `fs_gcs_action`). `None` (the default):
    /// FS_GCS_ENABLE = 0, no GCS failsafe. ArduPilot's default timeout is
    /// [`DEFAULT_FS_GCS_TIMEOUT_S`].
    pub fs_gcs_timeout_s: Option<f64>,
    /// What the flying copter does on a GCS failsafe.
    pub fs_gcs_action: GcsFailsafeAction,
}

/// What starts the world's mission clock ([`crate::physics::World::start_mission_clock`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MissionClock {
    /// The first HEARTBEAT that shows a vehicle armed after it armed
    /// (disarmed → armed; a copter that starts in the air is armed from the
    /// start and does not count): the standalone SITL, which does not know
    /// when a ground station's mission starts. tandem arms the UGV as the
    /// last start-up step and starts its mission when the UGV's HEARTBEAT
    /// shows it armed, so this clock runs ahead of tandem's mission time by
    /// the link's latency only.
    #[default]
    FirstArm,
    /// Whoever runs the SITL starts it (in-process tandem: the instant its
    /// supervisor's mission starts).
    External,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            world: WorldConfig::default(),
            datum: DEFAULT_DATUM,
            ugv: VehicleSetup::default(),
            uav: VehicleSetup::default(),
            ekf_delay_s: DEFAULT_EKF_DELAY_S,
            guided_timeout_s: DEFAULT_GUIDED_TIMEOUT_S,
            disarm_delay_s: DEFAULT_DISARM_DELAY_S,
            sensor_range_m: DEFAULT_SENSOR_RANGE_M,
            noise: NoiseModel::default(),
            noise_seed: 0,
            prearm_failure: None,
            prearm_settle_s: 0.0,
            companion_hz: DEFAULT_COMPANION_HZ,
            companion_report: CompanionReport::default(),
            unsupported_messages: Vec::new(),
            gcs_system_id: DEFAULT_GCS_SYSTEM_ID,
            enforce_gcs_system_id: false,
            landing_target: None,
            mission_clock: MissionClock::default(),
            uav_battery: BatteryParams::default(),
            fs_gcs_timeout_s: None,
            fs_gcs_action: GcsFailsafeAction::default(),
        }
    }
}

impl SimConfig {
    /// Checks the stand-in's own parameters (the world checks its own).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |key, value: f64, ok: bool, expected| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange {
                    key,
                    value,
                    expected,
                })
            }
        };
        check(
            "ekf_delay_s",
            self.ekf_delay_s,
            self.ekf_delay_s >= 0.0,
            "give 0 s or more",
        )?;
        check(
            "guided_timeout_s",
            self.guided_timeout_s,
            self.guided_timeout_s > 0.0,
            "give more than 0 s",
        )?;
        check(
            "disarm_delay_s",
            self.disarm_delay_s,
            self.disarm_delay_s >= 0.0,
            "give 0 s or more",
        )?;
        check(
            "sensor_range_m",
            self.sensor_range_m,
            self.sensor_range_m > 0.0,
            "give more than 0 m",
        )?;
        for (key, v) in [
            ("datum.lat_deg", self.datum.lat_deg),
            ("datum.lon_deg", self.datum.lon_deg),
            ("datum.alt_m", self.datum.alt_m),
        ] {
            check(key, v, true, "give a finite number")?;
        }
        check(
            "datum.lat_deg",
            self.datum.lat_deg,
            self.datum.lat_deg.abs() < 89.0,
            "give a latitude within ±89°",
        )?;
        if let Some(camera) = &self.landing_target {
            camera
                .check()
                .map_err(|(field, value, expected)| ConfigError::WorldKey {
                    key: format!("world.landing_target.{field}"),
                    message: format!("is {value}; {expected}"),
                })?;
        }
        if let Some(timeout_s) = self.fs_gcs_timeout_s {
            check(
                "fs_gcs_timeout_s",
                timeout_s,
                timeout_s > 0.0,
                "give more than 0 s",
            )?;
        }
        self.uav_battery
            .validate()
            .map_err(|e| physics_key_error("uav_battery", "battery.", &e))?;
        for (vehicle, setup) in [("ugv", &self.ugv), ("uav", &self.uav)] {
            setup
                .gps
                .validate()
                .map_err(|e| physics_key_error(&format!("world.gps.{vehicle}"), "gps.", &e))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_earth_offset_round_trips() {
        let enu = Vector3::new(11.0, -4.0, 2.5);
        let p = DEFAULT_DATUM.offset(enu);
        assert!((DEFAULT_DATUM.enu_to(&p) - enu).norm() < 1e-6);
        // 1e-5 degree of latitude is about 1.11 m.
        let north = DEFAULT_DATUM.offset(Vector3::new(0.0, 1.113_195, 0.0));
        assert!((north.lat_deg - DEFAULT_DATUM.lat_deg - 1e-5).abs() < 1e-9);
    }
}
