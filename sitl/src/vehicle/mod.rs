//! The sans-IO ArduPilot stand-in: decoded MAVLink in, MAVLink out, driving
//! the shared physics [`World`]. No sockets and no clocks: [`Sim::receive`]
//! takes a message, [`Sim::step`] advances sim time, [`Sim::drain`] returns
//! what each vehicle wants to send.
//!
//! # ArduPilot behaviours reproduced (ArduCopter / ArduRover 4.x)
//! - HEARTBEAT at 1 Hz always (MAV_AUTOPILOT_ARDUPILOTMEGA; base_mode has
//!   CUSTOM_MODE_ENABLED, SAFETY_ARMED when armed, GUIDED_ENABLED in GUIDED;
//!   custom_mode = mode number; system_status STANDBY / ACTIVE).
//! - No other telemetry until asked: MAV_CMD_SET_MESSAGE_INTERVAL (per
//!   message; −1 stops, 0 = default rate) and REQUEST_DATA_STREAM (groups
//!   POSITION, EXTRA1, EXTENDED_STATUS, ALL). EXTENDED_SYS_STATE and
//!   OBSTACLE_DISTANCE_3D only through SET_MESSAGE_INTERVAL.
//!   MAV_CMD_REQUEST_MESSAGE sends one message (GPS_GLOBAL_ORIGIN: FAILED
//!   until the origin exists).
//! - Start-up without EKF origin for `ekf_delay_s` of sim time: arming fails
//!   with STATUSTEXT "PreArm: Need Position Estimate", no LOCAL_POSITION_NED
//!   / GLOBAL_POSITION_INT / GPS_GLOBAL_ORIGIN, the rover ignores setpoints
//!   silently. When the origin is set: STATUSTEXT "EKF3 IMU0 origin set" and
//!   one GPS_GLOBAL_ORIGIN, as the firmware does.
//! - Refusals ack MAV_RESULT_FAILED, as ArduPilot's command handlers do
//!   (arming checks, NAV_TAKEOFF preconditions, unknown custom modes);
//!   commands not handled ack UNSUPPORTED. Every COMMAND_LONG / COMMAND_INT
//!   addressed to the vehicle (or broadcast) gets one COMMAND_ACK; SET_MODE
//!   is acked as MAV_CMD_DO_SET_MODE.
//! - Mode changes are accepted while disarmed whatever the position state
//!   (ArduPilot leaves that to the arming checks).
//! - GUID_TIMEOUT (`guided_timeout_s`, 3 s): the rover stops when its
//!   velocity setpoint is older than this; the copter's target loses its
//!   velocity and acceleration (a velocity target stops, a moving position
//!   target stops where it has got to, a position target stays) and a yaw
//!   rate stops.
//! - Copter: DISARM_DELAY (`disarm_delay_s`, 10 s) plus the physics'
//!   `spool_down_s` after ON_GROUND disarms it; LAND mode disarms
//!   `spool_down_s` after ON_GROUND; the land descent speed is the physics'
//!   `land_descent_mps` (LAND_SPEED). Details in [`copter`], [`rover`].
//! - LOCAL_POSITION_NED is relative to each vehicle's own EKF origin;
//!   GLOBAL_POSITION_INT is the world datum + world position, flat earth.
//! - All timers and time_boot_ms run in sim time.
//! - SYSID_ENFORCE (`enforce_gcs_system_id`): only the ground station's
//!   system id, the vehicle's own (its companion) and radios are handled;
//!   the rest is dropped unanswered (`GCS_MAVLINK::accept_packet`).
//! - GCS failsafe (FS_GCS, `SimConfig::fs_gcs_timeout_s`, off by default):
//!   only a HEARTBEAT from `gcs_system_id` counts as hearing the ground
//!   station (GCS_MAVLINK::handle_heartbeat calls sysid_mygcs_seen only
//!   when gcs().sysid_is_gcs(msg.sysid), MAV_GCS_SYSID; any component id,
//!   any MAV_TYPE), and nothing happens before it was heard once. After
//!   FS_GCS_TIMEOUT without one: the rover, after FS_TIMEOUT (1.5 s) more
//!   and unless in HOLD, says "GCS Failsafe" and HOLDs; the copter as
//!   [`copter`] says (RTL or LAND when flying in GUIDED / RTL / LAND,
//!   disarms when landed, only speaks when disarmed). Both say "GCS
//!   Failsafe Cleared" when heard again and keep the mode. Checked every
//!   physics step (the firmware checks at 3-10 Hz).
//! - The copter's flight battery ([`crate::physics::battery`], configured
//!   by `SimConfig::uav_battery`): SYS_STATUS voltage_battery (mV),
//!   current_battery (cA) and battery_remaining (%), and BATTERY_STATUS
//!   (id 0: current_consumed mAh, energy_consumed hJ, voltages[0] the pack,
//!   current_battery, battery_remaining = 100 × (1 − consumed / capacity),
//!   truncated) by SET_MESSAGE_INTERVAL and in REQUEST_DATA_STREAM's EXTRA3
//!   group, where ArduCopter streams it. The rover reports a full 12.6 V
//!   pack, current −1, as before.
//! - PARAM_REQUEST_READ by name for the GCS-failsafe parameters, answered
//!   with one PARAM_VALUE (the value as float32, integers as the float of
//!   the integer, ArduPilot's types) holding what the configuration implies:
//!   MAV_GCS_SYSID = `gcs_system_id`; MAV_OPTIONS = 1 with
//!   `enforce_gcs_system_id`, else 0; FS_GCS_ENABLE = 0 without
//!   `fs_gcs_timeout_s`, else 1 (the copter: 5 when `fs_gcs_action` is
//!   LAND); FS_GCS_TIMEOUT = `fs_gcs_timeout_s` or 5; the rover's FS_ACTION
//!   = 2 (HOLD). Any other name (SYSID_MYGCS and the other pre-4.7 names
//!   among them) gets no answer, as ArduPilot gives none.
//! - The companion computers beside the vehicles: [`companion`] (the
//!   perception source on the rover) and [`precland`] (the landing-target camera
//!   on the UAV, LANDING_TARGET unasked).
//!
//! # Not reproduced
//! Parameters beyond those few (PARAM_REQUEST_LIST, reads by index and
//! PARAM_SET go unanswered; the values cannot be changed), missions, RC input and the
//! manual modes' stick handling (STABILIZE / LOITER / BRAKE hold position
//! when flying), fences, the battery failsafe (BATT_FS_*), the rover's
//! battery, the SYS_STATUS battery sensor bit, MANUAL_CONTROL and
//! RC_CHANNELS_OVERRIDE as signs of the ground station (ArduCopter takes
//! them as such), MAV_GCS_SYSID_HI ranges, FS_OPTIONS other than the
//! default, the rover's RTL / SmartRTL failsafe actions, COMMAND_LONG
//! with a command id unknown to the dialect (the frame cannot be decoded,
//! so it is counted and not acked), the copter's acceleration-only target
//! (it stops instead). MAVLink signing is the link's: [`crate::signing`]
//! and the server.

// ArduPilot still speaks the messages and frames MAVLink marks superseded
// (SET_MODE, REQUEST_DATA_STREAM, MAV_FRAME_BODY_NED): the stand-in must too.
#![allow(deprecated)]

pub mod companion;
pub mod copter;
pub mod precland;
pub mod rover;

use std::collections::BTreeMap;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MavHeader, MessageData};
use nalgebra::{Vector2, Vector3};

use crate::config::{ConfigError, Geodetic, SimConfig, VehicleId};
use crate::physics::{wrap_angle_rad, GpsError, Noise, NoiseModel, StepEvents, World};

pub use copter::CopterVehicle;
pub use rover::RoverVehicle;

/// Our component id (MAV_COMP_ID_AUTOPILOT1).
pub const COMPONENT_ID: u8 = 1;
/// Rate of a stream asked for with interval 0 ("default rate"), Hz.
pub const DEFAULT_STREAM_HZ: f64 = 4.0;
/// Fastest stream served: one per physics step, s.
pub const MIN_STREAM_INTERVAL_S: f64 = 0.01;
/// Bytes of text in one STATUSTEXT.
pub const STATUSTEXT_CHUNK: usize = 50;
/// HEARTBEAT period, s.
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;

/// The HEARTBEAT of an onboard computer sharing a vehicle's system id (the
/// rover's obstacle companion, the UAV's landing camera): not an autopilot.
pub(crate) fn onboard_computer_heartbeat() -> apm::MavMessage {
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: apm::MavModeFlag::empty(),
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}
/// ArduPilot's "force" value for param2 of MAV_CMD_COMPONENT_ARM_DISARM
/// when disarming in flight.
pub const FORCE_DISARM_MAGIC: f32 = 21196.0;
/// ArduPilot's "force" value for param2 when arming (skips the prearm checks).
pub const FORCE_ARM_MAGIC: f32 = 2989.0;
/// Prearm failure text before the EKF has an origin (ArduCopter wording).
pub const PREARM_NO_POSITION: &str = "PreArm: Need Position Estimate";
/// Failing pre-arm checks are reported this often while disarmed (s).
pub const PREARM_REPORT_PERIOD_S: f64 = 30.0;
/// What a cold ArduPilot says while its pre-arm checks settle (measured:
/// ArduCopter and ArduRover 4.7 SITL, for up to a minute after the origin).
pub const PREARM_SETTLING: &str = "Arm: Gyros inconsistent";
/// MAV_SYS_STATUS_SENSOR bits a vehicle reports in SYS_STATUS.
const SYS_STATUS_SENSORS: apm::MavSysStatusSensor = apm::MavSysStatusSensor::from_bits_truncate(
    apm::MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO.bits()
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL.bits()
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS.bits()
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_AHRS.bits()
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK.bits(),
);

