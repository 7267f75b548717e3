//! A few of the failsafes of `failsafes.rs` again over real UDP sockets
//! against the in-process tandem-sitl server at a speed-up: the runner's
//! clock, its channels and its signal handling on the wall clock.

mod common;

use tandem::executor::outcome::{Outcome, Signal, StopReason, Vehicle};
use tandem::run::lockstep::SimOptions;
use tandem::run::udp::Shutdown;
use tandem::supervisor::events::{EventKind, SafeAction};
use tandem_sitl::config::{LinkConfig, LinkCut};

fn with_link(link: LinkConfig) -> SimOptions {
    SimOptions {
        link,
        ..SimOptions::default()
    }
}

/// GIVEN 4.1.2 over UDP WHEN the UAV's link is cut for 2 s THEN the mission
/// holds, resumes and completes with its landings on the platform.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_second_uav_cut_over_udp() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_2.toml");
    let link = LinkConfig {
        cuts: vec!["uav:20:2".parse::<LinkCut>().expect("cut")],
        ..LinkConfig::default()
    };
    let (run, _) = common::fly_over_udp(&m, with_link(link), Shutdown::never(), &mut |_| {}).await;
    let s = &run.summary;
    assert!(
        s.events
            .iter()
            .any(|e| matches!(&e.kind, EventKind::TelemetryStale { vehicles } if vehicles.contains(&Vehicle::Uav))),
        "{}",
        s.human()
    );
    assert!(s.completed, "{}", s.human());
    common::assert_lands_every_time(&m, s, 0.08);
    // No flood while stale (a resend on every stale tick once sent 38,121
    // frames in a run): one
    // setpoint per control period per vehicle and a heartbeat each per
    // second, 22 frames/s; measured 20.2/s with the cut.
    let sent_per_s = s.link.as_ref().expect("link counts").sent as f64 / s.duration_s;
    let budget_per_s = 2.0 / m.controller.period_s + 2.0;
    assert!(
        sent_per_s < 1.2 * budget_per_s,
        "{sent_per_s:.1} frames/s sent, budget {budget_per_s:.1}/s"
    );
}

/// Mission time the SIGTERM is sent at, s: in flight, in formation.
const SIGTERM_AT_S: f64 = 15.0;

/// GIVEN 4.1.2 over UDP WHEN SIGTERM comes 15 s into the mission (sent as
/// the run's rows reach that mission time) THEN the UGV goes to HOLD and the
/// UAV lands.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_over_udp_makes_both_safe() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_2.toml");
    let (tx, shutdown) = Shutdown::channel();
    let mut sent = false;
    let mut on_row = |row: &tandem::run::lockstep::Row| {
        if !sent && row.t_s >= SIGTERM_AT_S {
            sent = true;
            let _ = tx.send(Signal::Terminate);
        }
    };
    let (run, _) = common::fly_over_udp(&m, SimOptions::default(), shutdown, &mut on_row).await;
    let s = &run.summary;
    assert!(
        matches!(
            &s.outcome,
            Outcome::Stopped(StopReason::Interrupted {
                signal: Signal::Terminate
            })
        ),
        "{}",
        s.human()
    );
    for (v, a) in [
        (Vehicle::Ugv, SafeAction::Hold),
        (Vehicle::Uav, SafeAction::Land),
    ] {
        assert!(
            s.events.iter().any(|e| matches!(&e.kind, EventKind::SafeState { vehicle, action, done: true, .. } if *vehicle == v && *action == a)),
            "{v} {a}: {}",
            s.human()
        );
    }
}
