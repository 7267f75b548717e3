//! Obstacles over real links and the streams the
//! start-up asks for: a perception source on the rover's link or on its own,
//! sending OBSTACLE_DISTANCE_3D or a ring of OBSTACLE_DISTANCE sectors; a
//! refused stream the mission needs, and one it does not.

mod common;

use mavlink::MessageData;
use tandem::run::lockstep::{self, SimOptions};
use tandem::supervisor::events::EventKind;
use tandem_sitl::vehicle::companion::CompanionReport;

fn sectors(c: &mut tandem_sitl::config::SitlConfig) {
    c.sim.companion_report = CompanionReport::Sectors;
}

/// GIVEN the lone-obstacle scenario (thesis Fig. 30) WHEN the companion
/// reports obstacles as OBSTACLE_DISTANCE_3D on the rover's link, as range
/// sectors on the rover's link, or as range sectors on a link of its own
/// THEN the formation goes round the obstacle each time without touching it.
#[test]
fn obstacles_come_from_any_perception_link_and_either_message() {
    let m = common::mission("avoid_1_lone.toml");
    let cases: [(&str, SimOptions); 3] = [
        ("3-D reports on the rover's link", SimOptions::default()),
        (
            "sectors on the rover's link",
            SimOptions {
                adjust: Some(sectors),
                ..SimOptions::default()
            },
        ),
        (
            "sectors on the perception link",
            SimOptions {
                adjust: Some(sectors),
                perception_link: true,
                ..SimOptions::default()
            },
        ),
    ];
    for (what, o) in cases {
        let run =
            lockstep::run_lockstep(&m, &o, &mut |_| {}).unwrap_or_else(|e| panic!("{what}: {e}"));
        let s = &run.summary;
        eprintln!(
            "{what}: clearance {:?}, arcs {}",
            s.min_obstacle_clearance_m,
            run.arcs.len()
        );
        assert!(s.completed, "{what}: {}", s.human());
        assert_eq!(s.collisions, 0, "{what}: {}", s.human());
        assert!(!run.arcs.is_empty(), "{what}: no avoidance arc");
        assert!(
            s.min_obstacle_clearance_m.is_some_and(|c| c > 0.2),
            "{what}: {}",
            s.human()
        );
    }
}

/// 4.1.1 flown in lockstep against a SITL changed by `adjust`.
fn figure_eight_with(
    adjust: fn(&mut tandem_sitl::config::SitlConfig),
) -> Result<lockstep::SimRun, lockstep::SimError> {
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let o = SimOptions {
        adjust: Some(adjust),
        ..SimOptions::default()
    };
    lockstep::run_lockstep(&m, &o, &mut |_| {})
}

/// GIVEN a firmware that does not produce EKF_STATUS_REPORT (as the rover
/// does not produce OBSTACLE_DISTANCE_3D) WHEN the start-up asks for it THEN
/// the refusal is an event and the mission flies without it.
#[test]
fn a_refused_stream_the_mission_does_not_need_is_only_an_event() {
    let run = figure_eight_with(|c| {
        c.sim.unsupported_messages =
            vec![mavlink::dialects::ardupilotmega::EKF_STATUS_REPORT_DATA::ID]
    })
    .expect("flies");
    assert!(run.summary.completed, "{}", run.summary.human());
    assert!(run.summary.events.iter().any(|e| matches!(
        &e.kind,
        EventKind::StreamRefused { message, needed: false, .. } if message == "EKF_STATUS_REPORT"
    )));
}

