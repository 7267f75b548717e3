//! The runner: flies a mission against two MAVLink vehicles — real ArduPilot
//! ones or `tandem-sitl` — joining their telemetry, the phase [`Executor`]
//! and the link, with the failsafes.
//!
//! In: a mission, the two vehicles' endpoints, a shutdown future (Ctrl-C).
//! Out: the run summary (also when the mission ends early: its outcome and
//! `events` say why) and one [`Row`] per control step for progress and CSV.
//!
//! Sequence: wait for both heartbeats, ask for the telemetry streams
//! (ArduPilot sends almost nothing unasked), wait for both EKF origins
//! (GPS_GLOBAL_ORIGIN; the mission frame is the UGV's origin, the UAV is
//! placed in it from its own), set GUIDED on both, arm the UGV, then one
//! control step per new UGV position report, timed by the UGV's
//! `time_boot_ms` (never the wall clock, so a SITL running N× faster works).
//!
//! Failsafes:
//! - Stale telemetry (no position report for `failsafe.telemetry_timeout_s`
//!   of vehicle time) from either vehicle: the UGV gets zero-speed setpoints,
//!   the UAV (if flying) zero-velocity setpoints — only such safe-state
//!   commands go to a vehicle whose telemetry is stale, never a control
//!   setpoint. Fresh again within `failsafe.hold_then_land_s`: the mission
//!   resumes. Still stale then: the UAV is put in LAND, the UGV in HOLD, and
//!   the mission ends failed.
//! - A command refused or unanswered (arm, take-off, ...), a vehicle leaving
//!   GUIDED (someone else took control) or disarming unexpectedly: the
//!   mission ends failed with the vehicle's words; the UGV is stopped (HOLD)
//!   and a flying UAV we still control lands (LAND).
//! - Shutdown (Ctrl-C): UGV to HOLD; the UAV lands or holds (LOITER) as
//!   `failsafe.on_interrupt` says.
//!
//! Every setpoint passes the link's encoder, which refuses NaN and
//! out-of-limit values; a refusal is counted and nothing is sent.

use crate::control::{UavState, UgvState};
use crate::frames::{yaw_rate_ned_to_enu, Enu};
use crate::link::codec::{LandedState as MavLanded, ObstaclePosition};
use crate::link::vehicle::Telemetry;
use crate::link::vehicle::{FrameTap, TapDirection};
use crate::link::{
    CopterMode, Endpoint, LinkConfig, LinkError, MissionFrame, RoverMode, SetpointLimits,
    TelemetryMessage, VehicleLink, VehicleMode,
};
use crate::mission::{InterruptAction, Mission};
use crate::phases::{
    self, Executor, LandedState, Observation, Outcome, SeenObstacle, Stage, UavAction, UavReport,
};
use crate::sim::{ArcTrace, Row, SimRun};
use crate::summary::{LinkCounts, Recorder};
use crate::tlog::TlogWriter;
use nalgebra::Vector2;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tokio::task::JoinHandle;
use tokio::time::Instant;

/// Why a run could not start (once it has started, problems end it with a
/// summary instead).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error("{vehicle}: no GPS_GLOBAL_ORIGIN within {timeout_s:.0} s of vehicle time; the EKF has no origin yet (check GPS fix / EKF status on the ground station, or set one with SET_GPS_GLOBAL_ORIGIN)")]
    NoEkfOrigin { vehicle: String, timeout_s: f64 },
    #[error("cannot write the telemetry log {0}")]
    Tlog(String),
    #[error("pre-flight check: {0}")]
    PreFlight(String),
    #[error("the built-in SITL could not start: {0}")]
    Sitl(String),
    #[error("the UGV's EKF origin cannot anchor the mission frame: {0}")]
    Frame(String),
    #[error("{vehicle}: no LOCAL_POSITION_NED after requesting it; check SR*_POSITION / message intervals")]
    NoPosition { vehicle: String },
    #[error("{vehicle} is a {found}, expected {expected}: check the connection and system id (mission key {key})")]
    WrongVehicle {
        vehicle: String,
        found: String,
        expected: &'static str,
        key: &'static str,
    },
}

/// How to reach the vehicles and how time runs.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub ugv: Endpoint,
    pub uav: Endpoint,
    /// Our MAVLink system id (ArduPilot's GCS failsafe counts SYSID_MYGCS, 255).
    pub our_system_id: u8,
    /// Vehicle seconds per wall second: 1 for real vehicles, the SITL speed-up.
    pub clock_rate: f64,
    /// How long to wait for the vehicles to appear / get an EKF origin (vehicle s).
    pub connect_timeout_s: f64,
    pub ekf_timeout_s: f64,
    /// Write every frame sent and received here (`.tlog`: 8-byte big-endian
    /// µs timestamp, in vehicle time since the run started, before each frame).
    pub tlog: Option<std::path::PathBuf>,
}

