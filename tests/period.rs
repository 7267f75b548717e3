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

fn with_period(period_s: f64) -> Mission {
    let mut m = common::mission("thesis_4_1_1_vmax065.toml");
    m.controller.period_s = period_s;
    m
}

#[test]
fn the_setpoint_rate_follows_period_s_in_lockstep() {
    for (period_s, hz) in [(0.05, 20.0), (0.2, 5.0)] {
        let m = with_period(period_s);
        let dir =
            std::env::temp_dir().join(format!("tandem-period-{}-{period_s}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = tandem::run::folder::sim_to_folder(&m, &SimOptions::default(), &dir, &mut |_| {})
            .expect("flies");
        assert!(run.summary.completed, "{period_s}: {}", run.summary.human());
        let rate = ugv_setpoint_rate(&dir, &m, run.summary.duration_s);
        // The mission's steps, plus the safe end's few.
        assert!(
            (rate / hz - 1.0).abs() < 0.1,
            "period {period_s} s: {rate:.2} setpoints/s"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_setpoint_rate_follows_period_s_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    for (period_s, hz) in [(0.05, 20.0), (0.2, 5.0)] {
        let m = with_period(period_s);
        let dir = std::env::temp_dir().join(format!(
            "tandem-period-udp-{}-{period_s}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let opts = tandem::run::udp::SitlRunOptions {
            speedup: common::UDP_TEST_SPEEDUP,
            sim: SimOptions {
                tlog: Some(dir.join(tandem::run::folder::TLOG_FILE)),
                ..SimOptions::default()
            },
            ..tandem::run::udp::SitlRunOptions::default()
        };
        let (run, _) = tandem::run::udp::fly_on_sitl(
            &m,
            &opts,
            tandem::run::udp::Shutdown::never(),
            &mut |_| {},
        )
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
        assert!(run.summary.completed, "{period_s}: {}", run.summary.human());
        common::assert_judged_by_world(&run.summary);
        let rate = ugv_setpoint_rate(&dir, &m, run.summary.duration_s);
        assert!(
            (rate / hz - 1.0).abs() < 0.1,
            "period {period_s} s: {rate:.2} setpoints/s"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
