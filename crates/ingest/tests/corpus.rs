//! The corpus of malformed files in `tests/corpus/` gets the expected errors: kind, line,
//! column and field, and the same files under `InvalidPolicy::Skip` yield the valid records
//! with the bad ones counted.

use std::path::Path;

use ultrapose_ingest::{
    Format, IngestError, InvalidPolicy, MeasurementSource, PrototypeTiming, ReaderOptions, open,
};

fn format_of(name: &str) -> Format {
    if name.ends_with(".dat") {
        Format::Prototype
    } else if name.ends_with(".csv") {
        Format::Csv
    } else {
        Format::JsonLines
    }
}

/// Reads a corpus file to the end; returns the records read and the first error.
fn read(name: &str, policy: InvalidPolicy) -> (usize, Option<IngestError>, u64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus")
        .join(name);
    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let options = ReaderOptions {
        policy,
        ..ReaderOptions::default()
    };
    let timing = PrototypeTiming {
        sender: "S1".into(),
        start_time_s: 0.0,
        sample_period_s: 0.02,
    };
    let mut reader = match open(format_of(name), file, name, options, &timing) {
        Ok(r) => r,
        Err(e) => return (0, Some(e), 0),
    };
    let mut n = 0;
    loop {
        match reader.next_measurement() {
            Ok(Some(_)) => n += 1,
            Ok(None) => return (n, None, reader.skipped().total()),
            Err(e) => return (n, Some(e), reader.skipped().total()),
        }
    }
}

/// (file, expected problem kind or "header", line, column, field; records before the error)
const CASES: &[(&str, &str, u64, usize, &str, usize)] = &[
    ("proto_negative.dat", "not_a_number", 2, 15, "R3", 1),
    ("proto_not_a_number.dat", "not_a_number", 2, 8, "R2", 1),
    ("proto_short_line.dat", "malformed", 2, 1, "line", 1),
    (
        "proto_count_beyond_16_bits.dat",
        "out_of_range",
        2,
        22,
        "R4",
        1,
    ),
    ("proto_blank_line.dat", "malformed", 2, 1, "line", 1),
    ("proto_tab.dat", "not_a_number", 1, 1, "R1", 0),
    ("proto_not_utf8.dat", "not_utf8", 2, 1, "line", 1),
    ("csv_nan.csv", "non_finite", 4, 8, "M1", 1),
    ("csv_inf.csv", "non_finite", 3, 15, "M2", 0),
    ("csv_negative_tof.csv", "out_of_range", 3, 22, "M3", 0),
    ("csv_absurd_tof.csv", "out_of_range", 3, 22, "M3", 0),
    (
        "csv_time_backwards.csv",
        "time_backwards",
        5,
        1,
        "time_s",
        2,
    ),
    ("csv_time_repeated.csv", "time_backwards", 4, 1, "time_s", 1),
    ("csv_missing_field.csv", "malformed", 3, 1, "line", 0),
    ("csv_fractional_count.csv", "not_a_number", 3, 14, "M2", 0),
    (
        "csv_absurd_temperature.csv",
        "out_of_range",
        3,
        29,
        "temperature_c",
        0,
    ),
    ("jsonl_nan.jsonl", "malformed", 2, 0, "line", 0),
    ("jsonl_overflow.jsonl", "malformed", 2, 0, "line", 0),
    ("jsonl_negative_tof.jsonl", "out_of_range", 2, 28, "M2", 0),
    (
        "jsonl_time_backwards.jsonl",
        "time_backwards",
        3,
        2,
        "time_s",
        1,
    ),
    ("jsonl_wrong_count.jsonl", "malformed", 2, 28, "values", 0),
    ("jsonl_unknown_key.jsonl", "malformed", 2, 0, "line", 0),
    ("jsonl_truncated.jsonl", "malformed", 2, 0, "line", 0),
    // Header errors: the column (byte offset, 1-based; one past the end of the line for a
    // missing column, the closing brace for a missing JSON key; 0 for an error about the
    // whole line) and the column's name.
    ("csv_version_2.csv", "header", 1, 26, "version", 0),
    ("csv_bad_kind.csv", "header", 1, 29, "values", 0),
    ("csv_no_format_line.csv", "header", 1, 0, "", 0),
    ("csv_duplicate_channel.csv", "header", 2, 18, "M1", 0),
    ("csv_unknown_column.csv", "header", 2, 1, "time", 0),
    ("csv_missing_sender.csv", "header", 3, 8, "M1", 0),
    ("csv_missing_channel.csv", "header", 2, 14, "channel", 0),
    (
        "csv_temperature_not_last.csv",
        "header",
        2,
        15,
        "temperature_c",
        0,
    ),
    ("csv_channel_named_time.csv", "header", 2, 18, "time_s", 0),
    ("csv_empty_channel_name.csv", "header", 2, 18, "channel", 0),
    ("csv_empty.csv", "header", 1, 0, "", 0),
    ("jsonl_version_3.jsonl", "header", 1, 36, "version", 0),
    ("jsonl_bad_kind.jsonl", "header", 1, 48, "values", 0),
    ("jsonl_duplicate_channel.jsonl", "header", 1, 88, "M1", 0),
    (
        "jsonl_unknown_header_key.jsonl",
        "header",
        1,
        65,
        "chanels",
        0,
    ),
    (
        "jsonl_missing_header_key.jsonl",
        "header",
        1,
        64,
        "channels",
        0,
    ),
    ("jsonl_no_channels.jsonl", "header", 1, 65, "channel", 0),
];

