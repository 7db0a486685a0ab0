//! `locate` streams: fixes reach the output while the TOF file is still being read (memory
//! stays bounded for a file of any size), and a warning repeated for every row is shown for
//! the first few rows, then counted.

mod common;

use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use common::repo;

/// The header and the one data row of `docs/examples/tof.csv`.
fn header_and_row() -> (String, String) {
    let text = std::fs::read_to_string(repo().join("docs/examples/tof.csv")).unwrap();
    let mut data = text.lines().filter(|l| !l.starts_with('#'));
    (
        data.next().unwrap().to_string(),
        data.next().unwrap().to_string(),
    )
}

fn mics() -> String {
    repo()
        .join("docs/examples/user-mics.toml")
        .display()
        .to_string()
}

#[test]
fn a_warning_for_every_row_is_shown_for_the_first_ten() {
    let d = common::temp_dir("locate-many-warnings");
    let (header, row) = header_and_row();
    let mut text = format!("{header}\n{row}\n");
    for i in 1..=500 {
        text += &format!("{i}.5,,,,\n");
    }
    std::fs::write(d.join("t.csv"), text).unwrap();
    let out = common::ultrapose(&[
        "locate",
        "--mics",
        &mics(),
        "--tof",
        d.join("t.csv").to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches(": no fix: ").count(), 10, "{stderr}");
    assert!(
        stderr.contains("t.csv: 490 more rows without a fix not shown (the first 10 are above)"),
        "{stderr}"
    );
    // Every row is still in the output, with its status.
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).lines().count(),
        1 + 501
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[cfg(unix)]
#[test]
fn fixes_are_written_while_the_input_is_still_open() {
    let (header, row) = header_and_row();
    let mut child = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .args(["locate", "--mics", &mics(), "--tof", "/dev/stdin"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        loop {
            match stdout.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    if tx.send(n).is_err() {
                        break;
                    }
                }
            }
        }
    });
    let mut stdin = child.stdin.take().unwrap();
    writeln!(stdin, "{header}").unwrap();
    // Some hundred kilobytes of fixes: more than any output buffer holds.
    let cells = row.split_once(',').unwrap().1;
    for i in 0..2000 {
        writeln!(stdin, "{i},{cells}").unwrap();
    }
    stdin.flush().unwrap();
    // The input is still open: fixes must arrive now.
    let got = rx.recv_timeout(Duration::from_secs(30));
    drop(stdin);
    let status = child.wait().unwrap();
    reader.join().unwrap();
    assert!(got.is_ok(), "no fix written before the input closed");
    assert!(status.success());
}
