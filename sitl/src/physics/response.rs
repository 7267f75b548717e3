//! Step-response and tracking figures of a [`Copter`], computed the way
//! `sitl/tools/measure_arducopter.py` computes them on the real firmware, so
//! that the two can be set side by side (`sitl/FIRMWARE.md`) and the tests
//! can hold the model to the firmware's numbers.
//!
//! In: a copter, a command or a moving reference, a duration. Out: samples
//! at 50 Hz (LOCAL_POSITION_NED / ATTITUDE rate of the measurement) and the
//! figures: 63 % rise time, peak rate of change (a least-squares slope over
//! five samples, 100 ms), overshoot; rms / max tracking error.
//!
//! Known limitations: the world is flat ground (no platform); the copter is
//! stepped in 10 ms world steps, as tandem-sitl's server does.

use nalgebra::{Vector2, Vector3};

use super::copter::{Copter, CopterCommand, CopterParams, CopterState, GuidedTarget, YawTarget};
use super::PhysicsError;

/// World step of the runs, s (tandem-sitl's `PHYSICS_STEP_S`).
pub const RUN_STEP_S: f64 = 0.01;
/// Sampling period of the figures, s (the measurement streamed at 50 Hz).
pub const SAMPLE_PERIOD_S: f64 = 0.02;
/// Period at which tandem (and the measurement) stream targets, s.
pub const STREAM_PERIOD_S: f64 = 0.1;
/// Speed of the point moving along the figure eight, m/s (thesis Vmax).
pub const EIGHT_SPEED_MPS: f64 = 0.5;

/// A step's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFigures {
    /// Time to 63 % of the step, s (linear between samples).
    pub rise63_s: f64,
    /// Largest |rate of change| (acceleration of a velocity), per s.
    pub peak_rate: f64,
    /// Largest excursion past the step, % of the step (≥ 0).
    pub overshoot_pct: f64,
    /// When it last left the band of ±5 % of the step around its end, s;
    /// `None` if it is outside at the last sample.
    pub settle5_s: Option<f64>,
    /// Mean over the last 2 s of the samples.
    pub final_value: f64,
}

/// Runs `copter` for `duration_s` after latching `cmd` (then nothing new),
/// sampling `measure` every [`SAMPLE_PERIOD_S`]: (time since `cmd`, value),
/// starting with the value before it.
pub fn step_response(
    copter: &mut Copter,
    cmd: CopterCommand,
    duration_s: f64,
    measure: impl Fn(&CopterState) -> f64,
) -> Vec<(f64, f64)> {
    let mut samples = vec![(0.0, measure(&copter.state))];
    copter.step(cmd, 0.0);
    let per_sample = (SAMPLE_PERIOD_S / RUN_STEP_S).round() as usize;
    let steps = (duration_s / RUN_STEP_S).round() as usize;
    for i in 1..=steps {
        copter.step(CopterCommand::Idle, RUN_STEP_S);
        if i % per_sample == 0 {
            samples.push((i as f64 * RUN_STEP_S, measure(&copter.state)));
        }
    }
    samples
}

/// The largest |least-squares slope| over five consecutive samples.
pub fn peak_slope(samples: &[(f64, f64)]) -> f64 {
    let mut peak: f64 = 0.0;
    for i in 0..samples.len() {
        let window = &samples[i.saturating_sub(2)..(i + 3).min(samples.len())];
        let n = window.len() as f64;
        let tm = window.iter().map(|s| s.0).sum::<f64>() / n;
        let vm = window.iter().map(|s| s.1).sum::<f64>() / n;
        let den: f64 = window.iter().map(|s| (s.0 - tm).powi(2)).sum();
        let num: f64 = window.iter().map(|s| (s.0 - tm) * (s.1 - vm)).sum();
        if den > 0.0 {
            peak = peak.max((num / den).abs());
        }
    }
    peak
}

