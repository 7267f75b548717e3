//! The offset between the two vehicles' position sources.
//!
//! Each vehicle reports its position from its own GPS-fed EKF; two
//! receivers disagree by a metre or more and the difference drifts slowly.
//! tandem places the UAV relative to the UGV by differencing the two
//! reports, so it estimates that difference, `d = uav_error - ugv_error`
//! (ENU, m), and takes it off the UAV's report before the formation and the
//! landing use it.
//!
//! Model: `d` is a random walk (per axis, the standard deviation of its
//! displacement after a minute is `walk_m_per_min`); it is measured
//! - before the flight, while the UAV sits on the platform: its report
//!   minus where the UGV's report puts the platform's top;
//! - in flight, from a landing-target sighting (the platform's marker seen
//!   from the UAV): the UAV's report plus the sighting minus where the
//!   UGV's report puts the platform.
//!
//! Each axis is a scalar Kalman filter (horizontal axes share a variance).
//!
//! In: measurements and their times (s). Out: the estimate and its standard
//! deviation. No clocks, no I/O.

use crate::core::frames::Enu;
use nalgebra::Vector3;

/// A random walk's variance growth per second from its spread per minute.
fn walk_variance_per_s(walk_m_per_min: f64) -> f64 {
    walk_m_per_min * walk_m_per_min / 60.0
}

/// What was last measured, for events and the run's record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetSource {
    /// Nothing measured yet: the estimate is the prior (zero).
    Prior,
    /// The UAV on the platform before the flight.
    Preflight,
    /// A landing-target sighting.
    Target,
}

/// The estimator's settings (mission `[relative]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetModel {
    /// Spread of the prior offset per axis, m (two GPS receivers: metres).
    pub prior_sigma_m: f64,
    /// Drift of the offset: σ of its displacement after 60 s, per axis, m.
    pub walk_m_per_min: f64,
    /// White noise of the difference of the two reports per axis, m (each
    /// GPS epoch draws its own): a pre-flight measurement carries it, and a
    /// sighting, far more precise, sees through it to the epoch's offset.
    pub report_sigma_m: f64,
    /// Noise of one landing-target measurement per axis, m.
    pub target_sigma_m: f64,
}

impl Default for OffsetModel {
    fn default() -> Self {
        OffsetModel {
            prior_sigma_m: 3.0,
            walk_m_per_min: 0.3,
            report_sigma_m: 0.05,
            target_sigma_m: 0.01,
        }
    }
}

/// The estimate of the UAV's position source minus the UGV's (ENU, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetEstimate {
    model: OffsetModel,
    offset: Vector3<f64>,
    /// Variances: horizontal (east and north alike), vertical; m².
    var_h_m2: f64,
    var_v_m2: f64,
    /// Time of the last predict or update, s.
    t_s: Option<f64>,
    source: OffsetSource,
    last_target_t_s: Option<f64>,
    measurements: u64,
}

impl OffsetEstimate {
    pub fn new(model: OffsetModel) -> OffsetEstimate {
        let var = model.prior_sigma_m * model.prior_sigma_m;
        OffsetEstimate {
            model,
            offset: Vector3::zeros(),
            var_h_m2: var,
            var_v_m2: var,
            t_s: None,
            source: OffsetSource::Prior,
            last_target_t_s: None,
            measurements: 0,
        }
    }

    /// The estimated offset (UAV source minus UGV source), ENU m.
    pub fn offset(&self) -> Enu {
        Enu(self.offset)
    }

    /// Horizontal standard deviation (per axis), m.
    pub fn sigma_h_m(&self) -> f64 {
        self.var_h_m2.sqrt()
    }

    /// Vertical standard deviation, m.
    pub fn sigma_v_m(&self) -> f64 {
        self.var_v_m2.sqrt()
    }

    pub fn source(&self) -> OffsetSource {
        self.source
    }

    /// When the target was last seen, s.
    pub fn last_target_t_s(&self) -> Option<f64> {
        self.last_target_t_s
    }

    pub fn measurements(&self) -> u64 {
        self.measurements
    }

    /// The UAV's report with the offset taken off: where it is in the UGV's
    /// frame.
    pub fn correct(&self, uav_reported: Enu) -> Enu {
        Enu(uav_reported.0 - self.offset)
    }

