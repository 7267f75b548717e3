//! The command lifecycle of one vehicle: COMMAND_LONG out, COMMAND_ACK in,
//! retries, IN_PROGRESS, and for a mode change the HEARTBEAT that shows it.
//!
//! In: requests queued by the supervisor, acks, the vehicle's view, and run
//! time (vehicle seconds). Out: the next COMMAND_LONG to send (first
//! transmission or a retry with `confirmation` counting up), and finished
//! commands with their result. One command in flight per vehicle: acks
//! carry only the command id (MAVLink command protocol).
//!
//! ArduPilot behaviours relied on: every COMMAND_LONG addressed to it gets
//! one COMMAND_ACK with the command id; IN_PROGRESS is followed by the
//! final result; DO_SET_MODE is acked before the mode changes and the 1 Hz
//! HEARTBEAT shows the new mode.

use super::view::VehicleView;
use crate::link::codec::{
    self, CommandAck, CommandRequest, CommandResult, MavMessage, SetpointLimits, Target,
    VehicleMode,
};
use std::collections::VecDeque;

/// Timing of the command protocol (vehicle seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandTiming {
    /// Wait this long for an ack before sending again.
    pub ack_timeout_s: f64,
    /// Transmissions before giving up.
    pub attempts: u32,
    /// After IN_PROGRESS, wait this long for the final result.
    pub in_progress_timeout_s: f64,
    /// After an accepted mode change, wait this long for the HEARTBEAT.
    pub mode_change_timeout_s: f64,
}

impl Default for CommandTiming {
    fn default() -> Self {
        CommandTiming {
            ack_timeout_s: 1.0,
            attempts: 3,
            in_progress_timeout_s: 10.0,
            // Three 1 Hz heartbeats.
            mode_change_timeout_s: 3.0,
        }
    }
}

/// How a command ended.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandEnd {
    Accepted,
    /// An ack with another result; `said` is the vehicle's newest
    /// STATUSTEXT since the command was first sent.
    Refused {
        result: CommandResult,
        said: Option<String>,
    },
    /// No ack after every attempt.
    NoAck {
        attempts: u32,
        timeout_s: f64,
    },
    /// IN_PROGRESS, then nothing.
    NoFinalAck {
        timeout_s: f64,
    },
    /// Accepted, but the HEARTBEAT never showed the mode.
    ModeNotReached {
        wanted: VehicleMode,
        seen: Option<VehicleMode>,
        timeout_s: f64,
    },
    /// The encoder refused the request (never sent).
    NotEncodable {
        error: String,
    },
    /// Dropped by [`CommandQueue::clear`] (the run moved on).
    Abandoned,
}

impl CommandEnd {
    pub fn is_accepted(&self) -> bool {
        matches!(self, CommandEnd::Accepted)
    }
}

impl std::fmt::Display for CommandEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CommandEnd::Accepted => f.write_str("accepted"),
            CommandEnd::Refused { result, said } => {
                write!(f, "refused: {}", result.name())?;
                if let Some(s) = said {
                    write!(f, " (it said: {s:?})")?;
                }
                Ok(())
            }
            CommandEnd::NoAck {
                attempts,
                timeout_s,
            } => write!(
                f,
                "not acknowledged after {attempts} attempts of {timeout_s} s; is the link up and the system id right?"
            ),
            CommandEnd::NoFinalAck { timeout_s } => write!(
                f,
                "answered IN_PROGRESS but no final result within {timeout_s} s"
            ),
            CommandEnd::ModeNotReached {
                wanted,
                seen,
                timeout_s,
            } => write!(
                f,
                "accepted the change to {wanted} but its HEARTBEAT showed {} for {timeout_s} s",
                seen.map_or_else(|| "no mode".to_string(), |m| m.to_string())
            ),
            CommandEnd::NotEncodable { error } => write!(f, "not sent: {error}"),
            CommandEnd::Abandoned => f.write_str("abandoned"),
        }
    }
}

/// A finished command.
#[derive(Debug, Clone, PartialEq)]
pub struct Finished {
    pub request: CommandRequest,
    pub end: CommandEnd,
    /// Run time it was first sent.
    pub sent_s: f64,
}

#[derive(Debug, Clone)]
struct InFlight {
    request: CommandRequest,
    attempt: u32,
    first_sent_s: f64,
    deadline_s: f64,
    in_progress: bool,
    /// Accepted mode change waiting for the heartbeat, until this time.
    mode_wait_until_s: Option<f64>,
}

/// One vehicle's commands.
#[derive(Debug, Clone)]
pub struct CommandQueue {
    target: Target,
    limits: SetpointLimits,
    timing: CommandTiming,
    queue: VecDeque<CommandRequest>,
    in_flight: Option<InFlight>,
    finished: VecDeque<Finished>,
}

