//! The supervisor's failsafes, deterministic in simulated time: the same
//! control path as a flight over MAVLink (supervisor ⇄ codec ⇄ tandem-sitl's
//! ArduPilot stand-ins), with link cuts, a refused arm, another ground
//! station taking a vehicle, an operator's signal, and a lossy, late, noisy
//! link. Each runs in well under a second; `udp_failsafes.rs` checks a few of
//! them again over real sockets.

mod common;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use tandem::executor::outcome::{FailReason, Outcome, Signal, StopReason, Vehicle};
use tandem::mission::Mission;
use tandem::run::lockstep::{self, Scripted, SimOptions, SimRun};
use tandem::supervisor::events::{EventKind, SafeAction};
use tandem_sitl::config::{LinkConfig, LinkCut};

fn fly(m: &Mission, o: &SimOptions) -> SimRun {
    lockstep::run_lockstep(m, o, &mut |_| {}).unwrap_or_else(|e| panic!("{e:#}"))
}

fn cut(spec: &str) -> SimOptions {
    SimOptions {
        link: LinkConfig {
            cuts: vec![spec.parse::<LinkCut>().expect("cut spec")],
            ..LinkConfig::default()
        },
        ..SimOptions::default()
    }
}

fn has(run: &SimRun, pred: impl Fn(&EventKind) -> bool) -> bool {
    run.summary.events.iter().any(|e| pred(&e.kind))
}

fn safe_state(run: &SimRun, vehicle: Vehicle, action: SafeAction) -> bool {
    has(
        run,
        |k| matches!(k, EventKind::SafeState { vehicle: v, action: a, done: true, .. } if *v == vehicle && *a == action),
    )
}

/// Asserts `vehicle` was put in `action` and it took.
#[track_caller]
fn assert_safe_state(run: &SimRun, vehicle: Vehicle, action: SafeAction) {
    assert!(
        safe_state(run, vehicle, action),
        "{vehicle} not in {action}: {}",
        run.summary.human()
    );
}

/// GIVEN 4.1.2 WHEN `vehicle`'s link is cut for 2 s (world time 20–22 s)
/// while the UAV flies in formation THEN its telemetry goes stale (the UGV
/// stops and the UAV holds), comes back, the mission resumes, and it
/// completes landing every time on the platform. Returns the run.
fn a_two_second_cut_holds_then_resumes(vehicle: Vehicle) -> SimRun {
    let m = common::mission("thesis_4_1_2.toml");
    let run = fly(&m, &cut(&format!("{vehicle}:20:2")));
    let s = &run.summary;
    assert!(
        has(
            &run,
            |k| matches!(k, EventKind::TelemetryStale { vehicles } if vehicles.contains(&vehicle))
        ),
        "{}",
        s.human()
    );
    assert!(
        has(&run, |k| matches!(k, EventKind::TelemetryBack { .. })),
        "{}",
        s.human()
    );
    assert!(s.completed, "{}", s.human());
    common::assert_lands_every_time(&m, s, 0.08);
    run
}

#[test]
fn two_second_uav_cut_holds_then_resumes() {
    let run = a_two_second_cut_holds_then_resumes(Vehicle::Uav);
    // The UAV alone went stale: the UGV's telemetry kept coming.
    assert!(
        has(
            &run,
            |k| matches!(k, EventKind::TelemetryStale { vehicles } if vehicles == &[Vehicle::Uav])
        ),
        "{}",
        run.summary.human()
    );
}

#[test]
fn two_second_ugv_cut_holds_then_resumes() {
    a_two_second_cut_holds_then_resumes(Vehicle::Ugv);
}

/// A cut longer than failsafe.hold_then_land_s: the mission ends failed
/// ("lost"), the UAV is put in LAND once the link is back and the UGV in HOLD.
#[test]
fn long_uav_cut_lands_the_uav() {
    let m = common::mission("thesis_4_1_2.toml");
    let run = fly(&m, &cut("uav:20:8"));
    let s = &run.summary;
    assert!(
        matches!(&s.outcome, Outcome::Failed(FailReason::TelemetryLost { vehicles, .. }) if vehicles == &[Vehicle::Uav]),
        "{}",
        s.human()
    );
    assert_safe_state(&run, Vehicle::Uav, SafeAction::Land);
    assert_safe_state(&run, Vehicle::Ugv, SafeAction::Hold);
}

