//! One `VehicleLink` per vehicle (per system id): a background task reads the
//! connection into a `Telemetry` snapshot, another sends the controller's
//! HEARTBEAT at 1 Hz; methods send setpoints and acknowledged commands.
//!
//! In: an `Endpoint`, the vehicle's system id and limits (`LinkConfig`), then
//! setpoints in the mission's ENU conventions and `CommandRequest`s.
//! Out: `Telemetry` (`telemetry()` snapshot or a `watch` receiver), with the
//! vehicle's own clock (time_boot_ms) and the local receive time (tokio's
//! monotonic clock, so `tokio::time::pause` drives it in tests) on every item.
//!
//! ArduPilot behaviours relied on:
//! - Every COMMAND_LONG is answered by a COMMAND_ACK carrying its command id;
//!   IN_PROGRESS is followed by the final result. A lost command or ack is
//!   retried with `confirmation` counting up.
//! - DO_SET_MODE is acked before the mode changes; the HEARTBEAT (1 Hz) shows
//!   the new mode, so `set_mode` waits for it.
//! - Its GCS failsafe counts only HEARTBEATs from SYSID_MYGCS (default 255),
//!   so `our_system_id` defaults to 255.
//! - A vehicle's companion computer or gimbal may share its system id; only
//!   HEARTBEATs from a real autopilot (autopilot ≠ INVALID) set mode/armed.
//!
//! Known limitations:
//! - One command in flight per vehicle (acks carry only the command id).
//! - rust-mavlink skips garbage, bad-CRC frames and unknown ids without
//!   telling: those cannot be counted; `decode_errors` counts the valid-CRC
//!   frames it could not parse, `rejected_values` the NaN/absurd ones.
//! - A `udpin` link cannot send before the vehicle spoke (`NoPeerYet`).

use crate::frames::{Enu, YawEnu};
use crate::link::codec::{
    self, Attitude, CommandAck, CommandRequest, CommandResult, ControllerKind, Decoded,
    GlobalPosition, Heartbeat, LandedState, LocalPosition, MavCommand, MavMessage, ObstacleReport,
    SetpointLimits, StatusText, Target, TelemetryMessage, VehicleMode, AUTOPILOT_COMPONENT_ID,
};
use crate::link::connection::{self, Endpoint, EndpointError, MavConnection, OpenError};
use crate::link::frame::{GeoPoint, MissionFrame};
use mavlink::error::MessageReadError;
use mavlink::{AsyncMavConnection, MavHeader};
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use thiserror::Error;
use tokio::sync::{broadcast, watch, Mutex};
use tokio::task::JoinHandle;
use tokio::time::Instant;

/// ArduPilot's default SYSID_MYGCS: the id its GCS failsafe listens to.
pub const DEFAULT_OUR_SYSTEM_ID: u8 = 255;
/// MAV_COMP_ID_MISSIONPLANNER, what ground stations conventionally use.
pub const DEFAULT_OUR_COMPONENT_ID: u8 = 190;
pub const DEFAULT_COMMAND_TIMEOUT: Duration = Duration::from_secs(1);
pub const DEFAULT_COMMAND_ATTEMPTS: u32 = 3;
/// How long to wait for the final ack after IN_PROGRESS.
pub const DEFAULT_IN_PROGRESS_TIMEOUT: Duration = Duration::from_secs(10);
/// Three 1 Hz heartbeats: enough to see a mode change.
pub const DEFAULT_MODE_CHANGE_TIMEOUT: Duration = Duration::from_secs(3);
pub const DEFAULT_HEARTBEAT_PERIOD: Duration = Duration::from_secs(1);
pub const DEFAULT_STATUS_TEXT_CAPACITY: usize = 32;
/// Obstacles kept (latest report per obstacle id).
pub const MAX_TRACKED_OBSTACLES: usize = 64;
/// A heartbeat younger than this counts as "the vehicle is there now".
const FRESH_HEARTBEAT: Duration = Duration::from_millis(1500);
/// The reader wakes at least this often (UDP recv never returns by itself).
const READ_POLL: Duration = Duration::from_millis(250);
/// Pause after an I/O error so a dead TCP/serial link does not spin.
const IO_ERROR_BACKOFF: Duration = Duration::from_millis(100);
const ACK_CHANNEL_CAPACITY: usize = 32;

