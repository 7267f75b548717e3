//! Mission file errors: every one names the file (when loaded from one), the
//! 1-based line and the dotted key, and says what to change.

use std::ops::Range;
use toml::de::{DeTable, DeValue};

/// Why a mission file was refused.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The file could not be read.
    #[error("{file}: cannot read the mission file: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The TOML itself is malformed, or a key is unknown or of the wrong type.
    #[error("{}line {line}, column {column}: {}{message}", file_prefix(.file), key_prefix(.key))]
    Syntax {
        file: Option<String>,
        line: usize,
        column: usize,
        /// The dotted key at the error, when the position lies on one.
        key: Option<String>,
        message: String,
    },
    /// The TOML is well formed but a value is not acceptable.
    #[error("{}line {line}: {key}: {message}", file_prefix(.file))]
    Invalid {
        file: Option<String>,
        /// Dotted key, e.g. `phases[2].formation` (array indices from 0).
        key: String,
        line: usize,
        /// What is wrong and what to change.
        message: String,
    },
}

fn file_prefix(file: &Option<String>) -> String {
    match file {
        Some(f) => format!("{f}: "),
        None => String::new(),
    }
}

fn key_prefix(key: &Option<String>) -> String {
    match key {
        Some(k) => format!("{k}: "),
        None => String::new(),
    }
}

impl MissionError {
    /// The 1-based line the error points at (none for I/O errors).
    pub fn line(&self) -> Option<usize> {
        match self {
            MissionError::Io { .. } => None,
            MissionError::Syntax { line, .. } | MissionError::Invalid { line, .. } => Some(*line),
        }
    }

    /// The dotted key the error is about, when known.
    pub fn key(&self) -> Option<&str> {
        match self {
            MissionError::Io { .. } => None,
            MissionError::Syntax { key, .. } => key.as_deref(),
            MissionError::Invalid { key, .. } => Some(key),
        }
    }

    /// The same error, now saying which file it came from.
    pub(crate) fn in_file(self, name: &str) -> MissionError {
        match self {
            MissionError::Io { .. } => self,
            MissionError::Syntax {
                line,
                column,
                key,
                message,
                ..
            } => MissionError::Syntax {
                file: Some(name.to_string()),
                line,
                column,
                key,
                message,
            },
            MissionError::Invalid {
                key, line, message, ..
            } => MissionError::Invalid {
                file: Some(name.to_string()),
                key,
                line,
                message,
            },
        }
    }
}

/// Byte offsets → 1-based line and column.
pub(crate) struct LineIndex<'a> {
    text: &'a str,
    line_starts: Vec<usize>,
}

impl<'a> LineIndex<'a> {
    pub fn new(text: &'a str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { text, line_starts }
    }

    /// 1-based line of a byte offset (offsets past the end give the last line).
    pub fn line(&self, offset: usize) -> usize {
        match self.line_starts.binary_search(&offset) {
            Ok(i) => i + 1,
            Err(i) => i,
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_column(&self, offset: usize) -> (usize, usize) {
        let line = self.line(offset);
        let start = self.line_starts[line - 1];
        let end = offset.min(self.text.len()).max(start);
        let column = self
            .text
            .get(start..end)
            .map(|s| s.chars().count())
            .unwrap_or(0)
            + 1;
        (line, column)
    }

    /// Turns a TOML parse or deserialisation error into a [`MissionError`],
    /// naming the dotted key that the error's span lies on.
    pub fn toml_error(&self, err: &toml::de::Error) -> MissionError {
        let offset = err.span().map(|s| s.start).unwrap_or(0);
        let (line, column) = self.line_column(offset);
        MissionError::Syntax {
            file: None,
            line,
            column,
            key: key_path_at(self.text, offset),
            message: err.message().trim().to_string(),
        }
    }
}

/// The dotted key whose name or value covers `offset`, the deepest one first.
/// The document is parsed a second time, which only happens on an error.
fn key_path_at(text: &str, offset: usize) -> Option<String> {
    let doc = DeTable::parse(text).ok()?;
    search_table(doc.get_ref(), offset, "")
}

fn covers(span: Range<usize>, offset: usize) -> bool {
    span.start <= offset && offset < span.end.max(span.start + 1)
}

fn search_table(table: &DeTable<'_>, offset: usize, prefix: &str) -> Option<String> {
    for (key, value) in table.iter() {
        let path = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        if covers(key.span(), offset) {
            return Some(path);
        }
        if let Some(found) = search_value(value.get_ref(), value.span(), offset, &path) {
            return Some(found);
        }
    }
    None
}

fn search_value(
    value: &DeValue<'_>,
    span: Range<usize>,
    offset: usize,
    path: &str,
) -> Option<String> {
    // Tables of `[[array]]` or `[header]` form have the header as their span
    // and their keys elsewhere: always look inside before looking at the span.
    match value {
        DeValue::Table(inner) => {
            if let Some(found) = search_table(inner, offset, path) {
                return Some(found);
            }
        }
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let item_path = format!("{path}[{i}]");
                if let Some(found) = search_value(item.get_ref(), item.span(), offset, &item_path) {
                    return Some(found);
                }
            }
        }
        _ => {}
    }
    covers(span, offset).then(|| path.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_are_one_based() {
        let text = "a = 1\nbb = 2\n\nc = 3";
        let index = LineIndex::new(text);
        assert_eq!(index.line_column(0), (1, 1));
        assert_eq!(index.line_column(6), (2, 1));
        assert_eq!(index.line_column(9), (2, 4));
        assert_eq!(index.line_column(13), (3, 1));
        assert_eq!(index.line_column(14), (4, 1));
        assert_eq!(index.line(1000), 4);
    }

    #[test]
    fn finds_the_dotted_key_at_an_offset() {
        let text = "name = \"x\"\n[ugv]\nmax_speed_mps = 3\n[[phases]]\nkind = \"hold\"\n[[phases]]\nkind = \"ride\"\n";
        let at = |needle: &str| text.find(needle).unwrap();
        assert_eq!(
            key_path_at(text, at("3")).as_deref(),
            Some("ugv.max_speed_mps")
        );
        assert_eq!(
            key_path_at(text, at("\"ride\"")).as_deref(),
            Some("phases[1].kind")
        );
        assert_eq!(
            key_path_at(text, at("max_speed")).as_deref(),
            Some("ugv.max_speed_mps")
        );
        assert_eq!(key_path_at(text, 0).as_deref(), Some("name"));
    }
}
