//! Obstacle avoidance planner (thesis chapter 3, DESIGN.md section 2): the
//! planner's state and its step here; the shapes it goes round in
//! [`shape`], the arcs round them in [`arc`], why it stops in [`stop`].
//!
//! In, each control step: the virtual robot position xf (the UGV control
//! point), the obstacles seen so far, the mission path and the robot's arc on
//! it. Out: a [`Guidance`]: follow the mission, follow an avoidance arc (with
//! the closest point on it already computed), or stop at a hold point.
//!
//! The method: an obstacle is a circle of avoidance radius r_avd. When a known
//! circle cuts the path being followed ahead of the robot, the robot leaves the
//! path at the first crossing c_avd_f, follows the circle to the crossing where
//! the path leaves it, c_avd_l, and rejoins the path there. The arc is built in
//! the obstacle frame (3.1–3.7: origin at the centre, x axis from c_avd_f
//! towards the centre, so c_avd_f sits at angle ±π and the arc parameter never
//! crosses the ±π cut), short arc by (3.8–3.11), long arc by (3.12–3.14). An
//! obstacle met while on an arc gets an arc that starts on the current arc;
//! of its short and long arcs the one farther from the previous obstacle is
//! taken (3.15). Chains of any length are kept as a stack: each arc rejoins
//! the path below it (the previous arc or the mission).
//!
//! Readings of the thesis, and the answers to cases it leaves open:
//! - Detection: an obstacle becomes known when its *centre* is within r_det of
//!   xf (the thesis' detection zone is a circle of radius r_det around xf, and
//!   it requires r_det > r_avd so that detection comes before the robot
//!   reaches the avoidance circle). Known obstacles stay known, so a path that
//!   comes back to an obstacle later (the figure eight) still avoids it.
//! - "Ahead within this pass": c_avd_f is the first crossing into the circle
//!   ahead of the robot on the path being followed, within
//!   [`PLAN_HORIZON_M`]; c_avd_l is the next crossing out of it, searched on
//!   the path being followed and then on the paths below it in the chain. A
//!   later re-entry of the same circle (the other lobe of a figure eight) is a
//!   new pass, handled when it comes.
//! - A new obstacle while on an arc: the thesis switches when the new centre
//!   is closer than the current one. Here the switch is geometric: the new
//!   circle cuts the rest of the current arc ahead. That covers the thesis'
//!   case and never leaves the robot on an arc that runs into a circle.
//! - A lone obstacle takes the short arc (3.9); if that one enters another
//!   known circle, the long arc. An arc is free when none of its points is
//!   inside another known circle by more than [`FREE_TOLERANCE_M`].
//! - Circles known before the robot reaches them (a second lap past a
//!   cluster, a sensor that sees all of it): an arc that enters other known
//!   circles is still taken when the chain gets through, that is when
//!   walking it as the planner will follow it (onto the next circle where it
//!   cuts the arc ahead, 3.15, and back down the chain) reaches the mission
//!   path without entering a circle, a circle twice, or more than
//!   [`MAX_CHAIN_ARCS`] arcs. Free arcs go first; among arcs that chain, the
//!   thesis order. A committed arc meets the same walk at each next circle,
//!   so the robot follows the chain that was checked.
//! - A wall: leaving the mission path, the short and the long arc each run
//!   into different circles (the cluster reaches out on both sides of the
//!   path). Stop; going round its far end, away from the path, is not
//!   attempted.
//! - No free arc and no chain (overlapping circles), or the path ends inside
//!   a circle (an open path whose end is covered): [`Guidance::Stop`] at a
//!   hold point [`STOP_BACKOFF_M`] before c_avd_f on the path being followed (never
//!   behind the robot). Decided as soon as the entry is within the horizon, so
//!   the robot stops before it reaches the circle.
//! - The robot inside a known circle by more than [`INSIDE_TOLERANCE_M`] (an
//!   obstacle that appeared on top of it, or a tracking error far larger than
//!   the controller's): stop where it is. Moving out radially would drive an
//!   unplanned path next to an obstacle whose shape is only known as a circle
//!   and may hit something not yet detected; holding still is the safe answer
//!   and the reason tells the operator what happened.
//! - The point the robot is heading for on the followed path (its closest
//!   point) inside a known circle while the robot is outside (for example the
//!   start of the mission path lies in a circle): stop where it is, outside.
//!
//! Cluster model (`avoidance.cluster`, [`ClusterModel`]): with
//! `circles` (the default, the thesis) each circle is its own shape. With
//! `ellipse`, each connected component of known circles whose avoidance
//! circles overlap (centres closer than the sum of the radii) becomes one
//! shape, the ellipse enclosing all of them ([`crate::core::ellipse`]); a lone
//! circle stays a circle. Everything above then runs on shapes: entries and
//! exits are the followed path's crossings with the ellipse, the arc is built
//! in the ellipse's own frame (origin at its centre, x along its major axis)
//! with the eccentric angle shifted so that c_avd_f sits at ±π as in (3.7),
//! so the arc parameter runs from ±π to ψl without wrap-around
//! ([`ellipse_arc_geometry`]); the short arc is the shorter one by length;
//! free, wall, chain (3.15, closest approach to the previous shape's
//! boundary) as for circles. Stops name the cluster's lowest obstacle id and
//! list the cluster (`cluster`). The shapes are rebuilt whenever a detection
//! changes the known circles. When a cluster grows while the robot is on an
//! arc (or on the path) near it:
//! - the point followed is outside the new ellipse: the committed arc is
//!   kept; where the new ellipse cuts its rest ahead, the robot is met by
//!   it as by any new shape on an arc (3.15, a chained arc from the crossing);
//! - it is inside the new ellipse (the usual case: the circle the robot goes
//!   round lies inside the ellipse round the grown cluster): replan from the
//!   robot's point on the followed path: a straight lead-in to the nearest
//!   point of the new ellipse, then its arc to the exit, chosen and checked
//!   like any arc (the lead-in must not enter any known circle);
//! - no such arc is free or chains through: that cluster is kept as its
//!   separate circles (the thesis chain) until the robot is back on the
//!   mission path outside its ellipse, or the cluster grows again.
//!
//! A circle (or a cluster) that cuts a cluster's ellipse without overlapping
//! any of its circles joins the cluster too: otherwise the ellipse's exit can
//! lie a hair inside that circle, under the graze tolerance, and the robot
//! would drive on into it (seen on the three-close layout). (3.15) is not
//! applied against a previous shape that the new one encloses (every arc of
//! the new shape clears it; the rule would only pick the long way round).
//!
//! Known limitations of the ellipse model: the enclosing ellipse is the
//! smallest by area (to 1 %), not the one with the shortest detour, so a
//! long thin cluster along the path is gone round wider than the chain of
//! circles would; remembered circles (an obstacle seen on an earlier lap and
//! gone since) still shape a cluster's ellipse; the lead-in from inside a
//! grown ellipse is a straight segment with a corner at each end; each
//! rebuild costs a few milliseconds per cluster (Khachiyan) and happens only
//! when a detection changes the known circles.
//!
//! Known limitations: obstacles are static;
//! a wall across the path stops the robot even where going round its end
//! would be free; the chain looks ahead only through circles already known
//! (one detected later is met as in the thesis, or stops the robot).
//!
//! Pure: no I/O, no clocks.

