//! Seeded GPS error of a vehicle's position estimate: what makes two
//! vehicles' EKF positions disagree in the field.
//!
//! In: a [`GpsErrorModel`] (constant bias, random-walk rate, white noise), a
//! seed, and sim time. Out: the error (world ENU, m) to add to the true
//! position of everything the vehicle reports as its position
//! (LOCAL_POSITION_NED, GLOBAL_POSITION_INT); the physics, the contacts and
//! the velocity reports never see it.
//!
//! The error is `bias + walk(t) + white(t)`, piecewise constant over GPS
//! epochs of [`GPS_EPOCH_S`] (ArduPilot's GPS_RATE_MS default, 200 ms = 5 Hz):
//! every message a vehicle sends within one epoch carries the same error, so
//! its LOCAL_POSITION_NED and GLOBAL_POSITION_INT agree with each other as an
//! EKF's outputs do.
//! - `bias_*`: constant, m. A shift of the reported position (not of the EKF
//!   origin: GPS_GLOBAL_ORIGIN is where it would be without the bias).
//! - `walk_m_per_min`: a random walk started at 0, one independent walk per
//!   axis (east, north, up). **Definition**: the standard deviation of the
//!   walk's displacement over 60 s, per axis, in m; over `t` seconds it is
//!   `walk_m_per_min · sqrt(t / 60)`. Each epoch adds N(0, q²·T) with
//!   q² = walk² / 60 s and T the epoch. Its derivative (q/√T ≈ 0.3 · walk per
//!   second at 5 Hz) is not put on the velocities, as an EKF's velocity comes
//!   from Doppler and the IMU, not from differencing positions.
//! - `sigma_m`: white noise, N(0, σ²) per axis, drawn afresh each epoch.
//!
//! Presets ([`GpsErrorModel::preset`]): `"none"` (all zero, the default),
//! `"rtk"` (an RTK fix: centimetres) and `"gps"` (a standalone receiver's
//! wander); keys given beside a preset replace its values.
//!
//! Deterministic: the same seed and model give the same error at the same
//! epochs whatever the message rates (the sequence depends on time only).
//! With the all-zero model no random number is drawn and the error is
//! exactly zero. Known limitations: a random walk is unbounded (over an
//! hour it grows √60 ≈ 7.7 times its one-minute figure; a real receiver's
//! error is bounded); the same walk and noise figures apply to the vertical
//! axis (a receiver's vertical error is usually 1.5–2 × the horizontal: give
//! a larger `bias_up_m` for that).

use nalgebra::Vector3;
use rand::rngs::SmallRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use super::{finite, non_negative, PhysicsError};

/// Length of one GPS epoch, s: ArduPilot's GPS_RATE_MS default (200 ms).
pub const GPS_EPOCH_S: f64 = 0.2;
/// Seconds in the walk's reference interval (its figure is per minute).
pub const WALK_REFERENCE_S: f64 = 60.0;
/// Largest |bias| accepted, m: beyond it is a wrong datum, not a GPS error.
pub const MAX_GPS_BIAS_M: f64 = 1000.0;
/// Largest walk rate or white noise accepted, m (per minute for the walk).
pub const MAX_GPS_SPREAD_M: f64 = 100.0;

/// RTK preset: random walk, m per √minute (an RTK fixed solution holds
/// about a centimetre).
pub const RTK_WALK_M_PER_MIN: f64 = 0.01;
/// RTK preset: white noise, m (u-blox F9P RTK: 0.01 m + 1 ppm CEP).
pub const RTK_SIGMA_M: f64 = 0.01;
/// Standalone GPS preset: random walk, m per √minute (an EKF fed by one
/// receiver wanders by about half a metre a minute).
pub const GPS_WALK_M_PER_MIN: f64 = 0.5;
/// Standalone GPS preset: white noise left after the EKF's smoothing, m.
pub const GPS_SIGMA_M: f64 = 0.05;

/// The error figures of one vehicle's GPS (m; see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GpsErrorModel {
    pub bias_east_m: f64,
    pub bias_north_m: f64,
    pub bias_up_m: f64,
    /// Standard deviation of the walk's displacement after 60 s, per axis, m.
    pub walk_m_per_min: f64,
    /// White noise per axis, m.
    pub sigma_m: f64,
}

