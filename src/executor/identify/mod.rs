//! `tandem identify`: fly a bounded sequence of velocity steps on the UAV in
//! GUIDED and fit its per-axis response, as the thesis identified Table 1.
//!
//! In: a [`Plan`] (amplitudes, hold time, height, a distance limit), then,
//! every control period, the UAV's state. Out: the UAV's next action (arm,
//! take off, a velocity setpoint, done), a [`Record`] per period, and after
//! the flight, from the records, a [`FitReport`] ([`fit()`]): per axis the
//! thesis model (2.8) K_odd, K_even and a jerk- and acceleration-limited
//! model (what ArduCopter's GUIDED velocity control does), each with its
//! fit quality, and the mission lines to paste.
//!
//! The sequence: arm, take off to `altitude_m`, hover, then for the body x
//! and y axes and each amplitude a: +a, 0, −a, 0 (each `hold_s`), so the UAV
//! comes back near where it started; then the vertical axis (±`vertical_mps`)
//! and the yaw rate (±`yaw_rate_radps`). Body axes are those of the heading
//! at the start of the steps (the yaw is held). A UAV further than
//! `max_distance_m` from its start point stops the steps: it hovers, the
//! run ends, and the supervisor lands it.
//!
//! Pure: the supervisor flies it with the same start-up, failsafes and safe
//! end as a mission.

pub mod fit;

pub use fit::{fit, AxisFit, FitReport};

/// The mission's largest UAV setpoints per axis (x, y, z m/s, yaw rad/s),
/// the `limits` of [`fit()`].
pub fn axis_limits(m: &crate::mission::Mission) -> [f64; 4] {
    [
        m.uav.max_speed_mps,
        m.uav.max_speed_mps,
        m.uav.max_climb_mps,
        m.uav.max_yaw_rate_radps,
    ]
}

use crate::core::control::{LandedState, UavCommand};
use crate::core::frames::Enu;
use serde::Serialize;

/// Steps flown.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Take-off height above the ground, m.
    pub altitude_m: f64,
    /// Horizontal step amplitudes, m/s (each flown + and −, on x and y).
    pub amplitudes_mps: Vec<f64>,
    /// Vertical step amplitude, m/s.
    pub vertical_mps: f64,
    /// Yaw-rate step amplitude, rad/s.
    pub yaw_rate_radps: f64,
    /// How long each level is held, s.
    pub hold_s: f64,
    /// Hover before the steps, s.
    pub settle_s: f64,
    /// The steps stop if the UAV gets further than this from where they began, m.
    pub max_distance_m: f64,
}

/// The ArduPilot SITL's measured steps (0.5, 1 and 2 m/s; README of
/// `../shared/ardupilot`) with room to settle after each.
pub const DEFAULT_AMPLITUDES_MPS: [f64; 3] = [0.5, 1.0, 2.0];
pub const DEFAULT_ALTITUDE_M: f64 = 5.0;
pub const DEFAULT_HOLD_S: f64 = 4.0;
pub const DEFAULT_VERTICAL_MPS: f64 = 0.5;
pub const DEFAULT_YAW_RATE_RADPS: f64 = 1.0;
pub const DEFAULT_SETTLE_S: f64 = 3.0;
pub const DEFAULT_MAX_DISTANCE_M: f64 = 20.0;

impl Default for Plan {
    fn default() -> Self {
        Plan {
            altitude_m: DEFAULT_ALTITUDE_M,
            amplitudes_mps: DEFAULT_AMPLITUDES_MPS.to_vec(),
            vertical_mps: DEFAULT_VERTICAL_MPS,
            yaw_rate_radps: DEFAULT_YAW_RATE_RADPS,
            hold_s: DEFAULT_HOLD_S,
            settle_s: DEFAULT_SETTLE_S,
            max_distance_m: DEFAULT_MAX_DISTANCE_M,
        }
    }
}

/// Why a plan cannot be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("{what} = {value} is not valid: {why}")]
    Bad {
        what: &'static str,
        value: f64,
        why: &'static str,
    },
}