/// The GCS failsafe's words (Copter::announce_failsafe("GCS"), Rover's
/// "%s Failsafe"; in both 4.7 binaries).
pub const GCS_FAILSAFE: &str = "GCS Failsafe";
/// When the ground station is heard again.
pub const GCS_FAILSAFE_CLEARED: &str = "GCS Failsafe Cleared";

/// ArduRover's rejection of a mask without the acceleration-ignore bits.
pub const ROVER_ACC_IGNORE_TEXT: &str =
    "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask";

/// Counters of inputs the vehicles dropped on purpose.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VehicleCounters {
    /// Messages handled (addressed to this vehicle or broadcast).
    pub messages_handled: u64,
    /// Messages addressed to another system id.
    pub messages_for_others: u64,
    /// Setpoints with a NaN or infinite value in a used field.
    pub non_finite_setpoints: u64,
    /// Setpoints ignored for mode, frame, mask or missing EKF origin.
    pub setpoints_ignored: u64,
    /// COMMAND_ACKs sent.
    pub acks_sent: u64,
    /// Messages dropped because they did not come from the ground station's
    /// system id (`enforce_gcs_system_id`, ArduPilot's SYSID_ENFORCE).
    pub not_from_gcs: u64,
}

/// A command, from COMMAND_LONG or COMMAND_INT.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Command {
    pub command: apm::MavCmd,
    pub params: [f32; 7],
    /// COMMAND_INT's frame and x / y as sent (lat / lon × 1e7 for the
    /// global frames): params 5 / 6 hold them as `f32`, which loses up to
    /// half a metre of a latitude. `None` for COMMAND_LONG.
    pub int_location: Option<(apm::MavFrame, i32, i32)>,
}

/// An inbound message after what both vehicles handle the same way
/// (addressing, malformed mode and arming requests, REQUEST_DATA_STREAM):
/// what is left for the vehicle itself.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Inbound<'a> {
    /// SET_MODE, or MAV_CMD_DO_SET_MODE, with a custom mode number; the
    /// vehicle acks it as MAV_CMD_DO_SET_MODE.
    SetMode(u32),
    /// MAV_CMD_COMPONENT_ARM_DISARM param1 = 1; `force` is param2.
    Arm {
        force: f32,
    },
    /// MAV_CMD_COMPONENT_ARM_DISARM param1 = 0; `force` is param2.
    Disarm {
        force: f32,
    },
    /// Any other COMMAND_LONG / COMMAND_INT.
    Command(Command),
    Setpoint(&'a apm::SET_POSITION_TARGET_LOCAL_NED_DATA),
}

/// What a mode request did to [`Core::mode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ModeChange {
    /// Not one of the vehicle's modes (FAILED, with ArduPilot's STATUSTEXT).
    Unknown,
    /// Already in that mode: accepted, nothing to reset.
    Unchanged,
    /// Switched: the vehicle resets what its new mode starts from.
    Changed,
}

impl ModeChange {
    pub fn result(self) -> apm::MavResult {
        match self {
            ModeChange::Unknown => apm::MavResult::MAV_RESULT_FAILED,
            ModeChange::Unchanged | ModeChange::Changed => apm::MavResult::MAV_RESULT_ACCEPTED,
        }
    }
}

/// A stream of one message id.
#[derive(Debug, Clone, Copy)]
struct Stream {
    interval_s: f64,
    next_s: f64,
}

/// What every vehicle shares: identity, mode, EKF origin, streams, outbox.
#[derive(Debug, Clone)]
pub(crate) struct Core {
    pub system_id: u8,
    pub mav_type: apm::MavType,
    pub mode: u32,
    pub armed: bool,
    /// World ENU position of the local frame's origin, m.
    pub origin_enu_m: Vector3<f64>,
    pub origin_geo: Geodetic,
    pub datum: Geodetic,
    ekf_ready_at_s: f64,
    /// A failing pre-arm check (see `SimConfig::prearm_failure`).
    pub prearm_failure: Option<String>,
    /// The pre-arm checks pass from this sim time on (EKF origin + settling).
    prearm_ok_at_s: f64,
    /// While they fail, the words are repeated from this sim time on.
    next_prearm_report_s: f64,
    /// Messages this firmware does not produce.
    unsupported: Vec<u32>,
    /// Error of the reported position (world ENU, m): a reporting fault
    /// (configured bias, scripted glitches); not seen by position targets.
    pub position_bias_m: Vector3<f64>,
    /// The GPS error of the EKF position: on the reports and on how the
    /// vehicle's position controller reads a local position target.
    gps: GpsError,
    /// The noise seed the GPS error's seed comes from.
    gps_seed_base: u64,
    origin_announced: bool,
    pub guided_timeout_s: f64,
    streams: BTreeMap<u32, Stream>,
    next_heartbeat_s: f64,
    outbox: Vec<apm::MavMessage>,
    noise: Noise,
    statustext_id: u16,
    pub counters: VehicleCounters,
    /// A SETUP_SIGNING the vehicle accepted, for its link to apply.
    signing_setup: Option<SigningSetup>,
    /// What SYS_STATUS says of the battery.
    pub power: PowerReading,
    /// When the ground station's last HEARTBEAT came (sim time, s).
    pub gcs_heard_s: Option<f64>,
    /// FS_GCS_TIMEOUT; `None`: no GCS failsafe.
    fs_gcs_timeout_s: Option<f64>,
    /// The parameters PARAM_REQUEST_READ is answered for.
    pub params: Vec<Param>,
}

/// One onboard parameter the stand-in answers for, as ArduPilot declares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub param_type: apm::MavParamType,
    pub value: f32,
}

/// FS_GCS_TIMEOUT's default (ArduPilot's 5 s), for a stand-in without a
/// GCS failsafe.
const FS_GCS_TIMEOUT_DEFAULT_S: f32 = 5.0;

/// The GCS-failsafe parameters both vehicles have, with the values `config`
/// implies (ArduPilot 4.7 names and types: AP_Int16 MAV_GCS_SYSID and
/// MAV_OPTIONS, AP_Int8 FS_GCS_ENABLE, AP_Float FS_GCS_TIMEOUT).
fn gcs_params(config: &SimConfig) -> Vec<Param> {
    use apm::MavParamType as T;
    let p = |name, param_type, value| Param {
        name,
        param_type,
        value,
    };
    vec![
        p(
            "MAV_GCS_SYSID",
            T::MAV_PARAM_TYPE_INT16,
            f32::from(config.gcs_system_id),
        ),
        p(
            "MAV_OPTIONS",
            T::MAV_PARAM_TYPE_INT16,
            if config.enforce_gcs_system_id {
                1.0
            } else {
                0.0
            },
        ),
        p(
            "FS_GCS_ENABLE",
            T::MAV_PARAM_TYPE_INT8,
            if config.fs_gcs_timeout_s.is_some() {
                1.0
            } else {
                0.0
            },
        ),
        p(
            "FS_GCS_TIMEOUT",
            T::MAV_PARAM_TYPE_REAL32,
            config
                .fs_gcs_timeout_s
                .map_or(FS_GCS_TIMEOUT_DEFAULT_S, |t| t as f32),
        ),
    ]
}

/// The battery fields of SYS_STATUS, in MAVLink's units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PowerReading {
    /// voltage_battery, mV.
    pub voltage_mv: u16,
    /// current_battery, cA (−1: not measured).
    pub current_ca: i16,
    /// battery_remaining, % (−1: not known).
    pub remaining_pct: i8,
}

impl PowerReading {
    /// A vehicle without a battery model: a full 3S pack, current unknown.
    pub const UNMEASURED: Self = Self {
        voltage_mv: 12_600,
        current_ca: -1,
        remaining_pct: 100,
    };
}

/// A signing key and initial timestamp from an accepted SETUP_SIGNING.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SigningSetup {
    pub secret_key: [u8; 32],
    pub initial_timestamp: u64,
}

/// ArduPilot's answer to SETUP_SIGNING while armed (GCS_Signing.cpp; the
/// same words are in the ArduCopter and ArduRover 4.7 binaries).
pub const SETUP_SIGNING_ARMED: &str = "ERROR: Won't setup signing when armed";

/// A vehicle's true motion in the world ENU frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Kinematics {
    pub pos_m: Vector3<f64>,
    pub vel_mps: Vector3<f64>,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

