//! `[avoidance]`: the chapter-3 planner's radii and cluster model, the
//! known obstacles, and how moving obstacles are planned against in time.
//!
//! In: the raw table and the UGV (its sensor must reach `r_det_m`). Out:
//! [`AvoidanceConfig`].

use super::*;

impl Ctx<'_> {
    pub(super) fn avoidance(
        &self,
        raw: &Option<S<RawAvoidance>>,
        ugv: &UgvConfig,
    ) -> Result<AvoidanceConfig> {
        let line = self.table_line(raw);
        let (enabled, r_det, r_avd, known, cluster) = match raw {
            Some(t) => {
                let a = t.get_ref();
                (
                    a.enabled.as_ref(),
                    &a.r_det_m,
                    &a.r_avd_m,
                    &a.known_obstacles,
                    &a.cluster,
                )
            }
            None => (None, &None, &None, &None, &None),
        };
        let cluster = self.choice(
            "avoidance.cluster",
            cluster,
            &[
                ("circles", crate::avoid::planner::ClusterModel::Circles),
                ("ellipse", crate::avoid::planner::ClusterModel::Ellipse),
            ],
            crate::avoid::planner::ClusterModel::Circles,
        )?;
        let enabled = enabled.map(|v| *v.get_ref()).unwrap_or(true);
        let r_det_m = self.num(
            "avoidance",
            "r_det_m",
            r_det,
            Rule::Positive,
            Some(DEFAULT_R_DET_M),
            "m",
            line,
        )?;
        let r_avd_m = self.num(
            "avoidance",
            "r_avd_m",
            r_avd,
            Rule::Positive,
            Some(DEFAULT_R_AVD_M),
            "m",
            line,
        )?;
        if r_avd_m >= r_det_m {
            let l = r_avd
                .as_ref()
                .or(r_det.as_ref())
                .map(|v| self.line(v))
                .unwrap_or(line);
            return Err(self.invalid(
                "avoidance.r_avd_m",
                l,
                format!("{r_avd_m} m is not below r_det_m = {r_det_m} m: an obstacle must be detected before its avoidance circle is reached (thesis chapter 3); lower r_avd_m or raise r_det_m"),
            ));
        }
        if enabled && ugv.sensor_range_m < r_det_m {
            return Err(self.invalid(
                "avoidance.r_det_m",
                r_det.as_ref().map(|v| self.line(v)).unwrap_or(line),
                format!(
                    "{r_det_m} m is beyond the UGV's sensor range ugv.sensor_range_m = {} m: obstacles would be seen too late; lower r_det_m or raise the sensor range",
                    ugv.sensor_range_m
                ),
            ));
        }
        let known_obstacles = self.obstacles(
            "avoidance.known_obstacles",
            known,
            r_det_m,
            r_avd_m,
            ugv,
            false,
        )?;
        let a = raw.as_ref().map(|t| t.get_ref());
        let d = crate::avoid::moving::MovingParams::default();
        let mode = self.choice(
            "avoidance.moving",
            a.map_or(&None, |a| &a.moving),
            &[
                ("plan", crate::avoid::moving::MovingMode::Plan),
                (
                    "stop_and_wait",
                    crate::avoid::moving::MovingMode::StopAndWait,
                ),
            ],
            crate::avoid::moving::MovingMode::Plan,
        )?;
        let horizon_s = self.num(
            "avoidance",
            "moving_horizon_s",
            a.map_or(&None, |a| &a.moving_horizon_s),
            Rule::Positive,
            Some(d.horizon_s),
            "s",
            line,
        )?;
        let margin_m = self.num(
            "avoidance",
            "moving_margin_m",
            a.map_or(&None, |a| &a.moving_margin_m),
            Rule::NonNegative,
            Some(d.margin_m),
            "m",
            line,
        )?;
        let max_wait_s = self.num(
            "avoidance",
            "max_wait_s",
            a.map_or(&None, |a| &a.max_wait_s),
            Rule::Positive,
            Some(DEFAULT_MAX_WAIT_S),
            "s",
            line,
        )?;
        Ok(AvoidanceConfig {
            enabled,
            r_det_m,
            r_avd_m,
            known_obstacles,
            moving: crate::avoid::moving::MovingParams {
                mode,
                horizon_s,
                margin_m,
                ..d
            },
            max_wait_s,
            cluster,
        })
    }
}
