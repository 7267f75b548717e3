//! The one shell that carries out a supervisor's actions, for every mode:
//! the UDP runner ([`super::udp`]) and lockstep ([`super::lockstep`]) each
//! only move frames and time, and hand everything else here.
//!
//! In: the supervisor's actions, and what the transport did with each frame
//! (sent, dropped, received). Out: the frames to send with our header and
//! each link's sequence numbers; the run's steps and events recorded; the
//! link counts; every frame that crossed the link written to the `.tlog`;
//! and at the end the run ([`SimRun`]) or why it could not start.
//!
//! The give-up budget is one figure for both: the longest a run can take in
//! vehicle time ([`SupervisorConfig::longest_run_s`]).

use crate::executor::outcome::{FailReason, Outcome};
use crate::link::codec::MavMessage;
pub use crate::link::tlog::TlogFrame;
use crate::mission::Mission;
use crate::report::record::{Row, SimRun, StepRecorder, TLOG_FILE};
use crate::report::summary::{GcsCounts, LinkCounts};
use crate::supervisor::events::{Event, EventKind};
use crate::supervisor::{Action, LinkId, RunEnd, StartError, Supervisor, SupervisorConfig};
use mavlink::MavHeader;

/// Where a run's `.tlog` frames go: written at once (lockstep) or handed to
/// a writer task (UDP, so that a slow disk never holds up a setpoint).
pub trait TlogOut: Send {
    /// One frame at run time `t_s`.
    fn log(&mut self, t_s: f64, frame: TlogFrame);

    /// Flushes and closes: the first error, if it is known here (a writer
    /// task says its own when it ends).
    fn close(self: Box<Self>) -> Option<String>;
}

/// How events reach the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventLog {
    /// At the level each deserves (a flight someone watches).
    Levelled,
    /// All at debug (lockstep and batches: the summary keeps them).
    Debug,
}

/// What the transport must do next.
// A frame by value, as above.
#[allow(clippy::large_enum_variant)]
pub enum Todo {
    /// Send `msg` on `link` with `header`; then say [`Shell::sent`] or
    /// [`Shell::dropped`].
    Send {
        link: LinkId,
        header: MavHeader,
        msg: MavMessage,
    },
    /// The run is over.
    Finished(RunEnd),
}

/// The shell of one run; `F` is what sees every control step's row.
pub struct Shell<'a, F: FnMut(&Row) + ?Sized> {
    our: MavHeader,
    /// Our next sequence number per link (UGV, UAV, perception, ground stations).
    sequences: [u8; 4],
    recorder: StepRecorder,
    counts: LinkCounts,
    tlog: Option<Box<dyn TlogOut + 'a>>,
    on_row: &'a mut F,
    events: EventLog,
    /// Run time by which the supervisor must have finished.
    give_up_s: f64,
    /// The world's truth of the offset between the two vehicles' position
    /// sources (east, north, up; m), put beside the controller's in each row.
    true_offset_m: Option<[f64; 3]>,
}

