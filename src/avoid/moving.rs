//! Planning against time for moving obstacles, as the thesis proposes for
//! them in chapter 5: "stop the robots and wait on the path until the moving
//! obstacles no longer pose a risk, or even change the formation's speed so
//! that the formation and the moving obstacle do not occupy the path at the
//! same time").
//!
//! The controller's speed along the path is free (Vd may be anything down to
//! 0, 2.20–2.21), so the path ahead can be kept and only *when* the formation
//! is where is chosen. Each control step, for every moving track, its centre
//! is predicted at constant velocity over a horizon, and a set of speed
//! profiles along the route ahead (the path being followed: the mission, or
//! an avoidance arc and the mission after it) is checked against the
//! predictions. A profile is safe when, at every instant of the horizon, the
//! virtual robot is at least r_avd plus a margin from every prediction (the
//! margin grows with the prediction's age: people turn). Of the safe
//! profiles the one that gets farthest wins: keep the speed, slow down, go on
//! and stop short, or stop and wait. When none is safe, even waiting where
//! the formation stands (an obstacle coming head-on along the path, or one
//! overtaking from behind faster than the formation), the formation steps
//! aside: a sidestep circle just ahead of the robot, offset towards the
//! obstacle's side, is handed to the chapter-3 planner as a static obstacle,
//! so the formation leaves the path on the side away from the obstacle and
//! the speed profiles, now along that arc, wait at its far side until the
//! obstacle has passed.
//!
//! Whatever the predictions say, a profile is also checked against every
//! obstacle standing still from now on, over the next [`STAND_HORIZON_S`]:
//! the UGV must be able to stop r_avd short of a person who stops or turns
//! (a walker's next leg is anyone's guess), and one already closer must not
//! be closed in on. A profile that fails this is never taken, not even when
//! nothing keeps the margin and the one with the most room is wanted: in a
//! crowd, the UGV then stops rather than squeeze past someone to get away
//! from someone else. A track slower than [`STANDING_BELOW_MPS`] is
//! predicted standing: its velocity is the track's noise.
//!
//! `moving = "stop_and_wait"` keeps the thesis' option alone, for
//! comparison: full speed while the full-speed profile is safe, else stop.
//!
//! Pure: no I/O, no clocks.

use crate::avoid::tracking::Track;
use crate::core::path::Point;
use std::f64::consts::FRAC_1_SQRT_2;

/// How moving obstacles are answered (`avoidance.moving`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MovingMode {
    /// Keep, slow, stop short, wait, or step aside (the default).
    Plan,
    /// The thesis' option only: stop and wait while the way is not clear.
    StopAndWait,
}

/// What the planner against time may do, and how safe it must be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingParams {
    pub mode: MovingMode,
    /// How far ahead in time the predictions reach (s).
    pub horizon_s: f64,
    /// Added to a track's r_avd (m): the prediction is only a prediction.
    pub margin_m: f64,
    /// The margin grows by this fraction of the obstacle's speed per second
    /// of prediction, up to `max_growth_m`: a person may turn (a walker
    /// that turns by 60° is off its straight line by its speed × t).
    pub growth_per_speed: f64,
    pub max_growth_m: f64,
    /// The formation's speed changes at most this fast in the profiles (m/s²).
    pub accel_mps2: f64,
    /// The route is the control point's, this far ahead of the UGV's body
    /// centre (the axle midpoint, thesis a): distances to obstacles are
    /// the body's, which lags the control point by up to this much.
    pub control_point_m: f64,
}

impl Default for MovingParams {
    fn default() -> Self {
        MovingParams {
            mode: MovingMode::Plan,
            horizon_s: DEFAULT_HORIZON_S,
            margin_m: DEFAULT_MARGIN_M,
            growth_per_speed: 0.5,
            max_growth_m: 0.5,
            accel_mps2: 0.5,
            control_point_m: 0.0,
        }
    }
}

/// A person who has just set off is also assumed to walk this fast, m/s:
/// the estimate of one who set off at 1.2 m/s reads a third of it in the
/// first tenths of a second.
pub const BRISK_WALK_MPS: f64 = 1.4;

