//! The arcs the formation was given, as plain data for the run folder and
//! its plots: one point every 5 cm, and the ellipse of a cluster.

use serde::{Deserialize, Serialize};

/// An avoidance arc the formation was given, for plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArcTrace {
    pub seq: u64,
    pub obstacle_id: u32,
    pub centre_m: [f64; 2],
    pub r_avd_m: f64,
    /// The arc's points, thinned to about 5 cm.
    pub points_m: Vec<[f64; 2]>,
    /// Mission time when the formation started following it.
    pub t_s: f64,
    /// The ellipse the arc runs on, when it goes round a cluster
    /// (`avoidance.cluster = "ellipse"`); absent: the circle above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ellipse: Option<EllipseTrace>,
}

/// A cluster's ellipse, for plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EllipseTrace {
    pub centre_m: [f64; 2],
    pub semi_major_m: f64,
    pub semi_minor_m: f64,
    /// Heading of the major axis from east, counter-clockwise.
    pub heading_rad: f64,
    /// The obstacles it encloses.
    pub members: Vec<u32>,
}

impl EllipseTrace {
    /// `n` points round the ellipse, closed.
    pub fn outline(&self, n: usize) -> Vec<(f64, f64)> {
        let (s, c) = self.heading_rad.sin_cos();
        (0..=n)
            .map(|i| {
                let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                let (x, y) = (self.semi_major_m * t.cos(), self.semi_minor_m * t.sin());
                (
                    self.centre_m[0] + c * x - s * y,
                    self.centre_m[1] + s * x + c * y,
                )
            })
            .collect()
    }
}

/// Keeps about one point every 5 cm of an arc.
pub fn trace_arc(arc: &super::planner::ArcPath, t_s: f64) -> ArcTrace {
    let pts = arc.path.points();
    let every = ((0.05 / crate::core::path::MAX_SAMPLE_SPACING_M) as usize).max(1);
    let mut points_m: Vec<[f64; 2]> = pts.iter().step_by(every).map(|p| [p.x, p.y]).collect();
    if let Some(last) = pts.last() {
        points_m.push([last.x, last.y]);
    }
    ArcTrace {
        seq: arc.seq,
        obstacle_id: arc.obstacle_id,
        centre_m: [arc.centre_m.x, arc.centre_m.y],
        r_avd_m: arc.r_avd_m,
        points_m,
        t_s,
        ellipse: match arc.shape.geometry {
            super::planner::ShapeGeometry::Ellipse(e) => Some(EllipseTrace {
                centre_m: [e.centre_m.x, e.centre_m.y],
                semi_major_m: e.semi_major_m,
                semi_minor_m: e.semi_minor_m,
                heading_rad: e.heading_rad,
                members: arc.shape.members.clone(),
            }),
            super::planner::ShapeGeometry::Circle { .. } => None,
        },
    }
}
