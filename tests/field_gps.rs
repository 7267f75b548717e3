//! Two GPS receivers, the simulator side: each vehicle's position comes from its own
//! GPS-fed EKF, and two receivers disagree. tandem places the UAV relative
//! to the UGV by differencing the two reported positions, so a GPS bias
//! between the vehicles moves the real landing point by the bias while the
//! controller believes it landed on the centre. These tests demonstrate the
//! problem (they do not solve it): the world's truth is the oracle.
//!
//! Figures (seed 1, thesis 4.1.2): see the `--nocapture` output of
//! `a_gps_bias_between_the_vehicles_moves_the_real_landing_by_the_bias`.

mod common;

use tandem::executor::outcome::Vehicle;
use tandem::mission::Mission;
use tandem::report::summary::RunSummary;
use tandem::run::lockstep::{self, Scripted, SimOptions};
use tandem_sitl::physics::GpsErrorModel;

/// Horizontal GPS bias of the UAV relative to the UGV, m (east).
const BIAS_EAST_M: f64 = 1.5;
/// Vertical GPS bias of the UAV, m: it reads 1 m LOW (so it really flies
/// 1 m higher than tandem thinks, and touches down while it believes it is
/// still 1 m above the platform).
const BIAS_UP_M: f64 = -1.0;

/// thesis 4.1.2 with `extra` appended (tables of the simulated world).
fn thesis_4_1_2_with(extra: &str) -> Mission {
    let path = common::missions_dir().join("thesis_4_1_2.toml");
    let text = std::fs::read_to_string(&path).expect("mission file");
    Mission::from_toml_str(&format!("{text}\n{extra}")).unwrap_or_else(|e| panic!("{e}"))
}

fn fly(m: &Mission, options: &SimOptions) -> RunSummary {
    lockstep::run_lockstep(m, options, &mut |_| {})
        .expect("mission simulates")
        .summary
}

