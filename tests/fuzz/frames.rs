//! MAVLink inputs for the decode-path targets of both crates: messages with
//! extreme field values, any message of the dialect, frames (MAVLink 1 and
//! 2) mutated byte by byte with the CRC recomputed or not, truncated,
//! re-lengthened, and garbage between them.

// ArduPilot still takes the superseded SET_MODE and REQUEST_DATA_STREAM
// (tandem-sitl serves them): hostile traffic includes them.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MavHeader, Message};
use proptest::prelude::*;
use proptest::sample::select;
use std::sync::LazyLock;

/// A COMMAND_LONG to component 1 of `target_system`, parameters 1–7 `p`.
pub fn command_long(
    command: apm::MavCmd,
    p: [f32; 7],
    target_system: u8,
    confirmation: u8,
) -> apm::MavMessage {
    let [param1, param2, param3, param4, param5, param6, param7] = p;
    apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system,
        target_component: 1,
        confirmation,
    })
}

/// Floats that break naive code.
pub const EXTREME_F32: [f32; 16] = [
    0.0,
    -0.0,
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MAX,
    f32::MIN,
    f32::MIN_POSITIVE,
    1e-45,
    1e30,
    -1e30,
    1e6,
    -1e6,
    21196.0,
    2989.0,
    -1.0,
];

pub fn extreme_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => select(EXTREME_F32.to_vec()),
        1 => any::<f32>(),
        3 => -20.0..20.0f32,
    ]
}

fn extreme_u32() -> impl Strategy<Value = u32> {
    prop_oneof![
        select(vec![0u32, 1, 4, 9, 15, 17, u32::MAX, 1 << 31]),
        any::<u32>()
    ]
}

fn extreme_i32() -> impl Strategy<Value = i32> {
    prop_oneof![
        select(vec![
            0i32,
            1,
            -1,
            i32::MAX,
            i32::MIN,
            900_000_000,
            -900_000_000,
            1_800_000_000
        ]),
        any::<i32>(),
        -400_000_000..-300_000_000i32,
    ]
}

fn extreme_u16() -> impl Strategy<Value = u16> {
    prop_oneof![
        select(vec![0u16, 1, 35_999, 36_000, u16::MAX, u16::MAX - 1]),
        any::<u16>()
    ]
}

fn extreme_i16() -> impl Strategy<Value = i16> {
    prop_oneof![select(vec![0i16, i16::MAX, i16::MIN, -1]), any::<i16>()]
}

fn mav_frame() -> impl Strategy<Value = apm::MavFrame> {
    #[allow(deprecated)]
    let frames = vec![
        apm::MavFrame::MAV_FRAME_BODY_FRD,
        apm::MavFrame::MAV_FRAME_LOCAL_NED,
        apm::MavFrame::MAV_FRAME_GLOBAL,
        apm::MavFrame::MAV_FRAME_BODY_NED,
        apm::MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
        apm::MavFrame::MAV_FRAME_BODY_OFFSET_NED,
        apm::MavFrame::MAV_FRAME_LOCAL_ENU,
        apm::MavFrame::MAV_FRAME_MISSION,
    ];
    select(frames)
}

fn mav_cmd() -> impl Strategy<Value = apm::MavCmd> {
    select(vec![
        apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        apm::MavCmd::MAV_CMD_NAV_TAKEOFF,
        apm::MavCmd::MAV_CMD_DO_SET_MODE,
        apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
        apm::MavCmd::MAV_CMD_NAV_LAND,
        apm::MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
        apm::MavCmd::MAV_CMD_DO_SET_SERVO,
        apm::MavCmd::MAV_CMD_DO_REPOSITION,
    ])
}

fn mav_result() -> impl Strategy<Value = apm::MavResult> {
    select(vec![
        apm::MavResult::MAV_RESULT_ACCEPTED,
        apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        apm::MavResult::MAV_RESULT_DENIED,
        apm::MavResult::MAV_RESULT_UNSUPPORTED,
        apm::MavResult::MAV_RESULT_FAILED,
        apm::MavResult::MAV_RESULT_IN_PROGRESS,
        apm::MavResult::MAV_RESULT_CANCELLED,
    ])
}

