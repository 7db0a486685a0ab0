//! Monte Carlo over seeds: parallel runs whose results do not depend on the thread count,
//! sharding for many machines, and a merge that reproduces the single-process result exactly.
//!
//! Run `r` of a sweep with base seed `s` uses the scenario seed [`run_seed`]`(s, r)`; every
//! random stream inside the run derives from that. Runs are collected in run order and the
//! statistics are summed in run order, so one process, any number of threads, or any set of
//! shards merged afterwards give bit-identical numbers.

use std::ops::Range;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};

/// The scenario seed of run `run` in a sweep with base seed `base_seed` (SplitMix64 of the
/// pair): distinct, well-mixed seeds for neighbouring runs.
pub fn run_seed(base_seed: u64, run: u64) -> u64 {
    let mut z = base_seed
        ^ run
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One slice `index` of `count` of a sweep (`--shard I/N`, 1-based on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// Parses `I/N` with `1 <= I <= N`.
    ///
    /// # Errors
    /// A message naming the accepted form.
    pub fn parse(text: &str) -> std::result::Result<Self, String> {
        let bad = || format!("Shard::parse takes I/N with 1 <= I <= N (e.g. 3/8), got {text:?}");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (i, n): (u64, u64) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if i == 0 || n == 0 || i > n {
            return Err(bad());
        }
        Ok(Self {
            index: i - 1,
            count: n,
        })
    }

    /// The runs of this shard out of `total` runs: contiguous, sizes differing by at most 1.
    pub fn runs(&self, total: u64) -> Range<u64> {
        let start = total * self.index / self.count;
        let end = total * (self.index + 1) / self.count;
        start..end
    }
}

/// The metrics of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Run index in the sweep.
    pub run: u64,
    /// Scenario seed used ([`run_seed`]).
    pub seed: u64,
    /// Metric values, in the order of [`MonteCarloResult::metric_names`].
    pub values: Vec<f64>,
}

/// Statistics of one metric over the runs. A statistic the runs do not define is `None`
/// (`null` in JSON): all of them for 0 runs (an empty shard), the standard deviation and the
/// confidence interval for 1 run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricSummary {
    /// Metric name, e.g. `tracking_error_mm.std.y`.
    pub name: String,
    /// Number of runs.
    pub runs: u64,
    /// Sample mean (runs >= 1).
    pub mean: Option<f64>,
    /// Sample standard deviation, n - 1 in the denominator (runs >= 2).
    pub std: Option<f64>,
    /// Smallest value (runs >= 1).
    pub min: Option<f64>,
    /// Largest value (runs >= 1).
    pub max: Option<f64>,
    /// 95 % confidence interval of the mean (Student t), lower end (runs >= 2).
    pub ci95_low: Option<f64>,
    /// 95 % confidence interval of the mean, upper end (runs >= 2).
    pub ci95_high: Option<f64>,
}

/// The result of a sweep or of one shard of it: what is written to a result file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloResult {
    /// File format version.
    pub format: String,
    /// Scenario name.
    pub scenario: String,
    /// Base seed of the sweep.
    pub base_seed: u64,
    /// Runs in the whole sweep (all shards).
    pub total_runs: u64,
    /// Names of the metrics each run records.
    pub metric_names: Vec<String>,
    /// The runs held here, in run order.
    pub records: Vec<RunRecord>,
}

/// The format string of result files.
pub const RESULT_FORMAT: &str = "ultrapose-montecarlo/1";

/// The largest metric value a result file may hold: every metric is an error magnitude in
/// mm (`tracking_error_mm.std.y`), at least 0, and 1e9 mm (1000 km) is far beyond any run of
/// an arm; a larger one is a damaged or edited file (and would overflow the statistics:
/// 1e308 gave a standard deviation of infinity).
pub const MAX_METRIC_MM: f64 = 1e9;

/// A result file: the result and the content hash of it ([`MonteCarloResult::content_hash`]),
/// written by the run that made it and checked by [`MonteCarloResult::from_file_json`].
#[derive(Serialize, Deserialize)]
struct ResultFile {
    #[serde(flatten)]
    result: MonteCarloResult,
    content_hash: Option<String>,
}

