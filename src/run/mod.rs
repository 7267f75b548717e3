//! The shells that carry out the supervisor's actions: over real MAVLink
//! links, and in lockstep with tandem-sitl; run folders and batches.
//!
//! - [`udp`]: the async loop around the supervisor for real links (and
//!   tandem-sitl over UDP).
//! - [`lockstep`]: the supervisor against tandem-sitl's vehicles in
//!   simulated time, no sockets.
//! - [`shell`]: what carries out the supervisor's actions, for both.
//! - [`router`]: the operator's ground stations beside tandem (forwarding).
//! - [`flight`]: a flight into its run folder, whatever flies it (`tandem
//!   sim`, `tandem run`).
//! - [`identify`]: `tandem identify` into its folder.
//! - [`folder`]: run folders (mission, steps CSV, tlog, summary, arcs, plots).
//! - [`batch`]: seeded variations of a mission flown in parallel.
pub mod batch;
pub mod flight;
pub mod folder;
pub mod identify;
pub mod lockstep;
pub mod router;
pub mod shell;
pub mod udp;