impl GpsErrorModel {
    /// A named preset: `"none"`, `"rtk"` or `"gps"` (biases zero in all).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "none" => Some(Self::default()),
            "rtk" => Some(Self {
                walk_m_per_min: RTK_WALK_M_PER_MIN,
                sigma_m: RTK_SIGMA_M,
                ..Self::default()
            }),
            "gps" => Some(Self {
                walk_m_per_min: GPS_WALK_M_PER_MIN,
                sigma_m: GPS_SIGMA_M,
                ..Self::default()
            }),
            _ => None,
        }
    }

    /// The constant part, world ENU, m.
    pub fn bias_enu_m(&self) -> Vector3<f64> {
        Vector3::new(self.bias_east_m, self.bias_north_m, self.bias_up_m)
    }

    /// Checks every figure; the error names it (`gps.bias_east_m`, ...).
    pub fn validate(&self) -> Result<(), PhysicsError> {
        for (name, v) in [
            ("gps.bias_east_m", self.bias_east_m),
            ("gps.bias_north_m", self.bias_north_m),
            ("gps.bias_up_m", self.bias_up_m),
        ] {
            finite(name, v)?;
            if v.abs() > MAX_GPS_BIAS_M {
                return Err(PhysicsError::TooLarge {
                    name,
                    value: v,
                    max: MAX_GPS_BIAS_M,
                });
            }
        }
        for (name, v) in [
            ("gps.walk_m_per_min", self.walk_m_per_min),
            ("gps.sigma_m", self.sigma_m),
        ] {
            non_negative(name, v)?;
            if v > MAX_GPS_SPREAD_M {
                return Err(PhysicsError::TooLarge {
                    name,
                    value: v,
                    max: MAX_GPS_SPREAD_M,
                });
            }
        }
        Ok(())
    }
}

/// One vehicle's GPS error as time goes on.
#[derive(Debug, Clone)]
pub struct GpsError {
    bias_m: Vector3<f64>,
    /// N(0, q²T) per epoch; `None`: no walk.
    walk_step: Option<Normal<f64>>,
    white: Option<Normal<f64>>,
    rng: SmallRng,
    /// Epochs drawn so far (the error holds over epoch `epoch - 1`).
    epoch: u64,
    walk_m: Vector3<f64>,
    white_m: Vector3<f64>,
}

impl GpsError {
    /// The error source; refuses a bad model by name.
    pub fn new(seed: u64, model: GpsErrorModel) -> Result<Self, PhysicsError> {
        model.validate()?;
        // σ of one epoch's step: walk · sqrt(T / 60 s).
        let step_sigma_m = model.walk_m_per_min * (GPS_EPOCH_S / WALK_REFERENCE_S).sqrt();
        Ok(Self {
            bias_m: model.bias_enu_m(),
            walk_step: super::noise::normal("gps.walk_m_per_min", step_sigma_m)?,
            white: super::noise::normal("gps.sigma_m", model.sigma_m)?,
            rng: SmallRng::seed_from_u64(seed),
            epoch: 0,
            walk_m: Vector3::zeros(),
            white_m: Vector3::zeros(),
        })
    }

    /// The same source started at sim time `t_s` instead of 0: its walk
    /// is zero until the epoch that holds `t_s` (a model changed in flight).
    pub fn starting_at(mut self, t_s: f64) -> Self {
        self.epoch = epoch_index(t_s).saturating_sub(1);
        self
    }

    /// The error of the position reported at sim time `t_s` (world ENU, m).
    /// Time must not run backwards; a time before the last call gets the
    /// last epoch's error.
    pub fn at(&mut self, t_s: f64) -> Vector3<f64> {
        if self.walk_step.is_none() && self.white.is_none() {
            return self.bias_m;
        }
        let wanted = epoch_index(t_s);
        while self.epoch < wanted {
            self.epoch += 1;
            if let Some(step) = &self.walk_step {
                let rng = &mut self.rng;
                self.walk_m += Vector3::from_fn(|_, _| step.sample(rng));
            }
            if let Some(white) = &self.white {
                let rng = &mut self.rng;
                self.white_m = Vector3::from_fn(|_, _| white.sample(rng));
            }
        }
        self.bias_m + self.walk_m + self.white_m
    }
}

