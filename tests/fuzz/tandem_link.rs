//! Targets: tandem's MAVLink decode path.
//!
//! `link_decode`: byte streams (garbage, the codec's messages with extreme
//! values, any message of the dialect, mutated frames with and without a
//! recomputed CRC) through `MavlinkReader` and `codec::decode`. Property: no
//! panic; a decoded value is finite and within the codec's own limits.
//!
//! `supervisor`: the same frames fed, at chosen moments, on the UGV, UAV or
//! perception link into a supervisor that is flying a mission in lockstep
//! (taking off, on the figure eight, among obstacles), with the real
//! vehicles' telemetry going on around them. Property: no panic; every
//! frame it sends is finite and within the link limits (`flight::check_sent`);
//! what it holds of the vehicles stays finite.

use crate::budget::{self, from_hex, to_hex, Persist, Verdict};
use crate::flight::Flight;
use crate::frames::{self, Chunk};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::error::MessageReadError;
use mavlink::MavlinkReader;
use proptest::prelude::*;
use proptest::sample::select;
use std::sync::LazyLock;
use tandem::link::codec::{
    self, Decoded, MAX_ANGLE_RAD, MAX_LOCAL_POSITION_M, MAX_OBSTACLE_RANGE_M,
};
use tandem::supervisor::LinkId;

/// Messages for the decode targets: mostly the codec's own, also any other.
fn messages() -> BoxedStrategy<apm::MavMessage> {
    prop_oneof![4 => frames::telemetry(), 1 => frames::commands(), 1 => frames::any_message()]
        .boxed()
}

/// System ids: the vehicles' (1, 2), broadcast, a GCS, any.
fn system_ids() -> BoxedStrategy<u8> {
    prop_oneof![4 => select(vec![1u8, 2]), 1 => select(vec![0u8, 255, 3]), 1 => any::<u8>()].boxed()
}

fn finite_within(what: &str, v: f64, limit: f64) -> Result<(), String> {
    if v.is_finite() && v.abs() <= limit {
        Ok(())
    } else {
        Err(format!("decoded {what} = {v} (limit {limit})"))
    }
}

/// A decoded value is finite and within the codec's limits.
fn check_decoded(d: &Decoded) -> Result<(), String> {
    match d {
        Decoded::LocalPosition(p) => {
            for x in p.position_ned.0.iter() {
                finite_within("position", *x, MAX_LOCAL_POSITION_M)?;
            }
            for x in p.velocity_ned.0.iter() {
                finite_within("velocity", *x, codec::MAX_REPORTED_SPEED_MPS)?;
            }
        }
        Decoded::Attitude(a) => {
            finite_within("roll", a.roll_rad, MAX_ANGLE_RAD)?;
            finite_within("pitch", a.pitch_rad, MAX_ANGLE_RAD)?;
            finite_within("yaw", a.yaw_ned.0, std::f64::consts::PI + 1e-9)?;
            finite_within("yaw rate", a.yaw_rate_ned_radps, codec::MAX_BODY_RATE_RADPS)?;
        }
        Decoded::GlobalPosition(g) => {
            finite_within("lat", g.point.lat_deg, 90.0)?;
            finite_within("lon", g.point.lon_deg, 180.0)?;
            finite_within("alt", g.point.alt_m, 3e6)?;
            for x in g.velocity_ned.0.iter() {
                finite_within("velocity", *x, codec::MAX_REPORTED_SPEED_MPS)?;
            }
            if let Some(h) = g.heading_ned {
                finite_within("heading", h.0, std::f64::consts::PI + 1e-9)?;
            }
        }
        Decoded::EkfOrigin(o) | Decoded::Home(o) => {
            finite_within("origin/home lat", o.lat_deg, 90.0)?;
            finite_within("origin/home lon", o.lon_deg, 180.0)?;
        }
        Decoded::Obstacle(o) => {
            finite_within("min_distance", o.min_distance_m, MAX_OBSTACLE_RANGE_M)?;
            finite_within("max_distance", o.max_distance_m, MAX_OBSTACLE_RANGE_M)?;
            let xyz = match o.position {
                codec::ObstaclePosition::BodyFrd(frd) => {
                    [frd.forward_m(), frd.right_m(), frd.down_m()]
                }
                codec::ObstaclePosition::LocalNed(n) => [n.north(), n.east(), n.down()],
            };
            for x in xyz {
                finite_within("obstacle", x, MAX_OBSTACLE_RANGE_M)?;
            }
        }
        Decoded::ObstacleSectors(s) => {
            finite_within("angle offset", s.angle_offset_rad, MAX_ANGLE_RAD)?;
            finite_within("increment", s.increment_rad, MAX_ANGLE_RAD)?;
            if s.increment_rad == 0.0 {
                return Err("sectors of no width".to_string());
            }
            for d in s.distances_m.iter().flatten() {
                finite_within("sector distance", *d, 656.0)?;
            }
        }
        Decoded::LandingTarget(t) => {
            let half_pi = std::f64::consts::FRAC_PI_2;
            finite_within("angle_x", t.angle_x_rad, half_pi)?;
            finite_within("angle_y", t.angle_y_rad, half_pi)?;
            finite_within("distance", t.distance_m, codec::MAX_LANDING_TARGET_RANGE_M)?;
            for x in t.position_body_frd_m.iter().flatten() {
                finite_within("target", *x, codec::MAX_LANDING_TARGET_RANGE_M)?;
            }
        }
        // A name that can be printed and asked for again; a finite value.
        Decoded::ParamValue(p) => {
            if !codec::valid_param_name(&p.name) {
                return Err(format!("decoded parameter name {:?}", p.name));
            }
            finite_within("parameter", p.value.as_f64(), f64::MAX)?;
        }
        Decoded::Heartbeat(_)
        | Decoded::LandedState(_)
        | Decoded::CommandAck(_)
        | Decoded::StatusText(_)
        | Decoded::SysStatus(_)
        | Decoded::EkfStatus(_) => {}
    }
    Ok(())
}

