//! Microphone calibration as a library (what `ultrapose calibrate-mics` reports, tested
//! without the binary): the chi-square test and the worst row, the reading noise for
//! `MICS.toml`, the refused inputs, and the check of the stated noise of an averaged TOF
//! against the residuals both ways.

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ultrapose_installation::mic_calibration::{
    MicCalibrationOptions, MicCalibrationReport, MicCalibrationWarning, ReadingNoise,
    calibrate_from,
};

const MICS: [[f64; 3]; 4] = [
    [1.5, 0.149, 0.0],
    [0.5, 1.149, 0.0],
    [0.5, 0.149, 1.0],
    [-0.3, -0.5, 0.8],
];
const SOUND_SPEED: f64 = 343.2;
const DELAY_S: f64 = 2e-6;

/// CAL.csv of a 3x3x3 grid of sender positions (27 rows, lines 2 to 28), TOFs with white
/// noise of STD `noise_s` (seeded) and `outlier_s` added to (row `bad_row`, microphone M2).
fn cal_csv(noise_s: f64, seed: u64, bad_row: usize, outlier_s: f64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, noise_s).unwrap();
    let mut text = String::from("x_m,y_m,z_m,M1,M2,M3,M4\n");
    let mut row = 0;
    for x in [0.3, 0.5, 0.7] {
        for y in [-0.05, 0.15, 0.35] {
            for z in [-0.1, 0.05, 0.2] {
                let s = Point3::new(x, y, z);
                let cells: Vec<String> = (MICS.iter().enumerate())
                    .map(|(i, m)| {
                        let extra = if row == bad_row && i == 1 {
                            outlier_s
                        } else {
                            0.0
                        };
                        let tof = (Point3::from(*m) - s).norm() / SOUND_SPEED
                            + DELAY_S
                            + normal.sample(&mut rng)
                            + extra;
                        format!("{tof:.15e}")
                    })
                    .collect();
                text += &format!("{x},{y},{z},{}\n", cells.join(","));
                row += 1;
            }
        }
    }
    text
}

fn calibrate(csv: &str, options: &MicCalibrationOptions) -> MicCalibrationReport {
    calibrate_from(csv.as_bytes(), "cal.csv", options).unwrap()
}

fn stated(tof_std_s: f64) -> MicCalibrationOptions {
    MicCalibrationOptions {
        tof_std_s,
        ..MicCalibrationOptions::default()
    }
}

/// Readings 27 x 4 = 108, unknowns 4 x 3 + speed + delay = 14.
const DOF: usize = 94;

#[test]
fn consistent_data_give_a_clean_report() {
    let r = calibrate(&cal_csv(2e-8, 1, 99, 0.0), &stated(2e-8));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!(!r.is_inconsistent());
    assert_eq!(r.calibration.degrees_of_freedom, DOF);
    assert!(r.worst_row.is_none());
    // 2e-8 s of TOF is 7 um of range; the positions to well within 0.1 mm.
    for (m, truth) in r.calibration.mics_m.iter().zip(MICS) {
        assert!((m - Point3::from(truth)).norm() < 1e-4, "{m}");
    }
    assert_eq!((r.tof_std_s, r.tof_std_s_source), (1e-7, "default"));
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["status"], "ok");
    assert_eq!(json["degrees_of_freedom"], DOF);
    assert_eq!(json["microphones"][1]["name"], "M2");
    let text = r.to_string();
    assert!(
        text.starts_with(
            "# Calibrated by `ultrapose calibrate-mics` from cal.csv (27 sender positions).\n"
        ),
        "{text}"
    );
    assert!(!text.contains("WARNING"), "{text}");
    assert!(text.contains("\ntof_std_s = 1e-7\n"), "{text}");
}

/// The workflow's case: the stated noise of an averaged TOF 7x what the data have.
#[test]
fn a_stated_noise_7x_too_large_is_warned_about_with_its_factor() {
    let r = calibrate(&cal_csv(2e-8, 2, 99, 0.0), &stated(1.4e-7));
    let [
        MicCalibrationWarning::StatedNoise {
            reduced_chi_square,
            degrees_of_freedom: DOF,
            ..
        },
    ] = r.warnings[..]
    else {
        panic!("{:?}", r.warnings);
    };
    // 94 DOF: the reduced chi-square to sqrt(2/94) = 15 %, the factor to 7 %; 20 % allowed.
    let factor = 1.0 / reduced_chi_square.sqrt();
    assert!((factor / 7.0 - 1.0).abs() < 0.2, "{factor}");
    let w = r.warnings[0].to_string();
    assert!(
        w.starts_with(&format!(
            "cal.csv: MicCalibrationOptions::tof_std_s = 1.4e-7 s is about {factor:.1}x too large"
        )),
        "{w}"
    );
    assert!(r.to_string().contains(
        "# WARNING (MicCalibrationOptions::tof_std_s): cal.csv: MicCalibrationOptions::tof_std_s"
    ));
}