impl RunOptions {
    pub fn new(ugv: Endpoint, uav: Endpoint) -> RunOptions {
        RunOptions {
            ugv,
            uav,
            our_system_id: 255,
            clock_rate: 1.0,
            connect_timeout_s: 30.0,
            ekf_timeout_s: 90.0,
            tlog: None,
        }
    }
}

/// The link limits of each vehicle for a mission: what the controller may send.
pub fn link_limits(m: &Mission) -> (SetpointLimits, SetpointLimits) {
    // A hair above the bounds: a setpoint exactly at them must pass the
    // encoder's check despite rounding.
    let b = phases::uav_setpoint_bounds(m).map(|v| v * LIMIT_MARGIN);
    let ugv = SetpointLimits {
        max_speed_mps: m.ugv.max_speed_mps * LIMIT_MARGIN,
        max_turn_rate_radps: m.ugv.max_turn_rate_radps * LIMIT_MARGIN,
        max_climb_mps: 0.0,
        max_descent_mps: 0.0,
        max_altitude_m: 0.0,
    };
    let uav = SetpointLimits {
        max_speed_mps: b[0].hypot(b[1]).max(m.uav.max_speed_mps),
        max_turn_rate_radps: b[3].max(m.uav.max_yaw_rate_radps),
        max_climb_mps: b[2].max(m.uav.max_climb_mps),
        max_descent_mps: b[2].max(m.uav.max_climb_mps).max(m.uav.land_descent_mps),
        max_altitude_m: (m.uav.takeoff_altitude_m * 2.0).max(10.0),
    };
    (ugv, uav)
}

/// Relative margin of the link limits over the controller's own bounds.
const LIMIT_MARGIN: f64 = 1.0 + 1e-6;
/// How long the safe end keeps trying to put a vehicle in its safe mode (vehicle s).
const SAFE_MODE_PERSIST_S: f64 = 15.0;

/// Streams requested from each vehicle (Hz).
const POSITION_HZ: f64 = 10.0;
const STATE_HZ: f64 = 5.0;
/// A UAV command is not re-sent within this (vehicle s) after it succeeded:
/// telemetry needs a moment to show its effect.
const COMMAND_COOLDOWN_S: f64 = 2.0;
/// Obstacle reports older than this (vehicle s) are not used: a body-frame
/// reading is placed with the UGV pose of the step that uses it, so an old
/// one would land where the UGV has moved since (0.75 m/s × 0.15 s ≈ 11 cm).
const OBSTACLE_FRESH_S: f64 = 0.15;

/// The run's `.tlog` behind the links' tap, with what it holds.
struct TapLog {
    writer: TlogWriter,
    sent: u64,
    received: u64,
    closed: bool,
}

/// A command running in the background, so setpoints keep streaming.
struct Pending {
    what: &'static str,
    task: JoinHandle<Result<(), LinkError>>,
}

struct Vehicles {
    ugv: Arc<VehicleLink>,
    uav: Arc<VehicleLink>,
}

