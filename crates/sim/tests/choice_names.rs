//! One name per choice: [`AtmosphereHandling`] is written (serde) by the name the command
//! line, the plan file and the messages use ([`AtmosphereHandling::name`]), and the serde
//! names of earlier versions still read.

use ultrapose_sim::robot_calibration::AtmosphereHandling;

#[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct InAFile {
    atmosphere: AtmosphereHandling,
}

#[test]
fn every_atmosphere_handling_is_serialized_by_its_name_and_read_back() {
    for h in AtmosphereHandling::ALL {
        let json = serde_json::to_string(&h).unwrap();
        assert_eq!(json, format!("\"{}\"", h.name()), "{h:?}");
        assert_eq!(
            serde_json::from_str::<AtmosphereHandling>(&json).unwrap(),
            h
        );
        assert_eq!(h.name().parse::<AtmosphereHandling>().unwrap(), h);
        let file = toml::to_string(&InAFile { atmosphere: h }).unwrap();
        assert_eq!(file, format!("atmosphere = \"{}\"\n", h.name()));
        assert_eq!(
            toml::from_str::<InAFile>(&file).unwrap(),
            InAFile { atmosphere: h }
        );
    }
}

#[test]
fn the_serde_names_of_earlier_versions_still_read() {
    for (old, h) in [
        ("reference-kriging", AtmosphereHandling::ReferenceKriging),
        (
            "reference-inverse-speed",
            AtmosphereHandling::ReferenceInverseSpeed,
        ),
        ("known", AtmosphereHandling::Known),
    ] {
        let json = format!("\"{old}\"");
        assert_eq!(
            serde_json::from_str::<AtmosphereHandling>(&json).unwrap(),
            h
        );
        let file = format!("atmosphere = \"{old}\"\n");
        assert_eq!(
            toml::from_str::<InAFile>(&file).unwrap(),
            InAFile { atmosphere: h }
        );
    }
    assert!(serde_json::from_str::<AtmosphereHandling>("\"reference\"").is_err());
}
