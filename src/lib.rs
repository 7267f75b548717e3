//! tandem: a MAVLink field controller that drives a ground rover (UGV) and a
//! multicopter (UAV) as one formation (thesis method, DESIGN.md).
//!
//! # Layout
//! - [`frames`]: ENU / NED newtypes and the one place they convert.
//! - [`expr`]: mission-file expressions (`0.8*sin(2*pi*s/100)`, `psi1 + pi`).
//! - [`path`]: sampled mission paths, windowed closest point, tangent, curvature.
//! - [`formation`]: formation transforms and Jacobians (thesis 2.16–2.19, 2.26–2.27, 2.41).
//! - [`control`]: the control layers (2.20–2.43) and the controller that joins them.
//! - [`avoidance`]: the obstacle avoidance planner of chapter 3.
//! - [`ellipse`]: ellipses enclosing clusters of avoidance circles (issue 12).
//! - [`mission`]: mission files, validation, phases.
//! - [`phases`]: the mission phases (take off, navigate, land, ride, hold) as a pure executor.
//! - [`identify`]: excitation plans and the fit of an airframe's response.
//! - [`supervisor`]: sans-IO run logic: decoded frames and ticks in; frames to
//!   send, control steps, events and the run's end out (start-up checklist,
//!   failsafes, safe end). No sockets or clocks: time is an argument.
//! - [`record`], [`summary`], [`outcome`]: the step records, the run summary
//!   (DESIGN.md section 7), and how a run ended, typed.
//! - [`link`]: all MAVLink I/O: the codec, connections, the vehicle clock,
//!   MAVLink 2 signing.
//! - [`runner`]: the thin async loop that feeds the supervisor from real links.
//! - [`sim`]: the same supervisor in lockstep with the `tandem-sitl` vehicles.
//! - [`tlog`]: MAVLink telemetry logs (`.tlog`) written and read back.
//! - [`runlog`]: run folders (mission, steps CSV, tlog, summary, arcs, plots) and reports.
//! - [`plots`]: the thesis-style SVG plots of a run folder.
//! - [`batch`]: seeded variations of a mission flown in parallel, with percentiles.
//!
//! Everything above `link` is pure: numbers in, numbers out, no sockets or clocks.
//! `runner` and `sim` are the only places time and transport meet the supervisor.
pub mod avoidance;
pub mod batch;
pub mod control;
pub mod ellipse;
pub mod expr;
pub mod formation;
pub mod frames;
pub mod identify;
pub mod link;
pub mod mission;
pub mod moving;
pub mod outcome;
pub mod path;
pub mod phases;
pub mod plots;
pub mod record;
pub mod relative;
pub mod runlog;
pub mod runner;
pub mod sim;
pub mod summary;
pub mod supervisor;
pub mod tlog;
pub mod tracking;
