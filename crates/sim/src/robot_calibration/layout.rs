//! The simulated sensor of a calibration run: microphones, reference senders, atmosphere and
//! noise ([`SensorLayout`]), and how the reference sender is used ([`AtmosphereHandling`]).

use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_estimation::thesis_microphones;
use ultrapose_turbulence::realize::NoiseSet;

use super::checks::{MAX_COORDINATE_M, invalid};
use super::dwell_noise::DwellNoiseModel;
use crate::error::Result;
use crate::trajectory::Circle;

/// How the atmosphere is obtained for each dwell (module docs). Serialized by its
/// [`AtmosphereHandling::name`]; the names of earlier versions (`reference-kriging`,
/// `reference-inverse-speed`) are read as well.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum AtmosphereHandling {
    /// The calibrated prior atmosphere, no reference sender.
    #[serde(rename = "known")]
    Known,
    /// `n_r` estimated per dwell from the reference sender.
    #[serde(rename = "inverse-speed", alias = "reference-inverse-speed")]
    ReferenceInverseSpeed,
    /// Known atmosphere; the reference's turbulence residuals predict the moving sender's.
    #[default]
    #[serde(rename = "kriging", alias = "reference-kriging")]
    ReferenceKriging,
}

ultrapose_turbulence::named_choices!(AtmosphereHandling, "atmosphere handling",
    /// The name of the command line and the plan file: `kriging`, `inverse-speed`, `known`.
    {
        AtmosphereHandling::ReferenceKriging => "kriging",
        AtmosphereHandling::ReferenceInverseSpeed => "inverse-speed",
        AtmosphereHandling::Known => "known",
    }
);

impl AtmosphereHandling {
    /// Whether the handling needs a reference sender (the reference modes).
    pub fn needs_reference(self) -> bool {
        self != Self::Known
    }
}

/// Microphones, reference senders, atmosphere and noise of the simulated sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorLayout {
    /// Microphone positions, base frame, m.
    pub microphones: Vec<Point3<f64>>,
    /// Reference sender positions, m (at least one for the reference modes).
    pub references: Vec<Point3<f64>>,
    /// The true (and prior) atmosphere.
    pub atmosphere: InverseSpeedModel,
    /// The noise set (Table 8.3); its seed seeds the realization.
    pub noise_set: NoiseSet,
    /// A room's noise model (e.g. `ultrapose noise fit --out` read back) that replaces the
    /// noise set's strengths, kernel and time model in the realization and the dwell
    /// covariance; `None`: the noise set's.
    pub room_noise: Option<DwellNoiseModel>,
}

impl SensorLayout {
    /// The noise of the layout: [`Self::room_noise`], else the noise set's model.
    ///
    /// # Errors
    /// A noise set the turbulence crate refuses.
    pub fn noise_model(&self) -> Result<DwellNoiseModel> {
        match &self.room_noise {
            Some(m) => Ok(m.clone()),
            None => DwellNoiseModel::of_noise_set(&self.noise_set),
        }
    }

    /// The thesis's layout (Sec. 8.1.1): microphones 1 m from `centre` along +x, +y, +z, one
    /// reference sender at `centre`, the Sec. 8.1 atmosphere (n_r = 1/342 s/m,
    /// n_grad = 4.4e-6 s/m^2) referenced there.
    pub fn thesis(centre: Point3<f64>, noise_set: NoiseSet) -> Self {
        Self {
            microphones: thesis_microphones(centre),
            references: vec![centre],
            atmosphere: InverseSpeedModel {
                reference_m: centre,
                n_r_s_per_m: 1.0 / 342.0,
                n_grad_s_per_m2: 4.4e-6,
            },
            noise_set,
            room_noise: None,
        }
    }

    /// The thesis layout around the TC1 circle centre (500, 149, 0) mm with NC1.
    pub fn thesis_tc1() -> Self {
        Self::thesis(Circle::TC1.centre, NoiseSet::NC1)
    }
}

/// Every microphone, reference sender and the atmosphere's reference point finite and within
/// [`MAX_COORDINATE_M`] of the base; at least 3 microphones; a reference sender for the
/// reference modes.
pub(super) fn check_layout(layout: &SensorLayout, handling: AtmosphereHandling) -> Result<()> {
    let points = layout
        .microphones
        .iter()
        .enumerate()
        .map(|(i, p)| (format!("microphones[{i}]"), p))
        .chain(
            layout
                .references
                .iter()
                .enumerate()
                .map(|(j, p)| (format!("references[{j}]"), p)),
        )
        .chain(std::iter::once((
            "atmosphere.reference_m".to_string(),
            &layout.atmosphere.reference_m,
        )));
    for (field, p) in points {
        if !p
            .coords
            .iter()
            .all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE_M)
        {
            return Err(invalid(
                field,
                format!(
                    "({}, {}, {}) m: each coordinate must be finite and within \
                     [-{MAX_COORDINATE_M}, {MAX_COORDINATE_M}] m",
                    p.x, p.y, p.z
                ),
            ));
        }
    }
    if layout.microphones.len() < 3 {
        return Err(invalid(
            "microphones",
            format!("need at least 3, got {}", layout.microphones.len()),
        ));
    }
    if handling != AtmosphereHandling::Known && layout.references.is_empty() {
        return Err(invalid(
            "references",
            "the reference modes need at least one reference sender",
        ));
    }
    Ok(())
}
