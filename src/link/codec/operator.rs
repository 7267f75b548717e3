//! The ground station's side of the codec: the operator's commands to
//! tandem in, and what tandem shows the operator out (STATUSTEXT,
//! NAMED_VALUE_FLOAT, COMMAND_ACK), and the UAV's home moved to the UGV.
//!
//! In: a COMMAND_LONG or COMMAND_INT from a ground station. Out: an
//! [`OperatorRequest`] when it is addressed to tandem's system and
//! component, `None` when it is for someone else (a vehicle: the router
//! forwards it).
//!
//! MAVLink conventions followed: MAV_CMD_DO_PAUSE_CONTINUE param1 0 pauses,
//! 1 continues; MAV_CMD_NAV_RETURN_TO_LAUNCH and MAV_CMD_NAV_LAND take no
//! parameters here (a position in NAV_LAND is refused: tandem lands on the
//! UGV or where the UAV is, never elsewhere); a COMMAND_ACK carries the
//! sender as its target; STATUSTEXT over 50 bytes goes in chunks with one
//! `id` and rising `chunk_seq` (MAVLink 2), as ArduPilot sends them.

use super::{MavMessage, Severity};
use crate::link::frame::GeoPoint;
use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;

/// Bytes of text in one STATUSTEXT.
pub const STATUSTEXT_CHUNK: usize = 50;
/// Characters of a NAMED_VALUE_FLOAT name.
pub const NAMED_VALUE_NAME_MAX: usize = 10;

/// What the operator asks of the formation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorCommand {
    /// UGV stops, UAV holds its place in the formation.
    Pause,
    /// The mission resumes where it was paused.
    Continue,
    /// The UAV lands on the UGV now.
    Recall,
    /// Today's safe end: UGV to HOLD, UAV lands where it is.
    Land,
}

impl OperatorCommand {
    /// The MAV_CMD it came as.
    pub fn mav_cmd(self) -> apm::MavCmd {
        match self {
            OperatorCommand::Pause | OperatorCommand::Continue => {
                apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE
            }
            OperatorCommand::Recall => apm::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
            OperatorCommand::Land => apm::MavCmd::MAV_CMD_NAV_LAND,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            OperatorCommand::Pause => "pause",
            OperatorCommand::Continue => "continue",
            OperatorCommand::Recall => "recall",
            OperatorCommand::Land => "land",
        }
    }
}

impl std::fmt::Display for OperatorCommand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A command addressed to tandem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorRequest {
    /// What was asked; `Err(command)`: a command tandem does not take.
    pub command: Result<OperatorCommand, apm::MavCmd>,
    /// Who asked (the COMMAND_ACK goes back to them).
    pub from_system: u8,
    pub from_component: u8,
}

/// How tandem answers a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum AckResult {
    Accepted,
    /// Not now (a take-off under way, the start-up not over).
    TemporarilyRejected,
    /// Never in this mission or state.
    Denied,
    Unsupported,
}

