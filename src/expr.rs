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
        let flat = exmex::parse::<f64>(text).map_err(|e| ExprError::Parse {
            text: text.to_string(),
            reason: e.to_string(),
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