use crate::core::ellipse::{enclosing_ellipse, Ellipse};
use crate::core::frames::wrap_pi;
use crate::core::path::{CircleCrossing, Closest, Path, PathTracker, Point, MAX_SAMPLE_SPACING_M};
use std::f64::consts::PI;

mod arc;
mod shape;
mod stop;

pub use arc::*;
pub use shape::*;
pub use stop::*;

/// Detection radius around xf, thesis section 4.3.1.
pub const DEFAULT_R_DET_M: f64 = 1.2;
/// Avoidance radius (body + margin), thesis section 4.3.1.
pub const DEFAULT_R_AVD_M: f64 = 0.8;
/// Entries farther than this ahead along the followed path wait for later
/// (bounds the work per step; twice r_det is more warning than detection gives).
pub const PLAN_HORIZON_M: f64 = 2.0 * DEFAULT_R_DET_M;
/// The robot switches onto an arc when its closest point is this close to
/// c_avd_f: more than it travels in one 100 ms step at the UGV's top speed
/// (0.75 m/s), so the entry is never stepped over.
pub const SWITCH_LEAD_M: f64 = 0.1;
/// A stop's hold point lies this far before c_avd_f along the followed path.
pub const STOP_BACKOFF_M: f64 = 0.3;
/// The robot may be this far inside a circle (path-following error on an arc)
/// before the planner calls it "inside" and stops.
pub const INSIDE_TOLERANCE_M: f64 = 0.1;
/// An arc may dip this far into another circle and still count as free
/// (numerical slack: a chained arc starts exactly on the previous circle).
pub const FREE_TOLERANCE_M: f64 = 0.01;
/// Entry and exit points closer than this make no arc.
pub const MIN_CHORD_M: f64 = 0.01;
/// Most arcs a chain looked ahead through known circles may hold; each circle
/// is gone round at most once, so this bounds the search, not a real cluster.
pub const MAX_CHAIN_ARCS: usize = 8;

/// An obstacle as a circle in the ENU mission frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    pub centre_m: Point,
    /// Avoidance radius (body + safety margin); not positive = the default.
    pub r_avd_m: f64,
    pub id: u32,
}

/// How a cluster of overlapping avoidance circles is modelled
/// (`avoidance.cluster`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClusterModel {
    /// Every circle on its own, chained as in the thesis (3.12–3.15).
    #[default]
    Circles,
    /// Every connected component of overlapping circles as one enclosing ellipse.
    Ellipse,
}

