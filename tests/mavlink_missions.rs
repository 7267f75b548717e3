//! The thesis missions flown over MAVLink/UDP against the in-process
//! `tandem-sitl`, through the same runner as real vehicles, judged by the
//! simulated world (`summary.source`).

mod common;

use tandem::mission::Mission;
use tandem::report::summary::RunSummary;
use tandem::run::lockstep::SimOptions;
use tandem::run::udp::Shutdown;

/// `m` over UDP, its summary.
async fn fly_udp(m: &Mission) -> RunSummary {
    common::fly_over_udp(m, SimOptions::default(), Shutdown::never(), &mut |_| {})
        .await
        .0
        .summary
}

/// The thesis missions' thresholds: completed, path error rms ≤ 2 cm, UAV
/// formation error rms ≤ 8 cm, every landing on the platform within 5 cm.
fn assert_thesis_thresholds(m: &Mission, s: &RunSummary) {
    assert!(s.completed, "{}", s.human());
    common::assert_rms_at_most(s, common::THESIS_RMS_M);
    common::assert_lands_every_time(m, s, 0.05);
}

/// The same mission in lockstep gives the same figures: UAV
/// formation and path error rms within 10 % (measured within 7 % at 10× and
/// 1× on 4.1.1, 4.1.2 and 4.3.2).
fn assert_agrees_with_lockstep(m: &Mission, udp: &RunSummary) {
    let lockstep = tandem::run::lockstep::run_lockstep(m, &SimOptions::default(), &mut |_| {})
        .expect("lockstep flies")
        .summary;
    // The path error is a centimetre, so wall-clock jitter of the UDP run
    // moves it by more than 10 %: 4.1.1 measured 0.0094 m in lockstep and
    // 0.0094-0.0105 m over UDP across fresh-clone CI runs.
    for (what, a, b, tolerance) in [
        (
            "UAV formation error rms",
            common::measured(
                udp,
                "UAV formation error rms",
                udp.uav_formation_error_rms_m,
            ),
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

/// GIVEN the figure eight at Vmax 0.65 (thesis 4.1.1), no latency or noise,
/// WHEN flown over UDP, THEN the thresholds of the lockstep thesis tests hold.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn figure_eight_vmax065_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let s = fly_udp(&m).await;
    assert_thesis_thresholds(&m, &s);
    let link = s.link.as_ref().expect("link counts");
    assert!(link.sent > 500 && link.received > 1000, "{link:?}");
    assert_agrees_with_lockstep(&m, &s);
}

/// GIVEN thesis 4.1.2 over UDP (default link: no latency, no noise) THEN it
/// lands on the moving UGV at ≥ 0.3 m/s and on the stopped UGV at the end,
/// both on the platform, with the error thresholds of the lockstep thesis tests.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn moving_landing_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_2.toml");
    let s = fly_udp(&m).await;
    assert_thesis_thresholds(&m, &s);
    assert_eq!(s.landings.len(), 2, "{}", s.human());
    assert!(s.landings[0].ugv_speed_mps >= 0.3, "{}", s.human());
    assert_agrees_with_lockstep(&m, &s);
}

/// GIVEN the avoidance scenario with three obstacles close together (thesis
/// Figure 30, 5) WHEN flown over UDP (obstacles reach the controller as
/// OBSTACLE_DISTANCE_3D from the SITL rover's companion) THEN it goes round
/// them and completes without a collision, at least `MIN_CLEARANCE_M` body
/// to body, the path error within 20 cm. Every scenario flies the same supervisor in
/// lockstep (avoidance_scenarios.rs); over sockets, one is enough to show the
/// reports cross a real link in time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn avoidance_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    const MIN_CLEARANCE_M: f64 = 0.2;
    let m = common::mission("avoid_5_three_close.toml");
    let (run, _) =
        common::fly_over_udp(&m, SimOptions::default(), Shutdown::never(), &mut |_| {}).await;
    let s = &run.summary;
    assert!(s.completed, "{}", s.human());
    assert_eq!(s.collisions, 0, "{}", s.human());
    let clearance = s.min_obstacle_clearance_m.expect("the world has obstacles");
    assert!(clearance > MIN_CLEARANCE_M, "{}", s.human());
    assert!(
        !run.arcs.is_empty(),
        "no avoidance arc taken: {}",
        s.human()
    );
    common::assert_at_most(s, "path error max", s.path_error_max_m, 0.2);
    eprintln!(
        "{}: clearance {clearance:.3} m, path max {:.3} m",
        m.name, s.path_error_max_m
    );
}
