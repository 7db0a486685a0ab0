//! One spelling per flag: quantities carry their unit (`--dwell-s`, `--initial-guess-m`), the
//! input file is `--input`; the older spellings still work as hidden aliases.

mod common;

use common::{repo, ultrapose};

fn help(args: &[&str]) -> String {
    let o = ultrapose(args);
    assert!(o.status.success());
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn new_spellings_are_shown_and_old_ones_are_hidden_aliases() {
    for (cmd, shown, hidden) in [
        (&["locate", "--help"][..], "--input <TOF.csv>", "--tof "),
        (
            &["calibrate-mics", "--help"][..],
            "--tof-std-s <S>",
            "--tof-std ",
        ),
        (
            &["calibrate-robot", "plan", "--help"][..],
            "--dwell-s <DWELL>",
            "--dwell ",
        ),
        (
            &["calibrate-robot", "solve", "--help"][..],
            "--input <ROWS.csv>",
            "--data ",
        ),
        (
            &["noise", "fit", "--help"][..],
            "--input <RECORDING.csv>",
            "--tof ",
        ),
        (
            &["design", "--help"][..],
            "--sample-period-s",
            "--sample-rate-hz",
        ),
    ] {
        let h = help(cmd);
        assert!(h.contains(shown), "{cmd:?}: {h}");
        assert!(!h.contains(hidden), "{cmd:?}: {h}");
    }
    // The old spelling gives the same result as the new.
    let tof = repo().join("docs/examples/tof.csv");
    let mics = repo().join("docs/examples/user-mics.toml");
    let (tof, mics) = (tof.to_str().unwrap(), mics.to_str().unwrap());
    let a = ultrapose(&["locate", "--mics", mics, "--input", tof]);
    let b = ultrapose(&["locate", "--mics", mics, "--tof", tof]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn design_takes_the_sample_period_or_the_older_rate() {
    let by_period = ultrapose(&["design", "--sample-period-s", "0.01", "--json"]);
    let by_rate = ultrapose(&["design", "--sample-rate-hz", "100", "--json"]);
    assert!(by_period.status.success());
    assert_eq!(by_period.stdout, by_rate.stdout);
    let v: serde_json::Value = serde_json::from_slice(&by_period.stdout).unwrap();
    assert_eq!(v["sample_rate_hz"].as_f64(), Some(100.0));
    let o = ultrapose(&["design", "--sample-period-s", "0"]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("--sample-period-s 0 is outside the accepted range [0.001, 1] s"),
        "{e}"
    );
    // Both at once: refused as a usage error.
    let o = ultrapose(&[
        "design",
        "--sample-period-s",
        "0.02",
        "--sample-rate-hz",
        "50",
    ]);
    assert_eq!(o.status.code(), Some(2));
}