    /// Lets the variance grow with the drift up to `t_s` (a time before the
    /// last one is ignored).
    pub fn predict(&mut self, t_s: f64) {
        if !t_s.is_finite() {
            return;
        }
        if let Some(t0) = self.t_s {
            let dt = t_s - t0;
            if dt <= 0.0 {
                return;
            }
            let q = walk_variance_per_s(self.model.walk_m_per_min) * dt;
            self.var_h_m2 += q;
            self.var_v_m2 += q;
        }
        self.t_s = Some(t_s);
    }

    /// A pre-flight measurement at `t_s`: the UAV's report on the platform
    /// minus the platform's top by the UGV's report.
    pub fn preflight(&mut self, t_s: f64, uav_reported: Enu, platform_top_by_ugv: Enu) {
        let z = uav_reported.0 - platform_top_by_ugv.0;
        self.update(
            t_s,
            z,
            self.model.report_sigma_m,
            0.0,
            OffsetSource::Preflight,
        );
    }

    /// A landing-target measurement at `t_s`: the UAV's report plus the
    /// sighting (the platform relative to the UAV, ENU), minus the
    /// platform's position by the UGV's report.
    pub fn target(
        &mut self,
        t_s: f64,
        uav_reported: Enu,
        platform_from_uav: Enu,
        platform_by_ugv: Enu,
    ) {
        let z = uav_reported.0 + platform_from_uav.0 - platform_by_ugv.0;
        // The reports' white noise is part of what the sighting measures:
        // taken as prior uncertainty, the estimate follows the sighting, and
        // the UAV is placed by the camera rather than by the two receivers.
        let w = self.model.report_sigma_m * self.model.report_sigma_m;
        if self.update(t_s, z, self.model.target_sigma_m, w, OffsetSource::Target) {
            self.last_target_t_s = Some(t_s);
        }
    }

    /// One measurement `z` of the offset with noise `sigma_m` per axis and
    /// `extra_prior_m2` of prior variance for this update only; false (and
    /// nothing changes) for a non-finite one.
    fn update(
        &mut self,
        t_s: f64,
        z: Vector3<f64>,
        sigma_m: f64,
        extra_prior_m2: f64,
        source: OffsetSource,
    ) -> bool {
        if !(z.iter().all(|v| v.is_finite()) && t_s.is_finite()) {
            return false;
        }
        self.predict(t_s);
        let r = sigma_m * sigma_m;
        let (p_h, p_v) = (
            self.var_h_m2 + extra_prior_m2,
            self.var_v_m2 + extra_prior_m2,
        );
        let k_h = p_h / (p_h + r);
        let k_v = p_v / (p_v + r);
        self.offset.x += k_h * (z.x - self.offset.x);
        self.offset.y += k_h * (z.y - self.offset.y);
        self.offset.z += k_v * (z.z - self.offset.z);
        self.var_h_m2 = (1.0 - k_h) * p_h;
        self.var_v_m2 = (1.0 - k_v) * p_v;
        self.source = source;
        self.measurements += 1;
        true
    }
}

/// A vehicle's position reports smoothed with its velocity reports: GPS
/// positions carry white noise per epoch, velocities (Doppler) hardly any,
/// so between reports the position moves with the velocity and each report
/// pulls it by `dt / smoothing_s` (a complementary filter).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSmoother {
    smoothing_s: f64,
    state: Option<(f64, Vector3<f64>, Vector3<f64>)>,
}

impl PositionSmoother {
    /// `smoothing_s` ≤ 0: the reports come through as they are.
    pub fn new(smoothing_s: f64) -> PositionSmoother {
        PositionSmoother {
            smoothing_s,
            state: None,
        }
    }

