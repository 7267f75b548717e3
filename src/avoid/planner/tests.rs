use super::*;
use crate::core::frames::wrap_pi;
use crate::core::path::PathSpec;

fn line_through(start: Point, heading_rad: f64, length_m: f64) -> Path {
    let end = start + length_m * Point::new(heading_rad.cos(), heading_rad.sin());
    Path::from_points(vec![start, end], false).unwrap()
}

fn obstacle(id: u32, x: f64, y: f64) -> Obstacle {
    Obstacle {
        centre_m: Point::new(x, y),
        r_avd_m: DEFAULT_R_AVD_M,
        id,
    }
}

/// What a closed-loop run did.
#[derive(Debug, Default)]
struct Trace {
    arcs: Vec<(u32, ArcKind, ArcDirection)>,
    /// The members of each arc's shape.
    shapes: Vec<Vec<u32>>,
    /// (entry distance to arc start, heading change at the entry).
    entries: Vec<(f64, f64)>,
    rejoins: Vec<f64>,
    stop: Option<(StopCause, Point, Point)>,
    /// Smallest (distance to centre − r_avd) over all obstacles.
    min_clearance_m: f64,
    max_mission_arc_m: f64,
    end: Point,
}

/// A kinematic virtual robot (0.4 m/s along the tangent plus a pull
/// towards the closest point, 100 ms steps) driven by the planner, with
/// the mission tracker frozen on arcs and re-seeded on rejoin.
fn drive(
    params: AvoidanceParams,
    mission: &Path,
    obstacles: &[Obstacle],
    start: Point,
    steps: usize,
) -> Trace {
    let mut planner = Planner::new(params);
    let mut tracker = PathTracker::default();
    let mut robot = start;
    let mut on_arc = false;
    let mut seen_seqs: Vec<u64> = Vec::new();
    let mut trace = Trace {
        min_clearance_m: f64::INFINITY,
        ..Trace::default()
    };
    for _ in 0..steps {
        let mission_closest = (!on_arc).then(|| tracker.update(mission, robot));
        let mission_arc = mission_closest.map_or(0.0, |c| c.arc_m);
        let g = planner.update(robot, obstacles, mission, mission_arc);
        let target = match g {
            Guidance::FollowMission { rejoin_arc_m } => {
                on_arc = false;
                match (rejoin_arc_m, mission_closest) {
                    (Some(a), _) => {
                        trace.rejoins.push(a);
                        tracker.seed_at(mission, a);
                        tracker.update(mission, robot)
                    }
                    (None, Some(c)) => c,
                    (None, None) => tracker.update(mission, robot),
                }
            }
            Guidance::FollowArc { arc, closest } => {
                if !seen_seqs.contains(&arc.seq) {
                    seen_seqs.push(arc.seq);
                    trace
                        .arcs
                        .push((arc.obstacle_id, arc.kind, arc.geometry.direction));
                    trace.shapes.push(arc.shape.members.clone());
                    let mission_heading = mission_closest.map(|c| c.heading_rad);
                    let entry_gap = (arc.path.start() - robot).norm();
                    let turn =
                        mission_heading.map_or(0.0, |h| wrap_pi(arc.path.heading_at(0.0) - h));
                    trace.entries.push((entry_gap, turn));
                }
                on_arc = true;
                closest
            }
            Guidance::Stop { reason, hold_point } => {
                trace.stop = Some((reason, hold_point, robot));
                break;
            }
        };
        if !on_arc {
            trace.max_mission_arc_m = trace.max_mission_arc_m.max(target.arc_m);
        }
        let tangent = Point::new(target.heading_rad.cos(), target.heading_rad.sin());
        let speed = if target.at_end { 0.0 } else { 0.4 };
        robot += 0.1 * (speed * tangent + 2.0 * (target.point - robot));
        for o in obstacles {
            trace.min_clearance_m = trace
                .min_clearance_m
                .min((robot - o.centre_m).norm() - o.r_avd_m);
        }
    }
    trace.end = robot;
    trace
}

