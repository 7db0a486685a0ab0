"""The MCAP logs of `ultrapose track|simulate --mcap`, read with the PyPI `mcap` reader.

Runs the `ultrapose` binary (ULTRAPOSE_BIN, else $CARGO_TARGET_DIR/release/ultrapose or
target/release/ultrapose; `.ci/run` builds it before the Python tests) on the fixtures'
recording and checks each file: schemas, channel names, message counts, time order, and
that the positions in the log equal the command's own output sample for sample.
"""

import csv
import json
import os
import pathlib
import subprocess

import mcap.reader as mcap_reader
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = pathlib.Path(__file__).parent / "fixtures"


def binary():
    env = os.environ.get("ULTRAPOSE_BIN")
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    for p in [env, target / "release" / "ultrapose", REPO / "target" / "release" / "ultrapose"]:
        if p and pathlib.Path(p).is_file():
            return str(p)
    pytest.fail("no ultrapose binary: cargo build --release -p ultrapose, or set ULTRAPOSE_BIN")


def read(path):
    """(schemas by channel topic, messages in file order as (topic, log_time, json))."""
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        schemas = {
            ch.topic: (summary.schemas[ch.schema_id].name, summary.schemas[ch.schema_id].encoding,
                       ch.message_encoding)
            for ch in summary.channels.values()
        }
        msgs = [
            (channel.topic, message.log_time, json.loads(message.data))
            for _schema, channel, message in reader.iter_messages(log_time_order=False)
        ]
        counts = dict(summary.statistics.channel_message_counts)
        by_id = {ch.id: ch.topic for ch in summary.channels.values()}
    return schemas, msgs, {by_id[k]: v for k, v in counts.items()}


def ns(t):
    return max(0, round(t * 1e9))


def test_track_log_matches_the_json_lines(tmp_path):
    out, log = tmp_path / "track.jsonl", tmp_path / "track.mcap"
    subprocess.run(
        [binary(), "track", "--mics", FIXTURES / "mics.toml", "--reference", FIXTURES / "ref.toml",
         "--input", FIXTURES / "measurements.csv", "--out", out, "--mcap", log, "--json"],
        check=True, capture_output=True)
    lines = [json.loads(l) for l in out.read_text().splitlines()]
    schemas, msgs, counts = read(log)
    expected = {
        "/scene/installation": "foxglove.SceneUpdate",
        "/scene/rays": "foxglove.SceneUpdate",
        "/scene/ellipsoid": "foxglove.SceneUpdate",
        "/estimate/pose": "foxglove.PoseInFrame",
        "/plot/estimate": "ultrapose.Estimate",
        "/plot/channels": "ultrapose.Channels",
        "/plot/atmosphere": "ultrapose.Atmosphere",
        "/log": "foxglove.Log",
        "/summary": "ultrapose.Summary",
    }
    assert {t: s[0] for t, s in schemas.items()} == expected
    assert all(s[1:] == ("jsonschema", "json") for s in schemas.values())
    # Time order: the file's order is the timeline's.
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    tracked = [l for l in lines if "position_m" in l]
    assert len(tracked) > 200
    assert counts["/plot/estimate"] == len(lines)
    assert counts["/plot/channels"] == len(lines)
    assert counts["/estimate/pose"] == len(tracked)
    assert counts["/scene/ellipsoid"] == len(tracked)
    assert counts["/scene/installation"] == 1 and counts["/summary"] == 1
    poses = [(t, m) for topic, t, m in msgs if topic == "/estimate/pose"]
    for line, (t, m) in zip(tracked, poses):
        p = m["pose"]["position"]
        assert [p["x"], p["y"], p["z"]] == line["position_m"]  # bit for bit
        assert t == ns(line["time_s"])
        assert m["frame_id"] == "base"
        assert m["timestamp"]["sec"] * 10**9 + m["timestamp"]["nsec"] == t
    # The ellipsoid's 3-sigma diameters: (d/6)^2 sums to the covariance's trace (rotation
    # keeps the trace; rounding only).
    ells = [m for topic, _, m in msgs if topic == "/scene/ellipsoid"]
    for line, m in zip(tracked, ells):
        s = m["entities"][0]["spheres"][0]
        trace = sum((s["size"][k] / 6) ** 2 for k in "xyz")
        c = line["covariance_m2"]
        assert trace == pytest.approx(c[0] + c[3] + c[5], rel=1e-9)
        assert [s["pose"]["position"][k] for k in "xyz"] == line["position_m"]
    # Channel status per sample as the JSON line names them; the microphones' names are
    # written once, in the installation's metadata, in the order of the rows' arrays.
    scene = next(m for topic, _, m in msgs if topic == "/scene/installation")
    meta = {kv["key"]: kv["value"] for kv in scene["entities"][0]["metadata"]}
    names = json.loads(meta["microphones"])
    assert names == ["M1", "M2", "M3"]
    rows = [m for topic, _, m in msgs if topic == "/plot/channels"]
    assert all("names" not in row and len(row["status"]) == len(names) for row in rows)
    for line, row in zip(lines, rows):
        for name, status in zip(names, row["status"]):
            want = ("excluded" if name in line.get("excluded", []) else
                    "missing" if name in line["missing"] else
                    "gated" if name in line["gated"] else "accepted")
            assert status == want
    # Each reading's innovation (s) and its predicted STD sqrt(S) (s): null where the reading
    # did not reach the EKF; the accepted ones' (nu / std)^2 sum to the line's NIS.
    nis_checked = 0
    for line, row in zip(lines, rows):
        nu, std = row["innovation_s"], row["innovation_std_s"]
        assert len(nu) == len(std) == len(names)
        for name, status, n, s in zip(names, row["status"], nu, std):
            assert (n is None) == (s is None)
            if status in ("missing", "excluded"):
                assert n is None
            if status == "accepted" and line["status"] == "tracking":
                assert s > 0
        if line.get("nis_dof", 0) > 0:
            nis = sum((n / s) ** 2 for status, n, s in zip(row["status"], nu, std)
                      if status == "accepted")
            assert nis == pytest.approx(line["nis"], rel=1e-9)
            nis_checked += 1
    assert nis_checked > 200
    texts = [t["text"] for t in scene["entities"][0]["texts"]]
    assert texts == ["M1", "M2", "M3", "R1"]
    summary = next(m for topic, _, m in msgs if topic == "/summary")
    assert summary["samples"] == len(tracked)


