//! `avoidance.cluster = "ellipse"` against the thesis circles (3.15
//! chains), flown in lockstep and judged on the simulated world's truth
//! (DESIGN.md section 7).
//!
//! For each model and layout: the detour (UGV distance travelled in the
//! navigate phases minus the same mission flown without obstacles), the peak path error (virtual robot
//! to the path being followed), the minimum UGV-body clearance, the safe
//! stops (outcome `Stopped` with a reason, the UGV at rest) and collisions.
//! The table is printed; rerun with
//! `cargo test --release --test avoidance_ellipse -- --nocapture --test-threads 1`.
//! Lockstep is deterministic, so the figures README quotes are asserted as
//! measured (`THESIS_LAYOUTS`, `RANDOM_CLUSTERS`).

mod common;

use common::SplitMix;
use std::f64::consts::PI;
use tandem::avoid::planner::ClusterModel;
use tandem::executor::outcome::StopReason;
use tandem::executor::Outcome;
use tandem::mission::{Mission, PhaseTag};

/// A UGV that has stopped moves slower than this.
const AT_REST_MPS: f64 = 0.02;
/// Random clusters flown.
const CLUSTERS: usize = 100;
/// A measured detour is asserted within this, m (README rounds them to
/// centimetres).
const DETOUR_MARGIN_M: f64 = 0.005;
/// A measured clearance is asserted within this, m.
const CLEARANCE_MARGIN_M: f64 = 0.0005;

/// Figure 30's clusters as measured: file, then per model (circles,
/// ellipse) the detour and the minimum clearance, m.
const THESIS_LAYOUTS: [(&str, [(f64, f64); 2]); 3] = [
    ("avoid_4_two_close.toml", [(1.964, 0.2987), (2.077, 0.3327)]),
    (
        "avoid_5_three_close.toml",
        [(1.435, 0.3278), (1.857, 0.3367)],
    ),
    (
        "avoid_6_two_clusters.toml",
        [(2.840, 0.3278), (3.664, 0.3360)],
    ),
];

/// The 100 random clusters as measured, per model (circles, ellipse): runs
/// stopped, and the worst detour of the completed ones, m.
const RANDOM_CLUSTERS: [(usize, f64); 2] = [(3, 13.712), (0, 5.409)];

/// What one flight measured.
#[derive(Debug, Clone, Copy, Default)]
struct Figures {
    distance_m: f64,
    path_error_max_m: f64,
    /// `None` only without obstacles.
    min_clearance_m: Option<f64>,
    completed: bool,
    stopped: bool,
    collisions: usize,
}

/// UGV distance travelled in the navigate phases, m.
fn distance_m(rows: &[tandem::run::lockstep::Row]) -> f64 {
    rows.windows(2)
        .filter(|w| w.iter().all(|r| r.phase == PhaseTag::Navigate))
        .map(|w| (w[1].ugv_x_m - w[0].ugv_x_m).hypot(w[1].ugv_y_m - w[0].ugv_y_m))
        .sum()
}

/// The distance of `m` flown without its obstacles, m (what a detour is
/// measured against).
fn baseline_m(m: &Mission) -> f64 {
    let f = fly(&without_obstacles(m));
    assert!(f.completed, "{}: the baseline did not complete", m.name);
    f.distance_m
}

fn fly(m: &Mission) -> Figures {
    let (s, rows) = common::fly_rows(m);
    assert!(!rows.is_empty(), "{}: no step flown", m.name);
    common::assert_judged_by_world(&s);
    // Navigate phases only: the landing of 4.3.2 (on the moving UGV) lasts
    // as long as it lasts and is no detour.
    let distance_m = distance_m(&rows);
    let last_speed = rows.last().map_or(0.0, |r| r.ugv_speed_mps);
    let stopped = match &s.outcome {
        Outcome::Completed => false,
        Outcome::Stopped(StopReason::NoSafeWay { cause }) => {
            assert!(
                last_speed.abs() < AT_REST_MPS,
                "{}: stopped ({cause}) with the UGV at {last_speed} m/s",
                m.name
            );
            true
        }
        other => panic!("{}: {other:?}\n{}", m.name, s.human()),
    };
    // With obstacles in the world, a run without a clearance measured no
    // clearance: it fails, it does not read as infinitely clear.
    let min_clearance_m = s.min_obstacle_clearance_m;
    assert_eq!(
        min_clearance_m.is_some(),
        !m.world.obstacles.is_empty(),
        "{}: clearance {min_clearance_m:?} with {} obstacles",
        m.name,
        m.world.obstacles.len()
    );
    Figures {
        distance_m,
        path_error_max_m: common::measured(&s, "path error max", s.path_error_max_m),
        min_clearance_m,
        completed: s.completed,
        stopped,
        collisions: s.collisions,
    }
}

