//! The libraries' messages name option fields (`NoiseFitOptions::outliers = refuse`); the
//! command line names its flags (`--outliers refuse`). A command maps one to the other where
//! it prints, with a table of (field text, flag text) pairs.

/// The option fields (and the library phrases around them) that the installation library's
/// messages, warnings and reports name (and the few phrases of the ingest, sim and study
/// libraries that stand for a flag), with the flags of the command line that set them:
/// applied to every error message the binary prints (`main`) and to the library texts a
/// command prints ([`flagged`]). Longer field texts come before their prefixes.
pub const INSTALLATION_FLAGS: &[(&str, &str)] = &[
    // Robot calibration (calibrate-robot plan, simulate, rows, solve): its options, warnings
    // and reports
    (
        "off for AtmosphereHandling::Known, for static fixes and for tracking",
        "off for --atmosphere known, `locate` and `track`",
    ),
    (
        "microphone calibration with MicCalibrationOptions::estimate_gradient",
        "`calibrate-mics --estimate-gradient`",
    ),
    (
        "AtmosphereHandling::ReferenceKriging",
        "--atmosphere kriging",
    ),
    (
        "AtmosphereHandling::ReferenceInverseSpeed",
        "--atmosphere inverse-speed",
    ),
    ("AtmosphereHandling::Known", "--atmosphere known"),
    (
        "(Installation::references, from a REF.toml)",
        "(--reference REF.toml)",
    ),
    (
        "the noise model (Installation::with_noise_model)",
        "the noise model (--noise-model)",
    ),
    (
        "deg (StandStillOptions::tolerance_rad)",
        "deg (--joint-tolerance-deg)",
    ),
    ("StandStillOptions::min_dwell_s = ", "--min-dwell-s "),
    ("StandStillOptions::min_dwell_s", "--min-dwell-s"),
    ("StandStillOptions::settle_s", "--settle-s"),
    (
        "mm (RowsOptions::nominal_tolerance_m)",
        "mm (--nominal-tolerance-mm)",
    ),
    ("SolveOptions::scale_by_chi_square", "--scale-by-chi-square"),
    (
        "ModelKind::Table82 applies to the PUMA 600 only; use ModelKind::Dh",
        "--model table82 applies to --robot puma600 only; use --model dh",
    ),
    (
        "(the poses are not saved: write the plan file (PlanFile::to_text) to keep them)",
        "(use --out PLAN.toml to save the poses)",
    ),
    // TrackingOptions (track, calibrate-robot rows)
    ("TrackingOptions::sample_period_s = ", "--sample-period-s "),
    ("TrackingOptions::qa_m2_per_s3 = ", "--qa-m2-per-s3 "),
    ("TrackingOptions::gate_sigma = ", "--gate-sigma "),
    ("TrackingOptions::initial_guess_m = ", "--initial-guess-m "),
    ("TrackingOptions::skip_invalid", "--skip-invalid"),
    (
        "give TrackingOptions::initial_guess_m (a point on the sender's side), reference \
         senders (REF.toml) or a joints log (Joints)",
        "give --initial-guess-m X,Y,Z (a point on the sender's side), --reference REF.toml or \
         --joints FILE",
    ),
    ("TrackingOptions::sender = ", "--sender "),
    ("TrackingOptions::sender", "--sender"),
    ("TrackingOptions::initial_guess_m", "--initial-guess-m"),
    ("TrackingOptions::qa_m2_per_s3", "--qa-m2-per-s3"),
    ("TrackingOptions::gate_sigma", "--gate-sigma"),
    (
        "TrackingOptions::compensate needs reference senders (REF.toml)",
        "--compensate needs reference senders (--reference)",
    ),
    ("TrackingOptions::compensate", "--compensate"),
    // The tracking run's warnings (TrackWarning) and errors
    ("position of the joints log ", "position of --joints "),
    (
        "a room's model (Installation::with_noise_model)",
        "a room's model (--noise-model)",
    ),
    (
        "and give reference senders in a REF.toml",
        "and give reference senders in --reference REF.toml",
    ),
    (
        "a reference sender (REF.toml) estimates",
        "a reference sender (--reference) estimates",
    ),
    ("the reference recording: ", "--reference-input: "),
    (
        "never appears in the reference recording ",
        "never appears in --reference-input ",
    ),
    (
        "appeared in the reference recording ",
        "appeared in --reference-input ",
    ),
    (
        "a reference recording needs reference senders (REF.toml: their positions)",
        "--reference-input needs --reference (its position)",
    ),
    (
        "; a joints log takes a robot's",
        "; --joints takes a robot's",
    ),
    (
        "give the recording's format (prototype|csv|jsonl)",
        "give --format prototype|csv|jsonl",
    ),
    // Simulation and study errors (ultrapose_sim, ultrapose_study)
    (
        "; see `ultrapose_sim::preset_list` (known: ",
        "; run `ultrapose simulate --list` (known: ",
    ),
    (
        "(see `ultrapose_sim::preset_list`)",
        "(see `ultrapose simulate --list`)",
    ),
    ("Shard::parse takes I/N", "--shard takes I/N"),
    (
        "not written by MonteCarloResult::to_file_json of this version",
        "not written by `montecarlo --out` of this version",
    ),
    (
        "a URDF or DH robot works with the kinematics, the robot calibration's solve and a \
         tracking run's joints log",
        "a URDF or DH robot works with `ultrapose kinematics`, `calibrate-robot solve` and \
         `track --joints --robot`",
    ),
    // The record readers' hints (ultrapose_ingest::Format)
    (
        "read it as Format::JsonLines",
        "read it with --format jsonl",
    ),
    ("read it as Format::Csv", "read it with --format csv"),
    (
        "read a measurement CSV file as Format::Csv",
        "read a measurement CSV file with --format csv",
    ),
    (
        "read it as Format::Prototype",
        "read it with --format prototype",
    ),
    // FixOptions (locate)
    (
        "give FixOptions::initial_guess_m (a point on the sender's side) to",
        "give --initial-guess-m X,Y,Z to",
    ),
    ("FixOptions::initial_guess_m = ", "--initial-guess-m "),
    ("FixOptions::drop_outlier", "--drop-outlier"),
    // MicCalibrationOptions (calibrate-mics)
    ("MicCalibrationOptions::tof_std_s = ", "--tof-std-s = "),
    ("MicCalibrationOptions::tof_std_s", "--tof-std-s"),
    (
        "MicCalibrationOptions::sound_speed_m_per_s = ",
        "--sound-speed-m-per-s = ",
    ),
    (
        "MicCalibrationOptions::hardware_delay_s = ",
        "--hardware-delay-s = ",
    ),
    (
        "MicCalibrationOptions::gradient_reference_m = ",
        "--gradient-reference-m ",
    ),
    (
        "MicCalibrationOptions::gradient_reference_m",
        "--gradient-reference-m",
    ),
    (
        "MicCalibrationOptions::exclude_lines += ",
        "--exclude-line ",
    ),
    ("MicCalibrationOptions::exclude_lines", "--exclude-line"),
    (
        "MicCalibrationOptions::estimate_gradient",
        "--estimate-gradient",
    ),
    (
        "ReadingNoise::Given reading_tof_std_s = ",
        "--reading-tof-std-s = ",
    ),
    (
        "ReadingNoise::PerAverage readings_per_average = ",
        "--readings-per-average = ",
    ),
    ("ReadingNoise::PerAverage", "--readings-per-average"),
    ("ReadingNoise::Given", "--reading-tof-std-s"),
    // NoiseFitOptions (noise fit)
    ("NoiseFitOptions::order = ", "--order "),
    (
        "NoiseFitOptions::carrier_period_s = ",
        "--carrier-period-s = ",
    ),
];

