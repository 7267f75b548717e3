//! Hostile input against the decode path and the supervisor.
//!
//! Garbage (random bytes, truncated frames, bad CRCs, frames from unknown
//! system ids, valid frames with NaN or absurd values, valid-CRC frames with
//! bad enum values) goes through `mavlink::MavlinkReader` on a byte buffer
//! and from there into the sans-IO supervisor, as the runner feeds it.
//! Nothing may panic, the supervisor's view must never hold a NaN or absurd
//! value, and the counters count. (The command protocol — retries, refusals,
//! IN_PROGRESS, the mode-change wait — is tested beside the code, in
//! `supervisor::commands`.)

use mavlink::dialects::ardupilotmega as apm;
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader, MessageData};
use proptest::prelude::*;
use tandem::executor::outcome::Vehicle;
use tandem::link::codec::{self, Decoded};
use tandem::supervisor::{Input, LinkId, Supervisor, SupervisorConfig};

mod common;

const VEHICLE_SYSID: u8 = 1;

fn frame(system_id: u8, msg: &apm::MavMessage) -> Vec<u8> {
    let mut out = Vec::new();
    let header = MavHeader {
        system_id: u32::from(system_id),
        component_id: 1,
        sequence: 0,
    };
    mavlink::write_v2_msg(&mut out, header, msg).expect("writing to a Vec cannot fail");
    out
}

fn heartbeat(mavtype: apm::MavType, custom_mode: u32, armed: bool) -> apm::MavMessage {
    let mut base_mode = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base_mode |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode,
        mavtype,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode,
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn local_position(x: f32, y: f32, z: f32) -> apm::MavMessage {
    apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
        time_boot_ms: 1000,
        x,
        y,
        z,
        vx: 0.1,
        vy: 0.0,
        vz: 0.0,
    })
}

/// A HEARTBEAT frame whose MAV_TYPE byte is 200 (no such type) with a
/// correct CRC: rust-mavlink reports it as a parse error.
fn heartbeat_with_bad_enum(system_id: u8) -> Vec<u8> {
    let mut f = frame(
        system_id,
        &heartbeat(apm::MavType::MAV_TYPE_GROUND_ROVER, 15, false),
    );
    const HEADER_LEN: usize = 10;
    let payload_len = usize::from(f[1]);
    f[HEADER_LEN + 4] = 200; // custom_mode is 4 bytes, then type
    let crc = mavlink::calculate_crc(
        &f[1..HEADER_LEN + payload_len],
        apm::HEARTBEAT_DATA::EXTRA_CRC,
    );
    let crc_at = HEADER_LEN + payload_len;
    f[crc_at..crc_at + 2].copy_from_slice(&crc.to_le_bytes());
    f
}

/// Deterministic pseudo-random bytes (xorshift), so a failure replays.
fn random_bytes(seed: u64, len: usize) -> Vec<u8> {
    let mut s = seed.max(1);
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

/// Feeds every frame `bytes` hold into a supervisor as the UGV's link.
fn feed(sup: &mut Supervisor, bytes: &[u8], t_s: f64) {
    let mut reader = MavlinkReader::new(bytes);
    for _ in 0..4096 {
        match reader.read_any_message::<apm::MavMessage>() {
            Ok((header, msg)) => sup.handle(
                t_s,
                Input::Frame {
                    link: LinkId::Ugv,
                    header: &header,
                    msg: &msg,
                },
            ),
            Err(MessageReadError::Parse(_)) => {
                sup.handle(t_s, Input::Undecodable { link: LinkId::Ugv })
            }
            Err(MessageReadError::Io(_)) => break,
        }
    }
}

#[test]
fn garbage_is_counted_and_never_reaches_the_supervisor_view() {
    // GIVEN a supervisor for a mission whose UGV is system 1
    let m = common::mission("thesis_4_1_1_vmax065.toml");
    assert_eq!(m.ugv.system_id, VEHICLE_SYSID);
    let mut sup = Supervisor::new(m, SupervisorConfig::default());
    let good = frame(VEHICLE_SYSID, &local_position(1.0, 2.0, -0.5));
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0xFF;
    // WHEN it receives every kind of garbage, then a good frame
    let mut stream = Vec::new();
    for seed in 1..=20 {
        stream.extend(random_bytes(seed, 120));
    }
    stream.extend(&good[..good.len() / 2]);
    stream.extend(&bad_crc);
    stream.extend(frame(42, &local_position(999.0, 999.0, 0.0)));
    stream.extend(frame(VEHICLE_SYSID, &local_position(f32::NAN, 0.0, 0.0)));
    stream.extend(frame(VEHICLE_SYSID, &local_position(0.0, 3.0e9, 0.0)));
    stream.extend(frame(
        VEHICLE_SYSID,
        &apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            yaw: f32::INFINITY,
            ..apm::ATTITUDE_DATA::DEFAULT
        }),
    ));
    stream.extend(heartbeat_with_bad_enum(VEHICLE_SYSID));
    // The truncated frame's claimed length may swallow what follows: send
    // the good frame a few times, as a vehicle streaming it would.
    for _ in 0..4 {
        stream.extend(&good);
    }
    feed(&mut sup, &stream, 1.0);
    // THEN the good position is there, the rest was dropped and counted
    let v = sup.view(Vehicle::Ugv);
    let p = v
        .local_position
        .expect("the good position")
        .value
        .position_ned;
    assert_eq!((p.north(), p.east(), p.down()), (1.0, 2.0, -0.5));
    assert!(v.attitude.is_none(), "an infinite yaw must not be stored");
    let c = v.counters;
    assert!(c.foreign >= 1, "{c:?}");
    assert!(c.rejected_values >= 3, "{c:?}");
    assert!(c.undecodable >= 1, "{c:?}");
    assert!(c.received >= c.accepted + 4, "{c:?}");
}