/// Default prediction horizon, s.
pub const DEFAULT_HORIZON_S: f64 = 6.0;
/// Default margin over r_avd for a moving obstacle, m.
pub const DEFAULT_MARGIN_M: f64 = 0.3;
/// Time step of the profile check, s.
const CHECK_STEP_S: f64 = 0.1;
/// Fractions of Vmax the profiles cruise at.
const SPEED_FRACTIONS: [f64; 5] = [1.0, 0.75, 0.5, 0.3, 0.15];
/// After how long a profile stops (s); `INFINITY`: it never does.
const STOP_AFTER_S: [f64; 9] = [f64::INFINITY, 6.0, 4.5, 3.5, 2.5, 2.0, 1.5, 1.0, 0.5];
/// Slack below an obstacle's current margin that a profile may use (m):
/// noise in its track, not an approach.
const FLOOR_SLACK_M: f64 = 0.0;
/// Two profiles that get equally far within this are equal (m).
const SAME_PROGRESS_M: f64 = 0.01;

/// The route ahead of the robot: points every [`ROUTE_STEP_M`] from the
/// robot's closest point on the path being followed. Beyond its last point
/// it goes on straight.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    points: Vec<Point>,
}

/// Spacing of a [`Route`]'s points, m.
pub const ROUTE_STEP_M: f64 = 0.05;

impl Route {
    /// `None` with fewer than two points or any non-finite one.
    pub fn new(points: Vec<Point>) -> Option<Route> {
        let finite = points.iter().all(|p| p.x.is_finite() && p.y.is_finite());
        (points.len() >= 2 && finite).then_some(Route { points })
    }

    /// The point `s_m` along the route (≥ 0).
    pub fn point_at(&self, s_m: f64) -> Point {
        let u = (s_m.max(0.0)) / ROUTE_STEP_M;
        let last = self.points.len() - 1;
        let i = (u.floor() as usize).min(last - 1);
        let (a, b) = (self.points[i], self.points[i + 1]);
        a + (b - a) * (u - i as f64)
    }

    /// Unit tangent at `s_m` (of the segment there; the last one beyond).
    pub fn tangent_at(&self, s_m: f64) -> Point {
        let last = self.points.len() - 1;
        let i = ((s_m.max(0.0) / ROUTE_STEP_M).floor() as usize).min(last - 1);
        let d = self.points[i + 1] - self.points[i];
        d.try_normalize(1e-12).unwrap_or(Point::new(1.0, 0.0))
    }
}

/// A moving obstacle as the planner against time sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingObstacle {
    pub track_id: u32,
    /// Centre now (m).
    pub position_m: Point,
    pub velocity_mps: Point,
    /// Robot-centre to obstacle-centre distance to keep (m), before the margin.
    pub r_avd_m: f64,
    /// Its speed estimate is still settling (it has just set off): it is
    /// also checked at [`BRISK_WALK_MPS`] along its heading, if faster.
    pub settling: bool,
}

impl MovingObstacle {
    /// From a track, its centre predicted at `now_s`.
    pub fn from_track(track: &Track, now_s: f64, default_r_avd_m: f64) -> Self {
        MovingObstacle {
            track_id: track.id,
            position_m: track.predicted_at(now_s),
            velocity_mps: track.velocity_mps,
            r_avd_m: track.r_avd_m.unwrap_or(default_r_avd_m),
            settling: track.speed_settling(),
        }
    }
}

/// What was chosen this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MoveChoice {
    /// Nothing moving in the way: full speed.
    Clear,
    /// Full speed is safe with something moving near.
    Keep,
    /// A lower cruise speed, or going on and stopping short.
    Slow,
    /// Stop where it is and wait.
    Wait,
    /// No profile is safe, even waiting: step aside.
    Sidestep,
}

/// A sidestep: a static circle for the chapter-3 planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sidestep {
    pub centre_m: Point,
    pub r_avd_m: f64,
    /// The track it steps aside from.
    pub track_id: u32,
}

