//! An obstacle's motion keys read into the [`Motion`] the world runs: the
//! one reader of them, for tandem-sitl's own mission-file reader and for
//! tandem's mission validation.
//!
//! In: the keys as written ([`MotionKeys`]), the prefix that names the
//! obstacle in errors (`world.obstacles[2]`) and its start point (x_m, y_m).
//! Out: a [`Motion`], or a [`ConfigError::Motion`] with the full key
//! (`world.obstacles[2].walk_area_m`), the key by type ([`MotionField`]) and
//! a message that says what is wrong and what to write.
//!
//! The keys, by kind (`motion`, typed [`MotionName`]):
//! - `"static"` (default): it stands; no other motion key is allowed;
//! - `"line"`: `velocity_mps = [east, north]` (required), from the start point;
//! - `"loop"`: `waypoints = [[x, y], ...]` (at least one) and `speed_mps`,
//!   round start → waypoints → start;
//! - `"walk"`: `speed_mps` and `walk_area_m = [x_min, y_min, x_max, y_max]`
//!   (holding the start point), `walk_leg_s` (mean leg, default
//!   [`DEFAULT_WALK_LEG_S`]) and `walk_seed` (default: from the run's seed);
//! - every moving kind: `start_after_s` (mission time it starts, default 0),
//!   `start_jitter_s` (a seeded extra delay in [0, it], default 0) and
//!   `gives_way` (it stops for the rover close ahead, then walks round it;
//!   default false).
//!
//! The limits are the constants below, each with its unit, so tandem's key
//! table can quote them. Which kinds take a key is [`MotionField::kinds`].
//!
//! Known limitations: numbers arrive as `f64` (the caller's deserializer
//! turns a TOML integer into one); the track is built once with seed 0 to
//! check what only the whole motion tells (a walk's start inside its area,
//! a loop of some length), so a walk's legs are computed one extra time.

use std::fmt;

use nalgebra::Vector2;
use serde::Deserialize;

use crate::config::ConfigError;
use crate::physics::motion::{Motion, MotionKind, Track, WalkArea};
use crate::physics::PhysicsError;

/// Fastest an obstacle moves, m/s (a running person, a slow cart): a
/// line's speed |`velocity_mps`| and a loop's or walk's `speed_mps`.
pub const MAX_OBSTACLE_SPEED_MPS: f64 = 10.0;
/// Farthest a waypoint or a walk area's border lies from the origin, on
/// each axis, m (a local mission, as tandem's `MAX_EXTENT_M`).
pub const MAX_OBSTACLE_EXTENT_M: f64 = 10_000.0;
/// Latest `start_after_s`, s of mission time (a day).
pub const MAX_START_AFTER_S: f64 = 86_400.0;
/// Largest `start_jitter_s`, s (a day).
pub const MAX_START_JITTER_S: f64 = 86_400.0;
// Shortest mean walk leg, s: the physics bounds the legs it precomputes by it.
pub use crate::physics::motion::MIN_WALK_LEG_S;
/// Longest mean walk leg (`walk_leg_s`), s.
pub const MAX_WALK_LEG_S: f64 = 3_600.0;
/// Mean walk leg when `walk_leg_s` is not given, s: a person ambling.
pub const DEFAULT_WALK_LEG_S: f64 = 5.0;

/// An obstacle's motion keys as written in the mission file, unchecked
/// (units as in the key names; positions world ENU, m).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct MotionKeys {
    /// `"static"` (default), `"line"`, `"loop"` or `"walk"`.
    pub motion: Option<String>,
    /// Line: [east, north], m/s.
    pub velocity_mps: Option<Vec<f64>>,
    /// Loop: [[x, y], ...], m.
    pub waypoints: Option<Vec<Vec<f64>>>,
    /// Loop and walk: m/s.
    pub speed_mps: Option<f64>,
    /// Walk: the mean leg between random turns, s.
    pub walk_leg_s: Option<f64>,
    /// Walk: [x_min, y_min, x_max, y_max], m.
    pub walk_area_m: Option<Vec<f64>>,
    /// Walk: the seed of its legs and its start jitter (≥ 0).
    pub walk_seed: Option<i64>,
    /// Every moving kind: mission time the motion starts, s.
    pub start_after_s: Option<f64>,
    /// Every moving kind: the largest seeded extra start delay, s.
    pub start_jitter_s: Option<f64>,
    /// Every moving kind: it gives way to the rover.
    pub gives_way: Option<bool>,
}

