//! The obstacle-avoidance scenarios of thesis 4.3.1 (Figure 30) and the
//! experiment of 4.3.2, flown in-process against the `tandem-sitl` physics,
//! plus the cases the thesis leaves open: each must either complete
//! clear of every obstacle and back on the mission path, or stop safely
//! before the obstacle and say why.

mod common;

use common::*;
use std::f64::consts::PI;
use tandem::avoid::planner::StopCause;
use tandem::executor::{Outcome, Stage};
use tandem::mission::Mission;
use tandem::run::lockstep::{ArcTrace, Row, SimRun};

/// UGV body to obstacle body, m: the scenarios keep at least this much
/// (measured 0.305 m at the worst, scenario 4; r_avd 0.8 m leaves 0.35 m
/// around a 0.2 m body with the 0.25 m UGV body).
const MIN_CLEARANCE_M: f64 = 0.25;
/// After the last obstacle the formation is back on the mission path: over
/// this final stretch of flight ...
const SETTLED_WINDOW_S: f64 = 5.0;
/// ... the virtual robot stays this close to it.
const SETTLED_PATH_ERROR_M: f64 = 0.02;
/// |h2 − desired h2| while on an avoidance arc (measured 0.078 m at the worst,
/// scenario 3): the UAV keeps its formation while the UGV turns onto the arcs.
const MAX_UAV_ERROR_ON_ARC_M: f64 = 0.15;
/// Thesis 4.3.2 (Fig. 32): the position errors peak at about 20 cm.
const THESIS_4_3_2_PATH_ERROR_PEAK_M: f64 = 0.20;
/// A landing "on the moving UGV" happens at least this fast.
const MOVING_LANDING_MIN_SPEED_MPS: f64 = 0.2;
/// A UGV that has stopped moves slower than this.
const AT_REST_MPS: f64 = 0.02;

/// Length of an arc's traced polyline, m.
fn arc_length_m(arc: &ArcTrace) -> f64 {
    arc.points_m
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum()
}

/// True if the arc runs counter-clockwise round its centre (the obstacle on
/// the robot's left): the sign of the swept area.
fn counter_clockwise(arc: &ArcTrace) -> bool {
    let [cx, cy] = arc.centre_m;
    let swept: f64 = arc
        .points_m
        .windows(2)
        .map(|w| (w[0][0] - cx) * (w[1][1] - w[0][1]) - (w[0][1] - cy) * (w[1][0] - w[0][0]))
        .sum();
    swept > 0.0
}

/// The short arc (3.9) is at most half the circle, the long one (3.12) more.
fn is_long(arc: &ArcTrace) -> bool {
    arc_length_m(arc) > PI * arc.r_avd_m
}

/// True if `p` lies on `arc`'s avoidance circle (a chained arc starts there).
fn on_circle(arc: &ArcTrace, p: [f64; 2]) -> bool {
    let d = ((p[0] - arc.centre_m[0]).powi(2) + (p[1] - arc.centre_m[1]).powi(2)).sqrt();
    (d - arc.r_avd_m).abs() < 0.01
}

/// Flies a mission, keeping the rows and the arcs.
fn fly_all(m: &Mission) -> (SimRun, Vec<Row>) {
    let mut rows = Vec::new();
    let run = tandem::run::lockstep::run_lockstep(
        m,
        &tandem::run::lockstep::SimOptions::default(),
        &mut |r| rows.push(r.clone()),
    )
    .expect("mission simulates");
    (run, rows)
}

/// The flying rows of the final `window_s` before the mission ended (the
/// very last row, past the path end, is the `done` step).
fn final_rows(rows: &[Row], window_s: f64) -> Vec<&Row> {
    let flying: Vec<&Row> = rows.iter().filter(|r| r.stage != Stage::Done).collect();
    let end_s = flying.last().map_or(0.0, |r| r.t_s);
    flying
        .into_iter()
        .filter(|r| r.t_s >= end_s - window_s)
        .collect()
}