/// A stale link is met with one safe-state setpoint per control period per
/// vehicle, not a flood (every frame sent is counted in the summary).
#[test]
fn a_stale_link_does_not_flood_the_vehicles() {
    let m = common::mission("thesis_4_1_2.toml");
    let clean = fly(&m, &SimOptions::default()).summary;
    let cut = fly(&m, &cut("uav:20:2")).summary;
    let (a, b) = (
        clean.link.expect("counts").sent as f64,
        cut.link.expect("counts").sent as f64,
    );
    // Per second: 2 setpoints at 10 Hz + 2 heartbeats; a 2 s hold adds at
    // most that again, and the mission takes a little longer.
    let per_s = |sent: f64, s: &tandem::report::summary::RunSummary| sent / s.duration_s.max(1.0);
    assert!(
        per_s(b, &cut) < per_s(a, &clean) * 1.2,
        "{b} frames sent in {:.1} s with the cut against {a} in {:.1} s",
        cut.duration_s,
        clean.duration_s
    );
}

/// GIVEN a copter whose pre-arm check fails for good WHEN the mission arms
/// it THEN the start-up says so with the vehicle's words once its time is up,
/// and nothing was armed.
#[test]
fn a_prearm_failure_that_does_not_clear_fails_the_start_with_its_words() {
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let o = SimOptions {
        uav_prearm_failure: Some("Battery below minimum".into()),
        ..SimOptions::default()
    };
    let e = lockstep::run_lockstep(&m, &o, &mut |_| {}).expect_err("the start fails");
    let text = e.to_string();
    assert!(text.contains("pre-arm checks failing"), "{text}");
    assert!(
        text.contains("Battery below minimum"),
        "the vehicle's words: {text}"
    );
}

fn loiter_from_another_gcs(vehicle: Vehicle, at_s: f64) -> Scripted {
    let m = common::mission("thesis_4_1_2.toml");
    let (target, mode) = match vehicle {
        Vehicle::Uav => (m.uav.system_id, 5.0), // LOITER
        Vehicle::Ugv => (m.ugv.system_id, 0.0), // MANUAL
    };
    Scripted::Foreign {
        at_s,
        vehicle,
        header: MavHeader {
            system_id: 250,
            component_id: 190,
            sequence: 0,
        },
        msg: apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            target_system: target,
            target_component: 1,
            command: apm::MavCmd::MAV_CMD_DO_SET_MODE,
            param1: 1.0, // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            param2: mode,
            ..Default::default()
        }),
    }
}

/// GIVEN a mission in flight WHEN another ground station switches the UAV to
/// LOITER THEN the supervisor stops commanding it, ends the mission saying
/// so, and stops the UGV.
#[test]
fn mode_change_by_someone_else_ends_the_mission() {
    let m = common::mission("thesis_4_1_2.toml");
    let o = SimOptions {
        script: vec![loiter_from_another_gcs(Vehicle::Uav, 15.0)],
        ..SimOptions::default()
    };
    let run = fly(&m, &o);
    let s = &run.summary;
    assert!(
        matches!(&s.outcome, Outcome::Failed(FailReason::LeftGuided { vehicle: Vehicle::Uav, mode, .. }) if mode.contains("LOITER")),
        "{}",
        s.human()
    );
    assert_safe_state(&run, Vehicle::Ugv, SafeAction::Hold);
    // The UAV is someone else's now: no LAND from us.
    assert!(
        !safe_state(&run, Vehicle::Uav, SafeAction::Land),
        "{}",
        s.human()
    );
}

/// Each of Ctrl-C, SIGTERM and SIGHUP mid-mission: the UGV goes to HOLD and
/// the UAV lands (failsafe.on_interrupt = "land"); a second signal during
/// the safe end is noted and does not skip it.
#[test]
fn every_signal_stops_the_ugv_and_lands_the_uav() {
    let m = common::mission("thesis_4_1_2.toml");
    for signal in [Signal::Interrupt, Signal::Terminate, Signal::Hangup] {
        let o = SimOptions {
            script: vec![
                Scripted::Signal { at_s: 15.0, signal },
                Scripted::Signal {
                    at_s: 15.05,
                    signal: Signal::Interrupt,
                },
            ],
            ..SimOptions::default()
        };
        let run = fly(&m, &o);
        let s = &run.summary;
        assert!(
            matches!(&s.outcome, Outcome::Stopped(StopReason::Interrupted { signal: got }) if *got == signal),
            "{signal}: {}",
            s.human()
        );
        assert_safe_state(&run, Vehicle::Ugv, SafeAction::Hold);
        assert_safe_state(&run, Vehicle::Uav, SafeAction::Land);
        assert!(
            has(&run, |k| matches!(k, EventKind::SignalDuringSafeEnd { .. })),
            "{}",
            s.human()
        );
    }
}

