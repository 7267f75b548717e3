//! What a SITL run starts from: the simulated world and vehicles
//! ([`SimConfig`]), the MAVLink link and its impairments ([`LinkConfig`]),
//! the sockets ([`SitlConfig`]), and a lenient reader for the `[world]`,
//! `[ugv]` and `[uav]` sections of a tandem mission file ([`load_world_file`]).
//!
//! Units: metres, seconds, radians; latitudes and longitudes in degrees
//! (the only place degrees appear). Every field has a default that gives an
//! ArduPilot-like run; the defaults are named constants.
//!
//! Known limitations: the mission-file reader takes numbers or the angle
//! forms `pi`, `pi/N`, `K*pi`, `K*pi/N` (optionally negative) and nothing
//! else; the mission loader of `tandem` remains the strict one.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::Path;
use std::str::FromStr;

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

use crate::physics::copter::TABLE_1_K;
use crate::physics::{
    ArduCopterParams, CopterParams, CopterStart, GpsErrorModel, Motion, MotionKind, NoiseModel,
    Obstacle, PhysicsError, Platform, RoverParams, RoverState, WalkArea, WorldConfig,
};
use crate::vehicle::precland::LandingTargetConfig;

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
/// Default UDP ports of the binary: one above MAVProxy's usual 14550 each.
pub const DEFAULT_UGV_PORT: u16 = 14551;
pub const DEFAULT_UAV_PORT: u16 = 14552;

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
    #[error("physics: {0}")]
    Physics(#[from] crate::physics::PhysicsError),
    #[error("cannot read the signing key file {path:?}: {source}; check the path (the file holds 64 hex digits or a passphrase)")]
    KeyRead {
        path: String,
        source: std::io::Error,
    },
    #[error("the signing key file {path:?} is empty; write the key in it: 64 hex digits, or the passphrase given to MAVProxy's `signing setup` or Mission Planner")]
    EmptyKey { path: String },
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
    /// arm is refused with STATUSTEXT "PreArm: <text>", as ArduCopter does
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
    pub companion_report: crate::vehicle::companion::CompanionReport,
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
    pub landing_target: Option<crate::vehicle::precland::LandingTargetConfig>,
    /// What starts the world's mission clock (obstacle windows and motions
    /// run in mission time).
    pub mission_clock: MissionClock,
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
            companion_hz: crate::vehicle::companion::DEFAULT_COMPANION_HZ,
            companion_report: crate::vehicle::companion::CompanionReport::default(),
            unsupported_messages: Vec::new(),
            gcs_system_id: DEFAULT_GCS_SYSTEM_ID,
            enforce_gcs_system_id: false,
            landing_target: None,
            mission_clock: MissionClock::default(),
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
        for (vehicle, setup) in [("ugv", &self.ugv), ("uav", &self.uav)] {
            setup
                .gps
                .validate()
                .map_err(|e| physics_key_error(&format!("world.gps.{vehicle}"), "gps.", &e))?;
        }
        Ok(())
    }
}

/// A window of sim time during which nothing reaches or leaves a vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkCut {
    pub vehicle: VehicleId,
    pub start_s: f64,
    pub duration_s: f64,
}

impl LinkCut {
    /// Whether the link is cut at sim time `t_s`.
    pub fn covers(&self, vehicle: VehicleId, t_s: f64) -> bool {
        vehicle == self.vehicle && t_s >= self.start_s && t_s < self.start_s + self.duration_s
    }
}

impl FromStr for LinkCut {
    type Err = ConfigError;
    /// `VEHICLE:START_S:DURATION_S`, e.g. `uav:10:2.5`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ConfigError::Cut {
            value: s.to_string(),
        };
        let mut parts = s.split(':');
        let (Some(v), Some(start), Some(duration), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(bad());
        };
        let vehicle = v.parse()?;
        let start_s: f64 = start.trim().parse().map_err(|_| bad())?;
        let duration_s: f64 = duration.trim().parse().map_err(|_| bad())?;
        if !(start_s.is_finite() && start_s >= 0.0 && duration_s.is_finite() && duration_s >= 0.0) {
            return Err(bad());
        }
        Ok(Self {
            vehicle,
            start_s,
            duration_s,
        })
    }
}

