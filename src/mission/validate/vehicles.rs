//! `[ugv]` and `[uav]`: each vehicle's link, limits, model and start, and
//! that two vehicles on one connection have different system ids.
//!
//! In: the raw tables and the path (the UGV starts on it by default). Out:
//! [`UgvConfig`], [`UavConfig`].

use super::*;

impl Ctx<'_> {
    pub(super) fn ugv(&self, raw: &Option<S<RawUgv>>, path: &Path) -> Result<UgvConfig> {
        let line = self.table_line(raw);
        let empty;
        let u = match raw {
            Some(t) => t.get_ref(),
            None => {
                empty = RawUgv {
                    connection: None,
                    system_id: None,
                    control_point_m: None,
                    max_speed_mps: None,
                    max_turn_rate_radps: None,
                    body_radius_m: None,
                    sensor_range_m: None,
                    start: None,
                };
                &empty
            }
        };
        let pos = |field: &str, v: &Option<S<f64>>, default: f64, unit: &str| {
            self.num("ugv", field, v, Rule::Positive, Some(default), unit, line)
        };
        let start = match &u.start {
            None => Pose2 {
                x_m: path.start().x,
                y_m: path.start().y,
                yaw_rad: wrap_pi(path.heading_at(0.0)),
            },
            Some(s) => {
                let sl = self.line(s);
                let st = s.get_ref();
                let yaw_rad = match &st.yaw_rad {
                    Some(a) => match self.angle("ugv.start.yaw_rad", a, false)? {
                        Angle::Fixed(v) => wrap_pi(v),
                        // Unreachable: psi1 is not allowed here.
                        Angle::OfUgvHeading(_) => 0.0,
                    },
                    None => wrap_pi(path.heading_at(0.0)),
                };
                Pose2 {
                    x_m: self.num("ugv.start", "x_m", &st.x_m, Rule::Finite, None, "m", sl)?,
                    y_m: self.num("ugv.start", "y_m", &st.y_m, Rule::Finite, None, "m", sl)?,
                    yaw_rad,
                }
            }
        };
        Ok(UgvConfig {
            connection: self.connection("ugv.connection", &u.connection)?,
            system_id: self.system_id("ugv.system_id", &u.system_id, DEFAULT_UGV_SYSTEM_ID)?,
            control_point_m: pos(
                "control_point_m",
                &u.control_point_m,
                DEFAULT_CONTROL_POINT_M,
                "m",
            )?,
            max_speed_mps: pos(
                "max_speed_mps",
                &u.max_speed_mps,
                DEFAULT_UGV_MAX_SPEED_MPS,
                "m/s",
            )?,
            max_turn_rate_radps: pos(
                "max_turn_rate_radps",
                &u.max_turn_rate_radps,
                DEFAULT_UGV_MAX_TURN_RATE_RADPS,
                "rad/s",
            )?,
            body_radius_m: pos(
                "body_radius_m",
                &u.body_radius_m,
                DEFAULT_UGV_BODY_RADIUS_M,
                "m",
            )?,
            start,
            sensor_range_m: pos(
                "sensor_range_m",
                &u.sensor_range_m,
                DEFAULT_SENSOR_RANGE_M,
                "m",
            )?,
        })
    }

    pub(super) fn uav(&self, raw: &Option<S<RawUav>>) -> Result<UavConfig> {
        let line = self.table_line(raw);
        let empty;
        let u = match raw {
            Some(t) => t.get_ref(),
            None => {
                empty = RawUav {
                    connection: None,
                    system_id: None,
                    model_k: None,
                    max_speed_mps: None,
                    max_climb_mps: None,
                    max_yaw_rate_radps: None,
                    takeoff_altitude_m: None,
                    land_descent_mps: None,
                    start: None,
                    command: None,
                    max_accel_mps2: None,
                    trajectory_lead_s: None,
                    lag_correction_per_s: None,
                };
                &empty
            }
        };
        let pos = |field: &str, v: &Option<S<f64>>, default: f64, unit: &str| {
            self.num("uav", field, v, Rule::Positive, Some(default), unit, line)
        };
        let model_k = match &u.model_k {
            None => DEFAULT_MODEL_K,
            Some(k) => self.model_k("uav.model_k", k)?,
        };
        let start = match &u.start {
            None => UavStart::Platform,
            Some(s) => {
                let sl = self.line(s);
                match s.get_ref() {
                    RawUavStart::Named(n) if n == "platform" => UavStart::Platform,
                    RawUavStart::Named(n) => {
                        return Err(self.invalid(
                            "uav.start",
                            sl,
                            format!("'{n}' is not a start: write \"platform\" or {{ x_m = .., y_m = .., z_m = .. }}"),
                        ))
                    }
                    RawUavStart::At(p) => UavStart::At {
                        x_m: self.num("uav.start", "x_m", &p.x_m, Rule::Finite, None, "m", sl)?,
                        y_m: self.num("uav.start", "y_m", &p.y_m, Rule::Finite, None, "m", sl)?,
                        z_m: self.num("uav.start", "z_m", &p.z_m, Rule::NonNegative, None, "m", sl)?,
                    },
                }
            }
        };
        Ok(UavConfig {
            connection: self.connection("uav.connection", &u.connection)?,
            system_id: self.system_id("uav.system_id", &u.system_id, DEFAULT_UAV_SYSTEM_ID)?,
            model_k,
            max_speed_mps: pos(
                "max_speed_mps",
                &u.max_speed_mps,
                DEFAULT_UAV_MAX_SPEED_MPS,
                "m/s",
            )?,
            max_climb_mps: pos(
                "max_climb_mps",
                &u.max_climb_mps,
                DEFAULT_UAV_MAX_CLIMB_MPS,
                "m/s",
            )?,
            max_yaw_rate_radps: pos(
                "max_yaw_rate_radps",
                &u.max_yaw_rate_radps,
                DEFAULT_UAV_MAX_YAW_RATE_RADPS,
                "rad/s",
            )?,
            takeoff_altitude_m: pos(
                "takeoff_altitude_m",
                &u.takeoff_altitude_m,
                DEFAULT_TAKEOFF_ALTITUDE_M,
                "m",
            )?,
            land_descent_mps: pos(
                "land_descent_mps",
                &u.land_descent_mps,
                DEFAULT_LAND_DESCENT_MPS,
                "m/s",
            )?,
            start,
            command: self.choice(
                "uav.command",
                &u.command,
                &[
                    (
                        "trajectory",
                        crate::core::control::UavCommandMode::Trajectory,
                    ),
                    ("velocity", crate::core::control::UavCommandMode::Velocity),
                ],
                crate::core::control::UavCommandMode::Trajectory,
            )?,
            max_accel_mps2: pos(
                "max_accel_mps2",
                &u.max_accel_mps2,
                DEFAULT_UAV_MAX_ACCEL_MPS2,
                "m/s²",
            )?,
            trajectory_lead_s: self.num(
                "uav",
                "trajectory_lead_s",
                &u.trajectory_lead_s,
                Rule::NonNegative,
                Some(DEFAULT_TRAJECTORY_LEAD_S),
                "s",
                line,
            )?,
            lag_correction_per_s: self.num(
                "uav",
                "lag_correction_per_s",
                &u.lag_correction_per_s,
                Rule::NonNegative,
                Some(0.0),
                "1/s",
                line,
            )?,
        })
    }

    /// Two vehicles on one connection must have different system ids, or the
    /// link cannot tell their telemetry apart.
    pub(super) fn vehicle_ids(
        &self,
        raw: &RawMission,
        ugv: &UgvConfig,
        uav: &UavConfig,
    ) -> Result<()> {
        if ugv.system_id == uav.system_id
            && ugv.connection.is_some()
            && ugv.connection == uav.connection
        {
            let line = raw
                .uav
                .as_ref()
                .and_then(|u| u.get_ref().system_id.as_ref().map(|v| self.line(v)))
                .unwrap_or_else(|| self.table_line(&raw.uav));
            return Err(self.invalid(
                "uav.system_id",
                line,
                format!(
                    "{} is also the UGV's system id on the same connection: give the vehicles different system ids",
                    uav.system_id
                ),
            ));
        }
        Ok(())
    }
}
