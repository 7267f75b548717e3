//! Guidance: what the virtual robot follows and what shape the formation
//! holds. The path reference is the mission path's closest point (tracked
//! in a window, as the thesis paths cross themselves), an avoidance arc, or
//! a hold point when no safe arc exists; the formation goal is a phase's
//! formation evaluated at the UGV's heading.
//!
//! In, each step: the UGV's control point h1, the chapter-3 planner's
//! choice ([`super::avoidance::Avoidance::follow`]), the UGV's pose. Out:
//! the controller's [`PathRef`], whether an arc is followed, the stop cause
//! when the formation must hold, the closest point on the mission path (the
//! formation's progress), and the [`ShapeGoal`] of a formation.
//!
//! The state it owns: the mission path's tracker (frozen while an arc is
//! followed, re-seeded where the arc rejoins) and the robot's closest point
//! on the arc it follows.

use super::avoidance::{Avoidance, Follow};
use crate::avoid::planner::StopCause;
use crate::core::control::{PathRef, ShapeGoal, UgvState};
use crate::core::frames::Enu;
use crate::core::path::{Closest, Path, PathTracker, DEFAULT_HALF_WINDOW_M};
use crate::mission::{FormationId, Mission, PhaseKind};

/// Where the virtual robot is on the paths it follows.
#[derive(Debug, Clone)]
pub(super) struct Guide {
    tracker: PathTracker,
    /// The closest point on the mission path last step (held while an arc
    /// is followed: the robot is off the path on purpose).
    last_mission_closest: Option<Closest>,
    /// The robot's closest point on the arc followed (its arc length, m).
    arc_closest_m: Option<f64>,
}

impl Guide {
    pub(super) fn new() -> Guide {
        Guide {
            tracker: PathTracker::new(DEFAULT_HALF_WINDOW_M),
            last_mission_closest: None,
            arc_closest_m: None,
        }
    }

    /// Distance travelled along the mission path so far (m).
    pub(super) fn progress_m(&self) -> f64 {
        self.tracker.progress_m()
    }

    /// Arc length of the robot's closest point on the mission path (m);
    /// `None` before the first step.
    pub(super) fn mission_arc_m(&self) -> Option<f64> {
        self.tracker.arc_m()
    }

    /// The robot's closest point on the avoidance arc it follows (m).
    pub(super) fn arc_closest_m(&self) -> Option<f64> {
        self.arc_closest_m
    }

    /// What to follow, and the closest point on the mission path. While an
    /// avoidance arc is followed the mission tracker is frozen (the robot is
    /// off the path on purpose) and re-seeded at the rejoin point after it.
    pub(super) fn update(
        &mut self,
        path: &Path,
        h1: Enu,
        avoid: &mut Avoidance,
    ) -> (Follow, Closest) {
        let mission_closest = match (avoid.on_arc(), self.last_mission_closest) {
            (true, Some(c)) => c,
            _ => self.tracker.update(path, h1.xy()),
        };
        let follow = avoid.follow(h1.xy(), path, mission_closest.arc_m);
        if let Follow::Mission {
            rejoin_arc_m: Some(arc),
        } = follow
        {
            self.tracker.seed_at(path, arc);
            let c = self.tracker.update(path, h1.xy());
            self.last_mission_closest = Some(c);
            return (follow, c);
        }
        self.last_mission_closest = Some(mission_closest);
        (follow, mission_closest)
    }

    /// The reference on the path being followed: the mission path, an
    /// avoidance arc, or a hold point when no safe arc exists; whether it is
    /// an arc; and the stop's cause when the formation holds.
    pub(super) fn reference(
        &mut self,
        follow: Follow,
        h1: Enu,
        mission_closest: Closest,
    ) -> (PathRef, bool, Option<StopCause>) {
        match follow {
            Follow::Mission { .. } => {
                self.arc_closest_m = None;
                (
                    PathRef {
                        closest: mission_closest.point,
                        distance_m: mission_closest.distance_m,
                        heading_rad: mission_closest.heading_rad,
                    },
                    false,
                    None,
                )
            }
            Follow::Arc { closest: c } => {
                self.arc_closest_m = Some(c.arc_m);
                (
                    PathRef {
                        closest: c.point,
                        distance_m: c.distance_m,
                        heading_rad: c.heading_rad,
                    },
                    true,
                    None,
                )
            }
            Follow::Stop { reason, hold_point } => (
                PathRef {
                    closest: hold_point,
                    distance_m: (hold_point - h1.xy()).norm(),
                    heading_rad: mission_closest.heading_rad,
                },
                false,
                Some(reason),
            ),
        }
    }
}

/// The shape goal of a phase's formation for the UGV's pose.
pub(super) fn formation_goal(mission: &Mission, id: &FormationId, ugv: &UgvState) -> ShapeGoal {
    let f = mission.formation(id);
    ShapeGoal::Formation {
        rho_m: f.rho_m,
        alpha_rad: f.alpha.at(ugv.yaw_rad),
        beta_rad: f.beta.at(ugv.yaw_rad),
        alpha_rate_radps: if f.alpha.depends_on_heading() {
            ugv.turn_rate_radps
        } else {
            0.0
        },
    }
}

/// Hold (phase `index`): keep the last navigate formation before it if any,
/// else the UAV's offset now.
pub(super) fn hold_goal(mission: &Mission, index: usize, ugv: &UgvState) -> ShapeGoal {
    let last = mission.phases[..index]
        .iter()
        .rev()
        .find_map(|p| match &p.kind {
            PhaseKind::Navigate { formation, .. } => Some(formation),
            _ => None,
        });
    match last {
        Some(id) => formation_goal(mission, id, ugv),
        None => ShapeGoal::None,
    }
}
