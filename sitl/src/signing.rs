//! MAVLink 2 signing as ArduPilot does it, sans-IO: the frame check a keyed
//! autopilot applies to what it hears, the signature it puts on what it
//! sends, and the key a SETUP_SIGNING message installs.
//!
//! Read from ArduPilot: `libraries/GCS_MAVLink/GCS_Signing.cpp` (the key and
//! timestamp it stores, `load_signing_key`, the `accept_unsigned_callback`
//! list) and the C library's `mavlink_helpers.h` (`mavlink_signature_check`,
//! `mavlink_sign_packet`, the parser's handling of unsigned frames):
//! - signature = first 6 bytes of SHA-256(key ‖ header ‖ payload ‖ CRC ‖
//!   link id ‖ 48-bit timestamp), the timestamp in 10 µs units since
//!   2015-01-01 00:00 UTC;
//! - per stream (link id, system id, component id) the timestamp must grow:
//!   a repeated or older one is refused; a stream not seen before is refused
//!   when its timestamp is more than a minute behind ours; at most
//!   [`MAX_STREAMS`] streams are tracked;
//! - once keyed, unsigned frames, MAVLink 1 frames and frames with a wrong
//!   signature are refused, except RADIO_STATUS and RADIO (the radio's own
//!   frames); every frame sent is signed, our timestamp +1 each;
//! - our timestamp never goes back: it follows the clock given in (GPS time
//!   on the firmware) and the newest timestamp heard;
//! - SETUP_SIGNING stores key and `initial_timestamp`; the key is then used
//!   with that timestamp plus a minute; an all-zero key with timestamp 0
//!   turns signing off (handled by the server, which also refuses it while
//!   armed, as ArduPilot does).
//!
//! Not reproduced: ArduPilot accepts every frame on SERIAL0 (USB, "assumed
//! to be secure"); tandem-sitl's sockets behave as telemetry ports. The key
//! is not kept across runs (ArduPilot stores it in FRAM/flash).

use std::path::Path;

use mavlink::consts::v2::{IFLAG_SIGNED, SIGNATURE_TIMESTAMP_SIZE, SIGNATURE_VALUE_SIZE};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MessageData};
use sha2::{Digest, Sha256};

/// Signing timestamps count 10 µs ticks.
pub const TICKS_PER_S: u64 = 100_000;
/// 2015-01-01 00:00:00 UTC as Unix time, s: the signing clock's zero.
pub const SIGNING_EPOCH_UNIX_S: u64 = 1_420_070_400;
/// A stream not seen before may start this far behind our timestamp
/// (`mavlink_signature_check`: 6000·1000 ticks), ticks.
pub const NEW_STREAM_MAX_LAG_TICKS: u64 = 60 * TICKS_PER_S;
/// `load_signing_key` uses the stored timestamp plus a minute, ticks.
pub const LOAD_MARGIN_TICKS: u64 = 60 * TICKS_PER_S;
/// MAVLINK_MAX_SIGNING_STREAMS of the C library.
pub const MAX_STREAMS: usize = 16;
/// Frames ArduPilot accepts unsigned while signing is on (`accept_list`).
// RADIO is superseded, but ArduPilot still lists it.
#[allow(deprecated)]
pub const ACCEPTED_UNSIGNED: [u32; 2] = [apm::RADIO_STATUS_DATA::ID, apm::RADIO_DATA::ID];
/// Characters of a key written as hexadecimal.
const HEX_KEY_CHARS: usize = 64;

/// The clock a signing timestamp counts in, from Unix time.
pub fn ticks_since_signing_epoch(unix: std::time::Duration) -> u64 {
    let ticks = unix.as_micros() / 10;
    let epoch = u128::from(SIGNING_EPOCH_UNIX_S) * u128::from(TICKS_PER_S);
    u64::try_from(ticks.saturating_sub(epoch)).unwrap_or(u64::MAX)
}

/// A 32-byte MAVLink signing key. `Debug` does not show it.
#[derive(Clone, PartialEq, Eq)]
pub struct SecretKey(pub [u8; 32]);

