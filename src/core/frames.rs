//! Frames: the controller works in a local ENU mission frame (x east, y north,
//! z up, yaw counter-clockwise from east), as the thesis does. MAVLink speaks
//! NED (x north, y east, z down, yaw clockwise from north). Both are distinct
//! newtypes so they cannot be mixed, and so is a vehicle's body frame (FRD:
//! x forward, y right, z down); every conversion between them lives here
//! (DESIGN.md section 3).

use nalgebra::{Vector2, Vector3};
use std::f64::consts::{PI, TAU};
use std::ops::{Add, Sub};

/// A position or velocity in the local ENU mission frame (m or m/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Enu(pub Vector3<f64>);

/// A position or velocity in a local NED frame (m or m/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ned(pub Vector3<f64>);

impl Enu {
    pub fn new(east: f64, north: f64, up: f64) -> Self {
        Enu(Vector3::new(east, north, up))
    }
    pub fn east(&self) -> f64 {
        self.0.x
    }
    pub fn north(&self) -> f64 {
        self.0.y
    }
    pub fn up(&self) -> f64 {
        self.0.z
    }
    /// The horizontal part (east, north).
    pub fn xy(&self) -> Vector2<f64> {
        Vector2::new(self.0.x, self.0.y)
    }
    pub fn to_ned(self) -> Ned {
        Ned(Vector3::new(self.0.y, self.0.x, -self.0.z))
    }
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
}

impl Ned {
    pub fn new(north: f64, east: f64, down: f64) -> Self {
        Ned(Vector3::new(north, east, down))
    }
    pub fn north(&self) -> f64 {
        self.0.x
    }
    pub fn east(&self) -> f64 {
        self.0.y
    }
    pub fn down(&self) -> f64 {
        self.0.z
    }
    pub fn to_enu(self) -> Enu {
        Enu(Vector3::new(self.0.y, self.0.x, -self.0.z))
    }
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
}

impl Add for Enu {
    type Output = Enu;
    fn add(self, o: Enu) -> Enu {
        Enu(self.0 + o.0)
    }
}
impl Sub for Enu {
    type Output = Enu;
    fn sub(self, o: Enu) -> Enu {
        Enu(self.0 - o.0)
    }
}
impl Add for Ned {
    type Output = Ned;
    fn add(self, o: Ned) -> Ned {
        Ned(self.0 + o.0)
    }
}
impl Sub for Ned {
    type Output = Ned;
    fn sub(self, o: Ned) -> Ned {
        Ned(self.0 - o.0)
    }
}

/// A point in a vehicle's body frame, FRD: forward, right, down (m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Frd(pub Vector3<f64>);

impl Frd {
    pub fn new(forward: f64, right: f64, down: f64) -> Self {
        Frd(Vector3::new(forward, right, down))
    }
    pub fn forward_m(&self) -> f64 {
        self.0.x
    }
    pub fn right_m(&self) -> f64 {
        self.0.y
    }
    pub fn down_m(&self) -> f64 {
        self.0.z
    }
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    /// Where this point is in ENU, seen from a level vehicle (a rover: its
    /// roll and pitch taken as zero) at `position` heading `yaw`.
    pub fn level_to_enu(self, position: Enu, yaw: YawEnu) -> Enu {
        let (s, c) = yaw.0.sin_cos();
        // FRD's right is ENU's −left.
        let left = -self.right_m();
        let (f, p) = (self.forward_m(), position.0);
        Enu::new(
            p.x + c * f - s * left,
            p.y + s * f + c * left,
            p.z - self.down_m(),
        )
    }

    /// The same offset in ENU from a vehicle at this attitude (ATTITUDE's
    /// roll, pitch and NED yaw, rad).
    pub fn to_enu(self, roll_rad: f64, pitch_rad: f64, yaw: YawNed) -> Enu {
        let r = nalgebra::Rotation3::from_euler_angles(roll_rad, pitch_rad, yaw.0);
        Ned(r * self.0).to_enu()
    }
}

/// A yaw in the ENU convention: counter-clockwise from east (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct YawEnu(pub f64);

/// A yaw in the NED convention: clockwise from north (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct YawNed(pub f64);

impl YawEnu {
    /// Facing north.
    pub const NORTH: YawEnu = YawEnu(PI / 2.0);

    /// A bearing `cw_rad` clockwise from this heading (MAVLink's sector
    /// angles count clockwise), as an ENU heading (not wrapped).
    pub fn turned_clockwise(self, cw_rad: f64) -> YawEnu {
        YawEnu(self.0 - cw_rad)
    }