/// ENU → NED for a vector: (e, n, u) → (n, e, −u).
pub(crate) fn enu_to_ned(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// NED → ENU for a vector.
pub(crate) fn ned_to_enu(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// ψ_ned = π/2 − ψ_enu (and back: the map is its own inverse).
pub(crate) fn yaw_flip(yaw_rad: f64) -> f64 {
    wrap_angle_rad(std::f64::consts::FRAC_PI_2 - yaw_rad)
}

/// A body-frame (forward, right, down) vector of a vehicle at ENU yaw
/// `yaw_rad`, in world ENU.
pub(crate) fn body_frd_to_enu(v: Vector3<f64>, yaw_rad: f64) -> Vector3<f64> {
    let (s, c) = yaw_rad.sin_cos();
    let forward = Vector2::new(c, s);
    let right = Vector2::new(s, -c);
    let xy = forward * v.x + right * v.y;
    Vector3::new(xy.x, xy.y, -v.z)
}

/// The seed of a vehicle's GPS error from its noise seed: a stream apart
/// from the white measurement noise's (SplitMix64 finaliser).
fn gps_seed(noise_seed: u64) -> u64 {
    let mut z = noise_seed ^ 0x4750_535F_4552_524F; // "GPS_ERRO"
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seconds → milliseconds since boot, saturating.
pub(crate) fn boot_ms(t_s: f64) -> u32 {
    (t_s * 1000.0).clamp(0.0, u32::MAX as f64) as u32
}

/// Frames the firmware accepts for SET_POSITION_TARGET_LOCAL_NED.
pub(crate) fn supported_local_frame(frame: apm::MavFrame) -> bool {
    matches!(
        frame,
        apm::MavFrame::MAV_FRAME_LOCAL_NED
            | apm::MavFrame::MAV_FRAME_LOCAL_OFFSET_NED
            | apm::MavFrame::MAV_FRAME_BODY_NED
            | apm::MavFrame::MAV_FRAME_BODY_OFFSET_NED
    )
}

/// Whether the used fields of a setpoint are all finite.
pub(crate) fn setpoint_is_finite(sp: &apm::SET_POSITION_TARGET_LOCAL_NED_DATA, mask: u16) -> bool {
    let groups: [(u16, [f32; 3]); 3] = [
        (0b111, [sp.x, sp.y, sp.z]),
        (0b111_000, [sp.vx, sp.vy, sp.vz]),
        (0b111_000_000, [sp.afx, sp.afy, sp.afz]),
    ];
    let vectors_ok = groups
        .iter()
        .all(|(bits, v)| mask & bits == *bits || v.iter().all(|x| x.is_finite()));
    let yaw_ok = mask & 1024 != 0 || sp.yaw.is_finite();
    let rate_ok = mask & 2048 != 0 || sp.yaw_rate.is_finite();
    vectors_ok && yaw_ok && rate_ok
}

impl Core {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        system_id: u8,
        mav_type: apm::MavType,
        mode: u32,
        start_enu_m: Vector3<f64>,
        config: &SimConfig,
        ekf_origin: Option<Geodetic>,
        noise_seed: u64,
        noise: NoiseModel,
        gps: crate::physics::GpsErrorModel,
    ) -> Result<Self, ConfigError> {
        let datum = config.datum;
        // Without a configured origin the EKF sets it where the vehicle
        // stands (on the ground) when it gets its first fix.
        let origin_geo = ekf_origin
            .unwrap_or_else(|| datum.offset(Vector3::new(start_enu_m.x, start_enu_m.y, 0.0)));
        Ok(Self {
            system_id,
            mav_type,
            mode,
            armed: false,
            origin_enu_m: datum.enu_to(&origin_geo),
            origin_geo,
            datum,
            ekf_ready_at_s: config.ekf_delay_s,
            prearm_failure: config.prearm_failure.clone(),
            prearm_ok_at_s: config.ekf_delay_s + config.prearm_settle_s,
            next_prearm_report_s: PREARM_REPORT_PERIOD_S,
            unsupported: config.unsupported_messages.clone(),
            position_bias_m: Vector3::zeros(),
            gps: GpsError::new(gps_seed(noise_seed), gps)?,
            gps_seed_base: noise_seed,
            origin_announced: false,
            guided_timeout_s: config.guided_timeout_s,
            streams: BTreeMap::new(),
            next_heartbeat_s: 0.0,
            outbox: Vec::new(),
            noise: Noise::new(noise_seed, noise)?,
            statustext_id: 0,
            counters: VehicleCounters::default(),
            signing_setup: None,
            power: PowerReading::UNMEASURED,
            gcs_heard_s: None,
            fs_gcs_timeout_s: config.fs_gcs_timeout_s,
            params: gcs_params(config),
        })
    }

    /// Sets a parameter the vehicle has (a vehicle's own value for it).
    pub fn set_param(&mut self, name: &str, value: f32) {
        if let Some(p) = self.params.iter_mut().find(|p| p.name == name) {
            p.value = value;
        }
    }

    /// PARAM_REQUEST_READ (GCS_MAVLINK::handle_param_request_read): by name
    /// (param_index −1) one PARAM_VALUE with the value as a float, an
    /// integer as the float of the integer; a name the vehicle does not have
    /// gets no answer, as ArduPilot gives none.
    fn answer_param_read(&mut self, r: &apm::PARAM_REQUEST_READ_DATA) {
        if r.param_index != -1 {
            // By index: not reproduced (the indices would not be ArduPilot's).
            return;
        }
        let bytes: &[u8] = &r.param_id[..];
        let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
        let name = &bytes[..end];
        let count = u16::try_from(self.params.len()).unwrap_or(u16::MAX);
        let Some((index, p)) = self
            .params
            .iter()
            .enumerate()
            .find(|(_, p)| p.name.as_bytes() == name)
        else {
            return;
        };
        let answer = apm::MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
            param_value: p.value,
            param_count: count,
            param_index: u16::try_from(index).unwrap_or(u16::MAX),
            param_id: p.name.into(),
            param_type: p.param_type,
        });
        self.push(answer);
    }

    /// A new GPS error model from `t_s` on (same seed stream, walk from 0).
    pub fn set_gps_error(
        &mut self,
        model: crate::physics::GpsErrorModel,
        t_s: f64,
    ) -> Result<(), ConfigError> {
        self.gps = GpsError::new(gps_seed(self.gps_seed_base), model)?.starting_at(t_s);
        Ok(())
    }

    /// The GPS error of the EKF position at `t_s` (world ENU, m): the same
    /// for every message and target within one GPS epoch.
    pub fn gps_error_m(&mut self, t_s: f64) -> Vector3<f64> {
        self.gps.at(t_s)
    }

    /// Where the vehicle believes it is (world ENU, m): the truth plus the
    /// GPS error and the reporting bias, before per-message noise.
    fn estimated_position_m(&mut self, true_m: Vector3<f64>, t_s: f64) -> Vector3<f64> {
        true_m + self.position_bias_m + self.gps_error_m(t_s)
    }

    /// FS_GCS (Copter::failsafe_gcs_check, Rover::gcs_failsafe_check):
    /// `None` while off or before the ground station was ever heard, else
    /// whether its HEARTBEAT has been missing longer than FS_GCS_TIMEOUT.
    pub fn gcs_link_lost(&self, t_s: f64) -> Option<bool> {
        let timeout_s = self.fs_gcs_timeout_s?;
        let heard_s = self.gcs_heard_s?;
        Some(t_s - heard_s > timeout_s)
    }

    pub fn ekf_ready(&self, t_s: f64) -> bool {
        t_s >= self.ekf_ready_at_s
    }

    /// Whether the pre-arm checks pass now (what SYS_STATUS's
    /// MAV_SYS_STATUS_PREARM_CHECK health bit says).
    pub fn prearm_ok(&self, t_s: f64) -> bool {
        t_s >= self.prearm_ok_at_s && self.prearm_failure.is_none()
    }

    pub fn push(&mut self, msg: apm::MavMessage) {
        self.outbox.push(msg);
    }

    pub fn drain(&mut self) -> Vec<apm::MavMessage> {
        std::mem::take(&mut self.outbox)
    }

    /// STATUSTEXT; texts over 50 bytes go in chunks sharing a non-zero
    /// `id` with rising `chunk_seq`, as ArduPilot sends them over MAVLink 2.
    pub fn statustext(&mut self, severity: apm::MavSeverity, text: &str) {
        let bytes = text.as_bytes();
        if bytes.len() <= STATUSTEXT_CHUNK {
            self.push(apm::MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
                severity,
                text: text.into(),
                id: 0,
                chunk_seq: 0,
            }));
            return;
        }
        self.statustext_id = self.statustext_id.wrapping_add(1).max(1);
        for (seq, chunk) in bytes.chunks(STATUSTEXT_CHUNK).enumerate() {
            let mut buf = [0u8; STATUSTEXT_CHUNK];
            buf[..chunk.len()].copy_from_slice(chunk);
            self.push(apm::MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
                severity,
                text: buf.into(),
                id: self.statustext_id,
                chunk_seq: seq.min(u8::MAX as usize) as u8,
            }));
        }
    }

    pub fn ack(&mut self, from: &MavHeader, command: apm::MavCmd, result: apm::MavResult) {
        self.counters.acks_sent += 1;
        self.push(apm::MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
            command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: u8::try_from(from.system_id).unwrap_or(0),
            target_component: from.component_id,
        }));
    }

    /// Whether a message with this target system is for us (0 = broadcast).
    pub fn addressed(&mut self, target_system: u8) -> bool {
        let ours = target_system == 0 || target_system == self.system_id;
        if ours {
            self.counters.messages_handled += 1;
        } else {
            self.counters.messages_for_others += 1;
        }
        ours
    }

    pub fn heartbeat(&self, guided_mode: u32) -> apm::MavMessage {
        let mut base_mode = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            base_mode |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        if self.mode == guided_mode {
            base_mode |= apm::MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: self.mode,
            mavtype: self.mav_type,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode,
            system_status: if self.armed {
                apm::MavState::MAV_STATE_ACTIVE
            } else {
                apm::MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }

    /// Sets the rate of `msg_id`; `interval_s` ≤ 0 after the MAVLink
    /// conventions is handled by the caller.
    fn set_stream(&mut self, msg_id: u32, interval_s: Option<f64>, t_s: f64) {
        match interval_s {
            None => {
                self.streams.remove(&msg_id);
            }
            Some(interval_s) => {
                let interval_s = interval_s.max(MIN_STREAM_INTERVAL_S);
                self.streams.insert(
                    msg_id,
                    Stream {
                        interval_s,
                        next_s: t_s,
                    },
                );
            }
        }
    }

    /// Message ids whose stream is due at `t_s`.
    pub fn due_streams(&mut self, t_s: f64) -> Vec<u32> {
        let mut due = Vec::new();
        for (id, s) in self.streams.iter_mut() {
            if t_s + 1e-9 >= s.next_s {
                due.push(*id);
                // Keep the phase, but never queue a burst after a stall.
                s.next_s = (s.next_s + s.interval_s).max(t_s);
            }
        }
        due
    }

    pub fn heartbeat_due(&mut self, t_s: f64) -> bool {
        if t_s + 1e-9 >= self.next_heartbeat_s {
            self.next_heartbeat_s = (self.next_heartbeat_s + HEARTBEAT_PERIOD_S).max(t_s);
            true
        } else {
            false
        }
    }

    /// Sorts an inbound message: drops it when it is for another system,
    /// acks malformed mode and arming requests itself (as the firmware does:
    /// SET_MODE without CUSTOM_MODE_ENABLED or a bad DO_SET_MODE → FAILED,
    /// an ARM_DISARM param1 other than 0 / 1 → DENIED), serves
    /// REQUEST_DATA_STREAM (`extra_streams`: a vehicle's own messages, each
    /// with its group; they join the ALL group too) and PARAM_REQUEST_READ,
    /// and returns the rest for the vehicle.
    pub fn route<'a>(
        &mut self,
        from: &MavHeader,
        msg: &'a apm::MavMessage,
        t_s: f64,
        extra_streams: &[(apm::MavDataStream, u32)],
    ) -> Option<Inbound<'a>> {
        use apm::MavCmd::*;
        use apm::MavResult::*;
        if let Some((target, cmd)) = as_command(msg) {
            if !self.addressed(target) {
                return None;
            }
            let p = cmd.params;
            return match cmd.command {
                MAV_CMD_DO_SET_MODE => {
                    if p[0].is_finite() && (p[0] as u32) & 1 != 0 && p[1].is_finite() && p[1] >= 0.0
                    {
                        Some(Inbound::SetMode(p[1] as u32))
                    } else {
                        self.ack(from, cmd.command, MAV_RESULT_FAILED);
                        None
                    }
                }
                MAV_CMD_COMPONENT_ARM_DISARM => {
                    if p[0] == 1.0 {
                        Some(Inbound::Arm { force: p[1] })
                    } else if p[0] == 0.0 {
                        Some(Inbound::Disarm { force: p[1] })
                    } else {
                        self.ack(from, cmd.command, MAV_RESULT_DENIED);
                        None
                    }
                }
                _ => Some(Inbound::Command(cmd)),
            };
        }
        match msg {
            apm::MavMessage::SET_MODE(m) => {
                if !self.addressed(m.target_system) {
                    return None;
                }
                if m.base_mode
                    .contains(apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
                {
                    Some(Inbound::SetMode(m.custom_mode))
                } else {
                    self.ack(from, MAV_CMD_DO_SET_MODE, MAV_RESULT_FAILED);
                    None
                }
            }
            apm::MavMessage::REQUEST_DATA_STREAM(d) => {
                if self.addressed(d.target_system) {
                    self.request_data_stream(d, t_s, extra_streams);
                }
                None
            }
            apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => self
                .addressed(sp.target_system)
                .then_some(Inbound::Setpoint(sp)),
            apm::MavMessage::PARAM_REQUEST_READ(r) => {
                if self.addressed(r.target_system)
                    && (r.target_component == 0 || r.target_component == COMPONENT_ID)
                {
                    self.answer_param_read(r);
                }
                None
            }
            _ => None,
        }
    }

    /// Switches to `mode` if it is one of `known_modes`; an unknown number
    /// gets ArduPilot's "Mode change failed" STATUSTEXT.
    pub fn set_mode(&mut self, mode: u32, known_modes: &[u32]) -> ModeChange {
        if !known_modes.contains(&mode) {
            self.statustext(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                "Mode change failed: unknown mode",
            );
            return ModeChange::Unknown;
        }
        if mode == self.mode {
            return ModeChange::Unchanged;
        }
        self.mode = mode;
        ModeChange::Changed
    }

    /// The arming answer both vehicles give before their own checks:
    /// ACCEPTED when already armed, FAILED ("PreArm: Need Position
    /// Estimate") without an EKF origin unless `force` is ArduPilot's
    /// force-arm value; `None` when the vehicle's own checks decide.
    pub fn arm_precheck(&mut self, force: f32, t_s: f64) -> Option<apm::MavResult> {
        if self.armed {
            return Some(apm::MavResult::MAV_RESULT_ACCEPTED);
        }
        if !self.ekf_ready(t_s) && force != FORCE_ARM_MAGIC {
            self.statustext(apm::MavSeverity::MAV_SEVERITY_CRITICAL, PREARM_NO_POSITION);
            return Some(apm::MavResult::MAV_RESULT_FAILED);
        }
        if t_s < self.prearm_ok_at_s && force != FORCE_ARM_MAGIC {
            self.statustext(apm::MavSeverity::MAV_SEVERITY_CRITICAL, PREARM_SETTLING);
            return Some(apm::MavResult::MAV_RESULT_FAILED);
        }
        None
    }

    /// The heartbeat when due, and the origin announcement once: what each
    /// vehicle queues every step before its telemetry.
    pub fn emit_heartbeat_and_origin(&mut self, t_s: f64, guided_mode: u32) {
        if self.heartbeat_due(t_s) {
            let hb = self.heartbeat(guided_mode);
            self.push(hb);
        }
        self.announce_origin(t_s);
        self.report_prearm(t_s);
    }

    /// While disarmed with failing pre-arm checks, says why every
    /// [`PREARM_REPORT_PERIOD_S`] (ArduPilot's AP_Arming does every 30 s).
    fn report_prearm(&mut self, t_s: f64) {
        if self.armed || self.prearm_ok(t_s) || t_s < self.next_prearm_report_s {
            return;
        }
        self.next_prearm_report_s = t_s + PREARM_REPORT_PERIOD_S;
        let words = if !self.ekf_ready(t_s) {
            PREARM_NO_POSITION.to_string()
        } else if let Some(check) = &self.prearm_failure {
            format!("PreArm: {check}")
        } else {
            PREARM_SETTLING.to_string()
        };
        self.statustext(apm::MavSeverity::MAV_SEVERITY_CRITICAL, &words);
    }

    /// Announces the origin once it exists (STATUSTEXT + GPS_GLOBAL_ORIGIN).
    pub fn announce_origin(&mut self, t_s: f64) {
        if !self.origin_announced && self.ekf_ready(t_s) {
            self.origin_announced = true;
            self.statustext(apm::MavSeverity::MAV_SEVERITY_INFO, "EKF3 IMU0 origin set");
            if let Some(m) = self.gps_global_origin(t_s) {
                self.push(m);
            }
        }
    }

    pub fn gps_global_origin(&self, t_s: f64) -> Option<apm::MavMessage> {
        self.ekf_ready(t_s).then(|| {
            apm::MavMessage::GPS_GLOBAL_ORIGIN(apm::GPS_GLOBAL_ORIGIN_DATA {
                latitude: (self.origin_geo.lat_deg * 1e7).round() as i32,
                longitude: (self.origin_geo.lon_deg * 1e7).round() as i32,
                altitude: (self.origin_geo.alt_m * 1000.0).round() as i32,
                time_usec: (t_s.max(0.0) * 1e6) as u64,
            })
        })
    }

    /// The standard telemetry messages; `None` when the message cannot be
    /// produced now (no EKF origin) or is not one of these.
    pub fn telemetry(
        &mut self,
        msg_id: u32,
        t_s: f64,
        kin: &Kinematics,
        landed_state: apm::MavLandedState,
    ) -> Option<apm::MavMessage> {
        let time_boot_ms = boot_ms(t_s);
        let ready = self.ekf_ready(t_s);
        match msg_id {
            apm::LOCAL_POSITION_NED_DATA::ID if ready => {
                let estimate_m = self.estimated_position_m(kin.pos_m, t_s);
                let pos = enu_to_ned(self.noise.measure_position(estimate_m) - self.origin_enu_m);
                let vel = enu_to_ned(kin.vel_mps);
                Some(apm::MavMessage::LOCAL_POSITION_NED(
                    apm::LOCAL_POSITION_NED_DATA {
                        time_boot_ms,
                        x: pos.x as f32,
                        y: pos.y as f32,
                        z: pos.z as f32,
                        vx: vel.x as f32,
                        vy: vel.y as f32,
                        vz: vel.z as f32,
                    },
                ))
            }
            apm::GLOBAL_POSITION_INT_DATA::ID if ready => {
                let estimate_m = self.estimated_position_m(kin.pos_m, t_s);
                let pos_m = self.noise.measure_position(estimate_m);
                let geo = self.datum.offset(pos_m);
                let vel = enu_to_ned(kin.vel_mps) * 100.0;
                let hdg_deg = yaw_flip(kin.yaw_rad).to_degrees().rem_euclid(360.0);
                let cm = |v: f64| v.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16;
                Some(apm::MavMessage::GLOBAL_POSITION_INT(
                    apm::GLOBAL_POSITION_INT_DATA {
                        time_boot_ms,
                        lat: (geo.lat_deg * 1e7).round() as i32,
                        lon: (geo.lon_deg * 1e7).round() as i32,
                        alt: (geo.alt_m * 1000.0).round() as i32,
                        // Above home; home is the EKF origin here.
                        relative_alt: ((geo.alt_m - self.origin_geo.alt_m) * 1000.0).round() as i32,
                        vx: cm(vel.x),
                        vy: cm(vel.y),
                        vz: cm(vel.z),
                        hdg: ((hdg_deg * 100.0).round() as u16) % 36000,
                    },
                ))
            }
            apm::ATTITUDE_DATA::ID => {
                let yaw = yaw_flip(self.noise.measure_yaw(kin.yaw_rad));
                Some(apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                    time_boot_ms,
                    roll: 0.0,
                    pitch: 0.0,
                    yaw: yaw as f32,
                    rollspeed: 0.0,
                    pitchspeed: 0.0,
                    yawspeed: (-kin.yaw_rate_radps) as f32,
                }))
            }
            apm::EXTENDED_SYS_STATE_DATA::ID => Some(apm::MavMessage::EXTENDED_SYS_STATE(
                apm::EXTENDED_SYS_STATE_DATA {
                    vtol_state: apm::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                    landed_state,
                },
            )),
            apm::GPS_GLOBAL_ORIGIN_DATA::ID => self.gps_global_origin(t_s),
            apm::SYS_STATUS_DATA::ID => {
                // Healthy sensors; the pre-arm bit set only while arming would pass.
                let mut health = SYS_STATUS_SENSORS;
                health.set(
                    apm::MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK,
                    self.prearm_ok(t_s),
                );
                Some(apm::MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
                    onboard_control_sensors_present: SYS_STATUS_SENSORS,
                    onboard_control_sensors_enabled: SYS_STATUS_SENSORS,
                    onboard_control_sensors_health: health,
                    voltage_battery: self.power.voltage_mv,
                    current_battery: self.power.current_ca,
                    battery_remaining: self.power.remaining_pct,
                    ..Default::default()
                }))
            }
            apm::EKF_STATUS_REPORT_DATA::ID => {
                use apm::EkfStatusFlags as F;
                let flags = if ready {
                    F::EKF_ATTITUDE
                        | F::EKF_VELOCITY_HORIZ
                        | F::EKF_VELOCITY_VERT
                        | F::EKF_POS_HORIZ_REL
                        | F::EKF_POS_HORIZ_ABS
                        | F::EKF_POS_VERT_ABS
                        | F::EKF_PRED_POS_HORIZ_REL
                        | F::EKF_PRED_POS_HORIZ_ABS
                } else {
                    // Attitude only, no GPS yet: constant-position mode.
                    F::EKF_ATTITUDE | F::EKF_CONST_POS_MODE
                };
                Some(apm::MavMessage::EKF_STATUS_REPORT(
                    apm::EKF_STATUS_REPORT_DATA {
                        velocity_variance: 0.05,
                        pos_horiz_variance: 0.02,
                        pos_vert_variance: 0.02,
                        compass_variance: 0.01,
                        terrain_alt_variance: 0.0,
                        flags,
                        airspeed_variance: 0.0,
                    },
                ))
            }
            _ => None,
        }
    }

    /// Commands every vehicle handles the same way (message intervals and
    /// requests); anything else is acked UNSUPPORTED. `produce` builds one
    /// message by id for MAV_CMD_REQUEST_MESSAGE.
    pub fn common_command(
        &mut self,
        from: &MavHeader,
        cmd: &Command,
        t_s: f64,
        supported: &[u32],
        produce: &mut dyn FnMut(&mut Core, u32) -> Option<apm::MavMessage>,
    ) {
        use apm::MavCmd::*;
        use apm::MavResult::*;
        let p = cmd.params;
        let result = match cmd.command {
            MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = p[0];
                let valid =
                    id.is_finite() && id >= 0.0 && id <= u32::MAX as f32 && p[1].is_finite();
                if !valid {
                    MAV_RESULT_DENIED
                } else if !supported.contains(&(id as u32))
                    || self.unsupported.contains(&(id as u32))
                {
                    // ArduPilot's words for a message it does not produce.
                    self.statustext(
                        apm::MavSeverity::MAV_SEVERITY_INFO,
                        &format!("No ap_message for mavlink id ({})", id as u32),
                    );
                    MAV_RESULT_DENIED
                } else {
                    let interval = if p[1] < 0.0 {
                        None
                    } else if p[1] == 0.0 {
                        Some(1.0 / DEFAULT_STREAM_HZ)
                    } else {
                        Some(f64::from(p[1]) * 1e-6)
                    };
                    self.set_stream(id as u32, interval, t_s);
                    MAV_RESULT_ACCEPTED
                }
            }
            MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0];
                if !(id.is_finite() && id >= 0.0 && supported.contains(&(id as u32))) {
                    MAV_RESULT_DENIED
                } else {
                    match produce(self, id as u32) {
                        Some(m) => {
                            // The ack first, then the message (ArduPilot order).
                            self.ack(from, cmd.command, MAV_RESULT_ACCEPTED);
                            self.push(m);
                            return;
                        }
                        None => MAV_RESULT_FAILED,
                    }
                }
            }
            _ => MAV_RESULT_UNSUPPORTED,
        };
        self.ack(from, cmd.command, result);
    }

    /// REQUEST_DATA_STREAM: sets the streams of a group.
    pub fn request_data_stream(
        &mut self,
        d: &apm::REQUEST_DATA_STREAM_DATA,
        t_s: f64,
        extra_streams: &[(apm::MavDataStream, u32)],
    ) {
        use apm::MavDataStream::*;
        let mut ids: Vec<u32> = match d.req_stream_id {
            MAV_DATA_STREAM_EXTENDED_STATUS => vec![apm::SYS_STATUS_DATA::ID],
            MAV_DATA_STREAM_POSITION => vec![
                apm::LOCAL_POSITION_NED_DATA::ID,
                apm::GLOBAL_POSITION_INT_DATA::ID,
            ],
            MAV_DATA_STREAM_EXTRA1 => vec![apm::ATTITUDE_DATA::ID],
            MAV_DATA_STREAM_ALL => vec![
                apm::SYS_STATUS_DATA::ID,
                apm::LOCAL_POSITION_NED_DATA::ID,
                apm::GLOBAL_POSITION_INT_DATA::ID,
                apm::ATTITUDE_DATA::ID,
            ],
            _ => Vec::new(),
        };
        ids.extend(
            extra_streams
                .iter()
                .filter(|(group, _)| {
                    d.req_stream_id == MAV_DATA_STREAM_ALL || *group == d.req_stream_id
                })
                .map(|(_, id)| *id),
        );
        let interval = (d.start_stop != 0 && d.req_message_rate > 0)
            .then(|| 1.0 / f64::from(d.req_message_rate));
        for id in ids {
            self.set_stream(id, interval, t_s);
        }
    }
}

