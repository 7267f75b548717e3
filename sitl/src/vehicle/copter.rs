//! ArduCopter stand-in (MAV_TYPE_QUADROTOR) on the physics copter.
//!
//! Modes: STABILIZE 0 (start), GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17.
//! Reproduced (ArduCopter 4.7, `ArduCopter/GCS_Mavlink.cpp` and
//! `mode_guided.cpp`, confirmed on the firmware where `sitl/FIRMWARE.md`
//! says so):
//! - Arming: refused (FAILED) before the EKF origin ("PreArm: Need Position
//!   Estimate"; param2 = 2989 forces past it like ArduPilot's force-arm) and
//!   in modes that cannot arm (RTL, LAND, BRAKE: "Arm: Mode not armable").
//!   Disarm refused while flying unless param2 = 21196.
//! - MAV_CMD_NAV_TAKEOFF (param7 = height above the arming point, m):
//!   ACCEPTED only armed, in GUIDED, landed; else FAILED. The only way up;
//!   the physics spools up (ON_GROUND), climbs (TAKEOFF) and says IN_AIR.
//! - Targets while still on the ground cancel a take-off (the physics keeps
//!   it down); DISARM_DELAY then disarms it.
//! - SET_POSITION_TARGET_LOCAL_NED only in GUIDED. ArduCopter tests each
//!   ignore group with a bitwise AND, so ANY set bit of a group ignores the
//!   whole group (1511 therefore ignores velocity: the copter stops). Frames
//!   other than 1, 7, 8, 9, all-ignored masks, position + acceleration
//!   without velocity, FORCE_SET with an acceleration, and a non-finite used
//!   field stop the copter (GUIDED's `init`). Otherwise, as the firmware
//!   picks its sub-mode: position + velocity (+ acceleration) → the
//!   position controller tracks the moving target (PosVelAccel); velocity
//!   (+ acceleration) → velocity control (VelAccel); position only → fly to
//!   it (Pos). LOCAL_NED positions are relative to the EKF origin,
//!   LOCAL_OFFSET_NED to the vehicle; the body frames (8, 9) rotate
//!   position, velocity and acceleration by the current yaw and offset the
//!   position from the vehicle. A yaw angle (relative in the body frames)
//!   turns to it, moving on at the yaw rate if one is given; a yaw rate
//!   alone keeps that rate; neither faces the travel (WP_YAW_BEHAVIOR 2).
//! - GUID_TIMEOUT (3 s) after the last target: velocity and acceleration go
//!   to zero (a velocity target stops; a position + velocity target stops
//!   where its dead-reckoned position has got to) and a commanded yaw rate
//!   stops; a position-only target stays (measured: it stops 3.3 s after the
//!   last velocity setpoint, a 1 m/s position + velocity target travels on
//!   2.98 m).
//! - Home (HOME_POSITION): set where the EKF puts the copter when its origin
//!   is set (Copter::update_home_from_EKF), moved to where it arms
//!   (AP_Arming_Copter::arm) unless a ground station set it.
//!   MAV_CMD_DO_SET_HOME by COMMAND_LONG (param1 = 1: here; else params
//!   5 / 6 / 7 lat / lon degrees and altitude AMSL, MAV_FRAME_GLOBAL) and
//!   COMMAND_INT (MAV_FRAME_GLOBAL / _INT, or _RELATIVE_ALT(_INT) above the
//!   old home; x / y = lat / lon × 1e7, z m) is ACCEPTED and locks home,
//!   with GCS_MAVLINK::handle_command_do_set_home's refusals (see
//!   `do_set_home`). HOME_POSITION on MAV_CMD_REQUEST_MESSAGE 242 (FAILED
//!   before home is set, as this stand-in answers GPS_GLOBAL_ORIGIN) and at a
//!   SET_MESSAGE_INTERVAL rate: lat / lon × 1e7, altitude mm AMSL, x / y / z
//!   home in the local NED frame of the EKF origin, q NaN
//!   (GCS_MAVLINK::send_home_position).
//! - LAND descends at LAND_SPEED (physics `land_descent_mps`) and disarms
//!   `spool_down_s` after ON_GROUND; RTL flies to home at the altitude it
//!   is at, then lands. The return target is taken when RTL starts: a home
//!   moved during an RTL is not flown to (ArduCopter/mode_rtl.cpp:
//!   ModeRTL::init calls build_path, whose compute_return_target copies
//!   `ahrs.get_home()` into `rtl_path.return_target` once; return_start
//!   flies to that copy). Landed in GUIDED, DISARM_DELAY +
//!   `spool_down_s` after ON_GROUND disarms it (measured 10.5 s).
//! - RTL ignores SET_POSITION_TARGET_LOCAL_NED (only GUIDED takes them).
//! - GCS failsafe (Copter::failsafe_gcs_on_event, ArduCopter/events.cpp,
//!   FS_OPTIONS at its default 16): disarmed, "GCS Failsafe" and nothing
//!   else; landed and armed, disarm with "GCS Failsafe - Disarming" (the
//!   firmware's should_disarm_on_failsafe); flying in STABILIZE / LOITER /
//!   BRAKE, "GCS Failsafe - Continuing Pilot Control"; in GUIDED, RTL or
//!   LAND, "GCS Failsafe" and RTL (FS_GCS_ENABLE 1) or LAND (5),
//!   `SimConfig::fs_gcs_action`.
//! - EXTENDED_SYS_STATE landed_state from the physics: ON_GROUND, TAKEOFF,
//!   IN_AIR, LANDING.
//!
//! Not reproduced: acceleration-only targets (ArduCopter's Accel sub-mode;
//! here they stop the copter), terrain frames, RTL's climb to RTL_ALT and
//! its cone / RTL_ALT_FINAL / RTL_LOITER_TIME (RTL keeps the altitude it
//! has), rally points, the "Disarming motors" STATUSTEXT, HOME_POSITION on
//! a home change without being asked, MAV_CMD_GET_HOME_POSITION.

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use nalgebra::Vector3;

#[cfg(test)]
use super::PREARM_NO_POSITION;
use super::{
    body_frd_to_enu, ned_to_enu, setpoint_is_finite, supported_local_frame, yaw_flip, Command,
    Core, Inbound, Kinematics, ModeChange, PowerReading, COMMON_STREAMS, FORCE_ARM_MAGIC,
    FORCE_DISARM_MAGIC, GCS_FAILSAFE, GCS_FAILSAFE_CLEARED,
};
use crate::config::{ConfigError, GcsFailsafeAction, SimConfig};
use crate::physics::{
    wrap_angle_rad, Battery, Contact, CopterCommand, GuidedTarget, LandedState, World, YawTarget,
};
use mavlink::MessageData;

pub const MODE_STABILIZE: u32 = 0;
pub const MODE_GUIDED: u32 = 4;
pub const MODE_LOITER: u32 = 5;
pub const MODE_RTL: u32 = 6;
pub const MODE_LAND: u32 = 9;
pub const MODE_BRAKE: u32 = 17;
const KNOWN_MODES: [u32; 6] = [
    MODE_STABILIZE,
    MODE_GUIDED,
    MODE_LOITER,
    MODE_RTL,
    MODE_LAND,
    MODE_BRAKE,
];

/// What the copter can stream: the common messages and its own.
const COPTER_STREAMS: [u32; 9] = [
    COMMON_STREAMS[0],
    COMMON_STREAMS[1],
    COMMON_STREAMS[2],
    COMMON_STREAMS[3],
    COMMON_STREAMS[4],
    COMMON_STREAMS[5],
    COMMON_STREAMS[6],
    apm::BATTERY_STATUS_DATA::ID,
    apm::HOME_POSITION_DATA::ID,
];
/// The copter's own messages in REQUEST_DATA_STREAM's groups: ArduCopter
/// streams BATTERY_STATUS in EXTRA3 (`STREAM_EXTRA3_msgs`,
/// ArduCopter/GCS_Mavlink.cpp), not in EXTENDED_STATUS.
const COPTER_GROUPS: [(apm::MavDataStream, u32); 1] = [(
    apm::MavDataStream::MAV_DATA_STREAM_EXTRA3,
    apm::BATTERY_STATUS_DATA::ID,
)];

/// ArduCopter refuses a home farther than this from the EKF origin, m
/// (`EKF_ORIGIN_MAX_DIST_M`, Copter::far_from_EKF_origin).
const EKF_ORIGIN_MAX_DIST_M: f64 = 50_000.0;
/// Largest altitude a Location holds, m (`LOCATION_ALT_MAX_M`).
const LOCATION_ALT_MAX_M: f64 = 83_000.0;

/// Where RTL returns to, in the EKF's frame (world ENU + the GPS error at
/// the time it was taken, m).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Home {
    pos_m: Vector3<f64>,
    /// Set by MAV_CMD_DO_SET_HOME: arming no longer moves it.
    locked: bool,
}

/// RTL starts its descent within this horizontal distance of home, m.
const RTL_ARRIVED_M: f64 = 0.5;

/// type_mask bits (MAVLink POSITION_TARGET_TYPEMASK).
const POS_IGNORE: u16 = 0b111;
const VEL_IGNORE: u16 = 0b111 << 3;
const ACC_IGNORE: u16 = 0b111 << 6;
const FORCE_SET: u16 = 1 << 9;
const YAW_IGNORE: u16 = 1 << 10;
const YAW_RATE_IGNORE: u16 = 1 << 11;

/// What GUIDED is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Guided {
    /// No target (on the ground, or right after a take-off command).
    None,
    /// Stopped (zero velocity), as GUIDED's init leaves it.
    Stop,
    /// Tracking a target received at `setpoint_s`; `timed_out` once
    /// GUID_TIMEOUT has cut its velocity.
    Target { timed_out: bool },
}

/// The ArduCopter stand-in.
#[derive(Debug, Clone)]
pub struct CopterVehicle {
    pub(crate) core: Core,
    guided: Guided,
    setpoint_s: f64,
    /// What the physics has to latch at the next step.
    pending: Option<CopterCommand>,
    /// HOME_POSITION: set with the EKF origin, at arming unless locked, and
    /// by MAV_CMD_DO_SET_HOME.
    home: Option<Home>,
    /// Where this RTL flies (true world ENU, m): home when RTL started.
    rtl_target_m: Vector3<f64>,
    disarm_delay_s: f64,
    landed_armed_s: f64,
    /// The flight battery, stepped after each physics step.
    battery: Battery,
    /// Whether the GCS failsafe is on (failsafe.gcs).
    gcs_failsafe: bool,
    fs_gcs_action: GcsFailsafeAction,
}

