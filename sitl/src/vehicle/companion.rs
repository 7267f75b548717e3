//! A companion computer on the rover: the perception source that reports
//! obstacles, as a real one (a lidar node, an ArUco/depth pipeline) does.
//!
//! ArduRover does not produce OBSTACLE_DISTANCE_3D — companions send it *to*
//! the autopilot — so the stand-in rover refuses that stream, as the
//! firmware does, and this companion sends it unasked: one message per
//! obstacle within the sensor range, every `1/companion_hz` s of sim time,
//! in the rover's body frame (MAV_FRAME_BODY_FRD; x = the measured obstacle
//! centre forward, y right, z = 0), from the rover's system id with
//! component [`COMPANION_COMPONENT_ID`], plus its own 1 Hz HEARTBEAT
//! (MAV_TYPE_ONBOARD_CONTROLLER, autopilot INVALID).
//!
//! In: sim time and the world. Out: the messages to send ([`Companion::drain`]).

use mavlink::dialects::ardupilotmega as apm;

use super::{boot_ms, HEARTBEAT_PERIOD_S};
use crate::physics::World;

/// MAV_COMP_ID_OBSTACLE_AVOIDANCE.
pub const COMPANION_COMPONENT_ID: u8 = 196;
/// Closest the obstacle sensor reports, m.
pub const SENSOR_MIN_DISTANCE_M: f64 = 0.1;
/// Default report rate, Hz.
pub const DEFAULT_COMPANION_HZ: f64 = 10.0;

/// The companion.
#[derive(Debug, Clone)]
pub struct Companion {
    /// Report period, s; `None`: no companion.
    period_s: Option<f64>,
    range_m: f64,
    next_report_s: f64,
    next_heartbeat_s: f64,
    outbox: Vec<apm::MavMessage>,
}

impl Companion {
    pub fn new(rate_hz: f64, range_m: f64) -> Companion {
        Companion {
            period_s: (rate_hz > 0.0).then(|| 1.0 / rate_hz),
            range_m,
            next_report_s: 0.0,
            next_heartbeat_s: 0.0,
            outbox: Vec::new(),
        }
    }

    /// Queues what is due at `t_s`.
    pub fn emit(&mut self, t_s: f64, world: &World) {
        let Some(period) = self.period_s else {
            return;
        };
        if t_s + 1e-9 >= self.next_heartbeat_s {
            self.next_heartbeat_s = t_s + HEARTBEAT_PERIOD_S;
            self.outbox
                .push(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                    custom_mode: 0,
                    mavtype: apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                    autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                    base_mode: apm::MavModeFlag::empty(),
                    system_status: apm::MavState::MAV_STATE_ACTIVE,
                    mavlink_version: 3,
                }));
        }
        if t_s + 1e-9 >= self.next_report_s {
            self.next_report_s = t_s + period;
            self.outbox
                .extend(obstacle_messages(world, t_s, self.range_m));
        }
    }

    /// Takes what the companion has to send.
    pub fn drain(&mut self) -> Vec<apm::MavMessage> {
        std::mem::take(&mut self.outbox)
    }
}

/// One OBSTACLE_DISTANCE_3D per obstacle in range, rover body FRD.
pub fn obstacle_messages(world: &World, t_s: f64, range_m: f64) -> Vec<apm::MavMessage> {
    let r = world.rover().state;
    let (s, c) = r.yaw_rad.sin_cos();
    world
        .obstacles_in_range(range_m)
        .into_iter()
        .map(|o| {
            let rel = o.measured_centre_m - r.pos_m;
            apm::MavMessage::OBSTACLE_DISTANCE_3D(apm::OBSTACLE_DISTANCE_3D_DATA {
                time_boot_ms: boot_ms(t_s),
                x: (rel.x * c + rel.y * s) as f32,
                y: (rel.x * s - rel.y * c) as f32,
                z: 0.0,
                min_distance: SENSOR_MIN_DISTANCE_M as f32,
                max_distance: range_m as f32,
                obstacle_id: o.obstacle_index.min(u16::MAX as usize) as u16,
                sensor_type: apm::MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
                frame: apm::MavFrame::MAV_FRAME_BODY_FRD,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use crate::physics::Obstacle;
    use crate::vehicle::Sim;
    use nalgebra::Vector2;

    #[test]
    fn obstacles_in_range_come_unasked_in_body_frd() {
        let mut config = SimConfig::default();
        // Rover at the origin facing north; obstacle 2 m east = to its right.
        config.world.rover_start =
            crate::physics::RoverState::at_rest(Vector2::zeros(), std::f64::consts::FRAC_PI_2);
        config.world.obstacles = vec![
            Obstacle::permanent(Vector2::new(2.0, 0.0), 0.5),
            Obstacle::permanent(Vector2::new(50.0, 0.0), 0.5),
        ];
        let mut sim = Sim::new(&config).expect("sim");
        let mut seen = Vec::new();
        let mut heartbeats = 0;
        for _ in 0..100 {
            sim.step(0.01);
            for m in sim.drain_companion() {
                match m {
                    apm::MavMessage::OBSTACLE_DISTANCE_3D(o) => seen.push(o),
                    apm::MavMessage::HEARTBEAT(_) => heartbeats += 1,
                    other => panic!("unexpected {other:?}"),
                }
            }
        }
        // 1 s at 10 Hz: ten reports of the one obstacle in range.
        assert_eq!(seen.len(), 10, "{seen:?}");
        assert!(
            seen[0].x.abs() < 1e-5 && (seen[0].y - 2.0).abs() < 1e-5,
            "{:?}",
            seen[0]
        );
        assert_eq!(seen[0].frame, apm::MavFrame::MAV_FRAME_BODY_FRD);
        assert_eq!(seen[0].obstacle_id, 0);
        assert!(heartbeats >= 1);
    }
}
