//! Target: the expression evaluator (`tandem::core::expr`, exmex underneath) and
//! the layer that uses it for paths (`Path::from_spec`).
//!
//! Inputs: arbitrary text, text from the expression alphabet, and
//! grammar-shaped expressions over `s`, `psi1`, `pi` (and names that are not
//! allowed) with extreme numbers, exponent spellings exmex does not read
//! (`8e-1`), unknown functions and deep nesting.
//!
//! Property: parse and evaluation never panic; an evaluation is a finite
//! number or an error; a path built from the expression is finite with a
//! positive length, or refused with a message (a NaN or infinite sample is
//! an error of the path, never a point of it).

use crate::budget::{self, Persist, Verdict};
use proptest::prelude::*;
use proptest::sample::select;
use tandem::core::expr::{self as texpr, Expr};
use tandem::core::path::{Path, PathSpec};

const NUMBERS: [&str; 20] = [
    "0", "1", "2", "0.5", ".5", "1.", "100", "8e-1", "1e308", "1e-300", "2.5e3",
    "179769313486231570000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "0.0000000000000000000000000000000000000000000000000000000000001", "00", "007", "1_0",
    "nan", "inf", "NaN", "3.14159",
];

const NAMES: [&str; 12] = [
    "s", "psi1", "pi", "PI", "s", "psi1", "x", "e", "E", "π", "t", "_",
];

const FUNCTIONS: [&str; 24] = [
    "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "sqrt", "ln", "log",
    "log2", "log10", "exp", "abs", "signum", "floor", "ceil", "round", "fract", "cbrt", "foo",
    "sin sin",
];

const OPERATORS: [&str; 12] = [
    "+", "-", "*", "/", "^", " + ", " * ", "**", "//", "+-", "--", "%",
];

/// Grammar-shaped expressions: numbers, names, operators, functions, parentheses.
pub fn grammar_expression() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        select(NUMBERS.to_vec()).prop_map(str::to_string),
        select(NAMES.to_vec()).prop_map(str::to_string),
        (-1e6..1e6f64).prop_map(|x| format!("{x}")),
    ];
    leaf.prop_recursive(6, 48, 3, |inner| {
        prop_oneof![
            4 => (inner.clone(), select(OPERATORS.to_vec()), inner.clone())
                .prop_map(|(a, o, b)| format!("{a}{o}{b}")),
            3 => (select(FUNCTIONS.to_vec()), inner.clone()).prop_map(|(f, a)| format!("{f}({a})")),
            1 => inner.clone().prop_map(|a| format!("({a})")),
            1 => inner.clone().prop_map(|a| format!("-{a}")),
            1 => (inner, 1usize..300).prop_map(|(a, n)| format!("{}{a}{}", "(".repeat(n), ")".repeat(n))),
        ]
    })
}

/// Any text, and text from the characters expressions are made of.
fn arbitrary_expression() -> impl Strategy<Value = String> {
    prop_oneof![
        1 => any::<String>(),
        2 => "[-+*/^()., 0-9a-z_|!<>=&πψ]{0,40}",
        1 => "[()]{0,2000}",
    ]
}

pub fn expression_case() -> impl Strategy<Value = String> {
    prop_oneof![3 => grammar_expression(), 1 => arbitrary_expression()]
}

/// Values of `s` and `psi1` the expressions are evaluated at.
const AT: [f64; 8] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    std::f64::consts::PI,
    1e6,
    -1e300,
    1e308,
];

pub fn check(text: &String) -> Verdict {
    let expr = match Expr::parse(text, &["s", "psi1"]) {
        Ok(e) => e,
        Err(e) if e.to_string().trim().is_empty() => {
            return Err(format!("empty error for {text:?}"))
        }
        Err(_) => return Ok("refused"),
    };
    for s in AT {
        for psi1 in AT {
            if let Ok(v) = expr.eval(&[s, psi1]) {
                if !v.is_finite() {
                    return Err(format!("evaluated to {v} at s = {s}, psi1 = {psi1}"));
                }
            }
        }
    }
    if let Ok(v) = texpr::constant(text) {
        if !v.is_finite() {
            return Err(format!("constant {v}"));
        }
    }
    // The layer that uses it: x(s) of a path (psi1 is not allowed there).
    let spec = PathSpec::Parametric {
        x: text.clone(),
        y: "s".to_string(),
        s_start: 0.0,
        s_end: 10.0,
        closed: false,
    };
    match Path::from_spec(&spec) {
        Ok(path) => {
            let length = path.length_m();
            if !(length.is_finite() && length > 0.0) {
                return Err(format!("a path of length {length}"));
            }
            if let Some(p) = path
                .points()
                .iter()
                .find(|p| !(p.x.is_finite() && p.y.is_finite()))
            {
                return Err(format!("a path point ({}, {})", p.x, p.y));
            }
            let heading = path.heading_at(0.5 * length);
            if !heading.is_finite() {
                return Err(format!("a path heading {heading}"));
            }
            Ok("path built")
        }
        Err(e) if e.to_string().trim().is_empty() => {
            Err("a path error without a message".to_string())
        }
        Err(_) => Ok("evaluated, path refused"),
    }
}

pub const PERSIST: Persist<String> = Persist {
    ext: "txt",
    save: |text| text.clone().into_bytes(),
    load: |bytes| String::from_utf8_lossy(bytes).into_owned(),
};

pub const TARGET: &str = "expr";

#[test]
fn fuzz_expression_evaluator() {
    let report = budget::run(TARGET, expression_case(), &check, &PERSIST);
    report.assert_share_at_least("path built", 0.05);
    report.assert_share_at_least("evaluated, path refused", 0.005);
    report.assert_share_at_least("refused", 0.2);
}

#[test]
fn saved_expression_inputs_still_pass() {
    let n = budget::replay(TARGET, &check, &PERSIST).len();
    assert!(
        n >= 1,
        "tests/fuzz_regressions/{TARGET}/ holds `8e-1*s` ({n} found)"
    );
}

#[test]
fn non_finite_values_are_errors_of_the_expression_and_of_the_path() {
    for text in ["1/0", "s/0", "ln(0)", "sqrt(-1)", "0/0", "10^400", "s^1000"] {
        let e = Expr::parse(text, &["s"]).expect("parses");
        assert!(
            e.eval(&[10.0]).is_err(),
            "{text} at s = 10 must be an error, not a number"
        );
        let spec = PathSpec::Parametric {
            x: text.to_string(),
            y: "s".to_string(),
            s_start: 0.0,
            s_end: 10.0,
            closed: false,
        };
        let err = Path::from_spec(&spec).expect_err("no path through a non-finite point");
        assert!(err.to_string().contains(text), "{err}");
    }
}

#[test]
fn an_exponent_is_read_as_the_number_it_spells() {
    // `8e-1*s` (meant: 0.8 s): exmex has no exponent notation,
    // so tandem expands exponent literals before parsing; the text must be
    // read as 0.8 s, never as some other expression.
    let e = Expr::parse("8e-1*s", &["s"]).expect("an exponent literal is a number");
    for s in [0.0, 1.0, 10.0, -3.5] {
        let v = e.eval(&[s]).expect("finite");
        assert!((v - 0.8 * s).abs() < 1e-12, "8e-1*s at s = {s} gave {v}");
    }
    let e = Expr::parse("2.5E+2 - s", &["s"]).expect("upper-case E and a + sign");
    assert!((e.eval(&[50.0]).expect("finite") - 200.0).abs() < 1e-12);
}
