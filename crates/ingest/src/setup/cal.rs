//! `CAL.csv`, the calibration data of `ultrapose calibrate-mics` (`docs/formats-acoustics.md`):
//!
//! ```text
//! x_m,y_m,z_m,M1,M2,M3,M4
//! 0.3,-0.05,-0.1,3.5993e-3,3.9060e-3,3.5081e-3,2.9580e-3
//! ```
//!
//! The header is `x_m,y_m,z_m` (exactly these three first), then one column per microphone
//! name (non-empty, unique). Each row: a known sender position (m, finite, within 1 km of
//! the origin) and the TOF to each microphone (s in `[0, 1)`; an empty cell is a missing
//! reading). Cells are trimmed and may be quoted; lines starting with `#` and blank lines are
//! ignored; a UTF-8 byte-order mark before the header is ignored.

use std::io::BufRead;

use super::table::{DEFAULT_MAX_TABLE_LINE_BYTES, TableLines, number, short_list};
use super::tof::tof_cell;
use crate::error::{Result, snippet};

/// The position columns that start the header of `CAL.csv`.
pub const CAL_POSITION_COLUMNS: [&str; 3] = ["x_m", "y_m", "z_m"];

/// The accepted sender coordinates of `CAL.csv` are `[-MAX_CAL_COORDINATE_M,
/// MAX_CAL_COORDINATE_M]` m: the bound of every position, [`super::MAX_POSITION_M`] (a
/// larger one is reported as looking like millimetres).
pub const MAX_CAL_COORDINATE_M: f64 = super::position::MAX_POSITION_M;

/// One row of `CAL.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct CalRow {
    /// Line of the row, 1-based.
    pub line: u64,
    /// The known sender position, m.
    pub sender_m: [f64; 3],
    /// The TOF to each microphone, in header order, s in `[0, 1)`; `None`: missing.
    pub tofs_s: Vec<Option<f64>>,
}

/// A whole `CAL.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct CalData {
    /// The microphone names, in header order.
    pub microphones: Vec<String>,
    /// The rows, in file order.
    pub rows: Vec<CalRow>,
}

/// Streams `CAL.csv` row by row.
pub struct CalReader<R> {
    table: TableLines<R>,
    /// The header's names (`x_m, y_m, z_m`, then the microphones).
    names: Vec<String>,
}

impl<R> std::fmt::Debug for CalReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CalReader")
            .field("source_name", &self.table.source_name)
            .field("columns", &self.names)
            .finish_non_exhaustive()
    }
}

/// What a position header cell declares instead of metres (`x_mm`: `mm`), if it is the
/// expected axis in another length unit.
fn other_length_unit(found: &str, want: &str) -> Option<&'static str> {
    let axis = &want[..1];
    let lower = found.to_lowercase();
    let rest = lower.strip_prefix(axis)?;
    let unit = rest.trim_start_matches(['_', ' ', '(', '[']);
    match unit.trim_end_matches([')', ']']) {
        "mm" => Some("mm"),
        "cm" => Some("cm"),
        "um" | "µm" | "μm" => Some("um"),
        "in" | "inch" => Some("in"),
        _ => None,
    }
}

impl<R: BufRead> CalReader<R> {
    /// Reads the header of `input` (named `source_name` in errors), with lines of at most
    /// [`DEFAULT_MAX_TABLE_LINE_BYTES`].
    ///
    /// # Errors
    /// A missing or invalid header ([`crate::IngestError::Cell`] naming the header column:
    /// not `x_m,y_m,z_m` first, positions declared in another unit, no microphone column, an
    /// empty or repeated microphone name), I/O errors.
    pub fn new(input: R, source_name: impl Into<String>) -> Result<Self> {
        Self::with_max_line_bytes(input, source_name, DEFAULT_MAX_TABLE_LINE_BYTES)
    }

