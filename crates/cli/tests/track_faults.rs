//! `ultrapose track` with realistic sensor faults (the review of the tracker's fault
//! handling): a channel wrong for seconds (stuck, echo), a dead receiver, slipped first
//! readings of the moving and the reference sender, outliers on reference readings, long
//! dropouts of counter data, a microphone beyond the counter's range, a start on the mirror
//! side of three microphones, an atmosphere that is off; and runs that track nothing or
//! something else than asked, which must say so.
//!
//! Every input is generated here (microphones as in a room, white TOF noise of 0.2 us,
//! seeded). `ULTRAPOSE_TRACK_BIN` runs the tests against another build of the binary (e.g.
//! one from before the fixes, to see them fail).
//!
//! In every run with a truth the output never states a small covariance for a wrong answer:
//! each line's error against its `covariance_m2` has a NEES below 25, or the line carries a
//! flag that says the tracker distrusts it ([`common::DISTRUST_FLAGS`];
//! `Tracked::assert_consistent`). Measured: the worst NEES of an unflagged line is 22.7
//! (reference outliers; 14.3-20.5 elsewhere); runs that start inconsistent (an atmosphere
//! that is off, a dead receiver of four) are flagged on every line; the mirror start is
//! checked from the fourth microphone's return on.

mod common;

use std::path::Path;
use std::process::Command;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Uniform};

const HD_S: f64 = 1e-5;
const NOISE_S: f64 = 2e-7;
const TS: f64 = 0.02;
const MICS5: [[f64; 3]; 5] = [
    [1.5, 0.149, 0.0],
    [0.5, 1.149, 0.0],
    [0.5, 0.149, 1.0],
    [-0.3, -0.5, 0.6],
    [1.2, 1.0, 0.9],
];
const REFERENCE: [f64; 3] = [0.5, 0.149, 0.3];
/// The steady-state error of four or five channels of 0.2 us is about 0.1 mm per axis; an
/// error below this bound (m) means the fault did not reach the estimate.
const CLEAN_M: f64 = 1e-3;

fn bin() -> String {
    std::env::var("ULTRAPOSE_TRACK_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_ultrapose").into())
}

fn dir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("faults-{name}"))
}

/// Speed of sound at `t` degC by (1.4), m/s.
fn sound_speed(t: f64) -> f64 {
    331.4 * (1.0f64 + t / 273.0).sqrt()
}

/// MICS.toml of the microphones (20 degC, HD 10 us, 0.2 us).
fn write_mics(d: &Path, name: &str, mics: &[[f64; 3]]) -> String {
    let mut s =
        format!("temperature_c = 20.0\nhardware_delay_s = {HD_S:e}\ntof_std_s = {NOISE_S:e}\n");
    for (i, m) in mics.iter().enumerate() {
        s += &format!(
            "[[microphone]]\nname = \"M{}\"\nposition_m = [{}, {}, {}]\n",
            i + 1,
            m[0],
            m[1],
            m[2]
        );
    }
    std::fs::write(d.join(name), s).unwrap();
    name.to_string()
}

fn write_ref(d: &Path) -> String {
    std::fs::write(
        d.join("ref.toml"),
        format!(
            "period_s = 0.5\n[[reference]]\nsender = \"R\"\nposition_m = [{}, {}, {}]\n",
            REFERENCE[0], REFERENCE[1], REFERENCE[2]
        ),
    )
    .unwrap();
    "ref.toml".into()
}

/// A slow path (2 cm/s), m.
fn slow(t: f64) -> [f64; 3] {
    [0.6 + 0.01 * t, 0.3, 0.1 + 0.005 * t]
}

#[derive(Clone, Copy, PartialEq)]
enum Fmt {
    Tof,
    Counts,
    Prototype,
}

/// Who a reading belongs to, for the fault closure.
#[derive(Clone, Copy, PartialEq)]
enum Who {
    Moving,
    Reference,
}

struct Run<'a> {
    mics: &'a [[f64; 3]],
    n: usize,
    temperature_c: f64,
    path: fn(f64) -> [f64; 3],
    /// A reference sender R 6 ms after each moving sample (csv: in the file; prototype: a
    /// second file `<name>_ref.dat`).
    reference: bool,
    fmt: Fmt,
}

