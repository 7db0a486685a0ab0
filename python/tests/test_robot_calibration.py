"""Installation.calibration_rows against `ultrapose calibrate-robot rows` on a simulated
calibration run (fixtures/robot, make_fixtures.sh), errors."""

import numpy as np
import pytest

import ultrapose as u


@pytest.fixture(scope="module")
def robot(fixtures_dir):
    return fixtures_dir / "robot"


def test_calibration_rows_match_the_cli(robot, cli):
    inst = u.Installation.from_files(str(robot / "mics.toml"), str(robot / "ref.toml"))
    out = inst.calibration_rows(str(robot / "run.csv"), str(robot / "joints.csv"), plan=str(robot / "plan.toml"))
    ref = cli["robot_rows"]
    k = ref["rows"]
    assert out["joints_rad"].shape == (k, 3) and out["position_m"].shape == (k, 3)
    assert out["covariance_m2"].shape == (k, 3, 3) and out["covariance_m2"].dtype == np.float64
    assert out["stand_stills"] == len(ref["stand_stills"])
    rows = [s for s in ref["stand_stills"] if s["status"] == "row"]
    # The same library call: the fixes and their standard deviations as the CLI printed them.
    np.testing.assert_array_equal(out["position_m"], [s["position_m"] for s in rows])
    np.testing.assert_array_equal(out["joints_rad"], [s["q_rad"] for s in rows])
    np.testing.assert_array_equal(
        np.sqrt(np.diagonal(out["covariance_m2"], axis1=1, axis2=2)), [s["std_m"] for s in rows]
    )
    # The ROWS.csv of `calibrate-robot solve`: the CLI's file after its comment per row.
    assert cli["robot_rows_csv"].endswith(out["rows_csv"])
    assert out["rows_csv"].count("\n") >= k + 1


def test_calibration_rows_errors(robot, tmp_path):
    inst = u.Installation.from_files(str(robot / "mics.toml"), str(robot / "ref.toml"))
    run, joints = str(robot / "run.csv"), str(robot / "joints.csv")
    with pytest.raises(u.UltraposeError, match=r"settle_s = 9 is outside the accepted range \[0, min_dwell_s\)"):
        inst.calibration_rows(run, joints, settle_s=9.0)
    with pytest.raises(u.UltraposeError, match="not a noise set"):
        inst.calibration_rows(run, joints, noise="nc7")
    with pytest.raises(u.UltraposeError, match="unknown atmosphere"):
        inst.calibration_rows(run, joints, atmosphere="hot")
    # The library's range checks (RowsOptions::validate), as the CLI's.
    with pytest.raises(u.UltraposeError, match=r"nominal_tolerance_m.*\(0, 1\] m"):
        inst.calibration_rows(run, joints, nominal_tolerance_m=0.0)
    bad = tmp_path / "joints.csv"
    bad.write_text("time_s,q1_rad,q2_rad,q3_rad\n0,0,x,0\n")
    with pytest.raises(u.UltraposeError, match=r"joints\.csv:2:\d+"):
        inst.calibration_rows(run, str(bad))
    # Without reference senders the reference modes are refused, as by the CLI.
    alone = u.Installation.from_files(str(robot / "mics.toml"))
    with pytest.raises(u.UltraposeError, match="reference"):
        alone.calibration_rows(run, joints)


# ---- calibration_plan, simulate_calibration, solve_calibration against calibrate-robot ----


@pytest.fixture(scope="module")
def repo_root(fixtures_dir):
    return fixtures_dir.parents[2]


@pytest.fixture(scope="module")
def robot_cli(fixtures_dir):
    """The CLI's plan, simulate and solve outputs (make_fixtures.sh: robot_calibration.json)."""
    import json

    return json.loads((fixtures_dir / "robot_calibration.json").read_text())


def test_calibration_plan_matches_the_cli(robot_cli, robot):
    out = u.calibration_plan(4, 6.0)
    ref = robot_cli["plan_4x6"]
    assert out["poses_rad"].shape == (4, 3) and out["poses_rad"].dtype == np.float64
    np.testing.assert_array_equal(out["poses_rad"], ref["plan"]["poses"])
    assert out["plan"] == ref["plan"]
    assert out["total_time_s"] == ref["total_time_s"] == 44.0
    assert out["predicted_std"] == ref["predicted_std"]
    # The plan file of `calibrate-robot plan --poses 4 --dwell-s 6 --out` (make_fixtures.sh;
    # robot/plan.toml is its copy in the recorded run).
    assert out["plan_toml"] == (robot / "plan.toml").read_text()
    assert "robot =" not in out["plan_toml"]