/// Everything that configures one vehicle's link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    /// "ugv" or "uav": named in every error.
    pub name: String,
    pub target_system_id: u8,
    pub target_component_id: u8,
    pub our_system_id: u8,
    pub our_component_id: u8,
    pub controller_kind: ControllerKind,
    pub limits: SetpointLimits,
    pub command_timeout: Duration,
    pub command_attempts: u32,
    pub in_progress_timeout: Duration,
    pub mode_change_timeout: Duration,
    pub heartbeat_period: Duration,
    pub open_timeout: Duration,
    pub status_text_capacity: usize,
}

impl LinkConfig {
    /// The defaults: we are system 255 / component 190, a GCS; commands go to
    /// the autopilot component 1, 1 s × 3 attempts.
    pub fn new(name: &str, target_system_id: u8, limits: SetpointLimits) -> LinkConfig {
        LinkConfig {
            name: name.to_string(),
            target_system_id,
            target_component_id: AUTOPILOT_COMPONENT_ID,
            our_system_id: DEFAULT_OUR_SYSTEM_ID,
            our_component_id: DEFAULT_OUR_COMPONENT_ID,
            controller_kind: ControllerKind::Gcs,
            limits,
            command_timeout: DEFAULT_COMMAND_TIMEOUT,
            command_attempts: DEFAULT_COMMAND_ATTEMPTS,
            in_progress_timeout: DEFAULT_IN_PROGRESS_TIMEOUT,
            mode_change_timeout: DEFAULT_MODE_CHANGE_TIMEOUT,
            heartbeat_period: DEFAULT_HEARTBEAT_PERIOD,
            open_timeout: connection::DEFAULT_OPEN_TIMEOUT,
            status_text_capacity: DEFAULT_STATUS_TEXT_CAPACITY,
        }
    }
}

/// A value with the time it arrived: the local monotonic time and, when the
/// vehicle stamped it (or any earlier message), the vehicle's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    pub value: T,
    pub received_at: Instant,
    pub vehicle_time_boot_ms: Option<u32>,
}

impl<T> Stamped<T> {
    /// Age at `now` (zero if `now` is earlier).
    pub fn age(&self, now: Instant) -> Duration {
        now.saturating_duration_since(self.received_at)
    }
}

/// What the link counted. `received` counts every parsed frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    pub received: u64,
    /// Decoded and applied to the telemetry.
    pub accepted: u64,
    /// Messages the controller does not use (and HEARTBEATs of non-autopilots).
    pub ignored: u64,
    /// Frames from a system id other than the vehicle's.
    pub dropped_unknown_sysid: u64,
    /// Valid-CRC frames rust-mavlink could not parse (bad enum values, ...).
    pub decode_errors: u64,
    /// Messages with NaN or absurd values, kept out of the telemetry.
    pub rejected_values: u64,
    /// COMMAND_ACKs addressed to another system.
    pub acks_for_others: u64,
    pub io_errors: u64,
    pub sent: u64,
    /// Sends that failed or went nowhere (udpin before the vehicle spoke).
    pub send_failures: u64,
}

/// The latest known state of one vehicle. `None`: not heard yet.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Telemetry {
    pub heartbeat: Option<Stamped<Heartbeat>>,
    /// The newest vehicle clock reading seen in any message (ms since boot).
    pub last_time_boot_ms: Option<u32>,
    pub local_position: Option<Stamped<LocalPosition>>,
    pub attitude: Option<Stamped<Attitude>>,
    pub global_position: Option<Stamped<GlobalPosition>>,
    /// GPS_GLOBAL_ORIGIN: where the vehicle's local NED frame starts.
    pub ekf_origin: Option<Stamped<GeoPoint>>,
    pub landed_state: Option<Stamped<LandedState>>,
    /// The newest STATUSTEXTs, oldest first.
    pub status_texts: VecDeque<Stamped<StatusText>>,
    /// The newest report per obstacle id.
    pub obstacles: Vec<Stamped<ObstacleReport>>,
    pub counters: LinkCounters,
}

