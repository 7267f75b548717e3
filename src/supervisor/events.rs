//! What happened during a run, typed: the supervisor's failsafes, the
//! start-up's progress, the vehicles' own words. `Display` is for people (the
//! terminal, the summary's human form); the serialised form (`{"t_s": 12.3,
//! "kind": "telemetry_stale", ...}`) is what the summary and tools read.

use crate::executor::identify::IdentifyStage;
use crate::executor::outcome::{join, Signal, Vehicle};
use crate::link::codec::{AckResult, ParamNumber, Severity};
use crate::mission::PhaseTag;
use serde::Serialize;
use std::fmt;

/// An event at run time `t_s` (vehicle seconds; mission time once flying).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    pub t_s: f64,
    #[serde(flatten)]
    pub kind: EventKind,
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "t={:.1}s: {}", self.t_s, self.kind)
    }
}

/// What the safe end did with a vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeAction {
    /// UGV in HOLD.
    Hold,
    /// UAV in LAND.
    Land,
    /// UAV in LOITER.
    Loiter,
}

impl fmt::Display for SafeAction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SafeAction::Hold => "HOLD",
            SafeAction::Land => "LAND",
            SafeAction::Loiter => "LOITER",
        })
    }
}

/// The kinds of event.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum EventKind {
    /// A STATUSTEXT from a vehicle (control characters removed).
    VehicleSaid {
        vehicle: Vehicle,
        severity: Severity,
        text: String,
    },
    /// The start-up waits for these (each a short phrase).
    StartupWaiting { missing: Vec<String> },
    /// A stream the mission does not need was refused.
    StreamRefused {
        vehicle: Vehicle,
        message: String,
        needed: bool,
        error: String,
    },
    /// An arm attempt refused for a reason that clears by itself.
    ArmNotYet { vehicle: Vehicle, error: String },
    /// Both vehicles ready: the mission starts (mission time 0), after
    /// `after_s` of start-up.
    Ready { after_s: f64 },
    /// Telemetry went stale: UGV stopped, UAV holding.
    TelemetryStale { vehicles: Vec<Vehicle> },
    /// The perception source went silent (avoidance on): UGV stopped, UAV holding.
    PerceptionStale,
    /// Telemetry came back within `failsafe.hold_then_land_s`.
    TelemetryBack { after_s: f64 },
    /// A vehicle's telemetry could not be true.
    TelemetryImplausible { vehicle: Vehicle, what: String },
    /// A command failed but the telemetry shows its effect (a lost ack).
    DoneDespiteError {
        vehicle: Vehicle,
        command: crate::executor::outcome::CommandKind,
        error: String,
    },
    /// A setpoint the encoder refused (nothing was sent).
    SetpointRefused { vehicle: Vehicle, error: String },
    /// Signing refused a frame on a link, the first time (the summary's
    /// `link.signing` counts them all).
    FramesRefused {
        link: crate::supervisor::LinkId,
        refusal: crate::link::signing::Refusal,
    },
    /// The mission moved to a new phase (`index` counts from 0).
    Phase { index: usize, phase: PhaseTag },
    /// `tandem identify` moved to a new stage.
    IdentifyStage { stage: IdentifyStage },
    /// The operator asked to stop.
    Interrupted { signal: Signal },
    /// A signal came while the safe end was running: ignored.
    SignalDuringSafeEnd { signal: Signal },
    /// A log file of the run could not be written to the end (the flight
    /// went on; the file stops at the error).
    LogIncomplete { file: String, error: String },
    /// The offset between the UAV's and the UGV's position sources, as
    /// measured before the flight (UAV source minus UGV source, m).
    OffsetEstimated {
        east_m: f64,
        north_m: f64,
        up_m: f64,
        sigma_h_m: f64,
        measurements: u64,
    },
    /// The landing target came into sight or was lost (during a landing).
    LandingTarget { seen: bool, sigma_h_m: f64 },
    /// The safe end put a vehicle in a safe mode (or could not).
    SafeState {
        vehicle: Vehicle,
        action: SafeAction,
        done: bool,
        error: Option<String>,
    },
    /// A ground station's command to tandem, and how it was answered.
    OperatorCommand {
        command: String,
        from_system: u8,
        result: AckResult,
        why: Option<String>,
    },
    /// The formation paused: the UGV stopped, the UAV holding its place.
    Paused { by: String },
    /// The formation moves on after a pause of `after_s`.
    Resumed { after_s: f64, by: String },
    /// The UAV recalled to the UGV.
    Recalled { by: String },
    /// The UAV touched down on the platform (the controller's view).
    Landed { offset_m: f64, ugv_speed_mps: f64 },
    /// The UAV's battery reached a failsafe level.
    BatteryLow {
        remaining_pct: f64,
        action: BatteryAction,
    },
    /// The UAV's home could not be moved to the UGV: its own RTL goes to
    /// where it last was.
    HomeNotMoved { error: String },
    /// A ground station speaks as tandem's own system id.
    GcsSharesOurId { system_id: u8 },
    /// The UAV's home, read back (HOME_POSITION) while it flew, at most
    /// `max_offset_m` from the platform (the UGV's report), over the flight.
    HomeFollowed { readbacks: u64, max_offset_m: f64 },
    /// A vehicle's parameter (read at start-up) lets tandem die unnoticed
    /// by the vehicle's own GCS failsafe; `advice` says what to set.
    ParameterAdvice {
        vehicle: Vehicle,
        parameter: String,
        value: ParamNumber,
        advice: String,
    },
    /// Parameters a vehicle did not answer for within `waited_s` of the
    /// first request (or before the flight began); `check` says what they
    /// should be.
    ParametersUnread {
        vehicle: Vehicle,
        parameters: Vec<String>,
        waited_s: f64,
        check: String,
    },
}

