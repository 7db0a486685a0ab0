//! The recording of `ultrapose noise fit`: TOFs of static rays sampled uniformly in time, for
//! the identification of the turbulence model (thesis Ch. 6; `docs/formats-acoustics.md`):
//!
//! ```text
//! time_s,S1M1,S1M2,S2M1
//! 0,8.7463e-4,2.0408e-3,1.8950e-3
//! 0.5,8.7466e-4,2.0410e-3,1.8947e-3
//! ```
//!
//! A header, then one row per sample: the first column is the time in seconds (any name, e.g.
//! `time_s`, but not one that declares another unit such as `time_ms`, nor a channel's name),
//! strictly increasing and, over the whole file, uniformly spaced (each step within 1 % of
//! the mean). The other columns are named; the channels of the geometry file must each have
//! one (other columns are carried along unread), and their cells are TOFs in seconds in
//! `(-1, 1)` (constant offsets are removed by the identification, so deviations from a mean
//! are accepted too); missing cells are not accepted. Header names are unique. Cells are
//! trimmed and may be quoted; lines starting with `#` and blank lines are ignored; a UTF-8
//! byte-order mark before the header is ignored.

use std::io::BufRead;

use super::table::{DEFAULT_MAX_TABLE_LINE_BYTES, TableLines, number, seconds_hint, short_list};
use crate::error::{Result, snippet};

/// The accepted TOFs of a noise recording are `(-MAX_NOISE_TOF_S, MAX_NOISE_TOF_S)` s.
pub const MAX_NOISE_TOF_S: f64 = 1.0;

/// The largest relative deviation of one time step from the mean sample period.
pub const MAX_SAMPLE_STEP_DEVIATION: f64 = 0.01;

/// One row of a noise recording.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseRecordRow {
    /// Line of the row, 1-based.
    pub line: u64,
    /// The sample time, s (finite, later than the previous row's).
    pub time_s: f64,
    /// The TOF of each channel, in the order of the channel names given to
    /// [`NoiseRecordReader::new`], s in `(-1, 1)`.
    pub tofs_s: Vec<f64>,
}

/// A whole noise recording, checked for uniform sampling.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseRecording {
    /// The channel names, as given to [`read_noise_recording`].
    pub channels: Vec<String>,
    /// Line of each sample, 1-based.
    pub lines: Vec<u64>,
    /// Time of each sample, s, strictly increasing.
    pub times_s: Vec<f64>,
    /// TOFs row by row (sample `k`, channel `j` at `k * channels.len() + j`), s.
    pub tofs_s: Vec<f64>,
}

impl NoiseRecording {
    /// The number of samples.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// The mean sample period `(t_last - t_first) / (n - 1)`, s; `None` for fewer than 2
    /// samples.
    pub fn sample_period_s(&self) -> Option<f64> {
        let n = self.times_s.len();
        (n >= 2).then(|| (self.times_s[n - 1] - self.times_s[0]) / (n - 1) as f64)
    }
}

/// Streams a noise recording row by row.
pub struct NoiseRecordReader<R> {
    table: TableLines<R>,
    /// The header's names, in column order (the time column first).
    names: Vec<String>,
    /// The names of the columns in errors (`column 3` for an unnamed one).
    labels: Vec<String>,
    /// Column index (0-based, >= 1) of each channel.
    column_of_channel: Vec<usize>,
    /// The previous row's time, s.
    previous: Option<f64>,
    /// Character column of the last row's time cell.
    time_column: usize,
}

impl<R> std::fmt::Debug for NoiseRecordReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NoiseRecordReader")
            .field("source_name", &self.table.source_name)
            .field("columns", &self.names)
            .finish_non_exhaustive()
    }
}

impl<R: BufRead> NoiseRecordReader<R> {
    /// Reads the header of `input` (named `source_name` in errors), which must name a column
    /// for each of `channels` (the geometry file's), with lines of at most
    /// [`DEFAULT_MAX_TABLE_LINE_BYTES`].
    ///
    /// # Errors
    /// A missing or invalid header ([`crate::IngestError::Cell`] naming the header column:
    /// a repeated or missing column name, a time column named after a channel or in another
    /// unit than seconds), I/O errors.
    pub fn new(input: R, source_name: impl Into<String>, channels: &[String]) -> Result<Self> {
        Self::with_max_line_bytes(input, source_name, channels, DEFAULT_MAX_TABLE_LINE_BYTES)
    }