impl CopterVehicle {
    pub fn new(config: &SimConfig, world: &World) -> Result<Self, ConfigError> {
        let start = world.copter().state.pos_m;
        let mut core = Core::new(
            config.uav.system_id,
            apm::MavType::MAV_TYPE_QUADROTOR,
            MODE_STABILIZE,
            start,
            config,
            config.uav.ekf_origin,
            config.noise_seed.wrapping_add(1),
            config.noise,
            config.uav.gps,
        )?;
        core.position_bias_m = Vector3::from(config.uav.position_bias_m);
        if config.fs_gcs_timeout_s.is_some() && config.fs_gcs_action == GcsFailsafeAction::Land {
            // ArduCopter's FS_GCS_ENABLE 5: LAND.
            core.set_param("FS_GCS_ENABLE", 5.0);
        }
        let mut vehicle = Self {
            core,
            guided: Guided::None,
            setpoint_s: 0.0,
            pending: None,
            home: None,
            rtl_target_m: start,
            disarm_delay_s: config.disarm_delay_s,
            landed_armed_s: 0.0,
            battery: Battery::new(config.uav_battery)?,
            gcs_failsafe: false,
            fs_gcs_action: config.fs_gcs_action,
        };
        vehicle.core.power = power_reading(&vehicle.battery);
        vehicle.core.armed = world.copter().state.armed;
        if world.copter().state.contact == Contact::Airborne {
            // A copter configured to start flying is in GUIDED, holding.
            vehicle.core.mode = MODE_GUIDED;
            vehicle.guided = Guided::Stop;
        }
        Ok(vehicle)
    }

    fn kinematics(world: &World) -> Kinematics {
        let s = world.copter().state;
        Kinematics {
            pos_m: s.pos_m,
            vel_mps: s.vel_mps,
            yaw_rad: s.yaw_rad,
            yaw_rate_radps: s.yaw_rate_radps,
        }
    }

    fn landed_state(world: &World) -> apm::MavLandedState {
        match world.copter().state.landed_state {
            LandedState::OnGround => apm::MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            LandedState::InAir => apm::MavLandedState::MAV_LANDED_STATE_IN_AIR,
            LandedState::Takeoff => apm::MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            LandedState::Landing => apm::MavLandedState::MAV_LANDED_STATE_LANDING,
        }
    }

    fn is_landed(world: &World) -> bool {
        let s = world.copter().state;
        s.contact != Contact::Airborne && s.landed_state == LandedState::OnGround
    }

    fn is_flying(world: &World) -> bool {
        let s = world.copter().state;
        s.armed && matches!(s.landed_state, LandedState::InAir | LandedState::Takeoff)
    }

    pub(crate) fn handle(
        &mut self,
        from: &MavHeader,
        msg: &apm::MavMessage,
        t_s: f64,
        world: &mut World,
    ) {
        match self.core.route(from, msg, t_s, &COPTER_GROUPS) {
            Some(Inbound::SetMode(mode)) => {
                let result = self.set_mode(mode, t_s, world);
                self.core
                    .ack(from, apm::MavCmd::MAV_CMD_DO_SET_MODE, result);
            }
            Some(Inbound::Arm { force }) => {
                let result = self.arm(force, t_s, world);
                self.core
                    .ack(from, apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, result);
            }
            Some(Inbound::Disarm { force }) => {
                let result = self.disarm(force, world);
                self.core
                    .ack(from, apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, result);
            }
            Some(Inbound::Command(cmd)) => self.command_long(from, &cmd, t_s, world),
            Some(Inbound::Setpoint(sp)) => self.setpoint(sp, t_s, world),
            None => {}
        }
    }

    fn set_mode(&mut self, mode: u32, t_s: f64, world: &World) -> apm::MavResult {
        let change = self.core.set_mode(mode, &KNOWN_MODES);
        if change == ModeChange::Changed {
            self.guided = Guided::None;
            self.pending = None;
            if Self::is_flying(world) {
                match mode {
                    // GUIDED's init and the pilot-less manual modes stop and hold.
                    MODE_GUIDED | MODE_STABILIZE | MODE_LOITER | MODE_BRAKE => {
                        self.guided = Guided::Stop;
                        self.pending = Some(CopterCommand::Guided(GuidedTarget::hold()));
                    }
                    MODE_RTL => {
                        // ModeRTL::init → build_path → compute_return_target
                        // reads home once: a home moved later is not flown to.
                        let here = world.copter().state.pos_m;
                        self.rtl_target_m = match self.home {
                            Some(home) => home.pos_m - self.core.gps_error_m(t_s),
                            None => here,
                        };
                        let target = self.rtl_target_m;
                        self.pending = Some(CopterCommand::Guided(GuidedTarget {
                            pos_m: Some(Vector3::new(target.x, target.y, here.z)),
                            vel_mps: Vector3::zeros(),
                            accel_mps2: Vector3::zeros(),
                            yaw: YawTarget::FaceTravel,
                        }));
                    }
                    _ => {}
                }
            }
        }
        change.result()
    }

    /// Commands other than mode and arming.
    fn command_long(&mut self, from: &MavHeader, cmd: &Command, t_s: f64, world: &mut World) {
        use apm::MavCmd::*;
        use apm::MavResult::*;
        let p = cmd.params;
        let result = match cmd.command {
            MAV_CMD_NAV_TAKEOFF => {
                let altitude_m = f64::from(p[6]);
                let refusal = if self.core.mode != MODE_GUIDED {
                    Some("Takeoff: not in GUIDED".to_string())
                } else {
                    world
                        .copter()
                        .check_takeoff(altitude_m)
                        .err()
                        .map(|e| e.to_string())
                };
                match refusal {
                    Some(why) => {
                        self.core
                            .statustext(apm::MavSeverity::MAV_SEVERITY_WARNING, &why);
                        MAV_RESULT_FAILED
                    }
                    None => {
                        // Latched now; the next step's Idle keeps it climbing.
                        world.step(
                            crate::physics::RoverCommand::STOP,
                            CopterCommand::Takeoff { altitude_m },
                            0.0,
                        );
                        self.guided = Guided::None;
                        self.pending = None;
                        MAV_RESULT_ACCEPTED
                    }
                }
            }
            MAV_CMD_NAV_LAND => self.set_mode(MODE_LAND, t_s, world),
            MAV_CMD_NAV_RETURN_TO_LAUNCH => self.set_mode(MODE_RTL, t_s, world),
            MAV_CMD_DO_SET_HOME => self.do_set_home(cmd, t_s, world),
            _ => {
                let kin = Self::kinematics(world);
                let landed = Self::landed_state(world);
                let battery = &self.battery;
                let home = self.home;
                self.core.common_command(
                    from,
                    cmd,
                    t_s,
                    &COPTER_STREAMS,
                    &mut |core, id| match id {
                        apm::BATTERY_STATUS_DATA::ID => Some(battery_status(battery)),
                        apm::HOME_POSITION_DATA::ID => home_position(core, home, t_s),
                        _ => core.telemetry(id, t_s, &kin, landed),
                    },
                );
                return;
            }
        };
        self.core.ack(from, cmd.command, result);
    }

    /// Disarm: refused while flying unless forced (ArduPilot's 21196).
    fn disarm(&mut self, force: f32, world: &mut World) -> apm::MavResult {
        if Self::is_landed(world) || force == FORCE_DISARM_MAGIC {
            world.disarm_copter();
            self.core.armed = false;
            self.guided = Guided::None;
            self.pending = None;
            apm::MavResult::MAV_RESULT_ACCEPTED
        } else {
            self.core.statustext(
                apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                "Disarm: vehicle is flying",
            );
            apm::MavResult::MAV_RESULT_FAILED
        }
    }

    fn arm(&mut self, force: f32, t_s: f64, world: &mut World) -> apm::MavResult {
        if let Some(result) = self.core.arm_precheck(force, t_s) {
            return result;
        }
        if let (Some(check), false) = (self.core.prearm_failure.clone(), force == FORCE_ARM_MAGIC) {
            self.core.statustext(
                apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!("PreArm: {check}"),
            );
            return apm::MavResult::MAV_RESULT_FAILED;
        }
        if matches!(self.core.mode, MODE_RTL | MODE_LAND | MODE_BRAKE) {
            self.core.statustext(
                apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                "Arm: Mode not armable",
            );
            return apm::MavResult::MAV_RESULT_FAILED;
        }
        match world.arm_copter() {
            Ok(()) => {
                self.core.armed = true;
                self.landed_armed_s = 0.0;
                // AP_Arming_Copter::arm: home moves to where it arms unless
                // a ground station locked it (DO_SET_HOME).
                if self.core.ekf_ready(t_s) && !self.home.is_some_and(|h| h.locked) {
                    self.home = Some(Home {
                        pos_m: self.ekf_position_m(t_s, world),
                        locked: false,
                    });
                }
                self.guided = Guided::None;
                self.pending = None;
                apm::MavResult::MAV_RESULT_ACCEPTED
            }
            Err(e) => {
                self.core.statustext(
                    apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                    &format!("Arm: {e}"),
                );
                apm::MavResult::MAV_RESULT_FAILED
            }
        }
    }

    /// GUIDED's `init`: stop (zero velocity, heading held).
    fn stop(&mut self, t_s: f64) {
        self.guided = Guided::Stop;
        self.setpoint_s = t_s;
        self.pending = Some(CopterCommand::Guided(GuidedTarget::hold()));
    }

