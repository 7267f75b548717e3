//! A companion computer on the rover: the perception source that reports
//! obstacles, as a real one (a lidar node, an ArUco/depth pipeline) does.
//!
//! Two kinds of report ([`CompanionReport`]): OBSTACLE_DISTANCE_3D (one
//! message per obstacle, its measured centre) or OBSTACLE_DISTANCE (a ring
//! of 72 sectors of 5°, clockwise from the rover's front, MAV_FRAME_BODY_FRD,
//! the nearest surface in each, in cm; max_distance + 1 where nothing is in
//! range — what a 2-D lidar driver sends).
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
//! Obstacles are reported where they are at the instant of the report
//! (a moving one's current centre, measured along the line of sight);
//! `obstacle_id` is the obstacle's index in the world, stable over the run,
//! so a tracker may associate reports by it or ignore it.
//!
//! In: sim time and the world. Out: the messages to send ([`Companion::drain`]).

use mavlink::dialects::ardupilotmega as apm;

use super::{boot_ms, HEARTBEAT_PERIOD_S};
// A field of SimConfig, so defined with the configuration; named here too,
// beside the companion that sends what it selects.
pub use crate::config::CompanionReport;
use crate::physics::World;

/// MAV_COMP_ID_OBSTACLE_AVOIDANCE.
pub const COMPANION_COMPONENT_ID: u8 = 196;
/// Closest the obstacle sensor reports, m.
pub const SENSOR_MIN_DISTANCE_M: f64 = 0.1;
/// Sectors of the ring.
pub const SECTORS: usize = 72;
/// Width of a sector, degrees.
pub const SECTOR_DEG: u8 = 5;

/// The companion.
#[derive(Debug, Clone)]
pub struct Companion {
    /// Report period, s; `None`: no companion.
    period_s: Option<f64>,
    range_m: f64,
    report: CompanionReport,
    next_report_s: f64,
    next_heartbeat_s: f64,
    outbox: Vec<apm::MavMessage>,
}

impl Companion {
    pub fn new(rate_hz: f64, range_m: f64, report: CompanionReport) -> Companion {
        Companion {
            period_s: (rate_hz > 0.0).then(|| 1.0 / rate_hz),
            range_m,
            report,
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
            self.outbox.push(super::onboard_computer_heartbeat());
        }
        if t_s + 1e-9 >= self.next_report_s {
            self.next_report_s = t_s + period;
            match self.report {
                CompanionReport::Obstacle3d => {
                    self.outbox
                        .extend(obstacle_messages(world, t_s, self.range_m))
                }
                CompanionReport::Sectors => {
                    self.outbox.push(sector_message(world, t_s, self.range_m))
                }
            }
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

/// OBSTACLE_DISTANCE: in each 5° sector (clockwise from the rover's front)
/// the nearest obstacle surface along its centre ray, in cm.
pub fn sector_message(world: &World, t_s: f64, range_m: f64) -> apm::MavMessage {
    let r = world.rover().state;
    let max_cm = (range_m * 100.0)
        .round()
        .clamp(0.0, f64::from(u16::MAX - 1)) as u16;
    // Where each standing obstacle is now (moving ones move between rings).
    let standing: Vec<_> = world.obstacles_now().filter(|o| o.present).collect();
    let mut distances = [max_cm.saturating_add(1); SECTORS];
    for (i, d) in distances.iter_mut().enumerate() {
        let cw = (f64::from(SECTOR_DEG) * i as f64).to_radians();
        let heading = r.yaw_rad - cw;
        let dir = nalgebra::Vector2::new(heading.cos(), heading.sin());
        // The ray p + s·dir meets a circle |p + s·dir − c| = radius.
        let nearest = standing
            .iter()
            .filter_map(|o| {
                let m = r.pos_m - o.centre_m;
                let b = m.dot(&dir);
                let c = m.norm_squared() - o.radius_m * o.radius_m;
                let disc = b * b - c;
                (disc >= 0.0)
                    .then(|| -b - disc.sqrt())
                    .filter(|s| *s >= 0.0)
            })
            .reduce(f64::min);
        if let Some(s) = nearest.filter(|s| *s <= range_m) {
            *d = (s * 100.0).round() as u16;
        }
    }
    apm::MavMessage::OBSTACLE_DISTANCE(apm::OBSTACLE_DISTANCE_DATA {
        time_usec: (t_s.max(0.0) * 1e6) as u64,
        distances,
        min_distance: (SENSOR_MIN_DISTANCE_M * 100.0) as u16,
        max_distance: max_cm,
        sensor_type: apm::MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
        increment: SECTOR_DEG,
        increment_f: 0.0,
        angle_offset: 0.0,
        frame: apm::MavFrame::MAV_FRAME_BODY_FRD,
    })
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

    #[test]
    fn a_moving_obstacle_is_reported_where_it_is_now_under_its_index() {
        use crate::physics::{Motion, MotionKind};
        // GIVEN a rover at the origin facing east and an obstacle 3 m ahead
        // walking north at 1 m/s from mission time 0
        let mut config = SimConfig::default();
        config.mission_clock = crate::config::MissionClock::External;
        config.world.obstacles = vec![Obstacle {
            motion: Motion {
                kind: MotionKind::Line {
                    velocity_mps: Vector2::new(0.0, 1.0),
                },
                ..Motion::default()
            },
            ..Obstacle::permanent(Vector2::new(3.0, 0.0), 0.5)
        }];
        let mut sim = Sim::new(&config).expect("sim");
        sim.start_mission_clock_at(0.0);
        let mut last = None;
        // WHEN 2 s pass
        for _ in 0..200 {
            sim.step(0.01);
            for m in sim.drain_companion() {
                if let apm::MavMessage::OBSTACLE_DISTANCE_3D(o) = m {
                    last = Some(o);
                }
            }
        }
        // THEN the last report has it 3 m ahead and t m to the left at its
        // time t (body FRD: y negative), still as obstacle 0
        let o = last.expect("reported");
        let t_s = f64::from(o.time_boot_ms) / 1000.0;
        assert!(t_s > 1.8, "{o:?}");
        let left_m = -f64::from(o.y);
        assert!(
            (o.x - 3.0).abs() < 1e-4 && (left_m - t_s).abs() < 1e-4,
            "{o:?}"
        );
        assert_eq!(o.obstacle_id, 0);
    }

    #[test]
    fn sectors_see_the_nearest_surface_clockwise_from_the_front() {
        // Rover at the origin facing north; a 0.5 m obstacle 2 m east (to its right).
        let mut config = SimConfig::default();
        config.world.rover_start =
            crate::physics::RoverState::at_rest(Vector2::zeros(), std::f64::consts::FRAC_PI_2);
        config.world.obstacles = vec![Obstacle::permanent(Vector2::new(2.0, 0.0), 0.5)];
        config.companion_report = CompanionReport::Sectors;
        let mut sim = Sim::new(&config).expect("sim");
        sim.step(0.01);
        let ring = sim
            .drain_companion()
            .into_iter()
            .find_map(|m| match m {
                apm::MavMessage::OBSTACLE_DISTANCE(o) => Some(o),
                _ => None,
            })
            .expect("a ring");
        // 90° clockwise from the front = sector 18: the surface 1.5 m away.
        assert_eq!(ring.distances[18], 150);
        assert_eq!(ring.frame, apm::MavFrame::MAV_FRAME_BODY_FRD);
        // Behind and in front: nothing in range.
        assert_eq!(ring.distances[0], ring.max_distance + 1);
        assert_eq!(ring.distances[54], ring.max_distance + 1);
    }
}
