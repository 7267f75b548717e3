//! `[world]`: the simulated world: obstacles, platform, noise, and the
//! tables tandem-sitl reads itself (`[world.uav]`, `[world.ugv]`,
//! `[world.gps.*]`, `[world.landing_target]`), checked against tandem's
//! plausible ranges and by tandem-sitl's own readers.
//!
//! In: the raw table, the avoidance radii, the UGV. Out: [`WorldConfig`].

use super::*;

impl Ctx<'_> {
    pub(super) fn world(
        &self,
        raw: &Option<S<RawWorld>>,
        avoidance: &AvoidanceConfig,
        ugv: &UgvConfig,
    ) -> Result<WorldConfig> {
        let w = raw.as_ref().map(|t| t.get_ref());
        let obstacles = match w {
            Some(w) => self.obstacles(
                "world.obstacles",
                &w.obstacles,
                avoidance.r_det_m,
                avoidance.r_avd_m,
                ugv,
                true,
            )?,
            None => Vec::new(),
        };
        let platform = match w.and_then(|w| w.platform.as_ref()) {
            Some(p) => {
                let line = self.line(p);
                let r = p.get_ref();
                PlatformConfig {
                    height_m: self.num(
                        "world.platform",
                        "height_m",
                        &r.height_m,
                        Rule::NonNegative,
                        Some(DEFAULT_PLATFORM_HEIGHT_M),
                        "m",
                        line,
                    )?,
                    radius_m: self.num(
                        "world.platform",
                        "radius_m",
                        &r.radius_m,
                        Rule::Positive,
                        Some(DEFAULT_PLATFORM_RADIUS_M),
                        "m",
                        line,
                    )?,
                    offset_forward_m: self.num(
                        "world.platform",
                        "offset_forward_m",
                        &r.offset_forward_m,
                        Rule::Finite,
                        Some(0.0),
                        "m",
                        line,
                    )?,
                }
            }
            None => PlatformConfig {
                height_m: DEFAULT_PLATFORM_HEIGHT_M,
                radius_m: DEFAULT_PLATFORM_RADIUS_M,
                offset_forward_m: 0.0,
            },
        };
        let noise = match w.and_then(|w| w.noise.as_ref()) {
            Some(n) => {
                let line = self.line(n);
                let r = n.get_ref();
                NoiseConfig {
                    position_sigma_m: self.num(
                        "world.noise",
                        "position_sigma_m",
                        &r.position_sigma_m,
                        Rule::NonNegative,
                        Some(0.0),
                        "m",
                        line,
                    )?,
                    yaw_sigma_rad: self.num(
                        "world.noise",
                        "yaw_sigma_rad",
                        &r.yaw_sigma_rad,
                        Rule::NonNegative,
                        Some(0.0),
                        "rad",
                        line,
                    )?,
                }
            }
            None => NoiseConfig {
                position_sigma_m: 0.0,
                yaw_sigma_rad: 0.0,
            },
        };
        let uav_model = match w.and_then(|w| w.uav.as_ref()) {
            None => None,
            Some(u) => {
                // The simulator's own reader checks its keys.
                tandem_sitl::config::uav_model(u.get_ref())
                    .map_err(|e| self.invalid("world.uav", self.line(u), e.to_string()))?;
                Some(u.get_ref().clone())
            }
        };
        // The simulator's other tables: tandem's plausible ranges first
        // (limits.rs, KEYS.md), then the simulator's own reader (unknown
        // keys, types, NaN, negative spreads).
        let passthrough =
            |name: &str,
             table: Option<&S<toml::Table>>,
             read: &dyn Fn(
                &toml::Table,
            )
                -> std::result::Result<(), tandem_sitl::config::ConfigError>|
             -> Result<Option<toml::Table>> {
                let Some(t) = table else { return Ok(None) };
                let line = self.line(t);
                self.table_numbers_within(name, t.get_ref(), line)?;
                read(t.get_ref()).map_err(|e| match e {
                    tandem_sitl::config::ConfigError::WorldKey { key, message } => {
                        self.invalid(key, line, message)
                    }
                    other => self.invalid(name, line, other.to_string()),
                })?;
                Ok(Some(t.get_ref().clone()))
            };
        let ugv_model = passthrough("world.ugv", w.and_then(|w| w.ugv.as_ref()), &|t| {
            tandem_sitl::config::ugv_model(t).map(|_| ())
        })?;
        let gps = passthrough("world.gps", w.and_then(|w| w.gps.as_ref()), &|t| {
            tandem_sitl::config::gps_models(t).map(|_| ())
        })?;
        let landing_target = passthrough(
            "world.landing_target",
            w.and_then(|w| w.landing_target.as_ref()),
            &|t| tandem_sitl::config::landing_target_model(t).map(|_| ()),
        )?;
        let uav_battery = passthrough(
            "world.uav_battery",
            w.and_then(|w| w.uav_battery.as_ref()),
            &|t| tandem_sitl::config::battery_model(t).map(|_| ()),
        )?;
        Ok(WorldConfig {
            obstacles,
            platform,
            noise,
            uav_model,
            ugv_model,
            gps,
            landing_target,
            uav_battery,
        })
    }
}
