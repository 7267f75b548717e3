//! ArduRover stand-in (MAV_TYPE_GROUND_ROVER) on the physics rover.
//!
//! Modes: MANUAL 0, HOLD 4 (start), GUIDED 15. Reproduced:
//! - Arming refused (FAILED, "PreArm: Need Position Estimate") before the
//!   EKF origin; allowed in any of the three modes after it. Disarm always
//!   accepted. MAV_CMD_NAV_TAKEOFF is UNSUPPORTED.
//! - SET_POSITION_TARGET_LOCAL_NED only in GUIDED with an EKF origin, and
//!   silently ignored otherwise. Frames other than 1, 7, 8, 9 ignored. A mask
//!   without all three acceleration-ignore bits is rejected with STATUSTEXT
//!   "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask".
//!   Velocity + yaw rate (1511 in MAV_FRAME_BODY_NED): speed = vx (negative
//!   = reverse; in the local frames the velocity's length, signed by its
//!   projection on the heading), turn rate = −yaw_rate. Velocity only:
//!   drive at its length along its direction. Position only: drive to the
//!   point and stop within WP_RADIUS.
//! - GUID_TIMEOUT: no setpoint for 3 s → stop. HOLD and MANUAL (no RC
//!   input here) stop; disarmed, it stops.
//! - SET_MODE / MAV_CMD_DO_SET_MODE between HOLD and GUIDED while armed
//!   (from any system id without SYSID_ENFORCE); a GUIDED setpoint after
//!   returning to GUIDED is obeyed at once.
//! - GCS failsafe: HOLD with "GCS Failsafe" (see [`super`]).
//! - EXTENDED_SYS_STATE landed_state 0 (UNDEFINED), as ArduRover reports.
//! - No OBSTACLE_DISTANCE_3D: asking for it is DENIED with "No ap_message
//!   for mavlink id (11037)", as the firmware answers (companions send it
//!   *to* the autopilot). The obstacles come from the rover's companion
//!   computer ([`super::companion`]).

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use nalgebra::{Vector2, Vector3};

#[cfg(test)]
use super::FORCE_ARM_MAGIC;
use super::{
    body_frd_to_enu, ned_to_enu, setpoint_is_finite, supported_local_frame, Command, Core, Inbound,
    Kinematics, ModeChange, COMMON_STREAMS, GCS_FAILSAFE, GCS_FAILSAFE_CLEARED,
    ROVER_ACC_IGNORE_TEXT,
};
use crate::config::{ConfigError, SimConfig};
use crate::physics::{wrap_angle_rad, RoverCommand, World};

pub const MODE_MANUAL: u32 = 0;
pub const MODE_HOLD: u32 = 4;
pub const MODE_GUIDED: u32 = 15;
const KNOWN_MODES: [u32; 3] = [MODE_MANUAL, MODE_HOLD, MODE_GUIDED];

/// ArduRover FS_TIMEOUT default, s: a failsafe condition acts once it has
/// lasted this long (Rover::failsafe_trigger).
const FS_TIMEOUT_S: f64 = 1.5;

/// ArduRover WP_RADIUS-like arrival distance of position targets, m.
const WP_RADIUS_M: f64 = 0.3;
/// Heading P gain, (rad/s)/rad.
const HEADING_GAIN_PER_S: f64 = 2.0;
/// Position target P gain and speed limit.
const POSITION_GAIN_PER_S: f64 = 0.5;
const POSITION_MAX_SPEED_MPS: f64 = 0.5;

/// What GUIDED is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Guided {
    None,
    SpeedTurn {
        speed_mps: f64,
        turn_rate_radps: f64,
    },
    SpeedHeading {
        speed_mps: f64,
        heading_rad: f64,
    },
    Position {
        pos_m: Vector2<f64>,
    },
}

