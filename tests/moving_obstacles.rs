//! Obstacles in mission time: an obstacle's time window and its
//! motion run on the world's mission clock, which starts when tandem's
//! mission starts, in lockstep and over UDP alike. The oracle is what
//! reached tandem (the telemetry log of every frame it received) against
//! the mission start it announced (the `Ready` event).

mod common;

use nalgebra::Vector2;
use tandem::mission::Mission;
use tandem::run::lockstep::{self, SimOptions};
use tandem::supervisor::events::EventKind;
use tandem_sitl::physics::motion::{Motion, MotionKind, WalkArea};

/// Mission time the obstacle appears, s.
const APPEARS_S: f64 = 8.0;
/// The companion's report period, s (tandem-sitl's default 10 Hz).
const SENSOR_PERIOD_S: f64 = 0.1;

/// A straight line with one obstacle beside it, within the sensor's range
/// of the whole first part of the line, that is put down at `APPEARS_S`.
fn appearing_obstacle_mission() -> Mission {
    common::mission_from(
        &common::MissionText::waypoints(
            &format!("an obstacle put down at {APPEARS_S} s"),
            "[[0, 0], [6, 0]]",
        )
        .ugv("control_point_m = 0.15")
        .ugv("max_speed_mps = 0.75")
        .ugv("body_radius_m = 0.25")
        .ugv("sensor_range_m = 5.0")
        .ugv_start(0.0, 0.0, 0.0)
        .uav("model_k = [0.8417, 0.18227, 0.8354, 0.17095, 3.966, 4.001, 9.8524, 4.7295]")
        .uav("command = \"velocity\"")
        .uav_start(0.0, -1.0, 1.0)
        .avoidance(1.2, 0.8)
        .obstacle_in(
            "world.obstacles",
            3.0,
            1.6,
            0.2,
            &format!("appears_after_s = {APPEARS_S}"),
        )
        .table("[world.uav]\ndynamics = \"bebop\"")
        .max_mission_s(60.0)
        .table("[sim]\nseed = 1"),
    )
}

/// Mission time of the first OBSTACLE_DISTANCE_3D tandem received, from a
/// run's telemetry log and its summary's `Ready` event (run time of the
/// mission start).
fn first_report_mission_s(
    tlog: &std::path::Path,
    events: &[tandem::supervisor::events::Event],
) -> f64 {
    let start_s = events
        .iter()
        .find_map(|e| match e.kind {
            EventKind::Ready { after_s } => Some(after_s),
            _ => None,
        })
        .expect("the mission started");
    let log = tandem::link::tlog::read_tlog(tlog).expect("the log reads back");
    let first_s = log
        .entries
        .iter()
        .find(|e| {
            matches!(
                e.message,
                mavlink::dialects::ardupilotmega::MavMessage::OBSTACLE_DISTANCE_3D(_)
            )
        })
        .map(|e| e.t_us as f64 * 1e-6)
        .expect("the obstacle was reported");
    first_s - start_s
}

fn tlog_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("tandem-{name}-{}.tlog", std::process::id()))
}

/// GIVEN an obstacle within the sensor's range that appears at mission time
/// 8 s WHEN the mission is flown in lockstep THEN tandem hears of it first
/// 8 s (to one sensor period) after its mission started, not early by the
/// start-up (EKF delay, arming) as when its window ran on world time.
#[test]
fn an_appearing_obstacle_is_first_reported_at_its_mission_time_in_lockstep() {
    let m = appearing_obstacle_mission();
    let path = tlog_path("appears-lockstep");
    let opts = SimOptions {
        tlog: Some(path.clone()),
        ..SimOptions::default()
    };
    let run = lockstep::run_lockstep(&m, &opts, &mut |_| {}).expect("flies");
    assert!(run.summary.completed, "{}", run.summary.human());
    let first_s = first_report_mission_s(&path, &run.summary.events);
    let _ = std::fs::remove_file(&path);
    eprintln!("lockstep: first report at mission time {first_s:.3} s");
    assert!(
        (APPEARS_S - 1e-6..=APPEARS_S + SENSOR_PERIOD_S + 0.011).contains(&first_s),
        "first reported at mission time {first_s} s, appears at {APPEARS_S} s"
    );
}

