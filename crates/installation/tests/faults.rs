//! Sensor faults tracked through the library, asserted on values (samples, flags, summary,
//! warnings): the library side of the fault cases of `crates/cli/tests/track_faults.rs`,
//! which run the binary on the same kind of input. Every input is generated here in memory:
//! microphones as in a room, white TOF noise of 0.2 us (seeded), a sender on a slow path.

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Uniform};
use ultrapose_acoustics::atmosphere::sound_speed_from_temperature;
use ultrapose_acoustics::multilateration::TofModel;
use ultrapose_ingest::Format;
use ultrapose_ingest::setup::{Mics, References};
use ultrapose_installation::tracking::{TrackFlag, TrackSummary, TrackedSample, TrackingRun};
use ultrapose_installation::warnings::{NothingTracked, Readmission};
use ultrapose_installation::{Installation, Measurements, TrackWarning, TrackingOptions};

const HD_S: f64 = 1e-5;
const NOISE_S: f64 = 2e-7;
const TS: f64 = 0.02;
const MICS5: [[f64; 3]; 5] = [
    [1.5, 0.149, 0.0],
    [0.5, 1.149, 0.0],
    [0.5, 0.149, 1.0],
    [-0.3, -0.5, 0.6],
    [1.2, 1.0, 0.9],
];
const REFERENCE: [f64; 3] = [0.5, 0.149, 0.3];
/// The steady-state error of four or five channels of 0.2 us is about 0.1 mm per axis; an
/// error below this bound (m) means the fault did not reach the estimate.
const CLEAN_M: f64 = 1e-3;

/// The installation of the first `m` microphones (20 degC, HD 10 us, 0.2 us), with the
/// reference sender `R` if `reference`.
fn installation(m: usize, reference: bool) -> Installation {
    let c = sound_speed_from_temperature(20.0).unwrap();
    let mics = Mics {
        names: (1..=m).map(|i| format!("M{i}")).collect(),
        positions_m: MICS5[..m].iter().map(|p| Point3::from(*p)).collect(),
        sigmas_s: vec![NOISE_S; m],
        model: TofModel::ConstantSpeed {
            sound_speed_m_per_s: c,
            hardware_delay_s: HD_S,
        },
    };
    let inst = Installation::new(mics);
    if !reference {
        return inst;
    }
    inst.with_references(References {
        names: vec!["R".into()],
        positions: vec![Point3::from(REFERENCE)],
        period_s: 0.5,
        n_r_pseudo_noise: 1e-13,
    })
}

/// A slow path (2 cm/s), m.
fn slow(t: f64) -> Point3<f64> {
    Point3::new(0.6 + 0.01 * t, 0.3, 0.1 + 0.005 * t)
}

/// Who a reading belongs to, for the fault closure.
#[derive(Clone, Copy, PartialEq)]
enum Who {
    Moving,
    Reference,
}

/// The format of a generated recording.
#[derive(Clone, Copy, PartialEq)]
enum Fmt {
    /// CSV of TOFs.
    Tof,
    /// CSV of counter readings.
    Counts,
    /// The prototype's files (App. E): the moving sender's, and the reference's apart.
    Prototype,
}

/// A TOF CSV of `n` samples of the moving sender `S` on the first `m` microphones (and the
/// reference `R` 6 ms after each, if `reference`); `fault(who, k, i, tof)` may change or
/// drop reading `i` of sample `k` (TOF with HD, s). Returns the CSV and the truth.
fn recording(
    m: usize,
    n: usize,
    reference: bool,
    fault: impl FnMut(Who, usize, usize, f64) -> Option<f64>,
) -> (String, Vec<Point3<f64>>) {
    let (text, _, truth) = recording_as(Fmt::Tof, m, n, reference, fault);
    (text, truth)
}

