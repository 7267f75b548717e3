//! A landing-target sensor on the UAV: a downward camera on a companion
//! computer that sees a marker at the centre of the platform (an ArUco /
//! AprilTag pipeline, or an IR-LOCK beacon) and reports it as a companion
//! does, with LANDING_TARGET (149), unasked, from the UAV's system id with
//! component [`PRECLAND_COMPONENT_ID`] (MAV_COMP_ID_ONBOARD_COMPUTER), on the
//! UAV's link, plus its own 1 Hz HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER).
//!
//! In: sim time and the world (the copter's TRUE position and attitude, the
//! platform's true centre). Out: the messages to send
//! ([`LandingTargetSensor::drain`]).
//!
//! Geometry. The camera is at the copter's position looking along body +z
//! (down). The copter physics has no roll or pitch (a point mass with a yaw;
//! ATTITUDE reports roll = pitch = 0), so the camera frame is the body frame
//! of a level copter at its true yaw: FRD = forward, right, down. The target
//! is the platform centre on the platform top. A frame detects it when the
//! angle between the camera axis and the line of sight is at most half the
//! field of view (`fov_rad` is the full cone angle), the line-of-sight
//! distance is within `[min_range_m, max_range_m]`, and the frame is not
//! dropped (probability `dropout` per frame, drawn every frame).
//!
//! The message, as ArduPilot reads it (`libraries/AC_PrecLand/
//! AC_PrecLand_Companion.cpp`, `handle_msg`, read through the workplace
//! index of ArduPilot/ardupilot): with `position_valid = 1` and
//! `frame = MAV_FRAME_BODY_FRD` the line of sight is `(x, y, z) / distance`
//! (a distance ≤ 0 is dropped); otherwise it is
//! `normalize(−tan(angle_y), tan(angle_x), 1)` in body FRD. So
//! - `angle_x = atan2(y, z)`: positive with the target to the RIGHT (image x
//!   points right);
//! - `angle_y = atan2(−x, z)`: positive with the target BEHIND (image y
//!   points down the image, i.e. towards the tail for a camera mounted
//!   with the image top forward);
//! - `distance = |(x, y, z)|`, the line of sight, m;
//! - `x, y, z`: the target in body FRD, m, built from the noisy angles and
//!   distance, so both readings agree;
//! - `size_x = size_y`: the marker's angular size, rad; `q` identity;
//!   `type` = LANDING_TARGET_TYPE_VISION_FIDUCIAL; `target_num` 0;
//!   `time_usec` = vehicle time (sim time since boot).
//!
//! Noise: N(0, `angle_sigma_rad`²) on each angle, N(0, `distance_sigma_m`²)
//! on the distance, seeded; deterministic for a seed.
//!
//! Known limitations: no tilt (see above), no lens distortion, no
//! occlusion by the copter's own legs, and the marker is seen whatever the
//! light; the FOV is a circular cone, not a rectangle; detections are not
//! delayed by the image pipeline (add link latency for that).

use mavlink::dialects::ardupilotmega as apm;
use nalgebra::Vector3;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use super::HEARTBEAT_PERIOD_S;
// A field of SimConfig, so defined with the configuration; named here too,
// beside the camera it sets up.
pub use crate::config::LandingTargetConfig;
use crate::physics::World;

/// MAV_COMP_ID_ONBOARD_COMPUTER: the companion that sends LANDING_TARGET.
pub const PRECLAND_COMPONENT_ID: u8 = 191;
/// What one frame sees of the target, body FRD of a level camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetView {
    /// Target position in body FRD, m.
    pub position_frd_m: Vector3<f64>,
    /// Line-of-sight distance, m.
    pub distance_m: f64,
    /// atan2(y, z), rad (positive: target to the right).
    pub angle_x_rad: f64,
    /// atan2(−x, z), rad (positive: target behind).
    pub angle_y_rad: f64,
}

impl TargetView {
    /// The view of a target at `position_frd_m`.
    pub fn of(position_frd_m: Vector3<f64>) -> TargetView {
        let p = position_frd_m;
        TargetView {
            position_frd_m: p,
            distance_m: p.norm(),
            angle_x_rad: p.y.atan2(p.z),
            angle_y_rad: (-p.x).atan2(p.z),
        }
    }

