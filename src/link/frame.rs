//! Mission-frame placement: every vehicle reports LOCAL_POSITION_NED relative
//! to its own EKF origin, and two real vehicles never share one. This module
//! puts (vehicle origin, local NED) into one mission ENU frame (DESIGN.md §3).
//!
//! In: geodetic points (`GeoPoint`, degrees and metres AMSL, as decoded from
//! GPS_GLOBAL_ORIGIN / GLOBAL_POSITION_INT) and local NED offsets.
//! Out: `Enu` positions in the mission frame, whose origin is by default the
//! UGV's EKF origin.
//!
//! The projection is the one ArduPilot itself uses to turn GPS fixes into its
//! local NED frame (`Location::get_distance_NE` / `Location::offset`): a
//! spherical earth of equatorial radius, north = Δlat·k, east =
//! Δlon·k·cos(mid-latitude), up = Δalt. Matching the firmware matters more than
//! matching the WGS-84 ellipsoid: each vehicle's local frame already carries
//! ArduPilot's scale, so the origin offsets must be measured with the same one.
//!
//! Known limitations:
//! - Flat earth: "up" is an altitude difference, not a tangent-plane height;
//!   a point d metres away sits d²/(2R) lower in a true tangent plane
//!   (8 cm at 1 km, 0.3 m at 2 km). Both vehicles are treated alike, so the
//!   relative error between them is far smaller than that.
//! - Against WGS-84 the spherical scale differs by up to 0.7 % (north) at high
//!   latitudes: it applies equally to the firmware's local frames, so it only
//!   shows when mission coordinates are compared with an external survey.
//! - Local NED velocities are used as mission velocities unrotated; the
//!   meridian convergence between two origins a few km apart is < 1e-3 rad.

use crate::core::frames::{Enu, Ned};
use thiserror::Error;

/// ArduPilot's LOCATION_SCALING_FACTOR expressed per degree (m/deg):
/// 2π·6378137/360, the length of one degree of latitude on its sphere.
pub const METRES_PER_DEGREE: f64 = 111_318.845_021_450_34;

/// ArduPilot clamps the longitude scale so that the poles do not divide by 0.
const MIN_LONGITUDE_SCALE: f64 = 0.01;

/// Altitudes outside this band (m AMSL) are not a vehicle on this planet.
pub const MIN_ALTITUDE_M: f64 = -1_000.0;
pub const MAX_ALTITUDE_M: f64 = 100_000.0;

/// A geodetic point: latitude and longitude in degrees (WGS-84), altitude in
/// metres above mean sea level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

#[derive(Debug, Error, PartialEq)]
pub enum FrameError {
    #[error("geodetic point {field} = {value} is not valid; expected {expected}")]
    InvalidGeoPoint {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
}

impl GeoPoint {
    /// Checks the ranges: |lat| ≤ 90°, |lon| ≤ 180°, altitude in
    /// [`MIN_ALTITUDE_M`, `MAX_ALTITUDE_M`], all finite.
    pub fn validated(self) -> Result<GeoPoint, FrameError> {
        let bad = |field, value, expected| {
            Err(FrameError::InvalidGeoPoint {
                field,
                value,
                expected,
            })
        };
        if !(self.lat_deg.is_finite() && self.lat_deg.abs() <= 90.0) {
            return bad("lat_deg", self.lat_deg, "a finite latitude in [-90, 90]");
        }
        if !(self.lon_deg.is_finite() && self.lon_deg.abs() <= 180.0) {
            return bad("lon_deg", self.lon_deg, "a finite longitude in [-180, 180]");
        }
        if !(self.alt_m.is_finite() && (MIN_ALTITUDE_M..=MAX_ALTITUDE_M).contains(&self.alt_m)) {
            return bad(
                "alt_m",
                self.alt_m,
                "a finite altitude in [-1000, 100000] m",
            );
        }
        Ok(self)
    }
}

/// cos(latitude), clamped as ArduPilot's `longitude_scale` does.
fn longitude_scale(lat_deg: f64) -> f64 {
    lat_deg.to_radians().cos().max(MIN_LONGITUDE_SCALE)
}

/// Longitude difference wrapped to (−180, 180] so the antimeridian is no edge.
fn lon_diff_deg(to_deg: f64, from_deg: f64) -> f64 {
    let d = (to_deg - from_deg).rem_euclid(360.0);
    if d > 180.0 {
        d - 360.0
    } else {
        d
    }
}

/// The mission frame: a local ENU plane whose origin is a geodetic point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionFrame {
    pub origin: GeoPoint,
}

impl MissionFrame {
    /// A mission frame centred on `origin` (normally the UGV's EKF origin).
    pub fn new(origin: GeoPoint) -> Result<MissionFrame, FrameError> {
        Ok(MissionFrame {
            origin: origin.validated()?,
        })
    }

    /// The mission ENU position of a geodetic point.
    pub fn geo_to_enu(&self, point: &GeoPoint) -> Enu {
        let o = &self.origin;
        let north_m = (point.lat_deg - o.lat_deg) * METRES_PER_DEGREE;
        let mid_lat_deg = 0.5 * (point.lat_deg + o.lat_deg);
        let east_m = lon_diff_deg(point.lon_deg, o.lon_deg)
            * METRES_PER_DEGREE
            * longitude_scale(mid_lat_deg);
        Enu::new(east_m, north_m, point.alt_m - o.alt_m)
    }