    fn setpoint(&mut self, sp: &apm::SET_POSITION_TARGET_LOCAL_NED_DATA, t_s: f64, world: &World) {
        if self.core.mode != MODE_GUIDED {
            self.core.counters.setpoints_ignored += 1;
            return;
        }
        let mask = sp.type_mask.bits();
        if !supported_local_frame(sp.coordinate_frame) {
            self.core.counters.setpoints_ignored += 1;
            self.stop(t_s);
            return;
        }
        if !setpoint_is_finite(sp, mask) {
            // The firmware refuses an insane vector by stopping.
            self.core.counters.non_finite_setpoints += 1;
            self.stop(t_s);
            return;
        }
        // Any bit of a group ignores the group (ArduCopter's bitwise tests).
        let pos_ignore = mask & POS_IGNORE != 0;
        let vel_ignore = mask & VEL_IGNORE != 0;
        let acc_ignore = mask & ACC_IGNORE != 0;
        let yaw_ignore = mask & YAW_IGNORE != 0;
        let yaw_rate_ignore = mask & YAW_RATE_IGNORE != 0;
        if mask & FORCE_SET != 0 && !acc_ignore {
            self.core.counters.setpoints_ignored += 1;
            self.stop(t_s);
            return;
        }
        // The sub-modes GUIDED has for SET_POSITION_TARGET_LOCAL_NED.
        let usable = match (pos_ignore, vel_ignore, acc_ignore) {
            (false, false, _) | (true, false, _) => true,
            (false, true, true) => true,
            // Acceleration only (not reproduced), position + acceleration,
            // or nothing at all.
            _ => false,
        };
        if !usable {
            self.core.counters.setpoints_ignored += 1;
            self.stop(t_s);
            return;
        }
        let state = world.copter().state;
        let body = matches!(
            sp.coordinate_frame,
            apm::MavFrame::MAV_FRAME_BODY_NED | apm::MavFrame::MAV_FRAME_BODY_OFFSET_NED
        );
        let to_world = |v_ned: Vector3<f64>| {
            if body {
                body_frd_to_enu(v_ned, state.yaw_rad)
            } else {
                ned_to_enu(v_ned)
            }
        };
        let ned = |x: f32, y: f32, z: f32| Vector3::new(f64::from(x), f64::from(y), f64::from(z));
        // A local target is a point of the EKF's frame: with a GPS error e
        // the copter believes it is at truth + e, so it really goes to
        // target − e (offset targets are relative to where it is: no shift).
        let gps_error_m = self.core.gps_error_m(t_s);
        let pos_m = (!pos_ignore).then(|| {
            let p = to_world(ned(sp.x, sp.y, sp.z));
            match sp.coordinate_frame {
                apm::MavFrame::MAV_FRAME_LOCAL_NED => self.core.origin_enu_m + p - gps_error_m,
                _ => state.pos_m + p,
            }
        });
        let vel_mps = if vel_ignore {
            Vector3::zeros()
        } else {
            to_world(ned(sp.vx, sp.vy, sp.vz))
        };
        let accel_mps2 = if acc_ignore {
            Vector3::zeros()
        } else {
            to_world(ned(sp.afx, sp.afy, sp.afz))
        };
        // Clockwise NED rates are counter-clockwise ENU ones with a sign.
        let rate_radps = if yaw_rate_ignore {
            0.0
        } else {
            -f64::from(sp.yaw_rate)
        };
        let yaw = if !yaw_ignore {
            let yaw_ned = f64::from(sp.yaw);
            let yaw_rad = if body {
                wrap_angle_rad(state.yaw_rad - yaw_ned)
            } else {
                yaw_flip(yaw_ned)
            };
            YawTarget::Angle {
                yaw_rad,
                rate_radps,
            }
        } else if !yaw_rate_ignore {
            YawTarget::Rate(rate_radps)
        } else {
            YawTarget::FaceTravel
        };
        self.guided = Guided::Target { timed_out: false };
        self.setpoint_s = t_s;
        self.pending = Some(CopterCommand::Guided(GuidedTarget {
            pos_m,
            vel_mps,
            accel_mps2,
            yaw,
        }));
    }

    /// The physics command for the next step.
    pub(crate) fn command(&mut self, t_s: f64, world: &World) -> CopterCommand {
        let state = world.copter().state;
        if !state.armed {
            self.pending = None;
            return CopterCommand::Idle;
        }
        let flying = Self::is_flying(world);
        match self.core.mode {
            MODE_LAND if flying => return CopterCommand::Land,
            MODE_RTL
                if flying && (self.rtl_target_m.xy() - state.pos_m.xy()).norm() < RTL_ARRIVED_M =>
            {
                return CopterCommand::Land;
            }
            MODE_GUIDED => {
                if let Guided::Target { timed_out: false } = self.guided {
                    if t_s - self.setpoint_s > self.core.guided_timeout_s {
                        self.guided = Guided::Target { timed_out: true };
                        self.pending = Some(CopterCommand::Timeout);
                    }
                }
            }
            _ => {}
        }
        self.pending.take().unwrap_or(CopterCommand::Idle)
    }

    /// Auto-disarm after the physics step: LAND / RTL once the motors have
    /// spooled down after ON_GROUND, otherwise DISARM_DELAY later.
    pub(crate) fn after_step(&mut self, dt_s: f64, world: &mut World) {
        let state = world.copter().state;
        self.battery
            .step(world.copter().thrust_ratio(), state.armed, dt_s);
        self.core.power = power_reading(&self.battery);
        self.core.armed = state.armed;
        // Spooling up for a take-off is not idling on the ground.
        if !state.armed || !Self::is_landed(world) || world.copter().taking_off() {
            self.landed_armed_s = 0.0;
            return;
        }
        self.landed_armed_s += dt_s;
        let spool_down_s = world.copter().params.spool_down_s;
        let delay_s = if matches!(self.core.mode, MODE_LAND | MODE_RTL) {
            spool_down_s
        } else {
            self.disarm_delay_s + spool_down_s
        };
        if self.landed_armed_s >= delay_s {
            world.disarm_copter();
            self.core.armed = false;
            self.guided = Guided::None;
            self.pending = None;
        }
    }

    /// The GCS failsafe as Copter::failsafe_gcs_check and
    /// failsafe_gcs_on_event (ArduCopter/events.cpp) take it, with
    /// FS_OPTIONS at its default (16: continue in pilot-controlled modes):
    /// disarmed, "GCS Failsafe" only; landed, disarm ("GCS Failsafe -
    /// Disarming"); STABILIZE / LOITER / BRAKE carry on ("GCS Failsafe -
    /// Continuing Pilot Control"); otherwise (GUIDED, RTL, LAND) "GCS
    /// Failsafe" and RTL or LAND. "GCS Failsafe Cleared" when the ground
    /// station is heard again; the mode stays.
    pub(crate) fn gcs_failsafe(&mut self, t_s: f64, world: &mut World) {
        let Some(lost) = self.core.gcs_link_lost(t_s) else {
            return;
        };
        let warning = apm::MavSeverity::MAV_SEVERITY_WARNING;
        if !lost {
            if self.gcs_failsafe {
                self.gcs_failsafe = false;
                self.core.statustext(warning, GCS_FAILSAFE_CLEARED);
            }
            return;
        }
        if self.gcs_failsafe {
            return;
        }
        self.gcs_failsafe = true;
        if !self.core.armed {
            self.core.statustext(warning, GCS_FAILSAFE);
        } else if Self::is_landed(world) {
            world.disarm_copter();
            self.core.armed = false;
            self.guided = Guided::None;
            self.pending = None;
            self.core
                .statustext(warning, &format!("{GCS_FAILSAFE} - Disarming"));
        } else if matches!(self.core.mode, MODE_STABILIZE | MODE_LOITER | MODE_BRAKE) {
            self.core.statustext(
                warning,
                &format!("{GCS_FAILSAFE} - Continuing Pilot Control"),
            );
        } else {
            self.core.statustext(warning, GCS_FAILSAFE);
            let mode = match self.fs_gcs_action {
                GcsFailsafeAction::Rtl => MODE_RTL,
                GcsFailsafeAction::Land => MODE_LAND,
            };
            self.set_mode(mode, t_s, world);
        }
    }

    /// Queues the heartbeat and the due telemetry.
    pub(crate) fn emit(&mut self, t_s: f64, world: &World) {
        self.core.emit_heartbeat_and_origin(t_s, MODE_GUIDED);
        if self.home.is_none() && self.core.ekf_ready(t_s) {
            // Copter::update_home_from_EKF: home at the first position fix.
            self.home = Some(Home {
                pos_m: self.ekf_position_m(t_s, world),
                locked: false,
            });
        }
        let kin = Self::kinematics(world);
        let landed = Self::landed_state(world);
        for id in self.core.due_streams(t_s) {
            let m = match id {
                apm::BATTERY_STATUS_DATA::ID => Some(battery_status(&self.battery)),
                apm::HOME_POSITION_DATA::ID => home_position(&self.core, self.home, t_s),
                _ => self.core.telemetry(id, t_s, &kin, landed),
            };
            if let Some(m) = m {
                self.core.push(m);
            }
        }
    }

    /// The flight battery (ground truth of what it reports).
    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// Horizontal distance from home (in the EKF's frame) to where the
    /// copter truly is, m; `None` before home is set (for tests and logs).
    pub fn distance_from_home_m(&self, world: &World) -> Option<f64> {
        self.home
            .map(|h| (world.copter().state.pos_m.xy() - h.pos_m.xy()).norm())
    }

    /// Home in the world's geodetic frame (the datum mapping every
    /// position message uses); `None` before it is set.
    pub fn home(&self) -> Option<crate::config::Geodetic> {
        self.home.map(|h| self.core.datum.offset(h.pos_m))
    }

    /// Where the EKF believes the copter is (world ENU, m): the truth plus
    /// its GPS error, as a local target reads it.
    fn ekf_position_m(&mut self, t_s: f64, world: &World) -> Vector3<f64> {
        world.copter().state.pos_m + self.core.gps_error_m(t_s)
    }