impl Telemetry {
    pub fn mode(&self) -> Option<VehicleMode> {
        self.heartbeat.map(|h| h.value.mode)
    }
    pub fn armed(&self) -> Option<bool> {
        self.heartbeat.map(|h| h.value.armed)
    }
    pub fn heartbeat_age(&self, now: Instant) -> Option<Duration> {
        self.heartbeat.map(|h| h.age(now))
    }
    pub fn yaw_enu(&self) -> Option<YawEnu> {
        self.attitude.map(|a| a.value.yaw_ned.to_enu())
    }
    /// The vehicle's position in the mission frame: needs its EKF origin and
    /// a local position.
    pub fn position_in(&self, frame: &MissionFrame) -> Option<Enu> {
        let origin = self.ekf_origin?.value;
        let local = self.local_position?.value;
        Some(frame.local_to_mission(&origin, local.position_ned))
    }
    /// The vehicle's velocity in the mission frame (m/s).
    pub fn velocity_enu(&self) -> Option<Enu> {
        self.local_position.map(|p| p.value.velocity_ned.to_enu())
    }
    /// The newest STATUSTEXT received at or after `since`.
    pub fn status_text_since(&self, since: Instant) -> Option<&StatusText> {
        self.status_texts
            .iter()
            .rev()
            .find(|t| t.received_at >= since)
            .map(|t| &t.value)
    }
}

#[derive(Debug, Error)]
pub enum LinkError {
    #[error(transparent)]
    Endpoint(#[from] EndpointError),
    #[error("{vehicle}: {source}")]
    Open {
        vehicle: String,
        #[source]
        source: OpenError,
    },
    #[error("{vehicle}: {source}")]
    Encode {
        vehicle: String,
        #[source]
        source: codec::EncodeError,
    },
    #[error("{vehicle}: sending failed: {reason}")]
    Send { vehicle: String, reason: String },
    #[error("{vehicle}: cannot send yet: {endpoint} answers only a peer it has heard from; call wait_heartbeat first")]
    NoPeerYet { vehicle: String, endpoint: String },
    #[error(
        "{vehicle}: no HEARTBEAT within {timeout_s} s; check the connection and the system id"
    )]
    NoHeartbeat { vehicle: String, timeout_s: f64 },
    #[error("{vehicle} refused {command}: {result}; {hint}{status}")]
    Refused {
        vehicle: String,
        command: String,
        result: String,
        hint: &'static str,
        /// The vehicle's newest STATUSTEXT during the command, if any.
        status: String,
    },
    #[error("{vehicle} did not acknowledge {command} after {attempts} attempts of {timeout_s} s; is the link up and the system id right?")]
    NoAck {
        vehicle: String,
        command: String,
        attempts: u32,
        timeout_s: f64,
    },
    #[error("{vehicle} answered {command} with IN_PROGRESS but sent no final result within {timeout_s} s")]
    NoFinalAck {
        vehicle: String,
        command: String,
        timeout_s: f64,
    },
    #[error("{vehicle} accepted the mode change to {wanted} but its HEARTBEAT showed {seen} for {timeout_s} s")]
    ModeNotReached {
        vehicle: String,
        wanted: VehicleMode,
        seen: String,
        timeout_s: f64,
    },
    #[error("{vehicle} is a {vehicle_type:?} vehicle: {wanted} is not one of its modes")]
    WrongModeFamily {
        vehicle: String,
        wanted: VehicleMode,
        vehicle_type: codec::VehicleType,
    },
    #[error("{vehicle}: the link's reader stopped")]
    Closed { vehicle: String },
}

/// What a refusal probably means, by command (ArduPilot's usual causes).
fn refusal_hint(request: &CommandRequest) -> &'static str {
    match request {
        CommandRequest::Arm => "is it in GUIDED with an EKF origin?",
        CommandRequest::Disarm { .. } => "a flying copter refuses to disarm; land it first",
        CommandRequest::Takeoff { .. } => "it must be armed in GUIDED and on the ground",
        CommandRequest::SetMode(_) => {
            "does this firmware have that mode, and does it have a position estimate?"
        }
        CommandRequest::SetMessageInterval { .. } | CommandRequest::RequestMessage { .. } => {
            "this firmware may not produce that message"
        }
    }
}

/// Which way a frame went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TapDirection {
    Sent,
    Received,
}

/// Sees every frame the link sends or receives (for the run's `.tlog`).
pub type FrameTap = Arc<dyn Fn(TapDirection, &MavHeader, &MavMessage) + Send + Sync>;

struct Inner {
    config: LinkConfig,
    tap: Option<FrameTap>,
    /// "ugv (sysid 1)": how errors name the vehicle.
    who: String,
    endpoint: Endpoint,
    connection: MavConnection,
    telemetry: watch::Sender<Telemetry>,
    acks: broadcast::Sender<CommandAck>,
    /// One command in flight at a time: acks carry only the command id.
    command_turn: Mutex<()>,
}