/// The kind of motion named by `motion = "..."`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MotionName {
    Static,
    Line,
    Loop,
    Walk,
}

impl MotionName {
    pub const ALL: [MotionName; 4] = [Self::Static, Self::Line, Self::Loop, Self::Walk];

    /// How the mission file writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Static => "static",
            Self::Line => "line",
            Self::Loop => "loop",
            Self::Walk => "walk",
        }
    }

    /// The kind of a motion.
    pub fn of(kind: &MotionKind) -> MotionName {
        match kind {
            MotionKind::Static => Self::Static,
            MotionKind::Line { .. } => Self::Line,
            MotionKind::Loop { .. } => Self::Loop,
            MotionKind::Walk { .. } => Self::Walk,
        }
    }

    /// The one place the text of `motion = "..."` is read.
    fn parse(text: &str) -> Option<MotionName> {
        Self::ALL.into_iter().find(|name| name.as_str() == text)
    }
}

impl fmt::Display for MotionName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One motion key of an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MotionField {
    Motion,
    VelocityMps,
    Waypoints,
    SpeedMps,
    WalkLegS,
    WalkAreaM,
    WalkSeed,
    StartAfterS,
    StartJitterS,
    GivesWay,
}

/// The kinds that move.
const MOVING: &[MotionName] = &[MotionName::Line, MotionName::Loop, MotionName::Walk];

impl MotionField {
    pub const ALL: [MotionField; 10] = [
        Self::Motion,
        Self::VelocityMps,
        Self::Waypoints,
        Self::SpeedMps,
        Self::WalkLegS,
        Self::WalkAreaM,
        Self::WalkSeed,
        Self::StartAfterS,
        Self::StartJitterS,
        Self::GivesWay,
    ];

    /// The key as the mission file writes it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Motion => "motion",
            Self::VelocityMps => "velocity_mps",
            Self::Waypoints => "waypoints",
            Self::SpeedMps => "speed_mps",
            Self::WalkLegS => "walk_leg_s",
            Self::WalkAreaM => "walk_area_m",
            Self::WalkSeed => "walk_seed",
            Self::StartAfterS => "start_after_s",
            Self::StartJitterS => "start_jitter_s",
            Self::GivesWay => "gives_way",
        }
    }

    /// The kinds that take the key; any other kind refuses it.
    pub fn kinds(self) -> &'static [MotionName] {
        match self {
            Self::Motion => &MotionName::ALL,
            Self::VelocityMps => &[MotionName::Line],
            Self::Waypoints => &[MotionName::Loop],
            Self::SpeedMps => &[MotionName::Loop, MotionName::Walk],
            Self::WalkLegS | Self::WalkAreaM | Self::WalkSeed => &[MotionName::Walk],
            Self::StartAfterS | Self::StartJitterS | Self::GivesWay => MOVING,
        }
    }

    /// What to write as its value.
    pub fn form(self) -> &'static str {
        match self {
            Self::Motion => "\"static\", \"line\", \"loop\" or \"walk\"",
            Self::VelocityMps => "[east_mps, north_mps]",
            Self::Waypoints => "[[x_m, y_m], ...]",
            Self::SpeedMps => "<m/s>",
            Self::WalkLegS | Self::StartAfterS | Self::StartJitterS => "<s>",
            Self::WalkAreaM => "[x_min, y_min, x_max, y_max]",
            Self::WalkSeed => "<integer ≥ 0>",
            Self::GivesWay => "true or false",
        }
    }

    fn is_given(self, keys: &MotionKeys) -> bool {
        match self {
            Self::Motion => keys.motion.is_some(),
            Self::VelocityMps => keys.velocity_mps.is_some(),
            Self::Waypoints => keys.waypoints.is_some(),
            Self::SpeedMps => keys.speed_mps.is_some(),
            Self::WalkLegS => keys.walk_leg_s.is_some(),
            Self::WalkAreaM => keys.walk_area_m.is_some(),
            Self::WalkSeed => keys.walk_seed.is_some(),
            Self::StartAfterS => keys.start_after_s.is_some(),
            Self::StartJitterS => keys.start_jitter_s.is_some(),
            Self::GivesWay => keys.gives_way.is_some(),
        }
    }
}

