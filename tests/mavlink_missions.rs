//! The thesis missions flown over MAVLink/UDP against the in-process
//! `tandem-sitl`, through the same runner as real vehicles, judged by the
//! simulated world (`summary.source`).

mod common;

use tandem::report::summary::RunSummary;
use tandem::run::udp::{self, SitlRunOptions};

const SPEEDUP: f64 = common::UDP_TEST_SPEEDUP;

async fn fly_udp(m: &tandem::mission::Mission, opts: SitlRunOptions) -> RunSummary {
    let (run, _stats) =
        udp::fly_on_sitl(m, &opts, tandem::run::udp::Shutdown::never(), &mut |_| {})
            .await
            .unwrap_or_else(|e| panic!("{e:#}"));
    common::assert_judged_by_world(&run.summary);
    run.summary
}

/// The same mission in lockstep gives the same figures: UAV
/// formation and path error rms within 10 % (measured within 7 % at 10× and
/// 1× on 4.1.1, 4.1.2 and 4.3.2).
fn assert_agrees_with_lockstep(m: &tandem::mission::Mission, udp: &RunSummary) {
    let lockstep = tandem::run::lockstep::run_lockstep(
        m,
        &tandem::run::lockstep::SimOptions::default(),
        &mut |_| {},
    )
    .expect("lockstep flies")
    .summary;
    // The path error is a centimetre, so wall-clock jitter of the UDP run
    // moves it by more than 10 %: 4.1.1 measured 0.0094 m in lockstep and
    // 0.0094-0.0105 m over UDP across fresh-clone CI runs.
    for (what, a, b, tolerance) in [
        (
            "UAV formation error rms",
            common::measured(udp, "UAV formation error rms", udp.uav_formation_error_rms_m),
            common::measured(
                &lockstep,
                "UAV formation error rms",
                lockstep.uav_formation_error_rms_m,
            ),
            0.10,
        ),
        (
            "path error rms",
            common::measured(udp, "path error rms", udp.path_error_rms_m),
            common::measured(&lockstep, "path error rms", lockstep.path_error_rms_m),
            0.15,
        ),
    ] {
        assert!(
            (a - b).abs() <= tolerance * b,
            "{what}: {a:.4} m over UDP, {b:.4} m in lockstep\nUDP: {}\nlockstep: {}",
            udp.human(),
            lockstep.human()
        );
    }
}

fn opts() -> SitlRunOptions {
    SitlRunOptions {
        speedup: SPEEDUP,
        ..SitlRunOptions::default()
    }
}

/// GIVEN the figure eight at Vmax 0.65 (thesis 4.1.1), no latency or noise,
/// WHEN flown over UDP, THEN the thresholds of the lockstep run hold.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn figure_eight_vmax065_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let s = fly_udp(&m, opts()).await;
    assert!(s.completed, "{}", s.human());
    common::assert_at_most(&s, "path error rms", s.path_error_rms_m, 0.02);
    common::assert_at_most(&s, "UAV formation error rms", s.uav_formation_error_rms_m, 0.08);
    common::assert_lands_every_time(&m, &s, 0.05);
    let link = s.link.as_ref().expect("link counts");
    assert!(link.sent > 500 && link.received > 1000, "{link:?}");
    assert_agrees_with_lockstep(&m, &s);
}

/// GIVEN thesis 4.1.2 over UDP (default link: no latency, no noise) THEN it
/// lands on the moving UGV at ≥ 0.3 m/s and on the stopped UGV at the end,
/// both on the platform, with the lockstep run's error thresholds.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn moving_landing_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_2.toml");
    let s = fly_udp(&m, opts()).await;
    assert!(s.completed, "{}", s.human());
    assert_eq!(s.landings.len(), 2, "{}", s.human());
    assert!(s.landings[0].ugv_speed_mps >= 0.3, "{}", s.human());
    common::assert_lands_every_time(&m, &s, 0.05);
    common::assert_at_most(&s, "path error rms", s.path_error_rms_m, 0.02);
    common::assert_at_most(&s, "UAV formation error rms", s.uav_formation_error_rms_m, 0.08);
    assert_agrees_with_lockstep(&m, &s);
}

/// GIVEN the avoidance scenario with three obstacles close together (thesis
/// Figure 30, 5) WHEN flown over UDP (obstacles reach the controller as
/// OBSTACLE_DISTANCE_3D from the SITL rover's companion) THEN it completes
/// without a collision, at least `MIN_CLEARANCE_M` body to body, back on the
/// mission path at the end. Every scenario flies the same supervisor in
/// lockstep (avoidance_scenarios.rs); over sockets, one is enough to show the
/// reports cross a real link in time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn avoidance_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    const MIN_CLEARANCE_M: f64 = 0.2;
    let files: Vec<_> = common::all_mission_files()
        .into_iter()
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name == "avoid_5_three_close.toml"
        })
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    for file in files {
        let m = tandem::mission::Mission::load(&file).unwrap_or_else(|e| panic!("{e}"));
        let (run, _) = udp::fly_on_sitl(
            &m,
            &opts(),
            tandem::run::udp::Shutdown::never(),
            &mut |_| {},
        )
        .await
        .unwrap_or_else(|e| panic!("{}: {e:#}", file.display()));
        let s = &run.summary;
        assert!(s.completed, "{}: {}", file.display(), s.human());
        common::assert_judged_by_world(s);
        assert_eq!(s.collisions, 0, "{}", file.display());
        let clearance = s.min_obstacle_clearance_m.expect("the world has obstacles");
        assert!(
            clearance > MIN_CLEARANCE_M,
            "{}: {}",
            file.display(),
            s.human()
        );
        assert!(
            !run.arcs.is_empty(),
            "{}: no avoidance arc taken",
            file.display()
        );
        common::assert_at_most(s, "path error max", s.path_error_max_m, 0.2);
        eprintln!(
            "{}: clearance {clearance:.3} m, path max {:.3} m",
            file.display(),
            s.path_error_max_m
        );
    }
}
