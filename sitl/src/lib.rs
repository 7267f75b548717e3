//! tandem-sitl: a stand-in for ArduRover + ArduCopter that tandem is tested
//! against. It must not depend on `tandem`: it is the test oracle and keeps
//! its own models and kinematics.
//!
//! # Layout
//! - [`physics`]: sans-IO vehicle physics in a world ENU frame — the rover
//!   (unicycle), the copter (thesis model 2.8), the world with the landing
//!   platform, obstacles and contacts, and seeded measurement noise. Pure
//!   `step(command, dt_s)`; no clocks, sockets or MAVLink.
//! - The MAVLink stand-in (ArduPilot-like modes, commands, telemetry) is to
//!   come, built on top of [`physics::World`].
pub mod physics;

pub use physics::{World, WorldConfig};