impl std::fmt::Debug for SecretKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SecretKey(fingerprint {})", self.fingerprint())
    }
}

impl SecretKey {
    /// A key written as 64 hexadecimal digits, or a passphrase whose
    /// SHA-256 is the key (MAVProxy's `signing setup` and Mission Planner
    /// derive it so). A trailing line end is not part of the passphrase.
    pub fn from_text(text: &str) -> Option<SecretKey> {
        let text = text.trim_end_matches(['\r', '\n']);
        if text.is_empty() {
            return None;
        }
        if text.len() == HEX_KEY_CHARS && text.bytes().all(|b| b.is_ascii_hexdigit()) {
            let mut key = [0u8; 32];
            for (i, byte) in key.iter_mut().enumerate() {
                *byte = u8::from_str_radix(text.get(2 * i..2 * i + 2)?, 16).ok()?;
            }
            return Some(SecretKey(key));
        }
        Some(SecretKey(Sha256::digest(text.as_bytes()).into()))
    }

    /// Reads a key file (see [`SecretKey::from_text`]).
    pub fn from_file(path: &Path) -> Result<SecretKey, KeyFileError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| KeyFileError::Read {
            path: shown.clone(),
            source,
        })?;
        SecretKey::from_text(&text).ok_or(KeyFileError::Empty { path: shown })
    }

    /// First 4 bytes of SHA-256 of the key, in hex: tells keys apart
    /// without showing them.
    pub fn fingerprint(&self) -> String {
        Sha256::digest(self.0)
            .iter()
            .take(4)
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// A signing key file that gives no key ([`SecretKey::from_file`]).
#[derive(Debug, thiserror::Error)]
pub enum KeyFileError {
    #[error("cannot read the signing key file {path:?}: {source}; check the path (the file holds 64 hex digits or a passphrase)")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("the signing key file {path:?} is empty; write the key in it: 64 hex digits, or the passphrase given to MAVProxy's `signing setup` or Mission Planner")]
    Empty { path: String },
}

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// No signature (or MAVLink 1, which cannot carry one).
    Unsigned,
    /// Signed, but not with our key.
    BadSignature,
    /// Signed with our key but with an old timestamp: a replayed or
    /// reordered frame, a new stream more than a minute behind, or one
    /// stream more than the table holds.
    Replayed,
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    link_id: u8,
    system_id: u32,
    component_id: u8,
    timestamp: u64,
}

/// One autopilot's signing state: key, timestamp and the streams heard.
#[derive(Debug, Clone)]
pub struct Signing {
    key: Option<SecretKey>,
    /// The link id we sign with (ArduPilot: the channel number).
    link_id: u8,
    /// Our signing clock, ticks since the signing epoch.
    timestamp: u64,
    streams: Vec<Stream>,
}

impl Signing {
    /// No key: frames are accepted unverified and sent unsigned.
    pub fn off(link_id: u8) -> Signing {
        Signing {
            key: None,
            link_id,
            timestamp: 0,
            streams: Vec::new(),
        }
    }

    /// Keyed from the start (the key already on the vehicle).
    pub fn with_key(key: SecretKey, link_id: u8) -> Signing {
        Signing {
            key: Some(key),
            ..Signing::off(link_id)
        }
    }

    pub fn is_on(&self) -> bool {
        self.key.is_some()
    }

    pub fn key(&self) -> Option<&SecretKey> {
        self.key.as_ref()
    }

    /// What SETUP_SIGNING does once accepted: store the key and its
    /// timestamp and use them at once; all zero turns signing off.
    pub fn setup(&mut self, secret_key: [u8; 32], initial_timestamp: u64) {
        if initial_timestamp == 0 && secret_key.iter().all(|b| *b == 0) {
            self.key = None;
            return;
        }
        self.key = Some(SecretKey(secret_key));
        self.timestamp = initial_timestamp.saturating_add(LOAD_MARGIN_TICKS);
        self.streams.clear();
    }

