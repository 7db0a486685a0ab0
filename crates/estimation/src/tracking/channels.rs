//! The channels' fault handling after the first fix (see [`Tracker`], "Faulty channels"):
//! screening while the prediction is uncertain, exclusion on the gate's evidence and its
//! confirmation, re-fixes, readmission, the drift test, and the ambiguity of an inconsistent
//! start.

use nalgebra::{Matrix3, Point3, Vector3};
use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD, chi_square_p_value};
use ultrapose_acoustics::multilateration::Fix;
use ultrapose_acoustics::tof::{inverse_velocity_tof, inverse_velocity_tof_gradient};

use crate::error::Result;

use super::Tracker;
use super::fixes::*;
use super::output::*;

impl Tracker {
    pub(super) fn exclude(&mut self, channel: usize) {
        self.excluded[channel] = true;
        self.drift_excluded[channel] = false;
        self.readmit_sum[channel] = 0.0;
        self.agree_run[channel] = 0;
        self.gated_run[channel] = 0;
    }

    /// The ambiguity of an inconsistent start ([`TrackOutput::inconsistent_start`]), m^2,
    /// added to [`TrackOutput::error_covariance_m2`]: the readings disagree and nothing told
    /// which one lies, so the truth is near one of the candidate static fixes of the present
    /// readings (`tof_s`, usable and not excluded, four or more): the fix of all of them (the
    /// model is off, e.g. the air) or one of the leave-one-out fixes (one reading is off by
    /// an echo or a carrier slip). With `d_c` each candidate's distance from the estimate `y`
    /// (m) and `P_c` the largest of their covariances (at the unscaled fix noise
    /// [`TrackerConfig::fix_tof_std_s`]):
    ///
    /// `A = sum_c d_c d_c^T + P_c`,
    ///
    /// so that each candidate is within one standard deviation of `A` (`d_c^T A^-1 d_c < 1`).
    /// The EKF's covariance, with the noise scaled to the disagreement, averages the bias of
    /// a wrong reading as if it were white noise and covers a candidate only while the
    /// candidates agree. With fewer than four readings the last `A` is kept; once the
    /// readings agree the candidates meet at the estimate and `A` shrinks to the fix's
    /// covariance. Does not allocate.
    pub(super) fn start_ambiguity_m2(
        &mut self,
        tof_s: &[Option<f64>],
        y: Point3<f64>,
    ) -> Matrix3<f64> {
        let m = self.n_channels();
        let mut work = std::mem::take(&mut self.ambiguity_work);
        let mut scratch = std::mem::take(&mut self.scratch);
        for i in 0..m {
            work[i] = usable(tof_s[i]).filter(|_| !self.excluded[i]);
        }
        if work.iter().filter(|t| t.is_some()).count() >= 4 {
            let mut ctx = self.fix_context(Some(y));
            ctx.sigma_s = self.config.fix_tof_std_s;
            let mut spread = Matrix3::zeros();
            let mut widest = Matrix3::zeros();
            let mut candidates = 0;
            let mut add = |f: Fix| {
                let d = f.position_m - y;
                spread += d * d.transpose();
                if f.covariance_m2.trace() > widest.trace() {
                    widest = f.covariance_m2;
                }
                candidates += 1;
            };
            if let Some(f) = ctx.locate(&work, Some(y)) {
                add(f);
            }
            for i in 0..m {
                if work[i].is_none() {
                    continue;
                }
                scratch.copy_from_slice(&work);
                scratch[i] = None;
                if let Some(f) = ctx.locate(&scratch, Some(y)) {
                    add(f);
                }
            }
            let a = spread + widest;
            if candidates > 0 && a.iter().all(|v| v.is_finite()) {
                self.ambiguity_last = (a + a.transpose()) * 0.5;
            }
        }
        self.ambiguity_work = work;
        self.scratch = scratch;
        self.ambiguity_last
    }