impl CommandQueue {
    pub fn new(target: Target, limits: SetpointLimits, timing: CommandTiming) -> CommandQueue {
        CommandQueue {
            target,
            limits,
            timing,
            queue: VecDeque::new(),
            in_flight: None,
            finished: VecDeque::new(),
        }
    }

    /// Queues `request` behind the others.
    pub fn push(&mut self, request: CommandRequest) {
        self.queue.push_back(request);
    }

    /// True while a command is queued or in flight.
    pub fn busy(&self) -> bool {
        self.in_flight.is_some() || !self.queue.is_empty()
    }

    /// True when `request` is queued or in flight.
    pub fn has(&self, request: &CommandRequest) -> bool {
        self.in_flight
            .as_ref()
            .is_some_and(|f| f.request == *request)
            || self.queue.contains(request)
    }

    /// Drops every queued and in-flight command (reported as abandoned).
    pub fn clear(&mut self) {
        if let Some(f) = self.in_flight.take() {
            self.finished.push_back(Finished {
                request: f.request,
                end: CommandEnd::Abandoned,
                sent_s: f.first_sent_s,
            });
        }
        self.queue.clear();
    }

    /// The next finished command.
    pub fn take_finished(&mut self) -> Option<Finished> {
        self.finished.pop_front()
    }

    /// An ack from the vehicle.
    pub fn on_ack(&mut self, ack: &CommandAck, now_s: f64, view: &VehicleView) {
        let Some(f) = self.in_flight.as_mut() else {
            return;
        };
        if ack.command != f.request.command() || f.mode_wait_until_s.is_some() {
            return;
        }
        match ack.result {
            CommandResult::InProgress => {
                f.in_progress = true;
                f.deadline_s = now_s + self.timing.in_progress_timeout_s;
            }
            CommandResult::Accepted => {
                if let CommandRequest::SetMode(mode) = f.request {
                    if view.mode() != Some(mode) {
                        f.mode_wait_until_s = Some(now_s + self.timing.mode_change_timeout_s);
                        return;
                    }
                }
                self.finish(CommandEnd::Accepted);
            }
            result => {
                let said = view.said_since(f.first_sent_s).map(|s| s.text.clone());
                self.finish(CommandEnd::Refused { result, said });
            }
        }
    }

    fn finish(&mut self, end: CommandEnd) {
        if let Some(f) = self.in_flight.take() {
            self.finished.push_back(Finished {
                request: f.request,
                end,
                sent_s: f.first_sent_s,
            });
        }
    }

    /// Time-outs, retries and the next command. Returns what to send now.
    pub fn poll(&mut self, now_s: f64, view: &VehicleView) -> Option<MavMessage> {
        if let Some(f) = self.in_flight.as_mut() {
            if let (Some(until), CommandRequest::SetMode(mode)) = (f.mode_wait_until_s, f.request) {
                if view.mode() == Some(mode) {
                    self.finish(CommandEnd::Accepted);
                } else if now_s >= until {
                    let timeout_s = self.timing.mode_change_timeout_s;
                    self.finish(CommandEnd::ModeNotReached {
                        wanted: mode,
                        seen: view.mode(),
                        timeout_s,
                    });
                } else {
                    return None;
                }
            } else if now_s >= f.deadline_s {
                if f.in_progress {
                    let timeout_s = self.timing.in_progress_timeout_s;
                    self.finish(CommandEnd::NoFinalAck { timeout_s });
                } else if f.attempt + 1 >= self.timing.attempts.max(1) {
                    let (attempts, timeout_s) =
                        (self.timing.attempts.max(1), self.timing.ack_timeout_s);
                    self.finish(CommandEnd::NoAck {
                        attempts,
                        timeout_s,
                    });
                } else {
                    f.attempt += 1;
                    f.deadline_s = now_s + self.timing.ack_timeout_s;
                    let confirmation = u8::try_from(f.attempt).unwrap_or(u8::MAX);
                    return codec::encode_command(
                        self.target,
                        &f.request,
                        confirmation,
                        &self.limits,
                    )
                    .ok();
                }
            } else {
                return None;
            }
        }
        // Nothing in flight: start the next one.
        while let Some(request) = self.queue.pop_front() {
            match codec::encode_command(self.target, &request, 0, &self.limits) {
                Ok(msg) => {
                    self.in_flight = Some(InFlight {
                        request,
                        attempt: 0,
                        first_sent_s: now_s,
                        deadline_s: now_s + self.timing.ack_timeout_s,
                        in_progress: false,
                        mode_wait_until_s: None,
                    });
                    return Some(msg);
                }
                Err(e) => self.finished.push_back(Finished {
                    request,
                    end: CommandEnd::NotEncodable {
                        error: e.to_string(),
                    },
                    sent_s: now_s,
                }),
            }
        }
        None
    }