    /// ψ_ned = π/2 − ψ_enu, wrapped to (−π, π].
    pub fn to_ned(self) -> YawNed {
        YawNed(wrap_pi(PI / 2.0 - self.0))
    }
}

impl YawNed {
    /// ψ_enu = π/2 − ψ_ned, wrapped to (−π, π].
    pub fn to_enu(self) -> YawEnu {
        YawEnu(wrap_pi(PI / 2.0 - self.0))
    }
}

/// A yaw rate: positive counter-clockwise (ENU) is negative in NED.
pub fn yaw_rate_enu_to_ned(rate_enu_radps: f64) -> f64 {
    -rate_enu_radps
}

/// A yaw rate from NED (clockwise positive) to ENU (counter-clockwise positive).
pub fn yaw_rate_ned_to_enu(rate_ned_radps: f64) -> f64 {
    -rate_ned_radps
}

/// Wraps an angle to (−π, π].
pub fn wrap_pi(angle_rad: f64) -> f64 {
    let mut a = angle_rad.rem_euclid(TAU);
    if a > PI {
        a -= TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_ahead_of_a_rover_is_ahead_in_enu() {
        // Facing north, 2 m ahead and 0.5 m left (right = −0.5).
        let at = Enu::new(10.0, 20.0, 0.0);
        let p = Frd::new(2.0, -0.5, 0.0).level_to_enu(at, YawEnu::NORTH);
        assert!((p.0 - Vector3::new(9.5, 22.0, 0.0)).norm() < 1e-12, "{p:?}");
        // Facing east, 1 m to the right is 1 m south.
        let p = Frd::new(0.0, 1.0, 0.0).level_to_enu(at, YawEnu(0.0));
        assert!(
            (p.0 - Vector3::new(10.0, 19.0, 0.0)).norm() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn a_sighting_straight_below_a_level_uav_is_down() {
        let p = Frd::new(0.0, 0.0, 2.0).to_enu(0.0, 0.0, YawNed(0.3));
        assert!((p.0 - Vector3::new(0.0, 0.0, -2.0)).norm() < 1e-12);
        // Facing east (yaw 90° NED), 1 m ahead is 1 m east.
        let p = Frd::new(1.0, 0.0, 0.0).to_enu(0.0, 0.0, YawNed(PI / 2.0));
        assert!((p.0 - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        // Facing north, 1 m to the right is 1 m east.
        let p = Frd::new(0.0, 1.0, 0.0).to_enu(0.0, 0.0, YawNed(0.0));
        assert!((p.0 - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        // Pitched nose-up 10°, the belly faces forward: a point straight
        // below the body is ahead (north), by sin 10°.
        let p = Frd::new(0.0, 0.0, 1.0).to_enu(0.0, 10f64.to_radians(), YawNed(0.0));
        assert!(
            (p.north() - 10f64.to_radians().sin()).abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn sector_bearings_count_clockwise() {
        // 90° clockwise from north is east; from a UGV facing east, south.
        assert!((YawEnu::NORTH.turned_clockwise(PI / 2.0).0).abs() < 1e-12);
        assert!((YawEnu(0.0).turned_clockwise(PI / 2.0).0 + PI / 2.0).abs() < 1e-12);
    }
    use proptest::prelude::*;

    #[test]
    fn enu_axes_map_to_ned_axes() {
        let n = Enu::new(1.0, 2.0, 3.0).to_ned();
        assert_eq!((n.north(), n.east(), n.down()), (2.0, 1.0, -3.0));
        // East-facing in ENU (0) is 90 degrees clockwise from north in NED.
        assert!((YawEnu(0.0).to_ned().0 - PI / 2.0).abs() < 1e-12);
        assert!((YawNed(0.0).to_enu().0 - PI / 2.0).abs() < 1e-12);
        assert_eq!(yaw_rate_enu_to_ned(0.3), -0.3);
    }

    #[test]
    fn wrap_pi_is_half_open() {
        assert!((wrap_pi(PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn enu_ned_round_trip(e in -1e4..1e4f64, n in -1e4..1e4f64, u in -1e3..1e3f64) {
            let p = Enu::new(e, n, u);
            prop_assert_eq!(p.to_ned().to_enu(), p);
            let q = Ned::new(n, e, -u);
            prop_assert_eq!(q.to_enu().to_ned(), q);
        }

        #[test]
        fn yaw_round_trip(yaw in -10.0..10.0f64) {
            let back = YawEnu(yaw).to_ned().to_enu().0;
            prop_assert!(wrap_pi(back - yaw).abs() < 1e-9);
            prop_assert!(back > -PI && back <= PI);
        }
    }
}
