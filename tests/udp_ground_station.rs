//! Ground stations beside tandem over real UDP, against the in-process
//! tandem-sitl: one that listens, heart-beats and commands (a pause, then a
//! continue), and one that reads nothing. What the listening one must see:
//! both vehicles' positions at ≥ 4 Hz of vehicle time, their HEARTBEATs and
//! tandem's, a STATUSTEXT per phase change, the NAMED_VALUE_FLOATs; its
//! commands acknowledged; and the control loop's period unchanged.

mod common;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::{AsyncMavConnection, MavHeader};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use tandem::link::connection::{self, Endpoint};
use tandem::run::lockstep::SimOptions;
use tandem::run::udp::{Shutdown, SitlRunOptions};

/// What the listening ground station saw, in wall time since it opened.
#[derive(Default)]
struct Seen {
    /// (system id, message name) → count.
    counts: HashMap<(u32, &'static str), u64>,
    statustexts: Vec<String>,
    acks: Vec<(apm::MavCmd, apm::MavResult)>,
    named: HashMap<String, u64>,
    /// The last phase number tandem showed, and since when (wall s).
    phase: Option<(f32, f64)>,
}

fn name_of(msg: &apm::MavMessage) -> &'static str {
    use mavlink::Message;
    msg.message_name()
}