fn text50() -> impl Strategy<Value = [u8; 50]> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 50),
        select(vec![
            "PreArm: Need Position Estimate",
            "\x1b[2J\x1b[31mArm: Gyros inconsistent\x1b[0m",
            "EKF3 IMU0 origin set",
            "\u{202e}\u{0}hidden",
        ])
        .prop_map(|s| s.as_bytes().to_vec()),
    ]
    .prop_map(|bytes| {
        let mut out = [0u8; 50];
        let n = bytes.len().min(50);
        out[..n].copy_from_slice(&bytes[..n]);
        out
    })
}

/// The messages tandem's codec decodes, with extreme field values.
pub fn telemetry() -> BoxedStrategy<apm::MavMessage> {
    use apm::MavMessage as M;
    let f = extreme_f32;
    prop_oneof![
        (
            extreme_u32(),
            select(vec![
                apm::MavType::MAV_TYPE_GROUND_ROVER,
                apm::MavType::MAV_TYPE_QUADROTOR,
                apm::MavType::MAV_TYPE_GCS,
                apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                apm::MavType::MAV_TYPE_FIXED_WING,
                apm::MavType::MAV_TYPE_HEXAROTOR,
            ]),
            select(vec![
                apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                apm::MavAutopilot::MAV_AUTOPILOT_PX4,
                apm::MavAutopilot::MAV_AUTOPILOT_GENERIC,
            ]),
            any::<u8>(),
        )
            .prop_map(|(custom_mode, mavtype, autopilot, base)| M::HEARTBEAT(
                apm::HEARTBEAT_DATA {
                    custom_mode,
                    mavtype,
                    autopilot,
                    base_mode: apm::MavModeFlag::from_bits_truncate(base),
                    system_status: apm::MavState::MAV_STATE_ACTIVE,
                    mavlink_version: 3,
                }
            )),
        (any::<u32>(), [f(), f(), f(), f(), f(), f()]).prop_map(|(t, v)| M::LOCAL_POSITION_NED(
            apm::LOCAL_POSITION_NED_DATA {
                time_boot_ms: t,
                x: v[0],
                y: v[1],
                z: v[2],
                vx: v[3],
                vy: v[4],
                vz: v[5]
            }
        )),
        (any::<u32>(), [f(), f(), f(), f(), f(), f()]).prop_map(|(t, v)| M::ATTITUDE(
            apm::ATTITUDE_DATA {
                time_boot_ms: t,
                roll: v[0],
                pitch: v[1],
                yaw: v[2],
                rollspeed: v[3],
                pitchspeed: v[4],
                yawspeed: v[5]
            }
        )),
        (
            [extreme_i32(), extreme_i32(), extreme_i32(), extreme_i32()],
            [extreme_i16(), extreme_i16(), extreme_i16()],
            extreme_u16()
        )
            .prop_map(|(p, v, hdg)| M::GLOBAL_POSITION_INT(
                apm::GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: 1000,
                    lat: p[0],
                    lon: p[1],
                    alt: p[2],
                    relative_alt: p[3],
                    vx: v[0],
                    vy: v[1],
                    vz: v[2],
                    hdg,
                }
            )),
        [extreme_i32(), extreme_i32(), extreme_i32()].prop_map(|p| M::GPS_GLOBAL_ORIGIN(
            apm::GPS_GLOBAL_ORIGIN_DATA {
                latitude: p[0],
                longitude: p[1],
                altitude: p[2],
                time_usec: 0
            }
        )),
        select(vec![
            apm::MavLandedState::MAV_LANDED_STATE_UNDEFINED,
            apm::MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            apm::MavLandedState::MAV_LANDED_STATE_IN_AIR,
            apm::MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            apm::MavLandedState::MAV_LANDED_STATE_LANDING,
        ])
        .prop_map(
            |landed_state| M::EXTENDED_SYS_STATE(apm::EXTENDED_SYS_STATE_DATA {
                vtol_state: apm::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state,
            })
        ),
        (any::<u32>(), any::<u32>()).prop_map(|(present, health)| M::SYS_STATUS(
            apm::SYS_STATUS_DATA {
                onboard_control_sensors_present: apm::MavSysStatusSensor::from_bits_truncate(
                    present
                ),
                onboard_control_sensors_health: apm::MavSysStatusSensor::from_bits_truncate(health),
                ..Default::default()
            }
        )),
        (mav_cmd(), mav_result(), any::<u8>(), any::<u8>()).prop_map(
            |(command, result, progress, target_system)| {
                M::COMMAND_ACK(apm::COMMAND_ACK_DATA {
                    command,
                    result,
                    progress,
                    result_param2: 0,
                    target_system,
                    target_component: 0,
                })
            }
        ),
        (text50(), any::<u16>(), any::<u8>()).prop_map(|(text, id, chunk_seq)| M::STATUSTEXT(
            apm::STATUSTEXT_DATA {
                severity: apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                text: text.into(),
                id,
                chunk_seq,
            }
        )),
        (
            proptest::collection::vec(extreme_u16(), 72),
            [extreme_u16(), extreme_u16()],
            any::<u8>(),
            [f(), f()],
            mav_frame()
        )
            .prop_map(|(d, range, increment, angles, frame)| {
                let mut distances = [0u16; 72];
                distances.copy_from_slice(&d);
                M::OBSTACLE_DISTANCE(apm::OBSTACLE_DISTANCE_DATA {
                    distances,
                    min_distance: range[0],
                    max_distance: range[1],
                    increment,
                    increment_f: angles[0],
                    angle_offset: angles[1],
                    frame,
                    ..Default::default()
                })
            }),
        ([f(), f(), f(), f(), f()], any::<u16>(), mav_frame()).prop_map(
            |(v, obstacle_id, frame)| {
                M::OBSTACLE_DISTANCE_3D(apm::OBSTACLE_DISTANCE_3D_DATA {
                    time_boot_ms: 1000,
                    x: v[0],
                    y: v[1],
                    z: v[2],
                    min_distance: v[3],
                    max_distance: v[4],
                    obstacle_id,
                    frame,
                    ..Default::default()
                })
            }
        ),
        any::<u16>().prop_map(|flags| M::EKF_STATUS_REPORT(apm::EKF_STATUS_REPORT_DATA {
            flags: apm::EkfStatusFlags::from_bits_truncate(flags),
            ..Default::default()
        })),
    ]
    .boxed()
}