    /// MAV_CMD_DO_SET_HOME as GCS_MAVLINK::handle_command_do_set_home
    /// (GCS_Common.cpp) and Copter::set_home take it: param1 = 1, or x = y
    /// = 0, is the current position; param1 other than 0 / 1 FAILED; a bad
    /// latitude / longitude, a NaN or out-of-range altitude or a frame other
    /// than the global ones DENIED; without an EKF origin, more than 50 km
    /// from it, or a terrain altitude (no terrain here) FAILED. COMMAND_LONG
    /// carries lat / lon (degrees) in params 5 / 6 in MAV_FRAME_GLOBAL, as
    /// ArduPilot converts it (param × 1e7); COMMAND_INT x / y exactly. An
    /// accepted home is locked: arming no longer moves it.
    fn do_set_home(&mut self, cmd: &Command, t_s: f64, world: &World) -> apm::MavResult {
        use apm::MavFrame::*;
        use apm::MavResult::*;
        let p = cmd.params;
        let to_e7 = |deg: f32| {
            if deg.is_nan() {
                0
            } else {
                (f64::from(deg) * 1e7) as i32
            }
        };
        let (frame, x, y) =
            cmd.int_location
                .unwrap_or((MAV_FRAME_GLOBAL, to_e7(p[4]), to_e7(p[5])));
        if p[0] == 1.0 || (x == 0 && y == 0) {
            if !self.core.ekf_ready(t_s) {
                return MAV_RESULT_FAILED;
            }
            self.home = Some(Home {
                pos_m: self.ekf_position_m(t_s, world),
                locked: true,
            });
            return MAV_RESULT_ACCEPTED;
        }
        if p[0] != 0.0 {
            return MAV_RESULT_FAILED;
        }
        let alt_m = f64::from(p[6]);
        let lat_ok = x.unsigned_abs() <= 900_000_000;
        let lon_ok = y.unsigned_abs() <= 1_800_000_000;
        if !lat_ok || !lon_ok || alt_m.is_nan() || alt_m.abs() > LOCATION_ALT_MAX_M {
            return MAV_RESULT_DENIED;
        }
        let alt_amsl_m = match frame {
            MAV_FRAME_GLOBAL | MAV_FRAME_GLOBAL_INT => Some(alt_m),
            MAV_FRAME_GLOBAL_RELATIVE_ALT | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => self
                .home
                .map(|h| self.core.datum.offset(h.pos_m).alt_m + alt_m),
            // A terrain altitude needs terrain data to become absolute.
            MAV_FRAME_GLOBAL_TERRAIN_ALT | MAV_FRAME_GLOBAL_TERRAIN_ALT_INT => None,
            _ => return MAV_RESULT_DENIED,
        };
        let Some(alt_amsl_m) = alt_amsl_m else {
            return MAV_RESULT_FAILED;
        };
        let geo = crate::config::Geodetic {
            lat_deg: f64::from(x) * 1e-7,
            lon_deg: f64::from(y) * 1e-7,
            alt_m: alt_amsl_m,
        };
        let pos_m = self.core.datum.enu_to(&geo);
        let from_origin_m = (pos_m - self.core.origin_enu_m).xy().norm();
        if !self.core.ekf_ready(t_s) || from_origin_m > EKF_ORIGIN_MAX_DIST_M {
            return MAV_RESULT_FAILED;
        }
        self.home = Some(Home {
            pos_m,
            locked: true,
        });
        MAV_RESULT_ACCEPTED
    }
}

/// HOME_POSITION as GCS_MAVLINK::send_home_position (GCS_Common.cpp)
/// sends it: latitude / longitude × 1e7 and altitude in mm AMSL through the
/// world datum (GLOBAL_POSITION_INT's mapping), x / y / z home in the local
/// NED frame of the EKF origin, q unknown (NaN), no approach vector. The
/// reporting bias (`position_bias_m`) is not on it: home is the EKF's.
fn home_position(core: &Core, home: Option<Home>, t_s: f64) -> Option<apm::MavMessage> {
    let home = home?;
    let geo = core.datum.offset(home.pos_m);
    let local = super::enu_to_ned(home.pos_m - core.origin_enu_m);
    Some(apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA {
        latitude: (geo.lat_deg * 1e7).round() as i32,
        longitude: (geo.lon_deg * 1e7).round() as i32,
        altitude: (geo.alt_m * 1000.0).round() as i32,
        x: local.x as f32,
        y: local.y as f32,
        z: local.z as f32,
        q: [f32::NAN; 4],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: (t_s.max(0.0) * 1e6) as u64,
    }))
}

/// SYS_STATUS's battery fields, as ArduPilot fills them
/// (GCS_MAVLINK::send_sys_status: mV, cA, %).
fn power_reading(battery: &Battery) -> PowerReading {
    PowerReading {
        voltage_mv: (battery.voltage_v() * 1000.0)
            .round()
            .clamp(0.0, u16::MAX as f64) as u16,
        current_ca: current_ca(battery),
        remaining_pct: battery.remaining_pct().min(100) as i8,
    }
}

/// The current in cA, clamped to ±INT16_MAX as ArduPilot does.
fn current_ca(battery: &Battery) -> i16 {
    (battery.current_a() * 100.0).clamp(-(i16::MAX as f64), i16::MAX as f64) as i16
}