/// [`recording`] in `fmt`: counter readings are `round(tof 10 MHz - 1/2)` modulo 2^16
/// (+25 us is a carrier slip). Returns the recording, the prototype reference file (empty
/// for CSV: the reference's records are in the CSV) and the truth.
fn recording_as(
    fmt: Fmt,
    m: usize,
    n: usize,
    reference: bool,
    mut fault: impl FnMut(Who, usize, usize, f64) -> Option<f64>,
) -> (String, String, Vec<Point3<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let noise = Normal::new(0.0, NOISE_S).unwrap();
    let c = sound_speed_from_temperature(20.0).unwrap();
    let names: Vec<String> = (1..=m).map(|i| format!("M{i}")).collect();
    let mut text = match fmt {
        Fmt::Tof => format!(
            "# ultrapose-measurements v1 tof_s\ntime_s,sender,{}\n",
            names.join(",")
        ),
        Fmt::Counts => format!(
            "# ultrapose-measurements v1 counts\ntime_s,sender,{}\n",
            names.join(",")
        ),
        Fmt::Prototype => String::new(),
    };
    let mut ref_text = String::new();
    let mut truth = Vec::new();
    let cell = |v: Option<f64>| -> String {
        match (v, fmt) {
            (None, Fmt::Prototype) => "0".into(),
            (None, _) => String::new(),
            (Some(v), Fmt::Tof) => format!("{v:e}"),
            (Some(v), _) => format!("{}", ((v * 1e7 - 0.5).round() as i64).rem_euclid(65536)),
        }
    };
    let mut row = |who: Who, k: usize, p: Point3<f64>, rng: &mut ChaCha8Rng| -> Vec<String> {
        MICS5[..m]
            .iter()
            .enumerate()
            .map(|(i, mic)| {
                let d = (p - Point3::from(*mic)).norm();
                cell(fault(who, k, i, d / c + HD_S + noise.sample(rng)))
            })
            .collect()
    };
    let prototype_line = |cells: &[String]| -> String {
        cells.iter().map(|c| format!("{c:>7}")).collect::<String>() + "\n"
    };
    for k in 0..n {
        let t = TS * k as f64;
        let p = slow(t);
        truth.push(p);
        let cells = row(Who::Moving, k, p, &mut rng);
        if fmt == Fmt::Prototype {
            text += &prototype_line(&cells);
        } else {
            text += &format!("{t:.6},S,{}\n", cells.join(","));
        }
        if reference {
            let cells = row(Who::Reference, k, Point3::from(REFERENCE), &mut rng);
            if fmt == Fmt::Prototype {
                ref_text += &prototype_line(&cells);
            } else if !cells.iter().all(String::is_empty) {
                text += &format!("{:.6},R,{}\n", t + 0.006, cells.join(","));
            }
        }
    }
    (text, ref_text, truth)
}

struct Tracked {
    samples: Vec<TrackedSample>,
    summary: TrackSummary,
}

impl Tracked {
    /// Largest position error of the samples with a position, m (sample k at time k Ts).
    fn max_error(&self, truth: &[Point3<f64>]) -> f64 {
        self.samples
            .iter()
            .filter(|s| s.has_position())
            .map(|s| (s.output.position_m - truth[(s.time_s / TS).round() as usize]).norm())
            .fold(0.0, f64::max)
    }
    fn flagged(&self, flag: TrackFlag) -> usize {
        self.samples
            .iter()
            .filter(|s| s.flags.contains(flag))
            .count()
    }
    fn warnings(&self) -> &[TrackWarning] {
        &self.summary.warnings
    }
}

fn track(inst: &Installation, csv: &str, options: TrackingOptions) -> Tracked {
    track_as(inst, Format::Csv, csv, None, options)
}

/// Tracks `text` in `format`, with the prototype reference file `reference` if given.
fn track_as(
    inst: &Installation,
    format: Format,
    text: &str,
    reference: Option<&str>,
    options: TrackingOptions,
) -> Tracked {
    let source = Measurements::from_reader(text.as_bytes(), "run", format, &options).unwrap();
    let reference = reference.map(|r| {
        let reader = ultrapose_ingest::PrototypeReader::new(
            r.as_bytes(),
            "run_ref.dat",
            "R".to_string(),
            0.0,
            options.sample_period_s,
            options.reader_options(),
        )
        .unwrap();
        Measurements::from_source(Box::new(reader), Format::Prototype)
    });
    let mut run = TrackingRun::with_extras(inst, options, source, reference, None).unwrap();
    let mut samples = Vec::new();
    while let Some(s) = run.next_sample() {
        samples.push(s.unwrap().clone());
    }
    Tracked {
        samples,
        summary: run.summary().clone(),
    }
}

