//! The validator's helpers, in one place: the line of a value, the error
//! that names key and line, and the readers every section shares (a number
//! under a rule and its plausible range, a choice among names, gains, a
//! system id, a connection string, an angle or an expression of one).
//!
//! In: raw values with their spans. Out: checked values, or a
//! [`MissionError::Invalid`] with the dotted key, the line and what to change.

use super::*;
use std::f64::consts::PI;

/// Samples of ψ1 over (−π, π] at which heading-dependent formation angles are
/// checked at load (every half degree).
pub(super) const HEADING_CHECK_SAMPLES: usize = 720;
/// Angles beyond two turns are refused (see `Ctx::angle_in_range`).
const MAX_ANGLE_RAD: f64 = 4.0 * PI;

/// Whether a number must be > 0, ≥ 0 or just finite.
#[derive(Clone, Copy)]
pub(super) enum Rule {
    Positive,
    NonNegative,
    Finite,
}

pub(super) fn join(prefix: &str, field: &str) -> String {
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

pub(super) fn fmt_list(items: &[f64]) -> String {
    let parts: Vec<String> = items
        .iter()
        .map(|v| crate::mission::limits::number_text(*v))
        .collect();
    format!("[{}]", parts.join(", "))
}

impl Ctx<'_> {
    pub(super) fn line<T>(&self, v: &S<T>) -> usize {
        self.lines.line(v.span().start)
    }

    /// Line of an optional value, if it is written.
    pub(super) fn key_line<T>(&self, v: &Option<S<T>>) -> Option<usize> {
        v.as_ref().map(|v| self.line(v))
    }

    /// Line of an optional table, or 1 when the table is absent.
    pub(super) fn table_line<T>(&self, v: &Option<S<T>>) -> usize {
        v.as_ref().map(|t| self.line(t)).unwrap_or(1)
    }

    pub(super) fn invalid(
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
    pub(super) fn printable_text(
        &self,
        key: &str,
        line: usize,
        text: &str,
        multiline: bool,
    ) -> Result<()> {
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
    pub(super) fn within(&self, key: &str, line: usize, x: f64) -> Result<()> {
        match limit_for(key) {
            Some(l) if !l.contains(x) => Err(self.invalid(key, line, out_of_range(l, x))),
            _ => Ok(()),
        }
    }

    /// Every finite number of a pass-through table (and its sub-tables)
    /// within its plausible range, where limits.rs lists the key.
    pub(super) fn table_numbers_within(
        &self,
        prefix: &str,
        table: &toml::Table,
        line: usize,
    ) -> Result<()> {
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
    pub(super) fn num(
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

    pub(super) fn flag(&self, value: &Option<S<bool>>, default: bool) -> bool {
        value.as_ref().map(|v| *v.get_ref()).unwrap_or(default)
    }

    /// One of `choices` (file spelling → value), or the default when absent.
    pub(super) fn choice<T: Copy>(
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
    pub(super) fn gains<const N: usize>(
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
    pub(super) fn model_k(&self, key: &str, k: &S<Vec<f64>>) -> Result<[f64; 8]> {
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

    pub(super) fn system_id(&self, key: &str, value: &Option<S<i64>>, default: u8) -> Result<u8> {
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

    pub(super) fn connection(
        &self,
        key: &str,
        value: &Option<S<String>>,
    ) -> Result<Option<String>> {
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
    pub(super) fn angle(&self, key: &str, value: &S<RawAngle>, allow_psi1: bool) -> Result<Angle> {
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
    pub(super) fn angle_in_range(&self, key: &str, line: usize, v: f64, at: &str) -> Result<()> {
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
}
