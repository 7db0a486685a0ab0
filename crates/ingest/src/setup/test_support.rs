//! What the unit tests of the setup readers share.

use crate::IngestError;

/// Where a cell error of the file `source_name` points, and what it says: (line, column
/// name, character, message).
///
/// # Panics
/// If `error` is not an [`IngestError::Cell`] of `source_name` (the test fails).
pub(crate) fn cell_place(error: IngestError, source_name: &str) -> (u64, String, usize, String) {
    match error {
        IngestError::Cell {
            source_name: found,
            line,
            column_name,
            column,
            message,
        } => {
            assert_eq!(found, source_name);
            (line, column_name, column, message)
        }
        other => panic!("not a cell error: {other}"),
    }
}

/// Checks error cases: for each (input, line, column name, character, words), the error
/// that `place` finds for the input (see [`cell_place`]) is at that line, column and
/// character, and its message contains the words.
///
/// # Panics
/// At the first case that differs (the test fails), naming its input and the message.
pub(crate) fn assert_places(
    cases: &[(&str, u64, &str, usize, &str)],
    place: impl Fn(&str) -> (u64, String, usize, String),
) {
    for &(input, line, name, column, words) in cases {
        let (l, n, c, m) = place(input);
        assert_eq!((l, n.as_str(), c), (line, name, column), "{input:?}: {m}");
        assert!(m.contains(words), "{input:?}: {m}");
    }
}