    /// One report at `t_s` (position and velocity); the smoothed position.
    pub fn report(&mut self, t_s: f64, position: Enu, velocity: Enu) -> Enu {
        let finite = t_s.is_finite()
            && position
                .0
                .iter()
                .chain(velocity.0.iter())
                .all(|v| v.is_finite());
        if self.smoothing_s <= 0.0 || !finite {
            return position;
        }
        let next = match self.state {
            Some((t0, p0, v0)) if t_s > t0 && t_s - t0 < self.smoothing_s * 4.0 => {
                let dt = t_s - t0;
                let predicted = p0 + 0.5 * (v0 + velocity.0) * dt;
                let k = (dt / self.smoothing_s).min(1.0);
                predicted + k * (position.0 - predicted)
            }
            Some((t0, p0, _)) if t_s <= t0 => p0,
            // The first report, or after a gap: start from the report.
            _ => position.0,
        };
        self.state = Some((t_s.max(self.state.map_or(t_s, |s| s.0)), next, velocity.0));
        Enu(next)
    }

    /// The smoothed position of the last report, if any.
    pub fn last(&self) -> Option<Enu> {
        self.state.map(|(_, p, _)| Enu(p))
    }
}

/// A landing-target report as ArduPilot's AC_PrecLand_Companion reads it:
/// with `position_valid` and the body FRD frame, the target's position
/// `xyz` (m); otherwise the line of sight (−tan angle_y, tan angle_x, 1)
/// normalised, times `distance`. `None`: no usable position (non-finite,
/// a distance ≤ 0 or beyond 1 km, another frame).
pub fn sighting_body_frd(
    position_valid: bool,
    body_frd: bool,
    xyz_m: [f64; 3],
    angle_x_rad: f64,
    angle_y_rad: f64,
    distance_m: f64,
) -> Option<[f64; 3]> {
    const MAX_SIGHTING_M: f64 = 1000.0;
    let p = if position_valid {
        if !body_frd {
            return None;
        }
        xyz_m
    } else {
        if !(distance_m > 0.0 && distance_m <= MAX_SIGHTING_M)
            || angle_x_rad.abs() >= std::f64::consts::FRAC_PI_2
            || angle_y_rad.abs() >= std::f64::consts::FRAC_PI_2
        {
            return None;
        }
        let los = Vector3::new(-angle_y_rad.tan(), angle_x_rad.tan(), 1.0);
        let v = los / los.norm() * distance_m;
        [v.x, v.y, v.z]
    };
    let finite = p.iter().all(|v| v.is_finite() && v.abs() <= MAX_SIGHTING_M);
    finite.then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> OffsetModel {
        OffsetModel {
            prior_sigma_m: 3.0,
            walk_m_per_min: 0.3,
            report_sigma_m: 0.1,
            target_sigma_m: 0.05,
        }
    }

    #[test]
    fn preflight_measurements_converge_to_the_offset_and_shrink_the_spread() {
        let mut e = OffsetEstimate::new(model());
        assert_eq!(e.source(), OffsetSource::Prior);
        let d = Enu::new(1.5, -0.4, 1.0);
        let platform = Enu::new(10.0, 5.0, 0.3);
        for i in 0..100 {
            // ±0.1 m alternating noise
            let n = if i % 2 == 0 { 0.1 } else { -0.1 };
            let reported = Enu(platform.0 + d.0 + Vector3::new(n, -n, n));
            e.preflight(f64::from(i) * 0.1, reported, platform);
        }
        assert!((e.offset().0 - d.0).norm() < 0.02, "{:?}", e.offset());
        // The drift keeps it from shrinking further: √(q·dt·r) per step.
        assert!(e.sigma_h_m() < 0.04, "{}", e.sigma_h_m());
        assert_eq!(e.source(), OffsetSource::Preflight);
        let corrected = e.correct(Enu(platform.0 + d.0));
        assert!((corrected.0 - platform.0).norm() < 0.02);
    }

    #[test]
    fn the_spread_grows_with_the_drift_and_a_sighting_brings_it_back() {
        let mut e = OffsetEstimate::new(model());
        let platform = Enu::new(0.0, 0.0, 0.3);
        for i in 0..50 {
            e.preflight(f64::from(i) * 0.1, platform, platform);
        }
        let after_preflight = e.sigma_h_m();
        e.predict(65.0);
        // A minute of 0.3 m/min drift: σ ≈ 0.3 m.
        assert!((e.sigma_h_m() - 0.3).abs() < 0.02, "{}", e.sigma_h_m());
        assert!(e.sigma_h_m() > after_preflight);
        // The offset drifted to 0.25 m east; sightings see it.
        let uav = Enu::new(0.25 + 0.1, 0.0, 1.3);
        let sighting = Enu::new(-0.1, 0.0, -1.0);
        for i in 0..20 {
            e.target(65.0 + f64::from(i) * 0.05, uav, sighting, platform);
        }
        assert!((e.offset().east() - 0.25).abs() < 0.01, "{:?}", e.offset());
        // As certain as one sighting: the reports' white noise is redrawn
        // every epoch, so the sighting is what places the UAV.
        assert!(e.sigma_h_m() <= model().target_sigma_m, "{}", e.sigma_h_m());
        assert_eq!(e.source(), OffsetSource::Target);
        assert!(e.last_target_t_s().is_some_and(|t| t > 65.9));
    }

    #[test]
    fn non_finite_measurements_change_nothing() {
        let mut e = OffsetEstimate::new(model());
        let before = e;
        e.preflight(1.0, Enu::new(f64::NAN, 0.0, 0.0), Enu::new(0.0, 0.0, 0.0));
        e.target(
            f64::INFINITY,
            Enu::new(0.0, 0.0, 0.0),
            Enu::new(0.0, 0.0, 0.0),
            Enu::new(0.0, 0.0, 0.0),
        );
        assert_eq!(e, before);
        e.predict(f64::NAN);
        assert_eq!(e, before);
    }

    #[test]
    fn the_smoother_keeps_the_motion_and_takes_out_the_jitter() {
        let mut s = PositionSmoother::new(0.5);
        let v = Enu::new(1.0, 0.0, 0.0);
        let mut worst: f64 = 0.0;
        for i in 0..100 {
            let t = f64::from(i) * 0.1;
            let jitter = if i % 2 == 0 { 0.05 } else { -0.05 };
            let p = s.report(t, Enu::new(t + jitter, 0.0, 0.0), v);
            if i > 20 {
                worst = worst.max((p.east() - t).abs());
            }
        }
        assert!(worst < 0.02, "{worst}");
        // Off: as reported.
        let mut off = PositionSmoother::new(0.0);
        assert_eq!(
            off.report(1.0, Enu::new(3.0, 0.0, 0.0), v),
            Enu::new(3.0, 0.0, 0.0)
        );
        // A gap restarts from the report.
        let p = s.report(100.0, Enu::new(50.0, 0.0, 0.0), v);
        assert_eq!(p, Enu::new(50.0, 0.0, 0.0));
    }

    #[test]
    fn sightings_read_as_ardupilot_reads_them() {
        // Position fields in body FRD are taken as they are.
        assert_eq!(
            sighting_body_frd(true, true, [0.1, -0.2, 1.5], 0.0, 0.0, 0.0),
            Some([0.1, -0.2, 1.5])
        );
        // Another frame with position fields is not supported (as ArduPilot).
        assert_eq!(
            sighting_body_frd(true, false, [0.1, 0.2, 1.5], 0.0, 0.0, 1.5),
            None
        );
        // Angles: image x is the body's right, image y its rear.
        let p = sighting_body_frd(false, true, [0.0; 3], 0.1, 0.0, 2.0).expect("a sighting");
        assert!(p[1] > 0.19 && p[0].abs() < 1e-12 && p[2] > 1.9, "{p:?}");
        let p = sighting_body_frd(false, true, [0.0; 3], 0.0, 0.1, 2.0).expect("a sighting");
        assert!(p[0] < -0.19, "{p:?}");
        let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!((len - 2.0).abs() < 1e-12);
        // Garbage is no sighting.
        assert_eq!(
            sighting_body_frd(false, true, [0.0; 3], f64::NAN, 0.0, 2.0),
            None
        );
        assert_eq!(
            sighting_body_frd(false, true, [0.0; 3], 0.0, 0.0, -1.0),
            None
        );
        assert_eq!(
            sighting_body_frd(true, true, [f64::INFINITY, 0.0, 1.0], 0.0, 0.0, 1.0),
            None
        );
        assert_eq!(
            sighting_body_frd(true, true, [1e30, 0.0, 1.0], 0.0, 0.0, 1.0),
            None
        );
    }
}
