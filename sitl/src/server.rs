//! The MAVLink-over-UDP shell around [`Sim`]: one UDP socket per vehicle,
//! sim time at a speed-up factor, and the link's impairments.
//!
//! In: a [`SitlConfig`]. Out: a [`SitlHandle`] with the bound addresses, a
//! [`ServerStats`] snapshot and `shutdown()`. Each socket answers whoever
//! spoke to it last (and, if configured, a fixed `udpout` destination as
//! well), so a ground station or tandem can connect with `udpout:ADDR`.
//! Frames are read with `MavlinkReader` (MAVLink 1 or 2, several per
//! datagram) and written one per datagram with `write_v2_msg`, system id of
//! the vehicle, component 1.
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
//! Known limitations: one peer per vehicle at a time (the last one heard)
//! plus one fixed `udpout`; no TCP or serial; MAVLink signing is not
//! checked.

use std::future::Future;
use std::io::Cursor;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use mavlink::dialects::ardupilotmega as apm;
use mavlink::error::{MessageReadError, ParserError};
use mavlink::{MavHeader, MavlinkReader};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use tokio::net::UdpSocket;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tokio::time::{sleep_until, Duration, Instant};

use crate::config::{ConfigError, LinkConfig, SitlConfig, VehicleId, PHYSICS_STEP_S};
use crate::vehicle::companion::COMPANION_COMPONENT_ID;
use crate::vehicle::{Sim, VehicleCounters, COMPONENT_ID};

/// Largest sim-time lag made up in one wake-up, s.
pub const MAX_CATCH_UP_S: f64 = 2.0;
/// Frames read from one datagram at most (a full one holds fewer).
const MAX_FRAMES_PER_DATAGRAM: usize = 128;
/// Receive buffer: larger than any UDP datagram a MAVLink peer sends.
const RECV_BUFFER_BYTES: usize = 65_536;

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
    /// Messages produced while no peer was known (nothing to send to).
    pub unsent_no_peer: u64,
    /// Socket send failures.
    pub send_errors: u64,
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
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<()>>,
}

impl SitlHandle {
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
        let companion = match config.companion_udpout {
            Some(to) => Some(Endpoint::new(
                bind("companion", SocketAddr::new(config.bind_ip, 0)).await?,
                Some(to),
            )),
            None => None,
        };
        tracing::info!(%ugv_addr, %uav_addr, speedup = config.speedup, "tandem-sitl listening");
        let stats = Arc::new(Mutex::new(ServerStats::default()));
        let (stop_tx, stop_rx) = oneshot::channel();
        let server = Server {
            sim,
            link: config.link.clone(),
            speedup: config.speedup,
            ugv: Endpoint::new(ugv, config.ugv_udpout),
            uav: Endpoint::new(uav, config.uav_udpout),
            companion,
            rng: SmallRng::seed_from_u64(config.link.seed),
            stats: Arc::clone(&stats),
            truth: crate::physics::Truth::default(),
        };
        let task = tokio::spawn(server.run(async move {
            let _ = stop_rx.await;
        }));
        Ok(SitlHandle {
            ugv_addr,
            uav_addr,
            stats,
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

/// One vehicle's socket, peer and queues.
struct Endpoint {
    socket: UdpSocket,
    peer: Option<SocketAddr>,
    udpout: Option<SocketAddr>,
    uplink: std::collections::VecDeque<Pending>,
    downlink: std::collections::VecDeque<Pending>,
    sequence: u8,
    stats: LinkStats,
}

impl Endpoint {
    fn new(socket: UdpSocket, udpout: Option<SocketAddr>) -> Self {
        Self {
            socket,
            peer: None,
            udpout,
            uplink: Default::default(),
            downlink: Default::default(),
            sequence: 0,
            stats: LinkStats::default(),
        }
    }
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
        if ep.peer != Some(from) {
            tracing::debug!(?vehicle, %from, "new peer");
            ep.peer = Some(from);
        }
        ep.uplink.push_back(Pending { due_s, bytes });
    }

    /// Decodes and hands over the datagrams whose latency has passed.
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
                let (frames, decode_errors) = decode(&p.bytes);
                let ep = self.endpoint(vehicle);
                ep.stats.frames_in += frames.len() as u64;
                ep.stats.decode_errors += decode_errors;
                if frames.is_empty() && decode_errors == 0 {
                    ep.stats.garbage_datagrams += 1;
                }
                for (header, msg) in frames {
                    self.sim.receive(vehicle, &header, &msg);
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
                    let header = MavHeader {
                        system_id,
                        component_id: COMPANION_COMPONENT_ID,
                        sequence: ep.sequence,
                    };
                    ep.sequence = ep.sequence.wrapping_add(1);
                    let mut bytes = Vec::with_capacity(64);
                    if mavlink::write_v2_msg(&mut bytes, header, &msg).is_ok() {
                        ep.downlink.push_back(Pending { due_s, bytes });
                    }
                }
                Vec::new()
            }
            None => companion_msgs,
        };
        let outgoing = [
            (VehicleId::Ugv, COMPONENT_ID, self.sim.drain(VehicleId::Ugv)),
            (VehicleId::Ugv, COMPANION_COMPONENT_ID, companion_msgs),
            (VehicleId::Uav, COMPONENT_ID, self.sim.drain(VehicleId::Uav)),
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
                let header = MavHeader {
                    system_id,
                    component_id,
                    sequence: ep.sequence,
                };
                ep.sequence = ep.sequence.wrapping_add(1);
                let mut bytes = Vec::with_capacity(64);
                if mavlink::write_v2_msg(&mut bytes, header, &msg).is_ok() {
                    ep.downlink.push_back(Pending { due_s, bytes });
                } else {
                    ep.stats.send_errors += 1;
                }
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
        let snapshot = ServerStats {
            sim_time_s: self.sim.t_s(),
            ugv: self.ugv.stats,
            uav: self.uav.stats,
            ugv_vehicle: self.sim.counters(VehicleId::Ugv),
            uav_vehicle: self.sim.counters(VehicleId::Uav),
            ugv_pos_m: [rover.x, rover.y],
            uav_pos_m: [copter.pos_m.x, copter.pos_m.y, copter.pos_m.z],
            uav_armed: copter.armed,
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

/// Every valid frame of a datagram, and the number of CRC-valid frames
/// that did not decode.
pub fn decode(bytes: &[u8]) -> (Vec<(MavHeader, apm::MavMessage)>, u64) {
    let mut reader = MavlinkReader::new(Cursor::new(bytes));
    let mut frames = Vec::new();
    let mut errors = 0;
    for _ in 0..MAX_FRAMES_PER_DATAGRAM {
        match reader.read_any_message::<apm::MavMessage>() {
            Ok(frame) => frames.push(frame),
            Err(MessageReadError::Parse(
                ParserError::InvalidEnum { .. }
                | ParserError::UnknownMessage { .. }
                | ParserError::InvalidPayloadSize { .. }
                | ParserError::BytesError(_),
            )) => errors += 1,
            Err(_) => break,
        }
    }
    (frames, errors)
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