#[test]
fn byte_buffer_garbage_resyncs_and_decodes_only_sane_values() {
    // GIVEN a byte stream mixing garbage and frames
    let good = frame(VEHICLE_SYSID, &local_position(4.0, 5.0, -1.0));
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0x55;
    let mut stream = Vec::new();
    stream.extend(random_bytes(7, 300));
    stream.extend(&good);
    stream.extend(&good[..good.len() - 5]); // truncated
    stream.extend(&good);
    stream.extend(&bad_crc);
    stream.extend(frame(VEHICLE_SYSID, &local_position(f32::NAN, 0.0, 0.0)));
    stream.extend(heartbeat_with_bad_enum(VEHICLE_SYSID));
    stream.extend(frame(VEHICLE_SYSID, &local_position(0.0, -1.0e12, 0.0)));
    stream.extend(&good);
    stream.extend(random_bytes(8, 50));

    // WHEN it is read frame by frame and decoded
    let mut reader = MavlinkReader::new(stream.as_slice());
    let (mut sane, mut rejected, mut parse_errors) = (0, 0, 0);
    for _ in 0..1000 {
        match reader.read_any_message::<apm::MavMessage>() {
            Ok((_, msg)) => match codec::decode(&msg) {
                Ok(Some(Decoded::LocalPosition(p))) => {
                    assert_eq!(p.position_ned.north(), 4.0);
                    sane += 1;
                }
                Ok(other) => panic!("unexpected message {other:?}"),
                Err(_) => rejected += 1,
            },
            Err(MessageReadError::Parse(_)) => parse_errors += 1,
            Err(MessageReadError::Io(_)) => break,
        }
    }

    // THEN the truncated frame may take the next good one with it (its
    // claimed length reaches into it), but the stream resynchronises.
    assert!((2..=3).contains(&sane), "decoded {sane} good frames");
    assert_eq!(rejected, 2, "NaN and 1e12 m positions are rejected");
    assert_eq!(parse_errors, 1, "the bad-enum heartbeat is a parse error");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn random_streams_never_panic_or_decode_nan(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let mut reader = MavlinkReader::new(bytes.as_slice());
        for _ in 0..2048 {
            match reader.read_any_message::<apm::MavMessage>() {
                Ok((_, msg)) => {
                    if let Ok(Some(Decoded::LocalPosition(p))) = codec::decode(&msg) {
                        prop_assert!(p.position_ned.is_finite());
                    }
                }
                Err(MessageReadError::Parse(_)) => {}
                Err(MessageReadError::Io(_)) => break,
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Whatever arrives, the supervisor does not panic, and whatever it
    /// sends is a well-formed frame.
    #[test]
    fn random_streams_never_panic_the_supervisor(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let m = common::mission("thesis_4_1_1_vmax065.toml");
        let mut sup = Supervisor::new(m, SupervisorConfig::default());
        feed(&mut sup, &bytes, 0.5);
        sup.handle(1.0, Input::Tick);
        while let Some(a) = sup.poll_action() {
            if let tandem::supervisor::Action::Send { msg, .. } = a {
                let mut out = Vec::new();
                prop_assert!(mavlink::write_v2_msg(&mut out, MavHeader::default(), &msg).is_ok());
            }
        }
    }
}
