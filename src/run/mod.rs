//! The shells that carry out the supervisor's actions: over real MAVLink
//! links, and in lockstep with tandem-sitl; run folders and batches.
//!
//! - [`udp`]: the async loop around the supervisor for real links (and
//!   tandem-sitl over UDP).
//! - [`lockstep`]: the supervisor against tandem-sitl's vehicles in
//!   simulated time, no sockets.
//! - [`folder`]: run folders (mission, steps CSV, tlog, summary, arcs, plots).
//! - [`batch`]: seeded variations of a mission flown in parallel.
pub mod batch;
pub mod folder;
pub mod lockstep;
pub mod shell;
pub mod udp;