#[test]
fn every_malformed_file_gets_its_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let listed: std::collections::BTreeSet<_> = CASES.iter().map(|c| c.0.to_string()).collect();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        assert!(
            listed.contains(&name) || name.contains("_ok_"),
            "corpus file {name} has no expected error in CASES"
        );
    }
    for &(name, kind, line, column, field, before) in CASES {
        let (n, err, _) = read(name, InvalidPolicy::Reject);
        let err = err.unwrap_or_else(|| panic!("{name}: no error"));
        let msg = err.to_string();
        assert!(
            msg.starts_with(name),
            "{name}: message {msg:?} does not name the file"
        );
        assert_eq!(n, before, "{name}: records before the error ({msg})");
        assert_eq!(err.line(), line, "{name}: line ({msg})");
        match (&err, kind) {
            (
                IngestError::Header {
                    column: c,
                    field: f,
                    ..
                },
                "header",
            ) => {
                assert_eq!((*c, f.as_str()), (column, field), "{name}: {msg}");
                assert_eq!(err.column(), column, "{name}: {msg}");
                if column > 0 {
                    let at = format!("{name}:{line}:{column}: {field}: ");
                    assert!(msg.starts_with(&at), "{name}: {msg}");
                } else {
                    assert!(msg.starts_with(&format!("{name}:{line}: ")), "{msg}");
                }
            }
            (
                IngestError::Invalid {
                    column: c,
                    field: f,
                    problem,
                    ..
                },
                k,
            ) => {
                assert_eq!(problem.kind(), k, "{name}: {msg}");
                assert_eq!(f, field, "{name}: {msg}");
                if column > 0 {
                    assert_eq!(*c, column, "{name}: column ({msg})");
                } else {
                    assert!(*c >= 1, "{name}: column ({msg})");
                }
            }
            _ => panic!("{name}: unexpected error {msg}"),
        }
    }
}

#[test]
fn messages_state_the_accepted_range() {
    let (_, e, _) = read("csv_negative_tof.csv", InvalidPolicy::Reject);
    assert_eq!(
        e.unwrap().to_string(),
        "csv_negative_tof.csv:3:22: M3: -0.0001 is outside the accepted range [0, 0.1) s"
    );
    let (_, e, _) = read("proto_count_beyond_16_bits.dat", InvalidPolicy::Reject);
    assert!(e.unwrap().to_string().contains("[0, 65536) ticks"));
    let (_, e, _) = read("csv_time_backwards.csv", InvalidPolicy::Reject);
    assert!(
        e.unwrap()
            .to_string()
            .contains("time 0.02 s goes backwards (previous record at 0.04 s)")
    );
}

