//! ArduCopter stand-in (MAV_TYPE_QUADROTOR) on the physics copter.
//!
//! Modes: STABILIZE 0 (start), GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17.
//! Reproduced:
//! - Arming: refused (FAILED) before the EKF origin ("PreArm: Need Position
//!   Estimate"; param2 = 2989 forces past it like ArduPilot's force-arm) and
//!   in modes that cannot arm (RTL, LAND, BRAKE: "Arm: Mode not armable").
//!   Disarm refused while flying unless param2 = 21196.
//! - MAV_CMD_NAV_TAKEOFF (param7 = height above the arming point, m):
//!   ACCEPTED only armed, in GUIDED, landed; else FAILED. The only way up.
//! - Velocity setpoints while still on the ground cancel a take-off (the
//!   physics keeps it down); DISARM_DELAY then disarms it.
//! - SET_POSITION_TARGET_LOCAL_NED only in GUIDED. ArduCopter tests each
//!   ignore group with a bitwise AND, so ANY set bit of a group ignores the
//!   whole group (1511 therefore ignores velocity: the copter stops). Frames
//!   other than 1, 7, 8, 9 and all-ignored masks stop the copter. Velocity
//!   (frames 8, 9: body-relative, rotated by the current yaw) with yaw rate
//!   keeps the commanded rate; with a yaw angle turns to it; with neither
//!   faces its travel (WP_YAW_BEHAVIOR). Position targets (type_mask 0 …)
//!   fly to the point with a P controller. Acceleration is ignored.
//! - GUID_TIMEOUT: a velocity setpoint older than 3 s → zero velocity.
//! - LAND descends at LAND_SPEED (physics `land_descent_mps`) and disarms on
//!   touchdown; RTL flies back over the arming point at its altitude, then
//!   lands.
//! - EXTENDED_SYS_STATE landed_state from the physics: ON_GROUND, TAKEOFF,
//!   IN_AIR, LANDING.

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use nalgebra::{Vector2, Vector3};

#[cfg(test)]
use super::PREARM_NO_POSITION;
use super::{
    body_frd_to_enu, ned_to_enu, setpoint_is_finite, supported_local_frame, yaw_flip, Command,
    Core, Inbound, Kinematics, ModeChange, COMMON_STREAMS, FORCE_ARM_MAGIC, FORCE_DISARM_MAGIC,
};
use crate::config::{ConfigError, SimConfig};
use crate::physics::{wrap_angle_rad, Contact, CopterCommand, LandedState, World};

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

/// P gain of the position controller, (m/s)/m.
const POSITION_GAIN_PER_S: f64 = 1.0;
/// Speed limits of position control (WPNAV_SPEED-like), m/s.
const POSITION_MAX_SPEED_MPS: f64 = 2.0;
const POSITION_MAX_CLIMB_MPS: f64 = 1.0;
/// P gain of yaw-angle control, (rad/s)/rad.
const YAW_GAIN_PER_S: f64 = 2.0;
/// Below this horizontal speed "face the travel" holds the yaw, m/s.
const FACE_TRAVEL_MIN_SPEED_MPS: f64 = 0.2;
/// RTL starts its descent within this horizontal distance of home, m.
const RTL_ARRIVED_M: f64 = 0.5;

/// How yaw is controlled in GUIDED.
#[derive(Debug, Clone, Copy, PartialEq)]
enum YawControl {
    /// Counter-clockwise rate, rad/s.
    Rate(f64),
    /// ENU heading to turn to, rad.
    Angle(f64),
    /// Face the direction of travel.
    FaceTravel,
}

/// What GUIDED is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Guided {
    /// No target (on the ground, or right after a take-off command).
    None,
    /// Hold: zero velocity and yaw rate.
    Stop,
    Velocity {
        vel_mps: Vector3<f64>,
        yaw: YawControl,
    },
    Position {
        pos_m: Vector3<f64>,
        yaw: YawControl,
    },
}

/// The ArduCopter stand-in.
#[derive(Debug, Clone)]
pub struct CopterVehicle {
    pub(crate) core: Core,
    guided: Guided,
    setpoint_s: f64,
    /// Where it was armed (RTL's home), world ENU, m.
    home_m: Vector3<f64>,
    disarm_delay_s: f64,
    landed_armed_s: f64,
}

