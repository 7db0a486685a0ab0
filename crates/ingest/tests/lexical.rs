//! What real files look like around the records: a UTF-8 byte-order mark, `#` comment lines
//! (also in JSON lines, and in Latin-1), a last line cut off by an interrupted copy; and the
//! messages for cells as people write them (`NAN`, `1e400`, TOFs in milliseconds, a decimal
//! comma, a CSV file read as a prototype file). The prototype's sample times are the decimal
//! times `k * Ts`.

use ultrapose_ingest::{
    Format, IngestError, InvalidPolicy, Measurement, PrototypeTiming, ReaderOptions, open,
};

const BOM: &[u8] = b"\xEF\xBB\xBF";

fn options(policy: InvalidPolicy) -> ReaderOptions {
    ReaderOptions {
        policy,
        ..ReaderOptions::default()
    }
}

/// Reads `data` as `format` to the end: the records, or the first error's message.
fn read_with(
    format: Format,
    data: &[u8],
    policy: InvalidPolicy,
) -> Result<(Vec<Measurement>, u64), String> {
    let timing = PrototypeTiming {
        sender: "S1".into(),
        start_time_s: 0.0,
        sample_period_s: 0.02,
    };
    let mut r = open(format, data, "in", options(policy), &timing).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    loop {
        match r.next_measurement() {
            Ok(Some(m)) => out.push(m.clone()),
            Ok(None) => return Ok((out, r.skipped().total())),
            Err(e) => return Err(e.to_string()),
        }
    }
}

fn read(format: Format, data: &[u8]) -> Result<Vec<Measurement>, String> {
    read_with(format, data, InvalidPolicy::Reject).map(|(m, _)| m)
}

fn error(format: Format, data: &[u8]) -> String {
    match read(format, data) {
        Ok(m) => panic!("no error, {} records", m.len()),
        Err(e) => e,
    }
}

const CSV: &str = "# ultrapose-measurements v1 tof_s\n\
    time_s,sender,M1,M2\n\
    0,S,2.9e-3,3.1e-3\n\
    0.02,S,2.91e-3,3.11e-3\n";
const JSONL: &str = "{\"format\":\"ultrapose-measurements\",\"version\":1,\"values\":\"tof_s\",\"channels\":[\"M1\",\"M2\"]}\n\
    {\"time_s\":0,\"sender\":\"S\",\"values\":[2.9e-3,3.1e-3]}\n\
    {\"time_s\":0.02,\"sender\":\"S\",\"values\":[2.91e-3,3.11e-3]}\n";
const DAT: &str = "  29150  31000  30000  28000\n  29160  31001  30001  28001\n";

fn with_bom(text: &str) -> Vec<u8> {
    [BOM, text.as_bytes()].concat()
}

#[test]
fn a_byte_order_mark_is_accepted_by_every_reader() {
    for (format, text) in [
        (Format::Csv, CSV),
        (Format::JsonLines, JSONL),
        (Format::Prototype, DAT),
    ] {
        let plain = read(format, text.as_bytes()).unwrap();
        assert_eq!(plain.len(), 2);
        assert_eq!(read(format, &with_bom(text)).unwrap(), plain, "{format:?}");
    }
    // Columns count from after the mark, as an editor shows the line.
    let bad = JSONL.replacen("\"version\":1", "\"version\":2", 1);
    let e = error(Format::JsonLines, &with_bom(&bad));
    assert!(e.starts_with("in:1:36: version"), "{e}");
    // Only at the start of the input: elsewhere U+FEFF is a character like any other.
    let late = CSV.replacen("0.02,S", "\u{feff}0.02,S", 1);
    let e = error(Format::Csv, late.as_bytes());
    assert!(e.contains(":4:1: time_s: "), "{e}");
}