impl Inner {
    fn header(&self) -> MavHeader {
        MavHeader {
            system_id: u32::from(self.config.our_system_id),
            component_id: self.config.our_component_id,
            sequence: 0,
        }
    }

    fn target(&self) -> Target {
        Target {
            system_id: self.config.target_system_id,
            component_id: self.config.target_component_id,
        }
    }

    async fn send(&self, msg: &MavMessage) -> Result<(), LinkError> {
        let result = self.connection.send(&self.header(), msg).await;
        let sent = matches!(result, Ok(n) if n > 0);
        if let (true, Some(tap)) = (sent, &self.tap) {
            tap(TapDirection::Sent, &self.header(), msg);
        }
        self.telemetry.send_modify(|t| {
            if sent {
                t.counters.sent += 1;
            } else {
                t.counters.send_failures += 1;
            }
        });
        match result {
            Ok(0) => Err(LinkError::NoPeerYet {
                vehicle: self.who.clone(),
                endpoint: self.endpoint.to_string(),
            }),
            Ok(_) => Ok(()),
            Err(e) => Err(LinkError::Send {
                vehicle: self.who.clone(),
                reason: e.to_string(),
            }),
        }
    }

    fn encode_error(&self, source: codec::EncodeError) -> LinkError {
        LinkError::Encode {
            vehicle: self.who.clone(),
            source,
        }
    }

    /// Applies one frame to the telemetry (and forwards acks).
    fn handle(&self, header: MavHeader, msg: &MavMessage, now: Instant) {
        let decoded = if header.system_id == u32::from(self.config.target_system_id) {
            Some(codec::decode(msg))
        } else {
            None
        };
        let mut ack = None;
        let capacity = self.config.status_text_capacity.max(1);
        let our_system_id = self.config.our_system_id;
        self.telemetry.send_modify(|t| {
            t.counters.received += 1;
            let decoded = match decoded {
                None => {
                    t.counters.dropped_unknown_sysid += 1;
                    return;
                }
                Some(Err(e)) => {
                    tracing::debug!(error = %e, "dropped a message");
                    t.counters.rejected_values += 1;
                    return;
                }
                Some(Ok(None)) => {
                    t.counters.ignored += 1;
                    return;
                }
                Some(Ok(Some(d))) => d,
            };
            // Messages without a clock of their own carry the newest one seen.
            let latest = t.last_time_boot_ms;
            match decoded {
                Decoded::Heartbeat(hb) => {
                    if hb.autopilot == codec::Autopilot::Invalid {
                        t.counters.ignored += 1;
                        return;
                    }
                    t.heartbeat = Some(stamped(hb, now, latest));
                }
                Decoded::LocalPosition(p) => {
                    t.last_time_boot_ms = Some(p.time_boot_ms);
                    t.local_position = Some(stamped(p, now, Some(p.time_boot_ms)));
                }
                Decoded::Attitude(a) => {
                    t.last_time_boot_ms = Some(a.time_boot_ms);
                    t.attitude = Some(stamped(a, now, Some(a.time_boot_ms)));
                }
                Decoded::GlobalPosition(g) => {
                    t.last_time_boot_ms = Some(g.time_boot_ms);
                    t.global_position = Some(stamped(g, now, Some(g.time_boot_ms)));
                }
                Decoded::EkfOrigin(o) => t.ekf_origin = Some(stamped(o, now, latest)),
                Decoded::LandedState(l) => t.landed_state = Some(stamped(l, now, latest)),
                Decoded::CommandAck(a) => {
                    if a.target_system.is_some_and(|id| id != our_system_id) {
                        t.counters.acks_for_others += 1;
                        return;
                    }
                    ack = Some(a);
                }
                Decoded::StatusText(s) => {
                    tracing::info!(text = %s.text, "vehicle says");
                    if t.status_texts.len() >= capacity {
                        t.status_texts.pop_front();
                    }
                    t.status_texts.push_back(stamped(s, now, latest));
                }
                Decoded::Obstacle(o) => {
                    t.last_time_boot_ms = Some(o.time_boot_ms);
                    let report = stamped(o, now, Some(o.time_boot_ms));
                    if let Some(old) = t
                        .obstacles
                        .iter_mut()
                        .find(|r| r.value.obstacle_id == o.obstacle_id)
                    {
                        *old = report;
                    } else {
                        if t.obstacles.len() >= MAX_TRACKED_OBSTACLES {
                            t.obstacles.remove(0);
                        }
                        t.obstacles.push(report);
                    }
                }
            }
            t.counters.accepted += 1;
        });
        if let Some(a) = ack {
            // No subscriber means no command waits for it: nothing to do.
            let _ = self.acks.send(a);
        }
    }
}

