//! Mission paths (thesis 2.20–2.21): a static planar path c(s), sampled once
//! at load, with the closest point, tangent heading ψt and curvature that the
//! path-following law needs each step.
//!
//! In: a [`PathSpec`] from the mission file (parametric `x(s)`, `y(s)` in the
//! ENU mission frame, or waypoints), or points / a function from code (the
//! avoidance arcs). Out: a [`Path`] parametrised by arc length in metres, and a
//! [`PathTracker`] that follows one robot along it without ever jumping to the
//! other branch where the path crosses itself (the thesis figure eight).
//!
//! Pure: no I/O, no clocks.
//!
//! Known limitations:
//! - A parametric path is sampled at ≤ [`MAX_SAMPLE_SPACING_M`] and then
//!   treated as the polyline through its samples (closest points are exact
//!   projections onto that polyline, not onto the analytic curve; the chord
//!   error at 1 cm spacing is below 0.1 mm for curvature ≤ 2 1/m).
//! - A waypoint polyline has a piecewise-constant heading and zero curvature:
//!   its corners are sharp, and the controller's speed reduction (2.37), which
//!   reads the UGV's turn rate, is what slows the formation there.

use crate::core::expr::{Expr, ExprError};
use crate::core::frames::wrap_pi;

/// A point in the horizontal ENU mission frame, metres (x east, y north).
pub type Point = nalgebra::Vector2<f64>;

/// Parametric paths are sampled at most this far apart.
pub const MAX_SAMPLE_SPACING_M: f64 = 0.01;
/// Samples of the coarse pass that measures a parametric path's speed.
const COARSE_SAMPLES: usize = 2000;
/// The aliasing check's sample count, prime and so coprime with 2000.
const COARSE_SAMPLES_COPRIME: usize = 1999;
/// A path needing more samples than this at 1 cm spacing (≈ 20 km) is refused.
pub const MAX_SAMPLES: usize = 2_000_000;
/// Consecutive points closer than this are one point.
const SAME_POINT_M: f64 = 1e-9;
/// Default half width of the tracker's closest-point search window. Larger
/// than the distance the formation travels in one 100 ms step at any speed the
/// thesis uses (0.75 m/s → 7.5 cm), far smaller than the arc between the two
/// passes of the thesis figure eight through its crossing (half its length).
pub const DEFAULT_HALF_WINDOW_M: f64 = 0.5;

/// A path as written in a mission file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum PathSpec {
    /// x(s), y(s) expressions in `s` (and `pi`) over [s_start, s_end].
    Parametric {
        x: String,
        y: String,
        s_start: f64,
        s_end: f64,
        closed: bool,
    },
    /// A polyline through waypoints (a straight line is two waypoints).
    Waypoints { points: Vec<[f64; 2]>, closed: bool },
}

/// Why a path cannot be built; each message says what to change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    #[error("path {axis}(s): {source}; fix the `{axis}` expression")]
    Expr {
        axis: &'static str,
        #[source]
        source: ExprError,
    },
    #[error("path has {count} point(s) but needs at least {needed}; add waypoints")]
    TooShort { count: usize, needed: usize },
    #[error("path is degenerate: {reason}")]
    Degenerate { reason: String },
    #[error("path range s_start = {s_start}, s_end = {s_end} is empty or not finite; make s_end greater than s_start")]
    BadRange { s_start: f64, s_end: f64 },
    #[error("path {what} is not finite; check the expressions or waypoints")]
    NotFinite { what: String },
    #[error("path of about {length_m:.0} m needs {samples} samples at {MAX_SAMPLE_SPACING_M} m spacing (limit {MAX_SAMPLES}); shorten it or give waypoints")]
    TooLong { length_m: f64, samples: usize },
    #[error("path sampled with {samples} samples; use at least 2")]
    TooFewSamples { samples: usize },
}

/// The point of a path closest to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Arc length of the closest point from the path start, in [0, length].
    pub arc_m: f64,
    pub point: Point,
    /// Distance ñ from the query point to the path (2.21).
    pub distance_m: f64,
    /// Tangent heading ψt at the closest point (ENU, counter-clockwise from east).
    pub heading_rad: f64,
    /// Signed curvature at the closest point, positive when turning left.
    pub curvature_1pm: f64,
    /// The path is open and the closest point is its end: nothing is left to follow.
    pub at_end: bool,
}

/// A sampled planar path parametrised by arc length.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    points: Vec<Point>,
    /// `arc[k]` is the arc length at the start of segment k; `arc[n_segments]`
    /// is the total length. Closed paths have a closing segment back to point 0.
    arc: Vec<f64>,
    /// Heading of each segment's chord.
    segment_heading: Vec<f64>,
    /// Tangent heading at each sample (smooth paths) used for interpolation.
    vertex_heading: Vec<f64>,
    /// Curvature at each sample.
    vertex_curvature: Vec<f64>,
    closed: bool,
    /// Sampled from a smooth curve: interpolate heading and curvature between
    /// samples. A waypoint polyline keeps each segment's own heading.
    smooth: bool,
}

