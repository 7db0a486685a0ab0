//! `track --skip-invalid` on a live stream says at the first skipped line where it is, while
//! the input is still open, not only in the summary when the input closes.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

#[test]
fn the_first_skip_of_a_live_stream_is_reported_while_the_stream_is_open() {
    let d = common::fixtures("live-skip");
    let text = std::fs::read_to_string(d.join("rec/measurements.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .current_dir(&d)
        .args(common::args_of(
            "track --mics rec/mics.toml --reference rec/ref.toml --input - --format csv \
             --sample-period-s 0.02 --skip-invalid",
        ))
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut stdin = child.stdin.take().unwrap();
    // The format line, the header and a few records, then a broken line and the next record.
    let garbage_line = 6;
    for l in &lines[..garbage_line - 1] {
        writeln!(stdin, "{l}").unwrap();
    }
    writeln!(stdin, "this is no record").unwrap();
    writeln!(stdin, "{}", lines[garbage_line - 1]).unwrap();
    stdin.flush().unwrap();
    // The input stays open: the warning must come now.
    let expected =
        format!("warning: <stdin>: --skip-invalid skipped line {garbage_line} (malformed)");
    let mut seen = Vec::new();
    let found = loop {
        match rx.recv_timeout(Duration::from_secs(30)) {
            Ok(line) => {
                let hit = line.starts_with(&expected);
                seen.push(line);
                if hit {
                    break true;
                }
            }
            Err(_) => break false,
        }
    };
    drop(stdin);
    let status = child.wait().unwrap();
    reader.join().unwrap();
    assert!(found, "no warning while the stream was open: {seen:?}");
    assert!(status.success());
    std::fs::remove_dir_all(&d).unwrap();
}
