//! MAVLink telemetry logs (`.tlog`), the format MAVProxy, pymavlink and
//! Mission Planner read: for each frame, an 8-byte big-endian timestamp in
//! microseconds since the UNIX epoch, then the raw MAVLink frame bytes.
//!
//! In: raw frames (from the MAVLink runner) or messages (from the lockstep
//! sim's virtual link), each with its mission time in µs. Out: the file, and
//! how many frames went into it. [`read_tlog`] reads a log back (tests, tools).
//!
//! Time stamps: tandem never reads the wall clock in its library, so a log
//! carries mission time plus the fixed base [`TLOG_TIME_BASE_US`]
//! (2023-11-14 22:13:20 UTC): tools show sane dates, and the mission time of
//! a frame is its stamp minus the base. [`read_tlog`] gives mission time back.
//!
//! Signed links are logged as the frames crossed them, signatures included
//! (as MAVProxy logs them), so a log shows what was signed and a replay of
//! it is the attack signing refuses. Known limitations: the reader skips frames the ardupilotmega dialect cannot
//! decode and counts them instead of failing.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Added to mission time (µs) in every time stamp: 1 700 000 000 s after the
/// UNIX epoch, so a log opens in tools as a plausible date.
pub const TLOG_TIME_BASE_US: u64 = 1_700_000_000_000_000;

/// MAVLink 2 start byte; frame = 10 header bytes + payload + 2 CRC (+ 13 signature).
const STX_V2: u8 = 0xFD;
/// MAVLink 1 start byte; frame = 6 header bytes + payload + 2 CRC.
const STX_V1: u8 = 0xFE;
const V2_OVERHEAD: usize = 12;
const V1_OVERHEAD: usize = 8;
const V2_SIGNATURE_LEN: usize = 13;
const V2_FLAG_SIGNED: u8 = 0x01;
const STAMP_LEN: usize = 8;

/// Writes a `.tlog`.
#[derive(Debug)]
pub struct TlogWriter {
    out: BufWriter<std::fs::File>,
    path: PathBuf,
    frames: u64,
    scratch: Vec<u8>,
}

/// Why a message could not be logged.
#[derive(Debug, thiserror::Error)]
pub enum TlogError {
    #[error("cannot write the telemetry log '{path}': {source}")]
    Io { path: String, source: io::Error },
    #[error("cannot encode message {message} for the telemetry log: {reason}")]
    Encode { message: String, reason: String },
    #[error("telemetry log '{path}' is cut at byte {offset}: {what} (the run that wrote it stopped mid-frame; the frames before it are fine)")]
    Truncated {
        path: String,
        offset: usize,
        what: &'static str,
    },
    #[error("telemetry log '{path}' has no MAVLink frame at byte {offset} (found 0x{byte:02x}, expected 0xfd or 0xfe): is it a .tlog?")]
    NotAFrame {
        path: String,
        offset: usize,
        byte: u8,
    },
}

/// A frame for the log: a message to encode, or the bytes as they crossed
/// the link (a signed frame: re-encoding would drop its signature).
// By value: boxing each frame costs an allocation for nothing at a few
// hundred frames a second.
#[allow(clippy::large_enum_variant)]
pub enum TlogFrame {
    Message(MavHeader, MavMessage),
    Raw(Vec<u8>),
}

impl TlogWriter {
    /// Logs a frame seen at run time `t_s` (negative times are 0), as it
    /// crossed the link.
    pub fn write(&mut self, t_s: f64, frame: &TlogFrame) -> Result<(), String> {
        let t_us = (t_s.max(0.0) * 1e6) as u64;
        match frame {
            TlogFrame::Message(header, msg) => self
                .write_message(t_us, header, msg)
                .map_err(|e| e.to_string()),
            TlogFrame::Raw(bytes) => self.write_frame(t_us, bytes).map_err(|e| e.to_string()),
        }
    }

