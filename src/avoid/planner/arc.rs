//! The arcs round a shape (3.1–3.14): their geometry in the obstacle's
//! frame, and the path the robot follows on one.

use super::*;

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
pub(super) fn ellipse_arc(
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
pub(super) fn min_distance_m(path: &Path, centre: Point) -> f64 {
    path.points()
        .iter()
        .map(|p| (p - centre).norm())
        .fold(f64::INFINITY, f64::min)
}