/// Link impairments, applied per datagram in both directions.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkConfig {
    /// Delay of datagrams towards the vehicles, ms of sim time (≥ 0).
    pub uplink_latency_ms: f64,
    /// Delay of datagrams from the vehicles, ms of sim time (≥ 0).
    pub downlink_latency_ms: f64,
    /// Fraction of datagrams dropped in each direction, [0, 1].
    pub loss: f64,
    /// Seed of the loss draws.
    pub seed: u64,
    pub cuts: Vec<LinkCut>,
}

impl LinkConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (key, v) in [
            ("uplink_latency_ms", self.uplink_latency_ms),
            ("downlink_latency_ms", self.downlink_latency_ms),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::OutOfRange {
                    key,
                    value: v,
                    expected: "give 0 ms or more",
                });
            }
        }
        if !(self.loss.is_finite() && (0.0..=1.0).contains(&self.loss)) {
            return Err(ConfigError::OutOfRange {
                key: "loss",
                value: self.loss,
                expected: "give a fraction between 0 and 1",
            });
        }
        Ok(())
    }
}

/// Everything [`crate::server::Sitl::start`] needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SitlConfig {
    pub sim: SimConfig,
    pub link: LinkConfig,
    /// Sim time per wall-clock time (> 0; 1 = real time).
    pub speedup: f64,
    /// Address the two sockets bind to.
    pub bind_ip: IpAddr,
    /// UDP ports; 0 lets the OS choose (the handle reports the bound ones).
    pub ugv_port: u16,
    pub uav_port: u16,
    /// Fixed destinations that get everything a vehicle sends, besides the
    /// last peer that spoke to it (like ArduPilot's `--serial0 udpclient:`).
    pub ugv_udpout: Option<SocketAddr>,
    pub uav_udpout: Option<SocketAddr>,
    /// The rover's companion computer on a link of its own: it sends to this
    /// address (as a companion's MAVLink router would) from its own socket.
    /// `None`: it talks on the rover's link.
    pub companion_udpout: Option<SocketAddr>,
    /// The MAVLink 2 signing key already on both vehicles (and the rover's
    /// companion): they check what they hear and sign what they send.
    /// `None`: unkeyed until a SETUP_SIGNING message keys a vehicle.
    pub signing_key: Option<crate::signing::SecretKey>,
}

impl Default for SitlConfig {
    fn default() -> Self {
        Self {
            sim: SimConfig::default(),
            link: LinkConfig::default(),
            speedup: 1.0,
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            ugv_port: 0,
            uav_port: 0,
            ugv_udpout: None,
            uav_udpout: None,
            companion_udpout: None,
            signing_key: None,
        }
    }
}

impl SitlConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.sim.validate()?;
        self.link.validate()?;
        if !(self.speedup.is_finite() && self.speedup > 0.0 && self.speedup <= 1000.0) {
            return Err(ConfigError::OutOfRange {
                key: "speedup",
                value: self.speedup,
                expected: "give a factor above 0 and at most 1000",
            });
        }
        Ok(())
    }
}

// ---- the mission file, read leniently -------------------------------------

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
    #[serde(default)]
    obstacles: Vec<FileObstacle>,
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
    /// `"static"` (default), `"line"`, `"loop"` or `"walk"`: see [`obstacle_motion`].
    motion: Option<String>,
    velocity_mps: Option<Vec<f64>>,
    waypoints: Option<Vec<Vec<f64>>>,
    speed_mps: Option<f64>,
    walk_leg_s: Option<f64>,
    walk_area_m: Option<Vec<f64>>,
    walk_seed: Option<u64>,
    start_after_s: Option<f64>,
    start_jitter_s: Option<f64>,
    gives_way: Option<bool>,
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
/// ([`obstacle_motion`]) are in mission time: the world's mission clock
/// starts with the first HEARTBEAT that shows a vehicle armed
/// ([`MissionClock::FirstArm`]) unless
/// whoever runs the SITL starts it ([`MissionClock::External`]).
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
            .map(|(i, o)| {
                Ok(Obstacle {
                    centre_m: Vector2::new(o.x_m, o.y_m),
                    radius_m: o.radius_m,
                    appears_s: o.appears_after_s.unwrap_or(0.0),
                    disappears_s: o.disappears_after_s,
                    motion: obstacle_motion(&format!("world.obstacles[{i}]"), o)?,
                })
            })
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

