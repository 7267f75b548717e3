//! The MAVLink-over-UDP shell around [`Sim`]: one UDP socket per vehicle,
//! sim time at a speed-up factor, and the link's impairments.
//!
//! In: a [`SitlConfig`]. Out: a [`SitlHandle`] with the bound addresses, a
//! [`ServerStats`] snapshot and `shutdown()`. Each socket answers its peer
//! (and, if configured, a fixed `udpout` destination as well), so a ground
//! station or tandem can connect with `udpout:ADDR`. Frames are read with
//! `MavlinkReader` (MAVLink 1 or 2, several per datagram) and written one
//! per datagram, MAVLink 2, system id of the vehicle, component 1.
//!
//! Who the peer is, as ArduPilot's UDP server picks it
//! (`AP_Networking_port.cpp`): the first sender, kept while it keeps
//! talking; another address takes over only after the peer has been silent
//! [`PEER_SILENT_S`]. Stricter than the firmware, which takes any bytes:
//! only a valid frame (CRC, and signature when the vehicle is keyed) makes
//! an address the peer, so garbage cannot take a vehicle's downlink. A
//! frame signing refuses can only give a first peer, and any accepted frame
//! takes over from it at once: a ground station with the wrong key hears
//! the vehicle's signed telemetry (and can say why it refuses it), as it
//! would over a radio, but can never take a link from one with the key.
//! Frames from other addresses are still handled (the firmware reads them
//! too); their answers go to the peer.
//!
//! Signing ([`crate::signing`]): with a key (the config's, or one a
//! SETUP_SIGNING installed) a vehicle refuses unsigned, wrongly signed and
//! replayed frames, counted per reason in [`LinkStats`], and signs all it
//! sends. Signing timestamps follow the wall clock (the firmware's GPS
//! time).
//!
//! Time: the physics steps [`PHYSICS_STEP_S`] of sim time at a time, as many
//! as wall time × speed-up allows. If the machine falls behind by more than
//! [`MAX_CATCH_UP_S`] of sim time, sim time slows down instead of bursting.
//! Latency, loss draws and link cut-outs are in sim time, per datagram and
//! direction; losses use a seeded RNG (repeatable given the same datagram
//! order).
//!
//! Robustness: random bytes, truncated frames, bad CRCs, unknown message ids
//! and frames whose content does not decode are counted in [`LinkStats`]
//! and skipped; non-finite setpoints are ignored by the vehicles.
//!
//! Known limitations: one peer per vehicle at a time plus one fixed
//! `udpout`; no TCP or serial; keys last for the run only.

use std::future::Future;
use std::io::Cursor;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use mavlink::dialects::ardupilotmega as apm;
use mavlink::error::{MessageReadError, ParserError};
use mavlink::{MAVLinkMessageRaw, MavHeader, MavlinkReader, Message};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use tokio::net::UdpSocket;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tokio::time::{sleep_until, Duration, Instant};

use crate::config::{ConfigError, LinkConfig, SitlConfig, VehicleId, PHYSICS_STEP_S};
use crate::signing::{Refusal, Signing};
use crate::vehicle::companion::COMPANION_COMPONENT_ID;
use crate::vehicle::precland::PRECLAND_COMPONENT_ID;
use crate::vehicle::{Sim, VehicleCounters, COMPONENT_ID};

/// Largest sim-time lag made up in one wake-up, s.
pub const MAX_CATCH_UP_S: f64 = 2.0;
/// Frames read from one datagram at most (a full one holds fewer).
const MAX_FRAMES_PER_DATAGRAM: usize = 128;
/// Receive buffer: larger than any UDP datagram a MAVLink peer sends.
const RECV_BUFFER_BYTES: usize = 65_536;
/// Another address becomes the peer only after the peer has been silent
/// this long, s of sim time (ArduPilot's UDP server: 3000 ms).
pub const PEER_SILENT_S: f64 = 3.0;
/// Signing link ids of the sockets (ArduPilot: the channel number).
const UGV_LINK_ID: u8 = 0;
const UAV_LINK_ID: u8 = 1;
const COMPANION_LINK_ID: u8 = 2;

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    #[error("SITL configuration: {0}")]
    Config(#[from] ConfigError),
    #[error("cannot bind the {vehicle} socket to {addr}: {source}; choose another port or 0")]
    Bind {
        vehicle: &'static str,
        addr: SocketAddr,
        source: std::io::Error,
    },
}

