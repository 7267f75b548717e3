//! Speed figures, to see that a control period is far from the 100 ms it
//! has: one controller step, one executor step, the ellipse round a cluster
//! of five obstacles (`avoidance.cluster = "ellipse"` builds one whenever a
//! cluster changes), and a whole 60 s mission in-process. `cargo bench
//! --bench controller`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;
use tandem::core::control::{
    ControlParams, Controller, PathRef, ShapeGoal, StepInput, UavState, UgvState,
};
use tandem::core::frames::Enu;
use tandem::mission::Mission;
use tandem::run::lockstep::{self, SimOptions};

fn mission(name: &str) -> Mission {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("missions")
        .join(name);
    Mission::load(&path).expect("mission loads")
}

fn controller_step(c: &mut Criterion) {
    let mut controller = Controller::new(ControlParams::thesis(0.65));
    let input = StepInput {
        ugv: UgvState {
            position: Enu::new(0.1, 0.2, 0.0),
            yaw_rad: 0.6,
            speed_mps: 0.5,
            turn_rate_radps: 0.7,
        },
        uav: Some(UavState {
            position: Enu::new(0.2, 0.25, 1.15),
            velocity: Enu::new(0.4, 0.3, 0.0),
            yaw_rad: 0.55,
            yaw_rate_radps: 0.6,
        }),
        path: PathRef {
            closest: nalgebra::Vector2::new(0.22, 0.3),
            distance_m: 0.01,
            heading_rad: 0.62,
        },
        shape: ShapeGoal::Formation {
            rho_m: 1.2,
            alpha_rad: 0.0,
            beta_rad: std::f64::consts::FRAC_PI_2,
            alpha_rate_radps: 0.0,
        },
        ugv_moving: true,
        speed_limit_mps: f64::INFINITY,
    };
    c.bench_function(
        "controller step (formation law + mapping + compensator)",
        |b| b.iter(|| black_box(controller.step(0.1, black_box(&input)))),
    );
    let mut shape = controller.params().clone();
    shape.priority = tandem::core::control::Priority::Shape;
    let mut shape_controller = Controller::new(shape);
    c.bench_function("controller step, shape priority (2.43)", |b| {
        b.iter(|| black_box(shape_controller.step(0.1, black_box(&input))))
    });
}

fn whole_mission(c: &mut Criterion) {
    // Thesis 4.2.1: take-off, 60 s of navigation on the figure eight, landing.
    let m = mission("thesis_4_2_1.toml");
    let mut group = c.benchmark_group("mission");
    group.sample_size(20);
    group.bench_function("thesis 4.2.1 (60 s navigate) in-process lockstep", |b| {
        b.iter(|| {
            let run =
                lockstep::run_lockstep(&m, &SimOptions::default(), &mut |_| {}).expect("runs");
            black_box(run.summary.steps)
        })
    });
    group.finish();
}

/// The smallest ellipse round a chain of five overlapping avoidance circles.
fn cluster_ellipse(c: &mut Criterion) {
    use tandem::core::ellipse::enclosing_ellipse;
    use tandem::core::path::Point;
    let cluster: Vec<(Point, f64)> = (0..5)
        .map(|i| {
            let i = i as f64;
            (Point::new(1.1 * i, 0.4 * (i * 1.3).sin()), 0.8 + 0.05 * i)
        })
        .collect();
    c.bench_function("enclosing ellipse, 5 circles", |b| {
        b.iter(|| enclosing_ellipse(black_box(&cluster)).expect("an ellipse"))
    });
}

criterion_group!(benches, controller_step, cluster_ellipse, whole_mission);
criterion_main!(benches);