impl<'a, F: FnMut(&Row) + ?Sized> Shell<'a, F> {
    pub fn new(
        mission: &Mission,
        config: &SupervisorConfig,
        tlog: Option<Box<dyn TlogOut + 'a>>,
        events: EventLog,
        on_row: &'a mut F,
    ) -> Shell<'a, F> {
        Shell {
            our: MavHeader {
                system_id: u32::from(config.our_system_id),
                component_id: config.our_component_id,
                sequence: 0,
            },
            sequences: [0; 4],
            recorder: StepRecorder::new(mission),
            counts: LinkCounts::default(),
            tlog,
            on_row,
            events,
            give_up_s: config.longest_run_s(mission),
            true_offset_m: None,
        }
    }

    /// Carries out the supervisor's actions until one needs the transport.
    pub fn next(&mut self, sup: &mut Supervisor) -> Option<Todo> {
        loop {
            match sup.poll_action()? {
                Action::Send { link, msg } => {
                    let slot = &mut self.sequences[link_slot(link)];
                    let header = MavHeader {
                        sequence: *slot,
                        ..self.our
                    };
                    *slot = slot.wrapping_add(1);
                    return Some(Todo::Send { link, header, msg });
                }
                Action::Step(rec) => {
                    let (on_row, truth) = (&mut self.on_row, self.true_offset_m);
                    self.recorder.step(&rec, &mut |row: &Row| match truth {
                        None => on_row(row),
                        Some([e, n, u]) => {
                            let mut row = row.clone();
                            row.true_offset_east_m = Some(e);
                            row.true_offset_north_m = Some(n);
                            row.true_offset_up_m = Some(u);
                            on_row(&row)
                        }
                    })
                }
                Action::Event(e) => {
                    match self.events {
                        EventLog::Levelled => log_event(&e),
                        EventLog::Debug => tracing::debug!("{e}"),
                    }
                    self.recorder.event(&e);
                }
                Action::Finished(end) => return Some(Todo::Finished(end)),
            }
        }
    }

    /// A frame went out at run time `t_s` (`raw`: its bytes, when signed).
    pub fn sent(&mut self, t_s: f64, header: &MavHeader, msg: &MavMessage, raw: Option<Vec<u8>>) {
        self.counts.sent += 1;
        self.log(t_s, header, msg, raw);
    }

    /// One of tandem's frames went to the ground stations at run time `t_s`.
    pub fn shown(&mut self, t_s: f64, header: &MavHeader, msg: &MavMessage) {
        let g = self.counts.gcs.get_or_insert_with(GcsCounts::default);
        match msg {
            MavMessage::HEARTBEAT(_) => g.heartbeat += 1,
            MavMessage::STATUSTEXT(_) => g.statustext += 1,
            MavMessage::NAMED_VALUE_FLOAT(_) => g.named_value_float += 1,
            MavMessage::COMMAND_ACK(_) => g.command_ack += 1,
            _ => {}
        }
        self.counts.sent += 1;
        self.log(t_s, header, msg, None);
    }

    /// A ground station's frame came in at run time `t_s`.
    pub fn from_gcs(
        &mut self,
        t_s: f64,
        header: &MavHeader,
        msg: &MavMessage,
        raw: Option<Vec<u8>>,
    ) {
        self.counts
            .gcs
            .get_or_insert_with(GcsCounts::default)
            .received += 1;
        self.counts.received += 1;
        self.log(t_s, header, msg, raw);
    }

    /// A frame could not go out.
    pub fn dropped(&mut self) {
        self.counts.dropped += 1;
    }

    /// A frame came in at run time `t_s` (`raw`: its bytes, when signed).
    pub fn received(
        &mut self,
        t_s: f64,
        header: &MavHeader,
        msg: &MavMessage,
        raw: Option<Vec<u8>>,
    ) {
        self.counts.received += 1;
        self.log(t_s, header, msg, raw);
    }

    fn log(&mut self, t_s: f64, header: &MavHeader, msg: &MavMessage, raw: Option<Vec<u8>>) {
        if let Some(t) = self.tlog.as_mut() {
            let frame = match raw {
                Some(bytes) => TlogFrame::Raw(bytes),
                None => TlogFrame::Message(*header, msg.clone()),
            };
            t.log(t_s, frame);
        }
    }

    /// The link counts so far (a transport adds what only it knows).
    pub fn counts_mut(&mut self) -> &mut LinkCounts {
        &mut self.counts
    }

    /// Whether the run has outlived its budget at run time `t_s`.
    pub fn given_up(&self, t_s: f64) -> bool {
        t_s > self.give_up_s
    }

    /// The world's offset between the two position sources, from now on.
    pub fn set_true_offset(&mut self, east_north_up_m: [f64; 3]) {
        self.true_offset_m = Some(east_north_up_m);
    }

    /// How a run that outlived its budget ends.
    pub fn gave_up(mission: &Mission) -> RunEnd {
        Ok(Outcome::Failed(FailReason::MaxDuration {
            limit_s: mission.failsafe.max_mission_s,
        }))
    }

    /// The `.tlog`'s writer, for the transport to finish its own way.
    pub fn take_tlog(&mut self) -> Option<Box<dyn TlogOut + 'a>> {
        self.tlog.take()
    }

    /// The run: its summary with the link counts, or why it could not
    /// start. `log_error`: the `.tlog` could not be written to the end (the
    /// flight is judged all the same; an event says where the log stops).
    pub fn finish(
        mut self,
        mission: &Mission,
        end: RunEnd,
        seed: Option<u64>,
        log_error: Option<String>,
    ) -> Result<SimRun, StartError> {
        if let Some(error) = log_error {
            tracing::error!("the telemetry log is incomplete: {error}");
            let event = Event {
                t_s: self.recorder.last_t_s(),
                kind: EventKind::LogIncomplete {
                    file: TLOG_FILE.into(),
                    error,
                },
            };
            self.recorder.event(&event);
        }
        let outcome = end?;
        Ok(self
            .recorder
            .finish(mission, outcome, seed, Some(self.counts)))
    }
}