/// Traffic of one vehicle's link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Datagrams that arrived on the socket.
    pub datagrams_in: u64,
    /// Valid frames decoded and handed to the vehicle.
    pub frames_in: u64,
    /// Of those, frames whose signature the vehicle's key verified.
    pub signed_in: u64,
    /// Frames the keyed vehicle refused: unsigned (or MAVLink 1), signed
    /// with another key, or replayed (an old timestamp).
    pub refused_unsigned: u64,
    pub refused_bad_signature: u64,
    pub refused_replayed: u64,
    /// Valid frames from an address other than the active peer: handled,
    /// but they did not take the downlink.
    pub not_from_peer: u64,
    /// Datagrams that held no valid frame at all (garbage, bad CRC, truncated).
    pub garbage_datagrams: u64,
    /// CRC-valid frames whose content did not decode (unknown id, bad enum, size).
    pub decode_errors: u64,
    /// Datagrams dropped by the configured loss, towards / from the vehicle.
    pub lost_in: u64,
    pub lost_out: u64,
    /// Datagrams dropped by a link cut-out, towards / from the vehicle.
    pub cut_in: u64,
    pub cut_out: u64,
    /// Datagrams sent.
    pub datagrams_out: u64,
    /// Of the frames produced, how many were signed.
    pub signed_out: u64,
    /// Messages produced while no peer was known (nothing to send to).
    pub unsent_no_peer: u64,
    /// Socket send failures.
    pub send_errors: u64,
    /// Where the downlink goes now.
    pub peer: Option<SocketAddr>,
    /// Whether the vehicle holds a signing key now.
    pub keyed: bool,
}

impl LinkStats {
    /// All frames refused by signing.
    pub fn refused(&self) -> u64 {
        self.refused_unsigned + self.refused_bad_signature + self.refused_replayed
    }
}

/// A snapshot of the server's counters and of the ground truth.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ServerStats {
    pub sim_time_s: f64,
    pub ugv: LinkStats,
    pub uav: LinkStats,
    pub ugv_vehicle: VehicleCounters,
    pub uav_vehicle: VehicleCounters,
    /// True rover axle midpoint, world ENU, m.
    pub ugv_pos_m: [f64; 2],
    /// True copter position, world ENU, m.
    pub uav_pos_m: [f64; 3],
    pub uav_armed: bool,
    /// World time at which the mission clock started (obstacles run in
    /// mission time from then), s; `None`: not yet.
    pub mission_clock_start_s: Option<f64>,
    /// The world's own record of the run (touchdowns, clearance, collisions).
    pub truth: crate::physics::Truth,
}

impl ServerStats {
    pub fn link(&self, vehicle: VehicleId) -> &LinkStats {
        match vehicle {
            VehicleId::Ugv => &self.ugv,
            VehicleId::Uav => &self.uav,
        }
    }
}

/// The running server.
#[derive(Debug)]
pub struct SitlHandle {
    /// Where the rover listens.
    pub ugv_addr: SocketAddr,
    /// Where the copter listens.
    pub uav_addr: SocketAddr,
    stats: Arc<Mutex<ServerStats>>,
    mission_clock: MissionClockHandle,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<()>>,
}

/// Starts the running world's mission clock from another task (the
/// controller in the same process, when its mission starts); cheap to clone.
#[derive(Debug, Clone, Default)]
pub struct MissionClockHandle(Arc<Mutex<Option<f64>>>);

impl MissionClockHandle {
    /// The mission started at world time `world_t_s` (the vehicles'
    /// `time_boot_ms` is world time). Applied at the server's next
    /// wake-up, at most one physics step later; the obstacles are then
    /// where they are at that mission time, as if it had been on time.
    pub fn start_at(&self, world_t_s: f64) {
        match self.0.lock() {
            Ok(mut s) => *s = Some(world_t_s),
            Err(poisoned) => *poisoned.into_inner() = Some(world_t_s),
        }
    }