/// What every scenario of Figure 30 must show; returns the run for the
/// scenario's own checks.
fn fly_scenario(file: &str) -> (SimRun, Vec<Row>) {
    let m = mission(file);
    let (run, rows) = fly_all(&m);
    let s = &run.summary;
    assert!(s.completed, "{file}: {:?}\n{}", s.outcome, s.human());
    assert_judged_by_world(s);
    assert_eq!(s.collisions, 0, "{file}: {}", s.human());
    let clearance = s
        .min_obstacle_clearance_m
        .expect("the scenario has obstacles");
    assert!(
        clearance > MIN_CLEARANCE_M,
        "{file}: clearance {clearance:.3} m"
    );
    assert!(!run.arcs.is_empty(), "{file}: no avoidance arc was taken");
    assert!(rows.iter().any(|r| r.on_arc), "{file}: no step on an arc");
    let worst_uav_on_arc = rows
        .iter()
        .filter(|r| r.on_arc)
        .map(|r| r.uav_error_m)
        .fold(0.0, f64::max);
    println!(
        "{file}: completed {}, clearance {:.3} m, path error max {:.3} m rms {:.4} m, \
         UAV error max {:.3} m (on arcs {worst_uav_on_arc:.3} m), {} arcs",
        s.completed,
        s.min_obstacle_clearance_m.unwrap_or(f64::NAN),
        s.path_error_max_m,
        s.path_error_rms_m,
        s.uav_formation_error_max_m,
        run.arcs.len()
    );
    assert!(
        worst_uav_on_arc < MAX_UAV_ERROR_ON_ARC_M,
        "{file}: UAV formation error {worst_uav_on_arc:.3} m on an arc"
    );
    let settled = final_rows(&rows, SETTLED_WINDOW_S);
    for r in &settled {
        assert!(
            !r.on_arc && r.path_error_m < SETTLED_PATH_ERROR_M,
            "{file}: not back on the mission path at t = {:.1} s: error {:.3} m, on arc {}",
            r.t_s,
            r.path_error_m,
            r.on_arc
        );
    }
    (run, rows)
}

/// GIVEN a lone obstacle centred below a line along x, the UAV starting off
/// formation to the UGV's right, WHEN the formation flies the line, THEN it
/// takes the shorter arc, above the line (y > 0), clockwise round the obstacle.
#[test]
fn scenario_1_lone_obstacle_is_passed_above_by_the_short_arc() {
    let (run, rows) = fly_scenario("avoid_1_lone.toml");
    assert_eq!(run.arcs.len(), 1, "{:?}", run.arcs);
    let arc = &run.arcs[0];
    assert!(arc.centre_m[1] < 0.0 && !is_long(arc) && !counter_clockwise(arc));
    let max_y = rows
        .iter()
        .filter(|r| r.on_arc)
        .map(|r| r.h1_y_m)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(max_y > 0.3, "h1 rose only to y = {max_y:.3} m on the arc");
}

/// GIVEN one obstacle below and one above a line, far apart, THEN each is
/// passed by its shorter arc on the side away from its centre: opposite sides.
#[test]
fn scenario_2_obstacles_on_either_side_are_passed_on_opposite_sides() {
    let (run, rows) = fly_scenario("avoid_2_either_side.toml");
    assert_eq!(run.arcs.len(), 2, "{:?}", run.arcs);
    let (below, above) = (&run.arcs[0], &run.arcs[1]);
    assert!(below.centre_m[1] < 0.0 && above.centre_m[1] > 0.0);
    assert!(!is_long(below) && !is_long(above));
    assert_ne!(counter_clockwise(below), counter_clockwise(above));
    // h1 on each arc is on the far side of the line from the centre (and
    // each arc was followed near its obstacle: an empty stretch would pass
    // any side).
    let on_arc_near = |x_m: f64| -> Vec<f64> {
        rows.iter()
            .filter(|r| r.on_arc && (r.h1_x_m - x_m).abs() < 0.3)
            .map(|r| r.h1_y_m)
            .collect()
    };
    let (near_below, near_above) = (
        on_arc_near(below.centre_m[0]),
        on_arc_near(above.centre_m[0]),
    );
    assert!(
        !near_below.is_empty() && !near_above.is_empty(),
        "no arc step near an obstacle"
    );
    assert!(near_below.iter().all(|&y| y > 0.0), "{near_below:?}");
    assert!(near_above.iter().all(|&y| y < 0.0), "{near_above:?}");
}