/// GIVEN a firmware that refuses EXTENDED_SYS_STATE, which the mission
/// needs (the UAV's landed state) WHEN the start-up asks for it THEN the
/// start fails saying which stream and what to configure.
#[test]
fn a_refused_stream_the_mission_needs_fails_the_start_saying_what_to_configure() {
    let e = figure_eight_with(|c| {
        c.sim.unsupported_messages =
            vec![mavlink::dialects::ardupilotmega::EXTENDED_SYS_STATE_DATA::ID]
    })
    .expect_err("the start fails");
    match e {
        lockstep::SimError::Start(tandem::supervisor::StartError::StreamRefused {
            message,
            hint,
            ..
        }) => {
            assert_eq!(message, "EXTENDED_SYS_STATE");
            assert!(hint.contains("EXTENDED_SYS_STATE"), "{hint}");
        }
        other => panic!("expected a refused stream, got {other}"),
    }
}

/// The same perception link over real UDP: tandem-sitl's companion sends
/// range sectors from a socket of its own to `tandem`'s perception link.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_perception_link_of_its_own_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("avoid_1_lone.toml");
    let sim = SimOptions {
        adjust: Some(sectors),
        perception_link: true,
        ..SimOptions::default()
    };
    let (run, _) =
        common::fly_over_udp(&m, sim, tandem::run::udp::Shutdown::never(), &mut |_| {}).await;
    let s = &run.summary;
    assert!(s.completed, "{}", s.human());
    assert!(!run.arcs.is_empty(), "no avoidance arc: {}", s.human());
    assert_eq!(s.collisions, 0);
}

fn silent(at_s: f64, for_s: f64) -> SimOptions {
    SimOptions {
        script: vec![lockstep::Scripted::PerceptionSilent { at_s, for_s }],
        ..SimOptions::default()
    }
}

fn has(run: &lockstep::SimRun, pred: impl Fn(&EventKind) -> bool) -> bool {
    run.summary.events.iter().any(|e| pred(&e.kind))
}

/// GIVEN the lone-obstacle scenario WHEN the companion computer goes silent
/// for 3 s (past failsafe.perception_timeout_s, within hold_then_land_s)
/// THEN the formation stops and holds — it cannot see what is ahead — and
/// goes on, round the obstacle, once the companion is back.
#[test]
fn a_silent_perception_source_stops_the_formation_until_it_is_back() {
    let m = common::mission("avoid_1_lone.toml");
    let run = lockstep::run_lockstep(&m, &silent(8.0, 3.0), &mut |_| {}).expect("flies");
    let s = &run.summary;
    assert!(
        has(&run, |k| matches!(k, EventKind::PerceptionStale)),
        "{}",
        s.human()
    );
    assert!(
        has(
            &run,
            |k| matches!(k, EventKind::TelemetryBack { after_s } if *after_s > 1.0)
        ),
        "{}",
        s.human()
    );
    assert!(s.completed, "{}", s.human());
    assert_eq!(s.collisions, 0, "{}", s.human());
    // The rover stood still while blind: the world's rover moved little
    // over the hold (its path time grew by about the hold).
    let clean = lockstep::run_lockstep(&m, &SimOptions::default(), &mut |_| {}).expect("flies");
    assert!(
        s.duration_s > clean.summary.duration_s + 1.0,
        "held {:.1} s against {:.1} s without the silence",
        s.duration_s,
        clean.summary.duration_s
    );
}

/// A silence shorter than failsafe.perception_timeout_s is not a failsafe.
#[test]
fn a_short_perception_gap_is_not_a_failsafe() {
    let m = common::mission("avoid_1_lone.toml");
    let run = lockstep::run_lockstep(&m, &silent(8.0, 0.8), &mut |_| {}).expect("flies");
    assert!(
        !has(&run, |k| matches!(k, EventKind::PerceptionStale)),
        "{}",
        run.summary.human()
    );
    assert!(run.summary.completed, "{}", run.summary.human());
}