impl Run<'_> {
    fn new(mics: &[[f64; 3]], n: usize) -> Run<'_> {
        Run {
            mics,
            n,
            temperature_c: 20.0,
            path: slow,
            reference: false,
            fmt: Fmt::Tof,
        }
    }

    /// Writes `name` (and `truth` per moving sample); `fault(who, k, i, tof)` may change or
    /// drop a reading (TOF with HD, s; counter readings are `round(tof 10 MHz - 1/2)`
    /// modulo 2^16 of it: +25 us is a carrier slip, 6.55355 ms reads 65535).
    fn write(
        &self,
        d: &Path,
        name: &str,
        mut fault: impl FnMut(Who, usize, usize, f64) -> Option<f64>,
    ) -> Vec<(f64, [f64; 3])> {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, NOISE_S).unwrap();
        let c = sound_speed(self.temperature_c);
        let names: Vec<String> = (1..=self.mics.len()).map(|i| format!("M{i}")).collect();
        let mut text = match self.fmt {
            Fmt::Tof => "# ultrapose-measurements v1 tof_s\n".to_string(),
            Fmt::Counts => "# ultrapose-measurements v1 counts\n".to_string(),
            Fmt::Prototype => String::new(),
        };
        if self.fmt != Fmt::Prototype {
            text += &format!("time_s,sender,{}\n", names.join(","));
        }
        let mut ref_text = String::new();
        let mut truth = Vec::new();
        let cell = |v: Option<f64>, fmt: Fmt| -> String {
            match (v, fmt) {
                (None, Fmt::Prototype) => "0".into(),
                (None, _) => String::new(),
                (Some(v), Fmt::Tof) => format!("{v:e}"),
                (Some(v), _) => {
                    let ticks = (v * 1e7 - 0.5).round() as i64;
                    format!("{}", ticks.rem_euclid(65536))
                }
            }
        };
        let mut row = |who: Who, k: usize, p: [f64; 3], rng: &mut ChaCha8Rng| -> Vec<String> {
            self.mics
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    let d = ((p[0] - m[0]).powi(2) + (p[1] - m[1]).powi(2) + (p[2] - m[2]).powi(2))
                        .sqrt();
                    cell(fault(who, k, i, d / c + HD_S + noise.sample(rng)), self.fmt)
                })
                .collect()
        };
        for k in 0..self.n {
            let t = TS * k as f64;
            let p = (self.path)(t);
            truth.push((t, p));
            let cells = row(Who::Moving, k, p, &mut rng);
            if self.fmt == Fmt::Prototype {
                text += &cells.iter().map(|c| format!("{c:>7}")).collect::<String>();
                text.push('\n');
            } else {
                text += &format!("{t:.6},S,{}\n", cells.join(","));
            }
            if self.reference {
                let cells = row(Who::Reference, k, REFERENCE, &mut rng);
                if self.fmt == Fmt::Prototype {
                    ref_text += &cells.iter().map(|c| format!("{c:>7}")).collect::<String>();
                    ref_text.push('\n');
                } else {
                    text += &format!("{:.6},R,{}\n", t + 0.006, cells.join(","));
                }
            }
        }
        std::fs::write(d.join(name), text).unwrap();
        if self.fmt == Fmt::Prototype && self.reference {
            let stem = name.rsplit_once('.').map_or(name, |(s, _)| s);
            std::fs::write(d.join(format!("{stem}_ref.dat")), ref_text).unwrap();
        }
        truth
    }
}

struct Tracked {
    ok: bool,
    lines: Vec<serde_json::Value>,
    stderr: String,
    summary: serde_json::Value,
}

impl Tracked {
    fn warnings(&self) -> Vec<String> {
        self.summary["warnings"]
            .as_array()
            .map(|w| w.iter().map(|x| x.as_str().unwrap().to_string()).collect())
            .unwrap_or_default()
    }
    fn warned(&self, text: &str) -> bool {
        self.warnings().iter().any(|w| w.contains(text))
    }
    /// Largest position error of the lines with a position at or after `from_s`, m.
    fn max_error(&self, truth: &[(f64, [f64; 3])], from_s: f64) -> f64 {
        let mut worst: f64 = 0.0;
        for l in &self.lines {
            let t = l["time_s"].as_f64().unwrap();
            let Some(p) = l.get("position_m").and_then(|p| p.as_array()) else {
                continue;
            };
            if t < from_s - 1e-9 {
                continue;
            }
            let (_, y) = truth
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
                .unwrap();
            let e = (0..3)
                .map(|a| (p[a].as_f64().unwrap() - y[a]).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(e);
        }
        worst
    }
    /// Asserts that no line is confidently wrong: every line with a position whose NEES
    /// against the truth nearest in time is 25 or more carries one of
    /// [`common::DISTRUST_FLAGS`]; prints the lines, the flagged ones and the worst NEES of an
    /// unflagged line under `label`.
    #[track_caller]
    fn assert_consistent(&self, truth: &[(f64, [f64; 3])], label: &str) {
        self.assert_consistent_from(truth, label, f64::NEG_INFINITY);
    }
    /// As [`Self::assert_consistent`] for the lines at or after `from_s`.
    #[track_caller]
    fn assert_consistent_from(&self, truth: &[(f64, [f64; 3])], label: &str, from_s: f64) {
        let nearest = |t: f64| {
            truth
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
                .unwrap()
                .1
        };
        let n: Vec<_> = common::line_nees(&self.lines, nearest)
            .into_iter()
            .filter(|s| s.0 >= from_s - 1e-9)
            .collect();
        let flagged = n.iter().filter(|s| s.3).count();
        let worst = n.iter().filter(|s| !s.3).map(|s| s.2).fold(0.0, f64::max);
        println!(
            "{label}: {} lines, {flagged} flagged, worst unflagged NEES {worst:.1}",
            n.len()
        );
        let over: Vec<_> = n.iter().filter(|s| !s.3 && s.2 >= 25.0).take(5).collect();
        assert!(
            over.is_empty(),
            "{label}: confidently wrong (t s, error m, NEES): {over:?}"
        );
    }
    fn count(&self, status: &str) -> usize {
        self.lines.iter().filter(|l| l["status"] == status).count()
    }
    fn flagged(&self, flag: &str) -> usize {
        self.lines
            .iter()
            .filter(|l| l["flags"].as_array().unwrap().iter().any(|f| f == flag))
            .count()
    }
}

fn track(d: &Path, args: &[&str]) -> Tracked {
    let out = Command::new(bin())
        .current_dir(d)
        .arg("track")
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let lines = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let summary = stderr
        .lines()
        .find(|l| l.starts_with("{\"summary\""))
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["summary"].clone())
        .unwrap_or(serde_json::Value::Null);
    Tracked {
        ok: out.status.success(),
        lines,
        stderr,
        summary,
    }
}