#[test]
fn header_errors_name_the_column_number_and_name() {
    // Unknown, repeated and missing columns: the column's byte offset and name, and in the
    // message its number in the header.
    for (name, message) in [
        (
            "csv_unknown_column.csv",
            "csv_unknown_column.csv:2:1: time: header column 1 is \"time\", an unknown column; expected time_s (the header row is time_s,sender,<channel names>[,temperature_c])",
        ),
        (
            "csv_duplicate_channel.csv",
            "csv_duplicate_channel.csv:2:18: M1: header column 4 \"M1\" repeats header column 3; accepted: unique channel names",
        ),
        (
            "csv_missing_channel.csv",
            "csv_missing_channel.csv:2:14: channel: missing: header column 3 is not there (no channel columns); accepted: at least one channel name",
        ),
        (
            "csv_missing_sender.csv",
            "csv_missing_sender.csv:3:8: M1: header column 2 is \"M1\", an unknown column; expected sender (the header row is time_s,sender,<channel names>[,temperature_c])",
        ),
        (
            "jsonl_duplicate_channel.jsonl",
            "jsonl_duplicate_channel.jsonl:1:88: M1: channels[2] \"M1\" repeats channels[0]; accepted: unique channel names",
        ),
        (
            "csv_version_2.csv",
            "csv_version_2.csv:1:26: version: unsupported format version \"v2\"; this reader knows v1",
        ),
    ] {
        let (_, e, _) = read(name, InvalidPolicy::Reject);
        assert_eq!(e.unwrap().to_string(), message);
    }
    let (_, e, _) = read("jsonl_unknown_header_key.jsonl", InvalidPolicy::Reject);
    let msg = e.unwrap().to_string();
    assert!(msg.contains("unknown field `chanels`"), "{msg}");
    let (_, e, _) = read("jsonl_missing_header_key.jsonl", InvalidPolicy::Reject);
    let msg = e.unwrap().to_string();
    assert!(msg.contains("missing field `channels`"), "{msg}");
    // A missing column at the end of the header row: one past the end of the line.
    let data = b"# ultrapose-measurements v1 tof_s\ntime_s\n";
    let e = ultrapose_ingest::CsvReader::new(&data[..], "short.csv", ReaderOptions::default())
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "short.csv:2:7: sender: missing: header column 2 sender; the header row is time_s,sender,<channel names>[,temperature_c]"
    );
    // More channels than accepted: at the first one beyond the limit.
    let options = ReaderOptions {
        max_channels: 2,
        ..ReaderOptions::default()
    };
    let data = b"# ultrapose-measurements v1 tof_s\ntime_s,sender,A,B,C\n";
    let e = ultrapose_ingest::CsvReader::new(&data[..], "many.csv", options).unwrap_err();
    assert_eq!(
        e.to_string(),
        "many.csv:2:19: C: header column 5 \"C\" is channel 3; accepted: at most 2 channels"
    );
}

#[test]
fn skip_policy_counts_instead_of_failing() {
    // (file, records kept, records skipped)
    for (name, kept, skipped) in [
        ("proto_negative.dat", 1, 1),
        ("proto_blank_line.dat", 1, 1),
        ("csv_nan.csv", 1, 1),
        ("csv_time_backwards.csv", 2, 1),
        ("jsonl_time_backwards.jsonl", 1, 1),
        ("jsonl_truncated.jsonl", 0, 1),
        ("proto_ok_fifth_column.dat", 2, 0),
    ] {
        let (n, err, s) = read(name, InvalidPolicy::Skip);
        assert!(err.is_none(), "{name}: {err:?}");
        assert_eq!((n, s), (kept, skipped), "{name}");
    }
    // Header errors are never skipped.
    let (_, err, _) = read("csv_version_2.csv", InvalidPolicy::Skip);
    assert!(matches!(err, Some(IngestError::Header { .. })));
}

#[test]
fn a_huge_line_is_refused_without_being_stored() {
    // Skipped: a line up to 64 times the 4096-byte limit.
    let mut data = b"# ultrapose-measurements v1 tof_s\ntime_s,sender,M1\n".to_vec();
    data.extend(std::iter::repeat_n(b'1', 64 * 4096));
    data.extend_from_slice(b"\n0.1,S,1e-3\n");
    let mut r = ultrapose_ingest::CsvReader::new(
        &data[..],
        "huge.csv",
        ReaderOptions {
            policy: InvalidPolicy::Skip,
            ..ReaderOptions::default()
        },
    )
    .unwrap();
    let m = r.next_measurement().unwrap().unwrap();
    assert_eq!((m.line, m.values[0]), (4, Some(1e-3)));
    assert_eq!(r.skipped().line_too_long, 1);
    assert_eq!(
        r.skipped().last,
        Some(ultrapose_ingest::SkippedAt {
            line: 3,
            kind: "line_too_long"
        })
    );
    // Longer, it ends the input: skipping it would read an input without line ends (a
    // device such as /dev/zero) for ever.
    let mut data = b"# ultrapose-measurements v1 tof_s\ntime_s,sender,M1\n".to_vec();
    data.extend(std::iter::repeat_n(b'1', 50_000_000));
    data.extend_from_slice(b"\n0.1,S,1e-3\n");
    let mut r = ultrapose_ingest::CsvReader::new(
        &data[..],
        "huge.csv",
        ReaderOptions {
            policy: InvalidPolicy::Skip,
            ..ReaderOptions::default()
        },
    )
    .unwrap();
    let e = r.next_measurement().unwrap_err().to_string();
    assert!(
        e.contains("huge.csv")
            && e.contains(
                "line 3 is longer than 4096 bytes and has no line end within 262144 bytes"
            ),
        "{e}"
    );
}