/// GIVEN a path heading south that turns right, and an obstacle to the
/// RIGHT of the path just before the turn, THEN the shorter arc passes it on
/// the right as well (counter-clockwise, the obstacle on the robot's left):
/// the thesis' "unexpected side". The two obstacles after the turn are each
/// passed by their shorter arc.
#[test]
fn scenario_3_curved_path_takes_the_short_arc_on_the_unexpected_side() {
    let (run, rows) = fly_scenario("avoid_3_curved.toml");
    assert_eq!(run.arcs.len(), 3, "{:?}", run.arcs);
    assert!(run.arcs.iter().all(|a| !is_long(a)), "{:?}", run.arcs);
    let first = &run.arcs[0];
    // Where the robot left the path for the arc, it was heading along the path.
    let leaving = rows
        .iter()
        .take_while(|r| !r.on_arc)
        .last()
        .expect("rows before the first arc");
    let (hx, hy) = (leaving.ugv_yaw_rad.cos(), leaving.ugv_yaw_rad.sin());
    let (dx, dy) = (
        first.centre_m[0] - leaving.h1_x_m,
        first.centre_m[1] - leaving.h1_y_m,
    );
    assert!(
        hy < -0.9,
        "heading south before the turn: yaw {}",
        leaving.ugv_yaw_rad
    );
    assert!(hx * dy - hy * dx < 0.0, "the obstacle is right of the path");
    assert!(
        counter_clockwise(first),
        "the short arc passes the obstacle on its right"
    );
    assert!(
        arc_length_m(first) < 0.9 * PI * first.r_avd_m,
        "clearly the shorter arc"
    );
}

/// GIVEN two close obstacles, THEN the first is passed by its short arc and
/// the second, met while on that arc, by its long arc (3.15), which starts on
/// the first arc and stays farther from the first obstacle.
#[test]
fn scenario_4_second_close_obstacle_takes_the_long_arc() {
    let (run, _) = fly_scenario("avoid_4_two_close.toml");
    assert_eq!(run.arcs.len(), 2, "{:?}", run.arcs);
    let (first, second) = (&run.arcs[0], &run.arcs[1]);
    assert_ne!(first.obstacle_id, second.obstacle_id);
    assert!(!is_long(first), "first arc {:.2} m", arc_length_m(first));
    assert!(is_long(second), "second arc {:.2} m", arc_length_m(second));
    assert!(
        on_circle(first, second.points_m[0]),
        "the long arc starts on the first arc"
    );
    // Never back into the first circle.
    for p in &second.points_m {
        let d = ((p[0] - first.centre_m[0]).powi(2) + (p[1] - first.centre_m[1]).powi(2)).sqrt();
        assert!(
            d > first.r_avd_m - 0.01,
            "{p:?} is {d:.3} m from the first obstacle"
        );
    }
}

/// GIVEN three close obstacles, THEN they are avoided as one chain: each arc
/// after the first starts on the arc before it.
#[test]
fn scenario_5_three_close_obstacles_are_chained() {
    let (run, _) = fly_scenario("avoid_5_three_close.toml");
    assert_eq!(run.arcs.len(), 3, "{:?}", run.arcs);
    let ids: std::collections::BTreeSet<u32> = run.arcs.iter().map(|a| a.obstacle_id).collect();
    assert_eq!(ids.len(), 3);
    for w in run.arcs.windows(2) {
        assert!(
            on_circle(&w[0], w[1].points_m[0]),
            "arc {} not chained",
            w[1].seq
        );
    }
    assert!(is_long(&run.arcs[1]), "the second is the long arc (3.15)");
}

