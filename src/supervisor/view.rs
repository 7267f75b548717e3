//! What the supervisor knows of one vehicle: the latest of each decoded
//! message, stamped with the run time it arrived (vehicle seconds), and the
//! link's counters.
//!
//! In: decoded messages from the vehicle's own system id. Out: the queries
//! the start-up, the failsafes and the observation need (mode, armed,
//! position in the mission frame, freshness, the newest words it said, the
//! parameters read from it).
//!
//! Plausibility: a LOCAL_POSITION_NED further from the previous one than
//! the vehicle could have moved (its speed limit with a margin, plus a
//! fixed allowance for noise and EKF resets of a few decimetres), or a
//! GPS_GLOBAL_ORIGIN that moves after it was set, marks the vehicle's
//! position as implausible: the failsafe treats that as lost telemetry.

use crate::core::control::LandedState;
use crate::core::frames::{yaw_rate_ned_to_enu, Enu, YawEnu};
use crate::link::codec::{
    Attitude, EkfStatus, GlobalPosition, Heartbeat, LocalPosition, ParamNumber, StatusText,
    SysStatus, VehicleMode,
};
use crate::link::frame::{GeoPoint, MissionFrame};
use std::collections::VecDeque;

/// A value and the run time it arrived (vehicle seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct At<T> {
    pub value: T,
    pub at_s: f64,
}

/// STATUSTEXTs kept per vehicle.
pub const STATUS_TEXT_CAPACITY: usize = 32;
/// Position jumps up to this (m) beyond what the speed allows are noise or
/// an EKF reset, not a teleport.
pub const POSITION_JUMP_ALLOWANCE_M: f64 = 2.0;
/// The speed allowance over the vehicle's own limit for the jump check.
pub const POSITION_JUMP_SPEED_FACTOR: f64 = 2.0;
/// An origin that moves by more than this (m) after it was set is a new
/// frame, not the same origin re-sent.
pub const ORIGIN_MOVE_ALLOWANCE_M: f64 = 0.5;

/// Counters of one link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct LinkCounters {
    /// Frames received from any system.
    pub received: u64,
    /// Decoded and applied.
    pub accepted: u64,
    /// Messages the controller does not use.
    pub ignored: u64,
    /// From a system id that is not this vehicle's.
    pub foreign: u64,
    /// Valid-CRC frames that could not be parsed.
    pub undecodable: u64,
    /// Frames refused by signing (unsigned, another key, replayed).
    pub refused_by_signing: u64,
    /// Messages with NaN or absurd values.
    pub rejected_values: u64,
    /// Position reports beyond what the vehicle can do.
    pub implausible: u64,
    /// Frames sent.
    pub sent: u64,
    /// Messages the encoder refused (never sent).
    pub refused_by_encoder: u64,
}

/// One vehicle as the supervisor knows it.
#[derive(Debug, Clone, Default)]
pub struct VehicleView {
    pub heartbeat: Option<At<Heartbeat>>,
    pub local_position: Option<At<LocalPosition>>,
    pub attitude: Option<At<Attitude>>,
    pub global_position: Option<At<GlobalPosition>>,
    /// GPS_GLOBAL_ORIGIN: where the vehicle's local NED frame starts.
    pub ekf_origin: Option<At<GeoPoint>>,
    /// EXTENDED_SYS_STATE's landed state (`None` inside: UNDEFINED).
    pub landed_state: Option<At<Option<LandedState>>>,
    pub sys_status: Option<At<SysStatus>>,
    pub ekf_status: Option<At<EkfStatus>>,
    /// The newest STATUSTEXTs, oldest first.
    pub status_texts: VecDeque<At<StatusText>>,
    /// Set when telemetry jumped further than the vehicle could move.
    pub implausible: Option<At<String>>,
    /// Per message, the newest one refused for its values, and why (shown
    /// while the start-up waits for what it would have given).
    /// By MAVLink message id.
    pub rejected: std::collections::BTreeMap<u32, At<String>>,
    /// The parameters the supervisor reads (PARAM_VALUE), by name: only
    /// those it asks for are kept.
    pub params: std::collections::BTreeMap<String, At<ParamNumber>>,
    /// HOME_POSITION: where the vehicle's RTL goes.
    pub home: Option<At<GeoPoint>>,
    pub counters: LinkCounters,
}

