//! The measurement CSV format, version 1 (`docs/formats-measurements.md`):
//!
//! ```text
//! # ultrapose-measurements v1 tof_s
//! time_s,sender,M1,M2,M3,temperature_c
//! 0.00,S,2.9155e-3,2.9240e-3,2.9240e-3,20.1
//! 0.02,S,2.9157e-3,,2.9238e-3,
//! ```
//!
//! Line 1 names the format, its version and the value kind (`tof_s` or `counts`); the header
//! row starts with `time_s,sender`, then one column per channel, optionally ending with
//! `temperature_c`. Empty cells are missing readings; lines starting with `#` (in any
//! encoding: a Latin-1 comment is not data) and blank lines are ignored; cells are trimmed;
//! there is no quoting (names cannot contain commas). A UTF-8 byte-order mark before the
//! format line is ignored.

use std::io::BufRead;

use crate::Format;
use crate::error::{IngestError, Problem, Result, snippet};
use crate::lines::{Line, LineReader, LineReaderDebug};
use crate::record::{
    ASSUMED_SPEED_RANGE_M_S, ChannelPlace, Decoded, DistanceConversion, Measurement,
    MeasurementSource, ReaderOptions, SkipCounts, Validator, ValueKind, handle,
};

/// The format name in the first line of CSV and JSON-lines files.
pub const FORMAT_NAME: &str = "ultrapose-measurements";
/// The format version this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// Streams a measurement CSV file.
#[derive(Debug)]
pub struct CsvReader<R> {
    lines: LineReaderDebug<R>,
    st: State,
}

#[derive(Debug)]
pub(crate) struct State {
    pub(crate) source_name: String,
    pub(crate) validator: Validator,
    pub(crate) channels: Vec<String>,
    pub(crate) senders: Vec<String>,
    pub(crate) skipped: SkipCounts,
    pub(crate) record: Measurement,
    has_temperature: bool,
    /// Each channel's place in the header.
    pub(crate) channel_places: Vec<ChannelPlace>,
}

impl State {
    pub(crate) fn new(source_name: String, options: ReaderOptions, kind: ValueKind) -> Self {
        Self {
            source_name,
            validator: Validator::new(options, kind),
            channels: Vec::new(),
            senders: Vec::new(),
            skipped: SkipCounts::default(),
            record: Measurement {
                line: 0,
                time_s: 0.0,
                sender: 0,
                values: Vec::new(),
                temperature_c: None,
            },
            has_temperature: false,
            channel_places: Vec::new(),
        }
    }

    /// A header error about the whole line `line`.
    pub(crate) fn header_error(&self, line: u64, message: String) -> IngestError {
        self.header_at(line, 0, "", message)
    }

    /// A header error at `column` (1-based byte offset) of `line`, about `field`.
    pub(crate) fn header_at(
        &self,
        line: u64,
        column: usize,
        field: &str,
        message: String,
    ) -> IngestError {
        IngestError::Header {
            source_name: self.source_name.clone(),
            line,
            column,
            field: if column == 0 {
                String::new()
            } else {
                snippet(field)
            },
            message,
        }
    }

    /// Interns a sender name (at most `max_senders`).
    pub(crate) fn sender_index(&mut self, name: &str) -> std::result::Result<usize, Problem> {
        if name.is_empty() || name.chars().any(|c| c.is_control()) {
            return Err(Problem::Malformed {
                expected: "a non-empty sender name without control characters".into(),
            });
        }
        if let Some(i) = self.senders.iter().position(|s| s == name) {
            return Ok(i);
        }
        if self.senders.len() >= self.validator.options.max_senders {
            return Err(Problem::OutOfRange {
                value: (self.senders.len() + 1) as f64,
                accepted: format!(
                    "at most {} distinct sender names",
                    self.validator.options.max_senders
                ),
            });
        }
        self.senders.push(name.to_string());
        Ok(self.senders.len() - 1)
    }

