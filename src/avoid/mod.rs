//! Obstacles: what the formation has seen and how it steers round it
//! (thesis chapter 3, and moving obstacles beyond it).
//!
//! - [`tracking`]: obstacle reports associated into tracks with velocities.
//! - [`planner`]: the chapter-3 planner: circles (or one ellipse per
//!   cluster) that cut the path, and the arcs round them.
//! - [`moving`]: planning against time: speed profiles checked against the
//!   predicted motion of moving tracks.
//! - [`trace`]: the arcs given, as plain data for the run folder.
pub mod moving;
pub mod planner;
pub mod trace;
pub mod tracking;
