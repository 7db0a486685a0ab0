//! `TOF.csv`, the TOF samples of `ultrapose locate` (`docs/formats-acoustics.md`):
//!
//! ```text
//! time_s,M1,M2,M3,M4
//! 0,1.1661e-3,2.9718e-3,2.9720e-3,3.2020e-3
//! 0.02,1.1662e-3,2.9600e-3,2.9722e-3,
//! ```
//!
//! A header, then one row per sample: the first column is the sample time in seconds (any
//! name, e.g. `time_s`, but not one that declares another unit such as `time_ms`; any finite
//! number), every other column a microphone of `MICS.toml` by name, in any order, at most
//! once. Cells are TOFs in seconds in `[0, 1)`, an empty cell a missing reading. Cells are
//! trimmed and may be quoted; lines starting with `#` and blank lines are ignored; a UTF-8
//! byte-order mark before the header is ignored.

use std::io::BufRead;

use super::table::{
    Cells, DEFAULT_MAX_TABLE_LINE_BYTES, TableLines, number, seconds_hint, short_list,
};
use crate::error::{Result, snippet};

/// The accepted TOFs of `TOF.csv` and `CAL.csv` are `[0, MAX_TOF_CSV_S)` s (343 m of sound
/// path).
pub const MAX_TOF_CSV_S: f64 = 1.0;

/// One row of `TOF.csv`, borrowed from the [`TofReader`] that read it (valid until its next
/// [`TofReader::next_row`]; copy `tofs_s` with `to_vec()` to keep it longer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TofRow<'r> {
    /// Line of the row, 1-based.
    pub line: u64,
    /// The sample time, s (finite).
    pub time_s: f64,
    /// One TOF per microphone, in the order of the microphone names given to the reader
    /// ([`TofReader::new`]; not the column order), s in `[0, 1)`; `None`: missing (an empty
    /// cell, or no column for the microphone).
    pub tofs_s: &'r [Option<f64>],
}

/// Streams `TOF.csv` row by row with bounded memory; after the header, reading a row does
/// not allocate (it reuses the reader's line and TOF buffers; errors excepted).
pub struct TofReader<R> {
    table: TableLines<R>,
    /// The header's names, in column order (the time column first).
    names: Vec<String>,
    /// Microphone index of each column after the first.
    microphone_of_column: Vec<usize>,
    /// The text of the row last read.
    text: String,
    /// The TOFs of the row last read, one per microphone.
    tofs_s: Vec<Option<f64>>,
}

impl<R> std::fmt::Debug for TofReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TofReader")
            .field("source_name", &self.table.source_name)
            .field("columns", &self.names)
            .finish_non_exhaustive()
    }
}

/// Checks a TOF cell of `TOF.csv` or `CAL.csv`: empty is missing, else seconds in `[0, 1)`.
/// Error: the message, with the accepted range.
pub(crate) fn tof_cell(text: &str) -> std::result::Result<Option<f64>, String> {
    let accepted = "a TOF in seconds in [0, 1), or an empty cell for a missing reading";
    if text.is_empty() {
        return Ok(None);
    }
    let v = number(text).map_err(|p| format!("{p}; accepted: {accepted}"))?;
    if !(0.0..MAX_TOF_CSV_S).contains(&v) {
        return Err(format!(
            "TOF {v} s is outside the accepted range [0, 1) s{}",
            seconds_hint(v)
        ));
    }
    Ok(Some(v))
}

impl<R: BufRead> TofReader<R> {
    /// Reads the header of `input` (named `source_name` in errors) whose microphone columns
    /// must be among `microphones` (their names in order, e.g. those of `MICS.toml`), with
    /// lines of at most [`DEFAULT_MAX_TABLE_LINE_BYTES`]. To name the file the microphones
    /// come from in the error of an unknown one, use [`TofReader::with_microphone_file`].
    ///
    /// # Errors
    /// A missing or invalid header ([`crate::IngestError::Cell`] naming the header column:
    /// an unknown, repeated or empty microphone name, no microphone column, a time column
    /// named after a microphone or in another unit than seconds), I/O errors.
    pub fn new(input: R, source_name: impl Into<String>, microphones: &[String]) -> Result<Self> {
        Self::open(
            input,
            source_name.into(),
            microphones,
            None,
            DEFAULT_MAX_TABLE_LINE_BYTES,
        )
    }

