//! A TOML document walked by hand: every value and key keeps its span, so every error is
//! located at the offending value, and type errors name the field and the accepted range
//! (serde's messages name neither).

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};
use ultrapose_input::{FieldError, TomlText};

use crate::error::{IngestError, snippet};

/// A parsed document and its text, for located errors.
pub(crate) struct Doc<'a> {
    src: TomlText<'a>,
    text: &'a str,
}

/// A table with the span of its header (or inline braces).
#[derive(Clone)]
pub(crate) struct Table<'a, 'i> {
    pub(crate) map: &'a DeTable<'i>,
    pub(crate) span: Range<usize>,
    pub(crate) path: &'a str,
}

/// The accepted range of a number.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Accept {
    lo: f64,
    hi: f64,
    lo_closed: bool,
    hi_closed: bool,
    unit: &'static str,
    /// Appended to an out-of-range message (e.g. the millimetre hint of positions).
    hint: Option<fn(f64) -> String>,
}

impl Accept {
    /// The open interval `(lo, hi)` (`hi` may be infinite: finite values above `lo`).
    pub(crate) const fn open(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            hi,
            lo_closed: false,
            hi_closed: false,
            unit,
            hint: None,
        }
    }
    /// The interval `(lo, hi]`.
    pub(crate) const fn open_closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            hi,
            lo_closed: false,
            hi_closed: true,
            unit,
            hint: None,
        }
    }

    /// The interval `[lo, hi]`.
    pub(crate) const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            hi,
            lo_closed: true,
            hi_closed: true,
            unit,
            hint: None,
        }
    }

    /// The same range, with `hint(value)` appended to an out-of-range message.
    pub(crate) const fn with_hint(self, hint: fn(f64) -> String) -> Self {
        Self {
            hint: Some(hint),
            ..self
        }
    }

    fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && (v > self.lo || (self.lo_closed && v == self.lo))
            && (v < self.hi || (self.hi_closed && v == self.hi))
    }

    fn is_finite_only(&self) -> bool {
        self.lo == f64::NEG_INFINITY && self.hi == f64::INFINITY
    }

    /// `(0, 10000) m/s`, or `a finite number, m`.
    pub(crate) fn describe(&self) -> String {
        if self.is_finite_only() {
            return format!("a finite number, {}", self.unit);
        }
        let num = |v: f64| {
            if v.is_infinite() {
                if v > 0.0 { "inf" } else { "-inf" }.to_string()
            } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) {
                // 1e-7, not 0.0000001
                format!("{v:e}")
            } else {
                format!("{v}")
            }
        };
        format!(
            "{}{}, {}{} {}",
            if self.lo_closed { '[' } else { '(' },
            num(self.lo),
            num(self.hi),
            if self.hi_closed { ']' } else { ')' },
            self.unit
        )
    }
}