/// The ArduRover stand-in.
#[derive(Debug, Clone)]
pub struct RoverVehicle {
    pub(crate) core: Core,
    guided: Guided,
    setpoint_s: f64,
    /// Since when the GCS failsafe condition holds (sim time, s).
    gcs_lost_since_s: Option<f64>,
    /// Whether the GCS failsafe has acted.
    gcs_failsafe: bool,
}

impl RoverVehicle {
    pub fn new(config: &SimConfig, world: &World) -> Result<Self, ConfigError> {
        let p = world.rover().state.pos_m;
        let mut core = Core::new(
            config.ugv.system_id,
            apm::MavType::MAV_TYPE_GROUND_ROVER,
            MODE_HOLD,
            Vector3::new(p.x, p.y, 0.0),
            config,
            config.ugv.ekf_origin,
            config.noise_seed,
            config.noise,
            config.ugv.gps,
        )?;
        // The simulated pre-arm failure is the copter's.
        core.prearm_failure = None;
        core.position_bias_m = Vector3::from(config.ugv.position_bias_m);
        // What its GCS failsafe does: HOLD (ArduRover's AP_Int8 FS_ACTION 2).
        core.params.push(super::Param {
            name: "FS_ACTION",
            param_type: apm::MavParamType::MAV_PARAM_TYPE_INT8,
            value: 2.0,
        });
        Ok(Self {
            core,
            guided: Guided::None,
            setpoint_s: 0.0,
            gcs_lost_since_s: None,
            gcs_failsafe: false,
        })
    }

    fn kinematics(world: &World) -> Kinematics {
        let r = world.rover();
        let v = r.velocity();
        Kinematics {
            pos_m: Vector3::new(r.state.pos_m.x, r.state.pos_m.y, 0.0),
            vel_mps: Vector3::new(v.x, v.y, 0.0),
            yaw_rad: r.state.yaw_rad,
            yaw_rate_radps: r.state.turn_rate_radps,
        }
    }

    pub(crate) fn handle(
        &mut self,
        from: &MavHeader,
        msg: &apm::MavMessage,
        t_s: f64,
        world: &World,
    ) {
        match self.core.route(from, msg, t_s, &[]) {
            Some(Inbound::SetMode(mode)) => {
                let result = self.set_mode(mode);
                self.core
                    .ack(from, apm::MavCmd::MAV_CMD_DO_SET_MODE, result);
            }
            Some(Inbound::Arm { force }) => {
                let result = self.core.arm_precheck(force, t_s).unwrap_or_else(|| {
                    self.core.armed = true;
                    apm::MavResult::MAV_RESULT_ACCEPTED
                });
                self.core
                    .ack(from, apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, result);
            }
            // ArduRover disarms whenever asked.
            Some(Inbound::Disarm { force: _ }) => {
                self.core.armed = false;
                self.core.ack(
                    from,
                    apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    apm::MavResult::MAV_RESULT_ACCEPTED,
                );
            }
            Some(Inbound::Command(cmd)) => self.command_long(from, &cmd, t_s, world),
            Some(Inbound::Setpoint(sp)) => self.setpoint(sp, t_s, world),
            None => {}
        }
    }

    fn set_mode(&mut self, mode: u32) -> apm::MavResult {
        let change = self.core.set_mode(mode, &KNOWN_MODES);
        if change == ModeChange::Changed {
            self.guided = Guided::None;
        }
        change.result()
    }

    /// Commands other than mode and arming: the rover has none of its own
    /// (MAV_CMD_NAV_TAKEOFF is UNSUPPORTED), so all go to the shared handler.
    fn command_long(&mut self, from: &MavHeader, cmd: &Command, t_s: f64, world: &World) {
        let kin = Self::kinematics(world);
        self.core
            .common_command(from, cmd, t_s, &COMMON_STREAMS, &mut |core, id| {
                core.telemetry(
                    id,
                    t_s,
                    &kin,
                    apm::MavLandedState::MAV_LANDED_STATE_UNDEFINED,
                )
            });
    }

