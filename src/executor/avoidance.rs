//! The avoidance glue: the perception source's reports as tracks, the
//! chapter-3 planner that goes round the obstacles that stand, and the
//! planner against time for the ones that move, as the executor uses them.
//!
//! In, each step: the reports of the UGV's sensor, the virtual robot's
//! position and its closest point on the mission path, the UGV's speed.
//! Out: what the virtual robot follows ([`Follow`]: the mission path, an
//! avoidance arc, or a stop at a hold point), the planner against time's
//! decision (a cap on Vd, a wait), and when a stop or a wait has gone on
//! long enough to end the mission ([`StopReason`]).
//!
//! The state it owns: the circles the chapter-3 planner goes round (static
//! tracks, which stay known once seen, the mission's map, and a sidestep
//! circle the planner against time asks for), the planner, the tracks, and
//! since when the formation has been stopped or waiting.

use super::observation::{Observation, SeenObstacle};
use super::outcome::StopReason;
use crate::avoid::moving::{self, MoveChoice, MovingObstacle, Route, ROUTE_STEP_M};
use crate::avoid::planner::{self, Planner};
use crate::avoid::tracking::{Report, TrackParams, Tracker};
use crate::core::path::{Closest, Path};
use crate::mission::Mission;
use nalgebra::Vector2;

/// An avoidance stop ends the mission once the UGV has been held this long (s)...
pub const STOP_SETTLE_S: f64 = 2.0;
/// ... and is slower than this (m/s).
pub const STOPPED_SPEED_MPS: f64 = 0.02;
/// Two detections closer than this are the same obstacle (m).
pub const SAME_OBSTACLE_M: f64 = 0.3;
/// Known obstacles from the mission file get ids from here on.
const KNOWN_ID_BASE: u32 = 1_000_000;
/// Sidestep circles get ids from here on (plus the track's id).
const SIDESTEP_ID_BASE: u32 = 2_000_000;
/// A still track whose circle would come this close to the robot (beyond
/// r_avd) stays with the planner against time, m.
const STILL_CLEAR_M: f64 = 0.3;
/// A sidestep circle whose arc is not taken within this long is dropped (s).
const SIDESTEP_TAKE_S: f64 = 1.0;

/// The obstacles, the planners round them, and the stops and waits they cause.
#[derive(Debug, Clone)]
pub(super) struct Avoidance {
    /// Obstacles the chapter-3 planner goes round: static tracks (they stay
    /// known once seen), the mission's map, and a sidestep circle.
    known: Vec<planner::Obstacle>,
    /// `None`: avoidance is off.
    planner: Option<Planner>,
    /// The perception source's reports as tracks (moving or not).
    tracks: Tracker,
    /// The sidestep circle in force, if any.
    sidestep: Option<Sidestep>,
    /// Since when the planner against time has held the formation waiting.
    waiting_since_t_s: Option<f64>,
    /// The last choice of the planner against time (logged when it changes).
    last_move_choice: MoveChoice,
    /// Mission time since which the UGV has been held by an avoidance stop.
    stopped_since_t_s: Option<f64>,
}

/// A sidestep circle handed to the chapter-3 planner.
#[derive(Debug, Clone, Copy)]
struct Sidestep {
    obstacle_id: u32,
    since_t_s: f64,
    /// The planner took an arc round it.
    committed: bool,
}

/// What the chapter-3 planner has the virtual robot follow.
#[derive(Debug, Clone)]
pub(super) enum Follow {
    /// The mission path; `rejoin_arc_m` is set on the step the robot comes
    /// back from an arc, where the mission tracker is seeded.
    Mission { rejoin_arc_m: Option<f64> },
    /// An avoidance arc; `closest` is the robot's closest point on it.
    Arc { closest: Closest },
    /// No safe way on: stop and hold at `hold_point`.
    Stop {
        reason: planner::StopCause,
        hold_point: Vector2<f64>,
    },
}

/// Drops obstacle `id` from the executor's circles and the planner's alike
/// (the two lists must agree: the planner takes its circles from `known`).
fn forget_known(known: &mut Vec<planner::Obstacle>, planner: &mut Planner, id: u32) {
    known.retain(|k| k.id != id);
    planner.forget(id);
}

