//! The failsafe verdicts of a flight, pure: given what is known of the
//! vehicles and the perception source, is control lost (a vehicle left
//! GUIDED or disarmed under us), or is telemetry too old or implausible to
//! fly on? The flight stage acts on them: it stops the UGV and holds the
//! UAV, and ends the mission when the trouble lasts.
//!
//! In: the vehicles' views, the mission's failsafe settings, run time. Out:
//! a [`FailReason`] or a [`Staleness`].

use super::view::VehicleView;
use crate::core::control::LandedState;
use crate::executor::outcome::{FailReason, PerVehicle, Vehicle};
use crate::link::codec::{CopterMode, RoverMode, VehicleMode};
use crate::mission::FailsafeConfig;

/// What is too old or implausible to fly on.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Staleness {
    /// Vehicles whose position is stale or implausible.
    pub vehicles: Vec<Vehicle>,
    /// The perception source is silent (and the mission needs it).
    pub perception: bool,
}

impl Staleness {
    /// Why the mission ends when the staleness lasted `lost_for_s`: an
    /// implausible report first, then the perception source, then lost
    /// telemetry.
    pub fn reason(
        &self,
        views: &PerVehicle<&VehicleView>,
        lost_for_s: f64,
        failsafe: &FailsafeConfig,
    ) -> FailReason {
        let implausible = self.vehicles.iter().find_map(|v| {
            views[*v]
                .implausible
                .as_ref()
                .map(|w| (*v, w.value.clone()))
        });
        match implausible {
            Some((vehicle, what)) => FailReason::TelemetryImplausible { vehicle, what },
            None if self.vehicles.is_empty() => FailReason::PerceptionLost {
                lost_for_s,
                timeout_s: failsafe.perception_timeout_s,
            },
            None => FailReason::TelemetryLost {
                vehicles: self.vehicles.clone(),
                lost_for_s,
                timeout_s: failsafe.telemetry_timeout_s,
            },
        }
    }
}

/// The vehicles among `used` whose position is older than the telemetry
/// timeout or implausible, and whether the perception source is silent;
/// `None` when all is fresh.
pub(super) fn staleness(
    views: &PerVehicle<&VehicleView>,
    used: &[Vehicle],
    perception_silent: bool,
    failsafe: &FailsafeConfig,
    now_s: f64,
) -> Option<Staleness> {
    let vehicles: Vec<Vehicle> = used
        .iter()
        .copied()
        .filter(|v| {
            let view = views[*v];
            view.implausible.is_some() || view.position_age_s(now_s) > failsafe.telemetry_timeout_s
        })
        .collect();
    (!vehicles.is_empty() || perception_silent).then_some(Staleness {
        vehicles,
        perception: perception_silent,
    })
}

pub(super) fn uav_in_guided(v: &VehicleView) -> bool {
    v.mode() == Some(VehicleMode::Copter(CopterMode::Guided))
}

/// What the operator may do to a vehicle without ending the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum OperatorMode {
    /// The UGV in HOLD: the formation pauses.
    UgvHold,
    /// The flying UAV in RTL: its own return to its home (the UGV's place).
    UavRtl,
}

/// The operator's own controls in the vehicles' modes: the UGV armed in
/// HOLD, the UAV flying in RTL (each pauses or recalls rather than ending).
pub(super) fn operator_modes(ugv: &VehicleView, uav: &VehicleView) -> (bool, bool) {
    let ugv_hold =
        ugv.mode() == Some(VehicleMode::Rover(RoverMode::Hold)) && ugv.armed() == Some(true);
    let uav_rtl = uav.mode() == Some(VehicleMode::Copter(CopterMode::Rtl))
        && uav.armed() == Some(true)
        && matches!(
            uav.landed(),
            Some(LandedState::InAir | LandedState::Landing)
        );
    (ugv_hold, uav_rtl)
}

/// A vehicle out of GUIDED, or disarmed while it should be armed, apart
/// from the operator's modes in `allowed`. A UGV the run does not use is
/// passed as a default view (nothing known).
pub(super) fn control_lost(
    ugv: &VehicleView,
    uav: &VehicleView,
    allowed: &[OperatorMode],
) -> Option<FailReason> {
    if let Some(mode) = ugv.mode() {
        let hold_allowed =
            allowed.contains(&OperatorMode::UgvHold) && mode == VehicleMode::Rover(RoverMode::Hold);
        if mode != VehicleMode::Rover(RoverMode::Guided) && !hold_allowed {
            return Some(FailReason::LeftGuided {
                vehicle: Vehicle::Ugv,
                mode: mode.to_string(),
                by: None,
            });
        }
    }
    if ugv.armed() == Some(false) {
        return Some(FailReason::Disarmed {
            vehicle: Vehicle::Ugv,
        });
    }
    if let Some(mode) = uav.mode() {
        let rtl_allowed =
            allowed.contains(&OperatorMode::UavRtl) && mode == VehicleMode::Copter(CopterMode::Rtl);
        if mode != VehicleMode::Copter(CopterMode::Guided) && !rtl_allowed {
            return Some(FailReason::LeftGuided {
                vehicle: Vehicle::Uav,
                mode: mode.to_string(),
                by: None,
            });
        }
    }
    let flying = uav.landed() == Some(LandedState::InAir);
    if flying && uav.armed() == Some(false) {
        return Some(FailReason::Disarmed {
            vehicle: Vehicle::Uav,
        });
    }
    None
}
