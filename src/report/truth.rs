//! The simulated world's record of a run (tandem-sitl's [`Truth`]) as the
//! run summary's figures: touchdowns, clearances and collisions in mission
//! time, and the moving obstacles' trails as the world moved them.

use crate::report::record::SimRun;
use crate::report::summary::{WorldTouchdown, WorldTruth};
use tandem_sitl::physics::Truth;

/// The moving obstacles' trails as the world moved them (an obstacle that
/// gives way leaves its computed track), to the run's end.
pub fn trails_from_truth(run: &mut SimRun, truth: &Truth) {
    let end_s = run.summary.duration_s;
    for (trace, trail) in run.obstacles.iter_mut().zip(&truth.obstacle_trails) {
        if !trail.is_empty() {
            trace.trail = trail
                .iter()
                .copied()
                .filter(|p| p[0] <= end_s + 1e-9)
                .collect();
        }
    }
}

/// The world's record in mission time; `world_t0_s` is the world time the
/// mission started at.
pub fn world_truth(truth: &Truth, world_t0_s: f64) -> WorldTruth {
    WorldTruth {
        touchdowns: truth
            .touchdowns
            .iter()
            // A touchdown before the mission is the start-up's, not a landing.
            .filter(|td| td.t_s >= world_t0_s)
            .map(|td| WorldTouchdown {
                t_s: td.t_s - world_t0_s,
                ugv_speed_mps: td.rover_speed_mps,
                offset_m: td.offset_m,
                on_platform: td.on_platform,
            })
            .collect(),
        min_clearance_m: truth.min_clearance_m,
        collisions: truth.collisions,
    }
}
