//! The mission's controller settings as the controller's parameters.
//!
//! In: a validated [`Mission`] (its `[controller]`, `[ugv]` and `[uav]`
//! sections). Out: [`ControlParams`], and the largest UAV setpoint the
//! controller built from them can send (the link's limits must admit it).

use crate::core::control::{self, ControlParams, Controller};
use crate::mission::{self, Mission};

/// Converts the mission's controller section into the controller's parameters.
pub fn control_params(m: &Mission) -> ControlParams {
    let c = &m.controller;
    let mut p = ControlParams::thesis(c.vmax_mps);
    p.control_point_m = m.ugv.control_point_m;
    p.l1 = c.l1;
    p.l2 = c.l2;
    p.l3 = c.l3;
    p.l4 = c.l4;
    p.ld = c.ld;
    p.model_k = m.uav.model_k;
    p.speed_reduction = c.speed_reduction;
    p.speed_reduction_threshold_radps = c.speed_reduction_threshold_radps;
    p.lc = c.lc;
    p.corridor_m = c.corridor_m;
    p.priority = match c.priority {
        mission::Priority::None => control::Priority::None,
        mission::Priority::Shape => control::Priority::Shape,
        mission::Priority::Position => control::Priority::Position,
    };
    p.singularity = match c.singularity {
        mission::Singularity::Thesis => control::Singularity::Thesis,
        mission::Singularity::Cartesian => control::Singularity::Cartesian,
    };
    p.singular_band_rad = c.singular_band_rad;
    p.cartesian_gains = c.cartesian_gains;
    p.cartesian_l2 = c.cartesian_l2;
    p.limits = control::Limits {
        ugv_max_speed_mps: m.ugv.max_speed_mps,
        ugv_max_turn_rate_radps: m.ugv.max_turn_rate_radps,
        uav_max_speed_mps: m.uav.max_speed_mps,
        uav_max_climb_mps: m.uav.max_climb_mps,
        uav_max_yaw_rate_radps: m.uav.max_yaw_rate_radps,
        uav_max_accel_mps2: m.uav.max_accel_mps2,
    };
    p.uav_command = m.uav.command;
    p.trajectory_lead_s = m.uav.trajectory_lead_s;
    p.lag_correction_per_s = m.uav.lag_correction_per_s;
    p
}

/// The largest UAV setpoint (x, y, z, yaw rate) the mission's controller can
/// send: the link's limits must admit these, or it would refuse setpoints
/// the compensator needs (see [`Controller::setpoint_bounds`]).
pub fn uav_setpoint_bounds(m: &Mission) -> [f64; 4] {
    Controller::new(control_params(m)).setpoint_bounds()
}
