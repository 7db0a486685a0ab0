//! Scenario files for user setups (issue 8) and sensor faults in the closed loop (issue 9):
//! own microphones, reference senders, atmosphere and noise strengths on a path that is not a
//! circle, and `[[sensor.fault]]` tables whose summary reports the errors during and after
//! each fault.

mod common;

use ultrapose_sim::{Scenario, Simulation};

fn parse(text: &str) -> ultrapose_sim::Result<Scenario> {
    Scenario::from_toml_str(text, "test.toml", &|_| Err("no files".into()))
}

fn preset_text(name: &str) -> String {
    let path = format!("{}/../../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

const LINE_SETUP: &str = r#"
name = "user-line"
description = "a straight move in a user's installation"
duration_s = 12.0
seed = 5

[robot]
model = "puma600"
errors = "kp1"
configuration = "left-up"

[controller]
compensation = true

[trajectory]
kind = "line"
from_m = [0.45, 0.10, 0.05]
to_m = [0.55, 0.25, 0.10]
start_time_s = 1.0
duration_s = 6.0

[sensor]
kind = "ultrasound"
noise = "nc1"
turbulence_std_at_1m_s = 0.15e-6
correlation_distance_m = 0.4
microphones_m = [[1.4, 0.1, 0.3], [0.5, 1.1, 0.4], [-0.3, 0.2, 0.5], [0.5, -0.8, 1.1]]
references_m = [[0.5, 0.15, 0.0]]
temperature_c = 24.0
n_grad_s_per_m2 = 0.0
virtual_sender_spacing_m = 0.05
qa_m2_per_s3 = 1e-6
"#;

#[test]
fn a_user_installation_on_a_line_closes_the_loop() {
    let sc = parse(LINE_SETUP).unwrap();
    let setup = sc.sensor.clone().unwrap();
    let layout = setup.layout.clone().unwrap();
    assert_eq!(layout.microphones_m.len(), 4);
    // 24 degC by (1.4): c = 331.4 sqrt(1 + 24/273) m/s.
    let c = 331.4 * (1.0f64 + 24.0 / 273.0).sqrt();
    assert!((layout.atmosphere.n_r_s_per_m - 1.0 / c).abs() < 1e-15);
    assert_eq!(setup.noise_set.turbulence_std_at_1m_s, 0.15e-6);
    let sim = Simulation::new(sc).unwrap();
    let config = sim.sensor_config(5).unwrap().unwrap();
    // Virtual senders every 5 cm along the 19 cm move (plus the end point).
    let n = config.virtual_path.points().len();
    assert!((4..=7).contains(&n), "{n} virtual senders");
    let out = sim.run_seeded(5).unwrap();
    let est = out.summary.estimation_error_after_settle_mm;
    let track = out.summary.tracking_error_after_settle_mm;
    println!(
        "user line: estimation max {:?} mm, tracking max {:?} mm",
        est.max, track.max
    );
    for axis in 0..3 {
        // 0.15 us of turbulence at 1 m is 0.05 mm; with this layout's dilution the error
        // stays well below 0.5 mm, where a wrong sound speed (the thesis's 342 m/s for the
        // layout's 24 degC, 0.3 %) would give a few millimetres.
        assert!(est.max[axis] < 0.5 && track.max[axis] < 0.6, "axis {axis}");
        assert!(est.std[axis] > 1e-4, "the noise is there");
    }
    assert!(
        out.summary.warnings.is_empty(),
        "{:?}",
        out.summary.warnings
    );
    assert!(out.summary.faults.is_empty());
}

#[test]
fn faults_in_a_scenario_are_reported_during_and_after() {
    let base = preset_text("tc1-kp1-nc1");
    let with_faults = format!(
        "{base}\n\
         [[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 2\nfrom_s = 20.0\nto_s = 30.0\n\n\
         [[sensor.fault]]\nkind = \"multipath\"\nmicrophone = 1\nfrom_s = 35.0\nto_s = 36.0\nextra_tof_s = 1e-3\n\n\
         [[sensor.fault]]\nkind = \"carrier-slip\"\nmicrophone = 3\nfrom_s = 40.0\nto_s = 41.0\n"
    );
    // As `Simulation::run_seeded` does, with each sample's error covariance logged: no
    // sample is confidently wrong, with the faults or without (NEES at most 10.3; 3.8 during
    // the dropout, on two microphones for 10 s). Before, the bare estimators' covariance
    // dropped the turbulence's slow part on two microphones: 286 samples of the dropout with
    // a NEES of 25 or more (52.8 at most, 0.79 mm off), nothing flagged.
    let run = |text: &str| common::run_logged(parse(text).unwrap(), 0, false);
    let clean = run(&base);
    let logged = run(&with_faults);
    for (what, r) in [("no fault", &clean.samples), ("faults", &logged.samples)] {
        let s = common::summary(r, 0.0, 1e9);
        println!("{what}: {s:?}");
        assert!(
            common::overconfident(r).is_empty(),
            "{what}: {:?}",
            common::overconfident(r)
        );
    }
    let (clean, out) = (clean.out, logged.out);
    let counts = out.summary.fault_counts.unwrap();
    // 10 s at 50 Hz of microphone 2 (moving and reference readings), 1 s of echoes, 1 s
    // of slips, all recovered from the prior. The 1 ms echo is 40 whole carrier periods, more
    // than a slip (at most 5): it is left to the gate, not moved back. With the thesis's
    // three microphones no channel can be excluded (the tracker does so with four or more);
    // the EKF's re-acquisition after 25 rejections (0.5 s) takes only a reading its re-opened
    // 10 mm uncertainty explains, so the 343 mm echo stays gated for the whole second (it
    // was accepted: 333 mm of error).
    assert!(counts.dropped >= 500, "{counts:?}");
    assert_eq!(counts.multipath, 50, "{counts:?}");
    assert_eq!(counts.slipped, 50, "{counts:?}");
    assert_eq!(counts.slips_recovered, 50, "{counts:?}");
    assert_eq!(counts.withheld, 0, "{counts:?}");
    let r = &out.summary.faults;
    assert_eq!(r.len(), 3);
    assert_eq!(r[0].kind, "dropout");
    assert!(
        r[0].description.contains("microphone 2"),
        "{}",
        r[0].description
    );
    for f in r {
        let during = common::summary(&logged.samples, f.during.from_s, f.during.to_s);
        println!("{:<13} during: {during:?}", f.kind);
        println!(
            "{:<13} during: track rms {:.3} max {:.3} mm; after: track rms {:.3} max {:.3} mm",
            f.kind,
            f.during.tracking_rms_mm.unwrap(),
            f.during.tracking_max_mm.unwrap(),
            f.after.tracking_rms_mm.unwrap(),
            f.after.tracking_max_mm.unwrap()
        );
        assert!(f.during.samples > 0 && f.after.samples > 0);
        // Bounded during the fault: two microphones still give a position with the
        // constant-velocity prediction; the echo is gated, the slips removed.
        assert!(
            f.during.tracking_max_mm.unwrap() < 1.0,
            "{}: {:?}",
            f.kind,
            f.during
        );
    }
    // After the dropout the error is back to the fault-free run's over the same window
    // (same noise realization).
    let clean_after = ultrapose_sim::faults::fault_reports(
        &[ultrapose_sim::faults::Fault::Dropout {
            mic: 1,
            from_s: 20.0,
            to_s: 30.0,
        }],
        &clean.series,
        ultrapose_sim::engine::FAULT_AFTER_WINDOW_S,
        0.02,
    )[0]
    .after;
    assert!(
        r[0].after.tracking_rms_mm.unwrap() <= 1.25 * clean_after.tracking_rms_mm.unwrap() + 0.02,
        "{:?} vs {clean_after:?}",
        r[0].after
    );
    // The windows' estimation error is taken at the controller instants, as the summary's:
    // over the settled run both give the same RMS norm.
    let settle = clean.summary.settle_time_s;
    let whole = ultrapose_sim::faults::fault_reports(
        &[ultrapose_sim::faults::Fault::ReferenceLoss {
            from_s: settle,
            to_s: clean.summary.duration_s + 1.0,
        }],
        &clean.series,
        1.0,
        0.02,
    )[0]
    .during;
    let by_axis = clean.summary.estimation_error_after_settle_mm.rms;
    let norm_rms = by_axis.iter().map(|r| r * r).sum::<f64>().sqrt();
    assert!(
        (whole.estimation_rms_mm.unwrap() - norm_rms).abs() < 1e-6 * norm_rms,
        "{:?} vs {norm_rms}",
        whole.estimation_rms_mm
    );
    // The JSON summary carries the reports.
    let json = serde_json::to_value(&out.summary).unwrap();
    assert_eq!(json["faults"][1]["kind"], "multipath");
    assert!(json["fault_counts"]["dropped"].as_u64().unwrap() >= 500);
}

/// A fault that outlasts the run is reported up to the run's end, not beyond it.
#[test]
fn a_fault_that_outlasts_the_run_is_reported_up_to_its_end() {
    let text = format!(
        "{}\n[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 2\nfrom_s = 55.0\nto_s = 70.0\n",
        preset_text("tc1-kp1-nc1")
    );
    let out = Simulation::new(parse(&text).unwrap())
        .unwrap()
        .run_seeded(0)
        .unwrap();
    // The same run with each sample's covariance: never confidently wrong on the two
    // microphones left to the end (NEES at most 16.2, 1.27 mm off at most, nothing flagged).
    let logged = common::run_logged(parse(&text).unwrap(), 0, false);
    let whole = common::summary(&logged.samples, 0.0, 1e9);
    println!("dropout to the end: {whole:?}");
    assert_eq!(logged.out.summary.faults, out.summary.faults);
    assert!(
        common::overconfident(&logged.samples).is_empty(),
        "{:?}",
        common::overconfident(&logged.samples)
    );
    let f = &out.summary.faults[0];
    let end = out.summary.duration_s;
    assert_eq!(f.during.from_s, 55.0);
    // The last recorded instant (the series is recorded at the plant's 1 kHz).
    assert!(f.during.to_s <= end && end - f.during.to_s < 0.01, "{f:?}");
    assert!(f.during.samples > 0, "{f:?}");
    assert!(f.after.from_s <= end && f.after.to_s <= end, "{f:?}");
    // Nothing is known of the time after it: no samples and no errors (null in JSON, not
    // zeros that read as a perfect recovery), and a warning says the fault outlasts the run.
    assert_eq!(f.after.samples, 0, "{f:?}");
    assert_eq!(f.after.tracking_rms_mm, None, "{f:?}");
    assert_eq!(f.after.estimation_max_mm, None, "{f:?}");
    assert!(f.during.tracking_rms_mm.is_some() && f.during.estimation_rms_mm.is_some());
    let json = serde_json::to_value(&out.summary).unwrap();
    let after = &json["faults"][0]["after"];
    assert_eq!(after["samples"], 0);
    for key in [
        "tracking_rms_mm",
        "tracking_max_mm",
        "estimation_rms_mm",
        "estimation_max_mm",
    ] {
        assert!(after[key].is_null(), "{key}: {after}");
        assert!(json["faults"][0]["during"][key].is_f64(), "{key}");
    }
    let warned: Vec<_> = out
        .summary
        .warnings
        .iter()
        .filter(|w| w.contains("sensor.fault[0]") && w.contains("past the run's end"))
        .collect();
    assert_eq!(warned.len(), 1, "{:?}", out.summary.warnings);
}

/// The warnings of faults a run does not contain (scenario files refuse a fault that starts
/// after the run; a library caller can still build one): one per such fault, none for a
/// fault inside the run.
#[test]
fn faults_outside_the_run_are_warned_of() {
    use ultrapose_sim::faults::{Fault, fault_warnings};
    let faults = [
        Fault::Dropout {
            mic: 0,
            from_s: 20.0,
            to_s: 30.0,
        },
        Fault::Dropout {
            mic: 1,
            from_s: 55.0,
            to_s: 70.0,
        },
        Fault::ReferenceLoss {
            from_s: 62.0,
            to_s: 63.0,
        },
        Fault::TemperatureStep {
            at_s: 40.0,
            delta_c: 0.2,
        },
    ];
    let w = fault_warnings(&faults, 62.0);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w[0].starts_with("sensor.fault[1]") && w[0].contains("past the run's end"));
    assert!(w[1].starts_with("sensor.fault[2]") && w[1].contains("never acts"));
    // A fault ending exactly with the run does not outlast it.
    assert!(fault_warnings(&faults[..1], 30.0).is_empty());
}

#[test]
fn bad_sensor_fields_name_their_place() {
    let base = preset_text("tc1-kp1-nc1");
    let cases: [(&str, &str); 12] = [
        (
            "[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 4\nfrom_s = 1.0\nto_s = 2.0\n",
            "sensor.fault[0].microphone",
        ),
        (
            "[[sensor.fault]]\nkind = \"earthquake\"\nfrom_s = 1.0\nto_s = 2.0\n",
            "dropout, blocked, multipath",
        ),
        (
            "[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 1\nfrom_s = 3.0\nto_s = 2.0\n",
            "not after from_s",
        ),
        (
            "[[sensor.fault]]\nkind = \"multipath\"\nmicrophone = 1\nfrom_s = 1.0\nto_s = 2.0\n",
            "sensor.fault[0].extra_tof_s",
        ),
        ("", "sensor.microphones_m"),
        ("", "sensor.turbulence_std_at_1m_s"),
        ("", "sensor.realization_covariance"),
        // A fault after the end of the 62 s run would be reported as a perfect window.
        (
            "[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 1\nfrom_s = 70.0\nto_s = 80.0\n",
            "sensor.fault[0].from_s: 70 s is not before the end of the run (duration_s = 62 s)",
        ),
        (
            "[[sensor.fault]]\nkind = \"temperature-step\"\nat_s = 62.0\ndelta_c = 0.2\n",
            "sensor.fault[0].at_s",
        ),
        // A dropout acts on one microphone; both spellings at once are ambiguous.
        (
            "[[sensor.fault]]\nkind = \"dropout\"\nmicrophones = [1, 2]\nfrom_s = 1.0\nto_s = 2.0\n",
            "sensor.fault[0].microphones: kind = \"dropout\" acts on one microphone",
        ),
        (
            "[[sensor.fault]]\nkind = \"blocked\"\nmicrophone = 1\nmicrophones = [2]\nfrom_s = 1.0\nto_s = 2.0\n",
            "not both",
        ),
        // A reference sender at a microphone is refused where it is written.
        ("", "reference sender 1 is 0.0000 m from microphone 2"),
    ];
    for (k, (extra, expected)) in cases.iter().enumerate() {
        let text = match k {
            4 => base.replace(
                "kind = \"ultrasound\"",
                "kind = \"ultrasound\"\nmicrophones_m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]\nreferences_m = [[0.0, 0.0, 0.0]]",
            ),
            5 => base.replace(
                "kind = \"ultrasound\"",
                "kind = \"ultrasound\"\nturbulence_std_at_1m_s = -1.0",
            ),
            6 => base.replace(
                "kind = \"ultrasound\"",
                "kind = \"ultrasound\"\nrealization_covariance = \"app-a\"",
            ),
            11 => base.replace(
                "kind = \"ultrasound\"",
                "kind = \"ultrasound\"\nmicrophones_m = [[1.5, 0.149, 0.0], [0.5, 1.149, 0.0], [0.5, 0.149, 1.0]]\nreferences_m = [[0.5, 1.149, 0.0]]",
            ),
            _ => format!("{base}\n{extra}"),
        };
        let err = parse(&text).unwrap_err().to_string();
        assert!(err.contains(expected), "case {k}: {err}");
        // file:line:column: field: message
        let located = err.split(':').take(3).collect::<Vec<_>>();
        assert!(
            located[0] == "test.toml"
                && located[1].parse::<u32>().is_ok()
                && located[2].parse::<u32>().is_ok(),
            "case {k}: {err}"
        );
    }
    // A path other than a circle needs a user layout.
    let line = base.replace(
        "kind = \"circle\"\ncentre_m = [0.500, 0.149, 0.0]\nradius_m = 0.200\nfrequency_hz = 0.02\nacceleration_time_s = 1.0\ninitial_angle_deg = 0.0",
        "kind = \"hold\"\nposition_m = [0.5, 0.149, 0.0]",
    );
    assert_ne!(line, base);
    let err = Simulation::new(parse(&line).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("sensor.microphones_m"), "{err}");
}

#[test]
fn time_slots_and_geometry_are_checked_where_they_are_written() {
    let with = |from: &str, to: &str| LINE_SETUP.replace(from, to);
    let err = |text: &str| parse(text).unwrap_err().to_string();
    // Four references need four 6.03 ms slots: a 20 ms sample holds three.
    let e = err(&with(
        "references_m = [[0.5, 0.15, 0.0]]",
        "references_m = [[0.5, 0.15, 0.0], [0.4, 0.1, 0.0], [0.6, 0.1, 0.0], [0.5, 0.3, 0.0]]",
    ));
    assert!(
        e.contains("sensor.references_m") && e.contains("at most 3"),
        "{e}"
    );
    // The thesis layout's one reference does not fit a 200 Hz sample (5 ms).
    let thesis =
        preset_text("tc1-kp1-nc1").replace("sample_rate_hz = 50.0", "sample_rate_hz = 200.0");
    let e = err(&thesis);
    assert!(
        e.contains("controller.sample_rate_hz") && e.contains("165 Hz"),
        "{e}"
    );
    // Microphones at one height: n_r and n_grad cannot be separated (7.7).
    let e = err(&with(
        "microphones_m = [[1.4, 0.1, 0.3], [0.5, 1.1, 0.4], [-0.3, 0.2, 0.5], [0.5, -0.8, 1.1]]",
        "microphones_m = [[1.4, 0.1, 1.2], [0.5, 1.1, 1.2], [-0.3, 0.2, 1.2]]",
    ));
    assert!(
        e.contains("sensor.microphones_m") && e.contains("heights"),
        "{e}"
    );
    let e = err(&with(
        "virtual_sender_spacing_m = 0.05",
        "virtual_sender_spacing_m = 0.001",
    ));
    assert!(e.contains("sensor.virtual_sender_spacing_m"), "{e}");
    // Three references fit alone but not beside the moving sender: it yields its slot on
    // the reference samples, which the summary says; yielding on every sample is refused.
    let three = with(
        "references_m = [[0.5, 0.15, 0.0]]",
        "references_m = [[0.5, 0.15, 0.0], [0.4, 0.1, 0.0], [0.6, 0.1, 0.0]]",
    );
    let out = Simulation::new(parse(&three).unwrap())
        .unwrap()
        .run_seeded(1)
        .unwrap();
    // 2 Hz over 12 s: 24 reference samples (and the margin sample at 12 s).
    assert!(
        (24..=25).contains(&out.summary.yielded_samples),
        "{}",
        out.summary.yielded_samples
    );
    assert!(
        out.summary.warnings.iter().any(|w| w.contains("yielded")),
        "{:?}",
        out.summary.warnings
    );
    let every = three.replace(
        "qa_m2_per_s3 = 1e-6",
        "qa_m2_per_s3 = 1e-6\nreference_period_samples = 1",
    );
    let e = Simulation::new(parse(&every).unwrap())
        .unwrap()
        .run_seeded(1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("never be heard"), "{e}");
}

#[test]
fn realization_covariance_is_read_from_the_sensor_table() {
    use ultrapose_turbulence::realize::RealizationCovariance;
    let base = preset_text("tc1-kp1-nc1");
    let sensor = |text: &str| parse(text).unwrap().sensor.unwrap();
    assert_eq!(
        sensor(&base).realization_covariance,
        RealizationCovariance::Exact
    );
    let app_a = base.replace(
        "kind = \"ultrasound\"",
        "kind = \"ultrasound\"\nrealization_covariance = \"appendix-a\"",
    );
    assert_ne!(app_a, base);
    assert_eq!(
        sensor(&app_a).realization_covariance,
        RealizationCovariance::AppendixAPerMicrophone
    );
    // It reaches the simulated sensor.
    let sim = Simulation::new(parse(&app_a).unwrap()).unwrap();
    assert_eq!(
        sim.sensor_config(1)
            .unwrap()
            .unwrap()
            .realization_covariance,
        RealizationCovariance::AppendixAPerMicrophone
    );
    // The ideal sensor takes no such field.
    let ideal = preset_text("tc1-kp1")
        + "\n[sensor]\nkind = \"ideal\"\nrealization_covariance = \"exact\"\n";
    let err = parse(&ideal).unwrap_err().to_string();
    assert!(err.contains("ideal sensor takes no other"), "{err}");
}

/// A scenario built in code is checked where a file would be: no panic, no empty run.
#[test]
fn a_scenario_built_in_code_is_validated() {
    let base = ultrapose_sim::preset("tc1-kp1").unwrap();
    let mut sc = base.clone();
    sc.record_every_substeps = 0;
    let e = Simulation::new(sc).unwrap_err().to_string();
    assert!(
        e.contains("record_every_substeps") && e.contains("[1, 100000]"),
        "{e}"
    );
    let mut sc = base.clone();
    sc.duration_s = f64::NAN;
    let e = Simulation::new(sc).unwrap_err().to_string();
    assert!(e.contains("duration_s"), "{e}");
    let mut sc = base;
    sc.controller.substeps = 0;
    let e = Simulation::new(sc).unwrap_err().to_string();
    assert!(e.contains("controller.substeps"), "{e}");
    // An open-loop name asked of the closed-loop presets says where it is.
    let e = ultrapose_sim::preset("ekf-tc1-kp1-nc1")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ekf-tc1-kp1-nc1") && e.contains("open_loop"),
        "{e}"
    );
}

#[test]
fn one_microphone_and_a_list_of_one_are_the_same_fault() {
    let base = preset_text("tc1-kp1-nc1");
    let faults = |fault: &str| {
        parse(&format!(
            "{base}\n[[sensor.fault]]\n{fault}from_s = 1.0\nto_s = 2.0\n"
        ))
        .unwrap_or_else(|e| panic!("{fault}: {e}"))
        .sensor
        .unwrap()
        .faults
    };
    assert_eq!(
        faults("kind = \"dropout\"\nmicrophones = [2]\n"),
        faults("kind = \"dropout\"\nmicrophone = 2\n")
    );
    assert_eq!(
        faults("kind = \"blocked\"\nmicrophone = 3\n"),
        faults("kind = \"blocked\"\nmicrophones = [3]\n")
    );
}