#[test]
fn a_channel_stuck_for_seconds_is_excluded_and_reported() {
    // Review item 1: M4 stuck at 6.5535 ms from t = 5 s (5 microphones: force-accepted at
    // 5.5 s, 0.5-1.8 m off; 4 microphones: 0.83 m).
    let d = dir("stuck");
    for m in [5, 4] {
        let mics = write_mics(&d, &format!("mics{m}.toml"), &MICS5[..m]);
        let truth = Run::new(&MICS5[..m], 500).write(&d, "run.csv", |_, k, i, t| {
            Some(if i == 3 && k >= 250 { 6.5535e-3 } else { t })
        });
        let o = track(&d, &["--mics", &mics, "--input", "run.csv"]);
        o.assert_consistent(&truth, &format!("stuck M4, {m} mics"));
        assert!(o.ok, "{}", o.stderr);
        let e = o.max_error(&truth, 0.0);
        assert!(e < CLEAN_M, "{m} mics: {e} m");
        assert_eq!(o.summary["excluded_channels"], serde_json::json!(["M4"]));
        assert!(o.summary["excluded_readings"].as_u64().unwrap() > 200);
        assert_eq!(o.summary["reacquired"], 0);
        assert!(
            o.warned("microphone M4 was excluded") && o.warned("it stayed excluded to the end"),
            "{:?}",
            o.warnings()
        );
        assert!(o.lines[300]["excluded"] == serde_json::json!(["M4"]));
    }
}

#[test]
fn echoes_longer_than_half_a_second_do_not_wreck_the_estimate() {
    // Review item 1: 0.3 ms echo on M2 for 0.50 s was fine, 0.52 s gave 462 mm (forced
    // re-acquisition at 0.5 s); 2 s gave 18 cm (4 mics) and 1.35 m (5 mics).
    let d = dir("echo");
    for (m, samples) in [(4, 26), (4, 100), (5, 100)] {
        let mics = write_mics(&d, &format!("mics{m}.toml"), &MICS5[..m]);
        let truth = Run::new(&MICS5[..m], 500).write(&d, "run.csv", |_, k, i, t| {
            Some(if i == 1 && (250..250 + samples).contains(&k) {
                t + 3e-4
            } else {
                t
            })
        });
        let o = track(&d, &["--mics", &mics, "--input", "run.csv"]);
        o.assert_consistent(&truth, &format!("echo M2 {samples} samples, {m} mics"));
        let e = o.max_error(&truth, 0.0);
        assert!(e < CLEAN_M, "{m} mics, {samples} samples: {e} m");
        // Back in use after the echo.
        assert!(o.lines[260 + samples..].iter().all(|l| l["accepted"] == m));
        assert!(
            o.warned("readmitted after its readings agreed again"),
            "{:?}",
            o.warnings()
        );
    }
}

