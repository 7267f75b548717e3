//! tandem against the real firmware: ArduRover and ArduCopter SITL
//! (`../shared/ardupilot`, found through `$TANDEM_ARDUPILOT_DIR`), started
//! cold by the test at 10× real time, flown by `tandem run`'s runner exactly
//! as real vehicles are. Without the firmware the tests say they skipped.

mod common;

use common::ardupilot::{firmware_dir, one_at_a_time, Firmware};
use tandem::mission::Mission;
use tandem::runner::{self, RunOptions, Shutdown};
use tandem::summary::RunSummary;

/// SITL speed-up: 10 runs fine on 2 cores (about 15 % CPU per SITL).
const SPEEDUP: f64 = 10.0;

macro_rules! firmware_or_skip {
    () => {
        match firmware_dir() {
            Ok(dir) => dir,
            Err(why) => {
                eprintln!("SKIPPED: the real-firmware test needs ArduPilot SITL: {why}");
                return;
            }
        }
    };
}

/// GIVEN ArduRover and ArduCopter SITL just launched, with the same home
/// WHEN `missions/ardupilot_figure_eight.toml` is flown (take-off from the
/// UGV, 60 s on the figure eight at Vmax 0.65 with speed reduction, landing
/// on the stopped UGV) THEN the start-up waits out the firmware's own
/// start-up (no valid position for ~41 s, transient pre-arm failures) with
/// no manual retry, and the mission completes with path error rms ≤ 3 cm,
/// UAV formation error rms ≤ 10 cm and max ≤ 30 cm (after the take-off
/// transient), and touchdown within 10 cm of the platform centre.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn figure_eight_on_ardurover_and_arducopter_from_a_cold_start() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let m = common::mission("ardupilot_figure_eight.toml");
    let s = fly_cold(&dir, &m).await;
    eprintln!("on the firmware:\n{}", s.human());
    assert_figure_eight_figures(&s);
}

/// A fresh pair of SITLs, then the mission on them.
async fn fly_cold(dir: &std::path::Path, m: &Mission) -> RunSummary {
    let fw = Firmware::start(dir, SPEEDUP);
    let mut options = RunOptions::new(fw.ugv_endpoint(), fw.uav_endpoint());
    // A cold start and the mission, at the speed-up, with room to spare.
    options.max_wall_s = Some(240.0);
    let (run, _) = runner::fly(m, &options, Shutdown::never(), &mut |_| {})
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    run.summary
}

/// The thresholds of the firmware issue (8).
fn assert_figure_eight_figures(s: &RunSummary) {
    assert!(s.completed, "{}", s.human());
    assert!(s.path_error_rms_m <= 0.03, "{}", s.human());
    assert!(s.uav_formation_error_rms_m <= 0.10, "{}", s.human());
    assert!(s.uav_formation_error_max_m <= 0.30, "{}", s.human());
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    assert!(s.landings[0].offset_m <= 0.10, "{}", s.human());
    // A real run's figures are the controller's view, and say so.
    assert_eq!(s.source, tandem::summary::FigureSource::Telemetry);
}

/// GIVEN ArduCopter SITL just launched WHEN `tandem identify` flies its
/// default steps on it THEN every axis is fitted, the horizontal
/// acceleration and jerk limits come out near the firmware's own
/// WPNAV_ACCEL (2.5 m/s²) and PSC_JERK_XY (5 m/s³), AND the mission with the
/// printed lines in it flies the figure eight on a fresh pair within the
/// firmware issue's thresholds.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn identify_on_arducopter_then_fly_its_model() {
    let dir = firmware_or_skip!();
    let _one = one_at_a_time();
    let m = common::mission("ardupilot_figure_eight.toml");
    let fw = Firmware::start(&dir, SPEEDUP);
    let mut options = RunOptions::new(fw.ugv_endpoint(), fw.uav_endpoint());
    options.ugv = None;
    options.max_wall_s = Some(240.0);
    let plan = tandem::identify::Plan::default();
    let (run, records) = runner::identify(&m, &options, plan, Shutdown::never())
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    drop(fw);
    assert!(run.summary.completed, "{}", run.summary.human());
    let limits = tandem::identify::axis_limits(&m);
    let fit = tandem::identify::fit(&records, limits);
    eprintln!("{}", fit.mission_lines());
    assert_eq!(fit.axes.len(), 4, "{fit:?}");
    for axis in [tandem::identify::Axis::X, tandem::identify::Axis::Y] {
        let a = fit.axis(axis).expect("fitted");
        assert!((a.arducopter.accel_max - 2.5).abs() < 0.4, "{a:?}");
        assert!((a.arducopter.jerk_max - 5.0).abs() < 1.0, "{a:?}");
        assert!(a.nrmse_arducopter < 0.1, "{a:?}");
    }
    let merged = fit.merged_into(&m.source).expect("merges");
    let with_fit = Mission::from_toml_str(&merged).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        (with_fit.uav.max_accel_mps2
            - fit
                .axis(tandem::identify::Axis::X)
                .map_or(0.0, |a| a.arducopter.accel_max))
        .abs()
            < 0.2
    );
    let s = fly_cold(&dir, &with_fit).await;
    eprintln!("with the identified model:\n{}", s.human());
    assert_figure_eight_figures(&s);
}