/// With failsafe.on_interrupt = "hold" the UAV holds in LOITER instead.
#[test]
fn interrupt_can_hold_the_uav_instead() {
    let mut m = common::mission("thesis_4_1_2.toml");
    m.failsafe.on_interrupt = tandem::mission::InterruptAction::Hold;
    let o = SimOptions {
        script: vec![Scripted::Signal {
            at_s: 15.0,
            signal: Signal::Interrupt,
        }],
        ..SimOptions::default()
    };
    let run = fly(&m, &o);
    assert_safe_state(&run, Vehicle::Uav, SafeAction::Loiter);
}

/// What the impaired link's runs measured: the worst over link seeds 1–10
/// (lockstep, deterministic per seed). The test flies seed 7, but which
/// frames the link loses shifts with every frame sent, so one seed's figure
/// is one draw of this spread: the UAV's home following (one DO_SET_HOME a
/// second at most) moved seed 7's 4.1.1 UAV rms from 0.0587 to 0.0656 m
/// with the same spread as before (seeds 1–10: 0.0589–0.0687 m with it,
/// 0.0587–0.0723 m without). File, path error rms and UAV formation error
/// rms, m.
const IMPAIRED_LINK_MEASURED: [(&str, f64, f64); 2] = [
    ("thesis_4_1_1_vmax065.toml", PATH_4_1_1, UAV_4_1_1),
    ("thesis_4_1_2.toml", PATH_4_1_2, UAV_4_1_2),
];
const PATH_4_1_1: f64 = 0.0236;
const UAV_4_1_1: f64 = 0.0687;
const PATH_4_1_2: f64 = 0.0186;
const UAV_4_1_2: f64 = 0.0496;
/// Each bound is the measured figure plus this share of it: room for the
/// rounding above and for changes that move a figure a little, none for one
/// that makes the formation worse.
const MEASURED_MARGIN: f64 = 0.10;

/// GIVEN 50 ms latency, 5 % packet loss each way and 1 cm position noise
/// WHEN 4.1.1 (Vmax 0.65) and 4.1.2 fly THEN they complete with the path
/// and UAV formation error rms they measured (`IMPAIRED_LINK_MEASURED`,
/// plus `MEASURED_MARGIN`), every landing on the platform within 15 cm
/// (radius 25 cm), 4.1.2's first landing on the still-moving UGV
/// (≥ 0.1 m/s).
#[test]
fn thesis_missions_over_an_impaired_link() {
    for (file, path_rms_m, uav_rms_m) in IMPAIRED_LINK_MEASURED {
        let mut m = common::mission(file);
        m.world.noise.position_sigma_m = 0.01;
        let o = SimOptions {
            link: LinkConfig {
                uplink_latency_ms: 50.0,
                downlink_latency_ms: 50.0,
                loss: 0.05,
                seed: 7,
                cuts: vec![],
            },
            ..SimOptions::default()
        };
        let run = fly(&m, &o);
        let s = &run.summary;
        eprintln!("{file} over an impaired link:\n{}", s.human());
        assert!(s.completed, "{file}: {}", s.human());
        common::assert_rms_at_most(
            s,
            (
                path_rms_m * (1.0 + MEASURED_MARGIN),
                uav_rms_m * (1.0 + MEASURED_MARGIN),
            ),
        );
        common::assert_lands_every_time(&m, s, 0.15);
        if file == "thesis_4_1_2.toml" {
            assert!(s.landings[0].ugv_speed_mps >= 0.1, "{}", s.human());
        }
    }
}

/// GIVEN a mission that starts with the UAV on the platform WHEN the UAV is
/// on the ground 3 m away THEN the start is refused, saying where it is, and
/// nothing is armed.
#[test]
fn preflight_refuses_a_uav_off_the_platform() {
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let o = SimOptions {
        adjust: Some(|c| {
            c.sim.world.copter_start = tandem_sitl::physics::world::CopterStart::OnGround {
                pos_m: nalgebra::Vector2::new(3.0, 0.0),
                yaw_rad: 0.0,
                armed: false,
            }
        }),
        ..SimOptions::default()
    };
    match lockstep::run_lockstep(&m, &o, &mut |_| {}) {
        Err(lockstep::SimError::Start(tandem::supervisor::StartError::PreFlight(msg))) => {
            assert!(msg.contains("from the UGV's platform centre"), "{msg}")
        }
        Err(e) => panic!("expected a pre-flight refusal, got {e}"),
        Ok(run) => panic!("it flew: {}", run.summary.human()),
    }
}

