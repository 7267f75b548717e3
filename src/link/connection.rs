//! Connection strings and opening them.
//!
//! In: a connection string in MAVProxy / mavlink-router style —
//! `udpin:HOST:PORT` (listen), `udpout:HOST:PORT` (send to), `tcpout:HOST:PORT`
//! (connect to), `serial:PATH:BAUD`. Out: a typed `Endpoint`, then an open
//! MAVLink 2 connection (`mavlink::connect_async` machinery, ardupilotmega).
//!
//! rust-mavlink behaviours the rest of the link must live with (STACK.md):
//! - UDP `recv` never errors (it retries internally): every wait needs a
//!   timeout of its own.
//! - A `udpin` connection sends only to the last peer it heard from; before it
//!   heard anything a send returns `Ok(0)` and sends nothing.
//! - Frames with a bad CRC and unknown ids are skipped silently; only a valid
//!   frame with bad content surfaces as a parse error.
//!
//! `udpin:HOST:0` binds an ephemeral port; `opened.local_addr` tells which
//! (tests bind port 0, never fixed ports).

use crate::link::codec::MavMessage;
use mavlink::{
    AsyncConnectable, AsyncMavConnection, ConnectionAddress, MavlinkVersion, SerialConfig,
    TcpConfig, TcpMode, UdpConfig, UdpMode,
};
use std::fmt;
use std::net::SocketAddr;
use std::str::FromStr;
use std::time::Duration;
use thiserror::Error;

/// The concrete async connection type for the ardupilotmega dialect.
pub type MavConnection = mavlink::AsyncConnection<MavMessage>;

/// How long opening a connection (TCP connect, name lookup) may take.
pub const DEFAULT_OPEN_TIMEOUT: Duration = Duration::from_secs(5);

const FORMS: &str = "udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:PATH:BAUD";

/// Where a vehicle is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Listen on HOST:PORT; replies go to whoever sent last.
    UdpIn { host: String, port: u16 },
    /// Send to HOST:PORT from an ephemeral port.
    UdpOut { host: String, port: u16 },
    /// Connect to a TCP server (ArduPilot SITL's default `tcp:5760`).
    TcpOut { host: String, port: u16 },
    /// A serial device (telemetry radio, USB).
    Serial { path: String, baud: u32 },
}

#[derive(Debug, Error, PartialEq, Eq)]
pub enum EndpointError {
    #[error("connection string is empty; expected {FORMS}")]
    Empty,
    #[error("connection string {input:?} has unknown kind {kind:?}; expected {FORMS}")]
    UnknownKind { input: String, kind: String },
    #[error("connection string {input:?} has no port; write it as {kind}:HOST:PORT")]
    MissingPort { input: String, kind: String },
    #[error("connection string {input:?} has port {port:?}, which is not a number in 0..=65535")]
    BadPort { input: String, port: String },
    #[error("connection string {input:?} has no host; write it as {kind}:HOST:PORT (e.g. {kind}:127.0.0.1:14550)")]
    MissingHost { input: String, kind: String },
    #[error("connection string {input:?} has no baud rate; write it as serial:PATH:BAUD (e.g. serial:/dev/ttyUSB0:57600)")]
    MissingBaud { input: String },
    #[error(
        "connection string {input:?} has baud rate {baud:?}, which is not a positive whole number"
    )]
    BadBaud { input: String, baud: String },
    #[error("connection string {input:?} has no device path; write it as serial:PATH:BAUD")]
    MissingPath { input: String },
    #[error("connection string {input:?} has host {host:?}, which is not an IPv4 address (four numbers 0..=255)")]
    BadHost { input: String, host: String },
}

fn host_port(input: &str, kind: &str, rest: &str) -> Result<(String, u16), EndpointError> {
    // The port is after the last ':' so that "[::1]:14550" works.
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| EndpointError::MissingPort {
            input: input.into(),
            kind: kind.into(),
        })?;
    if port.is_empty() {
        return Err(EndpointError::MissingPort {
            input: input.into(),
            kind: kind.into(),
        });
    }
    let port = port.parse::<u16>().map_err(|_| EndpointError::BadPort {
        input: input.into(),
        port: port.into(),
    })?;
    if host.is_empty() {
        return Err(EndpointError::MissingHost {
            input: input.into(),
            kind: kind.into(),
        });
    }
    // Digits and dots are meant as an IPv4 address: 999.999.1.1 is a typo,
    // not a host name to look up at take-off.
    if host.chars().all(|c| c.is_ascii_digit() || c == '.')
        && host.parse::<std::net::Ipv4Addr>().is_err()
    {
        return Err(EndpointError::BadHost {
            input: input.into(),
            host: host.into(),
        });
    }
    Ok((host.into(), port))
}