    fn setpoint(&mut self, sp: &apm::SET_POSITION_TARGET_LOCAL_NED_DATA, t_s: f64, world: &World) {
        // Silently ignored outside GUIDED, before the origin, in other frames.
        if self.core.mode != MODE_GUIDED
            || !self.core.ekf_ready(t_s)
            || !supported_local_frame(sp.coordinate_frame)
        {
            self.core.counters.setpoints_ignored += 1;
            return;
        }
        let mask = sp.type_mask.bits();
        if mask & 0b111_000_000 != 0b111_000_000 {
            self.core.counters.setpoints_ignored += 1;
            self.core.statustext(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                ROVER_ACC_IGNORE_TEXT,
            );
            return;
        }
        if !setpoint_is_finite(sp, mask) {
            self.core.counters.non_finite_setpoints += 1;
            return;
        }
        let pos_ignore = mask & 0b11 == 0b11;
        let vel_ignore = mask & 0b11_000 == 0b11_000;
        let yaw_rate_ignore = mask & 2048 != 0;
        let r = world.rover().state;
        let body = matches!(
            sp.coordinate_frame,
            apm::MavFrame::MAV_FRAME_BODY_NED | apm::MavFrame::MAV_FRAME_BODY_OFFSET_NED
        );
        let to_world = |v: Vector3<f64>| {
            if body {
                body_frd_to_enu(v, r.yaw_rad).xy()
            } else {
                ned_to_enu(v).xy()
            }
        };
        let vel_ned = Vector3::new(f64::from(sp.vx), f64::from(sp.vy), 0.0);
        let guided = if pos_ignore && !vel_ignore {
            let v_world = to_world(vel_ned);
            let heading = Vector2::new(r.yaw_rad.cos(), r.yaw_rad.sin());
            if !yaw_rate_ignore {
                let speed_mps = if body {
                    vel_ned.x
                } else {
                    v_world.norm().copysign(v_world.dot(&heading))
                };
                Some(Guided::SpeedTurn {
                    speed_mps,
                    turn_rate_radps: -f64::from(sp.yaw_rate),
                })
            } else if v_world.norm() > 0.0 {
                Some(Guided::SpeedHeading {
                    speed_mps: v_world.norm(),
                    heading_rad: v_world.y.atan2(v_world.x),
                })
            } else {
                Some(Guided::SpeedTurn {
                    speed_mps: 0.0,
                    turn_rate_radps: 0.0,
                })
            }
        } else if !pos_ignore && vel_ignore {
            let p_ned = Vector3::new(f64::from(sp.x), f64::from(sp.y), 0.0);
            let pos_m = match sp.coordinate_frame {
                // A point of the EKF's frame: the rover really drives to
                // target − its GPS error (see the copter's targets).
                apm::MavFrame::MAV_FRAME_LOCAL_NED => {
                    self.core.origin_enu_m.xy() + ned_to_enu(p_ned).xy()
                        - self.core.gps_error_m(t_s).xy()
                }
                _ => r.pos_m + to_world(p_ned),
            };
            Some(Guided::Position { pos_m })
        } else {
            None
        };
        match guided {
            Some(g) => {
                self.guided = g;
                self.setpoint_s = t_s;
            }
            None => self.core.counters.setpoints_ignored += 1,
        }
    }

