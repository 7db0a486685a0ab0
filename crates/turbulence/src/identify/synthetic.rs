//! Synthetic recordings of static rays ([`synthetic_recording`]), for validating an
//! identification pipeline against a known model.

use super::recording::Recording;
use crate::error::TurbulenceError;
use crate::space::Ray;

/// A synthetic recording of static `rays` (for validating an identification pipeline):
/// `n_samples` samples at `sample_period_s` of the turbulence model of `config` (its coarse
/// period is replaced by the sample period) plus the white components `white`, from `seed`
/// (streams (seed, Turbulence*, j) and (seed, SyntheticRecording, j)).
pub fn synthetic_recording(
    config: &crate::realize::RealizationConfig,
    white: &crate::realize::WhiteNoise,
    rays: &[Ray],
    n_samples: usize,
    sample_period_s: f64,
    seed: u64,
) -> Result<Recording, TurbulenceError> {
    let cfg = crate::realize::RealizationConfig::new(
        *config.space(),
        config.time().clone(),
        sample_period_s,
    )?;
    let mut samples = crate::realize::realize_static(&cfg, rays, n_samples, seed)?;
    for (j, ray) in rays.iter().enumerate() {
        let mut rng = crate::rng::stream(seed, crate::rng::Purpose::SyntheticRecording, j as u64);
        let d = ray.length_m();
        for k in 0..n_samples {
            samples[(k, j)] += white.sample(&mut rng, d);
        }
    }
    Ok(Recording {
        sample_period_s,
        rays: rays.to_vec(),
        samples,
    })
}
