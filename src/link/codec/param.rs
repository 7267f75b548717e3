//! Onboard parameters, read only: PARAM_REQUEST_READ out (by name), and
//! PARAM_VALUE in as a [`ParamValue`] with a typed [`ParamNumber`].
//!
//! ArduPilot behaviours relied on (GCS_Param.cpp; measured on ArduCopter and
//! ArduRover 4.7 SITL, `/work/figs/gcs-fw.md`): a PARAM_REQUEST_READ with
//! `param_index` −1 is looked up by `param_id`; a name the firmware does not
//! have gets no answer at all; the answer carries the value as a float32
//! whatever the parameter's type, an integer parameter as the float of the
//! integer (MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT, not PX4's byte-wise copy).
//!
//! Known limitations: a byte-wise encoded integer (PX4) is refused as "not
//! an integer"; nothing here sets a parameter (no PARAM_SET).

use super::*;

/// Bytes of a MAVLink parameter id (`param_id`, char[16], NUL-terminated
/// when shorter).
pub const PARAM_ID_LEN: usize = 16;

/// A parameter's value as the vehicle reports it: integer types exactly,
/// reals as sent.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum ParamNumber {
    Integer(i64),
    Real(f64),
}

impl ParamNumber {
    /// The value as an integer: an integer parameter, or a real one that
    /// holds a whole number.
    pub fn integer(self) -> Option<i64> {
        match self {
            ParamNumber::Integer(i) => Some(i),
            ParamNumber::Real(x) if x.fract() == 0.0 && x.abs() < 9.0e15 => Some(x as i64),
            ParamNumber::Real(_) => None,
        }
    }

    pub fn as_f64(self) -> f64 {
        match self {
            ParamNumber::Integer(i) => i as f64,
            ParamNumber::Real(x) => x,
        }
    }
}

impl fmt::Display for ParamNumber {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamNumber::Integer(i) => write!(f, "{i}"),
            ParamNumber::Real(x) => write!(f, "{x}"),
        }
    }
}

/// One PARAM_VALUE: a parameter's name and value.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamValue {
    /// The parameter id, e.g. `MAV_GCS_SYSID` (printable ASCII).
    pub name: String,
    pub value: ParamNumber,
}

/// Whether `name` can be a parameter id: 1 to 16 printable ASCII characters.
pub fn valid_param_name(name: &str) -> bool {
    (1..=PARAM_ID_LEN).contains(&name.len()) && name.bytes().all(|b| b.is_ascii_graphic())
}

/// PARAM_REQUEST_READ of the parameter called `name` (param_index −1: by
/// name). Refuses a name that cannot be a parameter id.
pub fn encode_param_request_read(target: Target, name: &str) -> Result<MavMessage, EncodeError> {
    if !valid_param_name(name) {
        return Err(EncodeError::BadParamName { name: name.into() });
    }
    Ok(MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: target.system_id,
            target_component: target.component_id,
            param_id: name.into(),
        },
    ))
}

/// The integer range of a MAVLink parameter type; `None` for the reals.
fn integer_range(t: apm::MavParamType) -> Option<(f64, f64)> {
    use apm::MavParamType as T;
    Some(match t {
        T::MAV_PARAM_TYPE_UINT8 => (0.0, f64::from(u8::MAX)),
        T::MAV_PARAM_TYPE_INT8 => (f64::from(i8::MIN), f64::from(i8::MAX)),
        T::MAV_PARAM_TYPE_UINT16 => (0.0, f64::from(u16::MAX)),
        T::MAV_PARAM_TYPE_INT16 => (f64::from(i16::MIN), f64::from(i16::MAX)),
        T::MAV_PARAM_TYPE_UINT32 => (0.0, f64::from(u32::MAX)),
        T::MAV_PARAM_TYPE_INT32 => (f64::from(i32::MIN), f64::from(i32::MAX)),
        // A float32 holds these only up to 2^24 exactly anyway.
        T::MAV_PARAM_TYPE_UINT64 => (0.0, 2f64.powi(63)),
        T::MAV_PARAM_TYPE_INT64 => (-(2f64.powi(63)), 2f64.powi(63)),
        T::MAV_PARAM_TYPE_REAL32 | T::MAV_PARAM_TYPE_REAL64 => return None,
    })
}

/// Decodes a PARAM_VALUE; `Ok(None)` for any other message. Refuses a name
/// that is not printable ASCII, a non-finite value, and an integer
/// parameter whose float is not a whole number within its type.
pub fn decode_param_value(msg: &MavMessage) -> Result<Option<ParamValue>, DecodeError> {
    const N: &str = "PARAM_VALUE";
    let MavMessage::PARAM_VALUE(p) = msg else {
        return Ok(None);
    };
    let bytes: &[u8] = &p.param_id[..];
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    let bytes = &bytes[..end];
    if let Some(&bad) = bytes.iter().find(|b| !b.is_ascii_graphic()) {
        return Err(DecodeError::Invalid {
            message: N,
            field: "param_id",
            value: f64::from(bad),
            reason: "a parameter id is printable ASCII",
        });
    }
    if bytes.is_empty() {
        return Err(DecodeError::Invalid {
            message: N,
            field: "param_id",
            value: 0.0,
            reason: "a parameter id is not empty",
        });
    }
    let name = String::from_utf8_lossy(bytes).into_owned();
    let raw = f64::from(p.param_value);
    if !raw.is_finite() {
        return Err(DecodeError::NonFinite {
            message: N,
            field: "param_value",
            value: raw,
        });
    }
    let value = match integer_range(p.param_type) {
        None => ParamNumber::Real(raw),
        Some((lo, hi)) if raw.fract() == 0.0 && (lo..=hi).contains(&raw) => {
            ParamNumber::Integer(raw as i64)
        }
        Some(_) => {
            return Err(DecodeError::Invalid {
                message: N,
                field: "param_value",
                value: raw,
                reason: "an integer parameter comes as the float of a whole number within its type (ArduPilot's encoding)",
            })
        }
    };
    Ok(Some(ParamValue { name, value }))
}
