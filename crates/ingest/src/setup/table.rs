//! What the CSV setup tables (`TOF.csv`, `CAL.csv`, the recording of `noise fit`) share: lines
//! streamed with a bounded length, comments, blank lines and a byte-order mark skipped, cells
//! split and trimmed with their character columns (a cell may be quoted, as spreadsheets
//! write them: `"M1"`, `""` for a quote inside), numbers parsed with the problem named, and
//! the hints for values that look like milliseconds or microseconds where seconds are due.
//!
//! Errors are [`IngestError::Cell`]: the file, the 1-based line, the column's name and the
//! character where the cell starts (1-based).

use std::borrow::Cow;
use std::io::BufRead;

use crate::error::{IngestError, Result, snippet};
use crate::lines::{Line, LineReader};

/// The longest line of `TOF.csv`, `CAL.csv` or a noise recording accepted by default, bytes
/// (1 MiB, as [`super::MAX_SETUP_FILE_BYTES`]: a row for some ten thousand microphones).
/// Longer lines are refused without being stored, so memory stays bounded.
pub const DEFAULT_MAX_TABLE_LINE_BYTES: usize = 1 << 20;

/// One cell of a line: the character column where it starts (its first non-blank character,
/// 1-based) and its trimmed text (unquoted).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Cell<'t> {
    pub(crate) column: usize,
    pub(crate) text: Cow<'t, str>,
}

/// Splits `text` at commas into trimmed cells. A cell whose first non-blank character is `"`
/// is quoted: it ends at the next lone `"` (`""` is a quote inside it), and only blanks may
/// follow before the comma. Error: (character column, what is wrong).
pub(crate) fn split_cells(text: &str) -> std::result::Result<Vec<Cell<'_>>, (usize, String)> {
    Cells::new(text).collect()
}

/// The cells of a line, one by one, as [`split_cells`] splits them, without allocating (a
/// quoted cell with a `""` inside excepted: its text is unescaped into a new string). After
/// an error it ends.
pub(crate) struct Cells<'t> {
    /// The text after the last comma consumed; `None` once the line has ended.
    rest: Option<&'t str>,
    /// Characters of the line before `rest`.
    chars_before: usize,
}

impl<'t> Cells<'t> {
    pub(crate) fn new(text: &'t str) -> Self {
        Self {
            rest: Some(text),
            chars_before: 0,
        }
    }

    /// The cell at the start of `rest`, and the text after its comma (`None`: the last).
    fn cell(
        &self,
        rest: &'t str,
    ) -> std::result::Result<(Cell<'t>, Option<&'t str>, usize), (usize, String)> {
        let chars_before = self.chars_before;
        let body = rest.trim_start();
        let lead = rest.len() - body.len();
        let column = chars_before + rest[..lead].chars().count() + 1;
        let Some(quoted) = body.strip_prefix('"') else {
            return Ok(match rest.find(',') {
                None => (
                    Cell {
                        column,
                        text: Cow::Borrowed(rest.trim()),
                    },
                    None,
                    0,
                ),
                Some(i) => (
                    Cell {
                        column,
                        text: Cow::Borrowed(rest[..i].trim()),
                    },
                    Some(&rest[i + 1..]),
                    rest[..i].chars().count() + 1,
                ),
            });
        };
        // The closing quote: the first `"` not doubled.
        let (mut close, mut escaped) = (None, false);
        let mut it = quoted.char_indices().peekable();
        while let Some((i, c)) = it.next() {
            if c == '"' {
                if it.peek().map(|p| p.1) == Some('"') {
                    escaped = true;
                    it.next();
                } else {
                    close = Some(i);
                    break;
                }
            }
        }
        let Some(close) = close else {
            return Err((
                column,
                "unterminated quoted cell; accepted: a quoted cell that ends on its line".into(),
            ));
        };
        let inside = &quoted[..close];
        let text = if escaped {
            Cow::Owned(inside.replace("\"\"", "\"").trim().to_string())
        } else {
            Cow::Borrowed(inside.trim())
        };
        let cell = Cell { column, text };
        let after = &quoted[close + 1..];
        let tail = after.trim_start();
        // Bytes of `rest` up to the first non-blank after the closing quote.
        let used = lead + 1 + close + 1 + (after.len() - tail.len());
        match tail.chars().next() {
            None => Ok((cell, None, 0)),
            Some(',') => Ok((
                cell,
                Some(&rest[used + 1..]),
                rest[..used].chars().count() + 1,
            )),
            Some(_) => Err((
                chars_before + rest[..used].chars().count() + 1,
                format!(
                    "{:?} after the closing quote of a quoted cell; accepted: a comma or the end of the line",
                    snippet(tail)
                ),
            )),
        }
    }
}

