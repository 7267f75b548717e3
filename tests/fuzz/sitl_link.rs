//! Target: tandem-sitl's MAVLink decode path — a datagram through the
//! server's own `server::decode` into `Sim::receive`, as the UDP server
//! hands it over — then the physics stepped.
//!
//! Inputs: datagrams of hostile ground-station traffic (SET_POSITION_TARGET
//! with NaN, infinities, 1e30 and any type mask and frame; COMMAND_LONG and
//! COMMAND_INT with extreme parameters; SET_MODE with unknown modes;
//! REQUEST_DATA_STREAM with extreme rates), any message of the dialect, mutated
//! frames and garbage, to either vehicle, cold (disarmed, no EKF origin) or
//! flying (both armed in GUIDED, the copter in the air).
//!
//! Property: no panic; the vehicles' state stays finite through every
//! physics step; everything they send can be written as a frame, with finite
//! positions and attitudes.

use crate::budget::{self, Persist, Verdict};
use crate::frames::{self, Chunk};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use proptest::prelude::*;
use proptest::sample::select;
use std::sync::LazyLock;
use tandem_sitl::config::{SimConfig, VehicleId, PHYSICS_STEP_S};
use tandem_sitl::physics::LandedState;
use tandem_sitl::server;
use tandem_sitl::vehicle::Sim;

const GCS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 190,
    sequence: 0,
};

fn command(sim: &mut Sim, v: VehicleId, command: apm::MavCmd, p: [f32; 7]) {
    let msg = frames::command_long(command, p, sim.system_id(v), 0);
    sim.receive(v, &GCS, &msg);
}

fn steps(sim: &mut Sim, seconds: f64) {
    for _ in 0..(seconds / PHYSICS_STEP_S).round() as usize {
        sim.step(PHYSICS_STEP_S);
        sim.drain(VehicleId::Ugv);
        sim.drain(VehicleId::Uav);
        sim.drain_companion();
    }
}

/// Cold (just booted) and flying (both armed in GUIDED, the copter up 2 m,
/// the rover driving).
static SIMS: LazyLock<Vec<Sim>> = LazyLock::new(|| {
    use apm::MavCmd::*;
    let cold = Sim::new(&SimConfig::default()).expect("the default SITL");
    let mut sim = cold.clone();
    steps(&mut sim, 3.0);
    for (v, guided) in [(VehicleId::Ugv, 15.0), (VehicleId::Uav, 4.0)] {
        command(
            &mut sim,
            v,
            MAV_CMD_DO_SET_MODE,
            [1.0, guided, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        command(
            &mut sim,
            v,
            MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }
    command(
        &mut sim,
        VehicleId::Uav,
        MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0],
    );
    steps(&mut sim, 8.0);
    let drive =
        apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx: 0.3,
            yaw_rate: 0.1,
            type_mask: apm::PositionTargetTypemask::from_bits_truncate(1511),
            target_system: sim.system_id(VehicleId::Ugv),
            target_component: 1,
            #[allow(deprecated)]
            coordinate_frame: apm::MavFrame::MAV_FRAME_BODY_NED,
            ..Default::default()
        });
    sim.receive(VehicleId::Ugv, &GCS, &drive);
    steps(&mut sim, 1.0);
    let copter = sim.world().copter().state;
    assert!(
        copter.armed
            && copter.landed_state == LandedState::InAir
            && sim.world().rover().state.speed_mps > 0.1,
        "the flying SITL is not flying: {copter:?}"
    );
    vec![cold, sim]
});

#[derive(Debug, Clone)]
pub struct Datagram {
    pub wait_steps: u16,
    pub vehicle: VehicleId,
    pub chunks: Vec<Chunk>,
}

#[derive(Debug, Clone)]
pub struct SitlCase {
    pub sim: usize,
    pub datagrams: Vec<Datagram>,
}

/// Physics steps after the last datagram (3 s: GUID_TIMEOUT included).
const SETTLE_STEPS: usize = 300;

fn messages() -> BoxedStrategy<apm::MavMessage> {
    prop_oneof![5 => frames::commands(), 1 => frames::telemetry(), 1 => frames::any_message()]
        .boxed()
}

