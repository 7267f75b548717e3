//! The operator's ground stations, as the supervisor sees them.
//!
//! In: every frame a ground station sent (the runner forwards those for a
//! vehicle to it, and shows all of them here), the run's events and
//! figures. Out, on [`LinkId::Gcs`] (the runner sends it to every ground
//! station): tandem's HEARTBEAT, each event as STATUSTEXT with its
//! severity, the formation's figures as NAMED_VALUE_FLOAT at
//! [`FIGURES_PERIOD_S`], and a COMMAND_ACK for each command addressed to
//! tandem's system and component (with a STATUSTEXT saying why when it is
//! not ACCEPTED). The commands themselves are answered by the stage under
//! way (`Supervisor::answer_operator`): only the flight takes them.
//!
//! A ground station's frame that changes who flies a vehicle is
//! remembered: a setpoint, an arm or disarm, or stick input fights tandem
//! and ends the mission safely at the next control step, naming who sent
//! it; a mode change is judged by the mode it leads to (HOLD pauses, RTL
//! recalls, any other ends the mission, naming the ground station whose
//! frame came within [`TAKEN_WITHIN_S`] before).

use super::context::Context;
use super::events::{Event, EventKind};
use super::{Action, LinkId};
use crate::executor::outcome::{PerVehicle, Vehicle};
use crate::link::codec::{self, AckResult, MavMessage, OperatorRequest, Severity};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MavHeader, Message};
use std::collections::VecDeque;

/// The formation's figures go to the ground stations this often (s): 2 Hz.
pub const FIGURES_PERIOD_S: f64 = 0.5;
/// A ground station's frame to a vehicle explains its mode change for this
/// long (vehicle s).
pub const TAKEN_WITHIN_S: f64 = 3.0;
/// Requests kept while the stage has not answered them.
const MAX_PENDING: usize = 16;

/// The formation's figures of the last control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Figures {
    pub formation_error_m: Option<f64>,
    pub path_error_m: f64,
    pub ugv_speed_mps: f64,
    /// 1-based, as the events say it.
    pub phase_number: usize,
}

/// A ground station's frame that changes who flies a vehicle.
#[derive(Debug, Clone)]
pub(super) struct Taken {
    pub at_s: f64,
    pub from_system: u8,
    pub what: String,
    /// It fights tandem whatever the vehicle does with it (a setpoint, an
    /// arm or disarm, stick input); a mode change is judged by the mode.
    pub fights: bool,
}

/// The ground stations' side of a run.
#[derive(Debug, Clone, Default)]
pub(super) struct Operator {
    /// Ground stations are attached: tandem's frames go to them.
    pub attached: bool,
    pub next_figures_s: f64,
    pub statustext_id: u16,
    /// Commands to tandem not answered yet.
    pub requests: VecDeque<OperatorRequest>,
    /// The last frame from a ground station that changes who flies each vehicle.
    pub taken: PerVehicle<Option<Taken>>,
    pub figures: Option<Figures>,
    /// Frames the ground stations sent.
    pub counters: super::view::LinkCounters,
    /// A ground station speaking as tandem's own system id was said.
    pub same_id_said: bool,
    /// The UAV's home read back while it flew: how often, and its largest
    /// distance from the platform (m).
    pub home_readbacks: u64,
    pub home_offset_max_m: f64,
}

impl Context {
    /// A frame a ground station sent.
    pub fn on_gcs_frame(&mut self, header: &MavHeader, msg: &MavMessage) {
        let ours = (self.config.our_system_id, self.config.our_component_id);
        // Its heartbeats would count as tandem's on the vehicles: a ground
        // station with a link of its own to them would hide tandem's death.
        if matches!(msg, MavMessage::HEARTBEAT(_))
            && header.system_id == u32::from(ours.0)
            && !self.operator.same_id_said
        {
            self.operator.same_id_said = true;
            self.event(EventKind::GcsSharesOurId { system_id: ours.0 });
        }
        if let Some(request) = codec::decode_operator(header, msg, ours) {
            if self.operator.requests.len() < MAX_PENDING {
                self.operator.requests.push_back(request);
            }
            return;
        }
        let Some(target) = msg.target_system_id() else {
            return;
        };
        let Some((what, fights)) = takes_control(msg) else {
            return;
        };
        for v in Vehicle::BOTH {
            let id = self.vehicles[v].target.system_id;
            if target == id || target == 0 {
                self.operator.taken[v] = Some(Taken {
                    at_s: self.now_s,
                    from_system: u8::try_from(header.system_id).unwrap_or(0),
                    what: what.clone(),
                    fights,
                });
            }
        }
    }

    /// The UAV's home read back (HOME_POSITION): while it flies, how far it
    /// is from the platform, as the UGV reports itself.
    pub fn watch_home(&mut self, home: crate::link::frame::GeoPoint) {
        let flying =
            self.view(Vehicle::Uav).landed() == Some(crate::core::control::LandedState::InAir);
        let Some(frame) = self.frame else { return };
        let Some(ugv) = self.ugv_now(&frame) else {
            return;
        };
        if !flying {
            return;
        }
        let centre = crate::executor::platform_centre(&self.mission, &ugv);
        let at = frame.geo_to_enu(&home);
        let offset_m = (nalgebra::Vector2::new(at.east(), at.north()) - centre).norm();
        self.operator.home_readbacks += 1;
        self.operator.home_offset_max_m = self.operator.home_offset_max_m.max(offset_m);
    }

    /// Who took vehicle `v` just now, if a ground station did.
    pub fn taken_by(&self, v: Vehicle) -> Option<String> {
        let t = self.operator.taken[v].as_ref()?;
        (self.now_s - t.at_s <= TAKEN_WITHIN_S).then(|| {
            format!(
                "the ground station of system {} ({})",
                t.from_system, t.what
            )
        })
    }

