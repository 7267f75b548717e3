//! The thesis experiments of chapter 4, flown in-process against the
//! `tandem-sitl` physics, with their run summaries asserted against the
//! thesis figures.

mod common;

use common::*;
use tandem::mission::Priority;
use tandem::report::summary::RunSummary;

/// The field cases that show what the offset estimate is for: without it
/// (or with the pre-flight one alone) landings miss the platform.
/// The operator's RTL ends its mission on purpose (tests/ground_station.rs).
const SHOW_A_FAILURE: [&str; 3] = [
    "field_4_1_2_blind.toml",
    "field_4_1_2_preflight.toml",
    "operator_vehicle_modes.toml",
];

/// GIVEN every mission in missions/, WHEN flown in lockstep, THEN each
/// completes, collides with nothing, and lands every time on the platform:
/// as many touchdowns as it has land phases.
#[test]
fn every_mission_completes_and_lands_on_the_platform() {
    let files = all_mission_files();
    assert!(
        files.len() >= 7,
        "expected the thesis missions, found {files:?}"
    );
    for file in files {
        // Missions that show a failure (or an operator's end) on purpose
        // are asserted where they belong (tests/field_landing.rs,
        // tests/ground_station.rs).
        let name = file.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if SHOW_A_FAILURE.contains(&name) {
            continue;
        }
        let m = tandem::mission::Mission::load(&file).unwrap_or_else(|e| panic!("{e}"));
        let s = fly(&m).summary;
        assert!(
            s.completed,
            "{}: {:?}\n{}",
            file.display(),
            s.outcome,
            s.human()
        );
        assert_judged_by_world(&s);
        assert_eq!(s.collisions, 0, "{}", file.display());
        assert_eq!(
            s.landings.len(),
            planned_landings(&m),
            "{}: {}",
            file.display(),
            s.human()
        );
        for l in &s.landings {
            assert!(
                l.on_platform,
                "{}: missed the platform: {l:?}",
                file.display()
            );
        }
        assert_at_most(&s, "path error max", s.path_error_max_m, 0.3);
    }
}

/// Thesis 4.1.1, Fig. 20: Vmax 0.65 m/s with speed reduction, no noise.
#[test]
fn figure_eight_at_vmax_065_meets_the_issue_thresholds() {
    let m = mission("thesis_4_1_1_vmax065.toml");
    assert_eq!(m.world.noise.position_sigma_m, 0.0);
    let s = fly(&m).summary;
    assert!(s.completed, "{}", s.human());
    assert_rms_at_most(&s, THESIS_RMS_M);
    assert_lands_every_time(&m, &s, 0.05);
    // The formation really travelled: a 30 s navigate at up to 0.65 m/s.
    assert!(s.ugv_mean_speed_mps.at_least(0.4), "{}", s.human());
}

/// Thesis 4.1.1 at Vmax 0.45 with speed reduction: the same thresholds.
#[test]
fn figure_eight_at_vmax_045() {
    let m = mission("thesis_4_1_1_vmax045.toml");
    let s = fly(&m).summary;
    assert!(s.completed, "{}", s.human());
    assert_rms_at_most(&s, THESIS_RMS_M);
    assert_lands_every_time(&m, &s, 0.05);
}

/// Thesis 4.1.1 without speed reduction (Vd 0.45 and 0.5): the speed
/// reduction of 2.37 lowers the speed in the sharp lobes.
#[test]
fn constant_speed_runs_are_faster_in_the_curves_than_speed_reduction() {
    let (fixed_m, reduced_m) = (
        mission("thesis_4_1_1_vd045.toml"),
        mission("thesis_4_1_1_vmax045.toml"),
    );
    let fixed = fly_rows(&fixed_m);
    let reduced = fly_rows(&reduced_m);
    for (m, (s, _)) in [(&fixed_m, &fixed), (&reduced_m, &reduced)] {
        assert!(s.completed, "{}", s.human());
        assert_at_most(s, "path error rms", s.path_error_rms_m, 0.03);
        assert_lands_every_time(m, s, 0.05);
    }
    // Vd stays at 0.45 without the reduction and drops below it with it.
    let min_vd = |rows: &[tandem::run::lockstep::Row]| {
        rows.iter()
            .filter(|r| r.phase == tandem::mission::PhaseTag::Navigate)
            .map(|r| r.vd_mps)
            .fold(f64::INFINITY, f64::min)
    };
    assert!((min_vd(&fixed.1) - 0.45).abs() < 1e-9);
    assert!(min_vd(&reduced.1) < 0.35, "speed reduction never acted");
    assert!(
        measured(&fixed.0, "UGV mean speed", fixed.0.ugv_mean_speed_mps)
            > measured(&reduced.0, "UGV mean speed", reduced.0.ugv_mean_speed_mps)
    );
    let s = fly(&mission("thesis_4_1_1_vd050.toml")).summary;
    assert!(s.completed, "{}", s.human());
}