    /// The drift test (five or more readings): a receiver whose readings drift slowly (a
    /// few us/s) is followed by the filter, which then gates the healthy channels, before
    /// its own innovations leave the gate. While no reading is gated, each sample's readings
    /// (not excluded) are fitted by one Gauss-Newton step from the estimate, weighted by the
    /// variance `v_i = R_i / n + c_i^2` of a mean over `n` samples (`c_i^2` the slow noise of
    /// [`TrackOutput::error_covariance_m2`], which does not average out); the residuals are
    /// averaged over [`DRIFT_SAMPLES`] (reset when the set of channels changes). With the
    /// mean residual `r`, `T = sum r_i^2 / v_i` is chi-square with `k - 3` degrees of
    /// freedom, and `T_i = T - r_i^2 / (v_i (1 - h_ii))` (`h_ii` the leverage) is what is
    /// left without a bias on channel `i` (`k - 4`). When `T` is implausible (p below
    /// [`P_VALUE_THRESHOLD`]), exactly one `T_i` is plausible (p at least 1e-2) and every
    /// other below [`CONFIRM_P_VALUE`], channel `i` is excluded and the filter re-fixed
    /// without it if far. Returns the readings of the re-fix, if any. Does not allocate.
    pub(super) fn drift_test(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
        gated: u64,
    ) -> Result<Option<u32>> {
        let m = self.n_channels();
        // A gated reading is far off: the gate's decision (decide_persistent) handles it, and
        // the linear fit below would not (its error is not linear in so large a bias).
        if gated != 0 {
            self.drift_n = 0;
            return Ok(None);
        }
        let mut set = 0u64;
        if m <= 64 {
            for i in 0..m {
                if usable(input.tof_s[i]).is_some() && !self.excluded[i] {
                    set |= 1 << i;
                }
            }
        }
        let k = set.count_ones();
        if k < 5 {
            self.drift_n = 0;
            return Ok(None);
        }
        if set != self.drift_set {
            self.drift_set = set;
            self.drift_n = 0;
        }
        let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        let atm = self.atmosphere();
        let comp = self.est.is_compensated().then(|| self.est.compensation());
        let n_next = self.drift_n.saturating_add(1);
        let n_eff = if n_next <= DRIFT_SAMPLES {
            f64::from(n_next)
        } else {
            let a = 1.0 / f64::from(DRIFT_SAMPLES);
            (2.0 - a) / a
        };
        let mut info = Matrix3::zeros();
        let mut rhs = Vector3::zeros();
        for i in 0..m {
            if set & (1 << i) == 0 {
                continue;
            }
            let mic = self.est.ekf().config().microphones[i];
            let (corr, ratio, extra) = comp.map_or((0.0, 1.0, 0.0), |c| {
                (
                    c[i].correction_s,
                    c[i].turbulence_ratio,
                    c[i].extra_variance_s2.max(0.0),
                )
            });
            let d = (mic - y).norm();
            let r = self.est.ekf().config().noise.variance_s2(d, ratio, extra);
            let v = r / n_eff + self.slow_variance_s2(d, ratio, extra);
            let z = usable(input.tof_s[i]).unwrap_or(0.0) - corr;
            let nu = z - inverse_velocity_tof(&atm, &y, &mic);
            if !(v.is_finite() && v > 0.0 && nu.is_finite()) {
                self.drift_n = 0;
                return Ok(None);
            }
            let g = inverse_velocity_tof_gradient(&atm, &y, &mic);
            info += g * g.transpose() / v;
            rhs += g * (nu / v);
            self.drift_nu[i] = nu;
            self.drift_v[i] = v;
        }
        let Some(cov) = info.try_inverse() else {
            self.drift_n = 0;
            return Ok(None);
        };
        let delta = cov * rhs;
        let a = 1.0 / f64::from(n_next.min(DRIFT_SAMPLES));
        for i in 0..m {
            if set & (1 << i) == 0 {
                continue;
            }
            let mic = self.est.ekf().config().microphones[i];
            let g = inverse_velocity_tof_gradient(&atm, &y, &mic);
            let res = self.drift_nu[i] - g.dot(&delta);
            self.drift_mean[i] = if self.drift_n == 0 {
                res
            } else {
                self.drift_mean[i] + a * (res - self.drift_mean[i])
            };
        }
        self.drift_n = n_next;
        if self.drift_n < DRIFT_MIN_SAMPLES {
            return Ok(None);
        }
        let mut t = 0.0;
        for i in 0..m {
            if set & (1 << i) != 0 {
                t += self.drift_mean[i] * self.drift_mean[i] / self.drift_v[i];
            }
        }
        let dof = k as usize - 3;
        let p_all = chi_square_p_value(t, dof);
        if p_all.is_nan() || p_all >= P_VALUE_THRESHOLD {
            return Ok(None);
        }
        let mut culprit = None;
        let mut plausible = 0;
        let mut clear = true;
        for i in 0..m {
            if set & (1 << i) == 0 {
                continue;
            }
            let mic = self.est.ekf().config().microphones[i];
            let g = inverse_velocity_tof_gradient(&atm, &y, &mic);
            let h = (g.transpose() * cov * g)[(0, 0)] / self.drift_v[i];
            if h >= 1.0 - 1e-9 {
                continue;
            }
            let ti = t - self.drift_mean[i] * self.drift_mean[i] / (self.drift_v[i] * (1.0 - h));
            let p = chi_square_p_value(ti.max(0.0), dof - 1);
            if p >= 1e-2 {
                plausible += 1;
                culprit = Some(i);
            } else if p >= CONFIRM_P_VALUE {
                clear = false;
            }
        }
        let (Some(c), 1, true) = (culprit, plausible, clear) else {
            return Ok(None);
        };
        self.exclude(c);
        self.drift_excluded[c] = true;
        self.drift_n = 0;
        // Re-fix without it if the filter, which followed it, is far from the others' fix.
        for j in 0..m {
            self.work[j] = usable(input.tof_s[j]).filter(|_| !self.excluded[j]);
        }
        let fix = self.fix_context(Some(y)).locate(&self.work, Some(y));
        if let Some(f) = fix
            && consistent(&f) != Some(false)
            && self.far_from_estimate(&f, y)
            && self.set_from_fix(&f, input.nominal_m)?
        {
            self.mirror_plane = None;
            self.gated_run.iter_mut().for_each(|g| *g = 0);
            return Ok(Some(f.channels as u32));
        }
        Ok(None)
    }