#[test]
fn arc_geometry_runs_from_entry_to_exit_without_crossing_the_cut() {
    let centre = Point::new(1.0, 2.0);
    let r = 0.8;
    let at = |a: f64| centre + r * Point::new(a.cos(), a.sin());
    for (entry_a, exit_a) in [(3.0, 0.5), (-2.0, 2.5), (0.1, -0.1), (1.0, -2.9)] {
        for kind in [ArcKind::Short, ArcKind::Long] {
            let g = arc_geometry(centre, r, at(entry_a), at(exit_a), kind).unwrap();
            assert!((g.path.start() - at(entry_a)).norm() < 1e-3);
            assert!((g.path.end() - at(exit_a)).norm() < 1e-3);
            assert_eq!(g.psi_f_rad.abs(), PI);
            let sweep = (g.psi_l_rad - g.psi_f_rad).abs();
            match kind {
                ArcKind::Short => assert!(sweep <= PI + 1e-12),
                ArcKind::Long => assert!(sweep >= PI - 1e-12),
            }
            let want = r * sweep;
            assert!((g.path.length_m() - want).abs() / want < 1e-4);
            for p in g.path.points() {
                assert!(((p - centre).norm() - r).abs() < 1e-9);
            }
        }
    }
    assert!(arc_geometry(centre, r, at(1.0), at(1.0), ArcKind::Short).is_none());
    assert!(arc_geometry(centre, 0.0, at(1.0), at(2.0), ArcKind::Short).is_none());
}

#[test]
fn lone_obstacle_takes_the_short_arc_on_the_far_side_in_every_heading() {
    for heading in [0.0, PI / 2.0, PI, -PI / 2.0] {
        let forward = Point::new(heading.cos(), heading.sin());
        let left = Point::new(-forward.y, forward.x);
        let start = Point::new(0.5, -0.3);
        let mission = line_through(start, heading, 8.0);
        for side in [1.0, -1.0] {
            // GIVEN an obstacle 0.3 m to one side of a straight path,
            let centre = start + 4.0 * forward + side * 0.3 * left;
            let obs = [Obstacle {
                centre_m: centre,
                r_avd_m: 0.8,
                id: 7,
            }];
            // WHEN the robot drives the path,
            let t = drive(AvoidanceParams::default(), &mission, &obs, start, 400);
            // THEN it goes round the far side once and rejoins the path.
            assert!(t.stop.is_none(), "{:?}", t.stop);
            assert_eq!(
                t.arcs.len(),
                1,
                "heading {heading} side {side}: {:?}",
                t.arcs
            );
            let (id, kind, dir) = t.arcs[0];
            assert_eq!((id, kind), (7, ArcKind::Short));
            // Obstacle on the left: pass it on the right, keeping it on
            // the left, which is counter-clockwise around it.
            let want = if side > 0.0 {
                ArcDirection::CounterClockwise
            } else {
                ArcDirection::Clockwise
            };
            assert_eq!(dir, want, "heading {heading} side {side}");
            assert!(t.min_clearance_m > -0.06, "clearance {}", t.min_clearance_m);
            assert_eq!(t.rejoins.len(), 1);
            assert!((t.end - mission.end()).norm() < 0.1, "ended at {:?}", t.end);
        }
    }
}