def test_calibration_plan_of_a_urdf_arm(repo_root):
    ur5 = str(repo_root / "docs/examples/ur5.urdf")
    out = u.calibration_plan(8, 10.0, robot=ur5, centre_m=[0.3, 0.3, 0.3])
    assert out["poses_rad"].shape == (8, 6)
    assert out["total_time_s"] == 8 * (10.0 + 5.0)
    # The predicted sd of each origin parameter the poses identify, None for the others, as
    # `calibrate-robot plan --robot ur5.urdf --json`.
    params = out["parameters"]
    assert len(params) == 42 and params[0]["name"] == "joints[0].x"
    sd = [p["predicted_std"] for p in params if p["predicted_std"] is not None]
    assert 6 < len(sd) < 42
    assert all(0.0 < v < 1e-2 for v in sd)
    assert {p["kind"] for p in params} == {"length", "angle"}


def test_calibration_rows_of_a_urdf_run_match_the_cli(repo_root, tmp_path):
    """A run of the UR5 recorded by `calibrate-robot simulate --record` (six joint columns,
    a plan file naming the robot) gives the rows `calibrate-robot rows --robot` gives."""
    import json
    import subprocess

    from conftest import cli_binary

    ur5 = str(repo_root / "docs/examples/ur5.urdf")
    exe = cli_binary()
    plan = tmp_path / "plan.toml"
    run = lambda *args: subprocess.run([exe, *args], check=True, capture_output=True, text=True).stdout
    run("calibrate-robot", "plan", "--robot", ur5, "--centre-m", "0.3,0.3,0.3", "--poses", "12",
        "--dwell-s", "10", "--out", str(plan))
    rec = tmp_path / "rec"
    run("calibrate-robot", "simulate", "--robot", ur5, "--plan", str(plan), "--fix-unidentifiable",
        "--seed", "2", "--record", str(rec))
    rows = tmp_path / "rows.csv"
    ref = json.loads(run(
        "calibrate-robot", "rows", "--robot", ur5, "--mics", str(rec / "mics.toml"), "--reference",
        str(rec / "ref.toml"), "--input", str(rec / "run.csv"), "--joints", str(rec / "joints.csv"),
        "--plan", str(rec / "plan.toml"), "--out", str(rows), "--json"))
    inst = u.Installation.from_files(str(rec / "mics.toml"), str(rec / "ref.toml"))
    out = inst.calibration_rows(str(rec / "run.csv"), str(rec / "joints.csv"), plan=str(rec / "plan.toml"), robot=ur5)
    assert out["joints_rad"].shape == (12, 6) and out["position_m"].shape == (12, 3)
    stills = [s for s in ref["stand_stills"] if s["status"] == "row"]
    assert len(stills) == 12
    np.testing.assert_array_equal(out["joints_rad"], [s["q_rad"] for s in stills])
    np.testing.assert_array_equal(out["position_m"], [s["position_m"] for s in stills])
    assert rows.read_text().endswith(out["rows_csv"])
    # The six-joint log read as the PUMA 600's: refused, naming both joint counts.
    with pytest.raises(u.UltraposeError, match="6 joint columns but the robot has 3"):
        inst.calibration_rows(str(rec / "run.csv"), str(rec / "joints.csv"))
    # The UR5's plan file read for the PUMA 600: refused at its robot line.
    with pytest.raises(u.UltraposeError, match="not the PUMA 600"):
        u.simulate_calibration(str(rec / "plan.toml"))
    # ... and simulated for the UR5 from Python: its six-joint poses.
    sim = u.simulate_calibration(str(rec / "plan.toml"), "none", robot=ur5, fix_unidentifiable=True)
    assert sim["joints_rad"].shape == (12, 6)