/// 64-bit FNV-1a, the content hash of result files: it detects edits and damage (a changed
/// digit, a cut file), not a forger.
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes(s.as_bytes());
    }
}

/// Two-sided 97.5 % quantile of Student's t with `dof` degrees of freedom (Cornish-Fisher
/// expansion about the normal quantile; better than 1e-3 for dof >= 3, exact limit 1.95996).
fn t975(dof: u64) -> f64 {
    let z = 1.959_963_984_540_054_f64;
    match dof {
        0 => f64::NAN,
        1 => 12.706_204_736,
        2 => 4.302_652_730,
        _ => {
            let v = dof as f64;
            let (z3, z5, z7) = (z.powi(3), z.powi(5), z.powi(7));
            z + (z3 + z) / (4.0 * v)
                + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * v * v)
                + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * v * v * v)
        }
    }
}

impl MonteCarloResult {
    /// Summary statistics of every metric, summed in run order (see [`MetricSummary`] for
    /// the statistics 0 or 1 runs leave undefined).
    pub fn summary(&self) -> Vec<MetricSummary> {
        let n = self.records.len() as u64;
        self.metric_names
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let values = self.records.iter().map(|r| r.values[k]);
                let mean = (n >= 1).then(|| values.clone().sum::<f64>() / n as f64);
                let std = mean.filter(|_| n >= 2).map(|mean| {
                    let var = values.clone().map(|v| (v - mean) * (v - mean)).sum::<f64>()
                        / (n - 1) as f64;
                    var.sqrt()
                });
                let half = std.map(|std| t975(n - 1) * std / (n as f64).sqrt());
                let min = values.clone().reduce(f64::min);
                let max = values.reduce(f64::max);
                // The rounded sum of equal values can land an ulp outside them.
                let mean = mean.zip(min.zip(max)).map(|(m, (lo, hi))| m.clamp(lo, hi));
                // A metric that is never negative (an error magnitude) has a non-negative
                // mean: the interval is cut at 0, which keeps its coverage.
                let floor = if min.is_some_and(|m| m >= 0.0) {
                    0.0
                } else {
                    f64::NEG_INFINITY
                };
                MetricSummary {
                    name: name.clone(),
                    runs: n,
                    mean,
                    std,
                    min,
                    max,
                    ci95_low: mean.zip(half).map(|(m, h)| (m - h).max(floor)),
                    ci95_high: mean.zip(half).map(|(m, h)| m + h),
                }
            })
            .collect()
    }

    /// The content hash of the result: `fnv1a64:` and 16 hex digits of the 64-bit FNV-1a of
    /// every field (the values by their bits, so any change of a value changes it).
    pub fn content_hash(&self) -> String {
        let mut h = Fnv1a::new();
        h.str(&self.format);
        h.str(&self.scenario);
        h.u64(self.base_seed);
        h.u64(self.total_runs);
        h.u64(self.metric_names.len() as u64);
        for n in &self.metric_names {
            h.str(n);
        }
        h.u64(self.records.len() as u64);
        for r in &self.records {
            h.u64(r.run);
            h.u64(r.seed);
            h.u64(r.values.len() as u64);
            for v in &r.values {
                h.u64(v.to_bits());
            }
        }
        format!("fnv1a64:{:016x}", h.0)
    }

    /// The result file's text: the result as JSON with its [`MonteCarloResult::content_hash`].
    ///
    /// # Errors
    /// Serialization fails (not for a result of finite values).
    pub fn to_file_json(&self) -> Result<String> {
        serde_json::to_string(&ResultFile {
            result: self.clone(),
            content_hash: Some(self.content_hash()),
        })
        .map_err(|e| SimError::InvalidResultFile {
            source_name: "(result)".into(),
            message: format!("cannot be written as JSON: {e}"),
        })
    }

    /// Reads a result file written by [`MonteCarloResult::to_file_json`], named `source_name`
    /// in errors, and checks it ([`MonteCarloResult::check`]).
    ///
    /// # Errors
    /// [`SimError::InvalidResultFile`] naming the file: not JSON of the format, no content
    /// hash, a hash that differs from the content's (the file was edited or damaged), or a
    /// value out of range.
    pub fn from_file_json(text: &str, source_name: &str) -> Result<Self> {
        let bad = |message: String| SimError::InvalidResultFile {
            source_name: source_name.into(),
            message,
        };
        let file: ResultFile = serde_json::from_str(text).map_err(|e| {
            bad(format!(
                "not a Monte Carlo result file ({RESULT_FORMAT}): {e}"
            ))
        })?;
        if file.result.format != RESULT_FORMAT {
            return Err(bad(format!(
                "format {:?}; accepted: {RESULT_FORMAT:?}",
                file.result.format
            )));
        }
        let Some(stored) = file.content_hash else {
            return Err(bad(
                "no content_hash: not written by MonteCarloResult::to_file_json of this version; \
                 run the shard again"
                    .into(),
            ));
        };
        let actual = file.result.content_hash();
        if stored != actual {
            return Err(bad(format!(
                "content hash {actual} differs from the stored content_hash {stored}: the file \
                 was edited or damaged after it was written; run the shard again"
            )));
        }
        file.result.check().map_err(bad)?;
        Ok(file.result)
    }

    /// Checks what a result file must hold: every run inside the sweep, with the seed
    /// [`run_seed`] gives it and one value per metric, each value finite and, for a metric in
    /// mm, in `[0, MAX_METRIC_MM]`.
    ///
    /// # Errors
    /// What is wrong, naming the run and the metric.
    pub fn check(&self) -> std::result::Result<(), String> {
        for r in &self.records {
            if r.run >= self.total_runs {
                return Err(format!(
                    "run {} is outside the sweep's runs 0..{}",
                    r.run, self.total_runs
                ));
            }
            let seed = run_seed(self.base_seed, r.run);
            if r.seed != seed {
                return Err(format!(
                    "run {} has seed {}, but base seed {} gives it seed {seed}",
                    r.run, r.seed, self.base_seed
                ));
            }
            if r.values.len() != self.metric_names.len() {
                return Err(format!(
                    "run {} has {} values for {} metrics",
                    r.run,
                    r.values.len(),
                    self.metric_names.len()
                ));
            }
            for (v, name) in r.values.iter().zip(&self.metric_names) {
                let in_mm = name.contains("_mm.") || name.ends_with("_mm");
                let ok = v.is_finite() && (!in_mm || (0.0..=MAX_METRIC_MM).contains(v));
                if !ok {
                    let accepted = if in_mm {
                        format!("[0, {MAX_METRIC_MM:e}] mm")
                    } else {
                        "a finite number".into()
                    };
                    // 1e308 as written, not as 309 digits.
                    let shown = if v.abs() >= 1e9 {
                        format!("{v:e}")
                    } else {
                        format!("{v}")
                    };
                    return Err(format!(
                        "run {}, metric {name}: {shown} is outside the accepted range {accepted}",
                        r.run
                    ));
                }
            }
        }
        Ok(())
    }

    /// Combines shard results of one sweep into the result one process would have produced.
    ///
    /// # Errors
    /// [`SimError::Merge`] when the parts belong to different
    /// sweeps (scenario, seed, runs, metrics), overlap, leave runs missing, or fail
    /// [`MonteCarloResult::check`].
    pub fn merge(parts: Vec<Self>) -> Result<Self> {
        let bad = |message: String| SimError::Merge { message };
        let Some(first) = parts.first() else {
            return Err(bad("no result files".into()));
        };
        let mut merged = Self {
            records: Vec::new(),
            ..first.clone()
        };
        for (i, p) in parts.iter().enumerate() {
            if p.format != RESULT_FORMAT {
                return Err(bad(format!(
                    "part {} has format {:?}, expected {RESULT_FORMAT:?}",
                    i + 1,
                    p.format
                )));
            }
            if let Err(message) = p.check() {
                return Err(bad(format!("part {}: {message}", i + 1)));
            }
            if p.scenario != first.scenario
                || p.base_seed != first.base_seed
                || p.total_runs != first.total_runs
                || p.metric_names != first.metric_names
            {
                return Err(bad(format!(
                    "part {} is from another sweep (scenario, seed, run count or metrics differ)",
                    i + 1
                )));
            }
            merged.records.extend(p.records.iter().cloned());
        }
        merged.records.sort_by_key(|r| r.run);
        for (expected, r) in (0..merged.total_runs).zip(&merged.records) {
            if r.run < expected {
                return Err(bad(format!(
                    "run {} is duplicated (two parts hold it: the same shard twice?)",
                    r.run
                )));
            }
            if r.run > expected {
                // A whole shard's runs are usually missing together: name the range.
                return Err(bad(if r.run == expected + 1 {
                    format!("run {expected} is missing")
                } else {
                    format!(
                        "runs {expected}..{} are missing (a shard not given?)",
                        r.run - 1
                    )
                }));
            }
        }
        if merged.records.len() as u64 != merged.total_runs {
            return Err(bad(format!(
                "runs {}..{} are missing ({} of {} present)",
                merged.records.len(),
                merged.total_runs,
                merged.records.len(),
                merged.total_runs
            )));
        }
        Ok(merged)
    }
}