/// Planner radii (thesis 4.3.1: r_det = 1.2 m, r_avd = 0.8 m) and the cluster model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvoidanceParams {
    pub r_det_m: f64,
    pub default_r_avd_m: f64,
    pub cluster: ClusterModel,
}

impl Default for AvoidanceParams {
    fn default() -> Self {
        AvoidanceParams {
            r_det_m: DEFAULT_R_DET_M,
            default_r_avd_m: DEFAULT_R_AVD_M,
            cluster: ClusterModel::Circles,
        }
    }
}

/// What the robot follows this step.
#[derive(Debug, Clone, PartialEq)]
pub enum Guidance<'a> {
    /// Follow the mission path. `rejoin_arc_m` is set on the step the robot
    /// comes back from an arc: seed the mission tracker there
    /// ([`PathTracker::seed_at`]) so the closest point does not jump.
    FollowMission { rejoin_arc_m: Option<f64> },
    /// Follow an avoidance arc; `closest` is the robot's closest point on it
    /// (use it instead of a tracker of your own).
    FollowArc { arc: &'a ArcPath, closest: Closest },
    /// Stop and hold at `hold_point`; `reason` is for the run summary.
    Stop {
        reason: StopCause,
        hold_point: Point,
    },
}

/// One arc of the chain and the planner's tracker on it.
#[derive(Debug, Clone)]
struct Level {
    arc: ArcPath,
    tracker: PathTracker,
}

/// Which path a leg of the look-ahead lies on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LegOn {
    /// Stack index.
    Level(usize),
    Mission,
}

/// A found threat: an entry into a shape on the followed path.
#[derive(Debug, Clone)]
struct Threat {
    shape: AvoidShape,
    entry_ahead_m: f64,
    /// Arc length of the entry on the followed path.
    entry_arc_m: f64,
    entry: Point,
    /// The followed point is already inside the shape (a cluster's ellipse
    /// grown round the robot): the arc starts with a lead-in from `entry`.
    from_inside: bool,
}

/// The avoidance planner: call [`Planner::update`] every control step.
#[derive(Debug, Clone)]
pub struct Planner {
    params: AvoidanceParams,
    known: Vec<Obstacle>,
    /// What the arcs go round: the known circles, or in ellipse mode their
    /// clusters' ellipses (rebuilt when `known` changes).
    shapes: Vec<AvoidShape>,
    /// Clusters kept as their circles because no arc round their ellipse
    /// could be taken from where the robot was: (members, the ellipse).
    split: Vec<(Vec<u32>, Ellipse)>,
    /// The chain of arcs; the last is the one followed now.
    stack: Vec<Level>,
    next_seq: u64,
    /// The stop in force: (reason, hold point), kept so the hold point does
    /// not creep while the robot slows down.
    stopped: Option<(StopCause, Point)>,
}

impl Planner {
    pub fn new(params: AvoidanceParams) -> Self {
        Planner {
            params,
            known: Vec::new(),
            shapes: Vec::new(),
            split: Vec::new(),
            stack: Vec::new(),
            next_seq: 1,
            stopped: None,
        }
    }

    /// Obstacles detected so far.
    pub fn known_obstacles(&self) -> &[Obstacle] {
        &self.known
    }

    /// Puts an obstacle among the known ones wherever it is (a sidestep
    /// circle from the planner against time; detection by r_det does not
    /// apply to it).
    pub fn insert(&mut self, obstacle: Obstacle) {
        match self.known.iter_mut().find(|k| k.id == obstacle.id) {
            Some(k) => *k = obstacle,
            None => self.known.push(obstacle),
        }
        self.rebuild_shapes();
    }

    /// Forgets a known obstacle (it turned out to move, or a sidestep circle
    /// is done with). An arc already taken round it is followed to its end.
    pub fn forget(&mut self, id: u32) {
        let before = self.known.len();
        self.known.retain(|k| k.id != id);
        if self.known.len() != before {
            self.rebuild_shapes();
        }
    }

    /// The shapes planned around now (the known circles, or their clusters).
    pub fn shapes(&self) -> &[AvoidShape] {
        &self.shapes
    }

    /// The arc followed now, if any.
    pub fn active_arc(&self) -> Option<&ArcPath> {
        self.stack.last().map(|l| &l.arc)
    }

    /// Each control step: the virtual robot position, the obstacles known so
    /// far (only those within r_det of the robot are taken; detections
    /// accumulate inside the planner), the mission path and the mission
    /// tracker's current arc on it. Returns what to follow. While an arc is
    /// followed, `mission_arc_m` is not used: keep the mission tracker frozen
    /// and seed it when [`Guidance::FollowMission`] carries a rejoin arc.
    pub fn update(
        &mut self,
        robot: Point,
        obstacles: &[Obstacle],
        mission: &Path,
        mission_arc_m: f64,
    ) -> Guidance<'_> {
        self.detect(robot, obstacles);

