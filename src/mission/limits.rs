//! Physical plausibility limits of the mission keys: the range of each
//! number a mission file gives, and why. A value outside its range is an
//! error at load (`tandem check`), never a surprise in flight.
//!
//! The table is also the mission-file reference: `tandem keys` prints it and
//! `missions/KEYS.md` is that output (a test keeps the two the same).

// An obstacle's motion keys are read by tandem-sitl's one reader of them
// (`tandem_sitl::config::read_motion`), which refuses what lies beyond its
// own limits: the table quotes them, so `tandem keys` says what it enforces.
use tandem_sitl::config::{
    DEFAULT_WALK_LEG_S, MAX_OBSTACLE_EXTENT_M, MAX_OBSTACLE_SPEED_MPS, MAX_START_AFTER_S,
    MAX_START_JITTER_S, MAX_WALK_LEG_S, MIN_WALK_LEG_S,
};

/// A formation mission is local to the UGV's EKF origin: ±10 km keeps
/// float32 telemetry (LOCAL_POSITION_NED) at about a millimetre.
pub const MAX_EXTENT_M: f64 = 10_000.0;
/// The usual legal ceiling for small UAVs.
pub const MAX_ALTITUDE_M: f64 = 120.0;
/// A day of mission time.
pub const MAX_TIME_S: f64 = 86_400.0;

/// The range of one key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// The dotted key; `[]` stands for any index, `*` for any table name.
    pub key: &'static str,
    pub min: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    pub max: f64,
    pub unit: &'static str,
    pub why: &'static str,
}

impl Limit {
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite() && x <= self.max && (x > self.min || (self.min_inclusive && x == self.min))
    }

    /// `(0, 10]` or `[0, 10]`.
    pub fn range_text(&self) -> String {
        format!(
            "{}{}, {}]",
            if self.min_inclusive { "[" } else { "(" },
            self.min,
            self.max
        )
    }
}

/// A number as a user reads it in a message: as written for ordinary
/// magnitudes, in exponent form for huge or tiny ones (`{}` spells 1e308
/// as 309 digits).
pub fn number_text(x: f64) -> String {
    let a = x.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e7).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

const fn lim(
    key: &'static str,
    min: f64,
    min_inclusive: bool,
    max: f64,
    unit: &'static str,
    why: &'static str,
) -> Limit {
    Limit {
        key,
        min,
        min_inclusive,
        max,
        unit,
        why,
    }
}

const LOCAL: &str = "a formation mission is local to the UGV's EKF origin (±10 km keeps float32 telemetry at a millimetre)";
const GPS_BIAS: &str = "a GPS receiver's bias: metres for a standalone fix, centimetres with RTK; beyond 100 m it is a wrong datum, not a GPS error";
const GAIN: &str = "a gain above 100 saturates the law on centimetres of error; under 0.001 the term is off in all but name, which the method does not allow";