    /// Sets the channel names of the header at `line`: `names` holds each name with its
    /// column (1-based byte offset); `label(i)` names channel `i`'s place in the header
    /// (`header column 3`, `channels[0]`), and `end` is the column one past the header.
    pub(crate) fn set_channels(
        &mut self,
        line: u64,
        names: Vec<(usize, String)>,
        end: usize,
        label: impl Fn(usize) -> String,
    ) -> Result<()> {
        if names.is_empty() {
            return Err(self.header_at(
                line,
                end,
                "channel",
                format!(
                    "missing: {} is not there (no channel columns); accepted: at least one channel name",
                    label(0)
                ),
            ));
        }
        let max = self.validator.options.max_channels;
        if names.len() > max {
            let (column, name) = &names[max];
            return Err(self.header_at(
                line,
                *column,
                name,
                format!(
                    "{} {:?} is channel {}; accepted: at most {max} channels",
                    label(max),
                    snippet(name),
                    max + 1
                ),
            ));
        }
        for (i, (column, n)) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(self.header_at(
                    line,
                    *column,
                    "channel",
                    format!(
                        "{} is an empty name; accepted: a channel name (a microphone of MICS.toml)",
                        label(i)
                    ),
                ));
            }
            if let Some(j) = names[..i].iter().position(|(_, m)| m == n) {
                return Err(self.header_at(
                    line,
                    *column,
                    n,
                    format!(
                        "{} {:?} repeats {}; accepted: unique channel names",
                        label(i),
                        snippet(n),
                        label(j)
                    ),
                ));
            }
        }
        self.record.values = vec![None; names.len()];
        self.channel_places = names
            .iter()
            .enumerate()
            .map(|(i, (column, _))| ChannelPlace {
                line,
                column: *column,
                label: label(i),
            })
            .collect();
        self.channels = names.into_iter().map(|(_, n)| n).collect();
        Ok(())
    }
}

/// The cells of a header row: (1-based byte offset of the cell's first non-blank byte,
/// trimmed text).
fn header_cells(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start = 0;
    for cell in text.split(',') {
        let lead = cell.len() - cell.trim_start().len();
        out.push((start + lead + 1, cell.trim()));
        start += cell.len() + 1;
    }
    out
}

/// The columns the header row must start with.
const LEADING_COLUMNS: [&str; 2] = ["time_s", "sender"];

/// Checks the header row `text` (line `line`) and sets the channels.
fn parse_header_row(st: &mut State, line: u64, text: &str) -> Result<()> {
    let shape = "the header row is time_s,sender,<channel names>[,temperature_c]";
    let cells = header_cells(text);
    let end = text.len() + 1;
    for (k, want) in LEADING_COLUMNS.iter().enumerate() {
        match cells.get(k) {
            Some(&(_, name)) if name == *want => {}
            Some(&(column, name)) => {
                return Err(st.header_at(
                    line,
                    column,
                    name,
                    format!(
                        "header column {} is {:?}, an unknown column; expected {want} ({shape})",
                        k + 1,
                        snippet(name)
                    ),
                ));
            }
            None => {
                return Err(st.header_at(
                    line,
                    end,
                    want,
                    format!("missing: header column {} {want}; {shape}", k + 1),
                ));
            }
        }
    }
    let mut names: Vec<(usize, String)> = Vec::with_capacity(cells.len() - 2);
    for (k, &(column, name)) in cells.iter().enumerate().skip(2) {
        if let Some(j) = LEADING_COLUMNS.iter().position(|c| *c == name) {
            return Err(st.header_at(
                line,
                column,
                name,
                format!(
                    "header column {} {name:?} repeats column {}; accepted: channel names other than time_s and sender",
                    k + 1,
                    j + 1
                ),
            ));
        }
        if name == "temperature_c" {
            if k + 1 != cells.len() {
                return Err(st.header_at(
                    line,
                    column,
                    name,
                    format!(
                        "header column {} is temperature_c, which must be the last column ({shape})",
                        k + 1
                    ),
                ));
            }
            st.has_temperature = true;
            continue;
        }
        names.push((column, name.to_string()));
    }
    st.set_channels(line, names, end, |i| format!("header column {}", i + 3))
}

