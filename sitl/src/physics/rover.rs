//! The ground rover: a unicycle (thesis 2.1–2.6, Pioneer 3-DX class).
//!
//! In: a [`RoverCommand`] (forward speed, turn rate) and `dt_s`. The command
//! is saturated to the speed / turn-rate limits, then the actual speed and
//! turn rate follow it through a first-order lag (τ) that is also bounded by
//! an acceleration limit, and the pose is integrated exactly (circular arcs)
//! over sub-steps of at most [`MAX_SUBSTEP_S`].
//! Out: the [`RoverState`] (axle midpoint, yaw, speed, turn rate) plus the
//! thesis control point h1 = p + a·[cos ψ, sin ψ] and its velocity (2.4).
//!
//! Two profiles ([`RoverParams::pioneer`], the default, and
//! [`RoverParams::car`]): the thesis Pioneer 3-DX (skid steer, 0.75 m/s,
//! turns on the spot) and a car-sized Ackermann vehicle under ArduRover
//! (several m/s, a speed lag of most of a second, braking harder than it
//! accelerates, and a minimum turning radius: |ω| ≤ |v| / R_min, so it
//! cannot turn standing still). Both take the same command: ArduRover
//! GUIDED's speed + turn rate (`sitl/FIRMWARE.md`); a turn rate above what
//! the radius allows at the present speed is cut to it, as ArduRover's
//! steering controller saturates at full lock.
//!
//! Known limitations: no wheel slip, no terrain, no collision response
//! (the world measures overlaps, the rover drives on); the car's steering
//! is a turn-rate lag bounded by the radius, not a steering-angle model
//! (no steering rate limit, no understeer).

use nalgebra::Vector2;

use super::{finite, finite_or_zero, non_negative, positive, substeps, wrap_angle_rad};
use super::{PhysicsError, MAX_SUBSTEP_S};

/// Below this turn rate the arc is integrated as a straight segment
/// (v/ω would lose precision).
const STRAIGHT_TURN_RATE_RADPS: f64 = 1e-9;

/// Rover limits and lags. Defaults: Pioneer 3-DX as in the thesis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoverParams {
    /// Distance a of the control point ahead of the wheel axle (thesis 2.2), m.
    pub control_point_m: f64,
    /// Forward / reverse speed limit, m/s (thesis: 0.75).
    pub max_speed_mps: f64,
    /// Turn rate limit, rad/s.
    pub max_turn_rate_radps: f64,
    /// Time constant of the speed response, s (0 = immediate).
    pub speed_tau_s: f64,
    /// Time constant of the turn-rate response, s (0 = immediate).
    pub turn_tau_s: f64,
    /// Bound on |dv/dt| while speeding up, m/s².
    pub max_accel_mps2: f64,
    /// Bound on |dv/dt| while slowing down (braking), m/s².
    pub max_decel_mps2: f64,
    /// Bound on |dω/dt|, rad/s².
    pub max_turn_accel_radps2: f64,
    /// Radius of the circle that stands for the rover's body, m.
    pub body_radius_m: f64,
    /// Smallest turning radius of the axle midpoint, m: |ω| ≤ |v| / R_min
    /// (Ackermann steering). 0: none (skid steer, turns on the spot).
    pub min_turn_radius_m: f64,
}

impl Default for RoverParams {
    fn default() -> Self {
        Self::pioneer()
    }
}

/// Car profile: top speed, m/s (a small car or a 1/5-scale ArduRover car on
/// a field track).
pub const CAR_MAX_SPEED_MPS: f64 = 8.0;
/// Car profile: 63 % of a speed step in this time, s (a throttle and
/// drive-train lag; ArduRover's speed controller adds its own).
pub const CAR_SPEED_TAU_S: f64 = 0.7;
/// Car profile: acceleration limit, m/s² (ArduRover ATC_ACCEL_MAX class).
pub const CAR_MAX_ACCEL_MPS2: f64 = 2.5;
/// Car profile: braking limit, m/s² (ArduRover ATC_DECEL_MAX class).
pub const CAR_MAX_DECEL_MPS2: f64 = 3.0;
/// Car profile: minimum turning radius of the axle midpoint, m.
pub const CAR_MIN_TURN_RADIUS_M: f64 = 4.0;
/// Car profile: turn-rate limit, rad/s (reached at 4 m/s at full lock).
pub const CAR_MAX_TURN_RATE_RADPS: f64 = 1.0;
/// Car profile: turn-rate lag, s.
pub const CAR_TURN_TAU_S: f64 = 0.3;
/// Car profile: bound on the turn-rate change, rad/s².
pub const CAR_MAX_TURN_ACCEL_RADPS2: f64 = 2.0;
/// Car profile: the body's radius, m (a 2.5 m × 1.4 m footprint).
pub const CAR_BODY_RADIUS_M: f64 = 1.4;
/// Car profile: the control point ahead of the rear axle, m.
pub const CAR_CONTROL_POINT_M: f64 = 0.5;