/// A silence past hold_then_land_s ends the mission as PerceptionLost with
/// the UGV in HOLD.
#[test]
fn a_perception_source_that_stays_silent_ends_the_mission() {
    let m = common::mission("avoid_1_lone.toml");
    let run = lockstep::run_lockstep(&m, &silent(8.0, 60.0), &mut |_| {}).expect("flies");
    let s = &run.summary;
    assert!(
        matches!(
            &s.outcome,
            tandem::executor::outcome::Outcome::Failed(
                tandem::executor::outcome::FailReason::PerceptionLost { .. }
            )
        ),
        "{}",
        s.human()
    );
    assert!(s.human().contains("perception_timeout_s"), "{}", s.human());
    assert!(
        has(&run, |k| matches!(
            k,
            EventKind::SafeState {
                vehicle: tandem::executor::outcome::Vehicle::Ugv,
                action: tandem::supervisor::events::SafeAction::Hold,
                done: true,
                ..
            }
        )),
        "{}",
        s.human()
    );
}

/// GIVEN avoidance on and no perception source at all WHEN the mission
/// starts THEN the start-up fails naming the perception source and how to
/// fly without it; with perception.required = false the same mission flies.
#[test]
fn avoidance_without_a_perception_source_does_not_start_unless_told() {
    let mut m = common::mission("avoid_1_lone.toml");
    let o = SimOptions {
        adjust: Some(|c| c.sim.companion_hz = 0.0),
        ..SimOptions::default()
    };
    let err = lockstep::run_lockstep(&m, &o, &mut |_| {}).expect_err("must not start blind");
    let text = format!("{err:#}");
    assert!(
        text.contains("perception") && text.contains("perception.required"),
        "{text}"
    );
    m.perception.required = false;
    let run = lockstep::run_lockstep(&m, &o, &mut |_| {}).expect("flies blind when told to");
    assert!(run.summary.completed, "{}", run.summary.human());
}

/// GIVEN the lone-obstacle scenario (a 0.2 m obstacle at (5, −0.3))
/// reported as a ring of range sectors, whose centre tandem puts
/// `perception.obstacle_radius_m` beyond the nearest return, WHEN it is
/// flown with that radius set to the obstacle's own 0.2 m and to 0.6 m
/// THEN the planner's arc goes round a centre near the obstacle (within a
/// sector's width of it) with the first, and 0.4 m farther out along the
/// line of sight with the second: the mission's radius is the one the
/// supervisor places sector obstacles with.
#[test]
fn the_missions_sector_obstacle_radius_places_the_obstacle() {
    let base = common::mission("avoid_1_lone.toml");
    let truth = base.world.obstacles[0].clone();
    let arc_centre = |radius_m: f64| {
        let mut m = base.clone();
        m.perception.obstacle_radius_m = radius_m;
        let o = SimOptions {
            adjust: Some(sectors),
            ..SimOptions::default()
        };
        let run = lockstep::run_lockstep(&m, &o, &mut |_| {}).expect("flies");
        let s = &run.summary;
        assert!(s.completed, "radius {radius_m}: {}", s.human());
        common::assert_judged_by_world(s);
        assert_eq!(s.collisions, 0, "radius {radius_m}: {}", s.human());
        let arc = run
            .arcs
            .first()
            .unwrap_or_else(|| panic!("radius {radius_m}: no arc"));
        eprintln!(
            "sector radius {radius_m} m: arc centre {:?}, clearance {:?}",
            arc.centre_m, s.min_obstacle_clearance_m
        );
        arc.centre_m
    };
    let [x, y] = arc_centre(truth.radius_m);
    let [x_far, y_far] = arc_centre(0.6);
    // Measured 0.077 m: the sector's direction, not the return's.
    let off_m = (x - truth.x_m).hypot(y - truth.y_m);
    assert!(off_m < 0.1, "{off_m:.3} m off the obstacle");
    let moved_m = (x_far - x).hypot(y_far - y);
    assert!(
        (moved_m - (0.6 - truth.radius_m)).abs() < 0.02,
        "a 0.4 m larger radius moved the centre {moved_m:.3} m"
    );
    // Farther from the rover, which comes from the left (x < 5).
    assert!(x_far > x, "{x_far} <= {x}");
}