    pub(super) fn excluded_mask(&self) -> u64 {
        self.excluded
            .iter()
            .enumerate()
            .filter(|(i, e)| **e && *i < 64)
            .fold(0, |m, (i, _)| m | 1 << i)
    }

    /// A sample with a gated reading: if all present readings (not excluded) agree with each
    /// other and their fix is far from the estimate, re-fixes there. Returns the readings of the fix if it did.
    pub(super) fn refix_if_disagreeing(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
    ) -> Result<Option<u32>> {
        let m = self.n_channels();
        for i in 0..m {
            self.work[i] = usable(input.tof_s[i]).filter(|_| !self.excluded[i]);
        }
        if self.work.iter().filter(|t| t.is_some()).count() < 4 {
            return Ok(None);
        }
        let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        let mut scratch = std::mem::take(&mut self.scratch);
        let r = self.fix_context(Some(y)).robust(&self.work, &mut scratch);
        self.scratch = scratch;
        let fix = match r {
            Robust::Consistent { fix, tested: true } => fix,
            Robust::Outlier { fix, .. } => fix,
            _ => return Ok(None),
        };
        if !self.far_from_estimate(&fix, y) || !self.set_from_fix(&fix, input.nominal_m)? {
            return Ok(None);
        }
        self.mirror_plane = None;
        Ok(Some(fix.channels as u32))
    }

