//! Seeded Gaussian measurement noise for the simulated telemetry.
//!
//! In: a seed, a [`NoiseModel`] (standard deviations) and true values.
//! Out: measured values = truth + N(0, σ²) per component, drawn from a
//! `SmallRng` seeded once, so a run is repeatable for a given seed and
//! sequence of calls. With σ = 0 the input comes back unchanged, exactly,
//! and no random number is drawn.
//!
//! Known limitations: white noise only (no bias, drift or correlation
//! between samples); `SmallRng`'s stream may change between `rand` releases,
//! so a seed reproduces a run only for one build.

use nalgebra::Vector3;
use rand::rngs::SmallRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use super::{non_negative, wrap_angle_rad, PhysicsError};

/// Standard deviations of the measurement noise.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseModel {
    /// Per-axis position noise, m (≥ 0).
    pub position_sigma_m: f64,
    /// Yaw noise, rad (≥ 0).
    pub yaw_sigma_rad: f64,
}

/// A seeded noise source.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: SmallRng,
    position: Option<Normal<f64>>,
    yaw: Option<Normal<f64>>,
}

impl Noise {
    /// A noise source; refuses negative or non-finite standard deviations.
    pub fn new(seed: u64, model: NoiseModel) -> Result<Self, PhysicsError> {
        Ok(Self {
            rng: SmallRng::seed_from_u64(seed),
            position: normal("noise.position_sigma_m", model.position_sigma_m)?,
            yaw: normal("noise.yaw_sigma_rad", model.yaw_sigma_rad)?,
        })
    }

    /// True position + independent noise on each axis.
    pub fn measure_position(&mut self, true_m: Vector3<f64>) -> Vector3<f64> {
        match &self.position {
            None => true_m,
            Some(n) => true_m.map(|x| x + n.sample(&mut self.rng)),
        }
    }

    /// True yaw + noise, wrapped to (−π, π].
    pub fn measure_yaw(&mut self, true_rad: f64) -> f64 {
        match &self.yaw {
            None => true_rad,
            Some(n) => wrap_angle_rad(true_rad + n.sample(&mut self.rng)),
        }
    }
}

/// N(0, σ²), or `None` for σ = 0 (no noise, no draw).
pub(crate) fn normal(name: &'static str, sigma: f64) -> Result<Option<Normal<f64>>, PhysicsError> {
    non_negative(name, sigma)?;
    if sigma == 0.0 {
        return Ok(None);
    }
    // σ is finite and > 0 here, which is all Normal::new checks.
    Normal::new(0.0, sigma)
        .map(Some)
        .map_err(|_| PhysicsError::NotFinite { name, value: sigma })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: NoiseModel = NoiseModel {
        position_sigma_m: 0.05,
        yaw_sigma_rad: 0.02,
    };

    #[test]
    fn same_seed_gives_the_same_sequence() {
        let mut a = Noise::new(42, MODEL).expect("valid model");
        let mut b = Noise::new(42, MODEL).expect("valid model");
        let mut c = Noise::new(43, MODEL).expect("valid model");
        let p = Vector3::new(1.0, -2.0, 3.0);
        let mut differs_from_other_seed = false;
        for _ in 0..50 {
            let pa = a.measure_position(p);
            assert_eq!(pa, b.measure_position(p));
            assert_eq!(a.measure_yaw(0.5), b.measure_yaw(0.5));
            differs_from_other_seed |= pa != c.measure_position(p);
            c.measure_yaw(0.5);
            assert_ne!(pa, p, "sigma > 0 must perturb the value");
        }
        assert!(differs_from_other_seed);
    }

    #[test]
    fn zero_sigma_is_the_identity() {
        let mut n = Noise::new(7, NoiseModel::default()).expect("valid model");
        let p = Vector3::new(0.1, 0.2, 0.3);
        assert_eq!(n.measure_position(p), p);
        assert_eq!(n.measure_yaw(-3.0), -3.0);
    }

    #[test]
    fn noise_has_the_requested_spread() {
        let mut n = Noise::new(1, MODEL).expect("valid model");
        let samples: Vec<f64> = (0..4000)
            .map(|_| n.measure_position(Vector3::zeros()).x)
            .collect();
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / samples.len() as f64;
        assert!(mean.abs() < 0.005, "mean {mean}");
        assert!((var.sqrt() - 0.05).abs() < 0.005, "sigma {}", var.sqrt());
    }

    #[test]
    fn negative_sigma_is_refused_by_name() {
        let model = NoiseModel {
            position_sigma_m: -0.1,
            yaw_sigma_rad: 0.0,
        };
        let err = Noise::new(0, model).unwrap_err();
        assert!(err.to_string().contains("position_sigma_m"), "{err}");
    }
}
