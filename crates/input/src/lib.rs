//! Located validation of TOML input: every error names the source (file), the 1-based line and
//! column of the offending value, the field path and what is accepted.
//!
//! The crates that read configuration files (robot files in `ultrapose-kinematics`, scenarios
//! in `ultrapose-sim`) deserialize into structs whose values are [`toml::Spanned`], and check
//! them through a [`TomlText`]; each maps [`FieldError`] into its own error type.
//!
//! ```
//! use toml::Spanned;
//! use ultrapose_input::TomlText;
//!
//! #[derive(serde::Deserialize)]
//! struct Cfg { rate_hz: Spanned<f64> }
//!
//! let text = "# comment\nrate_hz = -5\n";
//! let src = TomlText::new(text, "cfg.toml");
//! let cfg: Cfg = src.parse().unwrap();
//! let err = src.in_range(&cfg.rate_hz, "rate_hz", 1.0, 1000.0, "Hz").unwrap_err();
//! assert_eq!(err.to_string(), "cfg.toml:2:11: rate_hz: -5 is outside the accepted range [1, 1000] Hz");
//! ```
#![warn(missing_docs)]

use std::fmt;
use std::ops::Range;

use toml::Spanned;

/// A malformed or out-of-range value, located in its source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// File name (or another name of the text source).
    pub source_name: String,
    /// 1-based line (0 when unknown).
    pub line: usize,
    /// 1-based column (0 when unknown).
    pub column: usize,
    /// Field path, e.g. `controller.sample_rate_hz`.
    pub field: String,
    /// What is wrong, including the accepted range.
    pub message: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}: {}",
            self.source_name, self.line, self.column, self.field, self.message
        )
    }
}

impl std::error::Error for FieldError {}

/// The largest input file read as a whole, bytes (1 MiB): scenarios, robot files, plans and
/// the setup files MICS.toml, REF.toml, NOISE.toml. A TOML file is some kilobytes; a larger
/// one is refused by [`read_text`] after reading no more than one byte past the limit.
pub const MAX_FILE_BYTES: usize = 1 << 20;

/// Reads the whole of `input` (named `source_name` in errors) as UTF-8 text, refusing more than
/// `max_bytes` bytes ([`MAX_FILE_BYTES`] for a TOML file) without reading further: memory stays
/// bounded for any file, a 2 GB one or `/dev/zero`.
///
/// ```
/// use ultrapose_input::read_text;
///
/// assert_eq!(read_text(&b"a = 1\n"[..], "s.toml", 64).unwrap(), "a = 1\n");
/// let big = "x = 1\n".repeat(100);
/// let err = read_text(big.as_bytes(), "s.toml", 64).unwrap_err();
/// assert_eq!(
///     err.to_string(),
///     "s.toml:11:5: (file): longer than 64 bytes; accepted: files of at most 64 bytes"
/// );
/// ```
///
/// # Errors
/// Longer than `max_bytes` (located where the limit is passed, field `(file)`), not UTF-8
/// (located at the first invalid byte, field `(encoding)`), or a read error (field `(file)`).
pub fn read_text(
    input: impl std::io::Read,
    source_name: &str,
    max_bytes: usize,
) -> Result<String, FieldError> {
    use std::io::Read;
    let mut data = Vec::new();
    let limit = u64::try_from(max_bytes)
        .unwrap_or(u64::MAX)
        .saturating_add(1);
    if let Err(e) = input.take(limit).read_to_end(&mut data) {
        return Err(TomlText::new("", source_name).error(
            None,
            "(file)",
            format!("read error: {e}"),
        ));
    }
    let prefix = |data: &[u8]| -> String {
        match std::str::from_utf8(data) {
            Ok(t) => t.to_string(),
            Err(e) => String::from_utf8_lossy(&data[..e.valid_up_to()]).into_owned(),
        }
    };
    if data.len() > max_bytes {
        let head = prefix(&data[..max_bytes]);
        return Err(TomlText::new(&head, source_name).error(
            Some(head.len()..head.len()),
            "(file)",
            format!("longer than {max_bytes} bytes; accepted: files of at most {max_bytes} bytes"),
        ));
    }
    String::from_utf8(data).map_err(|e| {
        let head = prefix(e.as_bytes());
        TomlText::new(&head, source_name).error(
            Some(head.len()..head.len()),
            "(encoding)",
            "not valid UTF-8 (text files are UTF-8)",
        )
    })
}

/// A bare TOML key (`dwell_s`, `sample-rate`), not punctuation the parser quotes (`]`).
fn is_key(k: &str) -> bool {
    !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// The text of a TOML source with its name, for locating errors.
#[derive(Debug, Clone, Copy)]
pub struct TomlText<'a> {
    text: &'a str,
    source_name: &'a str,
}