/// Fastest obstacle motion, m/s: a running person, a slow cart.
pub const MAX_OBSTACLE_SPEED_MPS: f64 = 10.0;
/// Farthest obstacle waypoint or walk border from the origin, m (a local
/// mission: as tandem's `MAX_EXTENT_M`).
pub const MAX_OBSTACLE_EXTENT_M: f64 = 10_000.0;
/// Latest motion start and largest start jitter, s (a day).
pub const MAX_OBSTACLE_TIME_S: f64 = 86_400.0;
/// Longest mean walk leg, s.
pub const MAX_WALK_LEG_S: f64 = 3_600.0;
/// Mean walk leg when `walk_leg_s` is not given, s: a person ambling.
pub const DEFAULT_WALK_LEG_S: f64 = 5.0;

/// The motion keys of an obstacle and the kinds that take them.
const MOTION_KEYS: [(&str, &[&str]); 9] = [
    ("velocity_mps", &["line"]),
    ("waypoints", &["loop"]),
    ("speed_mps", &["loop", "walk"]),
    ("walk_leg_s", &["walk"]),
    ("walk_area_m", &["walk"]),
    ("walk_seed", &["walk"]),
    ("start_after_s", &["line", "loop", "walk"]),
    ("start_jitter_s", &["line", "loop", "walk"]),
    ("gives_way", &["line", "loop", "walk"]),
];