#[test]
fn a_dead_receiver_is_excluded_and_reported() {
    // Review item 5: prototype channel 4 constant 65535 / 0 / random (0.4-1 m error, 1896
    // slips "removed", or never initialized without a warning); counts with 5 microphones.
    let d = dir("dead");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let random = Uniform::new(0.0, 6.5e-3).unwrap();
    for dead in ["ffff", "zero", "rand"] {
        let mut run = Run::new(&MICS5[..4], 500);
        run.fmt = Fmt::Prototype;
        let truth = run.write(&d, "run.dat", |_, _, i, t| {
            Some(match (i, dead) {
                (3, "ffff") => 6.55355e-3,
                (3, "zero") => 0.5e-7,
                (3, _) => random.sample(&mut rng),
                _ => t,
            })
        });
        let o = track(&d, &["--mics", &mics, "--input", "run.dat"]);
        o.assert_consistent(&truth, "a_dead_receiver_is_excluded_and_reported");
        assert!(o.ok, "{}", o.stderr);
        let e = o.max_error(&truth, 0.0);
        assert!(e < CLEAN_M, "{dead}: {e} m");
        assert!(o.count("initializing") <= 25, "{dead}");
        // The slip recovery does not "correct" the dead channel or the good ones.
        assert!(
            o.summary["carrier_slips_removed"].as_u64().unwrap() < 5,
            "{dead}"
        );
        match dead {
            // A zero reading less HD is not a time of flight: missing.
            "zero" => assert_eq!(o.summary["missing_readings"], 500),
            _ => assert!(
                o.warned("microphone M4 was excluded"),
                "{dead}: {:?}",
                o.warnings()
            ),
        }
        // Three microphones left: the mirror solution is reported.
        assert!(o.flagged("mirror_ambiguous") > 470, "{dead}");
        assert!(
            o.warned("its mirror image across that plane"),
            "{:?}",
            o.warnings()
        );
    }
    let mics5 = write_mics(&d, "mics5.toml", &MICS5);
    let mut run = Run::new(&MICS5, 500);
    run.fmt = Fmt::Counts;
    let truth = run.write(&d, "c5.csv", |_, _, i, t| {
        Some(if i == 3 { 6.55355e-3 } else { t })
    });
    let o = track(&d, &["--mics", &mics5, "--input", "c5.csv"]);
    o.assert_consistent(&truth, "a_dead_receiver_is_excluded_and_reported");
    assert!(
        o.max_error(&truth, 0.0) < CLEAN_M,
        "{}",
        o.max_error(&truth, 0.0)
    );
    assert_eq!(o.count("initializing"), 0);
    assert_eq!(o.summary["excluded_channels"], serde_json::json!(["M4"]));
}

#[test]
fn a_run_that_never_initializes_says_why() {
    // Review item 5: 500 x initializing, exit 0, no warning. Two random channels of four:
    // no fix is consistent and no single channel can be blamed.
    let d = dir("never");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let random = Uniform::new(0.0, 6.5e-3).unwrap();
    Run::new(&MICS5[..4], 200).write(&d, "run.csv", |_, _, i, t| {
        Some(if i >= 2 { random.sample(&mut rng) } else { t })
    });
    let o = track(&d, &["--mics", &mics, "--input", "run.csv"]);
    assert!(o.ok);
    assert_eq!(o.count("initializing"), 200);
    assert!(
        o.warned("the tracker never had a position"),
        "{:?}",
        o.warnings()
    );
    assert_eq!(
        o.summary["initializing_inconsistent"].as_u64().unwrap()
            + o.summary["initializing_fix_failed"].as_u64().unwrap(),
        200
    );
}

#[test]
fn counter_data_recovers_after_long_dropouts() {
    // Review item 3: all channels empty for 3 s (10 mm off for the rest of the run), 10 s
    // without rows (re-initialized, 30 mm off forever: slips "removed" against the channels'
    // stale TOFs).
    let d = dir("dropout");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let mut run = Run::new(&MICS5[..4], 1500);
    run.fmt = Fmt::Counts;
    let circle = |t: f64| {
        let w = 2.0 * std::f64::consts::PI / 10.0;
        [0.6 + 0.1 * (w * t).cos(), 0.3 + 0.1 * (w * t).sin(), 0.1]
    };
    run.path = circle;
    let truth = run.write(&d, "allmiss.csv", |_, k, _, t| {
        (!(500..650).contains(&k)).then_some(t)
    });
    let o = track(&d, &["--mics", &mics, "--input", "allmiss.csv"]);
    o.assert_consistent(&truth, "counter_data_recovers_after_long_dropouts");
    let e = o.max_error(&truth, 13.5);
    assert!(e < CLEAN_M, "3 s all missing: {e} m");
    assert_eq!(o.summary["carrier_slips_removed"], 0);
    // 10 s without rows: the lines are dropped from the file.
    let truth = run.write(&d, "gap.csv", |_, _, _, t| Some(t));
    let text = std::fs::read_to_string(d.join("gap.csv")).unwrap();
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| {
            l.split(',')
                .next()
                .and_then(|t| t.parse::<f64>().ok())
                .is_none_or(|t| !(10.0..20.0).contains(&t))
        })
        .collect();
    std::fs::write(d.join("gap.csv"), kept.join("\n") + "\n").unwrap();
    let o = track(&d, &["--mics", &mics, "--input", "gap.csv"]);
    o.assert_consistent(&truth, "counter_data_recovers_after_long_dropouts");
    assert_eq!(o.summary["reinitialized"], 1);
    let e = o.max_error(&truth, 20.5);
    assert!(e < CLEAN_M, "10 s gap: {e} m");
}