fn with_model(m: &Mission, cluster: ClusterModel) -> Mission {
    let mut m = m.clone();
    m.avoidance.cluster = cluster;
    m
}

fn without_obstacles(m: &Mission) -> Mission {
    let mut m = m.clone();
    m.world.obstacles.clear();
    m.avoidance.known_obstacles.clear();
    m
}

/// Totals over a set of layouts for one model.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    runs: usize,
    /// Detour summed over the completed runs, and their count.
    detour_sum_m: f64,
    detour_max_m: f64,
    completed: usize,
    path_error_max_m: f64,
    min_clearance_m: f64,
    stops: usize,
    collisions: usize,
}

impl Tally {
    fn new() -> Tally {
        Tally {
            min_clearance_m: f64::INFINITY,
            ..Tally::default()
        }
    }

    fn add(&mut self, f: &Figures, baseline_m: f64) {
        self.runs += 1;
        if f.completed {
            let detour = f.distance_m - baseline_m;
            self.detour_sum_m += detour;
            self.detour_max_m = self.detour_max_m.max(detour);
            self.completed += 1;
        }
        self.path_error_max_m = self.path_error_max_m.max(f.path_error_max_m);
        let clearance = f
            .min_clearance_m
            .expect("a run among obstacles has a clearance");
        self.min_clearance_m = self.min_clearance_m.min(clearance);
        self.stops += usize::from(f.stopped);
        self.collisions += f.collisions;
    }

    fn cells(&self) -> String {
        let detour = if self.completed == 0 {
            "-".to_string()
        } else if self.runs == 1 {
            format!("{:.3}", self.detour_sum_m)
        } else {
            format!(
                "{:.3} mean / {:.3} max ({} completed)",
                self.detour_sum_m / self.completed as f64,
                self.detour_max_m,
                self.completed
            )
        };
        format!(
            "{detour} | {:.3} | {:.4} | {} | {}",
            self.path_error_max_m, self.min_clearance_m, self.stops, self.collisions
        )
    }
}

fn print_header() {
    println!(
        "| layout | model | detour m | peak path error m | min clearance m | stops | collisions |"
    );
    println!("|---|---|---|---|---|---|---|");
}

fn print_row(layout: &str, circles: &Tally, ellipse: &Tally) {
    println!("| {layout} | circles | {} |", circles.cells());
    println!("| {layout} | ellipse | {} |", ellipse.cells());
}

#[track_caller]
fn assert_near(what: &str, got: f64, measured: f64, margin: f64) {
    assert!(
        (got - measured).abs() <= margin,
        "{what}: {got:.4}, measured {measured} ± {margin}"
    );
}

#[test]
fn thesis_layouts_with_circles_and_with_the_ellipse() {
    // GIVEN the Figure 30 scenarios 4–6 and the 4.3.2 lap with the cluster,
    print_header();
    for name in [
        "avoid_4_two_close.toml",
        "avoid_5_three_close.toml",
        "avoid_6_two_clusters.toml",
        "thesis_4_3_2.toml",
    ] {
        let m = common::mission(name);
        let baseline = baseline_m(&m);
        let mut tallies = [Tally::new(), Tally::new()];
        // WHEN each is flown with either cluster model,
        for (t, model) in tallies
            .iter_mut()
            .zip([ClusterModel::Circles, ClusterModel::Ellipse])
        {
            let f = fly(&with_model(&m, model));
            // THEN neither collides, and both finish (as the thesis did).
            assert_eq!(f.collisions, 0, "{name} {model:?}: {f:?}");
            assert!(f.completed, "{name} {model:?}: {f:?}");
            assert!(
                f.min_clearance_m.is_some_and(|c| c > 0.0),
                "{name} {model:?}: {f:?}"
            );
            t.add(&f, baseline);
        }
        print_row(name, &tallies[0], &tallies[1]);
        // The detours and clearances README quotes, as measured.
        if let Some((_, measured)) = THESIS_LAYOUTS.iter().find(|(f, _)| *f == name) {
            for (t, (detour_m, clearance_m)) in tallies.iter().zip(measured) {
                assert_near(
                    &format!("{name} detour"),
                    t.detour_sum_m,
                    *detour_m,
                    DETOUR_MARGIN_M,
                );
                assert_near(
                    &format!("{name} clearance"),
                    t.min_clearance_m,
                    *clearance_m,
                    CLEARANCE_MARGIN_M,
                );
            }
        }
    }
}