impl VehicleView {
    pub fn mode(&self) -> Option<VehicleMode> {
        self.heartbeat.map(|h| h.value.mode)
    }

    pub fn armed(&self) -> Option<bool> {
        self.heartbeat.map(|h| h.value.armed)
    }

    pub fn yaw_enu(&self) -> Option<YawEnu> {
        self.attitude.map(|a| a.value.yaw_ned.to_enu())
    }

    /// Yaw rate, ENU (counter-clockwise), rad/s.
    pub fn yaw_rate_enu_radps(&self) -> Option<f64> {
        self.attitude
            .map(|a| yaw_rate_ned_to_enu(a.value.yaw_rate_ned_radps))
    }

    /// The vehicle's position in the mission frame.
    pub fn position_in(&self, frame: &MissionFrame) -> Option<Enu> {
        let origin = self.ekf_origin?.value;
        let local = self.local_position?.value;
        Some(frame.local_to_mission(&origin, local.position_ned))
    }

    /// The vehicle's velocity in the mission frame (m/s).
    pub fn velocity_enu(&self) -> Option<Enu> {
        self.local_position.map(|p| p.value.velocity_ned.to_enu())
    }

    /// Age of the newest position report at `now_s` (∞ without one).
    pub fn position_age_s(&self, now_s: f64) -> f64 {
        self.local_position
            .map_or(f64::INFINITY, |p| (now_s - p.at_s).max(0.0))
    }

