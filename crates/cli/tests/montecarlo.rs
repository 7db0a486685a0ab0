//! End-to-end tests of `ultrapose montecarlo`: thread-count independence and exact merging.

mod common;
use common::{json, ultrapose};

#[test]
fn shards_merge_into_the_single_process_result() {
    let dir = std::env::temp_dir().join(format!("ultrapose-cli-mc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A noisy preset: every run differs, so the merge must reproduce each float exactly
    // (serde_json's float_roundtrip; the default parser can be off in the last bit).
    let common = [
        "montecarlo",
        "--preset",
        "tc1-kp1-nc1-compensated",
        "--runs",
        "7",
        "--json",
    ];
    let one = json(&[&common[..], &["--threads", "1"]].concat());
    let two = json(&[&common[..], &["--threads", "2"]].concat());
    assert_eq!(one, two);
    let mut files = Vec::new();
    for i in 1..=3 {
        let f = dir.join(format!("s{i}.json"));
        let shard = format!("{i}/3");
        json(
            &[
                &common[..],
                &["--shard", &shard, "--out", f.to_str().unwrap()],
            ]
            .concat(),
        );
        files.push(f);
    }
    let names: Vec<&str> = files.iter().map(|f| f.to_str().unwrap()).collect();
    let merged = json(&[&["montecarlo", "merge", "--json"][..], &names].concat());
    assert_eq!(merged["metrics"], one["metrics"]);
    // A missing shard is refused with the runs that are missing.
    let out = ultrapose(&["montecarlo", "merge", names[0], names[2]]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn noisy_sweeps_vary_over_seeds_and_not_over_threads() {
    let common = [
        "montecarlo",
        "--preset",
        "tc1-kp1-nc1",
        "--runs",
        "4",
        "--json",
    ];
    let one = json(&[&common[..], &["--threads", "1"]].concat());
    let two = json(&[&common[..], &["--threads", "2"]].concat());
    assert_eq!(one["metrics"], two["metrics"]);
    let m = one["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "estimation_error_after_settle_mm.std.y")
        .unwrap();
    assert!(m["std"].as_f64().unwrap() > 0.0, "runs should differ: {m}");
    assert!(m["ci95_low"].as_f64().unwrap() < m["mean"].as_f64().unwrap());
}

#[test]
fn bad_arguments_are_refused() {
    for args in [
        vec!["montecarlo", "--preset", "tc1-kp1", "--runs", "0"],
        vec!["montecarlo", "--preset", "tc1-kp1", "--shard", "4/3"],
        vec!["montecarlo", "--preset", "tc1-kp1", "--threads", "0"],
    ] {
        let out = ultrapose(&args);
        assert!(!out.status.success(), "{args:?}");
        assert!(!String::from_utf8_lossy(&out.stderr).is_empty());
    }
}