/// Flies `mission`; `on_row` sees every control step.
pub async fn fly(
    mission: &Mission,
    options: &RunOptions,
    shutdown: impl Future<Output = ()>,
    on_row: &mut (dyn FnMut(&Row) + Send),
) -> Result<SimRun, RunError> {
    let rate = options.clock_rate.max(1e-3);
    let started = Instant::now();
    let tlog = match &options.tlog {
        Some(path) => Some(Arc::new(std::sync::Mutex::new(TapLog {
            writer: TlogWriter::create(path)
                .map_err(|e| RunError::Tlog(format!("{}: {e}", path.display())))?,
            sent: 0,
            received: 0,
            closed: false,
        }))),
        None => None,
    };
    let tap: Option<FrameTap> = tlog.clone().map(|writer| {
        let tap: FrameTap = Arc::new(
            move |dir: TapDirection,
                  header: &mavlink::MavHeader,
                  msg: &mavlink::dialects::ardupilotmega::MavMessage| {
                let t_us = (started.elapsed().as_secs_f64() * rate * 1e6) as u64;
                if let Ok(mut log) = writer.lock() {
                    if !log.closed && log.writer.write_message(t_us, header, msg).is_ok() {
                        match dir {
                            TapDirection::Sent => log.sent += 1,
                            TapDirection::Received => log.received += 1,
                        }
                    }
                }
            },
        );
        tap
    });
    let wall = |vehicle_s: f64| Duration::from_secs_f64((vehicle_s / rate).max(0.0));
    let (ugv_limits, uav_limits) = link_limits(mission);
    let mut ugv_config = LinkConfig::new("ugv", mission.ugv.system_id, ugv_limits);
    let mut uav_config = LinkConfig::new("uav", mission.uav.system_id, uav_limits);
    for c in [&mut ugv_config, &mut uav_config] {
        c.our_system_id = options.our_system_id;
        c.command_timeout = wall(1.0).max(Duration::from_millis(50));
        c.mode_change_timeout = wall(3.0).max(Duration::from_millis(200));
        c.heartbeat_period = wall(1.0).max(Duration::from_millis(20));
    }
    let v = Vehicles {
        ugv: Arc::new(VehicleLink::connect_tapped(&options.ugv, ugv_config, tap.clone()).await?),
        uav: Arc::new(VehicleLink::connect_tapped(&options.uav, uav_config, tap).await?),
    };
    let frame = setup(mission, &v, options, &wall).await?;
    tracing::info!("both vehicles ready; flying '{}'", mission.name);

    let mut executor = Executor::new(mission.clone());
    let mut recorder = Recorder::new();
    let timeout_s = mission.failsafe.telemetry_timeout_s;
    let mut pending: Option<Pending> = None;
    let mut last_command_ok: Option<(&'static str, f64)> = None;
    let mut stale_since: Option<(f64, String)> = None;
    let mut t0_ms: Option<u32> = None;
    let mut last_ugv_ms: Option<u32> = None;
    let mut last_t_s = 0.0;
    let mut ugv_rx = v.ugv.subscribe();
    tokio::pin!(shutdown);
    let max_wall = wall(mission.sim.max_duration_s.max(60.0) * 4.0);
    let mut arcs: Vec<ArcTrace> = Vec::new();

    let (outcome, land_uav) = loop {
        // Wake on a new UGV report, or often enough to notice silence.
        tokio::select! {
            _ = &mut shutdown => {
                recorder.event(last_t_s, "interrupted by the operator (Ctrl-C)");
                break (Outcome::Stopped("interrupted by the operator".into()), mission.failsafe.on_interrupt == InterruptAction::Land);
            }
            _ = ugv_rx.changed() => {}
            _ = tokio::time::sleep(wall(timeout_s / 2.0)) => {}
        }
        if started.elapsed() > max_wall {
            break (
                Outcome::Failed(format!(
                    "mission did not finish within {:.0} s of wall time",
                    max_wall.as_secs_f64()
                )),
                true,
            );
        }
        let now = Instant::now();
        let ugv_t = v.ugv.telemetry();
        let uav_t = v.uav.telemetry();

        // Freshness, in vehicle time.
        let age = |t: &Telemetry| {
            t.local_position
                .map_or(f64::INFINITY, |p| p.age(now).as_secs_f64() * rate)
        };
        let stale = [("ugv", age(&ugv_t)), ("uav", age(&uav_t))]
            .into_iter()
            .filter(|(_, a)| *a > timeout_s)
            .map(|(name, a)| format!("{name} ({a:.1} s)"))
            .collect::<Vec<_>>();
        if !stale.is_empty() {
            let what = stale.join(", ");
            let since = stale_since.get_or_insert_with(|| {
                recorder.event(
                    last_t_s,
                    format!("telemetry stale from {what}: UGV stopped, UAV holding"),
                );
                tracing::warn!("telemetry stale from {what}: stopping the UGV, holding the UAV");
                (now_vehicle_s(started, rate), what.clone())
            });
            let stale_for = now_vehicle_s(started, rate) - since.0;
            // Safe-state commands only.
            let _ = v.ugv.send_ugv_setpoint(0.0, 0.0).await;
            if uav_t.landed_state.map(|l| l.value) == Some(MavLanded::InAir) {
                let _ = v.uav.send_uav_velocity(Enu::default(), 0.0).await;
            }
            if stale_for > mission.failsafe.hold_then_land_s {
                recorder.event(
                    last_t_s,
                    format!("telemetry still stale after {stale_for:.1} s: landing the UAV, UGV to HOLD"),
                );
                break (Outcome::Failed(format!(
                    "telemetry from {what} lost for {stale_for:.1} s (failsafe.telemetry_timeout_s = {timeout_s} s): UGV stopped, UAV landed"
                )), true);
            }
            continue;
        }
        if let Some((since, what)) = stale_since.take() {
            let gap = now_vehicle_s(started, rate) - since;
            recorder.event(
                last_t_s,
                format!("telemetry from {what} back after {gap:.1} s: mission resumed"),
            );
            tracing::info!("telemetry back after {gap:.1} s; resuming");
        }

        // One step per new UGV position report.
        let Some(ugv_pos) = ugv_t.local_position else {
            continue;
        };
        if last_ugv_ms == Some(ugv_pos.value.time_boot_ms) {
            continue;
        }
        last_ugv_ms = Some(ugv_pos.value.time_boot_ms);
        let t0 = *t0_ms.get_or_insert(ugv_pos.value.time_boot_ms);
        let t_s = f64::from(ugv_pos.value.time_boot_ms.wrapping_sub(t0)) / 1000.0;
        last_t_s = t_s;

        // Someone else took a vehicle, or it disarmed under us.
        if let Some(reason) = control_lost(&ugv_t, &uav_t) {
            recorder.event(t_s, reason.clone());
            break (Outcome::Failed(reason), uav_in_guided(&uav_t));
        }

        let Some(obs) = observe(&ugv_t, &uav_t, &frame, t_s, now, rate) else {
            continue;
        };
        let step = executor.step(&obs);
        if let Some(c) = clearance_m(mission, &obs.ugv, obs.t_s) {
            recorder.record_clearance(c);
        }
        crate::sim::record_step(
            mission,
            &executor,
            &mut recorder,
            &mut arcs,
            &obs,
            &step,
            on_row,
        );
        if let Some(o) = step.outcome.clone() {
            break (o, false);
        }

        // Commands finished in the background.
        if let Some(p) = pending.as_ref().filter(|p| p.task.is_finished()) {
            let what = p.what;
            let result = match pending.take() {
                Some(p) => p.task.await.map_err(|e| e.to_string()),
                None => Ok(Ok(())),
            };
            match result {
                Ok(Ok(())) => last_command_ok = Some((what, t_s)),
                // A retry whose first attempt worked but whose ACK was lost
                // is refused by the vehicle (it already took off): the
                // telemetry, not the last ACK, says what happened.
                Ok(Err(e)) if already_done(what, &v.uav.telemetry()) => {
                    recorder.event(
                        t_s,
                        format!("{what}: {e}; but the uav shows it done (a lost ack), carrying on"),
                    );
                    last_command_ok = Some((what, t_s));
                }
                Ok(Err(e)) => {
                    let reason = format!("{what}: {e}");
                    recorder.event(t_s, reason.clone());
                    break (Outcome::Failed(reason), uav_in_guided(&uav_t));
                }
                Err(e) => {
                    let reason = format!("{what}: {e}");
                    recorder.event(t_s, reason.clone());
                    break (Outcome::Failed(reason), uav_in_guided(&uav_t));
                }
            }
        }

        // The UGV's setpoint every step.
        if let Err(e) = v
            .ugv
            .send_ugv_setpoint(step.ugv.speed_mps, step.ugv.turn_rate_radps)
            .await
        {
            recorder.event(t_s, format!("ugv setpoint not sent: {e}"));
        }
        // The UAV's action.
        let cooling = |what: &str| {
            last_command_ok.is_some_and(|(w, t)| w == what && t_s - t < COMMAND_COOLDOWN_S)
        };
        match step.uav {
            UavAction::Velocity(c) => {
                let vel = Enu::new(c.velocity[0], c.velocity[1], c.velocity[2]);
                if let Err(e) = v.uav.send_uav_velocity(vel, c.yaw_rate_radps).await {
                    recorder.event(t_s, format!("uav setpoint not sent: {e}"));
                }
            }
            UavAction::Arm if pending.is_none() && !cooling("arm") => {
                let uav = v.uav.clone();
                pending = Some(Pending {
                    what: "arm",
                    task: tokio::spawn(async move { uav.arm().await }),
                });
            }
            UavAction::TakeOff { altitude_m } if pending.is_none() && !cooling("takeoff") => {
                let uav = v.uav.clone();
                pending = Some(Pending {
                    what: "takeoff",
                    task: tokio::spawn(async move { uav.takeoff(altitude_m).await }),
                });
            }
            UavAction::Disarm if pending.is_none() && !cooling("disarm") => {
                let uav = v.uav.clone();
                pending = Some(Pending {
                    what: "disarm",
                    task: tokio::spawn(async move { uav.disarm().await }),
                });
            }
            _ => {}
        }
    };

    if let Some(p) = pending.take() {
        p.task.abort();
    }
    safe_end(
        &v,
        land_uav,
        mission.failsafe.on_interrupt,
        &outcome,
        &mut recorder,
        last_t_s,
        &wall,
    )
    .await;
    let mut counts = link_counts(&v);
    if let Some(writer) = tlog {
        // Close the log: the links' tasks may still hold the tap. The
        // summary's counts are the log's, so the two always agree.
        let mut log = writer
            .lock()
            .map_err(|_| RunError::Tlog("writer poisoned".into()))?;
        log.closed = true;
        log.writer
            .flush()
            .map_err(|e| RunError::Tlog(e.to_string()))?;
        counts.sent = log.sent;
        counts.received = log.received;
    }
    drop(v);
    Ok(SimRun {
        summary: recorder.finish(&mission.name, outcome, None, Some(counts)),
        arcs,
        obstacles: crate::sim::obstacle_traces(mission),
    })
}

fn now_vehicle_s(started: Instant, rate: f64) -> f64 {
    started.elapsed().as_secs_f64() * rate
}

/// Whether the UAV's telemetry shows the effect of a command already.
fn already_done(what: &str, uav: &Telemetry) -> bool {
    let landed = uav.landed_state.map(|l| l.value);
    match what {
        "arm" => uav.armed() == Some(true),
        "takeoff" => matches!(landed, Some(MavLanded::Takeoff | MavLanded::InAir)),
        "disarm" => uav.armed() == Some(false),
        _ => false,
    }
}

fn uav_in_guided(t: &Telemetry) -> bool {
    t.mode() == Some(VehicleMode::Copter(CopterMode::Guided))
}

/// Heartbeats, streams, EKF origins, the pre-flight check, GUIDED, UGV
/// armed. Returns the mission frame.
async fn setup(
    mission: &Mission,
    v: &Vehicles,
    options: &RunOptions,
    wall: &impl Fn(f64) -> Duration,
) -> Result<MissionFrame, RunError> {
    for link in [&v.ugv, &v.uav] {
        link.wait_heartbeat(wall(options.connect_timeout_s)).await?;
    }
    check_types(v)?;
    for (link, streams) in [
        (
            &v.ugv,
            &[
                (TelemetryMessage::LocalPositionNed, POSITION_HZ),
                (TelemetryMessage::Attitude, POSITION_HZ),
                (TelemetryMessage::ObstacleDistance3d, POSITION_HZ),
            ][..],
        ),
        (
            &v.uav,
            &[
                (TelemetryMessage::LocalPositionNed, POSITION_HZ),
                (TelemetryMessage::Attitude, POSITION_HZ),
                (TelemetryMessage::ExtendedSysState, STATE_HZ),
            ][..],
        ),
    ] {
        for (message, hz) in streams {
            link.request_message_interval(*message, *hz).await?;
        }
    }
    // EKF origins: ask until both have one.
    let deadline = Instant::now() + wall(options.ekf_timeout_s);
    for (link, name) in [(&v.ugv, "ugv"), (&v.uav, "uav")] {
        loop {
            if link.telemetry().ekf_origin.is_some() {
                break;
            }
            if Instant::now() > deadline {
                return Err(RunError::NoEkfOrigin {
                    vehicle: name.into(),
                    timeout_s: options.ekf_timeout_s,
                });
            }
            let _ = link
                .request_message(TelemetryMessage::GpsGlobalOrigin)
                .await;
            link.wait_for(wall(1.0), |t| t.ekf_origin.is_some()).await;
        }
        if link
            .wait_for(wall(5.0), |t| t.local_position.is_some())
            .await
            .is_none()
        {
            return Err(RunError::NoPosition {
                vehicle: name.into(),
            });
        }
    }
    let origin = v
        .ugv
        .telemetry()
        .ekf_origin
        .map(|o| o.value)
        .ok_or_else(|| RunError::NoEkfOrigin {
            vehicle: "ugv".into(),
            timeout_s: options.ekf_timeout_s,
        })?;
    let frame = MissionFrame::new(origin).map_err(|e| RunError::Frame(e.to_string()))?;
    // Before anything is armed or switched to GUIDED.
    preflight_check(mission, v, &frame)?;
    v.ugv.set_mode(RoverMode::Guided).await?;
    v.uav.set_mode(CopterMode::Guided).await?;
    if v.ugv.telemetry().armed() != Some(true) {
        v.ugv.arm().await?;
        // The ack comes before the heartbeat shows it.
        v.ugv.wait_for(wall(3.0), |t| t.armed() == Some(true)).await;
    }
    Ok(frame)
}

/// The vehicles are where the mission's first phase expects them: a UAV that
/// starts on the platform is landed, disarmed and on the UGV's platform; one
/// that starts flying is in the air.
fn preflight_check(m: &Mission, v: &Vehicles, frame: &MissionFrame) -> Result<(), RunError> {
    let ugv = v.ugv.telemetry();
    let uav = v.uav.telemetry();
    let landed = uav.landed_state.map(|l| l.value);
    let flying = matches!(landed, Some(MavLanded::InAir | MavLanded::Takeoff));
    match m.uav.start {
        crate::mission::UavStart::Platform => {
            if flying {
                return Err(RunError::PreFlight(
                    "the uav is flying, but the mission starts with it on the platform (uav.start = \"platform\"): land it on the UGV first".into(),
                ));
            }
            let (Some(ugv_pos), Some(ugv_yaw), Some(uav_pos)) = (
                ugv.position_in(frame),
                ugv.yaw_enu(),
                uav.position_in(frame),
            ) else {
                return Ok(());
            };
            let state = UgvState {
                position: ugv_pos,
                yaw_rad: ugv_yaw.0,
                speed_mps: 0.0,
                turn_rate_radps: 0.0,
            };
            let offset = (phases::platform_centre(m, &state) - uav_pos.xy()).norm();
            if offset > m.world.platform.radius_m + PREFLIGHT_PLATFORM_SLACK_M {
                return Err(RunError::PreFlight(format!(
                    "the uav is {offset:.2} m from the UGV's platform centre (radius {:.2} m): put it on the platform, or set uav.start to where it is",
                    m.world.platform.radius_m
                )));
            }
        }
        crate::mission::UavStart::At { .. } if m.uav.start.is_flying() && !flying => {
            return Err(RunError::PreFlight(
                "the mission starts with the uav flying (uav.start has z_m > 0), but it reports it is on the ground: take it off first or set uav.start = \"platform\"".into(),
            ));
        }
        crate::mission::UavStart::At { .. } => {}
    }
    Ok(())
}

/// GPS and EKF noise allowance over the platform radius in the pre-flight check (m).
const PREFLIGHT_PLATFORM_SLACK_M: f64 = 0.5;

fn check_types(v: &Vehicles) -> Result<(), RunError> {
    use crate::link::codec::VehicleType;
    let ugv = v.ugv.telemetry().heartbeat.map(|h| h.value.vehicle_type);
    if let Some(t) = ugv {
        if t != VehicleType::Rover {
            return Err(RunError::WrongVehicle {
                vehicle: "ugv".into(),
                found: format!("{t:?}"),
                expected: "a ground rover (ArduRover)",
                key: "ugv.connection / ugv.system_id",
            });
        }
    }
    let uav = v.uav.telemetry().heartbeat.map(|h| h.value.vehicle_type);
    if let Some(t) = uav {
        if t != VehicleType::Copter {
            return Err(RunError::WrongVehicle {
                vehicle: "uav".into(),
                found: format!("{t:?}"),
                expected: "a multicopter (ArduCopter)",
                key: "uav.connection / uav.system_id",
            });
        }
    }
    Ok(())
}

/// A vehicle out of GUIDED, or disarmed while it should be armed.
fn control_lost(ugv: &Telemetry, uav: &Telemetry) -> Option<String> {
    if let Some(mode) = ugv.mode() {
        if mode != VehicleMode::Rover(RoverMode::Guided) {
            return Some(format!(
                "ugv left GUIDED (now {mode}): someone else took control; mission ended"
            ));
        }
    }
    if ugv.armed() == Some(false) {
        return Some("ugv disarmed unexpectedly; mission ended".into());
    }
    if let Some(mode) = uav.mode() {
        if mode != VehicleMode::Copter(CopterMode::Guided) {
            return Some(format!(
                "uav left GUIDED (now {mode}): someone else took control; mission ended"
            ));
        }
    }
    let flying = uav.landed_state.map(|l| l.value) == Some(MavLanded::InAir);
    if flying && uav.armed() == Some(false) {
        return Some("uav disarmed unexpectedly in the air; mission ended".into());
    }
    None
}

/// The telemetry as the executor's observation, in the mission frame.
fn observe(
    ugv: &Telemetry,
    uav: &Telemetry,
    frame: &MissionFrame,
    t_s: f64,
    now: Instant,
    rate: f64,
) -> Option<Observation> {
    let ugv_pos = ugv.position_in(frame)?;
    let ugv_yaw = ugv.yaw_enu()?.0;
    let ugv_vel = ugv.velocity_enu().unwrap_or_default();
    let ugv_turn = ugv
        .attitude
        .map_or(0.0, |a| yaw_rate_ned_to_enu(a.value.yaw_rate_ned_radps));
    let speed = ugv_vel.0.x * ugv_yaw.cos() + ugv_vel.0.y * ugv_yaw.sin();
    let uav_pos = uav.position_in(frame)?;
    let uav_yaw = uav.yaw_enu()?.0;
    let landed = match uav.landed_state.map(|l| l.value) {
        Some(MavLanded::InAir) => LandedState::InAir,
        Some(MavLanded::Takeoff) => LandedState::Takeoff,
        Some(MavLanded::Landing) => LandedState::Landing,
        Some(MavLanded::OnGround) => LandedState::OnGround,
        // Without EXTENDED_SYS_STATE: armed and above 0.5 m counts as flying.
        Some(MavLanded::Undefined) | None => {
            if uav.armed() == Some(true) && uav_pos.up() > 0.5 {
                LandedState::InAir
            } else {
                LandedState::OnGround
            }
        }
    };
    let obstacles_seen = ugv
        .obstacles
        .iter()
        .filter(|o| o.age(now).as_secs_f64() * rate < OBSTACLE_FRESH_S)
        .filter_map(|o| match o.value.position {
            ObstaclePosition::BodyFrd {
                forward_m, right_m, ..
            } => {
                let (s, c) = ugv_yaw.sin_cos();
                // FRD: y is to the right, ENU's left is +y.
                let left = -right_m;
                Some(SeenObstacle {
                    centre_m: Vector2::new(
                        ugv_pos.0.x + c * forward_m - s * left,
                        ugv_pos.0.y + s * forward_m + c * left,
                    ),
                    r_avd_m: None,
                })
            }
            // Local NED positions are relative to the UGV's EKF origin.
            ObstaclePosition::LocalNed(ned) => {
                let origin = ugv.ekf_origin?.value;
                let p = frame.local_to_mission(&origin, ned);
                Some(SeenObstacle {
                    centre_m: p.xy(),
                    r_avd_m: None,
                })
            }
        })
        .collect();
    Some(Observation {
        t_s,
        ugv: UgvState {
            position: Enu::new(ugv_pos.0.x, ugv_pos.0.y, 0.0),
            yaw_rad: ugv_yaw,
            speed_mps: speed,
            turn_rate_radps: ugv_turn,
        },
        uav: UavReport {
            state: UavState {
                position: uav_pos,
                velocity: uav.velocity_enu().unwrap_or_default(),
                yaw_rad: uav_yaw,
                yaw_rate_radps: uav
                    .attitude
                    .map_or(0.0, |a| yaw_rate_ned_to_enu(a.value.yaw_rate_ned_radps)),
            },
            armed: uav.armed() == Some(true),
            landed,
        },
        obstacles_seen,
    })
}

/// UGV body to the nearest obstacle body of the mission's world standing at
/// mission time `t_s` (m): for runs against the SITL, whose world the mission
/// describes; `None` without one.
fn clearance_m(m: &Mission, ugv: &UgvState, t_s: f64) -> Option<f64> {
    m.world
        .obstacles
        .iter()
        .filter(|o| o.present_at(t_s))
        .map(|o| {
            (Vector2::new(o.x_m, o.y_m) - ugv.position.xy()).norm()
                - o.radius_m
                - m.ugv.body_radius_m
        })
        .reduce(f64::min)
}

/// Leaves both vehicles safe: the UGV stopped in HOLD, the UAV landed or holding.
async fn safe_end(
    v: &Vehicles,
    land_uav: bool,
    on_interrupt: InterruptAction,
    outcome: &Outcome,
    recorder: &mut Recorder,
    t_s: f64,
    wall: &impl Fn(f64) -> Duration,
) {
    let _ = v.ugv.send_ugv_setpoint(0.0, 0.0).await;
    if v.ugv.telemetry().mode() == Some(VehicleMode::Rover(RoverMode::Guided)) {
        match tokio::time::timeout(wall(5.0), v.ugv.set_mode(RoverMode::Hold)).await {
            Ok(Ok(())) => recorder.event(t_s, "ugv in HOLD"),
            Ok(Err(e)) => recorder.event(t_s, format!("ugv HOLD failed: {e}")),
            Err(_) => recorder.event(t_s, "ugv HOLD not confirmed in time"),
        }
    }
    let uav = v.uav.telemetry();
    let flying = matches!(
        uav.landed_state.map(|l| l.value),
        Some(MavLanded::InAir | MavLanded::Takeoff)
    );
    if !flying || !uav_in_guided(&uav) {
        return;
    }
    let interrupted = matches!(outcome, Outcome::Stopped(r) if r.contains("interrupted"));
    let hold = interrupted && on_interrupt == InterruptAction::Hold;
    let (mode, what) = if land_uav && !hold {
        (CopterMode::Land, "uav landing (LAND)")
    } else {
        (CopterMode::Loiter, "uav holding (LOITER)")
    };
    // Keep trying: the link may still be down (that may be why we are here).
    let deadline = Instant::now() + wall(SAFE_MODE_PERSIST_S);
    loop {
        match tokio::time::timeout(wall(5.0), v.uav.set_mode(mode)).await {
            Ok(Ok(())) => {
                recorder.event(t_s, what);
                break;
            }
            Ok(Err(e)) if Instant::now() > deadline => {
                recorder.event(t_s, format!("{what} failed: {e}"));
                break;
            }
            Err(_) if Instant::now() > deadline => {
                recorder.event(t_s, format!("{what} not confirmed in time"));
                break;
            }
            _ => tokio::time::sleep(wall(0.5)).await,
        }
    }
}

fn link_counts(v: &Vehicles) -> LinkCounts {
    let mut c = LinkCounts::default();
    for link in [&v.ugv, &v.uav] {
        let k = link.telemetry().counters;
        c.sent += k.sent;
        c.received += k.received;
        c.dropped +=
            k.dropped_unknown_sysid + k.decode_errors + k.rejected_values + k.send_failures;
    }
    c
}

/// Stage names for the live display.
pub fn stage_name(stage: Stage) -> &'static str {
    match stage {
        Stage::Arming => "arming",
        Stage::TakingOff => "taking off",
        Stage::Flying => "flying",
        Stage::Aligning => "aligning",
        Stage::Descending => "descending",
        Stage::Disarming => "disarming",
        Stage::Landed => "landed",
        Stage::Done => "done",
    }
}