#[test]
fn arc_meets_the_path_continuously_at_entry_and_rejoin() {
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
    let o = obstacle(1, 4.0, -0.4);
    let mut planner = Planner::new(AvoidanceParams::default());
    // GIVEN the robot on the path just before the entry c_avd_f,
    let entry_x = 4.0 - (0.8_f64.powi(2) - 0.4_f64.powi(2)).sqrt();
    let robot = Point::new(entry_x - 0.05, 0.0);
    let g = planner.update(robot, &[o], &mission, robot.x);
    // THEN it switches to an arc that starts on the entry point,
    let Guidance::FollowArc { arc, closest } = g else {
        panic!("expected an arc, got {g:?}");
    };
    assert!((arc.path.start() - Point::new(entry_x, 0.0)).norm() < 1e-3);
    assert!(closest.distance_m < 0.06);
    let turn = wrap_pi(arc.path.heading_at(0.0) - mission.heading_at(entry_x));
    // The thesis arc leaves the line at the crossing angle (here 60°, the
    // circle cuts the line at 4 ± 0.69): a corner, but less than a right angle.
    assert!(turn > 0.0 && turn < PI / 2.0, "turn {turn}");
    // and ends on the exit c_avd_l, where it rejoins the mission.
    let exit_x = 2.0 * 4.0 - entry_x;
    assert!((arc.path.end() - Point::new(exit_x, 0.0)).norm() < 1e-3);
    assert!(matches!(arc.rejoin, Rejoin::Mission { arc_m } if (arc_m - exit_x).abs() < 1e-9));
    // WHEN the robot reaches the arc's end,
    let end = arc.path.end() + Point::new(0.02, 0.0);
    let g = planner.update(end, &[o], &mission, robot.x);
    // THEN it is sent back to the mission at the exit arc.
    match g {
        Guidance::FollowMission {
            rejoin_arc_m: Some(a),
        } => assert!((a - exit_x).abs() < 1e-9),
        other => panic!("expected rejoin, got {other:?}"),
    }
    let t = drive(
        AvoidanceParams::default(),
        &mission,
        &[o],
        Point::new(0.0, 0.0),
        300,
    );
    let (gap, turn) = t.entries[0];
    assert!(
        gap < SWITCH_LEAD_M + 0.05 && turn.abs() < PI / 2.0,
        "{gap} {turn}"
    );
    // The mission arc never jumps backwards after the rejoin.
    assert!((t.rejoins[0] - exit_x).abs() < 1e-9);
    assert!(t.max_mission_arc_m > 7.9);
}

#[test]
fn detection_needs_the_centre_within_r_det_and_then_accumulates() {
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
    let o = obstacle(3, 4.0, 0.0);
    let mut planner = Planner::new(AvoidanceParams::default());
    planner.update(Point::new(2.7, 0.0), &[o], &mission, 2.7);
    assert!(planner.known_obstacles().is_empty());
    planner.update(Point::new(2.85, 0.0), &[o], &mission, 2.85);
    assert_eq!(planner.known_obstacles().len(), 1);
    // No longer passed in (out of sensor range): still known.
    planner.update(Point::new(2.9, 0.0), &[], &mission, 2.9);
    assert_eq!(planner.known_obstacles()[0].id, 3);
    // A circle that misses the path is no threat.
    let mut p2 = Planner::new(AvoidanceParams::default());
    let far = obstacle(4, 4.0, 0.9);
    let g = p2.update(Point::new(3.3, 0.0), &[far], &mission, 3.3);
    assert_eq!(g, Guidance::FollowMission { rejoin_arc_m: None });
    assert_eq!(p2.known_obstacles().len(), 1);
    // A bad radius takes the default.
    let mut p3 = Planner::new(AvoidanceParams::default());
    let bad = Obstacle {
        r_avd_m: f64::NAN,
        ..obstacle(5, 3.0, 0.0)
    };
    p3.update(Point::new(2.0, 0.0), &[bad], &mission, 2.0);
    assert_eq!(p3.known_obstacles()[0].r_avd_m, DEFAULT_R_AVD_M);
}

#[test]
fn figure_eight_counts_only_the_crossing_ahead_in_this_pass() {
    let eight = Path::from_spec(&PathSpec::Parametric {
        x: "0.8*sin(2*pi*s/100)".into(),
        y: "1.2*sin(pi*s/100)".into(),
        s_start: 0.0,
        s_end: 200.0,
        closed: true,
    })
    .unwrap();
    // GIVEN a small obstacle on the crossing, cut by both branches,
    let o = Obstacle {
        centre_m: Point::new(0.0, 0.0),
        r_avd_m: 0.25,
        id: 9,
    };
    let mut planner = Planner::new(AvoidanceParams::default());
    // WHEN the robot on branch 1 reaches the entry,
    let length = eight.length_m();
    let mut arc_m = length - 0.35;
    let g = loop {
        let p = eight.point_at(arc_m);
        let g = planner.update(p, &[o], &eight, arc_m);
        if matches!(g, Guidance::FollowArc { .. }) || arc_m > length {
            break g;
        }
        arc_m += 0.03;
    };
    // THEN the arc rejoins branch 1 just past the crossing, not branch 2.
    let Guidance::FollowArc { arc, .. } = g else {
        panic!("no arc planned: {g:?}");
    };
    let Rejoin::Mission { arc_m: rejoin } = arc.rejoin else {
        panic!("{:?}", arc.rejoin);
    };
    assert!(rejoin > 0.2 && rejoin < 0.3, "rejoin arc {rejoin}");
    assert!(arc.path.length_m() < PI * 0.25 + 1e-3);
}

