"""Installation.track against `ultrapose track` on the same recording (fixtures from
make_fixtures.sh), the incremental Tracker against the batch run, errors, shapes."""

import threading

import numpy as np
import pytest

import ultrapose as u


@pytest.fixture(scope="module")
def installation(fixtures_dir):
    return u.Installation.from_files(str(fixtures_dir / "mics.toml"), str(fixtures_dir / "ref.toml"))


def upper(c):
    return [c[0, 0], c[0, 1], c[0, 2], c[1, 1], c[1, 2], c[2, 2]]


def test_track_matches_the_cli(installation, fixtures_dir, cli):
    run = installation.track(str(fixtures_dir / "measurements.csv"))
    ref = cli["track"]
    with_pos = [i for i, p in enumerate(ref["position_m"]) if p is not None]
    n = len(with_pos)
    assert run["position_m"].shape == (n, 3) and run["position_m"].dtype == np.float64
    assert run["covariance_m2"].shape == (n, 3, 3)
    np.testing.assert_array_equal(run["line"], [ref["line"][i] for i in with_pos])
    # The same code on the same file: identical but for the CLI's shortest round-trip
    # printing, which is exact for f64.
    np.testing.assert_array_equal(run["position_m"], [ref["position_m"][i] for i in with_pos])
    np.testing.assert_array_equal(
        [upper(c) for c in run["covariance_m2"]], [ref["covariance_m2"][i] for i in with_pos]
    )
    assert run["status"] == [ref["status"][i] for i in with_pos]
    assert run["summary"] == ref["summary"]
    assert not np.isnan(run["position_m"]).any()


def test_a_warning_names_the_option_field_not_a_flag(installation, fixtures_dir):
    # A sample period shorter than the data's: the warning names the option as the library
    # knows it (the CLI prints --sample-period-s instead).
    run = installation.track(str(fixtures_dir / "measurements.csv"), sample_period_s=0.004)
    w = [w for w in run["warnings"] if "ticks without a sample" in w]
    assert len(w) == 1, run["warnings"]
    assert "TrackingOptions::sample_period_s = 0.004 s is shorter" in w[0], w[0]
    assert "pass TrackingOptions::sample_period_s = 0.02" in w[0], w[0]
    assert "--" not in w[0], w[0]


def test_track_text_equals_track_path(installation, fixtures_dir):
    path = fixtures_dir / "measurements.csv"
    a = installation.track(str(path))
    b = installation.track(text=path.read_text(), format="csv")
    np.testing.assert_array_equal(a["position_m"], b["position_m"])


def test_tracker_step_follows_the_truth(fixtures_dir):
    # Without reference senders the incremental tracker runs on the microphones alone.
    inst = u.Installation.from_files(str(fixtures_dir / "mics.toml"))
    # Three microphones are coplanar: a prior chooses the sender's side.
    with pytest.raises(u.UltraposeError, match="lie on one plane"):
        inst.tracker()
    guess = [0.7, 0.15, 0.0]
    tracker = inst.tracker(initial_guess_m=guess)
    assert tracker.n_channels == 3
    batch = inst.track(str(fixtures_dir / "measurements.csv"), initial_guess_m=guess)
    lines = [l for l in (fixtures_dir / "measurements.csv").read_text().splitlines() if not l.startswith("#")]
    header = lines[0].split(",")
    assert header[:2] == ["time_s", "sender"]
    outs = []
    for line in lines[1:]:
        cells = line.split(",")
        if cells[1] != "S":
            continue
        tofs = np.array([float(v) if v else np.nan for v in cells[2:]]) - tracker.hardware_delay_s
        outs.append(tracker.step(float(cells[0]), tofs))
    pos = np.array([o["position_m"] for o in outs if "position_m" in o])
    # The incremental tracker is the batch run's tracker fed the same readings.
    np.testing.assert_array_equal(pos, batch["position_m"])
    assert outs[0]["status"] == "initialized" and outs[1]["status"] == "tracking"
    assert outs[1]["covariance_m2"].shape == (3, 3)


def test_tracker_step_shape_error(installation):
    t = installation.tracker()
    with pytest.raises(u.UltraposeError, match=r"tofs_s must have shape \(3,\)"):
        t.step(0.0, [0.001, 0.002])


def test_tracker_initializing_has_no_position(installation):
    t = installation.tracker()
    out = t.step(0.0, [np.nan, np.nan, 0.003])
    assert out["status"] == "initializing"
    assert "position_m" not in out and "covariance_m2" not in out


