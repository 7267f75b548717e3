//! The formation control layer (thesis 2.20–2.23, 2.37): desired speed along
//! the path, the corridor, and the saturated formation law. Pure functions.

use nalgebra::Vector3;

/// Speed reduction in sharp curves (2.37): Vd = Vmax / (1 + Lc|ω1|) when the
/// UGV turns faster than `threshold_radps`, else Vmax.
pub fn reduced_speed(
    vmax_mps: f64,
    lc: f64,
    threshold_radps: f64,
    ugv_turn_rate_radps: f64,
) -> f64 {
    let w = ugv_turn_rate_radps.abs();
    if w > threshold_radps {
        vmax_mps / (1.0 + lc * w)
    } else {
        vmax_mps
    }
}

/// The corridor (2.21): the reference speed Ve is Vd inside the corridor of
/// half-width e_c around the path, and zero outside it (the task becomes
/// positioning on the closest point until the robot is back inside).
pub fn corridor_speed(vd_mps: f64, path_distance_m: f64, corridor_m: f64) -> f64 {
    if path_distance_m > corridor_m {
        0.0
    } else {
        vd_mps
    }
}

/// The path velocity V = Ve[cos ψt, sin ψt] (2.20), with zf' = 0.
pub fn path_velocity(ve_mps: f64, tangent_heading_rad: f64) -> Vector3<f64> {
    Vector3::new(
        ve_mps * tangent_heading_rad.cos(),
        ve_mps * tangent_heading_rad.sin(),
        0.0,
    )
}

/// The saturated law q̇r = feedforward + L1 tanh(L2 q̃) (2.22) for a 3-vector
/// block of the formation (position or shape).
pub fn saturated_law(
    feedforward: &Vector3<f64>,
    error: &Vector3<f64>,
    l1: &[f64],
    l2: &[f64],
) -> Vector3<f64> {
    Vector3::from_fn(|i, _| feedforward[i] + l1[i] * (l2[i] * error[i]).tanh())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_reduction_follows_2_37() {
        assert_eq!(reduced_speed(0.65, 1.0, 0.5, 0.3), 0.65);
        assert!((reduced_speed(0.65, 1.0, 0.5, -1.0) - 0.325).abs() < 1e-12);
    }

    #[test]
    fn corridor_stops_the_path_speed_outside() {
        assert_eq!(corridor_speed(0.5, 0.2, 0.15), 0.0);
        assert_eq!(corridor_speed(0.5, 0.1, 0.15), 0.5);
    }

    #[test]
    fn law_saturates_at_l1() {
        let q = saturated_law(
            &Vector3::zeros(),
            &Vector3::new(100.0, -100.0, 0.0),
            &[1.2, 1.5, 3.0],
            &[1.0, 1.0, 1.0],
        );
        assert!((q.x - 1.2).abs() < 1e-9 && (q.y + 1.5).abs() < 1e-9 && q.z == 0.0);
    }
}