    /// The value of the first of `names` the vehicle has answered for (a
    /// parameter renamed between firmware versions), with the name.
    pub fn param<'a>(&self, names: &[&'a str]) -> Option<(&'a str, ParamNumber)> {
        names
            .iter()
            .find_map(|n| self.params.get(*n).map(|p| (*n, p.value)))
    }

    pub fn landed(&self) -> Option<LandedState> {
        self.landed_state.and_then(|l| l.value)
    }

    /// The newest STATUSTEXT received at or after `since_s`.
    pub fn said_since(&self, since_s: f64) -> Option<&StatusText> {
        self.status_texts
            .iter()
            .rev()
            .find(|t| t.at_s >= since_s)
            .map(|t| &t.value)
    }

    /// The newest STATUSTEXT about arming ("PreArm: …", "Arm: …").
    pub fn arming_words(&self) -> Option<&StatusText> {
        self.status_texts
            .iter()
            .rev()
            .find(|t| {
                let s = t.value.text.as_str();
                s.starts_with("PreArm") || s.starts_with("Arm")
            })
            .map(|t| &t.value)
    }

    /// Applies a position report, checking it against the previous one.
    /// `max_speed_mps` is the fastest the vehicle can move. `latch`: in
    /// flight a jump is refused and remembered for good; before it (an EKF
    /// settling on its first fixes) the jump is taken as the new position
    /// and remembered with its time, so the start-up can wait for steady
    /// reports.
    pub fn apply_local_position(
        &mut self,
        p: LocalPosition,
        now_s: f64,
        max_speed_mps: f64,
        latch: bool,
    ) {
        if let Some(prev) = self.local_position {
            let dt_s = f64::from(p.time_boot_ms.wrapping_sub(prev.value.time_boot_ms)) / 1000.0;
            // A wrapped or reordered stamp gives a huge dt: judged by arrival then.
            let dt_s = if dt_s > 0.0 && dt_s < 60.0 {
                dt_s
            } else {
                (now_s - prev.at_s).max(0.0)
            };
            let jump_m = (p.position_ned.0 - prev.value.position_ned.0).norm();
            let allowed_m =
                POSITION_JUMP_ALLOWANCE_M + POSITION_JUMP_SPEED_FACTOR * max_speed_mps * dt_s;
            if jump_m > allowed_m {
                self.counters.implausible += 1;
                let why = At {
                    value: format!(
                        "its position jumped {jump_m:.1} m in {dt_s:.2} s, more than {allowed_m:.1} m"
                    ),
                    at_s: now_s,
                };
                if latch {
                    self.implausible.get_or_insert(why);
                    return;
                }
                self.implausible = Some(why);
            }
        }
        self.local_position = Some(At {
            value: p,
            at_s: now_s,
        });
    }

    /// Applies an EKF origin; a moved origin is implausible (the mission
    /// frame would silently shift).
    pub fn apply_origin(&mut self, o: GeoPoint, now_s: f64) {
        if let Some(prev) = self.ekf_origin {
            let frame = MissionFrame::new(prev.value).ok();
            let moved_m = frame.map_or(0.0, |f| f.geo_to_enu(&o).0.norm());
            if moved_m > ORIGIN_MOVE_ALLOWANCE_M {
                self.counters.implausible += 1;
                if self.implausible.is_none() {
                    self.implausible = Some(At {
                        value: format!("its EKF origin moved {moved_m:.1} m"),
                        at_s: now_s,
                    });
                }
                return;
            }
        }
        self.ekf_origin = Some(At {
            value: o,
            at_s: now_s,
        });
    }

    pub fn push_status_text(&mut self, s: StatusText, now_s: f64) {
        if self.status_texts.len() >= STATUS_TEXT_CAPACITY {
            self.status_texts.pop_front();
        }
        self.status_texts.push_back(At {
            value: s,
            at_s: now_s,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::frames::Ned;

    fn pos(t_ms: u32, north: f64) -> LocalPosition {
        LocalPosition {
            time_boot_ms: t_ms,
            position_ned: Ned::new(north, 0.0, 0.0),
            velocity_ned: Ned::new(0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn a_teleport_is_refused_and_remembered() {
        let mut v = VehicleView::default();
        v.apply_local_position(pos(1000, 0.0), 1.0, 1.0, true);
        // 0.1 s later, 0.3 m on: fine for a 1 m/s vehicle (noise allowance).
        v.apply_local_position(pos(1100, 0.3), 1.1, 1.0, true);
        assert!(v.implausible.is_none());
        // 0.1 s later, 1000 m on: refused, and the view says why.
        v.apply_local_position(pos(1200, 1000.3), 1.2, 1.0, true);
        assert_eq!(v.local_position.map(|p| p.value.time_boot_ms), Some(1100));
        let why = v
            .implausible
            .as_ref()
            .map(|w| w.value.clone())
            .unwrap_or_default();
        assert!(why.contains("jumped 1000.0 m"), "{why}");
        assert_eq!(v.counters.implausible, 1);
    }

    #[test]
    fn before_the_flight_a_jump_rebases_and_is_dated() {
        let mut v = VehicleView::default();
        v.apply_local_position(pos(1000, 0.0), 1.0, 1.0, false);
        v.apply_local_position(pos(1100, 50.0), 1.1, 1.0, false);
        assert_eq!(v.local_position.map(|p| p.value.time_boot_ms), Some(1100));
        assert_eq!(v.implausible.as_ref().map(|w| w.at_s), Some(1.1));
        // Steady from there: no new jump, the date stays.
        v.apply_local_position(pos(1200, 50.1), 1.2, 1.0, false);
        assert_eq!(v.implausible.as_ref().map(|w| w.at_s), Some(1.1));
    }

    #[test]
    fn a_moved_origin_is_refused() {
        let mut v = VehicleView::default();
        let o = GeoPoint {
            lat_deg: -20.0,
            lon_deg: -40.0,
            alt_m: 0.0,
        };
        v.apply_origin(o, 0.0);
        v.apply_origin(o, 1.0);
        assert!(v.implausible.is_none());
        let moved = GeoPoint {
            lat_deg: -20.001,
            ..o
        };
        v.apply_origin(moved, 2.0);
        assert!(v.implausible.is_some());
        assert_eq!(v.ekf_origin.map(|o| o.value.lat_deg), Some(-20.0));
    }
}