    /// Checks a frame heard at `now_ticks`: `Ok(true)` signed with our key,
    /// `Ok(false)` accepted without a verified signature (no key here, or a
    /// radio's frame), or why it is refused.
    pub fn check(&mut self, raw: &MAVLinkMessageRaw, now_ticks: u64) -> Result<bool, Refusal> {
        let Some(key) = &self.key else {
            return Ok(false);
        };
        self.timestamp = self.timestamp.max(now_ticks);
        let verdict = match raw {
            MAVLinkMessageRaw::V2(m) if m.incompatibility_flags() & IFLAG_SIGNED != 0 => {
                let mut expected = [0u8; SIGNATURE_VALUE_SIZE];
                m.calculate_signature(&key.0, &mut expected);
                if expected != m.signature_value() {
                    Err(Refusal::BadSignature)
                } else {
                    self.check_stream(m)
                }
            }
            _ => Err(Refusal::Unsigned),
        };
        match verdict {
            Err(_) if ACCEPTED_UNSIGNED.contains(&raw.message_id()) => Ok(false),
            other => other,
        }
    }

    fn check_stream(&mut self, m: &MAVLinkV2MessageRaw) -> Result<bool, Refusal> {
        let timestamp = m.signature_timestamp();
        let (link_id, system_id, component_id) =
            (m.signature_link_id(), m.system_id(), m.component_id());
        let found = self.streams.iter_mut().find(|s| {
            s.link_id == link_id && s.system_id == system_id && s.component_id == component_id
        });
        match found {
            Some(stream) => {
                if timestamp <= stream.timestamp {
                    return Err(Refusal::Replayed);
                }
                stream.timestamp = timestamp;
            }
            None => {
                if self.streams.len() >= MAX_STREAMS
                    || timestamp.saturating_add(NEW_STREAM_MAX_LAG_TICKS) < self.timestamp
                {
                    return Err(Refusal::Replayed);
                }
                self.streams.push(Stream {
                    link_id,
                    system_id,
                    component_id,
                    timestamp,
                });
            }
        }
        self.timestamp = self.timestamp.max(timestamp);
        Ok(true)
    }

    /// The frame to send: signed when keyed (our timestamp, then +1).
    pub fn frame(&mut self, header: MavHeader, msg: &apm::MavMessage, now_ticks: u64) -> Vec<u8> {
        let Some(key) = &self.key else {
            let mut bytes = Vec::with_capacity(64);
            // Writing into a Vec cannot fail.
            let _ = mavlink::write_v2_msg(&mut bytes, header, msg);
            return bytes;
        };
        self.timestamp = self.timestamp.max(now_ticks);
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, msg);
        raw.signature_timestamp_bytes_mut()
            .copy_from_slice(&self.timestamp.to_le_bytes()[..SIGNATURE_TIMESTAMP_SIZE]);
        *raw.signature_link_id_mut() = self.link_id;
        let mut signature = [0u8; SIGNATURE_VALUE_SIZE];
        raw.calculate_signature(&key.0, &mut signature);
        raw.signature_value_mut().copy_from_slice(&signature);
        self.timestamp += 1;
        raw.raw_bytes().to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::MavlinkReader;

    const NOW: u64 = 3_500_000_000_000; // ~2026 in ticks