    /// [`TofReader::new`] for the microphones of the file named `microphones_source` (the
    /// path of `MICS.toml` as the user gave it): the error of a header column that names no
    /// microphone names that file (`header column 3 "M9" is not a microphone of
    /// rig/mics.toml`).
    ///
    /// # Errors
    /// As [`TofReader::new`].
    pub fn with_microphone_file(
        input: R,
        source_name: impl Into<String>,
        microphones: &[String],
        microphones_source: &str,
    ) -> Result<Self> {
        Self::open(
            input,
            source_name.into(),
            microphones,
            Some(microphones_source),
            DEFAULT_MAX_TABLE_LINE_BYTES,
        )
    }

    /// [`TofReader::new`] with another line limit, bytes (64 to 2^24).
    ///
    /// # Errors
    /// As [`TofReader::new`]; [`crate::IngestError::Parameter`] for a limit outside the range.
    pub fn with_max_line_bytes(
        input: R,
        source_name: impl Into<String>,
        microphones: &[String],
        max_line_bytes: usize,
    ) -> Result<Self> {
        Self::open(input, source_name.into(), microphones, None, max_line_bytes)
    }

    fn open(
        input: R,
        source_name: String,
        microphones: &[String],
        microphones_source: Option<&str>,
        max_line_bytes: usize,
    ) -> Result<Self> {
        let mut table = TableLines::new(input, source_name, max_line_bytes, "time_s")?;
        let known = short_list(microphones);
        let shape = format!("a time column, then one column per microphone ({known})");
        let (line, text, cells) = table.time_header(&shape, microphones, "a microphone")?;
        if cells.len() < 2 {
            return Err(table.err(
                line,
                format!("after {}", snippet(&cells[0].text)),
                text.chars().count() + 1,
                format!("missing: the header has 1 column; accepted: {shape}"),
            ));
        }
        let mut microphone_of_column = Vec::with_capacity(cells.len() - 1);
        for (j, cell) in cells.iter().enumerate().skip(1) {
            let name = cell.text.as_ref();
            let Some(i) = microphones.iter().position(|n| n == name) else {
                let what = if name.is_empty() {
                    format!("header column {} is empty", j + 1)
                } else {
                    let of = microphones_source.map_or(String::new(), |f| format!(" of {f}"));
                    format!(
                        "header column {} {:?} is not a microphone{of}",
                        j + 1,
                        snippet(name)
                    )
                };
                return Err(table.err(
                    line,
                    if name.is_empty() {
                        format!("column {}", j + 1)
                    } else {
                        name.to_string()
                    },
                    cell.column,
                    format!("{what}; accepted: the microphone names {known}"),
                ));
            };
            if let Some(k) = microphone_of_column.iter().position(|&m| m == i) {
                return Err(table.err(
                    line,
                    name,
                    cell.column,
                    format!(
                        "header column {} {:?} repeats column {}; accepted: each microphone at most once",
                        j + 1,
                        snippet(name),
                        k + 2
                    ),
                ));
            }
            microphone_of_column.push(i);
        }
        let names = cells.iter().map(|c| c.text.to_string()).collect();
        Ok(Self {
            table,
            names,
            microphone_of_column,
            text,
            tofs_s: vec![None; microphones.len()],
        })
    }

    /// The header's column names, the time column first.
    pub fn columns(&self) -> &[String] {
        &self.names
    }

