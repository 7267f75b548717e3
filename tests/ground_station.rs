//! The operator's ground station in the loop, in lockstep against
//! tandem-sitl (deterministic): the missions `operator_*.toml` play a
//! simulated operator (`[[sim.operator]]`) who pauses and continues the
//! formation, recalls the UAV, and uses the vehicles' own modes (the UGV's
//! HOLD, the UAV's RTL); tandem shows itself to the ground station
//! (HEARTBEAT, STATUSTEXT per event, NAMED_VALUE_FLOAT at 2 Hz) and acks
//! every command.

mod common;

use common::{assert_judged_by_world, assert_rms_at_most, events_of, fly_rows, mission};
use tandem::report::record::Row;

/// The rows of mission time [from_s, to_s).
fn rows_between(rows: &[Row], from_s: f64, to_s: f64) -> Vec<&Row> {
    rows.iter()
        .filter(|r| r.t_s >= from_s && r.t_s < to_s)
        .collect()
}

/// GIVEN the figure eight with an operator who sends DO_PAUSE_CONTINUE
/// (pause) at 30 s and (continue) at 40 s WHEN it is flown THEN both are
/// ACCEPTED; the UGV is below 0.05 m/s within 2 s of the pause and stays
/// so; the UAV holds the formation within 0.15 m while paused; the mission
/// completes with path error rms ≤ 0.03 m, UAV rms ≤ 0.10 m, the
/// navigation lasted its 60 s of moving (the pause did not eat into it),
/// and the UAV's home read back from the copter (HOME_POSITION) stayed
/// within 1 m of the platform while it flew.
#[test]
fn a_pause_stops_the_ugv_holds_the_uav_and_continue_resumes_where_it_was() {
    let m = mission("operator_pause_continue.toml");
    let (s, rows) = fly_rows(&m);
    assert!(s.completed, "{:?}", s.outcome);
    assert_judged_by_world(&s);
    let acks = events_of(&s, "operator_command");
    assert_eq!(acks.len(), 2, "{acks:?}");
    for a in &acks {
        assert_eq!(a["result"], "ACCEPTED", "{a}");
    }
    let paused = events_of(&s, "paused");
    let resumed = events_of(&s, "resumed");
    assert_eq!((paused.len(), resumed.len()), (1, 1));
    let (t_pause, t_continue) = (
        paused[0]["t_s"].as_f64().expect("t"),
        resumed[0]["t_s"].as_f64().expect("t"),
    );
    let stopped = rows_between(&rows, t_pause + 2.0, t_continue);
    assert!(!stopped.is_empty(), "no rows while paused");
    let fastest = stopped
        .iter()
        .map(|r| r.ugv_speed_mps.abs())
        .fold(0.0, f64::max);
    assert!(
        fastest < 0.05,
        "UGV at {fastest:.3} m/s 2 s after the pause"
    );
    let uav_max = rows_between(&rows, t_pause, t_continue)
        .iter()
        .map(|r| r.uav_error_m)
        .fold(0.0, f64::max);
    assert!(
        uav_max <= 0.15,
        "UAV formation error {uav_max:.3} m while paused"
    );
    assert_rms_at_most(&s, (0.03, 0.10));
    // The navigation phase moved for its 60 s: it ended 60 s + the pause after it began.
    let phases = events_of(&s, "phase");
    let nav = phases
        .iter()
        .find(|p| p["phase"] == "navigate")
        .expect("navigate");
    let land = phases.iter().find(|p| p["phase"] == "land").expect("land");
    let nav_s = land["t_s"].as_f64().unwrap() - nav["t_s"].as_f64().unwrap();
    let pause_s = resumed[0]["after_s"].as_f64().unwrap();
    // The UAV's home, read back from the copter, followed the UGV.
    let home = events_of(&s, "home_followed");
    assert_eq!(home.len(), 1, "{:?}", s.events);
    let readbacks = home[0]["readbacks"].as_u64().unwrap_or(0);
    let max_offset_m = home[0]["max_offset_m"].as_f64().unwrap_or(f64::NAN);
    assert!(readbacks >= 60, "{readbacks} readings of HOME_POSITION");
    assert!(
        max_offset_m <= 1.0,
        "the UAV's home {max_offset_m:.2} m from the UGV"
    );
    assert!(
        (nav_s - pause_s - 60.0).abs() < 0.2,
        "navigate {nav_s:.2} s, paused {pause_s:.2} s"
    );
}