    /// The physics command for the next step.
    pub(crate) fn command(&mut self, t_s: f64, world: &World) -> RoverCommand {
        if !self.core.armed || self.core.mode != MODE_GUIDED {
            return RoverCommand::STOP;
        }
        let timed_out = t_s - self.setpoint_s > self.core.guided_timeout_s;
        let r = world.rover();
        let max_turn = r.params.max_turn_rate_radps;
        match self.guided {
            Guided::None => RoverCommand::STOP,
            Guided::SpeedTurn { .. } | Guided::SpeedHeading { .. } if timed_out => {
                self.guided = Guided::None;
                RoverCommand::STOP
            }
            Guided::SpeedTurn {
                speed_mps,
                turn_rate_radps,
            } => RoverCommand {
                speed_mps,
                turn_rate_radps,
            },
            Guided::SpeedHeading {
                speed_mps,
                heading_rad,
            } => RoverCommand {
                speed_mps,
                turn_rate_radps: (HEADING_GAIN_PER_S
                    * wrap_angle_rad(heading_rad - r.state.yaw_rad))
                .clamp(-max_turn, max_turn),
            },
            Guided::Position { pos_m } => {
                let to_go = pos_m - r.state.pos_m;
                if to_go.norm() < WP_RADIUS_M {
                    self.guided = Guided::None;
                    return RoverCommand::STOP;
                }
                let error = wrap_angle_rad(to_go.y.atan2(to_go.x) - r.state.yaw_rad);
                // Slow down when facing away, so it turns on the spot.
                let speed_mps = (to_go.norm() * POSITION_GAIN_PER_S).min(POSITION_MAX_SPEED_MPS)
                    * error.cos().max(0.0);
                RoverCommand {
                    speed_mps,
                    turn_rate_radps: (HEADING_GAIN_PER_S * error).clamp(-max_turn, max_turn),
                }
            }
        }
    }

    /// The GCS failsafe (Rover::gcs_failsafe_check → failsafe_trigger,
    /// Rover/failsafe.cpp): the condition must last FS_TIMEOUT, and then,
    /// unless it is in HOLD already, "GCS Failsafe" and HOLD (FS_ACTION 2),
    /// armed or not; "GCS Failsafe Cleared" when the ground station is
    /// heard again. The mode stays.
    pub(crate) fn gcs_failsafe(&mut self, t_s: f64) {
        let Some(lost) = self.core.gcs_link_lost(t_s) else {
            return;
        };
        if !lost {
            if self.gcs_failsafe {
                self.core
                    .statustext(apm::MavSeverity::MAV_SEVERITY_INFO, GCS_FAILSAFE_CLEARED);
            }
            self.gcs_lost_since_s = None;
            self.gcs_failsafe = false;
            return;
        }
        let since_s = *self.gcs_lost_since_s.get_or_insert(t_s);
        if !self.gcs_failsafe && t_s - since_s > FS_TIMEOUT_S && self.core.mode != MODE_HOLD {
            self.gcs_failsafe = true;
            self.core
                .statustext(apm::MavSeverity::MAV_SEVERITY_WARNING, GCS_FAILSAFE);
            self.set_mode(MODE_HOLD);
        }
    }