#[test]
fn a_slipped_first_reading_does_not_corrupt_the_run() {
    // Review item 4: M1 +250 ticks at sample 0 (8-10 mm bias: the slip was carried into every
    // later reading); the reference's first reading slipped (the static sender ran away to
    // 7.6 m); a prototype reference file's first reading slipped (17 mm).
    let d = dir("slip0");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let refs = write_ref(&d);
    let mut run = Run::new(&MICS5[..4], 250);
    run.fmt = Fmt::Prototype;
    let truth = run.write(&d, "slip0.dat", |_, k, i, t| {
        Some(if k == 0 && i == 0 { t + 25e-6 } else { t })
    });
    let o = track(&d, &["--mics", &mics, "--input", "slip0.dat"]);
    o.assert_consistent(&truth, "a_slipped_first_reading_does_not_corrupt_the_run");
    let e = o.max_error(&truth, 0.0);
    assert!(e < CLEAN_M, "moving: {e} m");
    assert_eq!(o.summary["carrier_slips_removed"], 0);
    // Five microphones (counts): the slipped channel is excluded from the first fix.
    let mics5 = write_mics(&d, "mics5.toml", &MICS5);
    let mut run5 = Run::new(&MICS5, 250);
    run5.fmt = Fmt::Counts;
    let truth5 = run5.write(&d, "slip0_5.csv", |_, k, i, t| {
        Some(if k == 0 && i == 0 { t + 25e-6 } else { t })
    });
    let o = track(&d, &["--mics", &mics5, "--input", "slip0_5.csv"]);
    o.assert_consistent(&truth5, "a_slipped_first_reading_does_not_corrupt_the_run");
    assert!(
        o.max_error(&truth5, 0.0) < CLEAN_M,
        "{}",
        o.max_error(&truth5, 0.0)
    );
    // The reference sender's first reading slipped on M2 (counts CSV and prototype files).
    let mut run = Run::new(&MICS5[..4], 500);
    run.reference = true;
    for fmt in [Fmt::Counts, Fmt::Prototype] {
        run.fmt = fmt;
        let truth = run.write(&d, "refslip.dat", |who, k, i, t| {
            Some(if who == Who::Reference && k == 0 && i == 1 {
                t + 25e-6
            } else {
                t
            })
        });
        let mut args = vec![
            "--mics",
            &mics,
            "--reference",
            &refs,
            "--input",
            "refslip.dat",
        ];
        if fmt == Fmt::Prototype {
            args.extend(["--reference-input", "refslip_ref.dat"]);
        } else {
            args.extend(["--format", "csv"]);
        }
        let o = track(&d, &args);
        o.assert_consistent(&truth, "a_slipped_first_reading_does_not_corrupt_the_run");
        assert!(o.ok, "{}", o.stderr);
        let e = o.max_error(&truth, 0.0);
        assert!(e < CLEAN_M, "reference slip: {e} m");
        // Removed against the known position's model, not carried on.
        assert_eq!(o.summary["carrier_slips_removed"], 1);
    }
}

#[test]
fn reference_outliers_are_gated_and_counted() {
    // Review item 2: one +1 ms value on the reference's M2 (92 mm error, lasting bias); a
    // 2 s echo on it (1.73 m).
    let d = dir("refout");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let refs = write_ref(&d);
    let mut run = Run::new(&MICS5[..4], 1000);
    run.reference = true;
    for (name, range, dt) in [("one", 250..251, 1e-3), ("echo", 250..350, 3e-4)] {
        let truth = run.write(&d, "run.csv", |who, k, i, t| {
            Some(if who == Who::Reference && i == 1 && range.contains(&k) {
                t + dt
            } else {
                t
            })
        });
        let o = track(
            &d,
            &["--mics", &mics, "--reference", &refs, "--input", "run.csv"],
        );
        o.assert_consistent(&truth, "reference_outliers_are_gated_and_counted");
        let e = o.max_error(&truth, 0.0);
        assert!(e < CLEAN_M, "{name}: {e} m");
        assert!(
            o.summary["reference_gated_readings"].as_u64().unwrap() >= 1,
            "{name}"
        );
        assert!(
            o.warned("reference readings were rejected by the gate"),
            "{name}"
        );
    }
}