impl Plan {
    /// Checks the plan against the UAV's limits (the encoder would refuse more).
    pub fn validate(
        &self,
        max_speed_mps: f64,
        max_climb_mps: f64,
        max_yaw_rate_radps: f64,
    ) -> Result<(), PlanError> {
        let bad = |what, value, why| Err(PlanError::Bad { what, value, why });
        if !(self.altitude_m.is_finite() && (1.0..=50.0).contains(&self.altitude_m)) {
            return bad(
                "altitude",
                self.altitude_m,
                "fly the steps between 1 and 50 m up",
            );
        }
        if self.amplitudes_mps.is_empty() {
            return bad("amplitudes", 0.0, "give at least one step amplitude");
        }
        for &a in &self.amplitudes_mps {
            if !(a.is_finite() && a > 0.0 && a <= max_speed_mps) {
                return bad(
                    "amplitude",
                    a,
                    "each step must be > 0 and within uav.max_speed_mps",
                );
            }
        }
        if !(self.vertical_mps.is_finite()
            && self.vertical_mps > 0.0
            && self.vertical_mps <= max_climb_mps)
        {
            return bad(
                "vertical",
                self.vertical_mps,
                "must be > 0 and within uav.max_climb_mps",
            );
        }
        if !(self.yaw_rate_radps.is_finite()
            && self.yaw_rate_radps > 0.0
            && self.yaw_rate_radps <= max_yaw_rate_radps)
        {
            return bad(
                "yaw rate",
                self.yaw_rate_radps,
                "must be > 0 and within uav.max_yaw_rate_radps",
            );
        }
        if !(self.hold_s.is_finite() && (1.0..=30.0).contains(&self.hold_s)) {
            return bad(
                "hold",
                self.hold_s,
                "hold each level 1 to 30 s (the response must settle)",
            );
        }
        if !(self.max_distance_m.is_finite() && self.max_distance_m >= 2.0) {
            return bad("max distance", self.max_distance_m, "give at least 2 m");
        }
        let furthest = self.amplitudes_mps.iter().fold(0.0f64, |m, a| m.max(*a)) * self.hold_s;
        if furthest > self.max_distance_m {
            return bad(
                "max distance",
                self.max_distance_m,
                "the largest step times the hold goes further: shorten the hold or allow more room",
            );
        }
        Ok(())
    }

    /// The segments flown: (axis, level) with level in the axis' units.
    pub fn segments(&self) -> Vec<(Axis, f64)> {
        let mut out = Vec::new();
        for axis in [Axis::X, Axis::Y] {
            for &a in &self.amplitudes_mps {
                out.extend([(axis, a), (axis, 0.0), (axis, -a), (axis, 0.0)]);
            }
        }
        let v = self.vertical_mps;
        out.extend([(Axis::Z, v), (Axis::Z, 0.0), (Axis::Z, -v), (Axis::Z, 0.0)]);
        let w = self.yaw_rate_radps;
        out.extend([
            (Axis::Yaw, w),
            (Axis::Yaw, 0.0),
            (Axis::Yaw, -w),
            (Axis::Yaw, 0.0),
        ]);
        out
    }

    /// Time the steps take, s.
    pub fn duration_s(&self) -> f64 {
        self.segments().len() as f64 * self.hold_s
    }
}

/// An axis of the response (body frame for x, y).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    X,
    Y,
    Z,
    Yaw,
}

impl Axis {
    pub const ALL: [Axis; 4] = [Axis::X, Axis::Y, Axis::Z, Axis::Yaw];

    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
            Axis::Yaw => 3,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "x (body forward)",
            Axis::Y => "y (body left)",
            Axis::Z => "z (up)",
            Axis::Yaw => "yaw rate",
        }
    }
}

/// What the UAV reports each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavSample {
    pub t_s: f64,
    /// In the mission frame, m.
    pub position: Enu,
    /// In the mission frame, m/s.
    pub velocity: Enu,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
    pub armed: bool,
    pub landed: LandedState,
}

/// What the UAV should do.
#[derive(Debug, Clone, PartialEq)]
pub enum IdentifyAction {
    Nothing,
    Arm,
    TakeOff {
        altitude_m: f64,
    },
    /// A velocity setpoint (mission frame) and yaw rate.
    Velocity(UavCommand),
    /// The steps are over (or stopped): hover while the supervisor lands it.
    Done(SequenceEnd),
}

/// Where an identification is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IdentifyStage {
    Arming,
    TakingOff,
    Settling,
    Steps,
    Done,
}

impl std::fmt::Display for IdentifyStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            IdentifyStage::Arming => "arming",
            IdentifyStage::TakingOff => "taking off",
            IdentifyStage::Settling => "settling",
            IdentifyStage::Steps => "steps",
            IdentifyStage::Done => "done",
        })
    }
}