#[test]
fn second_close_obstacle_takes_the_arc_farther_from_the_first_3_15() {
    // GIVEN the thesis two-close-obstacles layout: the first circle cuts
    // the path from below, the second sits above the first's short arc.
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
    let first = obstacle(1, 3.0, -0.3);
    let second = obstacle(2, 3.9, 0.6);
    let mut planner = Planner::new(AvoidanceParams::default());
    // WHEN the robot is on the first arc and reaches the second circle,
    let mut robot = Point::new(2.2, 0.0);
    let mut chosen = None;
    for _ in 0..200 {
        let arc_m = robot.x.min(10.0);
        match planner.update(robot, &[first, second], &mission, arc_m) {
            Guidance::FollowArc { arc, closest } => {
                if arc.obstacle_id == 2 {
                    chosen = Some(arc.clone());
                    break;
                }
                let dir = Point::new(closest.heading_rad.cos(), closest.heading_rad.sin());
                robot = closest.point + 0.04 * dir;
            }
            Guidance::FollowMission { .. } => robot.x += 0.04,
            stop => panic!("unexpected {stop:?}"),
        }
    }
    let arc = chosen.expect("an arc around the second obstacle");
    // THEN the short arc would run back towards the first obstacle, so the
    // long one is taken (3.15), and it never enters the first circle.
    assert_eq!(arc.kind, ArcKind::Long);
    let other = arc_geometry(
        second.centre_m,
        second.r_avd_m,
        arc.path.start(),
        arc.path.end(),
        ArcKind::Short,
    )
    .unwrap();
    let d_long = min_distance_m(&arc.path, first.centre_m);
    let d_short = min_distance_m(&other.path, first.centre_m);
    assert!(d_long > d_short, "{d_long} vs {d_short}");
    assert!(d_long >= first.r_avd_m - FREE_TOLERANCE_M);
    // The arc starts on the first arc (on the first circle) and rejoins the mission.
    assert!(((arc.path.start() - first.centre_m).norm() - first.r_avd_m).abs() < 1e-3);
    assert!(matches!(arc.rejoin, Rejoin::Mission { .. }));
    let t = drive(
        AvoidanceParams::default(),
        &mission,
        &[first, second],
        Point::new(0.0, 0.0),
        500,
    );
    let kinds: Vec<ArcKind> = t.arcs.iter().map(|a| a.1).collect();
    assert_eq!(kinds, vec![ArcKind::Short, ArcKind::Long]);
    assert!((t.end - mission.end()).norm() < 0.05);
}

#[test]
fn chains_of_close_obstacles_stay_clear_and_reach_the_end() {
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
    let layouts: [&[(f64, f64)]; 5] = [
        &[(3.0, -0.3), (3.6, 1.1)],
        &[(3.0, -0.3), (4.0, 0.9)],
        &[(3.0, -0.3), (4.2, 0.7)],
        &[(3.0, -0.3), (3.9, 0.6), (5.2, -0.4)],
        &[(3.0, 0.3), (3.9, -0.6), (5.0, -1.6), (7.0, 0.1)],
    ];
    for layout in layouts {
        let obs: Vec<Obstacle> = layout
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| obstacle(i as u32, x, y))
            .collect();
        let t = drive(
            AvoidanceParams::default(),
            &mission,
            &obs,
            Point::new(0.0, 0.0),
            800,
        );
        assert!(t.stop.is_none(), "{layout:?}: {:?}", t.stop);
        assert!(
            t.arcs.len() >= layout.len().min(2),
            "{layout:?}: {:?}",
            t.arcs
        );
        // Tracking error at the corners of the kinematic robot only.
        assert!(
            t.min_clearance_m > -0.05,
            "{layout:?}: {}",
            t.min_clearance_m
        );
        assert!(
            (t.end - mission.end()).norm() < 0.05,
            "{layout:?}: {:?}",
            t.end
        );
    }
}

