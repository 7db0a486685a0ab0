//! `ultrapose sweep`: the grid is printed before running, finished pieces are kept and
//! skipped on a rerun, shards merge into the one-process report byte for byte, pieces of
//! another sweep are refused, errors are located, and the Slurm script is complete.

mod common;

use common::{files, run, temp_dir, ultrapose};

const SWEEP: &str = "name = \"t\"\npreset = \"tc1-kp1-nc1\"\nseeds = 3\n\
    metrics = [\"tracking_error_mm.rms.y\"]\n[set]\nduration_s = 1.0\n[[axis]]\n\
    field = \"sensor.turbulence_std_at_1m_s\"\nvalues = [0.2e-6, 0.4e-6]\n[[axis]]\n\
    field = \"sensor.compensated\"\nvalues = [false, true]\n";

#[test]
fn a_rerun_keeps_finished_pieces_and_recomputes_only_the_missing_ones() {
    let d = temp_dir("sweep-resume");
    let sweep = d.join("s.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let out = d.join("out");
    let (s, o) = (sweep.to_str().unwrap(), out.to_str().unwrap());
    let (stdout, stderr) = run(&["sweep", s, "--out", o]);
    assert!(
        stderr.contains("sweep t: grid 2 x 2 = 4 points x 3 seeds = 12 runs"),
        "{stderr}"
    );
    assert_eq!(stdout.lines().count(), 5, "{stdout}");
    let report = files(&out.join("report"));
    let names: Vec<&str> = report.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(
        names,
        ["index.html", "metric-1.svg", "results.csv", "results.json"]
    );
    // One piece removed, one marked: the rerun recomputes the removed one only.
    let shards = out.join("shards");
    std::fs::remove_file(shards.join("p00002-s0-3.json")).unwrap();
    let kept = shards.join("p00001-s0-3.json");
    let before = std::fs::metadata(&kept).unwrap().modified().unwrap();
    let (_, stderr) = run(&["sweep", s, "--out", o]);
    assert!(stderr.contains("3 of 4 pieces already done"), "{stderr}");
    assert_eq!(
        std::fs::metadata(&kept).unwrap().modified().unwrap(),
        before
    );
    assert!(shards.join("p00002-s0-3.json").exists());
    assert_eq!(files(&out.join("report")), report);
}

#[test]
fn shards_in_separate_directories_merge_into_the_one_process_report_byte_for_byte() {
    let d = temp_dir("sweep-shards");
    let sweep = d.join("s.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let s = sweep.to_str().unwrap();
    let one = d.join("one");
    run(&["sweep", s, "--out", one.to_str().unwrap()]);
    let mut dirs = Vec::new();
    for i in 1..=3 {
        let dir = d.join(format!("node{i}"));
        let (_, stderr) = run(&[
            "sweep",
            s,
            "--shard",
            &format!("{i}/3"),
            "--threads",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(stderr.contains(&format!("shard {i}/3 done")), "{stderr}");
        assert!(!dir.join("report").exists());
        dirs.push(dir.to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let mut args = vec!["sweep", "merge", s];
    args.extend(dirs.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    run(&args);
    assert_eq!(files(&merged.join("report")), files(&one.join("report")));
    // A shard missing: the merge names the point.
    let out = ultrapose(&["sweep", "merge", s, &dirs[0], &dirs[2]]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("merge: point") && e.contains("missing"), "{e}");
}

#[test]
fn pieces_of_another_sweep_are_refused_on_a_rerun_and_on_merge() {
    let d = temp_dir("sweep-foreign");
    let sweep = d.join("s.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let out = d.join("out");
    let (s, o) = (sweep.to_str().unwrap(), out.to_str().unwrap());
    run(&["sweep", s, "--shard", "1/4", "--out", o]);
    // The sweep file changed (one value): its hash differs, the old pieces are refused.
    std::fs::write(&sweep, SWEEP.replace("0.4e-6", "0.5e-6")).unwrap();
    for args in [vec!["sweep", s, "--out", o], vec!["sweep", "merge", s, o]] {
        let r = ultrapose(&args);
        assert!(!r.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&r.stderr);
        assert!(
            e.contains("p00000-s0-3.json: belongs to another sweep"),
            "{args:?}: {e}"
        );
    }
}

#[test]
fn errors_in_the_sweep_file_are_located() {
    let d = temp_dir("sweep-errors");
    let sweep = d.join("s.toml");
    std::fs::write(
        &sweep,
        SWEEP.replace("sensor.compensated", "sensor.compensate"),
    )
    .unwrap();
    let r = ultrapose(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        d.join("o").to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains(&format!(
            "{}:11:9: axis[1].field: sensor.compensate:",
            sweep.display()
        )) && e.contains("did you mean \"compensated\"?"),
        "{e}"
    );
}

#[test]
fn the_slurm_script_submits_the_array_and_the_merge_after_it() {
    let d = temp_dir("sweep-slurm");
    let sweep = d.join("s.toml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let out = d.join("o");
    let (script, _) = run(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--slurm-script",
        "--slurm-tasks",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(script.starts_with("#!/bin/bash\n"), "{script}");
    assert!(script.contains("--array=1-5"), "{script}");
    assert!(
        script.contains("--shard \\${SLURM_ARRAY_TASK_ID}/5"),
        "{script}"
    );
    assert!(script.contains("--dependency=afterok:$array"), "{script}");
    assert!(
        script.contains(&format!(
            "sweep merge '{}' '{}'",
            sweep.display(),
            out.display()
        )),
        "{script}"
    );
    assert!(!out.exists(), "the script is printed, nothing is run");
}
