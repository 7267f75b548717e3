//! The perception source as the supervisor knows it: its obstacle reports
//! placed in the mission frame, when it was last heard, its clock, its
//! link's counters.
//!
//! In: OBSTACLE_DISTANCE_3D (body FRD or local NED) and OBSTACLE_DISTANCE
//! (range sectors) reports, with the UGV's view and the mission frame to
//! place them. Out: the newest report per obstacle, fresh ones for the
//! observation; whether the source has gone silent.
//!
//! A report is placed with the UGV pose of the moment it arrives: a
//! body-frame reading placed later would move with the UGV.

use super::source_clock::SourceClock;
use super::view::{At, LinkCounters, VehicleView};
use super::{MAX_TRACKED_OBSTACLES, OBSTACLE_FRESH_S, POSE_SKEW_S, SECTOR_OBSTACLE_ID_BASE};
use crate::core::frames::YawEnu;
use crate::link::codec::{ObstaclePosition, ObstacleReport, ObstacleSectors};
use crate::link::frame::MissionFrame;
use nalgebra::Vector2;

/// An obstacle report in the mission frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedObstacle {
    pub obstacle_id: u16,
    pub centre_m: Vector2<f64>,
    /// How far the UGV's turning may have swung it (m): its range × the
    /// turn rate × [`POSE_SKEW_S`].
    pub swing_m: f64,
}

impl PlacedObstacle {
    /// A ring of range sectors guesses its centre from the nearest return,
    /// which slides as the UGV passes: it never counts as moving.
    pub fn may_move(&self) -> bool {
        self.obstacle_id < SECTOR_OBSTACLE_ID_BASE
    }
}

/// The perception source.
#[derive(Debug, Clone, Default)]
pub(super) struct Perception {
    /// The newest report per obstacle id, placed when it arrived.
    obstacles: Vec<At<PlacedObstacle>>,
    pub counters: LinkCounters,
    /// When it was last heard (a report or its HEARTBEAT).
    heard_s: Option<f64>,
    /// Its clock (OBSTACLE_DISTANCE_3D's `time_boot_ms`) in run time:
    /// reports are tracked at the time they were measured, not read.
    clock: SourceClock,
}

impl Perception {
    pub fn heard(&mut self, now_s: f64) {
        self.heard_s = Some(now_s);
    }

    pub fn ever_heard(&self) -> bool {
        self.heard_s.is_some()
    }

    /// Silent for longer than `timeout_s` (or never heard).
    pub fn silent(&self, now_s: f64, timeout_s: f64) -> bool {
        self.heard_s.is_none_or(|t| now_s - t > timeout_s)
    }

    /// Whether any obstacle report came.
    pub fn any_report(&self) -> bool {
        !self.obstacles.is_empty()
    }

    /// An OBSTACLE_DISTANCE_3D: placed and kept at the time it was measured.
    pub fn on_report(
        &mut self,
        o: &ObstacleReport,
        ugv: &VehicleView,
        frame: Option<&MissionFrame>,
        now_s: f64,
    ) {
        self.heard(now_s);
        let measured_s = self
            .clock
            .measured_at(f64::from(o.time_boot_ms) / 1000.0, now_s);
        if let Some(p) = frame.and_then(|f| place(o, ugv, f)) {
            self.remember(p, measured_s);
        }
    }

    /// An OBSTACLE_DISTANCE: each run of sectors that sees something.
    pub fn on_sectors(
        &mut self,
        o: &ObstacleSectors,
        ugv: &VehicleView,
        frame: Option<&MissionFrame>,
        radius_m: f64,
        now_s: f64,
    ) {
        self.heard(now_s);
        let Some(frame) = frame else {
            return;
        };
        for p in place_sectors(o, ugv, frame, radius_m) {
            self.remember(p, now_s);
        }
    }

    fn remember(&mut self, o: PlacedObstacle, at_s: f64) {
        let report = At { value: o, at_s };
        if let Some(old) = self
            .obstacles
            .iter_mut()
            .find(|r| r.value.obstacle_id == o.obstacle_id)
        {
            *old = report;
        } else {
            if self.obstacles.len() >= MAX_TRACKED_OBSTACLES {
                self.obstacles.remove(0);
            }
            self.obstacles.push(report);
        }
    }

    /// The reports young enough to use at `now_s`.
    pub fn fresh(&self, now_s: f64) -> impl Iterator<Item = &At<PlacedObstacle>> {
        self.obstacles
            .iter()
            .filter(move |o| now_s - o.at_s < OBSTACLE_FRESH_S)
    }
}

/// Places a report in the mission frame with the UGV's pose now; `None`
/// before the UGV's pose is known. The pose comes in other messages, at
/// other instants: a yaw 40 ms older than the report on a UGV turning at
/// 1 rad/s swings a box 1.2 m away by 5 cm a report (measured over UDP),
/// which the tracker must not read as walking.
fn place(o: &ObstacleReport, ugv: &VehicleView, frame: &MissionFrame) -> Option<PlacedObstacle> {
    let mut swing_m = 0.0;
    let centre_m = match o.position {
        ObstaclePosition::BodyFrd(frd) => {
            let turn = ugv.yaw_rate_enu_radps().unwrap_or(0.0).abs();
            swing_m = turn * frd.forward_m().hypot(frd.right_m()) * POSE_SKEW_S;
            let pos = ugv.position_in(frame)?;
            frd.level_to_enu(pos, ugv.yaw_enu()?).xy()
        }
        // Local NED positions are relative to the UGV's EKF origin.
        ObstaclePosition::LocalNed(ned) => frame.local_to_mission(&ugv.ekf_origin?.value, ned).xy(),
    };
    Some(PlacedObstacle {
        obstacle_id: o.obstacle_id,
        centre_m,
        swing_m,
    })
}

/// A ring of range sectors as obstacles: each run of neighbouring sectors
/// that see something is one obstacle, centred `radius_m` beyond the
/// nearest return along its ray (a range sensor sees a surface, the planner
/// wants a centre).
fn place_sectors(
    o: &ObstacleSectors,
    ugv: &VehicleView,
    frame: &MissionFrame,
    radius_m: f64,
) -> Vec<PlacedObstacle> {
    let (Some(pos), Some(yaw)) = (ugv.position_in(frame), ugv.yaw_enu()) else {
        return Vec::new();
    };
    let n = o.distances_m.len();
    // Start the scan after an empty sector so a run across index 0 stays whole.
    let Some(start) = (0..n).find(|&i| o.distances_m[i].is_none()) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut run: Option<(usize, f64)> = None;
    for k in 1..=n {
        let i = (start + k) % n;
        match (o.distances_m[i], run) {
            (Some(d), None) => run = Some((i, d)),
            (Some(d), Some((_, best))) if d < best => run = Some((i, d)),
            (Some(_), Some(_)) | (None, None) => {}
            (None, Some((nearest, d))) => {
                // Sector angles run clockwise from the front (or north).
                let cw_rad = o.angle_offset_rad + o.increment_rad * nearest as f64;
                let from = if o.north_aligned { YawEnu::NORTH } else { yaw };
                let (s, c) = from.turned_clockwise(cw_rad).0.sin_cos();
                let reach = d + radius_m;
                out.push(PlacedObstacle {
                    obstacle_id: SECTOR_OBSTACLE_ID_BASE.saturating_add(nearest as u16),
                    centre_m: Vector2::new(pos.0.x + c * reach, pos.0.y + s * reach),
                    swing_m: 0.0,
                });
                run = None;
            }
        }
    }
    out
}