impl RoverParams {
    /// The thesis Pioneer 3-DX (the default): skid steer, 0.75 m/s.
    pub fn pioneer() -> Self {
        Self {
            control_point_m: 0.15,
            max_speed_mps: 0.75,
            max_turn_rate_radps: 1.75,
            speed_tau_s: 0.1,
            turn_tau_s: 0.1,
            max_accel_mps2: 1.5,
            max_decel_mps2: 1.5,
            max_turn_accel_radps2: 6.0,
            body_radius_m: 0.25,
            min_turn_radius_m: 0.0,
        }
    }

    /// A car-sized Ackermann vehicle under ArduRover (`CAR_*` constants).
    pub fn car() -> Self {
        Self {
            control_point_m: CAR_CONTROL_POINT_M,
            max_speed_mps: CAR_MAX_SPEED_MPS,
            max_turn_rate_radps: CAR_MAX_TURN_RATE_RADPS,
            speed_tau_s: CAR_SPEED_TAU_S,
            turn_tau_s: CAR_TURN_TAU_S,
            max_accel_mps2: CAR_MAX_ACCEL_MPS2,
            max_decel_mps2: CAR_MAX_DECEL_MPS2,
            max_turn_accel_radps2: CAR_MAX_TURN_ACCEL_RADPS2,
            body_radius_m: CAR_BODY_RADIUS_M,
            min_turn_radius_m: CAR_MIN_TURN_RADIUS_M,
        }
    }

    /// The turn-rate limit at forward speed `speed_mps`: the rate limit, and
    /// |v| / R_min with a minimum turning radius.
    pub fn turn_rate_limit_radps(&self, speed_mps: f64) -> f64 {
        if self.min_turn_radius_m > 0.0 {
            self.max_turn_rate_radps
                .min(speed_mps.abs() / self.min_turn_radius_m)
        } else {
            self.max_turn_rate_radps
        }
    }

    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        non_negative("rover.control_point_m", self.control_point_m)?;
        positive("rover.max_speed_mps", self.max_speed_mps)?;
        positive("rover.max_turn_rate_radps", self.max_turn_rate_radps)?;
        non_negative("rover.speed_tau_s", self.speed_tau_s)?;
        non_negative("rover.turn_tau_s", self.turn_tau_s)?;
        positive("rover.max_accel_mps2", self.max_accel_mps2)?;
        positive("rover.max_decel_mps2", self.max_decel_mps2)?;
        non_negative("rover.min_turn_radius_m", self.min_turn_radius_m)?;
        positive("rover.max_turn_accel_radps2", self.max_turn_accel_radps2)?;
        non_negative("rover.body_radius_m", self.body_radius_m)?;
        Ok(())
    }
}

/// Rover state in the world ENU frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoverState {
    /// Wheel-axle midpoint, m.
    pub pos_m: Vector2<f64>,
    /// Heading, counter-clockwise from east, in (−π, π].
    pub yaw_rad: f64,
    /// Actual forward speed (negative = reverse), m/s.
    pub speed_mps: f64,
    /// Actual turn rate, counter-clockwise positive, rad/s.
    pub turn_rate_radps: f64,
}

impl RoverState {
    /// A rover at rest at `pos_m` facing `yaw_rad`.
    pub fn at_rest(pos_m: Vector2<f64>, yaw_rad: f64) -> Self {
        Self {
            pos_m,
            yaw_rad: wrap_angle_rad(yaw_rad),
            speed_mps: 0.0,
            turn_rate_radps: 0.0,
        }
    }
}

/// What the rover's autopilot is asked to do (ArduRover GUIDED speed + turn rate).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoverCommand {
    /// Forward speed, m/s (negative = reverse). Non-finite is read as 0.
    pub speed_mps: f64,
    /// Turn rate, counter-clockwise positive, rad/s. Non-finite is read as 0.
    pub turn_rate_radps: f64,
}

