"""simulate and montecarlo against `ultrapose simulate --json` and `ultrapose montecarlo
--json` (make_fixtures.sh), shapes, errors, and the GIL being released."""

import pathlib
import subprocess
import threading
import time

import numpy as np
import pytest

import ultrapose as u
from conftest import cli_binary

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_presets_are_listed():
    names = [n for n, _ in u.presets()]
    assert "tc1-kp1" in names and "tc1-kp1-nc1" in names


def test_simulate_matches_the_cli(cli):
    summary, series = u.simulate("tc1-kp1")
    assert summary == cli["simulate_tc1_kp1"]
    n = summary["controller_samples"]
    assert series["time_s"].ndim == 1
    assert series["actual_m"].shape == (len(series["time_s"]), 3)
    assert len(series["time_s"]) >= n
    # The summary's kinematic error rms is that of T(q_c) - T_hat(q_c): mm of KP1 (Fig. 8.3).
    assert 1.0 < summary["kinematic_error_mm"]["rms"][1] < 10.0


def test_simulate_from_toml_text(tmp_path):
    text = 'name = "mine"\nduration_s = -1\n'
    # Located: source, line and column, then the field.
    with pytest.raises(u.UltraposeError, match=r"^<scenario>:\d+:\d+: "):
        u.simulate(toml=text)
    with pytest.raises(u.UltraposeError, match="exactly one of"):
        u.simulate("tc1-kp1", toml=text)
    with pytest.raises(u.UltraposeError, match="tc1-kp1"):
        u.simulate("no-such-preset")


def test_simulate_from_a_dict_equals_the_text():
    # A scenario's tables as a dict (here tomllib's reading of the file) run as its text.
    tomllib = pytest.importorskip("tomllib")
    text = (REPO / "docs" / "examples" / "user-installation.toml").read_text()
    as_text, series_text = u.simulate(toml=text, duration_s=12.0)
    as_dict, series_dict = u.simulate(toml=tomllib.loads(text), duration_s=12.0)
    assert as_dict == as_text
    for key in series_text:
        np.testing.assert_array_equal(series_dict[key], series_text[key])
    mc_text = u.montecarlo(toml=text, runs=2)
    mc_dict = u.montecarlo(toml=tomllib.loads(text), runs=2)
    np.testing.assert_array_equal(mc_dict["values"], mc_text["values"])
    bad = tomllib.loads(text)
    bad["duration_s"] = -1.0
    with pytest.raises(u.UltraposeError, match=r"^<scenario dict>:\d+:\d+: .*duration_s"):
        u.simulate(toml=bad)
    bad["duration_s"] = None
    with pytest.raises(u.UltraposeError, match="no None"):
        u.simulate(toml=bad)
    with pytest.raises(u.UltraposeError, match="TOML text .str. or its tables as a dict"):
        u.simulate(toml=5)


def test_montecarlo_matches_the_cli(cli):
    mc = u.montecarlo("tc1-kp1-nc1", runs=3, threads=2)
    ref = cli["montecarlo"]
    assert mc["values"].shape == (3, len(mc["metric_names"]))
    assert mc["seeds"].dtype == np.uint64
    assert [m["name"] for m in ref["metrics"]] == mc["metric_names"]
    assert mc["summary"] == ref["metrics"]
    assert list(mc["seeds"]) == [u.run_seed(ref["base_seed"], r) for r in range(3)]


def test_montecarlo_is_thread_count_independent():
    a = u.montecarlo("tc1-kp1-nc1", runs=2, threads=1)
    b = u.montecarlo("tc1-kp1-nc1", runs=2, threads=2)
    np.testing.assert_array_equal(a["values"], b["values"])


def test_montecarlo_argument_errors():
    with pytest.raises(u.UltraposeError, match="runs = 0"):
        u.montecarlo("tc1-kp1", runs=0)
    with pytest.raises(u.UltraposeError, match="threads"):
        u.montecarlo("tc1-kp1", runs=1, threads=0)


def test_montecarlo_releases_the_gil():
    # While a sweep runs in a thread, Python code in this thread must make progress. With
    # the GIL held, the counter would stay at its value until the sweep returned.
    done = threading.Event()
    result = {}

    def sweep():
        result["mc"] = u.montecarlo("tc1-kp1-nc1", runs=4, threads=1)
        done.set()

    t = threading.Thread(target=sweep)
    ticks_during = 0
    t.start()
    time.sleep(0.01)  # let the sweep enter Rust
    while not done.is_set():
        ticks_during += 1
        sum(range(1000))
    t.join()
    assert result["mc"]["values"].shape[0] == 4
    # The sweep takes about a second: a GIL-holding call would allow at most a handful of
    # iterations (the interpreter's 5 ms switch interval only runs between bytecodes).
    assert ticks_during > 100