/// The messages every vehicle can stream.
pub(crate) const COMMON_STREAMS: [u32; 7] = [
    apm::LOCAL_POSITION_NED_DATA::ID,
    apm::GLOBAL_POSITION_INT_DATA::ID,
    apm::ATTITUDE_DATA::ID,
    apm::EXTENDED_SYS_STATE_DATA::ID,
    apm::GPS_GLOBAL_ORIGIN_DATA::ID,
    apm::SYS_STATUS_DATA::ID,
    apm::EKF_STATUS_REPORT_DATA::ID,
];

/// COMMAND_LONG / COMMAND_INT as a [`Command`] with its target system.
pub(crate) fn as_command(msg: &apm::MavMessage) -> Option<(u8, Command)> {
    match msg {
        apm::MavMessage::COMMAND_LONG(c) => Some((
            c.target_system,
            Command {
                command: c.command,
                params: [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ],
                int_location: None,
            },
        )),
        apm::MavMessage::COMMAND_INT(c) => Some((
            c.target_system,
            Command {
                command: c.command,
                params: [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ],
                int_location: Some((c.frame, c.x, c.y)),
            },
        )),
        _ => None,
    }
}

/// The world and both vehicle stand-ins, in lockstep.
#[derive(Debug, Clone)]
pub struct Sim {
    world: World,
    rover: RoverVehicle,
    copter: CopterVehicle,
    companion: companion::Companion,
    /// The UAV's landing-target camera (off unless configured).
    precland: precland::LandingTargetSensor,
    gcs_system_id: u8,
    enforce_gcs_system_id: bool,
    mission_clock: crate::config::MissionClock,
    /// Whether (rover, copter) were armed at the last step: an arming is a
    /// change to armed (a copter that starts flying is armed from the start).
    armed_before: [bool; 2],
    /// Which vehicles have armed with the mission clock not yet started:
    /// it starts with the first HEARTBEAT one of them sends armed.
    armed_unheard: [bool; 2],
}

