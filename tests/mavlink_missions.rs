//! The thesis missions flown over MAVLink/UDP against the in-process
//! `tandem-sitl`, through the same runner as real vehicles (issue 3).

mod common;

use tandem::runner::{self, SitlRunOptions};
use tandem::summary::RunSummary;

/// Simulated time runs this many times faster than the wall clock.
const SPEEDUP: f64 = 10.0;

async fn fly_udp(m: &tandem::mission::Mission, opts: SitlRunOptions) -> RunSummary {
    let (summary, _stats) = runner::fly_on_sitl(m, &opts, std::future::pending(), &mut |_| {})
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    summary
}

fn opts() -> SitlRunOptions {
    SitlRunOptions {
        speedup: SPEEDUP,
        ..SitlRunOptions::default()
    }
}

/// GIVEN the figure eight at Vmax 0.65 (thesis 4.1.1), no latency or noise,
/// WHEN flown over UDP, THEN the issue-2 thresholds hold.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn figure_eight_vmax065_over_udp() {
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let s = fly_udp(&m, opts()).await;
    assert!(s.completed, "{}", s.human());
    assert!(s.path_error_rms_m <= 0.02, "{}", s.human());
    assert!(s.uav_formation_error_rms_m <= 0.08, "{}", s.human());
    common::assert_landings_on_platform(&s, 0.05);
    let link = s.link.expect("link counts");
    assert!(link.sent > 500 && link.received > 1000, "{link:?}");
}