/// A vehicle with a long EKF start-up (as a cold ArduCopter, 41 s) is waited
/// for, and the mission then flies.
#[test]
fn a_slow_ekf_start_is_waited_for() {
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let o = SimOptions {
        adjust: Some(|c| c.sim.ekf_delay_s = 41.0),
        ..SimOptions::default()
    };
    let run = fly(&m, &o);
    assert!(run.summary.completed, "{}", run.summary.human());
}

/// A cold firmware refuses to arm for a while with "Arm: Gyros inconsistent"
/// (its pre-arm bit clear): the start-up waits, showing the words, and the
/// mission then flies without a manual retry.
#[test]
fn transient_prearm_failures_are_waited_out() {
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let o = SimOptions {
        adjust: Some(|c| {
            c.sim.ekf_delay_s = 41.0;
            c.sim.prearm_settle_s = 40.0;
        }),
        ..SimOptions::default()
    };
    let run = fly(&m, &o);
    let s = &run.summary;
    assert!(s.completed, "{}", s.human());
    assert!(
        has(
            &run,
            |k| matches!(k, EventKind::VehicleSaid { text, .. } if text.contains("Gyros inconsistent"))
        ),
        "the firmware's words are kept: {}",
        s.human()
    );
}

/// GIVEN a UAV whose reported position is biased 0.2 m east (a GPS bias the
/// controller cannot see: `relative.estimate = "none"`) WHEN it lands on the
/// stopped UGV THEN the summary's landing is where the copter really
/// touched, 0.2 m off the centre and still on the platform, with the
/// controller's own view (near 0) beside it. With 0.35 m the controller
/// still sees a landing on the platform; the world saw it miss, and the
/// summary says missed. With the pre-flight estimate (the default) the
/// same 0.35 m is measured on the platform and the landing is on it.
#[test]
fn the_world_judges_a_landing_the_controller_saw_otherwise() {
    let mut m = common::mission("thesis_4_1_1_vmax065.toml");
    let estimating = m.clone();
    m.relative.estimate = tandem::mission::OffsetEstimation::None;
    let run = fly(
        &m,
        &SimOptions {
            adjust: Some(|c| c.sim.uav.position_bias_m = [0.2, 0.0, 0.0]),
            ..SimOptions::default()
        },
    );
    let s = &run.summary;
    common::assert_judged_by_world(s);
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    let l = &s.landings[0];
    assert!(
        (l.offset_m - 0.2).abs() < 0.03 && l.on_platform,
        "{}",
        s.human()
    );
    let seen = l.estimated.expect("the controller's view");
    assert!(seen.offset_m < 0.05 && seen.on_platform, "{seen:?}");

    // The UAV's reports 0.35 m east of where it is.
    let biased_0_35 = SimOptions {
        adjust: Some(|c| c.sim.uav.position_bias_m = [0.35, 0.0, 0.0]),
        ..SimOptions::default()
    };
    let missed = fly(&m, &biased_0_35);
    let s = &missed.summary;
    assert_eq!(s.landings.len(), 1, "one touchdown: {}", s.human());
    let l = &s.landings[0];
    assert!(!l.on_platform, "the world saw it miss: {}", s.human());
    assert!(
        l.estimated.is_some_and(|e| e.on_platform),
        "the controller did not: {}",
        s.human()
    );

    let measured = fly(&estimating, &biased_0_35);
    let s = &measured.summary;
    assert_eq!(s.landings.len(), 1, "{}", s.human());
    let l = &s.landings[0];
    assert!(l.on_platform && l.offset_m < 0.05, "{}", s.human());
    assert!(
        s.events.iter().any(|e| matches!(e.kind,
            EventKind::OffsetEstimated { east_m, .. } if (east_m - 0.35).abs() < 0.02)),
        "{}",
        s.human()
    );
}