    /// The earliest run time at which [`CommandQueue::poll`] has work.
    pub fn next_deadline_s(&self) -> Option<f64> {
        self.in_flight
            .as_ref()
            .map(|f| f.mode_wait_until_s.unwrap_or(f.deadline_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::{Autopilot, Heartbeat, MavCommand, RoverMode, VehicleType};

    fn queue() -> CommandQueue {
        CommandQueue::new(
            Target {
                system_id: 1,
                component_id: 1,
            },
            SetpointLimits {
                max_speed_mps: 1.0,
                max_turn_rate_radps: 1.0,
                max_climb_mps: 1.0,
                max_descent_mps: 1.0,
                max_altitude_m: 10.0,
                max_accel_mps2: 1.0,
            },
            CommandTiming::default(),
        )
    }

    fn ack(command: MavCommand, result: CommandResult) -> CommandAck {
        CommandAck {
            command,
            result,
            target_system: None,
        }
    }

    fn confirmation(msg: &MavMessage) -> u8 {
        match msg {
            MavMessage::COMMAND_LONG(c) => c.confirmation,
            other => panic!("not a command: {other:?}"),
        }
    }

    #[test]
    fn a_lost_ack_is_retried_then_given_up() {
        let view = VehicleView::default();
        let mut q = queue();
        q.push(CommandRequest::Arm);
        let first = q.poll(0.0, &view).expect("sent");
        assert_eq!(confirmation(&first), 0);
        assert!(q.poll(0.5, &view).is_none(), "waits for the ack");
        assert_eq!(confirmation(&q.poll(1.0, &view).expect("retry")), 1);
        assert_eq!(confirmation(&q.poll(2.0, &view).expect("retry")), 2);
        assert!(q.poll(3.0, &view).is_none());
        let f = q.take_finished().expect("finished");
        assert!(
            matches!(f.end, CommandEnd::NoAck { attempts: 3, .. }),
            "{f:?}"
        );
    }

    #[test]
    fn a_refusal_quotes_what_the_vehicle_said() {
        let mut view = VehicleView::default();
        let mut q = queue();
        q.push(CommandRequest::Arm);
        q.poll(10.0, &view).expect("sent");
        view.push_status_text(
            crate::link::codec::StatusText {
                severity: crate::link::codec::Severity::Critical,
                text: "Arm: Gyros inconsistent".into(),
            },
            10.1,
        );
        q.on_ack(
            &ack(MavCommand::ComponentArmDisarm, CommandResult::Failed),
            10.1,
            &view,
        );
        let f = q.take_finished().expect("finished");
        assert_eq!(
            f.end,
            CommandEnd::Refused {
                result: CommandResult::Failed,
                said: Some("Arm: Gyros inconsistent".into())
            }
        );
    }

    #[test]
    fn a_mode_change_waits_for_the_heartbeat() {
        let mut view = VehicleView::default();
        let mut q = queue();
        let guided = VehicleMode::Rover(RoverMode::Guided);
        q.push(CommandRequest::SetMode(guided));
        q.poll(0.0, &view).expect("sent");
        q.on_ack(
            &ack(MavCommand::DoSetMode, CommandResult::Accepted),
            0.1,
            &view,
        );
        assert!(
            q.take_finished().is_none(),
            "not until the heartbeat shows it"
        );
        view.heartbeat = Some(super::super::view::At {
            value: Heartbeat {
                vehicle_type: VehicleType::Rover,
                autopilot: Autopilot::ArduPilot,
                armed: false,
                mode: guided,
            },
            at_s: 0.9,
        });
        assert!(q.poll(0.9, &view).is_none());
        assert!(q.take_finished().expect("done").end.is_accepted());
    }

    #[test]
    fn in_progress_extends_the_wait_then_times_out() {
        let view = VehicleView::default();
        let mut q = queue();
        q.push(CommandRequest::Takeoff { altitude_m: 2.0 });
        q.poll(0.0, &view).expect("sent");
        q.on_ack(
            &ack(MavCommand::NavTakeoff, CommandResult::InProgress),
            0.2,
            &view,
        );
        assert!(q.poll(5.0, &view).is_none(), "no retry while in progress");
        q.poll(10.3, &view);
        assert!(matches!(
            q.take_finished().expect("finished").end,
            CommandEnd::NoFinalAck { .. }
        ));
    }
}
