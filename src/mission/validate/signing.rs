//! `[signing]`: where the MAVLink signing key is (a file or an
//! environment variable, never the key itself).
//!
//! In: the raw table. Out: [`MissionSigning`], or `None` for unsigned links.

use super::*;

impl Ctx<'_> {
    /// `[signing]`: exactly one of `key_file` / `key_env`, naming where the
    /// key is; a value that looks like a key itself is refused.
    pub(super) fn signing(&self, raw: &Option<S<RawSigning>>) -> Result<Option<MissionSigning>> {
        use crate::link::signing::KeySource;
        let Some(t) = raw else { return Ok(None) };
        let r = t.get_ref();
        let (key, value, source) = match (&r.key_file, &r.key_env) {
            (Some(f), None) => ("signing.key_file", f, KeySource::File(f.get_ref().into())),
            (None, Some(e)) => ("signing.key_env", e, KeySource::Env(e.get_ref().clone())),
            (Some(_), Some(e)) => {
                return Err(self.invalid(
                    "signing.key_env",
                    self.line(e),
                    "give either key_file or key_env, not both",
                ))
            }
            (None, None) => {
                return Err(self.invalid(
                    "signing",
                    self.line(t),
                    "missing the key's place: add `key_file = \"path/to/key\"` or `key_env = \"TANDEM_SIGNING_KEY\"` (the file or variable holds 64 hex digits or a passphrase)",
                ))
            }
        };
        let text = value.get_ref().trim();
        let line = self.line(value);
        if text.is_empty() {
            return Err(self.invalid(
                key,
                line,
                "is empty: name the file or variable that holds the key",
            ));
        }
        if text.len() == 64 && text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(self.invalid(
                key,
                line,
                "looks like a key itself: keep the key out of the mission, put it in a file or an environment variable and name that here",
            ));
        }
        let variable_name = text.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')
            && !text.starts_with(|c: char| c.is_ascii_digit());
        if key == "signing.key_env" && !variable_name {
            return Err(self.invalid(
                key,
                line,
                format!("'{text}' is not an environment variable name: use letters, digits and _, e.g. \"TANDEM_SIGNING_KEY\""),
            ));
        }
        Ok(Some(MissionSigning {
            key: source,
            require_signed: self.flag(&r.require_signed, true),
            line,
        }))
    }
}