        if let Some(o) = self
            .known
            .iter()
            .find(|o| (robot - o.centre_m).norm() < o.r_avd_m - INSIDE_TOLERANCE_M)
        {
            let reason = StopCause::RobotInsideCircle {
                obstacle: o.id,
                distance_m: (robot - o.centre_m).norm(),
                r_avd_m: o.r_avd_m,
            };
            return self.stop(reason, robot);
        }

        // Advance along the chain: an arc whose end is reached hands over to
        // the path below it, at its rejoin point.
        let mut rejoin_arc_m = None;
        let mut closest_on_arc = None;
        while let Some(top) = self.stack.last_mut() {
            let c = top.tracker.update(&top.arc.path, robot);
            if !c.at_end {
                closest_on_arc = Some(c);
                break;
            }
            let rejoin = top.arc.rejoin;
            self.stack.pop();
            match rejoin {
                Rejoin::Mission { arc_m } => {
                    self.stack.clear();
                    rejoin_arc_m = Some(arc_m);
                }
                Rejoin::Arc { seq, arc_m } => {
                    while self.stack.last().is_some_and(|l| l.arc.seq != seq) {
                        self.stack.pop();
                    }
                    if let Some(below) = self.stack.last_mut() {
                        below.tracker.reset();
                        below.tracker.seed_at(&below.arc.path, arc_m);
                    }
                }
            }
        }
        // A split cluster gets its ellipse back once the robot is on the
        // mission path outside it.
        if self.stack.is_empty() && !self.split.is_empty() {
            let before = self.split.len();
            self.split.retain(|(_, e)| e.level(robot) < 0.0);
            if self.split.len() != before {
                self.rebuild_shapes();
            }
        }
        let from_arc_m = match (closest_on_arc, rejoin_arc_m) {
            (Some(c), _) => c.arc_m,
            (None, Some(a)) => a,
            (None, None) => mission_arc_m,
        };

