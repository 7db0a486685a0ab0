//! `ultrapose sweep` with what a sweep depends on beyond its own file: files the base
//! scenario refers to (an edited one makes the old pieces foreign: the rerun refuses them),
//! the thread count (the report's bytes do not depend on it), an open-loop preset as the
//! base; and the skip path of the Slurm test (`.ci/slurm-test`).

use std::path::Path;
use std::process::Command;

mod common;

use common::{TempDir, files, run_with_env, ultrapose_with_env as ultrapose};

/// Runs the binary with the environment `env` added, asserts success and returns stderr.
fn ok(args: &[&str], env: &[(&str, &str)]) -> String {
    run_with_env(args, env).1
}

#[test]
fn an_edited_waypoint_file_makes_the_finished_pieces_foreign_and_the_rerun_refuses_them() {
    let d = TempDir::new("sweep-referenced");
    std::fs::write(
        d.join("path.csv"),
        "t_s,x_m,y_m,z_m\n0,0.5,0.149,0\n1,0.5,0.2,0\n2,0.45,0.2,0.05\n",
    )
    .unwrap();
    std::fs::write(
        d.join("base.toml"),
        "duration_s = 2.5\n[trajectory]\nkind = \"waypoints\"\nfile = \"path.csv\"\n",
    )
    .unwrap();
    let sweep = d.join("s.toml");
    std::fs::write(
        &sweep,
        "scenario = \"base.toml\"\nseeds = 1\nmetrics = [\"tracking_error_mm.max.y\"]\n\
         [[axis]]\nfield = \"controller.bandwidth_hz\"\nvalues = [1.0, 2.0]\n",
    )
    .unwrap();
    let out = d.join("out");
    let (s, o) = (sweep.to_str().unwrap(), out.to_str().unwrap());
    ok(&["sweep", s, "--out", o], &[]);
    // Unchanged: the rerun keeps both pieces.
    let e = ok(&["sweep", s, "--out", o], &[]);
    assert!(e.contains("2 of 2 pieces already done"), "{e}");
    // One waypoint moved: the sweep file and the base scenario are unchanged, the pieces
    // were computed with the old path and are refused, naming the file and what to do.
    std::fs::write(
        d.join("path.csv"),
        "t_s,x_m,y_m,z_m\n0,0.5,0.149,0\n1,0.5,0.2,0\n2,0.46,0.2,0.05\n",
    )
    .unwrap();
    for args in [vec!["sweep", s, "--out", o], vec!["sweep", "merge", s, o]] {
        let r = ultrapose(&args, &[]);
        assert!(!r.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&r.stderr);
        assert!(
            e.contains("p00000-s0-1.json: belongs to another sweep")
                && e.contains("a file its scenarios refer to changed"),
            "{args:?}: {e}"
        );
    }
    // In a new directory the sweep runs with the new file.
    ok(&["sweep", s, "--out", d.join("new").to_str().unwrap()], &[]);
}

#[test]
fn the_report_is_the_same_bytes_for_1_and_2_threads_and_for_shards() {
    // 6 points x 2 seeds: parallel across points and seeds.
    let d = TempDir::new("sweep-threads");
    let sweep = d.join("s.toml");
    std::fs::write(
        &sweep,
        "name = \"t\"\npreset = \"tc1-kp1-nc1\"\nseeds = 2\n\
         metrics = [\"tracking_error_mm.rms.y\"]\n[set]\nduration_s = 1.0\n[[axis]]\n\
         field = \"sensor.turbulence_std_at_1m_s\"\nvalues = [0.1e-6, 0.2e-6, 0.4e-6]\n[[axis]]\n\
         field = \"sensor.compensated\"\nvalues = [false, true]\n",
    )
    .unwrap();
    let s = sweep.to_str().unwrap();
    let run = |name: &str, threads: &str| {
        let out = d.join(name);
        ok(
            &["sweep", s, "--out", out.to_str().unwrap()],
            &[("RAYON_NUM_THREADS", threads)],
        );
        (files(&out.join("report")), files(&out.join("shards")))
    };
    let one = run("one", "1");
    let two = run("two", "2");
    assert_eq!(one, two);
    let shards = d.join("shards");
    for i in 1..=2 {
        ok(
            &[
                "sweep",
                s,
                "--shard",
                &format!("{i}/2"),
                "--out",
                shards.to_str().unwrap(),
            ],
            &[("RAYON_NUM_THREADS", "2")],
        );
    }
    ok(&["sweep", "merge", s, shards.to_str().unwrap()], &[]);
    assert_eq!(files(&shards.join("report")), one.0);
}

#[test]
fn an_open_loop_preset_sweeps_with_its_metrics() {
    let d = TempDir::new("sweep-open-loop");
    let sweep = d.join("s.toml");
    std::fs::write(
        &sweep,
        "preset = \"ekf-tc1-kp1-nc1\"\nseeds = 1\n\
         metrics = [\"estimation_error_mm.std.y\", \"compensated_estimation_error_mm.std.y\"]\n\
         [set]\nduration_s = 3.0\n[[axis]]\nfield = \"sensor.turbulence_std_at_1m_s\"\n\
         values = [0.2e-6, 0.4e-6]\n",
    )
    .unwrap();
    let out = d.join("out");
    let e = ok(
        &[
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(e.contains("grid 2 = 2 points x 1 seeds = 2 runs"), "{e}");
    let csv = std::fs::read_to_string(out.join("report/results.csv")).unwrap();
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .contains("compensated_estimation_error_mm.std.y"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 3, "{csv}");
    // A closed-loop metric: a located error naming the metrics that apply.
    std::fs::write(
        &sweep,
        "preset = \"ekf-tc1-kp1-nc1\"\nseeds = 1\nmetrics = [\"tracking_error_mm.rms.y\"]\n\
         [[axis]]\nfield = \"duration_s\"\nvalues = [3.0, 4.0]\n",
    )
    .unwrap();
    let r = ultrapose(
        &[
            "sweep",
            sweep.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains(&format!(
            "{}:3:12: metrics[0]: \"tracking_error_mm.rms.y\" is a metric of a closed-loop run",
            sweep.display()
        )) && e.contains("estimation_error_mm, compensated_estimation_error_mm"),
        "{e}"
    );
}

#[test]
fn the_slurm_test_skips_with_exit_77_where_slurm_cannot_be_installed() {
    // A PATH with the shell tools the script needs but no Slurm, munge or apt-get: the
    // skip path, whoever runs this (root or not). Nothing is installed or started.
    let d = TempDir::new("slurm-skip");
    let bin = d.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    for tool in [
        "bash", "dirname", "basename", "date", "id", "mktemp", "rm", "cat", "chmod",
    ] {
        let found = ["/usr/bin", "/bin"]
            .iter()
            .map(|p| Path::new(p).join(tool))
            .find(|p| p.exists())
            .unwrap_or_else(|| panic!("no {tool} in /usr/bin or /bin"));
        std::os::unix::fs::symlink(found, bin.join(tool)).unwrap();
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.ci/slurm-test");
    let out = Command::new(bin.join("bash"))
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_ultrapose"))
        .env_clear()
        .env("PATH", &bin)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(77), "{e}");
    assert!(
        e.contains("slurm test: SKIPPED: slurm-wlm and munge are not installed"),
        "{e}"
    );
}