#[test]
fn long_thin_and_crosswise_clusters_with_circles_and_with_the_ellipse() {
    // GIVEN two made-up clusters on the 12 m line: four circles in a row
    // along it (1.2 m apart, 0.5 m to its left), and three across it (a
    // wall: 1.0 m apart, the middle one 0.1 m off the line),
    type Field = Vec<(f64, f64, f64)>;
    let layouts: [(&str, Field); 2] = [
        (
            "row of 4 along the line",
            (0..4).map(|i| (4.0 + 1.2 * i as f64, 0.5, 0.2)).collect(),
        ),
        (
            "wall of 3 across the line",
            (0..3).map(|i| (5.0, 0.1 + (i as f64 - 1.0), 0.2)).collect(),
        ),
    ];
    let baseline = baseline_m(&mission_for(TestPath::Line, &[]));
    print_header();
    let mut figures = Vec::new();
    for (name, field) in &layouts {
        let m = mission_for(TestPath::Line, field);
        // WHEN each is flown with either model,
        let mut tallies = [Tally::new(), Tally::new()];
        let mut f = Vec::new();
        for (t, model) in tallies
            .iter_mut()
            .zip([ClusterModel::Circles, ClusterModel::Ellipse])
        {
            let fig = fly(&with_model(&m, model));
            // THEN neither collides.
            assert_eq!(fig.collisions, 0, "{name} {model:?}: {fig:?}");
            t.add(&fig, baseline);
            f.push(fig);
        }
        print_row(name, &tallies[0], &tallies[1]);
        figures.push(f);
    }
    // Measured: along the path the ellipse detours wider than the chain.
    let row = &figures[0];
    assert!(row[0].completed && row[1].completed);
    assert!(row[1].distance_m > row[0].distance_m, "{row:?}");
}

/// The straight line and the L-shaped polyline of tests/avoidance_random.rs.
#[derive(Debug, Clone, Copy)]
enum TestPath {
    Line,
    LShape,
}

impl TestPath {
    fn waypoints(self) -> &'static str {
        match self {
            TestPath::Line => "[[0, 0], [12, 0]]",
            TestPath::LShape => "[[0, 0], [6, 0], [6, 6]]",
        }
    }

    fn point_and_normal(self, u: f64) -> ([f64; 2], [f64; 2]) {
        let d = 12.0 * u;
        match self {
            TestPath::LShape if d >= 6.0 => ([6.0, d - 6.0], [-1.0, 0.0]),
            _ => ([d, 0.0], [0.0, 1.0]),
        }
    }
}

/// A cluster of 2–5 obstacles (x, y, body radius) whose avoidance circles
/// (0.8 m) overlap in a chain: the first within 0.7 m of the path, each next
/// one 0.6–1.4 m from an earlier one (under the 1.6 m that makes two
/// circles overlap).
fn random_cluster(rng: &mut SplitMix, path: TestPath) -> Vec<(f64, f64, f64)> {
    let count = 2 + (rng.next() * 4.0) as usize;
    loop {
        let (p, n) = path.point_and_normal(rng.range(0.3, 0.8));
        let offset = rng.range(-0.7, 0.7);
        let mut field = vec![(
            p[0] + offset * n[0],
            p[1] + offset * n[1],
            rng.range(0.1, 0.3),
        )];
        while field.len() < count {
            let (px, py, _) = field[(rng.next() * field.len() as f64) as usize];
            let bearing = rng.range(-PI, PI);
            let d = rng.range(0.6, 1.4);
            field.push((
                px + d * bearing.cos(),
                py + d * bearing.sin(),
                rng.range(0.1, 0.3),
            ));
        }
        // No obstacle body within 0.3 m of the UGV body at the start.
        let clear = field
            .iter()
            .all(|&(x, y, r)| (x + 0.15).hypot(y) - r - 0.25 > 0.3);
        if clear {
            return field;
        }
    }
}

fn mission_for(path: TestPath, field: &[(f64, f64, f64)]) -> Mission {
    common::mission_from(
        &common::MissionText::waypoints(
            &format!("random cluster on the {path:?}"),
            path.waypoints(),
        )
        .ugv_start(-0.15, 0.0, 0.0)
        .ugv("sensor_range_m = 2.0")
        .uav_start(-0.15, 0.0, 1.5)
        .avoidance(1.2, 0.8)
        .max_mission_s(150.0)
        .obstacles(field),
    )
}