impl Sim {
    /// Builds the world and the two vehicles; the error names the bad input.
    pub fn new(config: &SimConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let world = World::new(config.world.clone())?;
        let rover = RoverVehicle::new(config, &world)?;
        let copter = CopterVehicle::new(config, &world)?;
        let companion = companion::Companion::new(
            config.companion_hz,
            config.sensor_range_m,
            config.companion_report,
        );
        // Its own stream: turning the camera on changes no other draw.
        let precland = precland::LandingTargetSensor::new(
            config.landing_target,
            gps_seed(config.noise_seed ^ 0x5052_4543_4C41_4E44), // "PRECLAND"
        );
        Ok(Self {
            world,
            rover,
            copter,
            companion,
            precland,
            gcs_system_id: config.gcs_system_id,
            enforce_gcs_system_id: config.enforce_gcs_system_id,
            mission_clock: config.mission_clock,
            armed_before: [false; 2],
            armed_unheard: [false; 2],
        })
        .map(|mut sim| {
            sim.armed_before = [sim.rover.core.armed, sim.copter.core.armed];
            sim
        })
    }

    /// Sim time, s.
    pub fn t_s(&self) -> f64 {
        self.world.t_s()
    }

    /// The physics, for observation (ground truth).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Starts the world's mission clock at world time `world_t_s`: the
    /// controller's mission started then (see [`World::start_mission_clock_at`]).
    pub fn start_mission_clock_at(&mut self, world_t_s: f64) {
        self.world.start_mission_clock_at(world_t_s);
    }