/// An obstacle's motion from its keys (`prefix` = `world.obstacles[i]`):
/// - `motion = "static"` (default): it stands; no motion key allowed;
/// - `"line"`: `velocity_mps = [east, north]` (required) from (x_m, y_m);
/// - `"loop"`: `waypoints = [[x, y], ...]` (at least one) and `speed_mps`,
///   round start → waypoints → start;
/// - `"walk"`: `speed_mps`, `walk_area_m = [x_min, y_min, x_max, y_max]`
///   (holding the start), `walk_leg_s` (mean leg, default
///   [`DEFAULT_WALK_LEG_S`]) and `walk_seed` (default: from the run's seed);
/// - every moving kind: `start_after_s` (mission time it starts, default 0),
///   `start_jitter_s` (a seeded extra delay in [0, it], default 0) and
///   `gives_way` (it stops for the rover close ahead, then walks round it;
///   default false).
///
/// A key of another kind, a missing required key, a non-number and a value
/// beyond the limits above are errors naming the key.
fn obstacle_motion(prefix: &str, o: &FileObstacle) -> Result<Motion, ConfigError> {
    let kind = o.motion.as_deref().unwrap_or("static");
    let key = |k: &str| format!("{prefix}.{k}");
    let given: [(&str, bool); 9] = [
        ("velocity_mps", o.velocity_mps.is_some()),
        ("waypoints", o.waypoints.is_some()),
        ("speed_mps", o.speed_mps.is_some()),
        ("walk_leg_s", o.walk_leg_s.is_some()),
        ("walk_area_m", o.walk_area_m.is_some()),
        ("walk_seed", o.walk_seed.is_some()),
        ("start_after_s", o.start_after_s.is_some()),
        ("start_jitter_s", o.start_jitter_s.is_some()),
        ("gives_way", o.gives_way.is_some()),
    ];
    if !["static", "line", "loop", "walk"].contains(&kind) {
        return Err(key_error(
            key("motion"),
            format!("is {kind:?}; write \"static\", \"line\", \"loop\" or \"walk\""),
        ));
    }
    for ((name, is_given), (_, kinds)) in given.iter().zip(MOTION_KEYS.iter()) {
        if *is_given && !kinds.contains(&kind) {
            return Err(key_error(
                key(name),
                format!(
                    "is a key of motion = {}, not of motion = \"{kind}\": remove it or change the motion",
                    kinds
                        .iter()
                        .map(|k| format!("\"{k}\""))
                        .collect::<Vec<_>>()
                        .join(" or ")
                ),
            ));
        }
    }
    let within = |name: &str, x: f64, lo: f64, hi: f64, unit: &str| {
        if x.is_finite() && (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(key_error(
                key(name),
                format!("is {x}; give {lo} to {hi} {unit}"),
            ))
        }
    };
    let required = |name: &str, what: &str| {
        key_error(
            key(name),
            format!("is missing: motion = \"{kind}\" needs {what}"),
        )
    };
    let point = |name: &str, v: &[f64]| -> Result<Vector2<f64>, ConfigError> {
        match v {
            [x, y] => Ok(Vector2::new(
                within(name, *x, -MAX_OBSTACLE_EXTENT_M, MAX_OBSTACLE_EXTENT_M, "m")?,
                within(name, *y, -MAX_OBSTACLE_EXTENT_M, MAX_OBSTACLE_EXTENT_M, "m")?,
            )),
            _ => Err(key_error(key(name), format!("is {v:?}; write [x_m, y_m]"))),
        }
    };
    let speed = || -> Result<f64, ConfigError> {
        let v = o
            .speed_mps
            .ok_or_else(|| required("speed_mps", "speed_mps = <m/s>"))?;
        if v > 0.0 {
            within("speed_mps", v, 0.0, MAX_OBSTACLE_SPEED_MPS, "m/s")
        } else {
            Err(key_error(
                key("speed_mps"),
                format!("is {v}; give a speed above 0 m/s"),
            ))
        }
    };
    let motion_kind = match kind {
        "line" => {
            let v = o
                .velocity_mps
                .as_deref()
                .ok_or_else(|| required("velocity_mps", "velocity_mps = [east, north]"))?;
            let [ve, vn] = v else {
                return Err(key_error(
                    key("velocity_mps"),
                    format!("is {v:?}; write [east_mps, north_mps]"),
                ));
            };
            let velocity_mps = Vector2::new(*ve, *vn);
            within(
                "velocity_mps",
                velocity_mps.norm(),
                0.0,
                MAX_OBSTACLE_SPEED_MPS,
                "m/s (its speed)",
            )?;
            MotionKind::Line { velocity_mps }
        }
        "loop" => {
            let list = o
                .waypoints
                .as_ref()
                .ok_or_else(|| required("waypoints", "waypoints = [[x, y], ...]"))?;
            if list.is_empty() {
                return Err(key_error(
                    key("waypoints"),
                    "is empty; give at least one [x_m, y_m]".into(),
                ));
            }
            let waypoints_m = list
                .iter()
                .enumerate()
                .map(|(i, w)| point(&format!("waypoints[{i}]"), w))
                .collect::<Result<Vec<_>, _>>()?;
            MotionKind::Loop {
                waypoints_m,
                speed_mps: speed()?,
            }
        }
        "walk" => {
            let a = o.walk_area_m.as_deref().ok_or_else(|| {
                required("walk_area_m", "walk_area_m = [x_min, y_min, x_max, y_max]")
            })?;
            let [x0, y0, x1, y1] = a else {
                return Err(key_error(
                    key("walk_area_m"),
                    format!("is {a:?}; write [x_min, y_min, x_max, y_max]"),
                ));
            };
            let min_m = point("walk_area_m", &[*x0, *y0])?;
            let max_m = point("walk_area_m", &[*x1, *y1])?;
            let leg_mean_s = within(
                "walk_leg_s",
                o.walk_leg_s.unwrap_or(DEFAULT_WALK_LEG_S),
                crate::physics::motion::MIN_WALK_LEG_S,
                MAX_WALK_LEG_S,
                "s",
            )?;
            MotionKind::Walk {
                speed_mps: speed()?,
                leg_mean_s,
                area: WalkArea { min_m, max_m },
            }
        }
        _ => MotionKind::Static,
    };
    let motion = Motion {
        kind: motion_kind,
        start_after_s: within(
            "start_after_s",
            o.start_after_s.unwrap_or(0.0),
            0.0,
            MAX_OBSTACLE_TIME_S,
            "s",
        )?,
        start_jitter_s: within(
            "start_jitter_s",
            o.start_jitter_s.unwrap_or(0.0),
            0.0,
            MAX_OBSTACLE_TIME_S,
            "s",
        )?,
        seed: o.walk_seed,
        gives_way: o.gives_way.unwrap_or(false),
    };
    // The rest (area order, start inside the area, a loop of some length)
    // is the track's own check; name the obstacle's key.
    crate::physics::motion::Track::new(Vector2::new(o.x_m, o.y_m), &motion, 0, 0)
        .map_err(|e| physics_key_error(prefix, "obstacle.motion.", &e))?;
    Ok(motion)
}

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