impl<'t> Iterator for Cells<'t> {
    type Item = std::result::Result<Cell<'t>, (usize, String)>;

    fn next(&mut self) -> Option<Self::Item> {
        let rest = self.rest.take()?;
        Some(self.cell(rest).map(|(cell, next, chars)| {
            self.rest = next;
            self.chars_before += chars;
            cell
        }))
    }
}

/// The lines of a setup table, with the file's name for errors.
pub(crate) struct TableLines<R> {
    lines: LineReader<R>,
    pub(crate) source_name: String,
    /// The name of the first column, for errors about a whole line.
    pub(crate) first_column: String,
}

impl<R: BufRead> TableLines<R> {
    /// Lines of `input` of at most `max_line_bytes` (at least 64).
    pub(crate) fn new(
        input: R,
        source_name: impl Into<String>,
        max_line_bytes: usize,
        first_column: &str,
    ) -> Result<Self> {
        if !(64..=1 << 24).contains(&max_line_bytes) {
            return Err(IngestError::Parameter {
                name: "max_line_bytes",
                value: max_line_bytes as f64,
                accepted: "[64, 2^24] bytes",
            });
        }
        Ok(Self {
            lines: LineReader::new(input, max_line_bytes),
            source_name: source_name.into(),
            first_column: first_column.to_string(),
        })
    }

    /// The number of the last line read, 1-based (0 before the first).
    pub(crate) fn line(&self) -> u64 {
        self.lines.line()
    }

    /// An error at `column` (characters, 1-based) of `line`, in the column `column_name`.
    pub(crate) fn err(
        &self,
        line: u64,
        column_name: impl Into<String>,
        column: usize,
        message: impl Into<String>,
    ) -> IngestError {
        IngestError::Cell {
            source_name: self.source_name.clone(),
            line,
            column_name: column_name.into(),
            column,
            message: message.into(),
        }
    }

    /// The next line that is neither blank nor a comment (`#` first), without a byte-order
    /// mark on line 1. `rows` describes what the lines hold, for the error of a line that is
    /// too long or not UTF-8.
    pub(crate) fn next_text(&mut self, rows: &str) -> Result<Option<(u64, String)>> {
        let mut text = String::new();
        Ok(self
            .next_text_into(rows, &mut text)?
            .map(|line| (line, text)))
    }

    /// [`TableLines::next_text`] into `text` (cleared first; its capacity is reused, so a
    /// reader that keeps it does not allocate per line): the line's number, or `None` at the
    /// end of the input.
    pub(crate) fn next_text_into(&mut self, rows: &str, text: &mut String) -> Result<Option<u64>> {
        text.clear();
        loop {
            let last = self.lines.line();
            let next = self.lines.next_line().map_err(|error| IngestError::Io {
                source_name: self.source_name.clone(),
                line: last,
                error,
            })?;
            let (line, found) = match next {
                None => return Ok(None),
                Some((line, Line::Text(t))) => (line, t),
                Some((line, Line::TooLong)) => {
                    let max = self.lines.max_bytes();
                    return Err(self.err(
                        line,
                        self.first_column.clone(),
                        1,
                        format!("line longer than {max} bytes; accepted: {rows}"),
                    ));
                }
                Some((line, Line::NotUtf8)) => {
                    // A comment is not data, whatever its encoding (`# 20\xB0C` in Latin-1).
                    if crate::csv::is_comment(self.lines.bytes()) {
                        continue;
                    }
                    return Err(self.err(
                        line,
                        self.first_column.clone(),
                        1,
                        format!("the line is not valid UTF-8; accepted: {rows}"),
                    ));
                }
            };
            let found = if line == 1 {
                found.strip_prefix('\u{feff}').unwrap_or(found)
            } else {
                found
            };
            let t = found.trim();
            if t.is_empty() || t.starts_with('#') {
                continue;
            }
            text.push_str(found);
            return Ok(Some(line));
        }
    }

