//! The runner: the thin async loop around the [`Supervisor`] that flies a
//! mission against MAVLink vehicles — real ArduPilot ones, the firmware's
//! SITL, or `tandem-sitl` over UDP.
//!
//! In: a mission, the vehicles' endpoints (and a perception source's), a
//! shutdown channel (Ctrl-C, SIGTERM, SIGHUP). Out: the run ([`SimRun`]:
//! summary, arcs, obstacles) and one [`Row`] per control step.
//!
//! The loop only moves bytes and timers: it reads every link into one
//! channel, feeds each frame to the supervisor stamped with the vehicles'
//! time, sends what the supervisor asks, and wakes it at its next deadline.
//! Time is the vehicles' ([`VehicleClock`]): their `time_boot_ms`, so a
//! SITL at N× real time is flown at N× with every period, timeout and
//! phase duration in its time. What is done with each action (counts,
//! records, the `.tlog`, written by a task of its own through a channel) is
//! the [`super::shell`]'s, shared with lockstep.
//!
//! Signing ([`crate::link::signing`]): with a key every frame sent is
//! signed, and each link's reader checks every frame heard before it is
//! decoded; a refused frame reaches the supervisor only as
//! [`Input::Refused`] and is counted per link in the summary's
//! `link.signing`.

use super::shell::{EventLog, Shell, TlogFrame, TlogOut, Todo};
use crate::executor::outcome::Signal;
use crate::link::clock::VehicleClock;
use crate::link::codec::MavMessage;
use crate::link::connection::{self, Endpoint, MavConnection, OpenError};
use crate::link::signing::{LinkSigner, Refusal, SigningSetup};
use crate::mission::Mission;
use crate::report::record::{Row, SimRun};
use crate::report::summary::{GcsCounts, SigningCounts};
use crate::run::lockstep::SimOptions;
use crate::run::router::{Fanout, GcsFrame, Router, VehicleRoutes};
use crate::supervisor::{Input, LinkId, RunEnd, StartError, Supervisor, SupervisorConfig};
use mavlink::error::MessageReadError;
use mavlink::{AsyncMavConnection, MAVLinkMessageRaw, MavHeader, Message};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::time::Instant;

/// Why a run could not start (once it has started, problems end it with a
/// summary instead).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{link}: {source}")]
    Open {
        link: &'static str,
        #[source]
        source: OpenError,
    },
    #[error(transparent)]
    Start(#[from] StartError),
    #[error("cannot write the telemetry log {0}")]
    Tlog(String),
    #[error("the built-in SITL could not start: {0}")]
    Sitl(String),
    #[error("the run did not finish within {0:.0} s of wall time")]
    WallClock(f64),
}

/// How to reach the vehicles.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// `None` for `tandem identify`, which flies the UAV alone.
    pub ugv: Option<Endpoint>,
    pub uav: Endpoint,
    /// A perception source (companion computer) on its own connection.
    pub perception: Option<Endpoint>,
    /// The operator's ground stations (`--gcs`, `[gcs] endpoints`).
    pub gcs: Vec<Endpoint>,
    pub supervisor: SupervisorConfig,
    /// Write every frame sent and received here (`.tlog`, timestamps in
    /// vehicle time since the run started).
    pub tlog: Option<std::path::PathBuf>,
    /// Give up after this much wall time (s): a guard for tests and CI.
    pub max_wall_s: Option<f64>,
    /// MAVLink 2 signing of every link; `None`: unsigned.
    pub signing: Option<SigningSetup>,
    /// Told once, when the mission starts, the clock source's boot time of
    /// that instant (s): an in-process simulator starts its world's mission
    /// clock with it.
    pub on_mission_start: Option<MissionStartHook>,
}

/// Called once with the vehicles' boot time (s) at which the mission started.
#[derive(Clone)]
pub struct MissionStartHook(pub Arc<dyn Fn(f64) + Send + Sync>);

impl std::fmt::Debug for MissionStartHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MissionStartHook")
    }
}

impl RunOptions {
    pub fn new(ugv: Endpoint, uav: Endpoint) -> RunOptions {
        RunOptions {
            ugv: Some(ugv),
            uav,
            perception: None,
            gcs: Vec::new(),
            supervisor: SupervisorConfig::default(),
            tlog: None,
            max_wall_s: None,
            signing: None,
            on_mission_start: None,
        }
    }
}