/// M4 stuck at 6.5535 ms from sample 250: excluded to the end (with five microphones and
/// with four), the estimate clean, the warning naming it and saying it stayed excluded.
#[test]
fn a_channel_stuck_for_seconds_is_excluded_and_reported() {
    for m in [5, 4] {
        let (csv, truth) = recording(m, 500, false, |_, k, i, t| {
            Some(if i == 3 && k >= 250 { 6.5535e-3 } else { t })
        });
        let o = track(&installation(m, false), &csv, TrackingOptions::default());
        let e = o.max_error(&truth);
        assert!(e < CLEAN_M, "{m} mics: {e} m");
        assert_eq!(o.summary.excluded_channels, ["M4"]);
        assert!(o.summary.excluded_readings > 200);
        assert_eq!(o.summary.reacquired, 0);
        let s = &o.samples[300];
        assert_eq!(
            s.microphones_in(s.output.excluded_mask).collect::<Vec<_>>(),
            ["M4"]
        );
        let excluded: Vec<&TrackWarning> = o
            .warnings()
            .iter()
            .filter(|w| {
                matches!(w,
                    TrackWarning::ChannelExcluded { microphone, then: Readmission::Never, .. }
                    | TrackWarning::ChannelExcludedUnverified {
                        microphone, then: Readmission::Never, ..
                    } if microphone == "M4")
            })
            .collect();
        assert_eq!(excluded.len(), 1, "{m} mics: {:?}", o.warnings());
        // Four microphones: three are left, which cannot check each other.
        assert_eq!(
            matches!(excluded[0], TrackWarning::ChannelExcludedUnverified { .. }),
            m == 4
        );
        if m == 4 {
            assert!(o.flagged(TrackFlag::Unverified) > 200);
        } else {
            assert_eq!(o.flagged(TrackFlag::Unverified), 0);
        }
    }
}

/// An echo of 0.3 ms on M2 for 2 s: the estimate stays clean and M2 is back in use after
/// it, readmitted (the warning says so).
#[test]
fn an_echo_of_two_seconds_does_not_wreck_the_estimate() {
    for m in [4, 5] {
        let (csv, truth) = recording(m, 500, false, |_, k, i, t| {
            Some(if i == 1 && (250..350).contains(&k) {
                t + 3e-4
            } else {
                t
            })
        });
        let o = track(&installation(m, false), &csv, TrackingOptions::default());
        let e = o.max_error(&truth);
        assert!(e < CLEAN_M, "{m} mics: {e} m");
        assert!(
            o.samples[360..]
                .iter()
                .all(|s| s.output.accepted == m as u32)
        );
        assert!(
            o.warnings().iter().any(|w| matches!(w,
                TrackWarning::ChannelExcluded { microphone, then: Readmission::Included(n), .. }
                | TrackWarning::ChannelExcludedUnverified {
                    microphone, then: Readmission::Included(n), ..
                } if microphone == "M2" && *n >= 1)),
            "{:?}",
            o.warnings()
        );
    }
}

/// Two random channels of four: no fix is consistent and no single channel can be blamed;
/// no sample gets a position, and the warning counts why.
#[test]
fn a_run_that_never_initializes_says_why() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let random = Uniform::new(0.0, 6.5e-3).unwrap();
    let (csv, _) = recording(4, 200, false, |_, _, i, t| {
        Some(if i >= 2 { random.sample(&mut rng) } else { t })
    });
    let o = track(&installation(4, false), &csv, TrackingOptions::default());
    assert_eq!(o.samples.len(), 200);
    assert!(o.samples.iter().all(|s| !s.has_position()));
    let s = &o.summary;
    assert_eq!(s.initializing, 200);
    assert_eq!(s.initializing_inconsistent + s.initializing_fix_failed, 200);
    assert!(
        o.warnings().iter().any(|w| matches!(w,
            TrackWarning::NeverPositioned { samples: 200, inconsistent, fix_failed, .. }
            if inconsistent + fix_failed == 200)),
        "{:?}",
        o.warnings()
    );
}

