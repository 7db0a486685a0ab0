//! The joints file of `ultrapose track --joints` (`docs/formats-measurements.md`):
//!
//! ```text
//! time_s,q1_rad,q2_rad,q3_rad
//! 0.00,0.1,-0.4,0.2
//! ```
//!
//! One row per sample of the moving sender, in order: its time and the nominal joint angles
//! of the PUMA 600. Cells are trimmed; there is no quoting; lines starting with `#` and blank
//! lines are ignored; a UTF-8 byte-order mark before the header is ignored.

use std::io::BufRead;

use super::table::TableLines;
use crate::error::{IngestError, Result, snippet};

/// The header of the joints file, which is also its column names.
pub const JOINTS_COLUMNS: [&str; 4] = ["time_s", "q1_rad", "q2_rad", "q3_rad"];

/// The longest line accepted by default, bytes (longer lines are refused without being
/// stored).
pub const DEFAULT_MAX_JOINTS_LINE_BYTES: usize = 4096;

/// One row of the joints file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointsRow {
    /// Line of the row, 1-based.
    pub line: u64,
    /// The sample time, s (finite).
    pub time_s: f64,
    /// Nominal joint angles `q1, q2, q3`, rad (finite).
    pub q_rad: [f64; 3],
}

/// Streams the joints file row by row with bounded memory.
pub struct JointsReader<R> {
    table: TableLines<R>,
    /// The current line's text (its capacity reused: no allocation per row).
    text: String,
    /// Character column of the last row's time cell.
    time_column: usize,
}

impl<R> std::fmt::Debug for JointsReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JointsReader")
            .field("source_name", &self.table.source_name)
            .finish_non_exhaustive()
    }
}

/// What the rows hold, for the errors of a line that is too long or not UTF-8.
const ROWS: &str = "rows of 4 numbers";

/// The cells of a line: (character column of the cell's first non-blank character, trimmed
/// text).
fn cells(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::with_capacity(4);
    let mut chars_before = 0;
    for cell in text.split(',') {
        let lead = cell.len() - cell.trim_start().len();
        out.push((chars_before + cell[..lead].chars().count() + 1, cell.trim()));
        chars_before += cell.chars().count() + 1;
    }
    out
}

impl<R: BufRead> JointsReader<R> {
    /// Reads the header of `input` (named `source_name` in errors), with lines of at most
    /// [`DEFAULT_MAX_JOINTS_LINE_BYTES`].
    ///
    /// # Errors
    /// A missing or wrong header ([`IngestError::Cell`]), I/O errors.
    pub fn new(input: R, source_name: impl Into<String>) -> Result<Self> {
        Self::with_max_line_bytes(input, source_name, DEFAULT_MAX_JOINTS_LINE_BYTES)
    }

    /// [`JointsReader::new`] with another line limit (at least 64 bytes).
    ///
    /// # Errors
    /// As [`JointsReader::new`]; [`IngestError::Parameter`] for a limit below 64.
    pub fn with_max_line_bytes(
        input: R,
        source_name: impl Into<String>,
        max_line_bytes: usize,
    ) -> Result<Self> {
        if max_line_bytes < 64 {
            return Err(IngestError::Parameter {
                name: "max_line_bytes",
                value: max_line_bytes as f64,
                accepted: "at least 64",
            });
        }
        let mut r = Self {
            table: TableLines::new(input, source_name, max_line_bytes, JOINTS_COLUMNS[0])?,
            text: String::new(),
            time_column: 1,
        };
        let expected = JOINTS_COLUMNS.join(",");
        let Some(line) = r.table.next_text_into(ROWS, &mut r.text)? else {
            let line = r.table.line() + 1;
            return Err(r.cell_error(
                line,
                0,
                1,
                format!("no header; expected the header {expected}"),
            ));
        };
        let text = &r.text;
        let found = cells(text);
        for k in 0..=JOINTS_COLUMNS.len() {
            let (want, got) = (JOINTS_COLUMNS.get(k), found.get(k));
            if want.map(|w| w.to_string()) == got.map(|g| g.1.to_string()) {
                continue;
            }
            let column = got.map_or(text.chars().count() + 1, |g| g.0);
            let got = got.map_or("nothing".to_string(), |g| format!("{:?}", snippet(g.1)));
            return Err(r.cell_error(
                line,
                k,
                column,
                format!("found {got}; the header must be exactly {expected}"),
            ));
        }
        Ok(r)
    }