/// GIVEN the figure eight with an operator's NAV_RETURN_TO_LAUNCH to tandem
/// at 30 s WHEN it is flown THEN it is ACCEPTED, the landing phase starts at
/// once, the UAV lands on the platform within 0.10 m (the world's truth),
/// and the mission ends with its navigation cut short.
#[test]
fn a_recall_lands_the_uav_on_the_ugv_now() {
    let m = mission("operator_recall.toml");
    let (s, _) = fly_rows(&m);
    assert!(s.completed, "{:?}", s.outcome);
    assert_judged_by_world(&s);
    let acks = events_of(&s, "operator_command");
    assert_eq!(acks.len(), 1);
    assert_eq!(acks[0]["result"], "ACCEPTED");
    let t_recall = acks[0]["t_s"].as_f64().unwrap();
    let land = events_of(&s, "phase")
        .into_iter()
        .find(|p| p["phase"] == "land")
        .expect("a landing phase");
    assert!(land["t_s"].as_f64().unwrap() - t_recall < 0.2, "{land}");
    assert_eq!(s.landings.len(), 1, "{:?}", s.landings);
    let l = &s.landings[0];
    assert!(l.on_platform && l.offset_m <= 0.10, "{l:?}");
    assert!(
        s.duration_s < 60.0,
        "the navigation was not cut short: {:.1} s",
        s.duration_s
    );
}

/// GIVEN the operator's own controls: the UGV to HOLD at 30 s and back to
/// GUIDED at 40 s WHEN flown THEN the formation pauses (not a failed
/// mission), the pause names the ground station that did it, and the
/// mission continues when the UGV is in GUIDED again.
#[test]
fn the_ugvs_hold_pauses_and_guided_continues() {
    let m = mission("operator_vehicle_modes.toml");
    let (s, rows) = fly_rows(&m);
    let paused = events_of(&s, "paused");
    let resumed = events_of(&s, "resumed");
    assert_eq!((paused.len(), resumed.len()), (1, 1), "{:?}", s.events);
    assert!(
        paused[0]["by"].as_str().unwrap().contains("system 254"),
        "{}",
        paused[0]
    );
    let (t0, t1) = (
        paused[0]["t_s"].as_f64().unwrap(),
        resumed[0]["t_s"].as_f64().unwrap(),
    );
    assert!(
        (t0 - 30.0).abs() < 1.5 && (t1 - 40.0).abs() < 1.5,
        "{t0} {t1}"
    );
    let fastest = rows_between(&rows, t0 + 2.0, t1)
        .iter()
        .map(|r| r.ugv_speed_mps.abs())
        .fold(0.0, f64::max);
    assert!(fastest < 0.05, "UGV at {fastest:.3} m/s in HOLD");
    let moving = rows_between(&rows, t1 + 3.0, t1 + 10.0)
        .iter()
        .map(|r| r.ugv_speed_mps.abs())
        .fold(0.0, f64::max);
    assert!(
        moving > 0.2,
        "UGV did not move on after GUIDED: {moving:.3} m/s"
    );
}

