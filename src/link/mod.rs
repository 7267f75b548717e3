//! All MAVLink I/O pieces. Everything else in tandem is pure; this module
//! turns the controller's ENU numbers into ArduPilot messages and the
//! vehicles' messages into domain types, and names the connections.
//!
//! # Layout
//! - [`codec`]: MAVLink ⇄ domain types, pure. The only place where raw MAVLink
//!   integers, enum numbers and type masks appear. Encoders refuse NaN and
//!   over-limit values (`SetpointLimits`); the decoder refuses NaN/absurd ones.
//! - [`frame`]: places each vehicle's local NED (relative to its own EKF
//!   origin, from GPS_GLOBAL_ORIGIN) into the one mission ENU frame.
//! - [`clock`]: the vehicles' clock (their `time_boot_ms`) seen from the
//!   local one, so that every timer runs in vehicle time.
//! - [`connection`]: `udpin:` / `udpout:` / `tcpout:` / `serial:` strings →
//!   `Endpoint` → an open MAVLink 2 connection.
//! - [`signing`]: MAVLink 2 signing as ArduPilot does it: the key (from a
//!   file or an environment variable), signed frames out, each frame heard
//!   accepted or refused with why.
//! - [`tlog`]: `.tlog` telemetry logs (MAVProxy's format) of every frame
//!   sent and heard.
//!
//! What is said on the links and when — heartbeats, streams, commands and
//! their acks, setpoints, failsafes — is the sans-IO
//! [`crate::supervisor`]'s; the async loop that moves its frames is
//! [`crate::run::udp`].
//!
//! Known limitations: garbage and bad-CRC frames are skipped by rust-mavlink
//! without a count.
pub mod clock;
pub mod codec;
pub mod connection;
pub mod frame;
pub mod signing;
pub mod tlog;

pub use codec::{CopterMode, RoverMode, SetpointLimits, TelemetryMessage, VehicleMode};
pub use connection::Endpoint;
pub use frame::{GeoPoint, MissionFrame};

/// ArduPilot's default SYSID_MYGCS: the id its GCS failsafe listens to.
pub const DEFAULT_OUR_SYSTEM_ID: u8 = 255;
/// MAV_COMP_ID_MISSIONPLANNER, what ground stations conventionally use.
pub const DEFAULT_OUR_COMPONENT_ID: u8 = 190;