#[test]
fn a_cluster_known_all_at_once_is_passed_by_a_chain() {
    // GIVEN the thesis three-close-obstacles layout, all known from the
    // start (a second lap, or a sensor that sees the whole cluster),
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
    let obs = [
        obstacle(1, 3.0, -0.3),
        obstacle(2, 3.9, 0.6),
        obstacle(3, 5.2, -0.4),
    ];
    let params = AvoidanceParams {
        r_det_m: 20.0,
        ..AvoidanceParams::default()
    };
    // where both arcs of the first circle enter the second one,
    let entry_x = 3.0 - (0.64_f64 - 0.09).sqrt();
    let exit_x = 6.0 - entry_x;
    for kind in [ArcKind::Short, ArcKind::Long] {
        let g = arc_geometry(
            obs[0].centre_m,
            0.8,
            Point::new(entry_x, 0.0),
            Point::new(exit_x, 0.0),
            kind,
        )
        .unwrap();
        assert!(min_distance_m(&g.path, obs[1].centre_m) < 0.8 - FREE_TOLERANCE_M);
    }
    // WHEN the robot drives the path,
    let t = drive(params, &mission, &obs, Point::new(0.0, 0.0), 900);
    // THEN it takes the short arc of the first, chains onto the second
    // with (3.15), passes the third and reaches the end without a stop.
    assert!(t.stop.is_none(), "{:?}", t.stop);
    let ids: Vec<u32> = t.arcs.iter().map(|a| a.0).collect();
    assert_eq!(ids, vec![1, 2, 3], "{:?}", t.arcs);
    assert_eq!(t.arcs[0].1, ArcKind::Short);
    assert_eq!(t.arcs[1].1, ArcKind::Long);
    assert!(t.min_clearance_m > -0.05, "clearance {}", t.min_clearance_m);
    assert!(
        (t.end - mission.end()).norm() < 0.05,
        "ended at {:?}",
        t.end
    );
    // The same arcs as when the circles are met one at a time.
    let met = drive(
        AvoidanceParams::default(),
        &mission,
        &obs,
        Point::new(0.0, 0.0),
        900,
    );
    assert_eq!(met.arcs, t.arcs);
}

#[test]
fn a_wall_of_overlapping_circles_known_at_once_still_stops_before_it() {
    // GIVEN circles across the path, each arc of the one on the path
    // running into another circle on its side, all known at once,
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
    let wall = [
        obstacle(1, 3.0, 0.1),
        obstacle(2, 3.2, 1.1),
        obstacle(3, 2.9, -0.9),
    ];
    let params = AvoidanceParams {
        r_det_m: 20.0,
        ..AvoidanceParams::default()
    };
    // WHEN the robot drives towards it,
    let t = drive(params, &mission, &wall, Point::new(0.0, 0.0), 400);
    // THEN it holds on the path before the first circle, never inside one,
    // and the reason names the circles that block both sides.
    let (reason, hold, robot) = t.stop.expect("a stop before the wall");
    assert!(
        matches!(&reason, StopCause::Wall { obstacle: 1, blocking, .. } | StopCause::NoFreeArc { obstacle: 1, blocking, .. } if blocking == &[2, 3]),
        "{reason}"
    );
    assert!(hold.y.abs() < 1e-9 && hold.x < 3.0 - 0.79 - STOP_BACKOFF_M + 1e-3);
    assert!(robot.x <= hold.x + 1e-9, "robot {robot:?} hold {hold:?}");
    assert!(t.min_clearance_m > 0.0 && t.arcs.is_empty());
}

