//! Positions typed in millimetres are refused where they enter, with the place and a hint
//! at the unit (they used to be accepted: `track` excluded a microphone, `locate` did not
//! converge, `calibrate-robot plan` asked to widen the box, `noise compensation` printed
//! plausible correlations); and every error of the geometry file of `noise fit` is
//! `FILE:LINE:COL: FIELD: message` with the accepted range (it used to be serde's text).

mod common;

use std::path::{Path, PathBuf};

use common::{temp_dir, ultrapose};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn example(name: &str) -> String {
    std::fs::read_to_string(repo().join("docs/examples").join(name)).unwrap()
}

/// Runs `args`, expects exit status 1, no output on stdout, and each needle in stderr.
fn refused(args: &[&str], needles: &[&str]) {
    let out = ultrapose(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    assert!(out.stdout.is_empty(), "{args:?}");
    for n in needles {
        assert!(stderr.contains(n), "{n:?} not in: {stderr}");
    }
}

/// `docs/examples/user-mics.toml` with M1 at (1500, 200, 800), millimetres.
fn mics_in_millimetres(dir: &Path) -> String {
    let text = example("user-mics.toml");
    assert!(text.contains("position_m = [1.5, 0.2, 0.8]"));
    let path = dir.join("mics_mm.toml");
    std::fs::write(
        &path,
        text.replace(
            "position_m = [1.5, 0.2, 0.8]",
            "position_m = [1500, 200, 800]",
        ),
    )
    .unwrap();
    path.to_str().unwrap().to_string()
}

const MM_MESSAGE: &str = "mics_mm.toml:14:15: microphone[0].position_m[0]: 1500 is outside the \
    accepted range [-50, 50] m (positions are in metres: if this is 1500 mm, write 1.5)";

#[test]
fn a_microphone_file_in_millimetres_is_refused_by_every_command() {
    let dir = temp_dir("mm-mics");
    let mics = mics_in_millimetres(&dir);
    let tof = repo().join("docs/examples/tof.csv");
    let tof = tof.to_str().unwrap();
    let refs = repo().join("docs/examples/user-ref.toml");
    let refs = refs.to_str().unwrap();
    let plan = dir.join("plan.toml");
    for args in [
        vec!["locate", "--mics", &mics, "--tof", tof],
        vec!["track", "--mics", &mics, "--input", tof, "--format", "csv"],
        vec![
            "calibrate-robot",
            "plan",
            "--mics",
            &mics,
            "--reference",
            refs,
            "--poses",
            "12",
            "--out",
            plan.to_str().unwrap(),
        ],
        vec![
            "noise",
            "compensation",
            "--mics",
            &mics,
            "--sender",
            "0.6,0.3,0.1",
            "--reference",
            "0.5,0.2,0.0",
        ],
    ] {
        refused(&args, &[&format!("{}/{MM_MESSAGE}", dir.display())]);
    }
    assert!(!plan.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_isolated_microphone_is_refused_naming_its_neighbours() {
    // M2 typed as (5, 13, 9) for (0.5, 1.3, 0.9): within the coordinate bound, 12 m from
    // the others.
    let dir = temp_dir("mm-isolated");
    let path = dir.join("mics.toml");
    std::fs::write(
        &path,
        example("user-mics.toml").replace("[0.5, 1.3, 0.9]", "[5, 13, 9]"),
    )
    .unwrap();
    let tof = repo().join("docs/examples/tof.csv");
    refused(
        &[
            "locate",
            "--mics",
            path.to_str().unwrap(),
            "--tof",
            tof.to_str().unwrap(),
        ],
        &[
            "mics.toml:18:14: microphone[1].position_m: the nearest other microphones are",
            "accepted: at least two other microphones within 5 m",
        ],
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_reference_file_in_millimetres_is_refused() {
    let dir = temp_dir("mm-ref");
    let path = dir.join("ref.toml");
    std::fs::write(
        &path,
        example("user-ref.toml").replace("[0.5, 0.2, 0.0]", "[500, 200, 0]"),
    )
    .unwrap();
    let mics = repo().join("docs/examples/user-mics.toml");
    refused(
        &[
            "calibrate-robot",
            "plan",
            "--mics",
            mics.to_str().unwrap(),
            "--reference",
            path.to_str().unwrap(),
            "--poses",
            "12",
        ],
        &[
            "ref.toml:9:15: reference[0].position_m[0]: 500 is outside the accepted range \
           [-50, 50] m (positions are in metres: if this is 500 mm, write 0.5)",
        ],
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn command_line_positions_in_millimetres_are_refused() {
    let mics = repo().join("docs/examples/user-mics.toml");
    let mics = mics.to_str().unwrap();
    let tof = repo().join("docs/examples/tof.csv");
    let hint = |what: &str| {
        format!(
            "{what}: component 1 = 600 is outside the accepted range [-50, 50] m (positions \
             are in metres: if this is 600 mm, write 0.6)"
        )
    };
    refused(
        &[
            "noise",
            "compensation",
            "--mics",
            mics,
            "--sender",
            "600,300,100",
            "--reference",
            "0.5,0.2,0.0",
        ],
        &[&hint("--sender-m")],
    );
    refused(
        &[
            "noise",
            "compensation",
            "--mics",
            mics,
            "--sender",
            "0.6,0.3,0.1",
            "--reference",
            "600,200,0",
        ],
        &[&hint("--reference-m")],
    );
    refused(
        &[
            "locate",
            "--mics",
            mics,
            "--tof",
            tof.to_str().unwrap(),
            "--prior",
            "600,300,100",
        ],
        &[&hint("--initial-guess-m")],
    );
    refused(
        &[
            "calibrate-robot",
            "plan",
            "--poses",
            "12",
            "--centre",
            "600,149,0",
        ],
        &[&hint("--centre-m")],
    );
    // Metres within the bound still work.
    let out = ultrapose(&[
        "noise",
        "compensation",
        "--mics",
        mics,
        "--sender",
        "0.6,0.3,0.1",
        "--reference",
        "0.5,0.2,0.0",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The geometry of the review: four microphones, two senders, eight channels.
fn review_geometry() -> String {
    let mut t = String::new();
    for (name, p) in [
        ("M1", "[1.5,0.2,0.8]"),
        ("M2", "[0.5,1.3,0.9]"),
        ("M3", "[-0.4,0.1,1.0]"),
        ("M4", "[0.5,-0.9,1.6]"),
    ] {
        t += &format!("[[microphone]]\nname=\"{name}\"\nposition_m={p}\n");
    }
    for (name, p) in [("R1", "[0.5,0.2,0.0]"), ("R2", "[0.9,0.5,0.3]")] {
        t += &format!("[[sender]]\nname=\"{name}\"\nposition_m={p}\n");
    }
    for s in ["R1", "R2"] {
        for m in ["M1", "M2", "M3", "M4"] {
            t += &format!("[[channel]]\ncolumn=\"{s}{m}\"\nsender=\"{s}\"\nmicrophone=\"{m}\"\n");
        }
    }
    t
}

#[test]
fn noise_fit_geometry_errors_name_the_file_line_column_and_field() {
    let dir = temp_dir("geometry-errors");
    let rec = repo().join("docs/examples/noise-recording.csv");
    let cases = [
        (
            "geom_typo.toml",
            "column=\"R1M1\"",
            "colum=\"R1M1\"",
            "geom_typo.toml:20:1: channel[0].colum: unknown key; accepted keys: column, sender, \
             microphone",
        ),
        (
            "geom_2d.toml",
            "[1.5,0.2,0.8]",
            "[1.5,0.2]",
            "geom_2d.toml:3:12: microphone[0].position_m: expected an array of 3 numbers, found \
             an array of 2 values; accepted: [x, y, z], each [-50, 50] m",
        ),
        (
            "geom_nan.toml",
            "[1.5,0.2,0.8]",
            "[nan,0.2,0.8]",
            "geom_nan.toml:3:13: microphone[0].position_m[0]: nan is not finite; accepted: \
             [-50, 50] m",
        ),
        (
            "geom_dup.toml",
            "name=\"M2\"",
            "name=\"M1\"",
            "geom_dup.toml:5:6: microphone[1].name: duplicate name \"M1\" (also microphone[0] \
             at line 2); accepted: a non-empty name, unique among the microphones",
        ),
        (
            "geom_mm.toml",
            "[1.5,0.2,0.8]",
            "[1500,200,800]",
            "geom_mm.toml:3:13: microphone[0].position_m[0]: 1500 is outside the accepted range \
             [-50, 50] m (positions are in metres: if this is 1500 mm, write 1.5)",
        ),
        (
            "geom_bad.toml",
            "microphone=\"M3\"",
            "microphone=\"M7\"",
            "geom_bad.toml:30:12: channel[2].microphone: \"M7\" is not the name of a \
             [[microphone]] entry; accepted: one of M1, M2, M3, M4",
        ),
    ];
    for (name, from, to, message) in cases {
        let path = dir.join(name);
        std::fs::write(&path, review_geometry().replacen(from, to, 1)).unwrap();
        refused(
            &[
                "noise",
                "fit",
                "--tof",
                rec.to_str().unwrap(),
                "--geometry",
                path.to_str().unwrap(),
            ],
            &[&format!("{}/{message}", dir.display())],
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
