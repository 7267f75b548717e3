//! The formation as a virtual structure (thesis 2.14–2.19, 2.26–2.27, 2.41).
//!
//! Robot space `x = [h1; h2]`: the UGV control point and the UAV position, in
//! the mission ENU frame. Formation space `q = [xf, yf, zf, ρ, α, β]`: the
//! virtual robot (the UGV control point) and the spherical shape of the 3D
//! line from the UGV to the UAV.
//!
//! In: positions and formation variables. Out: the transforms, their
//! Jacobians, pseudo-inverses and null-space projectors. Pure.
//!
//! Known limitation, by construction of the spherical coordinates: `J(x)` does
//! not exist at β = ±π/2 (UAV straight above the UGV) or ρ = 0, where α is
//! undefined. [`shape_pinv`] gives the pseudo-inverse of the shape rows in a
//! closed form that stays finite through that singularity.

use crate::core::frames::Enu;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

/// 3×6 task Jacobian (rows of position or of shape).
pub type TaskJacobian = SMatrix<f64, 3, 6>;
/// 6×3 pseudo-inverse of a task Jacobian.
pub type TaskPinv = SMatrix<f64, 6, 3>;

/// Robot-space variables `x = [h1; h2]` (2.14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotVars {
    /// UGV control point (z = 0 for a ground vehicle, kept for the formalism).
    pub h1: Enu,
    /// UAV position.
    pub h2: Enu,
}

/// Formation-space variables `q = [xf, yf, zf, ρ, α, β]` (2.15).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationVars {
    /// The virtual robot: the UGV control point.
    pub pos: Enu,
    pub rho_m: f64,
    /// Azimuth of the UAV seen from the UGV, counter-clockwise from east.
    pub alpha_rad: f64,
    /// Elevation of the UAV above the UGV's horizontal plane.
    pub beta_rad: f64,
}

impl RobotVars {
    pub fn as_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.h1.0.x,
            self.h1.0.y,
            self.h1.0.z,
            self.h2.0.x,
            self.h2.0.y,
            self.h2.0.z,
        )
    }
}

impl FormationVars {
    pub fn as_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.pos.0.x,
            self.pos.0.y,
            self.pos.0.z,
            self.rho_m,
            self.alpha_rad,
            self.beta_rad,
        )
    }
    /// The UAV offset from the UGV, h2 − h1, that this shape describes.
    pub fn offset(&self) -> Vector3<f64> {
        shape_offset(self.rho_m, self.alpha_rad, self.beta_rad)
    }
}

/// h2 − h1 for the shape (ρ, α, β): ρ[cosα cosβ, sinα cosβ, sinβ] (from 2.19).
pub fn shape_offset(rho_m: f64, alpha_rad: f64, beta_rad: f64) -> Vector3<f64> {
    let (sa, ca) = alpha_rad.sin_cos();
    let (sb, cb) = beta_rad.sin_cos();
    Vector3::new(rho_m * ca * cb, rho_m * sa * cb, rho_m * sb)
}

/// The direct transform q = f(x) (2.16–2.17). At the singularity (UAV straight
/// above) atan2 returns α = 0, which is as good as any value there.
pub fn forward(x: &RobotVars) -> FormationVars {
    let d = x.h2.0 - x.h1.0;
    let horizontal = (d.x * d.x + d.y * d.y).sqrt();
    FormationVars {
        pos: x.h1,
        rho_m: d.norm(),
        alpha_rad: d.y.atan2(d.x),
        beta_rad: d.z.atan2(horizontal),
    }
}

/// The inverse transform x = f⁻¹(q) (2.18–2.19).
pub fn inverse(q: &FormationVars) -> RobotVars {
    RobotVars {
        h1: q.pos,
        h2: Enu(q.pos.0 + q.offset()),
    }
}

/// M(q) = ∂(h2 − h1)/∂(ρ, α, β): the lower-right block of J⁻¹(q) (2.27).
pub fn shape_offset_jacobian(rho_m: f64, alpha_rad: f64, beta_rad: f64) -> Matrix3<f64> {
    let (sa, ca) = alpha_rad.sin_cos();
    let (sb, cb) = beta_rad.sin_cos();
    Matrix3::new(
        ca * cb,
        -rho_m * sa * cb,
        -rho_m * ca * sb,
        sa * cb,
        rho_m * ca * cb,
        -rho_m * sa * sb,
        sb,
        0.0,
        rho_m * cb,
    )
}

/// J⁻¹(q) = ∂x/∂q (2.26–2.27).
pub fn jacobian_inverse(q: &FormationVars) -> Matrix6<f64> {
    let m = shape_offset_jacobian(q.rho_m, q.alpha_rad, q.beta_rad);
    let mut j = Matrix6::zeros();
    for i in 0..3 {
        j[(i, i)] = 1.0;
        j[(i + 3, i)] = 1.0;
    }
    j.fixed_view_mut::<3, 3>(3, 3).copy_from(&m);
    j
}