/// For a first line that looks like another input format than `reading`: which one, as the
/// hint `"; this looks like JSON lines: read it as Format::JsonLines"` (the [`Format`] to
/// read it with; a front end names its own option for it), else nothing.
pub(crate) fn other_format_hint(text: &str, reading: Format) -> &'static str {
    let t = text.trim();
    let (looks_like, hint) = if t.starts_with('{') {
        (
            Format::JsonLines,
            "; this looks like JSON lines: read it as Format::JsonLines",
        )
    } else if t
        .strip_prefix('#')
        .is_some_and(|r| r.trim_start().starts_with(FORMAT_NAME))
    {
        (
            Format::Csv,
            "; this looks like the format line of a measurement CSV file: read it as Format::Csv",
        )
    } else if t.starts_with(|c: char| c.is_ascii_alphabetic()) && t.contains(',') {
        (
            Format::Csv,
            "; this looks like a CSV header row: read a measurement CSV file as Format::Csv",
        )
    } else if is_prototype_line(t) {
        (
            Format::Prototype,
            "; this looks like a prototype counter file (App. E): read it as Format::Prototype",
        )
    } else {
        return "";
    };
    if looks_like == reading { "" } else { hint }
}

/// A prototype line: 4 (or 5) unsigned counter readings in 7-character columns (App. E).
fn is_prototype_line(t: &str) -> bool {
    let mut n = 0;
    for number in t.split_whitespace() {
        n += 1;
        if n > 5 || number.len() > 7 || !number.bytes().all(|b| b.is_ascii_digit()) {
            return false;
        }
    }
    n >= 4
}

/// Parses the first line `# ultrapose-measurements v1 <kind>`, for kind `distance_m` with a
/// fifth token `assumed_speed_m_s=<m/s>` or `assumed_temperature_c=<degC>`.
fn parse_magic(
    st: &State,
    line: u64,
    text: &str,
) -> Result<(ValueKind, Option<DistanceConversion>)> {
    // (1-based byte column, token) of the first six tokens.
    let mut tokens: Vec<(usize, &str)> = Vec::with_capacity(6);
    let mut rest = text;
    while tokens.len() < 6 {
        let t = rest.trim_start();
        if t.is_empty() {
            break;
        }
        let start = text.len() - t.len();
        let len = t.find(char::is_whitespace).unwrap_or(t.len());
        tokens.push((start + 1, &t[..len]));
        rest = &t[len..];
    }
    let expected = format!(
        "expected the format line \"# {FORMAT_NAME} v{FORMAT_VERSION} tof_s\" (or counts, or distance_m assumed_speed_m_s=<m/s>)"
    );
    if !(4..=5).contains(&tokens.len()) || tokens[0].1 != "#" || tokens[1].1 != FORMAT_NAME {
        return Err(st.header_error(
            line,
            format!(
                "{expected}, got {:?}{}",
                snippet(text),
                other_format_hint(text, Format::Csv)
            ),
        ));
    }
    let (column, version) = tokens[2];
    if version != format!("v{FORMAT_VERSION}") {
        return Err(st.header_at(
            line,
            column,
            "version",
            format!(
                "unsupported format version {:?}; this reader knows v{FORMAT_VERSION}",
                snippet(version)
            ),
        ));
    }
    let (column, kind) = tokens[3];
    if kind == DISTANCE_KIND {
        let end = text.trim_end().len() + 1;
        let Some(&(column, setting)) = tokens.get(4) else {
            return Err(st.header_at(
                line,
                end,
                "assumed_speed_m_s",
                format!(
                    "missing: distance readings need the sound speed the device assumed; accepted: \"distance_m assumed_speed_m_s=<m/s in [{}, {}]>\" or \"distance_m assumed_temperature_c=<degC in [-60, 100]>\"",
                    ASSUMED_SPEED_RANGE_M_S.0, ASSUMED_SPEED_RANGE_M_S.1
                ),
            ));
        };
        return distance_setting(setting)
            .map(|d| (ValueKind::TofS, Some(d)))
            .map_err(|(field, message)| st.header_at(line, column, field, message));
    }
    if let Some(&(column, extra)) = tokens.get(4) {
        return Err(st.header_at(
            line,
            column,
            extra,
            format!(
                "unexpected {:?} after the value kind {kind}; only distance_m takes a setting",
                snippet(extra)
            ),
        ));
    }
    ValueKind::from_name(kind)
        .map(|k| (k, None))
        .ok_or_else(|| {
            st.header_at(
                line,
                column,
                "values",
                format!(
                    "value kind {:?}: expected tof_s, counts or distance_m",
                    snippet(kind)
                ),
            )
        })
}