/// GIVEN two clusters of close obstacles, THEN each is one chain, with the
/// formation back on the mission path between them.
#[test]
fn scenario_6_two_clusters_are_two_chains() {
    let (run, rows) = fly_scenario("avoid_6_two_clusters.toml");
    assert_eq!(run.arcs.len(), 6, "{:?}", run.arcs);
    // The second cluster's chain starts afresh from the mission path (y = 0).
    assert!(
        run.arcs[3].points_m[0][1].abs() < 0.01,
        "{:?}",
        run.arcs[3].points_m[0]
    );
    for cluster in run.arcs.chunks(3) {
        for w in cluster.windows(2) {
            assert!(
                on_circle(&w[0], w[1].points_m[0]),
                "arc {} not chained",
                w[1].seq
            );
        }
    }
    // Between the clusters: on the mission path, on it to within 2 cm.
    let (gap_from_s, gap_to_s) = (run.arcs[2].t_s + 8.0, run.arcs[3].t_s);
    let between: Vec<&Row> = rows
        .iter()
        .filter(|r| r.t_s > gap_from_s && r.t_s < gap_to_s)
        .collect();
    assert!(!between.is_empty());
    assert!(between
        .iter()
        .all(|r| !r.on_arc && r.path_error_m < SETTLED_PATH_ERROR_M));
}

