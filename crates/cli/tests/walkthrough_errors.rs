//! Findings of the newcomer walkthrough about `track`'s input errors: a header column that is
//! not a microphone is located (line, column), a broken JSON line reads
//! `FILE:LINE:COLUMN: malformed JSON ...` without the JSON parser's own position, and a cell
//! that is not a number states the accepted range.

mod common;
use common::{temp_dir, ultrapose};

const MICS: &str = "sound_speed_m_per_s = 343.2\n\
    [[microphone]]\nname = \"A\"\nposition_m = [1.4, 0.2, 0.9]\n\
    [[microphone]]\nname = \"B\"\nposition_m = [0.5, 1.2, 1.0]\n\
    [[microphone]]\nname = \"C\"\nposition_m = [-0.3, 0.1, 1.1]\n";

/// Runs `track` on `input` (file name `name`), expecting a failure; its standard error.
fn track_error(tag: &str, name: &str, input: &str, format: &str) -> (String, String) {
    let dir = temp_dir(tag);
    let mics = dir.join("mics1.toml");
    std::fs::write(&mics, MICS).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, input).unwrap();
    let out = ultrapose(&[
        "track",
        "--mics",
        mics.to_str().unwrap(),
        "--input",
        path.to_str().unwrap(),
        "--format",
        format,
        // Three microphones are coplanar: a prior is needed before any record is read.
        "--initial-guess",
        "0.5,0.2,0.1",
    ]);
    assert!(!out.status.success());
    (
        String::from_utf8_lossy(&out.stderr).into_owned(),
        mics.display().to_string(),
    )
}

#[test]
fn a_header_column_that_is_not_a_microphone_is_located() {
    let csv = "# ultrapose-measurements v1 tof_s\ntime_s,sender,A,B,C,temp_c\n";
    let (e, mics) = track_error("wt-err-header", "badh.csv", csv, "csv");
    // Line 2, column 21 (the byte where temp_c starts), header column 6.
    let expected = format!(
        "badh.csv:2:21: temp_c: header column 6 \"temp_c\" is not a \
         microphone of {mics}; accepted: the microphone names A, B, C, and temperature_c as \
         the last column for the air temperature"
    );
    assert!(e.contains(&expected), "{e}");
    let jsonl = "{\"format\":\"ultrapose-measurements\",\"version\":1,\"values\":\"tof_s\",\
                 \"channels\":[\"A\",\"X\",\"C\"]}\n";
    let (e, mics) = track_error("wt-err-header-jsonl", "badh.jsonl", jsonl, "jsonl");
    let column = jsonl.find("\"X\"").unwrap() + 1;
    let expected = format!(
        "badh.jsonl:1:{column}: X: channels[1] \"X\" is not a microphone \
         of {mics}; accepted: the microphone names A, B, C\n"
    );
    assert!(e.contains(&expected), "{e}");
}

#[test]
fn a_broken_json_line_says_where_without_the_parsers_inner_position() {
    let jsonl = "{\"format\":\"ultrapose-measurements\",\"version\":1,\"values\":\"tof_s\",\
                 \"channels\":[\"A\",\"B\",\"C\"]}\n\
                 {\"time_s\":0.0,\"sender\":\"S\",\"values\":[1e-3,2e-3\n";
    let (e, _) = track_error("wt-err-json", "run.jsonl", jsonl, "jsonl");
    assert!(
        e.contains(
            "run.jsonl:2:46: malformed JSON: EOF while parsing a list; expected a record \
             {\"time_s\":..,\"sender\":..,\"values\":[3 numbers or null],\"temperature_c\":..}"
        ),
        "{e}"
    );
    assert!(!e.contains("at line 1") && !e.contains(": line: "), "{e}");
}

#[test]
fn a_cell_that_is_not_a_number_states_the_accepted_range() {
    let csv = "# ultrapose-measurements v1 tof_s\ntime_s,sender,A,B,C\n0,S,1e-3,3.1x-3,2e-3\n";
    let (e, _) = track_error("wt-err-cell", "run.csv", csv, "csv");
    assert!(
        e.contains(
            "run.csv:3:10: B: \"3.1x-3\" is not a TOF in seconds in [0, 0.1) \
             (or empty for missing)"
        ),
        "{e}"
    );
}