#[test]
fn a_circle_over_the_end_of_an_open_path_stops_before_it() {
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 5.0);
    let o = obstacle(4, 5.0, 0.2);
    let t = drive(
        AvoidanceParams::default(),
        &mission,
        &[o],
        Point::new(0.0, 0.0),
        300,
    );
    let (reason, hold, robot) = t.stop.expect("a stop");
    assert!(
        matches!(reason, StopCause::CoversPathEnd { obstacle: 4, .. }),
        "{reason}"
    );
    let entry_x = 5.0 - (0.64_f64 - 0.04).sqrt();
    assert!(
        (hold - Point::new(entry_x - STOP_BACKOFF_M, 0.0)).norm() < 1e-9,
        "{hold:?}"
    );
    assert!(robot.x < hold.x && t.min_clearance_m > 0.0);
    // The hold point is latched while the robot slows down.
    let mut planner = Planner::new(AvoidanceParams::default());
    let hold_of = |g: Guidance<'_>| match g {
        Guidance::Stop { hold_point, .. } => hold_point,
        other => panic!("expected a stop, got {other:?}"),
    };
    let first = hold_of(planner.update(Point::new(3.85, 0.0), &[o], &mission, 3.85));
    let later = hold_of(planner.update(Point::new(3.9, 0.0), &[o], &mission, 3.9));
    assert_eq!(first, later);
}

#[test]
fn overlapping_circles_with_no_free_arc_stop_before_the_first() {
    // GIVEN circles above and below the one on the path, overlapping it,
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 8.0);
    let obs = [
        obstacle(1, 3.0, 0.0),
        obstacle(2, 3.0, 1.0),
        obstacle(3, 3.0, -1.0),
    ];
    let params = AvoidanceParams {
        r_det_m: 5.0,
        ..AvoidanceParams::default()
    };
    let mut planner = Planner::new(params);
    // WHEN the robot approaches,
    let g = planner.update(Point::new(0.0, 0.0), &obs, &mission, 0.0);
    // THEN it is told to hold before the first circle.
    let Guidance::Stop { reason, hold_point } = g else {
        panic!("expected a stop, got {g:?}");
    };
    assert!(
        matches!(&reason, StopCause::Wall { obstacle: 1, blocking, .. } | StopCause::NoFreeArc { obstacle: 1, blocking, .. } if blocking == &[2, 3]),
        "{reason}"
    );
    assert!((hold_point - Point::new(2.2 - STOP_BACKOFF_M, 0.0)).norm() < 1e-9);
    // One side open again: the arc goes through the gap.
    let open = [obs[0], obs[1]];
    let t = drive(params, &mission, &open, Point::new(0.0, 0.0), 400);
    assert!(t.stop.is_none(), "{:?}", t.stop);
    assert_eq!(t.arcs[0].2, ArcDirection::CounterClockwise);
}

#[test]
fn robot_inside_a_circle_or_heading_into_one_stops_where_it_is() {
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 5.0);
    // An obstacle that appears on top of the robot.
    let mut planner = Planner::new(AvoidanceParams::default());
    let robot = Point::new(1.0, 0.0);
    let g = planner.update(robot, &[obstacle(5, 1.2, 0.1)], &mission, 1.0);
    match g {
        Guidance::Stop { reason, hold_point } => {
            assert!(
                matches!(reason, StopCause::RobotInsideCircle { obstacle: 5, .. }),
                "{reason}"
            );
            assert_eq!(hold_point, robot);
        }
        other => panic!("expected a stop, got {other:?}"),
    }
    // The path start lies in a circle; the robot, off the path, does not.
    let mut planner = Planner::new(AvoidanceParams {
        r_det_m: 3.0,
        ..AvoidanceParams::default()
    });
    let robot = Point::new(-1.5, 0.5);
    let g = planner.update(robot, &[obstacle(6, 0.2, 0.0)], &mission, 0.0);
    match g {
        Guidance::Stop { reason, hold_point } => {
            assert!(
                matches!(reason, StopCause::PathPointInsideCircle { obstacle: 6, .. }),
                "{reason}"
            );
            assert_eq!(hold_point, robot);
        }
        other => panic!("expected a stop, got {other:?}"),
    }
}

fn ellipse_params(r_det_m: f64) -> AvoidanceParams {
    AvoidanceParams {
        r_det_m,
        cluster: ClusterModel::Ellipse,
        ..AvoidanceParams::default()
    }
}

