//! `[relative]`: how the offset between the two vehicles' position sources
//! is estimated, and the landing-target guard of the descent.
//!
//! In: the raw table and the platform (the pre-flight check's default
//! depends on its radius). Out: [`RelativeConfig`].

use super::*;

impl Ctx<'_> {
    /// `[relative]`: the offset estimate between the position sources.
    pub(super) fn relative(
        &self,
        raw: &Option<S<RawRelative>>,
        platform: &PlatformConfig,
    ) -> Result<RelativeConfig> {
        let none = RawRelative {
            estimate: None,
            prior_sigma_m: None,
            walk_m_per_min: None,
            report_sigma_m: None,
            target_sigma_m: None,
            max_preflight_offset_m: None,
            safe_height_m: None,
            landing_sigma_m: None,
            target_lost_s: None,
            search_s: None,
            smoothing_s: None,
        };
        let (r, line) = match raw {
            Some(t) => (t.get_ref(), self.line(t)),
            None => (&none, 1),
        };
        let estimate = self.choice(
            "relative.estimate",
            &r.estimate,
            &[
                ("none", OffsetEstimation::None),
                ("preflight", OffsetEstimation::Preflight),
                ("target", OffsetEstimation::Target),
            ],
            OffsetEstimation::Preflight,
        )?;
        let d = crate::core::relative::OffsetModel::default();
        let num = |field: &str, v: &Option<S<f64>>, rule: Rule, default: f64, unit: &str| {
            self.num("relative", field, v, rule, Some(default), unit, line)
        };
        let model = crate::core::relative::OffsetModel {
            prior_sigma_m: num(
                "prior_sigma_m",
                &r.prior_sigma_m,
                Rule::Positive,
                d.prior_sigma_m,
                "m",
            )?,
            walk_m_per_min: num(
                "walk_m_per_min",
                &r.walk_m_per_min,
                Rule::NonNegative,
                d.walk_m_per_min,
                "m",
            )?,
            report_sigma_m: num(
                "report_sigma_m",
                &r.report_sigma_m,
                Rule::Positive,
                d.report_sigma_m,
                "m",
            )?,
            target_sigma_m: num(
                "target_sigma_m",
                &r.target_sigma_m,
                Rule::Positive,
                d.target_sigma_m,
                "m",
            )?,
        };
        // Without an estimate the check is as strict as the platform: a UAV
        // off it is off it. With one, metres of disagreement are the offset.
        let strict = platform.radius_m + PREFLIGHT_PLATFORM_SLACK_M;
        let max_default = match estimate {
            OffsetEstimation::None => strict,
            _ => DEFAULT_MAX_PREFLIGHT_OFFSET_M,
        };
        Ok(RelativeConfig {
            estimate,
            model,
            max_preflight_offset_m: num(
                "max_preflight_offset_m",
                &r.max_preflight_offset_m,
                Rule::Positive,
                max_default,
                "m",
            )?,
            safe_height_m: num(
                "safe_height_m",
                &r.safe_height_m,
                Rule::Positive,
                DEFAULT_SAFE_HEIGHT_M,
                "m",
            )?,
            landing_sigma_m: num(
                "landing_sigma_m",
                &r.landing_sigma_m,
                Rule::Positive,
                DEFAULT_LANDING_SIGMA_M,
                "m",
            )?,
            target_lost_s: num(
                "target_lost_s",
                &r.target_lost_s,
                Rule::Positive,
                DEFAULT_TARGET_LOST_S,
                "s",
            )?,
            search_s: num(
                "search_s",
                &r.search_s,
                Rule::Positive,
                DEFAULT_SEARCH_S,
                "s",
            )?,
            smoothing_s: num("smoothing_s", &r.smoothing_s, Rule::NonNegative, 0.0, "s")?,
        })
    }
}