    pub fn system_id(&self, vehicle: VehicleId) -> u8 {
        match vehicle {
            VehicleId::Ugv => self.rover.core.system_id,
            VehicleId::Uav => self.copter.core.system_id,
        }
    }

    /// What a vehicle dropped on purpose so far.
    pub fn counters(&self, vehicle: VehicleId) -> VehicleCounters {
        match vehicle {
            VehicleId::Ugv => self.rover.core.counters,
            VehicleId::Uav => self.copter.core.counters,
        }
    }

    fn core_mut(&mut self, vehicle: VehicleId) -> &mut Core {
        match vehicle {
            VehicleId::Ugv => &mut self.rover.core,
            VehicleId::Uav => &mut self.copter.core,
        }
    }

    /// How far a vehicle's reported position is from the truth now, before
    /// the per-message noise (world ENU, m): its GPS error and bias. The
    /// truth of what the controller estimates as the offset between the two.
    pub fn report_error_m(&mut self, vehicle: VehicleId) -> Vector3<f64> {
        let t_s = self.world.t_s();
        let core = self.core_mut(vehicle);
        core.position_bias_m + core.gps_error_m(t_s)
    }

    /// Whether a vehicle is armed.
    pub fn armed(&self, vehicle: VehicleId) -> bool {
        match vehicle {
            VehicleId::Ugv => self.rover.core.armed,
            VehicleId::Uav => self.copter.core.armed,
        }
    }

    /// A STATUSTEXT from a vehicle (for what its link layer has to say).
    pub fn say(&mut self, vehicle: VehicleId, severity: apm::MavSeverity, text: &str) {
        self.core_mut(vehicle).statustext(severity, text);
    }

    /// ArduPilot's `GCS_MAVLINK::accept_packet` (GCS_Common.cpp): the
    /// vehicle's own system id (its companion), the ground station's, and
    /// radios always; anyone else only without SYSID_ENFORCE.
    fn accepts(&self, vehicle: VehicleId, header: &MavHeader, msg: &apm::MavMessage) -> bool {
        let from = header.system_id;
        from == u32::from(self.system_id(vehicle))
            || from == u32::from(self.gcs_system_id)
            || matches!(
                msg,
                apm::MavMessage::RADIO_STATUS(_) | apm::MavMessage::RADIO(_)
            )
            || !self.enforce_gcs_system_id
    }

    /// Hands a decoded message to a vehicle; replies go to its outbox.
    pub fn receive(&mut self, vehicle: VehicleId, header: &MavHeader, msg: &apm::MavMessage) {
        if !self.accepts(vehicle, header, msg) {
            // Dropped unanswered, as the firmware does.
            self.core_mut(vehicle).counters.not_from_gcs += 1;
            return;
        }
        if matches!(msg, apm::MavMessage::HEARTBEAT(_))
            && header.system_id == u32::from(self.gcs_system_id)
        {
            // GCS_MAVLINK::handle_heartbeat: only the ground station's
            // system id (gcs().sysid_is_gcs) keeps the GCS failsafe away.
            let t_s = self.world.t_s();
            self.core_mut(vehicle).gcs_heard_s = Some(t_s);
        }
        if let apm::MavMessage::SETUP_SIGNING(setup) = msg {
            // The key store is the link's: the vehicle only decides.
            let core = self.core_mut(vehicle);
            if core.addressed(setup.target_system) {
                if core.armed {
                    core.statustext(apm::MavSeverity::MAV_SEVERITY_WARNING, SETUP_SIGNING_ARMED);
                } else {
                    core.signing_setup = Some(SigningSetup {
                        secret_key: setup.secret_key,
                        initial_timestamp: setup.initial_timestamp,
                    });
                }
            }
            return;
        }
        let t_s = self.world.t_s();
        match vehicle {
            VehicleId::Ugv => self.rover.handle(header, msg, t_s, &self.world),
            VehicleId::Uav => self.copter.handle(header, msg, t_s, &mut self.world),
        }
    }

    /// Advances the world by `dt_s` of sim time under the vehicles'
    /// autopilots, then queues due heartbeats and telemetry.
    pub fn step(&mut self, dt_s: f64) -> StepEvents {
        let armed = [self.rover.core.armed, self.copter.core.armed];
        for ((unheard, now), before) in self
            .armed_unheard
            .iter_mut()
            .zip(armed)
            .zip(self.armed_before)
        {
            // Disarmed since, or never armed: no HEARTBEAT of it to wait for.
            *unheard = now && (*unheard || !before);
        }
        self.armed_before = armed;
        let t_s = self.world.t_s();
        let rover_cmd = self.rover.command(t_s, &self.world);
        let copter_cmd = self.copter.command(t_s, &self.world);
        let events = self.world.step(rover_cmd, copter_cmd, dt_s);
        self.copter.after_step(dt_s, &mut self.world);
        let t_s = self.world.t_s();
        let beats_before = [
            self.rover.core.next_heartbeat_s,
            self.copter.core.next_heartbeat_s,
        ];
        self.rover.emit(t_s, &self.world);
        self.copter.emit(t_s, &self.world);
        self.rover.gcs_failsafe(t_s);
        self.copter.gcs_failsafe(t_s, &mut self.world);
        let beat = [
            self.rover.core.next_heartbeat_s != beats_before[0],
            self.copter.core.next_heartbeat_s != beats_before[1],
        ];
        let first_arm = self.mission_clock == crate::config::MissionClock::FirstArm;
        let heard_armed = (0..2).any(|i| self.armed_unheard[i] && beat[i]);
        if first_arm && heard_armed && self.world.mission_clock_start_s().is_none() {
            // No controller in the process to say when its mission starts:
            // the first HEARTBEAT that shows a vehicle armed is the best
            // sign of it (tandem arms the UGV last and starts its mission
            // when the UGV's HEARTBEAT shows it armed).
            self.world.start_mission_clock();
        }
        self.companion.emit(t_s, &self.world);
        self.precland.emit(t_s, &self.world);
        events
    }

    /// Takes what the UAV's landing-target camera has to send (from the
    /// UAV's system id, component [`precland::PRECLAND_COMPONENT_ID`], on
    /// the UAV's link).
    pub fn drain_landing_target(&mut self) -> Vec<apm::MavMessage> {
        self.precland.drain()
    }

    /// What the landing-target camera has done so far.
    pub fn landing_target_stats(&self) -> precland::LandingTargetStats {
        self.precland.stats
    }

    /// Takes the SETUP_SIGNING a vehicle accepted, if any.
    pub fn take_signing_setup(&mut self, vehicle: VehicleId) -> Option<SigningSetup> {
        self.core_mut(vehicle).signing_setup.take()
    }

    /// Takes what the rover's companion computer has to send (from the
    /// rover's system id, component [`companion::COMPANION_COMPONENT_ID`]).
    pub fn drain_companion(&mut self) -> Vec<apm::MavMessage> {
        self.companion.drain()
    }

    /// A GPS glitch: from now on the vehicle reports its position this far
    /// (m, ENU) from where it is.
    pub fn glitch_position(&mut self, vehicle: VehicleId, by_enu_m: [f64; 3]) {
        let core = match vehicle {
            VehicleId::Ugv => &mut self.rover.core,
            VehicleId::Uav => &mut self.copter.core,
        };
        core.position_bias_m += Vector3::from(by_enu_m);
    }