impl Path {
    /// Builds a path from a mission-file spec: a parametric path is sampled at
    /// ≤ 1 cm spacing, waypoints are taken as given.
    pub fn from_spec(spec: &PathSpec) -> Result<Path, PathError> {
        match spec {
            PathSpec::Waypoints { points, closed } => Path::from_points(
                points.iter().map(|p| Point::new(p[0], p[1])).collect(),
                *closed,
            ),
            PathSpec::Parametric {
                x,
                y,
                s_start,
                s_end,
                closed,
            } => {
                check_range(*s_start, *s_end)?;
                let x_expr = Expr::parse(x, &["s"])
                    .map_err(|source| PathError::Expr { axis: "x", source })?;
                let y_expr = Expr::parse(y, &["s"])
                    .map_err(|source| PathError::Expr { axis: "y", source })?;
                let eval = |s: f64| -> Result<Point, PathError> {
                    let px = x_expr
                        .eval(&[s])
                        .map_err(|source| PathError::Expr { axis: "x", source })?;
                    let py = y_expr
                        .eval(&[s])
                        .map_err(|source| PathError::Expr { axis: "y", source })?;
                    Ok(Point::new(px, py))
                };
                // Coarse pass: the longest coarse step says how fast the
                // curve moves per unit s, hence how many samples keep every
                // fine step under 1 cm. A second check refines once more in
                // case the coarse pass stepped over a fast wiggle.
                // A curve periodic in s can alias on an even grid (sin at
                // whole periods reads as a point): a second, coprime count
                // sees it move.
                let mut samples = COARSE_SAMPLES;
                for pass in 0..3 {
                    let pts = sample(&eval, *s_start, *s_end, samples, *closed)?;
                    let (mut max_step_m, mut length_m) = step_stats(&pts, *closed);
                    if pass == 0 {
                        let alt = sample(&eval, *s_start, *s_end, COARSE_SAMPLES_COPRIME, *closed)?;
                        let (alt_step_m, alt_length_m) = step_stats(&alt, *closed);
                        let ratio = COARSE_SAMPLES as f64 / COARSE_SAMPLES_COPRIME as f64;
                        max_step_m = max_step_m.max(alt_step_m / ratio);
                        length_m = length_m.max(alt_length_m);
                    }
                    if max_step_m <= MAX_SAMPLE_SPACING_M {
                        return Path::build(pts, *closed, true);
                    }
                    let needed = (samples as f64 * max_step_m / MAX_SAMPLE_SPACING_M * 1.05).ceil();
                    if !needed.is_finite() || needed > MAX_SAMPLES as f64 {
                        return Err(PathError::TooLong {
                            length_m,
                            samples: needed.min(usize::MAX as f64) as usize,
                        });
                    }
                    samples = (needed as usize).max(samples + 1);
                }
                let pts = sample(&eval, *s_start, *s_end, samples, *closed)?;
                Path::build(pts, *closed, true)
            }
        }
    }

    /// A polyline through `points` (closed: with a segment back to the first).
    /// Heading is constant along each segment, curvature is zero.
    pub fn from_points(points: Vec<Point>, closed: bool) -> Result<Path, PathError> {
        Path::build(points, closed, false)
    }

    /// Samples `f(s)` at `samples` evenly spaced values of s over
    /// [s_start, s_end] (closed: s_end excluded, it is s_start again) and
    /// treats the result as a smooth curve.
    pub fn from_fn(
        f: impl Fn(f64) -> Point,
        s_start: f64,
        s_end: f64,
        samples: usize,
        closed: bool,
    ) -> Result<Path, PathError> {
        check_range(s_start, s_end)?;
        if samples < 2 {
            return Err(PathError::TooFewSamples { samples });
        }
        let pts = sample(&|s| Ok(f(s)), s_start, s_end, samples, closed)?;
        Path::build(pts, closed, true)
    }