#[test]
fn ellipse_arcs_stay_on_the_ellipse_and_run_from_crossing_to_crossing() {
    let mission = line_through(Point::new(-6.0, 0.0), 0.0, 12.0);
    for (i, heading) in [0.0, 0.4, 1.2, -0.9, PI / 2.0].into_iter().enumerate() {
        for offset in [-0.6, 0.0, 0.5] {
            let e = Ellipse::new(Point::new(0.3, offset), 1.6, 0.9, heading).unwrap();
            let c = mission.ellipse_crossings(&e, 0.0, f64::INFINITY);
            assert_eq!(c.len(), 2, "case {i}");
            assert!(c[0].inward && !c[1].inward);
            for p in [c[0].point, c[1].point] {
                assert!(e.level(p).abs() < 1e-9);
            }
            let short = ellipse_arc_geometry(&e, c[0].point, c[1].point, ArcKind::Short).unwrap();
            let long = ellipse_arc_geometry(&e, c[0].point, c[1].point, ArcKind::Long).unwrap();
            assert!(short.path.length_m() <= long.path.length_m() + 1e-6);
            assert_ne!(short.direction, long.direction);
            for g in [&short, &long] {
                // (3.7): the entry at ±π, the parameter running to ψl without a wrap.
                assert_eq!(g.psi_f_rad.abs(), PI);
                assert!(g.psi_l_rad > -PI && g.psi_l_rad <= PI);
                assert!((g.path.start() - c[0].point).norm() < 1e-6);
                assert!((g.path.end() - c[1].point).norm() < 1e-6);
                for p in g.path.points() {
                    assert!(e.signed_distance_m(*p).abs() < 1e-9);
                }
                let steps = g.path.points().windows(2).map(|w| (w[1] - w[0]).norm());
                assert!(steps.fold(0.0, f64::max) <= MAX_SAMPLE_SPACING_M + 1e-12);
            }
            // Together the two arcs go once round the ellipse.
            let round =
                crate::core::path::Path::from_fn(|t| e.point_at(t), 0.0, 2.0 * PI, 20_000, true)
                    .unwrap()
                    .length_m();
            let both = short.path.length_m() + long.path.length_m();
            assert!((both - round).abs() < 1e-3, "{both} vs {round}");
        }
    }
    let e = Ellipse::new(Point::new(0.0, 0.0), 1.0, 0.5, 0.0).unwrap();
    assert!(ellipse_arc_geometry(&e, e.point_at(1.0), e.point_at(1.0), ArcKind::Short).is_none());
}

#[test]
fn overlapping_circles_become_one_ellipse_and_a_lone_circle_stays_a_circle() {
    let obs = [
        obstacle(1, 3.0, -0.3),
        obstacle(2, 3.9, 0.6),
        obstacle(3, 5.2, -0.4),
        obstacle(4, 9.0, 0.2),
    ];
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 12.0);
    let mut planner = Planner::new(ellipse_params(20.0));
    planner.update(Point::new(0.0, 0.0), &obs, &mission, 0.0);
    let shapes = planner.shapes();
    assert_eq!(shapes.len(), 2, "{shapes:?}");
    assert_eq!(shapes[0].members, vec![1, 2, 3]);
    let ShapeGeometry::Ellipse(e) = shapes[0].geometry else {
        panic!("{:?}", shapes[0]);
    };
    for o in &obs[..3] {
        assert!(e.contains_circle(o.centre_m, o.r_avd_m));
    }
    assert_eq!(shapes[1].members, vec![4]);
    assert!(matches!(shapes[1].geometry, ShapeGeometry::Circle { .. }));
    // The default model keeps the thesis circles.
    let mut circles = Planner::new(AvoidanceParams {
        r_det_m: 20.0,
        ..AvoidanceParams::default()
    });
    circles.update(Point::new(0.0, 0.0), &obs, &mission, 0.0);
    assert_eq!(circles.shapes().len(), 4);
}

