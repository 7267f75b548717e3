//! tandem-sitl: a stand-in for ArduRover + ArduCopter that tandem is tested
//! against. It must not depend on `tandem`: it is the test oracle and keeps
//! its own models and kinematics.
//!
//! # Layout
//! - [`physics`]: sans-IO vehicle physics in a world ENU frame — the rover
//!   (unicycle), the copter (ArduCopter 4.7-like by default, measured on the
//!   firmware; the thesis model 2.8 on request), the world with the landing
//!   platform, obstacles and contacts, and seeded measurement noise. Pure
//!   `step(command, dt_s)`; no clocks, sockets or MAVLink.
//! - [`vehicle`]: the sans-IO ArduPilot stand-in — ArduCopter / ArduRover
//!   modes, commands, acks, refusals and telemetry streams — taking decoded
//!   MAVLink and sim time, driving [`physics::World`] ([`vehicle::Sim`]).
//! - [`config`]: what a run starts from (world, vehicles, EKF origins, link
//!   impairments, sockets) and the lenient mission-file reader.
//! - [`server`]: tokio UDP server, one socket per vehicle, sim time at a
//!   speed-up factor, latency / loss / cut-outs, [`server::Sitl::start`].
//! - [`signing`]: MAVLink 2 signing as ArduPilot checks and applies it
//!   (sans-IO; the server keeps one per vehicle).
//! - `main.rs`: the `tandem-sitl` binary.
pub mod config;
pub mod physics;
pub mod server;
pub mod signing;
pub mod vehicle;
pub mod wire;

pub use physics::{World, WorldConfig};
