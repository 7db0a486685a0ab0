"""calibrate_mics against `ultrapose calibrate-mics` on docs/examples/cal.csv
(make_fixtures.sh), its MICS.toml text read back, errors."""

import pathlib
import re

import numpy as np
import pytest

import ultrapose as u

CAL = pathlib.Path(__file__).resolve().parents[2] / "docs" / "examples" / "cal.csv"


def test_calibrate_mics_matches_the_cli(cli):
    report, mics = u.calibrate_mics(str(CAL))
    # The same library call: the JSON is the CLI's, number for number.
    assert report == cli["calibrate_mics"]
    assert report["status"] in ("consistent", "inconsistent", "unchecked")
    # The MICS.toml text is one an installation reads, with the calibrated positions (m).
    inst = u.Installation.from_toml(mics)
    assert inst.microphone_names == [m["name"] for m in report["microphones"]]
    np.testing.assert_array_equal(
        inst.microphone_positions, [m["position_m"] for m in report["microphones"]]
    )


# The option fields the comments of a calibrated MICS.toml name, with the CLI's flags for
# them (crates/cli/src/flag_names.rs; longer field texts first).
CLI_FLAGS = [
    ("MicCalibrationOptions::tof_std_s = ", "--tof-std-s = "),
    ("MicCalibrationOptions::tof_std_s", "--tof-std-s"),
    ("MicCalibrationOptions::gradient_reference_m", "--gradient-reference-m"),
    ("MicCalibrationOptions::exclude_lines += ", "--exclude-line "),
    ("MicCalibrationOptions::estimate_gradient", "--estimate-gradient"),
]


def test_calibrate_mics_toml_equals_the_cli(cli):
    _, mics = u.calibrate_mics(str(CAL), readings_per_average=6000)
    ref = cli["calibrate_mics_toml_per_average_6000"]
    # The comments name the data by the path given (the fixtures' repository may be
    # elsewhere), and the options by the library's fields where the CLI names its flags
    # (the pairs of crates/cli/src/flag_names.rs): otherwise the same file.
    as_cli = mics
    for field, flag in CLI_FLAGS:
        as_cli = as_cli.replace(field, flag)
    assert "MicCalibrationOptions::" not in as_cli
    assert as_cli.replace(str(CAL), "CAL") == re.sub(r"\S*docs/examples/cal\.csv", "CAL", ref)
    # text= reads the same data.
    _, from_text = u.calibrate_mics(text=CAL.read_text(), readings_per_average=6000)
    assert from_text.replace("<text>", "CAL") == mics.replace(str(CAL), "CAL")


def test_calibrate_mics_known_speed_changes_the_fit():
    free, _ = u.calibrate_mics(str(CAL))
    fixed, _ = u.calibrate_mics(str(CAL), sound_speed_m_per_s=345.1)
    assert fixed != free


def test_calibrate_mics_errors_are_located(tmp_path):
    bad = tmp_path / "cal.csv"
    bad.write_text("x_m,y_m,z_m,M1\n0.1,0.2,abc,0.001\n")
    with pytest.raises(u.UltraposeError, match=r"cal\.csv:2:\d+"):
        u.calibrate_mics(str(bad))
    with pytest.raises(u.UltraposeError, match=r"tof_std_s = -1 is outside"):
        u.calibrate_mics(str(CAL), tof_std_s=-1.0)
    with pytest.raises(u.UltraposeError, match="at most one of sound_speed_m_per_s"):
        u.calibrate_mics(str(CAL), sound_speed_m_per_s=343.0, temperature_c=20.0)
    with pytest.raises(u.UltraposeError, match="at most one of reading_tof_std_s"):
        u.calibrate_mics(str(CAL), reading_tof_std_s=1e-7, readings_per_average=10)
    with pytest.raises(u.UltraposeError, match="readings_per_average = 0"):
        u.calibrate_mics(str(CAL), readings_per_average=0)
    with pytest.raises(u.UltraposeError, match="needs estimate_gradient"):
        u.calibrate_mics(str(CAL), gradient_reference_m=[0.5, 0.2, 0.0])
    with pytest.raises(u.UltraposeError, match="either path or text"):
        u.calibrate_mics()
    with pytest.raises(u.UltraposeError, match="exclude"):
        u.calibrate_mics(str(CAL), exclude_lines=[1])