/// The same over MAVLink/UDP against the in-process tandem-sitl: the runner
/// tells the SITL when its mission started (in the vehicles' boot time).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_appearing_obstacle_is_first_reported_at_its_mission_time_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = appearing_obstacle_mission();
    let path = tlog_path("appears-udp");
    let sim = SimOptions {
        tlog: Some(path.clone()),
        ..SimOptions::default()
    };
    let (run, stats) =
        common::fly_over_udp(&m, sim, tandem::run::udp::Shutdown::never(), &mut |_| {}).await;
    assert!(run.summary.completed, "{}", run.summary.human());
    assert!(
        stats.mission_clock_start_s.is_some(),
        "the SITL's mission clock started"
    );
    let first_s = first_report_mission_s(&path, &run.summary.events);
    let _ = std::fs::remove_file(&path);
    eprintln!(
        "UDP: first report at mission time {first_s:.3} s (SITL mission clock from world {:?} s)",
        stats.mission_clock_start_s
    );
    // One sensor period, plus the wall-clock jitter of the vehicle clock
    // tandem follows over UDP (a few ms at the test speed-up).
    assert!(
        (APPEARS_S - 0.05..=APPEARS_S + SENSOR_PERIOD_S + 0.05).contains(&first_s),
        "first reported at mission time {first_s} s, appears at {APPEARS_S} s"
    );
}

/// GIVEN the same mission with the obstacle walking across the line from
/// mission time 2 s WHEN flown in lockstep with different seeds THEN the
/// world's truth differs between the seeds (the walk is the run seed's) and
/// is the same for the same seed.
#[test]
fn a_walking_obstacle_follows_the_run_seed() {
    let mut m = appearing_obstacle_mission();
    m.world.obstacles[0].appears_after_s = 0.0;
    m.world.obstacles[0].motion = Motion {
        kind: MotionKind::Walk {
            speed_mps: 0.6,
            leg_mean_s: 2.0,
            area: WalkArea {
                min_m: Vector2::new(1.0, -1.5),
                max_m: Vector2::new(5.0, 2.0),
            },
        },
        start_after_s: 2.0,
        start_jitter_s: 1.0,
        seed: None,
        gives_way: false,
    };
    let clearance = |seed: u64| {
        let opts = SimOptions {
            seed: Some(seed),
            ..SimOptions::default()
        };
        let run = lockstep::run_lockstep(&m, &opts, &mut |_| {}).expect("flies");
        run.summary.min_obstacle_clearance_m.expect("an obstacle")
    };
    let (a, b, a_again) = (clearance(1), clearance(2), clearance(1));
    assert_eq!(a, a_again, "the same seed walks the same");
    assert_ne!(a, b, "another seed walks another way");
}

/// GIVEN the standalone SITL's mission clock (no tandem in its process to
/// say when the mission starts: it starts with the first HEARTBEAT that
/// shows a vehicle armed) WHEN tandem flies the mission THEN the obstacle
/// is first reported at its mission time, early by at most one control
/// period and late by at most one sensor period: tandem arms the UGV last
/// and starts its mission at its first step after that same HEARTBEAT.
#[test]
fn the_standalone_clock_starts_with_the_first_armed_heartbeat() {
    let m = appearing_obstacle_mission();
    let path = tlog_path("appears-first-arm");
    let opts = SimOptions {
        tlog: Some(path.clone()),
        adjust: Some(|c| c.sim.mission_clock = tandem_sitl::config::MissionClock::FirstArm),
        ..SimOptions::default()
    };
    let run = lockstep::run_lockstep(&m, &opts, &mut |_| {}).expect("flies");
    let first_s = first_report_mission_s(&path, &run.summary.events);
    let _ = std::fs::remove_file(&path);
    eprintln!(
        "standalone clock: first report at mission time {first_s:.3} s, appears at {APPEARS_S} s"
    );
    assert!(
        (APPEARS_S - m.controller.period_s - 0.011..=APPEARS_S + SENSOR_PERIOD_S + 0.011)
            .contains(&first_s),
        "first reported at mission time {first_s} s, appears at {APPEARS_S} s"
    );
}
