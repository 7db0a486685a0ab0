//! Screening of recorded channels (carrier slips of whole 25 us periods, Sec. 4.3.3;
//! spikes, level jumps, trend): [`screen`] and what it found ([`Screening`]).

use nalgebra::{DMatrix, DVector};

/// What [`screen`] found in one channel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChannelScreening {
    /// Samples off a whole number of carrier periods (carrier slips, Sec. 4.3.3), relative
    /// to the channel's most common state.
    pub slip_samples: usize,
    /// Runs of consecutive slipped samples.
    pub slip_events: usize,
    /// Isolated outliers (not slips): farther than 8 robust STDs from the running median of
    /// 7 samples.
    pub spikes: usize,
    /// Level jumps left after the repair (a step of the TOF, e.g. a moved microphone): first
    /// differences beyond 10 robust STDs. Reported, not repaired.
    pub jumps: usize,
    /// Slope of the least-squares line, s per s.
    pub trend_s_per_s: f64,
    /// Fraction of the channel's variance the line explains.
    pub trend_variance_fraction: f64,
}

/// Result of [`screen`], one entry per channel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Screening {
    /// Per channel.
    pub channels: Vec<ChannelScreening>,
}

impl Screening {
    /// Outliers of each channel over its samples: spikes plus slip events (a slip, however
    /// long, is undone exactly by whole periods; a spike is interpolated over).
    pub fn outlier_fractions(&self, n_samples: usize) -> Vec<f64> {
        self.channels
            .iter()
            .map(|c| (c.slip_events + c.spikes) as f64 / n_samples.max(1) as f64)
            .collect()
    }
}

/// Median of a slice (NaN for an empty one); reorders a copy.
fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut w = v.to_vec();
    let mid = w.len() / 2;
    let (_, m, _) = w.select_nth_unstable_by(mid, f64::total_cmp);
    let m = *m;
    if w.len() % 2 == 1 {
        m
    } else {
        let lo = w[..mid].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lo + m)
    }
}

/// Robust STD of `v`: 1.4826 MAD, but at least the 90 % quantile of |v - median| / 1.645
/// (quantized data have a zero MAD).
fn robust_sd(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let med = median(v);
    let mut dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
    let mad = 1.4826 * median(&dev);
    let i90 = ((dev.len() as f64 * 0.9) as usize).min(dev.len() - 1);
    let (_, q, _) = dev.select_nth_unstable_by(i90, f64::total_cmp);
    mad.max(*q / 1.645)
}

/// Median of at most 7 values (insertion sort on the stack).
fn small_median(v: &[f64]) -> f64 {
    let mut a = [0.0f64; 7];
    let n = v.len().min(7);
    a[..n].copy_from_slice(&v[..n]);
    for i in 1..n {
        let mut j = i;
        while j > 0 && a[j - 1] > a[j] {
            a.swap(j - 1, j);
            j -= 1;
        }
    }
    if n % 2 == 1 {
        a[n / 2]
    } else {
        0.5 * (a[n / 2 - 1] + a[n / 2])
    }
}