impl CopterVehicle {
    pub fn new(config: &SimConfig, world: &World) -> Result<Self, ConfigError> {
        let start = world.copter().state.pos_m;
        let core = Core::new(
            config.uav.system_id,
            apm::MavType::MAV_TYPE_QUADROTOR,
            MODE_STABILIZE,
            start,
            config,
            config.uav.ekf_origin,
            config.noise_seed.wrapping_add(1),
            config.noise,
        )?;
        let mut vehicle = Self {
            core,
            guided: Guided::None,
            setpoint_s: 0.0,
            home_m: start,
            disarm_delay_s: config.disarm_delay_s,
            landed_armed_s: 0.0,
        };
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

    pub(crate) fn handle(
        &mut self,
        from: &MavHeader,
        msg: &apm::MavMessage,
        t_s: f64,
        world: &mut World,
    ) {
        match self.core.route(from, msg, t_s, &[]) {
            Some(Inbound::SetMode(mode)) => {
                let result = self.set_mode(mode, world);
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

    fn set_mode(&mut self, mode: u32, world: &World) -> apm::MavResult {
        let change = self.core.set_mode(mode, &KNOWN_MODES);
        if change == ModeChange::Changed {
            // Entering GUIDED holds where it is (ArduCopter's guided init).
            self.guided = if Self::is_landed(world) {
                Guided::None
            } else {
                Guided::Stop
            };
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
                        MAV_RESULT_ACCEPTED
                    }
                }
            }
            MAV_CMD_NAV_LAND => self.set_mode(MODE_LAND, world),
            MAV_CMD_NAV_RETURN_TO_LAUNCH => self.set_mode(MODE_RTL, world),
            _ => {
                let kin = Self::kinematics(world);
                let landed = Self::landed_state(world);
                self.core
                    .common_command(from, cmd, t_s, &COMMON_STREAMS, &mut |core, id| {
                        core.telemetry(id, t_s, &kin, landed)
                    });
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
                self.home_m = world.copter().state.pos_m;
                self.guided = Guided::None;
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

    fn setpoint(&mut self, sp: &apm::SET_POSITION_TARGET_LOCAL_NED_DATA, t_s: f64, world: &World) {
        if self.core.mode != MODE_GUIDED {
            self.core.counters.setpoints_ignored += 1;
            return;
        }
        let mask = sp.type_mask.bits();
        if !supported_local_frame(sp.coordinate_frame) {
            self.core.counters.setpoints_ignored += 1;
            self.guided = Guided::Stop;
            self.setpoint_s = t_s;
            return;
        }
        if !setpoint_is_finite(sp, mask) {
            self.core.counters.non_finite_setpoints += 1;
            return;
        }
        // Any bit of a group ignores the group (ArduCopter's bitwise tests).
        let pos_ignore = mask & 0b111 != 0;
        let vel_ignore = mask & 0b111_000 != 0;
        let yaw_ignore = mask & 1024 != 0;
        let yaw_rate_ignore = mask & 2048 != 0;
        let state = world.copter().state;
        let body = matches!(
            sp.coordinate_frame,
            apm::MavFrame::MAV_FRAME_BODY_NED | apm::MavFrame::MAV_FRAME_BODY_OFFSET_NED
        );
        let yaw = if !yaw_ignore {
            let yaw_ned = f64::from(sp.yaw);
            YawControl::Angle(if body {
                wrap_angle_rad(state.yaw_rad - yaw_ned)
            } else {
                yaw_flip(yaw_ned)
            })
        } else if !yaw_rate_ignore {
            YawControl::Rate(-f64::from(sp.yaw_rate))
        } else {
            YawControl::FaceTravel
        };
        let to_world = |v_ned: Vector3<f64>| {
            if body {
                body_frd_to_enu(v_ned, state.yaw_rad)
            } else {
                ned_to_enu(v_ned)
            }
        };
        let pos_ned = Vector3::new(f64::from(sp.x), f64::from(sp.y), f64::from(sp.z));
        let vel_ned = Vector3::new(f64::from(sp.vx), f64::from(sp.vy), f64::from(sp.vz));
        self.guided = if !pos_ignore {
            let pos_m = match sp.coordinate_frame {
                apm::MavFrame::MAV_FRAME_LOCAL_NED => self.core.origin_enu_m + ned_to_enu(pos_ned),
                _ => state.pos_m + to_world(pos_ned),
            };
            Guided::Position { pos_m, yaw }
        } else if !vel_ignore {
            Guided::Velocity {
                vel_mps: to_world(vel_ned),
                yaw,
            }
        } else {
            Guided::Stop
        };
        self.setpoint_s = t_s;
    }

    fn yaw_rate(&self, yaw: YawControl, vel_mps: Vector3<f64>, world: &World) -> f64 {
        let c = world.copter();
        let max = c.params.max_rates()[3];
        let rate = match yaw {
            YawControl::Rate(r) => r,
            YawControl::Angle(a) => YAW_GAIN_PER_S * wrap_angle_rad(a - c.state.yaw_rad),
            YawControl::FaceTravel => {
                if vel_mps.xy().norm() > FACE_TRAVEL_MIN_SPEED_MPS {
                    let heading = vel_mps.y.atan2(vel_mps.x);
                    YAW_GAIN_PER_S * wrap_angle_rad(heading - c.state.yaw_rad)
                } else {
                    0.0
                }
            }
        };
        rate.clamp(-max, max)
    }

    fn fly_to(&self, target_m: Vector3<f64>, world: &World) -> Vector3<f64> {
        let error = target_m - world.copter().state.pos_m;
        let mut xy = error.xy() * POSITION_GAIN_PER_S;
        if xy.norm() > POSITION_MAX_SPEED_MPS {
            xy = xy.normalize() * POSITION_MAX_SPEED_MPS;
        }
        let z =
            (error.z * POSITION_GAIN_PER_S).clamp(-POSITION_MAX_CLIMB_MPS, POSITION_MAX_CLIMB_MPS);
        Vector3::new(xy.x, xy.y, z)
    }

    fn hold() -> CopterCommand {
        CopterCommand::Velocity {
            vel_mps: Vector3::zeros(),
            yaw_rate_radps: 0.0,
        }
    }

    /// The physics command for the next step.
    pub(crate) fn command(&mut self, t_s: f64, world: &World) -> CopterCommand {
        let state = world.copter().state;
        if !state.armed {
            return CopterCommand::Idle;
        }
        let flying = matches!(
            state.landed_state,
            LandedState::InAir | LandedState::Takeoff
        );
        match self.core.mode {
            MODE_LAND => {
                if flying {
                    CopterCommand::Land
                } else {
                    CopterCommand::Idle
                }
            }
            MODE_RTL => {
                if !flying {
                    return CopterCommand::Idle;
                }
                if state.landed_state == LandedState::Landing {
                    return CopterCommand::Idle;
                }
                let home = Vector3::new(self.home_m.x, self.home_m.y, state.pos_m.z);
                if (home.xy() - state.pos_m.xy()).norm() < RTL_ARRIVED_M {
                    CopterCommand::Land
                } else {
                    CopterCommand::Velocity {
                        vel_mps: self.fly_to(home, world),
                        yaw_rate_radps: 0.0,
                    }
                }
            }
            MODE_GUIDED => {
                if let Guided::Velocity { .. } = self.guided {
                    if t_s - self.setpoint_s > self.core.guided_timeout_s {
                        self.guided = Guided::Stop;
                    }
                }
                match self.guided {
                    Guided::None => CopterCommand::Idle,
                    Guided::Stop => {
                        if flying {
                            Self::hold()
                        } else {
                            CopterCommand::Idle
                        }
                    }
                    Guided::Velocity { vel_mps, yaw } => CopterCommand::Velocity {
                        vel_mps,
                        yaw_rate_radps: self.yaw_rate(yaw, vel_mps, world),
                    },
                    Guided::Position { pos_m, yaw } => {
                        let vel_mps = self.fly_to(pos_m, world);
                        CopterCommand::Velocity {
                            vel_mps,
                            yaw_rate_radps: self.yaw_rate(yaw, vel_mps, world),
                        }
                    }
                }
            }
            // STABILIZE / LOITER / BRAKE without a pilot: hold.
            _ => {
                if flying && state.landed_state != LandedState::Landing {
                    Self::hold()
                } else {
                    CopterCommand::Idle
                }
            }
        }
    }

    /// Auto-disarm after the physics step.
    pub(crate) fn after_step(&mut self, dt_s: f64, world: &mut World) {
        let state = world.copter().state;
        self.core.armed = state.armed;
        if !state.armed || !Self::is_landed(world) {
            self.landed_armed_s = 0.0;
            return;
        }
        self.landed_armed_s += dt_s;
        let land_done = matches!(self.core.mode, MODE_LAND | MODE_RTL);
        if land_done || self.landed_armed_s >= self.disarm_delay_s {
            world.disarm_copter();
            self.core.armed = false;
            self.guided = Guided::None;
        }
    }

    /// Queues the heartbeat and the due telemetry.
    pub(crate) fn emit(&mut self, t_s: f64, world: &World) {
        self.core.emit_heartbeat_and_origin(t_s, MODE_GUIDED);
        let kin = Self::kinematics(world);
        let landed = Self::landed_state(world);
        for id in self.core.due_streams(t_s) {
            if let Some(m) = self.core.telemetry(id, t_s, &kin, landed) {
                self.core.push(m);
            }
        }
    }

    /// Horizontal distance from home, m (for tests and logs).
    pub fn distance_from_home_m(&self, world: &World) -> f64 {
        (world.copter().state.pos_m.xy() - Vector2::new(self.home_m.x, self.home_m.y)).norm()
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Sim;
    use super::*;
    use crate::config::VehicleId;
    use apm::MavCmd::*;
    use apm::MavResult::*;
    use mavlink::MessageData;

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
        let mut sim = ready_sim();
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
    }
}