/// The value kind of distance readings in the format line and the JSON-lines header.
pub(crate) const DISTANCE_KIND: &str = "distance_m";

/// Parses `assumed_speed_m_s=<m/s>` or `assumed_temperature_c=<degC>`; on error the field
/// name and the message.
fn distance_setting(
    setting: &str,
) -> std::result::Result<DistanceConversion, (&'static str, String)> {
    let (key, value) = setting.split_once('=').unwrap_or((setting, ""));
    let field = match key {
        "assumed_speed_m_s" => "assumed_speed_m_s",
        "assumed_temperature_c" => "assumed_temperature_c",
        _ => {
            return Err((
                "assumed_speed_m_s",
                format!(
                    "{:?} is not a distance setting; accepted: assumed_speed_m_s=<m/s> or assumed_temperature_c=<degC>",
                    snippet(setting)
                ),
            ));
        }
    };
    let v: f64 = value
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .ok_or_else(|| {
            (
                field,
                format!("{:?} is not a finite number", snippet(value)),
            )
        })?;
    distance_conversion(field, v).map_err(|m| (field, m))
}

/// The conversion of a header's `assumed_speed_m_s` or `assumed_temperature_c` value; on
/// error the message with the accepted range.
pub(crate) fn distance_conversion(
    field: &str,
    v: f64,
) -> std::result::Result<DistanceConversion, String> {
    if field == "assumed_temperature_c" {
        DistanceConversion::from_temperature(v)
            .map_err(|_| format!("{v} is outside the accepted range [-60, 100] degC"))
    } else {
        DistanceConversion::from_speed(v).map_err(|_| {
            format!(
                "{v} is outside the accepted range [{}, {}] m/s",
                ASSUMED_SPEED_RANGE_M_S.0, ASSUMED_SPEED_RANGE_M_S.1
            )
        })
    }
}