    fn take(&self) -> Option<f64> {
        match self.0.lock() {
            Ok(mut s) => s.take(),
            Err(poisoned) => poisoned.into_inner().take(),
        }
    }
}

impl SitlHandle {
    /// A handle that starts the world's mission clock ([`MissionClockHandle::start_at`]).
    pub fn mission_clock(&self) -> MissionClockHandle {
        self.mission_clock.clone()
    }

    /// The mission started at world time `world_t_s`: see [`MissionClockHandle::start_at`].
    pub fn start_mission_clock_at(&self, world_t_s: f64) {
        self.mission_clock.start_at(world_t_s);
    }

    /// The latest counters.
    pub fn stats(&self) -> ServerStats {
        match self.stats.lock() {
            Ok(s) => s.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }

    /// Stops the server and waits for it to end.
    pub async fn shutdown(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(task) = self.task.take() {
            let _ = task.await;
        }
    }
}

impl Drop for SitlHandle {
    fn drop(&mut self) {
        // Dropping the sender ends the loop; nothing else to do.
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}

/// Entry point: [`Sitl::start`].
pub struct Sitl;

impl Sitl {
    /// Binds both sockets and runs the simulation in a tokio task.
    pub async fn start(config: SitlConfig) -> Result<SitlHandle, SitlError> {
        config.validate()?;
        let sim = Sim::new(&config.sim)?;
        let ugv = bind("ugv", SocketAddr::new(config.bind_ip, config.ugv_port)).await?;
        let uav = bind("uav", SocketAddr::new(config.bind_ip, config.uav_port)).await?;
        let ugv_addr = local_addr("ugv", &ugv)?;
        let uav_addr = local_addr("uav", &uav)?;
        let signing = |link_id| match &config.signing_key {
            Some(key) => Signing::with_key(key.clone(), link_id),
            None => Signing::off(link_id),
        };
        let companion = match config.companion_udpout {
            Some(to) => Some(Endpoint::new(
                bind("companion", SocketAddr::new(config.bind_ip, 0)).await?,
                Some(to),
                signing(COMPANION_LINK_ID),
            )),
            None => None,
        };
        tracing::info!(%ugv_addr, %uav_addr, speedup = config.speedup, "tandem-sitl listening");
        if let Some(key) = &config.signing_key {
            tracing::info!(fingerprint = %key.fingerprint(), "both vehicles keyed: signing");
        }
        let stats = Arc::new(Mutex::new(ServerStats::default()));
        let mission_clock = MissionClockHandle::default();
        let (stop_tx, stop_rx) = oneshot::channel();
        let server = Server {
            sim,
            link: config.link.clone(),
            speedup: config.speedup,
            ugv: Endpoint::new(ugv, config.ugv_udpout, signing(UGV_LINK_ID)),
            uav: Endpoint::new(uav, config.uav_udpout, signing(UAV_LINK_ID)),
            companion,
            rng: SmallRng::seed_from_u64(config.link.seed),
            stats: Arc::clone(&stats),
            mission_clock: mission_clock.clone(),
            truth: crate::physics::Truth::default(),
        };
        let task = tokio::spawn(server.run(async move {
            let _ = stop_rx.await;
        }));
        Ok(SitlHandle {
            ugv_addr,
            uav_addr,
            stats,
            mission_clock,
            stop: Some(stop_tx),
            task: Some(task),
        })
    }