    /// Screens the readings (`self.work`, four or more) of a sample while the prediction is
    /// too uncertain to gate them ([`UNCERTAIN_POSITION_STD_M`]): `pred` the predicted
    /// position, `pred_cov` its covariance (m, m^2).
    ///
    /// The static fix of all of them agreeing (chi-square test): nothing to screen. Five or
    /// more with one outlier (drop-one, [`FixContext::robust`]): that reading. Otherwise the
    /// leave-one-out fixes tested against the prediction ([`FixContext::leave_one_out`])
    /// name it, or the sample is ambiguous (a prediction decimetres wide cannot tell which
    /// of four readings lies). Does not allocate.
    pub(super) fn screen_uncertain(
        &mut self,
        pred: Point3<f64>,
        pred_cov: &Matrix3<f64>,
    ) -> Screen {
        let m = self.n_channels();
        let n = self.work.iter().filter(|t| t.is_some()).count();
        if n < 4 || m > 64 {
            return Screen::Clear;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let ctx = self.fix_context(Some(pred));
        let decision = match ctx.robust(&self.work, &mut scratch) {
            Robust::Consistent { .. } | Robust::Unwrapped { .. } | Robust::Failed => Screen::Clear,
            Robust::Outlier { channel, .. } => Screen::Outlier(channel),
            Robust::Inconsistent { .. } => ctx
                .leave_one_out(&self.work, &mut scratch, pred, pred_cov)
                .map_or(Screen::Ambiguous, |(_, c)| Screen::Outlier(c)),
        };
        self.scratch = scratch;
        decision
    }

    /// Whether a static fix is far from the estimate `y` (beyond their covariances).
    pub(super) fn far_from_estimate(&self, fix: &Fix, y: Point3<f64>) -> bool {
        let p = self.est.ekf_state().covariance().fixed_view::<3, 3>(0, 0) + fix.covariance_m2;
        let e = fix.position_m - y;
        let d2 = p
            .try_inverse()
            .map_or(f64::INFINITY, |pi| (e.transpose() * pi * e)[(0, 0)]);
        ChiSquareTest::new(d2, 3).is_none_or(|t| !t.is_consistent())
    }

    /// Before channels gated `decide_after` times in a row are excluded on the gate's
    /// evidence (the filter may have followed a slowly drifting channel and gate the healthy
    /// ones), five or more present readings are checked by drop-one static fixes:
    ///
    /// - one reading is the outlier (the others agree without it, chi-square test, and
    ///   clearly disagree without any other, [`CONFIRM_P_VALUE`]): that channel is excluded
    ///   instead, the gated channels stay in, and the filter is re-fixed on the consistent
    ///   readings if it is far from them;
    /// - all readings agree with each other: the filter is off, not the gated channels: it
    ///   is re-fixed from them;
    /// - the others disagree without each gated channel while they agree without another
    ///   (still ambiguous, e.g. a drift too small yet): no gated channel is excluded; the
    ///   decision waits for more evidence.
    ///
    /// `None`: the gate decides; `Some(refixed)`: decided here (`refixed`: the readings of
    /// the re-fix, if any).
    pub(super) fn confirm_culprit(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
    ) -> Result<Option<Option<u32>>> {
        let m = self.n_channels();
        for j in 0..m {
            self.work[j] = usable(input.tof_s[j]).filter(|_| !self.excluded[j]);
        }
        if m > 64 || self.work.iter().filter(|t| t.is_some()).count() < 5 {
            return Ok(None);
        }
        let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        let mut scratch = std::mem::take(&mut self.scratch);
        let ctx = self.fix_context(Some(y));
        let full = ctx
            .locate(&self.work, Some(y))
            .filter(|f| consistent(f) == Some(true));
        // p-value of the others' fix without each reading (0: no reading, no fix).
        let mut p_without = [0.0f64; 64];
        let mut best: Option<(Fix, usize)> = None;
        if full.is_none() {
            for i in 0..m {
                if self.work[i].is_none() {
                    continue;
                }
                scratch.copy_from_slice(&self.work);
                scratch[i] = None;
                let Some(f) = ctx.locate(&scratch, Some(y)) else {
                    continue;
                };
                let p = chi_square_p_value(f.chi_square, f.channels.saturating_sub(3));
                if !p.is_finite() {
                    continue;
                }
                p_without[i] = p;
                if best.is_none_or(|(_, b)| p > p_without[b]) {
                    best = Some((f, i));
                }
            }
        }
        self.scratch = scratch;
        if let Some(f) = full {
            if !self.set_from_fix(&f, input.nominal_m)? {
                return Ok(None);
            }
            self.mirror_plane = None;
            self.gated_run.iter_mut().for_each(|g| *g = 0);
            return Ok(Some(Some(f.channels as u32)));
        }
        let Some((fix, channel)) = best.filter(|(_, b)| p_without[*b] >= P_VALUE_THRESHOLD) else {
            return Ok(None);
        };
        let conclusive = (0..m).all(|j| j == channel || p_without[j] < CONFIRM_P_VALUE);
        let due_mask = (0..m)
            .filter(|&j| self.gated_run[j] >= self.decide_after && !self.excluded[j])
            .fold(0u64, |mk, j| mk | 1 << j);
        let due = |j: usize| due_mask & (1 << j) != 0;
        if !conclusive {
            // Refuted: the others disagree without every gated channel.
            let refuted = (0..m).all(|j| !due(j) || p_without[j] < P_VALUE_THRESHOLD);
            if !refuted {
                return Ok(None);
            }
            for j in 0..m {
                if due(j) {
                    self.gated_run[j] = 0;
                }
            }
            return Ok(Some(None));
        }
        self.exclude(channel);
        for j in 0..m {
            if due(j) {
                self.gated_run[j] = 0;
            }
        }
        if self.far_from_estimate(&fix, y) && self.set_from_fix(&fix, input.nominal_m)? {
            self.mirror_plane = None;
            self.gated_run.iter_mut().for_each(|g| *g = 0);
            return Ok(Some(Some(fix.channels as u32)));
        }
        Ok(Some(None))
    }

    /// Channels gated `decide_after` times in a row: excluded when three or more others
    /// updated the filter, else the filter is re-fixed from the present readings if four or
    /// more of them agree (a fix they test), and the channel excluded if not. Returns the
    /// readings of the fix if it re-fixed.
    pub(super) fn decide_persistent(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
        accepted: u32,
    ) -> Result<Option<u32>> {
        let m = self.n_channels();
        let due = (0..m).any(|i| self.gated_run[i] >= self.decide_after && !self.excluded[i]);
        if due
            && accepted >= 3
            && let Some(refixed) = self.confirm_culprit(input, nominal)?
        {
            return Ok(refixed);
        }
        let mut refixed = None;
        for i in 0..m {
            if self.gated_run[i] < self.decide_after || self.excluded[i] {
                continue;
            }
            if accepted >= 3 {
                self.exclude(i);
                continue;
            }
            // The others cannot check it: trust the readings, not the filter.
            for j in 0..m {
                self.work[j] = usable(input.tof_s[j]).filter(|_| !self.excluded[j]);
            }
            let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
            let mut scratch = std::mem::take(&mut self.scratch);
            let r = self.fix_context(Some(y)).robust(&self.work, &mut scratch);
            self.scratch = scratch;
            // Only a fix its readings test (four or more that agree): three readings always
            // agree, and the three present include the channel the gate has been rejecting,
            // which may be the faulty one (an echo while others are blocked): a re-fix from
            // them would state a fix's small covariance for a position decimetres off.
            let fix = match r {
                Robust::Consistent { fix, tested: true } | Robust::Unwrapped { fix, .. } => {
                    Some(fix)
                }
                Robust::Consistent { tested: false, .. } => None,
                Robust::Outlier { fix, channel } => {
                    self.exclude(channel);
                    Some(fix)
                }
                Robust::Inconsistent { .. } | Robust::Failed => None,
            };
            match fix {
                Some(f) if self.set_from_fix(&f, input.nominal_m)? => {
                    refixed = Some(f.channels as u32);
                    self.gated_run.iter_mut().for_each(|g| *g = 0);
                    break;
                }
                // Excluded only while three or more channels stay in: when the others cannot
                // check it either, every channel gated in turn (e.g. the air changed while
                // the reference sender was lost) would end with none left, and nothing to
                // readmit them by. Still gated, the filter predicts, its covariance grows
                // and the gate widens with it.
                _ if (0..m).filter(|&j| j != i && !self.excluded[j]).count() >= 3 => {
                    self.exclude(i)
                }
                _ => {}
            }
        }
        Ok(refixed)
    }

    /// Excluded channels with a reading: counts the consecutive readings that agree with
    /// the estimate (within the gate); [`READMIT_SAMPLES`] of them end the exclusion. Only an
    /// estimate that can check them counts: three or more readings (`accepted`) updated it
    /// and its position STD is below [`UNCERTAIN_POSITION_STD_M`] (a gate decimetres wide,
    /// while other channels are blocked, would readmit an echo that is still there); else
    /// the static fix of four or more present readings that agree readmits their channels.
    pub(super) fn check_excluded(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
        accepted: u32,
    ) {
        if !self.excluded.iter().any(|e| *e) {
            return;
        }
        let pp = self
            .est
            .ekf_state()
            .covariance()
            .fixed_view::<3, 3>(0, 0)
            .trace();
        if accepted < 3 || pp > UNCERTAIN_POSITION_STD_M * UNCERTAIN_POSITION_STD_M {
            // The estimate cannot check them, the readings can: four or more present
            // readings (excluded ones too) that agree with each other readmit their
            // channels (not one the drift test excluded, whose drift may still be small).
            let m = self.n_channels();
            let mut readings = std::mem::take(&mut self.readmit_work);
            for (i, r) in readings.iter_mut().enumerate().take(m) {
                *r = usable(input.tof_s[i])
                    .filter(|_| !self.drift_excluded[i] && self.same_run[i] < STUCK_SAMPLES);
            }
            if (0..m).any(|i| self.excluded[i] && readings[i].is_some())
                && readings.iter().filter(|t| t.is_some()).count() >= 4
            {
                let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
                let mut scratch = std::mem::take(&mut self.scratch);
                let r = self.fix_context(Some(y)).robust(&readings, &mut scratch);
                self.scratch = scratch;
                if let Robust::Consistent { tested: true, .. } = r {
                    for (i, r) in readings.iter().enumerate().take(m) {
                        if self.excluded[i] && r.is_some() {
                            self.excluded[i] = false;
                            self.agree_run[i] = 0;
                            self.readmit_sum[i] = 0.0;
                            self.gated_run[i] = 0;
                        }
                    }
                }
            }
            self.readmit_work = readings;
            return;
        }
        let atm = self.atmosphere();
        let y0 = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        // The slow variance of each excluded channel (for the drift test's readmission).
        let mut slow = [0.0f64; 64];
        for (i, sv) in slow.iter_mut().enumerate().take(self.n_channels().min(64)) {
            if self.excluded[i] && self.drift_excluded[i] {
                let d = (self.est.ekf().config().microphones[i] - y0).norm();
                *sv = self.slow_variance_s2(d, 1.0, 0.0);
            }
        }
        let st = self.est.ekf_state();
        let y = nominal + st.x().fixed_rows::<3>(0);
        let pp = st.covariance().fixed_view::<3, 3>(0, 0).into_owned();
        let ekf = self.est.ekf().config();
        let gate = ekf.gate_sigma;
        for (i, mic) in ekf.microphones.iter().enumerate() {
            if !self.excluded[i] {
                continue;
            }
            let Some(z) = usable(input.tof_s[i]) else {
                continue;
            };
            let nu = z - inverse_velocity_tof(&atm, &y, mic);
            let g = inverse_velocity_tof_gradient(&atm, &y, mic);
            let s = (g.transpose() * pp * g)[(0, 0)]
                + ekf.noise.variance_s2((mic - y).norm(), 1.0, 0.0);
            // A reading still repeating bit for bit (a stuck receiver) agrees only by chance,
            // when the sender passes its value: not a sign of recovery.
            if nu * nu <= gate * gate * s && self.same_run[i] < STUCK_SAMPLES {
                self.agree_run[i] += 1;
                self.readmit_sum[i] += nu;
                // A channel the drift test excluded agrees within the gate while its drift
                // is small: it must agree over DRIFT_SAMPLES readings, and on average.
                let n = f64::from(self.agree_run[i]);
                let readmit = if self.drift_excluded[i] {
                    let mean = self.readmit_sum[i] / n;
                    let d = (mic - y).norm();
                    let var = s / n + slow[i];
                    self.agree_run[i] >= DRIFT_SAMPLES && mean * mean <= 9.0 * var && d > 0.0
                } else {
                    self.agree_run[i] >= READMIT_SAMPLES
                };
                if readmit {
                    self.excluded[i] = false;
                    self.drift_excluded[i] = false;
                    self.agree_run[i] = 0;
                    self.readmit_sum[i] = 0.0;
                    self.gated_run[i] = 0;
                }
            } else {
                self.agree_run[i] = 0;
                self.readmit_sum[i] = 0.0;
            }
        }
    }
}