impl AckResult {
    fn mav(self) -> apm::MavResult {
        match self {
            AckResult::Accepted => apm::MavResult::MAV_RESULT_ACCEPTED,
            AckResult::TemporarilyRejected => apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            AckResult::Denied => apm::MavResult::MAV_RESULT_DENIED,
            AckResult::Unsupported => apm::MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }
}

/// Whether a frame addressed (`target_system`, `target_component`) is for
/// tandem (`ours`): its system, and its component or every component.
fn addressed_to(target_system: u8, target_component: u8, ours: (u8, u8)) -> bool {
    target_system == ours.0 && (target_component == ours.1 || target_component == 0)
}

fn command_of(cmd: apm::MavCmd, param1: f32) -> Result<OperatorCommand, apm::MavCmd> {
    match cmd {
        // param1: 0 pause, 1 continue (MAVLink's MAV_CMD_DO_PAUSE_CONTINUE).
        apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE if param1 == 0.0 => Ok(OperatorCommand::Pause),
        apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE if param1 == 1.0 => Ok(OperatorCommand::Continue),
        apm::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => Ok(OperatorCommand::Recall),
        apm::MavCmd::MAV_CMD_NAV_LAND => Ok(OperatorCommand::Land),
        other => Err(other),
    }
}

/// A ground station's command to tandem (`ours`: tandem's system and
/// component id); `None` for every other frame.
pub fn decode_operator(
    header: &MavHeader,
    msg: &MavMessage,
    ours: (u8, u8),
) -> Option<OperatorRequest> {
    let command = match msg {
        MavMessage::COMMAND_LONG(c) if addressed_to(c.target_system, c.target_component, ours) => {
            command_of(c.command, c.param1)
        }
        MavMessage::COMMAND_INT(c) if addressed_to(c.target_system, c.target_component, ours) => {
            command_of(c.command, c.param1)
        }
        _ => return None,
    };
    Some(OperatorRequest {
        command,
        from_system: u8::try_from(header.system_id).unwrap_or(0),
        from_component: header.component_id,
    })
}

/// The COMMAND_ACK for `request`.
pub fn encode_operator_ack(request: &OperatorRequest, result: AckResult) -> MavMessage {
    let command = match request.command {
        Ok(c) => c.mav_cmd(),
        Err(other) => other,
    };
    MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
        command,
        result: result.mav(),
        progress: 0,
        result_param2: 0,
        target_system: request.from_system,
        target_component: request.from_component,
    })
}

fn mav_severity(s: Severity) -> apm::MavSeverity {
    use apm::MavSeverity as M;
    match s {
        Severity::Emergency => M::MAV_SEVERITY_EMERGENCY,
        Severity::Alert => M::MAV_SEVERITY_ALERT,
        Severity::Critical => M::MAV_SEVERITY_CRITICAL,
        Severity::Error => M::MAV_SEVERITY_ERROR,
        Severity::Warning => M::MAV_SEVERITY_WARNING,
        Severity::Notice => M::MAV_SEVERITY_NOTICE,
        Severity::Info => M::MAV_SEVERITY_INFO,
        Severity::Debug => M::MAV_SEVERITY_DEBUG,
    }
}

/// `text` as STATUSTEXTs: one when it fits 50 bytes, else chunks of one
/// `chunk_id` (non-zero) cut on character boundaries.
pub fn encode_status_text(severity: Severity, text: &str, chunk_id: u16) -> Vec<MavMessage> {
    let severity = mav_severity(severity);
    if text.len() <= STATUSTEXT_CHUNK {
        return vec![MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
            severity,
            text: text.into(),
            id: 0,
            chunk_seq: 0,
        })];
    }
    let mut chunks = Vec::new();
    let mut rest = text;
    while !rest.is_empty() {
        let mut cut = rest.len().min(STATUSTEXT_CHUNK);
        while !rest.is_char_boundary(cut) {
            cut -= 1;
        }
        let (chunk, tail) = rest.split_at(cut);
        chunks.push(chunk);
        rest = tail;
    }
    chunks
        .into_iter()
        .take(usize::from(u8::MAX))
        .enumerate()
        .map(|(seq, chunk)| {
            MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
                severity,
                text: chunk.into(),
                id: chunk_id.max(1),
                chunk_seq: seq as u8,
            })
        })
        .collect()
}

/// One of tandem's figures as NAMED_VALUE_FLOAT (`name` at most 10 ASCII
/// characters; a non-finite value is not sent).
pub fn encode_named_value(time_boot_ms: u32, name: &'static str, value: f64) -> Option<MavMessage> {
    debug_assert!(name.len() <= NAMED_VALUE_NAME_MAX && name.is_ascii());
    let value = value as f32;
    value.is_finite().then(|| {
        MavMessage::NAMED_VALUE_FLOAT(apm::NAMED_VALUE_FLOAT_DATA {
            time_boot_ms,
            value,
            name: name.into(),
        })
    })
}