/// How many epochs have begun by `t_s`: epoch k covers [k·T, (k+1)·T), so
/// at `t_s` epochs 0..=k have, k + 1 of them.
fn epoch_index(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        // Float to int saturates for absurd times.
        (t_s / GPS_EPOCH_S + 1e-9).floor() as u64 + 1
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(bias: [f64; 3], walk: f64, sigma: f64) -> GpsErrorModel {
        GpsErrorModel {
            bias_east_m: bias[0],
            bias_north_m: bias[1],
            bias_up_m: bias[2],
            walk_m_per_min: walk,
            sigma_m: sigma,
        }
    }

    #[test]
    fn the_default_is_exactly_zero() {
        let mut e = GpsError::new(3, GpsErrorModel::default()).expect("valid");
        for i in 0..100 {
            assert_eq!(e.at(i as f64 * 0.37), Vector3::zeros());
        }
    }

    #[test]
    fn a_bias_alone_is_constant() {
        let mut e = GpsError::new(3, model([1.5, -0.5, 1.0], 0.0, 0.0)).expect("valid");
        for i in 0..100 {
            assert_eq!(e.at(i as f64), Vector3::new(1.5, -0.5, 1.0));
        }
    }

    #[test]
    fn same_seed_same_error_whatever_the_call_rate() {
        let m = model([0.0; 3], 0.5, 0.1);
        let mut a = GpsError::new(11, m).expect("valid");
        let mut b = GpsError::new(11, m).expect("valid");
        let mut c = GpsError::new(12, m).expect("valid");
        // `a` asked every 10 ms, `b` once per second: the same at each second.
        let mut differs = false;
        for s in 1..=30 {
            for k in 1..=100 {
                a.at(f64::from(s - 1) + f64::from(k) * 0.01);
            }
            let t = f64::from(s);
            let ea = a.at(t);
            assert_eq!(ea, b.at(t), "at {t} s");
            differs |= ea != c.at(t);
        }
        assert!(differs, "another seed gives another error");
    }

    #[test]
    fn a_source_started_late_walks_from_zero_then() {
        let m = model([0.0; 3], 1.0, 0.0);
        let mut late = GpsError::new(4, m).expect("valid").starting_at(600.0);
        // One epoch's step, not ten minutes of walk (σ 7.7 m per axis).
        assert!(late.at(600.0).norm() < 1.0, "{:?}", late.at(600.0));
    }

    #[test]
    fn one_epoch_holds_one_error() {
        let mut e = GpsError::new(5, model([0.0; 3], 1.0, 0.3)).expect("valid");
        let first = e.at(0.41);
        assert_eq!(first, e.at(0.45));
        assert_eq!(first, e.at(0.599));
        assert_ne!(first, e.at(0.6));
    }

    /// The walk's displacement after 60 s has the standard deviation
    /// `walk_m_per_min` per axis, and the white noise σ, over many seeds.
    #[test]
    fn statistics_match_the_parameters() {
        const RUNS: u64 = 1500;
        let walk = 0.8;
        let mut sum_sq = Vector3::<f64>::zeros();
        let mut sum = Vector3::<f64>::zeros();
        for seed in 0..RUNS {
            let mut e = GpsError::new(seed, model([0.0; 3], walk, 0.0)).expect("valid");
            let start = e.at(0.0);
            let d = e.at(60.0) - start;
            sum += d;
            sum_sq += d.component_mul(&d);
        }
        let n = RUNS as f64;
        for axis in 0..3 {
            let mean = sum[axis] / n;
            let sd = (sum_sq[axis] / n - mean * mean).sqrt();
            // σ of a sample standard deviation ≈ σ/√(2n) ≈ 1.8 % here: 4 of them.
            assert!((sd / walk - 1.0).abs() < 0.08, "axis {axis}: sd {sd}");
            assert!(
                mean.abs() < 4.0 * walk / n.sqrt(),
                "axis {axis}: mean {mean}"
            );
        }
        // White noise: epochs of one run are independent draws.
        let sigma = 0.25;
        let mut e = GpsError::new(9, model([2.0, 0.0, 0.0], 0.0, sigma)).expect("valid");
        let xs: Vec<f64> = (0..5000).map(|k| e.at(k as f64 * GPS_EPOCH_S).x).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((mean - 2.0).abs() < 0.02, "mean {mean}: the bias stays");
        assert!((sd / sigma - 1.0).abs() < 0.05, "sd {sd}");
        // Successive white draws are uncorrelated.
        let lag1 = xs
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / (xs.len() as f64 * sd * sd);
        assert!(lag1.abs() < 0.05, "lag-1 correlation {lag1}");
    }

    #[test]
    fn presets_and_bad_values() {
        let rtk = GpsErrorModel::preset("rtk").expect("rtk");
        assert!(rtk.sigma_m <= 0.02 && rtk.walk_m_per_min <= 0.02);
        assert_eq!(
            GpsErrorModel::preset("none"),
            Some(GpsErrorModel::default())
        );
        assert!(GpsErrorModel::preset("glonass").is_none());
        for (m, name) in [
            (model([f64::NAN, 0.0, 0.0], 0.0, 0.0), "gps.bias_east_m"),
            (model([0.0, 1e308, 0.0], 0.0, 0.0), "gps.bias_north_m"),
            (model([0.0; 3], -0.1, 0.0), "gps.walk_m_per_min"),
            (model([0.0; 3], 0.0, f64::INFINITY), "gps.sigma_m"),
        ] {
            let err = GpsError::new(0, m).unwrap_err();
            assert!(err.to_string().contains(name), "{err}");
        }
    }
}
