//! GIVEN many seeded random obstacle fields (1–5 circles near the path, some
//! overlapping) on a line, an L-shaped polyline and the lemniscate (4.10),
//! WHEN the formation flies each one in lockstep,
//! THEN it never collides, and every run either completes or stops safely
//! (outcome `Stopped` with a reason, the UGV at rest).

mod common;

use common::SplitMix;

use std::f64::consts::PI;
use tandem::executor::Outcome;
use tandem::mission::Mission;

/// Fields flown in all (spread over the three paths).
const FIELDS: usize = 60;
/// Obstacle centres lie at most this far from the path, m (inside r_avd 0.8 m,
/// so every circle cuts the path).
const MAX_OFFSET_M: f64 = 0.7;
/// Obstacle body radii, m: r_avd 0.8 m must clear them plus the 0.25 m UGV body.
const BODY_RADIUS_M: (f64, f64) = (0.1, 0.3);
/// No obstacle body starts closer than this to the UGV body, m (a run must
/// not begin in contact).
const START_CLEARANCE_M: f64 = 0.3;
/// A UGV that has stopped moves slower than this.
const AT_REST_MPS: f64 = 0.02;

#[derive(Debug, Clone, Copy)]
enum TestPath {
    Line,
    LShape,
    Lemniscate,
}

impl TestPath {
    /// The `[path]` table and the phase's end condition.
    fn toml(self) -> (&'static str, &'static str) {
        match self {
            TestPath::Line => ("waypoints = [[0, 0], [12, 0]]", r#"until = "path_end""#),
            TestPath::LShape => (
                "waypoints = [[0, 0], [6, 0], [6, 6]]",
                r#"until = "path_end""#,
            ),
            TestPath::Lemniscate => (
                "x = \"-2.0*sin(pi*s/180)\"\ny = \"1.2*sin(2*pi*s/180)\"\ns = [0, 360]\nclosed = true",
                "laps = 1",
            ),
        }
    }

    /// Start pose of the UGV's axle: 0.15 m behind the path start, along it.
    fn start(self) -> (f64, f64, f64) {
        let yaw = match self {
            TestPath::Line | TestPath::LShape => 0.0,
            TestPath::Lemniscate => (2.4_f64).atan2(-2.0),
        };
        (-0.15 * yaw.cos(), -0.15 * yaw.sin(), yaw)
    }

    /// A point of the path at fraction `u` of it (not exactly by arc length
    /// for the lemniscate, which does not matter here) and the unit normal
    /// to its left there.
    fn point_and_normal(self, u: f64) -> ([f64; 2], [f64; 2]) {
        match self {
            TestPath::Line => ([12.0 * u, 0.0], [0.0, 1.0]),
            TestPath::LShape => {
                let d = 12.0 * u;
                if d < 6.0 {
                    ([d, 0.0], [0.0, 1.0])
                } else {
                    ([6.0, d - 6.0], [-1.0, 0.0])
                }
            }
            TestPath::Lemniscate => {
                let s = 360.0 * u;
                let p = [
                    -2.0 * (PI * s / 180.0).sin(),
                    1.2 * (2.0 * PI * s / 180.0).sin(),
                ];
                let t = [
                    -2.0 * (PI * s / 180.0).cos(),
                    2.4 * (2.0 * PI * s / 180.0).cos(),
                ];
                let n = (t[0] * t[0] + t[1] * t[1]).sqrt();
                (p, [-t[1] / n, t[0] / n])
            }
        }
    }
}

/// One random field on `path`: 1–5 obstacles (x, y, body radius), the
/// later ones sometimes placed right next to the one before (overlapping).
fn random_field(rng: &mut SplitMix, path: TestPath) -> Vec<(f64, f64, f64)> {
    let (sx, sy, _) = path.start();
    let count = 1 + (rng.next() * 5.0) as usize;
    let mut field: Vec<(f64, f64, f64)> = Vec::new();
    while field.len() < count {
        let radius = rng.range(BODY_RADIUS_M.0, BODY_RADIUS_M.1);
        let (x, y) = match field.last() {
            // A close neighbour of the previous obstacle: circles overlap.
            Some(&(px, py, _)) if rng.next() < 0.4 => {
                let bearing = rng.range(-PI, PI);
                let d = rng.range(0.6, 1.4);
                (px + d * bearing.cos(), py + d * bearing.sin())
            }
            _ => {
                let (p, n) = path.point_and_normal(rng.range(0.15, 0.9));
                let offset = rng.range(-MAX_OFFSET_M, MAX_OFFSET_M);
                (p[0] + offset * n[0], p[1] + offset * n[1])
            }
        };
        let start_gap = ((x - sx).powi(2) + (y - sy).powi(2)).sqrt() - radius - 0.25;
        if start_gap > START_CLEARANCE_M {
            field.push((x, y, radius));
        }
    }
    field
}

fn mission_for(path: TestPath, field: &[(f64, f64, f64)]) -> Mission {
    let (path_toml, until) = path.toml();
    let (x, y, yaw) = path.start();
    common::mission_from(
        &common::MissionText::navigate(
            &format!("random obstacle field on the {path:?}"),
            path_toml,
        )
        .until(until)
        .ugv_start(x, y, yaw)
        .ugv("sensor_range_m = 2.0")
        .uav_start(x, y, 1.5)
        .avoidance(1.2, 0.8)
        .max_mission_s(150.0)
        .obstacles(field),
    )
}

/// The planner's stop case, for the tally.
fn stop_kind(cause: &tandem::avoid::planner::StopCause) -> &'static str {
    use tandem::avoid::planner::StopCause as C;
    match cause {
        C::NoFreeArc { .. } => "no free arc",
        C::Wall { .. } => "wall",
        C::NoArc { .. } => "no arc",
        C::CoversPathEnd { .. } => "covers the path end",
        C::RobotInsideCircle { .. } => "robot inside a circle",
        C::PathPointInsideCircle { .. } => "path point inside a circle",
    }
}

