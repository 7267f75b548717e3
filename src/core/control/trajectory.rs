//! The UAV's trajectory command: a position, velocity and acceleration
//! target for an autopilot whose own position controller tracks it
//! (ArduCopter GUIDED), so that the command does not depend on a model of
//! the vehicle.
//!
//! In, each control period: the UGV's state (pose, speed v, turn rate ω),
//! the desired offset Δd = h2d − h1 of the formation (2.16 inverse) and how
//! it rotates, and the UAV's measured position. Out: the target in the
//! mission ENU frame — where the UAV should be, how fast it should move and
//! accelerate — and the heading to hold (ψd = ψ1, 2.31).
//!
//! The reference: the formation law (2.22, in the UAV's Cartesian offset as
//! near the singularity, see the module doc of `control`) is run on a
//! *reference* offset Δr instead of the measured one,
//! Δ̇r = Δ̇d + Kc tanh(L2 (Δd − Δr)), started at the UAV's offset when it
//! comes under control (after a take-off). The target is then
//! h1 + Δr, ḣ1 + Δ̇r, ḧ1 + Δ̈r: the thesis law shapes how the UAV joins and
//! changes formation, and the autopilot, not a model in tandem, makes the
//! vehicle follow it. ḣ1 and ḧ1 come from the unicycle (2.4) differentiated:
//! ḣ1 = v t + aω n and ḧ1 = (v̇ − aω²) t + (vω + aω̇) n, with t = [cψ, sψ],
//! n = [−sψ, cψ], and v̇, ω̇ low-passed differences of the reported v, ω.
//!
//! A descent moves Δr down at the descent speed, never more than
//! [`DESCENT_CARROT_M`] below the UAV (so a UAV held up by the platform
//! or lagging does not wind the target far into the ground).
//!
//! Known limitations: the task priorities (2.42, 2.43) do not apply: the
//! UGV follows the position task alone, since the UAV's own controller,
//! not the formation's robot-space mapping, moves it. Telemetry latency is
//! compensated by a fixed lead (`lead_s`), not measured.

use super::law;
use crate::core::frames::Enu;
use nalgebra::{Vector2, Vector3};

/// A descending reference stays at most this far below the UAV (m).
pub const DESCENT_CARROT_M: f64 = 0.3;
/// The lag correction leads the target by at most this much (m).
pub const MAX_LAG_CORRECTION_M: f64 = 1.0;
/// Time constant of the low-pass on v̇, ω̇ and Δ̈r (s).
pub const RATE_FILTER_S: f64 = 0.1;

/// What the UAV's autopilot should track.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UavTrajectory {
    /// Mission ENU (m).
    pub position: [f64; 3],
    /// m/s.
    pub velocity: [f64; 3],
    /// m/s².
    pub acceleration: [f64; 3],
    /// Heading to hold (ENU, rad).
    pub yaw_rad: f64,
    /// Yaw-rate feed-forward (ENU, rad/s).
    pub yaw_rate_radps: f64,
}

impl UavTrajectory {
    pub fn position_enu(&self) -> Enu {
        Enu::new(self.position[0], self.position[1], self.position[2])
    }
    pub fn velocity_enu(&self) -> Enu {
        Enu::new(self.velocity[0], self.velocity[1], self.velocity[2])
    }
    pub fn acceleration_enu(&self) -> Enu {
        Enu::new(
            self.acceleration[0],
            self.acceleration[1],
            self.acceleration[2],
        )
    }
    pub fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(&self.velocity)
            .chain(&self.acceleration)
            .all(|v| v.is_finite())
            && self.yaw_rad.is_finite()
            && self.yaw_rate_radps.is_finite()
    }
}

/// The parameters the trajectory needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryParams {
    pub control_point_m: f64,
    /// Saturation (m/s) and slope (1/m) of the reference law per axis.
    pub gains: [f64; 3],
    pub l2: [f64; 3],
    /// The target leads the measured UGV by this long (s): telemetry age
    /// plus the link's delay.
    pub lead_s: f64,
    /// The target also leads by what the UAV has lagged the reference
    /// horizontally, integrated at this rate (1/s; 0: off): latency and the
    /// autopilot's response leave a lag proportional to the UGV's speed
    /// that the fixed lead does not know. Bounded by [`MAX_LAG_CORRECTION_M`].
    pub lag_correction_per_s: f64,
    pub max_speed_mps: f64,
    pub max_climb_mps: f64,
    pub max_accel_mps2: f64,
    pub max_yaw_rate_radps: f64,
}

/// The reference's state.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryState {
    /// Δr, and Δ̇r of the previous step.
    offset: Option<(Vector3<f64>, Vector3<f64>)>,
    offset_accel: Vector3<f64>,
    /// Previous (v, ω) and the filtered (v̇, ω̇).
    ugv_prev: Option<(f64, f64)>,
    ugv_rates: (f64, f64),
    /// The integrated horizontal lag of the UAV behind the reference (m).
    lag_xy: Vector2<f64>,
}