/// BATTERY_STATUS of battery 0 as GCS_MAVLINK::send_battery_status
/// (libraries/GCS_MAVLink/GCS_Common.cpp) sends it for a monitor without
/// cell voltages: the pack voltage in voltages[0] (the rest UINT16_MAX),
/// energy in hJ (Wh × 36), temperature unknown (INT16_MAX), no time left
/// estimate (0), charge state OK (no battery failsafe here).
fn battery_status(battery: &Battery) -> apm::MavMessage {
    const MAX_CELL_MV: f64 = 65_534.0;
    let mut voltages = [u16::MAX; 10];
    let mut left_mv = battery.voltage_v() * 1000.0;
    for cell in voltages.iter_mut() {
        if left_mv < 0.001 {
            break;
        }
        *cell = left_mv.min(MAX_CELL_MV) as u16;
        left_mv -= MAX_CELL_MV;
    }
    apm::MavMessage::BATTERY_STATUS(apm::BATTERY_STATUS_DATA {
        current_consumed: battery.consumed_mah() as i32,
        energy_consumed: (battery.consumed_wh() * 36.0) as i32,
        temperature: i16::MAX,
        voltages,
        current_battery: current_ca(battery),
        id: 0,
        battery_function: apm::MavBatteryFunction::MAV_BATTERY_FUNCTION_UNKNOWN,
        mavtype: apm::MavBatteryType::MAV_BATTERY_TYPE_UNKNOWN,
        battery_remaining: battery.remaining_pct().min(100) as i8,
        time_remaining: 0,
        charge_state: apm::MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
        voltages_ext: [0; 4],
        mode: apm::MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
        fault_bitmask: apm::MavBatteryFault::empty(),
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Sim;
    use super::*;
    use crate::config::VehicleId;
    use apm::MavCmd::*;
    use apm::MavResult::*;

    const UAV: VehicleId = VehicleId::Uav;

    fn takeoff(altitude_m: f32) -> apm::MavMessage {
        command_long(
            MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude_m],
        )
    }

    fn ready_sim() -> Sim {
        let mut sim = Sim::new(&SimConfig {
            ekf_delay_s: 0.5,
            ..SimConfig::default()
        })
        .expect("sim");
        run(&mut sim, UAV, 1.0);
        sim
    }

    fn send(sim: &mut Sim, msg: apm::MavMessage) -> Vec<apm::MavMessage> {
        sim.receive(UAV, &GCS, &msg);
        sim.drain(UAV)
    }

    fn flying_sim() -> Sim {
        flying(ready_sim())
    }

    /// `sim` armed in GUIDED and taken off to 2 m, IN_AIR.
    fn flying(mut sim: Sim) -> Sim {
        assert_eq!(
            acks(&send(&mut sim, set_mode(MODE_GUIDED)), MAV_CMD_DO_SET_MODE),
            vec![MAV_RESULT_ACCEPTED]
        );
        assert_eq!(
            acks(
                &send(&mut sim, arm(true, 0.0)),
                MAV_CMD_COMPONENT_ARM_DISARM
            ),
            vec![MAV_RESULT_ACCEPTED]
        );
        assert_eq!(
            acks(&send(&mut sim, takeoff(2.0)), MAV_CMD_NAV_TAKEOFF),
            vec![MAV_RESULT_ACCEPTED]
        );
        run(&mut sim, UAV, 6.0);
        assert_eq!(sim.world().copter().state.landed_state, LandedState::InAir);
        sim
    }

    fn battery_messages(
        out: &[apm::MavMessage],
    ) -> (Vec<apm::BATTERY_STATUS_DATA>, Vec<apm::SYS_STATUS_DATA>) {
        let mut batteries = Vec::new();
        let mut statuses = Vec::new();
        for m in out {
            match m {
                apm::MavMessage::BATTERY_STATUS(b) => batteries.push(b.clone()),
                apm::MavMessage::SYS_STATUS(s) => statuses.push(s.clone()),
                _ => {}
            }
        }
        (batteries, statuses)
    }

    /// GIVEN a copter with a 1000 mAh pack, BATTERY_STATUS and SYS_STATUS
    /// asked for at 1 Hz WHEN it hovers for a minute THEN both report the
    /// hover current (15 A = 1500 cA), BATTERY_STATUS the charge drawn
    /// (≈ 250 mAh a minute), the energy in hJ, the pack voltage in
    /// voltages[0] and 100 × (1 − consumed / capacity) left, the same
    /// voltage and percentage SYS_STATUS gives; disarmed it draws the idle
    /// current.
    #[test]
    fn battery_status_and_sys_status_report_the_pack_as_arducopter_does() {
        let mut config = SimConfig {
            ekf_delay_s: 0.5,
            ..SimConfig::default()
        };
        config.uav_battery.capacity_mah = Some(1000.0);
        let mut sim = Sim::new(&config).expect("sim");
        send(&mut sim, interval(apm::BATTERY_STATUS_DATA::ID, 1e6));
        send(&mut sim, interval(apm::SYS_STATUS_DATA::ID, 1e6));
        let out = run(&mut sim, UAV, 1.0);
        let (batteries, statuses) = battery_messages(&out);
        let idle_ca = (crate::physics::battery::DEFAULT_IDLE_CURRENT_A * 100.0) as i16;
        assert_eq!(batteries.last().expect("battery").current_battery, idle_ca);
        assert_eq!(statuses.last().expect("status").current_battery, idle_ca);
        let mut sim = flying(sim);
        let drawn_before = sim.copter.battery().consumed_mah();
        let out = run(&mut sim, UAV, 60.0);
        let drawn = sim.copter.battery().consumed_mah() - drawn_before;
        assert!(
            (drawn - 250.0).abs() < 3.0,
            "{drawn} mAh in a minute of hover"
        );
        let (batteries, statuses) = battery_messages(&out);
        assert!(batteries.len() >= 59 && statuses.len() >= 59);
        let b = batteries.last().expect("battery");
        let st = statuses.last().expect("status");
        assert!(
            (b.current_battery - 1500).abs() <= 10,
            "{}",
            b.current_battery
        );
        assert_eq!(st.current_battery, b.current_battery);
        assert_eq!(b.id, 0);
        let consumed = b.current_consumed;
        assert!(consumed > 250 && consumed < 300, "{consumed}");
        let remaining = (100.0 * (1.0 - f64::from(consumed) / 1000.0)) as i8;
        assert!(
            (b.battery_remaining - remaining).abs() <= 1,
            "{}",
            b.battery_remaining
        );
        assert_eq!(st.battery_remaining, b.battery_remaining);
        assert_eq!(b.voltages[0], st.voltage_battery);
        assert!(b.voltages[1..].iter().all(|v| *v == u16::MAX));
        assert!(
            st.voltage_battery < 12_100 && st.voltage_battery > 11_900,
            "{}",
            st.voltage_battery
        );
        // hJ = Wh × 36; about 12 V × 0.27 Ah.
        let wh = f64::from(b.energy_consumed) / 36.0;
        assert!(
            (wh - f64::from(consumed) * 1e-3 * 12.2).abs() < 0.2,
            "{wh} Wh"
        );
    }

    /// GIVEN a copter WHEN a ground station asks for the EXTRA3 group
    /// THEN BATTERY_STATUS streams (where ArduCopter puts it); the
    /// EXTENDED_STATUS group brings SYS_STATUS only. GIVEN the default
    /// (endless) battery THEN SYS_STATUS still says 12.6 V and 100 %.
    #[test]
    fn battery_status_is_in_the_extra3_group_and_the_default_pack_is_full() {
        let stream = |group| {
            apm::MavMessage::REQUEST_DATA_STREAM(apm::REQUEST_DATA_STREAM_DATA {
                req_message_rate: 2,
                target_system: 1,
                target_component: 1,
                req_stream_id: group,
                start_stop: 1,
            })
        };
        let mut sim = ready_sim();
        send(
            &mut sim,
            stream(apm::MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS),
        );
        let (batteries, statuses) = battery_messages(&run(&mut sim, UAV, 1.0));
        assert!(batteries.is_empty() && !statuses.is_empty());
        let st = statuses.last().expect("status");
        assert_eq!((st.voltage_battery, st.battery_remaining), (12_600, 100));
        send(&mut sim, stream(apm::MavDataStream::MAV_DATA_STREAM_EXTRA3));
        let (batteries, _) = battery_messages(&run(&mut sim, UAV, 1.0));
        assert!(batteries.len() >= 2, "{}", batteries.len());
        assert_eq!(batteries[0].battery_remaining, 100);
    }

    fn command_int(
        command: apm::MavCmd,
        frame: apm::MavFrame,
        param1: f32,
        lat_e7: i32,
        lon_e7: i32,
        alt_m: f32,
    ) -> apm::MavMessage {
        apm::MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
            param1,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            x: lat_e7,
            y: lon_e7,
            z: alt_m,
            command,
            target_system: 1,
            target_component: 1,
            frame,
            current: 0,
            autocontinue: 0,
        })
    }

    fn homes(out: &[apm::MavMessage]) -> Vec<apm::HOME_POSITION_DATA> {
        out.iter()
            .filter_map(|m| match m {
                apm::MavMessage::HOME_POSITION(h) => Some(h.clone()),
                _ => None,
            })
            .collect()
    }

    fn request_home() -> apm::MavMessage {
        command_long(
            MAV_CMD_REQUEST_MESSAGE,
            [
                apm::HOME_POSITION_DATA::ID as f32,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        )
    }

    /// The geodetic point `enu_m` from the copter's EKF origin, × 1e7.
    fn from_origin_e7(sim: &Sim, enu_m: [f64; 3]) -> (i32, i32, crate::config::Geodetic) {
        let geo = sim.copter.core.origin_geo.offset(Vector3::from(enu_m));
        (
            (geo.lat_deg * 1e7).round() as i32,
            (geo.lon_deg * 1e7).round() as i32,
            geo,
        )
    }

    /// HOME_POSITION in the copter's local NED frame, m.
    fn home_local(sim: &mut Sim) -> Vector3<f64> {
        let h = homes(&send(sim, request_home()))
            .pop()
            .expect("HOME_POSITION");
        Vector3::new(f64::from(h.x), f64::from(h.y), f64::from(h.z))
    }

    /// GIVEN a copter before its EKF origin THEN it has no home (the
    /// request FAILS, DO_SET_HOME FAILS). WHEN the origin is set THEN home
    /// is where it stands; WHEN it flies 6 m east, lands and arms again
    /// THEN home moved to where it armed (AP_Arming_Copter::arm); WHEN a
    /// ground station sets home (locked) THEN the next arming keeps it.
    #[test]
    fn home_is_set_with_the_origin_moved_at_arming_and_kept_once_locked() {
        let mut sim = Sim::new(&SimConfig {
            ekf_delay_s: 0.5,
            ..SimConfig::default()
        })
        .expect("sim");
        assert_eq!(
            acks(&send(&mut sim, request_home()), MAV_CMD_REQUEST_MESSAGE),
            vec![MAV_RESULT_FAILED]
        );
        let here = command_long(MAV_CMD_DO_SET_HOME, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            acks(&send(&mut sim, here), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_FAILED]
        );
        run(&mut sim, UAV, 1.0);
        let out = send(&mut sim, request_home());
        assert_eq!(
            acks(&out, MAV_CMD_REQUEST_MESSAGE),
            vec![MAV_RESULT_ACCEPTED]
        );
        let h = homes(&out).pop().expect("HOME_POSITION");
        // On the rover's platform, above the origin (set at ground level).
        let stands = local_ned(&sim);
        let (lat, lon, geo) = from_origin_e7(&sim, [stands.y, stands.x, -stands.z]);
        assert_eq!((h.latitude, h.longitude), (lat, lon));
        assert_eq!(h.altitude, (geo.alt_m * 1000.0).round() as i32);
        let local = Vector3::new(f64::from(h.x), f64::from(h.y), f64::from(h.z));
        assert!((local - stands).norm() < 1e-3, "{local:?}");
        // Fly 6 m east, land, disarm.
        let mut sim = flying(sim);
        for _ in 0..60 {
            send(&mut sim, setpoint(LOCAL, 1479, [0.0, 1.0, 0.0], 0.0));
            run(&mut sim, UAV, 0.1);
        }
        send(&mut sim, set_mode(MODE_LAND));
        run(&mut sim, UAV, 20.0);
        assert!(!sim.world().copter().state.armed);
        let landed_east = local_ned(&sim).y;
        assert!(landed_east > 5.0, "{landed_east}");
        assert!(
            home_local(&mut sim).y.abs() < 1e-3,
            "home stays until it arms"
        );
        send(&mut sim, set_mode(MODE_GUIDED));
        send(&mut sim, arm(true, 0.0));
        let home = home_local(&mut sim);
        assert!((home.y - landed_east).abs() < 0.01, "{home:?}");
        // Locked: a set home survives arming.
        let (lat, lon, _) = from_origin_e7(&sim, [0.0, 3.0, 0.0]);
        let set = command_int(
            MAV_CMD_DO_SET_HOME,
            apm::MavFrame::MAV_FRAME_GLOBAL_INT,
            0.0,
            lat,
            lon,
            584.0,
        );
        assert_eq!(
            acks(&send(&mut sim, set), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_ACCEPTED]
        );
        send(&mut sim, arm(false, 0.0));
        send(&mut sim, arm(true, 0.0));
        assert!(sim.armed(UAV));
        let home = home_local(&mut sim);
        assert!(
            (home.x - 3.0).abs() < 0.01 && home.y.abs() < 0.01,
            "{home:?}"
        );
    }

    /// GIVEN a copter with its origin WHEN DO_SET_HOME comes by COMMAND_INT
    /// (x / y = lat / lon × 1e7, z m) THEN it is ACCEPTED and HOME_POSITION
    /// gives exactly that point, in the local frame too; by COMMAND_LONG
    /// (params 5 / 6 degrees) too, to the f32 precision ArduPilot has; a
    /// relative altitude is above the old home; param1 = 1 is here; a
    /// local frame, a latitude past 90° or NaN altitude DENIED, param1 = 2
    /// or 60 km away FAILED; HOME_POSITION streams on SET_MESSAGE_INTERVAL.
    #[test]
    fn do_set_home_by_command_int_and_command_long_moves_home() {
        use apm::MavFrame::*;
        let mut sim = ready_sim();
        let (lat, lon, _) = from_origin_e7(&sim, [5.0, 3.0, 0.0]);
        let set = command_int(
            MAV_CMD_DO_SET_HOME,
            MAV_FRAME_GLOBAL_INT,
            0.0,
            lat,
            lon,
            600.0,
        );
        assert_eq!(
            acks(&send(&mut sim, set), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_ACCEPTED]
        );
        let h = homes(&send(&mut sim, request_home())).pop().expect("home");
        assert!((h.latitude - lat).abs() <= 1 && (h.longitude - lon).abs() <= 1);
        assert_eq!(h.altitude, 600_000);
        let origin_alt_m = sim.copter.core.origin_geo.alt_m;
        let z = -(600.0 - origin_alt_m);
        assert!((f64::from(h.x) - 3.0).abs() < 0.01 && (f64::from(h.y) - 5.0).abs() < 0.01);
        assert!((f64::from(h.z) - z).abs() < 0.01, "{}", h.z);
        // Relative altitude: 10 m above the home just set.
        let set = command_int(
            MAV_CMD_DO_SET_HOME,
            MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            0.0,
            lat,
            lon,
            10.0,
        );
        assert_eq!(
            acks(&send(&mut sim, set), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_ACCEPTED]
        );
        assert_eq!(homes(&send(&mut sim, request_home()))[0].altitude, 610_000);
        // COMMAND_LONG: degrees in f32 params 5 / 6, MAV_FRAME_GLOBAL.
        let (_, _, geo) = from_origin_e7(&sim, [-4.0, 2.0, 0.0]);
        let (p5, p6) = (geo.lat_deg as f32, geo.lon_deg as f32);
        let set = command_long(MAV_CMD_DO_SET_HOME, [0.0, 0.0, 0.0, 0.0, p5, p6, 590.0]);
        assert_eq!(
            acks(&send(&mut sim, set), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_ACCEPTED]
        );
        let h = homes(&send(&mut sim, request_home())).pop().expect("home");
        assert!((h.latitude - (f64::from(p5) * 1e7) as i32).abs() <= 1);
        assert!((h.longitude - (f64::from(p6) * 1e7) as i32).abs() <= 1);
        assert_eq!(h.altitude, 590_000);
        // param1 = 1: where it is now.
        let here = command_long(MAV_CMD_DO_SET_HOME, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            acks(&send(&mut sim, here), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_ACCEPTED]
        );
        assert!((home_local(&mut sim) - local_ned(&sim)).norm() < 1e-3);
        // Refusals, home unchanged.
        let (far_lat, far_lon, _) = from_origin_e7(&sim, [60_000.0, 0.0, 0.0]);
        for (msg, result) in [
            (
                command_int(
                    MAV_CMD_DO_SET_HOME,
                    MAV_FRAME_LOCAL_NED,
                    0.0,
                    lat,
                    lon,
                    600.0,
                ),
                MAV_RESULT_DENIED,
            ),
            (
                command_int(
                    MAV_CMD_DO_SET_HOME,
                    MAV_FRAME_GLOBAL_INT,
                    0.0,
                    910_000_000,
                    lon,
                    600.0,
                ),
                MAV_RESULT_DENIED,
            ),
            (
                command_int(
                    MAV_CMD_DO_SET_HOME,
                    MAV_FRAME_GLOBAL_INT,
                    0.0,
                    lat,
                    lon,
                    f32::NAN,
                ),
                MAV_RESULT_DENIED,
            ),
            (
                command_int(
                    MAV_CMD_DO_SET_HOME,
                    MAV_FRAME_GLOBAL_INT,
                    2.0,
                    lat,
                    lon,
                    600.0,
                ),
                MAV_RESULT_FAILED,
            ),
            (
                command_int(
                    MAV_CMD_DO_SET_HOME,
                    MAV_FRAME_GLOBAL_INT,
                    0.0,
                    far_lat,
                    far_lon,
                    600.0,
                ),
                MAV_RESULT_FAILED,
            ),
        ] {
            assert_eq!(
                acks(&send(&mut sim, msg), MAV_CMD_DO_SET_HOME),
                vec![result]
            );
        }
        assert!((home_local(&mut sim) - local_ned(&sim)).norm() < 1e-3);
        // Streamed at 2 Hz.
        send(&mut sim, interval(apm::HOME_POSITION_DATA::ID, 500_000.0));
        let n = homes(&run(&mut sim, UAV, 2.0)).len();
        assert!((4..=5).contains(&n), "{n}");
    }

    /// GIVEN a flying copter whose home is set 8 m east WHEN it goes to RTL
    /// and, on the way, home is moved 8 m north THEN it still returns to
    /// the home it had when RTL started and lands there (ArduCopter builds
    /// its return path once, in ModeRTL::init → build_path →
    /// compute_return_target), at its own altitude, while HOME_POSITION
    /// reports the new home.
    #[test]
    fn rtl_returns_to_the_home_it_started_with() {
        use apm::MavFrame::*;
        let mut sim = flying_sim();
        let start = local_ned(&sim);
        let (lat, lon, _) = from_origin_e7(&sim, [8.0, 0.0, 0.0]);
        let set = command_int(
            MAV_CMD_DO_SET_HOME,
            MAV_FRAME_GLOBAL_INT,
            0.0,
            lat,
            lon,
            584.0,
        );
        assert_eq!(
            acks(&send(&mut sim, set), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_ACCEPTED]
        );
        send(&mut sim, set_mode(MODE_RTL));
        run(&mut sim, UAV, 2.0);
        assert!(
            (local_ned(&sim).z - start.z).abs() < 0.1,
            "no climb to RTL_ALT"
        );
        let (lat, lon, _) = from_origin_e7(&sim, [0.0, 8.0, 0.0]);
        let set = command_int(
            MAV_CMD_DO_SET_HOME,
            MAV_FRAME_GLOBAL_INT,
            0.0,
            lat,
            lon,
            584.0,
        );
        assert_eq!(
            acks(&send(&mut sim, set), MAV_CMD_DO_SET_HOME),
            vec![MAV_RESULT_ACCEPTED]
        );
        run(&mut sim, UAV, 40.0);
        let s = sim.world().copter().state;
        assert!(!s.armed && s.landed_state == LandedState::OnGround);
        let landed = local_ned(&sim);
        assert!(
            (landed.y - 8.0).abs() < 0.6 && landed.x.abs() < 0.6,
            "{landed:?}"
        );
        assert!((home_local(&mut sim).x - 8.0).abs() < 0.01);
    }

    /// A config with FS_GCS on (5 s) and the origin after 0.5 s.
    fn fs_gcs_config(action: GcsFailsafeAction) -> SimConfig {
        SimConfig {
            ekf_delay_s: 0.5,
            fs_gcs_timeout_s: Some(crate::config::DEFAULT_FS_GCS_TIMEOUT_S),
            fs_gcs_action: action,
            ..SimConfig::default()
        }
    }

    /// Another ground station's system id: its HEARTBEATs do not count.
    const OTHER_GCS: MavHeader = MavHeader {
        system_id: 7,
        component_id: 190,
        sequence: 0,
    };

    /// GIVEN FS_GCS on with 5 s and a copter flying in GUIDED that hears the
    /// ground station WHEN only another system id's HEARTBEATs come on
    /// THEN 5 s after the ground station's last it says "GCS Failsafe",
    /// switches to RTL (not before) and lands at home; WHEN the ground
    /// station is heard again THEN "GCS Failsafe Cleared" and the mode stays.
    #[test]
    fn a_flying_copter_that_loses_its_ground_station_returns_home() {
        let mut sim = Sim::new(&fs_gcs_config(GcsFailsafeAction::Rtl)).expect("sim");
        run(&mut sim, UAV, 1.0);
        let mut sim = flying(sim);
        // Away from home first.
        for _ in 0..40 {
            sim.receive(UAV, &GCS, &gcs_heartbeat());
            send(&mut sim, setpoint(LOCAL, 1479, [0.0, 1.0, 0.0], 0.0));
            run(&mut sim, UAV, 0.1);
        }
        let mut out = Vec::new();
        for _ in 0..48 {
            sim.receive(UAV, &OTHER_GCS, &gcs_heartbeat());
            out.extend(run(&mut sim, UAV, 0.1));
        }
        assert_eq!(sim.copter.core.mode, MODE_GUIDED, "4.8 s: not yet");
        assert!(!texts(&out).iter().any(|t| t.contains(GCS_FAILSAFE)));
        let out = run(&mut sim, UAV, 0.5);
        assert_eq!(sim.copter.core.mode, MODE_RTL);
        assert_eq!(texts(&out), vec![GCS_FAILSAFE.to_string()]);
        run(&mut sim, UAV, 40.0);
        let s = sim.world().copter().state;
        assert!(!s.armed && s.landed_state == LandedState::OnGround);
        assert!(sim.copter.distance_from_home_m(sim.world()).expect("home") < 0.6);
        sim.receive(UAV, &GCS, &gcs_heartbeat());
        let out = run(&mut sim, UAV, 0.1);
        assert_eq!(texts(&out), vec![GCS_FAILSAFE_CLEARED.to_string()]);
        assert_eq!(sim.copter.core.mode, MODE_RTL);
    }

    /// GIVEN FS_GCS with the LAND action WHEN the flying copter loses the
    /// ground station THEN it lands where it is.
    #[test]
    fn the_land_action_lands_where_it_is() {
        // A timeout longer than the take-off.
        let mut sim = Sim::new(&SimConfig {
            fs_gcs_timeout_s: Some(10.0),
            ..fs_gcs_config(GcsFailsafeAction::Land)
        })
        .expect("sim");
        sim.receive(UAV, &GCS, &gcs_heartbeat());
        run(&mut sim, UAV, 1.0);
        let mut sim = flying(sim);
        sim.receive(UAV, &GCS, &gcs_heartbeat());
        run(&mut sim, UAV, 9.9);
        assert_eq!(sim.copter.core.mode, MODE_GUIDED);
        run(&mut sim, UAV, 0.2);
        assert_eq!(sim.copter.core.mode, MODE_LAND);
    }

    /// GIVEN FS_GCS on WHEN a disarmed copter loses the ground station THEN
    /// it only says "GCS Failsafe"; WHEN an armed copter still on the ground
    /// does THEN it disarms ("GCS Failsafe - Disarming", as
    /// should_disarm_on_failsafe has it); WHEN it flies in LOITER THEN it
    /// carries on (FS_OPTIONS 16); WHEN only another system id was ever
    /// heard, or FS_GCS is off (the default), THEN nothing happens.
    #[test]
    fn the_gcs_failsafe_spares_what_arducopter_spares() {
        let mut sim = Sim::new(&fs_gcs_config(GcsFailsafeAction::Rtl)).expect("sim");
        sim.receive(UAV, &GCS, &gcs_heartbeat());
        let out = run(&mut sim, UAV, 5.2);
        assert_eq!(texts(&out).last(), Some(&GCS_FAILSAFE.to_string()));
        assert_eq!(sim.copter.core.mode, MODE_STABILIZE);
        // Armed on the ground.
        sim.receive(UAV, &GCS, &gcs_heartbeat());
        send(&mut sim, set_mode(MODE_GUIDED));
        send(&mut sim, arm(true, 0.0));
        assert!(sim.armed(UAV));
        let out = run(&mut sim, UAV, 5.2);
        assert!(!sim.armed(UAV));
        assert!(texts(&out).contains(&format!("{GCS_FAILSAFE} - Disarming")));
        // Flying in LOITER (a timeout longer than the take-off).
        let mut sim = Sim::new(&SimConfig {
            fs_gcs_timeout_s: Some(10.0),
            ..fs_gcs_config(GcsFailsafeAction::Rtl)
        })
        .expect("sim");
        sim.receive(UAV, &GCS, &gcs_heartbeat());
        run(&mut sim, UAV, 1.0);
        let mut sim = flying(sim);
        sim.receive(UAV, &GCS, &gcs_heartbeat());
        send(&mut sim, set_mode(MODE_LOITER));
        let out = run(&mut sim, UAV, 10.2);
        assert!(texts(&out).contains(&format!("{GCS_FAILSAFE} - Continuing Pilot Control")));
        assert_eq!(sim.copter.core.mode, MODE_LOITER);
        assert!(sim.armed(UAV));
        // Never heard from the ground station's id, or FS_GCS off.
        for (config, from) in [
            (fs_gcs_config(GcsFailsafeAction::Rtl), OTHER_GCS),
            (
                SimConfig {
                    ekf_delay_s: 0.5,
                    ..SimConfig::default()
                },
                GCS,
            ),
        ] {
            let mut sim = Sim::new(&config).expect("sim");
            sim.receive(UAV, &from, &gcs_heartbeat());
            run(&mut sim, UAV, 1.0);
            let mut sim = flying(sim);
            let out = run(&mut sim, UAV, 10.0);
            assert_eq!(sim.copter.core.mode, MODE_GUIDED);
            assert!(!texts(&out).iter().any(|t| t.contains(GCS_FAILSAFE)));
        }
    }

    /// GIVEN a flying copter in RTL WHEN GUIDED setpoints come THEN they are
    /// ignored (counted) and it keeps returning home.
    #[test]
    fn rtl_ignores_guided_setpoints() {
        let mut sim = flying_sim();
        for _ in 0..30 {
            send(&mut sim, setpoint(LOCAL, 1479, [0.0, 1.0, 0.0], 0.0));
            run(&mut sim, UAV, 0.1);
        }
        send(&mut sim, set_mode(MODE_RTL));
        let ignored = sim.counters(UAV).setpoints_ignored;
        for _ in 0..100 {
            send(&mut sim, setpoint(LOCAL, 1479, [0.0, 2.0, 0.0], 0.0));
            run(&mut sim, UAV, 0.1);
        }
        assert_eq!(sim.counters(UAV).setpoints_ignored, ignored + 100);
        assert!(sim.copter.distance_from_home_m(sim.world()).expect("home") < 0.6);
    }

    #[test]
    fn arming_refused_before_the_ekf_origin_and_in_land() {
        let mut sim = Sim::new(&SimConfig::default()).expect("sim");
        let out = send(&mut sim, arm(true, 0.0));
        assert_eq!(
            acks(&out, MAV_CMD_COMPONENT_ARM_DISARM),
            vec![MAV_RESULT_FAILED]
        );
        assert_eq!(texts(&out), vec![PREARM_NO_POSITION.to_string()]);
        run(&mut sim, UAV, 2.5);
        send(&mut sim, set_mode(MODE_LAND));
        let out = send(&mut sim, arm(true, 0.0));
        assert_eq!(
            acks(&out, MAV_CMD_COMPONENT_ARM_DISARM),
            vec![MAV_RESULT_FAILED]
        );
        send(&mut sim, set_mode(MODE_GUIDED));
        let out = send(&mut sim, arm(true, 0.0));
        assert_eq!(
            acks(&out, MAV_CMD_COMPONENT_ARM_DISARM),
            vec![MAV_RESULT_ACCEPTED]
        );
        // Unknown mode numbers fail.
        assert_eq!(
            acks(&send(&mut sim, set_mode(99)), MAV_CMD_DO_SET_MODE),
            vec![MAV_RESULT_FAILED]
        );
    }

    #[test]
    fn takeoff_needs_guided_armed_and_ground() {
        let mut sim = ready_sim();
        assert_eq!(
            acks(&send(&mut sim, takeoff(2.0)), MAV_CMD_NAV_TAKEOFF),
            vec![MAV_RESULT_FAILED]
        );
        send(&mut sim, set_mode(MODE_GUIDED));
        assert_eq!(
            acks(&send(&mut sim, takeoff(2.0)), MAV_CMD_NAV_TAKEOFF),
            vec![MAV_RESULT_FAILED],
            "disarmed"
        );
        let mut sim = flying_sim();
        assert_eq!(
            acks(&send(&mut sim, takeoff(2.0)), MAV_CMD_NAV_TAKEOFF),
            vec![MAV_RESULT_FAILED],
            "flying"
        );
        assert!(sim.world().copter().state.pos_m.z > 2.0);
        // Disarm in flight refused, forced accepted.
        assert_eq!(
            acks(
                &send(&mut sim, arm(false, 0.0)),
                MAV_CMD_COMPONENT_ARM_DISARM
            ),
            vec![MAV_RESULT_FAILED]
        );
        assert_eq!(
            acks(
                &send(&mut sim, arm(false, FORCE_DISARM_MAGIC)),
                MAV_CMD_COMPONENT_ARM_DISARM
            ),
            vec![MAV_RESULT_ACCEPTED]
        );
        assert!(!sim.world().copter().state.armed);
    }

    #[test]
    fn velocity_on_the_ground_cancels_takeoff_then_disarms() {
        let mut sim = ready_sim();
        send(&mut sim, set_mode(MODE_GUIDED));
        send(&mut sim, arm(true, 0.0));
        send(&mut sim, takeoff(2.0));
        // The setpoint arrives before the copter has left the platform.
        send(
            &mut sim,
            setpoint(
                apm::MavFrame::MAV_FRAME_LOCAL_NED,
                1479,
                [1.0, 0.0, 0.0],
                0.0,
            ),
        );
        run(&mut sim, UAV, 2.0);
        let s = sim.world().copter().state;
        assert_eq!(s.landed_state, LandedState::OnGround);
        assert!(s.armed);
        run(&mut sim, UAV, DEFAULT_DISARM_DELAY_S_FOR_TEST);
        assert!(!sim.world().copter().state.armed, "DISARM_DELAY disarms it");
    }

    const DEFAULT_DISARM_DELAY_S_FOR_TEST: f64 = crate::config::DEFAULT_DISARM_DELAY_S;

    #[test]
    fn a_late_takeoff_is_not_disarmed_while_it_spools_up() {
        // GIVEN a copter armed 9 s ago, still on the ground
        let mut sim = ready_sim();
        send(&mut sim, set_mode(MODE_GUIDED));
        send(&mut sim, arm(true, 0.0));
        run(&mut sim, UAV, 9.0);
        // WHEN it takes off (2.3 s of spool-up, ON_GROUND)
        send(&mut sim, takeoff(2.0));
        run(&mut sim, UAV, 8.0);
        // THEN DISARM_DELAY did not cut it: it flies
        let s = sim.world().copter().state;
        assert!(s.armed, "disarmed while spooling up");
        assert_eq!(s.landed_state, LandedState::InAir);
    }

    #[test]
    fn velocity_and_yaw_rate_track_in_ned_then_time_out() {
        let mut sim = flying_sim();
        let start = sim.world().copter().state;
        // 1 m/s north, yaw rate +0.3 rad/s clockwise.
        // Table 1's slow horizontal lag (1/K2 = 5.5 s): 4 s to cover > 1 m.
        for _ in 0..40 {
            send(
                &mut sim,
                setpoint(
                    apm::MavFrame::MAV_FRAME_LOCAL_NED,
                    1479,
                    [1.0, 0.0, 0.0],
                    0.3,
                ),
            );
            run(&mut sim, UAV, 0.1);
        }
        let s = sim.world().copter().state;
        assert!(s.pos_m.y - start.pos_m.y > 0.5, "moved north");
        assert!((s.pos_m.x - start.pos_m.x).abs() < 0.2, "not east");
        assert!(s.yaw_rate_radps < -0.1, "clockwise is negative in ENU");
        assert_eq!(
            sim.world().copter().setpoint().0,
            Vector3::new(0.0, 1.0, 0.0)
        );
        // THEN after GUID_TIMEOUT of silence the setpoint is zero
        run(&mut sim, UAV, 2.8);
        assert!(sim.world().copter().setpoint().0.norm() > 0.9, "not yet");
        run(&mut sim, UAV, 0.4);
        let (v, w) = sim.world().copter().setpoint();
        assert!(
            v.norm() == 0.0 && w == 0.0,
            "stopped after the timeout: {v:?}"
        );
    }

    #[test]
    fn velocity_only_mask_faces_travel_and_bad_frames_stop() {
        let mut sim = flying_sim();
        // Velocity-only: yaw and yaw rate ignored (1479 | 2048 = 3527), east.
        for _ in 0..50 {
            send(
                &mut sim,
                setpoint(
                    apm::MavFrame::MAV_FRAME_LOCAL_NED,
                    3527,
                    [0.0, 1.0, 0.0],
                    0.0,
                ),
            );
            run(&mut sim, UAV, 0.1);
        }
        let yaw = sim.world().copter().state.yaw_rad;
        assert!(yaw.abs() < 0.2, "faces east: {yaw}");
        // A global frame stops it.
        send(
            &mut sim,
            setpoint(apm::MavFrame::MAV_FRAME_GLOBAL, 1479, [0.0, 1.0, 0.0], 0.0),
        );
        run(&mut sim, UAV, 0.1);
        assert_eq!(sim.world().copter().setpoint().0.norm(), 0.0);
        // NaN setpoints are ignored and counted.
        send(
            &mut sim,
            setpoint(
                apm::MavFrame::MAV_FRAME_LOCAL_NED,
                1479,
                [f32::NAN, 0.0, 0.0],
                0.0,
            ),
        );
        assert_eq!(sim.counters(UAV).non_finite_setpoints, 1);
    }

    /// A SET_POSITION_TARGET_LOCAL_NED with every field (NED, radians).
    fn target(
        frame: apm::MavFrame,
        mask: u16,
        pos: [f32; 3],
        vel: [f32; 3],
        acc: [f32; 3],
        yaw: f32,
        yaw_rate: f32,
    ) -> apm::MavMessage {
        apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: pos[0],
            y: pos[1],
            z: pos[2],
            vx: vel[0],
            vy: vel[1],
            vz: vel[2],
            afx: acc[0],
            afy: acc[1],
            afz: acc[2],
            yaw,
            yaw_rate,
            type_mask: apm::PositionTargetTypemask::from_bits_truncate(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: frame,
            ..Default::default()
        })
    }

    const LOCAL: apm::MavFrame = apm::MavFrame::MAV_FRAME_LOCAL_NED;
    /// Position + velocity (yaw and yaw rate ignored).
    const MASK_POS_VEL: u16 = 0x0DC0;
    /// Position + velocity + acceleration.
    const MASK_POS_VEL_ACC: u16 = 0x0C00;
    /// Position + velocity + yaw rate.
    const MASK_POS_VEL_YAW_RATE: u16 = 0x05C0;
    /// Position only.
    const MASK_POS: u16 = 0x0DF8;

    /// Where the copter is in its own local NED frame (what
    /// LOCAL_POSITION_NED reports without noise).
    fn local_ned(sim: &Sim) -> Vector3<f64> {
        let origin = sim.copter.core.origin_enu_m;
        super::super::enu_to_ned(sim.world().copter().state.pos_m - origin)
    }

    /// GIVEN a copter whose GPS reads 1.5 m east and 1 m high WHEN it is
    /// held at the local point (0, 0, −3) THEN it really stands 1.5 m west
    /// of it and 1 m lower (its EKF believes it is there), as a real copter
    /// with a biased GPS does.
    #[test]
    fn a_gps_bias_shifts_where_a_local_target_really_is() {
        let mut config = SimConfig {
            ekf_delay_s: 0.5,
            ..SimConfig::default()
        };
        config.uav.gps.bias_east_m = 1.5;
        config.uav.gps.bias_up_m = 1.0;
        let mut sim = Sim::new(&config).expect("sim");
        run(&mut sim, UAV, 1.0);
        let mut sim = flying(sim);
        for _ in 0..150 {
            send(
                &mut sim,
                target(
                    LOCAL,
                    MASK_POS,
                    [0.0, 0.0, -3.0],
                    [0.0; 3],
                    [0.0; 3],
                    0.0,
                    0.0,
                ),
            );
            run(&mut sim, UAV, 0.1);
        }
        let truth = local_ned(&sim);
        assert!(
            (truth - Vector3::new(0.0, -1.5, -2.0)).norm() < 0.05,
            "{truth:?}"
        );
    }

    #[test]
    fn position_velocity_targets_are_local_to_the_ekf_origin_and_tracked() {
        // GIVEN a flying copter whose EKF origin is 6 m east of where it
        // stands (LOCAL_NED (0, 0) is 6 m east)
        let config = SimConfig {
            ekf_delay_s: 0.5,
            ..SimConfig::default()
        };
        let origin = config.datum.offset(Vector3::new(6.0, 0.0, 0.0));
        let mut sim = Sim::new(&SimConfig {
            uav: crate::config::VehicleSetup {
                ekf_origin: Some(origin),
                ..config.uav
            },
            ..config
        })
        .expect("sim");
        run(&mut sim, UAV, 1.0);
        let mut sim = flying(sim);
        let z = local_ned(&sim).z as f32;
        // WHEN a target moving north at 0.5 m/s from the origin is streamed
        // at 10 Hz, first position + velocity, then with acceleration
        for (mask, seconds) in [(MASK_POS_VEL, 20), (MASK_POS_VEL_ACC, 10)] {
            for i in 0..seconds * 10 {
                let t = i as f32 * 0.1;
                let north = (t - 8.0).max(0.0) * 0.5;
                let v = if t >= 8.0 { 0.5 } else { 0.0 };
                send(
                    &mut sim,
                    target(
                        LOCAL,
                        mask,
                        [north, 0.0, z],
                        [v, 0.0, 0.0],
                        [0.0; 3],
                        0.0,
                        0.0,
                    ),
                );
                run(&mut sim, UAV, 0.1);
                if t > 6.0 && t < 8.0 {
                    // THEN it has flown to the origin (6 m east of its start)
                    let here = local_ned(&sim);
                    assert!(here.xy().norm() < 0.1, "{mask:#x} at {t}: {here:?}");
                }
            }
            // AND it follows the moving target closely
            let here = local_ned(&sim);
            let north = (seconds as f64 * 10.0 - 1.0) * 0.1 - 8.0;
            let expected = north.max(0.0) * 0.5;
            assert!(
                (here.x - expected).abs() < 0.15 && here.y.abs() < 0.05,
                "{mask:#x}: {here:?}, target north {expected}"
            );
            // back to the origin for the next round
            for _ in 0..80 {
                send(
                    &mut sim,
                    target(LOCAL, MASK_POS, [0.0, 0.0, z], [0.0; 3], [0.0; 3], 0.0, 0.0),
                );
                run(&mut sim, UAV, 0.1);
            }
        }
        assert!(matches!(sim.copter.guided, Guided::Target { .. }));
    }

    #[test]
    fn each_kind_of_target_times_out_as_the_firmware_does() {
        let mut sim = flying_sim();
        // A velocity target: it stops GUID_TIMEOUT after the last one.
        send(&mut sim, setpoint(LOCAL, 1479, [1.0, 0.0, 0.0], 0.0));
        run(&mut sim, UAV, 2.9);
        assert!(sim.world().copter().state.vel_mps.y > 0.9, "still going");
        run(&mut sim, UAV, 5.0);
        assert!(sim.world().copter().state.vel_mps.norm() < 0.05, "stopped");
        assert_eq!(sim.world().copter().setpoint(), (Vector3::zeros(), 0.0));
        // A position + velocity target moving north at 1 m/s with a yaw
        // rate: streamed for 3 s, then silence. It moves on for the
        // timeout (the firmware: 2.98 m) and stops turning.
        let start = local_ned(&sim);
        let z = start.z as f32;
        let mut last_north = 0.0;
        for i in 0..30 {
            last_north = start.x as f32 + i as f32 * 0.1;
            send(
                &mut sim,
                target(
                    LOCAL,
                    MASK_POS_VEL_YAW_RATE,
                    [last_north, start.y as f32, z],
                    [1.0, 0.0, 0.0],
                    [0.0; 3],
                    0.0,
                    0.5,
                ),
            );
            run(&mut sim, UAV, 0.1);
        }
        assert!(
            sim.world().copter().state.yaw_rate_radps < -0.4,
            "turning clockwise"
        );
        run(&mut sim, UAV, 10.0);
        let travel = local_ned(&sim).x - f64::from(last_north);
        assert!(
            (travel - 3.0).abs() < 0.15,
            "travel after the last target {travel}"
        );
        let s = sim.world().copter().state;
        assert!(
            s.vel_mps.norm() < 0.05 && s.yaw_rate_radps.abs() < 0.02,
            "{s:?}"
        );
        // A position target: no timeout, it goes there and stays.
        let here = local_ned(&sim);
        let goal = here + Vector3::new(0.0, 3.0, 0.0);
        send(
            &mut sim,
            target(
                LOCAL,
                MASK_POS,
                [goal.x as f32, goal.y as f32, goal.z as f32],
                [0.0; 3],
                [0.0; 3],
                0.0,
                0.0,
            ),
        );
        run(&mut sim, UAV, 15.0);
        assert!(
            (local_ned(&sim) - goal).norm() < 0.05,
            "{:?}",
            local_ned(&sim)
        );
    }

    #[test]
    fn masks_the_firmware_refuses_stop_the_copter() {
        for mask in [
            // acceleration only
            0x0C3F, // position + acceleration, no velocity
            0x0C38, // FORCE_SET with an acceleration
            0x0607,
        ] {
            let mut sim = flying_sim();
            send(&mut sim, setpoint(LOCAL, 1479, [1.0, 0.0, 0.0], 0.0));
            run(&mut sim, UAV, 2.0);
            assert!(sim.world().copter().setpoint().0.norm() > 0.9);
            send(
                &mut sim,
                target(LOCAL, mask, [5.0; 3], [1.0; 3], [0.5; 3], 0.0, 0.0),
            );
            run(&mut sim, UAV, 0.1);
            assert_eq!(sim.world().copter().setpoint().0.norm(), 0.0, "{mask:#x}");
            assert!(sim.counters(UAV).setpoints_ignored >= 1, "{mask:#x}");
        }
    }

    #[test]
    fn a_yaw_angle_is_turned_to_and_body_frames_turn_relative() {
        let mut sim = flying_sim();
        // Velocity zero, yaw given (yaw rate ignored): NED yaw π/2 is east.
        let mask = 0x09C7;
        send(
            &mut sim,
            target(
                LOCAL,
                mask,
                [0.0; 3],
                [0.0; 3],
                [0.0; 3],
                std::f32::consts::FRAC_PI_2,
                0.0,
            ),
        );
        run(&mut sim, UAV, 5.0);
        let yaw = sim.world().copter().state.yaw_rad;
        assert!(yaw.abs() < 0.01, "faces east (ENU 0): {yaw}");
        // In BODY_NED the yaw is relative: a further 90° clockwise → south.
        send(
            &mut sim,
            target(
                apm::MavFrame::MAV_FRAME_BODY_NED,
                mask,
                [0.0; 3],
                [0.0; 3],
                [0.0; 3],
                std::f32::consts::FRAC_PI_2,
                0.0,
            ),
        );
        run(&mut sim, UAV, 5.0);
        let yaw = sim.world().copter().state.yaw_rad;
        assert!(
            (yaw + std::f64::consts::FRAC_PI_2).abs() < 0.01,
            "faces south: {yaw}"
        );
    }

    #[test]
    fn a_velocity_descent_to_the_ground_lands_and_disarms_as_measured() {
        // GIVEN a flying copter streaming a 0.5 m/s descent at 10 Hz
        let mut sim = flying_sim();
        send(
            &mut sim,
            interval(apm::EXTENDED_SYS_STATE_DATA::ID, 100_000.0),
        );
        let (mut touchdown, mut on_ground, mut disarmed) = (None, None, None);
        let mut t: f64 = 0.0;
        while t < 30.0 && disarmed.is_none() {
            send(&mut sim, setpoint(LOCAL, 1479, [0.0, 0.0, 0.5], 0.0));
            for _ in 0..10 {
                run(&mut sim, UAV, 0.01);
                t += 0.01;
                let s = sim.world().copter().state;
                if touchdown.is_none() && s.contact != Contact::Airborne {
                    touchdown = Some(t);
                }
                if on_ground.is_none() && s.landed_state == LandedState::OnGround {
                    on_ground = Some(t);
                }
                if disarmed.is_none() && !s.armed {
                    disarmed = Some(t);
                }
            }
        }
        // THEN ON_GROUND 1.6 s after touchdown (firmware 1.5-1.6 s) and
        // disarmed DISARM_DELAY + spool-down later (firmware 10.5 s)
        let touchdown = touchdown.expect("touchdown");
        let on_ground = on_ground.expect("ON_GROUND");
        let disarmed = disarmed.expect("disarmed");
        assert!(
            (on_ground - touchdown - 1.6).abs() < 0.05,
            "{}",
            on_ground - touchdown
        );
        assert!(
            (disarmed - on_ground - 10.5).abs() < 0.05,
            "{}",
            disarmed - on_ground
        );
    }

    #[test]
    fn land_mode_descends_and_disarms() {
        let mut sim = flying_sim();
        send(
            &mut sim,
            interval(apm::EXTENDED_SYS_STATE_DATA::ID, 100_000.0),
        );
        send(&mut sim, set_mode(MODE_LAND));
        let out = run(&mut sim, UAV, 12.0);
        let states: Vec<apm::MavLandedState> = out
            .iter()
            .filter_map(|m| match m {
                apm::MavMessage::EXTENDED_SYS_STATE(e) => Some(e.landed_state),
                _ => None,
            })
            .collect();
        assert!(states.contains(&apm::MavLandedState::MAV_LANDED_STATE_LANDING));
        assert_eq!(
            states.last(),
            Some(&apm::MavLandedState::MAV_LANDED_STATE_ON_GROUND)
        );
        assert!(!sim.world().copter().state.armed);
        // The firmware disarmed 0.5 s after ON_GROUND in LAND (spool-down).
        let mut sim = flying_sim();
        send(&mut sim, set_mode(MODE_LAND));
        let (mut on_ground, mut disarmed, mut t) = (None, None, 0.0f64);
        while disarmed.is_none() && t < 20.0 {
            run(&mut sim, UAV, 0.01);
            t += 0.01;
            let s = sim.world().copter().state;
            if on_ground.is_none() && s.landed_state == LandedState::OnGround {
                on_ground = Some(t);
            }
            if !s.armed {
                disarmed = Some(t);
            }
        }
        let after = disarmed.expect("disarmed") - on_ground.expect("ON_GROUND");
        assert!((after - 0.5).abs() < 0.05, "{after}");
    }
}