#[test]
fn comment_lines_in_any_encoding_are_not_data() {
    // JSON lines take `#` comments as CSV does.
    let commented = JSONL.replacen(
        "\n{\"time_s\":0.02",
        "\n# moved the arm\n  # indented\n{\"time_s\":0.02",
        1,
    );
    let (records, skipped) =
        read_with(Format::JsonLines, commented.as_bytes(), InvalidPolicy::Skip).unwrap();
    assert_eq!((records.len(), skipped), (2, 0));
    assert_eq!(records[1].line, 5);
    assert_eq!(
        read(Format::JsonLines, commented.as_bytes()).unwrap(),
        records
    );
    // A Latin-1 comment (`20°C`, `Müller`), before the header row and between records.
    let latin1: &[u8] = b"# Temperatur 20\xB0C, Messung M\xFCller";
    for (format, text, after) in [
        (Format::Csv, CSV, "tof_s\n"),
        (Format::Csv, CSV, "M2\n"),
        (Format::JsonLines, JSONL, "]}\n"),
    ] {
        let at = text.find(after).unwrap() + after.len();
        let data = [
            &text.as_bytes()[..at],
            latin1,
            b"\n",
            &text.as_bytes()[at..],
        ]
        .concat();
        for policy in [InvalidPolicy::Reject, InvalidPolicy::Skip] {
            let (records, skipped) = read_with(format, &data, policy)
                .unwrap_or_else(|e| panic!("{format:?} after {after:?}: {e}"));
            assert_eq!(
                (records.len(), skipped),
                (2, 0),
                "{format:?} after {after:?}"
            );
        }
    }
    // A data line that is not UTF-8 is still refused (and counted when skipped).
    let data = [CSV.as_bytes(), b"0.04,S,2.9e-3,3.1e-3 \xB0\n"].concat();
    assert_eq!(error(Format::Csv, &data), "in:5:1: line is not valid UTF-8");
    let (records, skipped) = read_with(Format::Csv, &data, InvalidPolicy::Skip).unwrap();
    assert_eq!((records.len(), skipped), (2, 1));
    // Prototype files have no comments: every line is a sample.
    let data = [b"# note\n", DAT.as_bytes()].concat();
    assert!(error(Format::Prototype, &data).starts_with("in:1:1: malformed line"));
}

#[test]
fn a_last_line_cut_off_says_so() {
    let cut = " it is the last line and has no line end: the input looks cut off";
    // A complete last line without its line end is fine.
    for (format, text) in [
        (Format::Csv, CSV),
        (Format::JsonLines, JSONL),
        (Format::Prototype, DAT),
    ] {
        let whole = text.strip_suffix('\n').unwrap();
        assert_eq!(
            read(format, whole.as_bytes()).unwrap().len(),
            2,
            "{format:?}"
        );
    }
    let e = error(Format::Csv, &CSV.as_bytes()[..CSV.len() - 12]);
    assert_eq!(
        e,
        format!("in:4:1: malformed line: expected 4 comma-separated fields, got 3;{cut}")
    );
    let e = error(Format::JsonLines, &JSONL.as_bytes()[..JSONL.len() - 8]);
    assert!(
        e.starts_with("in:3:")
            && e.contains("malformed JSON: EOF while parsing")
            && e.ends_with(cut),
        "{e}"
    );
    let e = error(Format::Prototype, &DAT.as_bytes()[..DAT.len() - 5]);
    assert!(
        e.starts_with("in:2:1: malformed line")
            && e.contains("got 24 characters;")
            && e.ends_with(cut),
        "{e}"
    );
    // A short line in the middle is only malformed.
    let e = error(Format::Csv, CSV.replacen(",3.1e-3\n", "\n", 1).as_bytes());
    assert_eq!(
        e,
        "in:3:1: malformed line: expected 4 comma-separated fields, got 3"
    );
}

/// The CSV of `CSV` with the first record's M1 cell written `cell`.
fn csv_with_m1(cell: &str) -> String {
    CSV.replacen("0,S,2.9e-3,", &format!("0,S,{cell},"), 1)
}

#[test]
fn non_finite_cells_are_quoted_as_written() {
    for (cell, message) in [
        (
            "NAN",
            "\"NAN\" is not finite (NaN and infinities are rejected)",
        ),
        (
            "Infinity",
            "\"Infinity\" is not finite (NaN and infinities are rejected)",
        ),
        (
            "-inf",
            "\"-inf\" is not finite (NaN and infinities are rejected)",
        ),
        (
            "1e400",
            "\"1e400\" is not finite: it is beyond the largest number, about 1.8e308, and reads as infinity (NaN and infinities are rejected)",
        ),
    ] {
        let e = error(Format::Csv, csv_with_m1(cell).as_bytes());
        assert_eq!(e, format!("in:3:5: M1: {message}"));
    }
    // The time and the temperature too.
    let e = error(Format::Csv, CSV.replacen("0.02,S", "NaN,S", 1).as_bytes());
    assert!(
        e.ends_with(":1: time_s: \"NaN\" is not finite (NaN and infinities are rejected)"),
        "{e}"
    );
    let t = "# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,temperature_c\n0,S,2.9e-3,+Inf\n";
    let e = error(Format::Csv, t.as_bytes());
    assert!(
        e.ends_with(": temperature_c: \"+Inf\" is not finite (NaN and infinities are rejected)"),
        "{e}"
    );
}

