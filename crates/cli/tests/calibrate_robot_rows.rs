//! End-to-end tests of `ultrapose calibrate-robot rows`: a recorded calibration run (readings
//! and joint log, generated here from the KP1 arm on the example installation with echoes,
//! a blocked microphone, counter slips and a biased microphone) to the rows that `solve` turns
//! into p1..p6.

mod common;
use common::{json, temp_dir, ultrapose};

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use ultrapose_kinematics::{KinematicErrorParams, Puma600};

fn example(name: &str) -> String {
    format!("{}/../../docs/examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The example installation (docs/examples/user-mics.toml): microphones, n_r, n_grad, its
/// reference point; the reference sender of user-ref.toml.
struct Installation {
    mics: Vec<Point3<f64>>,
    reference: Point3<f64>,
    n_r: f64,
    n_grad: f64,
    atmosphere_reference: Point3<f64>,
}

fn installation() -> Installation {
    Installation {
        mics: vec![
            Point3::new(1.5, 0.2, 0.8),
            Point3::new(0.5, 1.3, 0.9),
            Point3::new(-0.4, 0.1, 1.0),
            Point3::new(0.5, -0.9, 1.6),
        ],
        reference: Point3::new(0.5, 0.2, 0.0),
        n_r: 0.0028978971243377215,
        n_grad: 3e-6,
        atmosphere_reference: Point3::new(0.5, 0.2, 0.0),
    }
}

impl Installation {
    /// (7.6), no hardware delay (the example's is 0).
    fn tof(&self, s: &Point3<f64>, m: &Point3<f64>) -> f64 {
        (m - s).norm()
            * (self.n_r + 0.5 * (m.z + s.z - 2.0 * self.atmosphere_reference.z) * self.n_grad)
    }
}

/// Faults of a generated run.
#[derive(Default, Clone, Copy)]
struct Faults {
    /// Counter readings (10 MHz, 16 bit) with this share of +-1, +2 carrier slips.
    counts_slip_share: Option<f64>,
    /// A TOF offset of microphone `.0`, s, during stand-still `.1`.
    biased: Option<(usize, usize, f64)>,
    /// The offset of `biased` in every stand-still, not only in stand-still `.1`.
    biased_in_all: bool,
}

/// Writes joints.csv and run.csv of the plan's execution (dwell `dwell` s, moves of `move_s`
/// s) on the KP1 arm: white noise 0.1 us plus a slowly varying 0.1 us per channel, 1 % echoes
/// 137.3 us late (5.5 carrier periods; a slip-corrected echo near a multiple of the period
/// would pass the gate, see the command's docs), microphone M2 blocked during stand-still 3,
/// the reference R1 at 2 Hz.
fn write_run(
    dir: &Path,
    poses: &[[f64; 3]],
    dwell: f64,
    move_s: f64,
    inst: &Installation,
    faults: Faults,
) -> (PathBuf, PathBuf) {
    let truth = Puma600::nominal().with_errors(&KinematicErrorParams::kp1());
    let mut rng = ChaCha20Rng::seed_from_u64(11);
    // The slips draw from their own stream: the TOF and counter runs share the noise.
    let mut slip_rng = ChaCha20Rng::seed_from_u64(12);
    let m = inst.mics.len();
    let ts = 0.02;
    let a = (-ts / 5.0f64).exp();
    let mut slow = vec![0.0; m];
    let names: Vec<String> = (1..=m).map(|i| format!("M{i}")).collect();
    let kind = if faults.counts_slip_share.is_some() {
        "counts"
    } else {
        "tof_s"
    };
    let mut joints = String::from("time_s,q1_rad,q2_rad,q3_rad\n");
    let mut run = format!(
        "# ultrapose-measurements v1 {kind}\ntime_s,sender,{}\n",
        names.join(",")
    );
    let period = dwell + move_s;
    let steps = ((poses.len() as f64 * period - move_s) / ts).round() as usize;
    let value = |tof: f64, rng: &mut ChaCha20Rng| -> String {
        match faults.counts_slip_share {
            None => format!("{tof:?}"),
            Some(share) => {
                let mut c = (tof * 1e7).floor() as i64;
                if rng.random::<f64>() < share {
                    c += [-250, 250, 500][rng.random_range(0..3)];
                }
                c.rem_euclid(65536).to_string()
            }
        }
    };
    for step in 0..=steps {
        let t = step as f64 * ts;
        let k = ((t / period) as usize).min(poses.len() - 1);
        let tin = t - k as f64 * period;
        let q = if tin <= dwell || k + 1 == poses.len() {
            Vector3::from(poses[k])
        } else {
            let f = (tin - dwell) / move_s;
            Vector3::from(poses[k]) * (1.0 - f) + Vector3::from(poses[k + 1]) * f
        };
        let s = truth.forward(&q);
        let _ = writeln!(joints, "{t:.4},{:.12},{:.12},{:.12}", q[0], q[1], q[2]);
        let mut cells = Vec::with_capacity(m);
        for (i, mic) in inst.mics.iter().enumerate() {
            let w: f64 = StandardNormal.sample(&mut rng);
            slow[i] = a * slow[i] + (1.0 - a * a).sqrt() * 0.1e-6 * w;
            let w: f64 = StandardNormal.sample(&mut rng);
            let mut tof = inst.tof(&s, mic) + slow[i] + 0.1e-6 * w;
            if rng.random::<f64>() < 0.01 {
                tof += 137.3e-6;
            }
            if let Some((mi, ki, off)) = faults.biased
                && mi == i
                && (ki == k || faults.biased_in_all)
            {
                tof += off;
            }
            let blocked = k == 3 && i == 1;
            cells.push(if blocked {
                String::new()
            } else {
                value(tof, &mut slip_rng)
            });
        }
        let _ = writeln!(run, "{t:.4},S,{}", cells.join(","));
        if step % 25 == 1 {
            let tr = t + 0.0062;
            let cells: Vec<String> = inst
                .mics
                .iter()
                .enumerate()
                .map(|(i, mic)| {
                    let w: f64 = StandardNormal.sample(&mut rng);
                    value(
                        inst.tof(&inst.reference, mic) + 0.6 * slow[i] + 0.1e-6 * w,
                        &mut slip_rng,
                    )
                })
                .collect();
            let _ = writeln!(run, "{tr:.4},R1,{}", cells.join(","));
        }
    }
    let (jp, rp) = (dir.join("joints.csv"), dir.join("run.csv"));
    std::fs::write(&jp, joints).unwrap();
    std::fs::write(&rp, run).unwrap();
    (jp, rp)
}

/// A plan of `n` poses on the example installation, and its poses.
fn plan(dir: &Path, n: usize, dwell: f64) -> (PathBuf, Vec<[f64; 3]>) {
    let path = dir.join("plan.toml");
    let p = json(&[
        "calibrate-robot",
        "plan",
        "--mics",
        &example("user-mics.toml"),
        "--reference",
        &example("user-ref.toml"),
        "--poses",
        &n.to_string(),
        "--dwell",
        &dwell.to_string(),
        "--move",
        "4",
        "--out",
        path.to_str().unwrap(),
        "--json",
    ]);
    let poses = p["plan"]["poses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| std::array::from_fn(|j| q[j].as_f64().unwrap()))
        .collect();
    (path, poses)
}

fn rows(
    dir: &Path,
    joints: &Path,
    run: &Path,
    plan: Option<&Path>,
    extra: &[&str],
) -> serde_json::Value {
    let mics = example("user-mics.toml");
    let refs = example("user-ref.toml");
    let out = dir.join("rows.csv");
    let mut args = vec![
        "calibrate-robot",
        "rows",
        "--mics",
        &mics,
        "--reference",
        &refs,
        "--input",
        run.to_str().unwrap(),
        "--joints",
        joints.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ];
    if let Some(p) = plan {
        args.extend(["--plan", p.to_str().unwrap()]);
    }
    args.extend_from_slice(extra);
    json(&args)
}

/// KP1 from the solve of the rows, each p within 4 sd of the truth.
fn assert_solves_kp1(rows_csv: &Path) -> serde_json::Value {
    let solved = json(&[
        "calibrate-robot",
        "solve",
        "--data",
        rows_csv.to_str().unwrap(),
        "--json",
    ]);
    let truth = KinematicErrorParams::kp1().as_array();
    for (i, p) in solved["parameters"].as_array().unwrap().iter().enumerate() {
        let (e, sd) = (p["estimate"].as_f64().unwrap(), p["std"].as_f64().unwrap());
        assert!(
            (e - truth[i]).abs() < 4.0 * sd,
            "p{}: {e} vs {} (sd {sd}): {solved}",
            i + 1,
            truth[i]
        );
    }
    solved
}

#[test]
fn a_recorded_run_becomes_rows_that_solve_recovers_kp1() {
    let dir = temp_dir("rows-tof");
    let (plan_path, poses) = plan(&dir, 10, 20.0);
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &installation(), Faults::default());
    let s = rows(&dir, &joints, &run, Some(&plan_path), &[]);
    assert_eq!(s["rows"].as_u64(), Some(10), "{s}");
    // The one warning: stand-still 3 rests on three microphones (M2 blocked).
    let warnings = s["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{s}");
    assert!(
        warnings[0]
            .as_str()
            .unwrap()
            .starts_with("stand-stills 3 (without M2) are fixed from 3 microphones"),
        "{s}"
    );
    for (k, st) in s["stand_stills"].as_array().unwrap().iter().enumerate() {
        assert_eq!(st["plan_pose"].as_u64(), Some(k as u64), "{st}");
        assert_eq!(st["status"], "row");
        // 18 s windows at 50 Hz: 900 readings, about 1 % echoes left out.
        for (i, (n, r)) in st["readings"]
            .as_array()
            .unwrap()
            .iter()
            .zip(st["rejected"].as_array().unwrap())
            .enumerate()
        {
            let (n, r) = (n.as_u64().unwrap(), r.as_u64().unwrap());
            if k == 3 && i == 1 {
                assert_eq!((n, r), (0, 0), "blocked M2: {st}");
            } else {
                assert!(n + r >= 899 && n + r <= 901 && r <= 25, "{st}");
            }
        }
    }
    let solved = assert_solves_kp1(&dir.join("rows.csv"));
    assert_eq!(solved["status"], "ok", "{solved}");
}

#[test]
fn counter_readings_with_carrier_slips_give_the_same_rows() {
    let dir = temp_dir("rows-counts");
    let (_, poses) = plan(&dir, 8, 20.0);
    let inst = installation();
    let (tof_dir, counts_dir) = (dir.join("tof"), dir.join("counts"));
    std::fs::create_dir_all(&tof_dir).unwrap();
    std::fs::create_dir_all(&counts_dir).unwrap();
    let (joints, run) = write_run(&tof_dir, &poses, 20.0, 4.0, &inst, Faults::default());
    let tof = rows(&tof_dir, &joints, &run, None, &[]);
    let faults = Faults {
        counts_slip_share: Some(0.03),
        ..Faults::default()
    };
    let (joints, run) = write_run(&counts_dir, &poses, 20.0, 4.0, &inst, faults);
    let counts = rows(&counts_dir, &joints, &run, None, &[]);
    assert_eq!(counts["rows"].as_u64(), Some(8), "{counts}");
    for (a, b) in tof["stand_stills"]
        .as_array()
        .unwrap()
        .iter()
        .zip(counts["stand_stills"].as_array().unwrap())
    {
        let slips: u64 = b["carrier_slips"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert!(slips > 50, "{b}");
        for j in 0..3 {
            let d = a["position_m"][j].as_f64().unwrap() - b["position_m"][j].as_f64().unwrap();
            // The 0.1 us counter tick averages out to well below the dwell's sd.
            assert!(d.abs() < 5e-6, "{a} vs {b}");
        }
    }
    assert_solves_kp1(&counts_dir.join("rows.csv"));
}

/// The prototype's two counter files (App. E: `%7u` columns, sample k at k x 0.02 s) of a
/// counter run written by [`write_run`]: a missing reading becomes 65535 (a receiver that
/// heard nothing), the reference file repeats the latest 2 Hz reading at every sample.
fn prototype_files(dir: &Path, run: &Path) -> (PathBuf, PathBuf) {
    let text = std::fs::read_to_string(run).unwrap();
    let records: Vec<Vec<&str>> = text
        .lines()
        .skip(2)
        .map(|l| l.split(',').collect())
        .collect();
    let line = |cells: &[&str]| -> String {
        cells
            .iter()
            .map(|c| format!("{:>7}", if c.is_empty() { "65535" } else { c }))
            .collect::<String>()
            + "\n"
    };
    let (mut s1, mut s2) = (String::new(), String::new());
    let mut latest: Option<String> = None;
    for r in &records {
        if r[1] == "R1" {
            latest = Some(line(&r[2..]));
            continue;
        }
        s1.push_str(&line(&r[2..]));
        s2.push_str(latest.as_deref().unwrap_or(&line(&r[2..])));
    }
    let (p1, p2) = (dir.join("s1.dat"), dir.join("s2.dat"));
    std::fs::write(&p1, s1).unwrap();
    std::fs::write(&p2, s2).unwrap();
    (p1, p2)
}

/// Prototype files: the blocked microphone reads 65535 (no detection) through stand-still 3;
/// with four microphones the one 3-microphone fix near the nominal pose is kept, and KP1 is
/// recovered.
#[test]
fn prototype_files_with_a_dead_receiver_give_rows() {
    let dir = temp_dir("rows-prototype");
    let (_, poses) = plan(&dir, 8, 20.0);
    let faults = Faults {
        counts_slip_share: Some(0.01),
        ..Faults::default()
    };
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &installation(), faults);
    let (s1, s2) = prototype_files(&dir, &run);
    let s = rows(
        &dir,
        &joints,
        &s1,
        None,
        &["--reference-input", s2.to_str().unwrap()],
    );
    assert_eq!(s["rows"].as_u64(), Some(8), "{s}");
    let stills = s["stand_stills"].as_array().unwrap();
    for (k, st) in stills.iter().enumerate() {
        let want = if k == 3 { Some(1) } else { None };
        assert_eq!(st["dropped_microphone"].as_u64(), want, "{st}");
    }
    assert!(
        s["warnings"]
            .to_string()
            .contains("microphone M2 disagreed"),
        "{s}"
    );
    assert_solves_kp1(&dir.join("rows.csv"));
}

#[test]
fn a_fifth_microphone_that_disagrees_is_left_out() {
    let dir = temp_dir("rows-five");
    let mut inst = installation();
    inst.mics.push(Point3::new(1.2, 1.0, 1.2));
    let mics5 = dir.join("mics5.toml");
    let text = std::fs::read_to_string(example("user-mics.toml")).unwrap()
        + "\n[[microphone]]\nname = \"M5\"\nposition_m = [1.2, 1.0, 1.2]\n";
    std::fs::write(&mics5, text).unwrap();
    let (_, poses) = plan(&dir, 6, 20.0);
    let faults = Faults {
        biased: Some((4, 2, 5e-6)),
        ..Faults::default()
    };
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &inst, faults);
    let out = dir.join("rows.csv");
    let s = json(&[
        "calibrate-robot",
        "rows",
        "--mics",
        mics5.to_str().unwrap(),
        "--reference",
        &example("user-ref.toml"),
        "--input",
        run.to_str().unwrap(),
        "--joints",
        joints.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let stills = s["stand_stills"].as_array().unwrap();
    assert_eq!(stills[2]["dropped_microphone"].as_u64(), Some(4), "{s}");
    for (k, st) in stills.iter().enumerate() {
        if k != 2 {
            assert!(st["dropped_microphone"].is_null(), "{st}");
        }
        let truth = Puma600::nominal()
            .with_errors(&KinematicErrorParams::kp1())
            .forward(&Vector3::from(poses[k]));
        for j in 0..3 {
            let e = st["position_m"][j].as_f64().unwrap() - truth[j];
            assert!(e.abs() < 5e-5, "stand-still {k}: {e} m: {st}");
        }
    }
    let warnings = s["warnings"].to_string();
    assert!(warnings.contains("microphone M5 disagreed"), "{warnings}");
}

#[test]
fn a_warning_for_every_stand_still_is_shown_for_the_first_ten_then_counted() {
    let dir = temp_dir("rows-many-warnings");
    let mut inst = installation();
    inst.mics.push(Point3::new(1.2, 1.0, 1.2));
    let mics5 = dir.join("mics5.toml");
    let text = std::fs::read_to_string(example("user-mics.toml")).unwrap()
        + "\n[[microphone]]\nname = \"M5\"\nposition_m = [1.2, 1.0, 1.2]\n";
    std::fs::write(&mics5, text).unwrap();
    let (_, poses) = plan(&dir, 14, 10.0);
    // M5 off by 5 us in every stand-still: each drops it, with a warning, but stand-still 3,
    // where M2 is blocked (4 readings, 1 degree of freedom: no single outlier to name).
    let faults = Faults {
        biased: Some((4, 0, 5e-6)),
        biased_in_all: true,
        ..Faults::default()
    };
    let (joints, run) = write_run(&dir, &poses, 10.0, 4.0, &inst, faults);
    let out = dir.join("rows.csv");
    let o = ultrapose(&[
        "calibrate-robot",
        "rows",
        "--mics",
        mics5.to_str().unwrap(),
        "--reference",
        &example("user-ref.toml"),
        "--input",
        run.to_str().unwrap(),
        "--joints",
        joints.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches("microphone M5 disagreed").count(), 10, "{err}");
    assert!(
        err.contains("warning: 3 more stand-still warnings not shown (the first 10 are above)"),
        "{err}"
    );
    // The summary keeps them all.
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        s["warnings"]
            .to_string()
            .matches("microphone M5 disagreed")
            .count(),
        13,
        "{s}"
    );
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn runs_that_cannot_give_rows_say_why() {
    let dir = temp_dir("rows-errors");
    let (_, poses) = plan(&dir, 4, 10.0);
    let (joints, run) = write_run(&dir, &poses, 10.0, 4.0, &installation(), Faults::default());
    let fails = |args: &[&str], want: &[&str]| {
        let out = ultrapose(args);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        for w in want {
            assert!(err.contains(w), "{args:?}: want {w:?} in {err}");
        }
        assert!(!dir.join("never.csv").exists());
    };
    let mics = example("user-mics.toml");
    let refs = example("user-ref.toml");
    let base = |joints: &Path, run: &Path| -> Vec<String> {
        [
            "calibrate-robot",
            "rows",
            "--mics",
            &mics,
            "--reference",
            &refs,
            "--input",
            run.to_str().unwrap(),
            "--joints",
            joints.to_str().unwrap(),
            "--out",
            dir.join("never.csv").to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let args = base(&joints, &run);
    // No stand-still long enough.
    let mut a = args.clone();
    a.extend(["--min-dwell".into(), "60".into()]);
    fails(&strs(&a), &["no stand-still", "--min-dwell-s 60"]);
    // Readings on another clock.
    let shifted: String = std::fs::read_to_string(&run)
        .unwrap()
        .lines()
        .map(|l| match l.split_once(',') {
            Some((t, rest)) if t.parse::<f64>().is_ok() => {
                format!("{},{rest}\n", t.parse::<f64>().unwrap() + 1000.0)
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let run2 = dir.join("shifted.csv");
    std::fs::write(&run2, shifted).unwrap();
    fails(&strs(&base(&joints, &run2)), &["share a clock"]);
    // The default reference mode without REF.toml.
    let a: Vec<String> = args
        .iter()
        .enumerate()
        .filter(|(k, _)| *k != 4 && *k != 5)
        .map(|(_, s)| s.clone())
        .collect();
    fails(
        &strs(&a),
        &["needs a reference sender", "--reference REF.toml"],
    );
    // A joint log going backwards is named at its line.
    let mut text = std::fs::read_to_string(&joints).unwrap();
    text = text.replacen("\n0.0200,", "\n-1.0000,", 1);
    let j2 = dir.join("back.csv");
    std::fs::write(&j2, text).unwrap();
    fails(&strs(&base(&j2, &run)), &["back.csv:3:", "before line 2"]);
}

/// The simulator's own recording (`simulate --record`, the full noise model of Table 8.3 on
/// the thesis layout) through `rows` as its README says gives the rows `simulate` computed
/// from the same readings: positions within 1 % of their sd, covariances within 0.5 %.
#[test]
fn rows_of_a_simulated_recording_match_the_simulation() {
    let dir = temp_dir("rows-recorded");
    let plan_path = dir.join("plan.toml");
    json(&[
        "calibrate-robot",
        "plan",
        "--poses",
        "8",
        "--dwell",
        "20",
        "--out",
        plan_path.to_str().unwrap(),
        "--json",
    ]);
    let rec = dir.join("rec");
    let sim_rows = dir.join("sim-rows.csv");
    json(&[
        "calibrate-robot",
        "simulate",
        "--plan",
        plan_path.to_str().unwrap(),
        "--seed",
        "9",
        "--out",
        sim_rows.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
        "--json",
    ]);
    // The README's rows command, as written.
    let readme = std::fs::read_to_string(rec.join("README.md")).unwrap();
    let command: String = readme
        .lines()
        .skip_while(|l| !l.starts_with("ultrapose calibrate-robot rows"))
        .take_while(|l| !l.starts_with("ultrapose calibrate-robot solve"))
        .map(|l| l.trim_end_matches('\\').trim())
        .collect::<Vec<_>>()
        .join(" ");
    let mut args: Vec<&str> = command.split_whitespace().skip(1).collect();
    args.push("--json");
    let s = json(&args);
    assert_eq!(s["rows"].as_u64(), Some(8), "{s}");
    assert_eq!(s["warnings"].as_array().unwrap().len(), 0, "{s}");
    let read = |p: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with('q'))
            .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
            .collect()
    };
    let (a, b) = (read(&sim_rows), read(&rec.join("rows.csv")));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        // q1..q3, x, y, z, cov_xx, cov_xy, cov_xz, cov_yy, cov_yz, cov_zz.
        assert_eq!(x[..3], y[..3]);
        for (j, d) in [6, 9, 11].into_iter().enumerate() {
            let sd = x[d].sqrt();
            assert!((x[3 + j] - y[3 + j]).abs() < 0.01 * sd, "{x:?} vs {y:?}");
            assert!((x[d] / y[d] - 1.0).abs() < 5e-3, "{x:?} vs {y:?}");
        }
    }
}

/// Readings whose clock runs 3 s behind the joint log's: the window's last seconds fall into
/// the move, and the warning says the outliers bunch at the end of the windows.
#[test]
fn a_clock_offset_between_readings_and_joints_is_warned_about() {
    let dir = temp_dir("rows-clock");
    let (_, poses) = plan(&dir, 5, 20.0);
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &installation(), Faults::default());
    let shifted: String = std::fs::read_to_string(&run)
        .unwrap()
        .lines()
        .map(|l| match l.split_once(',') {
            Some((t, rest)) if t.parse::<f64>().is_ok() => {
                format!("{:.4},{rest}\n", t.parse::<f64>().unwrap() - 3.0)
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let late = dir.join("late.csv");
    std::fs::write(&late, shifted).unwrap();
    let s = rows(&dir, &joints, &late, None, &[]);
    let warnings = s["warnings"].to_string();
    assert!(
        warnings.contains("bunch at one end of the window")
            && warnings.contains("0 (end)")
            && warnings.contains("clock is likely offset"),
        "{warnings}"
    );
    // The same run on one clock: no such warning.
    let s = rows(&dir, &joints, &run, None, &[]);
    assert!(!s["warnings"].to_string().contains("bunch"), "{s}");
}

/// The example MICS.toml with its atmosphere replaced by `atmosphere` (TOML lines).
fn mics_with_atmosphere(dir: &Path, name: &str, atmosphere: &str) -> PathBuf {
    let text = std::fs::read_to_string(example("user-mics.toml")).unwrap();
    let start = text.find("[inverse_speed]").unwrap();
    let end = text.find("[[microphone]]").unwrap();
    // Top-level keys first: the atmosphere goes where [inverse_speed] was.
    let out = format!("{}{atmosphere}\n\n{}", &text[..start], &text[end..]);
    let path = dir.join(name);
    std::fs::write(&path, out).unwrap();
    path
}

fn rows_with_mics(
    dir: &Path,
    mics: &Path,
    joints: &Path,
    run: &Path,
    extra: &[&str],
) -> std::process::Output {
    let refs = example("user-ref.toml");
    let out = dir.join("rows.csv");
    let mut args = vec![
        "calibrate-robot",
        "rows",
        "--mics",
        mics.to_str().unwrap(),
        "--reference",
        &refs,
        "--input",
        run.to_str().unwrap(),
        "--joints",
        joints.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ];
    args.extend_from_slice(extra);
    ultrapose(&args)
}

/// A MICS.toml whose atmosphere is off (a constant speed 1.08 m/s low; the room's gradient
/// left out, as `calibrate-mics` without --estimate-gradient writes it) in a room with the
/// example's n_grad = 3e-6 s/m^2: the reference sender corrects it under both reference
/// modes, and the rows say what the reference shows. Measured on this run before the fix
/// (simple kriging with the prior trusted; inverse-speed estimating n_r only): 344 m/s with
/// kriging, solve's reduced chi-square 48.4 and p1 1.722 +- 0.023 mm (true 2.000); the
/// gradient left out, kriging: 6.56, p3 1.860 +- 0.009 mm; inverse-speed (either file): 8.68,
/// p3 1.840 +- 0.019 mm. After: 0.23 (kriging) and 0.10 (inverse-speed; this generator's
/// noise is below NC1's), the kriging rows equal to those of the true MICS.toml, p3 1.996 +-
/// 0.010 mm. (On the 12-pose recording /tmp/walk7-data/crec: 78.0 -> 0.72 for 344 m/s, 12.5
/// -> 0.72 for the gradient left out.)
#[test]
fn a_wrong_atmosphere_in_mics_toml_is_corrected_by_the_reference_sender() {
    let dir = temp_dir("rows-atmosphere");
    let (_, poses) = plan(&dir, 10, 20.0);
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &installation(), Faults::default());
    let true_rows = rows(&dir, &joints, &run, None, &[]);
    let truth_csv = std::fs::read_to_string(dir.join("rows.csv")).unwrap();
    assert!(true_rows["reference_atmosphere"].is_object(), "{true_rows}");
    for (name, atmosphere) in [
        ("c344.toml", "sound_speed_m_per_s = 344.0"),
        (
            "ng0.toml",
            "[inverse_speed]\nn_r_s_per_m = 0.0028978971243377215\nn_grad_s_per_m2 = 0.0\n\
             reference_m = [0.5, 0.2, 0.0]\n",
        ),
    ] {
        let mics = mics_with_atmosphere(&dir, name, atmosphere);
        for mode in ["kriging", "inverse-speed"] {
            let out = rows_with_mics(&dir, &mics, &joints, &run, &["--atmosphere", mode]);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let warnings = s["warnings"].to_string();
            assert!(
                warnings.contains("the reference sender's readings put the atmosphere")
                    && warnings.contains("calibrate-mics --estimate-gradient"),
                "{name} {mode}: {warnings}"
            );
            // The reference shows the room's atmosphere: 345.08 m/s, n_grad 3e-6 s/m^2
            // (noise of the mean of 10 stand-stills: ~0.005 m/s, ~1e-7 s/m^2).
            let r = &s["reference_atmosphere"];
            let c = r["sound_speed_m_per_s"].as_f64().unwrap();
            let g = r["n_grad_s_per_m2"].as_f64().unwrap();
            assert!(
                (c - 1.0 / 0.0028978971243377215).abs() < 0.03,
                "{name} {mode}: {r}"
            );
            assert!((g - 3e-6).abs() < 5e-7, "{name} {mode}: {r}");
            let solved = assert_solves_kp1(&dir.join("rows.csv"));
            assert_eq!(solved["status"], "ok", "{name} {mode}: {solved}");
            if mode == "kriging" {
                // The correction is exact for any (n_r, n_grad) of the prior: the rows equal
                // those of the true MICS.toml up to rounding in the last printed digit.
                let rows_csv = std::fs::read_to_string(dir.join("rows.csv")).unwrap();
                let data = |t: &str| -> Vec<Vec<f64>> {
                    t.lines()
                        .filter(|l| !l.starts_with('#') && !l.starts_with('q'))
                        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
                        .collect()
                };
                for (x, y) in data(&rows_csv).iter().zip(data(&truth_csv)) {
                    for (a, b) in x[3..6].iter().zip(&y[3..6]) {
                        assert!((a - b).abs() < 1e-7, "{name}: {x:?} vs {y:?}");
                    }
                }
            }
        }
    }
    // The true atmosphere: no such warning.
    assert!(
        !true_rows["warnings"]
            .to_string()
            .contains("reference sender's readings put"),
        "{true_rows}"
    );
}

/// With --atmosphere known nothing corrects a wrong MICS.toml atmosphere: the warning about
/// disagreeing averages names it and its remedy (before: only "a microphone position, an
/// echo ... or a noise model").
#[test]
fn the_disagreement_warning_names_the_atmosphere() {
    let dir = temp_dir("rows-atmosphere-known");
    let (_, poses) = plan(&dir, 6, 20.0);
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &installation(), Faults::default());
    let mics = mics_with_atmosphere(&dir, "c344.toml", "sound_speed_m_per_s = 344.0");
    let out = rows_with_mics(&dir, &mics, &joints, &run, &["--atmosphere", "known"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let warnings = s["warnings"].to_string();
    assert!(
        warnings.contains("the microphones' averages disagree")
            && warnings.contains("MICS.toml's atmosphere")
            && warnings.contains("--atmosphere kriging")
            && warnings.contains("calibrate-mics --estimate-gradient"),
        "{warnings}"
    );
    assert!(s["reference_atmosphere"].is_null(), "{s}");
}

/// The joint log shifted against the readings: by one pose period (24 s: every window holds
/// the next pose's readings) and by part of one (10 s: windows hold readings of two places).
/// Measured before: exit 0 with rows pairing pose k's joints with another position (+24 s:
/// 7 rows, then `solve` p1 = 195 mm +- 0.010 mm; +10 s: 8 rows, p1 = 82 mm; on
/// /tmp/walk7-data/crec +35 s: 11 rows, p1 = 243 mm +- 0.007 mm); now the command fails and
/// says why.
#[test]
fn a_joint_log_offset_by_a_pose_period_is_refused() {
    let dir = temp_dir("rows-joint-offset");
    let (_, poses) = plan(&dir, 8, 20.0);
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &installation(), Faults::default());
    let shift = |dt: f64, name: &str| -> PathBuf {
        let text: String = std::fs::read_to_string(&joints)
            .unwrap()
            .lines()
            .map(|l| match l.split_once(',') {
                Some((t, rest)) if t.parse::<f64>().is_ok() => {
                    format!("{:.4},{rest}\n", t.parse::<f64>().unwrap() + dt)
                }
                _ => format!("{l}\n"),
            })
            .collect();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let late = shift(24.0, "joints-24.csv");
    let out = rows_with_mics(
        &dir,
        Path::new(&example("user-mics.toml")),
        &late,
        &run,
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("stand-stills are not where their joints put the sender")
            && err.contains("at 1's")
            && err.contains("ahead of the readings' by about 24.0 s")
            && err.contains("no rows written"),
        "{err}"
    );
    assert!(!dir.join("rows.csv").exists(), "no rows written");
    let early = shift(-24.0, "joints+24.csv");
    let out = rows_with_mics(
        &dir,
        Path::new(&example("user-mics.toml")),
        &early,
        &run,
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("behind the readings' by about 24.0 s"),
        "{err}"
    );
    let partial = shift(10.0, "joints-10.csv");
    let out = rows_with_mics(
        &dir,
        Path::new(&example("user-mics.toml")),
        &partial,
        &run,
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("readings move") && err.contains("within the window"),
        "{err}"
    );
}

/// One stand-still whose joints are another pose's (a wrong entry in the joint log): that
/// stand-still gives no row and is named; the others give rows that recover KP1.
#[test]
fn a_stand_still_far_from_its_joints_gives_no_row() {
    let dir = temp_dir("rows-one-far");
    let (_, poses) = plan(&dir, 8, 20.0);
    let (joints, run) = write_run(&dir, &poses, 20.0, 4.0, &installation(), Faults::default());
    // Stand-still 2 lasts 48-68 s: log pose 6's joints there instead.
    let q6 = poses[6];
    let text: String = std::fs::read_to_string(&joints)
        .unwrap()
        .lines()
        .map(|l| match l.split_once(',') {
            Some((t, _)) if t.parse::<f64>().is_ok_and(|t| (48.0..=68.0).contains(&t)) => {
                format!("{t},{:.12},{:.12},{:.12}\n", q6[0], q6[1], q6[2])
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let wrong = dir.join("joints-wrong.csv");
    std::fs::write(&wrong, text).unwrap();
    let s = rows(&dir, &wrong, &run, None, &[]);
    assert_eq!(s["rows"].as_u64(), Some(7), "{s}");
    let st = &s["stand_stills"][2];
    assert!(
        st["status"]
            .as_str()
            .unwrap()
            .contains("from the nominal position of its joints"),
        "{st}"
    );
    let warnings = s["warnings"].to_string();
    assert!(warnings.contains("stand-stills 2 ("), "{warnings}");
    assert_solves_kp1(&dir.join("rows.csv"));
    // A tolerance below the arm's kinematic errors (KP1: millimetres) refuses every fix.
    let with_tolerance = |tolerance_mm: &str, out: &str| {
        ultrapose(&[
            "calibrate-robot",
            "rows",
            "--mics",
            &example("user-mics.toml"),
            "--reference",
            &example("user-ref.toml"),
            "--input",
            run.to_str().unwrap(),
            "--joints",
            joints.to_str().unwrap(),
            "--out",
            dir.join(out).to_str().unwrap(),
            "--nominal-tolerance-mm",
            tolerance_mm,
        ])
    };
    assert!(!with_tolerance("0.5", "rows2.csv").status.success());
    let out = with_tolerance("0", "rows3.csv");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--nominal-tolerance-mm = 0 is outside the accepted range (0, 1000] mm"),
        "{err}"
    );
}