/// Signals to stop, as they come (the CLI's Ctrl-C / SIGTERM / SIGHUP).
pub struct Shutdown(
    mpsc::UnboundedReceiver<Signal>,
    /// Held so that a run nobody stops never sees the channel closed.
    #[allow(dead_code)]
    Option<mpsc::UnboundedSender<Signal>>,
);

impl Shutdown {
    /// A channel: send a signal into the sender to stop the run.
    pub fn channel() -> (mpsc::UnboundedSender<Signal>, Shutdown) {
        let (tx, rx) = mpsc::unbounded_channel();
        (tx, Shutdown(rx, None))
    }

    /// A run nobody stops.
    pub fn never() -> Shutdown {
        let (tx, rx) = mpsc::unbounded_channel();
        // Keep the sender so the channel never reports closed.
        Shutdown(rx, Some(tx))
    }

    async fn next(&mut self) -> Signal {
        match self.0.recv().await {
            Some(s) => s,
            None => std::future::pending().await,
        }
    }
}

/// The reader wakes at least this often (UDP recv never returns by itself).
const READ_POLL: Duration = Duration::from_millis(250);
/// Pause after an I/O error so a dead TCP/serial link does not spin.
const IO_ERROR_BACKOFF: Duration = Duration::from_millis(100);
/// The loop wakes at least this often (wall), whatever the deadline says.
const MAX_SLEEP: Duration = Duration::from_millis(100);
const INCOMING_CAPACITY: usize = 4096;
/// Ground-station frames waiting for the supervisor.
const GCS_TO_SUPERVISOR_CAPACITY: usize = 1024;

// Frames by value: each is carried once; a box would allocate per frame.
#[allow(clippy::large_enum_variant)]
enum Incoming {
    Frame {
        link: LinkId,
        header: MavHeader,
        msg: MavMessage,
        at: Instant,
        /// Its signature was verified with our key.
        verified: bool,
        /// The frame as it came, signature and all, when it was signed: the
        /// `.tlog` keeps what crossed the link.
        signed_raw: Option<Vec<u8>>,
    },
    Undecodable {
        link: LinkId,
    },
    /// Signing refused a frame.
    Refused {
        link: LinkId,
        refusal: Refusal,
    },
}

struct Link {
    id: LinkId,
    connection: Arc<MavConnection>,
    signer: Option<Arc<LinkSigner>>,
    reader: tokio::task::JoinHandle<()>,
}

/// Signing link ids of tandem's links (any distinct values do).
fn signing_link_id(id: LinkId) -> u8 {
    match id {
        LinkId::Ugv => 0,
        LinkId::Uav => 1,
        LinkId::Perception => 2,
        LinkId::Gcs => 3,
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.reader.abort();
    }
}

async fn read_loop(
    id: LinkId,
    conn: Arc<MavConnection>,
    signer: Option<Arc<LinkSigner>>,
    tx: mpsc::Sender<Incoming>,
    fanout: Fanout,
) {
    loop {
        let incoming = match tokio::time::timeout(READ_POLL, conn.recv_raw()).await {
            Err(_) => continue,
            Ok(Ok(raw)) => {
                let at = Instant::now();
                // To the ground stations first, as it came: they judge its
                // signature themselves.
                fanout.forward(&raw, at);
                match signer.as_ref().map_or(Ok(false), |s| s.check(&raw)) {
                    Err(refusal) => Incoming::Refused { link: id, refusal },
                    Ok(verified) => match parse(&raw) {
                        Ok((header, msg)) => Incoming::Frame {
                            link: id,
                            header,
                            msg,
                            at,
                            verified,
                            signed_raw: verified.then(|| frame_bytes(&raw).to_vec()),
                        },
                        Err(e) => {
                            tracing::debug!(error = %e, link = ?id, "undecodable frame");
                            Incoming::Undecodable { link: id }
                        }
                    },
                }
            }
            Ok(Err(MessageReadError::Parse(e))) => {
                tracing::debug!(error = %e, link = ?id, "undecodable frame");
                Incoming::Undecodable { link: id }
            }
            Ok(Err(MessageReadError::Io(e))) => {
                tracing::warn!(error = %e, link = ?id, "link read error");
                tokio::time::sleep(IO_ERROR_BACKOFF).await;
                continue;
            }
        };
        if tx.send(incoming).await.is_err() {
            return;
        }
    }
}