    /// Runs until `shutdown` completes (for the binary: ctrl-c).
    pub async fn run(
        config: SitlConfig,
        shutdown: impl Future<Output = ()>,
    ) -> Result<(), SitlError> {
        let handle = Self::start(config).await?;
        shutdown.await;
        handle.shutdown().await;
        Ok(())
    }
}

async fn bind(vehicle: &'static str, addr: SocketAddr) -> Result<UdpSocket, SitlError> {
    UdpSocket::bind(addr)
        .await
        .map_err(|source| SitlError::Bind {
            vehicle,
            addr,
            source,
        })
}

fn local_addr(vehicle: &'static str, socket: &UdpSocket) -> Result<SocketAddr, SitlError> {
    socket.local_addr().map_err(|source| SitlError::Bind {
        vehicle,
        addr: SocketAddr::from(([0, 0, 0, 0], 0)),
        source,
    })
}

/// A datagram waiting for its latency to pass.
#[derive(Debug)]
struct Pending {
    due_s: f64,
    bytes: Vec<u8>,
}

/// A datagram from the ground, waiting for its latency to pass.
#[derive(Debug)]
struct Arrived {
    due_s: f64,
    bytes: Vec<u8>,
    from: SocketAddr,
}

/// One vehicle's socket, peer, signing state and queues.
struct Endpoint {
    socket: UdpSocket,
    peer: Option<SocketAddr>,
    /// Sim time the peer was last heard, s.
    peer_heard_s: f64,
    udpout: Option<SocketAddr>,
    uplink: std::collections::VecDeque<Arrived>,
    downlink: std::collections::VecDeque<Pending>,
    sequence: u8,
    signing: Signing,
    stats: LinkStats,
}

impl Endpoint {
    fn new(socket: UdpSocket, udpout: Option<SocketAddr>, signing: Signing) -> Self {
        Self {
            socket,
            peer: None,
            peer_heard_s: 0.0,
            udpout,
            uplink: Default::default(),
            downlink: Default::default(),
            sequence: 0,
            signing,
            stats: LinkStats::default(),
        }
    }

    /// A frame signing refused came from `from`: the peer only if there is
    /// none, and never heard (any accepted frame takes over).
    fn heard_refused(&mut self, from: SocketAddr) {
        if self.peer.is_none() {
            self.peer = Some(from);
            self.peer_heard_s = f64::NEG_INFINITY;
        }
    }

    /// A valid frame came from `from` at sim time `t_s`: the peer if there
    /// is none, or if the peer has been silent for [`PEER_SILENT_S`].
    fn heard(&mut self, from: SocketAddr, t_s: f64) {
        match self.peer {
            Some(peer) if peer == from => self.peer_heard_s = t_s,
            Some(_) if t_s - self.peer_heard_s < PEER_SILENT_S => self.stats.not_from_peer += 1,
            _ => {
                tracing::debug!(%from, "new peer");
                self.peer = Some(from);
                self.peer_heard_s = t_s;
            }
        }
    }

    /// The next frame to send, signed when the vehicle is keyed.
    fn frame(&mut self, system_id: u32, component_id: u8, msg: &apm::MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id,
            component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        if self.signing.is_on() {
            self.stats.signed_out += 1;
        }
        self.signing.frame(header, msg, signing_now())
    }
}

/// The signing clock now: the wall clock, as the firmware's GPS time.
fn signing_now() -> u64 {
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    crate::signing::ticks_since_signing_epoch(unix)
}

struct Server {
    sim: Sim,
    link: LinkConfig,
    speedup: f64,
    ugv: Endpoint,
    uav: Endpoint,
    /// The companion computer's own link, when it has one.
    companion: Option<Endpoint>,
    rng: SmallRng,
    stats: Arc<Mutex<ServerStats>>,
    /// A mission-clock start asked for by the handle, not yet applied.
    mission_clock: MissionClockHandle,
    truth: crate::physics::Truth,
}

impl Server {
    async fn run(mut self, shutdown: impl Future<Output = ()>) {
        tokio::pin!(shutdown);
        let mut ugv_buf = vec![0u8; RECV_BUFFER_BYTES];
        let mut uav_buf = vec![0u8; RECV_BUFFER_BYTES];
        // Wall instant that corresponds to sim time 0 (moved on after a stall).
        let mut epoch = Instant::now();
        loop {
            let next_step_at = epoch + wall(self.sim.t_s() + PHYSICS_STEP_S, self.speedup);
            tokio::select! {
                _ = &mut shutdown => break,
                r = self.ugv.socket.recv_from(&mut ugv_buf) => {
                    if let Ok((n, from)) = r {
                        let bytes = ugv_buf.get(..n).unwrap_or_default().to_vec();
                        self.arrive(VehicleId::Ugv, bytes, from);
                    }
                }
                r = self.uav.socket.recv_from(&mut uav_buf) => {
                    if let Ok((n, from)) = r {
                        let bytes = uav_buf.get(..n).unwrap_or_default().to_vec();
                        self.arrive(VehicleId::Uav, bytes, from);
                    }
                }
                _ = sleep_until(next_step_at) => {}
            }
            let target_s = Instant::now().duration_since(epoch).as_secs_f64() * self.speedup;
            if target_s - self.sim.t_s() > MAX_CATCH_UP_S {
                // Fallen behind (a stalled machine): slow sim time down.
                let lag_s = target_s - self.sim.t_s() - MAX_CATCH_UP_S;
                epoch += wall(lag_s, self.speedup);
            }
            if let Some(world_t_s) = self.mission_clock.take() {
                self.sim.start_mission_clock_at(world_t_s);
            }
            let target_s = Instant::now().duration_since(epoch).as_secs_f64() * self.speedup;
            while self.sim.t_s() + PHYSICS_STEP_S <= target_s + 1e-9 {
                self.deliver_uplink();
                let events = self.sim.step(PHYSICS_STEP_S);
                self.truth.record(&events);
                self.collect_downlink();
            }
            self.deliver_uplink();
            self.flush_downlink();
            self.publish_stats();
        }
    }