// The runner hands each target `&Input`; the input here is a `Vec`.
#[allow(clippy::ptr_arg)]
pub fn check_stream(chunks: &Vec<Chunk>) -> Verdict {
    let bytes = frames::stream_bytes(chunks);
    let mut reader = MavlinkReader::new(bytes.as_slice());
    let (mut decoded, mut rejected) = (0, 0);
    loop {
        match reader.read_any_message::<apm::MavMessage>() {
            Ok((_, msg)) => match codec::decode(&msg) {
                Ok(Some(d)) => {
                    check_decoded(&d)?;
                    decoded += 1;
                }
                Ok(None) => {}
                Err(e) if e.to_string().is_empty() => return Err("an empty decode error".into()),
                Err(_) => rejected += 1,
            },
            Err(MessageReadError::Parse(_)) => {}
            Err(MessageReadError::Io(_)) => break,
        }
    }
    Ok(match (decoded, rejected) {
        (0, 0) => "nothing for the codec",
        (_, 0) => "decoded",
        (0, _) => "rejected",
        _ => "decoded and rejected",
    })
}

/// Saved byte inputs come back as one raw chunk.
pub const STREAM_PERSIST: Persist<Vec<Chunk>> = Persist {
    ext: "hex",
    save: |chunks| to_hex(&frames::stream_bytes(chunks)).into_bytes(),
    load: |bytes| vec![Chunk::Raw(from_hex(&String::from_utf8_lossy(bytes)))],
};

pub const DECODE_TARGET: &str = "link_decode";

#[test]
fn fuzz_link_decode() {
    let strategy = frames::chunks(messages(), system_ids(), 12);
    let report = budget::run(DECODE_TARGET, strategy, &check_stream, &STREAM_PERSIST);
    report.assert_share_at_least("decoded", 0.1);
    report.assert_share_at_least("decoded and rejected", 0.05);
}

// ---- the supervisor ----------------------------------------------------------

/// Missions flown, and how long after their start the copy is taken (s):
/// taking off, on the figure eight in trajectory mode, and on the thesis
/// lemniscate in velocity mode with obstacles standing.
const STARTS: [(&str, f64); 3] = [
    ("ardupilot_figure_eight.toml", 1.0),
    ("ardupilot_figure_eight.toml", 20.0),
    ("thesis_4_3_2.toml", 50.0),
];

/// The flights, started once (lockstep, ~seconds), copied by every case.
static FLIGHTS: LazyLock<Vec<Flight>> = LazyLock::new(|| {
    STARTS
        .iter()
        .map(|(name, after_s)| {
            let m = crate::common::mission(name);
            let mut f = Flight::new(&m).unwrap_or_else(|e| panic!("{name}: {e}"));
            let started = f
                .run_until(400.0, |f| f.sup.mission_start_s().is_some())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(started, "{name}: the mission did not start: {:?}", f.end);
            f.run_until(*after_s, |_| false)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(
                f.end.is_none(),
                "{name}: the mission ended before the copy: {:?}",
                f.end
            );
            f
        })
        .collect()
});

/// Hostile frames arriving on a link after `wait_steps` physics steps.
#[derive(Debug, Clone)]
pub struct Injection {
    pub wait_steps: u16,
    pub link: LinkId,
    pub chunks: Vec<Chunk>,
}

#[derive(Debug, Clone)]
pub struct SupervisorCase {
    pub flight: usize,
    pub injections: Vec<Injection>,
}

/// Physics steps flown after the last injection (1 s: the stale-telemetry
/// timeout and a few control periods).
const SETTLE_STEPS: usize = 100;