/// Screens one channel and returns its findings and the repaired samples (slips undone,
/// spikes interpolated).
fn screen_channel(x: &[f64], carrier_period_s: f64) -> (ChannelScreening, Vec<f64>) {
    let n = x.len();
    let mut out = ChannelScreening::default();
    let mut y = x.to_vec();
    if n < 8 {
        return (out, y);
    }
    let d: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    let sd_d = robust_sd(&d);
    // Carrier slips: first differences within a quarter period of a non-zero multiple.
    let p = carrier_period_s;
    if p > 0.0 && sd_d.is_finite() && 8.0 * sd_d < 0.25 * p {
        let mut offset = vec![0i64; n];
        let mut cum = 0i64;
        let mut any = false;
        for k in 0..n - 1 {
            let m = (d[k] / p).round();
            if m != 0.0 && (d[k] - m * p).abs() < 0.25 * p {
                cum += m as i64;
                any = true;
            }
            offset[k + 1] = cum;
        }
        // Reference: the most common state.
        let reference = if any {
            let mut sorted = offset.clone();
            sorted.sort_unstable();
            let (mut best, mut best_len, mut i) = (0i64, 0usize, 0usize);
            while i < n {
                let mut j = i;
                while j < n && sorted[j] == sorted[i] {
                    j += 1;
                }
                if j - i > best_len || (j - i == best_len && sorted[i].abs() < best.abs()) {
                    (best, best_len) = (sorted[i], j - i);
                }
                i = j;
            }
            best
        } else {
            0
        };
        let mut in_run = false;
        for (k, o) in offset.iter().enumerate() {
            let slipped = *o != reference;
            if slipped {
                out.slip_samples += 1;
                y[k] -= (o - reference) as f64 * p;
                if !in_run {
                    out.slip_events += 1;
                }
            }
            in_run = slipped;
        }
    }
    // Spikes: residuals from a running median of 7.
    let h = 3usize;
    let r: Vec<f64> = (0..n)
        .map(|k| y[k] - small_median(&y[k.saturating_sub(h)..(k + h + 1).min(n)]))
        .collect();
    let sd_r = robust_sd(&r);
    let spike: Vec<bool> = r
        .iter()
        .map(|v| sd_r > 0.0 && v.abs() > 8.0 * sd_r)
        .collect();
    out.spikes = spike.iter().filter(|s| **s).count();
    if out.spikes > 0 && out.spikes < n {
        let good: Vec<usize> = (0..n).filter(|&k| !spike[k]).collect();
        let mut gi = 0;
        for k in 0..n {
            if !spike[k] {
                continue;
            }
            while gi + 1 < good.len() && good[gi + 1] < k {
                gi += 1;
            }
            let before = good.get(gi).copied().filter(|&g| g < k);
            let after = good.iter().copied().find(|&g| g > k);
            y[k] = match (before, after) {
                (Some(a), Some(b)) => {
                    let w = (k - a) as f64 / (b - a) as f64;
                    y[a] * (1.0 - w) + y[b] * w
                }
                (Some(a), None) => y[a],
                (None, Some(b)) => y[b],
                (None, None) => y[k],
            };
        }
    }
    // Jumps left: first differences beyond 10 robust STDs.
    let d2: Vec<f64> = y.windows(2).map(|w| w[1] - w[0]).collect();
    let sd2 = robust_sd(&d2);
    let med2 = median(&d2);
    out.jumps = d2
        .iter()
        .filter(|v| sd2 > 0.0 && (*v - med2).abs() > 10.0 * sd2)
        .count();
    // Trend.
    let tm = 0.5 * (n as f64 - 1.0);
    let ym = y.iter().sum::<f64>() / n as f64;
    let stt: f64 = (0..n).map(|k| (k as f64 - tm).powi(2)).sum();
    let sty: f64 = y
        .iter()
        .enumerate()
        .map(|(k, v)| (k as f64 - tm) * (v - ym))
        .sum();
    let syy: f64 = y.iter().map(|v| (v - ym).powi(2)).sum();
    let slope = sty / stt;
    out.trend_s_per_s = slope;
    out.trend_variance_fraction = if syy > 0.0 {
        (slope * sty / syy).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (out, y)
}

/// Screens a recording channel by channel for carrier slips (jumps by whole carrier
/// periods, `carrier_period_s`, Sec. 4.3.3), spikes (outliers from a running median), level
/// jumps and a linear trend. Returns the findings and the repaired samples (slips undone,
/// spikes interpolated; the trend is not removed). Needs finite samples.
pub fn screen(
    samples: &DMatrix<f64>,
    sample_period_s: f64,
    carrier_period_s: f64,
) -> (Screening, DMatrix<f64>) {
    let mut repaired = samples.clone();
    let mut sc = Screening::default();
    for j in 0..samples.ncols() {
        let col: Vec<f64> = samples.column(j).iter().copied().collect();
        let (mut c, y) = screen_channel(&col, carrier_period_s);
        c.trend_s_per_s /= sample_period_s;
        repaired.set_column(j, &DVector::from_vec(y));
        sc.channels.push(c);
    }
    (sc, repaired)
}
