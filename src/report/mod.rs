//! What a run leaves: the per-step records, the run summary (DESIGN.md
//! section 7) judged by the simulated world where there is one, and plots.
//!
//! - [`record`]: the steps of a run as rows, arcs and obstacle traces.
//! - [`summary`]: the run summary and the figures computed from the steps.
//! - [`plots`]: the thesis-style SVG plots of a run folder.
//! - [`truth`]: the simulated world's record of a run (touchdowns,
//!   clearances, collisions, the moving obstacles' trails) as summary figures.
pub mod plots;
pub mod record;
pub mod summary;
pub mod truth;
