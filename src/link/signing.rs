//! MAVLink 2 signing on tandem's links, as ArduPilot signs and checks.
//!
//! In: where the key is ([`KeySource`]: a file or an environment variable,
//! named by the mission's `[signing]` or `--signing-key-file`, never the
//! key itself), and each raw frame a link hears. Out: a [`SigningKey`],
//! signed frames to send ([`LinkSigner::sign`]) and, for each frame heard,
//! accepted or refused with why ([`Refusal`]).
//!
//! The scheme (MAVLink 2; ArduPilot's `GCS_Signing.cpp` and the C library's
//! `mavlink_signature_check`): a 32-byte key; signature = first 6 bytes of
//! SHA-256(key ‖ header ‖ payload ‖ CRC ‖ link id ‖ timestamp), the
//! timestamp 48 bits of 10 µs since 2015-01-01 UTC; per (link id, system
//! id, component id) the timestamp must grow, and a stream not heard before
//! may start at most a minute behind ours. The hash and that replay check
//! are rust-mavlink's [`mavlink::SigningData`]; this module adds what a
//! keyed ArduPilot does around them: MAVLink 1 and unsigned frames are
//! refused, RADIO_STATUS and RADIO are let through unsigned (a telemetry
//! radio's own frames), and refusals are told apart so they can be counted.
//!
//! A key file holds 64 hex digits, or a passphrase: the key is then
//! SHA-256 of its bytes, as MAVProxy's `signing setup` (`passphrase_to_key`)
//! and Mission Planner (`MAVAuthKeys.AddKey`, UTF-8) derive it. The file's
//! trailing line end is not part of the passphrase.
//!
//! Known limitations: the replay check runs on the host's wall clock, as
//! every ground station's does: frames from a vehicle whose signing clock is
//! more than a minute behind (no GPS time yet, and a key stored long ago)
//! are refused as replayed until its clock catches up.

use crate::link::codec::MavMessage;
use mavlink::consts::v2::{IFLAG_SIGNED, SIGNATURE_VALUE_SIZE};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MessageData};
use sha2::{Digest, Sha256};
use std::fmt;
use std::path::PathBuf;

/// Frames a keyed ArduPilot accepts unsigned (`accept_unsigned_callback`).
// RADIO is superseded, but ArduPilot still lists it.
#[allow(deprecated)]
pub const ACCEPTED_UNSIGNED: [u32; 2] = [apm::RADIO_STATUS_DATA::ID, apm::RADIO_DATA::ID];
/// Characters of a key written as hexadecimal.
const HEX_KEY_CHARS: usize = 64;

/// Where a signing key is read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeySource {
    /// A file (a mission's relative path is taken from the mission's folder).
    File(PathBuf),
    /// An environment variable, by name.
    Env(String),
}

impl fmt::Display for KeySource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KeySource::File(p) => write!(f, "file {}", p.display()),
            KeySource::Env(v) => write!(f, "environment variable {v}"),
        }
    }
}

/// Why a signing key could not be had.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("cannot read the signing key file \"{path}\": {source}; put the key there (64 hex digits, or a passphrase) or name the file that holds it")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the signing key file \"{path}\" is empty; write the key in it: 64 hex digits, or the passphrase given to MAVProxy's `signing setup` or Mission Planner")]
    EmptyFile { path: String },
    #[error("the environment variable {var} is not set; export {var}=<64 hex digits or a passphrase> before starting tandem")]
    EnvUnset { var: String },
    #[error(
        "the environment variable {var} is empty; give it the key: 64 hex digits, or a passphrase"
    )]
    EnvEmpty { var: String },
    #[error("the environment variable {var} is not valid UTF-8; give it 64 hex digits or a text passphrase")]
    EnvNotText { var: String },
}

/// A 32-byte MAVLink signing key. `Debug` shows only its fingerprint.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "SigningKey(fingerprint {})", self.fingerprint())
    }
}

impl SigningKey {
    pub fn from_bytes(bytes: [u8; 32]) -> SigningKey {
        SigningKey(bytes)
    }

    pub fn bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// 64 hex digits, or a passphrase (key = its SHA-256); `None` when empty.
    pub fn from_text(text: &str) -> Option<SigningKey> {
        let text = text.trim_end_matches(['\n', '\r']);
        if text.is_empty() {
            return None;
        }
        if text.len() == HEX_KEY_CHARS {
            let bytes: Option<Vec<u8>> = (0..32)
                .map(|i| {
                    text.get(2 * i..2 * i + 2)
                        .and_then(|pair| u8::from_str_radix(pair, 16).ok())
                })
                .collect();
            if let Some(Ok(key)) = bytes.map(<[u8; 32]>::try_from) {
                return Some(SigningKey(key));
            }
        }
        Some(SigningKey(Sha256::digest(text.as_bytes()).into()))
    }