/// How the steps ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum SequenceEnd {
    Completed,
    /// Stopped early, e.g. the UAV went too far.
    Stopped {
        why: String,
    },
}

/// One period of the steps: the setpoint per axis (body x, y, up, yaw rate)
/// and the measured response on the same axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Record {
    pub t_s: f64,
    pub segment: usize,
    pub axis: Axis,
    /// Setpoint on each axis (x, y, z, yaw).
    pub setpoint: [f64; 4],
    /// Measured velocity on each axis (x, y, z, yaw).
    pub measured: [f64; 4],
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    Arming,
    TakingOff {
        since_s: f64,
    },
    Settling {
        since_s: f64,
    },
    Steps {
        started_s: f64,
        start: Enu,
        yaw0_rad: f64,
    },
    Done,
}

/// A take-off (arm, climb) that does not finish within this fails (s).
pub const TAKEOFF_TIMEOUT_S: f64 = 60.0;

/// The step sequence.
#[derive(Debug, Clone)]
pub struct Sequence {
    plan: Plan,
    segments: Vec<(Axis, f64)>,
    stage: Stage,
    records: Vec<Record>,
    end: Option<SequenceEnd>,
}

impl Sequence {
    pub fn new(plan: Plan) -> Sequence {
        Sequence {
            segments: plan.segments(),
            plan,
            stage: Stage::Arming,
            records: Vec::new(),
            end: None,
        }
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Everything recorded so far.
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// The record of the last step, if the last [`Sequence::step`] made one.
    pub fn last_record(&self) -> Option<&Record> {
        self.records.last()
    }

    /// Where it is, for events and the live display.
    pub fn stage(&self) -> IdentifyStage {
        match self.stage {
            Stage::Arming => IdentifyStage::Arming,
            Stage::TakingOff { .. } => IdentifyStage::TakingOff,
            Stage::Settling { .. } => IdentifyStage::Settling,
            Stage::Steps { .. } => IdentifyStage::Steps,
            Stage::Done => IdentifyStage::Done,
        }
    }

    /// One control period.
    pub fn step(&mut self, s: &UavSample) -> IdentifyAction {
        let hover = IdentifyAction::Velocity(UavCommand {
            velocity: Enu::default(),
            yaw_rate_radps: 0.0,
        });
        match self.stage {
            Stage::Arming => match (s.armed, s.landed) {
                (_, LandedState::InAir) => {
                    self.stage = Stage::Settling { since_s: s.t_s };
                    hover
                }
                (false, _) => IdentifyAction::Arm,
                (true, LandedState::OnGround) => {
                    self.stage = Stage::TakingOff { since_s: s.t_s };
                    IdentifyAction::TakeOff {
                        altitude_m: self.plan.altitude_m,
                    }
                }
                _ => IdentifyAction::Nothing,
            },
            Stage::TakingOff { since_s } => {
                if s.t_s - since_s > TAKEOFF_TIMEOUT_S {
                    return self.finish(SequenceEnd::Stopped {
                        why: format!("the take-off did not finish within {TAKEOFF_TIMEOUT_S} s"),
                    });
                }
                match (s.armed, s.landed) {
                    (_, LandedState::InAir) => {
                        self.stage = Stage::Settling { since_s: s.t_s };
                        hover
                    }
                    (false, _) => IdentifyAction::Arm,
                    (true, LandedState::OnGround) => IdentifyAction::TakeOff {
                        altitude_m: self.plan.altitude_m,
                    },
                    // Climbing: a setpoint now would cancel the take-off.
                    _ => IdentifyAction::Nothing,
                }
            }
            Stage::Settling { since_s } => {
                if s.t_s - since_s >= self.plan.settle_s {
                    self.stage = Stage::Steps {
                        started_s: s.t_s,
                        start: s.position,
                        yaw0_rad: s.yaw_rad,
                    };
                    return self.step(s);
                }
                hover
            }
            Stage::Steps {
                started_s,
                start,
                yaw0_rad,
            } => {
                let away = (s.position.xy() - start.xy()).norm();
                if away > self.plan.max_distance_m {
                    return self.finish(SequenceEnd::Stopped {
                        why: format!(
                            "the UAV is {away:.1} m from where the steps began (limit {:.1} m)",
                            self.plan.max_distance_m
                        ),
                    });
                }
                let i = ((s.t_s - started_s) / self.plan.hold_s).floor() as usize;
                let Some(&(axis, level)) = self.segments.get(i) else {
                    return self.finish(SequenceEnd::Completed);
                };
                let mut setpoint = [0.0; 4];
                setpoint[axis.index()] = level;
                let (sn, cs) = yaw0_rad.sin_cos();
                // Body (forward, left) → world ENU at the steps' heading.
                let world = Enu::new(
                    cs * setpoint[0] - sn * setpoint[1],
                    sn * setpoint[0] + cs * setpoint[1],
                    setpoint[2],
                );
                let v = s.velocity;
                let measured = [
                    cs * v.east() + sn * v.north(),
                    -sn * v.east() + cs * v.north(),
                    v.up(),
                    s.yaw_rate_radps,
                ];
                self.records.push(Record {
                    t_s: s.t_s,
                    segment: i,
                    axis,
                    setpoint,
                    measured,
                });
                IdentifyAction::Velocity(UavCommand {
                    velocity: world,
                    yaw_rate_radps: setpoint[3],
                })
            }
            Stage::Done => IdentifyAction::Done(self.end.clone().unwrap_or(SequenceEnd::Completed)),
        }
    }

    fn finish(&mut self, end: SequenceEnd) -> IdentifyAction {
        self.stage = Stage::Done;
        self.end = Some(end.clone());
        IdentifyAction::Done(end)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64, landed: LandedState, armed: bool) -> UavSample {
        UavSample {
            t_s,
            position: Enu::new(0.0, 0.0, 5.0),
            velocity: Enu::default(),
            yaw_rad: 0.0,
            yaw_rate_radps: 0.0,
            armed,
            landed,
        }
    }

    #[test]
    fn the_sequence_arms_takes_off_settles_and_steps_each_axis() {
        let plan = Plan::default();
        let mut seq = Sequence::new(plan.clone());
        assert_eq!(
            seq.step(&sample(0.0, LandedState::OnGround, false)),
            IdentifyAction::Arm
        );
        assert!(matches!(
            seq.step(&sample(0.1, LandedState::OnGround, true)),
            IdentifyAction::TakeOff { altitude_m } if altitude_m == plan.altitude_m
        ));
        assert_eq!(
            seq.step(&sample(1.0, LandedState::Takeoff, true)),
            IdentifyAction::Nothing
        );
        // In the air: hover for the settle time, then +0.5 m/s forward.
        let hover = seq.step(&sample(8.0, LandedState::InAir, true));
        assert!(matches!(hover, IdentifyAction::Velocity(c) if c.velocity == Enu::default()));
        let t0 = 8.0 + plan.settle_s;
        let first = seq.step(&sample(t0, LandedState::InAir, true));
        assert!(
            matches!(first, IdentifyAction::Velocity(c) if c.velocity == Enu::new(0.5, 0.0, 0.0))
        );
        // Each segment for `hold_s`, then done after all of them.
        let mut axes = std::collections::BTreeSet::new();
        let mut t = t0;
        while t < t0 + plan.duration_s() + 1.0 {
            if let IdentifyAction::Done(end) = seq.step(&sample(t, LandedState::InAir, true)) {
                assert_eq!(end, SequenceEnd::Completed);
                break;
            }
            axes.insert(seq.last_record().expect("recorded").axis);
            t += 0.1;
        }
        assert_eq!(axes.len(), 4, "{axes:?}");
        assert!((t - (t0 + plan.duration_s())).abs() < 0.2, "{t}");
    }

    #[test]
    fn too_far_stops_the_steps() {
        let mut seq = Sequence::new(Plan::default());
        seq.step(&sample(0.0, LandedState::InAir, true));
        seq.step(&sample(5.0, LandedState::InAir, true));
        let mut far = sample(6.0, LandedState::InAir, true);
        far.position = Enu::new(25.0, 0.0, 5.0);
        assert!(matches!(
            seq.step(&far),
            IdentifyAction::Done(SequenceEnd::Stopped { .. })
        ));
    }

    #[test]
    fn a_plan_beyond_the_limits_is_refused() {
        let p = Plan::default();
        assert!(p.validate(2.0, 1.0, 1.75).is_ok());
        assert!(
            p.validate(1.0, 1.0, 1.75).is_err(),
            "2 m/s over a 1 m/s limit"
        );
        let tight = Plan {
            max_distance_m: 5.0,
            ..Plan::default()
        };
        assert!(tight.validate(2.0, 1.0, 1.75).is_err());
    }
}
