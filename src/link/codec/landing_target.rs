//! LANDING_TARGET from a companion's camera, as ArduPilot's precision
//! landing reads it.

use super::decode::bounded;
use super::*;

/// Farthest a landing-target report may say the target is, m.
pub const MAX_LANDING_TARGET_RANGE_M: f64 = 1000.0;

/// The frame a LANDING_TARGET's position is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandingTargetFrame {
    /// MAV_FRAME_BODY_FRD (12): forward, right, down from the vehicle,
    /// what ArduPilot's precision landing accepts.
    BodyFrd,
    /// Any other MAV_FRAME, by number (its position is not used).
    Other(u32),
}

/// One LANDING_TARGET (149) as a companion computer's camera sends it.
///
/// Conventions (ArduPilot `AC_PrecLand_Companion::handle_msg`): the line of
/// sight in body FRD is `normalize(−tan(angle_y), tan(angle_x), 1)`, so
/// `angle_x` > 0 is a target to the right and `angle_y` > 0 one behind;
/// with a valid position in body FRD it is `position / distance`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingTargetReport {
    /// The sender's timestamp, µs (since its boot, or Unix time).
    pub time_usec: u64,
    /// Angle from the camera axis along the image x (right), rad.
    pub angle_x_rad: f64,
    /// Angle from the camera axis along the image y (towards the tail), rad.
    pub angle_y_rad: f64,
    /// Line-of-sight distance, m (0: unknown).
    pub distance_m: f64,
    /// The target in body FRD (forward, right, down), m, when the report
    /// says its position is valid and in MAV_FRAME_BODY_FRD.
    pub position_body_frd_m: Option<[f64; 3]>,
    pub frame: LandingTargetFrame,
}

/// Decodes a LANDING_TARGET; `Ok(None)` for any other message. Refuses
/// non-finite values, angles beyond ±π/2 (behind the camera), a negative or
/// absurd distance and, with a valid position, a position beyond
/// ±[`MAX_LANDING_TARGET_RANGE_M`] or a distance of 0 (ArduPilot drops those).
pub fn decode_landing_target(msg: &MavMessage) -> Result<Option<LandingTargetReport>, DecodeError> {
    const N: &str = "LANDING_TARGET";
    let MavMessage::LANDING_TARGET(t) = msg else {
        return Ok(None);
    };
    let angle_x_rad = bounded(N, "angle_x", t.angle_x, std::f64::consts::FRAC_PI_2)?;
    let angle_y_rad = bounded(N, "angle_y", t.angle_y, std::f64::consts::FRAC_PI_2)?;
    let distance_m = bounded(N, "distance", t.distance, MAX_LANDING_TARGET_RANGE_M)?;
    if distance_m < 0.0 {
        return Err(DecodeError::Invalid {
            message: N,
            field: "distance",
            value: distance_m,
            reason: "a distance is 0 (unknown) or more",
        });
    }
    let frame = match t.frame {
        apm::MavFrame::MAV_FRAME_BODY_FRD => LandingTargetFrame::BodyFrd,
        other => LandingTargetFrame::Other(other as u32),
    };
    let position_valid = t.position_valid.contains(apm::MavBool::MAV_BOOL_TRUE);
    let position_body_frd_m = if position_valid && frame == LandingTargetFrame::BodyFrd {
        let r = |f, v| bounded(N, f, v, MAX_LANDING_TARGET_RANGE_M);
        let p = [r("x", t.x)?, r("y", t.y)?, r("z", t.z)?];
        if distance_m <= 0.0 {
            return Err(DecodeError::Invalid {
                message: N,
                field: "distance",
                value: distance_m,
                reason: "a valid position needs its distance above 0",
            });
        }
        Some(p)
    } else {
        None
    };
    Ok(Some(LandingTargetReport {
        time_usec: t.time_usec,
        angle_x_rad,
        angle_y_rad,
        distance_m,
        position_body_frd_m,
        frame,
    }))
}

#[cfg(test)]
mod landing_target_tests {
    use super::*;

    fn target() -> apm::LANDING_TARGET_DATA {
        apm::LANDING_TARGET_DATA {
            time_usec: 12_345_000,
            angle_x: -0.2,
            angle_y: 0.1,
            distance: 2.0,
            size_x: 0.1,
            size_y: 0.1,
            target_num: 0,
            frame: apm::MavFrame::MAV_FRAME_BODY_FRD,
            x: -0.2,
            y: -0.4,
            z: 1.94,
            q: [1.0, 0.0, 0.0, 0.0],
            mavtype: apm::LandingTargetType::LANDING_TARGET_TYPE_VISION_FIDUCIAL,
            position_valid: apm::MavBool::MAV_BOOL_TRUE,
        }
    }

    #[test]
    fn a_landing_target_decodes_with_its_position_in_body_frd() {
        let r = decode_landing_target(&MavMessage::LANDING_TARGET(target()))
            .expect("valid")
            .expect("a landing target");
        assert_eq!(r.time_usec, 12_345_000);
        assert_eq!(r.frame, LandingTargetFrame::BodyFrd);
        assert!((r.angle_x_rad + 0.2).abs() < 1e-6 && (r.angle_y_rad - 0.1).abs() < 1e-6);
        assert!((r.distance_m - 2.0).abs() < 1e-6);
        let p = r.position_body_frd_m.expect("valid position");
        assert!(
            (p[0] + 0.2).abs() < 1e-6 && (p[1] + 0.4).abs() < 1e-6 && (p[2] - 1.94).abs() < 1e-6
        );
        // Not valid, or in another frame: angles only.
        let mut t = target();
        t.position_valid = apm::MavBool::MAV_BOOL_FALSE;
        let r = decode_landing_target(&MavMessage::LANDING_TARGET(t))
            .expect("valid")
            .expect("some");
        assert_eq!(r.position_body_frd_m, None);
        let mut t = target();
        t.frame = apm::MavFrame::MAV_FRAME_LOCAL_NED;
        let r = decode_landing_target(&MavMessage::LANDING_TARGET(t))
            .expect("valid")
            .expect("some");
        assert_eq!(
            (r.frame, r.position_body_frd_m),
            (LandingTargetFrame::Other(1), None)
        );
        // Any other message is not one.
        let hb = MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default());
        assert_eq!(decode_landing_target(&hb).expect("fine"), None);
    }

    #[test]
    fn a_landing_target_with_nan_or_absurd_values_is_refused_by_field() {
        type Spoil = fn(&mut apm::LANDING_TARGET_DATA);
        let cases: [(Spoil, &str); 7] = [
            (|t| t.angle_x = f32::NAN, "angle_x"),
            (|t| t.angle_y = 2.0, "angle_y"),
            (|t| t.distance = f32::INFINITY, "distance"),
            (|t| t.distance = -1.0, "distance"),
            (|t| t.x = f32::NAN, "x"),
            (|t| t.z = 1e30, "z"),
            (|t| t.distance = 0.0, "distance"),
        ];
        for (spoil, field) in cases {
            let mut t = target();
            spoil(&mut t);
            let err = decode_landing_target(&MavMessage::LANDING_TARGET(t)).unwrap_err();
            assert_eq!(err.message(), "LANDING_TARGET");
            assert!(
                err.to_string()
                    .starts_with(&format!("LANDING_TARGET.{field} = ")),
                "{err}"
            );
        }
        // NaN in the position is fine when the position is not valid.
        let mut t = target();
        t.position_valid = apm::MavBool::MAV_BOOL_FALSE;
        t.x = f32::NAN;
        assert!(decode_landing_target(&MavMessage::LANDING_TARGET(t)).is_ok());
    }
}
