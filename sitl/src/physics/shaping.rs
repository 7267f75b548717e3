//! ArduPilot's kinematic input shaping, restated for the ArduCopter-like
//! copter: the square-root controller and the jerk- and acceleration-limited
//! velocity and position shapers of `libraries/AP_Math/control.cpp`
//! (`sqrt_controller`, `shape_accel`, `shape_vel_accel`,
//! `shape_pos_vel_accel`, `limit_accel_xy`), in the form of the 4.6 / 4.7
//! releases that the measured firmware (master of 2025-10-24) was built from.
//!
//! In: an error or a commanded velocity / position, the shaper's own
//! velocity and acceleration, the limits and the time step `dt_s`.
//! Out: the new acceleration of the shaped path (the shapers update it in
//! place, the caller integrates position and velocity).
//!
//! Known limitations: acceleration limits are symmetric (ArduCopter's
//! vertical shaper allows a different downward limit; GUIDED uses the same
//! one both ways), and the terrain / EKF-reset offsets of AC_PosControl are
//! not modelled.

use nalgebra::Vector2;

/// Piecewise linear / square-root controller: `p·error` near zero and
/// `sqrt(2·lim·(|error| − lim/(2p²)))` beyond `lim/p²`, so that the rate it
/// asks for can be stopped within `second_ord_lim`. Never more than
/// `|error|/dt_s`, so one step cannot overshoot. `second_ord_lim ≤ 0` is a
/// plain P controller; `p = 0` a pure square root.
pub fn sqrt_controller(error: f64, p: f64, second_ord_lim: f64, dt_s: f64) -> f64 {
    let rate = if second_ord_lim <= 0.0 {
        error * p
    } else if p == 0.0 {
        error.signum() * (2.0 * second_ord_lim * error.abs()).sqrt()
    } else {
        let linear_dist = second_ord_lim / (p * p);
        if error.abs() > linear_dist {
            error.signum() * (2.0 * second_ord_lim * (error.abs() - 0.5 * linear_dist)).sqrt()
        } else {
            error * p
        }
    };
    if dt_s > 0.0 {
        let max = error.abs() / dt_s;
        rate.clamp(-max, max)
    } else {
        rate
    }
}

/// [`sqrt_controller`] along the direction of a 2-D error.
pub fn sqrt_controller_2d(
    error: Vector2<f64>,
    p: f64,
    second_ord_lim: f64,
    dt_s: f64,
) -> Vector2<f64> {
    let length = error.norm();
    if length <= 0.0 || !length.is_finite() {
        return Vector2::zeros();
    }
    error * (sqrt_controller(length, p, second_ord_lim, dt_s) / length)
}

/// `v` shortened to at most `max` (a non-positive `max` leaves it).
pub fn limit_length(v: Vector2<f64>, max: f64) -> Vector2<f64> {
    let n = v.norm();
    if max > 0.0 && n > max {
        v * (max / n)
    } else {
        v
    }
}

/// Moves `accel` towards `target` by at most `jerk_max·dt_s`.
pub fn shape_accel(target: f64, accel: &mut f64, jerk_max: f64, dt_s: f64) {
    if dt_s > 0.0 {
        let step = jerk_max * dt_s;
        *accel += (target - *accel).clamp(-step, step);
    }
}

/// [`shape_accel`] for a 2-D acceleration (the change is limited in length).
pub fn shape_accel_2d(target: Vector2<f64>, accel: &mut Vector2<f64>, jerk_max: f64, dt_s: f64) {
    if dt_s > 0.0 {
        *accel += limit_length(target - *accel, jerk_max * dt_s);
    }
}

/// Limits `accel` to `accel_max`, keeping the part across `vel` first
/// (turning matters more than speeding up); a simple length limit when
/// `vel` is zero.
pub fn limit_accel_2d(vel: Vector2<f64>, accel: Vector2<f64>, accel_max: f64) -> Vector2<f64> {
    if accel_max <= 0.0 || accel.norm() <= accel_max {
        return accel;
    }
    let Some(along) = vel.try_normalize(f64::EPSILON) else {
        return limit_length(accel, accel_max);
    };
    let forward = along.dot(&accel);
    let cross = accel - along * forward;
    if cross.norm() >= accel_max {
        return limit_length(cross, accel_max);
    }
    let forward_max = (accel_max * accel_max - cross.norm_squared())
        .max(0.0)
        .sqrt();
    cross + along * forward.clamp(-forward_max, forward_max)
}

