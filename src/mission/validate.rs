//! Stage two: raw file structs → a validated [`Mission`]. Each check names
//! the dotted key and the line of the value (or of its table when the key is
//! missing) and says what to change.

use super::error::LineIndex;
use super::limits::{limit_for, Limit, MAX_EXTENT_M};
use super::raw::*;
use super::*;
use crate::core::path::PathError;
use std::f64::consts::{FRAC_PI_2, PI};

type Result<T> = std::result::Result<T, MissionError>;

/// Samples of ψ1 over (−π, π] at which heading-dependent formation angles are
/// checked at load (every half degree).
const HEADING_CHECK_SAMPLES: usize = 720;
/// Tolerance on β = π/2 (expressions such as `pi/2` round).
const BETA_TOLERANCE_RAD: f64 = 1e-9;
/// Every formation keeps the UAV at least this far above the platform's top
/// (m): the landing formation is where the descent starts, not contact.
const MIN_FORMATION_CLEARANCE_M: f64 = 0.2;
/// Angles beyond two turns are refused (see `Ctx::angle_in_range`).
const MAX_ANGLE_RAD: f64 = 4.0 * PI;

pub(crate) fn mission_from_str(text: &str) -> Result<Mission> {
    let lines = LineIndex::new(text);
    let raw: RawMission = toml::from_str(text).map_err(|e| lines.toml_error(&e))?;
    let ctx = Ctx { lines: &lines };
    ctx.mission(raw, text)
}

/// Whether a number must be > 0, ≥ 0 or just finite.
#[derive(Clone, Copy)]
enum Rule {
    Positive,
    NonNegative,
    Finite,
}

struct Ctx<'a> {
    lines: &'a LineIndex<'a>,
}

fn join(prefix: &str, field: &str) -> String {
    if prefix.is_empty() {
        field.to_string()
    } else {
        format!("{prefix}.{field}")
    }
}

fn out_of_range(l: &Limit, x: f64) -> String {
    let unit = if l.unit == "-" {
        String::new()
    } else {
        format!(" {}", l.unit)
    };
    format!(
        "{}{unit} is outside the plausible range {}{unit}: {}",
        crate::mission::limits::number_text(x),
        l.range_text(),
        l.why
    )
}

fn fmt_list(items: &[f64]) -> String {
    let parts: Vec<String> = items
        .iter()
        .map(|v| crate::mission::limits::number_text(*v))
        .collect();
    format!("[{}]", parts.join(", "))
}

impl<'a> Ctx<'a> {
    fn line<T>(&self, v: &S<T>) -> usize {
        self.lines.line(v.span().start)
    }

    /// Line of an optional table, or 1 when the table is absent.
    fn table_line<T>(&self, v: &Option<S<T>>) -> usize {
        v.as_ref().map(|t| self.line(t)).unwrap_or(1)
    }

    fn invalid(
        &self,
        key: impl Into<String>,
        line: usize,
        message: impl Into<String>,
    ) -> MissionError {
        MissionError::Invalid {
            file: None,
            key: key.into(),
            line,
            message: message.into(),
        }
    }

    /// Text without control characters (escape sequences); `multiline`
    /// allows newlines and tabs.
    fn printable_text(&self, key: &str, line: usize, text: &str, multiline: bool) -> Result<()> {
        match text
            .chars()
            .find(|c| c.is_control() && !(multiline && (*c == '\n' || *c == '\t' || *c == '\r')))
        {
            Some(c) => Err(self.invalid(
                key,
                line,
                format!(
                    "contains the control character U+{:04X} (an escape sequence would reach the terminal): remove it",
                    c as u32
                ),
            )),
            None => Ok(()),
        }
    }

    /// `x` within the plausible range of `key` (when the key has one).
    fn within(&self, key: &str, line: usize, x: f64) -> Result<()> {
        match limit_for(key) {
            Some(l) if !l.contains(x) => Err(self.invalid(key, line, out_of_range(l, x))),
            _ => Ok(()),
        }
    }

    /// Every finite number of a pass-through table (and its sub-tables)
    /// within its plausible range, where limits.rs lists the key.
    fn table_numbers_within(&self, prefix: &str, table: &toml::Table, line: usize) -> Result<()> {
        for (key, value) in table {
            let key = join(prefix, key);
            match value {
                toml::Value::Table(t) => self.table_numbers_within(&key, t, line)?,
                toml::Value::Float(x) if x.is_finite() => self.within(&key, line, *x)?,
                toml::Value::Integer(i) => self.within(&key, line, *i as f64)?,
                _ => {}
            }
        }
        Ok(())
    }

    /// A number under `rule`; `default` when absent (`None`: required).
    #[allow(clippy::too_many_arguments)] // one key's whole description; private
    fn num(
        &self,
        prefix: &str,
        field: &str,
        value: &Option<S<f64>>,
        rule: Rule,
        default: Option<f64>,
        unit: &str,
        table_line: usize,
    ) -> Result<f64> {
        let key = join(prefix, field);
        let Some(v) = value else {
            return default.ok_or_else(|| {
                self.invalid(
                    &key,
                    table_line,
                    format!("missing: add `{field} = <{unit}>`"),
                )
            });
        };
        let x = *v.get_ref();
        let ok = x.is_finite()
            && match rule {
                Rule::Positive => x > 0.0,
                Rule::NonNegative => x >= 0.0,
                Rule::Finite => true,
            };
        if ok {
            self.within(&key, self.line(v), x)?;
            Ok(x)
        } else {
            let want = match rule {
                Rule::Positive => "a finite number greater than 0",
                Rule::NonNegative => "a finite number ≥ 0",
                Rule::Finite => "a finite number",
            };
            Err(self.invalid(
                key,
                self.line(v),
                format!("{x} is not valid: give {want} ({unit})"),
            ))
        }
    }

    fn flag(&self, value: &Option<S<bool>>, default: bool) -> bool {
        value.as_ref().map(|v| *v.get_ref()).unwrap_or(default)
    }

    /// One of `choices` (file spelling → value), or the default when absent.
    fn choice<T: Copy>(
        &self,
        key: &str,
        value: &Option<S<String>>,
        choices: &[(&str, T)],
        default: T,
    ) -> Result<T> {
        let Some(v) = value else { return Ok(default) };
        let text = v.get_ref().as_str();
        choices
            .iter()
            .find(|(name, _)| *name == text)
            .map(|(_, c)| *c)
            .ok_or_else(|| {
                let names: Vec<String> = choices.iter().map(|(n, _)| format!("\"{n}\"")).collect();
                self.invalid(
                    key,
                    self.line(v),
                    format!("'{text}' is not one of {}", names.join(", ")),
                )
            })
    }

    /// N positive gains written as one number for all or a list of N.
    fn gains<const N: usize>(
        &self,
        key: &str,
        value: &Option<S<RawGains>>,
        default: [f64; N],
    ) -> Result<[f64; N]> {
        let Some(v) = value else { return Ok(default) };
        let line = self.line(v);
        let out: [f64; N] = match v.get_ref() {
            RawGains::All(x) => [*x; N],
            RawGains::Each(list) => list.as_slice().try_into().map_err(|_| {
                self.invalid(
                    key,
                    line,
                    format!(
                        "has {} values, needs {N} (one per axis) or a single number for all",
                        list.len()
                    ),
                )
            })?,
        };
        if out.iter().all(|g| g.is_finite() && *g > 0.0) {
            for g in out {
                self.within(key, line, g)?;
            }
            Ok(out)
        } else {
            Err(self.invalid(
                key,
                line,
                format!(
                    "{} has a gain that is not a finite number > 0",
                    fmt_list(&out)
                ),
            ))
        }
    }

