//! tandem against the real firmware: ArduRover and ArduCopter SITL
//! (`../shared/ardupilot`, found through `$TANDEM_ARDUPILOT_DIR`), started
//! cold by the test at 10× real time, flown by `tandem run`'s runner exactly
//! as real vehicles are. Without the firmware the tests say they skipped.

mod common;

use common::ardupilot::{firmware_dir, Firmware};
use tandem::runner::{self, RunOptions, Shutdown};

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
    let m = common::mission("ardupilot_figure_eight.toml");
    let fw = Firmware::start(&dir, SPEEDUP);
    let mut options = RunOptions::new(fw.ugv_endpoint(), fw.uav_endpoint());
    // A cold start and the mission, at the speed-up, with room to spare.
    options.max_wall_s = Some(240.0);
    let (run, _) = runner::fly(&m, &options, Shutdown::never(), &mut |_| {})
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    let s = &run.summary;
    eprintln!("on the firmware:\n{}", s.human());
    assert!(s.completed, "{}", s.human());
    assert!(s.path_error_rms_m <= 0.03, "{}", s.human());
    assert!(s.uav_formation_error_rms_m <= 0.10, "{}", s.human());
    assert!(s.uav_formation_error_max_m <= 0.30, "{}", s.human());
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    assert!(s.landings[0].offset_m <= 0.10, "{}", s.human());
    // A real run's figures are the controller's view, and say so.
    assert_eq!(s.source, tandem::summary::FigureSource::Telemetry);
}