    /// Queues the heartbeat and the due telemetry.
    pub(crate) fn emit(&mut self, t_s: f64, world: &World) {
        self.core.emit_heartbeat_and_origin(t_s, MODE_GUIDED);
        let kin = Self::kinematics(world);
        for id in self.core.due_streams(t_s) {
            if let Some(m) = self.core.telemetry(
                id,
                t_s,
                &kin,
                apm::MavLandedState::MAV_LANDED_STATE_UNDEFINED,
            ) {
                self.core.push(m);
            }
        }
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

    const UGV: VehicleId = VehicleId::Ugv;
    const BODY: apm::MavFrame = apm::MavFrame::MAV_FRAME_BODY_NED;

    fn send(sim: &mut Sim, msg: apm::MavMessage) -> Vec<apm::MavMessage> {
        sim.receive(UGV, &GCS, &msg);
        sim.drain(UGV)
    }

    #[test]
    fn setpoints_ignored_until_guided_and_origin() {
        // GIVEN an armed-by-force rover in GUIDED before the EKF origin
        let mut sim = Sim::new(&SimConfig::default()).expect("sim");
        send(&mut sim, set_mode(MODE_GUIDED));
        assert_eq!(
            acks(
                &send(&mut sim, arm(true, 0.0)),
                MAV_CMD_COMPONENT_ARM_DISARM
            ),
            vec![MAV_RESULT_FAILED]
        );
        assert_eq!(
            acks(
                &send(&mut sim, arm(true, FORCE_ARM_MAGIC)),
                MAV_CMD_COMPONENT_ARM_DISARM
            ),
            vec![MAV_RESULT_ACCEPTED]
        );
        for _ in 0..10 {
            let out = send(&mut sim, setpoint(BODY, 1511, [0.5, 0.0, 0.0], 0.0));
            assert!(texts(&out).is_empty(), "silently");
            run(&mut sim, UGV, 0.1);
        }
        assert!(sim.world().rover().state.pos_m.norm() < 1e-9);
        // WHEN the origin exists THEN it drives
        run(&mut sim, UGV, 1.5);
        for _ in 0..20 {
            send(&mut sim, setpoint(BODY, 1511, [0.5, 0.0, 0.0], -0.2));
            run(&mut sim, UGV, 0.1);
        }
        let r = sim.world().rover().state;
        assert!(r.pos_m.norm() > 0.5, "{r:?}");
        assert!(r.turn_rate_radps > 0.15, "yaw_rate −0.2 NED = +0.2 ENU");
        // AND HOLD stops it
        send(&mut sim, set_mode(MODE_HOLD));
        run(&mut sim, UGV, 1.0);
        assert!(sim.world().rover().state.speed_mps.abs() < 1e-3);
    }

    /// GIVEN FS_GCS on (5 s) and an armed rover driving in GUIDED that
    /// hears the ground station WHEN its HEARTBEATs stop THEN after the
    /// timeout plus FS_TIMEOUT (1.5 s) it says "GCS Failsafe", goes to HOLD
    /// and stops; WHEN the ground station is heard again THEN "GCS Failsafe
    /// Cleared" and it stays in HOLD.
    #[test]
    fn the_rover_holds_when_its_ground_station_goes_quiet() {
        let mut sim = Sim::new(&SimConfig {
            ekf_delay_s: 0.0,
            fs_gcs_timeout_s: Some(crate::config::DEFAULT_FS_GCS_TIMEOUT_S),
            ..SimConfig::default()
        })
        .expect("sim");
        sim.receive(UGV, &GCS, &gcs_heartbeat());
        send(&mut sim, set_mode(MODE_GUIDED));
        send(&mut sim, arm(true, 0.0));
        let mut out = Vec::new();
        for _ in 0..64 {
            send(&mut sim, setpoint(BODY, 1511, [0.5, 0.0, 0.0], 0.0));
            out.extend(run(&mut sim, UGV, 0.1));
        }
        assert_eq!(sim.rover.core.mode, MODE_GUIDED, "6.4 s: not yet");
        assert!(sim.world().rover().state.speed_mps > 0.4);
        for _ in 0..3 {
            send(&mut sim, setpoint(BODY, 1511, [0.5, 0.0, 0.0], 0.0));
            out.extend(run(&mut sim, UGV, 0.1));
        }
        assert_eq!(sim.rover.core.mode, MODE_HOLD);
        let said: Vec<String> = texts(&out)
            .into_iter()
            .filter(|t| t.starts_with("GCS"))
            .collect();
        assert_eq!(said, vec![GCS_FAILSAFE.to_string()]);
        out.extend(run(&mut sim, UGV, 2.0));
        assert!(sim.world().rover().state.speed_mps.abs() < 1e-3, "stopped");
        sim.receive(UGV, &GCS, &gcs_heartbeat());
        let out = run(&mut sim, UGV, 0.1);
        assert_eq!(texts(&out), vec![GCS_FAILSAFE_CLEARED.to_string()]);
        assert_eq!(sim.rover.core.mode, MODE_HOLD);
    }

    /// GIVEN an armed rover and SYSID_ENFORCE off WHEN an operator on any
    /// system id switches it to HOLD and back to GUIDED, by SET_MODE and by
    /// DO_SET_MODE THEN each is ACCEPTED, HOLD stops it and the next GUIDED
    /// setpoint drives it again at once; GIVEN SYSID_ENFORCE on THEN the
    /// ground station's id is obeyed and another is dropped.
    #[test]
    fn an_operator_switches_the_armed_rover_between_hold_and_guided() {
        let set_mode_msg = |mode: u32| {
            apm::MavMessage::SET_MODE(apm::SET_MODE_DATA {
                custom_mode: mode,
                target_system: 1,
                base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            })
        };
        let operator = MavHeader {
            system_id: 42,
            component_id: 1,
            sequence: 0,
        };
        for enforce in [false, true] {
            let mut sim = Sim::new(&SimConfig {
                ekf_delay_s: 0.0,
                enforce_gcs_system_id: enforce,
                ..SimConfig::default()
            })
            .expect("sim");
            let who = if enforce { GCS } else { operator };
            let tell = |sim: &mut Sim, msg: apm::MavMessage| {
                sim.receive(UGV, &who, &msg);
                sim.drain(UGV)
            };
            tell(&mut sim, set_mode(MODE_GUIDED));
            tell(&mut sim, arm(true, 0.0));
            for by_command in [false, true] {
                let to = |mode| {
                    if by_command {
                        set_mode(mode)
                    } else {
                        set_mode_msg(mode)
                    }
                };
                for _ in 0..20 {
                    tell(&mut sim, setpoint(BODY, 1511, [0.5, 0.0, 0.0], 0.0));
                    run(&mut sim, UGV, 0.1);
                }
                assert!(sim.world().rover().state.speed_mps > 0.4);
                let out = tell(&mut sim, to(MODE_HOLD));
                assert_eq!(acks(&out, MAV_CMD_DO_SET_MODE), vec![MAV_RESULT_ACCEPTED]);
                for _ in 0..20 {
                    tell(&mut sim, setpoint(BODY, 1511, [0.5, 0.0, 0.0], 0.0));
                    run(&mut sim, UGV, 0.1);
                }
                assert!(
                    sim.world().rover().state.speed_mps.abs() < 1e-3,
                    "HOLD stops"
                );
                let out = tell(&mut sim, to(MODE_GUIDED));
                assert_eq!(acks(&out, MAV_CMD_DO_SET_MODE), vec![MAV_RESULT_ACCEPTED]);
                assert!(sim.armed(UGV));
                tell(&mut sim, setpoint(BODY, 1511, [0.5, 0.0, 0.0], 0.0));
                run(&mut sim, UGV, 0.5);
                assert!(
                    sim.world().rover().state.speed_mps > 0.1,
                    "obeyed again at once: {}",
                    sim.world().rover().state.speed_mps
                );
            }
            if enforce {
                sim.receive(UGV, &operator, &set_mode(MODE_HOLD));
                assert!(sim.drain(UGV).is_empty());
                assert_eq!(sim.rover.core.mode, MODE_GUIDED);
            }
        }
    }

    #[test]
    fn mask_without_acc_ignore_is_rejected_and_timeout_stops() {
        let mut sim = Sim::new(&SimConfig {
            ekf_delay_s: 0.0,
            ..SimConfig::default()
        })
        .expect("sim");
        send(&mut sim, set_mode(MODE_GUIDED));
        send(&mut sim, arm(true, 0.0));
        let out = send(
            &mut sim,
            setpoint(BODY, 1511 & !0b111_000_000, [0.5, 0.0, 0.0], 0.0),
        );
        assert_eq!(texts(&out), vec![ROVER_ACC_IGNORE_TEXT.to_string()]);
        send(&mut sim, setpoint(BODY, 1511, [-0.5, 0.0, 0.0], 0.0));
        run(&mut sim, UGV, 2.0);
        assert!(sim.world().rover().state.speed_mps < -0.4, "reverse");
        run(&mut sim, UGV, 0.9);
        assert!(sim.world().rover().state.speed_mps < -0.4, "not yet");
        run(&mut sim, UGV, 1.5);
        assert!(
            sim.world().rover().state.speed_mps.abs() < 1e-3,
            "GUID_TIMEOUT"
        );
    }
}