impl fmt::Display for MotionField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An obstacle's motion from its keys; `prefix` names the obstacle in
/// errors (`world.obstacles[2]`), `start_m` is its (x_m, y_m).
///
/// Refused, each as a [`ConfigError::Motion`] naming the key: an unknown
/// kind; a key of another kind (naming the kinds that take it); a missing
/// required key (with the form to write); a list of the wrong length or
/// with a non-finite number; a value beyond the limits above; a negative
/// seed; a walk whose area is inverted or does not hold the start point; a
/// loop of no length. A non-finite start point is a
/// [`ConfigError::WorldKey`] at `prefix.x_m` / `prefix.y_m`.
pub fn read_motion(
    prefix: &str,
    keys: &MotionKeys,
    start_m: [f64; 2],
) -> Result<Motion, ConfigError> {
    let at = At { prefix };
    for (name, v) in [("x_m", start_m[0]), ("y_m", start_m[1])] {
        if !v.is_finite() {
            return Err(ConfigError::WorldKey {
                key: at.key(name),
                message: format!("is {}; give a finite number of metres", number(v)),
            });
        }
    }
    let name = match &keys.motion {
        None => MotionName::Static,
        Some(text) => MotionName::parse(text).ok_or_else(|| {
            at.error(
                MotionField::Motion,
                format!("is {text:?}; write {}", MotionField::Motion.form()),
            )
        })?,
    };
    if let Some(field) = MotionField::ALL
        .into_iter()
        .find(|f| f.is_given(keys) && !f.kinds().contains(&name))
    {
        let takers: Vec<String> = field.kinds().iter().map(|k| format!("\"{k}\"")).collect();
        return Err(at.error(
            field,
            format!(
                "is a key of motion = {}, not of motion = \"{name}\": remove it or change the motion",
                takers.join(" or ")
            ),
        ));
    }
    let required = |field: MotionField| {
        at.error(
            field,
            format!(
                "is missing: motion = \"{name}\" needs `{field} = {}`",
                field.form()
            ),
        )
    };
    let speed = || -> Result<f64, ConfigError> {
        let v = keys
            .speed_mps
            .ok_or_else(|| required(MotionField::SpeedMps))?;
        if v.is_finite() && v > 0.0 && v <= MAX_OBSTACLE_SPEED_MPS {
            Ok(v)
        } else {
            Err(at.error(
                MotionField::SpeedMps,
                format!(
                    "is {} m/s; give a speed above 0 and at most {MAX_OBSTACLE_SPEED_MPS} m/s",
                    number(v)
                ),
            ))
        }
    };
    let kind = match name {
        MotionName::Static => MotionKind::Static,
        MotionName::Line => {
            let field = MotionField::VelocityMps;
            let v = keys
                .velocity_mps
                .as_deref()
                .ok_or_else(|| required(field))?;
            let [east, north] = at.numbers(field, None, v, field.form())?;
            let speed_mps = east.hypot(north);
            if speed_mps > MAX_OBSTACLE_SPEED_MPS {
                return Err(at.error(
                    field,
                    format!(
                        "is {}, {} m/s fast: an obstacle moves at most {MAX_OBSTACLE_SPEED_MPS} m/s; give a slower velocity",
                        list(v),
                        number(speed_mps)
                    ),
                ));
            }
            MotionKind::Line {
                velocity_mps: Vector2::new(east, north),
            }
        }
        MotionName::Loop => {
            let field = MotionField::Waypoints;
            let given = keys.waypoints.as_ref().ok_or_else(|| required(field))?;
            if given.is_empty() {
                return Err(at.error(
                    field,
                    "is empty: a loop needs at least one waypoint [x_m, y_m] (one is a back-and-forth)"
                        .into(),
                ));
            }
            let waypoints_m = given
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    let [x, y] = at.numbers(field, Some(i), w, "[x_m, y_m]")?;
                    Ok(Vector2::new(x, y))
                })
                .collect::<Result<Vec<_>, ConfigError>>()?;
            MotionKind::Loop {
                waypoints_m,
                speed_mps: speed()?,
            }
        }
        MotionName::Walk => {
            let field = MotionField::WalkAreaM;
            let a = keys.walk_area_m.as_deref().ok_or_else(|| required(field))?;
            let [x_min, y_min, x_max, y_max] = at.numbers(field, None, a, field.form())?;
            let leg_mean_s = at.within(
                MotionField::WalkLegS,
                keys.walk_leg_s.unwrap_or(DEFAULT_WALK_LEG_S),
                MIN_WALK_LEG_S,
                MAX_WALK_LEG_S,
                "s",
            )?;
            MotionKind::Walk {
                speed_mps: speed()?,
                leg_mean_s,
                area: WalkArea {
                    min_m: Vector2::new(x_min, y_min),
                    max_m: Vector2::new(x_max, y_max),
                },
            }
        }
    };
    let seed = match keys.walk_seed {
        None => None,
        Some(s) => Some(u64::try_from(s).map_err(|_| {
            at.error(
                MotionField::WalkSeed,
                format!("is {s}; give a seed of 0 or more"),
            )
        })?),
    };
    let motion = Motion {
        kind,
        start_after_s: at.within(
            MotionField::StartAfterS,
            keys.start_after_s.unwrap_or(0.0),
            0.0,
            MAX_START_AFTER_S,
            "s",
        )?,
        start_jitter_s: at.within(
            MotionField::StartJitterS,
            keys.start_jitter_s.unwrap_or(0.0),
            0.0,
            MAX_START_JITTER_S,
            "s",
        )?,
        seed,
        gives_way: keys.gives_way.unwrap_or(false),
    };
    // What only the whole motion tells (a walk's area in order and holding
    // the start, a loop of some length) is the track's own check, as the
    // world will build it; its error is put on the key that causes it.
    Track::new(Vector2::new(start_m[0], start_m[1]), &motion, 0, 0).map_err(|e| {
        let field = match name {
            MotionName::Walk => MotionField::WalkAreaM,
            MotionName::Loop => MotionField::Waypoints,
            MotionName::Static | MotionName::Line => MotionField::Motion,
        };
        let message = match (&e, name) {
            (PhysicsError::Inconsistent { why, .. }, _) => why.to_string(),
            (PhysicsError::NotPositive { .. }, MotionName::Loop) => {
                "the loop has no length: give a waypoint away from (x_m, y_m)".to_string()
            }
            (other, _) => other.to_string(),
        };
        at.error(field, message)
    })?;
    Ok(motion)
}

