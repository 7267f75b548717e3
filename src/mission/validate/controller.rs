//! `[controller]`: the formation controller's period, speed and gains
//! (thesis chapter 2, 4.4).
//!
//! In: the raw table and the UGV (Vmax must not pass its top speed). Out:
//! [`ControllerConfig`].

use super::*;
use std::f64::consts::FRAC_PI_2;

impl Ctx<'_> {
    pub(super) fn controller(
        &self,
        raw: &Option<S<RawController>>,
        ugv: &UgvConfig,
    ) -> Result<ControllerConfig> {
        let Some(table) = raw else {
            return Err(self.invalid(
                "controller",
                1,
                "missing: add a [controller] table with at least vmax_mps (the desired speed along the path)",
            ));
        };
        let line = self.line(table);
        let c = table.get_ref();
        let pos = |field: &str, v: &Option<S<f64>>, default: Option<f64>, unit: &str| {
            self.num("controller", field, v, Rule::Positive, default, unit, line)
        };
        let period_s = pos("period_s", &c.period_s, Some(DEFAULT_PERIOD_S), "s")?;
        if period_s > MAX_PERIOD_S {
            let l = c.period_s.as_ref().map(|v| self.line(v)).unwrap_or(line);
            return Err(self.invalid(
                "controller.period_s",
                l,
                format!("{period_s} s is too slow for the vehicles' setpoint stream: use at most {MAX_PERIOD_S} s (the thesis uses 0.1)"),
            ));
        }
        let vmax_mps = pos("vmax_mps", &c.vmax_mps, None, "m/s")?;
        if vmax_mps > ugv.max_speed_mps {
            let l = c.vmax_mps.as_ref().map(|v| self.line(v)).unwrap_or(line);
            return Err(self.invalid(
                "controller.vmax_mps",
                l,
                format!(
                    "{vmax_mps} m/s is above the UGV's top speed ugv.max_speed_mps = {} m/s: lower vmax_mps or raise the UGV limit",
                    ugv.max_speed_mps
                ),
            ));
        }
        let singular_band_rad = pos(
            "singular_band_rad",
            &c.singular_band_rad,
            Some(DEFAULT_SINGULAR_BAND_RAD),
            "rad",
        )?;
        if singular_band_rad >= FRAC_PI_2 {
            let l = c
                .singular_band_rad
                .as_ref()
                .map(|v| self.line(v))
                .unwrap_or(line);
            return Err(self.invalid(
                "controller.singular_band_rad",
                l,
                format!("{singular_band_rad} rad would cover every elevation: use less than pi/2 (default {DEFAULT_SINGULAR_BAND_RAD})"),
            ));
        }
        Ok(ControllerConfig {
            period_s,
            vmax_mps,
            speed_reduction: self.flag(&c.speed_reduction, true),
            speed_reduction_threshold_radps: pos(
                "speed_reduction_threshold_radps",
                &c.speed_reduction_threshold_radps,
                Some(DEFAULT_SPEED_REDUCTION_THRESHOLD_RADPS),
                "rad/s",
            )?,
            lc: self.num(
                "controller",
                "lc",
                &c.lc,
                Rule::NonNegative,
                Some(DEFAULT_LC),
                "s/rad",
                line,
            )?,
            corridor_m: pos("corridor_m", &c.corridor_m, Some(DEFAULT_CORRIDOR_M), "m")?,
            l1: self.gains("controller.l1", &c.l1, DEFAULT_L1)?,
            l2: self.gains("controller.l2", &c.l2, DEFAULT_L2)?,
            l3: pos("l3", &c.l3, Some(DEFAULT_L3), "rad/s")?,
            l4: pos("l4", &c.l4, Some(DEFAULT_L4), "1/rad")?,
            ld: self.gains("controller.ld", &c.ld, DEFAULT_LD)?,
            priority: self.choice(
                "controller.priority",
                &c.priority,
                &[
                    ("none", Priority::None),
                    ("shape", Priority::Shape),
                    ("position", Priority::Position),
                ],
                Priority::None,
            )?,
            singularity: self.choice(
                "controller.singularity",
                &c.singularity,
                &[
                    ("thesis", Singularity::Thesis),
                    ("cartesian", Singularity::Cartesian),
                ],
                Singularity::Cartesian,
            )?,
            singular_band_rad,
            cartesian_gains: self.gains(
                "controller.cartesian_gains",
                &c.cartesian_gains,
                DEFAULT_CARTESIAN_GAINS,
            )?,
            cartesian_l2: self.gains(
                "controller.cartesian_l2",
                &c.cartesian_l2,
                DEFAULT_CARTESIAN_L2,
            )?,
            landing_tolerance_m: pos(
                "landing_tolerance_m",
                &c.landing_tolerance_m,
                Some(DEFAULT_LANDING_TOLERANCE_M),
                "m",
            )?,
            landing_settle_s: self.num(
                "controller",
                "landing_settle_s",
                &c.landing_settle_s,
                Rule::NonNegative,
                Some(DEFAULT_LANDING_SETTLE_S),
                "s",
                line,
            )?,
        })
    }
}