fn stamped<T>(value: T, received_at: Instant, vehicle_time_boot_ms: Option<u32>) -> Stamped<T> {
    Stamped {
        value,
        received_at,
        vehicle_time_boot_ms,
    }
}

async fn read_loop(inner: Arc<Inner>) {
    loop {
        match tokio::time::timeout(READ_POLL, inner.connection.try_recv()).await {
            Err(_) => continue,
            Ok(Ok((header, msg))) => {
                if let Some(tap) = &inner.tap {
                    tap(TapDirection::Received, &header, &msg);
                }
                inner.handle(header, &msg, Instant::now())
            }
            Ok(Err(MessageReadError::Parse(e))) => {
                tracing::debug!(error = %e, vehicle = %inner.who, "undecodable frame");
                inner
                    .telemetry
                    .send_modify(|t| t.counters.decode_errors += 1);
            }
            Ok(Err(MessageReadError::Io(e))) => {
                tracing::warn!(error = %e, vehicle = %inner.who, "link read error");
                inner.telemetry.send_modify(|t| t.counters.io_errors += 1);
                tokio::time::sleep(IO_ERROR_BACKOFF).await;
            }
        }
    }
}

async fn heartbeat_loop(inner: Arc<Inner>) {
    let mut tick = tokio::time::interval(inner.config.heartbeat_period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let msg = codec::encode_controller_heartbeat(inner.config.controller_kind);
    loop {
        tick.tick().await;
        // Counted as a send failure; a udpin link cannot send until it heard.
        let _ = inner.send(&msg).await;
    }
}

/// The link to one vehicle. Dropping it stops its tasks.
pub struct VehicleLink {
    inner: Arc<Inner>,
    telemetry: watch::Receiver<Telemetry>,
    local_addr: Option<SocketAddr>,
    reader: JoinHandle<()>,
    heartbeat: JoinHandle<()>,
}

impl Drop for VehicleLink {
    fn drop(&mut self) {
        self.reader.abort();
        self.heartbeat.abort();
    }
}

enum AckOutcome {
    Final(CommandResult),
    TimedOut,
    InProgressTimedOut,
}

impl VehicleLink {
    /// Opens `endpoint` and starts the reader and the 1 Hz heartbeat, with
    /// the default timeouts. `limits` bound every setpoint.
    pub async fn connect(
        endpoint: &Endpoint,
        name: &str,
        target_system_id: u8,
        our_system_id: u8,
        our_component_id: u8,
        limits: SetpointLimits,
    ) -> Result<VehicleLink, LinkError> {
        let mut config = LinkConfig::new(name, target_system_id, limits);
        config.our_system_id = our_system_id;
        config.our_component_id = our_component_id;
        VehicleLink::connect_with(endpoint, config).await
    }

    /// Opens `endpoint` with a full configuration.
    pub async fn connect_with(
        endpoint: &Endpoint,
        config: LinkConfig,
    ) -> Result<VehicleLink, LinkError> {
        VehicleLink::connect_tapped(endpoint, config, None).await
    }

    /// Opens `endpoint`; `tap` sees every frame sent and received.
    pub async fn connect_tapped(
        endpoint: &Endpoint,
        config: LinkConfig,
        tap: Option<FrameTap>,
    ) -> Result<VehicleLink, LinkError> {
        let who = format!("{} (sysid {})", config.name, config.target_system_id);
        let opened = connection::open(endpoint, config.open_timeout)
            .await
            .map_err(|source| LinkError::Open {
                vehicle: who.clone(),
                source,
            })?;
        let (telemetry_tx, telemetry_rx) = watch::channel(Telemetry::default());
        let (acks, _) = broadcast::channel(ACK_CHANNEL_CAPACITY);
        let inner = Arc::new(Inner {
            config,
            tap,
            who,
            endpoint: endpoint.clone(),
            connection: opened.connection,
            telemetry: telemetry_tx,
            acks,
            command_turn: Mutex::new(()),
        });
        let reader = tokio::spawn(read_loop(inner.clone()));
        let heartbeat = tokio::spawn(heartbeat_loop(inner.clone()));
        Ok(VehicleLink {
            inner,
            telemetry: telemetry_rx,
            local_addr: opened.local_addr,
            reader,
            heartbeat,
        })
    }

    /// "ugv (sysid 1)".
    pub fn name(&self) -> &str {
        &self.inner.who
    }

    pub fn config(&self) -> &LinkConfig {
        &self.inner.config
    }

    /// The bound address of a `udpin` link (to learn an ephemeral port).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.local_addr
    }

    /// A copy of the current telemetry.
    pub fn telemetry(&self) -> Telemetry {
        self.telemetry.borrow().clone()
    }

    /// A receiver that sees every telemetry update.
    pub fn subscribe(&self) -> watch::Receiver<Telemetry> {
        self.telemetry.clone()
    }

    /// Waits until `ready` holds for the telemetry, at most `timeout`.
    /// `None` when it timed out.
    pub async fn wait_for(
        &self,
        timeout: Duration,
        ready: impl FnMut(&Telemetry) -> bool,
    ) -> Option<Telemetry> {
        let mut rx = self.telemetry.clone();
        let waited = tokio::time::timeout(timeout, rx.wait_for(ready)).await;
        match waited {
            Ok(Ok(t)) => Some(t.clone()),
            _ => None,
        }
    }

    /// Returns the vehicle's heartbeat once it is fresh (younger than 1.5 s),
    /// waiting at most `timeout` for it.
    pub async fn wait_heartbeat(&self, timeout: Duration) -> Result<Heartbeat, LinkError> {
        let start = Instant::now();
        let fresh_after = start.checked_sub(FRESH_HEARTBEAT).unwrap_or(start);
        self.wait_for(timeout, |t| {
            t.heartbeat.is_some_and(|h| h.received_at >= fresh_after)
        })
        .await
        .and_then(|t| t.heartbeat.map(|h| h.value))
        .ok_or_else(|| LinkError::NoHeartbeat {
            vehicle: self.inner.who.clone(),
            timeout_s: timeout.as_secs_f64(),
        })
    }

    /// Sends a COMMAND_LONG and checks its COMMAND_ACK: Ok only for ACCEPTED
    /// (directly or after IN_PROGRESS). Retries a lost command or ack
    /// `command_attempts` times, `command_timeout` each.
    pub async fn command_long(&self, request: CommandRequest) -> Result<(), LinkError> {
        let inner = &self.inner;
        let _turn = inner.command_turn.lock().await;
        let command = request.command();
        let start = Instant::now();
        let mut acks = inner.acks.subscribe();
        let attempts = inner.config.command_attempts.max(1);
        for attempt in 0..attempts {
            let confirmation = u8::try_from(attempt).unwrap_or(u8::MAX);
            let msg =
                codec::encode_command(inner.target(), &request, confirmation, &inner.config.limits)
                    .map_err(|e| inner.encode_error(e))?;
            inner.send(&msg).await?;
            match self.wait_ack(&mut acks, command).await? {
                AckOutcome::Final(CommandResult::Accepted) => return Ok(()),
                AckOutcome::Final(result) => {
                    let status = self
                        .telemetry
                        .borrow()
                        .status_text_since(start)
                        .map(|s| format!(" (it said: {:?})", s.text))
                        .unwrap_or_default();
                    return Err(LinkError::Refused {
                        vehicle: inner.who.clone(),
                        command: command.name(),
                        result: result.name(),
                        hint: refusal_hint(&request),
                        status,
                    });
                }
                AckOutcome::InProgressTimedOut => {
                    return Err(LinkError::NoFinalAck {
                        vehicle: inner.who.clone(),
                        command: command.name(),
                        timeout_s: inner.config.in_progress_timeout.as_secs_f64(),
                    })
                }
                AckOutcome::TimedOut => {
                    tracing::debug!(vehicle = %inner.who, command = %command.name(), attempt, "no ack yet");
                }
            }
        }
        Err(LinkError::NoAck {
            vehicle: inner.who.clone(),
            command: command.name(),
            attempts,
            timeout_s: inner.config.command_timeout.as_secs_f64(),
        })
    }

    async fn wait_ack(
        &self,
        acks: &mut broadcast::Receiver<CommandAck>,
        command: MavCommand,
    ) -> Result<AckOutcome, LinkError> {
        let mut deadline = Instant::now() + self.inner.config.command_timeout;
        let mut in_progress = false;
        loop {
            match tokio::time::timeout_at(deadline, acks.recv()).await {
                Err(_) if in_progress => return Ok(AckOutcome::InProgressTimedOut),
                Err(_) => return Ok(AckOutcome::TimedOut),
                Ok(Err(broadcast::error::RecvError::Lagged(_))) => continue,
                Ok(Err(broadcast::error::RecvError::Closed)) => {
                    return Err(LinkError::Closed {
                        vehicle: self.inner.who.clone(),
                    })
                }
                Ok(Ok(ack)) if ack.command != command => continue,
                Ok(Ok(ack)) if ack.result == CommandResult::InProgress => {
                    in_progress = true;
                    deadline = Instant::now() + self.inner.config.in_progress_timeout;
                }
                Ok(Ok(ack)) => return Ok(AckOutcome::Final(ack.result)),
            }
        }
    }

    pub async fn arm(&self) -> Result<(), LinkError> {
        self.command_long(CommandRequest::Arm).await
    }

    pub async fn disarm(&self) -> Result<(), LinkError> {
        self.command_long(CommandRequest::Disarm { force: false })
            .await
    }

    /// ArduCopter: climb to `altitude_m` above home (armed, GUIDED).
    pub async fn takeoff(&self, altitude_m: f64) -> Result<(), LinkError> {
        self.command_long(CommandRequest::Takeoff { altitude_m })
            .await
    }

    /// Asks the vehicle to stream `message` at `rate_hz`.
    pub async fn request_message_interval(
        &self,
        message: TelemetryMessage,
        rate_hz: f64,
    ) -> Result<(), LinkError> {
        self.command_long(CommandRequest::SetMessageInterval { message, rate_hz })
            .await
    }

    /// Asks the vehicle to send `message` once (e.g. GPS_GLOBAL_ORIGIN).
    pub async fn request_message(&self, message: TelemetryMessage) -> Result<(), LinkError> {
        self.command_long(CommandRequest::RequestMessage { message })
            .await
    }

    /// Changes the flight mode and waits until the HEARTBEAT shows it.
    pub async fn set_mode(&self, mode: impl Into<VehicleMode>) -> Result<(), LinkError> {
        let mode = mode.into();
        if let Some(hb) = self.telemetry.borrow().heartbeat {
            if !mode.fits(hb.value.vehicle_type) {
                return Err(LinkError::WrongModeFamily {
                    vehicle: self.inner.who.clone(),
                    wanted: mode,
                    vehicle_type: hb.value.vehicle_type,
                });
            }
        }
        self.command_long(CommandRequest::SetMode(mode)).await?;
        let timeout = self.inner.config.mode_change_timeout;
        if self
            .wait_for(timeout, |t| t.mode() == Some(mode))
            .await
            .is_some()
        {
            return Ok(());
        }
        Err(LinkError::ModeNotReached {
            vehicle: self.inner.who.clone(),
            wanted: mode,
            seen: self
                .telemetry()
                .mode()
                .map_or_else(|| "no mode".to_string(), |m| m.to_string()),
            timeout_s: timeout.as_secs_f64(),
        })
    }

    /// The UGV setpoint: forward speed (m/s) and turn rate ω (rad/s, ENU,
    /// counter-clockwise positive). Refused beyond the limits.
    pub async fn send_ugv_setpoint(
        &self,
        speed_mps: f64,
        turn_rate_radps: f64,
    ) -> Result<(), LinkError> {
        let msg = codec::encode_ugv_setpoint(
            self.inner.target(),
            speed_mps,
            turn_rate_radps,
            &self.inner.config.limits,
        )
        .map_err(|e| self.inner.encode_error(e))?;
        self.inner.send(&msg).await
    }

    /// The UAV setpoint: velocity in the mission ENU frame (m/s) and yaw rate
    /// (rad/s, ENU). Refused beyond the limits.
    pub async fn send_uav_velocity(
        &self,
        velocity: Enu,
        yaw_rate_enu_radps: f64,
    ) -> Result<(), LinkError> {
        let msg = codec::encode_uav_velocity(
            self.inner.target(),
            velocity,
            yaw_rate_enu_radps,
            &self.inner.config.limits,
        )
        .map_err(|e| self.inner.encode_error(e))?;
        self.inner.send(&msg).await
    }
}