impl Avoidance {
    /// The planner (when `avoidance.enabled`) with the mission's map known.
    pub(super) fn new(mission: &Mission) -> Avoidance {
        let planner = mission.avoidance.enabled.then(|| {
            Planner::new(planner::AvoidanceParams {
                r_det_m: mission.avoidance.r_det_m,
                default_r_avd_m: mission.avoidance.r_avd_m,
                cluster: mission.avoidance.cluster,
            })
        });
        let mut known = Vec::new();
        for (i, o) in mission.avoidance.known_obstacles.iter().enumerate() {
            known.push(planner::Obstacle {
                centre_m: Vector2::new(o.x_m, o.y_m),
                r_avd_m: o.r_avd_m.unwrap_or(mission.avoidance.r_avd_m),
                id: KNOWN_ID_BASE + i as u32,
            });
        }
        Avoidance {
            known,
            planner,
            tracks: Tracker::new(TrackParams::default()),
            sidestep: None,
            waiting_since_t_s: None,
            last_move_choice: MoveChoice::Clear,
            stopped_since_t_s: None,
        }
    }

    /// Obstacles known to the planner so far.
    pub(super) fn known(&self) -> &[planner::Obstacle] {
        &self.known
    }

    /// The active avoidance arc.
    pub(super) fn active_arc(&self) -> Option<&planner::ArcPath> {
        self.planner.as_ref().and_then(|p| p.active_arc())
    }

    /// Whether an avoidance arc is followed.
    pub(super) fn on_arc(&self) -> bool {
        self.active_arc().is_some()
    }

    /// Tracks the reports; a track that stands is a circle for the chapter-3
    /// planner (its first report's centre, as the thesis keeps the first
    /// detection; it stays known once seen), one that moves is the planner
    /// against time's and leaves the planner's circles.
    pub(super) fn remember(
        &mut self,
        now_s: f64,
        robot: Vector2<f64>,
        seen: &[SeenObstacle],
        default_r_avd_m: f64,
    ) {
        let reports: Vec<Report> = seen
            .iter()
            .map(|o| Report {
                centre_m: o.centre_m,
                r_avd_m: o.r_avd_m,
                t_s: o.t_s,
                may_move: o.may_move,
                swing_m: o.swing_m,
            })
            .collect();
        self.tracks.update(now_s, &reports);
        for track in self.tracks.tracks() {
            let index = self.known.iter().position(|k| k.id == track.id);
            match (track.moving, index) {
                (true, Some(_)) => {
                    if let Some(p) = self.planner.as_mut() {
                        forget_known(&mut self.known, p, track.id);
                    }
                    tracing::info!(
                        "avoidance: obstacle {} moves ({:.2} m/s): planned against in time",
                        track.id,
                        track.speed_mps()
                    );
                }
                (false, None) => {
                    // A person who stopped stands where they stopped; next
                    // to the robot they stay the planner against time's (a
                    // circle round the robot would stop it where it is).
                    let centre_m = if track.ever_moved {
                        track.position_m
                    } else {
                        track.first_position_m
                    };
                    let r_avd_m = track.r_avd_m.unwrap_or(default_r_avd_m);
                    if track.ever_moved && (centre_m - robot).norm() < r_avd_m + STILL_CLEAR_M {
                        continue;
                    }
                    let already = self
                        .known
                        .iter()
                        .any(|k| (k.centre_m - centre_m).norm() < SAME_OBSTACLE_M);
                    if !already {
                        self.known.push(planner::Obstacle {
                            centre_m,
                            r_avd_m: track.r_avd_m.unwrap_or(default_r_avd_m),
                            id: track.id,
                        });
                    }
                }
                _ => {}
            }
        }
    }