impl RoverCommand {
    /// Stop: zero speed and turn rate.
    pub const STOP: RoverCommand = RoverCommand {
        speed_mps: 0.0,
        turn_rate_radps: 0.0,
    };
}

/// A simulated rover.
#[derive(Debug, Clone, PartialEq)]
pub struct Rover {
    pub params: RoverParams,
    pub state: RoverState,
}

impl Rover {
    /// A rover with validated parameters and a finite start state.
    pub fn new(params: RoverParams, state: RoverState) -> Result<Self, PhysicsError> {
        params.validate()?;
        finite("rover.pos_m.x", state.pos_m.x)?;
        finite("rover.pos_m.y", state.pos_m.y)?;
        finite("rover.yaw_rad", state.yaw_rad)?;
        finite("rover.speed_mps", state.speed_mps)?;
        finite("rover.turn_rate_radps", state.turn_rate_radps)?;
        let state = RoverState {
            yaw_rad: wrap_angle_rad(state.yaw_rad),
            ..state
        };
        Ok(Self { params, state })
    }

    /// Advances the rover by `dt_s` under `cmd` (sub-steps ≤ 10 ms).
    /// A non-finite or non-positive `dt_s` leaves it unchanged.
    pub fn step(&mut self, cmd: RoverCommand, dt_s: f64) {
        let (n, h_s) = substeps(dt_s);
        for _ in 0..n {
            self.substep(cmd, h_s);
        }
    }

    /// One sub-step of at most [`MAX_SUBSTEP_S`]; the world calls this so it
    /// can resolve contacts between rover sub-steps.
    pub(crate) fn substep(&mut self, cmd: RoverCommand, h_s: f64) {
        debug_assert!(h_s <= MAX_SUBSTEP_S * (1.0 + 1e-9));
        let (speed_cmd_mps, turn_cmd_radps) = self.saturate(cmd);
        let p = &self.params;
        let s = &mut self.state;
        // Slowing down (the change opposes the motion) is braking.
        let braking = s.speed_mps * (speed_cmd_mps - s.speed_mps) < 0.0;
        let speed_rate = if braking {
            p.max_decel_mps2
        } else {
            p.max_accel_mps2
        };
        s.speed_mps = lag_step(s.speed_mps, speed_cmd_mps, p.speed_tau_s, speed_rate, h_s);
        // Ackermann: at full lock the turn rate is |v| / R_min, whatever
        // was asked and whatever the lag had reached. Without a minimum
        // radius the command is already within the rate limit.
        let turn_limit_radps = p.turn_rate_limit_radps(s.speed_mps);
        s.turn_rate_radps = lag_step(
            s.turn_rate_radps,
            turn_cmd_radps.clamp(-turn_limit_radps, turn_limit_radps),
            p.turn_tau_s,
            p.max_turn_accel_radps2,
            h_s,
        );
        if p.min_turn_radius_m > 0.0 {
            s.turn_rate_radps = s.turn_rate_radps.clamp(-turn_limit_radps, turn_limit_radps);
        }
        // Exact unicycle arc for constant (v, ω) over the sub-step.
        let v = s.speed_mps;
        let w = s.turn_rate_radps;
        let yaw0 = s.yaw_rad;
        let yaw1 = yaw0 + w * h_s;
        let delta = if w.abs() > STRAIGHT_TURN_RATE_RADPS {
            Vector2::new(
                v / w * (yaw1.sin() - yaw0.sin()),
                -v / w * (yaw1.cos() - yaw0.cos()),
            )
        } else {
            let mid = 0.5 * (yaw0 + yaw1);
            Vector2::new(mid.cos(), mid.sin()) * (v * h_s)
        };
        s.pos_m += delta;
        s.yaw_rad = wrap_angle_rad(yaw1);
    }

    /// The command as the autopilot accepts it: non-finite → 0, then clamped
    /// to the speed and turn-rate limits.
    pub fn saturate(&self, cmd: RoverCommand) -> (f64, f64) {
        let v_max = self.params.max_speed_mps;
        let w_max = self.params.max_turn_rate_radps;
        (
            finite_or_zero(cmd.speed_mps).clamp(-v_max, v_max),
            finite_or_zero(cmd.turn_rate_radps).clamp(-w_max, w_max),
        )
    }

