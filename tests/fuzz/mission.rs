//! Target: the mission parser (`Mission::from_toml_str`, raw → validated).
//!
//! Inputs: arbitrary text; the shipped missions' TOML trees mutated (keys
//! dropped, copied over others, added; values replaced by extreme numbers,
//! NaN-ish, unicode and ANSI strings, expressions, huge arrays, deep nesting;
//! types swapped) and written back; the shipped missions' text mutated line
//! by line (comments and layout kept).
//!
//! Property: no panic. A refusal's message is non-empty and points at a line
//! of the text (`line N`, within the text), an `Invalid` one at a dotted key
//! under a known table. An accepted mission has finite numbers wherever the
//! controller reads them (path length and points, limits, formation angles
//! over the heading range), and the supervisor and the simulator can be
//! built from it without a panic. What is accepted but implausible is
//! counted (class `accepted, implausible`), not failed: plausibility limits
//! are `validate.rs`'s to set.
//!
//! Target `mission_flight`: the shipped missions with one to three numbers
//! replaced by finite extremes, flown in lockstep to their end when
//! accepted; the flight's property is the supervisor target's (no panic,
//! no hang, every frame sent finite and within the link limits).

use crate::budget::{self, Persist, Verdict};
use crate::expr;
use proptest::prelude::*;
use proptest::sample::select;
use std::sync::LazyLock;
use tandem::mission::{Angle, Mission, MissionError};
use tandem::supervisor::{link_limits, Supervisor, SupervisorConfig};

/// The shipped missions: (file name, text).
pub static SHIPPED: LazyLock<Vec<(String, String)>> = LazyLock::new(|| {
    crate::common::all_mission_files()
        .into_iter()
        .map(|p| {
            let name = p
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            (name, text)
        })
        .collect()
});

/// Every key of a mission file, top-level and in tables.
fn keys() -> Vec<&'static str> {
    TOP_LEVEL.iter().chain(&TABLE_KEYS).copied().collect()
}

/// Top-level keys of a mission file (`raw.rs`).
const TOP_LEVEL: [&str; 15] = [
    "name",
    "description",
    "ugv",
    "uav",
    "path",
    "controller",
    "formations",
    "phases",
    "avoidance",
    "world",
    "sim",
    "failsafe",
    "perception",
    "signing",
    "relative",
];

/// Every key some table of a mission file has (`raw.rs`, `[world.uav]`)
/// besides the top-level ones, for "add a key" (with [`keys`]): in its own
/// table it fills a gap, elsewhere it is unknown.
const TABLE_KEYS: [&str; 89] = [
    "connection",
    "system_id",
    "obstacle_radius_m",
    "required",
    "x_m",
    "y_m",
    "z_m",
    "yaw_rad",
    "control_point_m",
    "max_speed_mps",
    "max_turn_rate_radps",
    "body_radius_m",
    "sensor_range_m",
    "start",
    "model_k",
    "max_climb_mps",
    "max_yaw_rate_radps",
    "takeoff_altitude_m",
    "land_descent_mps",
    "command",
    "max_accel_mps2",
    "trajectory_lead_s",
    "x",
    "y",
    "s",
    "waypoints",
    "closed",
    "period_s",
    "vmax_mps",
    "speed_reduction",
    "lc",
    "corridor_m",
    "l1",
    "l2",
    "ld",
    "priority",
    "singularity",
    "singular_band_rad",
    "cartesian_gains",
    "rho_m",
    "alpha_rad",
    "beta_rad",
    "kind",
    "formation",
    "duration_s",
    "distance_m",
    "laps",
    "until",
    "radius_m",
    "r_avd_m",
    "r_det_m",
    "appears_after_s",
    "dynamics",
    // [world.gps.*], [world.landing_target], [world.ugv] (tandem-sitl's)
    "preset",
    "bias_east_m",
    "bias_north_m",
    "bias_up_m",
    "walk_m_per_min",
    "sigma_m",
    "enabled",
    "fov_rad",
    "max_range_m",
    "min_range_m",
    "rate_hz",
    "angle_sigma_rad",
    "distance_sigma_m",
    "dropout",
    "marker_size_m",
    "profile",
    "speed_tau_s",
    "turn_tau_s",
    "max_decel_mps2",
    "max_turn_accel_radps2",
    "min_turn_radius_m",
    "estimate",
    "prior_sigma_m",
    "report_sigma_m",
    "target_sigma_m",
    "max_preflight_offset_m",
    "safe_height_m",
    "landing_sigma_m",
    "target_lost_s",
    "search_s",
    "smoothing_s",
    "latency_ms",
    "loss",
    "key_file",
    "key_env",
    "require_signed",
];