    /// The geodetic point at a mission ENU position (inverse of `geo_to_enu`).
    pub fn enu_to_geo(&self, position: Enu) -> GeoPoint {
        let o = &self.origin;
        let dlat_deg = position.north() / METRES_PER_DEGREE;
        let lat_deg = o.lat_deg + dlat_deg;
        let dlon_deg =
            position.east() / (METRES_PER_DEGREE * longitude_scale(o.lat_deg + 0.5 * dlat_deg));
        let mut lon_deg = o.lon_deg + dlon_deg;
        if lon_deg > 180.0 {
            lon_deg -= 360.0;
        } else if lon_deg <= -180.0 {
            lon_deg += 360.0;
        }
        GeoPoint {
            lat_deg,
            lon_deg,
            alt_m: o.alt_m + position.up(),
        }
    }

    /// A vehicle's local NED position (relative to its own EKF origin) in the
    /// mission frame.
    pub fn local_to_mission(&self, vehicle_origin: &GeoPoint, local: Ned) -> Enu {
        self.geo_to_enu(vehicle_origin) + local.to_enu()
    }

    /// A mission ENU position in a vehicle's local NED frame (for position
    /// targets or for checking a vehicle against the mission).
    pub fn mission_to_local(&self, vehicle_origin: &GeoPoint, position: Enu) -> Ned {
        (position - self.geo_to_enu(vehicle_origin)).to_ned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORIGIN: GeoPoint = GeoPoint {
        lat_deg: -22.9,
        lon_deg: -43.2,
        alt_m: 10.0,
    };

    fn close(a: Enu, b: Enu, tol_m: f64) -> bool {
        (a.0 - b.0).norm() < tol_m
    }

    #[test]
    fn origin_maps_to_zero() {
        let f = MissionFrame::new(ORIGIN).expect("valid origin");
        assert!(close(f.geo_to_enu(&ORIGIN), Enu::default(), 1e-9));
    }

    #[test]
    fn geo_enu_round_trip_over_a_few_km() {
        let f = MissionFrame::new(ORIGIN).expect("valid origin");
        for &(e, n, u) in &[
            (0.0, 0.0, 0.0),
            (1500.0, -2300.0, 40.0),
            (-4000.0, 3000.0, -5.0),
            (0.3, 0.2, 1.5),
        ] {
            let p = Enu::new(e, n, u);
            let back = f.geo_to_enu(&f.enu_to_geo(p));
            assert!(close(back, p, 1e-6), "{p:?} came back as {back:?}");
        }
    }

    #[test]
    fn a_millidegree_of_latitude_has_ardupilot_length() {
        let f = MissionFrame::new(ORIGIN).expect("valid origin");
        let p = f.geo_to_enu(&GeoPoint {
            lat_deg: ORIGIN.lat_deg + 1e-3,
            ..ORIGIN
        });
        assert!((p.north() - 111.318_845).abs() < 1e-5);
        assert!(p.east().abs() < 1e-9);
    }

    #[test]
    fn two_origins_eleven_metres_apart_place_a_point_once() {
        // GIVEN the UGV origin and a UAV origin 11 m east of it (the UAV was
        // powered up 11 m away), WHEN both report the same physical point in
        // their own local NED, THEN the mission frame puts it in one place.
        let mission = MissionFrame::new(ORIGIN).expect("valid origin");
        let uav_origin = mission.enu_to_geo(Enu::new(11.0, 0.0, 0.0));
        let point = Enu::new(5.0, 3.0, 2.0);
        let ugv_local = Ned::new(3.0, 5.0, -2.0);
        let uav_local = Ned::new(3.0, -6.0, -2.0);
        let from_ugv = mission.local_to_mission(&ORIGIN, ugv_local);
        let from_uav = mission.local_to_mission(&uav_origin, uav_local);
        assert!(close(from_ugv, point, 1e-6));
        assert!(close(from_uav, point, 1e-6), "uav put it at {from_uav:?}");
        let back = mission.mission_to_local(&uav_origin, point);
        assert!((back.0 - uav_local.0).norm() < 1e-6);
    }

    #[test]
    fn antimeridian_is_not_an_edge() {
        let o = GeoPoint {
            lat_deg: 0.0,
            lon_deg: 179.9999,
            alt_m: 0.0,
        };
        let f = MissionFrame::new(o).expect("valid origin");
        let p = f.geo_to_enu(&GeoPoint {
            lon_deg: -179.9999,
            ..o
        });
        assert!((p.east() - 0.0002 * METRES_PER_DEGREE).abs() < 1e-3);
        let g = f.enu_to_geo(Enu::new(30.0, 0.0, 0.0));
        assert!(g.lon_deg < -179.999 && g.lon_deg > -180.0);
    }

    #[test]
    fn invalid_origins_are_refused_with_the_field() {
        let bad = GeoPoint {
            lat_deg: 91.0,
            ..ORIGIN
        };
        let err = MissionFrame::new(bad).expect_err("latitude 91 must be refused");
        assert!(err.to_string().contains("lat_deg = 91"));
        assert!(MissionFrame::new(GeoPoint {
            alt_m: f64::NAN,
            ..ORIGIN
        })
        .is_err());
    }
}
