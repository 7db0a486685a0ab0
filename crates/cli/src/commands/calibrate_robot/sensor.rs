//! The sensor options of `calibrate-robot plan` and `simulate`: the thesis layout or an
//! installation's files, the noise, the atmosphere handling, and the settings a plan file
//! records.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use nalgebra::Point3;
use ultrapose_installation::robot_calibration::{
    AtmosphereHandling, InstallationSensor, PlanFile, PlanSensor, PlanSettings, RobotPlan,
    SensorLayout, check_reference_mode,
};
use ultrapose_installation::{Installation, RoomNoise};
use ultrapose_turbulence::realize::NoiseSet;

/// `--atmosphere`: the library's [`AtmosphereHandling`] by its name, with a help line per
/// value.
pub(super) fn atmosphere_parser() -> impl clap::builder::TypedValueParser<Value = AtmosphereHandling>
{
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new(AtmosphereHandling::ReferenceKriging.name()).help(
            "MICS.toml's atmosphere corrected per stand-still by the reference sender (its \
             offset in n_r and n_grad estimated, the rest of the reference residuals \
             predicting the moving sender's turbulence: universal kriging)",
        ),
        PossibleValue::new(AtmosphereHandling::ReferenceInverseSpeed.name()).help(
            "n_r (and n_grad when the microphones are at different heights) estimated per \
             stand-still from the reference sender (follows sound-speed drift)",
        ),
        PossibleValue::new(AtmosphereHandling::Known.name())
            .help("Calibrated atmosphere, no reference sender"),
    ])
    .try_map(|s| s.parse::<AtmosphereHandling>())
}

#[derive(Debug, Args)]
pub(super) struct SensorArgs {
    /// Without --mics: centre of the thesis sensor layout (its reference sender; microphones
    /// 1 m along +x, +y, +z), m, default 0.5,0.149,0. With --mics: the middle of the box the
    /// poses are spread in (+-0.3 m), default the first reference sender of --reference.
    #[arg(long = "centre-m", alias = "centre", allow_hyphen_values = true)]
    pub(super) centre: Option<String>,
    /// Your installation's microphones and atmosphere (MICS.toml, as for locate and track)
    /// instead of the thesis layout. Its hardware delay does not enter (the simulation is in
    /// the model's terms); its TOF noise is that of --noise.
    #[arg(long, value_name = "MICS.toml")]
    pub(super) mics: Option<PathBuf>,
    /// Its reference senders (REF.toml, as for track): their positions, and period_s as the
    /// reference pulse period of the plan. Needed by --atmosphere kriging and inverse-speed.
    #[arg(long, value_name = "REF.toml", requires = "mics")]
    pub(super) reference: Option<PathBuf>,
    /// Noise set of Table 8.3: nc1 or nc2 [default: the plan's (simulate --plan), else nc1].
    #[arg(long)]
    pub(super) noise: Option<String>,
    /// Your room's noise model (NOISE.toml from `noise fit --out`) instead of a Table 8.3 set:
    /// its turbulence strength, kernel, time model and white parts in the simulation and the
    /// predicted accuracy [default: the plan's (simulate --plan)].
    #[arg(long, value_name = "NOISE.toml", conflicts_with = "noise")]
    pub(super) noise_model: Option<PathBuf>,
    /// How the reference sender is used [default: the plan's (simulate --plan), else kriging].
    #[arg(long, value_parser = atmosphere_parser())]
    pub(super) atmosphere: Option<AtmosphereHandling>,
}

/// Default half-width of the pose box, m ([`ultrapose_sim::robot_calibration::SpreadOptions`]'s).
pub(super) const DEFAULT_HALF_EXTENT_M: f64 = 0.3;

/// The thesis layout's default centre (the TC1 circle centre), m.
const DEFAULT_CENTRE_M: [f64; 3] = [0.5, 0.149, 0.0];

/// The sensor of the options: the layout, the sensor as a plan file records it, the middle of
/// the pose box, and the reference pulse rate (REF.toml's 1 / period_s).
pub(super) struct Sensor {
    pub(super) layout: SensorLayout,
    pub(super) recorded: PlanSensor,
    pub(super) box_centre: Point3<f64>,
    pub(super) reference_rate_hz: Option<f64>,
}

impl SensorArgs {
    pub(super) fn noise_name(&self) -> &str {
        self.noise.as_deref().unwrap_or("nc1")
    }

    pub(super) fn noise_set(&self) -> Result<NoiseSet> {
        let name = self.noise_name();
        NoiseSet::by_name(name)
            .with_context(|| format!("--noise {name:?} is not a noise set (accepted: nc1, nc2)"))
    }