/// Shapes the acceleration of a path at velocity `vel` towards `vel_cmd`
/// plus the feed-forward `accel_ff`: the correction is a square-root
/// controller on the velocity error with gain `jerk_max / accel_max`,
/// limited to ±`accel_max`, and the acceleration changes at most at
/// `jerk_max`.
pub fn shape_vel_accel(
    vel_cmd: f64,
    accel_ff: f64,
    vel: f64,
    accel: &mut f64,
    accel_max: f64,
    jerk_max: f64,
    dt_s: f64,
) {
    let correction = sqrt_controller(vel_cmd - vel, jerk_max / accel_max, jerk_max, dt_s)
        .clamp(-accel_max, accel_max);
    shape_accel(correction + accel_ff, accel, jerk_max, dt_s);
}

/// [`shape_vel_accel`] in 2-D, the correction limited by [`limit_accel_2d`].
pub fn shape_vel_accel_2d(
    vel_cmd: Vector2<f64>,
    accel_ff: Vector2<f64>,
    vel: Vector2<f64>,
    accel: &mut Vector2<f64>,
    accel_max: f64,
    jerk_max: f64,
    dt_s: f64,
) {
    let correction = sqrt_controller_2d(vel_cmd - vel, jerk_max / accel_max, jerk_max, dt_s);
    let correction = limit_accel_2d(vel, correction, accel_max);
    shape_accel_2d(correction + accel_ff, accel, jerk_max, dt_s);
}

/// Shapes the acceleration of a path at (`pos`, `vel`) towards a position
/// target moving at `vel_cmd` with `accel_ff`: the position error asks for a
/// correction velocity (square root, gain `jerk_max / (2·accel_max)`, half
/// the acceleration so that corners stay inside the limits; at most
/// `vel_corr_max`), which [`shape_vel_accel`] then reaches.
#[allow(clippy::too_many_arguments)]
pub fn shape_pos_vel_accel(
    pos_cmd: f64,
    vel_cmd: f64,
    accel_ff: f64,
    pos: f64,
    vel: f64,
    accel: &mut f64,
    vel_corr_min: f64,
    vel_corr_max: f64,
    accel_max: f64,
    jerk_max: f64,
    dt_s: f64,
) {
    let correction = sqrt_controller(
        pos_cmd - pos,
        0.5 * jerk_max / accel_max,
        0.5 * accel_max,
        dt_s,
    )
    .clamp(vel_corr_min, vel_corr_max);
    shape_vel_accel(
        vel_cmd + correction,
        accel_ff,
        vel,
        accel,
        accel_max,
        jerk_max,
        dt_s,
    );
}