    /// Unit vector along the heading.
    pub fn heading(&self) -> Vector2<f64> {
        Vector2::new(self.state.yaw_rad.cos(), self.state.yaw_rad.sin())
    }

    /// Body (forward, left) → world rotation of a vector.
    pub fn body_to_world(&self, body: Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.state.yaw_rad.sin_cos();
        Vector2::new(c * body.x - s * body.y, s * body.x + c * body.y)
    }

    /// The thesis control point h1 = p + a·[cos ψ, sin ψ] (thesis 2.2).
    pub fn control_point(&self) -> Vector2<f64> {
        self.state.pos_m + self.heading() * self.params.control_point_m
    }

    /// World velocity of the axle midpoint, m/s.
    pub fn velocity(&self) -> Vector2<f64> {
        self.heading() * self.state.speed_mps
    }

    /// World position of a point fixed to the rover at `body_offset_m`
    /// (forward, left) from the axle midpoint.
    pub fn point(&self, body_offset_m: Vector2<f64>) -> Vector2<f64> {
        self.state.pos_m + self.body_to_world(body_offset_m)
    }

    /// World velocity of a point fixed to the rover at `body_offset_m`
    /// (forward, left): v·heading + ω × r.
    pub fn point_velocity(&self, body_offset_m: Vector2<f64>) -> Vector2<f64> {
        let r = self.body_to_world(body_offset_m);
        self.velocity() + Vector2::new(-r.y, r.x) * self.state.turn_rate_radps
    }

    /// Velocity of the control point, thesis (2.4):
    /// ẋ = cos ψ·v − a·sin ψ·ω, ẏ = sin ψ·v + a·cos ψ·ω.
    pub fn control_point_velocity(&self) -> Vector2<f64> {
        let (s, c) = self.state.yaw_rad.sin_cos();
        let v = self.state.speed_mps;
        let w = self.state.turn_rate_radps;
        let a = self.params.control_point_m;
        Vector2::new(c * v - a * s * w, s * v + a * c * w)
    }
}