#[test]
fn tofs_in_milliseconds_or_microseconds_get_a_hint() {
    let e = error(Format::Csv, csv_with_m1("2.684").as_bytes());
    assert_eq!(
        e,
        "in:3:5: M1: 2.684 is outside the accepted range [0, 0.1) s (TOFs are in seconds: if this is 2.684 ms, write 2.684e-3)"
    );
    let e = error(Format::Csv, csv_with_m1("2684").as_bytes());
    assert!(
        e.ends_with("(TOFs are in seconds: if this is 2684 us, write 2.684e-3)"),
        "{e}"
    );
    // JSON lines alike.
    let j = JSONL.replacen("[2.9e-3,", "[2.0408,", 1);
    let e = error(Format::JsonLines, j.as_bytes());
    assert!(
        e.ends_with("2.0408 is outside the accepted range [0, 0.1) s (TOFs are in seconds: if this is 2.0408 ms, write 2.0408e-3)"),
        "{e}"
    );
    // No hint where no unit would make it a TOF: negative, or absurd in any unit.
    for cell in ["-0.0001", "1e9"] {
        let e = error(Format::Csv, csv_with_m1(cell).as_bytes());
        assert!(e.ends_with("[0, 0.1) s"), "{e}");
    }
}

#[test]
fn a_decimal_comma_gets_a_hint_at_its_cell() {
    let e = error(Format::Csv, csv_with_m1("2,9e-3").as_bytes());
    assert_eq!(
        e,
        "in:3:5: malformed line: expected 4 comma-separated fields, got 5; a decimal comma? \"2,9e-3\" at column 5 reads as two fields: write numbers with a decimal point (2.9e-3)"
    );
    // Every number with a comma (the time too): as many pairs as extra fields.
    let all = CSV
        .replacen("0.02,S,2.91e-3,3.11e-3", "0,02;S;0,00291;0,00311", 1)
        .replace(';', ",");
    let e = error(Format::Csv, all.as_bytes());
    assert!(e.starts_with("in:4:1: malformed line: expected 4 comma-separated fields, got 7; a decimal comma? \"0,02\" at column 1"), "{e}");
    // An extra cell that is no fraction, or too few pairs: no hint.
    for line in [
        "0.04,S,2.9e-3,3.1e-3,x",
        "0.04,S,2.9e-3,3.1e-3,",
        "0.04,S,2,9e-3,3,1e-3,1,2,3",
    ] {
        let data = format!("{CSV}{line}\n");
        let e = error(Format::Csv, data.as_bytes());
        assert!(
            e.starts_with("in:5:1: malformed line") && !e.contains("decimal comma"),
            "{line}: {e}"
        );
    }
    // Counter readings are integers: only a time with a comma is a decimal comma.
    let counts = "# ultrapose-measurements v1 counts\ntime_s,sender,R1,R2\n0,S,29150,31000,12\n";
    assert!(!error(Format::Csv, counts.as_bytes()).contains("decimal comma"));
    let counts = counts.replacen("0,S,29150,31000,12", "0,5,S,29150,31000", 1);
    assert!(error(Format::Csv, counts.as_bytes()).contains("a decimal comma? \"0,5\" at column 1"));
}