    /// The header row of a table whose first column is the time (TOF.csv, recordings): its
    /// line, text and cells, the first cell checked to name the time in seconds and not one of
    /// `names` (`names_are` says what they are, e.g. "a microphone"). Later errors about a
    /// whole line name that column. `shape` describes the accepted header.
    pub(crate) fn time_header(
        &mut self,
        shape: &str,
        names: &[String],
        names_are: &str,
    ) -> Result<(u64, String, Vec<Cell<'static>>)> {
        let Some((line, text)) = self.next_text("a header, then rows of TOFs")? else {
            let line = self.line() + 1;
            return Err(self.err(
                line,
                "time_s",
                1,
                format!("no header (the file is empty); accepted: a header of {shape}"),
            ));
        };
        let cells: Vec<Cell<'static>> = self
            .cells::<&str>(line, &text, &[])?
            .into_iter()
            .map(|c| Cell {
                column: c.column,
                text: Cow::Owned(c.text.into_owned()),
            })
            .collect();
        let (time_name, column) = (cells[0].text.to_string(), cells[0].column);
        let problem = if time_name.is_empty() {
            Some(format!(
                "header column 1 is empty; accepted: the time column's name, e.g. time_s ({shape})"
            ))
        } else if names.contains(&time_name) {
            Some(format!(
                "header column 1 {:?} is {names_are}; accepted: the time column first ({shape})",
                snippet(&time_name)
            ))
        } else {
            non_second_unit(&time_name).map(|unit| {
                format!(
                    "header column 1 {:?} declares the unit {unit}; accepted: times in seconds (a name such as time_s)",
                    snippet(&time_name)
                )
            })
        };
        if let Some(message) = problem {
            let name = if time_name.is_empty() {
                "time_s".to_string()
            } else {
                time_name
            };
            return Err(self.err(line, name, column, message));
        }
        self.first_column = time_name;
        Ok((line, text, cells))
    }

