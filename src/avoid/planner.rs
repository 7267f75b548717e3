//! Obstacle avoidance planner (thesis chapter 3, DESIGN.md section 2).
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

/// The boundary an arc runs on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeGeometry {
    /// One obstacle's avoidance circle (the thesis).
    Circle { centre_m: Point, r_avd_m: f64 },
    /// The ellipse enclosing a cluster's circles.
    Ellipse(Ellipse),
}

/// What the planner goes round: an obstacle's circle or a cluster's ellipse.
#[derive(Debug, Clone, PartialEq)]
pub struct AvoidShape {
    /// The obstacles it stands for, ids ascending (one for a circle); two
    /// shapes with the same members are the same shape.
    pub members: Vec<u32>,
    pub geometry: ShapeGeometry,
}

impl AvoidShape {
    fn circle(o: &Obstacle) -> AvoidShape {
        AvoidShape {
            members: vec![o.id],
            geometry: ShapeGeometry::Circle {
                centre_m: o.centre_m,
                r_avd_m: o.r_avd_m,
            },
        }
    }

    /// The obstacle named for it in arcs and stops: its lowest id.
    pub fn id(&self) -> u32 {
        self.members.first().copied().unwrap_or_default()
    }

    pub fn centre_m(&self) -> Point {
        match self.geometry {
            ShapeGeometry::Circle { centre_m, .. } => centre_m,
            ShapeGeometry::Ellipse(e) => e.centre_m,
        }
    }

    /// The radius of a circle, the semi-major axis of an ellipse, m.
    pub fn extent_m(&self) -> f64 {
        match self.geometry {
            ShapeGeometry::Circle { r_avd_m, .. } => r_avd_m,
            ShapeGeometry::Ellipse(e) => e.semi_major_m,
        }
    }

    /// The members of an ellipse's cluster (empty for a circle), for stops.
    fn cluster(&self) -> Vec<u32> {
        match self.geometry {
            ShapeGeometry::Circle { .. } => Vec::new(),
            ShapeGeometry::Ellipse(_) => self.members.clone(),
        }
    }

    /// `p` lies inside by more than `tolerance_m`.
    fn inside_by(&self, p: Point, tolerance_m: f64) -> bool {
        match self.geometry {
            ShapeGeometry::Circle { centre_m, r_avd_m } => {
                (p - centre_m).norm() < r_avd_m - tolerance_m
            }
            // The level test first: most points are outside, and it is cheap.
            ShapeGeometry::Ellipse(e) => e.level(p) < 0.0 && e.signed_distance_m(p) < -tolerance_m,
        }
    }

    fn crossings(&self, path: &Path, from_arc_m: f64, max_ahead_m: f64) -> Vec<CircleCrossing> {
        match self.geometry {
            ShapeGeometry::Circle { centre_m, r_avd_m } => {
                path.circle_crossings(centre_m, r_avd_m, from_arc_m, max_ahead_m)
            }
            ShapeGeometry::Ellipse(e) => path.ellipse_crossings(&e, from_arc_m, max_ahead_m),
        }
    }

