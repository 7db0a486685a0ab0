//! The robust first fix (see [`Tracker`], "Faulty channels").

use nalgebra::{Matrix3, Point3};
use ultrapose_acoustics::multilateration::Fix;

use crate::error::Result;
use crate::estimator::UltrasoundEstimator;

use super::Tracker;
use super::fixes::*;
use super::output::*;

impl Tracker {
    /// Before the first fix, with a pending reading of the first reference sender: its
    /// inverse sound speed, the median over three or more channels of
    /// `tof / distance - (1/2) dz n_grad` (robust to one bad reading), replaces the prior's,
    /// so that a prior atmosphere degrees off does not make the first fixes inconsistent.
    pub(super) fn atmosphere_from_pending_reference(
        &mut self,
        reference_tof_s: Option<&[Option<f64>]>,
    ) {
        let m = self.n_channels();
        let Some(readings) = reference_tof_s.filter(|r| r.len() >= m) else {
            return;
        };
        if self.n_references() == 0 {
            return;
        }
        let f = &self.est.reference_filters()[0];
        let atm = f.atmosphere(&self.est.reference_states()[0]);
        let yr = f.config().reference_m;
        let mut ratios = [0.0f64; 64];
        let mut n = 0;
        for (t, mic) in readings[..m].iter().zip(&f.config().microphones) {
            let (Some(t), true) = (usable(*t), n < ratios.len()) else {
                continue;
            };
            let d = (mic - yr).norm();
            if d > 1e-6 {
                ratios[n] = t / d - 0.5 * (mic.z - yr.z) * atm.n_grad_s_per_m2;
                n += 1;
            }
        }
        if n < 3 {
            return;
        }
        let r = &mut ratios[..n];
        r.sort_unstable_by(f64::total_cmp);
        let med = if n % 2 == 1 {
            r[n / 2]
        } else {
            0.5 * (r[n / 2 - 1] + r[n / 2])
        };
        // Out of range (100-1000 m/s): not a sound speed; keep the prior.
        let _ = self.est.set_inverse_speed(med);
    }

    /// Blames one channel for inconsistent first fixes of four readings: the only one stuck
    /// at one value ([`STUCK_SAMPLES`]) while the others change, else the only one whose
    /// removal gives a smooth path (the other hypotheses jumping). Updates the drop-one
    /// hypotheses with this sample's readings (`self.work`).
    pub(super) fn blame(&mut self) -> Option<usize> {
        let m = self.n_channels();
        let mut stuck = None;
        let mut stuck_count = 0;
        for i in 0..m {
            if self.work[i].is_some() && self.same_run[i] >= STUCK_SAMPLES {
                stuck = Some(i);
                stuck_count += 1;
            }
        }
        let changing = (0..m)
            .filter(|&i| self.work[i].is_some() && self.same_run[i] < STUCK_SAMPLES)
            .count();
        if stuck_count == 1 && changing >= 3 {
            return stuck;
        }
        // Smoothness of the drop-one hypotheses (four readings).
        if self.work.iter().filter(|t| t.is_some()).count() != 4 {
            return None;
        }
        for i in 0..m {
            if self.work[i].is_none() {
                continue;
            }
            self.scratch.copy_from_slice(&self.work);
            self.scratch[i] = None;
            let prev = self.hyp_prev[i];
            let fix = self.fix_context(prev).locate(&self.scratch, prev);
            if let Some(pp) = prev {
                self.hyp_samples[i] += 1;
                if fix.is_some_and(|f| (f.position_m - pp).norm() < SMOOTH_STEP_M) {
                    self.hyp_smooth[i] += 1;
                }
            }
            self.hyp_prev[i] = fix.map(|f| f.position_m).or(prev);
        }
        let mut smooth = None;
        let mut n_smooth = 0;
        let mut n_rough = 0;
        let mut n_hyp = 0;
        for i in 0..m {
            let n = self.hyp_samples[i];
            if self.work[i].is_none() || n < STUCK_SAMPLES / 2 {
                continue;
            }
            n_hyp += 1;
            let s = self.hyp_smooth[i];
            if 5 * s >= 4 * n {
                smooth = Some(i);
                n_smooth += 1;
            } else if 2 * s < n {
                n_rough += 1;
            }
        }
        (n_smooth == 1 && n_rough + 1 == n_hyp)
            .then_some(smooth)
            .flatten()
    }

