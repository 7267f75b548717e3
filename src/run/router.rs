//! The router: the operator's ground stations beside tandem, as
//! mavlink-router would put them.
//!
//! In: every frame a vehicle or the perception source sent (raw, as it
//! came), every frame a ground station sent, and tandem's own frames for
//! the ground stations. Out: each vehicle frame to every ground station
//! unchanged (signature and all); each ground-station frame to the vehicle
//! it addresses (`target_system`; none or 0: both vehicles; tandem's own
//! system: nobody, the supervisor takes it), unchanged; and every
//! ground-station frame to the supervisor ([`GcsFrame`]).
//!
//! Forwarding never holds up the control loop: each ground station has a
//! writer task behind a bounded queue ([`GCS_QUEUE_CAPACITY`]), the vehicle
//! readers only `try_send` into it, and a full queue (a slow or absent
//! ground station) costs a counted drop, never a wait. Frames between two
//! ground stations are not forwarded (each talks to the vehicles, not to
//! the other). A ground station's stream-rate requests (REQUEST_DATA_STREAM,
//! MAV_CMD_SET_MESSAGE_INTERVAL) are not forwarded either: the rates are
//! the ones tandem flies on, and it asks for GLOBAL_POSITION_INT for the
//! ground stations' map (counted as `filtered`).

use crate::link::codec::MavMessage;
use crate::link::connection::{self, Endpoint, MavConnection};
use crate::report::summary::GcsCounts;
use mavlink::{AsyncMavConnection, MAVLinkMessageRaw, MavHeader, Message};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::time::Instant;

/// Frames waiting for one ground station's writer.
pub const GCS_QUEUE_CAPACITY: usize = 512;
/// Latency samples kept (one per forwarded frame, up to this many).
const MAX_LATENCY_SAMPLES: usize = 1 << 20;
const READ_POLL: Duration = Duration::from_millis(250);
const IO_ERROR_BACKOFF: Duration = Duration::from_millis(100);

/// A frame for a ground station.
enum Outgoing {
    /// A vehicle's frame as it came, and when it came.
    Forward { raw: MAVLinkMessageRaw, at: Instant },
    /// One of tandem's own.
    Own { header: MavHeader, msg: MavMessage },
}

/// A ground station's frame, for the supervisor.
pub struct GcsFrame {
    pub header: MavHeader,
    pub msg: MavMessage,
}

/// Where a ground station's frames go: the vehicle links by system id.
#[derive(Clone)]
pub struct VehicleRoutes {
    /// (system id, connection) of each vehicle link.
    pub links: Vec<(u8, Arc<MavConnection>)>,
    /// tandem's own system id: frames to it go to the supervisor only.
    pub our_system_id: u8,
}

/// A ground station's request that would change the rates of the streams
/// tandem flies on (ground stations ask for their own on connecting):
/// tandem owns the rates, and asks for GLOBAL_POSITION_INT for their map.
fn sets_stream_rates(msg: &MavMessage) -> bool {
    #[allow(deprecated)] // REQUEST_DATA_STREAM: superseded, still what ground stations send
    match msg {
        MavMessage::REQUEST_DATA_STREAM(_) => true,
        MavMessage::COMMAND_LONG(c) => {
            c.command == mavlink::dialects::ardupilotmega::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
        }
        MavMessage::COMMAND_INT(c) => {
            c.command == mavlink::dialects::ardupilotmega::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
        }
        _ => false,
    }
}

#[derive(Default)]
struct Counters {
    filtered: AtomicU64,
    forwarded_to_gcs: AtomicU64,
    forwarded_to_vehicles: AtomicU64,
    dropped: AtomicU64,
    received: AtomicU64,
}

/// The ground stations of a run: their queues, writers and readers.
pub struct Router {
    queues: Vec<mpsc::Sender<Outgoing>>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    counters: Arc<Counters>,
    latency_s: Arc<Mutex<Vec<f32>>>,
    connections: Vec<Arc<MavConnection>>,
}

/// The vehicle readers' handle: forwards what they hear.
#[derive(Clone)]
pub struct Fanout {
    queues: Vec<mpsc::Sender<Outgoing>>,
    counters: Arc<Counters>,
}

impl Fanout {
    /// No ground stations.
    pub fn none() -> Fanout {
        Fanout {
            queues: Vec::new(),
            counters: Arc::default(),
        }
    }

    /// A vehicle's frame, just received at `at`, to every ground station.
    pub fn forward(&self, raw: &MAVLinkMessageRaw, at: Instant) {
        for q in &self.queues {
            let out = Outgoing::Forward {
                raw: copy_raw(raw),
                at,
            };
            match q.try_send(out) {
                Ok(()) => self
                    .counters
                    .forwarded_to_gcs
                    .fetch_add(1, Ordering::Relaxed),
                Err(_) => self.counters.dropped.fetch_add(1, Ordering::Relaxed),
            };
        }
    }
}

/// A raw frame copied (each version's buffer is `Copy`; the enum is not).
fn copy_raw(raw: &MAVLinkMessageRaw) -> MAVLinkMessageRaw {
    match raw {
        MAVLinkMessageRaw::V1(r) => MAVLinkMessageRaw::V1(*r),
        MAVLinkMessageRaw::V2(r) => MAVLinkMessageRaw::V2(*r),
    }
}