    /// How close `path` comes to the shape, for the (3.15) comparison: the
    /// distance to the centre of a circle (as in the thesis), the signed
    /// distance to the boundary of an ellipse.
    fn approach_m(&self, path: &Path) -> f64 {
        match self.geometry {
            ShapeGeometry::Circle { centre_m, .. } => min_distance_m(path, centre_m),
            ShapeGeometry::Ellipse(e) => path
                .points()
                .iter()
                .map(|p| e.signed_distance_m(*p))
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// The arc of `kind` from `entry` to `exit` on the boundary; with
    /// `lead_from`, a straight lead-in from that point to `entry` first.
    fn arc(
        &self,
        lead_from: Option<Point>,
        entry: Point,
        exit: Point,
        kind: ArcKind,
    ) -> Option<ArcGeometry> {
        match (self.geometry, lead_from) {
            (ShapeGeometry::Circle { centre_m, r_avd_m }, None) => {
                arc_geometry(centre_m, r_avd_m, entry, exit, kind)
            }
            // Only an ellipse is entered from inside (a cluster grown round the robot).
            (ShapeGeometry::Circle { .. }, Some(_)) => None,
            (ShapeGeometry::Ellipse(e), lead) => ellipse_arc(&e, lead, entry, exit, kind),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArcDirection {
    CounterClockwise,
    Clockwise,
}

/// Which of the two arcs between c_avd_f and c_avd_l.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArcKind {
    /// (3.9): at most half the circle.
    Short,
    /// (3.12): the complement.
    Long,
}

/// Where an arc ends and the robot continues.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejoin {
    /// On the mission path at this arc length.
    Mission { arc_m: f64 },
    /// On the earlier avoidance arc `seq`, at this arc length of its path.
    Arc { seq: u64, arc_m: f64 },
}

/// The geometry of one circular arc in the obstacle frame (3.1–3.14).
#[derive(Debug, Clone, PartialEq)]
pub struct ArcGeometry {
    /// ψo (3.2): heading of the obstacle frame's x axis, from c_avd_f to the
    /// centre; on an ellipse, the heading of its major axis (its own frame).
    pub frame_heading_rad: f64,
    /// ψf^o: ±π (3.9 short, 3.12 long); on an ellipse the shifted
    /// eccentric angle of c_avd_f (see [`ellipse_arc_geometry`]).
    pub psi_f_rad: f64,
    /// ψl^o: angle of c_avd_l in the obstacle frame, in (−π, π].
    pub psi_l_rad: f64,
    pub direction: ArcDirection,
    /// c_avd(s) in the world frame (3.10–3.11), sampled at ≤ 1 cm.
    pub path: Path,
}

/// An avoidance arc the robot follows.
#[derive(Debug, Clone, PartialEq)]
pub struct ArcPath {
    /// Unique per planner: a new value means a new path to follow.
    pub seq: u64,
    /// The obstacle (for an ellipse: the cluster's lowest id).
    pub obstacle_id: u32,
    pub centre_m: Point,
    /// The circle's radius, or the ellipse's semi-major axis.
    pub r_avd_m: f64,
    /// The shape the arc runs on (a circle, or a cluster's ellipse).
    pub shape: AvoidShape,
    pub kind: ArcKind,
    pub geometry: ArcGeometry,
    pub rejoin: Rejoin,
    /// The arc as a path (same as `geometry.path`, for convenience).
    pub path: Path,
}

/// Why the planner stopped the formation: no safe way on.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "cause")]
pub enum StopCause {
    /// The robot is inside an avoidance circle, where no arc starts.
    RobotInsideCircle {
        obstacle: u32,
        distance_m: f64,
        r_avd_m: f64,
    },
    /// The path point the robot heads for lies inside a circle (the path
    /// start is covered).
    PathPointInsideCircle {
        obstacle: u32,
        point_m: [f64; 2],
        r_avd_m: f64,
    },
    /// The path enters a circle and never leaves it (the path end is covered).
    CoversPathEnd {
        obstacle: u32,
        centre_m: [f64; 2],
        r_avd_m: f64,
        /// The cluster whose ellipse it is (empty: the obstacle's own circle).
        #[serde(skip_serializing_if = "Vec::is_empty")]
        cluster: Vec<u32>,
    },
    /// The path enters and leaves the circle too close together for an arc.
    NoArc {
        obstacle: u32,
        centre_m: [f64; 2],
        r_avd_m: f64,
        entry_m: [f64; 2],
        exit_m: [f64; 2],
        #[serde(skip_serializing_if = "Vec::is_empty")]
        cluster: Vec<u32>,
    },
    /// Each arc runs into a different circle: a wall across the path.
    Wall {
        obstacle: u32,
        centre_m: [f64; 2],
        r_avd_m: f64,
        blocking: Vec<u32>,
        #[serde(skip_serializing_if = "Vec::is_empty")]
        cluster: Vec<u32>,
    },
    /// Both arcs enter other circles and no chain of arcs gets through.
    NoFreeArc {
        obstacle: u32,
        centre_m: [f64; 2],
        r_avd_m: f64,
        blocking: Vec<u32>,
        #[serde(skip_serializing_if = "Vec::is_empty")]
        cluster: Vec<u32>,
    },
}

impl StopCause {
    /// The obstacle the stop is about.
    pub fn obstacle(&self) -> u32 {
        match self {
            StopCause::RobotInsideCircle { obstacle, .. }
            | StopCause::PathPointInsideCircle { obstacle, .. }
            | StopCause::CoversPathEnd { obstacle, .. }
            | StopCause::NoArc { obstacle, .. }
            | StopCause::Wall { obstacle, .. }
            | StopCause::NoFreeArc { obstacle, .. } => *obstacle,
        }
    }

    /// Whether obstacle `id` has a part in the stop: its subject, in its
    /// cluster, or blocking its arcs.
    pub fn involves(&self, id: u32) -> bool {
        let lists: [&[u32]; 2] = match self {
            StopCause::Wall {
                blocking, cluster, ..
            }
            | StopCause::NoFreeArc {
                blocking, cluster, ..
            } => [blocking, cluster],
            StopCause::CoversPathEnd { cluster, .. } | StopCause::NoArc { cluster, .. } => {
                [cluster, &[]]
            }
            _ => [&[], &[]],
        };
        self.obstacle() == id || lists.iter().any(|l| l.contains(&id))
    }

    /// The same kind of stop at the same obstacle.
    pub fn same_stop(&self, other: &StopCause) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
            && self.obstacle() == other.obstacle()
    }
}

impl std::fmt::Display for StopCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopCause::RobotInsideCircle {
                obstacle,
                distance_m,
                r_avd_m,
            } => write!(
                f,
                "robot is {distance_m:.2} m from the centre of obstacle {obstacle} (avoidance radius {r_avd_m:.2} m): \
                 inside its circle, where no avoidance arc starts; holding still, move it out by hand"
            ),
            StopCause::PathPointInsideCircle {
                obstacle,
                point_m,
                r_avd_m,
            } => write!(
                f,
                "the path point the robot heads for ({:.2}, {:.2}) lies inside the avoidance \
                 circle of obstacle {obstacle} (radius {r_avd_m:.2} m); holding outside, move the path or the obstacle",
                point_m[0], point_m[1]
            ),
            StopCause::CoversPathEnd {
                obstacle,
                centre_m,
                r_avd_m,
                cluster,
            } => write!(
                f,
                "{} covers the end of the path: \
                 the path enters its circle and never leaves it; move the path end or the obstacle",
                subject(*obstacle, centre_m, *r_avd_m, cluster)
            ),
            StopCause::NoArc {
                obstacle,
                centre_m,
                r_avd_m,
                entry_m,
                exit_m,
                cluster,
            } => write!(
                f,
                "no arc around {}: the path \
                 enters its circle at ({:.2}, {:.2}) and leaves it at ({:.2}, {:.2}), closer than \
                 {MIN_CHORD_M} m; holding before it, move the obstacle or the path",
                subject(*obstacle, centre_m, *r_avd_m, cluster),
                entry_m[0],
                entry_m[1],
                exit_m[0],
                exit_m[1]
            ),
            StopCause::Wall {
                obstacle,
                centre_m,
                r_avd_m,
                blocking,
                cluster,
            } => write!(
                f,
                "no free arc around {}: \
                 its arcs enter the avoidance circles of obstacles {blocking:?} on either side of the path, \
                 a wall of overlapping circles across the way; holding before it",
                subject(*obstacle, centre_m, *r_avd_m, cluster)
            ),
            StopCause::NoFreeArc {
                obstacle,
                centre_m,
                r_avd_m,
                blocking,
                cluster,
            } => write!(
                f,
                "no free arc around {}: \
                 both arcs enter the avoidance circles of obstacles {blocking:?} and no chain of arcs \
                 round them gets through; the gap is too narrow, holding before it",
                subject(*obstacle, centre_m, *r_avd_m, cluster)
            ),
        }
    }
}