    fn heartbeat() -> apm::MavMessage {
        apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default())
    }

    fn gcs(sequence: u8) -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence,
        }
    }

    fn raw(bytes: &[u8]) -> MAVLinkMessageRaw {
        MavlinkReader::new(bytes)
            .read_any_raw_message::<apm::MavMessage>()
            .expect("one frame")
    }

    fn key(text: &str) -> SecretKey {
        SecretKey::from_text(text).expect("a key")
    }

    #[test]
    fn keys_are_hex_or_sha256_of_a_passphrase() {
        // SHA-256("abc"), the FIPS 180-2 test vector.
        let abc = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
        assert_eq!(key("abc"), key(abc));
        assert_eq!(
            key("abc\n"),
            key("abc"),
            "a file's line end is not the passphrase"
        );
        assert_eq!(key(&abc.to_uppercase()).0[0], 0xba);
        assert_ne!(key("abc "), key("abc"), "other whitespace is");
        assert!(SecretKey::from_text("\n").is_none());
        assert!(!format!("{:?}", key("abc")).contains("ba78"));
    }

    #[test]
    fn signed_frames_pass_once_and_in_order() {
        // GIVEN a GCS and a vehicle sharing a key
        let mut gcs_side = Signing::with_key(key("field key"), 1);
        let mut vehicle = Signing::with_key(key("field key"), 0);
        let first = gcs_side.frame(gcs(0), &heartbeat(), NOW);
        let second = gcs_side.frame(gcs(1), &heartbeat(), NOW);
        // THEN each is accepted once, and the older one is refused after the newer
        assert_eq!(vehicle.check(&raw(&second), NOW), Ok(true));
        assert_eq!(vehicle.check(&raw(&second), NOW), Err(Refusal::Replayed));
        assert_eq!(vehicle.check(&raw(&first), NOW), Err(Refusal::Replayed));
    }

    #[test]
    fn wrong_key_unsigned_and_stale_streams_are_refused() {
        let mut vehicle = Signing::with_key(key("field key"), 0);
        let mut intruder = Signing::with_key(key("guess"), 1);
        let wrong = intruder.frame(gcs(0), &heartbeat(), NOW);
        assert_eq!(vehicle.check(&raw(&wrong), NOW), Err(Refusal::BadSignature));
        let mut plain = Vec::new();
        mavlink::write_v2_msg(&mut plain, gcs(0), &heartbeat()).expect("in memory");
        assert_eq!(vehicle.check(&raw(&plain), NOW), Err(Refusal::Unsigned));
        let mut v1 = Vec::new();
        mavlink::write_v1_msg(&mut v1, gcs(0), &heartbeat()).expect("in memory");
        assert_eq!(vehicle.check(&raw(&v1), NOW), Err(Refusal::Unsigned));
        // A new stream two minutes behind our clock.
        let mut late = Signing::with_key(key("field key"), 2);
        let old = late.frame(gcs(0), &heartbeat(), NOW - 2 * NEW_STREAM_MAX_LAG_TICKS);
        assert_eq!(vehicle.check(&raw(&old), NOW), Err(Refusal::Replayed));
        // The radio's own frames pass unsigned.
        let mut radio = Vec::new();
        let status = apm::MavMessage::RADIO_STATUS(apm::RADIO_STATUS_DATA::default());
        mavlink::write_v2_msg(&mut radio, gcs(0), &status).expect("in memory");
        assert_eq!(vehicle.check(&raw(&radio), NOW), Ok(false));
    }

    #[test]
    fn setup_signing_keys_and_all_zero_unkeys() {
        let mut vehicle = Signing::off(0);
        let mut plain = Vec::new();
        mavlink::write_v2_msg(&mut plain, gcs(0), &heartbeat()).expect("in memory");
        assert_eq!(vehicle.check(&raw(&plain), NOW), Ok(false));
        vehicle.setup(key("field key").0, NOW);
        assert_eq!(vehicle.check(&raw(&plain), NOW), Err(Refusal::Unsigned));
        // Our frames carry the stored timestamp plus a minute.
        let sent = vehicle.frame(gcs(0), &heartbeat(), 0);
        let MAVLinkMessageRaw::V2(m) = raw(&sent) else {
            panic!("MAVLink 2");
        };
        assert_eq!(m.signature_timestamp(), NOW + LOAD_MARGIN_TICKS);
        vehicle.setup([0; 32], 0);
        assert!(!vehicle.is_on());
        assert_eq!(vehicle.check(&raw(&plain), NOW), Ok(false));
    }

    #[test]
    fn the_signing_clock_starts_in_2015() {
        let unix = std::time::Duration::from_secs(SIGNING_EPOCH_UNIX_S + 2);
        assert_eq!(ticks_since_signing_epoch(unix), 2 * TICKS_PER_S);
        assert_eq!(ticks_since_signing_epoch(std::time::Duration::ZERO), 0);
    }
}