    fn endpoint(&mut self, vehicle: VehicleId) -> &mut Endpoint {
        match vehicle {
            VehicleId::Ugv => &mut self.ugv,
            VehicleId::Uav => &mut self.uav,
        }
    }

    fn cut(&self, vehicle: VehicleId) -> bool {
        let t_s = self.sim.t_s();
        self.link.cuts.iter().any(|c| c.covers(vehicle, t_s))
    }

    fn lost(&mut self) -> bool {
        self.link.loss > 0.0 && self.rng.random::<f64>() < self.link.loss
    }

    /// A datagram came in: cut, lost, or queued behind the uplink latency.
    fn arrive(&mut self, vehicle: VehicleId, bytes: Vec<u8>, from: SocketAddr) {
        let cut = self.cut(vehicle);
        let lost = !cut && self.lost();
        let due_s = self.sim.t_s() + self.link.uplink_latency_ms * 1e-3;
        let ep = self.endpoint(vehicle);
        ep.stats.datagrams_in += 1;
        if cut {
            ep.stats.cut_in += 1;
            return;
        }
        if lost {
            ep.stats.lost_in += 1;
            return;
        }
        ep.uplink.push_back(Arrived { due_s, bytes, from });
    }

    /// Checks, decodes and hands over the datagrams whose latency has passed.
    fn deliver_uplink(&mut self) {
        let t_s = self.sim.t_s();
        for vehicle in [VehicleId::Ugv, VehicleId::Uav] {
            loop {
                let ep = self.endpoint(vehicle);
                let Some(p) = ep.uplink.front() else { break };
                if p.due_s > t_s + 1e-9 {
                    break;
                }
                let Some(p) = ep.uplink.pop_front() else {
                    break;
                };
                let raws = frames(&p.bytes);
                if raws.is_empty() {
                    self.endpoint(vehicle).stats.garbage_datagrams += 1;
                }
                let now = signing_now();
                for raw in raws {
                    let ep = self.endpoint(vehicle);
                    match ep.signing.check(&raw, now) {
                        Ok(true) => ep.stats.signed_in += 1,
                        Ok(false) => {}
                        Err(refusal) => {
                            match refusal {
                                Refusal::Unsigned => ep.stats.refused_unsigned += 1,
                                Refusal::BadSignature => ep.stats.refused_bad_signature += 1,
                                Refusal::Replayed => ep.stats.refused_replayed += 1,
                            }
                            ep.heard_refused(p.from);
                            continue;
                        }
                    }
                    let Ok((header, msg)) = parse(&raw) else {
                        ep.stats.decode_errors += 1;
                        continue;
                    };
                    ep.stats.frames_in += 1;
                    ep.heard(p.from, t_s);
                    self.sim.receive(vehicle, &header, &msg);
                    if let Some(setup) = self.sim.take_signing_setup(vehicle) {
                        let ep = self.endpoint(vehicle);
                        ep.signing.setup(setup.secret_key, setup.initial_timestamp);
                        match ep.signing.key() {
                            Some(key) => {
                                tracing::info!(?vehicle, fingerprint = %key.fingerprint(), "SETUP_SIGNING: keyed")
                            }
                            None => tracing::info!(?vehicle, "SETUP_SIGNING: signing off"),
                        }
                    }
                }
            }
        }
    }