impl<R: BufRead> CsvReader<R> {
    /// Reads the format line and the header row of `input` (named `source_name` in errors).
    ///
    /// # Errors
    /// A missing or invalid format line or header, an unsupported version, I/O errors,
    /// invalid options.
    pub fn new(input: R, source_name: impl Into<String>, options: ReaderOptions) -> Result<Self> {
        options.check()?;
        let mut lines = LineReader::new(input, options.max_line_bytes);
        let mut st = State::new(source_name.into(), options, ValueKind::TofS);
        let io = |st: &State, line, error| IngestError::Io {
            source_name: st.source_name.clone(),
            line,
            error,
        };
        // Line 1: the format line.
        let kind = match lines.next_line() {
            Err(e) => return Err(io(&st, 0, e)),
            Ok(None) => return Err(st.header_error(1, "empty input: no format line".into())),
            Ok(Some((_, Line::Text(t)))) => parse_magic(&st, 1, t)?,
            Ok(Some((_, Line::TooLong))) => {
                let max = lines.max_bytes();
                return Err(st.header_error(1, format!("format line longer than {max} bytes")));
            }
            Ok(Some(_)) => {
                return Err(st.header_error(
                    1,
                    format!("format line not UTF-8{}", encoding_hint(lines.bytes())),
                ));
            }
        };
        (st.validator.kind, st.validator.distance) = kind;
        // The header row: first line that is neither blank nor a comment.
        loop {
            let n = lines.line() + 1;
            match lines.next_line() {
                Err(e) => return Err(io(&st, n - 1, e)),
                Ok(None) => return Err(st.header_error(n, "no header row".into())),
                Ok(Some((_, Line::Text(t)))) => {
                    let trimmed = t.trim();
                    if trimmed.is_empty() || trimmed.starts_with('#') {
                        continue;
                    }
                    parse_header_row(&mut st, n, t)?;
                    break;
                }
                Ok(Some((_, Line::NotUtf8))) => {
                    if is_comment(lines.bytes()) {
                        continue;
                    }
                    return Err(st.header_error(n, "the header row is not valid UTF-8".into()));
                }
                Ok(Some(_)) => {
                    let max = lines.max_bytes();
                    return Err(st.header_error(n, format!("header row longer than {max} bytes")));
                }
            }
        }
        Ok(Self {
            lines: LineReaderDebug(lines),
            st,
        })
    }
}

/// True for a comment line (first non-blank byte `#`), whatever its encoding: a comment in
/// Latin-1 (`# 20\xB0C`) is not data.
pub(crate) fn is_comment(bytes: &[u8]) -> bool {
    bytes.trim_ascii_start().first() == Some(&b'#')
}

/// For a first line that is not UTF-8: `"; it looks like UTF-16 (...): save the file as
/// UTF-8"` when it starts with a UTF-16 byte-order mark, else nothing.
pub(crate) fn encoding_hint(bytes: &[u8]) -> &'static str {
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        "; it looks like UTF-16 (a byte-order mark FF FE or FE FF): save the file as UTF-8"
    } else {
        ""
    }
}

/// For a line with `extra` more fields than the header: whether decimal commas would explain
/// them (`2,684e-3` for `2.684e-3`: an integer cell followed by a cell of digits, at least
/// `extra` such pairs; for counter readings, which are integers, only in the time column).
/// Returns the column (1-based byte offset) of the first such pair and the hint.
fn decimal_comma_hint(text: &str, extra: usize, counts: bool) -> Option<(usize, String)> {
    fn integer(c: &str) -> bool {
        let d = c.strip_prefix(['+', '-']).unwrap_or(c);
        !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())
    }
    fn fraction(c: &str) -> bool {
        let (digits, exp) = match c.find(['e', 'E']) {
            Some(i) => (&c[..i], Some(&c[i + 1..])),
            None => (c, None),
        };
        !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) && exp.is_none_or(integer)
    }
    let mut first: Option<(usize, &str, &str)> = None;
    let mut pairs = 0usize;
    let mut column = 1usize;
    let mut previous: Option<(usize, usize, &str)> = None; // (index, column, trimmed text)
    for (k, cell) in text.split(',').enumerate() {
        let here = column + (cell.len() - cell.trim_start().len());
        column += cell.len() + 1;
        let c = cell.trim();
        if let Some((i, at, a)) = previous.take()
            && (!counts || i == 0)
            && integer(a)
            && fraction(c)
        {
            pairs += 1;
            first.get_or_insert((at, a, c));
            continue; // pairs do not overlap
        }
        previous = Some((k, here, c));
    }
    let (at, a, b) = first.filter(|_| pairs >= extra)?;
    Some((
        at,
        format!(
            "; a decimal comma? \"{a},{b}\" at column {at} reads as two fields: write numbers with a decimal point ({a}.{b})",
            a = snippet(a),
            b = snippet(b)
        ),
    ))
}

