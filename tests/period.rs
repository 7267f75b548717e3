//! `controller.period_s` is the control period in every mode: the setpoints
//! on the wire come at its rate (lockstep through the supervisor, and over
//! real UDP against tandem-sitl).

mod common;

use mavlink::dialects::ardupilotmega::MavMessage;
use tandem::mission::Mission;
use tandem::run::lockstep::SimOptions;

/// UGV setpoints per second of mission time in a run folder's tlog.
fn ugv_setpoint_rate(dir: &std::path::Path, m: &Mission, duration_s: f64) -> f64 {
    let log =
        tandem::link::tlog::read_tlog(&dir.join(tandem::run::folder::TLOG_FILE)).expect("tlog");
    let n = log
        .entries
        .iter()
        .filter(|e| {
            matches!(&e.message, MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) if d.target_system == m.ugv.system_id)
        })
        .count();
    n as f64 / duration_s
}

/// A fresh folder for one run at `period_s`.
fn fresh_dir(mode: &str, period_s: f64) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "tandem-period-{mode}-{}-{period_s}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Asserts the run completed with `hz` UGV setpoints per second on the
/// wire (the mission's steps, plus the safe end's few), then removes its
/// folder.
fn assert_setpoint_rate(
    run: &tandem::run::lockstep::SimRun,
    dir: &std::path::Path,
    m: &Mission,
    hz: f64,
) {
    let period_s = m.controller.period_s;
    assert!(run.summary.completed, "{period_s}: {}", run.summary.human());
    let rate = ugv_setpoint_rate(dir, m, run.summary.duration_s);
    assert!(
        (rate / hz - 1.0).abs() < 0.1,
        "period {period_s} s: {rate:.2} setpoints/s"
    );
    std::fs::remove_dir_all(dir).ok();
}

fn with_period(period_s: f64) -> Mission {
    let mut m = common::mission("thesis_4_1_1_vmax065.toml");
    m.controller.period_s = period_s;
    m
}

#[test]
fn the_setpoint_rate_follows_period_s_in_lockstep() {
    for (period_s, hz) in [(0.05, 20.0), (0.2, 5.0)] {
        let m = with_period(period_s);
        let dir = fresh_dir("lockstep", period_s);
        let run = tandem::run::folder::sim_to_folder(&m, &SimOptions::default(), &dir, &mut |_| {})
            .expect("flies");
        assert_setpoint_rate(&run, &dir, &m, hz);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_setpoint_rate_follows_period_s_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    for (period_s, hz) in [(0.05, 20.0), (0.2, 5.0)] {
        let m = with_period(period_s);
        let dir = fresh_dir("udp", period_s);
        std::fs::create_dir_all(&dir).expect("dir");
        let sim = SimOptions {
            tlog: Some(dir.join(tandem::run::folder::TLOG_FILE)),
            ..SimOptions::default()
        };
        let (run, _) =
            common::fly_over_udp(&m, sim, tandem::run::udp::Shutdown::never(), &mut |_| {}).await;
        assert_setpoint_rate(&run, &dir, &m, hz);
    }
}