    /// Reads the key from where `source` says.
    pub fn load(source: &KeySource) -> Result<SigningKey, KeyError> {
        match source {
            KeySource::File(path) => {
                let shown = path.display().to_string();
                let text = std::fs::read_to_string(path).map_err(|source| KeyError::Read {
                    path: shown.clone(),
                    source,
                })?;
                SigningKey::from_text(&text).ok_or(KeyError::EmptyFile { path: shown })
            }
            KeySource::Env(var) => match std::env::var(var) {
                Ok(text) => SigningKey::from_text(&text)
                    .ok_or_else(|| KeyError::EnvEmpty { var: var.clone() }),
                Err(std::env::VarError::NotPresent) => Err(KeyError::EnvUnset { var: var.clone() }),
                Err(std::env::VarError::NotUnicode(_)) => {
                    Err(KeyError::EnvNotText { var: var.clone() })
                }
            },
        }
    }

    /// First 4 bytes of the key's SHA-256, in hex: tells two keys apart
    /// (here and on tandem-sitl) without showing them.
    pub fn fingerprint(&self) -> String {
        Sha256::digest(self.0)
            .iter()
            .take(4)
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Refusal {
    /// No signature (or MAVLink 1, which cannot carry one).
    Unsigned,
    /// Signed with another key.
    BadSignature,
    /// Signed with our key but with an old timestamp: replayed, reordered,
    /// or a new stream more than a minute behind our clock.
    Replayed,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Refusal::Unsigned => "unsigned",
            Refusal::BadSignature => "signed with another key",
            Refusal::Replayed => "replayed (an old signing timestamp)",
        })
    }
}

/// The signing of one flight: the key, and whether unsigned or wrongly
/// signed frames from the vehicles are refused.
#[derive(Debug, Clone)]
pub struct SigningSetup {
    pub key: SigningKey,
    pub require_signed: bool,
}

/// One link's signing: signs what it sends, checks what it hears.
pub struct LinkSigner {
    data: mavlink::SigningData,
    key: SigningKey,
    require_signed: bool,
}

impl fmt::Debug for LinkSigner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LinkSigner")
            .field("key", &self.key)
            .field("require_signed", &self.require_signed)
            .finish()
    }
}

impl LinkSigner {
    /// `link_id` goes in every signature (ArduPilot uses its channel number).
    pub fn new(setup: &SigningSetup, link_id: u8) -> LinkSigner {
        let config = mavlink::SigningConfig::new(setup.key.0, link_id, true, false);
        LinkSigner {
            data: mavlink::SigningData::from_config(config),
            key: setup.key.clone(),
            require_signed: setup.require_signed,
        }
    }