    /// The cells of `text` (line `line`), or the error of a broken quoted cell, in the
    /// column `names[k]` (`cell k+1` beyond `names`).
    pub(crate) fn cells<'t, S: AsRef<str>>(
        &self,
        line: u64,
        text: &'t str,
        names: &[S],
    ) -> Result<Vec<Cell<'t>>> {
        split_cells(text)
            .map_err(|(column, message)| self.split_error(line, text, column, message, names))
    }

    /// The cells of the row `text` (line `line`) of a table with the header `names`: as
    /// [`TableLines::cells`], and the error of [`TableLines::count_error`] unless there is
    /// one cell per name.
    pub(crate) fn row_cells<'t, S: AsRef<str>>(
        &self,
        line: u64,
        text: &'t str,
        names: &[S],
    ) -> Result<Vec<Cell<'t>>> {
        let cells = self.cells(line, text, names)?;
        if cells.len() != names.len() {
            let extra = cells.get(names.len());
            return Err(self.count_error(line, text, cells.len(), extra, names));
        }
        Ok(cells)
    }

    /// The error `message` of a broken quoted cell at `column` (characters, 1-based) of
    /// `text` (line `line`), in the column `names[k]` of the cell (`cell k+1` beyond `names`).
    pub(crate) fn split_error<S: AsRef<str>>(
        &self,
        line: u64,
        text: &str,
        column: usize,
        message: String,
        names: &[S],
    ) -> IngestError {
        let k = Cells::new(&text[..byte_of_char(text, column - 1)])
            .count()
            .saturating_sub(1);
        let name = names
            .get(k)
            .map_or_else(|| format!("cell {}", k + 1), |n| n.as_ref().to_string());
        self.err(line, name, column, message)
    }

    /// The error of a row of `count` cells where the header has `names.len()`: at the end of
    /// the line for a short row (in the first missing column), at the first extra cell
    /// `extra` (required then) for a long one.
    pub(crate) fn count_error<S: AsRef<str>>(
        &self,
        line: u64,
        text: &str,
        count: usize,
        extra: Option<&Cell<'_>>,
        names: &[S],
    ) -> IngestError {
        let n = names.len();
        let list = short_list(names);
        if count < n {
            self.err(
                line,
                names[count].as_ref(),
                text.chars().count() + 1,
                format!(
                    "missing: the row has {count} cells; accepted: the {n} cells of the header ({list})"
                ),
            )
        } else {
            let extra = extra.expect("count_error: a long row's first extra cell");
            self.err(
                line,
                format!("after {}", names[n - 1].as_ref()),
                extra.column,
                format!(
                    "unexpected cell {:?}: the row has {count} cells; accepted: the {n} cells of the header ({list})",
                    snippet(&extra.text),
                ),
            )
        }
    }
}

/// The byte offset of character `chars` of `text` (its length if shorter).
fn byte_of_char(text: &str, chars: usize) -> usize {
    text.char_indices()
        .nth(chars)
        .map_or(text.len(), |(i, _)| i)
}

/// `a, b, c` for at most 8 names, then `, ... (N in all)`; each name at most 40 characters.
pub(crate) fn short_list<S: AsRef<str>>(names: &[S]) -> String {
    let mut s = names
        .iter()
        .take(8)
        .map(|n| snippet(n.as_ref()))
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > 8 {
        s.push_str(&format!(", ... ({} in all)", names.len()));
    }
    s
}

/// A number cell: finite. Error: what is wrong (`empty cell`, `"x" is not a number`,
/// `"NaN" is not finite`), without the accepted range.
pub(crate) fn number(text: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(format!("{:?} is not finite", snippet(text))),
        Err(_) if text.is_empty() => Err("empty cell".to_string()),
        Err(_) => Err(format!("{:?} is not a number", snippet(text))),
    }
}

/// For a value outside a range in seconds whose magnitude suggests another unit: `" (TOFs
/// are in seconds: if this is 2.9 ms, write 2.9e-3)"`; empty otherwise.
pub(crate) fn seconds_hint(value: f64) -> String {
    let a = value.abs();
    let (unit, shift) = if (1.0..1e3).contains(&a) {
        ("ms", 3)
    } else if (1e3..1e6).contains(&a) {
        ("us", 6)
    } else {
        return String::new();
    };
    // The value in seconds, by moving the exponent of its shortest decimal form (exact,
    // where dividing by 1000 would round: 2.0408 / 1e3 = 2.0407999999999997e-3).
    let sci = format!("{value:e}");
    let seconds = match sci.split_once('e') {
        Some((mantissa, exp)) => match exp.parse::<i32>() {
            Ok(e) => format!("{mantissa}e{}", e - shift),
            Err(_) => sci,
        },
        None => sci,
    };
    format!(" (TOFs are in seconds: if this is {value} {unit}, write {seconds})")
}