/// A raw frame's bytes as they cross the link.
fn frame_bytes(raw: &MAVLinkMessageRaw) -> &[u8] {
    match raw {
        MAVLinkMessageRaw::V1(r) => r.raw_bytes(),
        MAVLinkMessageRaw::V2(r) => r.raw_bytes(),
    }
}

/// A raw frame's header and message.
fn parse(raw: &MAVLinkMessageRaw) -> Result<(MavHeader, MavMessage), mavlink::error::ParserError> {
    let header = MavHeader {
        system_id: raw.system_id(),
        component_id: raw.component_id(),
        sequence: raw.sequence(),
    };
    MavMessage::parse(raw.version(), raw.message_id(), raw.payload()).map(|msg| (header, msg))
}

async fn open_link(
    id: LinkId,
    name: &'static str,
    endpoint: &Endpoint,
    signing: Option<&SigningSetup>,
    tx: &mpsc::Sender<Incoming>,
    fanout: &Fanout,
) -> Result<Link, RunError> {
    let mut opened = connection::open(endpoint, connection::DEFAULT_OPEN_TIMEOUT)
        .await
        .map_err(|source| RunError::Open { link: name, source })?;
    let signer = signing.map(|s| Arc::new(LinkSigner::new(s, signing_link_id(id))));
    if signer.is_some() {
        // MAVLink 1 frames reach the signer, which refuses and counts them.
        opened.connection.set_allow_recv_any_version(true);
    }
    let connection = Arc::new(opened.connection);
    let reader = tokio::spawn(read_loop(
        id,
        connection.clone(),
        signer.clone(),
        tx.clone(),
        fanout.clone(),
    ));
    Ok(Link {
        id,
        connection,
        signer,
        reader,
    })
}

/// The vehicle clock stamp a message carries, if any.
fn stamp_of(msg: &MavMessage) -> Option<u32> {
    match msg {
        MavMessage::ATTITUDE(m) => Some(m.time_boot_ms),
        MavMessage::LOCAL_POSITION_NED(m) => Some(m.time_boot_ms),
        MavMessage::GLOBAL_POSITION_INT(m) => Some(m.time_boot_ms),
        MavMessage::SYSTEM_TIME(m) => Some(m.time_boot_ms),
        _ => None,
    }
}

/// The `.tlog` behind a channel: written by a task of its own, so that a
/// slow disk never holds up a setpoint. Keeps taking frames after a failure
/// (the flight goes on) and flushes whenever the channel is drained, so a
/// killed run keeps its log up to its last moment.
struct ChannelTlog(mpsc::UnboundedSender<(f64, TlogFrame)>);

impl TlogOut for ChannelTlog {
    fn log(&mut self, t_s: f64, frame: TlogFrame) {
        let _ = self.0.send((t_s, frame));
    }

    /// The writer task says its own error when it ends.
    fn close(self: Box<Self>) -> Option<String> {
        None
    }
}