fn decode_csv(st: &mut State, line: u64, text: &str) -> Result<Decoded> {
    let policy = st.validator.options.policy;
    let expected_fields = 2 + st.channels.len() + usize::from(st.has_temperature);
    let n_fields = text.split(',').count();
    if n_fields != expected_fields {
        let counts = st.validator.kind == ValueKind::Counts;
        let (column, hint) = n_fields
            .checked_sub(expected_fields)
            .and_then(|extra| decimal_comma_hint(text, extra, counts))
            .unwrap_or((1, String::new()));
        return handle(
            policy,
            &mut st.skipped,
            &st.source_name,
            line,
            column,
            "line",
            Problem::Malformed {
                expected: format!("{expected_fields} comma-separated fields, got {n_fields}{hint}"),
            },
        );
    }
    let mut col = 1usize;
    let mut time_s = 0.0;
    let mut sender = 0usize;
    st.record.temperature_c = None;
    for (k, cell) in text.split(',').enumerate() {
        let here = col;
        col += cell.len() + 1;
        let result = if k == 0 {
            st.validator.parse_time(cell).map(|t| time_s = t)
        } else if k == 1 {
            st.sender_index(cell.trim()).map(|s| sender = s)
        } else if k - 2 < st.channels.len() {
            st.validator
                .parse_value(cell)
                .map(|v| st.record.values[k - 2] = v)
        } else {
            st.validator
                .parse_temperature(cell)
                .map(|v| st.record.temperature_c = v)
        };
        if let Err(p) = result {
            let field = match k {
                0 => "time_s".to_string(),
                1 => "sender".to_string(),
                k if k - 2 < st.channels.len() => st.channels[k - 2].clone(),
                _ => "temperature_c".to_string(),
            };
            return handle(
                policy,
                &mut st.skipped,
                &st.source_name,
                line,
                here,
                &field,
                p,
            );
        }
    }
    if let Err(p) = st.validator.check_order(sender, time_s) {
        return handle(
            policy,
            &mut st.skipped,
            &st.source_name,
            line,
            1,
            "time_s",
            p,
        );
    }
    st.record.line = line;
    st.record.time_s = time_s;
    st.record.sender = sender;
    Ok(Decoded::Record)
}

/// The shared loop of the CSV and JSON-lines readers.
pub(crate) fn next_record<'a, R: BufRead>(
    lines: &mut LineReader<R>,
    st: &'a mut State,
    decode: fn(&mut State, u64, &str) -> Result<Decoded>,
    comments: bool,
) -> Result<Option<&'a Measurement>> {
    loop {
        let (n, line) = match lines.next_line() {
            Ok(Some(l)) => l,
            Ok(None) => return Ok(None),
            Err(error) => {
                return Err(IngestError::Io {
                    source_name: st.source_name.clone(),
                    line: lines.line(),
                    error,
                });
            }
        };
        let problem = match line {
            Line::Text(t) => {
                let trimmed = t.trim();
                if trimmed.is_empty() || (comments && trimmed.starts_with('#')) {
                    continue;
                }
                match decode(st, n, t) {
                    Ok(Decoded::Record) => return Ok(Some(&st.record)),
                    Ok(Decoded::Skip) => continue,
                    Err(e) if lines.unterminated() => return Err(cut_off(e)),
                    Err(e) => return Err(e),
                }
            }
            Line::TooLong => Problem::LineTooLong {
                max_bytes: st.validator.options.max_line_bytes,
            },
            Line::NotUtf8 => {
                if comments && is_comment(lines.bytes()) {
                    continue;
                }
                Problem::NotUtf8
            }
        };
        let policy = st.validator.options.policy;
        handle(
            policy,
            &mut st.skipped,
            &st.source_name,
            n,
            1,
            "line",
            problem,
        )?;
    }
}