/// Every limited key. Keys whose range depends on another key (vmax_mps ≤
/// ugv.max_speed_mps, a formation above the platform) are checked where
/// both are known, and say so in their message.
pub const LIMITS: &[Limit] = &[
    // [ugv]
    lim("ugv.control_point_m", 0.01, true, 2.0, "m", "ahead of the axle on a ground robot (thesis Pioneer 3-DX: 0.15)"),
    lim("ugv.max_speed_mps", 0.01, true, 10.0, "m/s", "a field rover; the thesis Pioneer 3-DX tops at 0.75"),
    lim("ugv.max_turn_rate_radps", 0.01, true, 10.0, "rad/s", "a skid-steer rover turns at a few rad/s"),
    lim("ugv.body_radius_m", 0.01, true, 5.0, "m", "the rover's footprint for clearance"),
    lim("ugv.sensor_range_m", 0.1, true, 100.0, "m", "a lidar or camera on a small rover"),
    lim("ugv.start.x_m", -MAX_EXTENT_M, true, MAX_EXTENT_M, "m", LOCAL),
    lim("ugv.start.y_m", -MAX_EXTENT_M, true, MAX_EXTENT_M, "m", LOCAL),
    // [uav]
    lim("uav.model_k", 0.01, true, 100.0, "-", "K1..K8 of (2.8): two orders of magnitude around any multicopter identified (thesis Table 1: 0.17–9.9)"),
    lim("uav.max_speed_mps", 0.05, true, 20.0, "m/s", "ArduCopter's WPNAV_SPEED allows up to 20 m/s"),
    lim("uav.max_climb_mps", 0.05, true, 10.0, "m/s", "ArduCopter's WPNAV_SPEED_UP allows up to 10 m/s"),
    lim("uav.max_yaw_rate_radps", 0.01, true, 10.0, "rad/s", "a multicopter's yaw rate limit (ATC_RATE_Y_MAX)"),
    lim("uav.takeoff_altitude_m", 0.2, true, MAX_ALTITUDE_M, "m", "below 0.2 m the copter has not left ground effect; 120 m is the usual ceiling"),
    lim("uav.land_descent_mps", 0.05, true, 2.0, "m/s", "ArduCopter's LAND_SPEED allows 0.3–2 m/s; slower than 0.05 m/s a landing takes minutes per metre"),
    lim("uav.max_accel_mps2", 0.1, true, 10.0, "m/s²", "ArduCopter's WPNAV_ACCEL allows up to 5 m/s²; twice that is headroom"),
    lim("uav.lag_correction_per_s", 0.0, true, 5.0, "1/s", "how fast the target learns the UAV's lag behind it; faster than the position loop it oscillates"),
    lim("uav.trajectory_lead_s", 0.0, true, 1.0, "s", "a lead longer than the position loop's response makes the target run ahead"),
    lim("uav.start.x_m", -MAX_EXTENT_M, true, MAX_EXTENT_M, "m", LOCAL),
    lim("uav.start.y_m", -MAX_EXTENT_M, true, MAX_EXTENT_M, "m", LOCAL),
    lim("uav.start.z_m", 0.0, true, MAX_ALTITUDE_M, "m", "above the ground, under the usual ceiling"),
    // [path]
    lim("path.waypoints[]", -MAX_EXTENT_M, true, MAX_EXTENT_M, "m", LOCAL),
    lim("path.s", -1e6, true, 1e6, "-", "the curve parameter; beyond ±1e6 a double loses the resolution to sample at a centimetre"),
    // [controller]
    lim("controller.period_s", 0.02, true, 0.5, "s", "faster than 50 Hz outruns the vehicles' telemetry and a telemetry radio; slower than 2 Hz the setpoints time out in GUIDED"),
    lim("controller.vmax_mps", 0.01, true, 10.0, "m/s", "at most ugv.max_speed_mps, checked with it"),
    lim("controller.speed_reduction_threshold_radps", 0.001, true, 10.0, "rad/s", "a path turn rate (2.37); above the rover's turn rate it never acts"),
    lim("controller.lc", 0.0, true, 100.0, "s/rad", "the speed reduction's slope (2.37); 0 switches it off"),
    lim("controller.corridor_m", 0.01, true, 10.0, "m", "the corridor around the path (2.21), a few rover widths at most"),
    lim("controller.l1", 0.001, true, 100.0, "-", GAIN),
    lim("controller.l2", 0.001, true, 100.0, "-", GAIN),
    lim("controller.l3", 0.001, true, 100.0, "rad/s", GAIN),
    lim("controller.l4", 0.001, true, 100.0, "1/rad", GAIN),
    lim("controller.ld", 0.001, true, 100.0, "-", GAIN),
    lim("controller.singular_band_rad", 0.001, true, 1.5, "rad", "the band around β = ±π/2 flown in Cartesian form; π/2 would cover every elevation"),
    lim("controller.cartesian_gains", 0.001, true, 100.0, "-", GAIN),
    lim("controller.cartesian_l2", 0.001, true, 100.0, "-", GAIN),
    lim("controller.landing_tolerance_m", 0.005, true, 1.0, "m", "how close over the platform a descent starts; more than a metre misses any platform"),
    lim("controller.landing_settle_s", 0.0, true, 60.0, "s", "the settle time over the platform before descending"),
    // [formations.*]
    lim("formations.*.rho_m", 0.3, true, 50.0, "m", "closer than 0.3 m the UAV's propellers reach the UGV; beyond 50 m it is no longer a formation a UGV's sensor serves"),
    // [[phases]]
    lim("phases[].duration_s", 0.1, true, MAX_TIME_S, "s", "a phase of at most a day"),
    lim("phases[].distance_m", 0.01, true, 100_000.0, "m", "a phase of at most 100 km of path"),
    lim("phases[].laps", 0.01, true, 1000.0, "laps", "at most a thousand laps"),
    // [avoidance]
    lim("avoidance.r_det_m", 0.1, true, 100.0, "m", "the detection radius (chapter 3), within a rover's sensor range"),
    lim("avoidance.r_avd_m", 0.1, true, 100.0, "m", "the avoidance radius (chapter 3)"),
    lim("avoidance.moving_horizon_s", 0.5, true, 60.0, "s", "how far ahead moving obstacles are predicted; beyond a minute a constant velocity means nothing"),
    lim("avoidance.moving_margin_m", 0.0, true, 10.0, "m", "room kept beyond r_avd from a moving obstacle"),
    lim("avoidance.max_wait_s", 1.0, true, 3600.0, "s", "longest wait for a moving obstacle"),
    // [perception]
    lim("perception.obstacle_radius_m", 0.01, true, 10.0, "m", "what a range ring sees: a person, a post, a cone, a car"),
    // [world]
    lim("world.obstacles[].x_m", -MAX_EXTENT_M, true, MAX_EXTENT_M, "m", LOCAL),
    lim("world.obstacles[].y_m", -MAX_EXTENT_M, true, MAX_EXTENT_M, "m", LOCAL),
    lim("world.obstacles[].radius_m", 0.01, true, 50.0, "m", "an obstacle a rover drives round"),
    lim("world.obstacles[].r_avd_m", 0.1, true, 100.0, "m", "as avoidance.r_avd_m"),
    lim("world.obstacles[].appears_after_s", 0.0, true, MAX_TIME_S, "s", "mission time"),
    lim("world.obstacles[].disappears_after_s", 0.0, true, MAX_TIME_S, "s", "mission time"),
    lim("world.obstacles[].velocity_mps", -MAX_OBSTACLE_SPEED_MPS, true, MAX_OBSTACLE_SPEED_MPS, "m/s", "motion = \"line\": [east, north], and the speed the two make together within the same bound (a running person, a slow cart)"),
    lim("world.obstacles[].waypoints[]", -MAX_OBSTACLE_EXTENT_M, true, MAX_OBSTACLE_EXTENT_M, "m", "motion = \"loop\": [x, y] visited in turn from (x_m, y_m) and back; as the mission's extent"),
    lim("world.obstacles[].speed_mps", 0.0, false, MAX_OBSTACLE_SPEED_MPS, "m/s", "motion = \"loop\" or \"walk\": a walking person 1–1.5, a running one 3–5"),
    lim("world.obstacles[].walk_leg_s", MIN_WALK_LEG_S, true, MAX_WALK_LEG_S, "s", "motion = \"walk\": mean leg between random turns (each leg lasts from half to one and a half of it); shorter legs would make a walk of a day more legs than the simulator precomputes"),
    lim("world.obstacles[].walk_area_m", -MAX_OBSTACLE_EXTENT_M, true, MAX_OBSTACLE_EXTENT_M, "m", "motion = \"walk\": [x_min, y_min, x_max, y_max], holding (x_m, y_m); the walk reflects at its border"),
    lim("world.obstacles[].start_after_s", 0.0, true, MAX_START_AFTER_S, "s", "mission time the motion starts; it stands at (x_m, y_m) before"),
    lim("world.obstacles[].start_jitter_s", 0.0, true, MAX_START_JITTER_S, "s", "a seeded extra start delay, uniform in [0, it]: seeded runs meet a crossing at different phases"),
    lim("world.platform.height_m", 0.0, true, 3.0, "m", "a landing platform on a ground vehicle"),
    lim("world.platform.radius_m", 0.05, true, 5.0, "m", "a landing platform on a ground vehicle"),
    lim("world.platform.offset_forward_m", -5.0, true, 5.0, "m", "the platform centre ahead of the axle, on the vehicle"),
    lim("world.noise.position_sigma_m", 0.0, true, 10.0, "m", "GPS noise is metres at the worst; RTK is centimetres"),
    lim("world.noise.yaw_sigma_rad", 0.0, true, 3.15, "rad", "at most π: beyond that the heading is unknown"),
    // [relative]
    lim("relative.prior_sigma_m", 0.01, true, 100.0, "m", "how far apart two GPS receivers may be before anything is measured"),
    lim("relative.walk_m_per_min", 0.0, true, 10.0, "m", "the drift of the difference between two receivers in a minute; GPS drifts decimetres"),
    lim("relative.report_sigma_m", 0.001, true, 10.0, "m", "the white noise of the difference of the two reports per axis (each GPS epoch): a pre-flight measurement has it, and a sighting tells it apart from the slow offset"),
    lim("relative.target_sigma_m", 0.001, true, 10.0, "m", "the noise of one landing-target sighting"),
    lim("relative.max_preflight_offset_m", 0.01, true, 100.0, "m", "the disagreement the pre-flight check accepts"),
    lim("relative.safe_height_m", 0.05, true, 20.0, "m", "above the platform's top; a downward camera sees the marker from here"),
    lim("relative.landing_sigma_m", 0.001, true, 1.0, "m", "certain enough to land: well within the platform radius"),
    lim("relative.target_lost_s", 0.05, true, 10.0, "s", "a few camera frames"),
    lim("relative.smoothing_s", 0.0, true, 10.0, "s", "the position reports smoothed with the velocities over this time; seconds would lag a manoeuvre"),
    lim("relative.search_s", 0.1, true, 120.0, "s", "how long to wait for the target before aligning again"),
    // [world.gps.ugv], [world.gps.uav]: tandem-sitl's GPS error of each vehicle
    lim("world.gps.*.bias_east_m", -100.0, true, 100.0, "m", GPS_BIAS),
    lim("world.gps.*.bias_north_m", -100.0, true, 100.0, "m", GPS_BIAS),
    lim("world.gps.*.bias_up_m", -100.0, true, 100.0, "m", GPS_BIAS),
    lim("world.gps.*.walk_m_per_min", 0.0, true, 10.0, "m", "the standard deviation of the error's drift over 60 s, per axis: about 0.5 m for one receiver's EKF, 0.01 m with RTK"),
    lim("world.gps.*.sigma_m", 0.0, true, 10.0, "m", "white noise of the EKF position per axis and GPS epoch (5 Hz)"),
    // [world.landing_target]: tandem-sitl's camera on the UAV
    lim("world.landing_target.fov_rad", 0.01, true, 3.0, "rad", "the camera's full cone angle: an IR-LOCK is about 1.3, a fisheye about 3"),
    lim("world.landing_target.max_range_m", 0.1, true, 100.0, "m", "how far the marker is seen: an IR-LOCK beacon about 15 m, a printed marker a few metres per 0.1 m of side"),
    lim("world.landing_target.min_range_m", 0.0, true, 10.0, "m", "closer than this the marker fills the image"),
    lim("world.landing_target.rate_hz", 0.1, true, 400.0, "Hz", "ArduPilot wants at least 1 Hz; an IR-LOCK sends 50 Hz"),
    lim("world.landing_target.angle_sigma_rad", 0.0, true, 0.5, "rad", "a few pixels are milliradians; 0.5 rad is no measurement"),
    lim("world.landing_target.distance_sigma_m", 0.0, true, 10.0, "m", "the distance's noise"),
    lim("world.landing_target.dropout", 0.0, true, 1.0, "-", "a probability per frame"),
    lim("world.landing_target.marker_size_m", 0.01, true, 10.0, "m", "the marker's side on the platform"),
    // [world.ugv]: tandem-sitl's rover dynamics
    lim("world.ugv.max_speed_mps", 0.01, true, 50.0, "m/s", "the simulated rover's top speed: a Pioneer 0.75, a car several m/s"),
    lim("world.ugv.max_turn_rate_radps", 0.01, true, 10.0, "rad/s", "the simulated rover's turn rate limit"),
    lim("world.ugv.speed_tau_s", 0.0, true, 10.0, "s", "the speed response's time constant: 0.1 s for a Pioneer, most of a second for a car"),
    lim("world.ugv.turn_tau_s", 0.0, true, 10.0, "s", "the turn-rate response's time constant"),
    lim("world.ugv.max_accel_mps2", 0.01, true, 20.0, "m/s²", "a ground vehicle speeds up at a few m/s²"),
    lim("world.ugv.max_decel_mps2", 0.01, true, 20.0, "m/s²", "a ground vehicle brakes at a few m/s² (about 10 is full braking on tarmac)"),
    lim("world.ugv.max_turn_accel_radps2", 0.01, true, 100.0, "rad/s²", "how fast the turn rate can change"),
    lim("world.ugv.min_turn_radius_m", 0.0, true, 50.0, "m", "0 for skid steer; a car's turning circle radius is 4–6 m"),
    // [sim], [failsafe]
    lim("sim.latency_ms", 0.0, true, 2000.0, "ms", "a telemetry radio's delay each way; beyond 2 s the failsafes act first"),
    lim("sim.loss", 0.0, true, 0.9, "fraction", "datagrams lost each way; at 90 % nothing is left to fly on"),
    lim("failsafe.max_mission_s", 1.0, true, MAX_TIME_S, "s", "a mission of at most a day"),
    lim("failsafe.telemetry_timeout_s", 0.1, true, 10.0, "s", "shorter than a telemetry period is a false alarm; longer than 10 s the vehicles fly blind"),
    lim("failsafe.hold_then_land_s", 0.0, true, 120.0, "s", "how long to hold before landing; a hover burns battery"),
    lim("failsafe.perception_timeout_s", 0.1, true, 30.0, "s", "as telemetry_timeout_s, for the perception source"),
    lim("failsafe.uav_battery_return_pct", 0.0, true, 100.0, "%", "battery left at which the UAV is recalled to the UGV"),
    lim("failsafe.uav_battery_land_pct", 0.0, true, 100.0, "%", "battery left at which the UAV lands at once; below the return level"),
    lim("sim.operator[].at_s", 0.0, true, MAX_TIME_S, "s", "mission time of an operator's action"),
];