/// The planner's answer for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub choice: MoveChoice,
    /// The speed along the path not to exceed now (m/s).
    pub speed_limit_mps: f64,
    /// The track that bound the choice, if any.
    pub track_id: Option<u32>,
    /// The chosen profile's smallest margin over the horizon (m): distance
    /// to a prediction minus what must be kept, or, for an obstacle already
    /// closer than that, minus where it is now; +inf with nothing moving.
    pub worst_margin_m: f64,
    pub sidestep: Option<Sidestep>,
}

/// A speed profile: cruise at `speed_mps` from the current speed, and stop
/// after `stop_after_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Profile {
    speed_mps: f64,
    stop_after_s: f64,
}

/// The outcome of checking one profile.
#[derive(Debug, Clone, Copy)]
struct Check {
    profile: Profile,
    progress_m: f64,
    worst_margin_m: f64,
    worst_track: Option<u32>,
    /// The smallest room kept, over [`STAND_HORIZON_S`], from where every
    /// obstacle is now, as if it stood still from now on, beyond its r_avd
    /// (or, closer already, beyond where it is): negative, the profile
    /// would drive into a person who stops.
    stand_margin_m: f64,
    /// The cap the profile puts on Vd now (m/s): its target when it slows
    /// down, the next step of its ramp when it speeds up.
    next_speed_mps: f64,
}

/// The decision for this step: `route` ahead of the robot, its speed now
/// (m/s, ≥ 0), the top speed (Vmax), the moving obstacles.
pub fn decide(
    params: &MovingParams,
    route: &Route,
    speed_now_mps: f64,
    vmax_mps: f64,
    obstacles: &[MovingObstacle],
) -> Decision {
    let clear = Decision {
        choice: MoveChoice::Clear,
        speed_limit_mps: vmax_mps,
        track_id: None,
        worst_margin_m: f64::INFINITY,
        sidestep: None,
    };
    // A NaN or non-positive top speed plans nothing (nothing can move).
    if obstacles.is_empty() || vmax_mps.is_nan() || vmax_mps <= 0.0 {
        return clear;
    }
    let v0 = speed_now_mps.clamp(0.0, vmax_mps);
    let full = check(
        params,
        route,
        v0,
        Profile {
            speed_mps: vmax_mps,
            stop_after_s: f64::INFINITY,
        },
        obstacles,
    );
    if full.worst_margin_m >= 0.0 && stands_clear(&full) {
        // Near enough to matter if the margin is within the horizon's reach.
        let near = full.worst_margin_m < 2.0 * params.margin_m;
        return Decision {
            choice: if near {
                MoveChoice::Keep
            } else {
                MoveChoice::Clear
            },
            track_id: near.then_some(full.worst_track).flatten(),
            worst_margin_m: full.worst_margin_m,
            ..clear
        };
    }
    let wait = check(
        params,
        route,
        v0,
        Profile {
            speed_mps: 0.0,
            stop_after_s: 0.0,
        },
        obstacles,
    );
    if params.mode == MovingMode::StopAndWait {
        return Decision {
            choice: MoveChoice::Wait,
            speed_limit_mps: 0.0,
            track_id: full.worst_track,
            worst_margin_m: wait.worst_margin_m,
            sidestep: None,
        };
    }
    let mut checks: Vec<Check> = vec![wait];
    for fraction in SPEED_FRACTIONS {
        for stop_after_s in STOP_AFTER_S {
            let profile = Profile {
                speed_mps: fraction * vmax_mps,
                stop_after_s,
            };
            checks.push(check(params, route, v0, profile, obstacles));
        }
    }
    // The safe profile that gets farthest; equal progress, the faster one.
    let best_safe = checks
        .iter()
        .filter(|c| c.worst_margin_m >= 0.0 && stands_clear(c))
        .max_by(|a, b| {
            if (a.progress_m - b.progress_m).abs() < SAME_PROGRESS_M {
                a.profile.speed_mps.total_cmp(&b.profile.speed_mps)
            } else {
                a.progress_m.total_cmp(&b.progress_m)
            }
        })
        .copied();
    if let Some(c) = best_safe {
        let waits = c.progress_m < SAME_PROGRESS_M;
        return Decision {
            choice: if waits {
                MoveChoice::Wait
            } else {
                MoveChoice::Slow
            },
            speed_limit_mps: if waits { 0.0 } else { c.next_speed_mps },
            track_id: full.worst_track,
            worst_margin_m: c.worst_margin_m,
            sidestep: None,
        };
    }
    // Nothing is safe, waiting included. The profile that keeps the most
    // room is taken when it misses the margin by little (the margin is there
    // for that); an obstacle that comes along the route (head-on, or from
    // behind faster than the formation) is stepped aside from: no speed on
    // the route lets it by.
    // Only among profiles that can still stop short of everyone standing
    // where they are now; if none can (the UGV is already too close and
    // moving), the one that intrudes least: the hardest stop.
    let most_room = if checks.iter().any(stands_clear) {
        checks
            .iter()
            .filter(|c| stands_clear(c))
            .max_by(|a, b| {
                a.worst_margin_m
                    .total_cmp(&b.worst_margin_m)
                    .then(a.progress_m.total_cmp(&b.progress_m))
            })
            .copied()
            .unwrap_or(wait)
    } else {
        checks
            .iter()
            .max_by(|a, b| a.stand_margin_m.total_cmp(&b.stand_margin_m))
            .copied()
            .unwrap_or(wait)
    };
    let threat = full
        .worst_track
        .and_then(|id| obstacles.iter().find(|o| o.track_id == id))
        .copied();
    let along_route = threat.is_some_and(|o| moves_along(route, &o));
    if most_room.worst_margin_m >= -SOFT_MISS_M || !along_route {
        let waits = most_room.progress_m < SAME_PROGRESS_M;
        return Decision {
            choice: if waits {
                MoveChoice::Wait
            } else {
                MoveChoice::Slow
            },
            speed_limit_mps: if waits { 0.0 } else { most_room.next_speed_mps },
            track_id: full.worst_track,
            worst_margin_m: most_room.worst_margin_m,
            sidestep: None,
        };
    }
    Decision {
        choice: MoveChoice::Sidestep,
        speed_limit_mps: most_room.next_speed_mps,
        track_id: full.worst_track,
        worst_margin_m: most_room.worst_margin_m,
        sidestep: threat.and_then(|o| sidestep_circle(params, route, &o)),
    }
}