/// The text of a library value (a warning, a report) as the command line prints it: with
/// the field texts of [`INSTALLATION_FLAGS`] replaced by their flags.
pub fn flagged(value: &impl std::fmt::Display) -> String {
    with_flags(value.to_string(), INSTALLATION_FLAGS)
}

/// `--shard I/N`: [`ultrapose_sim::Shard::parse`] with its message naming the flag.
pub fn parse_shard(text: &str) -> Result<ultrapose_sim::Shard, String> {
    ultrapose_sim::Shard::parse(text).map_err(|e| with_flags(e, INSTALLATION_FLAGS))
}

/// `text` with each field text of `table` replaced by its flag text.
pub fn with_flags(text: String, table: &[(&str, &str)]) -> String {
    table
        .iter()
        .fold(text, |t, (field, flag)| t.replace(field, flag))
}

/// A library error whose message is spelled with the flags; its causes are the error's.
#[derive(Debug)]
struct FlagSpelled<E> {
    text: String,
    error: E,
}

impl<E> std::fmt::Display for FlagSpelled<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl<E: std::error::Error> std::error::Error for FlagSpelled<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.error.source()
    }
}

/// `error` as an [`anyhow::Error`] whose message names the flags of `table`.
pub fn spelled<E>(error: E, table: &[(&str, &str)]) -> anyhow::Error
where
    E: std::error::Error + Send + Sync + 'static,
{
    anyhow::Error::new(FlagSpelled {
        text: with_flags(error.to_string(), table),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_text_of_the_table_is_replaced_once() {
        for (field, flag) in INSTALLATION_FLAGS {
            let text = with_flags(format!("x {field} y"), INSTALLATION_FLAGS);
            assert_eq!(text, format!("x {flag} y"), "{field}");
        }
    }

    #[test]
    fn fields_become_flags_and_causes_stay() {
        let io = std::io::Error::other("disk full");
        #[derive(Debug)]
        struct E(std::io::Error);
        impl std::fmt::Display for E {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("Options::out = x failed")
            }
        }
        impl std::error::Error for E {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let e = spelled(E(io), &[("Options::out = ", "--out ")]);
        assert_eq!(e.to_string(), "--out x failed");
        assert_eq!(e.chain().nth(1).unwrap().to_string(), "disk full");
    }
}