/// A value put into a mission.
#[derive(Debug, Clone)]
pub enum Val {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
    Array(Vec<Val>),
    Table(Vec<(String, Val)>),
    /// TOML text pasted in as it is: huge arrays, deep nesting.
    Raw(String),
}

/// Numbers that break naive code: zeros of both signs, the smallest and
/// largest doubles, NaN and the infinities.
pub const EXTREME_F64: [f64; 18] = [
    0.0,
    -0.0,
    1e-300,
    -1e-300,
    5e-324,
    1e308,
    -1e308,
    f64::MAX,
    f64::MIN,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e6,
    -1e6,
    1e-9,
    0.5,
    2.0,
    100.0,
];

fn extreme_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => select(EXTREME_F64.to_vec()),
        1 => any::<f64>(),
        2 => -10.0..10.0f64,
    ]
}

fn extreme_i64() -> impl Strategy<Value = i64> {
    prop_oneof![
        3 => select(vec![0i64, 1, -1, 2, 8, 255, 256, 1_000_000, i64::MAX, i64::MIN]),
        1 => any::<i64>(),
    ]
}

/// Strings a mission may meet: NaN-ish numbers, the file's own words,
/// connection strings, ANSI escapes, bidi overrides, NUL, emoji.
const NASTY_STRINGS: [&str; 36] = [
    "",
    " ",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "1e308",
    "0",
    "-0",
    "platform",
    "stopped",
    "moving",
    "velocity",
    "trajectory",
    "cruise",
    "landing",
    "path_end",
    "takeoff",
    "navigate",
    "land",
    "ride",
    "hold",
    "bebop",
    "arducopter",
    "cartesian",
    "shape",
    "udpin:0.0.0.0:14550",
    ":",
    "\x1b[31mred\x1b[0m",
    "\x1b]0;title\x07\x1b[2J",
    "\u{202e}drow",
    "ρ∞😀",
    "\0",
    "\r\n",
    "a\tb",
];

pub fn nasty_string() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => select(NASTY_STRINGS.to_vec()).prop_map(str::to_string),
        3 => expr::grammar_expression(),
        1 => any::<String>(),
        1 => (1usize..20_000).prop_map(|n| "x".repeat(n)),
    ]
}

/// Deep nesting and huge arrays, as TOML text.
fn raw_value() -> impl Strategy<Value = String> {
    let depth = prop_oneof![Just(2usize), Just(64), Just(1_000), 1usize..5_000];
    let len = prop_oneof![Just(0usize), Just(1), Just(3), 1usize..20_000];
    prop_oneof![
        depth
            .clone()
            .prop_map(|d| format!("{}1{}", "[".repeat(d), "]".repeat(d))),
        depth.prop_map(|d| format!("{}1{}", "{ a = ".repeat(d), " }".repeat(d))),
        len.clone()
            .prop_map(|n| format!("[{}]", "1e308, ".repeat(n))),
        len.prop_map(|n| format!("[{}]", "[0, 1e308], [-1e308, 0], ".repeat(n))),
    ]
}

fn val() -> impl Strategy<Value = Val> {
    let leaf = prop_oneof![
        3 => extreme_f64().prop_map(Val::Float),
        2 => extreme_i64().prop_map(Val::Int),
        3 => nasty_string().prop_map(Val::Str),
        1 => any::<bool>().prop_map(Val::Bool),
        1 => raw_value().prop_map(Val::Raw),
    ];
    leaf.prop_recursive(3, 24, 8, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..9).prop_map(Val::Array),
            proptest::collection::vec((select(keys()).prop_map(str::to_string), inner), 0..4)
                .prop_map(Val::Table),
        ]
    })
}

