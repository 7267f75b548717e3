//! What the executor decides each control period: the UAV's action, the
//! step's record ([`Step`]) and where the executor is within its phase
//! ([`Stage`]).
//!
//! In: nothing (plain data the executor fills in). Out: the types the
//! supervisor carries out and the report records.

use crate::avoid::moving::MoveChoice;
use crate::core::control::{ControlVars, UavCommand, UavTrajectory, UgvCommand};
use crate::executor::outcome::Outcome;
use crate::mission::PhaseTag;

/// What the UAV should do this step (its kind is what rows record:
/// [`UavActionKind`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UavAction {
    /// Nothing: no setpoint (taking off, landed, carried).
    None,
    Arm,
    TakeOff {
        altitude_m: f64,
    },
    Velocity(UavCommand),
    /// Position + velocity + acceleration targets (`uav.command = "trajectory"`).
    Trajectory(UavTrajectory),
    Disarm,
}

/// The kind of a [`UavAction`], for rows and plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UavActionKind {
    None,
    Arm,
    #[serde(rename = "takeoff")]
    TakeOff,
    Velocity,
    Trajectory,
    Disarm,
}

impl UavAction {
    pub fn kind(&self) -> UavActionKind {
        match self {
            UavAction::None => UavActionKind::None,
            UavAction::Arm => UavActionKind::Arm,
            UavAction::TakeOff { .. } => UavActionKind::TakeOff,
            UavAction::Velocity(_) => UavActionKind::Velocity,
            UavAction::Trajectory(_) => UavActionKind::Trajectory,
            UavAction::Disarm => UavActionKind::Disarm,
        }
    }

    /// True for a setpoint that steers the flying UAV.
    pub fn steers(&self) -> bool {
        matches!(self, UavAction::Velocity(_) | UavAction::Trajectory(_))
    }
}

/// One step's decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub ugv: UgvCommand,
    pub uav: UavAction,
    pub vars: ControlVars,
    pub phase_index: usize,
    pub phase: PhaseTag,
    pub stage: Stage,
    /// |h2 − desired h2| counted for the run summary (navigate phases, flying,
    /// not within [`super::SETTLE_AFTER_TAKEOFF_S`] of a take-off).
    pub uav_formation_error_m: Option<f64>,
    /// Distance from the virtual robot to the path being followed.
    pub path_error_m: f64,
    /// True when following an avoidance arc instead of the mission path.
    pub on_arc: bool,
    /// True on the step the UAV's contact with the platform is seen (it
    /// stopped descending at the platform's height): the touchdown.
    pub contact: bool,
    pub outcome: Option<Outcome>,
    /// What the planner against time chose (moving obstacles).
    pub moving: MoveChoice,
    /// The cap it put on Vd (m/s; `INFINITY`: none).
    pub speed_limit_mps: f64,
    /// Arc length of the virtual robot's closest point on the mission path
    /// (m): the formation's progress, for the space-time plot.
    pub progress_m: f64,
}

/// Where the executor is within the current phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    Arming,
    TakingOff,
    Flying,
    Aligning,
    Descending,
    /// Holding at `relative.safe_height_m` over the platform for the landing
    /// target: the offset is too uncertain to descend further.
    Searching,
    /// On the platform, waiting for the autopilot's land detector.
    TouchingDown,
    Disarming,
    Landed,
    Done,
}