    /// K1..K8 of thesis (2.8): eight finite numbers > 0.
    fn model_k(&self, key: &str, k: &S<Vec<f64>>) -> Result<[f64; 8]> {
        let ks: [f64; 8] = k.get_ref().as_slice().try_into().map_err(|_| {
            self.invalid(
                key,
                self.line(k),
                format!(
                    "has {} values: give the 8 model parameters K1..K8 of thesis (2.8)",
                    k.get_ref().len()
                ),
            )
        })?;
        if !ks.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(self.invalid(
                key,
                self.line(k),
                format!(
                    "{}: every K1..K8 must be a finite number > 0",
                    fmt_list(&ks)
                ),
            ));
        }
        for value in ks {
            self.within(key, self.line(k), value)?;
        }
        Ok(ks)
    }

    fn system_id(&self, key: &str, value: &Option<S<i64>>, default: u8) -> Result<u8> {
        let Some(v) = value else { return Ok(default) };
        match u8::try_from(*v.get_ref()) {
            Ok(id) if id >= 1 => Ok(id),
            _ => Err(self.invalid(
                key,
                self.line(v),
                format!(
                    "{} is not a MAVLink system id: use 1..=255 (0 is broadcast)",
                    v.get_ref()
                ),
            )),
        }
    }

    fn connection(&self, key: &str, value: &Option<S<String>>) -> Result<Option<String>> {
        let Some(v) = value else { return Ok(None) };
        let text = v.get_ref().trim();
        // The link parses the details; refuse here what cannot be a
        // connection string at all, so a typo fails at load, not at take-off.
        if text.is_empty() || !text.contains(':') {
            return Err(self.invalid(
                key,
                self.line(v),
                format!("'{text}' is not a connection string: use e.g. \"udpin:0.0.0.0:14550\", \"tcpout:127.0.0.1:5760\" or \"serial:/dev/ttyUSB0:57600\""),
            ));
        }
        if let Err(e) = text.parse::<crate::link::Endpoint>() {
            return Err(self.invalid(key, self.line(v), e.to_string()));
        }
        Ok(Some(text.to_string()))
    }

    /// An angle: radians or an expression (with `psi1` where allowed).
    fn angle(&self, key: &str, value: &S<RawAngle>, allow_psi1: bool) -> Result<Angle> {
        let line = self.line(value);
        match value.get_ref() {
            RawAngle::Radians(x) if x.is_finite() => {
                self.angle_in_range(key, line, *x, "")?;
                Ok(Angle::Fixed(*x))
            }
            RawAngle::Radians(x) => {
                Err(self.invalid(key, line, format!("{x} is not a finite angle in radians")))
            }
            RawAngle::Text(text) => {
                let allowed: &[&str] = if allow_psi1 { &["psi1"] } else { &[] };
                let expr = Expr::parse(text, allowed).map_err(|e| {
                    let hint = if allow_psi1 {
                        "write radians or an expression in psi1 and pi, e.g. \"psi1 + pi\""
                    } else {
                        "write radians or an expression in pi, e.g. \"pi/2\""
                    };
                    self.invalid(key, line, format!("{e}; {hint}"))
                })?;
                if expr.uses(0) {
                    // Check it over the whole heading range now, so the
                    // controller never meets a NaN mid-mission.
                    for i in 0..HEADING_CHECK_SAMPLES {
                        let psi1 = -PI + (i + 1) as f64 * 2.0 * PI / HEADING_CHECK_SAMPLES as f64;
                        let v = expr.eval(&[psi1]).map_err(|e| {
                            self.invalid(key, line, format!("{e}; the angle must be finite for every UGV heading psi1 in (-pi, pi]"))
                        })?;
                        self.angle_in_range(key, line, v, &format!(" at psi1 = {psi1:.3}"))?;
                    }
                    Ok(Angle::OfUgvHeading(Box::new(expr)))
                } else {
                    let v = expr
                        .eval(&[])
                        .map_err(|e| self.invalid(key, line, e.to_string()))?;
                    self.angle_in_range(key, line, v, "")?;
                    Ok(Angle::Fixed(v))
                }
            }
        }
    }

    /// An angle within [`MAX_ANGLE_RAD`]: beyond a couple of turns it is a
    /// typo (degrees for radians), and far beyond, sin and cos of it are
    /// rounding noise rather than the direction meant.
    fn angle_in_range(&self, key: &str, line: usize, v: f64, at: &str) -> Result<()> {
        if v.abs() <= MAX_ANGLE_RAD {
            return Ok(());
        }
        Err(self.invalid(
            key,
            line,
            format!(
                "{} rad{at} is beyond ±4π (two turns): write the angle within one turn, in radians (degrees × π/180)",
                crate::mission::limits::number_text(v)
            ),
        ))
    }

    fn mission(&self, raw: RawMission, text: &str) -> Result<Mission> {
        let name = match &raw.name {
            Some(n) if !n.get_ref().trim().is_empty() => n.get_ref().trim().to_string(),
            Some(n) => {
                return Err(self.invalid("name", self.line(n), "is empty: give the mission a name"))
            }
            None => {
                return Err(self.invalid(
                    "name",
                    1,
                    "missing: add `name = \"...\"` at the top of the file",
                ))
            }
        };
        let description = raw
            .description
            .as_ref()
            .map(|d| d.get_ref().clone())
            .unwrap_or_default();
        // Both reach the terminal: an escape sequence in them could rewrite
        // what the operator sees.
        if let Some(n) = &raw.name {
            self.printable_text("name", self.line(n), &name, false)?;
        }
        if let Some(d) = &raw.description {
            self.printable_text("description", self.line(d), &description, true)?;
        }

        let (path_spec, path) = self.path(&raw.path)?;
        let ugv = self.ugv(&raw.ugv, &path)?;
        let uav = self.uav(&raw.uav)?;
        self.vehicle_ids(&raw, &ugv, &uav)?;
        let controller = self.controller(&raw.controller, &ugv)?;
        let formations = self.formations(&raw.formations)?;
        let phases = self.phases(&raw.phases, &formations, &path, &uav)?;
        let avoidance = self.avoidance(&raw.avoidance, &ugv)?;
        let world = self.world(&raw.world, &avoidance, &ugv)?;
        self.formations_above_platform(&raw.formations, &formations, &world.platform)?;
        let sim = self.sim(&raw.sim)?;
        let failsafe = self.failsafe(&raw.failsafe, &phases)?;
        let perception = match &raw.perception {
            None => PerceptionConfig {
                connection: None,
                system_id: None,
                obstacle_radius_m: DEFAULT_SECTOR_OBSTACLE_RADIUS_M,
                required: avoidance.enabled,
            },
            Some(t) => {
                let line = self.line(t);
                let p = t.get_ref();
                PerceptionConfig {
                    connection: self.connection("perception.connection", &p.connection)?,
                    system_id: match &p.system_id {
                        None => None,
                        Some(_) => Some(self.system_id("perception.system_id", &p.system_id, 0)?),
                    },
                    obstacle_radius_m: self.num(
                        "perception",
                        "obstacle_radius_m",
                        &p.obstacle_radius_m,
                        Rule::Positive,
                        Some(DEFAULT_SECTOR_OBSTACLE_RADIUS_M),
                        "m",
                        line,
                    )?,
                    required: self.flag(&p.required, avoidance.enabled),
                }
            }
        };
        let signing = self.signing(&raw.signing)?;
        let relative = self.relative(&raw.relative, &world.platform)?;
        Ok(Mission {
            name,
            description,
            ugv,
            uav,
            path_spec,
            path,
            controller,
            formations,
            phases,
            avoidance,
            world,
            sim,
            failsafe,
            perception,
            signing,
            relative,
            source: text.to_string(),
        })
    }

    /// `[relative]`: the offset estimate between the position sources.
    fn relative(
        &self,
        raw: &Option<S<RawRelative>>,
        platform: &PlatformConfig,
    ) -> Result<RelativeConfig> {
        let none = RawRelative {
            estimate: None,
            prior_sigma_m: None,
            walk_m_per_min: None,
            report_sigma_m: None,
            target_sigma_m: None,
            max_preflight_offset_m: None,
            safe_height_m: None,
            landing_sigma_m: None,
            target_lost_s: None,
            search_s: None,
            smoothing_s: None,
        };
        let (r, line) = match raw {
            Some(t) => (t.get_ref(), self.line(t)),
            None => (&none, 1),
        };
        let estimate = self.choice(
            "relative.estimate",
            &r.estimate,
            &[
                ("none", OffsetEstimation::None),
                ("preflight", OffsetEstimation::Preflight),
                ("target", OffsetEstimation::Target),
            ],
            OffsetEstimation::Preflight,
        )?;
        let d = crate::core::relative::OffsetModel::default();
        let num = |field: &str, v: &Option<S<f64>>, rule: Rule, default: f64, unit: &str| {
            self.num("relative", field, v, rule, Some(default), unit, line)
        };
        let model = crate::core::relative::OffsetModel {
            prior_sigma_m: num(
                "prior_sigma_m",
                &r.prior_sigma_m,
                Rule::Positive,
                d.prior_sigma_m,
                "m",
            )?,
            walk_m_per_min: num(
                "walk_m_per_min",
                &r.walk_m_per_min,
                Rule::NonNegative,
                d.walk_m_per_min,
                "m",
            )?,
            report_sigma_m: num(
                "report_sigma_m",
                &r.report_sigma_m,
                Rule::Positive,
                d.report_sigma_m,
                "m",
            )?,
            target_sigma_m: num(
                "target_sigma_m",
                &r.target_sigma_m,
                Rule::Positive,
                d.target_sigma_m,
                "m",
            )?,
        };
        // Without an estimate the check is as strict as the platform: a UAV
        // off it is off it. With one, metres of disagreement are the offset.
        let strict = platform.radius_m + PREFLIGHT_PLATFORM_SLACK_M;
        let max_default = match estimate {
            OffsetEstimation::None => strict,
            _ => DEFAULT_MAX_PREFLIGHT_OFFSET_M,
        };
        Ok(RelativeConfig {
            estimate,
            model,
            max_preflight_offset_m: num(
                "max_preflight_offset_m",
                &r.max_preflight_offset_m,
                Rule::Positive,
                max_default,
                "m",
            )?,
            safe_height_m: num(
                "safe_height_m",
                &r.safe_height_m,
                Rule::Positive,
                DEFAULT_SAFE_HEIGHT_M,
                "m",
            )?,
            landing_sigma_m: num(
                "landing_sigma_m",
                &r.landing_sigma_m,
                Rule::Positive,
                DEFAULT_LANDING_SIGMA_M,
                "m",
            )?,
            target_lost_s: num(
                "target_lost_s",
                &r.target_lost_s,
                Rule::Positive,
                DEFAULT_TARGET_LOST_S,
                "s",
            )?,
            search_s: num(
                "search_s",
                &r.search_s,
                Rule::Positive,
                DEFAULT_SEARCH_S,
                "s",
            )?,
            smoothing_s: num("smoothing_s", &r.smoothing_s, Rule::NonNegative, 0.0, "s")?,
        })
    }

    /// `[signing]`: exactly one of `key_file` / `key_env`, naming where the
    /// key is; a value that looks like a key itself is refused.
    fn signing(&self, raw: &Option<S<RawSigning>>) -> Result<Option<MissionSigning>> {
        use crate::link::signing::KeySource;
        let Some(t) = raw else { return Ok(None) };
        let r = t.get_ref();
        let (key, value, source) = match (&r.key_file, &r.key_env) {
            (Some(f), None) => ("signing.key_file", f, KeySource::File(f.get_ref().into())),
            (None, Some(e)) => ("signing.key_env", e, KeySource::Env(e.get_ref().clone())),
            (Some(_), Some(e)) => {
                return Err(self.invalid(
                    "signing.key_env",
                    self.line(e),
                    "give either key_file or key_env, not both",
                ))
            }
            (None, None) => {
                return Err(self.invalid(
                    "signing",
                    self.line(t),
                    "missing the key's place: add `key_file = \"path/to/key\"` or `key_env = \"TANDEM_SIGNING_KEY\"` (the file or variable holds 64 hex digits or a passphrase)",
                ))
            }
        };
        let text = value.get_ref().trim();
        let line = self.line(value);
        if text.is_empty() {
            return Err(self.invalid(
                key,
                line,
                "is empty: name the file or variable that holds the key",
            ));
        }
        if text.len() == 64 && text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(self.invalid(
                key,
                line,
                "looks like a key itself: keep the key out of the mission, put it in a file or an environment variable and name that here",
            ));
        }
        let variable_name = text.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')
            && !text.starts_with(|c: char| c.is_ascii_digit());
        if key == "signing.key_env" && !variable_name {
            return Err(self.invalid(
                key,
                line,
                format!("'{text}' is not an environment variable name: use letters, digits and _, e.g. \"TANDEM_SIGNING_KEY\""),
            ));
        }
        Ok(Some(MissionSigning {
            key: source,
            require_signed: self.flag(&r.require_signed, true),
            line,
        }))
    }

    fn path(&self, raw: &Option<S<RawPath>>) -> Result<(PathSpec, Path)> {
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

    fn ugv(&self, raw: &Option<S<RawUgv>>, path: &Path) -> Result<UgvConfig> {
        let line = self.table_line(raw);
        let empty;
        let u = match raw {
            Some(t) => t.get_ref(),
            None => {
                empty = RawUgv {
                    connection: None,
                    system_id: None,
                    control_point_m: None,
                    max_speed_mps: None,
                    max_turn_rate_radps: None,
                    body_radius_m: None,
                    sensor_range_m: None,
                    start: None,
                };
                &empty
            }
        };
        let pos = |field: &str, v: &Option<S<f64>>, default: f64, unit: &str| {
            self.num("ugv", field, v, Rule::Positive, Some(default), unit, line)
        };
        let start = match &u.start {
            None => Pose2 {
                x_m: path.start().x,
                y_m: path.start().y,
                yaw_rad: wrap_pi(path.heading_at(0.0)),
            },
            Some(s) => {
                let sl = self.line(s);
                let st = s.get_ref();
                let yaw_rad = match &st.yaw_rad {
                    Some(a) => match self.angle("ugv.start.yaw_rad", a, false)? {
                        Angle::Fixed(v) => wrap_pi(v),
                        // Unreachable: psi1 is not allowed here.
                        Angle::OfUgvHeading(_) => 0.0,
                    },
                    None => wrap_pi(path.heading_at(0.0)),
                };
                Pose2 {
                    x_m: self.num("ugv.start", "x_m", &st.x_m, Rule::Finite, None, "m", sl)?,
                    y_m: self.num("ugv.start", "y_m", &st.y_m, Rule::Finite, None, "m", sl)?,
                    yaw_rad,
                }
            }
        };
        Ok(UgvConfig {
            connection: self.connection("ugv.connection", &u.connection)?,
            system_id: self.system_id("ugv.system_id", &u.system_id, DEFAULT_UGV_SYSTEM_ID)?,
            control_point_m: pos(
                "control_point_m",
                &u.control_point_m,
                DEFAULT_CONTROL_POINT_M,
                "m",
            )?,
            max_speed_mps: pos(
                "max_speed_mps",
                &u.max_speed_mps,
                DEFAULT_UGV_MAX_SPEED_MPS,
                "m/s",
            )?,
            max_turn_rate_radps: pos(
                "max_turn_rate_radps",
                &u.max_turn_rate_radps,
                DEFAULT_UGV_MAX_TURN_RATE_RADPS,
                "rad/s",
            )?,
            body_radius_m: pos(
                "body_radius_m",
                &u.body_radius_m,
                DEFAULT_UGV_BODY_RADIUS_M,
                "m",
            )?,
            start,
            sensor_range_m: pos(
                "sensor_range_m",
                &u.sensor_range_m,
                DEFAULT_SENSOR_RANGE_M,
                "m",
            )?,
        })
    }

    fn uav(&self, raw: &Option<S<RawUav>>) -> Result<UavConfig> {
        let line = self.table_line(raw);
        let empty;
        let u = match raw {
            Some(t) => t.get_ref(),
            None => {
                empty = RawUav {
                    connection: None,
                    system_id: None,
                    model_k: None,
                    max_speed_mps: None,
                    max_climb_mps: None,
                    max_yaw_rate_radps: None,
                    takeoff_altitude_m: None,
                    land_descent_mps: None,
                    start: None,
                    command: None,
                    max_accel_mps2: None,
                    trajectory_lead_s: None,
                    lag_correction_per_s: None,
                };
                &empty
            }
        };
        let pos = |field: &str, v: &Option<S<f64>>, default: f64, unit: &str| {
            self.num("uav", field, v, Rule::Positive, Some(default), unit, line)
        };
        let model_k = match &u.model_k {
            None => DEFAULT_MODEL_K,
            Some(k) => self.model_k("uav.model_k", k)?,
        };
        let start = match &u.start {
            None => UavStart::Platform,
            Some(s) => {
                let sl = self.line(s);
                match s.get_ref() {
                    RawUavStart::Named(n) if n == "platform" => UavStart::Platform,
                    RawUavStart::Named(n) => {
                        return Err(self.invalid(
                            "uav.start",
                            sl,
                            format!("'{n}' is not a start: write \"platform\" or {{ x_m = .., y_m = .., z_m = .. }}"),
                        ))
                    }
                    RawUavStart::At(p) => UavStart::At {
                        x_m: self.num("uav.start", "x_m", &p.x_m, Rule::Finite, None, "m", sl)?,
                        y_m: self.num("uav.start", "y_m", &p.y_m, Rule::Finite, None, "m", sl)?,
                        z_m: self.num("uav.start", "z_m", &p.z_m, Rule::NonNegative, None, "m", sl)?,
                    },
                }
            }
        };
        Ok(UavConfig {
            connection: self.connection("uav.connection", &u.connection)?,
            system_id: self.system_id("uav.system_id", &u.system_id, DEFAULT_UAV_SYSTEM_ID)?,
            model_k,
            max_speed_mps: pos(
                "max_speed_mps",
                &u.max_speed_mps,
                DEFAULT_UAV_MAX_SPEED_MPS,
                "m/s",
            )?,
            max_climb_mps: pos(
                "max_climb_mps",
                &u.max_climb_mps,
                DEFAULT_UAV_MAX_CLIMB_MPS,
                "m/s",
            )?,
            max_yaw_rate_radps: pos(
                "max_yaw_rate_radps",
                &u.max_yaw_rate_radps,
                DEFAULT_UAV_MAX_YAW_RATE_RADPS,
                "rad/s",
            )?,
            takeoff_altitude_m: pos(
                "takeoff_altitude_m",
                &u.takeoff_altitude_m,
                DEFAULT_TAKEOFF_ALTITUDE_M,
                "m",
            )?,
            land_descent_mps: pos(
                "land_descent_mps",
                &u.land_descent_mps,
                DEFAULT_LAND_DESCENT_MPS,
                "m/s",
            )?,
            start,
            command: self.choice(
                "uav.command",
                &u.command,
                &[
                    (
                        "trajectory",
                        crate::core::control::UavCommandMode::Trajectory,
                    ),
                    ("velocity", crate::core::control::UavCommandMode::Velocity),
                ],
                crate::core::control::UavCommandMode::Trajectory,
            )?,
            max_accel_mps2: pos(
                "max_accel_mps2",
                &u.max_accel_mps2,
                DEFAULT_UAV_MAX_ACCEL_MPS2,
                "m/s²",
            )?,
            trajectory_lead_s: self.num(
                "uav",
                "trajectory_lead_s",
                &u.trajectory_lead_s,
                Rule::NonNegative,
                Some(DEFAULT_TRAJECTORY_LEAD_S),
                "s",
                line,
            )?,
            lag_correction_per_s: self.num(
                "uav",
                "lag_correction_per_s",
                &u.lag_correction_per_s,
                Rule::NonNegative,
                Some(0.0),
                "1/s",
                line,
            )?,
        })
    }

    /// Two vehicles on one connection must have different system ids, or the
    /// link cannot tell their telemetry apart.
    fn vehicle_ids(&self, raw: &RawMission, ugv: &UgvConfig, uav: &UavConfig) -> Result<()> {
        if ugv.system_id == uav.system_id
            && ugv.connection.is_some()
            && ugv.connection == uav.connection
        {
            let line = raw
                .uav
                .as_ref()
                .and_then(|u| u.get_ref().system_id.as_ref().map(|v| self.line(v)))
                .unwrap_or_else(|| self.table_line(&raw.uav));
            return Err(self.invalid(
                "uav.system_id",
                line,
                format!(
                    "{} is also the UGV's system id on the same connection: give the vehicles different system ids",
                    uav.system_id
                ),
            ));
        }
        Ok(())
    }

    fn controller(
        &self,
        raw: &Option<S<RawController>>,
        ugv: &UgvConfig,
    ) -> Result<ControllerConfig> {
        let Some(table) = raw else {
            return Err(self.invalid(
                "controller",
                1,
                "missing: add a [controller] table with at least vmax_mps (the desired speed along the path)",
            ));
        };
        let line = self.line(table);
        let c = table.get_ref();
        let pos = |field: &str, v: &Option<S<f64>>, default: Option<f64>, unit: &str| {
            self.num("controller", field, v, Rule::Positive, default, unit, line)
        };
        let period_s = pos("period_s", &c.period_s, Some(DEFAULT_PERIOD_S), "s")?;
        if period_s > MAX_PERIOD_S {
            let l = c.period_s.as_ref().map(|v| self.line(v)).unwrap_or(line);
            return Err(self.invalid(
                "controller.period_s",
                l,
                format!("{period_s} s is too slow for the vehicles' setpoint stream: use at most {MAX_PERIOD_S} s (the thesis uses 0.1)"),
            ));
        }
        let vmax_mps = pos("vmax_mps", &c.vmax_mps, None, "m/s")?;
        if vmax_mps > ugv.max_speed_mps {
            let l = c.vmax_mps.as_ref().map(|v| self.line(v)).unwrap_or(line);
            return Err(self.invalid(
                "controller.vmax_mps",
                l,
                format!(
                    "{vmax_mps} m/s is above the UGV's top speed ugv.max_speed_mps = {} m/s: lower vmax_mps or raise the UGV limit",
                    ugv.max_speed_mps
                ),
            ));
        }
        let singular_band_rad = pos(
            "singular_band_rad",
            &c.singular_band_rad,
            Some(DEFAULT_SINGULAR_BAND_RAD),
            "rad",
        )?;
        if singular_band_rad >= FRAC_PI_2 {
            let l = c
                .singular_band_rad
                .as_ref()
                .map(|v| self.line(v))
                .unwrap_or(line);
            return Err(self.invalid(
                "controller.singular_band_rad",
                l,
                format!("{singular_band_rad} rad would cover every elevation: use less than pi/2 (default {DEFAULT_SINGULAR_BAND_RAD})"),
            ));
        }
        Ok(ControllerConfig {
            period_s,
            vmax_mps,
            speed_reduction: self.flag(&c.speed_reduction, true),
            speed_reduction_threshold_radps: pos(
                "speed_reduction_threshold_radps",
                &c.speed_reduction_threshold_radps,
                Some(DEFAULT_SPEED_REDUCTION_THRESHOLD_RADPS),
                "rad/s",
            )?,
            lc: self.num(
                "controller",
                "lc",
                &c.lc,
                Rule::NonNegative,
                Some(DEFAULT_LC),
                "s/rad",
                line,
            )?,
            corridor_m: pos("corridor_m", &c.corridor_m, Some(DEFAULT_CORRIDOR_M), "m")?,
            l1: self.gains("controller.l1", &c.l1, DEFAULT_L1)?,
            l2: self.gains("controller.l2", &c.l2, DEFAULT_L2)?,
            l3: pos("l3", &c.l3, Some(DEFAULT_L3), "rad/s")?,
            l4: pos("l4", &c.l4, Some(DEFAULT_L4), "1/rad")?,
            ld: self.gains("controller.ld", &c.ld, DEFAULT_LD)?,
            priority: self.choice(
                "controller.priority",
                &c.priority,
                &[
                    ("none", Priority::None),
                    ("shape", Priority::Shape),
                    ("position", Priority::Position),
                ],
                Priority::None,
            )?,
            singularity: self.choice(
                "controller.singularity",
                &c.singularity,
                &[
                    ("thesis", Singularity::Thesis),
                    ("cartesian", Singularity::Cartesian),
                ],
                Singularity::Cartesian,
            )?,
            singular_band_rad,
            cartesian_gains: self.gains(
                "controller.cartesian_gains",
                &c.cartesian_gains,
                DEFAULT_CARTESIAN_GAINS,
            )?,
            cartesian_l2: self.gains(
                "controller.cartesian_l2",
                &c.cartesian_l2,
                DEFAULT_CARTESIAN_L2,
            )?,
            landing_tolerance_m: pos(
                "landing_tolerance_m",
                &c.landing_tolerance_m,
                Some(DEFAULT_LANDING_TOLERANCE_M),
                "m",
            )?,
            landing_settle_s: self.num(
                "controller",
                "landing_settle_s",
                &c.landing_settle_s,
                Rule::NonNegative,
                Some(DEFAULT_LANDING_SETTLE_S),
                "s",
                line,
            )?,
        })
    }

    fn formations(
        &self,
        raw: &Option<S<BTreeMap<String, S<RawFormation>>>>,
    ) -> Result<BTreeMap<String, FormationSpec>> {
        let mut out = BTreeMap::new();
        let Some(map) = raw else { return Ok(out) };
        for (name, f) in map.get_ref() {
            let prefix = format!("formations.{name}");
            let line = self.line(f);
            let r = f.get_ref();
            let rho_m = self.num(&prefix, "rho_m", &r.rho_m, Rule::Positive, None, "m", line)?;
            let alpha = match &r.alpha_rad {
                Some(a) => self.angle(&format!("{prefix}.alpha_rad"), a, true)?,
                None => {
                    return Err(self.invalid(
                        format!("{prefix}.alpha_rad"),
                        line,
                        "missing: add `alpha_rad = <rad or \"expression\">`",
                    ))
                }
            };
            let beta_key = format!("{prefix}.beta_rad");
            let beta = match &r.beta_rad {
                Some(b) => {
                    let beta = self.angle(&beta_key, b, true)?;
                    self.check_elevation(&beta_key, self.line(b), &beta)?;
                    beta
                }
                None => {
                    return Err(self.invalid(
                        beta_key,
                        line,
                        "missing: add `beta_rad = <rad or \"expression\">`",
                    ))
                }
            };
            out.insert(name.clone(), FormationSpec { rho_m, alpha, beta });
        }
        Ok(out)
    }

    /// Every formation keeps the UAV `MIN_FORMATION_CLEARANCE_M` above the
    /// platform's top (ρ sin β is the UAV's height above the ground, 2.16):
    /// a cruise or landing formation under it would fly the UAV into the UGV.
    fn formations_above_platform(
        &self,
        raw: &Option<S<BTreeMap<String, S<RawFormation>>>>,
        formations: &BTreeMap<String, FormationSpec>,
        platform: &PlatformConfig,
    ) -> Result<()> {
        let Some(map) = raw else { return Ok(()) };
        let least = platform.height_m + MIN_FORMATION_CLEARANCE_M;
        for (name, f) in formations {
            let lowest_m = match &f.beta {
                Angle::Fixed(b) => f.rho_m * b.sin(),
                beta @ Angle::OfUgvHeading(_) => (0..HEADING_CHECK_SAMPLES)
                    .map(|i| {
                        f.rho_m
                            * beta
                                .at(-PI + (i + 1) as f64 * 2.0 * PI / HEADING_CHECK_SAMPLES as f64)
                                .sin()
                    })
                    .fold(f64::INFINITY, f64::min),
            };
            if lowest_m < least {
                let line = map
                    .get_ref()
                    .get(name)
                    .map(|r| {
                        r.get_ref()
                            .rho_m
                            .as_ref()
                            .map_or_else(|| self.line(r), |v| self.line(v))
                    })
                    .unwrap_or(1);
                return Err(self.invalid(
                    format!("formations.{name}"),
                    line,
                    format!(
                        "puts the UAV {lowest_m:.2} m above the ground (rho_m · sin(beta_rad)), under the platform's top ({:.2} m) plus {MIN_FORMATION_CLEARANCE_M} m: raise rho_m or beta_rad",
                        platform.height_m
                    ),
                ));
            }
        }
        Ok(())
    }

    /// β must put the UAV above the UGV's control point: (0, π/2].
    fn check_elevation(&self, key: &str, line: usize, beta: &Angle) -> Result<()> {
        let bad = |v: f64| !(v > 0.0 && v <= FRAC_PI_2 + BETA_TOLERANCE_RAD);
        let offending = match beta {
            Angle::Fixed(v) => bad(*v).then_some(*v),
            Angle::OfUgvHeading(_) => (0..HEADING_CHECK_SAMPLES)
                .map(|i| beta.at(-PI + (i + 1) as f64 * 2.0 * PI / HEADING_CHECK_SAMPLES as f64))
                .find(|v| bad(*v)),
        };
        match offending {
            Some(v) => Err(self.invalid(
                key,
                line,
                format!("elevation {v} rad would put the UAV at or below the UGV: use a value in (0, pi/2]"),
            )),
            None => Ok(()),
        }
    }

    fn phases(
        &self,
        raw: &Option<S<Vec<S<RawPhase>>>>,
        formations: &BTreeMap<String, FormationSpec>,
        path: &Path,
        uav: &UavConfig,
    ) -> Result<Vec<Phase>> {
        let list = match raw {
            Some(l) if !l.get_ref().is_empty() => l.get_ref(),
            _ => {
                return Err(self.invalid(
                    "phases",
                    self.table_line(raw),
                    "the mission has no phases: add at least one [[phases]] table with a kind (takeoff, navigate, land, ride, hold)",
                ))
            }
        };
        let mut state = if uav.start.is_flying() {
            UavWhere::Flying
        } else if uav.start == UavStart::Platform {
            UavWhere::OnPlatform
        } else {
            UavWhere::OnGround
        };
        let mut cause = "uav.start".to_string();
        let mut out = Vec::with_capacity(list.len());
        for (i, p) in list.iter().enumerate() {
            let prefix = format!("phases[{i}]");
            let line = self.line(p);
            let kind = self.phase_kind(&prefix, line, p.get_ref(), formations, path)?;
            state = self.next_state(&prefix, line, &kind, state, &cause)?;
            cause = format!("{prefix} ({})", kind.name());
            out.push(Phase { kind, line });
        }
        Ok(out)
    }

    fn phase_kind(
        &self,
        prefix: &str,
        line: usize,
        p: &RawPhase,
        formations: &BTreeMap<String, FormationSpec>,
        path: &Path,
    ) -> Result<PhaseKind> {
        let kind_key = format!("{prefix}.kind");
        let Some(kind_value) = &p.kind else {
            return Err(self.invalid(
                kind_key,
                line,
                "missing: add `kind = \"takeoff\" | \"navigate\" | \"land\" | \"ride\" | \"hold\"`",
            ));
        };
        let kind = kind_value.get_ref().as_str();
        let accepts: &[&str] = match kind {
            "takeoff" | "land" => &["ugv", "formation"],
            "navigate" => &["formation", "duration_s", "distance_m", "laps", "until"],
            "ride" => &["duration_s", "distance_m", "laps", "until"],
            "hold" => &["duration_s"],
            other => {
                return Err(self.invalid(
                    kind_key,
                    self.line(kind_value),
                    format!(
                        "'{other}' is not a phase kind: use takeoff, navigate, land, ride or hold"
                    ),
                ))
            }
        };
        let present: [(&str, Option<usize>); 6] = [
            ("ugv", p.ugv.as_ref().map(|v| self.line(v))),
            ("formation", p.formation.as_ref().map(|v| self.line(v))),
            ("duration_s", p.duration_s.as_ref().map(|v| self.line(v))),
            ("distance_m", p.distance_m.as_ref().map(|v| self.line(v))),
            ("laps", p.laps.as_ref().map(|v| self.line(v))),
            ("until", p.until.as_ref().map(|v| self.line(v))),
        ];
        for (field, at) in present {
            if let (Some(l), false) = (at, accepts.contains(&field)) {
                return Err(self.invalid(
                    join(prefix, field),
                    l,
                    format!(
                        "`{field}` does not apply to a {kind} phase (it takes: {}): remove it",
                        accepts.join(", ")
                    ),
                ));
            }
        }
        let ugv = || {
            self.choice(
                &join(prefix, "ugv"),
                &p.ugv,
                &[
                    ("stopped", UgvMotion::Stopped),
                    ("moving", UgvMotion::Moving),
                ],
                UgvMotion::Stopped,
            )
        };
        let formation = || self.formation_ref(prefix, line, &p.formation, formations);
        Ok(match kind {
            "takeoff" => PhaseKind::TakeOff {
                ugv: ugv()?,
                formation: formation()?,
            },
            "land" => PhaseKind::Land {
                ugv: ugv()?,
                formation: formation()?,
            },
            "navigate" => {
                let formation = formation()?;
                PhaseKind::Navigate {
                    formation,
                    until: self.until(prefix, line, kind, p, path)?,
                }
            }
            "ride" => PhaseKind::Ride {
                until: self.until(prefix, line, kind, p, path)?,
            },
            _ => PhaseKind::Hold {
                until: Until::Duration {
                    s: self.num(
                        prefix,
                        "duration_s",
                        &p.duration_s,
                        Rule::Positive,
                        None,
                        "s",
                        line,
                    )?,
                },
            },
        })
    }

    fn formation_ref(
        &self,
        prefix: &str,
        line: usize,
        value: &Option<S<String>>,
        formations: &BTreeMap<String, FormationSpec>,
    ) -> Result<String> {
        let key = join(prefix, "formation");
        let defined = if formations.is_empty() {
            "none: add a [formations.<name>] table".to_string()
        } else {
            formations.keys().cloned().collect::<Vec<_>>().join(", ")
        };
        let Some(v) = value else {
            return Err(self.invalid(
                key,
                line,
                format!("missing: name the formation to fly (defined: {defined})"),
            ));
        };
        let name = v.get_ref();
        if formations.contains_key(name) {
            Ok(name.clone())
        } else {
            Err(self.invalid(
                key,
                self.line(v),
                format!("unknown formation '{name}' (defined: {defined})"),
            ))
        }
    }

    /// Exactly one end condition among duration_s, distance_m, laps, until.
    fn until(
        &self,
        prefix: &str,
        line: usize,
        kind: &str,
        p: &RawPhase,
        path: &Path,
    ) -> Result<Until> {
        let given: Vec<&str> = [
            ("duration_s", p.duration_s.is_some()),
            ("distance_m", p.distance_m.is_some()),
            ("laps", p.laps.is_some()),
            ("until", p.until.is_some()),
        ]
        .iter()
        .filter(|(_, on)| *on)
        .map(|(n, _)| *n)
        .collect();
        match given.as_slice() {
            [] => Err(self.invalid(
                prefix,
                line,
                format!("{kind} needs one end condition: add duration_s, distance_m, laps or until = \"path_end\""),
            )),
            [_] => {
                if p.duration_s.is_some() {
                    let s = self.num(prefix, "duration_s", &p.duration_s, Rule::Positive, None, "s", line)?;
                    Ok(Until::Duration { s })
                } else if p.distance_m.is_some() {
                    let m = self.num(prefix, "distance_m", &p.distance_m, Rule::Positive, None, "m", line)?;
                    Ok(Until::Distance { m })
                } else if let Some(l) = &p.laps {
                    let n = self.num(prefix, "laps", &p.laps, Rule::Positive, None, "laps", line)?;
                    if !path.is_closed() {
                        return Err(self.invalid(
                            join(prefix, "laps"),
                            self.line(l),
                            "laps need a closed path: set path.closed = true or use distance_m or until = \"path_end\"",
                        ));
                    }
                    Ok(Until::Laps { n })
                } else if let Some(u) = &p.until {
                    let key = join(prefix, "until");
                    if u.get_ref() != "path_end" {
                        return Err(self.invalid(
                            key,
                            self.line(u),
                            format!("'{}' is not an end condition: the only one by name is \"path_end\"", u.get_ref()),
                        ));
                    }
                    if path.is_closed() {
                        return Err(self.invalid(
                            key,
                            self.line(u),
                            "a closed path has no end: use laps, distance_m or duration_s",
                        ));
                    }
                    Ok(Until::PathEnd)
                } else {
                    Err(self.invalid(prefix, line, format!("{kind} needs one end condition")))
                }
            }
            several => Err(self.invalid(
                prefix,
                line,
                format!("{kind} has several end conditions ({}): keep one", several.join(", ")),
            )),
        }
    }

    /// The UAV's state after `kind`, or why `kind` is impossible now.
    fn next_state(
        &self,
        prefix: &str,
        line: usize,
        kind: &PhaseKind,
        state: UavWhere,
        cause: &str,
    ) -> Result<UavWhere> {
        let key = join(prefix, "kind");
        let refuse = |needs: &str, fix: &str| {
            Err(self.invalid(
                &key,
                line,
                format!(
                    "{} needs the UAV {needs}, but it is {} after {cause}: {fix}",
                    kind.name(),
                    state.describe()
                ),
            ))
        };
        match (kind, state) {
            (PhaseKind::TakeOff { .. }, UavWhere::Flying) => {
                refuse("landed", "land it first or remove this take-off")
            }
            (PhaseKind::TakeOff { .. }, _) => Ok(UavWhere::Flying),
            (PhaseKind::Navigate { .. }, UavWhere::Flying) => Ok(UavWhere::Flying),
            (PhaseKind::Navigate { .. }, _) => {
                refuse("flying", "add a takeoff before it, or use a ride phase")
            }
            (PhaseKind::Land { .. }, UavWhere::Flying) => Ok(UavWhere::OnPlatform),
            (PhaseKind::Land { .. }, _) => {
                refuse("flying", "add a takeoff before it or remove this landing")
            }
            (PhaseKind::Ride { .. }, UavWhere::OnPlatform) => Ok(UavWhere::OnPlatform),
            (PhaseKind::Ride { .. }, _) => refuse(
                "on the UGV's platform",
                "add a land phase before it, or use navigate",
            ),
            (PhaseKind::Hold { .. }, s) => Ok(s),
        }
    }

    fn obstacle(
        &self,
        key: &str,
        raw: &S<RawObstacle>,
        r_det_m: f64,
        r_avd_m: f64,
        ugv: &UgvConfig,
        timed: bool,
    ) -> Result<Obstacle> {
        let line = self.line(raw);
        let o = raw.get_ref();
        let radius_m = self.num(
            key,
            "radius_m",
            &o.radius_m,
            Rule::Positive,
            None,
            "m",
            line,
        )?;
        let own = match &o.r_avd_m {
            Some(v) => Some(self.num(key, "r_avd_m", &o.r_avd_m, Rule::Positive, None, "m", line).and_then(|r| {
                if r >= r_det_m {
                    Err(self.invalid(
                        join(key, "r_avd_m"),
                        self.line(v),
                        format!("{r} m is not below avoidance.r_det_m = {r_det_m} m: the obstacle must be detected before its avoidance circle is reached; lower r_avd_m or raise r_det_m"),
                    ))
                } else {
                    Ok(r)
                }
            })?),
            None => None,
        };
        // The control point follows the avoidance circle: it must keep the
        // UGV's body clear of the obstacle's body.
        let needed_m = radius_m + ugv.body_radius_m;
        let effective = own.unwrap_or(r_avd_m);
        if effective <= needed_m {
            let (k, l, which) = match &o.r_avd_m {
                Some(v) => (join(key, "r_avd_m"), self.line(v), "its r_avd_m"),
                None => (join(key, "radius_m"), line, "avoidance.r_avd_m"),
            };
            return Err(self.invalid(
                k,
                l,
                format!(
                    "{which} = {effective} m does not clear the obstacle radius {radius_m} m plus the UGV body radius {} m: give an avoidance radius above {needed_m} m (and below r_det_m = {r_det_m} m)",
                    ugv.body_radius_m
                ),
            ));
        }
        let (appears_after_s, disappears_after_s) = self.obstacle_window(key, o, timed, line)?;
        let x_m = self.num(key, "x_m", &o.x_m, Rule::Finite, None, "m", line)?;
        let y_m = self.num(key, "y_m", &o.y_m, Rule::Finite, None, "m", line)?;
        let motion = self.obstacle_motion(key, o, timed, line, [x_m, y_m])?;
        Ok(Obstacle {
            x_m,
            y_m,
            radius_m,
            r_avd_m: own,
            appears_after_s,
            disappears_after_s,
            motion,
        })
    }

    /// A world obstacle's motion (`motion` and the keys of its kind). A key
    /// of another kind is refused by name and line; a known obstacle does
    /// not move.
    fn obstacle_motion(
        &self,
        key: &str,
        o: &RawObstacle,
        timed: bool,
        line: usize,
        start_m: [f64; 2],
    ) -> Result<ObstacleMotion> {
        const KINDS: [&str; 4] = ["static", "line", "loop", "walk"];
        // Each motion key, where it is written, and the kinds that take it.
        let given: [(&str, Option<usize>, &[&str]); 10] = [
            ("motion", o.motion.as_ref().map(|v| self.line(v)), &KINDS),
            (
                "velocity_mps",
                o.velocity_mps.as_ref().map(|v| self.line(v)),
                &["line"],
            ),
            (
                "waypoints",
                o.waypoints.as_ref().map(|v| self.line(v)),
                &["loop"],
            ),
            (
                "speed_mps",
                o.speed_mps.as_ref().map(|v| self.line(v)),
                &["loop", "walk"],
            ),
            (
                "walk_leg_s",
                o.walk_leg_s.as_ref().map(|v| self.line(v)),
                &["walk"],
            ),
            (
                "walk_area_m",
                o.walk_area_m.as_ref().map(|v| self.line(v)),
                &["walk"],
            ),
            (
                "walk_seed",
                o.walk_seed.as_ref().map(|v| self.line(v)),
                &["walk"],
            ),
            (
                "start_after_s",
                o.start_after_s.as_ref().map(|v| self.line(v)),
                &["line", "loop", "walk"],
            ),
            (
                "start_jitter_s",
                o.start_jitter_s.as_ref().map(|v| self.line(v)),
                &["line", "loop", "walk"],
            ),
            (
                "gives_way",
                o.gives_way.as_ref().map(|v| self.line(v)),
                &["line", "loop", "walk"],
            ),
        ];
        if !timed {
            if let Some((field, Some(l), _)) = given.iter().find(|(_, l, _)| l.is_some()) {
                return Err(self.invalid(
                    join(key, field),
                    *l,
                    "a known obstacle is a fixed map and cannot move: remove the key, or list it under [[world.obstacles]]",
                ));
            }
            return Ok(ObstacleMotion::default());
        }
        let kind = self.choice(
            &join(key, "motion"),
            &o.motion,
            &[
                ("static", "static"),
                ("line", "line"),
                ("loop", "loop"),
                ("walk", "walk"),
            ],
            "static",
        )?;
        for (field, l, kinds) in &given {
            if let (Some(l), false) = (l, kinds.contains(&kind)) {
                let takers: Vec<String> = kinds.iter().map(|k| format!("\"{k}\"")).collect();
                return Err(self.invalid(
                    join(key, field),
                    *l,
                    format!(
                        "is a key of motion = {}, not of motion = \"{kind}\": remove it or change the motion",
                        takers.join(" or ")
                    ),
                ));
            }
        }
        let missing = |field: &str, what: &str| {
            self.invalid(
                join(key, field),
                line,
                format!("missing: motion = \"{kind}\" needs `{field} = {what}`"),
            )
        };
        // A list of numbers, each within the limit of `field` (or `field[]`).
        let numbers = |field: &str, v: &S<Vec<f64>>, n: usize, form: &str| -> Result<Vec<f64>> {
            let k = join(key, field);
            let l = self.line(v);
            let xs = v.get_ref();
            if xs.len() != n || xs.iter().any(|x| !x.is_finite()) {
                return Err(self.invalid(
                    &k,
                    l,
                    format!(
                        "{} is not valid: write {form} with finite numbers",
                        fmt_list(xs)
                    ),
                ));
            }
            for x in xs {
                self.within(&k, l, *x)?;
            }
            Ok(xs.clone())
        };
        let speed = || {
            if o.speed_mps.is_none() {
                return Err(missing("speed_mps", "<m/s>"));
            }
            self.num(
                key,
                "speed_mps",
                &o.speed_mps,
                Rule::Positive,
                None,
                "m/s",
                line,
            )
        };
        let motion_kind = match kind {
            "line" => {
                let v = o
                    .velocity_mps
                    .as_ref()
                    .ok_or_else(|| missing("velocity_mps", "[east_mps, north_mps]"))?;
                let xs = numbers("velocity_mps", v, 2, "[east_mps, north_mps]")?;
                let speed_mps = xs[0].hypot(xs[1]);
                self.within(&join(key, "speed_mps"), self.line(v), speed_mps)
                    .map_err(|_| {
                        self.invalid(
                            join(key, "velocity_mps"),
                            self.line(v),
                            format!(
                                "is {speed_mps} m/s fast: an obstacle moves at most 10 m/s; give a slower velocity"
                            ),
                        )
                    })?;
                ObstacleMotionKind::Line {
                    velocity_mps: [xs[0], xs[1]],
                }
            }
            "loop" => {
                let list = o
                    .waypoints
                    .as_ref()
                    .ok_or_else(|| missing("waypoints", "[[x_m, y_m], ...]"))?;
                if list.get_ref().is_empty() {
                    return Err(self.invalid(
                        join(key, "waypoints"),
                        self.line(list),
                        "is empty: a loop needs at least one waypoint [x_m, y_m] (one is a back-and-forth)",
                    ));
                }
                let mut waypoints_m = Vec::with_capacity(list.get_ref().len());
                for (i, w) in list.get_ref().iter().enumerate() {
                    let xs = numbers(&format!("waypoints[{i}]"), w, 2, "[x_m, y_m]")?;
                    waypoints_m.push([xs[0], xs[1]]);
                }
                ObstacleMotionKind::Loop {
                    waypoints_m,
                    speed_mps: speed()?,
                }
            }
            "walk" => {
                let a = o
                    .walk_area_m
                    .as_ref()
                    .ok_or_else(|| missing("walk_area_m", "[x_min, y_min, x_max, y_max]"))?;
                let xs = numbers("walk_area_m", a, 4, "[x_min, y_min, x_max, y_max]")?;
                let walk_seed = match &o.walk_seed {
                    None => None,
                    Some(v) => Some(u64::try_from(*v.get_ref()).map_err(|_| {
                        self.invalid(
                            join(key, "walk_seed"),
                            self.line(v),
                            format!("{} is not valid: give a seed ≥ 0", v.get_ref()),
                        )
                    })?),
                };
                ObstacleMotionKind::Walk {
                    speed_mps: speed()?,
                    walk_leg_s: self.num(
                        key,
                        "walk_leg_s",
                        &o.walk_leg_s,
                        Rule::Positive,
                        Some(tandem_sitl::config::DEFAULT_WALK_LEG_S),
                        "s",
                        line,
                    )?,
                    walk_area_m: [xs[0], xs[1], xs[2], xs[3]],
                    walk_seed,
                }
            }
            _ => ObstacleMotionKind::Static,
        };
        let motion = ObstacleMotion {
            kind: motion_kind,
            start_after_s: self.num(
                key,
                "start_after_s",
                &o.start_after_s,
                Rule::NonNegative,
                Some(0.0),
                "s",
                line,
            )?,
            start_jitter_s: self.num(
                key,
                "start_jitter_s",
                &o.start_jitter_s,
                Rule::NonNegative,
                Some(0.0),
                "s",
                line,
            )?,
            gives_way: self.flag(&o.gives_way, false),
        };
        // What only the whole motion can tell (a walk's start inside its
        // area, a loop of some length), as the simulator will build it.
        if let Err(e) = crate::mission::world::obstacle_track(start_m, &motion, 0, 0) {
            let (field, l) = match &motion.kind {
                ObstacleMotionKind::Walk { .. } => {
                    ("walk_area_m", o.walk_area_m.as_ref().map(|v| self.line(v)))
                }
                ObstacleMotionKind::Loop { .. } => {
                    ("waypoints", o.waypoints.as_ref().map(|v| self.line(v)))
                }
                _ => ("motion", o.motion.as_ref().map(|v| self.line(v))),
            };
            let why = match &e {
                tandem_sitl::physics::PhysicsError::Inconsistent { why, .. } => why.to_string(),
                tandem_sitl::physics::PhysicsError::NotPositive { .. } => {
                    "the loop has no length: give a waypoint away from (x_m, y_m)".to_string()
                }
                other => other.to_string(),
            };
            return Err(self.invalid(join(key, field), l.unwrap_or(line), why));
        }
        Ok(motion)
    }

    /// The mission-time window in which an obstacle stands: `[appears,
    /// disappears)`, s. Only world obstacles (`timed`) may have one: a known
    /// obstacle is a map the planner holds from the start.
    fn obstacle_window(
        &self,
        key: &str,
        o: &RawObstacle,
        timed: bool,
        line: usize,
    ) -> Result<(f64, Option<f64>)> {
        if !timed {
            let given = [
                ("appears_after_s", &o.appears_after_s),
                ("disappears_after_s", &o.disappears_after_s),
            ];
            if let Some((field, Some(v))) = given.iter().find(|(_, v)| v.is_some()) {
                return Err(self.invalid(
                    join(key, field),
                    self.line(v),
                    "a known obstacle is on the map from the start and cannot appear or disappear: remove the key, or list it under [[world.obstacles]]",
                ));
            }
        }
        let appears_s = self.num(
            key,
            "appears_after_s",
            &o.appears_after_s,
            Rule::NonNegative,
            Some(0.0),
            "s",
            line,
        )?;
        let disappears_s = match &o.disappears_after_s {
            None => None,
            Some(v) => {
                let end_s = self.num(
                    key,
                    "disappears_after_s",
                    &o.disappears_after_s,
                    Rule::NonNegative,
                    None,
                    "s",
                    line,
                )?;
                if end_s <= appears_s {
                    return Err(self.invalid(
                        join(key, "disappears_after_s"),
                        self.line(v),
                        format!("{end_s} s is not after appears_after_s = {appears_s} s: the obstacle would never stand; give a later time or remove the key"),
                    ));
                }
                Some(end_s)
            }
        };
        Ok((appears_s, disappears_s))
    }

    fn obstacles(
        &self,
        key: &str,
        raw: &Option<S<Vec<S<RawObstacle>>>>,
        r_det_m: f64,
        r_avd_m: f64,
        ugv: &UgvConfig,
        timed: bool,
    ) -> Result<Vec<Obstacle>> {
        let Some(list) = raw else {
            return Ok(Vec::new());
        };
        list.get_ref()
            .iter()
            .enumerate()
            .map(|(i, o)| self.obstacle(&format!("{key}[{i}]"), o, r_det_m, r_avd_m, ugv, timed))
            .collect()
    }

    fn avoidance(&self, raw: &Option<S<RawAvoidance>>, ugv: &UgvConfig) -> Result<AvoidanceConfig> {
        let line = self.table_line(raw);
        let (enabled, r_det, r_avd, known, cluster) = match raw {
            Some(t) => {
                let a = t.get_ref();
                (
                    a.enabled.as_ref(),
                    &a.r_det_m,
                    &a.r_avd_m,
                    &a.known_obstacles,
                    &a.cluster,
                )
            }
            None => (None, &None, &None, &None, &None),
        };
        let cluster = self.choice(
            "avoidance.cluster",
            cluster,
            &[
                ("circles", crate::avoid::planner::ClusterModel::Circles),
                ("ellipse", crate::avoid::planner::ClusterModel::Ellipse),
            ],
            crate::avoid::planner::ClusterModel::Circles,
        )?;
        let enabled = enabled.map(|v| *v.get_ref()).unwrap_or(true);
        let r_det_m = self.num(
            "avoidance",
            "r_det_m",
            r_det,
            Rule::Positive,
            Some(DEFAULT_R_DET_M),
            "m",
            line,
        )?;
        let r_avd_m = self.num(
            "avoidance",
            "r_avd_m",
            r_avd,
            Rule::Positive,
            Some(DEFAULT_R_AVD_M),
            "m",
            line,
        )?;
        if r_avd_m >= r_det_m {
            let l = r_avd
                .as_ref()
                .or(r_det.as_ref())
                .map(|v| self.line(v))
                .unwrap_or(line);
            return Err(self.invalid(
                "avoidance.r_avd_m",
                l,
                format!("{r_avd_m} m is not below r_det_m = {r_det_m} m: an obstacle must be detected before its avoidance circle is reached (thesis chapter 3); lower r_avd_m or raise r_det_m"),
            ));
        }
        if enabled && ugv.sensor_range_m < r_det_m {
            return Err(self.invalid(
                "avoidance.r_det_m",
                r_det.as_ref().map(|v| self.line(v)).unwrap_or(line),
                format!(
                    "{r_det_m} m is beyond the UGV's sensor range ugv.sensor_range_m = {} m: obstacles would be seen too late; lower r_det_m or raise the sensor range",
                    ugv.sensor_range_m
                ),
            ));
        }
        let known_obstacles = self.obstacles(
            "avoidance.known_obstacles",
            known,
            r_det_m,
            r_avd_m,
            ugv,
            false,
        )?;
        let a = raw.as_ref().map(|t| t.get_ref());
        let d = crate::avoid::moving::MovingParams::default();
        let mode = self.choice(
            "avoidance.moving",
            a.map_or(&None, |a| &a.moving),
            &[
                ("plan", crate::avoid::moving::MovingMode::Plan),
                (
                    "stop_and_wait",
                    crate::avoid::moving::MovingMode::StopAndWait,
                ),
            ],
            crate::avoid::moving::MovingMode::Plan,
        )?;
        let horizon_s = self.num(
            "avoidance",
            "moving_horizon_s",
            a.map_or(&None, |a| &a.moving_horizon_s),
            Rule::Positive,
            Some(d.horizon_s),
            "s",
            line,
        )?;
        let margin_m = self.num(
            "avoidance",
            "moving_margin_m",
            a.map_or(&None, |a| &a.moving_margin_m),
            Rule::NonNegative,
            Some(d.margin_m),
            "m",
            line,
        )?;
        let max_wait_s = self.num(
            "avoidance",
            "max_wait_s",
            a.map_or(&None, |a| &a.max_wait_s),
            Rule::Positive,
            Some(DEFAULT_MAX_WAIT_S),
            "s",
            line,
        )?;
        Ok(AvoidanceConfig {
            enabled,
            r_det_m,
            r_avd_m,
            known_obstacles,
            moving: crate::avoid::moving::MovingParams {
                mode,
                horizon_s,
                margin_m,
                ..d
            },
            max_wait_s,
            cluster,
        })
    }

    fn world(
        &self,
        raw: &Option<S<RawWorld>>,
        avoidance: &AvoidanceConfig,
        ugv: &UgvConfig,
    ) -> Result<WorldConfig> {
        let w = raw.as_ref().map(|t| t.get_ref());
        let obstacles = match w {
            Some(w) => self.obstacles(
                "world.obstacles",
                &w.obstacles,
                avoidance.r_det_m,
                avoidance.r_avd_m,
                ugv,
                true,
            )?,
            None => Vec::new(),
        };
        let platform = match w.and_then(|w| w.platform.as_ref()) {
            Some(p) => {
                let line = self.line(p);
                let r = p.get_ref();
                PlatformConfig {
                    height_m: self.num(
                        "world.platform",
                        "height_m",
                        &r.height_m,
                        Rule::NonNegative,
                        Some(DEFAULT_PLATFORM_HEIGHT_M),
                        "m",
                        line,
                    )?,
                    radius_m: self.num(
                        "world.platform",
                        "radius_m",
                        &r.radius_m,
                        Rule::Positive,
                        Some(DEFAULT_PLATFORM_RADIUS_M),
                        "m",
                        line,
                    )?,
                    offset_forward_m: self.num(
                        "world.platform",
                        "offset_forward_m",
                        &r.offset_forward_m,
                        Rule::Finite,
                        Some(0.0),
                        "m",
                        line,
                    )?,
                }
            }
            None => PlatformConfig {
                height_m: DEFAULT_PLATFORM_HEIGHT_M,
                radius_m: DEFAULT_PLATFORM_RADIUS_M,
                offset_forward_m: 0.0,
            },
        };
        let noise = match w.and_then(|w| w.noise.as_ref()) {
            Some(n) => {
                let line = self.line(n);
                let r = n.get_ref();
                NoiseConfig {
                    position_sigma_m: self.num(
                        "world.noise",
                        "position_sigma_m",
                        &r.position_sigma_m,
                        Rule::NonNegative,
                        Some(0.0),
                        "m",
                        line,
                    )?,
                    yaw_sigma_rad: self.num(
                        "world.noise",
                        "yaw_sigma_rad",
                        &r.yaw_sigma_rad,
                        Rule::NonNegative,
                        Some(0.0),
                        "rad",
                        line,
                    )?,
                }
            }
            None => NoiseConfig {
                position_sigma_m: 0.0,
                yaw_sigma_rad: 0.0,
            },
        };
        let uav_model = match w.and_then(|w| w.uav.as_ref()) {
            None => None,
            Some(u) => {
                // The simulator's own reader checks its keys.
                tandem_sitl::config::uav_model(u.get_ref())
                    .map_err(|e| self.invalid("world.uav", self.line(u), e.to_string()))?;
                Some(u.get_ref().clone())
            }
        };
        // The simulator's other tables: tandem's plausible ranges first
        // (limits.rs, KEYS.md), then the simulator's own reader (unknown
        // keys, types, NaN, negative spreads).
        let passthrough =
            |name: &str,
             table: Option<&S<toml::Table>>,
             read: &dyn Fn(
                &toml::Table,
            )
                -> std::result::Result<(), tandem_sitl::config::ConfigError>|
             -> Result<Option<toml::Table>> {
                let Some(t) = table else { return Ok(None) };
                let line = self.line(t);
                self.table_numbers_within(name, t.get_ref(), line)?;
                read(t.get_ref()).map_err(|e| match e {
                    tandem_sitl::config::ConfigError::WorldKey { key, message } => {
                        self.invalid(key, line, message)
                    }
                    other => self.invalid(name, line, other.to_string()),
                })?;
                Ok(Some(t.get_ref().clone()))
            };
        let ugv_model = passthrough("world.ugv", w.and_then(|w| w.ugv.as_ref()), &|t| {
            tandem_sitl::config::ugv_model(t).map(|_| ())
        })?;
        let gps = passthrough("world.gps", w.and_then(|w| w.gps.as_ref()), &|t| {
            tandem_sitl::config::gps_models(t).map(|_| ())
        })?;
        let landing_target = passthrough(
            "world.landing_target",
            w.and_then(|w| w.landing_target.as_ref()),
            &|t| tandem_sitl::config::landing_target_model(t).map(|_| ()),
        )?;
        Ok(WorldConfig {
            obstacles,
            platform,
            noise,
            uav_model,
            ugv_model,
            gps,
            landing_target,
        })
    }

    fn sim(&self, raw: &Option<S<RawSim>>) -> Result<SimConfig> {
        let line = self.table_line(raw);
        let s = raw.as_ref().map(|t| t.get_ref());
        let seed = match s.and_then(|s| s.seed.as_ref()) {
            Some(v) => u64::try_from(*v.get_ref()).map_err(|_| {
                self.invalid(
                    "sim.seed",
                    self.line(v),
                    format!("{} is negative: give a seed ≥ 0", v.get_ref()),
                )
            })?,
            None => DEFAULT_SEED,
        };
        if let Some(v) = s.and_then(|s| s.max_duration_s.as_ref()) {
            return Err(self.invalid(
                "sim.max_duration_s",
                self.line(v),
                "has moved to failsafe.max_mission_s (the mission's time limit holds on real vehicles too): write `max_mission_s = ...` under [failsafe] instead",
            ));
        }
        let none = None;
        let latency_ms = self.num(
            "sim",
            "latency_ms",
            s.map(|s| &s.latency_ms).unwrap_or(&none),
            Rule::NonNegative,
            Some(0.0),
            "ms",
            line,
        )?;
        let loss = self.num(
            "sim",
            "loss",
            s.map(|s| &s.loss).unwrap_or(&none),
            Rule::NonNegative,
            Some(0.0),
            "fraction",
            line,
        )?;
        Ok(SimConfig {
            seed,
            latency_ms,
            loss,
        })
    }

    fn failsafe(&self, raw: &Option<S<RawFailsafe>>, phases: &[Phase]) -> Result<FailsafeConfig> {
        let line = self.table_line(raw);
        let (timeout, hold, interrupt, perception, max_mission) = match raw {
            Some(t) => {
                let f = t.get_ref();
                (
                    &f.telemetry_timeout_s,
                    &f.hold_then_land_s,
                    &f.on_interrupt,
                    &f.perception_timeout_s,
                    &f.max_mission_s,
                )
            }
            None => (&None, &None, &None, &None, &None),
        };
        let max_mission_s = self.num(
            "failsafe",
            "max_mission_s",
            max_mission,
            Rule::Positive,
            Some(DEFAULT_MAX_MISSION_S),
            "s",
            line,
        )?;
        let timed_s: f64 = phases
            .iter()
            .map(|p| match &p.kind {
                PhaseKind::Navigate {
                    until: Until::Duration { s },
                    ..
                }
                | PhaseKind::Ride {
                    until: Until::Duration { s },
                }
                | PhaseKind::Hold {
                    until: Until::Duration { s },
                } => *s,
                _ => 0.0,
            })
            .sum();
        if timed_s > max_mission_s {
            return Err(self.invalid(
                "failsafe.max_mission_s",
                max_mission.as_ref().map(|v| self.line(v)).unwrap_or(line),
                format!("{max_mission_s} s is shorter than the {timed_s} s the timed phases need: raise it"),
            ));
        }
        Ok(FailsafeConfig {
            max_mission_s,
            telemetry_timeout_s: self.num(
                "failsafe",
                "telemetry_timeout_s",
                timeout,
                Rule::Positive,
                Some(DEFAULT_TELEMETRY_TIMEOUT_S),
                "s",
                line,
            )?,
            hold_then_land_s: self.num(
                "failsafe",
                "hold_then_land_s",
                hold,
                Rule::NonNegative,
                Some(DEFAULT_HOLD_THEN_LAND_S),
                "s",
                line,
            )?,
            on_interrupt: self.choice(
                "failsafe.on_interrupt",
                interrupt,
                &[
                    ("land", InterruptAction::Land),
                    ("hold", InterruptAction::Hold),
                ],
                InterruptAction::Land,
            )?,
            perception_timeout_s: self.num(
                "failsafe",
                "perception_timeout_s",
                perception,
                Rule::Positive,
                Some(DEFAULT_PERCEPTION_TIMEOUT_S),
                "s",
                line,
            )?,
        })
    }
}