/// MAV_CMD_DO_SET_HOME as COMMAND_INT (latitude and longitude as degE7, so
/// the home is exact to a centimetre; a COMMAND_LONG's float parameters
/// would round it by up to 0.4 m), altitude AMSL (m).
pub fn encode_set_home(target: super::Target, at: GeoPoint) -> MavMessage {
    MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
        param1: 0.0,
        param2: 0.0,
        param3: 0.0,
        param4: 0.0,
        x: (at.lat_deg * 1e7).round() as i32,
        y: (at.lon_deg * 1e7).round() as i32,
        z: at.alt_m as f32,
        command: apm::MavCmd::MAV_CMD_DO_SET_HOME,
        target_system: target.system_id,
        target_component: target.component_id,
        frame: apm::MavFrame::MAV_FRAME_GLOBAL,
        current: 0,
        autocontinue: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(system_id: u32) -> MavHeader {
        MavHeader {
            system_id,
            component_id: 190,
            sequence: 0,
        }
    }

    fn long(command: apm::MavCmd, param1: f32, target: (u8, u8)) -> MavMessage {
        MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1,
            command,
            target_system: target.0,
            target_component: target.1,
            ..Default::default()
        })
    }

    /// GIVEN commands addressed to tandem (245, 191) WHEN decoded THEN pause,
    /// continue, recall and land are told apart, a command for a vehicle is
    /// not tandem's, and an unknown one is named for the ack.
    #[test]
    fn the_operator_commands_addressed_to_tandem_are_read() {
        let ours = (245, 191);
        let d = |m: &MavMessage| decode_operator(&header(255), m, ours).map(|r| r.command);
        let pause = long(apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE, 0.0, ours);
        assert_eq!(d(&pause), Some(Ok(OperatorCommand::Pause)));
        let cont = long(apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE, 1.0, (245, 0));
        assert_eq!(d(&cont), Some(Ok(OperatorCommand::Continue)));
        let rtl = long(apm::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0, ours);
        assert_eq!(d(&rtl), Some(Ok(OperatorCommand::Recall)));
        let land = long(apm::MavCmd::MAV_CMD_NAV_LAND, 0.0, ours);
        assert_eq!(d(&land), Some(Ok(OperatorCommand::Land)));
        let to_uav = long(apm::MavCmd::MAV_CMD_NAV_LAND, 0.0, (2, 1));
        assert_eq!(d(&to_uav), None);
        let other = long(apm::MavCmd::MAV_CMD_DO_SET_SERVO, 0.0, ours);
        assert_eq!(d(&other), Some(Err(apm::MavCmd::MAV_CMD_DO_SET_SERVO)));
        let odd_pause = long(apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE, 7.0, ours);
        assert!(matches!(d(&odd_pause), Some(Err(_))));
        let r = decode_operator(&header(255), &pause, ours).expect("ours");
        let MavMessage::COMMAND_ACK(ack) = encode_operator_ack(&r, AckResult::Accepted) else {
            panic!("an ack");
        };
        assert_eq!((ack.target_system, ack.target_component), (255, 190));
        assert_eq!(ack.result, apm::MavResult::MAV_RESULT_ACCEPTED);
    }

    /// GIVEN a text longer than one STATUSTEXT WHEN encoded THEN it goes in
    /// chunks of one id whose texts put together give it back.
    #[test]
    fn a_long_status_text_goes_in_chunks() {
        let text = "landed on the UGV at 0.034 m from the platform centre, UGV at 0.00 m/s — done";
        let frames = encode_status_text(Severity::Info, text, 7);
        assert!(frames.len() >= 2);
        let mut joined = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            let MavMessage::STATUSTEXT(s) = f else {
                panic!("STATUSTEXT")
            };
            assert_eq!((s.id, usize::from(s.chunk_seq)), (7, i));
            joined.extend(s.text.iter().copied().take_while(|b| *b != 0));
        }
        assert_eq!(String::from_utf8(joined).expect("utf-8"), text);
        assert_eq!(encode_status_text(Severity::Info, "short", 3).len(), 1);
    }

    #[test]
    fn a_non_finite_figure_is_not_sent() {
        assert!(encode_named_value(1, "form_err", f64::NAN).is_none());
        assert!(encode_named_value(1, "form_err", 0.05).is_some());
    }
}
