//! Expressions in mission files: path coordinates in `s` (`0.8*sin(2*pi*s/100)`),
//! angles (`pi/2`) and formation angles that depend on the UGV heading
//! (`psi1 + pi`). A thin wrapper around `exmex` that binds `pi` to π and
//! refuses variables the context does not offer.
//!
//! In: the expression text and the variable names allowed. Out: an [`Expr`]
//! evaluated with named values. Pure.

use exmex::{Express, FlatEx};
use std::f64::consts::PI;

/// A parse or evaluation failure, with the offending text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExprError {
    #[error("cannot parse expression '{text}': {reason}")]
    Parse { text: String, reason: String },
    #[error("expression '{text}' uses unknown variable '{var}' (allowed here: {allowed})")]
    UnknownVariable {
        text: String,
        var: String,
        allowed: String,
    },
    #[error("expression '{text}' is not finite at {at}")]
    NotFinite { text: String, at: String },
}

/// Writes number literals with an exponent (`8e-1`, `1.5E+3`), which exmex
/// reads as `8`, a variable `e`, `-` and `1`, as plain decimals.
fn expand_exponents(text: &str) -> Result<String, String> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let in_identifier = i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
        let starts_number = c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()));
        if !starts_number || in_identifier {
            out.push(c);
            i += 1;
            continue;
        }
        let start = i;
        while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
            i += 1;
        }
        // An exponent: e or E, an optional sign, at least one digit.
        let mut j = i;
        if j < chars.len() && (chars[j] == 'e' || chars[j] == 'E') {
            j += 1;
            if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                j += 1;
            }
            let digits = j;
            while j < chars.len() && chars[j].is_ascii_digit() {
                j += 1;
            }
            if j > digits {
                i = j;
            }
        }
        let literal: String = chars[start..i].iter().collect();
        if literal.contains(['e', 'E']) {
            let value: f64 = literal
                .parse()
                .map_err(|_| format!("'{literal}' is not a number"))?;
            if !value.is_finite() {
                return Err(format!("'{literal}' is too large for a number"));
            }
            out += &format!("({value})");
        } else {
            out += &literal;
        }
    }
    Ok(out)
}

/// A parsed expression over a fixed set of allowed variables.
#[derive(Debug, Clone)]
pub struct Expr {
    text: String,
    flat: FlatEx<f64>,
    /// For each of exmex's variables (in its order), where its value comes
    /// from: `None` is π, `Some(i)` is the i-th allowed variable.
    slots: Vec<Option<usize>>,
}

impl Expr {
    /// Parses `text`, allowing the variables named in `allowed` plus `pi`/`PI`.
    pub fn parse(text: &str, allowed: &[&str]) -> Result<Expr, ExprError> {
        let expanded = expand_exponents(text).map_err(|reason| ExprError::Parse {
            text: text.to_string(),
            reason,
        })?;
        let flat = exmex::parse::<f64>(&expanded).map_err(|e| ExprError::Parse {
            text: text.to_string(),
            // exmex's own words ("we have 1 ops and 3 node") mean nothing
            // to a mission author: say what the grammar is.
            reason: format!(
                "{e} (write numbers as 0.8 or 8e-1, operators + - * / ^, functions such as sin, cos, sqrt, exp, abs, and parentheses)"
            ),
        })?;
        let mut slots = Vec::new();
        for var in flat.var_names() {
            if var == "pi" {
                slots.push(None);
            } else if let Some(i) = allowed.iter().position(|a| a == var) {
                slots.push(Some(i));
            } else {
                return Err(ExprError::UnknownVariable {
                    text: text.to_string(),
                    var: var.to_string(),
                    allowed: if allowed.is_empty() {
                        "pi".to_string()
                    } else {
                        format!("{}, pi", allowed.join(", "))
                    },
                });
            }
        }
        Ok(Expr {
            text: text.to_string(),
            flat,
            slots,
        })
    }

    /// The source text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// True when the expression uses the allowed variable with index `i`.
    pub fn uses(&self, i: usize) -> bool {
        self.slots.contains(&Some(i))
    }

    /// Evaluates with `values[i]` bound to the i-th allowed variable.
    pub fn eval(&self, values: &[f64]) -> Result<f64, ExprError> {
        let args: Vec<f64> = self
            .slots
            .iter()
            .map(|slot| match slot {
                None => PI,
                Some(i) => values.get(*i).copied().unwrap_or(f64::NAN),
            })
            .collect();
        let v = self.flat.eval(&args).map_err(|e| ExprError::Parse {
            text: self.text.clone(),
            reason: e.to_string(),
        })?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(ExprError::NotFinite {
                text: self.text.clone(),
                at: format!("{values:?}"),
            })
        }
    }
}

/// Parses a constant (no variables besides `pi`), e.g. an angle `pi/2`.
pub fn constant(text: &str) -> Result<f64, ExprError> {
    Expr::parse(text, &[])?.eval(&[])
}

#[cfg(test)]
mod tests {

    /// Exponents are numbers, not the variable `e`: `8e-1*s` means 0.8·s.
    #[test]
    fn exponent_literals_are_numbers() {
        for (text, want) in [
            ("8e-1*s", 0.8 * 2.0),
            ("1.5E+1 + s", 17.0),
            ("2e2/s", 100.0),
            (".5e1", 5.0),
        ] {
            let e = Expr::parse(text, &["s"]).unwrap_or_else(|err| panic!("{text}: {err}"));
            assert!(
                (e.eval(&[2.0]).expect("finite") - want).abs() < 1e-12,
                "{text}"
            );
        }
        assert!(Expr::parse("1e999*s", &["s"]).is_err());
        // A variable that ends in digits and an e is still a variable.
        assert!(matches!(
            Expr::parse("s2e1", &["s"]),
            Err(ExprError::UnknownVariable { .. })
        ));
    }

    #[test]
    fn parse_errors_say_what_the_grammar_is() {
        let Err(ExprError::Parse { reason, .. }) = Expr::parse("sin(s", &["s"]) else {
            panic!("accepted");
        };
        assert!(reason.contains("operators"), "{reason}");
    }

    use super::*;

    #[test]
    fn binds_pi_and_named_variables() {
        let e = Expr::parse("0.8*sin(2*pi*s/100)", &["s"]).unwrap();
        assert!((e.eval(&[25.0]).unwrap() - 0.8).abs() < 1e-12);
        let a = Expr::parse("psi1 + pi", &["psi1"]).unwrap();
        assert!((a.eval(&[0.5]).unwrap() - (0.5 + PI)).abs() < 1e-12);
        assert!((constant("pi/2").unwrap() - PI / 2.0).abs() < 1e-12);
        assert!((constant("PI").unwrap() - PI).abs() < 1e-12);
    }

    #[test]
    fn refuses_unknown_variables_and_garbage() {
        let err = Expr::parse("t*2", &["s"]).unwrap_err();
        assert!(matches!(err, ExprError::UnknownVariable { ref var, .. } if var == "t"));
        assert!(Expr::parse("sin(", &["s"]).is_err());
        assert!(constant("1/0").is_err());
    }
}