    /// What the chapter-3 planner has the robot at `robot` follow, given its
    /// closest point on the mission path (`mission_arc_m`); the mission path
    /// when avoidance is off. A sidestep circle that leaves no way on is dropped,
    /// not stopped for: it was only one way of letting an obstacle by.
    pub(super) fn follow(
        &mut self,
        robot: Vector2<f64>,
        path: &Path,
        mission_arc_m: f64,
    ) -> Follow {
        let Some(planner) = self.planner.as_mut() else {
            return Follow::Mission { rejoin_arc_m: None };
        };
        match planner.update(robot, &self.known, path, mission_arc_m) {
            planner::Guidance::FollowMission { rejoin_arc_m } => Follow::Mission { rejoin_arc_m },
            planner::Guidance::FollowArc { closest, .. } => Follow::Arc { closest },
            planner::Guidance::Stop { reason, .. }
                if self
                    .sidestep
                    .is_some_and(|s| reason.involves(s.obstacle_id)) =>
            {
                let id = self.sidestep.take().map_or(0, |s| s.obstacle_id);
                forget_known(&mut self.known, planner, id);
                tracing::debug!("avoidance: sidestep circle {id} dropped: {reason}");
                Follow::Mission { rejoin_arc_m: None }
            }
            planner::Guidance::Stop { reason, hold_point } => Follow::Stop { reason, hold_point },
        }
    }

    /// Notes this step's avoidance stop (`None`: none); once the UGV has
    /// been held [`STOP_SETTLE_S`] and come to rest, the mission ends
    /// stopped, short of its goal: the reason is handed back.
    pub(super) fn note_stop(
        &mut self,
        obs: &Observation,
        stop: Option<&planner::StopCause>,
    ) -> Option<StopReason> {
        match (stop, self.stopped_since_t_s) {
            (Some(reason), None) => {
                tracing::warn!("avoidance: {reason}");
                self.stopped_since_t_s = Some(obs.t_s);
                None
            }
            (Some(reason), Some(since)) => {
                let at_rest = obs.ugv.speed_mps.abs() < STOPPED_SPEED_MPS;
                (obs.t_s - since > STOP_SETTLE_S && at_rest).then(|| StopReason::NoSafeWay {
                    cause: reason.clone(),
                })
            }
            (None, _) => {
                self.stopped_since_t_s = None;
                None
            }
        }
    }

    /// The planner against time's decision for this step (`None`: avoidance
    /// off). Hands a sidestep circle to the chapter-3 planner when asked,
    /// and takes it back once its arc is done. `arc_closest_m` is the
    /// robot's closest point on the arc it follows, `vmax_mps` the
    /// controller's top speed.
    pub(super) fn plan_against_time(
        &mut self,
        obs: &Observation,
        mission: &Mission,
        mission_closest: Closest,
        arc_closest_m: Option<f64>,
        vmax_mps: f64,
    ) -> Option<moving::Decision> {
        let planner = self.planner.as_mut()?;
        let active = planner.active_arc().map(|a| a.obstacle_id);
        if let Some(s) = self.sidestep.as_mut() {
            if active == Some(s.obstacle_id) {
                s.committed = true;
            }
            let done = (s.committed && active != Some(s.obstacle_id))
                || (!s.committed && obs.t_s - s.since_t_s > SIDESTEP_TAKE_S);
            if done {
                forget_known(&mut self.known, planner, s.obstacle_id);
                self.sidestep = None;
            }
        }
        let cfg = &mission.avoidance;
        let known = &self.known;
        // Moving tracks, and people standing still who are not circles yet.
        let obstacles: Vec<MovingObstacle> = self
            .tracks
            .tracks()
            .iter()
            .filter(|t| t.moving || (t.ever_moved && !known.iter().any(|k| k.id == t.id)))
            .map(|t| MovingObstacle::from_track(t, obs.t_s, cfg.r_avd_m))
            .collect();
        let params = moving::MovingParams {
            control_point_m: mission.ugv.control_point_m,
            ..cfg.moving
        };
        let length_m = vmax_mps * params.horizon_s + 1.0;
        let route = self.route_ahead(&mission.path, mission_closest, arc_closest_m, length_m);
        let mut decision = match route {
            Some(route) => moving::decide(
                &params,
                &route,
                obs.ugv.speed_mps.max(0.0),
                vmax_mps,
                &obstacles,
            ),
            // No route (a degenerate path): nothing to plan along, stop if
            // anything moves.
            None if !obstacles.is_empty() => moving::Decision {
                choice: MoveChoice::Wait,
                speed_limit_mps: 0.0,
                track_id: None,
                worst_margin_m: f64::NEG_INFINITY,
                sidestep: None,
            },
            None => return None,
        };
        if let (Some(side), None) = (decision.sidestep, self.sidestep) {
            self.step_aside(side, obs.t_s);
            // Hold until the arc is taken on the next step: its entry is
            // just ahead and must not be driven past.
            decision.speed_limit_mps = 0.0;
        }
        if decision.choice != self.last_move_choice {
            tracing::debug!(
                "avoidance in time: {:?} (obstacle {:?}, margin {:.2} m, Vd ≤ {:.2} m/s)",
                decision.choice,
                decision.track_id,
                decision.worst_margin_m,
                decision.speed_limit_mps
            );
            self.last_move_choice = decision.choice;
        }
        Some(decision)
    }