    pub(super) fn atmosphere(&self) -> AtmosphereHandling {
        self.atmosphere
            .unwrap_or(AtmosphereHandling::ReferenceKriging)
    }

    /// These options with `plan`'s settings where none are given; a warning on standard
    /// error for each given one that differs from the plan's.
    pub(super) fn with_plan_settings(&self, plan: &PlanSettings, plan_path: &Path) -> Self {
        let p = plan_path.display();
        if let (Some(given), Some(planned)) = (self.atmosphere, plan.atmosphere)
            && given != planned
        {
            errln!(
                "warning: {p} was planned for --atmosphere {}; simulating with --atmosphere {} \
                 (the predicted sd of the plan does not apply)",
                planned.name(),
                given.name()
            );
        }
        let planned_noise = match (&plan.noise_model, &plan.noise) {
            (Some(m), _) => format!("--noise-model {}", m.display()),
            (None, Some(n)) => format!("--noise {n}"),
            (None, None) => "--noise nc1".to_string(),
        };
        let given_noise = match (&self.noise_model, &self.noise) {
            (Some(m), _) => Some(format!("--noise-model {}", m.display())),
            (None, Some(n)) => Some(format!("--noise {}", n.to_ascii_lowercase())),
            (None, None) => None,
        };
        if let Some(given) = &given_noise
            && *given != planned_noise
        {
            errln!("warning: {p} was planned for {planned_noise}; simulating with {given}");
        }
        let (noise, noise_model) = if given_noise.is_some() {
            (self.noise.clone(), self.noise_model.clone())
        } else {
            (plan.noise.clone(), plan.noise_model.clone())
        };
        Self {
            centre: self.centre.clone(),
            mics: self.mics.clone(),
            reference: self.reference.clone(),
            noise,
            noise_model,
            atmosphere: self.atmosphere.or(plan.atmosphere),
        }
    }

    /// `layout` with the room's noise model of `--noise-model`, if given.
    pub(super) fn with_noise_model(&self, mut layout: SensorLayout) -> Result<SensorLayout> {
        if let Some(path) = &self.noise_model {
            layout.room_noise = Some(RoomNoise::read(path)?.dwell()?);
        }
        Ok(layout)
    }

    fn centre(&self) -> Result<Option<Point3<f64>>> {
        let Some(text) = &self.centre else {
            return Ok(None);
        };
        // Within +-50 m, as every position (a larger one is refused as millimetres).
        Ok(Some(crate::files::parse_position(text, "--centre-m")?))
    }

    pub(super) fn sensor(&self) -> Result<Sensor> {
        let noise = self.noise_set()?;
        let centre = self.centre()?;
        let Some(mics_path) = &self.mics else {
            let c = centre.unwrap_or(Point3::from(DEFAULT_CENTRE_M));
            return Ok(Sensor {
                layout: self.with_noise_model(SensorLayout::thesis(c, noise))?,
                recorded: PlanSensor::Thesis([c.x, c.y, c.z]),
                box_centre: c,
                reference_rate_hz: None,
            });
        };
        check_reference_mode(
            self.reference.is_some(),
            self.atmosphere(),
            "the sensor of --mics",
            "give its reference senders with --reference REF.toml",
        )?;
        let installation = Installation::from_files(mics_path, self.reference.as_deref(), None)?;
        let refs = installation.references.as_ref();
        let first_reference = refs.and_then(|r| r.positions.first().copied());
        let box_centre = match (centre, first_reference.as_ref()) {
            (Some(c), _) => c,
            (None, Some(r)) => *r,
            (None, None) => bail!(
                "--mics without --reference: give --centre-m X,Y,Z, the middle of the volume \
                 (m) to spread the poses in"
            ),
        };
        let layout = self.with_noise_model(installation.calibration_layout(noise, box_centre)?)?;
        let recorded = PlanSensor::Installation(InstallationSensor::of(&layout));
        let reference_rate_hz = refs.map(|r| 1.0 / r.period_s);
        Ok(Sensor {
            layout,
            recorded,
            box_centre,
            reference_rate_hz,
        })
    }

    /// The plan file of `plan` for `sensor` with these options' atmosphere and noise.
    pub(super) fn plan_file(&self, plan: impl Into<RobotPlan>, sensor: &PlanSensor) -> PlanFile {
        PlanFile::new(
            plan,
            sensor,
            self.atmosphere(),
            self.noise_name(),
            self.noise_model.as_deref(),
        )
    }
}
