//! Per-axis error statistics accumulated on the fly (no stored series needed).

use nalgebra::Vector3;

/// Running max |e|, mean and mean square of a 3-vector signal.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisStats {
    count: u64,
    max_abs: [f64; 3],
    max_time_s: [f64; 3],
    sum: [f64; 3],
    sum_sq: [f64; 3],
}

/// Summary statistics per axis, in the signal's unit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AxisSummary {
    /// max |e| per axis.
    pub max: [f64; 3],
    /// Time of max |e| per axis, s.
    pub max_time_s: [f64; 3],
    /// Standard deviation per axis (population, about the mean).
    pub std: [f64; 3],
    /// Root mean square per axis.
    pub rms: [f64; 3],
    /// Mean per axis.
    pub mean: [f64; 3],
    /// Number of samples.
    pub samples: u64,
}

impl AxisStats {
    /// Adds the sample `e` taken at time `t_s`.
    pub fn push(&mut self, e: &Vector3<f64>, t_s: f64) {
        self.count += 1;
        for i in 0..3 {
            if e[i].abs() > self.max_abs[i] {
                self.max_abs[i] = e[i].abs();
                self.max_time_s[i] = t_s;
            }
            self.sum[i] += e[i];
            self.sum_sq[i] += e[i] * e[i];
        }
    }

    /// The statistics, scaled by `scale` (e.g. 1e3 for mm from m). Zeros for no samples.
    pub fn summary(&self, scale: f64) -> AxisSummary {
        let n = self.count.max(1) as f64;
        let mut out = AxisSummary {
            max: [0.0; 3],
            max_time_s: self.max_time_s,
            std: [0.0; 3],
            rms: [0.0; 3],
            mean: [0.0; 3],
            samples: self.count,
        };
        for i in 0..3 {
            let mean = self.sum[i] / n;
            let mean_sq = self.sum_sq[i] / n;
            out.max[i] = self.max_abs[i] * scale;
            out.mean[i] = mean * scale;
            out.rms[i] = mean_sq.sqrt() * scale;
            out.std[i] = (mean_sq - mean * mean).max(0.0).sqrt() * scale;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_known_signal() {
        let mut s = AxisStats::default();
        for k in 0..4 {
            s.push(&Vector3::new([1.0, -1.0, 3.0, -3.0][k], 2.0, 0.0), k as f64);
        }
        let m = s.summary(1.0);
        assert_eq!(m.max, [3.0, 2.0, 0.0]);
        assert_eq!(m.max_time_s[0], 2.0);
        assert!((m.rms[0] - 5f64.sqrt()).abs() < 1e-15);
        assert!((m.std[0] - 5f64.sqrt()).abs() < 1e-15);
        assert!(m.std[1].abs() < 1e-15 && (m.rms[1] - 2.0).abs() < 1e-15);
        assert_eq!(m.samples, 4);
    }
}