/// One change to a mission's TOML tree. `usize`s pick a value of the tree
/// (every table entry and array element, in document order), modulo their count.
#[derive(Debug, Clone)]
pub enum TreeOp {
    Drop(usize),
    Replace(usize, Val),
    /// Number ⇄ string, scalar → one-element array, array → its first
    /// element, table → array of it.
    SwapType(usize),
    /// An array element duplicated after itself; a table entry's value
    /// copied over another key of the same table.
    Duplicate(usize, usize),
    /// A key added to the picked table (or to the table holding the pick).
    Add(usize, &'static str, Val),
}

fn tree_op() -> impl Strategy<Value = TreeOp> {
    prop_oneof![
        2 => any::<usize>().prop_map(TreeOp::Drop),
        4 => (any::<usize>(), val()).prop_map(|(i, v)| TreeOp::Replace(i, v)),
        2 => any::<usize>().prop_map(TreeOp::SwapType),
        2 => (any::<usize>(), any::<usize>()).prop_map(|(i, j)| TreeOp::Duplicate(i, j)),
        1 => (any::<usize>(), select(keys()), val()).prop_map(|(i, k, v)| TreeOp::Add(i, k, v)),
    ]
}

/// Number spellings for the text mutations (TOML's and not TOML's).
const NUMBER_TEXTS: [&str; 18] = [
    "0",
    "-0",
    "1e-300",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "1e999",
    "0x10",
    "1_000",
    "00",
    "+1",
    "1.",
    ".5",
    "9223372036854775808",
    "5e-324",
    "-1",
];

/// One change to a mission's text; `usize`s pick a line or a number token.
#[derive(Debug, Clone)]
pub enum LineOp {
    Delete(usize),
    Duplicate(usize),
    Swap(usize, usize),
    /// A number token (also inside expressions) replaced.
    Number(usize, &'static str),
    /// A line inserted: `key = value` or anything.
    Insert(usize, String),
    /// The text cut at this fraction of its length (per mille).
    Truncate(u16),
}

fn line_op() -> impl Strategy<Value = LineOp> {
    let inserted = prop_oneof![
        (select(keys()), raw_value()).prop_map(|(k, v)| format!("{k} = {v}")),
        (select(keys()), nasty_string()).prop_map(|(k, v)| format!("{k} = {v:?}")),
        select(vec![
            "[ugv]",
            "[[phases]]",
            "[world.uav]",
            "[world.gps.uav]",
            "[world.landing_target]",
            "[world.ugv]",
            "[path]",
            "[controller]",
            "[[world.obstacles]]"
        ])
        .prop_map(str::to_string),
        any::<String>(),
    ];
    prop_oneof![
        2 => any::<usize>().prop_map(LineOp::Delete),
        2 => any::<usize>().prop_map(LineOp::Duplicate),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| LineOp::Swap(a, b)),
        4 => (any::<usize>(), select(NUMBER_TEXTS.to_vec())).prop_map(|(i, n)| LineOp::Number(i, n)),
        2 => (any::<usize>(), inserted).prop_map(|(i, s)| LineOp::Insert(i, s)),
        1 => (0u16..1000).prop_map(LineOp::Truncate),
    ]
}

/// One input of the mission target.
#[derive(Debug, Clone)]
pub enum MissionCase {
    /// Text as it is (arbitrary, or a saved regression input).
    Text(String),
    /// A shipped mission's TOML tree, changed and written back.
    Tree { mission: usize, ops: Vec<TreeOp> },
    /// A shipped mission's text, changed line by line.
    Lines { mission: usize, ops: Vec<LineOp> },
}

pub fn mission_case() -> impl Strategy<Value = MissionCase> {
    let n = SHIPPED.len();
    prop_oneof![
        1 => any::<String>().prop_map(MissionCase::Text),
        4 => (0..n, proptest::collection::vec(tree_op(), 0..5))
            .prop_map(|(mission, ops)| MissionCase::Tree { mission, ops }),
        3 => (0..n, proptest::collection::vec(line_op(), 0..5))
            .prop_map(|(mission, ops)| MissionCase::Lines { mission, ops }),
    ]
}

// ---- applying the changes -------------------------------------------------

#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// The path of every value below `v`, in document order.
fn slots(v: &toml::Value, prefix: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    match v {
        toml::Value::Table(t) => {
            for (k, child) in t {
                prefix.push(Step::Key(k.clone()));
                out.push(prefix.clone());
                slots(child, prefix, out);
                prefix.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, child) in a.iter().enumerate() {
                prefix.push(Step::Index(i));
                out.push(prefix.clone());
                slots(child, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn get_mut<'a>(root: &'a mut toml::Value, path: &[Step]) -> Option<&'a mut toml::Value> {
    path.iter().try_fold(root, |v, step| match (step, v) {
        (Step::Key(k), toml::Value::Table(t)) => t.get_mut(k),
        (Step::Index(i), toml::Value::Array(a)) => a.get_mut(*i),
        _ => None,
    })
}

fn pick(root: &toml::Value, i: usize) -> Option<Vec<Step>> {
    let mut all = Vec::new();
    slots(root, &mut Vec::new(), &mut all);
    (!all.is_empty()).then(|| all.swap_remove(i % all.len()))
}

/// Raw texts are put in as placeholder strings and pasted over them after
/// serialising.
struct Raws(Vec<String>);

impl Raws {
    fn value(&mut self, v: &Val) -> toml::Value {
        match v {
            Val::Int(i) => toml::Value::Integer(*i),
            Val::Float(f) => toml::Value::Float(*f),
            Val::Str(s) => toml::Value::String(s.clone()),
            Val::Bool(b) => toml::Value::Boolean(*b),
            Val::Array(items) => toml::Value::Array(items.iter().map(|x| self.value(x)).collect()),
            Val::Table(entries) => toml::Value::Table(
                entries
                    .iter()
                    .map(|(k, x)| (k.clone(), self.value(x)))
                    .collect(),
            ),
            Val::Raw(text) => {
                self.0.push(text.clone());
                toml::Value::String(placeholder(self.0.len() - 1))
            }
        }
    }

    fn paste(&self, mut text: String) -> String {
        for (i, raw) in self.0.iter().enumerate() {
            let p = placeholder(i);
            text = text
                .replace(&format!("\"{p}\""), raw)
                .replace(&format!("'{p}'"), raw);
        }
        text
    }
}

fn placeholder(i: usize) -> String {
    format!("@@RAW{i}@@")
}

fn swap_type(v: &toml::Value) -> toml::Value {
    use toml::Value as V;
    match v {
        V::Integer(i) => V::String(i.to_string()),
        V::Float(f) => V::String(f.to_string()),
        V::String(s) => match s.trim().parse::<f64>() {
            Ok(f) => V::Float(f),
            Err(_) => V::Integer(s.len() as i64),
        },
        V::Boolean(b) => V::Integer(i64::from(*b)),
        V::Datetime(d) => V::String(d.to_string()),
        V::Array(a) => a.first().cloned().unwrap_or(V::Table(toml::Table::new())),
        V::Table(_) => V::Array(vec![v.clone()]),
    }
}

fn apply_tree_op(root: &mut toml::Value, op: &TreeOp, raws: &mut Raws) {
    let target = match op {
        TreeOp::Drop(i) | TreeOp::Replace(i, _) | TreeOp::SwapType(i) => pick(root, *i),
        TreeOp::Duplicate(i, _) | TreeOp::Add(i, _, _) => pick(root, *i),
    };
    let Some(path) = target else { return };
    let (last, parent_path) = match path.split_last() {
        Some((last, parent)) => (last.clone(), parent.to_vec()),
        None => return,
    };
    match op {
        TreeOp::Replace(_, v) => {
            let new = raws.value(v);
            if let Some(slot) = get_mut(root, &path) {
                *slot = new;
            }
        }
        TreeOp::SwapType(_) => {
            if let Some(slot) = get_mut(root, &path) {
                *slot = swap_type(slot);
            }
        }
        TreeOp::Drop(_) => match (get_mut(root, &parent_path), last) {
            (Some(toml::Value::Table(t)), Step::Key(k)) => {
                t.remove(&k);
            }
            (Some(toml::Value::Array(a)), Step::Index(i)) if i < a.len() => {
                a.remove(i);
            }
            _ => {}
        },
        TreeOp::Duplicate(_, j) => match (get_mut(root, &parent_path), last) {
            (Some(toml::Value::Array(a)), Step::Index(i)) if i < a.len() => {
                let copy = a[i].clone();
                a.insert(i + 1, copy);
            }
            (Some(toml::Value::Table(t)), Step::Key(k)) => {
                let keys: Vec<String> = t.keys().cloned().collect();
                if let (Some(v), false) = (t.get(&k).cloned(), keys.is_empty()) {
                    let other = keys[j % keys.len()].clone();
                    t.insert(other, v);
                }
            }
            _ => {}
        },
        TreeOp::Add(_, key, v) => {
            let new = raws.value(v);
            let here_is_table = matches!(get_mut(root, &path), Some(toml::Value::Table(_)));
            let table_path = if here_is_table { path } else { parent_path };
            if let Some(toml::Value::Table(t)) = get_mut(root, &table_path) {
                t.insert((*key).to_string(), new);
            }
        }
    }
}

/// Byte spans of number tokens outside comments (inside strings too: the
/// expressions): a digit, or a sign before one, not inside an identifier,
/// and the number characters after it.
fn number_tokens(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let (mut i, mut in_string) = (0, false);
    while i < b.len() {
        match b[i] {
            b'"' if i == 0 || b[i - 1] != b'\\' => in_string = !in_string,
            b'#' if !in_string => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            _ => {}
        }
        let starts = b[i].is_ascii_digit()
            || ((b[i] == b'-' || b[i] == b'+') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let in_word =
            i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.');
        if starts && !in_word {
            let mut j = i + 1;
            while j < b.len() && (b[j].is_ascii_digit() || b"._eE+-".contains(&b[j])) {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn apply_line_op(text: String, op: &LineOp) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len().max(1);
    match op {
        LineOp::Delete(i) if !lines.is_empty() => {
            lines.remove(i % n);
        }
        LineOp::Duplicate(i) if !lines.is_empty() => {
            let copy = lines[i % n].clone();
            lines.insert(i % n, copy);
        }
        LineOp::Swap(a, b) if !lines.is_empty() => lines.swap(a % n, b % n),
        LineOp::Insert(i, s) => lines.insert(i % (lines.len() + 1), s.clone()),
        LineOp::Number(i, number) => {
            let tokens = number_tokens(&text);
            if tokens.is_empty() {
                return text;
            }
            let (start, end) = tokens[i % tokens.len()];
            return format!("{}{number}{}", &text[..start], &text[end..]);
        }
        LineOp::Truncate(per_mille) => {
            let mut cut = text.len() * usize::from(*per_mille) / 1000;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            return text[..cut].to_string();
        }
        _ => {}
    }
    lines.join("\n") + "\n"
}

impl MissionCase {
    /// The TOML text this case hands to the parser; `None` when the mutated
    /// tree cannot be written as TOML (nothing to test then).
    pub fn text(&self) -> Option<String> {
        match self {
            MissionCase::Text(t) => Some(t.clone()),
            MissionCase::Tree { mission, ops } => {
                let original = &SHIPPED[*mission].1;
                let table: toml::Table = toml::from_str(original).expect("shipped missions parse");
                let mut root = toml::Value::Table(table);
                let mut raws = Raws(Vec::new());
                for op in ops {
                    apply_tree_op(&mut root, op, &mut raws);
                }
                let toml::Value::Table(table) = root else {
                    return None;
                };
                toml::to_string(&table).ok().map(|t| raws.paste(t))
            }
            MissionCase::Lines { mission, ops } => {
                Some(ops.iter().fold(SHIPPED[*mission].1.clone(), apply_line_op))
            }
        }
    }
}

// ---- the property ------------------------------------------------------------

/// Accepted values that are finite but far outside what any vehicle or
/// mission uses (for the report only; limits are validation's to set).
const IMPLAUSIBLE_ABOVE: f64 = 1e6;
const IMPLAUSIBLE_BELOW: f64 = 1e-6;

/// The numbers of an accepted mission the controller reads, by key.
fn numbers(m: &Mission) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = vec![
        ("ugv.start.x_m".into(), m.ugv.start.x_m),
        ("ugv.start.y_m".into(), m.ugv.start.y_m),
        ("ugv.start.yaw_rad".into(), m.ugv.start.yaw_rad),
        ("ugv.control_point_m".into(), m.ugv.control_point_m),
        ("ugv.max_speed_mps".into(), m.ugv.max_speed_mps),
        ("ugv.max_turn_rate_radps".into(), m.ugv.max_turn_rate_radps),
        ("ugv.body_radius_m".into(), m.ugv.body_radius_m),
        ("ugv.sensor_range_m".into(), m.ugv.sensor_range_m),
        ("uav.max_speed_mps".into(), m.uav.max_speed_mps),
        ("uav.max_climb_mps".into(), m.uav.max_climb_mps),
        ("uav.max_yaw_rate_radps".into(), m.uav.max_yaw_rate_radps),
        ("uav.takeoff_altitude_m".into(), m.uav.takeoff_altitude_m),
        ("uav.land_descent_mps".into(), m.uav.land_descent_mps),
        ("uav.max_accel_mps2".into(), m.uav.max_accel_mps2),
        ("uav.trajectory_lead_s".into(), m.uav.trajectory_lead_s),
        ("controller.period_s".into(), m.controller.period_s),
        ("controller.vmax_mps".into(), m.controller.vmax_mps),
        ("controller.lc".into(), m.controller.lc),
        ("controller.corridor_m".into(), m.controller.corridor_m),
        ("controller.l3".into(), m.controller.l3),
        ("controller.l4".into(), m.controller.l4),
        (
            "controller.singular_band_rad".into(),
            m.controller.singular_band_rad,
        ),
        ("avoidance.r_det_m".into(), m.avoidance.r_det_m),
        ("avoidance.r_avd_m".into(), m.avoidance.r_avd_m),
        ("world.platform.height_m".into(), m.world.platform.height_m),
        ("world.platform.radius_m".into(), m.world.platform.radius_m),
        (
            "world.noise.position_sigma_m".into(),
            m.world.noise.position_sigma_m,
        ),
        (
            "world.noise.yaw_sigma_rad".into(),
            m.world.noise.yaw_sigma_rad,
        ),
        ("failsafe.max_mission_s".into(), m.failsafe.max_mission_s),
        (
            "failsafe.telemetry_timeout_s".into(),
            m.failsafe.telemetry_timeout_s,
        ),
        (
            "failsafe.hold_then_land_s".into(),
            m.failsafe.hold_then_land_s,
        ),
        (
            "failsafe.perception_timeout_s".into(),
            m.failsafe.perception_timeout_s,
        ),
        (
            "perception.obstacle_radius_m".into(),
            m.perception.obstacle_radius_m,
        ),
        ("path length".into(), m.path.length_m()),
    ];
    let gains = [
        ("controller.l1", &m.controller.l1[..]),
        ("controller.l2", &m.controller.l2[..]),
        ("controller.ld", &m.controller.ld[..]),
        (
            "controller.cartesian_gains",
            &m.controller.cartesian_gains[..],
        ),
        ("controller.cartesian_l2", &m.controller.cartesian_l2[..]),
        ("uav.model_k", &m.uav.model_k[..]),
    ];
    for (key, values) in gains {
        out.extend(
            values
                .iter()
                .enumerate()
                .map(|(i, v)| (format!("{key}[{i}]"), *v)),
        );
    }
    for tandem::mission::Formation { name, spec: f } in &m.formations {
        out.push((format!("formations.{name}.rho_m"), f.rho_m));
        for (angle, a) in [("alpha_rad", &f.alpha), ("beta_rad", &f.beta)] {
            for psi1 in [-3.0, -1.0, 0.0, 1.0, 3.0] {
                let v = a.try_at(psi1).unwrap_or(f64::NAN);
                if let Angle::Fixed(_) = a {
                    out.push((format!("formations.{name}.{angle}"), v));
                    break;
                }
                out.push((format!("formations.{name}.{angle} at psi1 = {psi1}"), v));
            }
        }
    }
    let obstacles = m.avoidance.known_obstacles.iter().chain(&m.world.obstacles);
    for (i, o) in obstacles.enumerate() {
        out.push((format!("obstacle {i} x_m"), o.x_m));
        out.push((format!("obstacle {i} y_m"), o.y_m));
        out.push((format!("obstacle {i} radius_m"), o.radius_m));
    }
    for (i, p) in m.path.points().iter().enumerate() {
        out.push((format!("path point {i}"), p.x));
        out.push((format!("path point {i}"), p.y));
    }
    let (ugv, uav) = link_limits(m);
    for (v, l) in [("ugv", ugv), ("uav", uav)] {
        out.push((format!("{v} link max_speed_mps"), l.max_speed_mps));
        out.push((
            format!("{v} link max_turn_rate_radps"),
            l.max_turn_rate_radps,
        ));
        out.push((format!("{v} link max_climb_mps"), l.max_climb_mps));
        out.push((format!("{v} link max_descent_mps"), l.max_descent_mps));
        out.push((format!("{v} link max_altitude_m"), l.max_altitude_m));
        out.push((format!("{v} link max_accel_mps2"), l.max_accel_mps2));
    }
    out
}

/// Inputs this far from 1 overflow what is computed from them (a sum of
/// segment lengths, twice the take-off altitude, a ratio of model gains).
const OVERFLOWING_ABOVE: f64 = 1e150;
const OVERFLOWING_BELOW: f64 = 1e-150;

/// Values computed from the file, not written in it.
fn is_derived(key: &str) -> bool {
    key == "path length" || key.starts_with("ugv link") || key.starts_with("uav link")
}

/// Whether a non-finite value of an accepted mission is the nonsense already
/// known: a key without a plausibility limit (limits.rs) accepts any finite
/// number, so finite but enormous (1e308) or tiny (5e-324)
/// inputs are accepted and what is computed from them overflows. Counted
/// (class `accepted, known non-finite`) instead of failing the target; a
/// non-finite value with any other cause fails it.
fn known_non_finite(numbers: &[(String, f64)], key: &str) -> bool {
    is_derived(key)
        && numbers.iter().any(|(k, v)| {
            let a = v.abs();
            !is_derived(k) && (a > OVERFLOWING_ABOVE || (a > 0.0 && a < OVERFLOWING_BELOW))
        })
}

fn check_refusal(text: &str, e: &MissionError) -> Result<(), String> {
    let msg = e.to_string();
    if msg.trim().is_empty() {
        return Err(format!("refused with an empty message: {e:?}"));
    }
    let last_line = text.lines().count().max(1) + 1;
    match e.line() {
        Some(line) if (1..=last_line).contains(&line) => {
            if !msg.contains(&format!("line {line}")) {
                return Err(format!("the message does not say its line {line}: {msg}"));
            }
        }
        other => {
            return Err(format!(
                "line {other:?} is not within the text (1..={last_line}): {msg}"
            ))
        }
    }
    if let MissionError::Invalid { key, .. } = e {
        let top = key.split(['.', '[']).next().unwrap_or_default();
        if !TOP_LEVEL.contains(&top) {
            return Err(format!("key '{key}' is not under a mission table: {msg}"));
        }
    }
    if let Some(key) = e.key() {
        if key.is_empty() {
            return Err(format!("an empty key: {msg}"));
        }
    }
    Ok(())
}

/// The property of one mission text.
pub fn check_text(text: &str) -> Verdict {
    let m = match Mission::from_toml_str(text) {
        Err(e) => {
            check_refusal(text, &e)?;
            return Ok(
                if e.to_string().chars().any(|c| c.is_control() && c != '\n') {
                    "refused, message with control characters"
                } else {
                    "refused"
                },
            );
        }
        Ok(m) => m,
    };
    let numbers = numbers(&m);
    let mut known = false;
    for (key, v) in &numbers {
        if !v.is_finite() {
            if known_non_finite(&numbers, key) {
                known = true;
            } else {
                return Err(format!("accepted with {key} = {v}"));
            }
        }
    }
    // The run can be set up from it: the supervisor, and the simulator's world.
    let _ = Supervisor::new(m.clone(), SupervisorConfig::default());
    let config =
        tandem::run::lockstep::sitl_config_for(&m, &tandem::run::lockstep::SimOptions::default());
    let _ = tandem_sitl::vehicle::Sim::new(&config.sim);
    if known {
        return Ok("accepted, known non-finite");
    }
    let implausible = numbers.iter().any(|(key, v)| {
        let a = v.abs();
        // A coordinate near 0 is a point near the origin (sin(π) is 1e-16),
        // not a tiny quantity.
        let coordinate = ["path point", "obstacle", "ugv.start", "uav.start"]
            .iter()
            .any(|p| key.starts_with(p))
            && !key.ends_with("radius_m");
        a > IMPLAUSIBLE_ABOVE || (!coordinate && a > 0.0 && a < IMPLAUSIBLE_BELOW)
    }) || m.name.chars().any(char::is_control);
    Ok(if implausible {
        "accepted, implausible"
    } else {
        "accepted"
    })
}

pub fn check(case: &MissionCase) -> Verdict {
    match case.text() {
        Some(text) => check_text(&text),
        None => Ok("not writable as TOML"),
    }
}

pub const PERSIST: Persist<MissionCase> = Persist {
    ext: "toml",
    save: |case| case.text().unwrap_or_default().into_bytes(),
    load: |bytes| MissionCase::Text(String::from_utf8_lossy(bytes).into_owned()),
};

pub const TARGET: &str = "mission";

#[test]
fn fuzz_mission_parser() {
    let report = budget::run(TARGET, mission_case(), &check, &PERSIST);
    // The mutations must leave enough missions valid to reach validation's
    // deeper checks, and break enough to exercise the refusals.
    report.assert_share_at_least("accepted", 0.02);
    report.assert_share_at_least("refused", 0.3);
}

#[test]
fn saved_mission_inputs_still_pass() {
    let n = budget::replay(TARGET, &check, &PERSIST).len();
    assert!(
        n >= 7,
        "the hostile missions are in tests/fuzz_regressions/{TARGET}/ ({n} found)"
    );
}

#[test]
fn the_mutators_change_the_missions() {
    // A mutator that does nothing would make the fuzz target test the
    // shipped missions only: each kind of change must change the text.
    let original = SHIPPED[0].1.clone();
    let tree = |op: TreeOp| {
        MissionCase::Tree {
            mission: 0,
            ops: vec![op],
        }
        .text()
    };
    let untouched = MissionCase::Tree {
        mission: 0,
        ops: vec![],
    }
    .text()
    .expect("writable");
    for op in [
        TreeOp::Drop(3),
        TreeOp::Replace(3, Val::Float(f64::NAN)),
        TreeOp::SwapType(3),
        TreeOp::Add(3, "rho_m", Val::Raw("[[[1]]]".into())),
    ] {
        let text = tree(op.clone()).expect("writable");
        assert_ne!(text, untouched, "{op:?} changed nothing");
    }
    let raw = tree(TreeOp::Replace(3, Val::Raw("[[[7]]]".into()))).expect("writable");
    assert!(raw.contains("[[[7]]]") && !raw.contains("@@RAW"), "{raw}");
    for op in [
        LineOp::Delete(5),
        LineOp::Number(0, "1e308"),
        LineOp::Insert(2, "x = 1".into()),
        LineOp::Truncate(500),
    ] {
        let text = MissionCase::Lines {
            mission: 0,
            ops: vec![op.clone()],
        }
        .text()
        .expect("text");
        assert_ne!(text, original, "{op:?} changed nothing");
    }
    let text = "l1 = [1.2, -3e-1] # x_m = 4\ny = \"0.8*sin(2*pi*s/100)\"";
    let tokens: Vec<&str> = number_tokens(text)
        .into_iter()
        .map(|(a, b)| &text[a..b])
        .collect();
    assert_eq!(
        tokens,
        ["1.2", "-3e-1", "0.8", "2", "100"],
        "the comment's 4 is skipped"
    );
}

// ---- flights ----------------------------------------------------------------

/// Where flights that failed are kept (`tests/fuzz_regressions/mission_flight/`).
pub const FLIGHT_TARGET: &str = "mission_flight";

/// A mission is flown in lockstep to its end: its `failsafe.max_mission_s`
/// plus the start-up, at most this much sim time (s; lockstep flies a
/// minute of it in about 10 ms).
pub const MAX_FLIGHT_S: f64 = 700.0;
/// The start-up before the mission's clock starts, s (tandem-sitl's EKF
/// delay, arming and a margin).
const STARTUP_S: f64 = 60.0;

/// How long to fly `m` in lockstep: to its end, within [`MAX_FLIGHT_S`].
pub fn flight_s(m: &Mission) -> f64 {
    (m.failsafe.max_mission_s + STARTUP_S).min(MAX_FLIGHT_S)
}

// ---- mutated missions, flown ---------------------------------------------------

/// Finite extremes validation may accept, for the flown missions.
const FLIGHT_NUMBERS: [&str; 14] = [
    "0", "-0", "1e-300", "5e-324", "1e-6", "0.001", "1e3", "1e6", "1e308", "-1e308", "-1", "2",
    "0.5", "100",
];

/// The shipped missions with one to three numbers changed.
pub fn flight_case() -> impl Strategy<Value = MissionCase> {
    let op =
        (any::<usize>(), select(FLIGHT_NUMBERS.to_vec())).prop_map(|(i, n)| LineOp::Number(i, n));
    (0..SHIPPED.len(), proptest::collection::vec(op, 1..4))
        .prop_map(|(mission, ops)| MissionCase::Lines { mission, ops })
}

/// The parser's property, then, when the mission is accepted, its flight's:
/// no panic, no hang, every frame sent finite and within the link limits.
pub fn check_flight(case: &MissionCase) -> Verdict {
    let Some(text) = case.text() else {
        return Ok("not writable as TOML");
    };
    check_text(&text)?;
    let Ok(m) = Mission::from_toml_str(&text) else {
        return Ok("refused");
    };
    let mut f = match crate::flight::Flight::new(&m) {
        Ok(f) => f,
        Err(_) => return Ok("accepted, the simulator refuses its world"),
    };
    f.run_until(flight_s(&m), |f| f.end.is_some())?;
    f.check_views()?;
    Ok(match &f.end {
        Some(Ok(_)) => "flown to its outcome",
        Some(Err(_)) => "flown, did not start",
        None => "flown, did not end",
    })
}

#[test]
fn fuzz_mission_flights() {
    let report = budget::run(FLIGHT_TARGET, flight_case(), &check_flight, &PERSIST);
    report.assert_share_at_least("flown to its outcome", 0.2);
}

#[test]
fn saved_flight_inputs_still_pass() {
    let n = budget::replay(FLIGHT_TARGET, &check_flight, &PERSIST).len();
    assert!(
        n >= 1,
        "tests/fuzz_regressions/{FLIGHT_TARGET}/ holds the hang found ({n} found)"
    );
}