/// "obstacle 3 (centre (..), radius ..)", or for a cluster's ellipse the
/// cluster it encloses.
fn subject(obstacle: u32, centre_m: &[f64; 2], r_avd_m: f64, cluster: &[u32]) -> String {
    if cluster.is_empty() {
        format!(
            "obstacle {obstacle} (centre ({:.2}, {:.2}), radius {r_avd_m:.2} m)",
            centre_m[0], centre_m[1]
        )
    } else {
        format!(
            "the ellipse enclosing obstacles {cluster:?} (centre ({:.2}, {:.2}), semi-major axis {r_avd_m:.2} m)",
            centre_m[0], centre_m[1]
        )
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

/// The circle arc from `entry` to `exit` around `centre_m` (3.1–3.14):
/// `None` when the points coincide or the radius is not positive.
pub fn arc_geometry(
    centre_m: Point,
    r_avd_m: f64,
    entry: Point,
    exit: Point,
    kind: ArcKind,
) -> Option<ArcGeometry> {
    let to_centre = centre_m - entry;
    if r_avd_m.is_nan()
        || r_avd_m <= 0.0
        || to_centre.norm() < MIN_CHORD_M
        || (exit - entry).norm() < MIN_CHORD_M
    {
        return None;
    }
    // (3.1)–(3.2): x axis of the obstacle frame from c_avd_f through the centre,
    // so c_avd_f^o = (−r_avd, 0) (3.7).
    let psi_o = to_centre.y.atan2(to_centre.x);
    let (sin_o, cos_o) = psi_o.sin_cos();
    // (3.3)–(3.6): c_avd_l in the obstacle frame.
    let d = exit - centre_m;
    let exit_o = Point::new(cos_o * d.x + sin_o * d.y, -sin_o * d.x + cos_o * d.y);
    let psi_l = exit_o.y.atan2(exit_o.x);
    // (3.9) short: start at −π when c_avd_l is below the x axis, so s rises
    // to ψl through the lower half; (3.12) long: the opposite start.
    let below = psi_l < 0.0;
    let psi_f = match (kind, below) {
        (ArcKind::Short, true) | (ArcKind::Long, false) => -PI,
        (ArcKind::Short, false) | (ArcKind::Long, true) => PI,
    };
    let sweep = psi_l - psi_f;
    let samples = ((r_avd_m * sweep.abs() / MAX_SAMPLE_SPACING_M).ceil() as usize + 1).max(3);
    // (3.10)–(3.11): c_avd(s) = centre + R(ψo)·r_avd·[cos s, sin s].
    let path = Path::from_fn(
        |u| {
            let s = psi_f + u * sweep;
            let (sin_s, cos_s) = s.sin_cos();
            centre_m
                + r_avd_m * Point::new(cos_o * cos_s - sin_o * sin_s, sin_o * cos_s + cos_o * sin_s)
        },
        0.0,
        1.0,
        samples,
        false,
    )
    .ok()?;
    Some(ArcGeometry {
        frame_heading_rad: psi_o,
        psi_f_rad: psi_f,
        psi_l_rad: psi_l,
        direction: if sweep > 0.0 {
            ArcDirection::CounterClockwise
        } else {
            ArcDirection::Clockwise
        },
        path,
    })
}

/// The arc of ellipse `e` from `entry` to `exit` (both on it) in the
/// ellipse's own frame (origin at its centre, x along its major axis), the
/// boundary parametrised by the eccentric angle θ as centre + R·[a cos θ,
/// b sin θ]. As in (3.1)–(3.7) the parameter is shifted so that c_avd_f sits
/// at ±π: s = θ − θf − π, so ψl = wrap(θl − θf − π) and s runs from ψf = ±π to
/// ψl without crossing the ±π cut (3.8–3.11): counter-clockwise from −π,
/// clockwise from +π. Short = the shorter of the two by length (on an
/// ellipse half the eccentric angle is not half the boundary). `None` when
/// the points coincide.
pub fn ellipse_arc_geometry(
    e: &Ellipse,
    entry: Point,
    exit: Point,
    kind: ArcKind,
) -> Option<ArcGeometry> {
    ellipse_arc(e, None, entry, exit, kind)
}

/// [`ellipse_arc_geometry`], after a straight lead-in from `lead_from` to `entry`.
fn ellipse_arc(
    e: &Ellipse,
    lead_from: Option<Point>,
    entry: Point,
    exit: Point,
    kind: ArcKind,
) -> Option<ArcGeometry> {
    if (exit - entry).norm() < MIN_CHORD_M {
        return None;
    }
    let theta_f = e.eccentric_angle_rad(entry);
    let psi_l = wrap_pi(e.eccentric_angle_rad(exit) - theta_f - PI);
    let at = |s: f64| e.point_at(theta_f + PI + s);
    // Boundary length over s from psi_f by sweep (|dc/ds| integrated).
    let length_m = |psi_f: f64, sweep: f64| {
        let n = 256;
        (0..n)
            .map(|i| {
                let s0 = psi_f + sweep * i as f64 / n as f64;
                let s1 = psi_f + sweep * (i + 1) as f64 / n as f64;
                (at(s1) - at(s0)).norm()
            })
            .sum::<f64>()
    };
    let ccw = (-PI, psi_l + PI);
    let cw = (PI, psi_l - PI);
    let ccw_shorter = length_m(ccw.0, ccw.1) <= length_m(cw.0, cw.1);
    let (psi_f, sweep) = match (kind, ccw_shorter) {
        (ArcKind::Short, true) | (ArcKind::Long, false) => ccw,
        (ArcKind::Short, false) | (ArcKind::Long, true) => cw,
    };
    let lead = lead_from.filter(|p| (p - entry).norm() >= MIN_CHORD_M);
    let lead_m = lead.map_or(0.0, |p| (p - entry).norm());
    // The semi-major axis bounds |dc/ds|, so these samples are ≤ 1 cm apart.
    let bound_m = e.semi_major_m * sweep.abs();
    let samples = (((lead_m + bound_m) / MAX_SAMPLE_SPACING_M).ceil() as usize + 1).max(3);
    let lead_share = lead_m / (lead_m + bound_m);
    let path = Path::from_fn(
        |u| match lead {
            Some(p) if u < lead_share => p + (u / lead_share) * (entry - p),
            _ => {
                let v = if lead_share < 1.0 {
                    ((u - lead_share) / (1.0 - lead_share)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                at(psi_f + v * sweep)
            }
        },
        0.0,
        1.0,
        samples,
        false,
    )
    .ok()?;
    Some(ArcGeometry {
        frame_heading_rad: e.heading_rad,
        psi_f_rad: psi_f,
        psi_l_rad: psi_l,
        direction: if sweep > 0.0 {
            ArcDirection::CounterClockwise
        } else {
            ArcDirection::Clockwise
        },
        path,
    })
}

/// Smallest distance from the points of `path` to `centre`.
fn min_distance_m(path: &Path, centre: Point) -> f64 {
    path.points()
        .iter()
        .map(|p| (p - centre).norm())
        .fold(f64::INFINITY, f64::min)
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
mod tests {
    use super::*;
    use crate::core::frames::wrap_pi;
    use crate::core::path::PathSpec;

    fn line_through(start: Point, heading_rad: f64, length_m: f64) -> Path {
        let end = start + length_m * Point::new(heading_rad.cos(), heading_rad.sin());
        Path::from_points(vec![start, end], false).unwrap()
    }

    fn obstacle(id: u32, x: f64, y: f64) -> Obstacle {
        Obstacle {
            centre_m: Point::new(x, y),
            r_avd_m: DEFAULT_R_AVD_M,
            id,
        }
    }

    /// What a closed-loop run did.
    #[derive(Debug, Default)]
    struct Trace {
        arcs: Vec<(u32, ArcKind, ArcDirection)>,
        /// The members of each arc's shape.
        shapes: Vec<Vec<u32>>,
        /// (entry distance to arc start, heading change at the entry).
        entries: Vec<(f64, f64)>,
        rejoins: Vec<f64>,
        stop: Option<(StopCause, Point, Point)>,
        /// Smallest (distance to centre − r_avd) over all obstacles.
        min_clearance_m: f64,
        max_mission_arc_m: f64,
        end: Point,
    }

    /// A kinematic virtual robot (0.4 m/s along the tangent plus a pull
    /// towards the closest point, 100 ms steps) driven by the planner, with
    /// the mission tracker frozen on arcs and re-seeded on rejoin.
    fn drive(
        params: AvoidanceParams,
        mission: &Path,
        obstacles: &[Obstacle],
        start: Point,
        steps: usize,
    ) -> Trace {
        let mut planner = Planner::new(params);
        let mut tracker = PathTracker::default();
        let mut robot = start;
        let mut on_arc = false;
        let mut seen_seqs: Vec<u64> = Vec::new();
        let mut trace = Trace {
            min_clearance_m: f64::INFINITY,
            ..Trace::default()
        };
        for _ in 0..steps {
            let mission_closest = (!on_arc).then(|| tracker.update(mission, robot));
            let mission_arc = mission_closest.map_or(0.0, |c| c.arc_m);
            let g = planner.update(robot, obstacles, mission, mission_arc);
            let target = match g {
                Guidance::FollowMission { rejoin_arc_m } => {
                    on_arc = false;
                    match (rejoin_arc_m, mission_closest) {
                        (Some(a), _) => {
                            trace.rejoins.push(a);
                            tracker.seed_at(mission, a);
                            tracker.update(mission, robot)
                        }
                        (None, Some(c)) => c,
                        (None, None) => tracker.update(mission, robot),
                    }
                }
                Guidance::FollowArc { arc, closest } => {
                    if !seen_seqs.contains(&arc.seq) {
                        seen_seqs.push(arc.seq);
                        trace
                            .arcs
                            .push((arc.obstacle_id, arc.kind, arc.geometry.direction));
                        trace.shapes.push(arc.shape.members.clone());
                        let mission_heading = mission_closest.map(|c| c.heading_rad);
                        let entry_gap = (arc.path.start() - robot).norm();
                        let turn =
                            mission_heading.map_or(0.0, |h| wrap_pi(arc.path.heading_at(0.0) - h));
                        trace.entries.push((entry_gap, turn));
                    }
                    on_arc = true;
                    closest
                }
                Guidance::Stop { reason, hold_point } => {
                    trace.stop = Some((reason, hold_point, robot));
                    break;
                }
            };
            if !on_arc {
                trace.max_mission_arc_m = trace.max_mission_arc_m.max(target.arc_m);
            }
            let tangent = Point::new(target.heading_rad.cos(), target.heading_rad.sin());
            let speed = if target.at_end { 0.0 } else { 0.4 };
            robot += 0.1 * (speed * tangent + 2.0 * (target.point - robot));
            for o in obstacles {
                trace.min_clearance_m = trace
                    .min_clearance_m
                    .min((robot - o.centre_m).norm() - o.r_avd_m);
            }
        }
        trace.end = robot;
        trace
    }

    #[test]
    fn arc_geometry_runs_from_entry_to_exit_without_crossing_the_cut() {
        let centre = Point::new(1.0, 2.0);
        let r = 0.8;
        let at = |a: f64| centre + r * Point::new(a.cos(), a.sin());
        for (entry_a, exit_a) in [(3.0, 0.5), (-2.0, 2.5), (0.1, -0.1), (1.0, -2.9)] {
            for kind in [ArcKind::Short, ArcKind::Long] {
                let g = arc_geometry(centre, r, at(entry_a), at(exit_a), kind).unwrap();
                assert!((g.path.start() - at(entry_a)).norm() < 1e-3);
                assert!((g.path.end() - at(exit_a)).norm() < 1e-3);
                assert_eq!(g.psi_f_rad.abs(), PI);
                let sweep = (g.psi_l_rad - g.psi_f_rad).abs();
                match kind {
                    ArcKind::Short => assert!(sweep <= PI + 1e-12),
                    ArcKind::Long => assert!(sweep >= PI - 1e-12),
                }
                let want = r * sweep;
                assert!((g.path.length_m() - want).abs() / want < 1e-4);
                for p in g.path.points() {
                    assert!(((p - centre).norm() - r).abs() < 1e-9);
                }
            }
        }
        assert!(arc_geometry(centre, r, at(1.0), at(1.0), ArcKind::Short).is_none());
        assert!(arc_geometry(centre, 0.0, at(1.0), at(2.0), ArcKind::Short).is_none());
    }

    #[test]
    fn lone_obstacle_takes_the_short_arc_on_the_far_side_in_every_heading() {
        for heading in [0.0, PI / 2.0, PI, -PI / 2.0] {
            let forward = Point::new(heading.cos(), heading.sin());
            let left = Point::new(-forward.y, forward.x);
            let start = Point::new(0.5, -0.3);
            let mission = line_through(start, heading, 8.0);
            for side in [1.0, -1.0] {
                // GIVEN an obstacle 0.3 m to one side of a straight path,
                let centre = start + 4.0 * forward + side * 0.3 * left;
                let obs = [Obstacle {
                    centre_m: centre,
                    r_avd_m: 0.8,
                    id: 7,
                }];
                // WHEN the robot drives the path,
                let t = drive(AvoidanceParams::default(), &mission, &obs, start, 400);
                // THEN it goes round the far side once and rejoins the path.
                assert!(t.stop.is_none(), "{:?}", t.stop);
                assert_eq!(
                    t.arcs.len(),
                    1,
                    "heading {heading} side {side}: {:?}",
                    t.arcs
                );
                let (id, kind, dir) = t.arcs[0];
                assert_eq!((id, kind), (7, ArcKind::Short));
                // Obstacle on the left: pass it on the right, keeping it on
                // the left, which is counter-clockwise around it.
                let want = if side > 0.0 {
                    ArcDirection::CounterClockwise
                } else {
                    ArcDirection::Clockwise
                };
                assert_eq!(dir, want, "heading {heading} side {side}");
                assert!(t.min_clearance_m > -0.06, "clearance {}", t.min_clearance_m);
                assert_eq!(t.rejoins.len(), 1);
                assert!((t.end - mission.end()).norm() < 0.1, "ended at {:?}", t.end);
            }
        }
    }

    #[test]
    fn arc_meets_the_path_continuously_at_entry_and_rejoin() {
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
        let o = obstacle(1, 4.0, -0.4);
        let mut planner = Planner::new(AvoidanceParams::default());
        // GIVEN the robot on the path just before the entry c_avd_f,
        let entry_x = 4.0 - (0.8_f64.powi(2) - 0.4_f64.powi(2)).sqrt();
        let robot = Point::new(entry_x - 0.05, 0.0);
        let g = planner.update(robot, &[o], &mission, robot.x);
        // THEN it switches to an arc that starts on the entry point,
        let Guidance::FollowArc { arc, closest } = g else {
            panic!("expected an arc, got {g:?}");
        };
        assert!((arc.path.start() - Point::new(entry_x, 0.0)).norm() < 1e-3);
        assert!(closest.distance_m < 0.06);
        let turn = wrap_pi(arc.path.heading_at(0.0) - mission.heading_at(entry_x));
        // The thesis arc leaves the line at the crossing angle (here 60°, the
        // circle cuts the line at 4 ± 0.69): a corner, but less than a right angle.
        assert!(turn > 0.0 && turn < PI / 2.0, "turn {turn}");
        // and ends on the exit c_avd_l, where it rejoins the mission.
        let exit_x = 2.0 * 4.0 - entry_x;
        assert!((arc.path.end() - Point::new(exit_x, 0.0)).norm() < 1e-3);
        assert!(matches!(arc.rejoin, Rejoin::Mission { arc_m } if (arc_m - exit_x).abs() < 1e-9));
        // WHEN the robot reaches the arc's end,
        let end = arc.path.end() + Point::new(0.02, 0.0);
        let g = planner.update(end, &[o], &mission, robot.x);
        // THEN it is sent back to the mission at the exit arc.
        match g {
            Guidance::FollowMission {
                rejoin_arc_m: Some(a),
            } => assert!((a - exit_x).abs() < 1e-9),
            other => panic!("expected rejoin, got {other:?}"),
        }
        let t = drive(
            AvoidanceParams::default(),
            &mission,
            &[o],
            Point::new(0.0, 0.0),
            300,
        );
        let (gap, turn) = t.entries[0];
        assert!(
            gap < SWITCH_LEAD_M + 0.05 && turn.abs() < PI / 2.0,
            "{gap} {turn}"
        );
        // The mission arc never jumps backwards after the rejoin.
        assert!((t.rejoins[0] - exit_x).abs() < 1e-9);
        assert!(t.max_mission_arc_m > 7.9);
    }

    #[test]
    fn detection_needs_the_centre_within_r_det_and_then_accumulates() {
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
        let o = obstacle(3, 4.0, 0.0);
        let mut planner = Planner::new(AvoidanceParams::default());
        planner.update(Point::new(2.7, 0.0), &[o], &mission, 2.7);
        assert!(planner.known_obstacles().is_empty());
        planner.update(Point::new(2.85, 0.0), &[o], &mission, 2.85);
        assert_eq!(planner.known_obstacles().len(), 1);
        // No longer passed in (out of sensor range): still known.
        planner.update(Point::new(2.9, 0.0), &[], &mission, 2.9);
        assert_eq!(planner.known_obstacles()[0].id, 3);
        // A circle that misses the path is no threat.
        let mut p2 = Planner::new(AvoidanceParams::default());
        let far = obstacle(4, 4.0, 0.9);
        let g = p2.update(Point::new(3.3, 0.0), &[far], &mission, 3.3);
        assert_eq!(g, Guidance::FollowMission { rejoin_arc_m: None });
        assert_eq!(p2.known_obstacles().len(), 1);
        // A bad radius takes the default.
        let mut p3 = Planner::new(AvoidanceParams::default());
        let bad = Obstacle {
            r_avd_m: f64::NAN,
            ..obstacle(5, 3.0, 0.0)
        };
        p3.update(Point::new(2.0, 0.0), &[bad], &mission, 2.0);
        assert_eq!(p3.known_obstacles()[0].r_avd_m, DEFAULT_R_AVD_M);
    }

    #[test]
    fn figure_eight_counts_only_the_crossing_ahead_in_this_pass() {
        let eight = Path::from_spec(&PathSpec::Parametric {
            x: "0.8*sin(2*pi*s/100)".into(),
            y: "1.2*sin(pi*s/100)".into(),
            s_start: 0.0,
            s_end: 200.0,
            closed: true,
        })
        .unwrap();
        // GIVEN a small obstacle on the crossing, cut by both branches,
        let o = Obstacle {
            centre_m: Point::new(0.0, 0.0),
            r_avd_m: 0.25,
            id: 9,
        };
        let mut planner = Planner::new(AvoidanceParams::default());
        // WHEN the robot on branch 1 reaches the entry,
        let length = eight.length_m();
        let mut arc_m = length - 0.35;
        let g = loop {
            let p = eight.point_at(arc_m);
            let g = planner.update(p, &[o], &eight, arc_m);
            if matches!(g, Guidance::FollowArc { .. }) || arc_m > length {
                break g;
            }
            arc_m += 0.03;
        };
        // THEN the arc rejoins branch 1 just past the crossing, not branch 2.
        let Guidance::FollowArc { arc, .. } = g else {
            panic!("no arc planned: {g:?}");
        };
        let Rejoin::Mission { arc_m: rejoin } = arc.rejoin else {
            panic!("{:?}", arc.rejoin);
        };
        assert!(rejoin > 0.2 && rejoin < 0.3, "rejoin arc {rejoin}");
        assert!(arc.path.length_m() < PI * 0.25 + 1e-3);
    }

    #[test]
    fn second_close_obstacle_takes_the_arc_farther_from_the_first_3_15() {
        // GIVEN the thesis two-close-obstacles layout: the first circle cuts
        // the path from below, the second sits above the first's short arc.
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
        let first = obstacle(1, 3.0, -0.3);
        let second = obstacle(2, 3.9, 0.6);
        let mut planner = Planner::new(AvoidanceParams::default());
        // WHEN the robot is on the first arc and reaches the second circle,
        let mut robot = Point::new(2.2, 0.0);
        let mut chosen = None;
        for _ in 0..200 {
            let arc_m = robot.x.min(10.0);
            match planner.update(robot, &[first, second], &mission, arc_m) {
                Guidance::FollowArc { arc, closest } => {
                    if arc.obstacle_id == 2 {
                        chosen = Some(arc.clone());
                        break;
                    }
                    let dir = Point::new(closest.heading_rad.cos(), closest.heading_rad.sin());
                    robot = closest.point + 0.04 * dir;
                }
                Guidance::FollowMission { .. } => robot.x += 0.04,
                stop => panic!("unexpected {stop:?}"),
            }
        }
        let arc = chosen.expect("an arc around the second obstacle");
        // THEN the short arc would run back towards the first obstacle, so the
        // long one is taken (3.15), and it never enters the first circle.
        assert_eq!(arc.kind, ArcKind::Long);
        let other = arc_geometry(
            second.centre_m,
            second.r_avd_m,
            arc.path.start(),
            arc.path.end(),
            ArcKind::Short,
        )
        .unwrap();
        let d_long = min_distance_m(&arc.path, first.centre_m);
        let d_short = min_distance_m(&other.path, first.centre_m);
        assert!(d_long > d_short, "{d_long} vs {d_short}");
        assert!(d_long >= first.r_avd_m - FREE_TOLERANCE_M);
        // The arc starts on the first arc (on the first circle) and rejoins the mission.
        assert!(((arc.path.start() - first.centre_m).norm() - first.r_avd_m).abs() < 1e-3);
        assert!(matches!(arc.rejoin, Rejoin::Mission { .. }));
        let t = drive(
            AvoidanceParams::default(),
            &mission,
            &[first, second],
            Point::new(0.0, 0.0),
            500,
        );
        let kinds: Vec<ArcKind> = t.arcs.iter().map(|a| a.1).collect();
        assert_eq!(kinds, vec![ArcKind::Short, ArcKind::Long]);
        assert!((t.end - mission.end()).norm() < 0.05);
    }

    #[test]
    fn chains_of_close_obstacles_stay_clear_and_reach_the_end() {
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
        let layouts: [&[(f64, f64)]; 5] = [
            &[(3.0, -0.3), (3.6, 1.1)],
            &[(3.0, -0.3), (4.0, 0.9)],
            &[(3.0, -0.3), (4.2, 0.7)],
            &[(3.0, -0.3), (3.9, 0.6), (5.2, -0.4)],
            &[(3.0, 0.3), (3.9, -0.6), (5.0, -1.6), (7.0, 0.1)],
        ];
        for layout in layouts {
            let obs: Vec<Obstacle> = layout
                .iter()
                .enumerate()
                .map(|(i, &(x, y))| obstacle(i as u32, x, y))
                .collect();
            let t = drive(
                AvoidanceParams::default(),
                &mission,
                &obs,
                Point::new(0.0, 0.0),
                800,
            );
            assert!(t.stop.is_none(), "{layout:?}: {:?}", t.stop);
            assert!(
                t.arcs.len() >= layout.len().min(2),
                "{layout:?}: {:?}",
                t.arcs
            );
            // Tracking error at the corners of the kinematic robot only.
            assert!(
                t.min_clearance_m > -0.05,
                "{layout:?}: {}",
                t.min_clearance_m
            );
            assert!(
                (t.end - mission.end()).norm() < 0.05,
                "{layout:?}: {:?}",
                t.end
            );
        }
    }

    #[test]
    fn a_cluster_known_all_at_once_is_passed_by_a_chain() {
        // GIVEN the thesis three-close-obstacles layout, all known from the
        // start (a second lap, or a sensor that sees the whole cluster),
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
        let obs = [
            obstacle(1, 3.0, -0.3),
            obstacle(2, 3.9, 0.6),
            obstacle(3, 5.2, -0.4),
        ];
        let params = AvoidanceParams {
            r_det_m: 20.0,
            ..AvoidanceParams::default()
        };
        // where both arcs of the first circle enter the second one,
        let entry_x = 3.0 - (0.64_f64 - 0.09).sqrt();
        let exit_x = 6.0 - entry_x;
        for kind in [ArcKind::Short, ArcKind::Long] {
            let g = arc_geometry(
                obs[0].centre_m,
                0.8,
                Point::new(entry_x, 0.0),
                Point::new(exit_x, 0.0),
                kind,
            )
            .unwrap();
            assert!(min_distance_m(&g.path, obs[1].centre_m) < 0.8 - FREE_TOLERANCE_M);
        }
        // WHEN the robot drives the path,
        let t = drive(params, &mission, &obs, Point::new(0.0, 0.0), 900);
        // THEN it takes the short arc of the first, chains onto the second
        // with (3.15), passes the third and reaches the end without a stop.
        assert!(t.stop.is_none(), "{:?}", t.stop);
        let ids: Vec<u32> = t.arcs.iter().map(|a| a.0).collect();
        assert_eq!(ids, vec![1, 2, 3], "{:?}", t.arcs);
        assert_eq!(t.arcs[0].1, ArcKind::Short);
        assert_eq!(t.arcs[1].1, ArcKind::Long);
        assert!(t.min_clearance_m > -0.05, "clearance {}", t.min_clearance_m);
        assert!(
            (t.end - mission.end()).norm() < 0.05,
            "ended at {:?}",
            t.end
        );
        // The same arcs as when the circles are met one at a time.
        let met = drive(
            AvoidanceParams::default(),
            &mission,
            &obs,
            Point::new(0.0, 0.0),
            900,
        );
        assert_eq!(met.arcs, t.arcs);
    }

    #[test]
    fn a_wall_of_overlapping_circles_known_at_once_still_stops_before_it() {
        // GIVEN circles across the path, each arc of the one on the path
        // running into another circle on its side, all known at once,
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
        let wall = [
            obstacle(1, 3.0, 0.1),
            obstacle(2, 3.2, 1.1),
            obstacle(3, 2.9, -0.9),
        ];
        let params = AvoidanceParams {
            r_det_m: 20.0,
            ..AvoidanceParams::default()
        };
        // WHEN the robot drives towards it,
        let t = drive(params, &mission, &wall, Point::new(0.0, 0.0), 400);
        // THEN it holds on the path before the first circle, never inside one,
        // and the reason names the circles that block both sides.
        let (reason, hold, robot) = t.stop.expect("a stop before the wall");
        assert!(
            matches!(&reason, StopCause::Wall { obstacle: 1, blocking, .. } | StopCause::NoFreeArc { obstacle: 1, blocking, .. } if blocking == &[2, 3]),
            "{reason}"
        );
        assert!(hold.y.abs() < 1e-9 && hold.x < 3.0 - 0.79 - STOP_BACKOFF_M + 1e-3);
        assert!(robot.x <= hold.x + 1e-9, "robot {robot:?} hold {hold:?}");
        assert!(t.min_clearance_m > 0.0 && t.arcs.is_empty());
    }

    #[test]
    fn a_circle_over_the_end_of_an_open_path_stops_before_it() {
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 5.0);
        let o = obstacle(4, 5.0, 0.2);
        let t = drive(
            AvoidanceParams::default(),
            &mission,
            &[o],
            Point::new(0.0, 0.0),
            300,
        );
        let (reason, hold, robot) = t.stop.expect("a stop");
        assert!(
            matches!(reason, StopCause::CoversPathEnd { obstacle: 4, .. }),
            "{reason}"
        );
        let entry_x = 5.0 - (0.64_f64 - 0.04).sqrt();
        assert!(
            (hold - Point::new(entry_x - STOP_BACKOFF_M, 0.0)).norm() < 1e-9,
            "{hold:?}"
        );
        assert!(robot.x < hold.x && t.min_clearance_m > 0.0);
        // The hold point is latched while the robot slows down.
        let mut planner = Planner::new(AvoidanceParams::default());
        let hold_of = |g: Guidance<'_>| match g {
            Guidance::Stop { hold_point, .. } => hold_point,
            other => panic!("expected a stop, got {other:?}"),
        };
        let first = hold_of(planner.update(Point::new(3.85, 0.0), &[o], &mission, 3.85));
        let later = hold_of(planner.update(Point::new(3.9, 0.0), &[o], &mission, 3.9));
        assert_eq!(first, later);
    }

    #[test]
    fn overlapping_circles_with_no_free_arc_stop_before_the_first() {
        // GIVEN circles above and below the one on the path, overlapping it,
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
        let obs = [
            obstacle(1, 3.0, 0.0),
            obstacle(2, 3.0, 1.0),
            obstacle(3, 3.0, -1.0),
        ];
        let params = AvoidanceParams {
            r_det_m: 5.0,
            ..AvoidanceParams::default()
        };
        let mut planner = Planner::new(params);
        // WHEN the robot approaches,
        let g = planner.update(Point::new(0.0, 0.0), &obs, &mission, 0.0);
        // THEN it is told to hold before the first circle.
        let Guidance::Stop { reason, hold_point } = g else {
            panic!("expected a stop, got {g:?}");
        };
        assert!(
            matches!(&reason, StopCause::Wall { obstacle: 1, blocking, .. } | StopCause::NoFreeArc { obstacle: 1, blocking, .. } if blocking == &[2, 3]),
            "{reason}"
        );
        assert!((hold_point - Point::new(2.2 - STOP_BACKOFF_M, 0.0)).norm() < 1e-9);
        // One side open again: the arc goes through the gap.
        let open = [obs[0], obs[1]];
        let t = drive(params, &mission, &open, Point::new(0.0, 0.0), 400);
        assert!(t.stop.is_none(), "{:?}", t.stop);
        assert_eq!(t.arcs[0].2, ArcDirection::CounterClockwise);
    }

    #[test]
    fn robot_inside_a_circle_or_heading_into_one_stops_where_it_is() {
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 5.0);
        // An obstacle that appears on top of the robot.
        let mut planner = Planner::new(AvoidanceParams::default());
        let robot = Point::new(1.0, 0.0);
        let g = planner.update(robot, &[obstacle(5, 1.2, 0.1)], &mission, 1.0);
        match g {
            Guidance::Stop { reason, hold_point } => {
                assert!(
                    matches!(reason, StopCause::RobotInsideCircle { obstacle: 5, .. }),
                    "{reason}"
                );
                assert_eq!(hold_point, robot);
            }
            other => panic!("expected a stop, got {other:?}"),
        }
        // The path start lies in a circle; the robot, off the path, does not.
        let mut planner = Planner::new(AvoidanceParams {
            r_det_m: 3.0,
            ..AvoidanceParams::default()
        });
        let robot = Point::new(-1.5, 0.5);
        let g = planner.update(robot, &[obstacle(6, 0.2, 0.0)], &mission, 0.0);
        match g {
            Guidance::Stop { reason, hold_point } => {
                assert!(
                    matches!(reason, StopCause::PathPointInsideCircle { obstacle: 6, .. }),
                    "{reason}"
                );
                assert_eq!(hold_point, robot);
            }
            other => panic!("expected a stop, got {other:?}"),
        }
    }

    fn ellipse_params(r_det_m: f64) -> AvoidanceParams {
        AvoidanceParams {
            r_det_m,
            cluster: ClusterModel::Ellipse,
            ..AvoidanceParams::default()
        }
    }

    #[test]
    fn ellipse_arcs_stay_on_the_ellipse_and_run_from_crossing_to_crossing() {
        let mission = line_through(Point::new(-6.0, 0.0), 0.0, 12.0);
        for (i, heading) in [0.0, 0.4, 1.2, -0.9, PI / 2.0].into_iter().enumerate() {
            for offset in [-0.6, 0.0, 0.5] {
                let e = Ellipse::new(Point::new(0.3, offset), 1.6, 0.9, heading).unwrap();
                let c = mission.ellipse_crossings(&e, 0.0, f64::INFINITY);
                assert_eq!(c.len(), 2, "case {i}");
                assert!(c[0].inward && !c[1].inward);
                for p in [c[0].point, c[1].point] {
                    assert!(e.level(p).abs() < 1e-9);
                }
                let short =
                    ellipse_arc_geometry(&e, c[0].point, c[1].point, ArcKind::Short).unwrap();
                let long = ellipse_arc_geometry(&e, c[0].point, c[1].point, ArcKind::Long).unwrap();
                assert!(short.path.length_m() <= long.path.length_m() + 1e-6);
                assert_ne!(short.direction, long.direction);
                for g in [&short, &long] {
                    // (3.7): the entry at ±π, the parameter running to ψl without a wrap.
                    assert_eq!(g.psi_f_rad.abs(), PI);
                    assert!(g.psi_l_rad > -PI && g.psi_l_rad <= PI);
                    assert!((g.path.start() - c[0].point).norm() < 1e-6);
                    assert!((g.path.end() - c[1].point).norm() < 1e-6);
                    for p in g.path.points() {
                        assert!(e.signed_distance_m(*p).abs() < 1e-9);
                    }
                    let steps = g.path.points().windows(2).map(|w| (w[1] - w[0]).norm());
                    assert!(steps.fold(0.0, f64::max) <= MAX_SAMPLE_SPACING_M + 1e-12);
                }
                // Together the two arcs go once round the ellipse.
                let round = crate::core::path::Path::from_fn(
                    |t| e.point_at(t),
                    0.0,
                    2.0 * PI,
                    20_000,
                    true,
                )
                .unwrap()
                .length_m();
                let both = short.path.length_m() + long.path.length_m();
                assert!((both - round).abs() < 1e-3, "{both} vs {round}");
            }
        }
        let e = Ellipse::new(Point::new(0.0, 0.0), 1.0, 0.5, 0.0).unwrap();
        assert!(
            ellipse_arc_geometry(&e, e.point_at(1.0), e.point_at(1.0), ArcKind::Short).is_none()
        );
    }

    #[test]
    fn overlapping_circles_become_one_ellipse_and_a_lone_circle_stays_a_circle() {
        let obs = [
            obstacle(1, 3.0, -0.3),
            obstacle(2, 3.9, 0.6),
            obstacle(3, 5.2, -0.4),
            obstacle(4, 9.0, 0.2),
        ];
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 12.0);
        let mut planner = Planner::new(ellipse_params(20.0));
        planner.update(Point::new(0.0, 0.0), &obs, &mission, 0.0);
        let shapes = planner.shapes();
        assert_eq!(shapes.len(), 2, "{shapes:?}");
        assert_eq!(shapes[0].members, vec![1, 2, 3]);
        let ShapeGeometry::Ellipse(e) = shapes[0].geometry else {
            panic!("{:?}", shapes[0]);
        };
        for o in &obs[..3] {
            assert!(e.contains_circle(o.centre_m, o.r_avd_m));
        }
        assert_eq!(shapes[1].members, vec![4]);
        assert!(matches!(shapes[1].geometry, ShapeGeometry::Circle { .. }));
        // The default model keeps the thesis circles.
        let mut circles = Planner::new(AvoidanceParams {
            r_det_m: 20.0,
            ..AvoidanceParams::default()
        });
        circles.update(Point::new(0.0, 0.0), &obs, &mission, 0.0);
        assert_eq!(circles.shapes().len(), 4);
    }

    #[test]
    fn ellipse_mode_goes_round_a_known_cluster_in_one_arc_without_entering_a_circle() {
        // GIVEN the three-close-obstacles layout known at once,
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
        let obs = [
            obstacle(1, 3.0, -0.3),
            obstacle(2, 3.9, 0.6),
            obstacle(3, 5.2, -0.4),
        ];
        // WHEN the robot drives the path in ellipse mode,
        let t = drive(
            ellipse_params(20.0),
            &mission,
            &obs,
            Point::new(0.0, 0.0),
            1200,
        );
        // THEN one arc round the cluster's ellipse takes it past all three,
        // never inside a circle, and it rejoins the path and reaches its end.
        assert!(t.stop.is_none(), "{:?} {:?} {:?}", t.stop, t.shapes, t.arcs);
        assert_eq!(t.shapes, vec![vec![1, 2, 3]], "{:?}", t.arcs);
        assert!(t.min_clearance_m > -0.05, "clearance {}", t.min_clearance_m);
        assert_eq!(t.rejoins.len(), 1);
        assert!(
            (t.end - mission.end()).norm() < 0.05,
            "ended at {:?}",
            t.end
        );
    }

    #[test]
    fn a_cluster_growing_round_the_robot_is_replanned_onto_its_new_ellipse() {
        // GIVEN the thesis layout met one circle at a time (r_det 1.2 m): the
        // robot is on the arc round circle 1 when circle 2 is detected, and
        // the new ellipse round {1, 2} encloses that arc,
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 12.0);
        let obs = [
            obstacle(1, 3.0, -0.3),
            obstacle(2, 3.9, 0.6),
            obstacle(3, 5.2, -0.4),
        ];
        // WHEN the robot drives the path in ellipse mode,
        let t = drive(
            ellipse_params(DEFAULT_R_DET_M),
            &mission,
            &obs,
            Point::new(0.0, 0.0),
            1500,
        );
        // THEN it leaves circle 1's arc for an arc round the grown cluster's
        // ellipse (from its point on the old arc), never enters a circle and
        // reaches the end.
        assert!(t.stop.is_none(), "{:?}", t.stop);
        assert_eq!(t.shapes.first(), Some(&vec![1]), "{:?}", t.shapes);
        assert!(t.shapes.iter().any(|m| m.len() >= 2), "{:?}", t.shapes);
        assert!(t.min_clearance_m > -0.05, "clearance {}", t.min_clearance_m);
        assert!(
            (t.end - mission.end()).norm() < 0.05,
            "ended at {:?}",
            t.end
        );
    }

    #[test]
    fn random_clusters_near_a_line_are_passed_or_stopped_before_without_entering_a_circle() {
        let mission = line_through(Point::new(0.0, 0.0), 0.0, 14.0);
        let mut seed: u64 = 0x05EE_DE11;
        let mut next = move || {
            seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut passed, mut stopped) = (0, 0);
        for case in 0..40 {
            // GIVEN a chain of 2–5 overlapping circles, the first cutting the line,
            let count = 2 + (next() * 4.0) as usize;
            let mut obs = vec![obstacle(0, 5.0 + 2.0 * next(), 1.4 * next() - 0.7)];
            while obs.len() < count {
                let prev = obs[(next() * obs.len() as f64) as usize].centre_m;
                let bearing = PI * (2.0 * next() - 1.0);
                let d = 0.6 + 0.9 * next();
                let c = prev + d * Point::new(bearing.cos(), bearing.sin());
                obs.push(obstacle(obs.len() as u32, c.x, c.y));
            }
            if obs.iter().any(|o| o.centre_m.norm() < 1.2) {
                continue;
            }
            for r_det_m in [DEFAULT_R_DET_M, 30.0] {
                // WHEN the robot drives the line in ellipse mode (clusters met
                // one circle at a time, or known at once),
                let t = drive(
                    ellipse_params(r_det_m),
                    &mission,
                    &obs,
                    Point::new(0.0, 0.0),
                    2500,
                );
                // THEN it never enters a circle (beyond the kinematic robot's
                // tracking error) and reaches the end or stops before.
                assert!(
                    t.min_clearance_m > -0.06,
                    "case {case} r_det {r_det_m}: {} {obs:?}",
                    t.min_clearance_m
                );
                match &t.stop {
                    None => {
                        assert!(
                            (t.end - mission.end()).norm() < 0.1,
                            "case {case}: ended at {:?}",
                            t.end
                        );
                        passed += 1;
                    }
                    Some((_, _, robot)) => {
                        assert!(obs
                            .iter()
                            .all(|o| (robot - o.centre_m).norm() > o.r_avd_m - 0.06));
                        stopped += 1;
                    }
                }
            }
        }
        assert!(passed > stopped, "{passed} passed, {stopped} stopped");
    }
}