/// Runs `runs` of a sweep, in parallel on `threads` threads (all cores when `None`), calling
/// `run(index, seed)` for each and `progress()` after each. The records come back in run order
/// whatever the thread count.
///
/// # Errors
/// The first failing run's error (by run order).
pub fn run_sweep<F>(
    runs: Range<u64>,
    base_seed: u64,
    threads: Option<usize>,
    progress: &(dyn Fn() + Sync),
    run: F,
) -> Result<Vec<RunRecord>>
where
    F: Fn(u64, u64) -> Result<Vec<f64>> + Sync,
{
    let body = || {
        runs.clone()
            .into_par_iter()
            .map(|r| {
                let seed = run_seed(base_seed, r);
                let values = run(r, seed);
                progress();
                values.map(|values| RunRecord {
                    run: r,
                    seed,
                    values,
                })
            })
            .collect::<Vec<_>>()
    };
    in_thread_pool(threads, body)?.into_iter().collect()
}

/// `body()` run in a rayon pool of `threads` threads (at least one), or in the global pool
/// (all cores) when `None`: the thread count of [`run_sweep`] and of the study crate's pieces.
///
/// # Errors
/// [`SimError::Threads`] when the pool cannot be built.
pub fn in_thread_pool<R: Send>(
    threads: Option<usize>,
    body: impl FnOnce() -> R + Send,
) -> Result<R> {
    match threads {
        Some(t) => Ok(rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build()
            .map_err(|e| SimError::Threads {
                threads: t,
                message: e.to_string(),
            })?
            .install(body)),
        None => Ok(body()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fake_run(_r: u64, seed: u64) -> Result<Vec<f64>> {
        // A deterministic function of the seed with irregular values.
        let x = (seed % 1_000_003) as f64 / 1_000_003.0;
        Ok(vec![x, (x * 17.0).sin()])
    }

    fn sweep(runs: Range<u64>, threads: usize) -> MonteCarloResult {
        MonteCarloResult {
            format: RESULT_FORMAT.into(),
            scenario: "test".into(),
            base_seed: 7,
            total_runs: 40,
            metric_names: vec!["a".into(), "b".into()],
            records: run_sweep(runs, 7, Some(threads), &|| {}, fake_run).unwrap(),
        }
    }

    #[test]
    fn results_are_identical_for_any_thread_count_and_after_merging_shards() {
        let one = sweep(0..40, 1);
        let two = sweep(0..40, 2);
        assert_eq!(one, two);
        let shards: Vec<MonteCarloResult> = (1..=3)
            .map(|i| sweep(Shard::parse(&format!("{i}/3")).unwrap().runs(40), 2))
            .collect();
        let merged = MonteCarloResult::merge(shards.into_iter().rev().collect()).unwrap();
        assert_eq!(merged, one);
        // Bit-identical statistics.
        assert_eq!(merged.summary(), one.summary());
    }

    #[test]
    fn result_files_carry_a_content_hash_that_merge_input_is_checked_against() {
        let a = sweep(0..20, 1);
        let text = a.to_file_json().unwrap();
        assert_eq!(
            MonteCarloResult::from_file_json(&text, "a.json").unwrap(),
            a
        );
        // Any value changed: the hash differs.
        let mut edited = a.clone();
        edited.records[3].values[1] = f64::from_bits(edited.records[3].values[1].to_bits() ^ 1);
        assert_ne!(edited.content_hash(), a.content_hash());
        let forged = text.replacen("\"values\":[", "\"values\":[1e308,", 1);
        let e = MonteCarloResult::from_file_json(&forged, "a.json").unwrap_err();
        assert!(e.to_string().starts_with("a.json: "), "{e}");
        // A file without a hash (or of another program) is refused.
        let bare = serde_json::to_string(&a).unwrap();
        let e = MonteCarloResult::from_file_json(&bare, "old.json").unwrap_err();
        assert!(e.to_string().contains("no content_hash"), "{e}");
    }

    #[test]
    fn values_out_of_range_are_refused_even_with_a_matching_hash() {
        let mut r = sweep(0..20, 1);
        r.metric_names = vec!["error_mm.max.x".into(), "b".into()];
        for r in &mut r.records {
            r.values[0] = r.values[0].abs();
        }
        assert!(r.check().is_ok());
        let named = |f: &dyn Fn(&mut MonteCarloResult)| {
            let mut bad = r.clone();
            f(&mut bad);
            // Re-hashed, as someone editing it with the hash in mind would.
            let text = bad.to_file_json().unwrap();
            match MonteCarloResult::from_file_json(&text, "s.json") {
                Err(e) => e.to_string(),
                Ok(_) => panic!("accepted"),
            }
        };
        let run = r.records[2].run;
        assert_eq!(
            named(&|b| b.records[2].values[0] = 1e308),
            format!(
                "s.json: run {run}, metric error_mm.max.x: 1e308 is outside the accepted \
                 range [0, 1e9] mm"
            )
        );
        assert!(
            named(&|b| b.records[2].values[0] = -5.0)
                .contains("-5 is outside the accepted range [0, 1e9] mm")
        );
        // Not a JSON number at all (written as null), so checked on the value.
        let mut inf = r.clone();
        inf.records[2].values[1] = f64::INFINITY;
        assert!(
            inf.check()
                .unwrap_err()
                .contains("metric b: inf is outside the accepted range a finite number")
        );
        assert!(named(&|b| b.records[2].seed += 1).contains("base seed 7 gives it seed"));
        assert!(
            named(&|b| b.records[2].values.pop().map(drop).unwrap_or(()))
                .contains("has 1 values for 2 metrics")
        );
        assert!(named(&|b| b.records[2].run = 99).contains("outside the sweep's runs 0..40"));
        // merge checks parts built in code too.
        let mut bad = r.clone();
        bad.records[0].values[0] = -5.0;
        let e = MonteCarloResult::merge(vec![bad]).unwrap_err().to_string();
        assert!(e.contains("part 1: run"), "{e}");
    }

    #[test]
    fn merge_rejects_missing_and_foreign_parts() {
        let a = sweep(0..20, 1);
        assert!(
            MonteCarloResult::merge(vec![a.clone()])
                .unwrap_err()
                .to_string()
                .contains("missing")
        );
        // A whole shard left out is named as a range.
        let all = sweep(0..40, 1);
        let part = |r: std::ops::Range<u64>| MonteCarloResult {
            records: all
                .records
                .iter()
                .filter(|x| r.contains(&x.run))
                .cloned()
                .collect(),
            ..all.clone()
        };
        let err = MonteCarloResult::merge(vec![part(0..10), part(20..40)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("runs 10..19 are missing"), "{err}");
        let mut other = sweep(20..40, 1);
        other.base_seed = 8;
        assert!(MonteCarloResult::merge(vec![a.clone(), other]).is_err());
        assert!(
            MonteCarloResult::merge(vec![a.clone(), a])
                .unwrap_err()
                .to_string()
                .contains("duplicated")
        );
    }

    #[test]
    fn shards_partition_the_runs() {
        for n in 1..7 {
            let mut covered = Vec::new();
            for i in 1..=n {
                covered.extend(Shard::parse(&format!("{i}/{n}")).unwrap().runs(23));
            }
            assert_eq!(covered, (0..23).collect::<Vec<_>>());
        }
        assert!(
            Shard::parse("0/3").is_err()
                && Shard::parse("4/3").is_err()
                && Shard::parse("x").is_err()
        );
    }

    #[test]
    fn confidence_interval_uses_student_t() {
        // t_{0.975} for 4 and 30 degrees of freedom: 2.776445, 2.042272 (tables); the
        // expansion is good to 1e-2 at 4 and 1e-4 at 30.
        assert!((t975(4) - 2.776_445).abs() < 1e-2);
        assert!((t975(30) - 2.042_272).abs() < 1e-4);
        let r = MonteCarloResult {
            format: RESULT_FORMAT.into(),
            scenario: "s".into(),
            base_seed: 0,
            total_runs: 3,
            metric_names: vec!["m".into()],
            records: (0..3)
                .map(|i| RunRecord {
                    run: i,
                    seed: 0,
                    values: vec![i as f64],
                })
                .collect(),
        };
        let s = &r.summary()[0];
        assert_eq!(
            (s.mean, s.std, s.min, s.max),
            (Some(1.0), Some(1.0), Some(0.0), Some(2.0))
        );
        assert!((s.ci95_high.unwrap() - (1.0 + 4.302_652_730 / 3f64.sqrt())).abs() < 1e-9);
    }

    #[test]
    fn mean_stays_inside_the_values_and_magnitudes_keep_a_non_negative_interval() {
        let result = |values: &[f64]| MonteCarloResult {
            format: RESULT_FORMAT.into(),
            scenario: "s".into(),
            base_seed: 0,
            total_runs: values.len() as u64,
            metric_names: vec!["m".into()],
            records: values
                .iter()
                .enumerate()
                .map(|(i, v)| RunRecord {
                    run: i as u64,
                    seed: 0,
                    values: vec![*v],
                })
                .collect(),
        };
        // 1000 equal values whose rounded sum / 1000 is not the value.
        let v = 0.019_595_879_261_424_81;
        let s = &result(&vec![v; 1000]).summary()[0];
        assert!(s.mean.unwrap() <= s.max.unwrap() && s.mean.unwrap() >= s.min.unwrap());
        // Two error magnitudes: the t-interval would reach below 0.
        let s = &result(&[0.01, 0.13]).summary()[0];
        assert_eq!(s.ci95_low, Some(0.0));
        assert!(s.ci95_high.unwrap() > 0.5);
        // A signed metric keeps its negative lower end.
        let s = &result(&[-0.01, 0.13]).summary()[0];
        assert!(s.ci95_low.unwrap() < 0.0);
    }

    #[test]
    fn zero_and_one_runs_leave_undefined_statistics_empty() {
        let result = |records: Vec<RunRecord>| MonteCarloResult {
            format: RESULT_FORMAT.into(),
            scenario: "s".into(),
            base_seed: 0,
            total_runs: 3,
            metric_names: vec!["m".into()],
            records,
        };
        let empty = &result(Vec::new()).summary()[0];
        assert_eq!(
            (empty.runs, empty.mean, empty.std, empty.min, empty.max),
            (0, None, None, None, None)
        );
        assert_eq!((empty.ci95_low, empty.ci95_high), (None, None));
        let json = serde_json::to_string(empty).unwrap();
        assert!(
            json.contains("\"mean\":null") && !json.contains("inf"),
            "{json}"
        );
        let one = &result(vec![RunRecord {
            run: 0,
            seed: 0,
            values: vec![2.5],
        }])
        .summary()[0];
        assert_eq!(
            (one.mean, one.min, one.max),
            (Some(2.5), Some(2.5), Some(2.5))
        );
        assert_eq!((one.std, one.ci95_low, one.ci95_high), (None, None, None));
    }
}