    /// Serialises what the vehicles produced; queues it behind the latency.
    fn collect_downlink(&mut self) {
        let due_s = self.sim.t_s() + self.link.downlink_latency_ms * 1e-3;
        // The rover's companion computer talks on the rover's link, or on
        // its own.
        let companion_msgs = self.sim.drain_companion();
        let companion_msgs = match self.companion.as_mut() {
            Some(ep) => {
                let system_id = u32::from(self.sim.system_id(VehicleId::Ugv));
                for msg in companion_msgs {
                    let bytes = ep.frame(system_id, COMPANION_COMPONENT_ID, &msg);
                    ep.downlink.push_back(Pending { due_s, bytes });
                }
                Vec::new()
            }
            None => companion_msgs,
        };
        // The UAV's landing-target camera talks on the UAV's link.
        let outgoing = [
            (VehicleId::Ugv, COMPONENT_ID, self.sim.drain(VehicleId::Ugv)),
            (VehicleId::Ugv, COMPANION_COMPONENT_ID, companion_msgs),
            (VehicleId::Uav, COMPONENT_ID, self.sim.drain(VehicleId::Uav)),
            (
                VehicleId::Uav,
                PRECLAND_COMPONENT_ID,
                self.sim.drain_landing_target(),
            ),
        ];
        for (vehicle, component_id, msgs) in outgoing {
            if msgs.is_empty() {
                continue;
            }
            let system_id = u32::from(self.sim.system_id(vehicle));
            let cut = self.cut(vehicle);
            for msg in msgs {
                let lost = !cut && self.lost();
                let ep = self.endpoint(vehicle);
                if ep.peer.is_none() && ep.udpout.is_none() {
                    ep.stats.unsent_no_peer += 1;
                    continue;
                }
                if cut {
                    ep.stats.cut_out += 1;
                    continue;
                }
                if lost {
                    ep.stats.lost_out += 1;
                    continue;
                }
                let bytes = ep.frame(system_id, component_id, &msg);
                ep.downlink.push_back(Pending { due_s, bytes });
            }
        }
    }

    /// Sends the datagrams whose latency has passed.
    fn flush_downlink(&mut self) {
        let t_s = self.sim.t_s();
        if let Some(ep) = self.companion.as_mut() {
            while ep.downlink.front().is_some_and(|p| p.due_s <= t_s + 1e-9) {
                let Some(p) = ep.downlink.pop_front() else {
                    break;
                };
                if let Some(to) = ep.udpout {
                    match ep.socket.try_send_to(&p.bytes, to) {
                        Ok(_) => ep.stats.datagrams_out += 1,
                        Err(_) => ep.stats.send_errors += 1,
                    }
                }
            }
        }
        for vehicle in [VehicleId::Ugv, VehicleId::Uav] {
            let ep = self.endpoint(vehicle);
            while ep.downlink.front().is_some_and(|p| p.due_s <= t_s + 1e-9) {
                let Some(p) = ep.downlink.pop_front() else {
                    break;
                };
                let targets = [ep.peer, ep.udpout.filter(|u| Some(*u) != ep.peer)];
                for to in targets.into_iter().flatten() {
                    match ep.socket.try_send_to(&p.bytes, to) {
                        Ok(_) => ep.stats.datagrams_out += 1,
                        Err(e) => {
                            ep.stats.send_errors += 1;
                            tracing::debug!(?vehicle, %to, error = %e, "send failed");
                        }
                    }
                }
            }
        }
    }