/// The figures of a step from `from` to `to` (`to ≠ from`); `None` if the
/// samples never reach 63 % of it.
pub fn step_figures(samples: &[(f64, f64)], from: f64, to: f64) -> Option<StepFigures> {
    let frac: Vec<(f64, f64)> = samples
        .iter()
        .map(|(t, v)| (*t, (v - from) / (to - from)))
        .collect();
    let k = frac.iter().position(|(_, f)| *f >= 0.63)?;
    let rise63_s = if k == 0 {
        frac[0].0
    } else {
        let ((t0, f0), (t1, f1)) = (frac[k - 1], frac[k]);
        t0 + (t1 - t0) * (0.63 - f0) / (f1 - f0)
    };
    let end_s = samples.last().map_or(0.0, |s| s.0);
    let tail: Vec<f64> = samples
        .iter()
        .filter(|(t, _)| *t >= end_s - 2.0)
        .map(|s| s.1)
        .collect();
    let settle5_s = match frac.iter().rposition(|(_, f)| (f - 1.0).abs() > 0.05) {
        Some(i) if i + 1 == frac.len() => None,
        Some(i) => Some(frac[i].0),
        None => Some(0.0),
    };
    Some(StepFigures {
        rise63_s,
        settle5_s,
        peak_rate: peak_slope(samples),
        overshoot_pct: frac.iter().map(|(_, f)| f - 1.0).fold(0.0, f64::max) * 100.0,
        final_value: tail.iter().sum::<f64>() / tail.len().max(1) as f64,
    })
}

/// The thesis figure eight x = 0.8 sin(2πs/100), y = 1.2 sin(πs/100) (ENU,
/// relative to its start), with a point moving along it at
/// [`EIGHT_SPEED_MPS`]: s(t) integrated finely (midpoint rule, 1 ms).
#[derive(Debug, Clone)]
pub struct FigureEight {
    h_s: f64,
    s: Vec<f64>,
}

impl FigureEight {
    /// The reference for the first `duration_s` seconds.
    pub fn new(duration_s: f64) -> Self {
        let h_s = 0.001;
        let rate = |s: f64| EIGHT_SPEED_MPS / Self::path(s).1.norm();
        let mut s = vec![0.0];
        for _ in 0..(duration_s.max(0.0) / h_s) as usize + 2 {
            let last = *s.last().expect("non-empty");
            let mid = last + 0.5 * h_s * rate(last);
            s.push(last + h_s * rate(mid));
        }
        Self { h_s, s }
    }

    /// The path point and its first and second derivatives in s.
    fn path(s: f64) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let (a, b) = (
            2.0 * std::f64::consts::PI / 100.0,
            std::f64::consts::PI / 100.0,
        );
        (
            Vector2::new(0.8 * (a * s).sin(), 1.2 * (b * s).sin()),
            Vector2::new(0.8 * a * (a * s).cos(), 1.2 * b * (b * s).cos()),
            Vector2::new(-0.8 * a * a * (a * s).sin(), -1.2 * b * b * (b * s).sin()),
        )
    }

    /// Position, velocity and acceleration of the moving point at `t_s`.
    pub fn at(&self, t_s: f64) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let x = (t_s.max(0.0) / self.h_s).min((self.s.len() - 2) as f64);
        let i = x as usize;
        let s = self.s[i] + (self.s[i + 1] - self.s[i]) * (x - i as f64);
        let (p, d1, d2) = Self::path(s);
        let n2 = d1.norm_squared();
        let sd = EIGHT_SPEED_MPS / n2.sqrt();
        let sdd = -EIGHT_SPEED_MPS.powi(2) * d1.dot(&d2) / (n2 * n2);
        (p, d1 * sd, d2 * sd * sd + d1 * sdd)
    }
}

/// What a figure-eight run streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EightTargets {
    /// Velocity only, yaw rate 0 (tandem's mask 1479).
    Velocity,
    /// Position + velocity (mask 0x0DC0).
    PositionVelocity,
    /// Position + velocity + acceleration (mask 0x0C00).
    PositionVelocityAccel,
}

/// The figure eight's tracking error: rms and max horizontal distance to
/// the reference at the same instant, sampled at 50 Hz, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingFigures {
    pub rms_m: f64,
    pub max_m: f64,
    /// Largest height change, m.
    pub height_change_max_m: f64,
}

