//! All MAVLink I/O. Everything else in tandem is pure; this module is the
//! shell that turns the controller's ENU numbers into ArduPilot messages and
//! the vehicles' messages into `Telemetry`.
//!
//! # Layout
//! - [`codec`]: MAVLink ⇄ domain types, pure. The only place where raw MAVLink
//!   integers, enum numbers and type masks appear. Encoders refuse NaN and
//!   over-limit values (`SetpointLimits`); the decoder refuses NaN/absurd ones.
//! - [`frame`]: places each vehicle's local NED (relative to its own EKF
//!   origin, from GPS_GLOBAL_ORIGIN) into the one mission ENU frame.
//! - [`connection`]: `udpin:` / `udpout:` / `tcpout:` / `serial:` strings →
//!   `Endpoint` → an open MAVLink 2 connection.
//! - [`vehicle`]: `VehicleLink`, one per vehicle / system id: the telemetry
//!   reader task, the 1 Hz controller HEARTBEAT, acknowledged commands with
//!   retries, and the UGV / UAV setpoints.
//!
//! Typical use: `VehicleLink::connect_with(&endpoint, LinkConfig::new("ugv",
//! 1, limits))`, `wait_heartbeat`, `request_message_interval` for the streams
//! the controller reads (ArduPilot sends almost nothing unasked),
//! `request_message(GpsGlobalOrigin)`, `set_mode(RoverMode::Guided)`, `arm`,
//! then `send_ugv_setpoint` every control period (≥ 10 Hz: both firmwares
//! stop a vehicle whose setpoints pause for 3 s, which is not a failsafe to
//! rely on) while checking `telemetry()` freshness.
//!
//! Known limitations: see each module; in short, garbage and bad-CRC frames
//! are skipped by rust-mavlink without a count, one command is in flight per
//! vehicle, and MAVLink signing is not configured yet.
pub mod codec;
pub mod connection;
pub mod frame;
pub mod vehicle;

pub use codec::{CopterMode, RoverMode, SetpointLimits, TelemetryMessage, VehicleMode};
pub use connection::Endpoint;
pub use frame::{GeoPoint, MissionFrame};
pub use vehicle::{LinkConfig, LinkError, Telemetry, VehicleLink};
