//! What the executor reads each control period: both vehicles' reports in
//! the mission ENU frame, the obstacles the UGV's sensor saw, and how well
//! the offset between the two position sources is known.
//!
//! In: nothing (plain data the supervisor fills in). Out: [`Observation`]
//! and its parts, read by [`super::Executor::step`].

use crate::core::control::{LandedState, UavState, UgvState};
use crate::core::frames::Enu;
use nalgebra::Vector2;

/// What the UAV reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavReport {
    pub state: UavState,
    pub armed: bool,
    pub landed: LandedState,
}

/// One observation of both vehicles, in the mission ENU frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Mission time (s): the simulation clock or the vehicles' timestamps.
    pub t_s: f64,
    pub ugv: UgvState,
    pub uav: UavReport,
    /// Obstacles the UGV's sensor reports this step.
    pub obstacles_seen: Vec<SeenObstacle>,
    /// How well the UAV's position relative to the UGV is known.
    pub offset: OffsetSense,
}

/// How well the offset between the two position sources is known
/// ([`crate::core::relative`]); the default is certain (motion capture, RTK).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OffsetSense {
    /// The estimated offset, UAV source minus UGV source (ENU, m).
    pub offset_m: Enu,
    /// Horizontal σ of the estimate (m).
    pub sigma_h_m: f64,
    /// Time since the landing target was last seen (s); `None`: never.
    pub target_age_s: Option<f64>,
}

/// An obstacle the UGV's sensor reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenObstacle {
    /// Centre in the mission frame.
    pub centre_m: Vector2<f64>,
    /// Mission time at which the sensor took it (s).
    pub t_s: f64,
    /// Its own avoidance radius when the sensor (or the world) tells it;
    /// `None` takes the mission's default `avoidance.r_avd_m`.
    pub r_avd_m: Option<f64>,
    /// The sensor measures the object's centre, so its motion means
    /// something; false for a ring of range sectors (OBSTACLE_DISTANCE),
    /// whose centre is guessed from the nearest return and shifts as the
    /// rover passes.
    pub may_move: bool,
    /// How far the UGV's turning may have swung its placement (m): motion
    /// within it is not told from the pose's skew.
    pub swing_m: f64,
}