    /// [`NoiseRecordReader::new`] with another line limit, bytes (64 to 2^24).
    ///
    /// # Errors
    /// As [`NoiseRecordReader::new`]; [`crate::IngestError::Parameter`] for a limit outside
    /// the range.
    pub fn with_max_line_bytes(
        input: R,
        source_name: impl Into<String>,
        channels: &[String],
        max_line_bytes: usize,
    ) -> Result<Self> {
        let mut table = TableLines::new(input, source_name, max_line_bytes, "time_s")?;
        let listed = short_list(channels);
        let shape = format!("a time column, then the channel columns ({listed})");
        let (line, text, cells) =
            table.time_header(&shape, channels, "a channel of the geometry file")?;
        for (j, cell) in cells.iter().enumerate().skip(1) {
            if cell.text.is_empty() {
                continue; // an unnamed column: carried along, never read
            }
            if let Some(k) = cells[..j].iter().position(|c| c.text == cell.text) {
                return Err(table.err(
                    line,
                    cell.text.to_string(),
                    cell.column,
                    format!(
                        "header column {} {:?} repeats column {}; accepted: unique column names",
                        j + 1,
                        snippet(&cell.text),
                        k + 1
                    ),
                ));
            }
        }
        let mut column_of_channel = Vec::with_capacity(channels.len());
        for c in channels {
            let Some(j) = cells.iter().position(|cell| cell.text == c.as_str()) else {
                return Err(table.err(
                    line,
                    c.clone(),
                    text.chars().count() + 1,
                    format!(
                        "missing: no column {:?} in the header ({} columns); accepted: {shape}",
                        snippet(c),
                        cells.len()
                    ),
                ));
            };
            column_of_channel.push(j);
        }
        let names: Vec<String> = cells.iter().map(|c| c.text.to_string()).collect();
        let labels = names
            .iter()
            .enumerate()
            .map(|(j, n)| {
                if n.is_empty() {
                    format!("column {}", j + 1)
                } else {
                    n.clone()
                }
            })
            .collect();
        Ok(Self {
            table,
            names,
            labels,
            column_of_channel,
            previous: None,
            time_column: 1,
        })
    }

    /// The header's column names, the time column first.
    pub fn columns(&self) -> &[String] {
        &self.names
    }

    /// The next row, or `None` at the end of the file.
    ///
    /// # Errors
    /// A row with another cell count than the header, a time that is not a finite number
    /// later than the previous row's, a channel's TOF that is not a number in `(-1, 1)` s or
    /// is missing ([`crate::IngestError::Cell`] naming the line, the column and the
    /// character), I/O errors.
    pub fn next_row(&mut self) -> Result<Option<NoiseRecordRow>> {
        let Some((line, text)) = self.table.next_text("rows of a time and TOFs")? else {
            return Ok(None);
        };
        let names = &self.labels;
        let cells = self.table.row_cells(line, &text, names)?;
        let time = &cells[0];
        let time_s = number(&time.text).map_err(|p| {
            self.table.err(
                line,
                &names[0],
                time.column,
                format!("{p}; accepted: a finite time, s"),
            )
        })?;
        if let Some(prev) = self.previous
            && time_s <= prev
        {
            return Err(self.table.err(
                line,
                &names[0],
                time.column,
                format!(
                    "time {time_s} s does not increase (previous {prev} s); accepted: times later than the previous row's"
                ),
            ));
        }
        let mut tofs_s = Vec::with_capacity(self.column_of_channel.len());
        for &j in &self.column_of_channel {
            let cell = &cells[j];
            let accepted = "a TOF in seconds in (-1, 1) (missing cells are not accepted)";
            let v = number(&cell.text).map_err(|p| {
                self.table.err(
                    line,
                    &names[j],
                    cell.column,
                    format!("{p}; accepted: {accepted}"),
                )
            })?;
            if v.abs() >= MAX_NOISE_TOF_S {
                return Err(self.table.err(
                    line,
                    &names[j],
                    cell.column,
                    format!(
                        "TOF {v} s is outside the accepted range (-1, 1) s{}",
                        seconds_hint(v)
                    ),
                ));
            }
            tofs_s.push(v);
        }
        self.previous = Some(time_s);
        self.time_column = time.column;
        Ok(Some(NoiseRecordRow {
            line,
            time_s,
            tofs_s,
        }))
    }
}