fn injection() -> impl Strategy<Value = Injection> {
    (
        0u16..40,
        select(vec![
            LinkId::Ugv,
            LinkId::Uav,
            LinkId::Perception,
            LinkId::Gcs,
        ]),
        frames::chunks(messages(), system_ids(), 6),
    )
        .prop_map(|(wait_steps, link, chunks)| Injection {
            wait_steps,
            link,
            chunks,
        })
}

pub fn supervisor_case() -> impl Strategy<Value = SupervisorCase> {
    (
        0..STARTS.len(),
        proptest::collection::vec(injection(), 1..8),
    )
        .prop_map(|(flight, injections)| SupervisorCase { flight, injections })
}

pub fn check_supervisor(case: &SupervisorCase) -> Verdict {
    let mut f = FLIGHTS[case.flight % FLIGHTS.len()].clone();
    let mut frames_in = 0;
    for inj in &case.injections {
        for _ in 0..inj.wait_steps {
            f.step()?;
        }
        frames_in += f.feed(inj.link, &frames::stream_bytes(&inj.chunks));
        f.check_views()?;
    }
    for _ in 0..SETTLE_STEPS {
        f.step()?;
    }
    f.check_views()?;
    Ok(match (&f.end, frames_in) {
        (_, 0) => "no frame parsed",
        (Some(_), _) => "run ended",
        (None, _) => "still running",
    })
}

fn link_name(link: LinkId) -> &'static str {
    match link {
        LinkId::Ugv => "ugv",
        LinkId::Uav => "uav",
        LinkId::Perception => "perception",
        LinkId::Gcs => "gcs",
    }
}

/// `flight N`, then one line per injection: `WAIT LINK HEX`.
pub const SUPERVISOR_PERSIST: Persist<SupervisorCase> = Persist {
    ext: "txt",
    save: |case| {
        budget::save_timed_chunks(
            "flight",
            case.flight,
            case.injections.iter().map(|inj| {
                (
                    inj.wait_steps,
                    link_name(inj.link),
                    frames::stream_bytes(&inj.chunks),
                )
            }),
        )
    },
    load: |bytes| {
        let (flight, chunks) = budget::load_timed_chunks(bytes, "flight");
        let injections = chunks
            .into_iter()
            .map(|(wait_steps, link, bytes)| Injection {
                wait_steps,
                link: match link.as_str() {
                    "ugv" => LinkId::Ugv,
                    "uav" => LinkId::Uav,
                    "perception" => LinkId::Perception,
                    "gcs" => LinkId::Gcs,
                    other => panic!("unknown link {other:?}"),
                },
                chunks: vec![Chunk::Raw(bytes)],
            })
            .collect();
        SupervisorCase { flight, injections }
    },
};

pub const SUPERVISOR_TARGET: &str = "supervisor";

#[test]
fn fuzz_supervisor_in_flight() {
    let report = budget::run(
        SUPERVISOR_TARGET,
        supervisor_case(),
        &check_supervisor,
        &SUPERVISOR_PERSIST,
    );
    // Hostile frames must reach decisions (a mode change, a disarm, an
    // implausible jump end the run) without always ending it.
    report.assert_share_at_least("still running", 0.2);
    report.assert_share_at_least("run ended", 0.005);
}

/// GIVEN the decode corpus (`tests/fuzz_regressions/link_decode/`: NaN and
/// out-of-range positions among good ones, sectors of no width, a landing
/// target at infinity, a position beyond the poles, and what fuzzing saved)
/// WHEN each is replayed THEN the property holds, and each reached the
/// codec and was refused there, in part at least.
#[test]
fn saved_link_decode_inputs_still_pass() {
    let replayed = budget::replay(DECODE_TARGET, &check_stream, &STREAM_PERSIST);
    eprintln!("replayed {} decode inputs: {replayed:?}", replayed.len());
    for (file, class) in &replayed {
        assert!(
            matches!(*class, "rejected" | "decoded and rejected"),
            "{file}: {class}"
        );
    }
}

/// GIVEN the supervisor corpus (`tests/fuzz_regressions/supervisor/`: a
/// NaN then a 1000 m jump of the UAV on the figure eight, obstacles at
/// 1e30 m and sectors of no width among the lemniscate's obstacles, the
/// UAV switched to LOITER on the figure eight, and what fuzzing saved) WHEN
/// each is replayed THEN the property holds, every input's frames were
/// parsed, and they reached decisions: some end the run, some do not.
#[test]
fn saved_supervisor_inputs_still_pass() {
    let replayed = budget::replay(SUPERVISOR_TARGET, &check_supervisor, &SUPERVISOR_PERSIST);
    eprintln!(
        "replayed {} supervisor inputs: {replayed:?}",
        replayed.len()
    );
    let classes: Vec<&str> = replayed.iter().map(|(_, c)| *c).collect();
    assert!(!classes.contains(&"no frame parsed"), "{replayed:?}");
    assert!(
        classes.contains(&"run ended") && classes.contains(&"still running"),
        "{replayed:?}"
    );
}