pub fn sitl_case() -> impl Strategy<Value = SitlCase> {
    let senders = prop_oneof![3 => Just(255u8), 1 => any::<u8>()].boxed();
    let datagram = (
        0u16..50,
        select(vec![VehicleId::Ugv, VehicleId::Uav]),
        frames::chunks(messages(), senders, 5),
    )
        .prop_map(|(wait_steps, vehicle, chunks)| Datagram {
            wait_steps,
            vehicle,
            chunks,
        });
    (0..2usize, proptest::collection::vec(datagram, 1..10))
        .prop_map(|(sim, datagrams)| SitlCase { sim, datagrams })
}

fn finite(what: &str, values: &[f64]) -> Result<(), String> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(format!("{what} = {v} in {values:?}")),
        None => Ok(()),
    }
}

fn check_state(sim: &Sim) -> Result<(), String> {
    let r = sim.world().rover().state;
    finite(
        "rover state",
        &[
            r.pos_m.x,
            r.pos_m.y,
            r.yaw_rad,
            r.speed_mps,
            r.turn_rate_radps,
        ],
    )?;
    let c = sim.world().copter().state;
    finite(
        "copter state",
        &[
            c.pos_m.x,
            c.pos_m.y,
            c.pos_m.z,
            c.vel_mps.x,
            c.vel_mps.y,
            c.vel_mps.z,
            c.yaw_rad,
            c.yaw_rate_radps,
        ],
    )
}

/// What the vehicles send can be framed, with finite positions and attitudes.
fn check_outbox(sim: &mut Sim) -> Result<(), String> {
    let mut out = sim.drain(VehicleId::Ugv);
    out.extend(sim.drain(VehicleId::Uav));
    out.extend(sim.drain_companion());
    for msg in &out {
        let mut bytes = Vec::new();
        mavlink::write_v2_msg(&mut bytes, GCS, msg)
            .map_err(|e| format!("cannot frame {msg:?}: {e}"))?;
        match msg {
            apm::MavMessage::LOCAL_POSITION_NED(p) => finite(
                "LOCAL_POSITION_NED",
                &[p.x, p.y, p.z, p.vx, p.vy, p.vz].map(f64::from),
            )?,
            apm::MavMessage::ATTITUDE(a) => {
                finite("ATTITUDE", &[a.yaw, a.yawspeed].map(f64::from))?
            }
            apm::MavMessage::OBSTACLE_DISTANCE_3D(o) => {
                finite("OBSTACLE_DISTANCE_3D", &[o.x, o.y, o.z].map(f64::from))?
            }
            _ => {}
        }
    }
    Ok(())
}

fn step_checked(sim: &mut Sim) -> Result<(), String> {
    sim.step(PHYSICS_STEP_S);
    check_state(sim)?;
    check_outbox(sim)
}

pub fn check(case: &SitlCase) -> Verdict {
    let mut sim = SIMS[case.sim % SIMS.len()].clone();
    let mut frames_in = 0;
    for d in &case.datagrams {
        for _ in 0..d.wait_steps {
            step_checked(&mut sim)?;
        }
        let (frames, _decode_errors) = server::decode(&frames::stream_bytes(&d.chunks));
        frames_in += frames.len();
        for (header, msg) in &frames {
            sim.receive(d.vehicle, header, msg);
        }
        check_outbox(&mut sim)?;
    }
    for _ in 0..SETTLE_STEPS {
        step_checked(&mut sim)?;
    }
    let handled = sim.counters(VehicleId::Ugv).messages_handled
        + sim.counters(VehicleId::Uav).messages_handled;
    Ok(match (frames_in, handled) {
        (0, _) => "no frame decoded",
        (_, 0) => "decoded, none addressed to a vehicle",
        _ => "handled",
    })
}

fn vehicle_name(v: VehicleId) -> &'static str {
    match v {
        VehicleId::Ugv => "ugv",
        VehicleId::Uav => "uav",
    }
}

/// `sim N`, then one line per datagram: `WAIT VEHICLE HEX`.
pub const PERSIST: Persist<SitlCase> = Persist {
    ext: "txt",
    save: |case| {
        budget::save_timed_chunks(
            "sim",
            case.sim,
            case.datagrams.iter().map(|d| {
                (
                    d.wait_steps,
                    vehicle_name(d.vehicle),
                    frames::stream_bytes(&d.chunks),
                )
            }),
        )
    },
    load: |bytes| {
        let (sim, chunks) = budget::load_timed_chunks(bytes, "sim");
        let datagrams = chunks
            .into_iter()
            .map(|(wait_steps, vehicle, bytes)| Datagram {
                wait_steps,
                vehicle: match vehicle.as_str() {
                    "ugv" => VehicleId::Ugv,
                    "uav" => VehicleId::Uav,
                    other => panic!("unknown vehicle {other:?}"),
                },
                chunks: vec![Chunk::Raw(bytes)],
            })
            .collect();
        SitlCase { sim, datagrams }
    },
};