/// A sender that is not in the input, a recording of the reference sender alone, and one
/// whose first sender is not the one meant: no sample, or another sender, and the warning
/// says which.
#[test]
fn runs_that_track_nothing_or_another_sender_say_so() {
    let (csv, _) = recording(4, 50, true, |_, _, _, t| Some(t));
    let inst = installation(4, false);
    let o = track(
        &inst,
        &csv,
        TrackingOptions {
            sender: Some("S1".into()),
            ..TrackingOptions::default()
        },
    );
    assert!(o.samples.is_empty());
    assert!(
        o.warnings().iter().any(|w| matches!(w,
            TrackWarning::NothingTracked { seen, reason: NothingTracked::SenderAbsent { sender }, .. }
            if sender == "S1" && seen == &["S", "R"])),
        "{:?}",
        o.warnings()
    );
    let only: String = csv
        .lines()
        .filter(|l| !l.contains(",S,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let o = track(&installation(4, true), &only, TrackingOptions::default());
    assert!(o.samples.is_empty());
    assert!(o.warnings().iter().any(|w| matches!(
        w,
        TrackWarning::NothingTracked {
            reason: NothingTracked::OnlyReferences,
            ..
        }
    )));
    let swapped = csv
        .replace(",S,", ",X,")
        .replace(",R,", ",S,")
        .replace(",X,", ",R,");
    let o = track(&inst, &swapped, TrackingOptions::default());
    assert_eq!(o.samples[0].sender, "R");
    assert!(
        o.warnings().iter().any(|w| matches!(w,
            TrackWarning::OtherSendersIgnored { tracked, ignored: 50, others, .. }
            if tracked == "R" && others == &["S"])),
        "{:?}",
        o.warnings()
    );
}

/// The reference sender's records end at 4 s: the lines after are flagged stale, counted,
/// and the warning says the reference stopped (at the time of its last reading used).
#[test]
fn a_reference_sender_that_stops_is_counted_and_reported() {
    let (csv, _) = recording(4, 500, true, |who, k, _, t| {
        (who == Who::Moving || k < 200).then_some(t)
    });
    let o = track(&installation(4, true), &csv, TrackingOptions::default());
    let stale = o.summary.reference_stale;
    assert_eq!(stale as usize, o.flagged(TrackFlag::ReferenceStale));
    assert!(stale > 200, "{stale}");
    let at_end = o.warnings().iter().find_map(|w| match w {
        TrackWarning::ReferenceStale { lines, at_end, .. } if *lines == stale => *at_end,
        _ => None,
    });
    let at_end = at_end.expect("a stale warning with the time of the last reading");
    let last = at_end.last_used_s.expect("readings were used before");
    assert!((3.5..=4.1).contains(&last), "{last}");
    // The samples before have the age of the readings, and it grows after they stop.
    let s = o.samples.last().unwrap();
    assert!(s.reference_age_s.unwrap() > 5.0, "{:?}", s.reference_age_s);
}

/// A carrier slip (+25 us) on M1's first counter reading is not carried into the run (no
/// slip "removed" later, the estimate clean); one on the reference's first reading of M2 is
/// removed against the known position's model, once, in a counts CSV and in a prototype
/// reference file read in step.
#[test]
fn a_slipped_first_reading_does_not_corrupt_the_run() {
    let slip_m1 =
        |_: Who, k: usize, i: usize, t: f64| Some(if k == 0 && i == 0 { t + 25e-6 } else { t });
    let (text, _, truth) = recording_as(Fmt::Prototype, 4, 250, false, slip_m1);
    let o = track_as(
        &installation(4, false),
        Format::Prototype,
        &text,
        None,
        TrackingOptions::default(),
    );
    let e = o.max_error(&truth);
    assert!(e < CLEAN_M, "moving: {e} m");
    assert_eq!(o.summary.carrier_slips_removed, 0);
    assert!(o.samples.iter().all(|s| s.carrier_slips().is_some()));
    let slip_ref = |who: Who, k: usize, i: usize, t: f64| {
        Some(if who == Who::Reference && k == 0 && i == 1 {
            t + 25e-6
        } else {
            t
        })
    };
    for fmt in [Fmt::Counts, Fmt::Prototype] {
        let (text, ref_text, truth) = recording_as(fmt, 4, 500, true, slip_ref);
        let (format, reference) = match fmt {
            Fmt::Prototype => (Format::Prototype, Some(ref_text.as_str())),
            _ => (Format::Csv, None),
        };
        let o = track_as(
            &installation(4, true),
            format,
            &text,
            reference,
            TrackingOptions::default(),
        );
        let e = o.max_error(&truth);
        assert!(e < CLEAN_M, "reference slip: {e} m");
        assert_eq!(o.summary.carrier_slips_removed, 1);
        assert_eq!(o.summary.reference_samples, 500);
        assert!(
            o.samples
                .iter()
                .all(|s| !s.flags.contains(TrackFlag::ReferenceStale))
        );
    }
}

/// A sample period that does not fit the data: 0.05 s on 0.02 s steps skips most samples
/// as not advancing (with `skip_invalid`), 0.005 s bridges three ticks per sample; each
/// warning gives the data's median step.
#[test]
fn a_sample_period_that_does_not_fit_the_data_is_warned_about() {
    let (csv, _) = recording(4, 300, false, |_, _, _, t| Some(t));
    let inst = installation(4, false);
    let long = track(
        &inst,
        &csv,
        TrackingOptions {
            sample_period_s: 0.05,
            skip_invalid: true,
            ..TrackingOptions::default()
        },
    );
    assert!(long.summary.skipped_not_advancing > 100);
    assert!(
        long.warnings().iter().any(|w| matches!(w,
            TrackWarning::NotAdvancing { median_step_s, skipped, .. }
            if (median_step_s - TS).abs() < 1e-9 && *skipped == long.summary.skipped_not_advancing)),
        "{:?}",
        long.warnings()
    );
    let short = track(
        &inst,
        &csv,
        TrackingOptions {
            sample_period_s: 0.005,
            ..TrackingOptions::default()
        },
    );
    assert!(
        short.summary.bridged_ticks >= 3 * 299 - 3,
        "{}",
        short.summary.bridged_ticks
    );
    assert!(
        short.warnings().iter().any(|w| matches!(w,
            TrackWarning::BridgedTicks { median_step_s, .. } if (median_step_s - TS).abs() < 1e-9)),
        "{:?}",
        short.warnings()
    );
    // Without skip_invalid, a sample on the same tick as the previous one is an error.
    let source = Measurements::from_reader(
        csv.as_bytes(),
        "run.csv",
        Format::Csv,
        &TrackingOptions::default(),
    )
    .unwrap();
    let options = TrackingOptions {
        sample_period_s: 0.05,
        ..TrackingOptions::default()
    };
    let mut run = TrackingRun::new(&inst, options, source).unwrap();
    let mut error = None;
    while let Some(s) = run.next_sample() {
        if let Err(e) = s {
            error = Some(e);
            break;
        }
    }
    assert!(
        matches!(
            error,
            Some(ultrapose_installation::InstallationError::SameTick { line: 4, .. })
        ),
        "{error:?}"
    );
    assert!(
        run.next_sample().is_none(),
        "the run has ended at the error"
    );
}

/// A prototype reference file for an installation without reference senders is refused
/// when the run is built, not at its first sample.
#[test]
fn a_reference_file_without_reference_senders_is_refused() {
    let (text, ref_text, _) = recording_as(Fmt::Prototype, 4, 10, true, |_, _, _, t| Some(t));
    let options = TrackingOptions::default();
    let source =
        Measurements::from_reader(text.as_bytes(), "run", Format::Prototype, &options).unwrap();
    let reader = ultrapose_ingest::PrototypeReader::new(
        ref_text.as_bytes(),
        "run_ref.dat",
        "R".to_string(),
        0.0,
        TS,
        options.reader_options(),
    )
    .unwrap();
    let reference = Measurements::from_source(Box::new(reader), Format::Prototype);
    let run = TrackingRun::with_extras(
        &installation(4, false),
        options,
        source,
        Some(reference),
        None,
    );
    assert!(matches!(
        run,
        Err(ultrapose_installation::InstallationError::ReferenceRecordingWithoutReferences)
    ));
}
