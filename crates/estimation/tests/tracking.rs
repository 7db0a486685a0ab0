//! The tracker built for an installation ([`TrackerConfig::for_installation`]), its
//! reference-reading bookkeeping ([`Tracker::push_reference`]) and its per-sample flags.

use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::tracking::coplanar;
use ultrapose_estimation::{
    EstimationError, InstallationError, InstallationSetup, Tracker, TrackerConfig, TrackerInput,
};

fn four_mics() -> Vec<Point3<f64>> {
    vec![
        Point3::new(1.5, 0.15, 0.0),
        Point3::new(0.5, 1.15, 0.0),
        Point3::new(0.5, 0.15, 1.0),
        Point3::new(-0.3, -0.4, 0.8),
    ]
}

fn air() -> InverseSpeedModel {
    InverseSpeedModel::uniform(343.0)
}

fn tofs(mics: &[Point3<f64>], y: &Point3<f64>) -> Vec<Option<f64>> {
    mics.iter()
        .map(|m| Some(inverse_velocity_tof(&air(), y, m)))
        .collect()
}

fn input<'a>(time_s: f64, tof_s: &'a [Option<f64>]) -> TrackerInput<'a> {
    TrackerInput {
        time_s,
        tof_s,
        reference_tof_s: None,
        nominal_m: None,
    }
}

#[test]
fn an_installation_of_four_microphones_tracks_without_a_reference() {
    let mics = four_mics();
    let tc =
        TrackerConfig::for_installation(InstallationSetup::new(mics.clone(), 1e-7, air())).unwrap();
    // The defaults of `ultrapose track`.
    let ekf = &tc.estimator.ekf;
    assert_eq!(ekf.sample_period_s, 0.02);
    assert_eq!(ekf.acoustic_delay_s, 0.0);
    assert_eq!(ekf.max_consecutive_rejections, 25);
    assert_eq!(ekf.history_samples, 2);
    assert_eq!(tc.estimator.references.len(), 1);
    assert_eq!(tc.estimator.references[0].period_ticks, 25);
    assert_eq!(tc.estimator.references[0].tick_period_s, 0.02);
    assert_eq!(tc.estimator.compensation_period_ticks, 10);
    assert!(tc.virtual_reference);
    assert_eq!(tc.fix_tof_std_s, 1e-7);
    let centroid = tc.estimator.references[0].reference_m;
    assert_eq!(tc.initial_guess_m, Some(centroid));
    let mut tr = Tracker::new(tc).unwrap();
    for k in 0..100 {
        let t = 0.02 * k as f64;
        let y = Point3::new(0.45 + 0.05 * t, 0.16, 0.02);
        let out = tr.step(&input(t, &tofs(&mics, &y))).unwrap();
        if k > 50 {
            assert!((out.position_m - y).norm() < 1e-5, "{k}");
        }
    }
}

#[test]
fn coplanar_microphones_need_a_prior() {
    let three: Vec<_> = four_mics().into_iter().take(3).collect();
    assert!(coplanar(&three) && !coplanar(&four_mics()));
    let setup = InstallationSetup::new(three.clone(), 1e-7, air());
    let e = TrackerConfig::for_installation(setup.clone()).unwrap_err();
    assert_eq!(e, InstallationError::CoplanarMicrophones { microphones: 3 });
    assert!(e.to_string().contains("mirror image"), "{e}");
    // Any prior resolves the ambiguity: a guess, a reference sender, robot nominals.
    let mut s = setup.clone();
    s.initial_guess_m = Some(Point3::new(0.5, 0.15, 0.0));
    assert_eq!(
        TrackerConfig::for_installation(s).unwrap().initial_guess_m,
        Some(Point3::new(0.5, 0.15, 0.0))
    );
    let mut s = setup.clone();
    s.references = vec![Point3::new(0.4, 0.1, 0.05)];
    let tc = TrackerConfig::for_installation(s).unwrap();
    assert_eq!(tc.initial_guess_m, Some(Point3::new(0.4, 0.1, 0.05)));
    assert!(!tc.virtual_reference);
    let mut s = setup;
    s.robot_nominals = true;
    assert!(TrackerConfig::for_installation(s).is_ok());
}

#[test]
fn out_of_range_settings_are_named() {
    let base = InstallationSetup::new(four_mics(), 1e-7, air());
    let name_of = |s: InstallationSetup| match TrackerConfig::for_installation(s) {
        Err(InstallationError::Estimation(EstimationError::OutOfRange { name, .. })) => name,
        other => panic!("{other:?}"),
    };
    let mut s = base.clone();
    s.tof_std_s = 0.0;
    assert_eq!(name_of(s), "tof_std_s");
    let mut s = base.clone();
    s.sample_period_s = f64::NAN;
    assert_eq!(name_of(s), "sample_period_s");
    let mut s = base.clone();
    s.reference_period_s = -1.0;
    assert_eq!(name_of(s), "reference_period_s");
    let mut s = base.clone();
    s.qa_m2_per_s3 = -1.0;
    assert_eq!(name_of(s), "qa_m2_per_s3");
    let mut s = base.clone();
    s.gate_sigma = 0.0;
    assert_eq!(name_of(s), "gate_sigma");
    let mut s = base.clone();
    s.compensate = true;
    assert!(name_of(s).starts_with("compensate"));
    let mut s = base;
    s.microphones_m[1].x = f64::INFINITY;
    assert!(matches!(
        TrackerConfig::for_installation(s),
        Err(InstallationError::Estimation(
            EstimationError::NonFinitePoint { index: 1, .. }
        ))
    ));
}