    fn build(raw: Vec<Point>, closed: bool, smooth: bool) -> Result<Path, PathError> {
        let needed = if closed { 3 } else { 2 };
        if raw.len() < needed {
            return Err(PathError::TooShort {
                count: raw.len(),
                needed,
            });
        }
        if let Some(i) = raw
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(PathError::NotFinite {
                what: format!("point {i} ({}, {})", raw[i].x, raw[i].y),
            });
        }
        // Repeated points carry no direction: drop them (and a closed path's
        // copy of its first point at the end).
        let mut points: Vec<Point> = Vec::with_capacity(raw.len());
        for p in raw {
            if points
                .last()
                .is_none_or(|q: &Point| (p - q).norm() > SAME_POINT_M)
            {
                points.push(p);
            }
        }
        if closed
            && points.len() > 1
            && (points[0] - points[points.len() - 1]).norm() <= SAME_POINT_M
        {
            points.pop();
        }
        if points.len() < needed {
            return Err(PathError::Degenerate {
                reason: if points.len() == 1 {
                    "all points coincide, so it has zero length; give distinct points".to_string()
                } else {
                    "a closed path needs at least 3 distinct points; add a point or make it open"
                        .to_string()
                },
            });
        }
        let n = points.len();
        let n_segments = if closed { n } else { n - 1 };
        let mut arc = Vec::with_capacity(n_segments + 1);
        let mut segment_heading = Vec::with_capacity(n_segments);
        arc.push(0.0);
        for k in 0..n_segments {
            let d = points[(k + 1) % n] - points[k];
            arc.push(arc[k] + d.norm());
            segment_heading.push(d.y.atan2(d.x));
        }
        let mut vertex_heading = vec![0.0; n];
        let mut vertex_curvature = vec![0.0; n];
        if smooth {
            let seg_len = |k: usize| arc[k + 1] - arc[k];
            for i in 0..n {
                if !closed && (i == 0 || i == n - 1) {
                    continue; // open ends are extrapolated below
                }
                // Central differences at sample i: tangent from the chord of
                // its two neighbours, curvature = dψ/dl between the midpoints
                // of the adjacent segments.
                let kp = (i + n_segments - 1) % n_segments;
                let kn = i % n_segments;
                let chord = points[(i + 1) % n] - points[(i + n - 1) % n];
                vertex_heading[i] = chord.y.atan2(chord.x);
                let dpsi = wrap_pi(segment_heading[kn] - segment_heading[kp]);
                vertex_curvature[i] = dpsi / (0.5 * (seg_len(kp) + seg_len(kn)));
            }
            if !closed {
                if n == 2 {
                    vertex_heading = vec![segment_heading[0]; 2];
                } else {
                    // Open ends: extrapolate the tangent linearly from the
                    // first (last) chord, whose heading is the tangent at its
                    // midpoint.
                    let first = segment_heading[0];
                    vertex_heading[0] = wrap_pi(first + wrap_pi(first - vertex_heading[1]));
                    let last = segment_heading[n_segments - 1];
                    vertex_heading[n - 1] = wrap_pi(last + wrap_pi(last - vertex_heading[n - 2]));
                    vertex_curvature[0] = vertex_curvature[1];
                    vertex_curvature[n - 1] = vertex_curvature[n - 2];
                }
            }
        }
        Ok(Path {
            points,
            arc,
            segment_heading,
            vertex_heading,
            vertex_curvature,
            closed,
            smooth,
        })
    }

    /// Total arc length, metres (closed paths include the closing segment).
    pub fn length_m(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    pub fn is_closed(&self) -> bool {
        self.closed
    }

    pub fn start(&self) -> Point {
        self.points[0]
    }

    /// The last point; for a closed path that is the start again.
    pub fn end(&self) -> Point {
        if self.closed {
            self.points[0]
        } else {
            self.points[self.points.len() - 1]
        }
    }

    /// The path's samples (waypoints as given), for plots and intersections.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// Arc length of sample `i`, metres (clamped to the last sample).
    pub fn arc_of_sample(&self, i: usize) -> f64 {
        self.arc[i.min(self.points.len() - 1)]
    }

    fn n_segments(&self) -> usize {
        self.segment_heading.len()
    }

    /// Arc wrapped into [0, length) for closed paths, clamped for open ones.
    fn normalise_arc(&self, arc_m: f64) -> f64 {
        let length = self.length_m();
        if !arc_m.is_finite() {
            return 0.0;
        }
        if self.closed {
            let a = arc_m.rem_euclid(length);
            if a >= length {
                0.0
            } else {
                a
            }
        } else {
            arc_m.clamp(0.0, length)
        }
    }

    /// The segment holding a normalised arc and the fraction along it.
    fn locate(&self, arc_m: f64) -> (usize, f64) {
        let a = self.normalise_arc(arc_m);
        let k = self
            .arc
            .partition_point(|&c| c <= a)
            .saturating_sub(1)
            .min(self.n_segments() - 1);
        let len = self.arc[k + 1] - self.arc[k];
        let t = if len > 0.0 {
            ((a - self.arc[k]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (k, t)
    }

    fn seg_end(&self, k: usize) -> Point {
        self.points[(k + 1) % self.points.len()]
    }

    fn heading_on(&self, k: usize, t: f64) -> f64 {
        if !self.smooth {
            return self.segment_heading[k];
        }
        let n = self.points.len();
        let h0 = self.vertex_heading[k];
        let h1 = self.vertex_heading[(k + 1) % n];
        wrap_pi(h0 + t * wrap_pi(h1 - h0))
    }

    fn curvature_on(&self, k: usize, t: f64) -> f64 {
        let n = self.points.len();
        let c0 = self.vertex_curvature[k];
        let c1 = self.vertex_curvature[(k + 1) % n];
        c0 + t * (c1 - c0)
    }

    /// The point at arc length `arc_m`: wraps for closed paths, clamps for open.
    pub fn point_at(&self, arc_m: f64) -> Point {
        let (k, t) = self.locate(arc_m);
        self.points[k] + t * (self.seg_end(k) - self.points[k])
    }

    /// Tangent heading ψt at `arc_m` (ENU, rad, in (−π, π]).
    pub fn heading_at(&self, arc_m: f64) -> f64 {
        let (k, t) = self.locate(arc_m);
        self.heading_on(k, t)
    }

    /// Signed curvature at `arc_m`, 1/m (positive = turning left).
    pub fn curvature_at(&self, arc_m: f64) -> f64 {
        let (k, t) = self.locate(arc_m);
        self.curvature_on(k, t)
    }

    /// Projection of `p` onto segment k restricted to the fractions
    /// [t_lo, t_hi]: (arc, point, distance², t).
    fn project(&self, k: usize, p: Point, t_lo: f64, t_hi: f64) -> (f64, Point, f64, f64) {
        let a = self.points[k];
        let d = self.seg_end(k) - a;
        let len2 = d.norm_squared();
        let t = if len2 > 0.0 {
            ((p - a).dot(&d) / len2).clamp(t_lo, t_hi)
        } else {
            t_lo
        };
        let q = a + t * d;
        let arc = self.arc[k] + t * (self.arc[k + 1] - self.arc[k]);
        (arc, q, (p - q).norm_squared(), t)
    }

    /// The fractions of segment k whose arc lies within ±w of `around`
    /// (on a closed path, of the copy of `around` nearest the segment).
    fn window_fractions(&self, k: usize, around: f64, w: f64) -> Option<(f64, f64)> {
        let (a0, a1) = (self.arc[k], self.arc[k + 1]);
        let len = a1 - a0;
        let mut centre = around;
        if self.closed {
            let l = self.length_m();
            centre -= ((around - 0.5 * (a0 + a1)) / l).round() * l;
        }
        let (lo, hi) = ((centre - w).max(a0), (centre + w).min(a1));
        if len <= 0.0 || lo > hi {
            return None;
        }
        Some(((lo - a0) / len, (hi - a0) / len))
    }

    /// The closest point over `segments`, each limited to the arc window
    /// (around, half width) when one is given.
    fn closest_over(
        &self,
        p: Point,
        segments: impl Iterator<Item = usize>,
        window: Option<(f64, f64)>,
    ) -> Closest {
        let mut best: Option<(usize, f64, Point, f64, f64)> = None;
        for k in segments {
            let (t_lo, t_hi) = match window {
                Some((around, w)) => match self.window_fractions(k, around, w) {
                    Some(range) => range,
                    None => continue,
                },
                None => (0.0, 1.0),
            };
            let (arc, q, d2, t) = self.project(k, p, t_lo, t_hi);
            // Past a corner (outside it) both segments clamp to the shared
            // vertex at the same distance: take the next segment, whose
            // heading leads on along the path; the previous one's would drive
            // the robot straight on off the corner, then back, for ever.
            let next_at_vertex = |b: &(usize, f64, Point, f64, f64)| {
                d2 == b.3 && b.4 >= 1.0 && t <= 0.0 && k == (b.0 + 1) % self.n_segments()
            };
            if best.as_ref().is_none_or(|b| d2 < b.3 || next_at_vertex(b)) {
                best = Some((k, arc, q, d2, t));
            }
        }
        let Some((k, arc, q, d2, t)) = best else {
            // An empty window (only with a window past an open path's end,
            // which callers clamp away): search everything instead.
            return self.closest_over(p, 0..self.n_segments(), None);
        };
        let arc_m = if self.closed && arc >= self.length_m() {
            0.0
        } else {
            arc
        };
        Closest {
            arc_m,
            point: q,
            distance_m: d2.sqrt(),
            heading_rad: self.heading_on(k, t),
            curvature_1pm: self.curvature_on(k, t),
            at_end: !self.closed && arc_m >= self.length_m() - SAME_POINT_M,
        }
    }

    /// The closest point over the whole path (exact projection on the segments).
    pub fn closest_global(&self, p: Point) -> Closest {
        self.closest_over(p, 0..self.n_segments(), None)
    }

    /// The closest point among the arcs within `half_window_m` of
    /// `around_arc_m` (wrapping on closed paths).
    pub fn closest_in_window(&self, p: Point, around_arc_m: f64, half_window_m: f64) -> Closest {
        let length = self.length_m();
        let w = if half_window_m.is_finite() {
            half_window_m.abs()
        } else {
            length
        };
        let n = self.n_segments();
        if self.closed {
            if 2.0 * w >= length {
                return self.closest_global(p);
            }
            let lo = self.normalise_arc(around_arc_m - w);
            let hi = self.normalise_arc(around_arc_m + w);
            let (k_lo, _) = self.locate(lo);
            let (k_hi, _) = self.locate(hi);
            if k_lo == k_hi && lo > hi {
                // The window wraps all the way round inside one long segment.
                return self.closest_global(p);
            }
            let count = (k_hi + n - k_lo) % n + 1;
            self.closest_over(
                p,
                (0..count).map(|i| (k_lo + i) % n),
                Some((around_arc_m, w)),
            )
        } else {
            let around = self.normalise_arc(around_arc_m);
            let (k_lo, _) = self.locate(around - w);
            let (k_hi, _) = self.locate(around + w);
            self.closest_over(p, k_lo..=k_hi, Some((around, w)))
        }
    }
}

/// Where a path crosses a circle (see [`Path::circle_crossings`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleCrossing {
    /// Arc length from the search start to the crossing, metres (≥ 0).
    pub ahead_m: f64,
    /// Arc of the crossing on the path, in [0, length].
    pub arc_m: f64,
    pub point: Point,
    /// The path enters the circle here (otherwise it leaves it).
    pub inward: bool,
}

impl Path {
    /// The crossings of the circle (`centre`, `radius_m`) met when walking the
    /// path forward from `from_arc_m` for at most `max_ahead_m` (a closed path
    /// at most one lap), in the order met. Tangent touches are not crossings.
    pub fn circle_crossings(
        &self,
        centre: Point,
        radius_m: f64,
        from_arc_m: f64,
        max_ahead_m: f64,
    ) -> Vec<CircleCrossing> {
        if !(radius_m > 0.0 && radius_m.is_finite() && centre.x.is_finite() && centre.y.is_finite())
        {
            return Vec::new();
        }
        self.quadric_crossings(from_arc_m, max_ahead_m, |a, d| {
            let qa = d.norm_squared();
            let m = a - centre;
            (qa, 2.0 * d.dot(&m), m.norm_squared() - radius_m * radius_m)
        })
    }

    /// The crossings of the ellipse `e`, as [`Path::circle_crossings`]: in the
    /// ellipse's frame scaled by 1/a and 1/b the ellipse is the unit circle
    /// and each segment stays a segment with the same parameter, so each
    /// crossing is a root of the same quadratic.
    pub fn ellipse_crossings(
        &self,
        e: &crate::core::ellipse::Ellipse,
        from_arc_m: f64,
        max_ahead_m: f64,
    ) -> Vec<CircleCrossing> {
        let (s, c) = e.heading_rad.sin_cos();
        let (a_m, b_m) = (e.semi_major_m, e.semi_minor_m);
        let to_unit = |v: Point| Point::new((c * v.x + s * v.y) / a_m, (-s * v.x + c * v.y) / b_m);
        self.quadric_crossings(from_arc_m, max_ahead_m, |a, d| {
            let m = to_unit(a - e.centre_m);
            let du = to_unit(d);
            (du.norm_squared(), 2.0 * du.dot(&m), m.norm_squared() - 1.0)
        })
    }

    /// Crossings of a conic whose inside is q(t) = qa t² + qb t + qc < 0 along
    /// each segment a + t·d (`coefficients(a, d)`), walked as in
    /// [`Path::circle_crossings`].
    fn quadric_crossings(
        &self,
        from_arc_m: f64,
        max_ahead_m: f64,
        coefficients: impl Fn(Point, Point) -> (f64, f64, f64),
    ) -> Vec<CircleCrossing> {
        let mut out = Vec::new();
        let length = self.length_m();
        let limit = if self.closed {
            max_ahead_m.min(length)
        } else {
            max_ahead_m
        };
        let n = self.n_segments();
        let (k0, t0) = self.locate(from_arc_m);
        let mut base = -t0 * (self.arc[k0 + 1] - self.arc[k0]);
        let visits = if self.closed { n + 1 } else { n - k0 };
        for i in 0..visits {
            if base > limit {
                break;
            }
            let k = (k0 + i) % n;
            let a = self.points[k];
            let d = self.seg_end(k) - a;
            let len = self.arc[k + 1] - self.arc[k];
            let (qa, qb, qc) = coefficients(a, d);
            let disc = qb * qb - 4.0 * qa * qc;
            if qa > 0.0 && disc > 0.0 {
                let sq = disc.sqrt();
                // The smaller root enters the circle, the larger leaves it.
                for (t, inward) in [
                    ((-qb - sq) / (2.0 * qa), true),
                    ((-qb + sq) / (2.0 * qa), false),
                ] {
                    // [0, 1) so a crossing on a vertex counts once; the very
                    // end of an open path is included.
                    let last_open = !self.closed && k == n - 1;
                    if !(t >= 0.0 && (t < 1.0 || (last_open && t <= 1.0))) {
                        continue;
                    }
                    let ahead = base + t * len;
                    let in_range =
                        ahead >= 0.0 && ahead <= limit && !(self.closed && ahead >= length);
                    if in_range {
                        out.push(CircleCrossing {
                            ahead_m: ahead,
                            arc_m: self.arc[k] + t * len,
                            point: a + t * d,
                            inward,
                        });
                    }
                }
            }
            base += len;
        }
        out
    }
}

fn check_range(s_start: f64, s_end: f64) -> Result<(), PathError> {
    if s_start.is_finite() && s_end.is_finite() && s_end > s_start {
        Ok(())
    } else {
        Err(PathError::BadRange { s_start, s_end })
    }
}

/// Samples evenly in s; a closed path leaves out s_end (it is s_start again).
fn sample(
    eval: &dyn Fn(f64) -> Result<Point, PathError>,
    s_start: f64,
    s_end: f64,
    samples: usize,
    closed: bool,
) -> Result<Vec<Point>, PathError> {
    let divisions = if closed { samples } else { samples - 1 };
    let ds = (s_end - s_start) / divisions as f64;
    (0..samples)
        .map(|i| {
            let s = if !closed && i == samples - 1 {
                s_end
            } else {
                s_start + i as f64 * ds
            };
            let p = eval(s)?;
            if p.x.is_finite() && p.y.is_finite() {
                Ok(p)
            } else {
                Err(PathError::NotFinite {
                    what: format!("point at s = {s}"),
                })
            }
        })
        .collect()
}

/// (longest step, total length) of a sampled curve.
/// The longest sampled step and the length. The closing chord of a closed
/// path counts in the length but not in the longest step: more samples do
/// not shorten it (a curve whose ends do not meet would otherwise be
/// sampled ever finer, to a million points and a controller step of 70 ms).
fn step_stats(points: &[Point], closed: bool) -> (f64, f64) {
    let mut max_step: f64 = 0.0;
    let mut length = 0.0;
    let n = points.len();
    for k in 0..n.saturating_sub(1) {
        let d = (points[k + 1] - points[k]).norm();
        max_step = max_step.max(d);
        length += d;
    }
    if closed && n > 1 {
        length += (points[0] - points[n - 1]).norm();
    }
    (max_step, length)
}

/// Follows the robot along one path: windowed closest-point search around the
/// previous one, so the self-crossing of a figure eight never makes it jump
/// branches; counts progress (unwrapped arc length, laps) for phases that run
/// "for a distance" or "for N laps".
#[derive(Debug, Clone, PartialEq)]
pub struct PathTracker {
    half_window_m: f64,
    /// Arc of the previous closest point; `None` until the first update.
    last_arc_m: Option<f64>,
    progress_m: f64,
    /// Length of the path last tracked, for `laps`.
    length_m: f64,
    closed: bool,
}

impl Default for PathTracker {
    fn default() -> Self {
        PathTracker::new(DEFAULT_HALF_WINDOW_M)
    }
}

impl PathTracker {
    /// A tracker searching ±`half_window_m` around its previous closest point
    /// (a non-positive or non-finite window falls back to [`DEFAULT_HALF_WINDOW_M`]).
    pub fn new(half_window_m: f64) -> Self {
        let half_window_m = if half_window_m.is_finite() && half_window_m > 0.0 {
            half_window_m
        } else {
            DEFAULT_HALF_WINDOW_M
        };
        PathTracker {
            half_window_m,
            last_arc_m: None,
            progress_m: 0.0,
            length_m: 0.0,
            closed: false,
        }
    }

    /// The closest point for the robot at `p`. First call: global search;
    /// then the window around the previous closest point.
    pub fn update(&mut self, path: &Path, p: Point) -> Closest {
        self.length_m = path.length_m();
        self.closed = path.is_closed();
        let Some(last) = self.last_arc_m else {
            let c = path.closest_global(p);
            self.last_arc_m = Some(c.arc_m);
            return c;
        };
        let c = path.closest_in_window(p, last, self.half_window_m);
        // Re-acquisition rule: the window keeps the branch we are on even when
        // another branch is nearer (at a crossing both are equally near, and
        // just after it the wrong one can be a few cm nearer for a robot off
        // to that side). Only when the robot is off the path by much more
        // than it could be from noise or a corner cut — the windowed distance
        // exceeds the global one by more than the half window — has it left
        // this stretch (pushed, or teleported by a reset of its estimate), and
        // the tracker jumps to the global closest point. The jump is not
        // counted as progress: the robot did not travel along the path.
        // Global distance ≥ 0, so the (costly) global search is only needed
        // when the windowed distance itself exceeds the half window.
        if c.distance_m > self.half_window_m {
            let g = path.closest_global(p);
            if c.distance_m - g.distance_m > self.half_window_m {
                self.last_arc_m = Some(g.arc_m);
                return g;
            }
        }
        self.progress_m += self.arc_delta(last, c.arc_m);
        self.last_arc_m = Some(c.arc_m);
        c
    }

    /// Signed arc travelled from `from` to `to`, the short way round a closed path.
    fn arc_delta(&self, from_m: f64, to_m: f64) -> f64 {
        let d = to_m - from_m;
        if self.closed && self.length_m > 0.0 {
            let l = self.length_m;
            let w = (d + 0.5 * l).rem_euclid(l) - 0.5 * l;
            if w.is_finite() {
                w
            } else {
                0.0
            }
        } else {
            d
        }
    }

    /// The next update searches globally (used when switching paths). Progress is kept.
    pub fn reset(&mut self) {
        self.last_arc_m = None;
    }

    /// Re-seeds the window at `arc_m` on `path` (the rejoin point after an
    /// avoidance arc), so the next update searches around it rather than
    /// around the point where the robot left the path. The arc skipped
    /// between the two counts as progress (short way round), so a lap with a
    /// detour is still a lap.
    pub fn seed_at(&mut self, path: &Path, arc_m: f64) {
        self.length_m = path.length_m();
        self.closed = path.is_closed();
        let arc_m = path.normalise_arc(arc_m);
        if let Some(last) = self.last_arc_m {
            self.progress_m += self.arc_delta(last, arc_m);
        }
        self.last_arc_m = Some(arc_m);
    }

    /// Arc of the last closest point, if any.
    pub fn arc_m(&self) -> Option<f64> {
        self.last_arc_m
    }

    /// Signed arc length travelled since the first update, unwrapped across
    /// the closing point of a closed path.
    pub fn progress_m(&self) -> f64 {
        self.progress_m
    }

    /// Progress in path lengths: laps of a closed path (for an open path, the
    /// fraction of it travelled). Zero before the first update.
    pub fn laps(&self) -> f64 {
        if self.length_m > 0.0 {
            self.progress_m / self.length_m
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn figure_eight() -> Path {
        // Thesis (4.1).
        Path::from_spec(&PathSpec::Parametric {
            x: "0.8*sin(2*pi*s/100)".into(),
            y: "1.2*sin(pi*s/100)".into(),
            s_start: 0.0,
            s_end: 200.0,
            closed: true,
        })
        .unwrap()
    }

    fn eight_at(s: f64) -> Point {
        Point::new(
            0.8 * (2.0 * PI * s / 100.0).sin(),
            1.2 * (PI * s / 100.0).sin(),
        )
    }

    fn eight_tangent(s: f64) -> Point {
        Point::new(
            0.8 * 2.0 * PI / 100.0 * (2.0 * PI * s / 100.0).cos(),
            1.2 * PI / 100.0 * (PI * s / 100.0).cos(),
        )
    }

    fn circle(r: f64) -> Path {
        Path::from_spec(&PathSpec::Parametric {
            x: format!("{r}*cos(s)"),
            y: format!("{r}*sin(s)"),
            s_start: 0.0,
            s_end: 2.0 * PI,
            closed: true,
        })
        .unwrap()
    }

    fn line() -> Path {
        Path::from_spec(&PathSpec::Waypoints {
            points: vec![[0.0, 0.0], [10.0, 0.0]],
            closed: false,
        })
        .unwrap()
    }

    /// Found by the mission_flight fuzz target: `closed = true` on a curve
    /// whose ends are 7.5 cm apart (s over [0, 2] of a lemniscate) was
    /// sampled to about a million points, because refining never shortens
    /// the closing chord; each control step then took 70 ms.
    #[test]
    fn a_closed_curve_whose_ends_do_not_meet_is_sampled_as_finely_as_its_steps_need() {
        let p = Path::from_spec(&PathSpec::Parametric {
            x: "0.8*sin(1e-300*pi*s/100)".into(),
            y: "1.2*sin(pi*s/100)".into(),
            s_start: 0.0,
            s_end: 2.0,
            closed: true,
        })
        .expect("a path");
        assert!(
            p.points().len() <= 4 * COARSE_SAMPLES,
            "{} points",
            p.points().len()
        );
        assert!((p.length_m() - 2.0 * 1.2 * (0.02 * std::f64::consts::PI).sin()).abs() < 1e-3);
    }

    #[test]
    fn past_a_polyline_corner_the_closest_point_takes_the_next_segment() {
        // GIVEN an L (east, then north) and a robot just past the corner,
        // outside it, where both segments' closest point is the vertex,
        let l = Path::from_points(
            vec![
                Point::new(0.0, 0.0),
                Point::new(6.0, 0.0),
                Point::new(6.0, 6.0),
            ],
            false,
        )
        .unwrap();
        for p in [Point::new(6.1, 0.0), Point::new(6.1, -0.05)] {
            // THEN the tangent is the north-going segment's (the robot turns
            // onto it), both from a global and a windowed search.
            for c in [l.closest_global(p), l.closest_in_window(p, 6.0, 0.5)] {
                assert_eq!(c.point, Point::new(6.0, 0.0));
                assert!((c.heading_rad - PI / 2.0).abs() < 1e-12, "{c:?}");
                assert!((c.arc_m - 6.0).abs() < 1e-12);
            }
        }
        // Before the corner, the east-going segment as before.
        let c = l.closest_global(Point::new(5.9, -0.05));
        assert_eq!(c.heading_rad, 0.0);
    }

    #[test]
    fn closest_point_on_a_straight_line_is_the_projection() {
        let l = line();
        let c = l.closest_global(Point::new(3.3, 2.0));
        assert!((c.arc_m - 3.3).abs() < 1e-12);
        assert!((c.distance_m - 2.0).abs() < 1e-12);
        assert_eq!(c.heading_rad, 0.0);
        assert_eq!(c.curvature_1pm, 0.0);
        assert!(!c.at_end);
        let end = l.closest_global(Point::new(12.0, -1.0));
        assert!(end.at_end);
        assert!((end.arc_m - 10.0).abs() < 1e-12);
        assert!((end.distance_m - 5.0_f64.sqrt()).abs() < 1e-12);
        let before = l.closest_global(Point::new(-1.0, 0.0));
        assert_eq!(before.arc_m, 0.0);
        assert!(!before.at_end);
        assert_eq!(l.point_at(4.0), Point::new(4.0, 0.0));
        assert_eq!(l.point_at(20.0), Point::new(10.0, 0.0));
        assert_eq!(l.point_at(-3.0), Point::new(0.0, 0.0));
    }

    #[test]
    fn circle_length_closest_point_heading_and_curvature() {
        let r = 2.0;
        let c = circle(r);
        assert!(((c.length_m() - 2.0 * PI * r) / (2.0 * PI * r)).abs() < 1e-4);
        let spacing = c
            .points()
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .fold(0.0, f64::max);
        assert!(spacing <= MAX_SAMPLE_SPACING_M, "spacing {spacing}");
        for angle in [0.3_f64, 1.7, -2.5, 3.1] {
            let p = Point::new(angle.cos() * 3.0, angle.sin() * 3.0);
            let cl = c.closest_global(p);
            assert!((cl.distance_m - 1.0).abs() < 1e-3, "{cl:?}");
            assert!((cl.point - Point::new(angle.cos(), angle.sin()) * r).norm() < 1e-3);
            // The projection of a radial point onto a chord sits up to half a
            // sample step (here 2.5 mm / 2 m) away from the radial direction.
            assert!(wrap_pi(cl.heading_rad - (angle + PI / 2.0)).abs() < 2e-3);
            let at = cl.point.y.atan2(cl.point.x);
            assert!(
                wrap_pi(cl.heading_rad - (at + PI / 2.0)).abs() < 1e-5,
                "{angle} {cl:?}"
            );
            assert!((cl.curvature_1pm - 1.0 / r).abs() < 1e-3);
            // Inside the circle too.
            let inner = c.closest_global(p / 3.0);
            assert!((inner.distance_m - 1.0).abs() < 1e-3);
        }
        assert!((c.curvature_at(1.0) - 0.5).abs() < 1e-3);
        // Clockwise circle: negative curvature.
        let cw =
            Path::from_fn(|s| Point::new(s.cos(), -s.sin()), 0.0, 2.0 * PI, 1000, true).unwrap();
        assert!((cw.curvature_at(2.0) + 1.0).abs() < 1e-3);
    }

    #[test]
    fn figure_eight_heading_at_known_points() {
        let e = figure_eight();
        for s in [0.0, 12.5, 25.0, 50.0, 75.0, 140.0] {
            let t = eight_tangent(s);
            let want = t.y.atan2(t.x);
            // Away from the crossing the global closest point is unambiguous.
            let arc = if s == 0.0 {
                0.0
            } else {
                e.closest_global(eight_at(s)).arc_m
            };
            let got = e.heading_at(arc);
            assert!(wrap_pi(got - want).abs() < 1e-4, "s {s}: {got} vs {want}");
        }
        assert!((e.heading_at(0.0) - (1.2_f64).atan2(1.6)).abs() < 1e-4);
        // Heading is continuous across sample boundaries on the smooth curve.
        for i in [1, 17, 300, 501] {
            let a = e.arc_of_sample(i);
            let jump = wrap_pi(e.heading_at(a + 1e-7) - e.heading_at(a - 1e-7));
            assert!(jump.abs() < 1e-5, "jump {jump} at sample {i}");
        }
    }

    #[test]
    fn tracker_never_jumps_branch_at_the_figure_eight_crossing() {
        let e = figure_eight();
        let mut tracker = PathTracker::new(DEFAULT_HALF_WINDOW_M);
        // GIVEN a robot on branch 1 (s near 0, through the origin) 2 cm to
        // the left of the path, starting at s = -8 (= 192).
        let offset_m = 0.02;
        let mut s = -8.0;
        let mut last_arc: Option<f64> = None;
        let length = e.length_m();
        // WHEN it walks through the crossing at the origin in 1 cm steps,
        while s < 8.0 {
            let t = eight_tangent(s);
            let normal = Point::new(-t.y, t.x) / t.norm();
            let c = tracker.update(&e, eight_at(s) + normal * offset_m);
            // THEN the arc advances by about the step every time, never
            // jumping to the other branch (arc ≈ length / 2).
            if let Some(prev) = last_arc {
                let d = (c.arc_m - prev + 0.5 * length).rem_euclid(length) - 0.5 * length;
                assert!((0.007..0.013).contains(&d), "arc step {d} at s {s}");
            }
            assert!((c.distance_m - offset_m).abs() < 2e-3, "{c:?}");
            last_arc = Some(c.arc_m);
            s += 0.01 / t.norm();
        }
        // 16 units of s at ≈ 6.3 cm per unit.
        assert!(
            (tracker.progress_m() - 1.0).abs() < 0.05,
            "{}",
            tracker.progress_m()
        );
    }

    #[test]
    fn laps_count_across_the_closing_point() {
        let c = circle(1.0);
        let mut t = PathTracker::default();
        let steps = 2.5 * 2.0 * PI / 0.05;
        for i in 0..=(steps as usize) {
            let a = -0.5 + i as f64 * 0.05;
            t.update(&c, Point::new(a.cos(), a.sin()) * 1.1);
        }
        assert!((t.laps() - 2.5).abs() < 0.01, "laps {}", t.laps());
        // Walking back reduces progress.
        for i in 0..40 {
            let a = -0.5 + 2.5 * 2.0 * PI - i as f64 * 0.05;
            t.update(&c, Point::new(a.cos(), a.sin()));
        }
        assert!((t.progress_m() - (2.5 * 2.0 * PI - 39.0 * 0.05)).abs() < 0.1);
    }

    #[test]
    fn tracker_reports_the_end_of_an_open_path_and_reacquires_when_far() {
        let l = line();
        let mut t = PathTracker::default();
        let mut last = t.update(&l, Point::new(0.0, 0.1));
        let mut x = 0.0;
        while x < 10.5 {
            x += 0.05;
            last = t.update(&l, Point::new(x, 0.1));
        }
        assert!(last.at_end);
        assert!((t.progress_m() - 10.0).abs() < 1e-9, "{}", t.progress_m());
        assert!((t.laps() - 1.0).abs() < 1e-9);
        // Far off the window: re-acquired globally, not counted as progress.
        let c = t.update(&l, Point::new(2.0, 0.3));
        assert!((c.arc_m - 2.0).abs() < 1e-9);
        assert!((t.progress_m() - 10.0).abs() < 1e-9);
        // Slightly off the window but close to the path: stays windowed.
        let mut t2 = PathTracker::new(0.5);
        t2.update(&l, Point::new(5.0, 0.0));
        let c2 = t2.update(&l, Point::new(5.8, 0.0));
        assert!((c2.arc_m - 5.5).abs() < 1e-9);
        t2.reset();
        let c3 = t2.update(&l, Point::new(5.8, 0.0));
        assert!((c3.arc_m - 5.8).abs() < 1e-9);
        t2.seed_at(&l, 8.0);
        assert!((t2.progress_m() - (0.5 + 2.2)).abs() < 1e-9);
        let c4 = t2.update(&l, Point::new(8.1, 0.0));
        assert!((c4.arc_m - 8.1).abs() < 1e-9);
    }

    #[test]
    fn bad_specs_are_refused_with_the_reason() {
        let param = |x: &str, y: &str, s0: f64, s1: f64| PathSpec::Parametric {
            x: x.into(),
            y: y.into(),
            s_start: s0,
            s_end: s1,
            closed: false,
        };
        let err = Path::from_spec(&param("sin(", "s", 0.0, 1.0)).unwrap_err();
        assert!(matches!(err, PathError::Expr { axis: "x", .. }), "{err}");
        let err = Path::from_spec(&param("s", "t*2", 0.0, 1.0)).unwrap_err();
        assert!(matches!(err, PathError::Expr { axis: "y", .. }), "{err}");
        assert!(err.to_string().contains("`y`"));
        for (a, b) in [(1.0, 1.0), (2.0, 1.0), (0.0, f64::NAN)] {
            let err = Path::from_spec(&param("s", "s", a, b)).unwrap_err();
            assert!(matches!(err, PathError::BadRange { .. }), "{err}");
        }
        let err = Path::from_spec(&param("sqrt(s-0.5)", "s", 0.0, 1.0)).unwrap_err();
        assert!(
            matches!(err, PathError::Expr { .. } | PathError::NotFinite { .. }),
            "{err}"
        );
        let err = Path::from_spec(&param("1", "2", 0.0, 1.0)).unwrap_err();
        assert!(matches!(err, PathError::Degenerate { .. }), "{err}");
        let wp = |points: Vec<[f64; 2]>, closed| PathSpec::Waypoints { points, closed };
        for pts in [vec![], vec![[1.0, 2.0]]] {
            let err = Path::from_spec(&wp(pts, false)).unwrap_err();
            assert!(matches!(err, PathError::TooShort { .. }), "{err}");
        }
        let err =
            Path::from_spec(&wp(vec![[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]], false)).unwrap_err();
        assert!(matches!(err, PathError::Degenerate { .. }), "{err}");
        let err = Path::from_spec(&wp(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]], true)).unwrap_err();
        assert!(matches!(err, PathError::Degenerate { .. }), "{err}");
        let err = Path::from_spec(&wp(vec![[0.0, 0.0], [f64::INFINITY, 0.0]], false)).unwrap_err();
        assert!(matches!(err, PathError::NotFinite { .. }), "{err}");
        assert!(matches!(
            Path::from_fn(|s| Point::new(s, 0.0), 0.0, 1.0, 1, false),
            Err(PathError::TooFewSamples { .. })
        ));
    }

    #[test]
    fn lemniscate_and_closed_waypoints_close_on_themselves() {
        // Thesis (4.10).
        let lem = Path::from_spec(&PathSpec::Parametric {
            x: "-2*sin(pi*s/180)".into(),
            y: "1.2*sin(2*pi*s/180)".into(),
            s_start: 0.0,
            s_end: 360.0,
            closed: true,
        })
        .unwrap();
        assert!(lem.is_closed());
        assert_eq!(lem.start(), lem.end());
        assert!((lem.point_at(lem.length_m() + 0.25) - lem.point_at(0.25)).norm() < 1e-9);
        let square = Path::from_points(
            vec![
                Point::new(0.0, 0.0),
                Point::new(1.0, 0.0),
                Point::new(1.0, 1.0),
                Point::new(0.0, 1.0),
            ],
            true,
        )
        .unwrap();
        assert!((square.length_m() - 4.0).abs() < 1e-12);
        assert!((square.heading_at(3.5) + PI / 2.0).abs() < 1e-12);
        let c = square.closest_in_window(Point::new(-0.1, 0.2), 0.1, 0.5);
        assert!((c.arc_m - 3.8).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn circle_crossings_of_a_line_and_a_closed_path() {
        let l = line();
        let c = l.circle_crossings(Point::new(5.0, 0.6), 1.0, 0.0, 100.0);
        assert_eq!(c.len(), 2);
        assert!(c[0].inward && !c[1].inward);
        assert!((c[0].arc_m - 4.2).abs() < 1e-9 && (c[1].arc_m - 5.8).abs() < 1e-9);
        // Only ahead of the search start, and within the look-ahead.
        let c = l.circle_crossings(Point::new(5.0, 0.6), 1.0, 5.0, 100.0);
        assert_eq!(c.len(), 1);
        assert!(!c[0].inward && (c[0].ahead_m - 0.8).abs() < 1e-9);
        assert!(l
            .circle_crossings(Point::new(5.0, 0.6), 1.0, 0.0, 4.0)
            .is_empty());
        // Tangent or missing circles give nothing.
        assert!(l
            .circle_crossings(Point::new(5.0, 1.0), 1.0, 0.0, 100.0)
            .is_empty());
        assert!(l
            .circle_crossings(Point::new(5.0, 3.0), 1.0, 0.0, 100.0)
            .is_empty());
        // A closed square, searched from near its end, wraps past the start.
        let square = Path::from_points(
            vec![
                Point::new(0.0, 0.0),
                Point::new(2.0, 0.0),
                Point::new(2.0, 2.0),
                Point::new(0.0, 2.0),
            ],
            true,
        )
        .unwrap();
        let c = square.circle_crossings(Point::new(0.0, 0.0), 0.5, 7.0, 10.0);
        assert_eq!(c.len(), 2, "{c:?}");
        assert!(c[0].inward && (c[0].arc_m - 7.5).abs() < 1e-9);
        assert!(!c[1].inward && (c[1].arc_m - 0.5).abs() < 1e-9);
        assert!((c[1].ahead_m - 1.5).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn closest_global_is_no_farther_than_any_sample(
            pts in proptest::collection::vec((-10.0..10.0f64, -10.0..10.0f64), 2..8),
            closed in any::<bool>(),
            px in -12.0..12.0f64,
            py in -12.0..12.0f64,
        ) {
            let points: Vec<Point> = pts.iter().map(|&(x, y)| Point::new(x, y)).collect();
            if let Ok(path) = Path::from_points(points, closed) {
                let p = Point::new(px, py);
                let c = path.closest_global(p);
                for q in path.points() {
                    prop_assert!(c.distance_m <= (p - q).norm() + 1e-9);
                }
                prop_assert!((path.point_at(c.arc_m) - c.point).norm() < 1e-6);
                let w = path.closest_in_window(p, c.arc_m, 2.0 * path.length_m());
                prop_assert!((w.distance_m - c.distance_m).abs() < 1e-9);
            }
        }
    }
}
