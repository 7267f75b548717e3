//! tandem-sitl: a stand-in for ArduRover + ArduCopter that tandem is tested
//! against. It must not depend on `tandem`: it is the test oracle and keeps
//! its own models and kinematics.
//!
//! # Layout
//! Bottom-up (`LAYERS`); a module uses only the ones above it in this list.
//! - [`physics`]: sans-IO vehicle physics in a world ENU frame — the rover
//!   (unicycle), the copter (ArduCopter 4.7-like by default, measured on the
//!   firmware; the thesis model 2.8 on request), the world with the landing
//!   platform, obstacles and their motions, contacts, and seeded measurement
//!   noise. Pure `step(command, dt_s)`; no clocks, sockets or MAVLink.
//! - [`signing`]: MAVLink 2 signing as ArduPilot checks and applies it, and
//!   the key (sans-IO; the server keeps one per vehicle).
//! - [`config`]: what a run starts from — world, vehicles, EKF origins,
//!   sensors, link impairments, sockets — as plain values with their
//!   defaults and checks, and the lenient mission-file reader that fills
//!   them ([`config::mission_file`], with the obstacle-motion reader tandem
//!   shares).
//! - [`vehicle`]: the sans-IO ArduPilot stand-in — ArduCopter / ArduRover
//!   modes, commands, acks, refusals and telemetry streams, the rover's
//!   obstacle companion and the UAV's landing-target camera — taking decoded
//!   MAVLink and sim time, driving [`physics::World`] ([`vehicle::Sim`]).
//! - [`wire`]: the link's impairments (latency, loss, cut-outs) on items in
//!   sim time, sans-IO, for in-process runs (tandem's lockstep runner); the
//!   same rules as the server's.
//! - [`server`]: tokio UDP server, one socket per vehicle, sim time at a
//!   speed-up factor, latency / loss / cut-outs, [`server::Sitl::start`].
//! - `main.rs`: the `tandem-sitl` binary.
pub mod config;
pub mod physics;
pub mod server;
pub mod signing;
pub mod vehicle;
pub mod wire;

pub use physics::{World, WorldConfig};