    /// [`CalReader::new`] with another line limit, bytes (64 to 2^24).
    ///
    /// # Errors
    /// As [`CalReader::new`]; [`crate::IngestError::Parameter`] for a limit outside the range.
    pub fn with_max_line_bytes(
        input: R,
        source_name: impl Into<String>,
        max_line_bytes: usize,
    ) -> Result<Self> {
        let mut table = TableLines::new(input, source_name, max_line_bytes, "x_m")?;
        let shape = "the header is x_m,y_m,z_m,<microphone names>";
        let Some((line, text)) = table.next_text("a header, then rows of a position and TOFs")?
        else {
            let line = table.line() + 1;
            return Err(table.err(
                line,
                "x_m",
                1,
                format!("no header (the file is empty); accepted: {shape}"),
            ));
        };
        let cells = table.cells(line, &text, &CAL_POSITION_COLUMNS)?;
        for (k, want) in CAL_POSITION_COLUMNS.iter().enumerate() {
            let Some(cell) = cells.get(k) else {
                return Err(table.err(
                    line,
                    *want,
                    text.chars().count() + 1,
                    format!("missing: header column {} {want}; {shape}", k + 1),
                ));
            };
            let found = cell.text.as_ref();
            if found == *want {
                continue;
            }
            let message = match other_length_unit(found, want) {
                Some(unit) => format!(
                    "header column {} {:?} declares positions in {unit}; accepted: {want}, positions in metres ({shape})",
                    k + 1,
                    snippet(found)
                ),
                None => format!(
                    "header column {}: expected {want:?}, found {:?} ({shape})",
                    k + 1,
                    snippet(found)
                ),
            };
            return Err(table.err(line, *want, cell.column, message));
        }
        if cells.len() == CAL_POSITION_COLUMNS.len() {
            return Err(table.err(
                line,
                "after z_m",
                text.chars().count() + 1,
                format!("missing: no microphone columns after x_m,y_m,z_m; {shape}"),
            ));
        }
        for (j, cell) in cells.iter().enumerate().skip(3) {
            let name = cell.text.as_ref();
            if name.is_empty() {
                return Err(table.err(
                    line,
                    format!("column {}", j + 1),
                    cell.column,
                    format!(
                        "header column {} is empty; accepted: a microphone name, unique",
                        j + 1
                    ),
                ));
            }
            if let Some(k) = cells[..j].iter().position(|c| c.text == name) {
                return Err(table.err(
                    line,
                    name,
                    cell.column,
                    format!(
                        "header column {} {:?} repeats column {}; accepted: unique microphone names other than x_m, y_m, z_m",
                        j + 1,
                        snippet(name),
                        k + 1
                    ),
                ));
            }
        }
        let names = cells.iter().map(|c| c.text.to_string()).collect();
        Ok(Self { table, names })
    }

    /// The microphone names, in header order.
    pub fn microphones(&self) -> &[String] {
        &self.names[3..]
    }

    /// The next row, or `None` at the end of the file.
    ///
    /// # Errors
    /// A row with another cell count than the header, a coordinate that is not a finite
    /// number in `[-50, 50]` m, a TOF that is not a number in `[0, 1)` s
    /// ([`crate::IngestError::Cell`] naming the line, the column and the character), I/O
    /// errors.
    pub fn next_row(&mut self) -> Result<Option<CalRow>> {
        let rows = "rows of a sender position and TOFs";
        let Some((line, text)) = self.table.next_text(rows)? else {
            return Ok(None);
        };
        let names = &self.names;
        let cells = self.table.row_cells(line, &text, names)?;
        let mut sender_m = [0.0; 3];
        for k in 0..3 {
            let cell = &cells[k];
            let accepted = "a coordinate of the sender in [-50, 50] m";
            let v = number(&cell.text).map_err(|p| {
                self.table.err(
                    line,
                    &names[k],
                    cell.column,
                    format!("{p}; accepted: {accepted}"),
                )
            })?;
            if let Some(message) = super::position::check_coordinate_m(v) {
                return Err(self.table.err(line, &names[k], cell.column, message));
            }
            sender_m[k] = v;
        }
        let mut tofs_s = Vec::with_capacity(names.len() - 3);
        for (cell, name) in cells[3..].iter().zip(&names[3..]) {
            tofs_s.push(
                tof_cell(&cell.text).map_err(|m| self.table.err(line, name, cell.column, m))?,
            );
        }
        Ok(Some(CalRow {
            line,
            sender_m,
            tofs_s,
        }))
    }
}