#[test]
fn random_clusters_with_circles_and_with_the_ellipse() {
    // GIVEN 100 seeded clusters of 2–5 overlapping circles near a line or an L,
    let mut rng = SplitMix(0xE111_75E5);
    let paths = [TestPath::Line, TestPath::LShape];
    let baselines: Vec<f64> = paths
        .iter()
        .map(|&p| baseline_m(&mission_for(p, &[])))
        .collect();
    let mut tallies = [Tally::new(), Tally::new()];
    let (mut ellipse_only, mut circles_only) = (0, 0);
    // Detours of the cases both models completed, and how often the ellipse's is longer.
    let (mut both, mut paired_m, mut ellipse_longer) = (0, [0.0, 0.0], 0);
    for case in 0..CLUSTERS {
        let which = case % paths.len();
        let field = random_cluster(&mut rng, paths[which]);
        let m = mission_for(paths[which], &field);
        // WHEN each is flown with either model,
        let f: Vec<Figures> = [ClusterModel::Circles, ClusterModel::Ellipse]
            .into_iter()
            .map(|model| fly(&with_model(&m, model)))
            .collect();
        for (t, fig) in tallies.iter_mut().zip(&f) {
            // THEN neither ever collides (every stop is a safe one, checked in fly).
            assert_eq!(fig.collisions, 0, "case {case} {field:?}: {fig:?}");
            t.add(fig, baselines[which]);
        }
        if f[0].completed && f[1].completed {
            both += 1;
            let d = [
                f[0].distance_m - baselines[which],
                f[1].distance_m - baselines[which],
            ];
            paired_m[0] += d[0];
            paired_m[1] += d[1];
            ellipse_longer += usize::from(d[1] > d[0]);
        }
        ellipse_only += usize::from(f[0].stopped && f[1].completed);
        circles_only += usize::from(f[1].stopped && f[0].completed);
    }
    print_header();
    print_row(
        &format!("{CLUSTERS} random clusters"),
        &tallies[0],
        &tallies[1],
    );
    println!(
        "completed with the ellipse where the circles stopped: {ellipse_only}; \
         with the circles where the ellipse stopped: {circles_only}"
    );
    println!(
        "both completed: {both}; mean detour there: circles {:.2} m, ellipse {:.2} m; \
         the ellipse's detour longer in {ellipse_longer} of them",
        paired_m[0] / both as f64,
        paired_m[1] / both as f64
    );
    assert_eq!(tallies[0].collisions + tallies[1].collisions, 0);
    // Measured: the ellipse got through the 3 clusters where the chain of
    // circles stopped (no free arc / wall), and stopped nowhere the circles
    // passed; the worst detours README quotes.
    assert_eq!(circles_only, 0);
    assert_eq!(ellipse_only, RANDOM_CLUSTERS[0].0);
    for (t, (stops, worst_detour_m)) in tallies.iter().zip(RANDOM_CLUSTERS) {
        assert_eq!(t.runs, CLUSTERS);
        assert_eq!((t.stops, t.completed), (stops, CLUSTERS - stops));
        assert_near(
            "worst detour",
            t.detour_max_m,
            worst_detour_m,
            DETOUR_MARGIN_M,
        );
    }
}

#[test]
fn the_cluster_key_defaults_to_circles_and_refuses_other_models() {
    // GIVEN the scenario 6 mission, its ellipse copy, and a wrong model name,
    let circles = common::mission("avoid_6_two_clusters.toml");
    let ellipse = common::mission("avoid_6_two_clusters_ellipse.toml");
    // THEN the default is the thesis' circles, the copy flies the ellipse,
    assert_eq!(circles.avoidance.cluster, ClusterModel::Circles);
    assert_eq!(ellipse.avoidance.cluster, ClusterModel::Ellipse);
    // the two differ in nothing else that moves the formation,
    assert_eq!(circles.world.obstacles, ellipse.world.obstacles);
    assert_eq!(circles.path, ellipse.path);
    // and an unknown model is refused, naming the key and the choices.
    let bad = ellipse
        .source
        .replace("cluster = \"ellipse\"", "cluster = \"hull\"");
    let err = Mission::from_toml_str(&bad)
        .expect_err("an unknown cluster model")
        .to_string();
    assert!(
        err.contains("avoidance.cluster") && err.contains("hull") && err.contains("\"ellipse\""),
        "{err}"
    );
}