    /// `msg` as a signed MAVLink 2 frame (timestamp: now, +1 per frame).
    pub fn sign(&self, header: MavHeader, msg: &MavMessage) -> MAVLinkV2MessageRaw {
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, msg);
        self.data.sign_message(&mut raw);
        raw
    }

    /// `Ok(true)`: signed with our key; `Ok(false)`: let through without a
    /// verified signature (a radio's frame, or signing not required);
    /// otherwise why it is refused.
    pub fn check(&self, raw: &MAVLinkMessageRaw) -> Result<bool, Refusal> {
        let verdict = match raw {
            MAVLinkMessageRaw::V2(m) if m.incompatibility_flags() & IFLAG_SIGNED != 0 => {
                let mut expected = [0u8; SIGNATURE_VALUE_SIZE];
                m.calculate_signature(&self.key.0, &mut expected);
                if expected != m.signature_value() {
                    Err(Refusal::BadSignature)
                } else if self.data.verify_signature(m) {
                    Ok(true)
                } else {
                    Err(Refusal::Replayed)
                }
            }
            _ => Err(Refusal::Unsigned),
        };
        match verdict {
            Err(_) if !self.require_signed || ACCEPTED_UNSIGNED.contains(&raw.message_id()) => {
                Ok(false)
            }
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::MavlinkReader;

    const FIELD_HEX: &str = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";

    fn setup(key: &str, require_signed: bool) -> SigningSetup {
        SigningSetup {
            key: SigningKey::from_text(key).expect("a key"),
            require_signed,
        }
    }

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default())
    }

    fn header(sequence: u8) -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence,
        }
    }

    fn raw(bytes: &[u8]) -> MAVLinkMessageRaw {
        MavlinkReader::new(bytes)
            .read_any_raw_message::<MavMessage>()
            .expect("one frame")
    }

    fn unsigned(msg: &MavMessage) -> MAVLinkMessageRaw {
        let mut bytes = Vec::new();
        mavlink::write_v2_msg(&mut bytes, header(0), msg).expect("in memory");
        raw(&bytes)
    }

    #[test]
    fn a_key_is_hex_or_the_sha256_of_a_passphrase() {
        let hex = SigningKey::from_text(FIELD_HEX).expect("hex");
        assert_eq!(hex.bytes()[..4], [0x00, 0x11, 0x22, 0x33]);
        // SHA-256("abc") (FIPS 180-2), as MAVProxy's passphrase_to_key gives it.
        let abc = SigningKey::from_text("abc\n").expect("passphrase");
        assert_eq!(
            abc,
            SigningKey::from_text(
                "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
            )
            .expect("hex")
        );
        // 64 characters that are not hex are a passphrase.
        let long = "g".repeat(64);
        assert_eq!(
            SigningKey::from_text(&long),
            Some(SigningKey(Sha256::digest(long.as_bytes()).into()))
        );
        assert_eq!(SigningKey::from_text("\r\n"), None);
        assert!(!format!("{abc:?}").contains("ba78"), "Debug hides the key");
    }

    #[test]
    fn a_signed_frame_passes_once() {
        let vehicle = LinkSigner::new(&setup("field", true), 0);
        let gcs = LinkSigner::new(&setup("field", true), 1);
        let frame = MAVLinkMessageRaw::V2(gcs.sign(header(0), &heartbeat()));
        assert_eq!(vehicle.check(&frame), Ok(true));
        assert_eq!(vehicle.check(&frame), Err(Refusal::Replayed));
        let next = MAVLinkMessageRaw::V2(gcs.sign(header(1), &heartbeat()));
        assert_eq!(vehicle.check(&next), Ok(true));
        // Reordered: the later frame arrives first, the earlier one is old.
        let earlier = MAVLinkMessageRaw::V2(gcs.sign(header(2), &heartbeat()));
        let later = MAVLinkMessageRaw::V2(gcs.sign(header(3), &heartbeat()));
        assert_eq!(vehicle.check(&later), Ok(true));
        assert_eq!(vehicle.check(&earlier), Err(Refusal::Replayed));
    }

    #[test]
    fn unsigned_and_wrong_key_are_refused_when_required() {
        let strict = LinkSigner::new(&setup("field", true), 0);
        let lenient = LinkSigner::new(&setup("field", false), 0);
        let intruder = LinkSigner::new(&setup("guess", true), 3);
        let plain = unsigned(&heartbeat());
        let wrong = MAVLinkMessageRaw::V2(intruder.sign(header(0), &heartbeat()));
        assert_eq!(strict.check(&plain), Err(Refusal::Unsigned));
        assert_eq!(strict.check(&wrong), Err(Refusal::BadSignature));
        assert_eq!(lenient.check(&plain), Ok(false));
        assert_eq!(lenient.check(&wrong), Ok(false));
        let mut v1 = Vec::new();
        mavlink::write_v1_msg(&mut v1, header(0), &heartbeat()).expect("in memory");
        assert_eq!(strict.check(&raw(&v1)), Err(Refusal::Unsigned));
        // A radio's own frame is let through, as ArduPilot does.
        let radio = unsigned(&MavMessage::RADIO_STATUS(apm::RADIO_STATUS_DATA::default()));
        assert_eq!(strict.check(&radio), Ok(false));
    }

    #[test]
    fn keys_load_from_files_and_the_environment_with_errors_that_say_what_to_do() {
        let dir = std::env::temp_dir().join(format!("tandem-signing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let file = dir.join("field.key");
        std::fs::write(&file, format!("{FIELD_HEX}\n")).expect("write");
        let key = SigningKey::load(&KeySource::File(file.clone())).expect("readable");
        assert_eq!(key, SigningKey::from_text(FIELD_HEX).expect("hex"));
        std::fs::write(&file, "\n").expect("write");
        let e = SigningKey::load(&KeySource::File(file.clone())).expect_err("empty");
        assert!(matches!(e, KeyError::EmptyFile { .. }), "{e}");
        let e = SigningKey::load(&KeySource::File(dir.join("missing.key"))).expect_err("absent");
        assert!(e.to_string().contains("missing.key"), "{e}");
        let e = SigningKey::load(&KeySource::Env("TANDEM_TEST_UNSET_KEY_VARIABLE".into()))
            .expect_err("unset");
        assert!(
            e.to_string()
                .contains("export TANDEM_TEST_UNSET_KEY_VARIABLE="),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