/// What the shape asks this step (from the phase's goal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetGoal {
    /// Δd = h2d − h1 (m).
    pub offset_m: Vector3<f64>,
    /// Δd turns about the vertical at this rate (rad/s).
    pub rate_radps: f64,
    /// Descend at this speed instead of holding Δd's height (m/s).
    pub descent_mps: Option<f64>,
}

impl TrajectoryState {
    /// Forget the reference (the UAV is no longer controlled).
    pub fn reset(&mut self) {
        self.offset = None;
        self.offset_accel = Vector3::zeros();
        self.lag_xy = Vector2::zeros();
    }

    /// One control period of `dt_s`.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        p: &TrajectoryParams,
        dt_s: f64,
        h1: Enu,
        ugv_yaw_rad: f64,
        ugv_speed_mps: f64,
        ugv_turn_rate_radps: f64,
        uav_position: Enu,
        goal: OffsetGoal,
    ) -> UavTrajectory {
        let a = p.control_point_m;
        let (v, w) = (ugv_speed_mps, ugv_turn_rate_radps);
        let k = if dt_s > 0.0 {
            dt_s / (RATE_FILTER_S + dt_s)
        } else {
            0.0
        };
        if let (Some((v0, w0)), true) = (self.ugv_prev, dt_s > 0.0) {
            let (dv, dw) = ((v - v0) / dt_s, (w - w0) / dt_s);
            self.ugv_rates.0 += k * (dv - self.ugv_rates.0);
            self.ugv_rates.1 += k * (dw - self.ugv_rates.1);
        }
        self.ugv_prev = Some((v, w));
        let (dv, dw) = self.ugv_rates;
        let (s, c) = ugv_yaw_rad.sin_cos();
        let t = Vector2::new(c, s);
        let n = Vector2::new(-s, c);
        let h1_vel = t * v + n * (a * w);
        let h1_acc = t * (dv - a * w * w) + n * (v * w + a * dw);

        // The reference offset, started where the UAV is.
        let measured = uav_position.0 - h1.0;
        let (mut offset, prev_rate) = self.offset.unwrap_or((measured, Vector3::zeros()));
        let d = goal.offset_m;
        let ff = Vector3::new(-goal.rate_radps * d.y, goal.rate_radps * d.x, 0.0);
        let mut rate = law::saturated_law(&ff, &(d - offset), &p.gains, &p.l2);
        if let Some(descent) = goal.descent_mps {
            rate.z = -descent;
        }
        offset += rate * dt_s.max(0.0);
        if goal.descent_mps.is_some() {
            offset.z = offset.z.max(measured.z - DESCENT_CARROT_M);
        }
        if dt_s > 0.0 && self.offset.is_some() {
            let raw = (rate - prev_rate) / dt_s;
            self.offset_accel += (raw - self.offset_accel) * k;
        }
        self.offset = Some((offset, rate));

        let lead = p.lead_s.max(0.0);
        let vel_xy = h1_vel + rate.xy();
        let mut velocity = Vector3::new(vel_xy.x, vel_xy.y, rate.z);
        let acc_xy = h1_acc + self.offset_accel.xy();
        let mut acceleration = Vector3::new(acc_xy.x, acc_xy.y, self.offset_accel.z);
        if p.lag_correction_per_s > 0.0 && dt_s > 0.0 {
            let behind = (offset - measured).xy();
            if behind.iter().all(|v| v.is_finite()) {
                self.lag_xy += behind * (p.lag_correction_per_s * dt_s).min(1.0);
                let n = self.lag_xy.norm();
                if n > MAX_LAG_CORRECTION_M {
                    self.lag_xy *= MAX_LAG_CORRECTION_M / n;
                }
            }
        }
        let mut position = h1.0 + offset + velocity * lead;
        position.x += self.lag_xy.x;
        position.y += self.lag_xy.y;
        // Bounded by what the vehicle may do; the encoder refuses beyond.
        let horizontal = velocity.xy().norm();
        if horizontal > p.max_speed_mps {
            let f = p.max_speed_mps / horizontal;
            velocity.x *= f;
            velocity.y *= f;
        }
        velocity.z = velocity.z.clamp(-p.max_climb_mps, p.max_climb_mps);
        let acc = acceleration.norm();
        if acc > p.max_accel_mps2 {
            acceleration *= p.max_accel_mps2 / acc;
        }
        if !(position.iter().all(|x| x.is_finite())) {
            position = uav_position.0;
        }
        let out = UavTrajectory {
            position: [position.x, position.y, position.z],
            velocity: [velocity.x, velocity.y, velocity.z],
            acceleration: [acceleration.x, acceleration.y, acceleration.z],
            yaw_rad: ugv_yaw_rad,
            yaw_rate_radps: w.clamp(-p.max_yaw_rate_radps, p.max_yaw_rate_radps),
        };
        if out.is_finite() {
            out
        } else {
            // Never a NaN: hold where the UAV is.
            UavTrajectory {
                position: [uav_position.0.x, uav_position.0.y, uav_position.0.z],
                velocity: [0.0; 3],
                acceleration: [0.0; 3],
                yaw_rad: if ugv_yaw_rad.is_finite() {
                    ugv_yaw_rad
                } else {
                    0.0
                },
                yaw_rate_radps: 0.0,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> TrajectoryParams {
        TrajectoryParams {
            control_point_m: 0.15,
            gains: [1.5; 3],
            l2: [2.0; 3],
            lead_s: 0.0,
            lag_correction_per_s: 0.0,
            max_speed_mps: 3.0,
            max_climb_mps: 1.0,
            max_accel_mps2: 5.0,
            max_yaw_rate_radps: 2.0,
        }
    }

    #[test]
    fn on_a_straight_line_the_target_moves_with_the_ugv() {
        // GIVEN a UGV driving east at 0.5 m/s with the UAV 1.2 m above h1
        let mut s = TrajectoryState::default();
        let goal = OffsetGoal {
            offset_m: Vector3::new(0.0, 0.0, 1.2),
            rate_radps: 0.0,
            descent_mps: None,
        };
        let mut out = None;
        for i in 0..50 {
            let x = 0.05 * i as f64;
            let h1 = Enu::new(x, 0.0, 0.0);
            out = Some(s.step(
                &params(),
                0.1,
                h1,
                0.0,
                0.5,
                0.0,
                Enu::new(x, 0.0, 1.2),
                goal,
            ));
        }
        // THEN it is straight above h1, moving at the UGV's velocity, not accelerating
        let t = out.expect("stepped");
        assert!((t.position[0] - 2.45).abs() < 1e-9 && (t.position[2] - 1.2).abs() < 1e-9);
        assert!((t.velocity[0] - 0.5).abs() < 1e-9 && t.velocity[1].abs() < 1e-9);
        assert!(t.acceleration.iter().all(|a| a.abs() < 1e-9), "{t:?}");
    }

    #[test]
    fn in_a_turn_the_target_accelerates_towards_the_centre() {
        // GIVEN a UGV turning left on a circle (v = 0.5, ω = 0.5: radius 1 m)
        let mut s = TrajectoryState::default();
        let goal = OffsetGoal {
            offset_m: Vector3::new(0.0, 0.0, 1.0),
            rate_radps: 0.0,
            descent_mps: None,
        };
        let mut t = None;
        for _ in 0..20 {
            t = Some(s.step(
                &params(),
                0.1,
                Enu::new(0.0, 0.0, 0.0),
                0.0,
                0.5,
                0.5,
                Enu::new(0.0, 0.0, 1.0),
                goal,
            ));
        }
        // THEN the acceleration feed-forward is v ω to the left (north), less aω² back
        let t = t.expect("stepped");
        assert!((t.acceleration[1] - 0.25).abs() < 1e-6, "{t:?}");
        assert!((t.acceleration[0] + 0.15 * 0.25).abs() < 1e-6, "{t:?}");
    }

    #[test]
    fn the_reference_joins_the_formation_from_where_the_uav_is() {
        // GIVEN the UAV 1 m beside where the formation wants it
        let mut s = TrajectoryState::default();
        let goal = OffsetGoal {
            offset_m: Vector3::new(0.0, 0.0, 1.0),
            rate_radps: 0.0,
            descent_mps: None,
        };
        let uav = Enu::new(1.0, 0.0, 1.0);
        let first = s.step(&params(), 0.1, Enu::default(), 0.0, 0.0, 0.0, uav, goal);
        // THEN the first target is near the UAV, moving towards the formation
        // at the law's saturated speed, and a few seconds later it is there
        assert!(first.position[0] > 0.8, "{first:?}");
        assert!(first.velocity[0] < -1.0, "{first:?}");
        let mut last = first;
        for _ in 0..50 {
            last = s.step(&params(), 0.1, Enu::default(), 0.0, 0.0, 0.0, uav, goal);
        }
        assert!(last.position[0].abs() < 1e-3, "{last:?}");
    }

    #[test]
    fn a_descent_never_runs_far_below_the_uav() {
        let mut s = TrajectoryState::default();
        let goal = OffsetGoal {
            offset_m: Vector3::new(0.0, 0.0, 1.0),
            rate_radps: 0.0,
            descent_mps: Some(0.3),
        };
        // The UAV stays at 1 m (held up): the target stops 0.3 m below it.
        let mut t = None;
        for _ in 0..100 {
            t = Some(s.step(
                &params(),
                0.1,
                Enu::default(),
                0.0,
                0.0,
                0.0,
                Enu::new(0.0, 0.0, 1.0),
                goal,
            ));
        }
        let t = t.expect("stepped");
        assert!((t.position[2] - 0.7).abs() < 1e-9, "{t:?}");
        assert!((t.velocity[2] + 0.3).abs() < 1e-9);
    }
}