/// Flies the figure eight for `duration_s` from a hover at its start, the
/// targets streamed every [`STREAM_PERIOD_S`] as the measurement did.
pub fn track_figure_eight(
    params: CopterParams,
    targets: EightTargets,
    duration_s: f64,
) -> Result<TrackingFigures, PhysicsError> {
    let eight = FigureEight::new(duration_s + 1.0);
    let start = Vector3::new(3.0, -2.0, 10.0);
    let mut c = Copter::flying(params, start, Vector3::zeros(), 0.3)?;
    let per_stream = (STREAM_PERIOD_S / RUN_STEP_S).round() as usize;
    let per_sample = (SAMPLE_PERIOD_S / RUN_STEP_S).round() as usize;
    let (mut sum_sq, mut n) = (0.0, 0usize);
    let mut out = TrackingFigures {
        rms_m: 0.0,
        max_m: 0.0,
        height_change_max_m: 0.0,
    };
    for i in 0..(duration_s / RUN_STEP_S).round() as usize {
        let t_s = i as f64 * RUN_STEP_S;
        let cmd = if i % per_stream == 0 {
            let (p, v, a) = eight.at(t_s);
            let lift = |w: Vector2<f64>| Vector3::new(w.x, w.y, 0.0);
            let target = match targets {
                EightTargets::Velocity => GuidedTarget::velocity(lift(v), 0.0),
                EightTargets::PositionVelocity | EightTargets::PositionVelocityAccel => {
                    GuidedTarget {
                        pos_m: Some(start + lift(p)),
                        vel_mps: lift(v),
                        accel_mps2: if targets == EightTargets::PositionVelocityAccel {
                            lift(a)
                        } else {
                            Vector3::zeros()
                        },
                        yaw: YawTarget::FaceTravel,
                    }
                }
            };
            CopterCommand::Guided(target)
        } else {
            CopterCommand::Idle
        };
        c.step(cmd, RUN_STEP_S);
        if (i + 1) % per_sample == 0 {
            let (p, _, _) = eight.at(t_s + RUN_STEP_S);
            let e = (c.state.pos_m.xy() - start.xy() - p).norm();
            sum_sq += e * e;
            n += 1;
            out.max_m = out.max_m.max(e);
            out.height_change_max_m = out
                .height_change_max_m
                .max((c.state.pos_m.z - start.z).abs());
        }
    }
    out.rms_m = (sum_sq / n.max(1) as f64).sqrt();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_moves_at_its_speed_along_the_path() {
        let eight = FigureEight::new(60.0);
        for t in [0.0, 7.3, 21.0, 44.4] {
            let (p0, v, _) = eight.at(t);
            let (p1, _, _) = eight.at(t + 0.01);
            assert!((v.norm() - EIGHT_SPEED_MPS).abs() < 1e-9);
            assert!(((p1 - p0).norm() / 0.01 - EIGHT_SPEED_MPS).abs() < 1e-3);
        }
        assert_eq!(eight.at(0.0).0, Vector2::zeros());
    }

    #[test]
    fn step_figures_of_a_known_curve() {
        // v = 1 − e^(−t/0.5): 63 % at 0.5 s (0.632 exactly at τ), peak slope 2.
        let samples: Vec<(f64, f64)> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.02;
                (t, 1.0 - (-t / 0.5).exp())
            })
            .collect();
        let f = step_figures(&samples, 0.0, 1.0).expect("reaches 63 %");
        assert!((f.rise63_s - 0.5).abs() < 0.005, "{f:?}");
        assert!((f.peak_rate - 2.0).abs() < 0.1, "{f:?}");
        assert_eq!(f.overshoot_pct, 0.0);
        // e^(−t/0.5) < 0.05 from t = 1.498 s: the last sample outside is 1.48 s.
        assert!((f.settle5_s.expect("settles") - 1.48).abs() < 1e-9, "{f:?}");
        assert!(step_figures(&samples[..3], 0.0, 1.0).is_none());
    }
}