    /// The view with the given angles and distance (what a camera reports):
    /// the position is along `normalize(−tan ay, tan ax, 1)`, as ArduPilot
    /// reads the angles.
    pub fn from_angles(angle_x_rad: f64, angle_y_rad: f64, distance_m: f64) -> TargetView {
        let los = Vector3::new(-angle_y_rad.tan(), angle_x_rad.tan(), 1.0).normalize();
        TargetView {
            position_frd_m: los * distance_m,
            distance_m,
            angle_x_rad,
            angle_y_rad,
        }
    }

    /// Angle between the camera axis (body +z) and the line of sight, rad.
    pub fn off_axis_rad(&self) -> f64 {
        let p = self.position_frd_m;
        p.xy().norm().atan2(p.z)
    }
}

/// World ENU offset `rel_enu_m` (target − camera) in the body FRD frame of
/// a level vehicle at ENU yaw `yaw_rad`.
pub fn enu_to_level_frd(rel_enu_m: Vector3<f64>, yaw_rad: f64) -> Vector3<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Vector3::new(
        rel_enu_m.x * c + rel_enu_m.y * s,
        rel_enu_m.x * s - rel_enu_m.y * c,
        -rel_enu_m.z,
    )
}

/// The true view of the platform centre from the copter, if the geometry
/// allows a detection (in the cone, within range); no noise, no dropout.
pub fn observe(world: &World, config: &LandingTargetConfig) -> Option<TargetView> {
    let copter = world.copter().state;
    let centre = world.platform_centre_m();
    let target_m = Vector3::new(centre.x, centre.y, world.platform().height_m);
    let view = TargetView::of(enu_to_level_frd(target_m - copter.pos_m, copter.yaw_rad));
    let in_cone = view.position_frd_m.z > 0.0 && view.off_axis_rad() <= 0.5 * config.fov_rad;
    let in_range = (config.min_range_m..=config.max_range_m).contains(&view.distance_m);
    (in_cone && in_range).then_some(view)
}

/// Frames taken and what came of them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LandingTargetStats {
    pub frames: u64,
    /// Frames lost to the dropout draw (whatever the geometry).
    pub dropped: u64,
    /// Frames that reported the target.
    pub detections: u64,
}

/// The sensor: sans-IO, driven by [`LandingTargetSensor::emit`].
#[derive(Debug, Clone)]
pub struct LandingTargetSensor {
    /// `None`: no sensor (the default).
    config: Option<LandingTargetConfig>,
    rng: SmallRng,
    angle_noise: Option<Normal<f64>>,
    distance_noise: Option<Normal<f64>>,
    next_frame_s: f64,
    next_heartbeat_s: f64,
    outbox: Vec<apm::MavMessage>,
    pub stats: LandingTargetStats,
}

impl LandingTargetSensor {
    /// A sensor (or none); `config` must have passed
    /// [`LandingTargetConfig::check`] (the config validation does that).
    pub fn new(config: Option<LandingTargetConfig>, seed: u64) -> Self {
        let normal = |sigma: f64| {
            (sigma.is_finite() && sigma > 0.0)
                .then(|| Normal::new(0.0, sigma).ok())
                .flatten()
        };
        Self {
            angle_noise: config.and_then(|c| normal(c.angle_sigma_rad)),
            distance_noise: config.and_then(|c| normal(c.distance_sigma_m)),
            config,
            rng: SmallRng::seed_from_u64(seed),
            next_frame_s: 0.0,
            next_heartbeat_s: 0.0,
            outbox: Vec::new(),
            stats: LandingTargetStats::default(),
        }
    }