def test_plan_simulate_solve_of_a_urdf_arm_match_the_cli(repo_root, tmp_path):
    """plan -> simulate -> solve on the UR5's URDF: calibration_plan, simulate_calibration and
    solve_calibration give the numbers `calibrate-robot plan|simulate|solve --robot ur5.urdf
    --json` give on the same inputs, the identified parameters' sd included."""
    import json
    import subprocess

    from conftest import cli_binary

    ur5 = str(repo_root / "docs/examples/ur5.urdf")
    exe = cli_binary()
    run = lambda *args: json.loads(
        subprocess.run([exe, *args], check=True, capture_output=True, text=True).stdout
    )
    plan = tmp_path / "plan.toml"
    ref_plan = run("calibrate-robot", "plan", "--robot", ur5, "--centre-m", "0.3,0.3,0.3",
                   "--poses", "12", "--dwell-s", "20", "--out", str(plan), "--json")
    out_plan = u.calibration_plan(12, 20.0, robot=ur5, centre_m=[0.3, 0.3, 0.3])
    assert out_plan["plan"] == ref_plan["plan"]
    assert out_plan["total_time_s"] == ref_plan["total_time_s"] == 12 * 25.0
    assert out_plan["parameters"] == ref_plan["parameters"]
    np.testing.assert_array_equal(out_plan["poses_rad"], ref_plan["plan"]["poses"])
    # Python writes the plan file the CLI writes (six-joint poses, the robot named) ...
    assert out_plan["plan_toml"] == plan.read_text()
    assert f"robot = {json.dumps(ur5)}" in out_plan["plan_toml"]
    # ... and simulates from its own copy below.
    py_plan = tmp_path / "py-plan.toml"
    py_plan.write_text(out_plan["plan_toml"])
    identified = [p for p in ref_plan["parameters"] if p["predicted_std"] is not None]
    assert 6 < len(identified) < 42
    # Errors on two identified parameters (0.3 mm, -0.03 deg), given to the CLI as NAME=VALUE
    # in mm/deg and to Python as the CLI's true values (m, rad).
    length = next(p["name"] for p in identified if p["kind"] == "length")
    angle = next(p["name"] for p in identified if p["kind"] == "angle")
    rows = tmp_path / "rows.csv"
    ref_sim = run("calibrate-robot", "simulate", "--robot", ur5, "--plan", str(plan), "--errors",
                  f"{length}=0.3,{angle}=-0.03", "--fix-unidentifiable", "--seed", "5",
                  "--out", str(rows), "--json")
    truth = ref_sim["true_values"]
    assert len(truth) == 42 and sum(1 for t in truth if t != 0.0) == 2
    sim = u.simulate_calibration(str(py_plan), truth, robot=ur5, seed=5, fix_unidentifiable=True)
    # The same library calls as the CLI's: the report equals its JSON value for value.
    assert sim["report"] == ref_sim
    assert sim["joints_rad"].shape == (12, 6)
    est = {p["name"]: p for p in ref_sim["result"]["parameters"]}
    assert all(est[p["name"]]["estimated"] for p in identified)
    assert all(est[p["name"]]["std"] > 0.0 for p in identified)
    # The rows Python returns are the rows the CLI wrote (17 digits).
    data = lambda text: [l for l in text.splitlines() if not l.startswith("#")]
    assert data(rows.read_text()) == data(sim["rows_csv"])
    assert data(sim["rows_csv"])[0].startswith("q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,x_m")
    ref_solve = run("calibrate-robot", "solve", "--robot", ur5, "--input", str(rows),
                    "--fix-unidentifiable", "--json")
    solved = u.solve_calibration(str(rows), robot=ur5, fix_unidentifiable=True)
    assert solved == ref_solve
    assert solved["rows"] == 12
    sds = {p["name"]: p["std"] for p in solved["parameters"] if p["estimated"]}
    assert set(sds) == {p["name"] for p in identified}
    assert all(v > 0.0 for v in sds.values())


def test_calibration_plan_errors():
    with pytest.raises(u.UltraposeError, match=r"n_poses.*\[1, 1000\]|poses"):
        u.calibration_plan(0)
    with pytest.raises(u.UltraposeError, match="not a noise set"):
        u.calibration_plan(noise="nc7")
    with pytest.raises(u.UltraposeError, match="not an atmosphere handling"):
        u.calibration_plan(atmosphere="hot")
    with pytest.raises(u.UltraposeError, match=r"nofile\.urdf"):
        u.calibration_plan(robot="nofile.urdf")