/// Whether `c` keeps r_avd from every obstacle were it to stand still now.
fn stands_clear(c: &Check) -> bool {
    c.stand_margin_m >= -STAND_SLACK_M
}

/// A profile that misses the margin by less than this is taken rather than
/// stepping aside (m).
pub const SOFT_MISS_M: f64 = 0.1;

/// Whether `o` moves along the route near the robot (within 45°, either way).
fn moves_along(route: &Route, o: &MovingObstacle) -> bool {
    let speed = o.velocity_mps.norm();
    speed > 0.0 && route.tangent_at(0.0).dot(&o.velocity_mps).abs() >= FRAC_1_SQRT_2 * speed
}

/// Sidestep circle offset from the path towards the obstacle's side, so the
/// short arc (3.9) leaves the path on the other side. Its entry is just
/// ahead of the robot, so the planner takes the arc at once; on a curve the
/// centre is moved on along the route until the robot is outside the circle
/// by half [`SIDESTEP_ENTRY_M`]. `None` when no such place lies on the route.
pub fn sidestep_circle(
    params: &MovingParams,
    route: &Route,
    o: &MovingObstacle,
) -> Option<Sidestep> {
    // Lateral room to keep at the arc's far side: what the profiles keep.
    let keep_m = o.r_avd_m + params.margin_m;
    let offset_m = SIDESTEP_OFFSET_M;
    let r_avd_m = keep_m + offset_m;
    // Which side of the path the obstacle is on, from where it is now
    // relative to the route near the robot; on the path: keep right (the
    // obstacle counted as on the left).
    let here = route.point_at(0.0);
    let tangent = route.tangent_at(0.0);
    let rel = o.position_m - here;
    let cross = tangent.x * rel.y - tangent.y * rel.x;
    let left_of = |t: Point| Point::new(-t.y, t.x);
    let side = if cross >= -0.05 { 1.0 } else { -1.0 };
    // On a straight route: entry at SIDESTEP_ENTRY_M ahead.
    let straight_m = SIDESTEP_ENTRY_M + (r_avd_m * r_avd_m - offset_m * offset_m).sqrt();
    let mut along_m = straight_m;
    while along_m < straight_m + 3.0 * r_avd_m {
        let centre_m =
            route.point_at(along_m) + side * offset_m * left_of(route.tangent_at(along_m));
        if (centre_m - here).norm() >= r_avd_m + 0.5 * SIDESTEP_ENTRY_M {
            return Some(Sidestep {
                centre_m,
                r_avd_m,
                track_id: o.track_id,
            });
        }
        along_m += ROUTE_STEP_M;
    }
    None
}