/// Thesis 4.3.2: GIVEN the lemniscate (4.10) flown as three one-lap navigate
/// phases, lap 1 without obstacles, two separate obstacles put down for lap 2
/// and a cluster of three close ones for lap 3, WHEN the formation takes off
/// from the stopped UGV, flies the laps and lands, THEN lap 1 has no arc, lap
/// 2 avoids the two obstacles, lap 3 avoids the cluster as one chain (3.15),
/// nothing is hit, the path error stays within the thesis' peak of about
/// 20 cm and the UAV lands on the platform of the moving UGV.
#[test]
fn thesis_4_3_2_lemniscate_with_obstacles_lands_on_the_moving_ugv() {
    // Phase indices of the file: take-off, lap 1, lap 2, lap 3, land.
    const LAP_1: usize = 1;
    const LAP_2: usize = 2;
    const LAP_3: usize = 3;
    let m = mission("thesis_4_3_2.toml");
    let (run, rows) = fly_all(&m);
    let s = &run.summary;
    println!(
        "thesis_4_3_2: path error max {:.3} m rms {:.4} m, clearance {:.3} m, \
         UAV error max {:.3} m, {} arcs, landings {:?}",
        s.path_error_max_m,
        s.path_error_rms_m,
        s.min_obstacle_clearance_m.unwrap_or(f64::NAN),
        s.uav_formation_error_max_m,
        run.arcs.len(),
        s.landings
    );
    assert!(s.completed, "{:?}\n{}", s.outcome, s.human());
    assert_judged_by_world(s);
    assert_eq!(s.collisions, 0, "{}", s.human());
    assert!(s
        .min_obstacle_clearance_m
        .is_some_and(|c| c > MIN_CLEARANCE_M));
    assert_at_most(
        s,
        "path error max",
        s.path_error_max_m,
        THESIS_4_3_2_PATH_ERROR_PEAK_M,
    );

    // Which world obstacle an arc goes round (ids are the planner's own).
    let world_index = |arc: &ArcTrace| -> usize {
        let d = |i: usize| {
            let o = &m.world.obstacles[i];
            (o.x_m - arc.centre_m[0]).hypot(o.y_m - arc.centre_m[1])
        };
        (0..m.world.obstacles.len())
            .min_by(|&a, &b| d(a).total_cmp(&d(b)))
            .expect("the mission has obstacles")
    };
    let lap_span_s = |phase: usize| -> (f64, f64) {
        let t: Vec<f64> = rows
            .iter()
            .filter(|r| r.phase_index == phase)
            .map(|r| r.t_s)
            .collect();
        assert!(!t.is_empty(), "no rows in phase {phase}");
        (t[0], t[t.len() - 1])
    };
    let arcs_in = |phase: usize| -> Vec<&ArcTrace> {
        let (from_s, to_s) = lap_span_s(phase);
        run.arcs
            .iter()
            .filter(|a| a.t_s >= from_s && a.t_s <= to_s)
            .collect()
    };
    // The file's order: two lap-2 obstacles, then the cluster.
    let lap_2_obstacles: Vec<usize> = (0..2).collect();
    let cluster: Vec<usize> = (2..5).collect();
    assert_eq!(m.world.obstacles.len(), 5);

    // Lap 1: clear, no avoidance at all.
    assert!(arcs_in(LAP_1).is_empty(), "{:?}", arcs_in(LAP_1));
    assert!(rows
        .iter()
        .filter(|r| r.phase_index == LAP_1)
        .all(|r| !r.on_arc));
    // Lap 2: one arc round each of the two separate obstacles, no other.
    let mut lap_2: Vec<usize> = arcs_in(LAP_2).into_iter().map(world_index).collect();
    lap_2.sort();
    assert_eq!(lap_2, lap_2_obstacles, "{:?}", arcs_in(LAP_2));
    // Lap 3: the cluster as one chain, arcs round three different obstacles,
    // each after the first starting on the arc before it; lap 2's obstacles
    // are remembered and passed again.
    let lap_3 = arcs_in(LAP_3);
    let chain: Vec<&ArcTrace> = lap_3
        .iter()
        .copied()
        .filter(|a| cluster.contains(&world_index(a)))
        .collect();
    let ids: std::collections::BTreeSet<u32> = chain.iter().map(|a| a.obstacle_id).collect();
    assert_eq!(ids.len(), 3, "{chain:?}");
    assert_eq!(chain.len(), 3, "{chain:?}");
    for w in chain.windows(2) {
        assert!(w[0].t_s < w[1].t_s);
        assert!(
            on_circle(w[0], w[1].points_m[0]),
            "arc {} not chained",
            w[1].seq
        );
    }
    assert!(lap_3
        .iter()
        .all(|a| cluster.contains(&world_index(a)) || lap_2_obstacles.contains(&world_index(a))));

    assert_eq!(s.takeoffs, 1);
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    assert!(
        s.landings[0].ugv_speed_mps >= MOVING_LANDING_MIN_SPEED_MPS,
        "{}",
        s.human()
    );
    assert_lands_every_time(&m, s, 0.05);
}

/// A line along x with `obstacles` (x, y, body radius) and the thesis radii,
/// the UGV starting with its axle at (`start_x_m`, 0).
fn line_mission(
    name: &str,
    start_x_m: f64,
    end_x_m: f64,
    r_det_m: f64,
    obstacles: &[(f64, f64, f64)],
) -> Mission {
    mission_from(
        &MissionText::waypoints(name, &format!("[[0, 0], [{end_x_m}, 0]]"))
            .ugv_start(start_x_m, 0.0, 0.0)
            .ugv(&format!("sensor_range_m = {r_det_m}"))
            .uav_start(start_x_m, 0.0, 1.5)
            .avoidance(r_det_m, 0.8)
            .max_mission_s(120.0)
            .obstacles(obstacles),
    )
}