/// J(x) = ∂q/∂x, the Jacobian of the direct transform (2.41), analytic.
/// `None` where it does not exist: UAV on the UGV (ρ = 0) or straight above
/// it (β = ±π/2).
pub fn jacobian(x: &RobotVars) -> Option<Matrix6<f64>> {
    let d = x.h2.0 - x.h1.0;
    let r2 = d.x * d.x + d.y * d.y;
    let rho2 = r2 + d.z * d.z;
    let r = r2.sqrt();
    let rho = rho2.sqrt();
    if r < SINGULAR_HORIZONTAL_M || rho < SINGULAR_HORIZONTAL_M {
        return None;
    }
    // Rows of (ρ, α, β) as functions of Δ = h2 − h1.
    let drho = Vector3::new(d.x / rho, d.y / rho, d.z / rho);
    let dalpha = Vector3::new(-d.y / r2, d.x / r2, 0.0);
    let dbeta = Vector3::new(-d.x * d.z / (rho2 * r), -d.y * d.z / (rho2 * r), r / rho2);
    let mut j = Matrix6::zeros();
    for i in 0..3 {
        j[(i, i)] = 1.0;
    }
    for (row, g) in [(3, drho), (4, dalpha), (5, dbeta)] {
        for k in 0..3 {
            j[(row, k)] = -g[k];
            j[(row, k + 3)] = g[k];
        }
    }
    Some(j)
}

/// Below this horizontal UAV–UGV distance (m), J(x) is treated as singular.
pub const SINGULAR_HORIZONTAL_M: f64 = 1e-9;

/// The position rows Jp of J (2.41): the virtual robot is h1, so Jp = [I 0].
pub fn position_jacobian() -> TaskJacobian {
    let mut jp = TaskJacobian::zeros();
    for i in 0..3 {
        jp[(i, i)] = 1.0;
    }
    jp
}

/// The shape rows Js of J(x) (2.41), where J exists.
pub fn shape_jacobian(x: &RobotVars) -> Option<TaskJacobian> {
    jacobian(x).map(|j| j.fixed_view::<3, 6>(3, 0).into_owned())
}

/// Js⁺ in closed form: Js = [−M⁻¹ M⁻¹] gives Js⁺ = Jsᵀ(JsJsᵀ)⁻¹ = ½[−M; M].
/// Equal to the SVD pseudo-inverse wherever J exists (tested), and finite at
/// β = ±π/2 where J does not: the formation's shape pseudo-inverse without
/// the singularity of the spherical coordinates.
pub fn shape_pinv(q: &FormationVars) -> TaskPinv {
    let m = shape_offset_jacobian(q.rho_m, q.alpha_rad, q.beta_rad);
    let mut p = TaskPinv::zeros();
    p.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-0.5 * m));
    p.fixed_view_mut::<3, 3>(3, 0).copy_from(&(0.5 * m));
    p
}

/// Moore–Penrose pseudo-inverse of a task Jacobian: Jᵀ(JJᵀ)⁻¹ when J has
/// full row rank (exact), the SVD's otherwise. (nalgebra's SVD can stop short
/// of full accuracy on ill-conditioned 3×6 inputs: seen at β = 1.4 rad.)
pub fn pinv(j: &TaskJacobian) -> Option<TaskPinv> {
    let gram = j * j.transpose();
    match gram.try_inverse() {
        Some(inv) if inv.iter().all(|v| v.is_finite()) => Some(j.transpose() * inv),
        _ => j.pseudo_inverse(PINV_EPS).ok(),
    }
}

/// Singular values below this are treated as zero by [`pinv`].
pub const PINV_EPS: f64 = 1e-9;

/// The null-space projector I − J⁺J of a task (2.42–2.43).
pub fn null_projector(j: &TaskJacobian, j_pinv: &TaskPinv) -> Matrix6<f64> {
    Matrix6::identity() - j_pinv * j
}