    pub(super) fn reset_blame(&mut self) {
        self.full_prev = None;
        self.full_steps = 0;
        self.full_smooth = 0;
        self.hyp_prev.iter_mut().for_each(|h| *h = None);
        self.hyp_samples.iter_mut().for_each(|h| *h = 0);
        self.hyp_smooth.iter_mut().for_each(|h| *h = 0);
    }

    /// Rebuilds the estimator with the EKF's measurement noise scaled by `scale` (only
    /// before its first step; keeps the reference phase and the inverse sound speed).
    pub(super) fn scale_noise(&mut self, scale: f64) -> Result<()> {
        if self.est.ekf_state().stats().steps != 0 || !(scale.is_finite() && scale > 1.0) {
            return Ok(());
        }
        let period = u64::from(self.est.reference_period_ticks());
        let phase = (0..period)
            .find(|&p| self.est.reference_due(p))
            .unwrap_or(0);
        let n_r = self.atmosphere().n_r_s_per_m;
        let mut ec = self.config.estimator.clone();
        ec.ekf.max_consecutive_rejections = u32::MAX;
        ec.ekf.noise = ec.ekf.noise.scaled(scale)?;
        let mut est = UltrasoundEstimator::new(ec)?;
        est.set_reference_phase(phase);
        let fresh = est.reference_filters()[0].atmosphere(&est.reference_states()[0]);
        if fresh.n_r_s_per_m != n_r {
            let _ = est.set_inverse_speed(n_r);
        }
        self.est = est;
        self.noise_scale = scale;
        Ok(())
    }