/// How far the sidestep circle's centre lies off the path, m.
pub const SIDESTEP_OFFSET_M: f64 = 0.3;
/// How far ahead of the robot the sidestep arc begins, m (inside the
/// planner's switch lead, so it is taken on the step it is offered).
pub const SIDESTEP_ENTRY_M: f64 = 0.05;

/// Walks `profile` along `route` over the horizon against every prediction.
fn check(
    params: &MovingParams,
    route: &Route,
    v0_mps: f64,
    profile: Profile,
    obstacles: &[MovingObstacle],
) -> Check {
    let steps = (params.horizon_s / CHECK_STEP_S).ceil().max(1.0) as usize;
    let dv = params.accel_mps2 * CHECK_STEP_S;
    let mut v = v0_mps;
    let mut s = 0.0;
    let mut worst = f64::INFINITY;
    let mut worst_track = None;
    let mut stand_margin_m = f64::INFINITY;
    let mut next_speed_mps = v0_mps;
    // An obstacle already closer than the margin asks only that the profile
    // not close in further (it cannot be undone by any profile).
    let body_at = |s: f64| route.point_at(s) - params.control_point_m * route.tangent_at(s);
    let here = body_at(0.0);
    let floors: Vec<f64> = obstacles
        .iter()
        .map(|o| {
            ((here - o.position_m).norm() - (o.r_avd_m + params.margin_m)).min(0.0) - FLOOR_SLACK_M
        })
        .collect();
    let stand_floors: Vec<f64> = obstacles
        .iter()
        .map(|o| ((here - o.position_m).norm() - o.r_avd_m).min(0.0))
        .collect();
    for k in 0..=steps {
        let t = k as f64 * CHECK_STEP_S;
        let robot = body_at(s);
        if t <= STAND_HORIZON_S {
            for (o, floor) in obstacles.iter().zip(&stand_floors) {
                let room = (robot - o.position_m).norm() - o.r_avd_m - floor;
                stand_margin_m = stand_margin_m.min(room);
            }
        }
        for (o, floor) in obstacles.iter().zip(&floors) {
            for velocity in hypotheses(o) {
                let growth =
                    (params.growth_per_speed * velocity.norm() * t).min(params.max_growth_m);
                let centre = o.position_m + velocity * t;
                let margin = (robot - centre).norm() - (o.r_avd_m + params.margin_m + growth);
                let over_floor = margin - floor;
                if over_floor < worst {
                    worst = over_floor;
                    worst_track = Some(o.track_id);
                }
            }
        }
        let target = if t >= profile.stop_after_s {
            0.0
        } else {
            profile.speed_mps
        };
        v = if v < target {
            (v + dv).min(target)
        } else {
            (v - dv).max(target)
        };
        if k == 0 {
            // Slowing down, the cap is the profile's target at once: the
            // UGV then brakes as hard as it can, never softer than the
            // profile assumed. Speeding up, the ramp.
            next_speed_mps = if target < v0_mps { target } else { v };
        }
        s += v * CHECK_STEP_S;
    }
    Check {
        profile,
        progress_m: s,
        worst_margin_m: worst,
        worst_track,
        stand_margin_m,
        next_speed_mps,
    }
}