/// Reads a whole noise recording of `channels` from `input` (named `source_name` in errors)
/// and checks that it is uniformly sampled: every time step within
/// [`MAX_SAMPLE_STEP_DEVIATION`] (1 %) of the mean period.
///
/// # Errors
/// As [`NoiseRecordReader::new`] and [`NoiseRecordReader::next_row`]; a step that differs
/// from the mean period by more than 1 % ([`crate::IngestError::Cell`] at the later row's
/// time).
pub fn read_noise_recording(
    input: impl BufRead,
    source_name: impl Into<String>,
    channels: &[String],
) -> Result<NoiseRecording> {
    let mut r = NoiseRecordReader::new(input, source_name, channels)?;
    let mut rec = NoiseRecording {
        channels: channels.to_vec(),
        lines: Vec::new(),
        times_s: Vec::new(),
        tofs_s: Vec::new(),
    };
    // Character column of each row's time cell, for the error of a step.
    let mut time_columns = Vec::new();
    while let Some(row) = r.next_row()? {
        time_columns.push(r.time_column);
        rec.lines.push(row.line);
        rec.times_s.push(row.time_s);
        rec.tofs_s.extend_from_slice(&row.tofs_s);
    }
    if let Some(period) = rec.sample_period_s() {
        for (k, w) in rec.times_s.windows(2).enumerate() {
            let dt = w[1] - w[0];
            if (dt - period).abs() > MAX_SAMPLE_STEP_DEVIATION * period {
                let line = rec.lines[k + 1];
                return Err(r.table.err(
                    line,
                    r.labels[0].clone(),
                    time_columns[k + 1],
                    format!(
                        "time step {dt} s differs by more than 1 % from the mean period {period} s; accepted: uniform sampling (each step within 1 % of the mean)"
                    ),
                ));
            }
        }
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::test_support::{assert_places, cell_place};

    fn channels() -> Vec<String> {
        ["S1M1", "S1M2"].map(String::from).to_vec()
    }

    /// (line, column name, character, message) of the error of `text`.
    fn place(text: &str) -> (u64, String, usize, String) {
        cell_place(
            read_noise_recording(text.as_bytes(), "rec.csv", &channels()).unwrap_err(),
            "rec.csv",
        )
    }

    #[test]
    fn a_valid_file_round_trips() {
        // Columns in another order, an extra column carried along unread, negative deviations.
        let values = [[8.7463e-4, -2.5e-7], [1.0 / 3e3, 0.0], [9.99e-1, -9.99e-1]];
        let mut text = String::from("# rays of Fig. 6.6\ntime_s,S1M2,temperature,S1M1\n");
        for (k, v) in values.iter().enumerate() {
            text += &format!("{:?},{:?},n/a,{:?}\n", 0.5 * k as f64, v[1], v[0]);
        }
        let rec = read_noise_recording(text.as_bytes(), "rec.csv", &channels()).unwrap();
        assert_eq!(rec.channels, channels());
        assert_eq!(rec.lines, [3, 4, 5]);
        assert_eq!(rec.times_s, [0.0, 0.5, 1.0]);
        assert_eq!(rec.tofs_s, values.concat());
        assert_eq!((rec.len(), rec.sample_period_s()), (3, Some(0.5)));
        let r = NoiseRecordReader::new(&b"t,S1M1,S1M2\n"[..], "x", &channels()).unwrap();
        assert_eq!(r.columns(), ["t", "S1M1", "S1M2"]);
        let empty = read_noise_recording(&b"t,S1M1,S1M2\n"[..], "x", &channels()).unwrap();
        assert!(empty.is_empty() && empty.sample_period_s().is_none());
    }

    #[test]
    fn header_errors_name_the_column() {
        let cases = [
            (
                "",
                1,
                "time_s",
                1,
                "no header (the file is empty); accepted: a header of a time column, then the channel columns (S1M1, S1M2)",
            ),
            (
                "time_s,S1M1\n",
                1,
                "S1M2",
                12,
                "missing: no column \"S1M2\" in the header (2 columns)",
            ),
            (
                "time_s,S1M1,S1M2,S1M1\n",
                1,
                "S1M1",
                18,
                "header column 4 \"S1M1\" repeats column 2; accepted: unique column names",
            ),
            (
                "time_s,S1M1,S1M2,time_s\n",
                1,
                "time_s",
                18,
                "header column 4 \"time_s\" repeats column 1",
            ),
            (
                "S1M1,S1M2\n",
                1,
                "S1M1",
                1,
                "header column 1 \"S1M1\" is a channel of the geometry file",
            ),
            (
                "t [ms],S1M1,S1M2\n",
                1,
                "t [ms]",
                1,
                "header column 1 \"t [ms]\" declares the unit ms",
            ),
            (" ,S1M1,S1M2\n", 1, "time_s", 2, "header column 1 is empty"),
        ];
        assert_places(&cases, place);
    }

    #[test]
    fn row_errors_name_line_column_and_range() {
        let h = "time_s,S1M1,S1M2\n0,1e-3,1e-3\n";
        let cases = [
            (
                "0.5,1e-3\n",
                3,
                "S1M2",
                9,
                "missing: the row has 2 cells; accepted: the 3 cells of the header (time_s, S1M1, S1M2)",
            ),
            (
                "0.5,1e-3,1e-3,1\n",
                3,
                "after S1M2",
                15,
                "unexpected cell \"1\"",
            ),
            (
                "0,1e-3,1e-3\n",
                3,
                "time_s",
                1,
                "time 0 s does not increase (previous 0 s)",
            ),
            (
                "-1,1e-3,1e-3\n",
                3,
                "time_s",
                1,
                "time -1 s does not increase",
            ),
            (
                "NaN,1e-3,1e-3\n",
                3,
                "time_s",
                1,
                "\"NaN\" is not finite; accepted: a finite time, s",
            ),
            (
                "0.5,,1e-3\n",
                3,
                "S1M1",
                5,
                "empty cell; accepted: a TOF in seconds in (-1, 1) (missing cells are not accepted)",
            ),
            ("0.5,1e-3,x\n", 3, "S1M2", 10, "\"x\" is not a number"),
            ("0.5,-inf,1e-3\n", 3, "S1M1", 5, "\"-inf\" is not finite"),
            (
                "0.5,1e-3,2.5\n",
                3,
                "S1M2",
                10,
                "TOF 2.5 s is outside the accepted range (-1, 1) s (TOFs are in seconds: if this is 2.5 ms, write 2.5e-3)",
            ),
            (
                "0.5,-1,1e-3\n",
                3,
                "S1M1",
                5,
                "TOF -1 s is outside the accepted range (-1, 1) s (TOFs are in seconds: if this is -1 ms, write -1e-3)",
            ),
            (
                "0.5,1e-3,1e-3\n 0.6,1e-3,1e-3\n",
                3,
                "time_s",
                1,
                "time step 0.5 s differs by more than 1 % from the mean period 0.3 s; accepted: uniform sampling",
            ),
        ];
        assert_places(&cases, |rows| place(&format!("{h}{rows}")));
        // One late sample among 101 uniform ones: located at its time cell.
        let mut text = String::from("time_s,S1M1,S1M2\n");
        for k in 0..=100 {
            text += &format!("{k},0,0\n");
        }
        text += "  101.2,0,0\n";
        let (l, n, c, m) = place(&text);
        assert_eq!((l, n.as_str(), c), (103, "time_s", 3), "{m}");
        assert!(
            m.starts_with("time step 1.2000000000000028 s differs"),
            "{m}"
        );
        // An unnamed extra column is carried along unread.
        let rec = read_noise_recording(&b"t,S1M1,,S1M2\n0,0,x,0\n"[..], "r", &channels());
        assert_eq!(rec.unwrap().tofs_s, [0.0, 0.0]);
    }
}
