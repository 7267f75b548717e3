//! How a run ends, and why: typed, so that control decisions and tests match
//! on variants and never on the words of a message.
//!
//! In: nothing (plain data). Out: [`Outcome`] with its [`StopReason`] or
//! [`FailReason`], each with `Display` for people and a stable serialised
//! form (`{"outcome": "failed", "reason": {"kind": "telemetry_lost", ...}}`)
//! for the run summary and the batch CSV. Pure.

use serde::Serialize;
use std::fmt;

/// One of the two vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Vehicle {
    Ugv,
    Uav,
}

impl Vehicle {
    pub const BOTH: [Vehicle; 2] = [Vehicle::Ugv, Vehicle::Uav];

    pub fn name(self) -> &'static str {
        match self {
            Vehicle::Ugv => "ugv",
            Vehicle::Uav => "uav",
        }
    }

    /// The mission key that configures the vehicle's link.
    pub fn connection_key(self) -> &'static str {
        match self {
            Vehicle::Ugv => "ugv.connection / ugv.system_id",
            Vehicle::Uav => "uav.connection / uav.system_id",
        }
    }
}

impl fmt::Display for Vehicle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One value per vehicle, indexed by [`Vehicle`]: what the supervisor
/// keeps of each (its view, its command queue) without parallel arrays.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PerVehicle<T> {
    pub ugv: T,
    pub uav: T,
}

impl<T> PerVehicle<T> {
    pub fn new(ugv: T, uav: T) -> PerVehicle<T> {
        PerVehicle { ugv, uav }
    }

    /// One value per vehicle from `f`.
    pub fn from_fn(mut f: impl FnMut(Vehicle) -> T) -> PerVehicle<T> {
        PerVehicle {
            ugv: f(Vehicle::Ugv),
            uav: f(Vehicle::Uav),
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = (Vehicle, &T)> {
        [(Vehicle::Ugv, &self.ugv), (Vehicle::Uav, &self.uav)].into_iter()
    }

    pub fn iter_mut(&mut self) -> impl Iterator<Item = (Vehicle, &mut T)> {
        [(Vehicle::Ugv, &mut self.ugv), (Vehicle::Uav, &mut self.uav)].into_iter()
    }
}

impl<T> std::ops::Index<Vehicle> for PerVehicle<T> {
    type Output = T;
    fn index(&self, v: Vehicle) -> &T {
        match v {
            Vehicle::Ugv => &self.ugv,
            Vehicle::Uav => &self.uav,
        }
    }
}

impl<T> std::ops::IndexMut<Vehicle> for PerVehicle<T> {
    fn index_mut(&mut self, v: Vehicle) -> &mut T {
        match v {
            Vehicle::Ugv => &mut self.ugv,
            Vehicle::Uav => &mut self.uav,
        }
    }
}

/// What asked the run to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Signal {
    /// Ctrl-C (SIGINT).
    Interrupt,
    /// SIGTERM (a service manager, `kill`).
    Terminate,
    /// SIGHUP (the terminal went away).
    Hangup,
}

impl fmt::Display for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Signal::Interrupt => "Ctrl-C",
            Signal::Terminate => "SIGTERM",
            Signal::Hangup => "SIGHUP",
        })
    }
}

/// How a mission ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "outcome", content = "reason")]
pub enum Outcome {
    Completed,
    /// Stopped safely short of the goal.
    Stopped(StopReason),
    Failed(FailReason),
}

impl Outcome {
    pub fn is_completed(&self) -> bool {
        matches!(self, Outcome::Completed)
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Outcome::Completed => f.write_str("completed"),
            Outcome::Stopped(r) => write!(f, "stopped: {r}"),
            Outcome::Failed(r) => write!(f, "failed: {r}"),
        }
    }
}

/// Why a mission stopped safely short of its goal.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum StopReason {
    /// The operator asked (a signal).
    Interrupted { signal: Signal },
    /// Obstacle avoidance found no safe way on.
    NoSafeWay {
        cause: crate::avoid::planner::StopCause,
    },
    /// A limit of the run was reached (identification: the UAV went too far).
    Limit { why: String },
    /// A moving obstacle kept the way closed longer than
    /// `avoidance.max_wait_s`.
    Blocked {
        obstacle: Option<u32>,
        waited_s: f64,
    },
    /// The operator ended the mission from a ground station (`what`: the
    /// command or the mode switch, and who sent it).
    Operator { what: String },
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopReason::Interrupted { signal } => {
                write!(f, "interrupted by the operator ({signal})")
            }
            StopReason::NoSafeWay { cause } => {
                write!(f, "no safe way past an obstacle: {cause}")
            }
            StopReason::Limit { why } => write!(f, "stopped at a limit: {why}"),
            StopReason::Operator { what } => write!(f, "ended by the operator: {what}"),
            StopReason::Blocked { obstacle, waited_s } => {
                let which = obstacle.map_or("a moving obstacle".to_string(), |id| {
                    format!("moving obstacle {id}")
                });
                write!(
                    f,
                    "waited {waited_s:.1} s for {which} to clear the way (avoidance.max_wait_s): \
                     holding; raise max_wait_s or clear the path"
                )
            }
        }
    }
}

/// Why a mission failed.
/// A mission command whose refusal ends the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandKind {
    Arm,
    #[serde(rename = "takeoff")]
    TakeOff,
    Disarm,
}