/// A malformed last line without a line end: says that the input looks cut off (a copy or a
/// recording that stopped mid-line). Other errors are returned as they are.
pub(crate) fn cut_off(mut e: IngestError) -> IngestError {
    if let IngestError::Invalid {
        problem: Problem::Malformed { expected } | Problem::MalformedJson { expected, .. },
        ..
    } = &mut e
    {
        expected.push_str("; it is the last line and has no line end: the input looks cut off");
    }
    e
}

/// Appends `hint` (`"; ..."`) to what a malformed line or a cell that is not a number was
/// expected to be. Other errors are returned as they are.
pub(crate) fn with_hint(mut e: IngestError, hint: &str) -> IngestError {
    if let IngestError::Invalid {
        problem:
            Problem::Malformed { expected }
            | Problem::MalformedJson { expected, .. }
            | Problem::NotANumber { expected, .. },
        ..
    } = &mut e
    {
        expected.push_str(hint);
    }
    e
}

impl<R: BufRead> MeasurementSource for CsvReader<R> {
    fn next_measurement(&mut self) -> Result<Option<&Measurement>> {
        next_record(&mut self.lines.0, &mut self.st, decode_csv, true)
    }
    fn channels(&self) -> &[String] {
        &self.st.channels
    }
    fn senders(&self) -> &[String] {
        &self.st.senders
    }
    fn kind(&self) -> ValueKind {
        self.st.validator.kind
    }
    fn distance_conversion(&self) -> Option<DistanceConversion> {
        self.st.validator.distance
    }
    fn skipped(&self) -> &SkipCounts {
        &self.st.skipped
    }
    fn source_name(&self) -> &str {
        &self.st.source_name
    }
    fn channel_place(&self, channel: usize) -> Option<ChannelPlace> {
        self.st.channel_places.get(channel).cloned()
    }
}

/// Writes the format line and header row of a CSV file with channels `channels`.
pub fn write_csv_header(
    out: &mut impl std::io::Write,
    kind: ValueKind,
    channels: &[&str],
    temperature: bool,
) -> std::io::Result<()> {
    writeln!(out, "# {FORMAT_NAME} v{FORMAT_VERSION} {}", kind.name())?;
    write!(out, "time_s,sender")?;
    for c in channels {
        write!(out, ",{c}")?;
    }
    if temperature {
        write!(out, ",temperature_c")?;
    }
    writeln!(out)
}

/// Writes the format line and header row of a CSV file of distance readings (kind
/// `distance_m`, m) taken with the sound speed `assumed_speed_m_s` (m/s).
pub fn write_distance_csv_header(
    out: &mut impl std::io::Write,
    assumed_speed_m_s: f64,
    channels: &[&str],
    temperature: bool,
) -> std::io::Result<()> {
    writeln!(
        out,
        "# {FORMAT_NAME} v{FORMAT_VERSION} {DISTANCE_KIND} assumed_speed_m_s={assumed_speed_m_s:?}"
    )?;
    write!(out, "time_s,sender")?;
    for c in channels {
        write!(out, ",{c}")?;
    }
    if temperature {
        write!(out, ",temperature_c")?;
    }
    writeln!(out)
}

/// Writes one CSV record (values as read: TOFs in s or counts; `None` empty). Floats are
/// written in Rust's shortest round-trip form, so reading back gives the same bits.
pub fn write_csv_record(
    out: &mut impl std::io::Write,
    time_s: f64,
    sender: &str,
    values: &[Option<f64>],
    temperature_c: Option<f64>,
) -> std::io::Result<()> {
    write!(out, "{time_s:?},{sender}")?;
    for v in values {
        match v {
            Some(v) => write!(out, ",{v:?}")?,
            None => write!(out, ",")?,
        }
    }
    if let Some(t) = temperature_c {
        write!(out, ",{t:?}")?;
    }
    writeln!(out)
}