/// Thesis 4.1.2: take off from the stopped UGV, land on the moving UGV,
/// ride, take off from the moving UGV, land on the stopped UGV.
#[test]
fn moving_landing_touches_down_at_speed_on_the_platform() {
    let m = mission("thesis_4_1_2.toml");
    let s = fly(&m).summary;
    assert!(s.completed, "{}", s.human());
    assert_eq!(s.takeoffs, 2, "{}", s.human());
    assert_eq!(s.landings.len(), 2, "{}", s.human());
    assert!(s.landings[0].ugv_speed_mps >= 0.3, "{}", s.human());
    assert!(s.landings[1].ugv_speed_mps < 0.05, "{}", s.human());
    assert_lands_every_time(&m, &s, 0.05);
    assert_rms_at_most(&s, THESIS_RMS_M);
}

/// Thesis 4.2: shape priority (2.43) holds the formation tighter than no
/// priority and pays with UGV speed, as the thesis reports (Fig. 26).
#[test]
fn shape_priority_trades_ugv_speed_for_formation_error() {
    for file in ["thesis_4_2_1.toml", "thesis_4_2_2.toml"] {
        let shape = mission(file);
        assert_eq!(shape.controller.priority, Priority::Shape);
        let mut none = shape.clone();
        none.controller.priority = Priority::None;
        let s = fly(&shape).summary;
        let n = fly(&none).summary;
        assert!(s.completed && n.completed, "{}\n{}", s.human(), n.human());
        let uav =
            |s: &RunSummary| measured(s, "UAV formation error rms", s.uav_formation_error_rms_m);
        let speed = |s: &RunSummary| measured(s, "UGV mean speed", s.ugv_mean_speed_mps);
        assert!(
            uav(&s) < uav(&n),
            "{file}: shape {:.4} vs none {:.4}",
            uav(&s),
            uav(&n)
        );
        assert!(
            speed(&s) < speed(&n),
            "{file}: shape {:.3} vs none {:.3}",
            speed(&s),
            speed(&n)
        );
        assert_lands_every_time(&shape, &s, 0.05);
    }
}

/// The same mission and seed fly the same way twice (lockstep is deterministic),
/// also with position noise.
#[test]
fn lockstep_is_deterministic_for_a_seed() {
    let mut m = mission("thesis_4_1_2.toml");
    m.world.noise.position_sigma_m = 0.01;
    let a = fly(&m).summary;
    let b = fly(&m).summary;
    assert_eq!(a, b);
    m.sim.seed += 1;
    let c = fly(&m).summary;
    assert!(a.path_error_rms_m.is_measured());
    assert_ne!(a.path_error_rms_m, c.path_error_rms_m);
}

/// GIVEN the UAV's EKF origin 11 m away from the UGV's WHEN 4.1.1 flies
/// THEN both vehicles are placed in one mission frame (the UAV's
/// GPS_GLOBAL_ORIGIN against the UGV's) and it completes as well as with a
/// shared origin: the world's landings are on the platform.
#[test]
fn different_ekf_origins_land_in_one_frame() {
    let m = mission("thesis_4_1_1_vmax065.toml");
    let o = tandem::run::lockstep::SimOptions {
        uav_origin_offset_m: Some([11.0, -3.0]),
        ..tandem::run::lockstep::SimOptions::default()
    };
    let s = tandem::run::lockstep::run_lockstep(&m, &o, &mut |_| {})
        .expect("mission simulates")
        .summary;
    assert!(s.completed, "{}", s.human());
    assert_at_most(
        &s,
        "UAV formation error rms",
        s.uav_formation_error_rms_m,
        THESIS_RMS_M.1,
    );
    assert_lands_every_time(&m, &s, 0.05);
}