/// Asserts a run stopped safely: outcome `Stopped` for no safe way, with a
/// cause `because` accepts (typed), nothing hit by the world's truth, the
/// UGV at rest and short of the obstacle at `x_m`.
fn assert_stopped_safely(
    m: &Mission,
    because: fn(&StopCause) -> bool,
    obstacle_x_m: f64,
) -> StopCause {
    let (run, rows) = fly_all(m);
    let s = &run.summary;
    println!(
        "{}: {:?}, clearance {:.3} m",
        m.name,
        s.outcome,
        s.min_obstacle_clearance_m.unwrap_or(f64::NAN)
    );
    assert!(!s.completed, "{}: {}", m.name, s.human());
    let Outcome::Stopped(tandem::executor::outcome::StopReason::NoSafeWay { cause: reason }) =
        &s.outcome
    else {
        panic!("{}: expected a safe stop, got {:?}", m.name, s.outcome);
    };
    assert!(because(reason), "{}: {reason}", m.name);
    assert_judged_by_world(s);
    assert_eq!(s.collisions, 0, "{}", s.human());
    assert!(
        s.min_obstacle_clearance_m.is_some_and(|c| c > 0.0),
        "{}",
        s.human()
    );
    let last = rows.last().expect("rows");
    assert!(
        last.ugv_speed_mps.abs() < AT_REST_MPS,
        "{}: UGV still moving: {last:?}",
        m.name
    );
    assert!(
        last.ugv_x_m < obstacle_x_m,
        "{}: UGV past the obstacle",
        m.name
    );
    reason.clone()
}

/// GIVEN an obstacle whose circle covers the start of the path and the UGV
/// approaching it from behind, THEN the formation stops where it is, outside.
#[test]
fn an_obstacle_on_the_path_start_stops_the_formation_before_it() {
    let m = line_mission(
        "obstacle on the path start",
        -2.0,
        8.0,
        1.2,
        &[(0.3, 0.0, 0.2)],
    );
    let reason = assert_stopped_safely(
        &m,
        |c| {
            matches!(
                c,
                StopCause::PathPointInsideCircle { .. } | StopCause::RobotInsideCircle { .. }
            )
        },
        0.3,
    );
    println!("path start covered: {reason}");
}

/// GIVEN an open path whose end lies inside an obstacle's circle, THEN the
/// formation holds before the circle instead of arcing past the end.
#[test]
fn an_obstacle_on_the_path_end_stops_the_formation_before_it() {
    let m = line_mission(
        "obstacle on the path end",
        -0.15,
        8.0,
        1.2,
        &[(8.0, 0.2, 0.2)],
    );
    assert_stopped_safely(&m, |c| matches!(c, StopCause::CoversPathEnd { .. }), 8.0);
}

/// GIVEN three overlapping circles across the line (no free arc either side),
/// THEN the formation stops on the path before the first.
#[test]
fn overlapping_circles_without_a_free_arc_stop_the_formation() {
    let m = line_mission(
        "overlapping circles",
        -0.15,
        10.0,
        3.0,
        &[(5.0, 0.0, 0.2), (5.0, 1.0, 0.2), (5.0, -1.0, 0.2)],
    );
    let reason = assert_stopped_safely(
        &m,
        |c| matches!(c, StopCause::NoFreeArc { .. } | StopCause::Wall { .. }),
        5.0,
    );
    println!("overlapping circles: {reason}");
}

/// GIVEN an obstacle the UGV's sensor sees only when the virtual robot is
/// already inside its avoidance circle (a short-range, occluded sensor),
/// THEN the formation stops where it is.
#[test]
fn an_obstacle_appearing_inside_the_avoidance_radius_stops_the_formation() {
    let mut m = line_mission(
        "obstacle appears inside",
        -0.15,
        10.0,
        1.2,
        &[(5.0, 0.1, 0.2)],
    );
    // Below what the mission validator accepts (≥ r_det), on purpose: the
    // obstacle's body is seen only 0.5 m away, with its centre 0.55 m from
    // h1, inside r_avd = 0.8 m.
    m.ugv.sensor_range_m = 0.5;
    assert_stopped_safely(
        &m,
        |c| matches!(c, StopCause::RobotInsideCircle { .. }),
        5.0,
    );
}