    /// Creates (or truncates) the log at `path`.
    pub fn create(path: &Path) -> io::Result<TlogWriter> {
        let file = std::fs::File::create(path)?;
        Ok(TlogWriter {
            out: BufWriter::new(file),
            path: path.to_path_buf(),
            frames: 0,
            scratch: Vec::with_capacity(280),
        })
    }

    /// Logs one raw frame seen at mission time `t_us` (µs since the start).
    pub fn write_frame(&mut self, t_us: u64, frame: &[u8]) -> io::Result<()> {
        let stamp = TLOG_TIME_BASE_US.saturating_add(t_us);
        self.out.write_all(&stamp.to_be_bytes())?;
        self.out.write_all(frame)?;
        self.frames += 1;
        Ok(())
    }

    /// Logs a message as the MAVLink 2 frame `header` would give it.
    pub fn write_message(
        &mut self,
        t_us: u64,
        header: &MavHeader,
        message: &MavMessage,
    ) -> Result<(), TlogError> {
        self.scratch.clear();
        mavlink::write_v2_msg(&mut self.scratch, *header, message).map_err(|e| {
            TlogError::Encode {
                message: mavlink::Message::message_name(message).to_string(),
                reason: e.to_string(),
            }
        })?;
        let frame = std::mem::take(&mut self.scratch);
        let written = self.write_frame(t_us, &frame);
        self.scratch = frame;
        written.map_err(|source| TlogError::Io {
            path: self.path.display().to_string(),
            source,
        })
    }

    /// Frames written so far.
    /// Writes out what is buffered (the writer stays usable).
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    pub fn frames_written(&self) -> u64 {
        self.frames
    }

    /// Flushes the log to disk and returns the number of frames in it.
    pub fn finish(mut self) -> io::Result<u64> {
        self.out.flush()?;
        Ok(self.frames)
    }
}

/// One frame of a log, decoded.
#[derive(Debug, Clone)]
pub struct TlogEntry {
    /// Mission time (µs): the stamp minus [`TLOG_TIME_BASE_US`] (0 if earlier).
    pub t_us: u64,
    pub header: MavHeader,
    pub message: MavMessage,
    /// The frame's bytes as logged, a signature included: what a replay
    /// would send.
    pub frame: Vec<u8>,
}

impl TlogEntry {
    /// Whether the frame carries a MAVLink 2 signature.
    pub fn is_signed(&self) -> bool {
        self.frame.first() == Some(&STX_V2)
            && self.frame.get(2).is_some_and(|f| f & V2_FLAG_SIGNED != 0)
    }
}

/// A log read back.
#[derive(Debug, Clone, Default)]
pub struct Tlog {
    pub entries: Vec<TlogEntry>,
    /// Well-framed frames the ardupilotmega dialect could not decode.
    pub undecoded_frames: usize,
}

/// Reads a `.tlog` written by [`TlogWriter`] or by MAVProxy.
pub fn read_tlog(path: &Path) -> Result<Tlog, TlogError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| TlogError::Io {
        path: name.clone(),
        source,
    })?;
    parse_tlog(&bytes, &name)
}