    /// The next row, or `None` at the end of the file. The row borrows the reader's buffers,
    /// which the next call overwrites: reading a row does not allocate.
    ///
    /// # Errors
    /// A row with another cell count than the header, a time that is not a finite number, a
    /// TOF that is not a number in `[0, 1)` s ([`crate::IngestError::Cell`] naming the line,
    /// the column and the character; values of 1 or more get a hint that they look like
    /// milliseconds or microseconds), I/O errors. A broken quoted cell is reported first,
    /// then a wrong cell count, then the first bad value in column order.
    pub fn next_row(&mut self) -> Result<Option<TofRow<'_>>> {
        let rows = "rows of a time and TOFs";
        let Some(line) = self.table.next_text_into(rows, &mut self.text)? else {
            return Ok(None);
        };
        let (text, names) = (self.text.as_str(), self.names.as_slice());
        self.tofs_s.fill(None);
        let mut time_s = 0.0;
        let mut count = 0;
        // The first cell beyond the header's, and the first bad value (its column and message).
        let (mut extra, mut problem) = (None, None);
        for cell in Cells::new(text) {
            let cell = cell.map_err(|(column, message)| {
                self.table.split_error(line, text, column, message, names)
            })?;
            let j = count;
            count += 1;
            if j >= names.len() {
                extra.get_or_insert(cell);
                continue;
            }
            if problem.is_some() {
                continue;
            }
            let value = if j == 0 {
                number(&cell.text)
                    .map(|t| time_s = t)
                    .map_err(|p| format!("{p}; accepted: a finite time, s"))
            } else {
                tof_cell(&cell.text).map(|v| self.tofs_s[self.microphone_of_column[j - 1]] = v)
            };
            if let Err(message) = value {
                problem = Some((j, cell.column, message));
            }
        }
        if count != names.len() {
            let extra = extra.as_ref();
            return Err(self.table.count_error(line, text, count, extra, names));
        }
        if let Some((j, column, message)) = problem {
            return Err(self.table.err(line, &names[j], column, message));
        }
        Ok(Some(TofRow {
            line,
            time_s,
            tofs_s: &self.tofs_s,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::test_support::{assert_places, cell_place};

    fn mics() -> Vec<String> {
        ["M1", "M2", "M3", "M4"].map(String::from).to_vec()
    }

    /// A row kept: (line, time, TOFs).
    type Kept = (u64, f64, Vec<Option<f64>>);

    /// The rows of `text`.
    fn read(text: &str) -> Result<Vec<Kept>> {
        let mut r = TofReader::new(text.as_bytes(), "tof.csv", &mics())?;
        let mut rows = Vec::new();
        while let Some(row) = r.next_row()? {
            rows.push((row.line, row.time_s, row.tofs_s.to_vec()));
        }
        Ok(rows)
    }

    /// (line, column name, character, message) of the error of `text`.
    fn place(text: &str) -> (u64, String, usize, String) {
        cell_place(read(text).unwrap_err(), "tof.csv")
    }

    #[test]
    fn a_valid_file_round_trips() {
        // Written with Rust's shortest round-trip floats: read back bit for bit.
        let tofs = [[Some(1.1661e-3), Some(2.9718e-3), None, Some(1.0 / 3e3)]; 3];
        let mut text = String::from("\u{feff}# comment\ntime_s, M4 ,M2,\"M1\"\r\n\n");
        for (k, row) in tofs.iter().enumerate() {
            let cell = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:?}"));
            text += &format!(
                "{:?},{},{},{}\n",
                0.02 * k as f64,
                cell(row[3]),
                cell(row[1]),
                cell(row[0])
            );
        }
        let rows = read(&text).unwrap();
        assert_eq!(rows.len(), 3);
        for (k, (line, time_s, tofs_s)) in rows.iter().enumerate() {
            assert_eq!(*line, 4 + k as u64);
            assert_eq!(*time_s, 0.02 * k as f64);
            // M3 has no column: missing in every row.
            assert_eq!(tofs_s, &tofs[k]);
        }
        let r = TofReader::new(&b"t,M2\n"[..], "x", &mics()).unwrap();
        assert_eq!(r.columns(), ["t", "M2"]);
        // A header and no rows: no samples.
        assert_eq!(read("time_s,M1\n").unwrap(), []);
    }

    #[test]
    fn header_errors_name_the_column() {
        let cases = [
            (
                "",
                1,
                "time_s",
                1,
                "no header (the file is empty); accepted: a header of a time column, then one column per microphone (M1, M2, M3, M4)",
            ),
            (
                "# only\n\n",
                3,
                "time_s",
                1,
                "no header (the file is empty)",
            ),
            (
                "time_s\n",
                1,
                "after time_s",
                7,
                "missing: the header has 1 column",
            ),
            (
                "time_s,M1,M9\n",
                1,
                "M9",
                11,
                "header column 3 \"M9\" is not a microphone; accepted: the microphone names M1, M2, M3, M4",
            ),
            (
                "time_s,M1,M2,M1\n",
                1,
                "M1",
                14,
                "header column 4 \"M1\" repeats column 2; accepted: each microphone at most once",
            ),
            (
                "time_s,M1,,M2\n",
                1,
                "column 3",
                11,
                "header column 3 is empty",
            ),
            (
                "M1,M2,M3\n",
                1,
                "M1",
                1,
                "header column 1 \"M1\" is a microphone; accepted: the time column first",
            ),
            (
                "time_ms,M1\n",
                1,
                "time_ms",
                1,
                "header column 1 \"time_ms\" declares the unit ms; accepted: times in seconds",
            ),
            (",M1\n", 1, "time_s", 1, "header column 1 is empty"),
            ("time_s,\"M1\n", 1, "cell 2", 8, "unterminated quoted cell"),
        ];
        assert_places(&cases, place);
    }

    #[test]
    fn row_errors_name_line_column_and_range() {
        let h = "time_s,M1,M2\n";
        let cases = [
            (
                "0,1e-3\n",
                2,
                "M2",
                7,
                "missing: the row has 2 cells; accepted: the 3 cells of the header (time_s, M1, M2)",
            ),
            (
                "0,1e-3,2e-3,3e-3\n",
                2,
                "after M2",
                13,
                "unexpected cell \"3e-3\": the row has 4 cells",
            ),
            (
                "x,1e-3,2e-3\n",
                2,
                "time_s",
                1,
                "\"x\" is not a number; accepted: a finite time, s",
            ),
            (
                "inf,1e-3,2e-3\n",
                2,
                "time_s",
                1,
                "\"inf\" is not finite; accepted: a finite time, s",
            ),
            (
                ",1e-3,2e-3\n",
                2,
                "time_s",
                1,
                "empty cell; accepted: a finite time, s",
            ),
            (
                "0,NaN,2e-3\n",
                2,
                "M1",
                3,
                "\"NaN\" is not finite; accepted: a TOF in seconds in [0, 1), or an empty cell for a missing reading",
            ),
            ("0,1e-3,abc\n", 2, "M2", 8, "\"abc\" is not a number"),
            (
                "0, -2 ,2e-3\n",
                2,
                "M1",
                4,
                "TOF -2 s is outside the accepted range [0, 1) s",
            ),
            (
                "0,1e-3,2.9718\n",
                2,
                "M2",
                8,
                "TOF 2.9718 s is outside the accepted range [0, 1) s (TOFs are in seconds: if this is 2.9718 ms, write 2.9718e-3)",
            ),
            (
                "0,2971.8,1e-3\n",
                2,
                "M1",
                3,
                "if this is 2971.8 us, write 2.9718e-3",
            ),
            (
                "0,1,1e-3\n",
                2,
                "M1",
                3,
                "TOF 1 s is outside the accepted range [0, 1) s (TOFs are in seconds: if this is 1 ms, write 1e-3)",
            ),
            (
                "0,\"1e-3\"x,1\n",
                2,
                "M1",
                9,
                "\"x,1\" after the closing quote",
            ),
        ];
        assert_places(&cases, |row| place(&format!("{h}{row}")));
        // A wrong cell count is reported before a bad value, a broken quoted cell before both.
        for (row, column) in [("x,1e-3\n", "M2"), ("x,NaN,1e-3,1\n", "after M2")] {
            let (_, n, _, m) = place(&format!("{h}{row}"));
            assert_eq!(n, column, "{row:?}: {m}");
            assert!(m.contains("cells; accepted: the 3 cells"), "{row:?}: {m}");
        }
        let (_, n, c, m) = place(&format!("{h}x,1,2,3,\"4\n"));
        assert_eq!((n.as_str(), c), ("cell 5", 9), "{m}");
        assert!(m.starts_with("unterminated quoted cell"), "{m}");
        let e = read("time_s,M1\n0,1e-3\n0.02,-1e-3\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "tof.csv:3:6: M1: TOF -0.001 s is outside the accepted range [0, 1) s"
        );
        assert_eq!((e.line(), e.column()), (3, 6));
    }

    #[test]
    fn an_unknown_microphone_names_the_microphone_file() {
        let text = "time_s,M1,M9\n";
        let e = TofReader::with_microphone_file(text.as_bytes(), "tof.csv", &mics(), "rig/m.toml")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "tof.csv:1:11: M9: header column 3 \"M9\" is not a microphone of rig/m.toml; accepted: the microphone names M1, M2, M3, M4"
        );
        // Without a file: the names alone.
        let (_, _, _, m) = place(text);
        assert!(
            m.starts_with("header column 3 \"M9\" is not a microphone; accepted"),
            "{m}"
        );
        // The other header errors are the same either way.
        let e = TofReader::with_microphone_file(&b"time_s,M1,M1\n"[..], "tof.csv", &mics(), "m")
            .unwrap_err();
        assert!(
            e.to_string()
                .ends_with("repeats column 2; accepted: each microphone at most once")
        );
    }

    #[test]
    fn rows_reuse_the_readers_buffers() {
        let text = "time_s,M3,M1\n0,1e-3,2e-3\n1,,\"3e-3\"\n";
        let mut r = TofReader::new(text.as_bytes(), "tof.csv", &mics()).unwrap();
        let first = r.next_row().unwrap().unwrap();
        assert_eq!(
            (first.line, first.time_s, first.tofs_s),
            (2, 0.0, &[Some(2e-3), None, Some(1e-3), None][..])
        );
        let at = first.tofs_s.as_ptr();
        let second = r.next_row().unwrap().unwrap();
        // The same buffer, every TOF of the previous row cleared.
        assert_eq!(second.tofs_s.as_ptr(), at);
        assert_eq!(second.tofs_s, [Some(3e-3), None, None, None]);
        assert_eq!(r.next_row().unwrap(), None);
    }

    #[test]
    fn long_and_binary_lines_are_refused() {
        let mut data = b"time_s,M1\n0,1e-3\n".to_vec();
        data.extend(std::iter::repeat_n(b'1', 100));
        data.extend_from_slice(b"\n");
        let mut r = TofReader::with_max_line_bytes(&data[..], "t", &mics(), 64).unwrap();
        assert_eq!(r.next_row().unwrap().unwrap().line, 2);
        assert_eq!(
            r.next_row().unwrap_err().to_string(),
            "t:3:1: time_s: line longer than 64 bytes; accepted: rows of a time and TOFs"
        );
        let e = read("time_s,M1\n0,\u{1}\n").unwrap_err().to_string();
        assert!(e.contains(":2:3: M1: "), "{e}");
        let e = TofReader::new(&b"time_s,M1\n\xff\n"[..], "t", &mics())
            .unwrap()
            .next_row()
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("the line is not valid UTF-8; accepted: rows of a time and TOFs"),
            "{e}"
        );
        assert!(TofReader::with_max_line_bytes(&b""[..], "t", &mics(), 8).is_err());
    }
}
