//! Findings of the newcomer walkthrough about `ultrapose track`: `reference_stale` only when a
//! reference reading is overdue, a warning for a REF.toml sender that never appears, and for
//! a `--sample-period-s` that does not fit the data.

mod common;
use common::{temp_dir, ultrapose};

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const C: f64 = 343.2;
const MICS: &str = "sound_speed_m_per_s = 343.2\n\
    [[microphone]]\nname = \"A\"\nposition_m = [1.4, 0.2, 0.9]\n\
    [[microphone]]\nname = \"B\"\nposition_m = [0.5, 1.2, 1.0]\n\
    [[microphone]]\nname = \"C\"\nposition_m = [-0.3, 0.1, 1.1]\n\
    [[microphone]]\nname = \"D\"\nposition_m = [0.5, -0.8, 1.5]\n\
    [[microphone]]\nname = \"E\"\nposition_m = [0.6, 0.3, 1.8]\n";

fn mic_positions() -> Vec<Point3<f64>> {
    vec![
        Point3::new(1.4, 0.2, 0.9),
        Point3::new(0.5, 1.2, 1.0),
        Point3::new(-0.3, 0.1, 1.1),
        Point3::new(0.5, -0.8, 1.5),
        Point3::new(0.6, 0.3, 1.8),
    ]
}

/// A run of `n` samples of sender `S` every `period_s` on a slow circle, and a reading of
/// reference sender `R` (at (0.5, 0.2, 0)) 6 ms after every 25th sample (a 0.5 s period at
/// 0.02 s), as the prototype multiplexes them. Returns (mics.toml, run.csv, ref.toml with
/// sender `ref_name`).
fn installation(tag: &str, n: usize, period_s: f64, ref_name: &str) -> (String, String, String) {
    let dir = temp_dir(tag);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 1e-7).unwrap();
    let mics = mic_positions();
    let mut tofs = |p: Point3<f64>| -> String {
        mics.iter()
            .map(|m| format!("{:.10e}", (m - p).norm() / C + noise.sample(&mut rng)))
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut run = String::from("# ultrapose-measurements v1 tof_s\ntime_s,sender,A,B,C,D,E\n");
    for k in 0..n {
        let t = k as f64 * period_s;
        let w = 0.2 * std::f64::consts::PI * t;
        let p = Point3::new(0.5 + 0.1 * w.cos(), 0.2 + 0.1 * w.sin(), 0.1);
        run.push_str(&format!("{t:.4},S,{}\n", tofs(p)));
        if k % 25 == 0 {
            let r = tofs(Point3::new(0.5, 0.2, 0.0));
            run.push_str(&format!("{:.4},R,{r}\n", t + 0.006));
        }
    }
    let refs = format!(
        "period_s = 0.5\nn_r_pseudo_noise = 1e-14\n[[reference]]\nsender = \"{ref_name}\"\n\
         position_m = [0.5, 0.2, 0.0]\n"
    );
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    (
        write("mics.toml", MICS),
        write("run.csv", &run),
        write("ref.toml", &refs),
    )
}

struct Tracked {
    lines: Vec<serde_json::Value>,
    stderr: String,
    summary: serde_json::Value,
}

fn track(args: &[&str]) -> Tracked {
    let mut all = vec!["track"];
    all.extend_from_slice(args);
    let out = ultrapose(&all);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {stderr}");
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let summary_line = stderr
        .lines()
        .find(|l| l.starts_with("{\"summary\""))
        .unwrap_or_else(|| panic!("no summary in {stderr}"));
    let summary: serde_json::Value = serde_json::from_str(summary_line).unwrap();
    Tracked {
        lines,
        stderr,
        summary: summary["summary"].clone(),
    }
}