fn type_name(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date-time",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

impl<'a> Doc<'a> {
    /// Checks that `data` is UTF-8 and parses it as TOML; the closure gets the document.
    pub(crate) fn with<T>(
        data: &'a [u8],
        source_name: &'a str,
        f: impl FnOnce(&Doc<'a>, &Table<'_, '_>) -> Result<T, FieldError>,
    ) -> crate::Result<T> {
        if data.len() > super::MAX_SETUP_FILE_BYTES {
            // Located where the limit is passed (the prefix before it, as far as it is UTF-8).
            let head = &data[..super::MAX_SETUP_FILE_BYTES];
            let valid = match std::str::from_utf8(head) {
                Ok(t) => t,
                Err(e) => std::str::from_utf8(&head[..e.valid_up_to()]).unwrap_or(""),
            };
            let src = TomlText::new(valid, source_name);
            return Err(IngestError::Toml(src.error(
                Some(valid.len()..valid.len()),
                "(file)",
                format!(
                    "longer than {} bytes; accepted: setup files of at most {} bytes",
                    super::MAX_SETUP_FILE_BYTES,
                    super::MAX_SETUP_FILE_BYTES
                ),
            )));
        }
        let text = match std::str::from_utf8(data) {
            Ok(t) => t,
            Err(e) => {
                let valid = &data[..e.valid_up_to()];
                // `valid` is UTF-8 by construction.
                let prefix = std::str::from_utf8(valid).unwrap_or("");
                let src = TomlText::new(prefix, source_name);
                return Err(IngestError::Toml(src.error(
                    Some(prefix.len()..prefix.len()),
                    "(encoding)",
                    "not valid UTF-8 (TOML files are UTF-8 text)",
                )));
            }
        };
        let doc = Doc {
            src: TomlText::new(text, source_name),
            text,
        };
        let root = match DeTable::parse(text) {
            Ok(r) => r,
            Err(e) => {
                let span = e.span().unwrap_or(0..0);
                return Err(IngestError::Toml(doc.src.error(
                    Some(span),
                    "(syntax)",
                    format!("not valid TOML: {}", e.message()),
                )));
            }
        };
        let table = Table {
            map: root.get_ref(),
            span: 0..0,
            path: "",
        };
        f(&doc, &table).map_err(IngestError::Toml)
    }

    /// An error at `span`.
    pub(crate) fn err(
        &self,
        span: Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> FieldError {
        self.src.error(Some(span), field, message)
    }

    /// The text of a span, at most 40 characters.
    pub(crate) fn snippet(&self, span: &Range<usize>) -> String {
        snippet(self.text.get(span.clone()).unwrap_or("").trim())
    }

    /// Rejects keys of `t` not in `accepted`, the first in the file first.
    pub(crate) fn known_keys(
        &self,
        t: &Table<'_, '_>,
        accepted: &[&str],
    ) -> Result<(), FieldError> {
        let unknown = t
            .map
            .keys()
            .filter(|k| !accepted.contains(&k.get_ref().as_ref()))
            .min_by_key(|k| k.span().start);
        match unknown {
            None => Ok(()),
            Some(k) => Err(self.err(
                k.span(),
                join(t.path, k.get_ref()),
                format!("unknown key; accepted keys: {}", accepted.join(", ")),
            )),
        }
    }

    /// A required value: missing is an error at the table's header.
    pub(crate) fn required<'t, 'i>(
        &self,
        t: &Table<'t, 'i>,
        key: &str,
        what: &str,
    ) -> Result<&'t Spanned<DeValue<'i>>, FieldError> {
        t.map.get(key).ok_or_else(|| {
            let place = if t.path.is_empty() {
                "the file"
            } else {
                t.path
            };
            self.err(
                t.span.clone(),
                join(t.path, key),
                format!("missing in {place}; required: {what}"),
            )
        })
    }

    /// A number in `accept` (integers are accepted and converted).
    pub(crate) fn number(
        &self,
        v: &Spanned<DeValue<'_>>,
        field: &str,
        accept: Accept,
    ) -> Result<f64, FieldError> {
        let span = v.span();
        let value = match v.get_ref() {
            DeValue::Float(f) => f.as_str().parse::<f64>().ok(),
            DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
                .ok()
                .map(|i| i as f64),
            other => {
                return Err(self.err(
                    span,
                    field,
                    format!(
                        "expected a number, found {}; accepted: {}",
                        type_name(other),
                        accept.describe()
                    ),
                ));
            }
        };
        let text = self.snippet(&span);
        match value {
            Some(x) if accept.contains(x) => Ok(x),
            Some(x) if !x.is_finite() && (accept.is_finite_only() || accept.hint.is_some()) => {
                Err(self.err(
                    span,
                    field,
                    format!("{text} is not finite; accepted: {}", accept.describe()),
                ))
            }
            Some(x) => Err(self.err(
                span,
                field,
                format!(
                    "{text} is outside the accepted range {}{}",
                    accept.describe(),
                    accept.hint.map_or(String::new(), |h| h(x))
                ),
            )),
            None => Err(self.err(
                span,
                field,
                format!(
                    "{text} is not a representable number; accepted: {}",
                    accept.describe()
                ),
            )),
        }
    }

    /// An optional number in `accept`.
    pub(crate) fn opt_number(
        &self,
        t: &Table<'_, '_>,
        key: &str,
        accept: Accept,
    ) -> Result<Option<f64>, FieldError> {
        t.map
            .get(key)
            .map(|v| self.number(v, &join(t.path, key), accept))
            .transpose()
    }

    /// Three numbers in `accept`.
    pub(crate) fn vec3(
        &self,
        v: &Spanned<DeValue<'_>>,
        field: &str,
        accept: Accept,
    ) -> Result<[f64; 3], FieldError> {
        let what = |found: String| {
            format!(
                "expected an array of 3 numbers, found {found}; accepted: [x, y, z], each {}",
                accept.describe()
            )
        };
        let DeValue::Array(a) = v.get_ref() else {
            return Err(self.err(v.span(), field, what(type_name(v.get_ref()).into())));
        };
        if a.len() != 3 {
            return Err(self.err(
                v.span(),
                field,
                what(format!("an array of {} values", a.len())),
            ));
        }
        let mut out = [0.0; 3];
        for (k, e) in a.iter().enumerate() {
            out[k] = self.number(e, &format!("{field}[{k}]"), accept)?;
        }
        Ok(out)
    }

    /// A string.
    pub(crate) fn string<'v>(
        &self,
        v: &'v Spanned<DeValue<'_>>,
        field: &str,
        what: &str,
    ) -> Result<&'v str, FieldError> {
        match v.get_ref() {
            DeValue::String(s) => Ok(s.as_ref()),
            other => Err(self.err(
                v.span(),
                field,
                format!(
                    "expected a string, found {}; accepted: {what}",
                    type_name(other)
                ),
            )),
        }
    }

    /// A table (`[name]` or an inline table).
    pub(crate) fn table<'t, 'i>(
        &self,
        v: &'t Spanned<DeValue<'i>>,
        path: &'t str,
        what: &str,
    ) -> Result<Table<'t, 'i>, FieldError> {
        match v.get_ref() {
            DeValue::Table(map) => Ok(Table {
                map,
                span: v.span(),
                path,
            }),
            other => Err(self.err(
                v.span(),
                path,
                format!(
                    "expected a table, found {}; accepted: {what}",
                    type_name(other)
                ),
            )),
        }
    }

    /// The tables of an array of tables (`[[name]]` entries or an inline array of tables),
    /// with their spans; `what` describes one entry.
    pub(crate) fn tables<'t, 'i>(
        &self,
        v: &'t Spanned<DeValue<'i>>,
        field: &str,
        what: &str,
    ) -> Result<Vec<(&'t DeTable<'i>, Range<usize>)>, FieldError> {
        let DeValue::Array(a) = v.get_ref() else {
            return Err(self.err(
                v.span(),
                field,
                format!(
                    "expected an array of tables ([[{field}]] entries), found {}; accepted: {what}",
                    type_name(v.get_ref())
                ),
            ));
        };
        a.iter()
            .enumerate()
            .map(|(k, e)| match e.get_ref() {
                DeValue::Table(t) => Ok((t, e.span())),
                other => Err(self.err(
                    e.span(),
                    format!("{field}[{k}]"),
                    format!(
                        "expected a table, found {}; accepted: {what}",
                        type_name(other)
                    ),
                )),
            })
            .collect()
    }

    /// Line of a span, for messages that refer to another place.
    pub(crate) fn line_of(&self, span: &Range<usize>) -> usize {
        self.src.line_col(span.start).0
    }
}

/// `path.key`, or `key` at the top.
pub(crate) fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}