/// One sub-step of a first-order lag towards `target` with time constant
/// `tau_s`, its change bounded by `max_rate * h_s`. Exact for the lag alone,
/// so it is stable for any τ ≥ 0.
fn lag_step(value: f64, target: f64, tau_s: f64, max_rate: f64, h_s: f64) -> f64 {
    let fraction = if tau_s > 0.0 {
        1.0 - (-h_s / tau_s).exp()
    } else {
        1.0
    };
    let max_change = max_rate * h_s;
    value + ((target - value) * fraction).clamp(-max_change, max_change)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rover() -> Rover {
        Rover::new(RoverParams::default(), RoverState::default()).expect("default params")
    }

    #[test]
    fn speed_step_reaches_63_percent_in_one_tau() {
        // GIVEN a small step (initial demand 0.1/0.1 = 1 m/s² < 1.5 m/s² limit)
        let mut r = rover();
        let cmd = RoverCommand {
            speed_mps: 0.1,
            turn_rate_radps: 0.0,
        };
        // WHEN it runs for one time constant
        let tau_s = r.params.speed_tau_s;
        for _ in 0..10 {
            r.step(cmd, tau_s / 10.0);
        }
        // THEN it is at 1 − 1/e of the step
        let expected = 0.1 * (1.0 - (-1.0f64).exp());
        assert!(
            (r.state.speed_mps - expected).abs() < 0.002,
            "speed {} after one tau, expected {expected}",
            r.state.speed_mps
        );
    }

    #[test]
    fn large_step_is_acceleration_limited() {
        let mut r = rover();
        let cmd = RoverCommand {
            speed_mps: 0.75,
            turn_rate_radps: 0.0,
        };
        let mut last = 0.0;
        for _ in 0..100 {
            r.step(cmd, 0.01);
            let accel = (r.state.speed_mps - last) / 0.01;
            assert!(accel <= r.params.max_accel_mps2 + 1e-9, "accel {accel}");
            last = r.state.speed_mps;
        }
        // 0.2 s at 1.5 m/s² = 0.3 m/s: the limit, not the lag, set the start.
        let mut r2 = rover();
        r2.step(cmd, 0.2);
        assert!((r2.state.speed_mps - 0.3).abs() < 1e-9);
    }

    #[test]
    fn saturation_holds_at_the_limits() {
        let mut r = rover();
        let cmd = RoverCommand {
            speed_mps: 5.0,
            turn_rate_radps: -9.0,
        };
        r.step(cmd, 5.0);
        assert!((r.state.speed_mps - 0.75).abs() < 1e-9);
        assert!((r.state.turn_rate_radps + 1.75).abs() < 1e-9);
        r.step(
            RoverCommand {
                speed_mps: -5.0,
                turn_rate_radps: 9.0,
            },
            5.0,
        );
        assert!((r.state.speed_mps + 0.75).abs() < 1e-9);
        assert!((r.state.turn_rate_radps - 1.75).abs() < 1e-9);
    }

    #[test]
    fn constant_command_drives_a_circle_of_radius_v_over_omega() {
        // GIVEN v = 0.5 m/s, ω = 1 rad/s, stepped at the 100 ms control period
        let mut r = rover();
        let cmd = RoverCommand {
            speed_mps: 0.5,
            turn_rate_radps: 1.0,
        };
        for _ in 0..20 {
            r.step(cmd, 0.1);
        }
        // WHEN it runs exactly three periods
        let period_s = 2.0 * std::f64::consts::PI / 1.0;
        let n = 300;
        let mut points = Vec::with_capacity(n);
        for _ in 0..n {
            r.step(cmd, 3.0 * period_s / n as f64);
            points.push(r.state.pos_m);
        }
        // THEN every point is v/ω from the centre, within 1 %
        let centre = points.iter().sum::<Vector2<f64>>() / n as f64;
        for p in &points {
            let radius = (p - centre).norm();
            assert!((radius - 0.5).abs() < 0.005, "radius {radius}");
        }
    }

    #[test]
    fn control_point_velocity_matches_finite_differences() {
        let mut r = rover();
        let cmd = RoverCommand {
            speed_mps: 0.6,
            turn_rate_radps: 0.8,
        };
        r.step(cmd, 1.0); // settle at constant (v, ω)
        let h_s = 1e-4;
        let before = r.control_point();
        let predicted = r.control_point_velocity();
        r.step(cmd, h_s);
        let measured = (r.control_point() - before) / h_s;
        assert!(
            (measured - predicted).norm() < 1e-4,
            "measured {measured:?}, predicted {predicted:?}"
        );
        // And the axle midpoint sits a behind the control point.
        assert!(((r.control_point() - r.state.pos_m).norm() - 0.15).abs() < 1e-12);
    }

    #[test]
    fn non_finite_commands_are_read_as_stop() {
        let mut r = rover();
        r.step(
            RoverCommand {
                speed_mps: f64::NAN,
                turn_rate_radps: f64::INFINITY,
            },
            1.0,
        );
        assert_eq!(r.state.pos_m, Vector2::zeros());
        assert_eq!(r.state.speed_mps, 0.0);
        r.step(RoverCommand::STOP, f64::NAN);
        assert!(r.state.yaw_rad.is_finite());
    }

    #[test]
    fn bad_params_are_refused_by_name() {
        let params = RoverParams {
            max_speed_mps: -1.0,
            ..RoverParams::default()
        };
        let err = Rover::new(params, RoverState::default()).unwrap_err();
        assert!(err.to_string().contains("rover.max_speed_mps"), "{err}");
    }

    fn car() -> Rover {
        Rover::new(RoverParams::car(), RoverState::default()).expect("car params")
    }

    #[test]
    fn the_default_is_the_pioneer_and_brakes_as_it_accelerates() {
        let p = RoverParams::default();
        assert_eq!(p, RoverParams::pioneer());
        assert_eq!(p.max_decel_mps2, p.max_accel_mps2);
        assert_eq!(p.min_turn_radius_m, 0.0);
        // It still turns on the spot.
        let mut r = rover();
        r.step(
            RoverCommand {
                speed_mps: 0.0,
                turn_rate_radps: 1.0,
            },
            2.0,
        );
        assert!((r.state.turn_rate_radps - 1.0).abs() < 1e-6);
    }

    /// GIVEN the car at rest WHEN asked for 6 m/s, then for 0 THEN it
    /// reaches several m/s with a lag of most of a second, never speeds up
    /// faster than 2.5 m/s² nor brakes harder than 3 m/s², and stops.
    #[test]
    fn car_speed_follows_with_lag_and_accel_decel_limits() {
        let mut r = car();
        let go = RoverCommand {
            speed_mps: 6.0,
            turn_rate_radps: 0.0,
        };
        let h_s = 0.01;
        let mut last = 0.0;
        let (mut max_accel, mut t_63) = (0.0f64, None);
        for i in 1..=1000 {
            r.step(go, h_s);
            max_accel = max_accel.max((r.state.speed_mps - last) / h_s);
            last = r.state.speed_mps;
            if t_63.is_none() && r.state.speed_mps >= 0.632 * 6.0 {
                t_63 = Some(i as f64 * h_s);
            }
        }
        assert!(
            (r.state.speed_mps - 6.0).abs() < 1e-3,
            "{}",
            r.state.speed_mps
        );
        assert!(max_accel <= CAR_MAX_ACCEL_MPS2 + 1e-9, "accel {max_accel}");
        assert!(
            max_accel > 0.95 * CAR_MAX_ACCEL_MPS2,
            "the limit binds: {max_accel}"
        );
        // Limited at 2.5 m/s² first (1.5 s to 3.8 m/s), then the lag.
        let t_63 = t_63.expect("reached 63 %");
        assert!((1.4..2.5).contains(&t_63), "63 % after {t_63} s");
        let mut max_decel = 0.0f64;
        for _ in 0..1000 {
            r.step(RoverCommand::STOP, h_s);
            max_decel = max_decel.max((last - r.state.speed_mps) / h_s);
            last = r.state.speed_mps;
        }
        assert!(max_decel <= CAR_MAX_DECEL_MPS2 + 1e-9, "decel {max_decel}");
        assert!(
            max_decel > 0.95 * CAR_MAX_DECEL_MPS2,
            "the limit binds: {max_decel}"
        );
        assert!(r.state.speed_mps.abs() < 1e-3);
        // Its top speed is the profile's.
        r.step(
            RoverCommand {
                speed_mps: 50.0,
                turn_rate_radps: 0.0,
            },
            20.0,
        );
        assert!((r.state.speed_mps - CAR_MAX_SPEED_MPS).abs() < 1e-6);
        const { assert!(CAR_MAX_SPEED_MPS >= 5.0) };
    }

    /// GIVEN the car WHEN asked to turn hard at several speeds THEN its turn
    /// rate never exceeds |v| / R_min (nor the rate limit): it drives a
    /// circle no tighter than R_min, and standing still it does not turn.
    #[test]
    fn car_turns_no_tighter_than_its_minimum_radius() {
        for speed_mps in [0.0, 1.0, 2.0, 3.0, 6.0] {
            let mut r = car();
            let cmd = RoverCommand {
                speed_mps,
                turn_rate_radps: 5.0,
            };
            for _ in 0..1500 {
                r.step(cmd, 0.01);
                let limit =
                    (r.state.speed_mps.abs() / CAR_MIN_TURN_RADIUS_M).min(CAR_MAX_TURN_RATE_RADPS);
                assert!(
                    r.state.turn_rate_radps.abs() <= limit + 1e-9,
                    "at {speed_mps} m/s: ω {} > {limit}",
                    r.state.turn_rate_radps
                );
            }
            let v = r.state.speed_mps;
            let w = r.state.turn_rate_radps;
            if speed_mps == 0.0 {
                assert_eq!(w, 0.0, "no turn on the spot");
                assert_eq!(r.state.yaw_rad, 0.0);
                continue;
            }
            let radius_m = v / w;
            assert!(
                radius_m >= CAR_MIN_TURN_RADIUS_M - 1e-6,
                "at {speed_mps} m/s: radius {radius_m}"
            );
            // At low speed the radius binds; at high speed the rate limit.
            let expected = (v / CAR_MIN_TURN_RADIUS_M).min(CAR_MAX_TURN_RATE_RADPS);
            assert!((w - expected).abs() < 1e-6, "at {speed_mps} m/s: ω {w}");
        }
    }

    #[test]
    fn point_velocity_of_the_control_point_is_eq_2_4() {
        let mut r = rover();
        r.state = RoverState {
            pos_m: Vector2::new(1.0, 2.0),
            yaw_rad: 0.7,
            speed_mps: 0.4,
            turn_rate_radps: -0.9,
        };
        let a = r.params.control_point_m;
        let via_point = r.point_velocity(Vector2::new(a, 0.0));
        assert!((via_point - r.control_point_velocity()).norm() < 1e-12);
    }
}