fn flags(line: &serde_json::Value) -> Vec<String> {
    line["flags"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn reference_stale_only_when_a_reading_is_overdue() {
    // The reference's first reading (t = 6 ms) comes after the first sample (t = 0): no
    // reading was due yet at the first line, so it is not stale.
    let (mics, run, refs) = installation("wt-stale", 150, 0.02, "R");
    let t = track(&["--mics", &mics, "--reference", &refs, "--input", &run]);
    assert_eq!(t.lines.len(), 150);
    for l in &t.lines {
        assert!(!flags(l).contains(&"reference_stale".into()), "{l}");
    }
    // A reference that never arrives: stale once more than two periods (1 s, plus the
    // sample period) have passed since the start, not before.
    let (mics, run, refs) = installation("wt-stale-never", 150, 0.02, "R2");
    let t = track(&["--mics", &mics, "--reference", &refs, "--input", &run]);
    for l in &t.lines {
        let time = l["time_s"].as_f64().unwrap();
        let stale = flags(l).contains(&"reference_stale".into());
        assert_eq!(stale, time > 1.02 + 1e-9, "{l}");
    }
}

fn warnings(summary: &serde_json::Value) -> Vec<String> {
    // Left out when there are none.
    summary["warnings"]
        .as_array()
        .map_or(&[][..], |a| a.as_slice())
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn a_reference_sender_that_never_appears_is_reported() {
    // REF.toml says R2, the input says R.
    let (mics, run, refs) = installation("wt-ref-unseen", 100, 0.02, "R2");
    let t = track(&[
        "--mics",
        &mics,
        "--reference",
        &refs,
        "--input",
        &run,
        "--compensate",
    ]);
    let w = warnings(&t.summary);
    let expected =
        format!("{refs}: reference sender \"R2\" never appears in {run} (senders seen: S, R)");
    assert!(w.iter().any(|x| x.starts_with(&expected)), "{w:?}");
    assert!(
        w.iter()
            .any(|x| x.starts_with("--compensate had nothing to work with")),
        "{w:?}"
    );
    for x in &w {
        assert!(
            t.stderr.contains(&format!("warning: {x}\n")),
            "{}",
            t.stderr
        );
    }
    assert_eq!(t.summary["reference_samples"], 0);
    // The right name: no warning.
    let (mics, run, refs) = installation("wt-ref-seen", 100, 0.02, "R");
    let t = track(&["--mics", &mics, "--reference", &refs, "--input", &run]);
    assert_eq!(warnings(&t.summary), Vec::<String>::new());
    assert!(!t.stderr.contains("warning"), "{}", t.stderr);
}

#[test]
fn a_sample_period_that_does_not_fit_the_data_is_reported() {
    let (mics, run, refs) = installation("wt-period", 200, 0.02, "R");
    let base = ["--mics", &mics, "--reference", &refs, "--input", &run];
    // Longer than the data's: 3 of every 5 samples do not advance by half a period.
    let mut args = base.to_vec();
    args.extend(["--sample-period-s", "0.05", "--skip-invalid"]);
    let t = track(&args);
    let skipped = t.summary["skipped_not_advancing"].as_u64().unwrap();
    assert!(skipped > 100, "{}", t.summary);
    assert_eq!(t.summary["median_time_step_s"].as_f64(), Some(0.02));
    let w = warnings(&t.summary);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains(&format!("{skipped} of 200 samples"))
            && w[0].contains(
                "--sample-period-s 0.05 s is longer than the data's typical time step 0.02 s"
            )
            && w[0].ends_with("pass --sample-period-s 0.02"),
        "{w:?}"
    );
    assert!(
        t.stderr.contains(&format!("warning: {}\n", w[0])),
        "{}",
        t.stderr
    );
    // Without --skip-invalid the error says the same.
    let mut args = vec!["track"];
    args.extend(base);
    args.extend(["--sample-period-s", "0.05"]);
    let out = ultrapose(&args);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && e.contains("time 0.02 s is 0.02 s after the previous sample of the moving sender")
            && e.contains("with --sample-period-s 0.05 s")
            && e.contains("give the data's sample period (--sample-period-s 0.02)"),
        "{e}"
    );
    // Shorter than the data's: three ticks bridged per sample.
    let mut args = base.to_vec();
    args.extend(["--sample-period-s", "0.005"]);
    let t = track(&args);
    let w = warnings(&t.summary);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains(
            "--sample-period-s 0.005 s is shorter than the data's typical time step 0.02 s"
        ) && w[0].ends_with("pass --sample-period-s 0.02"),
        "{w:?}"
    );
    // The right period: no warning.
    let t = track(&base);
    assert_eq!(warnings(&t.summary), Vec::<String>::new());
}