    /// The vehicle's GPS error changes to `model` from now on (a receiver
    /// that loses its RTK fix and falls back to a standalone solution, or
    /// regains it); its walk starts again from zero.
    pub fn set_gps_error(
        &mut self,
        vehicle: VehicleId,
        model: crate::physics::GpsErrorModel,
    ) -> Result<(), ConfigError> {
        let t_s = self.world.t_s();
        self.core_mut(vehicle).set_gps_error(model, t_s)
    }

    /// Hostile telemetry: the vehicle announces a new EKF origin this far
    /// (m, ENU) from its own, which no ArduPilot does once it has one.
    pub fn move_origin(&mut self, vehicle: VehicleId, by_enu_m: [f64; 3]) {
        let t_s = self.world.t_s();
        let core = match vehicle {
            VehicleId::Ugv => &mut self.rover.core,
            VehicleId::Uav => &mut self.copter.core,
        };
        core.origin_geo = core.origin_geo.offset(Vector3::from(by_enu_m));
        if let Some(m) = core.gps_global_origin(t_s) {
            core.push(m);
        }
    }

    /// Takes what a vehicle has to send.
    pub fn drain(&mut self, vehicle: VehicleId) -> Vec<apm::MavMessage> {
        match vehicle {
            VehicleId::Ugv => self.rover.core.drain(),
            VehicleId::Uav => self.copter.core.drain(),
        }
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use super::*;

    pub const GCS: MavHeader = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };

    pub fn command_long(command: apm::MavCmd, params: [f32; 7]) -> apm::MavMessage {
        apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            param5: params[4],
            param6: params[5],
            param7: params[6],
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    }