def test_presets_list_the_open_loop_presets():
    names = [n for n, _ in u.presets()]
    assert "ekf-tc1-kp1-nc1" in names and "ekf-tc4-kp2-nc1" in names


def test_simulate_open_loop_preset_matches_the_cli(cli):
    summary, series = u.simulate("ekf-tc1-kp1-nc1")
    # The same library run (EKF outside the loop, Table 8.4): the CLI prints f64 with the
    # shortest round trip, so the summary is identical.
    assert summary == cli["simulate_ekf"]
    n = len(series["time_s"])
    # 62 s at Ts = 20 ms: 3101 samples (from t = 0).
    assert n == round(summary["duration_s"] / 0.02) + 1
    for key in ("actual_m", "estimate_m", "joints_rad"):
        assert series[key].shape == (n, 3) and series[key].dtype == np.float64
    # The estimation error after the 2 s warm-up, as the summary computes it: its maximum
    # per axis is the summary's (mm).
    after = series["time_s"] >= 2.0
    err_mm = np.abs(series["estimate_m"][after] - series["actual_m"][after]) * 1e3
    np.testing.assert_allclose(err_mm.max(axis=0), summary["estimation_error_mm"]["max"], rtol=1e-12)


def test_simulate_open_loop_compensated_and_seed(cli):
    summary, _ = u.simulate("ekf-tc1-kp1-nc1", compensated=True, seed=5)
    assert summary == cli["simulate_ekf_compensated_seed5"]
    assert summary["compensated"] and summary["seed"] == 5


def test_simulate_compensated_is_refused_for_closed_loop_scenarios():
    with pytest.raises(u.UltraposeError, match="compensated=True is for the open-loop"):
        u.simulate("tc1-kp1", compensated=True)
    with pytest.raises(u.UltraposeError, match="ekf-tc1-kp1-nc1"):
        u.simulate("ekf-no-such")


@pytest.mark.parametrize("preset,seed", [("ekf-tc1-kp1-nc1", None), ("tc1-kp1-nc1", 3)])
def test_simulate_record_returns_the_readings_the_cli_writes(tmp_path, preset, seed):
    # The readings equal the rows of the measurements.csv `simulate --record` writes for the
    # same preset and seed, and the files' texts equal the CLI's (but the line naming who
    # wrote them).
    kwargs = {} if seed is None else {"seed": seed}
    summary, series, rec = u.simulate(preset, record=True, **kwargs)
    assert len(u.simulate(preset, **kwargs)) == 2
    out = tmp_path / "rec"
    args = [cli_binary(), "simulate", "--preset", preset, "--record", str(out)]
    if seed is not None:
        args += ["--seed", str(seed)]
    run = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    for name in ["measurements.csv", "joints.csv", "truth.csv"]:
        assert rec["files"][name] == (out / name).read_text(), name
    for name in ["mics.toml", "ref.toml"]:
        ours, cli = rec["files"][name], (out / name).read_text()
        assert ours.startswith("# Written by `ultrapose.simulate(record=True)`")
        assert ours.split("\n", 1)[1] == cli.split("\n", 1)[1], name
    lines = [l for l in (out / "measurements.csv").read_text().splitlines() if not l.startswith("#")]
    assert lines[0].split(",") == ["time_s", "sender"] + rec["microphones"]
    rows = [l.split(",") for l in lines[1:]]
    n, m = len(rows), len(rec["microphones"])
    assert rec["time_s"].shape == (n,) and rec["time_s"].dtype == np.float64
    assert rec["tof_s"].shape == (n, m) and rec["tof_s"].dtype == np.float64
    # Shortest round-trip text in the file: the same bits.
    np.testing.assert_array_equal(rec["time_s"], [float(r[0]) for r in rows])
    assert rec["sender"] == [r[1] for r in rows]
    tof = np.array([[float(v) if v else np.nan for v in r[2:]] for r in rows])
    np.testing.assert_array_equal(rec["tof_s"], tof)
    assert set(rec["sender"]) == {"S", "R1"}
    assert rec["microphones_m"].shape == (m, 3) and rec["references_m"].shape == (1, 3)
    assert rec["sample_period_s"] == pytest.approx(0.02)


def test_simulate_record_needs_an_ultrasound_sensor():
    with pytest.raises(u.UltraposeError, match="ultrasound sensor"):
        u.simulate("tc1-kp1", duration_s=0.5, record=True)