/// Target systems a command may name: broadcast, the vehicles, another one.
fn target_system() -> impl Strategy<Value = u8> {
    prop_oneof![3 => select(vec![0u8, 1, 2]), 1 => any::<u8>()]
}

/// What a ground station sends a vehicle, with extreme values: setpoints,
/// commands, mode changes, stream requests.
pub fn commands() -> BoxedStrategy<apm::MavMessage> {
    use apm::MavMessage as M;
    let f = extreme_f32;
    prop_oneof![
        (
            [f(), f(), f(), f(), f(), f(), f(), f(), f(), f(), f()],
            prop_oneof![
                select(vec![0u16, 1479, 1511, 3576, 3527, 4095, 0b111_111_000, 512]),
                any::<u16>()
            ],
            mav_frame(),
            target_system(),
        )
            .prop_map(|(v, mask, coordinate_frame, target_system)| {
                M::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms: 0,
                    x: v[0],
                    y: v[1],
                    z: v[2],
                    vx: v[3],
                    vy: v[4],
                    vz: v[5],
                    afx: v[6],
                    afy: v[7],
                    afz: v[8],
                    yaw: v[9],
                    yaw_rate: v[10],
                    type_mask: apm::PositionTargetTypemask::from_bits_truncate(mask),
                    target_system,
                    target_component: 1,
                    coordinate_frame,
                })
            }),
        (
            mav_cmd(),
            [f(), f(), f(), f(), f(), f(), f()],
            target_system(),
            any::<u8>()
        )
            .prop_map(|(command, p, target_system, confirmation)| command_long(
                command,
                p,
                target_system,
                confirmation
            )),
        (
            mav_cmd(),
            [f(), f(), f(), f(), f()],
            [extreme_i32(), extreme_i32()],
            target_system(),
            mav_frame()
        )
            .prop_map(|(command, p, xy, target_system, frame)| M::COMMAND_INT(
                apm::COMMAND_INT_DATA {
                    param1: p[0],
                    param2: p[1],
                    param3: p[2],
                    param4: p[3],
                    x: xy[0],
                    y: xy[1],
                    z: p[4],
                    command,
                    target_system,
                    target_component: 1,
                    frame,
                    current: 0,
                    autocontinue: 0,
                }
            )),
        (extreme_u32(), target_system(), any::<u8>()).prop_map(
            |(custom_mode, target_system, base)| {
                M::SET_MODE(apm::SET_MODE_DATA {
                    custom_mode,
                    target_system,
                    base_mode: apm::MavModeFlag::from_bits_truncate(base),
                })
            }
        ),
        (
            extreme_u16(),
            target_system(),
            select(vec![
                apm::MavDataStream::MAV_DATA_STREAM_ALL,
                apm::MavDataStream::MAV_DATA_STREAM_POSITION,
                apm::MavDataStream::MAV_DATA_STREAM_EXTRA1,
                apm::MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS,
                apm::MavDataStream::MAV_DATA_STREAM_RAW_SENSORS,
            ]),
            any::<u8>()
        )
            .prop_map(
                |(req_message_rate, target_system, req_stream_id, start_stop)| {
                    M::REQUEST_DATA_STREAM(apm::REQUEST_DATA_STREAM_DATA {
                        req_message_rate,
                        target_system,
                        target_component: 1,
                        req_stream_id,
                        start_stop,
                    })
                }
            ),
    ]
    .boxed()
}