/// GIVEN a mission flown over UDP with two ground stations attached (one
/// listening and commanding, one that reads nothing) WHEN the listening one
/// pauses the formation 2 s (wall) into the navigation and continues it 1 s
/// later THEN it saw both vehicles' positions at ≥ 4 Hz of vehicle time
/// and their HEARTBEATs, tandem's HEARTBEAT, a STATUSTEXT for each phase,
/// the four NAMED_VALUE_FLOATs, and two ACCEPTED acks; the mission
/// completed; every vehicle frame was forwarded to both without a queue
/// drop; and the control period stayed within 5 % of the mission's.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ground_stations_see_both_vehicles_and_command_the_formation() {
    let _one_at_a_time = common::udp_flight_lock();
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    let listening = connection::open(
        &"udpin:127.0.0.1:0".parse::<Endpoint>().expect("endpoint"),
        connection::DEFAULT_OPEN_TIMEOUT,
    )
    .await
    .expect("bind");
    let deaf = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    let gcs = vec![
        format!("udpout:{}", listening.local_addr.expect("addr"))
            .parse::<Endpoint>()
            .expect("endpoint"),
        format!("udpout:{}", deaf.local_addr().expect("addr"))
            .parse::<Endpoint>()
            .expect("endpoint"),
    ];
    let conn = Arc::new(listening.connection);
    let seen = Arc::new(Mutex::new(Seen::default()));
    let t0 = std::time::Instant::now();
    let reader = {
        let (conn, seen) = (conn.clone(), seen.clone());
        tokio::spawn(async move {
            let mut pause_sent = false;
            let mut continue_sent = false;
            let mut last_hb = 0.0;
            loop {
                let now = t0.elapsed().as_secs_f64();
                let gcs_header = MavHeader {
                    system_id: 254,
                    component_id: 190,
                    sequence: 0,
                };
                if now - last_hb > 1.0 {
                    last_hb = now;
                    let hb = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                        mavtype: apm::MavType::MAV_TYPE_GCS,
                        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                        mavlink_version: 3,
                        ..Default::default()
                    });
                    let _ = conn.send(&gcs_header, &hb).await;
                }
                // Pause 2 s (wall) into the navigation, continue 1 s later.
                let in_nav_since = seen
                    .lock()
                    .expect("lock")
                    .phase
                    .and_then(|(p, since)| (p == 2.0).then_some(now - since));
                let command = match in_nav_since {
                    Some(s) if s > 2.0 && !pause_sent => Some((0.0, &mut pause_sent)),
                    Some(s) if s > 3.0 && !continue_sent => Some((1.0, &mut continue_sent)),
                    _ => None,
                };
                if let Some((param1, sent)) = command {
                    *sent = true;
                    let c = apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
                        param1,
                        command: apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE,
                        target_system: 255,
                        target_component: 190,
                        ..Default::default()
                    });
                    let _ = conn.send(&gcs_header, &c).await;
                }
                let Ok(Ok((header, msg))) =
                    tokio::time::timeout(std::time::Duration::from_millis(100), conn.recv()).await
                else {
                    continue;
                };
                let mut s = seen.lock().expect("lock");
                *s.counts
                    .entry((header.system_id, name_of(&msg)))
                    .or_default() += 1;
                match &msg {
                    apm::MavMessage::STATUSTEXT(t) if header.system_id == 255 => s
                        .statustexts
                        .push(t.text.to_str().unwrap_or("").to_string()),
                    apm::MavMessage::COMMAND_ACK(a) if header.system_id == 255 => {
                        s.acks.push((a.command, a.result))
                    }
                    apm::MavMessage::NAMED_VALUE_FLOAT(v) => {
                        let name = v.name.to_str().unwrap_or("").to_string();
                        if name == "phase" && s.phase.map(|p| p.0) != Some(v.value) {
                            s.phase = Some((v.value, now));
                        }
                        *s.named.entry(name).or_default() += 1;
                    }
                    _ => {}
                }
            }
        })
    };
    let opts = SitlRunOptions {
        speedup: common::UDP_TEST_SPEEDUP,
        sim: SimOptions::default(),
        gcs,
        ..SitlRunOptions::default()
    };
    let mut rows = Vec::new();
    let (run, _) = tandem::run::udp::fly_on_sitl(&m, &opts, Shutdown::never(), &mut |r| {
        rows.push((r.t_s, r.phase))
    })
    .await
    .expect("flies");
    reader.abort();
    let s = &run.summary;
    assert!(s.completed, "{}", s.human());
    let seen = seen.lock().expect("lock");
    let wall_s = t0.elapsed().as_secs_f64();
    let vehicle_s = wall_s * common::UDP_TEST_SPEEDUP;
    for (sysid, name) in [(m.ugv.system_id, "ugv"), (m.uav.system_id, "uav")] {
        let sysid = u32::from(sysid);
        let hb = seen.counts.get(&(sysid, "HEARTBEAT")).copied().unwrap_or(0);
        assert!(hb > 0, "no {name} HEARTBEAT");
        let pos = seen
            .counts
            .get(&(sysid, "LOCAL_POSITION_NED"))
            .copied()
            .unwrap_or(0);
        let hz = pos as f64 / vehicle_s;
        assert!(hz >= 4.0, "{name} position at {hz:.1} Hz of vehicle time");
    }
    assert!(
        seen.counts.get(&(255, "HEARTBEAT")).copied().unwrap_or(0) > 0,
        "no tandem HEARTBEAT"
    );
    let phase_texts = seen
        .statustexts
        .iter()
        .filter(|t| t.contains("phase "))
        .count();
    assert!(phase_texts >= m.phases.len(), "{:?}", seen.statustexts);
    for name in ["form_err", "path_err", "ugv_speed", "phase"] {
        assert!(
            seen.named.get(name).copied().unwrap_or(0) > 0,
            "no {name}: {:?}",
            seen.named
        );
    }
    let accepted: Vec<_> = seen
        .acks
        .iter()
        .filter(|(c, r)| {
            *c == apm::MavCmd::MAV_CMD_DO_PAUSE_CONTINUE
                && *r == apm::MavResult::MAV_RESULT_ACCEPTED
        })
        .collect();
    assert_eq!(accepted.len(), 2, "{:?}", seen.acks);
    let g = s.link.and_then(|l| l.gcs).expect("link.gcs");
    assert_eq!(g.endpoints, 2);
    assert_eq!(g.dropped, 0, "{g:?}");
    assert!(
        g.forwarded_to_gcs > 0 && g.latency_p99_ms.is_some(),
        "{g:?}"
    );
    // The control loop kept its period with two ground stations attached.
    let nav: Vec<f64> = rows
        .iter()
        .filter(|(_, p)| *p == tandem::mission::PhaseTag::Navigate)
        .map(|(t, _)| *t)
        .collect();
    let period_s = (nav[nav.len() - 1] - nav[0]) / (nav.len() - 1) as f64;
    let want = m.controller.period_s;
    assert!(
        (period_s / want - 1.0).abs() <= 0.05,
        "control period {period_s:.4} s, mission {want} s"
    );
    eprintln!(
        "ground stations: forwarded {} frames, p50 {:.3} ms, p99 {:.3} ms, dropped {}",
        g.forwarded_to_gcs,
        g.latency_p50_ms.unwrap_or(f64::NAN),
        g.latency_p99_ms.unwrap_or(f64::NAN),
        g.dropped
    );
}