#[test]
fn a_stated_noise_7x_too_small_is_inconsistent_and_warned_about_with_its_factor() {
    let r = calibrate(&cal_csv(1.4e-7, 3, 99, 0.0), &stated(2e-8));
    assert!(r.is_inconsistent());
    let found: Vec<f64> = (r.warnings.iter())
        .filter_map(|w| match w {
            MicCalibrationWarning::StatedNoise {
                reduced_chi_square, ..
            } => Some(reduced_chi_square.sqrt()),
            _ => None,
        })
        .collect();
    assert_eq!(found.len(), 1, "{:?}", r.warnings);
    assert!((found[0] / 7.0 - 1.0).abs() < 0.2, "{found:?}");
    assert!(matches!(
        r.warnings[0],
        MicCalibrationWarning::Inconsistent { .. }
    ));
}

/// One bad reading (0.3 ms, about 10 cm) is named by its row, and is not taken for the noise
/// level: without the row the fit is consistent.
#[test]
fn a_gross_outlier_is_named_by_its_row_and_not_taken_for_the_noise_level() {
    let csv = cal_csv(2e-8, 4, 4, 3e-4);
    let r = calibrate(&csv, &stated(2e-8));
    assert!(r.is_inconsistent());
    let w = r.worst_row.as_ref().unwrap();
    // Row 5 of the grid is line 6 of the file.
    assert_eq!((w.line, w.microphone.as_str()), (6, "M2"));
    assert!(w.p_value_without.unwrap() > 1e-6);
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    let text = r.warnings[0].to_string();
    assert!(
        text.contains("the worst row is line 6 (microphone M2")
            && text.contains("(consistent, p-value")
            && text.ends_with("to drop it: MicCalibrationOptions::exclude_lines += 6"),
        "{text}"
    );
    let options = MicCalibrationOptions {
        exclude_lines: vec![6],
        ..stated(2e-8)
    };
    let r = calibrate(&csv, &options);
    assert!(
        !r.is_inconsistent() && r.warnings.is_empty(),
        "{:?}",
        r.warnings
    );
    assert_eq!(r.excluded_lines, [6]);
    assert!(r.to_string().contains("# Left out: line 6 of the data.\n"));
}

#[test]
fn the_reading_noise_is_estimated_from_the_residuals() {
    let csv = cal_csv(2e-8, 5, 99, 0.0);
    let options = MicCalibrationOptions {
        reading_noise: ReadingNoise::PerAverage(100),
        ..stated(2e-8)
    };
    let r = calibrate(&csv, &options);
    let c = &r.calibration;
    let expected = (c.chi_square / c.degrees_of_freedom as f64).sqrt() * 2e-8 * 10.0;
    assert_eq!((r.tof_std_s, r.tof_std_s_source), (expected, "estimated"));
    // White noise of 2e-8 s per average of 100 readings: 2e-7 s per reading, to 7 %.
    assert!((r.tof_std_s / 2e-7 - 1.0).abs() < 0.2, "{}", r.tof_std_s);
}

#[test]
fn refused_inputs_name_the_line_or_the_microphone() {
    let csv = cal_csv(2e-8, 6, 99, 0.0);
    let options = MicCalibrationOptions {
        exclude_lines: vec![1],
        ..stated(2e-8)
    };
    let e = calibrate_from(csv.as_bytes(), "cal.csv", &options)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "MicCalibrationOptions::exclude_lines 1: cal.csv has no data row on line 1; accepted: the lines of its data \
         rows (2, 3, 4, 5, 6, 7, 8, 9, 10, 11, ...)"
    );
    // M4 read at 3 positions only.
    let mut text = String::from("x_m,y_m,z_m,M1,M2,M3,M4\n");
    for (k, line) in csv.lines().skip(1).enumerate() {
        if k >= 3 {
            let (head, _) = line.rsplit_once(',').unwrap();
            text += &format!("{head},\n");
        } else {
            text += &format!("{line}\n");
        }
    }
    let e = calibrate_from(text.as_bytes(), "cal.csv", &stated(2e-8))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(
            "cal.csv: microphone M4 (header column 7) has a reading at 3 calibration positions \
             (lines 2, 3, 4); accepted: at least 4 non-coplanar sender positions"
        ),
        "{e}"
    );
}

/// The workflow's calibration data fitted with a constant speed: the gradient they need is
/// warned about, and the large residuals it leaves are not taken for the noise level.
#[test]
fn a_missing_gradient_is_not_taken_for_the_noise_level() {
    let path = format!("{}/../../docs/examples/cal.csv", env!("CARGO_MANIFEST_DIR"));
    let csv = std::fs::read_to_string(path).unwrap();
    // The averages scatter by about 6.5e-8 s (docs/examples/README.md). Stated 3.5e-8 s, the
    // constant-speed fit's reduced chi-square is above 9 and the gradient fit's below it: the
    // rule that the gradient explains the residuals decides.
    let r = calibrate(&csv, &stated(3.5e-8));
    assert!(r.is_inconsistent());
    assert!(
        matches!(r.warnings[0], MicCalibrationWarning::Gradient { .. }),
        "{:?}",
        r.warnings
    );
    assert!(
        !r.warnings
            .iter()
            .any(|w| matches!(w, MicCalibrationWarning::StatedNoise { .. })),
        "{:?}",
        r.warnings
    );
    // With the gradient, the averages' own noise fits.
    let options = MicCalibrationOptions {
        estimate_gradient: true,
        ..stated(6.5e-8)
    };
    let r = calibrate(&csv, &options);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}