/// [`shape_pos_vel_accel`] in 2-D; the correction velocity is at most
/// `vel_corr_max` long.
#[allow(clippy::too_many_arguments)]
pub fn shape_pos_vel_accel_2d(
    pos_cmd: Vector2<f64>,
    vel_cmd: Vector2<f64>,
    accel_ff: Vector2<f64>,
    pos: Vector2<f64>,
    vel: Vector2<f64>,
    accel: &mut Vector2<f64>,
    vel_corr_max: f64,
    accel_max: f64,
    jerk_max: f64,
    dt_s: f64,
) {
    let correction = sqrt_controller_2d(
        pos_cmd - pos,
        0.5 * jerk_max / accel_max,
        0.5 * accel_max,
        dt_s,
    );
    let correction = limit_length(correction, vel_corr_max);
    shape_vel_accel_2d(
        vel_cmd + correction,
        accel_ff,
        vel,
        accel,
        accel_max,
        jerk_max,
        dt_s,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sqrt_controller_is_linear_near_zero_and_a_square_root_beyond() {
        // p = 2, lim = 5: linear up to 5/4 = 1.25.
        assert!((sqrt_controller(0.5, 2.0, 5.0, 0.0) - 1.0).abs() < 1e-12);
        assert!((sqrt_controller(-1.0, 2.0, 5.0, 0.0) + 2.0).abs() < 1e-12);
        let beyond = sqrt_controller(3.0, 2.0, 5.0, 0.0);
        assert!((beyond - (2.0f64 * 5.0 * (3.0 - 0.625)).sqrt()).abs() < 1e-12);
        // Continuous at the switch: both branches give p·1.25 = 2.5 there.
        let a = sqrt_controller(1.25 - 1e-9, 2.0, 5.0, 0.0);
        let b = sqrt_controller(1.25 + 1e-9, 2.0, 5.0, 0.0);
        assert!((a - b).abs() < 1e-6, "{a} {b}");
        // Never past the error within one step (p·dt > 1 would be).
        assert!((sqrt_controller(0.001, 2.0, 5.0, 1.0) - 0.001).abs() < 1e-15);
        assert!((sqrt_controller(0.001, 2.0, 5.0, 0.1) - 0.002).abs() < 1e-15);
        assert_eq!(sqrt_controller(0.0, 2.0, 5.0, 0.01), 0.0);
    }

    #[test]
    fn velocity_shaping_respects_acceleration_and_jerk_limits_and_arrives() {
        // GIVEN a path at rest, WHEN shaped to 2 m/s with 2.5 m/s², 5 m/s³
        let (mut v, mut a, dt) = (0.0, 0.0, 0.0025);
        let mut max_a: f64 = 0.0;
        for _ in 0..4000 {
            let before = a;
            shape_vel_accel(2.0, 0.0, v, &mut a, 2.5, 5.0, dt);
            assert!((a - before).abs() <= 5.0 * dt + 1e-12, "jerk");
            v += a * dt;
            max_a = max_a.max(a.abs());
        }
        // THEN it never exceeds 2.5 m/s², uses it, and ends on 2 m/s
        assert!(max_a <= 2.5 + 1e-9 && max_a > 2.4, "{max_a}");
        assert!((v - 2.0).abs() < 1e-3, "{v}");
        assert!(a.abs() < 1e-3);
    }

    #[test]
    fn position_shaping_arrives_without_overshoot_in_2d() {
        let (mut p, mut v, mut a) = (Vector2::zeros(), Vector2::zeros(), Vector2::zeros());
        let goal = Vector2::new(3.0, -4.0);
        let dt = 0.0025;
        let mut closest_after: f64 = f64::INFINITY;
        for k in 0..8000 {
            shape_pos_vel_accel_2d(
                goal,
                Vector2::zeros(),
                Vector2::zeros(),
                p,
                v,
                &mut a,
                10.0,
                2.5,
                5.0,
                dt,
            );
            p += v * dt + a * (0.5 * dt * dt);
            v += a * dt;
            assert!(a.norm() <= 2.5 + 1e-6, "accel {}", a.norm());
            if k > 4000 {
                closest_after = closest_after.min((goal - p).norm());
            }
        }
        assert!((goal - p).norm() < 0.01, "{p:?}");
        // Along the line to the goal it does not go past it by more than 5 cm.
        let along = p.dot(&goal.normalize());
        assert!(along < 5.05, "{along}");
        assert!(closest_after < 0.01);
    }

    #[test]
    fn cross_track_acceleration_has_priority() {
        let limited = limit_accel_2d(Vector2::new(1.0, 0.0), Vector2::new(3.0, 2.0), 2.5);
        assert!((limited.norm() - 2.5).abs() < 1e-12);
        assert!(
            (limited.y - 2.0).abs() < 1e-12,
            "the turn is kept: {limited:?}"
        );
        let small = Vector2::new(0.3, 0.4);
        assert_eq!(limit_accel_2d(Vector2::new(1.0, 0.0), small, 2.5), small);
        assert_eq!(limit_length(Vector2::new(3.0, 4.0), 1.0).norm(), 1.0);
    }
}
