//! Everything a SITL server is started with ([`SitlConfig`]): the
//! simulation, the link, sim time's speed-up, the sockets and the signing
//! key already on the vehicles.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use super::{ConfigError, LinkConfig, SimConfig};
use crate::signing::SecretKey;

/// Default UDP ports of the binary: one above MAVProxy's usual 14550 each.
pub const DEFAULT_UGV_PORT: u16 = 14551;
pub const DEFAULT_UAV_PORT: u16 = 14552;

/// Everything [`crate::server::Sitl::start`] needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SitlConfig {
    pub sim: SimConfig,
    pub link: LinkConfig,
    /// Sim time per wall-clock time (> 0; 1 = real time).
    pub speedup: f64,
    /// Address the two sockets bind to.
    pub bind_ip: IpAddr,
    /// UDP ports; 0 lets the OS choose (the handle reports the bound ones).
    pub ugv_port: u16,
    pub uav_port: u16,
    /// Fixed destinations that get everything a vehicle sends, besides the
    /// last peer that spoke to it (like ArduPilot's `--serial0 udpclient:`).
    pub ugv_udpout: Option<SocketAddr>,
    pub uav_udpout: Option<SocketAddr>,
    /// The rover's companion computer on a link of its own: it sends to this
    /// address (as a companion's MAVLink router would) from its own socket.
    /// `None`: it talks on the rover's link.
    pub companion_udpout: Option<SocketAddr>,
    /// The MAVLink 2 signing key already on both vehicles (and the rover's
    /// companion): they check what they hear and sign what they send.
    /// `None`: unkeyed until a SETUP_SIGNING message keys a vehicle.
    pub signing_key: Option<SecretKey>,
}

impl Default for SitlConfig {
    fn default() -> Self {
        Self {
            sim: SimConfig::default(),
            link: LinkConfig::default(),
            speedup: 1.0,
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            ugv_port: 0,
            uav_port: 0,
            ugv_udpout: None,
            uav_udpout: None,
            companion_udpout: None,
            signing_key: None,
        }
    }
}

impl SitlConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.sim.validate()?;
        self.link.validate()?;
        if !(self.speedup.is_finite() && self.speedup > 0.0 && self.speedup <= 1000.0) {
            return Err(ConfigError::OutOfRange {
                key: "speedup",
                value: self.speedup,
                expected: "give a factor above 0 and at most 1000",
            });
        }
        Ok(())
    }
}