/// Parses the bytes of a log; `name` is only for error messages.
pub fn parse_tlog(bytes: &[u8], name: &str) -> Result<Tlog, TlogError> {
    let mut log = Tlog::default();
    let mut at = 0usize;
    let truncated = |offset: usize, what: &'static str| TlogError::Truncated {
        path: name.to_string(),
        offset,
        what,
    };
    while at < bytes.len() {
        let stamp_bytes: [u8; STAMP_LEN] = bytes
            .get(at..at + STAMP_LEN)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| truncated(at, "incomplete time stamp"))?;
        let stamp = u64::from_be_bytes(stamp_bytes);
        let start = at + STAMP_LEN;
        let stx = *bytes
            .get(start)
            .ok_or_else(|| truncated(start, "time stamp without a frame"))?;
        let payload_len = *bytes
            .get(start + 1)
            .ok_or_else(|| truncated(start, "incomplete frame header"))?
            as usize;
        let len = match stx {
            STX_V2 => {
                let flags = *bytes
                    .get(start + 2)
                    .ok_or_else(|| truncated(start, "incomplete frame header"))?;
                let signature = if flags & V2_FLAG_SIGNED != 0 {
                    V2_SIGNATURE_LEN
                } else {
                    0
                };
                V2_OVERHEAD + payload_len + signature
            }
            STX_V1 => V1_OVERHEAD + payload_len,
            byte => {
                return Err(TlogError::NotAFrame {
                    path: name.to_string(),
                    offset: start,
                    byte,
                })
            }
        };
        let frame = bytes
            .get(start..start + len)
            .ok_or_else(|| truncated(start, "incomplete frame"))?;
        let mut reader = mavlink::MavlinkReader::new(frame);
        match reader.read_any_message::<MavMessage>() {
            Ok((header, message)) => log.entries.push(TlogEntry {
                t_us: stamp.saturating_sub(TLOG_TIME_BASE_US),
                header,
                message,
                frame: frame.to_vec(),
            }),
            Err(_) => log.undecoded_frames += 1,
        }
        at = start + len;
    }
    Ok(log)
}

impl Tlog {
    /// How many frames of each message type (MAVLink names, e.g. "HEARTBEAT").
    pub fn counts_by_type(&self) -> std::collections::BTreeMap<String, u64> {
        let mut counts = std::collections::BTreeMap::new();
        for e in &self.entries {
            *counts
                .entry(mavlink::Message::message_name(&e.message).to_string())
                .or_insert(0) += 1;
        }
        counts
    }

    /// How many frames each source system id sent.
    pub fn counts_by_system(&self) -> std::collections::BTreeMap<u32, u64> {
        let mut counts = std::collections::BTreeMap::new();
        for e in &self.entries {
            *counts.entry(e.header.system_id).or_insert(0) += 1;
        }
        counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::{encode_controller_heartbeat, ControllerKind};

    fn header(system_id: u32, sequence: u8) -> MavHeader {
        MavHeader {
            system_id,
            component_id: 1,
            sequence,
        }
    }

    #[test]
    fn frames_round_trip_with_mission_time() {
        let dir = std::env::temp_dir().join(format!("tandem-tlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("t.tlog");
        let mut w = TlogWriter::create(&path).expect("create");
        let hb = encode_controller_heartbeat(ControllerKind::Gcs);
        w.write_message(0, &header(255, 0), &hb).expect("write");
        w.write_message(1_500_000, &header(7, 1), &hb)
            .expect("write");
        assert_eq!(w.frames_written(), 2);
        assert_eq!(w.finish().expect("flush"), 2);
        let log = read_tlog(&path).expect("read");
        assert_eq!(log.entries.len(), 2);
        assert_eq!(log.undecoded_frames, 0);
        assert_eq!(log.entries[1].t_us, 1_500_000);
        assert_eq!(log.entries[1].header.system_id, 7);
        assert_eq!(log.counts_by_type().get("HEARTBEAT"), Some(&2));
        let raw = std::fs::read(&path).expect("bytes");
        // The first stamp is the base, big-endian.
        assert_eq!(&raw[..8], &TLOG_TIME_BASE_US.to_be_bytes());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_cut_log_names_the_byte() {
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&TLOG_TIME_BASE_US.to_be_bytes());
        mavlink::write_v2_msg(
            &mut bytes,
            header(1, 0),
            &encode_controller_heartbeat(ControllerKind::Gcs),
        )
        .expect("encode");
        let cut = &bytes[..bytes.len() - 3];
        match parse_tlog(cut, "x.tlog") {
            Err(TlogError::Truncated { offset, .. }) => assert_eq!(offset, 8),
            other => panic!("expected a truncation error, got {other:?}"),
        }
        let mut garbage = TLOG_TIME_BASE_US.to_be_bytes().to_vec();
        garbage.extend_from_slice(&[0x55, 3, 0, 0]);
        assert!(matches!(
            parse_tlog(&garbage, "x.tlog"),
            Err(TlogError::NotAFrame { byte: 0x55, .. })
        ));
    }
}