/// The velocities `o` is checked at: its estimate, and for one that has
/// just set off also a brisk walk along the same heading.
fn hypotheses(o: &MovingObstacle) -> impl Iterator<Item = Point> {
    let speed = o.velocity_mps.norm();
    let brisk = (o.settling && speed > 0.0 && speed < BRISK_WALK_MPS)
        .then(|| o.velocity_mps * (BRISK_WALK_MPS / speed));
    // Below a walking pace the estimate is the track's noise: one standing
    // is predicted standing (a noise velocity over 6 s leaves no profile
    // safe next to a person who waits, and a profile picked for room then
    // drives anywhere).
    let constant = if speed < STANDING_BELOW_MPS {
        Point::zeros()
    } else {
        o.velocity_mps
    };
    std::iter::once(constant).chain(brisk)
}

/// A track slower than this is predicted standing, m/s (the tracker's
/// noise on a standing person reads 0.02–0.05 m/s).
pub const STANDING_BELOW_MPS: f64 = 0.1;

/// How far ahead the profiles are checked against every obstacle standing
/// still from now on, s: the UGV must be able to stop short of a person who
/// stops, whatever the predictions say (at 0.4 m/s it brakes to rest in
/// under 1 s).
pub const STAND_HORIZON_S: f64 = 2.0;

