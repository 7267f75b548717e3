//! The settings of the two companion-computer sensors: the UAV's
//! landing-target camera ([`LandingTargetConfig`], `[world.landing_target]`,
//! run by [`crate::vehicle::precland`]) and what the rover's obstacle
//! companion reports ([`CompanionReport`], run by
//! [`crate::vehicle::companion`]). Plain values with their defaults and
//! checks; the sensors themselves live with the vehicles.

/// Default full field-of-view angle, rad (about 69°: an IR-LOCK Pixy is
/// 75° × 47°, a Raspberry Pi camera 62° × 49°).
pub const DEFAULT_FOV_RAD: f64 = 1.2;
/// Default largest detection distance, m (a 0.2 m ArUco marker at 640 px).
pub const DEFAULT_MAX_RANGE_M: f64 = 10.0;
/// Default smallest detection distance, m (closer the marker fills the image).
pub const DEFAULT_MIN_RANGE_M: f64 = 0.1;
/// Default frame rate, Hz (ArduPilot wants at least 1 Hz; more is better).
pub const DEFAULT_RATE_HZ: f64 = 10.0;
/// Default angular noise per axis, rad (a few pixels).
pub const DEFAULT_ANGLE_SIGMA_RAD: f64 = 0.005;
/// Default distance noise, m.
pub const DEFAULT_DISTANCE_SIGMA_M: f64 = 0.02;
/// Default side of the square marker, m.
pub const DEFAULT_MARKER_SIZE_M: f64 = 0.2;

/// The sensor's parameters (`[world.landing_target]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingTargetConfig {
    /// Full cone angle of the field of view, rad, in (0, π).
    pub fov_rad: f64,
    /// Farthest detection (line of sight), m, > `min_range_m`.
    pub max_range_m: f64,
    /// Nearest detection (line of sight), m, ≥ 0.
    pub min_range_m: f64,
    /// Frames per second, Hz, > 0.
    pub rate_hz: f64,
    /// Noise of each reported angle, rad, ≥ 0.
    pub angle_sigma_rad: f64,
    /// Noise of the reported distance, m, ≥ 0.
    pub distance_sigma_m: f64,
    /// Probability that a frame detects nothing, [0, 1].
    pub dropout: f64,
    /// Side of the marker, m, > 0 (for size_x / size_y).
    pub marker_size_m: f64,
}

impl Default for LandingTargetConfig {
    fn default() -> Self {
        Self {
            fov_rad: DEFAULT_FOV_RAD,
            max_range_m: DEFAULT_MAX_RANGE_M,
            min_range_m: DEFAULT_MIN_RANGE_M,
            rate_hz: DEFAULT_RATE_HZ,
            angle_sigma_rad: DEFAULT_ANGLE_SIGMA_RAD,
            distance_sigma_m: DEFAULT_DISTANCE_SIGMA_M,
            dropout: 0.0,
            marker_size_m: DEFAULT_MARKER_SIZE_M,
        }
    }
}

impl LandingTargetConfig {
    /// Checks every field; `Err((field, value, what to give))`.
    pub fn check(&self) -> Result<(), (&'static str, f64, &'static str)> {
        let rules: [(&'static str, f64, bool, &'static str); 8] = [
            (
                "fov_rad",
                self.fov_rad,
                self.fov_rad > 0.0 && self.fov_rad < std::f64::consts::PI,
                "give a full cone angle above 0 and below pi rad",
            ),
            (
                "max_range_m",
                self.max_range_m,
                self.max_range_m > self.min_range_m && self.max_range_m <= 1000.0,
                "give more than min_range_m and at most 1000 m",
            ),
            (
                "min_range_m",
                self.min_range_m,
                (0.0..=1000.0).contains(&self.min_range_m),
                "give 0 to 1000 m",
            ),
            (
                "rate_hz",
                self.rate_hz,
                self.rate_hz > 0.0 && self.rate_hz <= 1000.0,
                "give more than 0 and at most 1000 Hz",
            ),
            (
                "angle_sigma_rad",
                self.angle_sigma_rad,
                (0.0..=1.0).contains(&self.angle_sigma_rad),
                "give 0 to 1 rad",
            ),
            (
                "distance_sigma_m",
                self.distance_sigma_m,
                (0.0..=100.0).contains(&self.distance_sigma_m),
                "give 0 to 100 m",
            ),
            (
                "dropout",
                self.dropout,
                (0.0..=1.0).contains(&self.dropout),
                "give a probability between 0 and 1",
            ),
            (
                "marker_size_m",
                self.marker_size_m,
                self.marker_size_m > 0.0 && self.marker_size_m <= 100.0,
                "give more than 0 and at most 100 m",
            ),
        ];
        for (name, value, ok, expected) in rules {
            if !(value.is_finite() && ok) {
                return Err((name, value, expected));
            }
        }
        Ok(())
    }
}

/// Default report rate of the rover's companion, Hz.
pub const DEFAULT_COMPANION_HZ: f64 = 10.0;

/// What the rover's companion sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompanionReport {
    /// OBSTACLE_DISTANCE_3D, one per obstacle in range.
    #[default]
    Obstacle3d,
    /// OBSTACLE_DISTANCE, a ring of range sectors.
    Sectors,
}
