//! Why the planner stopped the formation, typed, with words for people.

use super::*;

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
pub(super) fn subject(obstacle: u32, centre_m: &[f64; 2], r_avd_m: f64, cluster: &[u32]) -> String {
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
