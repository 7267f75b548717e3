//! A mission's signing: the key its `[signing]` table (or
//! `--signing-key-file`) names, loaded, with errors that name the file, the
//! line and the key.

use crate::link::signing::{KeyError, KeySource, SigningKey, SigningSetup};
use crate::mission::{Mission, MissionError};
use std::path::Path;

/// The key a mission file's `[signing]` names, with errors that name the
/// file, the line and the key; `None` without `[signing]`.
pub fn mission_signing(
    mission: &Mission,
    mission_file: &Path,
) -> Result<Option<SigningSetup>, MissionError> {
    let Some(s) = &mission.signing else {
        return Ok(None);
    };
    let source = match &s.key {
        KeySource::File(p) if p.is_relative() => KeySource::File(
            mission_file
                .parent()
                .map_or_else(|| p.clone(), |dir| dir.join(p)),
        ),
        other => other.clone(),
    };
    let key = SigningKey::load(&source).map_err(|e| MissionError::Invalid {
        file: Some(mission_file.display().to_string()),
        key: s.key_name().to_string(),
        line: s.line,
        message: e.to_string(),
    })?;
    Ok(Some(SigningSetup {
        key,
        require_signed: s.require_signed,
    }))
}

/// The signing of a flight: `--signing-key-file` when given (the mission's
/// `require_signed` still applies, default on), else the mission's.
pub fn flight_signing(
    mission: &Mission,
    mission_file: &Path,
    key_file: Option<&Path>,
) -> Result<Option<SigningSetup>, SigningError> {
    match key_file {
        Some(path) => Ok(Some(SigningSetup {
            key: SigningKey::load(&KeySource::File(path.to_path_buf()))
                .map_err(SigningError::KeyFile)?,
            require_signed: mission.signing.as_ref().is_none_or(|s| s.require_signed),
        })),
        None => Ok(mission_signing(mission, mission_file)?),
    }
}

/// Why a flight's signing could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SigningError {
    #[error("--signing-key-file: {0}")]
    KeyFile(#[source] KeyError),
    #[error(transparent)]
    Mission(#[from] MissionError),
}