impl<'a> TomlText<'a> {
    /// Wraps `text` read from `source_name`.
    pub fn new(text: &'a str, source_name: &'a str) -> Self {
        Self { text, source_name }
    }

    /// The source's name.
    pub fn source_name(&self) -> &'a str {
        self.source_name
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, column)
    }

    /// An error at `span` (line 0, column 0 when `None`).
    pub fn error(
        &self,
        span: Option<Range<usize>>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> FieldError {
        let (line, column) = span.map_or((0, 0), |s| self.line_col(s.start));
        FieldError {
            source_name: self.source_name.to_string(),
            line,
            column,
            field: field.into(),
            message: message.into(),
        }
    }

    /// Deserializes the whole text; syntax errors, unknown and missing fields are located,
    /// and the field is the key the parser names, else the key whose value the error is in
    /// (a type error: `dwell_s = "40"`), else `(syntax)`.
    ///
    /// # Errors
    /// The located parse error.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, FieldError> {
        toml::from_str(self.text).map_err(|e| {
            let message = e.message().trim().to_string();
            // toml/serde name the key in backticks: "unknown field `foo`, expected ...".
            let field = message
                .split('`')
                .nth(1)
                .filter(|k| is_key(k))
                .map(str::to_string)
                .or_else(|| e.span().and_then(|s| self.key_before(s.start)))
                .unwrap_or_else(|| "(syntax)".to_string());
            self.error(e.span(), field, message)
        })
    }

    /// The key of the last `key = ...` line that starts at or before `offset` (the key a
    /// value at `offset` belongs to).
    fn key_before(&self, offset: usize) -> Option<String> {
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        self.text[..offset].lines().rev().find_map(|l| {
            let (key, _) = l.split_once('=')?;
            let key = key.trim();
            is_key(key).then(|| key.to_string())
        })
    }

    /// A finite value in the closed range `[lo, hi]` (`unit` for the message).
    ///
    /// # Errors
    /// Names the value, the field and the accepted range.
    pub fn in_range(
        &self,
        value: &Spanned<f64>,
        field: &str,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<f64, FieldError> {
        let v = *value.get_ref();
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            };
            Err(self.error(
                Some(value.span()),
                field,
                format!("{v} is outside the accepted range [{lo}, {hi}]{unit}"),
            ))
        }
    }

    /// An integer in the closed range `[lo, hi]`.
    ///
    /// # Errors
    /// Names the value, the field and the accepted range.
    pub fn in_range_int(
        &self,
        value: &Spanned<i64>,
        field: &str,
        lo: i64,
        hi: i64,
    ) -> Result<i64, FieldError> {
        let v = *value.get_ref();
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.error(
                Some(value.span()),
                field,
                format!("{v} is outside the accepted range [{lo}, {hi}]"),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_count_characters() {
        let t = TomlText::new("a = 1\nb = \"é\" # x\nc = 2\n", "s");
        assert_eq!(t.line_col(0), (1, 1));
        assert_eq!(t.line_col(6), (2, 1));
        // After the two-byte é: column counts characters, not bytes.
        let c = "a = 1\nb = \"é\" # x\n".len();
        assert_eq!(t.line_col(c), (3, 1));
        assert_eq!(t.line_col(10_000), (4, 1));
    }

    #[test]
    fn read_text_stops_one_byte_past_the_limit() {
        // An endless input: refused after max_bytes + 1 bytes, not read for ever.
        let e = read_text(std::io::repeat(b'#'), "zero", 1000).unwrap_err();
        assert_eq!((e.line, e.column, e.field.as_str()), (1, 1001, "(file)"));
        assert!(e.message.contains("at most 1000 bytes"), "{e}");
        // Exactly at the limit is accepted.
        assert_eq!(read_text(&[b'a'; 16][..], "s", 16).unwrap().len(), 16);
        let e = read_text(&b"a = 1\nb = \xff\n"[..], "s", 64).unwrap_err();
        assert_eq!((e.line, e.column, e.field.as_str()), (2, 5, "(encoding)"));
    }

    #[test]
    fn parse_errors_name_the_field() {
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct S {
            x: f64,
        }
        let e = TomlText::new("x = 1\ny = 2\n", "f.toml")
            .parse::<S>()
            .unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "y"));
        // A value of the wrong type or a missing value: the key it belongs to.
        let e = TomlText::new("# c\nx = \"40\"\n", "f.toml")
            .parse::<S>()
            .unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "x"), "{e}");
        let e = TomlText::new("x = \n", "f.toml").parse::<S>().unwrap_err();
        assert_eq!(e.field, "x");
        // No key to name.
        let e = TomlText::new("[x\n", "f.toml").parse::<S>().unwrap_err();
        assert_eq!(e.field, "(syntax)");
    }
}