fn describe(s: &RunSummary) -> String {
    s.landings
        .iter()
        .map(|l| {
            format!(
                "t {:.1} s: truth {:.3} m ({}), tandem's estimate {}",
                l.t_s,
                l.offset_m,
                if l.on_platform {
                    "on the platform"
                } else {
                    "missed"
                },
                l.estimated.map_or("none".to_string(), |e| format!(
                    "{:.3} m ({})",
                    e.offset_m,
                    if e.on_platform { "on" } else { "off" }
                ))
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The UAV's GPS error of the demonstration: 1.5 m east and 1 m low.
fn biased() -> GpsErrorModel {
    GpsErrorModel {
        bias_east_m: BIAS_EAST_M,
        bias_up_m: BIAS_UP_M,
        ..GpsErrorModel::default()
    }
}

/// GIVEN thesis 4.1.2 with the UAV's GPS biased 1.5 m east and 1 m low
/// relative to the UGV's from power-on (`[world.gps.uav]`) WHEN tandem takes
/// the reports as they are (`relative.estimate = "none"`) THEN its pre-flight
/// check refuses the start: the UAV sitting on the platform reads 1.5 m from
/// the platform centre. WHEN it measures the offset there (the default)
/// THEN both landings are on the platform by the world's truth.
#[test]
fn a_gps_bias_from_power_on_is_seen_on_the_platform_before_take_off() {
    let table = format!("[world.gps.uav]\nbias_east_m = {BIAS_EAST_M}\nbias_up_m = {BIAS_UP_M}\n");
    let blind = thesis_4_1_2_with(&format!("[relative]\nestimate = \"none\"\n\n{table}"));
    let err = lockstep::run_lockstep(&blind, &SimOptions::default(), &mut |_| {})
        .expect_err("the start is refused");
    let text = err.to_string();
    println!("{text}");
    assert!(
        text.contains("1.50 m from the UGV's platform centre"),
        "{text}"
    );
    let m = thesis_4_1_2_with(&table);
    let s = fly(&m, &SimOptions::default());
    println!("measured on the platform: {}", describe(&s));
    assert!(s.completed, "{}", s.human());
    common::assert_lands_every_time(&m, &s, 0.05);
}

/// GIVEN thesis 4.1.2 (two landings on the UGV, moving then stopped) and
/// the UAV's GPS becoming biased 1.5 m east and 1 m low relative to the
/// UGV's 10 s into the mission, after the take-off (an RTK fix lost in
/// flight) WHEN it is flown in lockstep THEN the world's truth of every
/// landing is about the bias away from the platform centre (off the
/// 0.25 m platform), far worse than the unbiased run's, and differs by
/// about the bias from what tandem believes (`landings[i].estimated`, near
/// the centre).
#[test]
fn a_gps_bias_between_the_vehicles_moves_the_real_landing_by_the_bias() {
    let m = common::mission("thesis_4_1_2.toml");
    let plain = fly(&m, &SimOptions::default());
    let biased = fly(
        &m,
        &SimOptions {
            script: vec![Scripted::GpsError {
                at_s: 10.0,
                vehicle: Vehicle::Uav,
                model: biased(),
            }],
            ..SimOptions::default()
        },
    );
    println!("unbiased: {}", describe(&plain));
    println!("biased:   {}", describe(&biased));
    common::assert_lands_every_time(&m, &plain, 0.15);
    // Biased, the UAV touches down as often, each time where its GPS says
    // the platform is.
    assert_eq!(
        biased.landings.len(),
        common::planned_landings(&m),
        "biased: {}",
        describe(&biased)
    );
    let worst_plain = plain
        .landings
        .iter()
        .map(|l| l.offset_m)
        .fold(0.0, f64::max);
    for l in &biased.landings {
        // The truth: off the platform by about the horizontal bias.
        assert!(
            !l.on_platform && (l.offset_m - BIAS_EAST_M).abs() < 0.4,
            "biased: {}",
            describe(&biased)
        );
        assert!(l.offset_m > worst_plain + 1.0, "{}", describe(&biased));
        // tandem's own view: near the centre, so truth and estimate differ.
        let seen = l
            .estimated
            .unwrap_or_else(|| panic!("no estimate: {}", describe(&biased)));
        assert!(
            (l.offset_m - seen.offset_m).abs() > 1.0,
            "truth and estimate: {}",
            describe(&biased)
        );
    }
}

/// GIVEN the same mission with RTK on both vehicles (`preset = "rtk"`,
/// centimetre errors) WHEN flown THEN every landing stays on the platform:
/// the preset is the field's answer to the bias above, and the GPS error
/// is seeded (the same run twice gives the same landings).
#[test]
fn rtk_errors_keep_the_landings_on_the_platform_and_repeat() {
    let m =
        thesis_4_1_2_with("[world.gps.ugv]\npreset = \"rtk\"\n[world.gps.uav]\npreset = \"rtk\"\n");
    let a = fly(&m, &SimOptions::default());
    let b = fly(&m, &SimOptions::default());
    println!("rtk: {}", describe(&a));
    common::assert_lands_every_time(&m, &a, 0.2);
    let offsets = |s: &RunSummary| s.landings.iter().map(|l| l.offset_m).collect::<Vec<_>>();
    assert_eq!(offsets(&a), offsets(&b), "seeded: the same landings");
}

/// GIVEN thesis 4.1.2 with the UAV's landing-target camera on
/// (`[world.landing_target]`, defaults) WHEN it is flown in lockstep with a
/// telemetry log THEN LANDING_TARGET frames cross the virtual UAV link from
/// the UAV's system id and component 191, tandem's codec decodes every one
/// of them, the cruise formation (1.2 m over the control point) sees the
/// marker about 0.9 m below, and the flight lands on the platform as
/// without the camera.
#[test]
fn the_landing_target_camera_reports_over_the_lockstep_link() {
    let m = thesis_4_1_2_with("[world.landing_target]\n");
    let dir = std::env::temp_dir().join(format!("tandem-field-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let tlog = dir.join("camera.tlog");
    let run = lockstep::run_lockstep(
        &m,
        &SimOptions {
            tlog: Some(tlog.clone()),
            ..SimOptions::default()
        },
        &mut |_| {},
    )
    .expect("mission simulates");
    common::assert_lands_every_time(&m, &run.summary, 0.15);
    let log = tandem::link::tlog::read_tlog(&tlog).expect("log");
    let _ = std::fs::remove_dir_all(&dir);
    let reports: Vec<_> = log
        .entries
        .iter()
        .filter_map(|e| {
            tandem::link::codec::decode_landing_target(&e.message)
                .expect("every report decodes")
                .map(|r| (e.header, r))
        })
        .collect();
    assert!(reports.len() > 300, "{} reports", reports.len());
    for (header, r) in &reports {
        assert_eq!((header.system_id, header.component_id), (2, 191));
        assert_eq!(r.frame, tandem::link::codec::LandingTargetFrame::BodyFrd);
        assert!(r.position_body_frd_m.is_some());
    }
    let near_cruise = reports
        .iter()
        .filter_map(|(_, r)| r.position_body_frd_m)
        .filter(|p| (p[2] - 0.9).abs() < 0.05)
        .count();
    assert!(
        near_cruise > 100,
        "{near_cruise} reports from the cruise height"
    );
}

/// GIVEN a mission with `[world.gps.*]`, `[world.landing_target]` and
/// `[world.ugv] profile = "car"` WHEN tandem builds the simulator's
/// configuration (lockstep and UDP runs both use it) THEN each vehicle gets
/// its GPS error, the UAV its camera, and the rover the car's dynamics with
/// the mission's own control point and body radius.
#[test]
fn the_field_tables_reach_the_simulator_configuration() {
    let m = thesis_4_1_2_with(
        "[world.gps.ugv]\nbias_north_m = -0.5\n[world.gps.uav]\npreset = \"gps\"\n\
         [world.landing_target]\ndropout = 0.2\n[world.ugv]\nprofile = \"car\"\n",
    );
    let c = lockstep::sitl_config_for(&m, &SimOptions::default());
    assert_eq!(c.sim.ugv.gps.bias_north_m, -0.5);
    assert_eq!(
        c.sim.uav.gps,
        GpsErrorModel::preset("gps").expect("a preset")
    );
    assert_eq!(c.sim.landing_target.map(|t| t.dropout), Some(0.2));
    let rover = c.sim.world.rover_params;
    let car = tandem_sitl::physics::RoverParams::car();
    assert_eq!(rover.max_speed_mps, car.max_speed_mps);
    assert_eq!(rover.min_turn_radius_m, car.min_turn_radius_m);
    assert_eq!(rover.control_point_m, m.ugv.control_point_m);
    assert_eq!(rover.body_radius_m, m.ugv.body_radius_m);
    // Without the tables: what it always was.
    let plain = lockstep::sitl_config_for(
        &common::mission("thesis_4_1_2.toml"),
        &SimOptions::default(),
    );
    assert_eq!(plain.sim.uav.gps, GpsErrorModel::default());
    assert_eq!(plain.sim.landing_target, None);
    assert_eq!(plain.sim.world.rover_params.min_turn_radius_m, 0.0);
}

/// The known obstacle of the clearance test: (x, y, body radius), m.
const MAPPED_OBSTACLE: (f64, f64, f64) = (5.0, -0.9, 0.2);
/// The UGV's GPS error there: its reports read this far north of where it
/// is, m.
const UGV_BIAS_NORTH_M: f64 = 0.6;

/// GIVEN a 10 m line with a mapped obstacle 0.9 m to its right (its 0.8 m
/// avoidance circle clear of the line), the world's obstacle where the map
/// says, no perception source, and the UGV's GPS reading 0.6 m north of
/// the truth from power-on WHEN the formation flies the line in lockstep
/// THEN the controller believes the UGV passed the obstacle 0.45 m clear
/// (its own reported positions), while the world's UGV, 0.6 m south of
/// that, touched it: the summary's clearance and collisions are the
/// world's (one collision, a negative clearance), not the controller's.
#[test]
fn the_world_judges_a_clearance_the_controller_saw_otherwise() {
    let (ox, oy, radius_m) = MAPPED_OBSTACLE;
    let m = common::mission_from(
        &common::MissionText::waypoints("a mapped obstacle and a biased GPS", "[[0, 0], [10, 0]]")
            .ugv_start(-0.15, 0.0, 0.0)
            .uav_start(-0.15, 0.0, 1.5)
            .avoidance(1.2, 0.8)
            .obstacle_in("avoidance.known_obstacles", ox, oy, radius_m, "")
            .obstacle(ox, oy, radius_m)
            .table("[perception]\nrequired = false")
            .table(&format!(
                "[world.gps.ugv]\nbias_north_m = {UGV_BIAS_NORTH_M}"
            ))
            .max_mission_s(120.0),
    );
    let o = SimOptions {
        // No perception source: the map is all the controller knows.
        adjust: Some(|c| c.sim.companion_hz = 0.0),
        ..SimOptions::default()
    };
    let mut rows = Vec::new();
    let run = lockstep::run_lockstep(&m, &o, &mut |r| rows.push(r.clone()))
        .unwrap_or_else(|e| panic!("{e:#}"));
    let s = &run.summary;
    assert!(s.completed, "{}", s.human());
    assert!(!rows.is_empty());
    // The controller's view: its rows hold the UGV where its GPS said.
    let seen_clearance_m = rows
        .iter()
        .map(|r| (r.ugv_x_m - ox).hypot(r.ugv_y_m - oy) - radius_m - m.ugv.body_radius_m)
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "controller's clearance {seen_clearance_m:.3} m; summary: {}",
        s.human()
    );
    assert!(
        seen_clearance_m > 0.4,
        "the controller saw the UGV pass {seen_clearance_m:.3} m clear"
    );
    // The summary's: the world's.
    common::assert_judged_by_world(s);
    let clearance_m = s
        .min_obstacle_clearance_m
        .expect("the world measured a clearance");
    assert!(
        clearance_m < 0.0 && (clearance_m - (seen_clearance_m - UGV_BIAS_NORTH_M)).abs() < 0.05,
        "the world's clearance {clearance_m:.3} m, the controller's {seen_clearance_m:.3} m"
    );
    assert_eq!(s.collisions, 1, "{}", s.human());
}