    /// Queues what is due at `t_s`: a frame every 1/rate_hz, a heartbeat
    /// every second.
    pub fn emit(&mut self, t_s: f64, world: &World) {
        let Some(config) = self.config else {
            return;
        };
        if t_s + 1e-9 >= self.next_heartbeat_s {
            self.next_heartbeat_s = t_s + HEARTBEAT_PERIOD_S;
            self.outbox.push(super::onboard_computer_heartbeat());
        }
        if t_s + 1e-9 < self.next_frame_s {
            return;
        }
        // Keep the phase, but never queue a burst after a stall.
        self.next_frame_s = (self.next_frame_s + 1.0 / config.rate_hz).max(t_s);
        self.stats.frames += 1;
        // Drawn every frame, so the dropout rate does not depend on where
        // the copter is.
        let dropped = self.rng.random::<f64>() < config.dropout;
        if dropped {
            self.stats.dropped += 1;
            return;
        }
        let Some(truth) = observe(world, &config) else {
            return;
        };
        let rng = &mut self.rng;
        let mut draw = |n: &Option<Normal<f64>>| n.as_ref().map_or(0.0, |n| n.sample(rng));
        let angle_x = truth.angle_x_rad + draw(&self.angle_noise);
        let angle_y = truth.angle_y_rad + draw(&self.angle_noise);
        // A camera never reports a distance of 0 or less (ArduPilot drops those).
        let distance = (truth.distance_m + draw(&self.distance_noise)).max(1e-3);
        let seen = TargetView::from_angles(angle_x, angle_y, distance);
        self.stats.detections += 1;
        self.outbox
            .push(landing_target_message(t_s, &seen, &config));
    }

    /// Takes what the sensor has to send.
    pub fn drain(&mut self) -> Vec<apm::MavMessage> {
        std::mem::take(&mut self.outbox)
    }
}