/// Options of a run against the built-in SITL over UDP.
#[derive(Debug, Clone)]
pub struct SitlRunOptions {
    /// Simulated time per wall time.
    pub speedup: f64,
    /// The SITL's link impairments (latency, loss, cut-outs).
    pub link: tandem_sitl::config::LinkConfig,
    /// Different EKF origins per vehicle: the UAV's origin this far (m,
    /// east/north) from where it starts, to test the mission-frame placement.
    pub uav_origin_offset_m: Option<[f64; 2]>,
    /// A prearm failure the SITL copter reports, to test a refused arm.
    pub uav_prearm_failure: Option<String>,
    /// Where to write the run's `.tlog`.
    pub tlog: Option<std::path::PathBuf>,
}

impl Default for SitlRunOptions {
    fn default() -> Self {
        SitlRunOptions {
            speedup: DEFAULT_SITL_SPEEDUP,
            link: tandem_sitl::config::LinkConfig::default(),
            uav_origin_offset_m: None,
            uav_prearm_failure: None,
            tlog: None,
        }
    }
}

/// `tandem sim` runs the SITL this many times faster than the wall clock.
pub const DEFAULT_SITL_SPEEDUP: f64 = 10.0;

/// The SITL configuration a mission describes (world, vehicles, noise).
pub fn sitl_config_for(m: &Mission, opts: &SitlRunOptions) -> tandem_sitl::config::SitlConfig {
    use tandem_sitl::config::{SimConfig, SitlConfig, VehicleSetup};
    let world = crate::sim::world_config_for(m);
    let mut sim = SimConfig {
        ugv: VehicleSetup {
            system_id: m.ugv.system_id,
            ekf_origin: None,
        },
        uav: VehicleSetup {
            system_id: m.uav.system_id,
            ekf_origin: None,
        },
        sensor_range_m: m.ugv.sensor_range_m,
        noise: tandem_sitl::physics::noise::NoiseModel {
            position_sigma_m: m.world.noise.position_sigma_m,
            yaw_sigma_rad: m.world.noise.yaw_sigma_rad,
        },
        noise_seed: m.sim.seed,
        ..SimConfig::default()
    };
    sim.world = world;
    // The mission frame is the UGV's EKF origin (see `fly`): put it at the
    // world's origin, so the mission's coordinates are the world's. The UAV
    // keeps its own origin where it starts (ArduPilot sets it at the first
    // fix), or one offset from the world's origin by the option.
    sim.ugv.ekf_origin = Some(sim.datum);
    if let Some([e, n]) = opts.uav_origin_offset_m {
        sim.uav.ekf_origin = Some(sim.datum.offset(nalgebra::Vector3::new(e, n, 0.0)));
    }
    sim.prearm_failure = opts.uav_prearm_failure.clone();
    SitlConfig {
        sim,
        link: opts.link.clone(),
        speedup: opts.speedup,
        ..SitlConfig::default()
    }
}