#[test]
fn random_obstacle_fields_never_collide_and_end_completed_or_stopped_safely() {
    let mut rng = SplitMix(0x7A4D_E404);
    let paths = [TestPath::Line, TestPath::LShape, TestPath::Lemniscate];
    let (mut completed, mut stopped) = (0, 0);
    let mut stop_kinds: std::collections::BTreeMap<&str, usize> = Default::default();
    for case in 0..FIELDS {
        let path = paths[case % paths.len()];
        let field = random_field(&mut rng, path);
        let m = mission_for(path, &field);
        let mut last_speed_mps = f64::NAN;
        let run = tandem::run::lockstep::run_lockstep(&m, &Default::default(), &mut |r| {
            last_speed_mps = r.ugv_speed_mps
        })
        .expect("mission simulates");
        let s = &run.summary;
        let what = format!("case {case} on the {path:?}, field {field:?}");
        assert_eq!(s.collisions, 0, "{what}: {}", s.human());
        match &s.outcome {
            Outcome::Completed => completed += 1,
            Outcome::Stopped(tandem::executor::outcome::StopReason::NoSafeWay {
                cause: reason,
            }) => {
                assert!(
                    last_speed_mps.abs() < AT_REST_MPS,
                    "{what}: stopped ({reason}) with the UGV at {last_speed_mps} m/s"
                );
                stopped += 1;
                *stop_kinds.entry(stop_kind(reason)).or_default() += 1;
            }
            Outcome::Stopped(other) => panic!("{what}: stopped: {other}\n{}", s.human()),
            Outcome::Failed(why) => panic!("{what}: failed: {why}\n{}", s.human()),
        }
    }
    println!(
        "{FIELDS} random obstacle fields: {completed} completed, {stopped} stopped safely {stop_kinds:?}"
    );
    assert_eq!(completed + stopped, FIELDS);
}