    pub fn set_mode(mode: u32) -> apm::MavMessage {
        command_long(
            apm::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    pub fn arm(arm: bool, force: f32) -> apm::MavMessage {
        command_long(
            apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [if arm { 1.0 } else { 0.0 }, force, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    pub fn interval(msg_id: u32, interval_us: f32) -> apm::MavMessage {
        command_long(
            apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [msg_id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    pub fn setpoint(
        frame: apm::MavFrame,
        mask: u16,
        v_ned: [f32; 3],
        yaw_rate: f32,
    ) -> apm::MavMessage {
        apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx: v_ned[0],
            vy: v_ned[1],
            vz: v_ned[2],
            yaw_rate,
            type_mask: apm::PositionTargetTypemask::from_bits_truncate(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: frame,
            ..Default::default()
        })
    }

    /// A ground station's HEARTBEAT.
    pub fn gcs_heartbeat() -> apm::MavMessage {
        apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: apm::MavType::MAV_TYPE_GCS,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: apm::MavModeFlag::empty(),
            system_status: apm::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    /// The results of the acks in `msgs` for `command`.
    pub fn acks(msgs: &[apm::MavMessage], command: apm::MavCmd) -> Vec<apm::MavResult> {
        msgs.iter()
            .filter_map(|m| match m {
                apm::MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
                _ => None,
            })
            .collect()
    }

    /// STATUSTEXTs, chunks joined.
    pub fn texts(msgs: &[apm::MavMessage]) -> Vec<String> {
        let mut out: Vec<(u16, String)> = Vec::new();
        for m in msgs {
            if let apm::MavMessage::STATUSTEXT(s) = m {
                let raw: [u8; STATUSTEXT_CHUNK] = s.text.into();
                let text: String = raw
                    .iter()
                    .take_while(|b| **b != 0)
                    .map(|b| *b as char)
                    .collect();
                match out.last_mut() {
                    Some((id, t)) if s.id != 0 && *id == s.id => t.push_str(&text),
                    _ => out.push((s.id, text)),
                }
            }
        }
        out.into_iter().map(|(_, t)| t).collect()
    }

    /// Steps `sim` for `duration_s` in physics steps, collecting a vehicle's output.
    pub fn run(sim: &mut Sim, vehicle: VehicleId, duration_s: f64) -> Vec<apm::MavMessage> {
        let steps = (duration_s / crate::config::PHYSICS_STEP_S).round() as usize;
        let mut out = Vec::new();
        for _ in 0..steps {
            sim.step(crate::config::PHYSICS_STEP_S);
            out.extend(sim.drain(vehicle));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::*;
    use super::*;

    #[test]
    fn frame_conversions() {
        let v = Vector3::new(1.0, 2.0, 3.0);
        assert_eq!(enu_to_ned(v), Vector3::new(2.0, 1.0, -3.0));
        assert_eq!(ned_to_enu(enu_to_ned(v)), v);
        assert!((yaw_flip(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // Facing north (ENU yaw π/2), "forward 1, right 1" is north-east.
        let w = body_frd_to_enu(Vector3::new(1.0, 1.0, 0.5), std::f64::consts::FRAC_PI_2);
        assert!((w - Vector3::new(1.0, 1.0, -0.5)).norm() < 1e-12);
    }

    #[test]
    fn heartbeat_at_one_hz_and_nothing_else_until_asked() {
        let mut sim = Sim::new(&SimConfig::default()).expect("default sim");
        // Heartbeats at t = 0.01 (first step), 1, 2.
        let out = run(&mut sim, VehicleId::Uav, 2.5);
        let heartbeats = out
            .iter()
            .filter(|m| matches!(m, apm::MavMessage::HEARTBEAT(_)))
            .count();
        assert_eq!(heartbeats, 3);
        assert!(out.iter().all(|m| matches!(
            m,
            apm::MavMessage::HEARTBEAT(_)
                | apm::MavMessage::STATUSTEXT(_)
                | apm::MavMessage::GPS_GLOBAL_ORIGIN(_)
        )));
        // WHEN asked for LOCAL_POSITION_NED at 10 Hz
        sim.receive(
            VehicleId::Uav,
            &GCS,
            &interval(apm::LOCAL_POSITION_NED_DATA::ID, 100_000.0),
        );
        let out = run(&mut sim, VehicleId::Uav, 1.0);
        assert_eq!(
            acks(&out, apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL),
            vec![apm::MavResult::MAV_RESULT_ACCEPTED]
        );
        let n = out
            .iter()
            .filter(|m| matches!(m, apm::MavMessage::LOCAL_POSITION_NED(_)))
            .count();
        assert!((9..=11).contains(&n), "{n} messages in 1 s at 10 Hz");
        // AND −1 stops it
        sim.receive(
            VehicleId::Uav,
            &GCS,
            &interval(apm::LOCAL_POSITION_NED_DATA::ID, -1.0),
        );
        let out = run(&mut sim, VehicleId::Uav, 1.0);
        assert!(!out
            .iter()
            .any(|m| matches!(m, apm::MavMessage::LOCAL_POSITION_NED(_))));
    }

    #[test]
    fn unknown_command_is_unsupported_and_others_ignored() {
        let mut sim = Sim::new(&SimConfig::default()).expect("default sim");
        let cmd = apm::MavCmd::MAV_CMD_DO_SET_SERVO;
        sim.receive(VehicleId::Ugv, &GCS, &command_long(cmd, [0.0; 7]));
        let out = sim.drain(VehicleId::Ugv);
        assert_eq!(
            acks(&out, cmd),
            vec![apm::MavResult::MAV_RESULT_UNSUPPORTED]
        );
        // A command for system 7 is not ours.
        let mut other = command_long(cmd, [0.0; 7]);
        if let apm::MavMessage::COMMAND_LONG(c) = &mut other {
            c.target_system = 7;
        }
        sim.receive(VehicleId::Ugv, &GCS, &other);
        assert!(sim.drain(VehicleId::Ugv).is_empty());
        assert_eq!(sim.counters(VehicleId::Ugv).messages_for_others, 1);
    }

    /// GIVEN the UAV with a 1.5 m east, 1 m up GPS bias plus a walk and white
    /// noise WHEN both position messages stream THEN within each GPS epoch
    /// they report the same position error (LOCAL_POSITION_NED and
    /// GLOBAL_POSITION_INT agree), the error's mean is the bias, the
    /// velocities carry none of it, GPS_GLOBAL_ORIGIN does not move and the
    /// physics (the truth) is the unbiased run's.
    #[test]
    fn gps_error_is_one_error_on_every_position_report_and_none_on_velocity() {
        use crate::physics::GpsErrorModel;
        let base = SimConfig {
            ekf_delay_s: 0.0,
            ..SimConfig::default()
        };
        let mut biased = base.clone();
        biased.uav.gps = GpsErrorModel {
            bias_east_m: 1.5,
            bias_north_m: 0.0,
            bias_up_m: 1.0,
            walk_m_per_min: 0.05,
            sigma_m: 0.02,
        };
        let mut plain = Sim::new(&base).expect("sim");
        let mut sim = Sim::new(&biased).expect("sim");
        for s in [&mut plain, &mut sim] {
            for id in [
                apm::LOCAL_POSITION_NED_DATA::ID,
                apm::GLOBAL_POSITION_INT_DATA::ID,
                apm::GPS_GLOBAL_ORIGIN_DATA::ID,
            ] {
                s.receive(VehicleId::Uav, &GCS, &interval(id, 50_000.0));
            }
        }
        let origin = |m: &apm::MavMessage| match m {
            apm::MavMessage::GPS_GLOBAL_ORIGIN(o) => Some((o.latitude, o.longitude, o.altitude)),
            _ => None,
        };
        let (mut n, mut sum_east, mut sum_up) = (0, 0.0, 0.0);
        for _ in 0..300 {
            plain.step(0.01);
            sim.step(0.01);
            let truth = plain.world().copter().state.pos_m;
            assert_eq!(
                truth,
                sim.world().copter().state.pos_m,
                "physics unaffected"
            );
            let a = plain.drain(VehicleId::Uav);
            let b = sim.drain(VehicleId::Uav);
            assert_eq!(
                a.iter().filter_map(origin).collect::<Vec<_>>(),
                b.iter().filter_map(origin).collect::<Vec<_>>(),
                "the origin is where it was"
            );
            let (mut local, mut global) = (None, None);
            for m in &b {
                match m {
                    apm::MavMessage::LOCAL_POSITION_NED(p) => {
                        assert_eq!((p.vx, p.vy, p.vz), (0.0, 0.0, 0.0), "no bias on velocity");
                        local = Some(Vector3::new(
                            f64::from(p.y),
                            f64::from(p.x),
                            -f64::from(p.z),
                        ));
                    }
                    apm::MavMessage::GLOBAL_POSITION_INT(g) => {
                        assert_eq!((g.vx, g.vy, g.vz), (0, 0, 0), "no bias on velocity");
                        let geo = Geodetic {
                            lat_deg: f64::from(g.lat) * 1e-7,
                            lon_deg: f64::from(g.lon) * 1e-7,
                            alt_m: f64::from(g.alt) * 1e-3,
                        };
                        global = Some(biased.datum.enu_to(&geo));
                    }
                    _ => {}
                }
            }
            if let (Some(local), Some(global)) = (local, global) {
                // Local is from the copter's origin (where it started).
                let local_error = local + sim.copter.core.origin_enu_m - truth;
                let global_error = global - truth;
                assert!(
                    (local_error - global_error).norm() < 0.02,
                    "one error: {local_error:?} vs {global_error:?}"
                );
                n += 1;
                sum_east += local_error.x;
                sum_up += local_error.z;
            }
        }
        assert!(n >= 50, "{n} pairs");
        let (east, up) = (sum_east / f64::from(n), sum_up / f64::from(n));
        assert!(
            (east - 1.5).abs() < 0.1 && (up - 1.0).abs() < 0.1,
            "{east} {up}"
        );
    }

    #[test]
    fn origins_differ_and_local_positions_follow() {
        // GIVEN the rover at the world origin and the copter on the ground
        // 11 m east, each with the origin where it stands
        let mut config = SimConfig {
            ekf_delay_s: 0.0,
            ..SimConfig::default()
        };
        config.world.copter_start = crate::physics::CopterStart::OnGround {
            pos_m: Vector2::new(11.0, 0.0),
            yaw_rad: 0.0,
            armed: false,
        };
        let mut sim = Sim::new(&config).expect("sim");
        for v in [VehicleId::Ugv, VehicleId::Uav] {
            sim.receive(
                v,
                &GCS,
                &interval(apm::LOCAL_POSITION_NED_DATA::ID, 100_000.0),
            );
            sim.receive(
                v,
                &GCS,
                &interval(apm::GPS_GLOBAL_ORIGIN_DATA::ID, 1_000_000.0),
            );
        }
        let ugv = run(&mut sim, VehicleId::Ugv, 0.2);
        let uav = sim.drain(VehicleId::Uav);
        let first_local = |out: &[apm::MavMessage]| {
            out.iter().find_map(|m| match m {
                apm::MavMessage::LOCAL_POSITION_NED(p) => Some((p.x, p.y)),
                _ => None,
            })
        };
        let origin_lon = |out: &[apm::MavMessage]| {
            out.iter().find_map(|m| match m {
                apm::MavMessage::GPS_GLOBAL_ORIGIN(o) => Some(o.longitude),
                _ => None,
            })
        };
        // THEN both report ~(0, 0) locally, and the origins are 11 m apart
        let (ux, uy) = first_local(&ugv).expect("ugv position");
        let (cx, cy) = first_local(&uav).expect("uav position");
        assert!(ux.abs() < 1e-6 && uy.abs() < 1e-6 && cx.abs() < 1e-6 && cy.abs() < 1e-6);
        let dlon_deg = (origin_lon(&uav).expect("uav origin")
            - origin_lon(&ugv).expect("ugv origin")) as f64
            * 1e-7;
        let east_m = dlon_deg.to_radians()
            * crate::config::EARTH_RADIUS_M
            * config.datum.lat_deg.to_radians().cos();
        assert!((east_m - 11.0).abs() < 0.05, "{east_m}");
    }
}

#[cfg(test)]
mod param_tests {
    use super::test_util::*;
    use super::*;

    fn read(target_system: u8, name: &str) -> apm::MavMessage {
        apm::MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system,
            target_component: COMPONENT_ID,
            param_id: name.into(),
        })
    }

    /// What `vehicle` answers for each of `names`: (name, type, value).
    fn answers(
        sim: &mut Sim,
        vehicle: VehicleId,
        names: &[&str],
    ) -> Vec<(String, apm::MavParamType, f32)> {
        sim.drain(vehicle);
        let id = sim.system_id(vehicle);
        // From the configured ground station (SYSID_ENFORCE lets it through).
        let from = MavHeader {
            system_id: 250,
            ..GCS
        };
        for name in names {
            sim.receive(vehicle, &from, &read(id, name));
        }
        sim.drain(vehicle)
            .into_iter()
            .filter_map(|m| match m {
                apm::MavMessage::PARAM_VALUE(p) => Some((
                    p.param_id.to_str().unwrap_or("").to_string(),
                    p.param_type,
                    p.param_value,
                )),
                _ => None,
            })
            .collect()
    }

    /// The rover as system 1, the copter as 2.
    fn with_ids(mut config: SimConfig) -> SimConfig {
        config.ugv.system_id = 1;
        config.uav.system_id = 2;
        config
    }

    const ASKED: [&str; 8] = [
        "MAV_GCS_SYSID",
        "SYSID_MYGCS",
        "MAV_OPTIONS",
        "SYSID_ENFORCE",
        "FS_GCS_ENABLE",
        "FS_GCS_TIMEOUT",
        "FS_ACTION",
        "NO_SUCH_PARAM",
    ];

    /// GIVEN a configuration with a GCS failsafe WHEN each parameter is read
    /// by name THEN the values it implies come back, typed as ArduPilot
    /// types them, and names the vehicle does not have get no answer.
    #[test]
    fn the_gcs_failsafe_parameters_are_answered_as_configured() {
        use apm::MavParamType as T;
        let config = SimConfig {
            gcs_system_id: 250,
            enforce_gcs_system_id: true,
            fs_gcs_timeout_s: Some(7.5),
            fs_gcs_action: crate::config::GcsFailsafeAction::Land,
            ..SimConfig::default()
        };
        let mut sim = Sim::new(&with_ids(config)).expect("sim");
        let common = |enable| {
            vec![
                ("MAV_GCS_SYSID".to_string(), T::MAV_PARAM_TYPE_INT16, 250.0),
                ("MAV_OPTIONS".to_string(), T::MAV_PARAM_TYPE_INT16, 1.0),
                ("FS_GCS_ENABLE".to_string(), T::MAV_PARAM_TYPE_INT8, enable),
                ("FS_GCS_TIMEOUT".to_string(), T::MAV_PARAM_TYPE_REAL32, 7.5),
            ]
        };
        let mut rover = common(1.0);
        rover.push(("FS_ACTION".to_string(), T::MAV_PARAM_TYPE_INT8, 2.0));
        assert_eq!(answers(&mut sim, VehicleId::Ugv, &ASKED), rover);
        // The copter LANDs on a GCS failsafe: FS_GCS_ENABLE 5; no FS_ACTION.
        assert_eq!(answers(&mut sim, VehicleId::Uav, &ASKED), common(5.0));
    }

    /// The defaults: no GCS failsafe, any system id obeyed.
    #[test]
    fn by_default_there_is_no_gcs_failsafe() {
        let mut sim = Sim::new(&with_ids(SimConfig::default())).expect("sim");
        let got = answers(&mut sim, VehicleId::Uav, &ASKED);
        let value = |name: &str| got.iter().find(|a| a.0 == name).map(|a| a.2);
        assert_eq!(value("MAV_GCS_SYSID"), Some(255.0));
        assert_eq!(value("MAV_OPTIONS"), Some(0.0));
        assert_eq!(value("FS_GCS_ENABLE"), Some(0.0));
        assert_eq!(value("FS_GCS_TIMEOUT"), Some(5.0));
        // Not for the other vehicle, and not by index.
        let ugv = sim.system_id(VehicleId::Ugv);
        sim.receive(VehicleId::Uav, &GCS, &read(ugv, "MAV_GCS_SYSID"));
        let mut by_index = read(sim.system_id(VehicleId::Uav), "");
        if let apm::MavMessage::PARAM_REQUEST_READ(r) = &mut by_index {
            r.param_index = 0;
        }
        sim.receive(VehicleId::Uav, &GCS, &by_index);
        assert!(!sim
            .drain(VehicleId::Uav)
            .iter()
            .any(|m| matches!(m, apm::MavMessage::PARAM_VALUE(_))));
    }
}