def test_simulate_calibration_matches_the_cli(robot, robot_cli):
    out = u.simulate_calibration(str(robot / "plan.toml"), "kp1", seed=3)
    ref = robot_cli["simulate_kp1_seed3"]
    # The same library calls as the CLI's: the report equals its JSON value for value.
    assert out["report"] == ref
    assert out["joints_rad"].shape == (4, 3) and out["position_m"].shape == (4, 3)
    assert out["covariance_m2"].shape == (4, 3, 3) and out["true_position_m"].shape == (4, 3)
    header = [l for l in out["rows_csv"].splitlines() if not l.startswith("#")][0]
    assert header.startswith("q1_rad,q2_rad,q3_rad,x_m,y_m,z_m,cov_xx_m2")
    assert out["rows_csv"].count("\n") == 6  # the comment line, the header, 4 rows


def test_simulate_calibration_of_a_urdf_arm_recovers_its_errors(repo_root):
    ur5 = str(repo_root / "docs/examples/ur5.urdf")
    centre = [0.3, 0.3, 0.3]
    plan = u.calibration_plan(30, 40.0, robot=ur5, centre_m=centre)
    # 42 origin parameters (six per joint), fewer identifiable from tool positions: refused,
    # named, unless fixed.
    with pytest.raises(u.UltraposeError, match="cannot identify"):
        u.simulate_calibration(plan, "none", robot=ur5, centre_m=centre, seed=1)
    out = u.simulate_calibration(plan, "none", robot=ur5, centre_m=centre, seed=1, fix_unidentifiable=True)
    rep = out["report"]
    assert out["joints_rad"].shape == (30, 6)
    assert rep["result"]["rows"] == 30 and rep["result"]["status"] == "fixed-unidentifiable"
    free = [i for i, p in enumerate(rep["result"]["parameters"]) if p["estimated"]]
    assert 0 < len(free) < 42
    # Errors of 0 recovered within 4 reported sd each (honest covariances).
    assert max(abs(rep["errors_over_std"][i]) for i in free) < 4.0


def test_simulate_calibration_errors(robot):
    with pytest.raises(u.UltraposeError, match="kp3"):
        u.simulate_calibration(str(robot / "plan.toml"), "kp3")
    with pytest.raises(u.UltraposeError, match="has 2 values; the robot has 6"):
        u.simulate_calibration(str(robot / "plan.toml"), [0.0, 0.0])
    with pytest.raises(u.UltraposeError, match=r"missing\.toml"):
        u.simulate_calibration("missing.toml")


def test_solve_calibration_matches_the_cli(robot_cli, fixtures_dir, tmp_path, cli):
    rows = tmp_path / "rows.csv"
    rows.write_text(cli["robot_rows_csv"])
    out = u.solve_calibration(str(rows))
    ref = robot_cli["solve_rows"]
    # The CLI's rows file was robot-rows.csv: the warnings name the file.
    strip = lambda d: {k: v for k, v in d.items() if k != "warnings"}
    assert strip(out) == strip(ref)
    assert out["status"] == ref["status"]
    assert [p["name"] for p in out["parameters"]] == ["p1", "p2", "p3", "p4", "p5", "p6"]


def test_solve_calibration_errors(tmp_path, repo_root):
    bad = tmp_path / "bad.csv"
    bad.write_text("q1_rad,q2_rad,q3_rad,x_m,y_m,z_m,sigma_m\n0,0,0,1,2,3,0.001\n")
    with pytest.raises(u.UltraposeError, match=r"bad\.csv:2: column 6 \(z_m\)"):
        u.solve_calibration(str(bad))
    with pytest.raises(u.UltraposeError, match="ModelKind::Table82 applies to the PUMA 600 only"):
        u.solve_calibration(str(bad), robot=str(repo_root / "docs/examples/robot-dh-4link.toml"), model="table82")
    with pytest.raises(u.UltraposeError, match="not a parameter set"):
        u.solve_calibration(str(bad), model="xyz")