#[test]
fn a_microphone_beyond_the_counter_range_is_unwrapped() {
    // Review item 6: M4 2.9 m away, its 16-bit count wraps (1.3 m error reported with
    // 0.1 mm STD, no warning).
    let d = dir("far");
    let mut far = [[0.0; 3]; 4];
    far.copy_from_slice(&MICS5[..4]);
    far[3] = [3.5, 0.3, 0.6];
    let mics = write_mics(&d, "mics.toml", &far);
    let mut run = Run::new(&far, 250);
    run.fmt = Fmt::Prototype;
    let truth = run.write(&d, "far.dat", |_, _, _, t| Some(t));
    let o = track(&d, &["--mics", &mics, "--input", "far.dat"]);
    o.assert_consistent(&truth, "a_microphone_beyond_the_counter_range_is_unwrapped");
    assert_eq!(o.lines[0]["status"], "initialized");
    let e = o.max_error(&truth, 0.0);
    assert!(e < CLEAN_M, "{e} m");
}

#[test]
fn a_blocked_fourth_microphone_at_the_start_flags_the_mirror_and_resolves_it() {
    // Review item 8: M4 empty for 5 s, the sender on the far side of the plane of M1-M3
    // from the microphones' centroid: 405 mm off with no flag, then 358 mm excursions.
    let d = dir("mirror");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let mut run = Run::new(&MICS5[..4], 500);
    run.path = |t| [0.9 + 0.01 * t, 0.6, 0.5];
    let truth = run.write(&d, "run.csv", |_, k, i, t| {
        (i != 3 || k >= 250).then_some(t)
    });
    let o = track(&d, &["--mics", &mics, "--input", "run.csv"]);
    // Until M4 returns (5 s) the lines are on the mirror side (0.4 m off, flagged
    // `mirror_ambiguous`: their covariance is that of the three readings' fix); from its
    // return on every line is within its covariance or flagged.
    o.assert_consistent_from(&truth, "mirror", 5.0);
    // Flagged with the other solution, which is the truth here.
    for (l, (_, y)) in o.lines[..250].iter().zip(&truth) {
        assert!(
            l["flags"]
                .as_array()
                .unwrap()
                .iter()
                .any(|f| f == "mirror_ambiguous")
        );
        let m = l["mirror_m"].as_array().unwrap();
        let e = (0..3)
            .map(|a| (m[a].as_f64().unwrap() - y[a]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(e < CLEAN_M, "{e}");
    }
    assert!(o.warned("its mirror image across that plane"));
    // Resolved at the first sample with M4, without an excursion.
    assert_eq!(o.lines[250]["flags"], serde_json::json!(["reacquired"]));
    let e = o.max_error(&truth, 5.0);
    assert!(e < CLEAN_M, "{e} m");
    assert_eq!(o.summary["reacquired"], 1);
}

#[test]
fn an_atmosphere_that_is_off_warns_and_does_not_hop() {
    // Review item 7: data at 20.5 and 22 degC, MICS.toml at 20: the tracker hopped between
    // three-channel solutions (max 13 and 92 mm) where a static fix is 1.1 mm off.
    let d = dir("air");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    for (t, bound) in [(20.5, 2e-3), (22.0, 8e-3)] {
        let mut run = Run::new(&MICS5[..4], 500);
        run.temperature_c = t;
        let truth = run.write(&d, "run.csv", |_, _, _, v| Some(v));
        let o = track(&d, &["--mics", &mics, "--input", "run.csv"]);
        o.assert_consistent(&truth, &format!("air at {t} degC"));
        let e = o.max_error(&truth, 0.0);
        assert!(e < bound, "{t} degC: {e} m");
        assert_eq!(o.summary["inconsistent_start"], true);
        assert_eq!(o.summary["gated_readings"], 0, "{t} degC");
        assert!(
            o.warned("disagree with the TOF model"),
            "{:?}",
            o.warnings()
        );
    }
}

#[test]
fn runs_that_track_nothing_or_another_sender_say_so() {
    // Review item 12.
    let d = dir("empty");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let refs = write_ref(&d);
    let mut run = Run::new(&MICS5[..4], 50);
    run.reference = true;
    run.write(&d, "run.csv", |_, _, _, t| Some(t));
    // --sender that is not in the input.
    let o = track(
        &d,
        &["--mics", &mics, "--input", "run.csv", "--sender", "S1"],
    );
    // Nothing tracked is a failure, with the reason on the error line.
    assert!(!o.ok && o.lines.is_empty());
    assert!(
        o.stderr
            .contains("error: no sample was tracked: --sender S1 does not appear in run.csv"),
        "{}",
        o.stderr
    );
    assert!(
        o.warned("--sender S1 does not appear in run.csv (senders seen: S, R)"),
        "{:?}",
        o.warnings()
    );
    // A header only.
    std::fs::write(
        d.join("hdr.csv"),
        "# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n",
    )
    .unwrap();
    let o = track(&d, &["--mics", &mics, "--input", "hdr.csv"]);
    assert!(!o.ok, "{}", o.stderr);
    assert!(
        o.warned("no sample was tracked: hdr.csv has no records"),
        "{:?}",
        o.warnings()
    );
    // Only the reference sender.
    let text = std::fs::read_to_string(d.join("run.csv")).unwrap();
    let only: Vec<&str> = text.lines().filter(|l| !l.contains(",S,")).collect();
    std::fs::write(d.join("onlyref.csv"), only.join("\n") + "\n").unwrap();
    let o = track(
        &d,
        &[
            "--mics",
            &mics,
            "--reference",
            &refs,
            "--input",
            "onlyref.csv",
        ],
    );
    assert!(
        o.warned("every record of onlyref.csv is of a reference sender"),
        "{:?}",
        o.warnings()
    );
    // The reference sender first (the names swapped), without --reference: R is tracked,
    // and that is said.
    let swapped = text
        .replace(",S,", ",X,")
        .replace(",R,", ",S,")
        .replace(",X,", ",R,");
    std::fs::write(d.join("reffirst.csv"), swapped).unwrap();
    let o = track(&d, &["--mics", &mics, "--input", "reffirst.csv"]);
    assert!(o.warned("tracked sender \"R\""), "{:?}", o.warnings());
}

#[test]
fn a_reference_sender_that_stops_is_counted_and_reported() {
    // Review item 13: 547 lines reference_stale, no count, no warning.
    let d = dir("refgone");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let refs = write_ref(&d);
    let mut run = Run::new(&MICS5[..4], 500);
    run.reference = true;
    let truth = run.write(&d, "run.csv", |who, k, _, t| {
        (who == Who::Moving || k < 200).then_some(t)
    });
    let text = std::fs::read_to_string(d.join("run.csv")).unwrap();
    // The reference's records end at 4 s (rows, not just readings).
    let kept: Vec<&str> = text.lines().filter(|l| !l.ends_with(",,,")).collect();
    std::fs::write(d.join("run.csv"), kept.join("\n") + "\n").unwrap();
    let o = track(
        &d,
        &["--mics", &mics, "--reference", &refs, "--input", "run.csv"],
    );
    o.assert_consistent(
        &truth,
        "a_reference_sender_that_stops_is_counted_and_reported",
    );
    let stale = o.summary["reference_stale"].as_u64().unwrap();
    assert_eq!(stale as usize, o.flagged("reference_stale"));
    assert!(stale > 200, "{stale}");
    assert!(
        o.warned("the reference sender stopped"),
        "{:?}",
        o.warnings()
    );
}

#[test]
fn skip_invalid_reports_mass_skips() {
    // Review item 14: 500 of 1000 records skipped as time_backwards without a warning.
    let d = dir("reset");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    Run::new(&MICS5[..4], 100).write(&d, "run.csv", |_, _, _, t| Some(t));
    let text = std::fs::read_to_string(d.join("run.csv")).unwrap();
    let rows: Vec<&str> = text.lines().skip(2).collect();
    let twice = format!(
        "{}\n{}\n",
        text.lines().take(2).collect::<Vec<_>>().join("\n"),
        [rows.clone(), rows].concat().join("\n")
    );
    std::fs::write(d.join("twice.csv"), twice).unwrap();
    let o = track(
        &d,
        &["--mics", &mics, "--input", "twice.csv", "--skip-invalid"],
    );
    assert_eq!(o.summary["skipped"]["time_backwards"], 100);
    assert!(
        o.warned("--skip-invalid skipped 100 of 200 records"),
        "{:?}",
        o.warnings()
    );
    assert!(o.warned("the clock restarted"), "{:?}", o.warnings());
}

#[test]
fn time_errors_say_what_is_wrong() {
    let d = dir("time");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    // Review item 15: 100 Hz data with the default Ts = 0.02 s: the step is exactly Ts/2.
    let mut text = String::from("# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n");
    for k in 0..10 {
        text += &format!("{:.2},S,3.2e-3,2.9e-3,2.8e-3,3.1e-3\n", 0.01 * k as f64);
    }
    std::fs::write(d.join("ts10.csv"), &text).unwrap();
    let o = track(&d, &["--mics", &mics, "--input", "ts10.csv"]);
    assert!(!o.ok);
    assert!(
        o.stderr
            .contains("is 0.01 s after the previous sample of the moving sender")
            && o.stderr.contains("(--sample-period-s 0.01)")
            && !o.stderr.contains("Ts/2"),
        "{}",
        o.stderr
    );
    // Review item 16: a duplicated time repeats, it does not go backwards.
    let mut rows: Vec<&str> = text.lines().collect();
    rows.insert(6, rows[5]);
    std::fs::write(d.join("dup.csv"), rows.join("\n") + "\n").unwrap();
    let o = track(
        &d,
        &[
            "--mics",
            &mics,
            "--input",
            "dup.csv",
            "--sample-period-s",
            "0.01",
        ],
    );
    assert!(!o.ok);
    assert!(
        o.stderr
            .contains("time 0.03 s repeats the time of the previous record")
            && !o.stderr.contains("goes backwards"),
        "{}",
        o.stderr
    );
}

#[test]
fn the_sample_period_and_the_work_of_a_gap_are_bounded() {
    // Review item 21: --sample-period-s 1e-7 with a 1.5 s gap bridged 1.5e7 ticks.
    let d = dir("period");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    // A static sender: readings that give a fix.
    let cells: Vec<String> = MICS5[..4]
        .iter()
        .map(|m| {
            let p = slow(0.0);
            let d = ((p[0] - m[0]).powi(2) + (p[1] - m[1]).powi(2) + (p[2] - m[2]).powi(2)).sqrt();
            format!("{:e}", d / sound_speed(20.0) + HD_S)
        })
        .collect();
    let mut text = String::from("# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n");
    for t in [0.0, 0.02, 1.52, 1.54] {
        text += &format!("{t},S,{}\n", cells.join(","));
    }
    std::fs::write(d.join("gap.csv"), &text).unwrap();
    let o = track(
        &d,
        &[
            "--mics",
            &mics,
            "--input",
            "gap.csv",
            "--sample-period-s",
            "1e-7",
        ],
    );
    assert!(
        !o.ok
            && o.stderr
                .contains("outside the accepted range [0.0001, 10] s"),
        "{}",
        o.stderr
    );
    // At the smallest period, the 1.5 s gap (15000 ticks) starts over instead.
    let o = track(
        &d,
        &[
            "--mics",
            &mics,
            "--input",
            "gap.csv",
            "--sample-period-s",
            "1e-4",
        ],
    );
    assert!(o.ok, "{}", o.stderr);
    assert_eq!(o.summary["reinitialized"], 1);
    // 0.02 s = 199 ticks bridged before the gap and after it, none for it.
    assert_eq!(o.summary["bridged_ticks"], 2 * 199);
}

#[test]
fn four_microphones_with_one_excluded_are_flagged_unverified() {
    // Verifier item 2: with four microphones the three left always agree: the tracker
    // cannot tell which one is faulty, and says so (flag, summary, warning); with five it
    // can (no flag, the usual warning).
    let d = dir("unverified");
    for m in [4, 5] {
        let mics = write_mics(&d, &format!("mics{m}.toml"), &MICS5[..m]);
        let truth = Run::new(&MICS5[..m], 500).write(&d, "run.csv", |_, k, i, t| {
            Some(if i == 3 && k >= 250 { 6.5535e-3 } else { t })
        });
        let o = track(&d, &["--mics", &mics, "--input", "run.csv"]);
        o.assert_consistent(&truth, &format!("stuck M4 of {m}"));
        assert!(o.ok, "{}", o.stderr);
        let flagged = |l: &serde_json::Value| {
            l["flags"]
                .as_array()
                .is_some_and(|f| f.iter().any(|x| x == "unverified"))
        };
        let n = o.summary["unverified"].as_u64().unwrap();
        if m == 4 {
            assert!(flagged(&o.lines[300]) && !flagged(&o.lines[200]));
            assert!(n > 200, "{n}");
            assert!(
                o.warned("cannot tell which one is faulty")
                    && !o.warned("which agree with each other"),
                "{:?}",
                o.warnings()
            );
        } else {
            assert_eq!(n, 0);
            assert!(o.lines.iter().all(|l| !flagged(l)));
            assert!(
                o.warned("which agree with each other"),
                "{:?}",
                o.warnings()
            );
        }
    }
}

#[test]
fn a_microphone_gated_often_is_warned_about() {
    // Verifier item 5: a late echo on every other reading of M3 for 10 s (not enough in a
    // row to exclude it): 25 % of its readings gated, a warning; fault free: none.
    let d = dir("gated-share");
    let mics = write_mics(&d, "mics.toml", &MICS5[..4]);
    let truth = Run::new(&MICS5[..4], 1000).write(&d, "run.csv", |_, k, i, t| {
        Some(if i == 2 && (250..750).contains(&k) && k % 2 == 0 {
            t + 5e-4
        } else {
            t
        })
    });
    let o = track(&d, &["--mics", &mics, "--input", "run.csv"]);
    o.assert_consistent(&truth, "echo on every other reading of M3");
    assert!(o.ok, "{}", o.stderr);
    assert!(o.summary["gated_readings"].as_u64().unwrap() >= 200);
    assert!(
        o.warned("readings of microphone M3 (25.0 %) were rejected by the gate"),
        "{:?}",
        o.warnings()
    );
    let truth = Run::new(&MICS5[..4], 1000).write(&d, "clean.csv", |_, _, _, t| Some(t));
    let o = track(&d, &["--mics", &mics, "--input", "clean.csv"]);
    o.assert_consistent(&truth, "fault free, 1000 samples");
    assert!(!o.warned("rejected by the gate"), "{:?}", o.warnings());
}