/// Where the UAV is while the phase order is checked.
#[derive(Debug, Clone, Copy, PartialEq)]
enum UavWhere {
    OnPlatform,
    OnGround,
    Flying,
}

impl UavWhere {
    fn describe(self) -> &'static str {
        match self {
            UavWhere::OnPlatform => "landed on the UGV",
            UavWhere::OnGround => "on the ground",
            UavWhere::Flying => "flying",
        }
    }
}

/// The integration tests' mission texts (one builder for both).
#[cfg(test)]
#[path = "../../tests/common/mission_text.rs"]
mod mission_text;

/// The time window of world obstacles (`appears_after_s`, `disappears_after_s`).
#[cfg(test)]
mod obstacle_window_tests {
    use crate::mission::Mission;

    /// A 10 m line with the UAV flying from the start.
    pub(super) fn base() -> String {
        super::mission_text::MissionText::waypoints("window", "[[0, 0], [10, 0]]")
            .uav_start(0.0, 0.0, 1.0)
            .text()
    }

    fn with_obstacle(table: &str, keys: &str) -> String {
        let base = base();
        format!("{base}\n[[{table}]]\nx_m = 5\ny_m = 0.3\nradius_m = 0.2\n{keys}")
    }

    pub(super) fn refusal(text: &str) -> String {
        match Mission::from_toml_str(text) {
            Ok(_) => panic!("accepted but should be refused:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    /// 1-based line of the first line holding `needle`.
    pub(super) fn line_of(text: &str, needle: &str) -> usize {
        text.lines()
            .position(|l| l.contains(needle))
            .map_or(0, |i| i + 1)
    }

    #[test]
    fn a_world_obstacle_stands_in_its_window_and_by_default_always() {
        let m =
            Mission::from_toml_str(&with_obstacle("world.obstacles", "")).expect("valid mission");
        let o = &m.world.obstacles[0];
        assert_eq!((o.appears_after_s, o.disappears_after_s), (0.0, None));
        assert!(o.present_at(0.0) && o.present_at(1e6));

        let text = with_obstacle(
            "world.obstacles",
            "appears_after_s = 40\ndisappears_after_s = 80.5\n",
        );
        let o = Mission::from_toml_str(&text)
            .expect("valid mission")
            .world
            .obstacles[0]
            .clone();
        assert_eq!(
            (o.appears_after_s, o.disappears_after_s),
            (40.0, Some(80.5))
        );
        assert!(!o.present_at(39.9) && o.present_at(40.0) && o.present_at(80.4));
        assert!(!o.present_at(80.5), "gone at disappears_after_s");
    }

    #[test]
    fn bad_windows_are_refused_by_key_and_line() {
        let text = with_obstacle("world.obstacles", "appears_after_s = -1\n");
        let msg = refusal(&text);
        let line = line_of(&text, "appears_after_s");
        assert!(
            msg.contains(&format!("line {line}"))
                && msg.contains("world.obstacles[0].appears_after_s: "),
            "{msg}"
        );

        let text = with_obstacle(
            "world.obstacles",
            "appears_after_s = 50\ndisappears_after_s = 50\n",
        );
        let msg = refusal(&text);
        let line = line_of(&text, "disappears_after_s");
        assert!(
            msg.contains(&format!("line {line}"))
                && msg.contains("world.obstacles[0].disappears_after_s: ")
                && msg.contains("not after appears_after_s = 50"),
            "{msg}"
        );

        // A known obstacle is a map held from the start: no window.
        let text = with_obstacle("avoidance.known_obstacles", "disappears_after_s = 9\n");
        let msg = refusal(&text);
        let line = line_of(&text, "disappears_after_s");
        assert!(
            msg.contains(&format!("line {line}"))
                && msg.contains("avoidance.known_obstacles[0].disappears_after_s: ")
                && msg.contains("[[world.obstacles]]"),
            "{msg}"
        );
    }
}

/// World obstacles' motions (`motion` and the keys of each kind).
#[cfg(test)]
mod obstacle_motion_tests {
    use crate::mission::{Mission, ObstacleMotion, ObstacleMotionKind};

    fn with_obstacle(table: &str, keys: &str) -> String {
        let base = super::obstacle_window_tests::base();
        format!("{base}\n[[{table}]]\nx_m = 5\ny_m = 0.3\nradius_m = 0.2\n{keys}")
    }

    fn motion_of(keys: &str) -> ObstacleMotion {
        Mission::from_toml_str(&with_obstacle("world.obstacles", keys))
            .expect("valid mission")
            .world
            .obstacles[0]
            .motion
            .clone()
    }

    #[test]
    fn each_motion_kind_is_read_with_its_keys() {
        assert_eq!(motion_of(""), ObstacleMotion::default());
        let m = motion_of("motion = \"line\"\nvelocity_mps = [0, -1.2]\nstart_after_s = 4\n");
        assert_eq!(
            m.kind,
            ObstacleMotionKind::Line {
                velocity_mps: [0.0, -1.2]
            }
        );
        assert_eq!(m.start_after_s, 4.0);
        let m = motion_of(
            "motion = \"loop\"\nwaypoints = [[8, 0.3], [8, 3]]\nspeed_mps = 1\nstart_jitter_s = 6\n",
        );
        assert_eq!(
            m.kind,
            ObstacleMotionKind::Loop {
                waypoints_m: vec![[8.0, 0.3], [8.0, 3.0]],
                speed_mps: 1.0
            }
        );
        assert_eq!(m.start_jitter_s, 6.0);
        let m = motion_of(
            "motion = \"walk\"\nspeed_mps = 0.8\nwalk_area_m = [3, -2, 7, 2]\nwalk_leg_s = 3\nwalk_seed = 11\n",
        );
        assert_eq!(
            m.kind,
            ObstacleMotionKind::Walk {
                speed_mps: 0.8,
                walk_leg_s: 3.0,
                walk_area_m: [3.0, -2.0, 7.0, 2.0],
                walk_seed: Some(11)
            }
        );
    }

    #[test]
    fn bad_motions_are_refused_by_key_and_line() {
        for (keys, key, needle, words) in [
            (
                "motion = \"line\"\nvelocity_mps = [1, 0]\nwaypoints = [[1, 1]]\n",
                "world.obstacles[0].waypoints",
                "waypoints = [[1",
                "is a key of motion = \"loop\", not of motion = \"line\"",
            ),
            (
                "walk_seed = 3\n",
                "world.obstacles[0].walk_seed",
                "walk_seed",
                "not of motion = \"static\"",
            ),
            (
                "motion = \"fly\"\n",
                "world.obstacles[0].motion",
                "motion",
                "is not one of",
            ),
            (
                "motion = \"line\"\n",
                "world.obstacles[0].velocity_mps",
                "[[world.obstacles]]",
                "missing: motion = \"line\" needs",
            ),
            (
                "motion = \"line\"\nvelocity_mps = [8, 8]\n",
                "world.obstacles[0].velocity_mps",
                "velocity_mps",
                "at most 10 m/s",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[5, 0.3]]\nspeed_mps = 1\n",
                "world.obstacles[0].waypoints",
                "waypoints = [[5",
                "no length",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[5, 20000]]\nspeed_mps = 1\n",
                "world.obstacles[0].waypoints[0]",
                "waypoints = [[5",
                "plausible range",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 11\nwalk_area_m = [0, 0, 9, 9]\n",
                "world.obstacles[0].speed_mps",
                "speed_mps",
                "plausible range",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 1\nwalk_area_m = [6, 0, 9, 9]\n",
                "world.obstacles[0].walk_area_m",
                "walk_area_m",
                "starts inside its area",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 1\nwalk_area_m = [0, 0, 9]\n",
                "world.obstacles[0].walk_area_m",
                "walk_area_m",
                "[x_min, y_min, x_max, y_max]",
            ),
        ] {
            let text = with_obstacle("world.obstacles", keys);
            let msg = super::obstacle_window_tests::refusal(&text);
            let line = super::obstacle_window_tests::line_of(&text, needle);
            assert!(
                msg.contains(&format!("{key}: ")) && msg.contains(words),
                "{keys:?}: {msg}"
            );
            assert!(
                msg.contains(&format!("line {line}")),
                "{keys:?}: line {line}: {msg}"
            );
        }
        // A known obstacle is a fixed map: it does not move.
        let text = with_obstacle(
            "avoidance.known_obstacles",
            "motion = \"line\"\nvelocity_mps = [1, 0]\n",
        );
        let msg = super::obstacle_window_tests::refusal(&text);
        assert!(
            msg.contains("avoidance.known_obstacles[0].motion: ") && msg.contains("cannot move"),
            "{msg}"
        );
    }
}