impl fmt::Display for CommandKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CommandKind::Arm => "arm",
            CommandKind::TakeOff => "takeoff",
            CommandKind::Disarm => "disarm",
        })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum FailReason {
    /// A take-off did not finish in time.
    TakeoffTimeout {
        timeout_s: f64,
        armed: bool,
        landed: String,
    },
    /// A landing did not finish in time.
    LandingTimeout { timeout_s: f64, stage: String },
    /// The mission ran out of its allowed mission time.
    MaxDuration { limit_s: f64 },
    /// Telemetry stayed stale past `failsafe.hold_then_land_s`.
    TelemetryLost {
        vehicles: Vec<Vehicle>,
        lost_for_s: f64,
        timeout_s: f64,
    },
    /// The perception source stayed silent past `failsafe.hold_then_land_s`.
    PerceptionLost { lost_for_s: f64, timeout_s: f64 },
    /// Telemetry no vehicle could produce (a jump further than it can move).
    TelemetryImplausible { vehicle: Vehicle, what: String },
    /// Someone else switched a vehicle out of GUIDED (`by`: the ground
    /// station whose frame to it came just before, when one did).
    LeftGuided {
        vehicle: Vehicle,
        mode: String,
        by: Option<String>,
    },
    /// A ground station sent a vehicle a setpoint, an arm or disarm, or
    /// stick input while tandem flew it.
    TakenByGroundStation { vehicle: Vehicle, by: String },
    /// The UAV's battery fell to `failsafe.uav_battery_land_pct`: it landed
    /// where it was.
    UavBattery { remaining_pct: f64, land_pct: f64 },
    /// A vehicle disarmed while it should be armed.
    Disarmed { vehicle: Vehicle },
    /// A command the mission needs was refused or not answered.
    Command {
        vehicle: Vehicle,
        command: CommandKind,
        error: String,
    },
    /// The UAV touched down off the platform and the mission cannot go on.
    MissedPlatform { offset_m: f64 },
    /// A figure of the run is not a finite number.
    NonFinite { figure: String },
}

impl fmt::Display for FailReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FailReason::TakeoffTimeout {
                timeout_s,
                armed,
                landed,
            } => write!(
                f,
                "take-off did not complete within {timeout_s} s (UAV armed: {armed}, landed state: {landed})"
            ),
            FailReason::LandingTimeout { timeout_s, stage } => {
                write!(f, "landing did not complete within {timeout_s} s (stage {stage})")
            }
            FailReason::MaxDuration { limit_s } => write!(
                f,
                "mission did not finish within failsafe.max_mission_s = {limit_s} s"
            ),
            FailReason::TelemetryLost {
                vehicles,
                lost_for_s,
                timeout_s,
            } => write!(
                f,
                "telemetry from {} lost for {lost_for_s:.1} s (failsafe.telemetry_timeout_s = {timeout_s} s): UGV stopped, UAV landed",
                join(vehicles)
            ),
            FailReason::PerceptionLost {
                lost_for_s,
                timeout_s,
            } => write!(
                f,
                "the perception source was silent for {lost_for_s:.1} s (failsafe.perception_timeout_s = {timeout_s} s): obstacles could not be seen; UGV stopped, UAV landed"
            ),
            FailReason::TelemetryImplausible { vehicle, what } => write!(
                f,
                "{vehicle} telemetry is not plausible ({what}): treated as lost, UGV stopped, UAV landed"
            ),
            FailReason::LeftGuided {
                vehicle,
                mode,
                by: None,
            } => write!(
                f,
                "{vehicle} left GUIDED (now {mode}): someone else took control; mission ended"
            ),
            FailReason::LeftGuided {
                vehicle,
                mode,
                by: Some(by),
            } => write!(
                f,
                "{vehicle} left GUIDED (now {mode}): {by} took control; mission ended"
            ),
            FailReason::TakenByGroundStation { vehicle, by } => write!(
                f,
                "{by} flew the {vehicle} while tandem did: mission ended safely"
            ),
            FailReason::UavBattery {
                remaining_pct,
                land_pct,
            } => write!(
                f,
                "UAV battery at {remaining_pct:.0} % (failsafe.uav_battery_land_pct = {land_pct:.0} %): landed where it was"
            ),
            FailReason::Disarmed { vehicle } => {
                write!(f, "{vehicle} disarmed unexpectedly; mission ended")
            }
            FailReason::Command {
                vehicle,
                command,
                error,
            } => write!(f, "{vehicle} {command}: {error}"),
            FailReason::MissedPlatform { offset_m } => write!(
                f,
                "the UAV touched down {offset_m:.2} m from the platform centre, off the platform"
            ),
            FailReason::NonFinite { figure } => {
                write!(f, "the run's {figure} is not a finite number")
            }
        }
    }
}

/// "ugv, uav".
pub fn join(vehicles: &[Vehicle]) -> String {
    vehicles
        .iter()
        .map(|v| v.name())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_serialise_with_a_stable_kind() {
        let o = Outcome::Failed(FailReason::TelemetryLost {
            vehicles: vec![Vehicle::Uav],
            lost_for_s: 5.2,
            timeout_s: 0.5,
        });
        let json = serde_json::to_value(&o).expect("serialises");
        assert_eq!(json["outcome"], "failed");
        assert_eq!(json["reason"]["kind"], "telemetry_lost");
        assert_eq!(json["reason"]["vehicles"][0], "uav");
        assert!(o.to_string().contains("telemetry from uav lost for 5.2 s"));
        let c = serde_json::to_value(Outcome::Completed).expect("serialises");
        assert_eq!(c["outcome"], "completed");
    }
}
