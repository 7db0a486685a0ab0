//! Each option struct checks its ranges in one place, `validate()`, which the library's entry
//! points call: the error names the struct's field (not a command-line flag) and the accepted
//! range.

use nalgebra::Point3;
use ultrapose_installation::fixes::TofRows;
use ultrapose_installation::mic_calibration::{ReadingNoise, calibrate_from};
use ultrapose_installation::{
    FixOptions, InstallationError, MicCalibrationOptions, NoiseFitOptions, StaticFixes,
    TrackingOptions,
};

/// The field and the accepted range of an out-of-range error, and its message.
fn out_of_range(e: InstallationError) -> (&'static str, String, String) {
    let text = e.to_string();
    assert!(
        !text.contains("--"),
        "a library message names no flag: {text}"
    );
    match e {
        InstallationError::OptionOutOfRange {
            option, accepted, ..
        } => (option, accepted, text),
        other => panic!("not an option error: {other:?}"),
    }
}

#[test]
fn tracking_options_name_their_fields() {
    let o = TrackingOptions {
        sample_period_s: 0.0,
        ..TrackingOptions::default()
    };
    let (field, accepted, text) = out_of_range(o.validate().unwrap_err());
    assert_eq!(field, "TrackingOptions::sample_period_s");
    assert_eq!(accepted, "[0.0001, 10] s");
    assert!(
        text.starts_with("TrackingOptions::sample_period_s = 0 is outside the accepted range"),
        "{text}"
    );
    // A prior given in millimetres is refused, not used as a point 1 km away.
    let o = TrackingOptions {
        initial_guess_m: Some(Point3::new(500.0, 0.0, 0.0)),
        ..TrackingOptions::default()
    };
    let (field, _, text) = out_of_range(o.validate().unwrap_err());
    assert_eq!(field, "TrackingOptions::initial_guess_m");
    assert!(
        text.contains("(500, 0, 0)") && text.contains("[-50, 50] m"),
        "{text}"
    );
    let o = TrackingOptions {
        initial_guess_m: Some(Point3::new(f64::NAN, 0.0, 0.0)),
        ..TrackingOptions::default()
    };
    assert!(o.validate().is_err());
}

fn mic_options(change: impl FnOnce(&mut MicCalibrationOptions)) -> MicCalibrationOptions {
    let mut o = MicCalibrationOptions::default();
    change(&mut o);
    o
}

#[test]
fn mic_calibration_options_name_their_fields() {
    assert!(MicCalibrationOptions::default().validate().is_ok());
    for (o, want, range) in [
        (
            mic_options(|o| o.tof_std_s = -1.0),
            "MicCalibrationOptions::tof_std_s",
            "(0, 1) s",
        ),
        (
            mic_options(|o| o.sound_speed_m_per_s = Some(f64::NAN)),
            "MicCalibrationOptions::sound_speed_m_per_s",
            "(0, 10000) m/s",
        ),
        (
            mic_options(|o| o.hardware_delay_s = Some(1.0)),
            "MicCalibrationOptions::hardware_delay_s",
            "(-1, 1) s",
        ),
        (
            mic_options(|o| o.reading_noise = ReadingNoise::Given(2.0)),
            "ReadingNoise::Given reading_tof_std_s",
            "(0, 1) s",
        ),
        (
            mic_options(|o| o.reading_noise = ReadingNoise::PerAverage(0)),
            "ReadingNoise::PerAverage readings_per_average",
            "[1, inf) readings",
        ),
        (
            mic_options(|o| o.gradient_reference_m = Some(Point3::new(0.0, 0.0, -60.0))),
            "MicCalibrationOptions::gradient_reference_m",
            "[-50, 50] m per coordinate",
        ),
    ] {
        let (field, accepted, _) = out_of_range(o.validate().unwrap_err());
        assert_eq!((field, accepted.as_str()), (want, range));
        // The entry point checks them before it reads the data (this text is no CSV).
        let e = calibrate_from("not a calibration file".as_bytes(), "cal.csv", &o).unwrap_err();
        assert_eq!(out_of_range(e).0, want);
    }
}