impl Router {
    /// Opens each ground station's endpoint (first, so that a wrong one
    /// fails the run before the vehicles are touched) and starts its
    /// writer; [`Router::listen`] starts its reader once the vehicle links
    /// are open.
    pub async fn open(endpoints: &[Endpoint]) -> Result<Router, connection::OpenError> {
        let counters = Arc::new(Counters::default());
        let latency_s = Arc::new(Mutex::new(Vec::new()));
        let mut queues = Vec::new();
        let mut tasks = Vec::new();
        let mut connections = Vec::new();
        for endpoint in endpoints {
            let opened = connection::open(endpoint, connection::DEFAULT_OPEN_TIMEOUT).await?;
            let conn = Arc::new(opened.connection);
            let (tx, rx) = mpsc::channel(GCS_QUEUE_CAPACITY);
            queues.push(tx);
            tasks.push(tokio::spawn(write_loop(
                conn.clone(),
                rx,
                latency_s.clone(),
            )));
            connections.push(conn);
        }
        Ok(Router {
            queues,
            tasks,
            counters,
            latency_s,
            connections,
        })
    }

    /// Starts each ground station's reader: its frames to `routes` and,
    /// for the supervisor, to `to_supervisor`.
    pub fn listen(&mut self, routes: VehicleRoutes, to_supervisor: mpsc::Sender<GcsFrame>) {
        for conn in &self.connections {
            self.tasks.push(tokio::spawn(read_loop(
                conn.clone(),
                routes.clone(),
                to_supervisor.clone(),
                self.counters.clone(),
            )));
        }
    }

    /// The handle the vehicle readers forward with.
    pub fn fanout(&self) -> Fanout {
        Fanout {
            queues: self.queues.clone(),
            counters: self.counters.clone(),
        }
    }

    /// Whether any ground station is attached.
    pub fn attached(&self) -> bool {
        !self.queues.is_empty()
    }

    /// One of tandem's frames to every ground station; false when a queue
    /// was full.
    pub fn show(&self, header: MavHeader, msg: &MavMessage) -> bool {
        let mut all = true;
        for q in &self.queues {
            let out = Outgoing::Own {
                header,
                msg: msg.clone(),
            };
            if q.try_send(out).is_err() {
                self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                all = false;
            }
        }
        all
    }

    /// The figures so far (the shell counts what tandem showed).
    pub fn counts(&self) -> GcsCounts {
        let c = &self.counters;
        let mut samples = self.latency_s.lock().map(|v| v.clone()).unwrap_or_default();
        samples.sort_by(f32::total_cmp);
        let pct = |p: f64| -> Option<f64> {
            (!samples.is_empty()).then(|| {
                let i = ((samples.len() - 1) as f64 * p).round() as usize;
                f64::from(samples[i]) * 1000.0
            })
        };
        GcsCounts {
            endpoints: self.queues.len() as u64,
            received: c.received.load(Ordering::Relaxed),
            forwarded_to_gcs: c.forwarded_to_gcs.load(Ordering::Relaxed),
            forwarded_to_vehicles: c.forwarded_to_vehicles.load(Ordering::Relaxed),
            dropped: c.dropped.load(Ordering::Relaxed),
            filtered: c.filtered.load(Ordering::Relaxed),
            latency_p50_ms: pct(0.5),
            latency_p99_ms: pct(0.99),
            ..GcsCounts::default()
        }
    }
}

impl Drop for Router {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// One ground station's writer: its queue to its link, each forwarded
/// frame's time from the vehicle's link to this one kept.
async fn write_loop(
    conn: Arc<MavConnection>,
    mut rx: mpsc::Receiver<Outgoing>,
    latency_s: Arc<Mutex<Vec<f32>>>,
) {
    let mut sequence: u8 = 0;
    while let Some(out) = rx.recv().await {
        match out {
            Outgoing::Forward { raw, at } => {
                if conn.send_raw(&raw).await.is_ok() {
                    if let Ok(mut v) = latency_s.lock() {
                        if v.len() < MAX_LATENCY_SAMPLES {
                            v.push(at.elapsed().as_secs_f32());
                        }
                    }
                }
            }
            Outgoing::Own { header, msg } => {
                // tandem's own frames on this link count their own sequence.
                let header = MavHeader { sequence, ..header };
                sequence = sequence.wrapping_add(1);
                let _ = conn.send(&header, &msg).await;
            }
        }
    }
}

/// One ground station's reader: each frame to the vehicle it addresses,
/// and to the supervisor.
async fn read_loop(
    conn: Arc<MavConnection>,
    routes: VehicleRoutes,
    to_supervisor: mpsc::Sender<GcsFrame>,
    counters: Arc<Counters>,
) {
    loop {
        let raw = match tokio::time::timeout(READ_POLL, conn.recv_raw()).await {
            Err(_) => continue,
            Ok(Ok(raw)) => raw,
            Ok(Err(mavlink::error::MessageReadError::Io(e))) => {
                tracing::debug!(error = %e, "ground station read error");
                tokio::time::sleep(IO_ERROR_BACKOFF).await;
                continue;
            }
            Ok(Err(_)) => continue,
        };
        counters.received.fetch_add(1, Ordering::Relaxed);
        let header = MavHeader {
            system_id: raw.system_id(),
            component_id: raw.component_id(),
            sequence: raw.sequence(),
        };
        let msg = MavMessage::parse(raw.version(), raw.message_id(), raw.payload()).ok();
        let target = msg.as_ref().and_then(|m| m.target_system_id()).unwrap_or(0);
        if msg.as_ref().is_some_and(sets_stream_rates) {
            counters.filtered.fetch_add(1, Ordering::Relaxed);
        } else if target != routes.our_system_id {
            for (id, link) in &routes.links {
                if (target == 0 || target == *id) && link.send_raw(&raw).await.is_ok() {
                    counters
                        .forwarded_to_vehicles
                        .fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        if let Some(msg) = msg {
            // The supervisor reads at its own pace; a full channel costs it
            // this frame, never the forwarding.
            let _ = to_supervisor.try_send(GcsFrame { header, msg });
        }
    }
}