/// LANDING_TARGET for a view, as a companion sends it (see the module docs).
pub fn landing_target_message(
    t_s: f64,
    view: &TargetView,
    config: &LandingTargetConfig,
) -> apm::MavMessage {
    let size_rad = 2.0 * (0.5 * config.marker_size_m).atan2(view.distance_m);
    let p = view.position_frd_m;
    apm::MavMessage::LANDING_TARGET(apm::LANDING_TARGET_DATA {
        time_usec: (t_s.max(0.0) * 1e6) as u64,
        angle_x: view.angle_x_rad as f32,
        angle_y: view.angle_y_rad as f32,
        distance: view.distance_m as f32,
        size_x: size_rad as f32,
        size_y: size_rad as f32,
        target_num: 0,
        frame: apm::MavFrame::MAV_FRAME_BODY_FRD,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        q: [1.0, 0.0, 0.0, 0.0],
        mavtype: apm::LandingTargetType::LANDING_TARGET_TYPE_VISION_FIDUCIAL,
        position_valid: apm::MavBool::MAV_BOOL_TRUE,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use crate::physics::{CopterStart, RoverState};
    use crate::vehicle::Sim;
    use nalgebra::Vector2;
    use std::f64::consts::FRAC_PI_2;

    /// A sim with the copter hovering at `pos_m` facing `yaw_rad` over a
    /// rover at the origin facing east (platform centre (0, 0), top 0.3 m).
    fn hovering(pos_m: Vector3<f64>, yaw_rad: f64, config: LandingTargetConfig) -> Sim {
        let mut c = SimConfig {
            landing_target: Some(config),
            ..SimConfig::default()
        };
        c.world.rover_start = RoverState::at_rest(Vector2::zeros(), 0.0);
        c.world.copter_start = CopterStart::InAir {
            pos_m,
            vel_mps: Vector3::zeros(),
            yaw_rad,
        };
        Sim::new(&c).expect("sim")
    }

    fn targets(msgs: &[apm::MavMessage]) -> Vec<apm::LANDING_TARGET_DATA> {
        msgs.iter()
            .filter_map(|m| match m {
                apm::MavMessage::LANDING_TARGET(t) => Some(t.clone()),
                _ => None,
            })
            .collect()
    }

    fn quiet() -> LandingTargetConfig {
        LandingTargetConfig {
            angle_sigma_rad: 0.0,
            distance_sigma_m: 0.0,
            ..LandingTargetConfig::default()
        }
    }

    #[test]
    fn off_by_default() {
        let mut sim = Sim::new(&SimConfig::default()).expect("sim");
        for _ in 0..100 {
            sim.step(0.01);
        }
        assert!(sim.drain_landing_target().is_empty());
    }

    /// GIVEN the copter 2.3 m above the platform top and 0.5 m east of its
    /// centre, facing north WHEN a frame is taken THEN the fields follow the
    /// geometry: the target is 0.5 m west = to the left (y < 0,
    /// angle_x < 0), neither ahead nor behind (x = 0, angle_y = 0), 2.3 m
    /// down, and the line of sight ArduPilot computes from the angles is the
    /// one from x, y, z. Facing east, the same target is behind (x < 0,
    /// angle_y > 0).
    #[test]
    fn fields_follow_the_geometry_as_ardupilot_reads_them() {
        let mut sim = hovering(Vector3::new(0.5, 0.0, 2.6), FRAC_PI_2, quiet());
        sim.step(0.01);
        let out = sim.drain_landing_target();
        let t = targets(&out);
        assert_eq!(t.len(), 1, "{out:?}");
        let t = t[0].clone();
        assert!(out.iter().any(|m| matches!(m, apm::MavMessage::HEARTBEAT(h)
            if h.mavtype == apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER)));
        assert_eq!(t.frame, apm::MavFrame::MAV_FRAME_BODY_FRD);
        assert_eq!(t.target_num, 0);
        assert_eq!(t.position_valid, apm::MavBool::MAV_BOOL_TRUE);
        assert_eq!(
            t.mavtype,
            apm::LandingTargetType::LANDING_TARGET_TYPE_VISION_FIDUCIAL
        );
        assert_eq!(t.q, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(t.time_usec, 10_000);
        let (x, y, z) = (f64::from(t.x), f64::from(t.y), f64::from(t.z));
        assert!(x.abs() < 1e-5 && (y + 0.5).abs() < 1e-5 && (z - 2.3).abs() < 1e-5);
        assert!((f64::from(t.distance) - (0.25f64 + 2.3 * 2.3).sqrt()).abs() < 1e-5);
        assert!((f64::from(t.angle_x) - (-0.5f64).atan2(2.3)).abs() < 1e-6);
        assert!(f64::from(t.angle_y).abs() < 1e-6);
        // AC_PrecLand_Companion: los = normalize(−tan ay, tan ax, 1) = (x, y, z)/d.
        let los =
            Vector3::new(-f64::from(t.angle_y).tan(), f64::from(t.angle_x).tan(), 1.0).normalize();
        let from_xyz = Vector3::new(x, y, z) / f64::from(t.distance);
        assert!((los - from_xyz).norm() < 1e-5, "{los:?} {from_xyz:?}");
        let size = 2.0 * (0.1f64).atan2(f64::from(t.distance));
        assert!((f64::from(t.size_x) - size).abs() < 1e-6);

        // Facing east with the target behind (west): x < 0, angle_y > 0.
        let mut sim = hovering(Vector3::new(0.5, 0.0, 2.6), 0.0, quiet());
        sim.step(0.01);
        let t = targets(&sim.drain_landing_target())[0].clone();
        assert!((f64::from(t.x) + 0.5).abs() < 1e-5 && f64::from(t.y).abs() < 1e-5);
        assert!(f64::from(t.angle_y) > 0.2 && f64::from(t.angle_x).abs() < 1e-6);
    }

    /// GIVEN a 60° cone WHEN the copter is placed at off-axis angles around
    /// the edge, and too high, and too close THEN it reports the target
    /// only inside the cone and the range.
    #[test]
    fn no_detection_outside_the_cone_or_the_range() {
        let config = LandingTargetConfig {
            fov_rad: 60f64.to_radians(),
            max_range_m: 8.0,
            min_range_m: 0.3,
            ..quiet()
        };
        let height = 2.0; // above the platform top
        for deg in [0.0, 10.0, 25.0, 29.0, 31.0, 45.0, 80.0] {
            for yaw in [0.0, 1.0, -2.5] {
                let off = height * f64::tan(f64::to_radians(deg));
                let mut sim = hovering(Vector3::new(off, 0.0, 0.3 + height), yaw, config);
                sim.step(0.01);
                let seen = !targets(&sim.drain_landing_target()).is_empty();
                assert_eq!(seen, deg < 30.0, "{deg}° off axis, yaw {yaw}");
            }
        }
        for (z, seen) in [
            (0.3 + 7.9, true),
            (0.3 + 8.1, false),
            (0.5, false),
            (0.7, true),
        ] {
            let mut sim = hovering(Vector3::new(0.0, 0.0, z), 0.0, config);
            sim.step(0.01);
            assert_eq!(
                !targets(&sim.drain_landing_target()).is_empty(),
                seen,
                "z {z}"
            );
        }
        // Below the platform top (looking down, the marker is above): never.
        let mut sim = hovering(Vector3::new(0.0, 0.0, 0.2), 0.0, config);
        sim.step(0.01);
        assert!(targets(&sim.drain_landing_target()).is_empty());
    }

    /// GIVEN 20 Hz and 30 % dropouts WHEN it looks at the target for 100 s
    /// THEN about 2000 frames are taken and 30 % of them are dropped, and
    /// the same seed gives the same reports.
    #[test]
    fn rate_and_dropouts_as_configured_and_seeded() {
        let config = LandingTargetConfig {
            rate_hz: 20.0,
            dropout: 0.3,
            ..LandingTargetConfig::default()
        };
        let run = || {
            let mut sim = hovering(Vector3::new(0.2, -0.1, 2.5), 0.4, config);
            let mut out = Vec::new();
            for _ in 0..10_000 {
                sim.step(0.01);
                out.extend(targets(&sim.drain_landing_target()));
            }
            (out, sim.landing_target_stats())
        };
        let (a, stats) = run();
        let (b, _) = run();
        assert_eq!(a, b, "deterministic for a seed");
        assert!((1999..=2001).contains(&stats.frames), "{stats:?}");
        let rate = stats.dropped as f64 / stats.frames as f64;
        // σ of the rate ≈ sqrt(0.21/2000) ≈ 0.010: four of them.
        assert!((rate - 0.3).abs() < 0.04, "dropout rate {rate}");
        assert_eq!(stats.detections, stats.frames - stats.dropped);
        assert_eq!(a.len() as u64, stats.detections);
    }

    /// GIVEN angle and distance noise WHEN many frames are taken THEN the
    /// reported angles and distance scatter about the truth with the
    /// configured standard deviations.
    #[test]
    fn noise_has_the_configured_spread() {
        let config = LandingTargetConfig {
            rate_hz: 100.0,
            angle_sigma_rad: 0.01,
            distance_sigma_m: 0.05,
            ..LandingTargetConfig::default()
        };
        let mut sim = hovering(Vector3::new(0.0, 0.0, 3.3), 0.0, config);
        let mut out = Vec::new();
        for _ in 0..3000 {
            sim.step(0.01);
            out.extend(targets(&sim.drain_landing_target()));
        }
        let n = out.len() as f64;
        assert!(n >= 2900.0);
        let sd = |xs: Vec<f64>, truth: f64| {
            let mean = xs.iter().sum::<f64>() / n;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            (mean - truth, var.sqrt())
        };
        let (bias, s) = sd(out.iter().map(|t| f64::from(t.angle_x)).collect(), 0.0);
        assert!(
            bias.abs() < 0.001 && (s / 0.01 - 1.0).abs() < 0.06,
            "{bias} {s}"
        );
        let (bias, s) = sd(out.iter().map(|t| f64::from(t.angle_y)).collect(), 0.0);
        assert!(
            bias.abs() < 0.001 && (s / 0.01 - 1.0).abs() < 0.06,
            "{bias} {s}"
        );
        let (bias, s) = sd(out.iter().map(|t| f64::from(t.distance)).collect(), 3.0);
        assert!(
            bias.abs() < 0.005 && (s / 0.05 - 1.0).abs() < 0.06,
            "{bias} {s}"
        );
    }

    #[test]
    fn bad_parameters_are_named() {
        for (c, name) in [
            (
                LandingTargetConfig {
                    fov_rad: 4.0,
                    ..LandingTargetConfig::default()
                },
                "fov_rad",
            ),
            (
                LandingTargetConfig {
                    dropout: 1.5,
                    ..LandingTargetConfig::default()
                },
                "dropout",
            ),
            (
                LandingTargetConfig {
                    rate_hz: f64::NAN,
                    ..LandingTargetConfig::default()
                },
                "rate_hz",
            ),
            (
                LandingTargetConfig {
                    max_range_m: 0.05,
                    ..LandingTargetConfig::default()
                },
                "max_range_m",
            ),
        ] {
            assert_eq!(c.check().unwrap_err().0, name);
        }
        assert!(LandingTargetConfig::default().check().is_ok());
    }
}