/// Builds the errors of one obstacle's keys.
struct At<'a> {
    prefix: &'a str,
}

impl At<'_> {
    fn key(&self, name: &str) -> String {
        if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.prefix)
        }
    }

    fn error(&self, field: MotionField, message: String) -> ConfigError {
        self.error_at(field, None, message)
    }

    fn error_at(
        &self,
        field: MotionField,
        waypoint: Option<usize>,
        message: String,
    ) -> ConfigError {
        let key = match waypoint {
            None => self.key(field.name()),
            Some(i) => self.key(&format!("{}[{i}]", field.name())),
        };
        ConfigError::Motion {
            key,
            field,
            waypoint,
            message,
        }
    }

    /// `x` if finite and in `[lo, hi]`.
    fn within(
        &self,
        field: MotionField,
        x: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<f64, ConfigError> {
        if x.is_finite() && (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(self.error(
                field,
                format!("is {} {unit}; give {lo} to {hi} {unit}", number(x)),
            ))
        }
    }

    /// N finite numbers (`form` says how to write them); for positions
    /// (all but a velocity) each within ±[`MAX_OBSTACLE_EXTENT_M`].
    fn numbers<const N: usize>(
        &self,
        field: MotionField,
        waypoint: Option<usize>,
        v: &[f64],
        form: &str,
    ) -> Result<[f64; N], ConfigError> {
        let xs: [f64; N] = match <[f64; N]>::try_from(v) {
            Ok(xs) if xs.iter().all(|x| x.is_finite()) => xs,
            _ => {
                return Err(self.error_at(
                    field,
                    waypoint,
                    format!("is {}; write {form} with {N} finite numbers", list(v)),
                ))
            }
        };
        let position = field != MotionField::VelocityMps;
        if position && xs.iter().any(|x| x.abs() > MAX_OBSTACLE_EXTENT_M) {
            return Err(self.error_at(
                field,
                waypoint,
                format!(
                    "is {}: each coordinate must be -{MAX_OBSTACLE_EXTENT_M} to {MAX_OBSTACLE_EXTENT_M} m (a mission is local to the UGV's EKF origin)",
                    list(v)
                ),
            ));
        }
        Ok(xs)
    }
}