impl FromStr for Endpoint {
    type Err = EndpointError;

    fn from_str(input: &str) -> Result<Endpoint, EndpointError> {
        let trimmed = input.trim();
        if trimmed.is_empty() {
            return Err(EndpointError::Empty);
        }
        let (kind, rest) = trimmed.split_once(':').unwrap_or((trimmed, ""));
        match kind {
            "udpin" => {
                let (host, port) = host_port(input, kind, rest)?;
                Ok(Endpoint::UdpIn { host, port })
            }
            "udpout" => {
                let (host, port) = host_port(input, kind, rest)?;
                Ok(Endpoint::UdpOut { host, port })
            }
            "tcpout" => {
                let (host, port) = host_port(input, kind, rest)?;
                Ok(Endpoint::TcpOut { host, port })
            }
            "serial" => {
                let (path, baud) =
                    rest.rsplit_once(':')
                        .ok_or_else(|| EndpointError::MissingBaud {
                            input: input.into(),
                        })?;
                if path.is_empty() {
                    return Err(EndpointError::MissingPath {
                        input: input.into(),
                    });
                }
                match baud.parse::<u32>() {
                    Ok(b) if b > 0 => Ok(Endpoint::Serial {
                        path: path.into(),
                        baud: b,
                    }),
                    _ if baud.is_empty() => Err(EndpointError::MissingBaud {
                        input: input.into(),
                    }),
                    _ => Err(EndpointError::BadBaud {
                        input: input.into(),
                        baud: baud.into(),
                    }),
                }
            }
            other => Err(EndpointError::UnknownKind {
                input: input.into(),
                kind: other.into(),
            }),
        }
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Endpoint::UdpIn { host, port } => write!(f, "udpin:{host}:{port}"),
            Endpoint::UdpOut { host, port } => write!(f, "udpout:{host}:{port}"),
            Endpoint::TcpOut { host, port } => write!(f, "tcpout:{host}:{port}"),
            Endpoint::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
        }
    }
}

impl Endpoint {
    /// Whether this endpoint can only answer a peer it has heard from.
    pub fn is_listener(&self) -> bool {
        matches!(self, Endpoint::UdpIn { .. })
    }
}

#[derive(Debug, Error)]
pub enum OpenError {
    #[error("could not open {endpoint}: {source}; check the address, port or device")]
    Io {
        endpoint: String,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "opening {endpoint} took longer than {timeout_s} s; is the vehicle (or SITL) running?"
    )]
    Timeout { endpoint: String, timeout_s: f64 },
}

/// An open connection, set to MAVLink 2.
pub struct OpenedConnection {
    pub connection: MavConnection,
    /// The bound local address of a `udpin` endpoint (useful with port 0).
    pub local_addr: Option<SocketAddr>,
}

fn strip_brackets(host: &str) -> &str {
    host.strip_prefix('[')
        .and_then(|h| h.strip_suffix(']'))
        .unwrap_or(host)
}

async fn open_inner(endpoint: &Endpoint) -> std::io::Result<OpenedConnection> {
    let mut local_addr = None;
    let address: ConnectionAddress = match endpoint {
        Endpoint::UdpIn { host, port } => {
            // Bind ourselves so that port 0 works and the caller learns the port.
            let socket = tokio::net::UdpSocket::bind((strip_brackets(host), *port)).await?;
            local_addr = Some(socket.local_addr()?);
            UdpConfig::from_socket(socket.into_std()?, UdpMode::Udpin)?.into()
        }
        Endpoint::UdpOut { host, port } => {
            UdpConfig::new(format!("{host}:{port}"), UdpMode::Udpout).into()
        }
        Endpoint::TcpOut { host, port } => {
            TcpConfig::new(format!("{host}:{port}"), TcpMode::TcpOut).into()
        }
        Endpoint::Serial { path, baud } => SerialConfig::new(path.clone(), *baud).into(),
    };
    let mut connection = address.connect_async::<MavMessage>().await?;
    connection.set_protocol_version(MavlinkVersion::V2);
    Ok(OpenedConnection {
        connection,
        local_addr,
    })
}