    fn publish_stats(&self) {
        let world = self.sim.world();
        let rover = world.rover().state.pos_m;
        let copter = world.copter().state;
        let link = |ep: &Endpoint| LinkStats {
            peer: ep.peer,
            keyed: ep.signing.is_on(),
            ..ep.stats
        };
        let snapshot = ServerStats {
            sim_time_s: self.sim.t_s(),
            ugv: link(&self.ugv),
            uav: link(&self.uav),
            ugv_vehicle: self.sim.counters(VehicleId::Ugv),
            uav_vehicle: self.sim.counters(VehicleId::Uav),
            ugv_pos_m: [rover.x, rover.y],
            uav_pos_m: [copter.pos_m.x, copter.pos_m.y, copter.pos_m.z],
            uav_armed: copter.armed,
            mission_clock_start_s: world.mission_clock_start_s(),
            truth: self.truth.clone(),
        };
        match self.stats.lock() {
            Ok(mut s) => *s = snapshot,
            Err(poisoned) => *poisoned.into_inner() = snapshot,
        }
    }
}

/// Wall time for `sim_s` of sim time.
fn wall(sim_s: f64, speedup: f64) -> Duration {
    Duration::from_secs_f64((sim_s / speedup).clamp(0.0, 1e9))
}

/// Every CRC-valid frame of a datagram, raw (signature and all).
pub fn frames(bytes: &[u8]) -> Vec<MAVLinkMessageRaw> {
    let mut reader = MavlinkReader::new(Cursor::new(bytes));
    let mut frames = Vec::new();
    for _ in 0..MAX_FRAMES_PER_DATAGRAM {
        match reader.read_any_raw_message::<apm::MavMessage>() {
            Ok(raw) => frames.push(raw),
            Err(MessageReadError::Parse(_)) => continue,
            Err(MessageReadError::Io(_)) => break,
        }
    }
    frames
}

/// A raw frame's header and message.
pub fn parse(raw: &MAVLinkMessageRaw) -> Result<(MavHeader, apm::MavMessage), ParserError> {
    let header = MavHeader {
        system_id: raw.system_id(),
        component_id: raw.component_id(),
        sequence: raw.sequence(),
    };
    apm::MavMessage::parse(raw.version(), raw.message_id(), raw.payload()).map(|m| (header, m))
}

/// Every valid frame of a datagram, and the number of CRC-valid frames
/// that did not decode (unknown id, bad enum, size). Signatures are not
/// checked.
pub fn decode(bytes: &[u8]) -> (Vec<(MavHeader, apm::MavMessage)>, u64) {
    let mut decoded = Vec::new();
    let mut errors = 0;
    for raw in frames(bytes) {
        match parse(&raw) {
            Ok(frame) => decoded.push(frame),
            Err(_) => errors += 1,
        }
    }
    (decoded, errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn heartbeat_bytes() -> Vec<u8> {
        let mut bytes = Vec::new();
        let msg = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default());
        mavlink::write_v2_msg(&mut bytes, MavHeader::default(), &msg).expect("in memory");
        bytes
    }

    #[test]
    fn decode_survives_garbage_and_truncation() {
        let hb = heartbeat_bytes();
        let mut bytes = vec![0xFD, 0x02, 0x13, 0x37];
        bytes.extend_from_slice(&hb);
        bytes.extend_from_slice(&[1, 2, 3]);
        bytes.extend_from_slice(&hb);
        let (frames, errors) = decode(&bytes);
        assert_eq!(frames.len(), 2);
        assert_eq!(errors, 0);
        let (frames, _) = decode(&hb[..hb.len() - 3]);
        assert!(frames.is_empty());
        let mut bad_crc = hb.clone();
        let last = bad_crc.len() - 1;
        bad_crc[last] ^= 0xFF;
        assert!(decode(&bad_crc).0.is_empty());
        assert!(decode(&[]).0.is_empty());
    }
}