pub const TARGET: &str = "sitl";

#[test]
fn fuzz_sitl_datagrams() {
    let report = budget::run(TARGET, sitl_case(), &check, &PERSIST);
    report.assert_share_at_least("handled", 0.5);
}

/// GIVEN the corpus (`tests/fuzz_regressions/sitl/`: NaN, infinite and
/// huge setpoints and take-offs to the flying vehicles, an unknown mode, a
/// NaN arm and a stream flood to the cold copter, and what fuzzing saved)
/// WHEN each input is replayed THEN the property holds, and each reached a
/// vehicle (an input that decodes to nothing tests nothing).
#[test]
fn saved_sitl_inputs_still_pass() {
    let replayed = budget::replay(TARGET, &check, &PERSIST);
    eprintln!("replayed {} sitl inputs: {replayed:?}", replayed.len());
    for (file, class) in &replayed {
        assert_eq!(*class, "handled", "{file} reached no vehicle");
    }
}

/// Datagrams sent to the UDP server by the test below.
const UDP_DATAGRAMS: u64 = 2000;

#[test]
fn the_udp_server_survives_hostile_datagrams() {
    // GIVEN tandem-sitl's UDP server on free ports, at 5x
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("a runtime");
    let sitl = rt
        .block_on(tandem_sitl::server::Sitl::start(
            tandem_sitl::config::SitlConfig {
                speedup: 5.0,
                ..Default::default()
            },
        ))
        .expect("the server starts");
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("a socket");
    socket
        .set_read_timeout(Some(std::time::Duration::from_millis(500)))
        .expect("a timeout");
    // WHEN the target's hostile datagrams arrive on both sockets (paced, so
    // the loopback does not drop them)
    let cases = budget::sample(&sitl_case(), budget::fnv1a(b"udp"), UDP_DATAGRAMS / 4);
    let datagrams: Vec<Datagram> = cases
        .into_iter()
        .flat_map(|c| c.datagrams)
        .take(UDP_DATAGRAMS as usize)
        .collect();
    for (i, d) in datagrams.iter().enumerate() {
        let to = match d.vehicle {
            VehicleId::Ugv => sitl.ugv_addr,
            VehicleId::Uav => sitl.uav_addr,
        };
        socket
            .send_to(&frames::stream_bytes(&d.chunks), to)
            .expect("sent");
        if i % 20 == 19 {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }
    // THEN it counts every one (waited for, as the server reads them),
    // still answers with HEARTBEATs, and its vehicles are where finite
    // numbers say
    let counted = || {
        let stats = sitl.stats();
        stats.ugv.datagrams_in + stats.uav.datagrams_in
    };
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while counted() < datagrams.len() as u64 && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let stats = sitl.stats();
    assert_eq!(
        stats.ugv.datagrams_in + stats.uav.datagrams_in,
        datagrams.len() as u64,
        "{stats:?}"
    );
    assert!(
        stats.ugv.frames_in + stats.uav.frames_in > datagrams.len() as u64 / 2,
        "{stats:?}"
    );
    let p = [
        stats.ugv_pos_m[0],
        stats.ugv_pos_m[1],
        stats.uav_pos_m[0],
        stats.uav_pos_m[1],
        stats.uav_pos_m[2],
    ];
    assert!(p.iter().all(|x| x.is_finite()), "{stats:?}");
    let mut buf = [0u8; 2048];
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    let mut heartbeat = false;
    while !heartbeat && std::time::Instant::now() < deadline {
        if let Ok(n) = socket.recv(&mut buf) {
            heartbeat = server::decode(&buf[..n])
                .0
                .iter()
                .any(|(_, m)| matches!(m, apm::MavMessage::HEARTBEAT(_)));
        }
    }
    assert!(
        heartbeat,
        "no HEARTBEAT after the hostile datagrams: {stats:?}"
    );
    rt.block_on(sitl.shutdown());
}