fn link_slot(link: LinkId) -> usize {
    match link {
        LinkId::Ugv => 0,
        LinkId::Uav => 1,
        LinkId::Perception => 2,
        LinkId::Gcs => 3,
    }
}

/// The log level an event deserves: a vehicle's EMERGENCY to ERROR are
/// errors, failsafes warnings, phases debug.
fn event_level(e: &Event) -> tracing::Level {
    use crate::link::codec::Severity;
    match &e.kind {
        EventKind::VehicleSaid { severity, .. } if severity.is_error() => tracing::Level::ERROR,
        EventKind::VehicleSaid {
            severity: Severity::Warning,
            ..
        } => tracing::Level::WARN,
        EventKind::VehicleSaid { .. } => tracing::Level::INFO,
        EventKind::TelemetryStale { .. }
        | EventKind::TelemetryImplausible { .. }
        | EventKind::PerceptionStale
        | EventKind::SetpointRefused { .. }
        | EventKind::StreamRefused { .. }
        | EventKind::FramesRefused { .. }
        | EventKind::SignalDuringSafeEnd { .. }
        | EventKind::GcsSharesOurId { .. }
        | EventKind::ParameterAdvice { .. }
        | EventKind::BatteryLow { .. }
        | EventKind::HomeNotMoved { .. } => tracing::Level::WARN,
        EventKind::Phase { .. } | EventKind::IdentifyStage { .. } => tracing::Level::DEBUG,
        _ => tracing::Level::INFO,
    }
}

/// Logs an event at the level it deserves.
fn log_event(e: &Event) {
    match event_level(e) {
        tracing::Level::ERROR => tracing::error!("{e}"),
        tracing::Level::WARN => tracing::warn!("{e}"),
        tracing::Level::DEBUG => tracing::debug!("{e}"),
        _ => tracing::info!("{e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vehicle's EMERGENCY is logged as an error, not INFO: the operator
    /// must not miss it among routine words.
    #[test]
    fn a_vehicle_emergency_is_an_error() {
        use crate::link::codec::Severity;
        let said = |severity| Event {
            t_s: 1.0,
            kind: EventKind::VehicleSaid {
                vehicle: crate::executor::outcome::Vehicle::Uav,
                severity,
                text: "x".into(),
            },
        };
        assert_eq!(
            event_level(&said(Severity::Emergency)),
            tracing::Level::ERROR
        );
        assert_eq!(
            event_level(&said(Severity::Critical)),
            tracing::Level::ERROR
        );
        assert_eq!(event_level(&said(Severity::Warning)), tracing::Level::WARN);
        assert_eq!(event_level(&said(Severity::Info)), tracing::Level::INFO);
    }
}