/// The limit of `key` as a validator spells it (`phases[2].duration_s`,
/// `formations.cruise.rho_m`, `path.waypoints[3]`).
pub fn limit_for(key: &str) -> Option<&'static Limit> {
    let general = generalise(key);
    LIMITS.iter().find(|l| l.key == general)
}

/// `phases[2].x` → `phases[].x`; `formations.cruise.rho_m` → `formations.*.rho_m`;
/// `world.gps.uav.sigma_m` → `world.gps.*.sigma_m`.
fn generalise(key: &str) -> String {
    let mut out = String::with_capacity(key.len());
    let mut in_index = false;
    for c in key.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push('[');
            }
            ']' => {
                in_index = false;
                out.push(']');
            }
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    if let Some(rest) = out.strip_prefix("world.gps.") {
        if let Some((_, field)) = rest.split_once('.') {
            return format!("world.gps.*.{field}");
        }
    }
    if let Some(rest) = out.strip_prefix("formations.") {
        if let Some((_, field)) = rest.split_once('.') {
            return format!("formations.*.{field}");
        }
    }
    out
}

/// The table as Markdown (`tandem keys`, `missions/KEYS.md`).
pub fn markdown() -> String {
    let mut s = String::from(
        "# Mission keys: plausible ranges\n\n\
         Generated by `tandem keys` from `src/mission/limits.rs`; a value outside its range is refused at load \
         (`tandem check`) with the key, the line and this reason. `[]` is any index, `*` any formation name (under `world.gps`, `ugv` or `uav`).\n\n\
         | key | range | unit | why |\n|---|---|---|---|\n",
    );
    for l in LIMITS {
        s += &format!(
            "| `{}` | {} | {} | {} |\n",
            l.key,
            l.range_text(),
            l.unit,
            l.why
        );
    }
    s += &format!(
        "\nAn obstacle's motion keys are read by tandem-sitl with the limits above; `walk_leg_s` is {} s when not given.\n",
        number_text(DEFAULT_WALK_LEG_S)
    );
    s += "\nChecked together, where both keys are known:\n\n\
          - `controller.vmax_mps` ≤ `ugv.max_speed_mps`.\n\
          - Every formation keeps the UAV 0.2 m above the platform's top: \
          `rho_m · sin(beta_rad)` ≥ `world.platform.height_m` + 0.2 (for every UGV heading when β depends on ψ1).\n\
          - `formations.*.beta_rad` in (0, π/2]: the UAV above the UGV.\n\
          - The whole path within ±10 km of the origin, and at most 2,000,000 samples at 1 cm.\n\
          - An obstacle's `r_avd_m` below `avoidance.r_det_m`.\n";
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(number_text(1e308), "1e308");
        assert_eq!(number_text(1e-300), "1e-300");
        assert_eq!(number_text(-5e-324), "-5e-324");
        assert_eq!(number_text(0.5), "0.5");
        assert_eq!(number_text(1_000_000.0), "1000000");
        assert_eq!(number_text(0.0), "0");
    }

    #[test]
    fn keys_generalise_to_their_table_entry() {
        assert_eq!(
            limit_for("phases[12].duration_s").map(|l| l.key),
            Some("phases[].duration_s")
        );
        assert_eq!(
            limit_for("formations.cruise.rho_m").map(|l| l.key),
            Some("formations.*.rho_m")
        );
        assert_eq!(
            limit_for("path.waypoints[3]").map(|l| l.key),
            Some("path.waypoints[]")
        );
        assert!(limit_for("no.such.key").is_none());
    }

    #[test]
    fn ranges_hold_their_ends_as_written() {
        let l = limit_for("controller.period_s").expect("listed");
        assert!(l.contains(0.02) && l.contains(0.5));
        assert!(!l.contains(0.019) && !l.contains(0.51) && !l.contains(f64::NAN));
        let open = limit_for("ugv.max_speed_mps").expect("listed");
        assert!(!open.contains(0.0) && open.contains(10.0) && !open.contains(f64::INFINITY));
    }

    #[test]
    fn every_limit_is_a_real_range_with_a_reason() {
        for l in LIMITS {
            assert!(l.min < l.max, "{}", l.key);
            assert!(!l.why.is_empty() && !l.unit.is_empty(), "{}", l.key);
        }
        let mut keys: Vec<_> = LIMITS.iter().map(|l| l.key).collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), LIMITS.len(), "a key listed twice");
    }
}