def test_a_failed_track_leaves_no_log(tmp_path):
    bad = tmp_path / "bad.csv"
    text = (FIXTURES / "measurements.csv").read_text().splitlines()
    bad.write_text("\n".join(text[:40] + ["not,a,record,at,all"] + text[40:80]) + "\n")
    log = tmp_path / "bad.mcap"
    r = subprocess.run(
        [binary(), "track", "--mics", FIXTURES / "mics.toml", "--input", bad, "--out",
         tmp_path / "o.jsonl", "--mcap", log], capture_output=True)
    assert r.returncode != 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_simulate_log_matches_the_time_series(tmp_path):
    scenario = (REPO / "scenarios" / "tc1-kp1-nc1.toml").read_text()
    scenario = scenario.replace("duration_s = 62.0", "duration_s = 3.0")
    (tmp_path / "short.toml").write_text(scenario)
    log = tmp_path / "sim.mcap"
    subprocess.run(
        [binary(), "simulate", tmp_path / "short.toml", "--out", tmp_path / "out", "--record",
         tmp_path / "rec", "--mcap", log], check=True, capture_output=True)
    schemas, msgs, counts = read(log)
    for topic, schema in [("/truth/pose", "foxglove.PoseInFrame"),
                          ("/desired/pose", "foxglove.PoseInFrame"),
                          ("/estimate/pose", "foxglove.PoseInFrame"),
                          ("/desired/path", "foxglove.PosesInFrame"),
                          ("/scene/robot", "foxglove.SceneUpdate"),
                          ("/scene/rays", "foxglove.SceneUpdate"),
                          ("/scene/installation", "foxglove.SceneUpdate"),
                          ("/plot/errors", "ultrapose.Errors"),
                          ("/summary", "ultrapose.Summary"), ("/log", "foxglove.Log")]:
        assert schemas[topic][0] == schema, topic
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    with open(tmp_path / "out" / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    assert counts["/truth/pose"] == len(rows) == counts["/scene/robot"]
    truth = [m for topic, _, m in msgs if topic == "/truth/pose"]
    desired = [m for topic, _, m in msgs if topic == "/desired/pose"]
    est = [m for topic, _, m in msgs if topic == "/estimate/pose"]
    xyz = lambda m: [m["pose"]["position"][k] for k in "xyz"]
    for row, tr, de, es in zip(rows, truth, desired, est):
        assert xyz(tr) == [float(row[f"y_c_{k}_m"]) for k in "xyz"]
        assert xyz(de) == [float(row[f"y_d_{k}_m"]) for k in "xyz"]
        assert xyz(es) == [float(row[f"y_fb_{k}_m"]) for k in "xyz"]
    # The arm ends at the true sender position.
    robot = [m for topic, _, m in msgs if topic == "/scene/robot"]
    tip = robot[-1]["entities"][0]["lines"][0]["points"][-1]
    assert [tip[k] for k in "xyz"] == pytest.approx(xyz(truth[-1]), abs=1e-9)
    scene = next(m for topic, _, m in msgs if topic == "/scene/installation")
    assert len(scene["entities"][0]["spheres"]) >= 4


def xyz(p):
    return [p[k] for k in "xyz"]


def test_track_with_joints_draws_the_arm_at_the_joints(tmp_path):
    # The PUMA 600 holding joints q, the sender 2 mm off its nominal position in x.
    q = [0.1, -0.4, 0.2]
    fk = json.loads(subprocess.run(
        [binary(), "kinematics", "fk", "--robot", "puma600", "--q", ",".join(map(str, q)), "--json"],
        check=True, capture_output=True, text=True).stdout)["position_m"]
    mics = [[1.5, 0.149, 0.0], [0.5, 1.149, 0.0], [0.5, 0.149, 1.0], [-0.2, -0.5, 0.6]]
    c = 343.0
    (tmp_path / "mics.toml").write_text(
        f"sound_speed_m_per_s = {c}\ntof_std_s = 1e-7\n" + "".join(
            f'[[microphone]]\nname = "M{i + 1}"\nposition_m = {m}\n' for i, m in enumerate(mics)))
    sender = [fk[0] + 2e-3, fk[1], fk[2]]
    tofs = [sum((a - b) ** 2 for a, b in zip(sender, m)) ** 0.5 / c for m in mics]
    run = ["# ultrapose-measurements v1 tof_s", "time_s,sender,M1,M2,M3,M4"]
    joints = ["time_s,q1_rad,q2_rad,q3_rad"]
    for k in range(60):
        t = repr(0.02 * k)
        run.append(f"{t},S," + ",".join(repr(v) for v in tofs))
        joints.append(f"{t}," + ",".join(repr(v) for v in q))
    (tmp_path / "run.csv").write_text("\n".join(run) + "\n")
    (tmp_path / "joints.csv").write_text("\n".join(joints) + "\n")
    out, log = tmp_path / "track.jsonl", tmp_path / "track.mcap"
    subprocess.run(
        [binary(), "track", "--mics", tmp_path / "mics.toml", "--input", tmp_path / "run.csv",
         "--joints", tmp_path / "joints.csv", "--out", out, "--mcap", log],
        check=True, capture_output=True)
    lines = [json.loads(l) for l in out.read_text().splitlines()]
    schemas, msgs, counts = read(log)
    assert schemas["/scene/robot"][0] == "foxglove.SceneUpdate"
    robot = [m for topic, _, m in msgs if topic == "/scene/robot"]
    assert len(robot) == len(lines) == 60
    for line, m in list(zip(lines, robot))[::15]:
        e = m["entities"][0]
        assert e["frame_id"] == "base"
        points = [xyz(p) for p in e["lines"][0]["points"]]
        assert [xyz(s["pose"]["position"]) for s in e["spheres"]] == points
        # From the base through the shoulder, elbow and wrist frames to the wrist centre:
        # the forward kinematics at the joints, the nominal position the kinematic error is
        # taken from.
        assert points[0] == [0, 0, 0] and len(points) >= 3
        assert points[-1] == pytest.approx(fk, abs=1e-12)
        if "kinematic_error_m" in line:
            nominal = [p - e for p, e in zip(line["position_m"], line["kinematic_error_m"])]
            assert points[-1] == pytest.approx(nominal, abs=1e-12)


ROBOT = FIXTURES / "robot"


def poses_of(msgs):
    """The fixes on /estimate/pose and the arms of /scene/robot at the fixes' times."""
    fixes = [(t, xyz(m["pose"]["position"])) for topic, t, m in msgs if topic == "/estimate/pose"]
    arms = {t: m for topic, t, m in msgs if topic == "/scene/robot"}
    return fixes, arms


def test_calibrate_robot_rows_log(tmp_path):
    log = tmp_path / "rows.mcap"
    r = subprocess.run(
        [binary(), "calibrate-robot", "rows", "--mics", ROBOT / "mics.toml", "--reference",
         ROBOT / "ref.toml", "--input", ROBOT / "run.csv", "--joints", ROBOT / "joints.csv",
         "--plan", ROBOT / "plan.toml", "--out", tmp_path / "rows.csv", "--mcap", log, "--json"],
        check=True, capture_output=True, text=True)
    summary = json.loads(r.stdout)
    schemas, msgs, counts = read(log)
    for topic, schema in [("/scene/installation", "foxglove.SceneUpdate"),
                          ("/scene/robot", "foxglove.SceneUpdate"),
                          ("/scene/ellipsoid", "foxglove.SceneUpdate"),
                          ("/estimate/pose", "foxglove.PoseInFrame"),
                          ("/estimate/path", "foxglove.PosesInFrame"),
                          ("/plot/estimate", "ultrapose.Estimate"),
                          ("/summary", "ultrapose.Summary"), ("/log", "foxglove.Log")]:
        assert schemas[topic][0] == schema, topic
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    stills = summary["stand_stills"]
    rows = [s for s in stills if s["status"] == "row"]
    assert len(rows) == summary["rows"] == 4
    fixes, arms = poses_of(msgs)
    assert counts["/scene/robot"] == 2 * len(stills)
    assert [p for _, p in fixes] == [s["position_m"] for s in rows]
    assert [t for t, _ in fixes] == [ns(s["end_s"]) for s in rows]
    path = next(m for topic, _, m in msgs if topic == "/estimate/path")
    assert [xyz(p["position"]) for p in path["poses"]] == [s["position_m"] for s in rows]
    # The fix's 3-sigma ellipsoid: its diameters' (d/6)^2 sum to the variances' sum.
    ells = [m for topic, _, m in msgs if topic == "/scene/ellipsoid"]
    for s, m in zip(rows, ells):
        size = m["entities"][0]["spheres"][0]["size"]
        assert sum((size[k] / 6) ** 2 for k in "xyz") == pytest.approx(
            sum(v * v for v in s["std_m"]), rel=1e-9)
    # The arm at each fix ends at the nominal forward kinematics of the stand-still's joints.
    for s, (t, _) in zip(rows, fixes):
        fk = json.loads(subprocess.run(
            [binary(), "kinematics", "fk", "--robot", "puma600", "--q",
             ",".join(map(repr, s["q_rad"])), "--json"],
            check=True, capture_output=True, text=True).stdout)["position_m"]
        tip = xyz(arms[t]["entities"][0]["lines"][0]["points"][-1])
        assert tip == pytest.approx(fk, abs=1e-12)
    texts = [m["message"] for topic, _, m in msgs if topic == "/log"]
    assert sum(t.startswith("stand-still ") for t in texts) == len(stills)
    assert texts[-1] == f"4 rows from {len(stills)} stand-stills"
    logged = next(m for topic, _, m in msgs if topic == "/summary")
    assert logged["rows"] == 4 and logged["stand_stills"] == stills


def test_calibrate_robot_simulate_log(tmp_path):
    log = tmp_path / "sim.mcap"
    r = subprocess.run(
        [binary(), "calibrate-robot", "simulate", "--plan", ROBOT / "plan.toml", "--errors", "kp1",
         "--seed", "3", "--out", tmp_path / "rows.csv", "--mcap", log, "--json"],
        check=True, capture_output=True, text=True)
    report = json.loads(r.stdout)
    schemas, msgs, counts = read(log)
    for topic, schema in [("/scene/installation", "foxglove.SceneUpdate"),
                          ("/scene/robot", "foxglove.SceneUpdate"),
                          ("/estimate/pose", "foxglove.PoseInFrame"),
                          ("/truth/pose", "foxglove.PoseInFrame"),
                          ("/estimate/path", "foxglove.PosesInFrame"),
                          ("/plot/errors", "ultrapose.Errors"),
                          ("/summary", "ultrapose.Summary"), ("/log", "foxglove.Log")]:
        assert schemas[topic][0] == schema, topic
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    with open(tmp_path / "rows.csv") as f:
        rows = [r for r in csv.reader(l for l in f if not l.startswith("#"))]
    header, rows = rows[0], rows[1:]
    assert len(rows) == 4
    col = {name: i for i, name in enumerate(header)}
    fixes, arms = poses_of(msgs)
    assert len(fixes) == 4 and counts["/truth/pose"] == 4 and counts["/scene/robot"] == 8
    for row, (t, p) in zip(rows, fixes):
        assert p == pytest.approx([float(row[col[f"{k}_m"]]) for k in "xyz"], rel=1e-12)
        q = [float(row[col[f"q{j}_rad"]]) for j in (1, 2, 3)]
        fk = json.loads(subprocess.run(
            [binary(), "kinematics", "fk", "--robot", "puma600", "--q", ",".join(map(repr, q)),
             "--json"], check=True, capture_output=True, text=True).stdout)["position_m"]
        tip = xyz(arms[t]["entities"][0]["lines"][0]["points"][-1])
        assert tip == pytest.approx(fk, abs=1e-9)
    logged = next(m for topic, _, m in msgs if topic == "/summary")
    assert logged == report