/// A vehicle whose GPS_GLOBAL_ORIGIN is out of range (a
/// latitude of 214.7°) fails the start saying its origin was refused and
/// why, not "no EKF origin yet".
#[test]
fn an_impossible_ekf_origin_is_named_as_refused() {
    let m = common::mission("thesis_4_1_2.toml");
    let o = SimOptions {
        adjust: Some(|c| {
            c.sim.uav.ekf_origin = Some(tandem_sitl::config::Geodetic {
                lat_deg: 214.7,
                lon_deg: 149.16,
                alt_m: 584.0,
            })
        }),
        ..SimOptions::default()
    };
    let err = lockstep::run_lockstep(&m, &o, &mut |_| {}).expect_err("must not start");
    let text = format!("{err:#}");
    eprintln!("{text}");
    assert!(text.contains("uav: its EKF origin was refused"), "{text}");
    assert!(text.contains("latitude") || text.contains("lat"), "{text}");
    assert!(!text.contains("uav: no EKF origin yet"), "{text}");
}

/// The largest UAV velocity command of a run (m/s).
fn max_uav_command_mps(rows: &[tandem::run::lockstep::Row]) -> f64 {
    rows.iter()
        .map(|r| {
            (r.cmd_uav_vx_mps.powi(2) + r.cmd_uav_vy_mps.powi(2) + r.cmd_uav_vz_mps.powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Telemetry no vehicle could produce — a 1000 m position
/// jump, an EKF origin moved 100 m, ±20 m jitter — is treated as lost: the
/// UGV holds, the UAV hovers, then lands, with an event that says what
/// jumped; the UAV is never commanded beyond its limits.
#[test]
fn implausible_telemetry_is_treated_as_lost() {
    let m = common::mission("ardupilot_figure_eight.toml");
    let scripted = |script: Vec<Scripted>| SimOptions {
        script,
        ..SimOptions::default()
    };
    let jump = |at_s: f64, east_m: f64| Scripted::PositionJump {
        at_s,
        vehicle: Vehicle::Uav,
        by_enu_m: [east_m, 0.0, 0.0],
    };
    let cases: Vec<(&str, SimOptions, &str)> = vec![
        (
            "a 1000 m jump of the UAV",
            scripted(vec![jump(20.0, 1000.0)]),
            "jumped",
        ),
        (
            "the UGV's origin moved 100 m",
            scripted(vec![Scripted::OriginMove {
                at_s: 20.0,
                vehicle: Vehicle::Ugv,
                by_enu_m: [0.0, 100.0, 0.0],
            }]),
            "origin moved",
        ),
        (
            "±20 m jitter on the UAV in flight",
            scripted(
                (0..6)
                    .map(|k| {
                        jump(
                            20.0 + 0.1 * f64::from(k),
                            if k % 2 == 0 { 20.0 } else { -20.0 },
                        )
                    })
                    .collect(),
            ),
            "jumped",
        ),
        (
            "±20 m jitter on the UAV from the start",
            SimOptions {
                adjust: Some(|c| c.sim.noise.position_sigma_m = 20.0),
                ..SimOptions::default()
            },
            "jumped",
        ),
    ];
    for (what, o, says) in cases {
        let mut rows = Vec::new();
        let run = lockstep::run_lockstep(&m, &o, &mut |r| rows.push(r.clone()));
        let run = match run {
            Ok(run) => run,
            // Jitter from the first report on stops the start, saying so.
            Err(e) => {
                let text = format!("{e:#}");
                eprintln!("{what}: the start fails: {text}");
                assert!(what.contains("from the start"), "{what}: {text}");
                assert!(
                    text.contains("not plausible") && text.contains(says),
                    "{what}: {text}"
                );
                continue;
            }
        };
        let s = &run.summary;
        assert!(
            matches!(&s.outcome, Outcome::Failed(FailReason::TelemetryImplausible { what: w, .. }) if w.contains(says)),
            "{what}: {}",
            s.human()
        );
        assert!(
            has(
                &run,
                |k| matches!(k, EventKind::TelemetryImplausible { what: w, .. } if w.contains(says))
            ),
            "{what}: {}",
            s.human()
        );
        assert!(
            safe_state(&run, Vehicle::Uav, SafeAction::Land),
            "{what}: {}",
            s.human()
        );
        assert!(
            safe_state(&run, Vehicle::Ugv, SafeAction::Hold),
            "{what}: {}",
            s.human()
        );
        assert!(!rows.is_empty(), "{what}: no step flown");
        let limit = m.uav.max_speed_mps.hypot(m.uav.max_climb_mps) + 1e-9;
        eprintln!(
            "{what}: {:?}; UAV commanded at most {:.2} m/s (limit {limit:.2})",
            s.outcome,
            max_uav_command_mps(&rows)
        );
        assert!(
            max_uav_command_mps(&rows) <= limit,
            "{what}: UAV commanded at {:.2} m/s",
            max_uav_command_mps(&rows)
        );
    }
}
