//! `[path]`: a parametric path (`x`, `y` in `s`) or waypoints, sampled
//! once and kept within the mission's extent.
//!
//! In: the raw table. Out: the [`PathSpec`] as written and the sampled [`Path`].

use super::*;
use crate::core::path::PathError;

impl Ctx<'_> {
    pub(super) fn path(&self, raw: &Option<S<RawPath>>) -> Result<(PathSpec, Path)> {
        let Some(table) = raw else {
            return Err(self.invalid(
                "path",
                1,
                "missing: add a [path] table with x, y and s = [start, end] (parametric) or waypoints = [[x, y], ...]",
            ));
        };
        let table_line = self.line(table);
        let p = table.get_ref();
        let closed = self.flag(&p.closed, false);
        let parametric = p.x.is_some() || p.y.is_some() || p.s.is_some();
        let spec = match (&p.waypoints, parametric) {
            (Some(w), true) => {
                return Err(self.invalid(
                    "path.waypoints",
                    self.line(w),
                    "a path is either parametric (x, y, s) or waypoints: remove one of them",
                ))
            }
            (Some(w), false) => {
                let mut points = Vec::with_capacity(w.get_ref().len());
                for (i, wp) in w.get_ref().iter().enumerate() {
                    let key = format!("path.waypoints[{i}]");
                    match wp.get_ref().as_slice() {
                        [x, y] if x.is_finite() && y.is_finite() => {
                            self.within(&key, self.line(wp), *x)?;
                            self.within(&key, self.line(wp), *y)?;
                            points.push([*x, *y])
                        }
                        other => {
                            return Err(self.invalid(
                                key,
                                self.line(wp),
                                format!("{} is not a point: write [x_m, y_m] with two finite numbers", fmt_list(other)),
                            ))
                        }
                    }
                }
                if points.len() < 2 {
                    return Err(self.invalid(
                        "path.waypoints",
                        self.line(w),
                        format!("has {} point(s): a path needs at least 2 waypoints", points.len()),
                    ));
                }
                PathSpec::Waypoints { points, closed }
            }
            (None, false) => {
                return Err(self.invalid(
                    "path",
                    table_line,
                    "is empty: give x, y and s = [start, end] (parametric) or waypoints = [[x, y], ...]",
                ))
            }
            (None, true) => {
                let expr = |field: &str, v: &Option<S<String>>| -> Result<String> {
                    let key = format!("path.{field}");
                    let v = v.as_ref().ok_or_else(|| {
                        self.invalid(&key, table_line, format!("missing: add `{field} = \"<expression in s>\"`"))
                    })?;
                    Expr::parse(v.get_ref(), &["s"])
                        .map_err(|e| self.invalid(&key, self.line(v), format!("{e}; {field} may use s and pi")))?;
                    Ok(v.get_ref().clone())
                };
                let x = expr("x", &p.x)?;
                let y = expr("y", &p.y)?;
                let s = p.s.as_ref().ok_or_else(|| {
                    self.invalid("path.s", table_line, "missing: add `s = [s_start, s_end]`")
                })?;
                let (s_start, s_end) = match s.get_ref().as_slice() {
                    [a, b] if a.is_finite() && b.is_finite() && b > a => {
                        self.within("path.s", self.line(s), *a)?;
                        self.within("path.s", self.line(s), *b)?;
                        (*a, *b)
                    }
                    other => {
                        return Err(self.invalid(
                            "path.s",
                            self.line(s),
                            format!("{} is not a range: write [s_start, s_end] with s_end > s_start", fmt_list(other)),
                        ))
                    }
                };
                PathSpec::Parametric { x, y, s_start, s_end, closed }
            }
        };
        let key_line = |field: &str| -> (String, usize) {
            let line = match field {
                "x" => p.x.as_ref().map(|v| self.line(v)),
                "y" => p.y.as_ref().map(|v| self.line(v)),
                "s" => p.s.as_ref().map(|v| self.line(v)),
                _ => p.waypoints.as_ref().map(|v| self.line(v)),
            };
            (format!("path.{field}"), line.unwrap_or(table_line))
        };
        let path = Path::from_spec(&spec).map_err(|e| {
            let (key, line) = match &e {
                PathError::Expr { axis, .. } => key_line(axis),
                PathError::BadRange { .. } => key_line("s"),
                PathError::TooShort { .. } => key_line("waypoints"),
                _ if p.waypoints.is_some() => key_line("waypoints"),
                _ => ("path".to_string(), table_line),
            };
            self.invalid(key, line, e.to_string())
        })?;
        if path.length_m().is_nan() || path.length_m() <= 0.0 {
            return Err(self.invalid("path", table_line, "has zero length: move its points apart"));
        }
        if let Some(far) = path
            .points()
            .iter()
            .find(|p| !(p.x.abs() <= MAX_EXTENT_M && p.y.abs() <= MAX_EXTENT_M))
        {
            return Err(self.invalid(
                "path",
                table_line,
                format!(
                    "reaches ({:.0}, {:.0}) m, beyond ±{MAX_EXTENT_M} m of the origin: a formation mission is local to the UGV's EKF origin; scale the path down",
                    far.x, far.y
                ),
            ));
        }
        Ok((spec, path))
    }
}