/// GIVEN a ground station attached WHEN a mission is flown THEN tandem
/// showed itself: a HEARTBEAT a second, a STATUSTEXT for every event
/// (every phase change among them), the four NAMED_VALUE_FLOATs at 2 Hz
/// while flying, and an ack per command.
#[test]
fn tandem_shows_itself_to_the_ground_station() {
    let m = mission("operator_pause_continue.toml");
    let (s, _) = fly_rows(&m);
    let link = s.link.expect("link counts");
    let g = link.gcs.expect("ground-station counts");
    let shown_events = s
        .events
        .iter()
        .filter(|e| {
            !matches!(
                e.kind,
                tandem::supervisor::events::EventKind::VehicleSaid { .. }
            )
        })
        .count() as u64;
    let phase_changes = events_of(&s, "phase").len();
    assert!(phase_changes >= 3);
    // Every event (phase changes among them) is at least one STATUSTEXT,
    // and the mission's end one more.
    assert!(
        g.statustext > shown_events,
        "{} STATUSTEXTs for {shown_events} events",
        g.statustext
    );
    let run_s = s.duration_s;
    assert!(
        g.heartbeat as f64 >= run_s * 0.9,
        "{} heartbeats in {run_s:.0} s",
        g.heartbeat
    );
    // Four figures at 2 Hz while flying (form_err only once it counts).
    assert!(
        g.named_value_float as f64 >= 3.0 * 2.0 * run_s * 0.9,
        "{}",
        g.named_value_float
    );
    assert_eq!(g.command_ack, 2);
}

/// GIVEN the figure eight with a small UAV battery WHEN it drains to
/// `failsafe.uav_battery_return_pct` THEN tandem recalls the UAV (an event
/// says why), it lands on the platform within 0.10 m before the land level,
/// and the mission ends completed, cut short.
#[test]
fn a_battery_at_its_return_level_recalls_the_uav() {
    let m = mission("battery_recall.toml");
    let (s, _) = fly_rows(&m);
    assert!(s.completed, "{:?}", s.outcome);
    let low = events_of(&s, "battery_low");
    assert_eq!(low.len(), 1, "{low:?}");
    assert_eq!(low[0]["action"], "return");
    assert!(low[0]["remaining_pct"].as_f64().unwrap() <= m.failsafe.uav_battery_return_pct);
    assert_eq!(events_of(&s, "recalled").len(), 1);
    assert_eq!(s.landings.len(), 1, "{:?}", s.landings);
    assert!(
        s.landings[0].on_platform && s.landings[0].offset_m <= 0.10,
        "{:?}",
        s.landings
    );
}

/// GIVEN the operator switching the flying UAV to RTL (after a HOLD and
/// GUIDED on the UGV) WHEN flown THEN the mission does not fail: tandem
/// stops the UGV, keeps the UAV's home on the platform, and the firmware's
/// RTL lands the UAV within a home-follow step (0.5 m) and the UGV's braking
/// of the platform; the mission is stopped by the operator, the UGV safe.
#[test]
fn the_uavs_rtl_recalls_it_to_where_the_ugv_is() {
    let m = mission("operator_vehicle_modes.toml");
    let (s, _) = fly_rows(&m);
    let reason = serde_json::to_value(&s.outcome).expect("outcome");
    assert_eq!(reason["outcome"], "stopped", "{reason}");
    assert_eq!(reason["reason"]["kind"], "operator", "{reason}");
    assert_eq!(events_of(&s, "recalled").len(), 1);
    assert!(events_of(&s, "home_not_moved").is_empty());
    assert_eq!(s.landings.len(), 1, "{:?}", s.landings);
    let offset_m = s.landings[0].offset_m;
    assert!(
        offset_m <= 1.5,
        "RTL landed {offset_m:.2} m from the platform"
    );
}

/// GIVEN the figure eight WHEN a ground station sends the UGV a setpoint of
/// its own at 30 s (a second pilot) THEN the mission ends safely at once,
/// saying which ground station did it and what it sent; the UAV lands.
#[test]
fn a_ground_stations_setpoint_ends_the_mission_naming_who_sent_it() {
    let mut m = mission("operator_pause_continue.toml");
    m.sim.operator = vec![tandem::mission::OperatorAction {
        at_s: 30.0,
        what: tandem::mission::OperatorDoes::UgvSetpoint,
    }];
    let (s, _) = fly_rows(&m);
    let outcome = serde_json::to_value(&s.outcome).expect("outcome");
    assert_eq!(
        outcome["reason"]["kind"], "taken_by_ground_station",
        "{outcome}"
    );
    let by = outcome["reason"]["by"].as_str().unwrap_or("");
    assert!(by.contains("system 254") && by.contains("setpoint"), "{by}");
    assert!(
        (s.duration_s - 30.0).abs() < 10.0,
        "ended at {:.1} s",
        s.duration_s
    );
}