/// Reads a whole `CAL.csv` from `input` (named `source_name` in errors).
///
/// # Errors
/// As [`CalReader::new`] and [`CalReader::next_row`]; a file without rows
/// ([`crate::IngestError::Cell`] at the line after the header).
pub fn read_calibration(input: impl BufRead, source_name: impl Into<String>) -> Result<CalData> {
    let mut r = CalReader::new(input, source_name)?;
    let mut rows = Vec::new();
    while let Some(row) = r.next_row()? {
        rows.push(row);
    }
    if rows.is_empty() {
        let line = r.table.line() + 1;
        return Err(r.table.err(
            line,
            "x_m",
            1,
            format!(
                "no rows after the header; accepted: one row per known sender position (x_m,y_m,z_m,{})",
                short_list(r.microphones())
            ),
        ));
    }
    Ok(CalData {
        microphones: r.microphones().to_vec(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::test_support::{assert_places, cell_place};

    /// (line, column name, character, message) of the error of `text`.
    fn place(text: &str) -> (u64, String, usize, String) {
        cell_place(
            read_calibration(text.as_bytes(), "cal.csv").unwrap_err(),
            "cal.csv",
        )
    }

    #[test]
    fn a_valid_file_round_trips() {
        let rows = [
            ([0.3, -0.05, -0.1], [Some(3.5993e-3), None, Some(1.0 / 7e2)]),
            (
                [0.1 + 0.2, 0.35, 0.2],
                [Some(0.0), Some(2.5e-3), Some(0.999)],
            ),
        ];
        let mut text = String::from("# sender grid\nx_m,y_m,z_m,M1,\"M 2\",M3\n");
        for (p, t) in &rows {
            let cell = |v: &Option<f64>| v.map_or(String::new(), |v| format!("{v:?}"));
            text += &format!(
                "{:?}, {:?} ,{:?},{}\n\n",
                p[0],
                p[1],
                p[2],
                t.iter().map(cell).collect::<Vec<_>>().join(",")
            );
        }
        let data = read_calibration(text.as_bytes(), "cal.csv").unwrap();
        assert_eq!(data.microphones, ["M1", "M 2", "M3"]);
        assert_eq!(data.rows.len(), 2);
        for (row, (p, t)) in data.rows.iter().zip(&rows) {
            assert_eq!(row.sender_m, *p);
            assert_eq!(row.tofs_s, t.to_vec());
        }
        assert_eq!((data.rows[0].line, data.rows[1].line), (3, 5));
    }

    #[test]
    fn header_errors_name_the_column() {
        let cases = [
            (
                "",
                1,
                "x_m",
                1,
                "no header (the file is empty); accepted: the header is x_m,y_m,z_m,<microphone names>",
            ),
            ("x_m,y_m\n", 1, "z_m", 8, "missing: header column 3 z_m"),
            (
                "x_m,y_m,z_m\n",
                1,
                "after z_m",
                12,
                "missing: no microphone columns after x_m,y_m,z_m",
            ),
            (
                "x_m,y,z_m,M1\n",
                1,
                "y_m",
                5,
                "header column 2: expected \"y_m\", found \"y\"",
            ),
            (
                "x_mm,y_mm,z_mm,M1\n",
                1,
                "x_m",
                1,
                "header column 1 \"x_mm\" declares positions in mm; accepted: x_m, positions in metres",
            ),
            (
                "x_m,y_m,z (cm),M1\n",
                1,
                "z_m",
                9,
                "declares positions in cm",
            ),
            (
                "x_m,y_m,z_m,M1,M2,M1\n",
                1,
                "M1",
                19,
                "header column 6 \"M1\" repeats column 4",
            ),
            (
                "x_m,y_m,z_m,M1,x_m\n",
                1,
                "x_m",
                16,
                "header column 5 \"x_m\" repeats column 1",
            ),
            (
                "x_m,y_m,z_m,M1,,M2\n",
                1,
                "column 5",
                16,
                "header column 5 is empty",
            ),
            (
                "x_m,y_m,z_m,M1\n# no rows\n",
                3,
                "x_m",
                1,
                "no rows after the header; accepted: one row per known sender position (x_m,y_m,z_m,M1)",
            ),
        ];
        assert_places(&cases, place);
    }

    #[test]
    fn row_errors_name_line_column_and_range() {
        let h = "x_m,y_m,z_m,M1,M2\n";
        let cases = [
            (
                "0,0,0,1e-3\n",
                2,
                "M2",
                11,
                "missing: the row has 4 cells; accepted: the 5 cells of the header (x_m, y_m, z_m, M1, M2)",
            ),
            (
                "0,0,0,1e-3,1e-3,\n",
                2,
                "after M2",
                17,
                "unexpected cell \"\": the row has 6 cells",
            ),
            (
                "0,x,0,1e-3,1e-3\n",
                2,
                "y_m",
                3,
                "\"x\" is not a number; accepted: a coordinate of the sender in [-50, 50] m",
            ),
            (
                "0,0,,1e-3,1e-3\n",
                2,
                "z_m",
                5,
                "empty cell; accepted: a coordinate",
            ),
            ("0,0,nan,1e-3,1e-3\n", 2, "z_m", 5, "\"nan\" is not finite"),
            (
                "1500,0,0,1e-3,1e-3\n",
                2,
                "x_m",
                1,
                "1500 is outside the accepted range [-50, 50] m (positions are in metres: if this is 1500 mm, write 1.5)",
            ),
            (
                "0,0,0,1e-3,1.5\n",
                2,
                "M2",
                12,
                "TOF 1.5 s is outside the accepted range [0, 1) s (TOFs are in seconds: if this is 1.5 ms, write 1.5e-3)",
            ),
            (
                "0,0,0,-1e-3,1e-3\n",
                2,
                "M1",
                7,
                "TOF -0.001 s is outside the accepted range [0, 1) s",
            ),
            (
                "0,0,0,inf,1e-3\n",
                2,
                "M1",
                7,
                "\"inf\" is not finite; accepted: a TOF in seconds in [0, 1)",
            ),
        ];
        assert_places(&cases, |row| place(&format!("{h}{row}")));
        let e = read_calibration(&b"x_m,y_m,z_m,M1\n0,0,0,1e-3\n0,0,1,1.5\n"[..], "cal.csv")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "cal.csv:3:7: M1: TOF 1.5 s is outside the accepted range [0, 1) s (TOFs are in seconds: if this is 1.5 ms, write 1.5e-3)"
        );
    }
}