/// The unit a column name declares by its last word (`time_ms`, `t [us]`, `time (min)`), if
/// that is a unit of time other than seconds.
pub(crate) fn non_second_unit(name: &str) -> Option<&'static str> {
    let lower = name.to_lowercase();
    let last = lower
        .split(|c: char| c == '_' || c == '(' || c == '[' || c == '/' || c.is_whitespace())
        .map(|w| w.trim_matches(|c: char| c == ')' || c == ']'))
        .rfind(|w| !w.is_empty())?;
    match last {
        "ms" | "msec" | "millisecond" | "milliseconds" => Some("ms"),
        "us" | "µs" | "μs" | "usec" | "microsecond" | "microseconds" => Some("us"),
        "ns" | "nanosecond" | "nanoseconds" => Some("ns"),
        "min" | "minute" | "minutes" => Some("min"),
        "h" | "hour" | "hours" => Some("h"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(line: &str) -> Vec<(usize, String)> {
        split_cells(line)
            .unwrap()
            .into_iter()
            .map(|c| (c.column, c.text.into_owned()))
            .collect()
    }

    #[test]
    fn cells_with_columns_quotes_and_blanks() {
        assert_eq!(
            texts("a, b ,,c"),
            [(1, "a"), (4, "b"), (7, ""), (8, "c")].map(|(c, t)| (c, t.to_string()))
        );
        assert_eq!(
            texts(" \"M 1\" ,\"say \"\"hi\"\"\",\"a,b\""),
            [(2, "M 1"), (9, "say \"hi\""), (22, "a,b")].map(|(c, t)| (c, t.to_string()))
        );
        // A quoted cell borrows its text unless a `""` inside must be unescaped.
        assert!(matches!(
            split_cells(" \" M1 \" ").unwrap()[0].text,
            Cow::Borrowed("M1")
        ));
        assert!(matches!(
            &split_cells("\"a\"\"\"").unwrap()[0].text,
            Cow::Owned(t) if t == "a\""
        ));
        // Columns count characters, not bytes.
        assert_eq!(texts("µ,x")[1].0, 3);
        assert_eq!(texts("")[0], (1, String::new()));
        assert_eq!(texts("1,")[1], (3, String::new()));
        let (column, message) = split_cells("a,\"open").unwrap_err();
        assert_eq!(column, 3);
        assert!(message.starts_with("unterminated quoted cell"), "{message}");
        let (column, message) = split_cells("a,\"b\" c,d").unwrap_err();
        assert_eq!(column, 7);
        assert!(
            message.starts_with("\"c,d\" after the closing quote"),
            "{message}"
        );
    }

    #[test]
    fn numbers_and_units() {
        assert_eq!(number("1e-3"), Ok(1e-3));
        assert_eq!(number(""), Err("empty cell".into()));
        assert_eq!(number("x"), Err("\"x\" is not a number".into()));
        assert_eq!(number("NaN"), Err("\"NaN\" is not finite".into()));
        assert_eq!(number("1e999"), Err("\"1e999\" is not finite".into()));
        assert_eq!(
            seconds_hint(2.9155),
            " (TOFs are in seconds: if this is 2.9155 ms, write 2.9155e-3)"
        );
        assert_eq!(
            seconds_hint(2915.5),
            " (TOFs are in seconds: if this is 2915.5 us, write 2.9155e-3)"
        );
        assert_eq!(
            seconds_hint(2.0408),
            " (TOFs are in seconds: if this is 2.0408 ms, write 2.0408e-3)"
        );
        assert_eq!(
            seconds_hint(-1.0),
            " (TOFs are in seconds: if this is -1 ms, write -1e-3)"
        );
        assert_eq!(seconds_hint(-0.5), "");
        assert_eq!(seconds_hint(2e6), "");
        for (name, unit) in [
            ("time_ms", Some("ms")),
            ("t [us]", Some("us")),
            ("Time (min)", Some("min")),
            ("time_h", Some("h")),
            ("t/ns", Some("ns")),
            ("time_s", None),
            ("t", None),
            ("ms_count_s", None),
            ("", None),
        ] {
            assert_eq!(non_second_unit(name), unit, "{name}");
        }
        assert_eq!(short_list(&["a", "b"]), "a, b");
        let many: Vec<String> = (0..10).map(|i| format!("M{i}")).collect();
        assert_eq!(
            short_list(&many),
            "M0, M1, M2, M3, M4, M5, M6, M7, ... (10 in all)"
        );
    }
}