/// A number as a person reads it: `1e308`, not its 309 digits.
fn number(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

/// `[1, 2.5, NaN]`.
fn list(xs: &[f64]) -> String {
    let parts: Vec<String> = xs.iter().map(|x| number(*x)).collect();
    format!("[{}]", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    const PREFIX: &str = "world.obstacles[2]";
    const START_M: [f64; 2] = [0.0, 0.0];

    /// Keys a `kind` needs, and no more.
    fn needed(kind: MotionName) -> MotionKeys {
        let motion = Some(kind.as_str().to_string());
        match kind {
            MotionName::Static => MotionKeys::default(),
            MotionName::Line => MotionKeys {
                motion,
                velocity_mps: Some(vec![0.5, -0.5]),
                ..MotionKeys::default()
            },
            MotionName::Loop => MotionKeys {
                motion,
                waypoints: Some(vec![vec![4.0, 0.0], vec![4.0, 4.0]]),
                speed_mps: Some(1.2),
                ..MotionKeys::default()
            },
            MotionName::Walk => MotionKeys {
                motion,
                speed_mps: Some(0.8),
                walk_area_m: Some(vec![-5.0, -5.0, 5.0, 5.0]),
                ..MotionKeys::default()
            },
        }
    }

    /// `keys` with `field` given a value its own kinds accept.
    fn with(mut keys: MotionKeys, field: MotionField) -> MotionKeys {
        match field {
            MotionField::Motion => keys.motion = Some("static".into()),
            MotionField::VelocityMps => keys.velocity_mps = Some(vec![1.0, 0.0]),
            MotionField::Waypoints => keys.waypoints = Some(vec![vec![1.0, 1.0]]),
            MotionField::SpeedMps => keys.speed_mps = Some(1.0),
            MotionField::WalkLegS => keys.walk_leg_s = Some(3.0),
            MotionField::WalkAreaM => keys.walk_area_m = Some(vec![-1.0, -1.0, 1.0, 1.0]),
            MotionField::WalkSeed => keys.walk_seed = Some(7),
            MotionField::StartAfterS => keys.start_after_s = Some(1.0),
            MotionField::StartJitterS => keys.start_jitter_s = Some(1.0),
            MotionField::GivesWay => keys.gives_way = Some(true),
        }
        keys
    }

    /// The refusal's key (by type and by text) and message.
    fn refusal(keys: &MotionKeys) -> (MotionField, Option<usize>, String, String) {
        match read_motion(PREFIX, keys, START_M) {
            Err(ConfigError::Motion {
                key,
                field,
                waypoint,
                message,
            }) => (field, waypoint, key, message),
            other => panic!("{keys:?}: not refused by key: {other:?}"),
        }
    }

    #[test]
    fn each_kind_is_read() {
        assert_eq!(
            read_motion(PREFIX, &MotionKeys::default(), START_M).expect("static"),
            Motion::default()
        );
        let line = read_motion(
            PREFIX,
            &MotionKeys {
                start_after_s: Some(3.0),
                gives_way: Some(true),
                ..needed(MotionName::Line)
            },
            START_M,
        )
        .expect("line");
        assert_eq!(
            line,
            Motion {
                kind: MotionKind::Line {
                    velocity_mps: Vector2::new(0.5, -0.5)
                },
                start_after_s: 3.0,
                gives_way: true,
                ..Motion::default()
            }
        );
        let round = read_motion(
            PREFIX,
            &MotionKeys {
                start_jitter_s: Some(2.0),
                ..needed(MotionName::Loop)
            },
            START_M,
        )
        .expect("loop");
        assert_eq!(
            round,
            Motion {
                kind: MotionKind::Loop {
                    waypoints_m: vec![Vector2::new(4.0, 0.0), Vector2::new(4.0, 4.0)],
                    speed_mps: 1.2
                },
                start_jitter_s: 2.0,
                ..Motion::default()
            }
        );
        let area = WalkArea {
            min_m: Vector2::new(-5.0, -5.0),
            max_m: Vector2::new(5.0, 5.0),
        };
        let walk = read_motion(PREFIX, &needed(MotionName::Walk), START_M).expect("walk");
        assert_eq!(
            walk.kind,
            MotionKind::Walk {
                speed_mps: 0.8,
                leg_mean_s: DEFAULT_WALK_LEG_S,
                area
            }
        );
        assert_eq!(walk.seed, None);
        let seeded = read_motion(
            PREFIX,
            &MotionKeys {
                walk_leg_s: Some(2.0),
                walk_seed: Some(9),
                ..needed(MotionName::Walk)
            },
            START_M,
        )
        .expect("walk");
        assert_eq!(
            seeded.kind,
            MotionKind::Walk {
                speed_mps: 0.8,
                leg_mean_s: 2.0,
                area
            }
        );
        assert_eq!(seeded.seed, Some(9));
        for kind in MotionName::ALL {
            let motion = read_motion(PREFIX, &needed(kind), START_M).expect("valid");
            assert_eq!(MotionName::of(&motion.kind), kind);
        }
    }

    #[test]
    fn an_unknown_kind_is_refused_with_the_kinds_to_write() {
        let keys = MotionKeys {
            motion: Some("run".into()),
            ..MotionKeys::default()
        };
        let (field, _, key, message) = refusal(&keys);
        assert_eq!(
            (field, key.as_str()),
            (MotionField::Motion, "world.obstacles[2].motion")
        );
        for kind in MotionName::ALL {
            assert!(message.contains(&format!("\"{kind}\"")), "{message}");
        }
    }

    #[test]
    fn a_key_of_another_kind_is_refused_by_name() {
        let mut refused = 0;
        for kind in MotionName::ALL {
            for field in MotionField::ALL {
                if field.kinds().contains(&kind) {
                    continue;
                }
                let keys = with(needed(kind), field);
                let (got, _, key, message) = refusal(&keys);
                assert_eq!(got, field, "{kind} with {field}: {message}");
                assert_eq!(key, format!("{PREFIX}.{field}"));
                assert!(
                    message.contains(&format!("not of motion = \"{kind}\"")),
                    "{message}"
                );
                for taker in field.kinds() {
                    assert!(message.contains(&format!("\"{taker}\"")), "{message}");
                }
                refused += 1;
            }
        }
        // Static refuses the 9 other keys, line 5, loop 4, walk 2.
        assert_eq!(refused, 20);
        // Each taken key is accepted by its own kinds.
        for field in MotionField::ALL {
            for kind in field.kinds() {
                let keys = MotionKeys {
                    motion: Some(kind.as_str().into()),
                    ..with(needed(*kind), field)
                };
                read_motion(PREFIX, &keys, START_M)
                    .unwrap_or_else(|e| panic!("{kind} with {field}: {e}"));
            }
        }
    }

    #[test]
    fn a_missing_key_is_named_with_the_form_to_write() {
        for (kind, field) in [
            (MotionName::Line, MotionField::VelocityMps),
            (MotionName::Loop, MotionField::Waypoints),
            (MotionName::Loop, MotionField::SpeedMps),
            (MotionName::Walk, MotionField::WalkAreaM),
            (MotionName::Walk, MotionField::SpeedMps),
        ] {
            let mut keys = needed(kind);
            match field {
                MotionField::VelocityMps => keys.velocity_mps = None,
                MotionField::Waypoints => keys.waypoints = None,
                MotionField::SpeedMps => keys.speed_mps = None,
                MotionField::WalkAreaM => keys.walk_area_m = None,
                _ => unreachable!("not a required key"),
            }
            let (got, _, key, message) = refusal(&keys);
            assert_eq!(got, field, "{kind}: {message}");
            assert_eq!(key, format!("{PREFIX}.{field}"));
            assert!(
                message.contains("missing") && message.contains(field.form()),
                "{message}"
            );
        }
    }

    #[test]
    fn a_walk_starting_outside_its_area_is_refused_at_the_area() {
        let keys = needed(MotionName::Walk);
        // On the border is inside.
        read_motion(PREFIX, &keys, [5.0, -5.0]).expect("on the border");
        let Err(ConfigError::Motion {
            field,
            key,
            message,
            ..
        }) = read_motion(PREFIX, &keys, [6.0, 0.0])
        else {
            panic!("a start outside the area was read");
        };
        assert_eq!(field, MotionField::WalkAreaM);
        assert_eq!(key, "world.obstacles[2].walk_area_m");
        assert!(message.contains("inside its area"), "{message}");
        // An inverted area cannot hold it either.
        let inverted = MotionKeys {
            walk_area_m: Some(vec![5.0, 5.0, -5.0, -5.0]),
            ..needed(MotionName::Walk)
        };
        assert_eq!(refusal(&inverted).0, MotionField::WalkAreaM);
    }

    #[test]
    fn a_loop_without_length_is_refused_at_its_waypoints() {
        let keys = MotionKeys {
            waypoints: Some(vec![vec![0.0, 0.0]]),
            ..needed(MotionName::Loop)
        };
        let (field, waypoint, _, message) = refusal(&keys);
        assert_eq!((field, waypoint), (MotionField::Waypoints, None));
        assert!(message.contains("no length"), "{message}");
        let empty = MotionKeys {
            waypoints: Some(Vec::new()),
            ..needed(MotionName::Loop)
        };
        assert_eq!(refusal(&empty).0, MotionField::Waypoints);
    }

    #[test]
    fn non_finite_numbers_are_refused_at_their_key() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for (kind, keys, field, waypoint) in [
                (
                    MotionName::Line,
                    MotionKeys {
                        velocity_mps: Some(vec![bad, 0.0]),
                        ..needed(MotionName::Line)
                    },
                    MotionField::VelocityMps,
                    None,
                ),
                (
                    MotionName::Loop,
                    MotionKeys {
                        waypoints: Some(vec![vec![1.0, 1.0], vec![2.0, bad]]),
                        ..needed(MotionName::Loop)
                    },
                    MotionField::Waypoints,
                    Some(1),
                ),
                (
                    MotionName::Walk,
                    MotionKeys {
                        walk_area_m: Some(vec![-5.0, bad, 5.0, 5.0]),
                        ..needed(MotionName::Walk)
                    },
                    MotionField::WalkAreaM,
                    None,
                ),
            ] {
                let (got, at, key, message) = refusal(&keys);
                assert_eq!((got, at), (field, waypoint), "{kind}: {message}");
                let written = match waypoint {
                    Some(i) => format!("{PREFIX}.{field}[{i}]"),
                    None => format!("{PREFIX}.{field}"),
                };
                assert_eq!(key, written);
                assert!(message.contains("finite numbers"), "{message}");
            }
            for (keys, field) in [
                (
                    MotionKeys {
                        speed_mps: Some(bad),
                        ..needed(MotionName::Loop)
                    },
                    MotionField::SpeedMps,
                ),
                (
                    MotionKeys {
                        walk_leg_s: Some(bad),
                        ..needed(MotionName::Walk)
                    },
                    MotionField::WalkLegS,
                ),
                (
                    MotionKeys {
                        start_after_s: Some(bad),
                        ..needed(MotionName::Line)
                    },
                    MotionField::StartAfterS,
                ),
                (
                    MotionKeys {
                        start_jitter_s: Some(bad),
                        ..needed(MotionName::Walk)
                    },
                    MotionField::StartJitterS,
                ),
            ] {
                assert_eq!(refusal(&keys).0, field, "{bad} at {field}");
            }
            let Err(ConfigError::WorldKey { key, .. }) =
                read_motion(PREFIX, &MotionKeys::default(), [0.0, bad])
            else {
                panic!("a start at y_m = {bad} was read");
            };
            assert_eq!(key, "world.obstacles[2].y_m");
        }
    }

    #[test]
    fn values_beyond_the_limits_are_refused_at_their_key() {
        let far = MAX_OBSTACLE_EXTENT_M + 1.0;
        for (keys, field) in [
            (
                MotionKeys {
                    velocity_mps: Some(vec![8.0, 8.0]),
                    ..needed(MotionName::Line)
                },
                MotionField::VelocityMps,
            ),
            (
                MotionKeys {
                    speed_mps: Some(0.0),
                    ..needed(MotionName::Walk)
                },
                MotionField::SpeedMps,
            ),
            (
                MotionKeys {
                    speed_mps: Some(MAX_OBSTACLE_SPEED_MPS + 0.1),
                    ..needed(MotionName::Loop)
                },
                MotionField::SpeedMps,
            ),
            (
                MotionKeys {
                    waypoints: Some(vec![vec![1.0, far]]),
                    ..needed(MotionName::Loop)
                },
                MotionField::Waypoints,
            ),
            (
                MotionKeys {
                    walk_area_m: Some(vec![-far, -5.0, 5.0, 5.0]),
                    ..needed(MotionName::Walk)
                },
                MotionField::WalkAreaM,
            ),
            (
                MotionKeys {
                    walk_area_m: Some(vec![-5.0, -5.0, 5.0]),
                    ..needed(MotionName::Walk)
                },
                MotionField::WalkAreaM,
            ),
            (
                MotionKeys {
                    walk_leg_s: Some(MIN_WALK_LEG_S / 2.0),
                    ..needed(MotionName::Walk)
                },
                MotionField::WalkLegS,
            ),
            (
                MotionKeys {
                    walk_leg_s: Some(MAX_WALK_LEG_S + 1.0),
                    ..needed(MotionName::Walk)
                },
                MotionField::WalkLegS,
            ),
            (
                MotionKeys {
                    walk_seed: Some(-1),
                    ..needed(MotionName::Walk)
                },
                MotionField::WalkSeed,
            ),
            (
                MotionKeys {
                    start_after_s: Some(MAX_START_AFTER_S + 1.0),
                    ..needed(MotionName::Line)
                },
                MotionField::StartAfterS,
            ),
            (
                MotionKeys {
                    start_jitter_s: Some(-1.0),
                    ..needed(MotionName::Loop)
                },
                MotionField::StartJitterS,
            ),
        ] {
            let (got, _, key, message) = refusal(&keys);
            assert_eq!(got, field, "{keys:?}: {message}");
            assert!(key.starts_with(&format!("{PREFIX}.{field}")), "{key}");
        }
        // At the limits themselves: read.
        for keys in [
            MotionKeys {
                velocity_mps: Some(vec![MAX_OBSTACLE_SPEED_MPS, 0.0]),
                start_after_s: Some(MAX_START_AFTER_S),
                start_jitter_s: Some(MAX_START_JITTER_S),
                ..needed(MotionName::Line)
            },
            MotionKeys {
                speed_mps: Some(MAX_OBSTACLE_SPEED_MPS),
                walk_leg_s: Some(MIN_WALK_LEG_S),
                walk_area_m: Some(vec![
                    -MAX_OBSTACLE_EXTENT_M,
                    -1.0,
                    MAX_OBSTACLE_EXTENT_M,
                    1.0,
                ]),
                walk_seed: Some(0),
                ..needed(MotionName::Walk)
            },
        ] {
            read_motion(PREFIX, &keys, START_M).unwrap_or_else(|e| panic!("{keys:?}: {e}"));
        }
    }

    #[test]
    fn the_message_follows_the_full_key() {
        let keys = MotionKeys {
            motion: Some("line".into()),
            ..MotionKeys::default()
        };
        let e = read_motion(PREFIX, &keys, START_M).unwrap_err();
        assert_eq!(
            e.to_string(),
            "`world.obstacles[2].velocity_mps` is missing: motion = \"line\" needs `velocity_mps = [east_mps, north_mps]`"
        );
    }
}