/// A profile may come this much closer than r_avd to where an obstacle
/// stands (m): the position noise of its track, not an approach.
const STAND_SLACK_M: f64 = 0.005;

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight route east from the origin.
    fn east_route() -> Route {
        Route::new(
            (0..200)
                .map(|i| Point::new(i as f64 * ROUTE_STEP_M, 0.0))
                .collect(),
        )
        .unwrap()
    }

    fn person(x: f64, y: f64, vx: f64, vy: f64) -> MovingObstacle {
        MovingObstacle {
            track_id: 7,
            position_m: Point::new(x, y),
            velocity_mps: Point::new(vx, vy),
            r_avd_m: 0.8,
            settling: false,
        }
    }

    #[test]
    fn nothing_moving_is_clear_at_full_speed() {
        let d = decide(&MovingParams::default(), &east_route(), 0.4, 0.4, &[]);
        assert_eq!(d.choice, MoveChoice::Clear);
        assert_eq!(d.speed_limit_mps, 0.4);
    }

    #[test]
    fn a_crossing_person_ahead_makes_the_formation_slow_or_wait() {
        // GIVEN a person 2 m ahead, 2.5 m to the right, crossing at 0.5 m/s:
        // at full speed (0.4 m/s) the formation reaches x = 2 at t = 5 s,
        // when the person is on the path.
        let p = person(2.0, -2.5, 0.0, 0.5);
        let d = decide(&MovingParams::default(), &east_route(), 0.4, 0.4, &[p]);
        // THEN it slows down or waits, with room kept
        assert!(
            matches!(d.choice, MoveChoice::Slow | MoveChoice::Wait),
            "{d:?}"
        );
        assert!(d.speed_limit_mps < 0.4);
        assert!(d.worst_margin_m >= 0.0);
        assert_eq!(d.track_id, Some(7));
    }

    #[test]
    fn a_person_already_past_the_path_lets_it_keep_its_speed() {
        let p = person(2.0, 1.5, 0.0, 0.5);
        let d = decide(&MovingParams::default(), &east_route(), 0.4, 0.4, &[p]);
        assert!(
            matches!(d.choice, MoveChoice::Clear | MoveChoice::Keep),
            "{d:?}"
        );
        assert_eq!(d.speed_limit_mps, 0.4);
    }

    #[test]
    fn head_on_along_the_path_steps_aside_away_from_the_obstacle() {
        // GIVEN a person 4 m ahead, slightly left, walking west along the path
        let p = person(4.0, 0.2, -0.6, 0.0);
        let d = decide(&MovingParams::default(), &east_route(), 0.4, 0.4, &[p]);
        // THEN no profile is safe, waiting included: a sidestep circle whose
        // centre is left of the path (the arc goes right), entry just ahead
        assert_eq!(d.choice, MoveChoice::Sidestep, "{d:?}");
        let s = d.sidestep.expect("a sidestep circle");
        assert!(s.centre_m.y > 0.0, "{s:?}");
        let entry_x = s.centre_m.x - (s.r_avd_m.powi(2) - s.centre_m.y.powi(2)).sqrt();
        assert!((entry_x - SIDESTEP_ENTRY_M).abs() < 0.01, "{entry_x}");
        assert!(s.centre_m.norm() >= s.r_avd_m + 0.5 * SIDESTEP_ENTRY_M - 1e-9);
        assert!(s.r_avd_m >= 0.8 + DEFAULT_MARGIN_M);
    }

    #[test]
    fn a_person_just_past_and_walking_away_does_not_stop_the_formation() {
        // GIVEN a person 1.0 m to the left (inside r_avd + margin = 1.1 m),
        // walking away north
        let p = person(0.3, 1.0, 0.0, 0.8);
        let d = decide(&MovingParams::default(), &east_route(), 0.4, 0.4, &[p]);
        // THEN full speed: no profile can undo where it is, and none closes in
        assert!(
            matches!(d.choice, MoveChoice::Clear | MoveChoice::Keep),
            "{d:?}"
        );
        assert_eq!(d.speed_limit_mps, 0.4);
    }

    #[test]
    fn on_a_curve_the_sidestep_circle_leaves_the_robot_outside() {
        // GIVEN a route curving left on a 1 m radius, a person coming along it
        let route = Route::new(
            (0..200)
                .map(|i| {
                    let a = i as f64 * ROUTE_STEP_M;
                    Point::new(a.sin(), 1.0 - a.cos())
                })
                .collect(),
        )
        .unwrap();
        let p = MovingObstacle {
            track_id: 3,
            position_m: Point::new(1.0, 1.0),
            velocity_mps: Point::new(-0.3, 0.3),
            r_avd_m: 0.8,
            settling: false,
        };
        let s = sidestep_circle(&MovingParams::default(), &route, &p).expect("a place");
        assert!(
            s.centre_m.norm() >= s.r_avd_m + 0.5 * SIDESTEP_ENTRY_M - 1e-9,
            "{s:?}"
        );
    }

    #[test]
    fn a_crossing_person_never_makes_the_formation_step_aside() {
        // GIVEN the robot already 1 m before a crossing the person reaches
        // in 2 s: no profile keeps the whole margin
        let p = person(1.0, -1.0, 0.0, 0.5);
        let d = decide(&MovingParams::default(), &east_route(), 0.4, 0.4, &[p]);
        // THEN the profile with the most room, not a sidestep across its way
        assert_ne!(d.choice, MoveChoice::Sidestep, "{d:?}");
        assert!(d.sidestep.is_none());
    }

    #[test]
    fn stop_and_wait_only_ever_stops() {
        let params = MovingParams {
            mode: MovingMode::StopAndWait,
            ..MovingParams::default()
        };
        let head_on = person(4.0, 0.2, -0.6, 0.0);
        let d = decide(&params, &east_route(), 0.4, 0.4, &[head_on]);
        assert_eq!(d.choice, MoveChoice::Wait);
        assert_eq!(d.speed_limit_mps, 0.0);
        assert!(d.sidestep.is_none());
    }

    /// [`drive_by`] against one person walking at constant velocity.
    fn drive_past(person_at: Point, person_v: Point, seconds: f64) -> (f64, f64) {
        let (closest, x) = drive_by(|t| vec![(person_at + person_v * t, person_v)], seconds);
        (closest[0], x)
    }

    #[test]
    fn crossing_people_at_any_phase_are_let_through_with_room() {
        // GIVEN people crossing 4 m ahead at 0.5 and 1.2 m/s, starting at
        // every phase of the encounter
        for speed in [0.5, 1.2] {
            for k in 0..12 {
                let start_y = -2.0 - 0.5 * k as f64 * speed;
                let (closest, x) =
                    drive_past(Point::new(4.0, start_y), Point::new(0.0, speed), 40.0);
                // THEN the robot keeps r_avd plus most of the margin, and goes on
                assert!(
                    closest >= 0.8 + 0.25,
                    "speed {speed}, start {start_y}: {closest:.3} m"
                );
                assert!(
                    x > 8.0,
                    "speed {speed}, start {start_y}: only got to x = {x:.2}"
                );
            }
        }
    }

    /// A kinematic robot on the x axis (speed follows the cap at 0.5 m/s²,
    /// from 0.4 m/s) against people whose centres and velocity estimates at
    /// time t are `people(t)`, deciding every 0.1 s: the smallest
    /// robot–person distance of each, and the robot's x at the end.
    fn drive_by(people: impl Fn(f64) -> Vec<(Point, Point)>, seconds: f64) -> (Vec<f64>, f64) {
        let params = MovingParams::default();
        let (mut x, mut v) = (0.0, 0.4);
        let mut closest = vec![f64::INFINITY; people(0.0).len()];
        for k in 0..(seconds / 0.1) as usize {
            let now = people(k as f64 * 0.1);
            let route = Route::new(
                (0..200)
                    .map(|i| Point::new(x + i as f64 * ROUTE_STEP_M, 0.0))
                    .collect(),
            )
            .unwrap();
            let mut seen = Vec::new();
            for (i, (p, pv)) in now.into_iter().enumerate() {
                closest[i] = closest[i].min((Point::new(x, 0.0) - p).norm());
                seen.push(MovingObstacle {
                    track_id: i as u32,
                    position_m: p,
                    velocity_mps: pv,
                    r_avd_m: 0.8,
                    settling: false,
                });
            }
            let target = decide(&params, &route, v, 0.4, &seen)
                .speed_limit_mps
                .min(0.4);
            v = if v < target {
                (v + 0.05).min(target)
            } else {
                (v - 0.05).max(target)
            };
            x += v * 0.1;
        }
        (closest, x)
    }

    #[test]
    fn a_person_standing_close_by_is_never_driven_into() {
        // GIVEN a person standing 1.0–1.1 m from the robot, 0.45–0.6 m off
        // the route ahead (closer than r_avd + margin already), whose track
        // reads a noise velocity of 0.04 m/s turning every step
        for (start_x, off_y) in [(0.9, 0.45), (1.0, 0.45), (0.7, 0.6), (0.8, 0.6), (0.9, 0.6)] {
            let at = Point::new(start_x, off_y);
            let (closest, x) = drive_by(
                |t| {
                    let a = t * 7.0;
                    vec![(at, Point::new(0.04 * a.cos(), 0.04 * a.sin()))]
                },
                20.0,
            );
            let closest = closest[0];
            // THEN the robot keeps r_avd from them, and stops short
            // instead of squeezing past
            assert!(closest >= 0.8 - 0.01, "from {at:?}: {closest:.3} m");
            assert!(x < start_x, "from {at:?}: drove on to {x:.2}");
        }
    }

    #[test]
    fn a_person_standing_by_is_not_driven_into_to_get_away_from_another() {
        // GIVEN a person standing 1.0 m ahead-left of the robot, and another
        // coming along the route from behind, faster than the formation:
        // no profile keeps the margin from the second
        for (at, behind_x) in [
            (Point::new(0.8, 0.6), -2.0),
            (Point::new(0.9, 0.5), -1.5),
            (Point::new(0.6, 0.8), -2.5),
        ] {
            let (closest, _) = drive_by(
                |t| {
                    vec![
                        (at, Point::zeros()),
                        (Point::new(behind_x + 0.6 * t, -0.1), Point::new(0.6, 0.0)),
                    ]
                },
                6.0,
            );
            // THEN the robot does not flee into the one standing
            assert!(closest[0] >= 0.8 - 0.01, "{at:?}: {:.3} m", closest[0]);
        }
    }

    #[test]
    fn the_route_goes_on_straight_past_its_end() {
        let r = Route::new(vec![Point::new(0.0, 0.0), Point::new(0.0, ROUTE_STEP_M)]).unwrap();
        let p = r.point_at(1.0);
        assert!((p - Point::new(0.0, 1.0)).norm() < 1e-9, "{p:?}");
        assert!(Route::new(vec![Point::new(f64::NAN, 0.0), Point::new(0.0, 0.0)]).is_none());
    }
}
