//! Inputs of any size keep memory and time bounded: a TOML file (scenario, robot, errors,
//! plan) over 1 MiB is refused after reading 1 MiB of it; an input without line ends
//! (`/dev/zero`) is refused by every line reader at the line-length limit instead of being
//! read for ever; a long line is refused with its file, line and the limit. A rows CSV with a
//! UTF-8 byte-order mark is read like the other CSV inputs.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{args_of, fixtures};

/// Runs `args` in `dir`, killing it after `limit`: `None` when it did not end by then.
fn run_with_timeout(dir: &Path, args: &[String], limit: Duration) -> Option<(i32, String)> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run ultrapose");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
            return Some((status.code().unwrap_or(-1), stderr));
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every line reader, each given `/dev/zero` in turn.
#[cfg(unix)]
#[test]
fn an_input_without_line_ends_is_refused_by_every_line_reader() {
    let d = fixtures("zero");
    let track = "track --mics rec/mics.toml --reference rec/ref.toml --sample-period-s 0.02";
    let rows = "calibrate-robot rows --mics robot-rec/mics.toml --reference robot-rec/ref.toml \
                --plan plan.toml --out r.csv";
    let forms = [
        format!("{track} --input /dev/zero --format csv"),
        format!("{track} --input /dev/zero --format csv --skip-invalid"),
        format!("{track} --input /dev/zero --format jsonl --skip-invalid"),
        format!("{track} --input /dev/zero --format prototype"),
        format!("{track} --input /dev/zero --format prototype --skip-invalid"),
        format!("{track} --input rec/measurements.csv --joints /dev/zero"),
        "locate --mics {docs}/user-mics.toml --tof /dev/zero".into(),
        "calibrate-mics --data /dev/zero".into(),
        "noise fit --tof /dev/zero --geometry {docs}/noise-geometry.toml".into(),
        format!("{rows} --input /dev/zero --format csv --joints robot-rec/joints.csv"),
        format!("{rows} --input robot-rec/run.csv --joints /dev/zero"),
        "calibrate-robot solve --data /dev/zero".into(),
        // TOML files read whole stop at their size limit.
        "simulate /dev/zero".into(),
        "kinematics fk --robot /dev/zero --q 0,0,0".into(),
        "calibrate-robot simulate --plan /dev/zero --errors kp1".into(),
        "track --mics /dev/zero --input rec/measurements.csv --sample-period-s 0.02".into(),
    ];
    let mut wrong = Vec::new();
    for form in &forms {
        match run_with_timeout(&d, &args_of(form), Duration::from_secs(30)) {
            None => wrong.push(format!("{form}: still reading after 30 s")),
            Some((code, stderr)) => {
                if code != 1
                    || !stderr.contains("/dev/zero")
                    || !stderr.contains("longer than")
                    || stderr.contains("panicked")
                {
                    wrong.push(format!("{form}: status {code}: {stderr}"));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    std::fs::remove_dir_all(&d).unwrap();
}

/// A 2 GB scenario, robot, errors or plan file (sparse: it takes no disk) is refused with its
/// name, the position of the limit and the limit, promptly.
#[test]
fn a_huge_toml_file_is_refused_before_it_is_read_whole() {
    let d = common::temp_dir("huge-toml");
    let big = d.join("big.toml");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(2 << 30)
        .unwrap();
    let b = big.display().to_string();
    let forms = [
        format!("simulate {b}"),
        format!("montecarlo {b} --runs 2"),
        format!("kinematics fk --robot {b} --q 0,0,0"),
        format!("kinematics fk --errors {b} --q 0,0,0"),
        format!("calibrate-robot simulate --plan {b} --errors kp1"),
        format!("calibrate-robot solve --robot {b} --model dh --data {b}"),
    ];
    let mut wrong = Vec::new();
    for form in &forms {
        match run_with_timeout(&d, &args_of(form), Duration::from_secs(30)) {
            None => wrong.push(format!("{form}: still reading after 30 s")),
            Some((code, stderr)) => {
                let expected = format!(
                    "{b}:1:1048577: (file): longer than 1048576 bytes; accepted: files of at \
                     most 1048576 bytes"
                );
                if code != 1 || !stderr.contains(&expected) {
                    wrong.push(format!("{form}: status {code}: {stderr}"));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    std::fs::remove_dir_all(&d).unwrap();
}

/// A line longer than the limit is refused with the file, its line and the limit; with
/// `--skip-invalid` it is skipped and counted, and the lines after it are tracked.
#[test]
fn a_long_line_is_refused_with_its_line_and_the_limit() {
    let d = fixtures("long-line");
    let text = std::fs::read_to_string(d.join("rec/measurements.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let k = lines.len() / 2;
    lines[k] = format!("{},{}", lines[k], "9".repeat(5000));
    std::fs::write(d.join("long.csv"), lines.join("\n") + "\n").unwrap();
    let base = "track --mics rec/mics.toml --reference rec/ref.toml --input long.csv \
                --sample-period-s 0.02";
    let (code, stderr) =
        run_with_timeout(&d, &args_of(base), Duration::from_secs(60)).expect("track ends");
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains(&format!("long.csv:{}:", k + 1))
            && stderr.contains("line longer than 4096 bytes"),
        "{stderr}"
    );
    let (code, stderr) = run_with_timeout(
        &d,
        &args_of(&format!("{base} --skip-invalid")),
        Duration::from_secs(60),
    )
    .expect("track ends");
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("line_too_long"), "{stderr}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// `calibrate-robot solve --data` reads a rows CSV saved with a byte-order mark (a
/// spreadsheet's "CSV UTF-8") as it reads the same file without one.
#[test]
fn a_rows_file_with_a_byte_order_mark_is_solved() {
    let d = fixtures("rows-bom");
    let rows = std::fs::read(d.join("rows.csv")).unwrap();
    let mut bom = b"\xEF\xBB\xBF".to_vec();
    bom.extend_from_slice(&rows);
    std::fs::write(d.join("bom.csv"), bom).unwrap();
    let plain = common::run_in(&d, &args_of("calibrate-robot solve --data rows.csv --json"));
    let marked = common::run_in(&d, &args_of("calibrate-robot solve --data bom.csv --json"));
    assert!(
        plain.status.success(),
        "{}",
        String::from_utf8_lossy(&plain.stderr)
    );
    assert!(
        marked.status.success(),
        "{}",
        String::from_utf8_lossy(&marked.stderr)
    );
    assert_eq!(plain.stdout, marked.stdout);
    std::fs::remove_dir_all(&d).unwrap();
}