    /// The first fix (see [`Tracker`]): `Ok(Ok(()))` when the EKF's state is set (and
    /// `self.work` holds the readings to update with), else the reason.
    pub(super) fn try_initialize(
        &mut self,
        nominal_m: Option<Point3<f64>>,
        reference_tof_s: Option<&[Option<f64>]>,
    ) -> Result<std::result::Result<(), InitFailure>> {
        if self.est.ekf_state().stats().steps == 0 {
            self.atmosphere_from_pending_reference(reference_tof_s);
        }
        let n = self.work.iter().filter(|t| t.is_some()).count();
        if n < 3 {
            return Ok(Err(InitFailure::TooFewReadings { readings: n as u32 }));
        }
        // Three readings cannot be tested: no start from them while four or more have just
        // disagreed (one of the three may be the culprit).
        if n == 3 && self.inconsistent_fixes > 0 && self.n_channels() > 3 {
            return Ok(Err(InitFailure::Untestable));
        }
        // The robot's nominal position is within millimetres of the sender: the best prior
        // to choose between mirror fixes (three microphones).
        let mut scratch = std::mem::take(&mut self.scratch);
        let robust = self.fix_context(nominal_m).robust(&self.work, &mut scratch);
        self.scratch = scratch;
        let fix = match robust {
            Robust::Consistent { fix, .. } => fix,
            Robust::Unwrapped {
                fix,
                channel,
                tof_s,
            } => {
                self.work[channel] = Some(tof_s);
                fix
            }
            Robust::Outlier { fix, channel } => {
                self.exclude(channel);
                fix
            }
            Robust::Inconsistent { .. } | Robust::Failed => {
                // A fix whose readings disagree (a gross outlier among four) would start the
                // filter centimetres off and make it gate the good readings that follow.
                let failure = match robust {
                    Robust::Inconsistent { fix } => {
                        let dof = fix.channels.saturating_sub(3).max(1);
                        // The latest ones (a ring).
                        let i = self.inconsistent_chi2_count % self.inconsistent_chi2.len();
                        self.inconsistent_chi2[i] = fix.chi_square / dof as f64;
                        self.inconsistent_chi2_count += 1;
                        InitFailure::Inconsistent {
                            chi_square: fix.chi_square,
                            dof: dof as u32,
                        }
                    }
                    _ => InitFailure::FixFailed,
                };
                if let Robust::Inconsistent { fix } = robust {
                    if let Some(prev) = self.full_prev {
                        self.full_steps += 1;
                        if (fix.position_m - prev).norm() < SMOOTH_STEP_M {
                            self.full_smooth += 1;
                        }
                    }
                    self.full_prev = Some(fix.position_m);
                }
                // The robot's nominal position (within its kinematic error of the sender)
                // tells which reading lies: the one leave-one-out fix near it.
                if let (Robust::Inconsistent { .. }, Some(y_n)) = (robust, nominal_m) {
                    let cov = Matrix3::identity() * self.config.nominal_prior_std_m.powi(2);
                    let mut scratch = std::mem::take(&mut self.scratch);
                    let one = self.fix_context(nominal_m).leave_one_out(
                        &self.work,
                        &mut scratch,
                        y_n,
                        &cov,
                    );
                    self.scratch = scratch;
                    if let Some((f, c)) = one {
                        self.exclude(c);
                        self.work[c] = None;
                        return self.finish_initialize(&f, nominal_m);
                    }
                }
                // Six or more readings: two outliers (e.g. two dead receivers) are told apart
                // by dropping pairs.
                if let Robust::Inconsistent { fix } = robust
                    && n >= 6
                {
                    let mut scratch = std::mem::take(&mut self.scratch);
                    let two = self.fix_context(nominal_m).drop_two(
                        &self.work,
                        &mut scratch,
                        Some(fix.position_m),
                    );
                    self.scratch = scratch;
                    if let Some((f, a, b)) = two {
                        self.exclude(a);
                        self.exclude(b);
                        self.work[a] = None;
                        self.work[b] = None;
                        return self.finish_initialize(&f, nominal_m);
                    }
                }
                let blamed = if n >= 4 { self.blame() } else { None };
                self.inconsistent_fixes += u32::from(n >= 4);
                if self.inconsistent_fixes < INCONSISTENT_FIXES_SKIPPED {
                    return Ok(Err(failure));
                }
                if let Some(b) = blamed {
                    self.exclude(b);
                    self.work[b] = None;
                    let ctx = self.fix_context(nominal_m);
                    let Some(f) = ctx.locate(&self.work, None) else {
                        return Ok(Err(InitFailure::FixFailed));
                    };
                    f
                } else if let Robust::Inconsistent { fix } = robust
                    && 5 * self.full_smooth >= 4 * self.full_steps
                {
                    // The disagreement persists, no channel is to blame, and the fixes make
                    // a smooth path (faults make them jump): the model's (the air differs
                    // from the prior, which a reference filter learns only once it runs).
                    // Start with the noise scaled to it.
                    let k = self
                        .inconsistent_chi2_count
                        .clamp(1, self.inconsistent_chi2.len());
                    let r = &mut self.inconsistent_chi2[..k];
                    r.sort_unstable_by(f64::total_cmp);
                    let med = r[k / 2];
                    self.scale_noise(med.max(1.0).sqrt())?;
                    self.inconsistent_start = true;
                    fix
                } else {
                    return Ok(Err(failure));
                }
            }
        };
        self.finish_initialize(&fix, nominal_m)
    }

    /// Sets the state from the first fix (`self.work`: its readings).
    pub(super) fn finish_initialize(
        &mut self,
        fix: &Fix,
        nominal_m: Option<Point3<f64>>,
    ) -> Result<std::result::Result<(), InitFailure>> {
        if !self.set_from_fix(fix, nominal_m)? {
            return Ok(Err(InitFailure::FixFailed));
        }
        self.nominal = Some(fix.position_m);
        self.mirror_plane = self.mirror_plane_of(&self.work, nominal_m);
        self.reset_blame();
        Ok(Ok(()))
    }
}
