//! What the planner goes round: an obstacle's circle, or the ellipse of a
//! cluster of overlapping circles (`avoidance.cluster = "ellipse"`).

use super::arc::{ellipse_arc, min_distance_m};
use super::*;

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
    pub(super) fn circle(o: &Obstacle) -> AvoidShape {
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
    pub(super) fn cluster(&self) -> Vec<u32> {
        match self.geometry {
            ShapeGeometry::Circle { .. } => Vec::new(),
            ShapeGeometry::Ellipse(_) => self.members.clone(),
        }
    }

    /// `p` lies inside by more than `tolerance_m`.
    pub(super) fn inside_by(&self, p: Point, tolerance_m: f64) -> bool {
        match self.geometry {
            ShapeGeometry::Circle { centre_m, r_avd_m } => {
                (p - centre_m).norm() < r_avd_m - tolerance_m
            }
            // The level test first: most points are outside, and it is cheap.
            ShapeGeometry::Ellipse(e) => e.level(p) < 0.0 && e.signed_distance_m(p) < -tolerance_m,
        }
    }

    pub(super) fn crossings(
        &self,
        path: &Path,
        from_arc_m: f64,
        max_ahead_m: f64,
    ) -> Vec<CircleCrossing> {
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
    pub(super) fn approach_m(&self, path: &Path) -> f64 {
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
    pub(super) fn arc(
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