#[test]
fn a_file_of_another_format_names_the_format_to_give() {
    let e = error(Format::Prototype, CSV.as_bytes());
    assert_eq!(
        e,
        "in:1:1: malformed line: expected 4 (or 5) right-aligned unsigned integers of 7 characters each (28 or 35 characters), got 33 characters; this looks like the format line of a measurement CSV file: read it as Format::Csv"
    );
    let e = error(Format::Prototype, JSONL.as_bytes());
    assert!(
        e.ends_with("; this looks like JSON lines: read it as Format::JsonLines"),
        "{e}"
    );
    let e = error(Format::Prototype, b"time_s,M1,M2,M3,M4\n");
    assert!(
        e.ends_with(
            "; this looks like a CSV header row: read a measurement CSV file as Format::Csv"
        ),
        "{e}"
    );
    // A first line of exactly 28 characters fails on its first cell: the hint is there too.
    let e = error(Format::Prototype, b"time_s,sender,M1,M2,M3,M4,T1\n");
    assert!(e.contains("\"time_s,\" is not a right-aligned unsigned integer (%7u); this looks like a CSV header row"), "{e}");
    // Only on the first line.
    let e = error(
        Format::Prototype,
        format!("{DAT}time_s,sender\n").as_bytes(),
    );
    assert!(!e.contains("looks like"), "{e}");
    // A JSON-lines reader given a CSV file or a prototype file.
    let e = error(Format::JsonLines, CSV.as_bytes());
    assert!(
        e.ends_with(
            "; this looks like the format line of a measurement CSV file: read it as Format::Csv"
        ),
        "{e}"
    );
    let e = error(Format::JsonLines, DAT.as_bytes());
    assert!(e.ends_with("read it as Format::Prototype"), "{e}");
    // The width counts characters, not bytes.
    let e = error(
        Format::Prototype,
        "  29150  31000  30000  2800µ\n".as_bytes(),
    );
    assert!(e.contains("got 28 characters"), "{e}");
    // A UTF-16 file.
    let utf16: Vec<u8> = [0xFF, 0xFE]
        .into_iter()
        .chain(CSV.encode_utf16().flat_map(u16::to_le_bytes))
        .collect();
    let e = error(Format::Csv, &utf16);
    assert!(e.contains("not UTF-8; it looks like UTF-16"), "{e}");
}

#[test]
fn prototype_sample_times_are_the_decimal_times() {
    let line = "  29150  31000  30000  28000\n";
    let data = line.repeat(10_000);
    let records = read(Format::Prototype, data.as_bytes()).unwrap();
    // 251 * 0.02 = 5.0200000000000005 in floating point; the sample is at 5.02 s.
    assert_eq!(records[251].time_s, 5.02);
    for (k, m) in records.iter().enumerate() {
        let decimal: f64 = format!("{}.{:02}", k / 50, 2 * (k % 50)).parse().unwrap();
        assert_eq!(m.time_s, decimal, "sample {k}");
    }
    // Another start and period: still the decimals.
    let timing = PrototypeTiming {
        sender: "S1".into(),
        start_time_s: 0.1,
        sample_period_s: 0.001,
    };
    let mut r = open(
        Format::Prototype,
        data.as_bytes(),
        "in",
        ReaderOptions::default(),
        &timing,
    )
    .unwrap();
    let mut k = 0u32;
    while let Some(m) = r.next_measurement().unwrap() {
        let decimal: f64 = format!("{}e-3", 100 + k).parse().unwrap();
        assert_eq!(m.time_s, decimal, "sample {k}");
        k += 1;
    }
    assert_eq!(k, 10_000);
}

#[test]
fn header_errors_after_a_bom_are_still_header_errors() {
    let e = open(
        Format::Csv,
        &with_bom("# ultrapose-measurements v2 tof_s\n")[..],
        "in",
        ReaderOptions::default(),
        &PrototypeTiming {
            sender: "S".into(),
            start_time_s: 0.0,
            sample_period_s: 0.02,
        },
    )
    .err()
    .unwrap();
    assert!(matches!(e, IngestError::Header { column: 26, .. }), "{e}");
}

/// The setup tables (the joints file, TOF.csv) skip a Latin-1 comment line as the measurement
/// readers do; a Latin-1 data line is still refused.
#[test]
fn setup_tables_skip_comments_in_any_encoding() {
    use ultrapose_ingest::setup::JointsReader;
    let data = b"time_s,q1_rad,q2_rad,q3_rad\n# room at 20\xB0C\n0.0,0.1,0.2,0.3\n";
    let mut r = JointsReader::new(&data[..], "joints.csv").unwrap();
    let row = r.next_row().unwrap().unwrap();
    assert_eq!((row.line, row.q_rad), (3, [0.1, 0.2, 0.3]));
    assert!(r.next_row().unwrap().is_none());
    let bad = b"time_s,q1_rad,q2_rad,q3_rad\n0.0,0.1,0.2,0.3\xB0\n";
    let mut r = JointsReader::new(&bad[..], "joints.csv").unwrap();
    let e = r.next_row().unwrap_err().to_string();
    assert!(
        e.contains("joints.csv") && e.contains("not valid UTF-8"),
        "{e}"
    );
}