fn key_error(key: String, message: String) -> ConfigError {
    ConfigError::WorldKey { key, message }
}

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

/// A physics parameter error as a key error: `prefix.field` where the
/// physics name is `strip` + field.
fn physics_key_error(prefix: &str, strip: &str, e: &PhysicsError) -> ConfigError {
    let (name, value) = match e {
        PhysicsError::NotFinite { name, value }
        | PhysicsError::NotPositive { name, value }
        | PhysicsError::Negative { name, value }
        | PhysicsError::TooLarge { name, value, .. } => (*name, *value),
        PhysicsError::Inconsistent { name, why } => {
            return ConfigError::WorldKey {
                key: format!("{prefix}.{}", name.trim_start_matches(strip)),
                message: why.to_string(),
            }
        }
    };
    let why = e.to_string();
    let why = why.split("; ").nth(1).unwrap_or(&why).to_string();
    ConfigError::WorldKey {
        key: format!("{prefix}.{}", name.trim_start_matches(strip)),
        message: format!("is {value}; {why}"),
    }
}

/// A TOML integer or float as f64.
fn toml_number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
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
    use std::f64::consts::PI;

    #[test]
    fn flat_earth_offset_round_trips() {
        let enu = Vector3::new(11.0, -4.0, 2.5);
        let p = DEFAULT_DATUM.offset(enu);
        assert!((DEFAULT_DATUM.enu_to(&p) - enu).norm() < 1e-6);
        // 1e-5 degree of latitude is about 1.11 m.
        let north = DEFAULT_DATUM.offset(Vector3::new(0.0, 1.113_195, 0.0));
        assert!((north.lat_deg - DEFAULT_DATUM.lat_deg - 1e-5).abs() < 1e-9);
    }

    #[test]
    fn cut_parses_and_refuses_by_example() {
        let cut: LinkCut = "uav:10:2.5".parse().expect("valid cut");
        assert_eq!(cut.vehicle, VehicleId::Uav);
        assert!(cut.covers(VehicleId::Uav, 11.0));
        assert!(!cut.covers(VehicleId::Ugv, 11.0));
        assert!(!cut.covers(VehicleId::Uav, 12.5));
        let err = "boat:1:2".parse::<LinkCut>().unwrap_err();
        assert!(err.to_string().contains("boat"), "{err}");
        assert!("uav:1".parse::<LinkCut>().is_err());
        assert!("uav:-1:2".parse::<LinkCut>().is_err());
    }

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
                "0 to 10 m/s",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[1, 1]]",
                "world.obstacles[0].speed_mps",
                "missing",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[0, 0]]\nspeed_mps = 1",
                "world.obstacles[0].waypoints_m",
                "loop length",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[1, 20000]]\nspeed_mps = 1",
                "world.obstacles[0].waypoints[0]",
                "-10000 to 10000 m",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 1\nwalk_area_m = [1, 1, 5, 5]",
                "world.obstacles[0].area",
                "starts inside its area",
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

    #[test]
    fn pi_forms() {
        assert_eq!(parse_pi_expr("pi"), Some(PI));
        assert_eq!(parse_pi_expr("-pi/2"), Some(-PI / 2.0));
        assert_eq!(parse_pi_expr("4*pi/9"), Some(4.0 * PI / 9.0));
        assert_eq!(parse_pi_expr("0.5"), Some(0.5));
        assert_eq!(parse_pi_expr("psi1 + pi"), None);
    }
}