/// Starts `tandem-sitl` in-process on loopback and flies the mission over
/// real UDP sockets through [`fly`]. Returns the summary and the SITL's
/// final counters (ground truth for tests).
pub async fn fly_on_sitl(
    m: &Mission,
    opts: &SitlRunOptions,
    shutdown: impl Future<Output = ()>,
    on_row: &mut (dyn FnMut(&Row) + Send),
) -> Result<(SimRun, tandem_sitl::server::ServerStats), RunError> {
    let config = sitl_config_for(m, opts);
    let sitl = tandem_sitl::server::Sitl::start(config)
        .await
        .map_err(|e| RunError::Sitl(e.to_string()))?;
    let endpoint = |addr: std::net::SocketAddr| -> Result<Endpoint, RunError> {
        format!("udpout:{addr}")
            .parse::<Endpoint>()
            .map_err(|e| RunError::Sitl(e.to_string()))
    };
    let mut options = RunOptions::new(endpoint(sitl.ugv_addr)?, endpoint(sitl.uav_addr)?);
    options.clock_rate = opts.speedup;
    options.tlog = opts.tlog.clone();
    let result = fly(m, &options, shutdown, on_row).await;
    let stats = sitl.stats();
    sitl.shutdown().await;
    result.map(|mut run| {
        // The SITL's noise and link impairments ran from this seed.
        run.summary.seed = Some(m.sim.seed);
        (run, stats)
    })
}