/// Opens `endpoint` (MAVLink 2), giving up after `open_timeout`.
pub async fn open(
    endpoint: &Endpoint,
    open_timeout: Duration,
) -> Result<OpenedConnection, OpenError> {
    match tokio::time::timeout(open_timeout, open_inner(endpoint)).await {
        Ok(Ok(opened)) => Ok(opened),
        Ok(Err(source)) => Err(OpenError::Io {
            endpoint: endpoint.to_string(),
            source,
        }),
        Err(_) => Err(OpenError::Timeout {
            endpoint: endpoint.to_string(),
            timeout_s: open_timeout.as_secs_f64(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Endpoint, EndpointError> {
        s.parse()
    }

    #[test]
    fn parses_the_four_kinds() {
        assert_eq!(
            parse("udpin:0.0.0.0:14550"),
            Ok(Endpoint::UdpIn {
                host: "0.0.0.0".into(),
                port: 14550
            })
        );
        assert_eq!(
            parse("udpout:192.168.1.10:14551"),
            Ok(Endpoint::UdpOut {
                host: "192.168.1.10".into(),
                port: 14551
            })
        );
        assert_eq!(
            parse("tcpout:localhost:5760"),
            Ok(Endpoint::TcpOut {
                host: "localhost".into(),
                port: 5760
            })
        );
        assert_eq!(
            parse("serial:/dev/ttyUSB0:57600"),
            Ok(Endpoint::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 57600
            })
        );
        assert_eq!(
            parse("udpin:[::1]:0"),
            Ok(Endpoint::UdpIn {
                host: "[::1]".into(),
                port: 0
            })
        );
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "udpin:127.0.0.1:14550",
            "udpout:10.0.0.2:14555",
            "tcpout:127.0.0.1:5760",
            "serial:/dev/serial/by-id/usb-ArduPilot:921600",
        ] {
            let e = parse(s).expect("valid");
            assert_eq!(e.to_string(), s);
        }
    }

    #[test]
    fn bad_strings_say_what_to_write() {
        assert_eq!(parse("  "), Err(EndpointError::Empty));
        let e = parse("udp:127.0.0.1:14550").expect_err("udp is not a kind");
        assert!(e.to_string().contains("unknown kind \"udp\""), "{e}");
        assert!(e.to_string().contains("udpin:HOST:PORT"));
        let e = parse("udpin:127.0.0.1").expect_err("no port");
        assert!(matches!(
            e,
            EndpointError::BadPort { .. } | EndpointError::MissingPort { .. }
        ));
        let e = parse("udpin:14550").expect_err("no host");
        assert!(matches!(e, EndpointError::MissingPort { .. }), "{e:?}");
        let e = parse("udpout::14550").expect_err("empty host");
        assert!(matches!(e, EndpointError::MissingHost { .. }));
        let e = parse("tcpout:host:99999").expect_err("port too big");
        assert!(e.to_string().contains("\"99999\""), "{e}");
        let e = parse("tcpout:host:").expect_err("empty port");
        assert!(matches!(e, EndpointError::MissingPort { .. }));
        let e = parse("serial:/dev/ttyUSB0").expect_err("no baud");
        assert!(matches!(e, EndpointError::MissingBaud { .. }), "{e:?}");
        let e = parse("serial:/dev/ttyUSB0:fast").expect_err("bad baud");
        assert!(e.to_string().contains("\"fast\""));
        assert!(matches!(
            parse("serial:/dev/ttyUSB0:0"),
            Err(EndpointError::BadBaud { .. })
        ));
        assert!(matches!(
            parse("serial::57600"),
            Err(EndpointError::MissingPath { .. })
        ));
        assert!(matches!(
            parse("serial:57600"),
            Err(EndpointError::MissingBaud { .. })
        ));
    }

    #[tokio::test]
    async fn udpin_on_port_zero_reports_its_port() {
        let e = parse("udpin:127.0.0.1:0").expect("valid");
        let opened = open(&e, DEFAULT_OPEN_TIMEOUT).await.expect("bind");
        let addr = opened.local_addr.expect("udpin has a local address");
        assert_ne!(addr.port(), 0);
        assert!(e.is_listener());
    }

    #[tokio::test]
    async fn tcpout_to_a_closed_port_fails_with_the_endpoint() {
        // Bind then drop a listener so that the port is (very likely) closed.
        let port = {
            let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
            l.local_addr().expect("addr").port()
        };
        let e = parse(&format!("tcpout:127.0.0.1:{port}")).expect("valid");
        let err = open(&e, DEFAULT_OPEN_TIMEOUT)
            .await
            .err()
            .expect("nobody listens");
        assert!(err
            .to_string()
            .contains(&format!("tcpout:127.0.0.1:{port}")));
    }
}