/// Every message id of the dialect (with its default message).
static ALL_IDS: LazyLock<Vec<u32>> = LazyLock::new(|| {
    (0..=u32::from(u16::MAX))
        .filter(|id| apm::MavMessage::default_message_from_id(*id).is_some())
        .collect()
});

/// The default message of any id of the dialect (the patches fill it in).
pub fn any_message() -> impl Strategy<Value = apm::MavMessage> {
    select(ALL_IDS.clone())
        .prop_map(|id| apm::MavMessage::default_message_from_id(id).expect("ids are the dialect's"))
}

/// A change to a frame's bytes.
#[derive(Debug, Clone)]
pub enum Patch {
    /// A payload byte (index modulo the payload length).
    Byte(usize, u8),
    /// Four payload bytes: an extreme float where a field may be.
    Float(usize, f32),
    /// A header byte: 1 length, 2 incompat flags (1 = signed), 3 compat,
    /// 4 sequence, 5 system, 6 component, 7..9 message id.
    Header(usize, u8),
    /// The payload cut or zero-extended to this many bytes.
    Length(u8),
}

fn patch() -> impl Strategy<Value = Patch> {
    prop_oneof![
        3 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Patch::Byte(i, b)),
        3 => (any::<usize>(), extreme_f32()).prop_map(|(i, v)| Patch::Float(i, v)),
        1 => (1usize..10, any::<u8>()).prop_map(|(i, b)| Patch::Header(i, b)),
        1 => any::<u8>().prop_map(Patch::Length),
    ]
}

/// One frame: a message with its header, written as MAVLink 1 or 2, then
/// patched; `recrc` recomputes the CRC after the patches so that the
/// changed content reaches the parser; `cut` truncates the frame.
#[derive(Debug, Clone)]
pub struct FrameSpec {
    pub system_id: u8,
    pub component_id: u8,
    pub msg: apm::MavMessage,
    pub v1: bool,
    pub patches: Vec<Patch>,
    pub recrc: bool,
    pub cut: Option<usize>,
}

const V2_HEADER: usize = 10;
const V1_HEADER: usize = 6;

impl FrameSpec {
    pub fn bytes(&self) -> Vec<u8> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: 0,
        };
        let mut out = Vec::new();
        let written = if self.v1 {
            mavlink::write_v1_msg(&mut out, header, &self.msg)
        } else {
            mavlink::write_v2_msg(&mut out, header, &self.msg)
        };
        if written.is_err() {
            // A message MAVLink 1 cannot carry (id > 255): send it as 2.
            out.clear();
            let _ = mavlink::write_v2_msg(&mut out, header, &self.msg);
        }
        let v1 = out.first() == Some(&0xFE);
        let header_len = if v1 { V1_HEADER } else { V2_HEADER };
        for p in &self.patches {
            let payload_len = usize::from(out[1]).min(out.len().saturating_sub(header_len + 2));
            match *p {
                Patch::Byte(i, b) if payload_len > 0 => out[header_len + i % payload_len] = b,
                Patch::Float(i, v) if payload_len >= 4 => {
                    let at = header_len + (i % (payload_len - 3));
                    out[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
                Patch::Header(i, b) if i < header_len && i != 1 => out[i] = b,
                Patch::Length(n) => {
                    let crc: Vec<u8> = out.split_off(header_len + payload_len);
                    out.resize(header_len + usize::from(n), 0);
                    out.extend(crc);
                    out[1] = n;
                }
                _ => {}
            }
        }
        if self.recrc {
            recompute_crc(&mut out, v1);
        }
        if let Some(n) = self.cut {
            out.truncate(n % (out.len() + 1));
        }
        out
    }
}