        match self.plan_step(robot, mission, from_arc_m) {
            Err(stop) => stop,
            Ok(Some(new_closest)) => {
                let arc = &self.stack[self.stack.len() - 1].arc;
                Guidance::FollowArc {
                    arc,
                    closest: new_closest,
                }
            }
            Ok(None) => {
                self.stopped = None;
                match (self.stack.last(), closest_on_arc) {
                    (Some(level), Some(closest)) => Guidance::FollowArc {
                        arc: &level.arc,
                        closest,
                    },
                    _ => Guidance::FollowMission { rejoin_arc_m },
                }
            }
        }
    }

    fn detect(&mut self, robot: Point, obstacles: &[Obstacle]) {
        let mut changed = false;
        for o in obstacles {
            let finite = o.centre_m.x.is_finite() && o.centre_m.y.is_finite();
            if !finite || (o.centre_m - robot).norm() > self.params.r_det_m {
                continue;
            }
            let r_avd_m = if o.r_avd_m.is_finite() && o.r_avd_m > 0.0 {
                o.r_avd_m
            } else {
                self.params.default_r_avd_m
            };
            let seen = Obstacle { r_avd_m, ..*o };
            match self.known.iter_mut().find(|k| k.id == o.id) {
                Some(k) => {
                    changed |= *k != seen;
                    *k = seen;
                }
                None => {
                    self.known.push(seen);
                    changed = true;
                }
            }
        }
        if changed {
            self.rebuild_shapes();
        }
    }

    /// The shapes from the known circles: each circle (circles mode, lone
    /// circles, split clusters), or the ellipse enclosing each connected
    /// component of overlapping circles.
    fn rebuild_shapes(&mut self) {
        if self.params.cluster == ClusterModel::Circles {
            self.shapes = self.known.iter().map(AvoidShape::circle).collect();
            return;
        }
        let components = self.clusters();
        let mut shapes = Vec::with_capacity(self.known.len());
        let mut clusters: Vec<Vec<u32>> = Vec::new();
        for component in components {
            if component.len() == 1 {
                shapes.push(AvoidShape::circle(&self.known[component[0]]));
                continue;
            }
            let mut members: Vec<u32> = component.iter().map(|&i| self.known[i].id).collect();
            members.sort_unstable();
            let circles: Vec<(Point, f64)> = component
                .iter()
                .map(|&i| (self.known[i].centre_m, self.known[i].r_avd_m))
                .collect();
            let split = self.split.iter().any(|(m, _)| *m == members);
            match enclosing_ellipse(&circles) {
                Ok(e) if !split => shapes.push(AvoidShape {
                    members: members.clone(),
                    geometry: ShapeGeometry::Ellipse(e),
                }),
                // Split, or no ellipse (never seen: the circles always span
                // an area): the circles, as in the thesis.
                _ => shapes.extend(
                    component
                        .iter()
                        .map(|&i| AvoidShape::circle(&self.known[i])),
                ),
            }
            clusters.push(members);
        }
        // A split cluster that grew is a new cluster: its ellipse is tried again.
        self.split.retain(|(m, _)| clusters.contains(m));
        self.shapes = shapes;
    }

    /// The clusters of the known circles (index lists): the connected
    /// components of overlapping circles, then any circle (or cluster) that
    /// cuts a cluster's ellipse joins that cluster, until none does. Without
    /// the second step an ellipse's exit could lie a hair inside a circle
    /// next to it (seen: 1.5 mm, under [`FREE_TOLERANCE_M`], so no threat),
    /// and the robot would drive on into that circle.
    fn clusters(&self) -> Vec<Vec<usize>> {
        let known = &self.known;
        let mut components = overlapping_components(known);
        let ellipse_of = |c: &[usize]| {
            let circles: Vec<(Point, f64)> = c
                .iter()
                .map(|&i| (known[i].centre_m, known[i].r_avd_m))
                .collect();
            enclosing_ellipse(&circles).ok()
        };
        // Each pass merges two clusters, so at most len − 1 passes.
        for _ in 0..known.len() {
            let mut merge = None;
            'search: for (a, ca) in components.iter().enumerate() {
                if ca.len() < 2 {
                    continue;
                }
                let Some(e) = ellipse_of(ca) else { continue };
                for (b, cb) in components.iter().enumerate() {
                    let cuts =
                        |&i: &usize| e.signed_distance_m(known[i].centre_m) < known[i].r_avd_m;
                    if a != b && cb.iter().any(cuts) {
                        merge = Some((a, b));
                        break 'search;
                    }
                }
            }
            let Some((a, b)) = merge else { break };
            let moved = std::mem::take(&mut components[b]);
            components[a].extend(moved);
            components.retain(|c| !c.is_empty());
        }
        components
    }

    fn stop<'a>(&mut self, reason: StopCause, hold_point: Point) -> Guidance<'a> {
        // The same stop keeps its first hold point (its figures may move a little).
        let hold_point = match &self.stopped {
            Some((r, p)) if r.same_stop(&reason) => *p,
            _ => hold_point,
        };
        self.stopped = Some((reason.clone(), hold_point));
        Guidance::Stop { reason, hold_point }
    }

    /// The path being followed now and the robot's arc on it.
    fn followed<'p>(&'p self, mission: &'p Path) -> &'p Path {
        self.stack.last().map_or(mission, |l| &l.arc.path)
    }

    /// The members of the shape the followed arc runs on.
    fn own(&self) -> Option<Vec<u32>> {
        self.stack.last().map(|l| l.arc.shape.members.clone())
    }

    /// Pushes `arc` (keeping `keep_levels` of the chain below it) and
    /// returns the robot's closest point on it.
    fn commit(&mut self, mut arc: ArcPath, keep_levels: usize, robot: Point) -> Closest {
        arc.seq = self.next_seq;
        self.next_seq += 1;
        self.stack.truncate(keep_levels);
        let mut tracker = PathTracker::default();
        tracker.seed_at(&arc.path, 0.0);
        let closest = tracker.update(&arc.path, robot);
        self.stack.push(Level { arc, tracker });
        self.stopped = None;
        closest
    }

    /// Looks for threats ahead; commits a new arc when the robot reaches its
    /// entry (returns the closest point on it), stops when no safe arc exists.
    fn plan_step(
        &mut self,
        robot: Point,
        mission: &Path,
        from_arc_m: f64,
    ) -> Result<Option<Closest>, Guidance<'static>> {
        let followed = self.followed(mission);
        let here = followed.point_at(from_arc_m);
        if let Some(o) = self
            .known
            .iter()
            .find(|o| (here - o.centre_m).norm() < o.r_avd_m - INSIDE_TOLERANCE_M)
        {
            let reason = StopCause::PathPointInsideCircle {
                obstacle: o.id,
                point_m: [here.x, here.y],
                r_avd_m: o.r_avd_m,
            };
            return Err(self.stop(reason, robot));
        }
        let own = self.own();
        // A cluster's ellipse grown round the followed point (outside every
        // circle, checked above): replan from here onto the new ellipse, or
        // keep that cluster as its circles.
        let grown_round = self
            .shapes
            .iter()
            .find(|s| {
                matches!(s.geometry, ShapeGeometry::Ellipse(_))
                    && Some(&s.members) != own.as_ref()
                    && s.inside_by(here, FREE_TOLERANCE_M)
            })
            .cloned();
        if let Some(shape) = grown_round {
            let threat = Threat {
                shape: shape.clone(),
                entry_ahead_m: 0.0,
                entry_arc_m: from_arc_m,
                entry: here,
                from_inside: true,
            };
            let chain: Vec<&ArcPath> = self.stack.iter().map(|l| &l.arc).collect();
            match self.plan_arc(&chain, &threat, mission, from_arc_m, 0) {
                Ok((arc, keep_levels)) => return Ok(Some(self.commit(arc, keep_levels, robot))),
                Err(_) => {
                    if let ShapeGeometry::Ellipse(e) = shape.geometry {
                        self.split.push((shape.members.clone(), e));
                    }
                    self.rebuild_shapes();
                }
            }
        }
        let followed = self.followed(mission);
        let Some(threat) = self.first_threat(followed, own.as_deref(), from_arc_m, PLAN_HORIZON_M)
        else {
            return Ok(None);
        };
        let chain: Vec<&ArcPath> = self.stack.iter().map(|l| &l.arc).collect();
        match self.plan_arc(&chain, &threat, mission, from_arc_m, 0) {
            Err(reason) => {
                let followed = self.followed(mission);
                let back = (threat.entry_ahead_m - STOP_BACKOFF_M).max(0.0);
                let hold = followed.point_at(from_arc_m + back);
                Err(self.stop(reason, hold))
            }
            Ok(_) if threat.entry_ahead_m > SWITCH_LEAD_M => Ok(None),
            Ok((arc, keep_levels)) => Ok(Some(self.commit(arc, keep_levels, robot))),
        }
    }

    /// The known shape whose boundary the followed path enters first, within
    /// `horizon_m` ahead of `from_arc_m` (`own`, the shape of the arc
    /// followed, excluded: the arc runs on it).
    fn first_threat(
        &self,
        followed: &Path,
        own: Option<&[u32]>,
        from_arc_m: f64,
        horizon_m: f64,
    ) -> Option<Threat> {
        let mut best: Option<Threat> = None;
        for o in self
            .shapes
            .iter()
            .filter(|o| Some(o.members.as_slice()) != own)
        {
            let crossings = o.crossings(followed, from_arc_m, horizon_m + 2.0 * o.extent_m());
            let Some(i) = crossings.iter().position(|c| c.inward) else {
                continue;
            };
            let entry = crossings[i];
            if entry.ahead_m > horizon_m {
                continue;
            }
            // Only a real cut is a threat: the path must go deeper into the
            // shape than FREE_TOLERANCE_M between the entry and the next
            // crossing. A graze, or the end of an arc that rejoins the
            // previous obstacle's circle exactly on its boundary, is not.
            let span_m = crossings
                .get(i + 1)
                .map_or(2.0 * o.extent_m(), |x| x.ahead_m - entry.ahead_m);
            let cuts = match o.geometry {
                ShapeGeometry::Circle { centre_m, r_avd_m } => {
                    let deepest = followed.closest_in_window(
                        centre_m,
                        entry.arc_m + 0.5 * span_m,
                        0.5 * span_m,
                    );
                    deepest.distance_m <= r_avd_m - FREE_TOLERANCE_M
                }
                ShapeGeometry::Ellipse(_) => {
                    let n = ((span_m / MAX_SAMPLE_SPACING_M).ceil() as usize).max(2);
                    (0..=n).any(|k| {
                        let a = entry.arc_m + span_m * k as f64 / n as f64;
                        o.inside_by(followed.point_at(a), FREE_TOLERANCE_M)
                    })
                }
            };
            if !cuts {
                continue;
            }
            if best
                .as_ref()
                .is_none_or(|b| entry.ahead_m < b.entry_ahead_m)
            {
                best = Some(Threat {
                    shape: o.clone(),
                    entry_ahead_m: entry.ahead_m,
                    entry_arc_m: entry.arc_m,
                    entry: entry.point,
                    from_inside: false,
                });
            }
        }
        best
    }

    /// The arc for `threat` met on the top of `chain` (the arcs followed, the
    /// first rejoining the mission; empty while on the mission) and how many
    /// chain levels stay below it, or the reason no arc gets through. `depth`
    /// counts the arcs looked ahead of the robot's own chain.
    fn plan_arc(
        &self,
        chain: &[&ArcPath],
        threat: &Threat,
        mission: &Path,
        from_arc_m: f64,
        depth: usize,
    ) -> Result<(ArcPath, usize), StopCause> {
        let o = &threat.shape;
        let centre = o.centre_m();
        let centre_m = [centre.x, centre.y];
        let (exit, exit_on) =
            self.find_exit(chain, threat, mission, from_arc_m)
                .ok_or(StopCause::CoversPathEnd {
                    obstacle: o.id(),
                    centre_m,
                    r_avd_m: o.extent_m(),
                    cluster: o.cluster(),
                })?;
        let (exit_point, exit_arc_m) = exit;
        // (3.15) compares with the previous obstacle; when the new shape
        // encloses it (a cluster's ellipse grown round the circle or ellipse
        // the robot is on), every arc of the new shape is clear of it and
        // the rule would only pick the long way round: the short arc first.
        let previous = chain
            .last()
            .map(|a| &a.shape)
            .filter(|p| !p.members.iter().all(|m| o.members.contains(m)));
        // Entered from inside: a lead-in to the nearest boundary point first.
        let (lead_from, entry) = match (threat.from_inside, o.geometry) {
            (true, ShapeGeometry::Ellipse(e)) => {
                (Some(threat.entry), e.closest_boundary(threat.entry).0)
            }
            _ => (None, threat.entry),
        };
        let make = |kind| {
            let g = o.arc(lead_from, entry, exit_point, kind)?;
            // A lead-in runs inside the ellipse: it must stay out of every circle.
            let lead_enters_a_circle = lead_from.is_some()
                && self.known.iter().any(|k| {
                    g.path
                        .points()
                        .iter()
                        .any(|p| (p - k.centre_m).norm() < k.r_avd_m - FREE_TOLERANCE_M)
                });
            (!lead_enters_a_circle).then_some(g)
        };
        let short = make(ArcKind::Short);
        let long = make(ArcKind::Long);
        if short.is_none() && long.is_none() {
            // Seen once as a stop listing no obstacle: the followed path dips
            // into the circle and the exit found below it lies next to the
            // entry, so no arc exists, and nothing blocks one either.
            return Err(StopCause::NoArc {
                obstacle: o.id(),
                centre_m,
                r_avd_m: o.extent_m(),
                entry_m: [threat.entry.x, threat.entry.y],
                exit_m: [exit_point.x, exit_point.y],
                cluster: o.cluster(),
            });
        }
        let mut order = vec![(ArcKind::Short, short), (ArcKind::Long, long)];
        if let Some(prev) = previous {
            // (3.15): the arc whose closest approach to the previous obstacle
            // is larger goes first.
            let d = |g: &Option<ArcGeometry>| {
                g.as_ref()
                    .map_or(f64::NEG_INFINITY, |g| prev.approach_m(&g.path))
            };
            // Ties (and a missing arc) go to the long arc, as in (3.15).
            if d(&order[0].1) <= d(&order[1].1) {
                order.swap(0, 1);
            }
        }
        // The obstacles each arc enters (its own shape excluded).
        let entered: Vec<Vec<u32>> = order
            .iter()
            .map(|(_, g)| {
                g.as_ref()
                    .map_or(Vec::new(), |g| self.entered_by(&g.path, &o.members))
            })
            .collect();
        let mut blocked_by: Vec<u32> = entered.iter().flatten().copied().collect();
        blocked_by.sort_unstable();
        blocked_by.dedup();
        let wall = chain.is_empty()
            && order.iter().all(|(_, g)| g.is_some())
            && entered.iter().all(|e| !e.is_empty())
            && !entered[0].iter().any(|id| entered[1].contains(id));
        if wall {
            // Leaving the mission path, each arc runs into a different
            // circle: the cluster reaches out on both sides of the path, a
            // wall across the way. Going round it means going round its far
            // end, away from the path, and is not attempted.
            return Err(StopCause::Wall {
                obstacle: o.id(),
                centre_m,
                r_avd_m: o.extent_m(),
                blocking: blocked_by,
                cluster: o.cluster(),
            });
        }
        // A free arc first (the thesis choice among the free ones), then one
        // that enters other circles and chains on round them.
        let (free, chained): (Vec<_>, Vec<_>) = order
            .into_iter()
            .zip(&entered)
            .partition(|(_, e)| e.is_empty());
        for ((kind, geometry), _) in free.into_iter().chain(chained) {
            let Some(geometry) = geometry else { continue };
            let (rejoin, keep_levels) = match exit_on {
                LegOn::Mission => (Rejoin::Mission { arc_m: exit_arc_m }, 0),
                LegOn::Level(i) => (
                    Rejoin::Arc {
                        seq: chain[i].seq,
                        arc_m: exit_arc_m,
                    },
                    i + 1,
                ),
            };
            let arc = ArcPath {
                seq: 0, // assigned when committed
                obstacle_id: o.id(),
                centre_m: centre,
                r_avd_m: o.extent_m(),
                shape: o.clone(),
                kind,
                path: geometry.path.clone(),
                geometry,
                rejoin,
            };
            let mut ahead: Vec<&ArcPath> = chain[..keep_levels].to_vec();
            ahead.push(&arc);
            if self.chain_gets_through(&ahead, mission, depth) {
                return Ok((arc, keep_levels));
            }
        }
        Err(StopCause::NoFreeArc {
            obstacle: o.id(),
            centre_m,
            r_avd_m: o.extent_m(),
            blocking: blocked_by,
            cluster: o.cluster(),
        })
    }

    /// The obstacles of the known shapes (other than `own`) that `path`
    /// enters by more than [`FREE_TOLERANCE_M`].
    fn entered_by(&self, path: &Path, own: &[u32]) -> Vec<u32> {
        self.shapes
            .iter()
            .filter(|k| {
                k.members.as_slice() != own
                    && path
                        .points()
                        .iter()
                        .any(|p| k.inside_by(*p, FREE_TOLERANCE_M))
            })
            .flat_map(|k| k.members.iter().copied())
            .collect()
    }

    /// Whether the samples of `path` from `from_arc_m` to `to_arc_m` stay out
    /// of every known shape but `own` (to [`FREE_TOLERANCE_M`]).
    fn free_between(&self, path: &Path, own: &[u32], from_arc_m: f64, to_arc_m: f64) -> bool {
        let points = path.points();
        (0..points.len())
            .filter(|&i| {
                let a = path.arc_of_sample(i);
                a >= from_arc_m - MAX_SAMPLE_SPACING_M && a <= to_arc_m
            })
            .all(|i| {
                self.shapes.iter().all(|k| {
                    k.members.as_slice() == own || !k.inside_by(points[i], FREE_TOLERANCE_M)
                })
            })
    }

    /// Walks the chain `ahead` (its top a candidate arc, not yet followed)
    /// as the planner will follow it through the shapes known now: along
    /// the top arc until a known shape cuts it, there onto the arc the
    /// planner would choose (3.15), and back down the chain at each rejoin,
    /// until it reaches the mission path. True when every arc on the way is
    /// free or chains on: the thesis' chaining of close obstacles (3.12–3.15)
    /// done ahead, for circles that are all known at once.
    fn chain_gets_through(&self, ahead: &[&ArcPath], mission: &Path, depth: usize) -> bool {
        let mut levels: Vec<&ArcPath> = ahead.to_vec();
        let mut from_arc_m = 0.0;
        while let Some(top) = levels.last() {
            let own = top.shape.members.as_slice();
            let threat = self.first_threat(&top.path, Some(own), from_arc_m, f64::INFINITY);
            let until_m = threat
                .as_ref()
                .map_or(top.path.length_m(), |t| t.entry_arc_m);
            if !self.free_between(&top.path, own, from_arc_m, until_m) {
                return false;
            }
            let Some(threat) = threat else {
                from_arc_m = match top.rejoin {
                    Rejoin::Mission { arc_m } | Rejoin::Arc { arc_m, .. } => arc_m,
                };
                levels.pop();
                continue;
            };
            // A chain never comes back to a shape it is going round: the
            // arc would run into the previous obstacle (what 3.15 avoids).
            let revisits = levels
                .iter()
                .any(|l| l.shape.members == threat.shape.members);
            if revisits || depth + levels.len() >= MAX_CHAIN_ARCS {
                return false;
            }
            return self
                .plan_arc(&levels, &threat, mission, from_arc_m, depth + 1)
                .is_ok();
        }
        true
    }

    /// c_avd_l: the first crossing out of the threat's shape after its entry,
    /// along the top of `chain` and then the paths below it (the mission last).
    fn find_exit(
        &self,
        chain: &[&ArcPath],
        threat: &Threat,
        mission: &Path,
        from_arc_m: f64,
    ) -> Option<((Point, f64), LegOn)> {
        let o = &threat.shape;
        // Legs of the look-ahead: (which path, the path, from arc).
        let mut legs: Vec<(LegOn, &Path, f64)> = Vec::new();
        let mut next_from = from_arc_m;
        for i in (0..chain.len()).rev() {
            legs.push((LegOn::Level(i), &chain[i].path, next_from));
            next_from = match chain[i].rejoin {
                Rejoin::Arc { arc_m, .. } | Rejoin::Mission { arc_m } => arc_m,
            };
        }
        legs.push((LegOn::Mission, mission, next_from));
        // Entered from inside: the first crossing met is the way out.
        let mut entered = threat.from_inside;
        for (on, path, from) in legs {
            let ahead_limit = if path.is_closed() {
                path.length_m()
            } else {
                f64::INFINITY
            };
            for c in o.crossings(path, from, ahead_limit) {
                if !entered {
                    // The first leg holds the entry; skip up to it.
                    if c.inward && (c.point - threat.entry).norm() < 1e-9 {
                        entered = true;
                    }
                    continue;
                }
                if !c.inward {
                    return Some(((c.point, c.arc_m), on));
                }
            }
            // Past the first leg the path is already inside the circle.
            entered = true;
        }
        None
    }
}

/// The connected components of circles whose avoidance circles overlap
/// (centres closer than the sum of the radii), as index lists in the order
/// of `known` (each component in the order of its first member).
fn overlapping_components(known: &[Obstacle]) -> Vec<Vec<usize>> {
    let mut root: Vec<usize> = (0..known.len()).collect();
    fn find(root: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while root[r] != r {
            r = root[r];
        }
        root[i] = r;
        r
    }
    for i in 0..known.len() {
        for j in i + 1..known.len() {
            let d = (known[i].centre_m - known[j].centre_m).norm();
            if d < known[i].r_avd_m + known[j].r_avd_m {
                let (a, b) = (find(&mut root, i), find(&mut root, j));
                root[a.max(b)] = a.min(b);
            }
        }
    }
    let mut components: Vec<Vec<usize>> = Vec::new();
    let mut of_root: Vec<Option<usize>> = vec![None; known.len()];
    for i in 0..known.len() {
        let r = find(&mut root, i);
        match of_root[r] {
            Some(c) => components[c].push(i),
            None => {
                of_root[r] = Some(components.len());
                components.push(vec![i]);
            }
        }
    }
    components
}

#[cfg(test)]
mod tests;