/// Starts the writer task: the channel's end, and the task that returns the
/// frames written or the first error.
fn start_tlog(
    path: &std::path::Path,
) -> Result<(ChannelTlog, tokio::task::JoinHandle<Result<u64, String>>), RunError> {
    let mut writer = crate::link::tlog::TlogWriter::create(path)
        .map_err(|e| RunError::Tlog(format!("{}: {e}", path.display())))?;
    let (tx, mut rx) = mpsc::unbounded_channel::<(f64, TlogFrame)>();
    let task = tokio::task::spawn_blocking(move || {
        let mut first_error = None;
        while let Some(first) = rx.blocking_recv() {
            let mut next = Some(first);
            while let Some((t_s, frame)) = next {
                if first_error.is_none() {
                    first_error = writer.write(t_s, &frame).err();
                }
                next = rx.try_recv().ok();
            }
            if first_error.is_none() {
                first_error = writer.flush().err().map(|e| e.to_string());
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => writer.finish().map_err(|e| e.to_string()),
        }
    });
    Ok((ChannelTlog(tx), task))
}

/// What a flight over MAVLink leaves besides the run.
#[derive(Debug, Clone, Copy)]
pub struct Flown {
    /// Run time at which the mission started (vehicle s), if it did.
    pub mission_start_s: Option<f64>,
    /// The clock source's boot time (s) at run time 0.
    pub boot_at_zero_s: Option<f64>,
}

/// Flies `mission`; `on_row` sees every control step.
pub async fn fly(
    mission: &crate::mission::Mission,
    options: &RunOptions,
    shutdown: Shutdown,
    on_row: &mut (dyn FnMut(&Row) + Send),
) -> Result<(SimRun, Flown), RunError> {
    let sup = Supervisor::new(mission.clone(), supervisor_config(options));
    drive(mission, options, sup, shutdown, on_row)
        .await
        .map(|(run, flown, _)| (run, flown))
}

/// `tandem identify` on real vehicles: flies `plan`'s velocity steps on the
/// mission's UAV (same start-up, failsafes and safe end as a mission) and
/// returns the run and the records to fit.
pub async fn identify(
    mission: &crate::mission::Mission,
    options: &RunOptions,
    plan: crate::executor::identify::Plan,
    shutdown: Shutdown,
) -> Result<(SimRun, Vec<crate::executor::identify::Record>), RunError> {
    let sup = Supervisor::identify(mission.clone(), supervisor_config(options), plan);
    let (run, _, sup) = drive(mission, options, sup, shutdown, &mut |_| {}).await?;
    Ok((run, sup.identify_records().to_vec()))
}

/// The supervisor's settings for these links: ground stations attached
/// when any endpoint is given.
fn supervisor_config(options: &RunOptions) -> SupervisorConfig {
    SupervisorConfig {
        ground_stations: options.supervisor.ground_stations || !options.gcs.is_empty(),
        ..options.supervisor.clone()
    }
}

/// The vehicles' clock, read on this host: run time from the vehicles'
/// `time_boot_ms` stamps, carried between them by the local clock.
struct RunClock {
    clock: VehicleClock,
    /// The first link whose vehicle stamps a message drives the clock.
    source: Option<LinkId>,
    local0: Instant,
}

impl RunClock {
    fn local_s(&self) -> f64 {
        self.local0.elapsed().as_secs_f64()
    }

    /// Run time now (vehicle s).
    fn now_s(&mut self) -> f64 {
        let local_s = self.local_s();
        self.clock.now_s(local_s)
    }

    /// A frame received at `at`: its stamp, if it carries one from the
    /// vehicle of its own link, moves the clock.
    fn observe(
        &mut self,
        mission: &Mission,
        link: LinkId,
        header: &MavHeader,
        msg: &MavMessage,
        at: Instant,
    ) {
        let Some(stamp) = stamp_of(msg) else {
            return;
        };
        let source = *self.source.get_or_insert(link);
        let from_vehicle = match link {
            LinkId::Ugv => u32::from(mission.ugv.system_id) == header.system_id,
            LinkId::Uav => u32::from(mission.uav.system_id) == header.system_id,
            LinkId::Perception | LinkId::Gcs => false,
        };
        if source == link && from_vehicle {
            let local = at.duration_since(self.local0).as_secs_f64();
            self.clock.observe(local, stamp);
        }
    }
}

/// The loop: carries out the supervisor's actions until it finishes.
async fn drive(
    mission: &Mission,
    options: &RunOptions,
    mut sup: Supervisor,
    mut shutdown: Shutdown,
    on_row: &mut (dyn FnMut(&Row) + Send),
) -> Result<(SimRun, Flown, Supervisor), RunError> {
    let (tx, mut rx) = mpsc::channel::<Incoming>(INCOMING_CAPACITY);
    let signing = options.signing.as_ref();
    // The ground stations first: a wrong endpoint fails before the vehicles
    // are touched.
    let mut router = Router::open(&options.gcs)
        .await
        .map_err(|source| RunError::Open {
            link: "gcs",
            source,
        })?;
    let fanout = router.fanout();
    let mut links = vec![open_link(LinkId::Uav, "uav", &options.uav, signing, &tx, &fanout).await?];
    if let Some(ugv) = &options.ugv {
        links.push(open_link(LinkId::Ugv, "ugv", ugv, signing, &tx, &fanout).await?);
    }
    if let Some(p) = &options.perception {
        links.push(open_link(LinkId::Perception, "perception", p, signing, &tx, &fanout).await?);
    }
    drop(tx);
    let (gcs_tx, mut gcs_rx) = mpsc::channel::<GcsFrame>(GCS_TO_SUPERVISOR_CAPACITY);
    router.listen(
        VehicleRoutes {
            links: links
                .iter()
                .filter_map(|l| {
                    let id = match l.id {
                        LinkId::Ugv => mission.ugv.system_id,
                        LinkId::Uav => mission.uav.system_id,
                        LinkId::Perception | LinkId::Gcs => return None,
                    };
                    Some((id, l.connection.clone()))
                })
                .collect(),
            our_system_id: sup.config().our_system_id,
        },
        gcs_tx,
    );
    let (tlog, tlog_task) = match &options.tlog {
        Some(path) => {
            let (out, task) = start_tlog(path)?;
            (Some(Box::new(out) as Box<dyn TlogOut>), Some(task))
        }
        None => (None, None),
    };
    let mut shell = Shell::new(mission, sup.config(), tlog, EventLog::Levelled, on_row);
    shell.counts_mut().signing = signing.map(|_| SigningCounts::default());
    if router.attached() {
        shell.counts_mut().gcs = Some(GcsCounts::default());
    }
    let mut clock = RunClock {
        clock: VehicleClock::new(),
        source: None,
        local0: Instant::now(),
    };
    sup.handle(clock.now_s(), Input::Tick);
    let mut mission_start_told = false;
    let end = loop {
        // The mission has just started (in the last input handled): say
        // when, in the vehicles' boot time, to whoever asked.
        if let (false, Some(t0), Some(hook)) = (
            mission_start_told,
            sup.mission_start_s(),
            &options.on_mission_start,
        ) {
            mission_start_told = true;
            if let Some(boot_s) = clock.clock.boot_s_at(t0) {
                (hook.0)(boot_s);
            }
        }
        if let Some(end) = carry_actions(&mut sup, &mut shell, &links, &router, &mut clock).await {
            break end;
        }
        if let Some(limit) = options.max_wall_s {
            if clock.local_s() > limit {
                return Err(RunError::WallClock(limit));
            }
        }
        let delay = Duration::from_secs_f64(
            clock
                .clock
                .local_delay_s(clock.local_s(), sup.next_deadline_s())
                .min(MAX_SLEEP.as_secs_f64()),
        );
        tokio::select! {
            incoming = rx.recv() => match incoming {
                Some(incoming) => take_incoming(mission, &mut sup, &mut shell, &mut clock, incoming),
                None => sup.handle(clock.now_s(), Input::Tick),
            },
            Some(frame) = gcs_rx.recv() => {
                let now = clock.now_s();
                shell.from_gcs(now, &frame.header, &frame.msg, None);
                sup.handle(now, Input::Frame { link: LinkId::Gcs, header: &frame.header, msg: &frame.msg });
            }
            signal = shutdown.next() => {
                tracing::warn!("{signal}: stopping the UGV and making the UAV safe");
                sup.handle(clock.now_s(), Input::Shutdown(signal));
            }
            _ = tokio::time::sleep(delay) => sup.handle(clock.now_s(), Input::Tick),
        }
    };
    if let Some(g) = shell.counts_mut().gcs.as_mut() {
        // The shell counted what tandem showed; the router what it forwarded.
        let r = router.counts();
        g.endpoints = r.endpoints;
        g.forwarded_to_gcs = r.forwarded_to_gcs;
        g.forwarded_to_vehicles = r.forwarded_to_vehicles;
        g.dropped = r.dropped;
        g.filtered = r.filtered;
        g.latency_p50_ms = r.latency_p50_ms;
        g.latency_p99_ms = r.latency_p99_ms;
    }
    drop(router);
    drop(links);
    drop(shell.take_tlog());
    let log_error = match tlog_task {
        None => None,
        Some(task) => match task.await {
            // The summary's counts are the log's, so the two always agree.
            Ok(Ok(frames)) => {
                let c = shell.counts_mut();
                debug_assert_eq!(frames, c.sent + c.received);
                None
            }
            // A full disk must not cost the summary of a flight that flew.
            Ok(Err(e)) => Some(e),
            Err(e) => Some(e.to_string()),
        },
    };
    let flown = Flown {
        mission_start_s: sup.mission_start_s(),
        boot_at_zero_s: clock.clock.boot_s_at(0.0),
    };
    let run = shell.finish(mission, end, None, log_error)?;
    Ok((run, flown, sup))
}

/// Sends what the supervisor asks (signed when the link signs) until it
/// asks for nothing more; its end, once it finished.
async fn carry_actions<F: FnMut(&Row) + ?Sized>(
    sup: &mut Supervisor,
    shell: &mut Shell<'_, F>,
    links: &[Link],
    router: &Router,
    clock: &mut RunClock,
) -> Option<RunEnd> {
    while let Some(todo) = shell.next(sup) {
        let (link, header, msg) = match todo {
            Todo::Send {
                link: LinkId::Gcs,
                header,
                msg,
            } => {
                router.show(header, &msg);
                shell.shown(clock.now_s(), &header, &msg);
                continue;
            }
            Todo::Send { link, header, msg } => (link, header, msg),
            Todo::Finished(end) => return Some(end),
        };
        let Some(l) = links.iter().find(|l| l.id == link) else {
            continue;
        };
        let now = clock.now_s();
        let (sent, raw) = match &l.signer {
            Some(signer) => {
                let raw = MAVLinkMessageRaw::V2(signer.sign(header, &msg));
                (
                    l.connection.send_raw(&raw).await,
                    Some(frame_bytes(&raw).to_vec()),
                )
            }
            None => (l.connection.send(&header, &msg).await, None),
        };
        match sent {
            Ok(n) if n > 0 => {
                if let Some(g) = shell.counts_mut().signing.as_mut() {
                    g.signed_sent += 1;
                }
                shell.sent(now, &header, &msg, raw);
            }
            // A udpin link cannot send before the vehicle spoke.
            Ok(_) => shell.dropped(),
            Err(e) => {
                shell.dropped();
                tracing::debug!(error = %e, ?link, "send failed");
            }
        }
    }
    None
}

/// A frame (or a refusal) from a link reader, to the supervisor.
fn take_incoming<F: FnMut(&Row) + ?Sized>(
    mission: &Mission,
    sup: &mut Supervisor,
    shell: &mut Shell<'_, F>,
    clock: &mut RunClock,
    incoming: Incoming,
) {
    match incoming {
        Incoming::Frame {
            link,
            header,
            msg,
            at,
            verified,
            signed_raw,
        } => {
            clock.observe(mission, link, &header, &msg, at);
            let now = clock.now_s();
            if let (Some(g), true) = (shell.counts_mut().signing.as_mut(), verified) {
                g.signed_received += 1;
            }
            shell.received(now, &header, &msg, signed_raw);
            sup.handle(
                now,
                Input::Frame {
                    link,
                    header: &header,
                    msg: &msg,
                },
            );
        }
        Incoming::Undecodable { link } => {
            shell.dropped();
            sup.handle(clock.now_s(), Input::Undecodable { link });
        }
        Incoming::Refused { link, refusal } => {
            if let Some(g) = shell.counts_mut().signing.as_mut() {
                match link {
                    LinkId::Ugv => g.refused.ugv.count(refusal),
                    LinkId::Uav => g.refused.uav.count(refusal),
                    LinkId::Perception => g.refused.perception.count(refusal),
                    // Ground stations' frames are forwarded as they came.
                    LinkId::Gcs => {}
                }
            }
            sup.handle(clock.now_s(), Input::Refused { link, refusal });
        }
    }
}

/// Options of a run against the built-in SITL over UDP.
#[derive(Debug, Clone)]
pub struct SitlRunOptions {
    /// Simulated time per wall time.
    pub speedup: f64,
    /// The world, the vehicles and the link impairments.
    pub sim: SimOptions,
    /// MAVLink 2 signing: the key is put on both simulated vehicles (as
    /// on real ones beforehand) and tandem signs and checks with it.
    pub signing: Option<SigningSetup>,
    /// The simulated vehicles obey only tandem's system id (ArduPilot's
    /// SYSID_ENFORCE = 1 with SYSID_MYGCS = tandem's id), default on; off
    /// when ground stations are attached (they command the vehicles too).
    pub enforce_gcs_system_id: bool,
    /// Ground stations to forward to (the mission's and `--gcs`).
    pub gcs: Vec<Endpoint>,
    /// `--gcs` as given, joined to the mission's by the flight.
    pub gcs_extra: Vec<String>,
}

impl Default for SitlRunOptions {
    fn default() -> Self {
        SitlRunOptions {
            speedup: DEFAULT_SITL_SPEEDUP,
            sim: SimOptions::default(),
            signing: None,
            enforce_gcs_system_id: true,
            gcs: Vec::new(),
            gcs_extra: Vec::new(),
        }
    }
}

/// `tandem sim` runs the SITL this many times faster than the wall clock.
pub const DEFAULT_SITL_SPEEDUP: f64 = 10.0;

/// Starts `tandem-sitl` in-process on loopback and flies the mission over
/// real UDP sockets through [`fly`]. Returns the run (landings, clearance and
/// collisions from the SITL's world) and the SITL's final counters.
pub async fn fly_on_sitl(
    m: &crate::mission::Mission,
    opts: &SitlRunOptions,
    shutdown: Shutdown,
    on_row: &mut (dyn FnMut(&Row) + Send),
) -> Result<(SimRun, tandem_sitl::server::ServerStats), RunError> {
    let mut config = crate::run::lockstep::sitl_config_for(m, &opts.sim);
    config.speedup = opts.speedup;
    let supervisor = SupervisorConfig::default();
    config.sim.gcs_system_id = supervisor.our_system_id;
    config.sim.enforce_gcs_system_id = opts.enforce_gcs_system_id && opts.gcs.is_empty();
    config.signing_key = opts
        .signing
        .as_ref()
        .map(|s| tandem_sitl::signing::SecretKey(*s.key.bytes()));
    // The companion on its own link: it sends to a port we listen on.
    let perception_port = if opts.sim.perception_link {
        let port = std::net::UdpSocket::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .map(|a| a.port())
            .map_err(|e| RunError::Sitl(format!("no free port for the perception link: {e}")))?;
        config.companion_udpout = Some(std::net::SocketAddr::from(([127, 0, 0, 1], port)));
        Some(port)
    } else {
        None
    };
    let sitl = tandem_sitl::server::Sitl::start(config)
        .await
        .map_err(|e| RunError::Sitl(e.to_string()))?;
    let endpoint = |addr: std::net::SocketAddr| -> Result<Endpoint, RunError> {
        format!("udpout:{addr}")
            .parse::<Endpoint>()
            .map_err(|e| RunError::Sitl(e.to_string()))
    };
    let mut options = RunOptions::new(endpoint(sitl.ugv_addr)?, endpoint(sitl.uav_addr)?);
    options.supervisor = supervisor;
    options.tlog = opts.sim.tlog.clone();
    options.signing = opts.signing.clone();
    options.gcs = opts.gcs.clone();
    if let Some(port) = perception_port {
        options.perception =
            Some(format!("udpin:127.0.0.1:{port}").parse().map_err(
                |e: crate::link::connection::EndpointError| RunError::Sitl(e.to_string()),
            )?);
    }
    // Start-up, the mission, and the safe end, at the speed-up, with room
    // for a slow machine.
    let budget_s = options.supervisor.longest_run_s(m) / opts.speedup.max(0.1) * 3.0;
    options.max_wall_s = Some(budget_s.max(60.0));
    // The world's obstacles run in mission time: tandem-sitl's boot time is
    // its world time, so the mission started at that world time.
    let mission_clock = sitl.mission_clock();
    options.on_mission_start = Some(MissionStartHook(Arc::new(move |boot_s| {
        mission_clock.start_at(boot_s)
    })));
    let result = fly(m, &options, shutdown, on_row).await;
    let stats = sitl.stats();
    sitl.shutdown().await;
    let (mut run, flown) = result?;
    // The SITL's noise, link impairments and obstacle walks ran from this seed.
    let seed = opts.sim.seed.unwrap_or(m.sim.seed);
    run.summary.seed = Some(seed);
    run.obstacles = crate::report::record::obstacle_traces(m, seed, run.summary.duration_s);
    // tandem-sitl's clocks are its world time: the mission started at the
    // vehicles' boot time of the run's mission start.
    let world_t0 = flown.boot_at_zero_s.unwrap_or(0.0) + flown.mission_start_s.unwrap_or(0.0);
    run.summary
        .judge_by_world(&crate::report::truth::world_truth(&stats.truth, world_t0));
    crate::report::truth::trails_from_truth(&mut run, &stats.truth);
    Ok((run, stats))
}