    /// A ground station's frame that fights tandem for vehicle `v`, once:
    /// who sent it and what it was.
    pub fn fought_by(&mut self, v: Vehicle) -> Option<String> {
        let fights = self.operator.taken[v].as_ref().is_some_and(|t| t.fights);
        if !fights {
            return None;
        }
        let who = self.taken_by(v);
        self.operator.taken[v] = None;
        who
    }

    /// Answers a request: its COMMAND_ACK, and a STATUSTEXT with the reason
    /// when it is not taken; an event either way.
    pub fn answer(&mut self, request: &OperatorRequest, result: AckResult, why: Option<String>) {
        let command = match request.command {
            Ok(c) => c.name().to_string(),
            Err(other) => format!("{other:?}"),
        };
        self.send_gcs(codec::encode_operator_ack(request, result));
        self.event(EventKind::OperatorCommand {
            command,
            from_system: request.from_system,
            result,
            why,
        });
    }

    /// A frame to every ground station.
    pub fn send_gcs(&mut self, msg: MavMessage) {
        if self.operator.attached {
            self.actions.push_back(Action::Send {
                link: LinkId::Gcs,
                msg,
            });
        }
    }

    /// An event as STATUSTEXT, for the operator's message window (a
    /// vehicle's own words reach the ground station forwarded, not again).
    pub fn show_event(&mut self, e: &Event) {
        if !self.operator.attached || matches!(e.kind, EventKind::VehicleSaid { .. }) {
            return;
        }
        let text = format!("tandem: {}", e.kind);
        self.operator.statustext_id = self.operator.statustext_id.wrapping_add(1).max(1);
        for msg in
            codec::encode_status_text(gcs_severity(&e.kind), &text, self.operator.statustext_id)
        {
            self.send_gcs(msg);
        }
    }

    /// The mission's end, said to the ground stations.
    pub fn show_end(&mut self, text: &str, severity: Severity) {
        if !self.operator.attached {
            return;
        }
        self.operator.statustext_id = self.operator.statustext_id.wrapping_add(1).max(1);
        let text = format!("tandem: {text}");
        for msg in codec::encode_status_text(severity, &text, self.operator.statustext_id) {
            self.send_gcs(msg);
        }
    }

    /// The formation's figures, at 2 Hz while flying.
    pub fn show_figures(&mut self) {
        let Some(f) = self.operator.figures else {
            return;
        };
        if !self.operator.attached || self.now_s < self.operator.next_figures_s {
            return;
        }
        self.operator.next_figures_s = self.now_s + FIGURES_PERIOD_S;
        // Run time, as time since boot of tandem's own clock.
        let t_ms = (self.now_s * 1000.0).clamp(0.0, f64::from(u32::MAX)) as u32;
        let figures = [
            ("form_err", f.formation_error_m.unwrap_or(f64::NAN)),
            ("path_err", f.path_error_m),
            ("ugv_speed", f.ugv_speed_mps),
            ("phase", f.phase_number as f64),
        ];
        for (name, value) in figures {
            if let Some(msg) = codec::encode_named_value(t_ms, name, value) {
                self.send_gcs(msg);
            }
        }
    }
}

/// What a ground station's frame to a vehicle does to who flies it, and
/// whether it fights tandem whatever the vehicle makes of it.
// SET_MODE is superseded, yet every ground station still sends it.
#[allow(deprecated)]
fn takes_control(msg: &MavMessage) -> Option<(String, bool)> {
    use apm::MavCmd as C;
    let command = |c: C| -> Option<(String, bool)> {
        match c {
            C::MAV_CMD_DO_SET_MODE => Some(("a mode change".into(), false)),
            C::MAV_CMD_COMPONENT_ARM_DISARM => Some(("an arm/disarm".into(), true)),
            C::MAV_CMD_NAV_RETURN_TO_LAUNCH => Some(("an RTL".into(), false)),
            C::MAV_CMD_NAV_LAND => Some(("a LAND".into(), false)),
            _ => None,
        }
    };
    match msg {
        MavMessage::SET_MODE(_) => Some(("a mode change".into(), false)),
        MavMessage::COMMAND_LONG(c) => command(c.command),
        MavMessage::COMMAND_INT(c) => command(c.command),
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)
        | MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)
        | MavMessage::SET_ATTITUDE_TARGET(_) => Some(("a setpoint".into(), true)),
        MavMessage::MANUAL_CONTROL(_) | MavMessage::RC_CHANNELS_OVERRIDE(_) => {
            Some(("stick input".into(), true))
        }
        _ => None,
    }
}

/// How an event is shown in the operator's message window.
fn gcs_severity(kind: &EventKind) -> Severity {
    use EventKind as K;
    match kind {
        K::TelemetryStale { .. }
        | K::TelemetryImplausible { .. }
        | K::PerceptionStale
        | K::SetpointRefused { .. }
        | K::StreamRefused { .. }
        | K::FramesRefused { .. }
        | K::SignalDuringSafeEnd { .. }
        | K::BatteryLow { .. }
        | K::GcsSharesOurId { .. }
        | K::ParameterAdvice { .. } => Severity::Warning,
        K::SafeState { done: false, .. } | K::LogIncomplete { .. } => Severity::Error,
        K::OperatorCommand { result, .. } if *result != AckResult::Accepted => Severity::Warning,
        K::Interrupted { .. } | K::Paused { .. } | K::Recalled { .. } => Severity::Notice,
        K::StartupWaiting { .. } | K::IdentifyStage { .. } => Severity::Debug,
        _ => Severity::Info,
    }
}