/// Two tasks with priority (2.42 / 2.43):
/// ẋ = J_hi⁺ q̇_hi + (I − J_hi⁺J_hi) J_lo⁺ q̇_lo.
pub fn prioritised(
    j_hi: &TaskJacobian,
    j_hi_pinv: &TaskPinv,
    qdot_hi: &Vector3<f64>,
    j_lo_pinv: &TaskPinv,
    qdot_lo: &Vector3<f64>,
) -> Vector6<f64> {
    j_hi_pinv * qdot_hi + null_projector(j_hi, j_hi_pinv) * (j_lo_pinv * qdot_lo)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    fn robot(h1: [f64; 3], h2: [f64; 3]) -> RobotVars {
        RobotVars {
            h1: Enu::new(h1[0], h1[1], h1[2]),
            h2: Enu::new(h2[0], h2[1], h2[2]),
        }
    }

    fn formation(p: [f64; 3], rho: f64, alpha: f64, beta: f64) -> FormationVars {
        FormationVars {
            pos: Enu::new(p[0], p[1], p[2]),
            rho_m: rho,
            alpha_rad: alpha,
            beta_rad: beta,
        }
    }

    proptest! {
        /// f(f⁻¹(q)) = q away from the singularities.
        #[test]
        fn forward_inverts_inverse(px in -5.0..5.0f64, py in -5.0..5.0f64, rho in 0.2..3.0f64,
                                   alpha in -3.1..3.1f64, beta in -1.4..1.4f64) {
            let q = formation([px, py, 0.0], rho, alpha, beta);
            let back = forward(&inverse(&q));
            prop_assert!((back.as_vector() - q.as_vector()).norm() < 1e-9);
        }

        /// J(x)·J⁻¹(q) = I away from the singularities.
        #[test]
        fn jacobians_are_inverse(rho in 0.2..3.0f64, alpha in -3.1..3.1f64, beta in -1.4..1.4f64) {
            let q = formation([0.3, -0.2, 0.0], rho, alpha, beta);
            let j = jacobian(&inverse(&q)).unwrap();
            let prod = j * jacobian_inverse(&q);
            prop_assert!((prod - Matrix6::identity()).norm() < 1e-9);
        }

        /// The closed-form Js⁺ is the Moore–Penrose pseudo-inverse where J
        /// exists: it meets the four Penrose conditions and equals Jᵀ(JJᵀ)⁻¹.
        #[test]
        fn shape_pinv_closed_form_is_the_pseudo_inverse(rho in 0.2..3.0f64, alpha in -3.1..3.1f64, beta in -1.4..1.4f64) {
            let q = formation([1.0, 2.0, 0.0], rho, alpha, beta);
            let js = shape_jacobian(&inverse(&q)).unwrap();
            let p = shape_pinv(&q);
            let scale = 1.0 + js.norm() * p.norm();
            prop_assert!((js * p * js - js).norm() < 1e-9 * scale * js.norm());
            prop_assert!((p * js * p - p).norm() < 1e-9 * scale * p.norm());
            prop_assert!(((js * p).transpose() - js * p).norm() < 1e-9 * scale);
            prop_assert!(((p * js).transpose() - p * js).norm() < 1e-9 * scale);
            let normal = pinv(&js).unwrap();
            prop_assert!((normal - p).norm() < 1e-9 * scale * (1.0 + p.norm()));
        }

        /// Null-space projectors are idempotent, and the higher-priority task
        /// is met exactly whatever the lower one asks.
        #[test]
        fn priorities(rho in 0.3..2.0f64, alpha in -3.0..3.0f64, beta in -1.3..1.3f64,
                      a in -1.0..1.0f64, b in -1.0..1.0f64, c in -1.0..1.0f64) {
            let q = formation([0.0, 0.0, 0.0], rho, alpha, beta);
            let x = inverse(&q);
            let jp = position_jacobian();
            let js = shape_jacobian(&x).unwrap();
            let jp_pinv = pinv(&jp).unwrap();
            let js_pinv = shape_pinv(&q);
            for (j, jpv) in [(jp, jp_pinv), (js, js_pinv)] {
                let n = null_projector(&j, &jpv);
                prop_assert!((n * n - n).norm() < 1e-9);
            }
            let qp = Vector3::new(a, b, 0.0);
            let qs = Vector3::new(c, -a, b);
            // Position first (2.42): Jp·ẋ = q̇p exactly.
            let xdot = prioritised(&jp, &jp_pinv, &qp, &js_pinv, &qs);
            prop_assert!((jp * xdot - qp).norm() < 1e-9);
            // Shape first (2.43): Js·ẋ = q̇s exactly.
            let xdot = prioritised(&js, &js_pinv, &qs, &jp_pinv, &qp);
            prop_assert!((js * xdot - qs).norm() < 1e-9);
        }
    }

    /// J⁻¹ against central finite differences of f⁻¹.
    #[test]
    fn jacobian_inverse_matches_finite_differences() {
        let q = formation([0.4, -1.0, 0.0], 1.2, 0.7, 0.9);
        let analytic = jacobian_inverse(&q);
        let h = 1e-6;
        for k in 0..6 {
            let mut plus = q.as_vector();
            let mut minus = q.as_vector();
            plus[k] += h;
            minus[k] -= h;
            let of = |v: Vector6<f64>| {
                inverse(&formation([v[0], v[1], v[2]], v[3], v[4], v[5])).as_vector()
            };
            let column = (of(plus) - of(minus)) / (2.0 * h);
            assert!(
                (column - analytic.column(k)).norm() < 1e-6,
                "column {k}: {column} vs {}",
                analytic.column(k)
            );
        }
    }

    #[test]
    fn singular_straight_above_but_pinv_finite() {
        let x = robot([1.0, 1.0, 0.0], [1.0, 1.0, 1.2]);
        assert!(jacobian(&x).is_none());
        let q = forward(&x);
        assert!((q.beta_rad - FRAC_PI_2).abs() < 1e-12);
        let p = shape_pinv(&q);
        assert!(p.iter().all(|v| v.is_finite()));
        // A pure ρ rate moves the UAV up and the UGV down, half each.
        let xdot = p * Vector3::new(1.0, 0.0, 0.0);
        assert!((xdot[5] - 0.5).abs() < 1e-12 && (xdot[2] + 0.5).abs() < 1e-12);
    }
}