#[test]
fn fix_options_name_their_fields() {
    assert!(FixOptions::default().validate().is_ok());
    let mut o = FixOptions {
        initial_guess_m: Some(Point3::new(0.0, 1e3, 0.0)),
        ..FixOptions::default()
    };
    assert_eq!(
        out_of_range(o.validate().unwrap_err()).0,
        "FixOptions::initial_guess_m"
    );
    o.initial_guess_m = None;
    o.nls.step_tolerance_m = 0.0;
    assert_eq!(
        out_of_range(o.validate().unwrap_err()).0,
        "FixOptions::nls.step_tolerance_m"
    );
    o.nls.step_tolerance_m = 1e-12;
    o.nls.max_iterations = 0;
    assert_eq!(
        out_of_range(o.validate().unwrap_err()).0,
        "FixOptions::nls.max_iterations"
    );
    // StaticFixes::new refuses them.
    let mics = ultrapose_ingest::setup::parse_mics(
        include_bytes!("../../../docs/examples/user-mics.toml"),
        "user-mics.toml",
    )
    .unwrap();
    let reader = ultrapose_ingest::setup::TofReader::new(
        include_bytes!("../../../docs/examples/tof.csv").as_slice(),
        "tof.csv",
        &mics.names,
    )
    .unwrap();
    let e = StaticFixes::new(&mics, TofRows::new(reader, "tof.csv", &mics.names), o)
        .err()
        .expect("refused");
    assert_eq!(out_of_range(e).0, "FixOptions::nls.max_iterations");
}

#[test]
fn noise_fit_options_name_their_fields() {
    let o = NoiseFitOptions {
        order: 0,
        ..NoiseFitOptions::default()
    };
    let (field, accepted, text) = out_of_range(o.validate().unwrap_err());
    assert_eq!(
        (field, accepted.as_str()),
        ("NoiseFitOptions::order", "1..=6")
    );
    assert_eq!(
        text,
        "NoiseFitOptions::order = 0 is outside the accepted range 1..=6"
    );
}

#[test]
fn rows_options_name_their_fields() {
    use ultrapose_installation::robot_calibration::RowsOptions;
    let o = RowsOptions {
        nominal_tolerance_m: 0.0,
        ..RowsOptions::default()
    };
    let (field, accepted, text) = out_of_range(o.validate().unwrap_err());
    assert_eq!(
        (field, accepted.as_str()),
        ("RowsOptions::nominal_tolerance_m", "(0, 1] m")
    );
    assert_eq!(
        text,
        "RowsOptions::nominal_tolerance_m = 0 is outside the accepted range (0, 1] m"
    );
    // The stand-still options' ranges, named as fields of this struct.
    let mut o = RowsOptions::default();
    o.stand_still.settle_s = 5000.0;
    let (field, accepted, text) = out_of_range(o.validate().unwrap_err());
    assert_eq!(
        (field, accepted.as_str()),
        ("RowsOptions::stand_still.settle_s", "[0, 3600) s")
    );
    assert_eq!(
        text,
        "RowsOptions::stand_still.settle_s = 5000 is outside the accepted range [0, 3600) s"
    );
    let mut o = RowsOptions::default();
    o.stand_still.min_dwell_s = 1.0;
    let (field, accepted, _) = out_of_range(o.validate().unwrap_err());
    assert_eq!(field, "RowsOptions::stand_still.min_dwell_s");
    assert_eq!(accepted, "(settle_s = 2, 3600] s");
    let mut o = RowsOptions::default();
    o.stand_still.tolerance_rad = f64::NAN;
    assert_eq!(
        out_of_range(o.validate().unwrap_err()).0,
        "RowsOptions::stand_still.tolerance_rad"
    );
    assert!(RowsOptions::default().validate().is_ok());
}