#[test]
fn ellipse_mode_goes_round_a_known_cluster_in_one_arc_without_entering_a_circle() {
    // GIVEN the three-close-obstacles layout known at once,
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 10.0);
    let obs = [
        obstacle(1, 3.0, -0.3),
        obstacle(2, 3.9, 0.6),
        obstacle(3, 5.2, -0.4),
    ];
    // WHEN the robot drives the path in ellipse mode,
    let t = drive(
        ellipse_params(20.0),
        &mission,
        &obs,
        Point::new(0.0, 0.0),
        1200,
    );
    // THEN one arc round the cluster's ellipse takes it past all three,
    // never inside a circle, and it rejoins the path and reaches its end.
    assert!(t.stop.is_none(), "{:?} {:?} {:?}", t.stop, t.shapes, t.arcs);
    assert_eq!(t.shapes, vec![vec![1, 2, 3]], "{:?}", t.arcs);
    assert!(t.min_clearance_m > -0.05, "clearance {}", t.min_clearance_m);
    assert_eq!(t.rejoins.len(), 1);
    assert!(
        (t.end - mission.end()).norm() < 0.05,
        "ended at {:?}",
        t.end
    );
}

#[test]
fn a_cluster_growing_round_the_robot_is_replanned_onto_its_new_ellipse() {
    // GIVEN the thesis layout met one circle at a time (r_det 1.2 m): the
    // robot is on the arc round circle 1 when circle 2 is detected, and
    // the new ellipse round {1, 2} encloses that arc,
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 12.0);
    let obs = [
        obstacle(1, 3.0, -0.3),
        obstacle(2, 3.9, 0.6),
        obstacle(3, 5.2, -0.4),
    ];
    // WHEN the robot drives the path in ellipse mode,
    let t = drive(
        ellipse_params(DEFAULT_R_DET_M),
        &mission,
        &obs,
        Point::new(0.0, 0.0),
        1500,
    );
    // THEN it leaves circle 1's arc for an arc round the grown cluster's
    // ellipse (from its point on the old arc), never enters a circle and
    // reaches the end.
    assert!(t.stop.is_none(), "{:?}", t.stop);
    assert_eq!(t.shapes.first(), Some(&vec![1]), "{:?}", t.shapes);
    assert!(t.shapes.iter().any(|m| m.len() >= 2), "{:?}", t.shapes);
    assert!(t.min_clearance_m > -0.05, "clearance {}", t.min_clearance_m);
    assert!(
        (t.end - mission.end()).norm() < 0.05,
        "ended at {:?}",
        t.end
    );
}

#[test]
fn random_clusters_near_a_line_are_passed_or_stopped_before_without_entering_a_circle() {
    let mission = line_through(Point::new(0.0, 0.0), 0.0, 14.0);
    let mut seed: u64 = 0x05EE_DE11;
    let mut next = move || {
        seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut passed, mut stopped) = (0, 0);
    for case in 0..40 {
        // GIVEN a chain of 2–5 overlapping circles, the first cutting the line,
        let count = 2 + (next() * 4.0) as usize;
        let mut obs = vec![obstacle(0, 5.0 + 2.0 * next(), 1.4 * next() - 0.7)];
        while obs.len() < count {
            let prev = obs[(next() * obs.len() as f64) as usize].centre_m;
            let bearing = PI * (2.0 * next() - 1.0);
            let d = 0.6 + 0.9 * next();
            let c = prev + d * Point::new(bearing.cos(), bearing.sin());
            obs.push(obstacle(obs.len() as u32, c.x, c.y));
        }
        if obs.iter().any(|o| o.centre_m.norm() < 1.2) {
            continue;
        }
        for r_det_m in [DEFAULT_R_DET_M, 30.0] {
            // WHEN the robot drives the line in ellipse mode (clusters met
            // one circle at a time, or known at once),
            let t = drive(
                ellipse_params(r_det_m),
                &mission,
                &obs,
                Point::new(0.0, 0.0),
                2500,
            );
            // THEN it never enters a circle (beyond the kinematic robot's
            // tracking error) and reaches the end or stops before.
            assert!(
                t.min_clearance_m > -0.06,
                "case {case} r_det {r_det_m}: {} {obs:?}",
                t.min_clearance_m
            );
            match &t.stop {
                None => {
                    assert!(
                        (t.end - mission.end()).norm() < 0.1,
                        "case {case}: ended at {:?}",
                        t.end
                    );
                    passed += 1;
                }
                Some((_, _, robot)) => {
                    assert!(obs
                        .iter()
                        .all(|o| (robot - o.centre_m).norm() > o.r_avd_m - 0.06));
                    stopped += 1;
                }
            }
        }
    }
    assert!(passed > stopped, "{passed} passed, {stopped} stopped");
}