def test_track_errors_are_located(installation, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3\n0,S,abc,0.002,0.003\n")
    with pytest.raises(u.UltraposeError, match=r"bad\.csv:3:5: M1: "):
        installation.track(str(bad))
    # The library names the option by its command-line flag (see the report: to be fixed in
    # the installation crate, not here).
    with pytest.raises(u.UltraposeError, match=r"sample_period_s = -1 is outside the accepted range"):
        installation.track(str(bad), sample_period_s=-1.0)
    with pytest.raises(u.UltraposeError, match="unknown format"):
        installation.track(text="", format="xml")


def test_installation_from_toml_errors_name_the_file():
    with pytest.raises(u.UltraposeError, match="MICS.toml"):
        u.Installation.from_toml("tof_std_s = -1\n")


def test_installation_properties(installation, fixtures_dir):
    assert installation.microphone_names == ["M1", "M2", "M3"]
    np.testing.assert_array_equal(
        installation.microphone_positions, [[1.5, 0.149, 0.0], [0.5, 1.149, 0.0], [0.5, 0.149, 1.0]]
    )
    assert installation.tof_std_s.shape == (3,)
    assert installation.hardware_delay_s == 0.0
    assert installation.reference_names == ["R1"]
    text = (fixtures_dir / "mics.toml").read_text()
    assert u.Installation.from_toml(text).microphone_names == ["M1", "M2", "M3"]


def moving_and_reference_rows(fixtures_dir):
    """The rows of measurements.csv: (time_s, sender, tofs) with NaN for a missing cell."""
    lines = [l for l in (fixtures_dir / "measurements.csv").read_text().splitlines() if not l.startswith("#")]
    assert lines[0].split(",")[:2] == ["time_s", "sender"]
    for line in lines[1:]:
        cells = line.split(",")
        yield float(cells[0]), cells[1], np.array([float(v) if v else np.nan for v in cells[2:]])


def test_tracker_with_reference_senders_matches_the_cli(installation, fixtures_dir, cli):
    # The reference sender R1's lines handed to push_reference, the moving sender's to step:
    # the tracker `ultrapose track --reference ref.toml` runs, sample for sample.
    tracker = installation.tracker()
    assert tracker.n_references == 1
    hd = tracker.hardware_delay_s
    positions, covariances = [], []
    for t, sender, tofs in moving_and_reference_rows(fixtures_dir):
        if sender == "R1":
            tracker.push_reference(0, t, tofs - hd)
            continue
        out = tracker.step(t, tofs - hd)
        if "position_m" in out:
            positions.append(out["position_m"])
            covariances.append(upper(out["covariance_m2"]))
    ref = cli["track"]
    with_pos = [i for i, p in enumerate(ref["position_m"]) if p is not None]
    np.testing.assert_array_equal(positions, [ref["position_m"][i] for i in with_pos])
    np.testing.assert_array_equal(covariances, [ref["covariance_m2"][i] for i in with_pos])


def test_tracker_without_the_reference_readings_differs(installation, fixtures_dir, cli):
    # The reference readings matter: without them the atmosphere is not updated and the
    # positions are not the CLI's (so the test above checks that they are used).
    tracker = installation.tracker()
    hd = tracker.hardware_delay_s
    positions = []
    for t, sender, tofs in moving_and_reference_rows(fixtures_dir):
        if sender == "S":
            out = tracker.step(t, tofs - hd)
            if "position_m" in out:
                positions.append(out["position_m"])
    ref = [p for p in cli["track"]["position_m"] if p is not None]
    assert len(positions) == len(ref)
    assert not np.array_equal(positions, ref)


def test_tracker_explicit_reference_readings(installation, fixtures_dir):
    # The readings given to step (reference_tofs_s) on the samples where push_reference
    # would hand them over give the same track.
    a, b = installation.tracker(), installation.tracker()
    hd = a.hardware_delay_s
    pending = None
    pa, pb = [], []
    for t, sender, tofs in moving_and_reference_rows(fixtures_dir):
        if sender == "R1":
            a.push_reference(0, t, tofs - hd)
            pending = (t, tofs - hd)
            continue
        oa = a.step(t, tofs - hd)
        if pending is not None:
            # b is told of the reading with push_reference too (that aligns the reference
            # ticks), then the explicit row of step overrides it with the same values.
            b.push_reference(0, pending[0], pending[1])
            ob = b.step(t, tofs - hd, reference_tofs_s=pending[1][None, :])
            pending = None
        else:
            ob = b.step(t, tofs - hd)
        if "position_m" in oa:
            pa.append(oa["position_m"])
            pb.append(ob["position_m"])
    np.testing.assert_array_equal(pa, pb)


def test_tracker_reference_errors(installation):
    t = installation.tracker()
    with pytest.raises(u.UltraposeError, match="reference"):
        t.push_reference(1, 0.0, [0.001, 0.002, 0.003])
    with pytest.raises(u.UltraposeError, match=r"tofs_s must have shape \(3,\)"):
        t.push_reference(0, 0.0, [0.001])
    with pytest.raises(u.UltraposeError, match=r"reference_tofs_s must have shape \(1, 3\)"):
        t.step(0.0, [0.002, 0.002, 0.003], reference_tofs_s=[[0.001, 0.002]])


def test_track_stream_matches_the_cli(installation, fixtures_dir, cli):
    stream = installation.track_stream(str(fixtures_dir / "measurements.csv"))
    records = list(stream)
    # Every sample, also while initializing: each the CLI's JSON line of `track --out`.
    assert records == cli["track_records"]
    assert stream.summary == cli["track"]["summary"]
    assert isinstance(stream.take_warnings(), list)
    # Exhausted: the iterator stays at its end.
    assert next(iter(stream), None) is None


def test_track_stream_moves_between_threads(installation, fixtures_dir, cli):
    # Made in one thread, read partly in a second and to the end in the main thread: the
    # same samples, summary and warnings as the CLI's run (a stream bound to the thread that
    # made it raises a PanicException in the other threads).
    made, errors = {}, []

    def make():
        made["stream"] = installation.track_stream(str(fixtures_dir / "measurements.csv"))

    def read_some():
        try:
            made["first"] = [next(made["stream"]) for _ in range(100)]
            made["summary_at_100"] = made["stream"].summary
        except BaseException as e:  # noqa: BLE001 - reported below, in the main thread
            errors.append(e)

    for target in (make, read_some):
        t = threading.Thread(target=target)
        t.start()
        t.join()
    assert not errors, errors
    stream = made["stream"]
    records = made["first"] + list(stream)
    assert records == cli["track_records"]
    # The summary counts exactly the samples handed out (the worker reads ahead).
    assert made["summary_at_100"]["samples"] == 100
    assert stream.summary == cli["track"]["summary"]
    assert isinstance(stream.take_warnings(), list)
    # Two threads reading one stream share it: every sample is handed out once, in order.
    stream2 = installation.track_stream(str(fixtures_dir / "measurements.csv"))
    got = [[], []]

    def drain(k):
        for r in stream2:
            got[k].append(r)

    threads = [threading.Thread(target=drain, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    both = sorted(got[0] + got[1], key=lambda r: r["line"])
    assert both == cli["track_records"]
    assert [r["line"] for r in got[0]] == sorted(r["line"] for r in got[0])


def test_track_stream_errors_are_located(installation, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text(
        "# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3\n0,S,0.002,0.002,0.003\n0.02,S,x,0.002,0.003\n"
    )
    stream = installation.track_stream(str(bad))
    with pytest.raises(u.UltraposeError, match=r"bad\.csv:4:\d+: M1: "):
        list(stream)
    with pytest.raises(u.UltraposeError, match="unknown format"):
        installation.track_stream(text="", format="xml")


def test_installation_from_toml_with_a_noise_model(fixtures_dir):
    noise = fixtures_dir.parents[2] / "docs" / "examples" / "noise-model.toml"
    mics, ref = (fixtures_dir / "mics.toml").read_text(), (fixtures_dir / "ref.toml").read_text()
    a = u.Installation.from_toml(mics, ref, noise.read_text())
    b = u.Installation.from_files(str(fixtures_dir / "mics.toml"), str(fixtures_dir / "ref.toml"), str(noise))
    path = str(fixtures_dir / "measurements.csv")
    ta, tb = a.track(path), b.track(path)
    np.testing.assert_array_equal(ta["covariance_m2"], tb["covariance_m2"])
    # The noise model changes the stated covariance (its turbulence is not the thesis's).
    plain = u.Installation.from_toml(mics, ref).track(path)
    assert not np.array_equal(ta["covariance_m2"], plain["covariance_m2"])
    with pytest.raises(u.UltraposeError, match=r"NOISE\.toml:\d+:\d+"):
        u.Installation.from_toml(mics, ref, "version = 1\ncorrelation_distance_m = -3\n")