/// Writes the CRC a parser expects for the frame's current bytes.
fn recompute_crc(frame: &mut [u8], v1: bool) {
    let header_len = if v1 { V1_HEADER } else { V2_HEADER };
    let len = usize::from(frame[1]);
    if frame.len() < header_len + len + 2 {
        return;
    }
    let id = if v1 {
        u32::from(frame[5])
    } else {
        u32::from_le_bytes([frame[7], frame[8], frame[9], 0])
    };
    let crc = mavlink::calculate_crc(&frame[1..header_len + len], apm::MavMessage::extra_crc(id));
    frame[header_len + len..header_len + len + 2].copy_from_slice(&crc.to_le_bytes());
}

pub fn frame(
    msg: BoxedStrategy<apm::MavMessage>,
    system_id: BoxedStrategy<u8>,
) -> impl Strategy<Value = FrameSpec> {
    (
        system_id,
        prop_oneof![select(vec![1u8, 196, 0, 190]), any::<u8>()],
        msg,
        prop::bool::weighted(0.1),
        proptest::collection::vec(patch(), 0..4),
        prop::bool::weighted(0.8),
        prop::option::weighted(0.1, any::<usize>()),
    )
        .prop_map(
            |(system_id, component_id, msg, v1, patches, recrc, cut)| FrameSpec {
                system_id,
                component_id,
                msg,
                v1,
                patches,
                recrc,
                cut,
            },
        )
}

/// A piece of a byte stream.
#[derive(Debug, Clone)]
pub enum Chunk {
    Frame(Box<FrameSpec>),
    /// Bytes as they are: garbage, or a saved input.
    Raw(Vec<u8>),
}

impl Chunk {
    pub fn bytes(&self) -> Vec<u8> {
        match self {
            Chunk::Frame(f) => f.bytes(),
            Chunk::Raw(b) => b.clone(),
        }
    }
}

fn garbage() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..64),
        // False start bytes with long lengths hold back what follows.
        select(vec![
            vec![0xFD, 0xFF],
            vec![0xFE, 0xFF],
            vec![0xFD],
            vec![0xFD, 0x00, 0x01]
        ]),
    ]
}

/// Chunks of a stream: frames of `msg` from `system_id`, and garbage.
pub fn chunks(
    msg: BoxedStrategy<apm::MavMessage>,
    system_id: BoxedStrategy<u8>,
    max: usize,
) -> impl Strategy<Value = Vec<Chunk>> {
    let chunk = prop_oneof![
        6 => frame(msg, system_id).prop_map(|f| Chunk::Frame(Box::new(f))),
        1 => garbage().prop_map(Chunk::Raw),
    ];
    proptest::collection::vec(chunk, 1..max)
}

pub fn stream_bytes(chunks: &[Chunk]) -> Vec<u8> {
    chunks.iter().flat_map(Chunk::bytes).collect()
}

#[test]
fn recomputed_crcs_let_patched_frames_reach_the_parser() {
    // A patched frame with its CRC recomputed parses (or fails on content,
    // not on the CRC); one without does not parse at all.
    let msg = apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
        x: 1.0,
        ..Default::default()
    });
    let spec = |recrc| FrameSpec {
        system_id: 1,
        component_id: 1,
        msg: msg.clone(),
        v1: false,
        patches: vec![Patch::Float(4, f32::NAN)],
        recrc,
        cut: None,
    };
    let read = |bytes: Vec<u8>| {
        mavlink::MavlinkReader::new(bytes.as_slice()).read_any_message::<apm::MavMessage>()
    };
    match read(spec(true).bytes()) {
        Ok((_, apm::MavMessage::LOCAL_POSITION_NED(p))) => assert!(p.x.is_nan(), "{p:?}"),
        other => panic!("{other:?}"),
    }
    assert!(read(spec(false).bytes()).is_err());
    assert!(ALL_IDS.len() > 200, "{} message ids", ALL_IDS.len());
}