/// What a low battery makes tandem do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BatteryAction {
    /// Recall the UAV to the UGV.
    Return,
    /// Land it where it is.
    Land,
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EventKind::VehicleSaid {
                vehicle,
                severity,
                text,
            } => write!(f, "{vehicle} says ({severity}): {text}"),
            EventKind::StartupWaiting { missing } => {
                write!(f, "waiting for: {}", missing.join("; "))
            }
            EventKind::StreamRefused {
                vehicle,
                message,
                needed,
                error,
            } => {
                if *needed {
                    write!(f, "{vehicle} refused the {message} stream the mission needs: {error}")
                } else {
                    write!(
                        f,
                        "{vehicle} refused the {message} stream ({error}); the mission does without it"
                    )
                }
            }
            EventKind::ArmNotYet { vehicle, error } => {
                write!(f, "{vehicle} cannot arm yet ({error}); trying again")
            }
            EventKind::Ready { after_s } => {
                write!(f, "vehicles ready after {after_s:.1} s of start-up: mission started")
            }
            EventKind::TelemetryStale { vehicles } => write!(
                f,
                "telemetry stale from {}: UGV stopped, UAV holding",
                join(vehicles)
            ),
            EventKind::OffsetEstimated {
                east_m,
                north_m,
                up_m,
                sigma_h_m,
                measurements,
            } => write!(
                f,
                "the UAV's position source is {east_m:+.2} m east, {north_m:+.2} m north, {up_m:+.2} m up of the UGV's (σ {sigma_h_m:.3} m, {measurements} measurements on the platform): taken off its reports"
            ),
            EventKind::LandingTarget { seen: true, sigma_h_m } => {
                write!(f, "landing target in sight (offset σ {sigma_h_m:.3} m)")
            }
            EventKind::LandingTarget { seen: false, sigma_h_m } => {
                write!(f, "landing target lost (offset σ {sigma_h_m:.3} m)")
            }
            EventKind::PerceptionStale => f.write_str(
                "the perception source is silent: UGV stopped, UAV holding (obstacles cannot be seen)",
            ),
            EventKind::TelemetryBack { after_s } => {
                write!(f, "telemetry back after {after_s:.1} s: mission resumed")
            }
            EventKind::TelemetryImplausible { vehicle, what } => {
                write!(f, "{vehicle} telemetry is not plausible: {what}")
            }
            EventKind::DoneDespiteError {
                vehicle,
                command,
                error,
            } => write!(
                f,
                "{vehicle} {command}: {error}; but the {vehicle} shows it done (a lost ack), carrying on"
            ),
            EventKind::SetpointRefused { vehicle, error } => {
                write!(f, "{vehicle} setpoint not sent: {error}")
            }
            EventKind::FramesRefused { link, refusal } => write!(
                f,
                "signing refused a frame on the {} link ({refusal}); more are counted in the summary (link.signing)",
                link.name()
            ),
            EventKind::Phase { index, phase } => write!(f, "phase {}: {phase}", index + 1),
            EventKind::IdentifyStage { stage } => write!(f, "identify: {stage}"),
            EventKind::Interrupted { signal } => {
                write!(f, "interrupted by the operator ({signal})")
            }
            EventKind::LogIncomplete { file, error } => {
                write!(f, "{file} is incomplete: {error}")
            }
            EventKind::SignalDuringSafeEnd { signal } => write!(
                f,
                "{signal} while the vehicles are being made safe: ignored, the safe end goes on"
            ),
            EventKind::SafeState {
                vehicle,
                action,
                done,
                error,
            } => {
                let verb = match action {
                    SafeAction::Hold => "in HOLD",
                    SafeAction::Land => "landing (LAND)",
                    SafeAction::Loiter => "holding (LOITER)",
                };
                match (done, error) {
                    (true, _) => write!(f, "{vehicle} {verb}"),
                    (false, Some(e)) => write!(f, "{vehicle} {action} failed: {e}"),
                    (false, None) => write!(f, "{vehicle} {action} not confirmed in time"),
                }
            }
            EventKind::OperatorCommand {
                command,
                from_system,
                result,
                why,
            } => {
                let result = match result {
                    AckResult::Accepted => "accepted",
                    AckResult::TemporarilyRejected => "not now",
                    AckResult::Denied => "denied",
                    AckResult::Unsupported => "not a command tandem takes",
                };
                write!(f, "{command} from system {from_system}: {result}")?;
                match why {
                    Some(why) => write!(f, " ({why})"),
                    None => Ok(()),
                }
            }
            EventKind::Paused { by } => write!(f, "paused by {by}: UGV stopped, UAV holding"),
            EventKind::Resumed { after_s, by } => {
                write!(f, "continuing after {after_s:.1} s paused ({by})")
            }
            EventKind::Recalled { by } => write!(f, "UAV recalled to the UGV by {by}"),
            EventKind::Landed {
                offset_m,
                ugv_speed_mps,
            } => write!(
                f,
                "UAV landed {offset_m:.3} m from the platform centre, UGV at {ugv_speed_mps:.2} m/s"
            ),
            EventKind::BatteryLow {
                remaining_pct,
                action: BatteryAction::Return,
            } => write!(f, "UAV battery at {remaining_pct:.0} %: recalling it to the UGV"),
            EventKind::BatteryLow {
                remaining_pct,
                action: BatteryAction::Land,
            } => write!(f, "UAV battery at {remaining_pct:.0} %: landing it now"),
            EventKind::HomeFollowed {
                readbacks,
                max_offset_m,
            } => write!(
                f,
                "the UAV's home stayed within {max_offset_m:.2} m of the platform while it flew ({readbacks} readings of HOME_POSITION): its own RTL goes to the UGV"
            ),
            EventKind::GcsSharesOurId { system_id } => write!(
                f,
                "a ground station speaks as system {system_id}, tandem's own id: give it another (QGroundControl: Application Settings > MAVLink > MAVLink System ID), or the vehicles' GCS failsafe cannot tell the two apart (README \"Flying with a ground station\")"
            ),
            EventKind::ParameterAdvice {
                vehicle,
                parameter,
                value,
                advice,
            } => write!(f, "{vehicle} has {parameter} = {value}: {advice}"),
            EventKind::ParametersUnread {
                vehicle,
                parameters,
                waited_s,
                check,
            } => write!(
                f,
                "could not read {} from the {vehicle} in {waited_s:.1} s; check by hand that {check}, or its GCS failsafe may not catch tandem dying (README \"Flying with a ground station\")",
                parameters.join(", ")
            ),
            EventKind::HomeNotMoved { error } => write!(
                f,
                "the UAV's home could not be moved to the UGV ({error}): its own RTL goes to its last home"
            ),
        }
    }
}

/// Text from a vehicle or a file, safe to print: control characters (ANSI
/// escapes among them) become U+FFFD, and it is cut at `max_chars`.
pub fn printable(text: &str, max_chars: usize) -> String {
    text.chars()
        .take(max_chars)
        .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_never_reach_the_terminal() {
        let s = printable("PreArm: \u{1b}[31mRED\u{7}", 100);
        assert!(!s.chars().any(|c| c.is_control()), "{s:?}");
        assert!(s.contains("PreArm: "));
    }

    #[test]
    fn events_serialise_by_kind() {
        let e = Event {
            t_s: 3.0,
            kind: EventKind::TelemetryStale {
                vehicles: vec![Vehicle::Uav],
            },
        };
        let v = serde_json::to_value(&e).expect("serialises");
        assert_eq!(v["kind"], "telemetry_stale");
        assert_eq!(v["t_s"], 3.0);
        assert_eq!(
            e.to_string(),
            "t=3.0s: telemetry stale from uav: UGV stopped, UAV holding"
        );
    }
}