    /// An error in column `k` (`JOINTS_COLUMNS[k]`, or beyond it) at `column`.
    fn cell_error(&self, line: u64, k: usize, column: usize, message: String) -> IngestError {
        let column_name = JOINTS_COLUMNS.get(k).map_or_else(
            || format!("after {}", JOINTS_COLUMNS[JOINTS_COLUMNS.len() - 1]),
            |c| (*c).to_string(),
        );
        self.table.err(line, column_name, column, message)
    }

    /// The next row, or `None` at the end of the file.
    ///
    /// # Errors
    /// A row without exactly four finite numbers ([`IngestError::Cell`] naming the line and
    /// the column), I/O errors.
    pub fn next_row(&mut self) -> Result<Option<JointsRow>> {
        let Some(line) = self.table.next_text_into(ROWS, &mut self.text)? else {
            return Ok(None);
        };
        let text = &self.text;
        let found = cells(text);
        let n = JOINTS_COLUMNS.len();
        if found.len() < n {
            return Err(self.cell_error(
                line,
                found.len(),
                text.chars().count() + 1,
                format!(
                    "missing: the row has {} cells; accepted: the {n} cells {}",
                    found.len(),
                    JOINTS_COLUMNS.join(",")
                ),
            ));
        }
        if let Some(&(column, extra)) = found.get(n) {
            return Err(self.cell_error(
                line,
                n,
                column,
                format!(
                    "unexpected cell {:?}; accepted: exactly the {n} cells {}",
                    snippet(extra),
                    JOINTS_COLUMNS.join(",")
                ),
            ));
        }
        let mut v = [0.0; 4];
        for (k, &(column, cell)) in found.iter().enumerate() {
            let accepted = if k == 0 {
                "a finite time, s"
            } else {
                "a finite angle, rad"
            };
            let problem = match cell.parse::<f64>() {
                Ok(x) if x.is_finite() => {
                    v[k] = x;
                    continue;
                }
                Ok(_) => format!("{:?} is not finite", snippet(cell)),
                Err(_) if cell.is_empty() => "empty cell".to_string(),
                Err(_) => format!("{:?} is not a number", snippet(cell)),
            };
            return Err(self.cell_error(
                line,
                k,
                column,
                format!("{problem}; accepted: {accepted}"),
            ));
        }
        self.time_column = found[0].0;
        Ok(Some(JointsRow {
            line,
            time_s: v[0],
            q_rad: [v[1], v[2], v[3]],
        }))
    }

    /// The row of the measurement at `time_s`: the next row, whose time must be within half
    /// the sample period `sample_period_s` of it.
    ///
    /// # Errors
    /// As [`JointsReader::next_row`]; the file ending, or a row's time not matching
    /// ([`IngestError::Cell`] in column `time_s`); [`IngestError::Parameter`] for a
    /// non-finite `time_s` or a sample period that is not finite and positive.
    pub fn row_for(&mut self, time_s: f64, sample_period_s: f64) -> Result<JointsRow> {
        if !time_s.is_finite() {
            return Err(IngestError::Parameter {
                name: "time_s",
                value: time_s,
                accepted: "finite, s",
            });
        }
        if !(sample_period_s.is_finite() && sample_period_s > 0.0) {
            return Err(IngestError::Parameter {
                name: "sample_period_s",
                value: sample_period_s,
                accepted: "(0, inf) s",
            });
        }
        let Some(row) = self.next_row()? else {
            let line = self.table.line() + 1;
            return Err(self.cell_error(
                line,
                0,
                1,
                format!(
                    "the file ends before the measurements: no row for the sample at {time_s} s"
                ),
            ));
        };
        let half = 0.5 * sample_period_s;
        if (row.time_s - time_s).abs() > half {
            return Err(self.cell_error(
                row.line,
                0,
                self.time_column,
                format!(
                    "{} s does not match the measurement at {time_s} s; accepted: within Ts/2 = {half} s of it",
                    row.time_s
                ),
            ));
        }
        Ok(row)
    }
}
