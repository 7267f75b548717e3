//! tandem: a MAVLink field controller that drives a ground rover (UGV) and a
//! multicopter (UAV) as one formation (thesis method, DESIGN.md).
//!
//! # Layout
//! Bottom-up, as `src/LAYERS` lists them; a module imports only from the
//! ones below it.
//! - [`core`]: the pure method, numbers in and out: frames, expressions,
//!   paths, ellipses, the formation, the relative-position estimate, the
//!   control law.
//! - [`avoid`]: obstacle tracks, the chapter-3 planner, planning against time.
//! - [`link`]: all MAVLink I/O: the codec (raw integers ⇄ typed values),
//!   connections, the mission frame, the vehicle clock, signing, `.tlog` files.
//! - [`mission`]: mission files: raw TOML → validated `Mission`, limits,
//!   errors with line numbers, and the world a mission describes for tandem-sitl.
//! - [`executor`]: the phases (take off, navigate, land, ride, hold) as a
//!   pure `Executor::step(observation)`; how a run ends; `tandem identify`.
//! - [`supervisor`]: sans-IO run logic: decoded frames and ticks in; frames
//!   to send, control steps, events and the run's end out (start-up,
//!   failsafes, safe end). No sockets or clocks: time is an argument.
//! - [`report`]: step records, the run summary (DESIGN.md section 7), plots.
//! - [`run`]: the shells that carry out the supervisor's actions over real
//!   links and in lockstep; run folders; batches.
//!
//! Everything below `run` is sans-IO: numbers in, numbers out. `run` is the
//! only place where time and transport meet the supervisor.
pub mod avoid;
pub mod core;
pub mod executor;
pub mod link;
pub mod mission;
pub mod report;
pub mod run;
pub mod supervisor;