    /// Hands the sidestep circle the planner against time asks for to the
    /// chapter-3 planner.
    fn step_aside(&mut self, side: moving::Sidestep, t_s: f64) {
        let id = SIDESTEP_ID_BASE + side.track_id;
        let circle = planner::Obstacle {
            centre_m: side.centre_m,
            r_avd_m: side.r_avd_m,
            id,
        };
        self.known.retain(|k| k.id != id);
        self.known.push(circle);
        if let Some(p) = self.planner.as_mut() {
            p.insert(circle);
        }
        self.sidestep = Some(Sidestep {
            obstacle_id: id,
            since_t_s: t_s,
            committed: false,
        });
        tracing::info!(
            "avoidance: obstacle {} comes at the formation: stepping aside round ({:.2}, {:.2}), r {:.2} m",
            side.track_id,
            side.centre_m.x,
            side.centre_m.y,
            side.r_avd_m
        );
    }

    /// Notes whether the planner against time holds the formation waiting;
    /// a wait longer than `max_wait_s` ends the mission, stopped with its
    /// reason (handed back).
    pub(super) fn note_waiting(
        &mut self,
        obs: &Observation,
        decision: Option<&moving::Decision>,
        max_wait_s: f64,
    ) -> Option<StopReason> {
        let waiting = decision.is_some_and(|d| d.speed_limit_mps <= 0.0);
        if !waiting {
            self.waiting_since_t_s = None;
            return None;
        }
        let since = *self.waiting_since_t_s.get_or_insert(obs.t_s);
        (obs.t_s - since > max_wait_s).then(|| StopReason::Blocked {
            obstacle: decision.and_then(|d| d.track_id),
            waited_s: obs.t_s - since,
        })
    }

    /// The route ahead of the virtual robot: the path being followed from its
    /// closest point (an arc, then the mission where it rejoins).
    fn route_ahead(
        &self,
        mission: &Path,
        mission_closest: Closest,
        arc_closest_m: Option<f64>,
        length_m: f64,
    ) -> Option<Route> {
        let n = (length_m / ROUTE_STEP_M).ceil().min(100_000.0) as usize + 1;
        let mut points = Vec::with_capacity(n);
        match (self.active_arc(), arc_closest_m) {
            (Some(arc), Some(from_m)) => {
                let arc_left_m = (arc.path.length_m() - from_m).max(0.0);
                for i in 0..n {
                    let s = i as f64 * ROUTE_STEP_M;
                    if s <= arc_left_m {
                        points.push(arc.path.point_at(from_m + s));
                    } else if let planner::Rejoin::Mission { arc_m } = arc.rejoin {
                        points.push(mission.point_at(arc_m + (s - arc_left_m)));
                    } else {
                        // Rejoining an arc below: go on straight (the route's end).
                        break;
                    }
                }
            }
            _ => {
                for i in 0..n {
                    points.push(mission.point_at(mission_closest.arc_m + i as f64 * ROUTE_STEP_M));
                }
            }
        }
        Route::new(points)
    }
}
