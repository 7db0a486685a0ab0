"""Cases for crates/estimation/tests/peers_estimation.rs: the main EKF (thesis (7.8)-(7.10))
stepped on identical data by ultrapose, FilterPy's ExtendedKalmanFilter and an mpmath
transcription of the same equations."""

import mpmath as mp
import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from common import write

OUT = "crates/estimation/tests/peers"


def tof(s, m, atm):
    """(7.6): |M - S| [n_r + (1/2)(M + S - 2 S_r)_z n_grad]."""
    d = np.linalg.norm(m - s)
    return d * (atm["n_r"] + 0.5 * (m[2] + s[2] - 2 * atm["ref"][2]) * atm["n_grad"])


def tof_grad(s, m, atm):
    diff = s - m
    d = np.linalg.norm(diff)
    n_mean = atm["n_r"] + 0.5 * (m[2] + s[2] - 2 * atm["ref"][2]) * atm["n_grad"]
    g = diff * (n_mean / d)
    g[2] += 0.5 * d * atm["n_grad"]
    return g


def unit_ray_variance(d, dc):
    """(6.13) / c1 for the exponential kernel: 2 D (d - D + D exp(-d/D))."""
    return 2 * dc * (d - dc + dc * np.exp(-d / dc))


def variance(noise, d):
    if noise["kind"] == "per_reading":
        return noise["std_s"] ** 2
    dc = noise["correlation_distance_m"]
    turb = noise["turbulence_std_at_1m_s"] ** 2 * unit_ray_variance(d, dc) / unit_ray_variance(1.0, dc)
    white = noise["background_std_s"] ** 2 + (noise["reverberation_std_at_1m_s"] * d) ** 2
    return turb + white


def mp_variance(noise, d):
    if noise["kind"] == "per_reading":
        return mp.mpf(noise["std_s"]) ** 2
    dc = mp.mpf(noise["correlation_distance_m"])
    v = lambda x: 2 * dc * (x - dc + dc * mp.exp(-x / dc))  # noqa: E731
    turb = mp.mpf(noise["turbulence_std_at_1m_s"]) ** 2 * v(d) / v(mp.mpf(1))
    white = mp.mpf(noise["background_std_s"]) ** 2 + (mp.mpf(noise["reverberation_std_at_1m_s"]) * d) ** 2
    return turb + white


def fq(ts, qa):
    f = np.eye(6)
    q = np.zeros((6, 6))
    for i in range(3):
        f[i, i + 3] = ts
        q[i, i] = ts ** 3 / 3 * qa
        q[i, i + 3] = q[i + 3, i] = ts ** 2 / 2 * qa
        q[i + 3, i + 3] = ts * qa
    return f, q


def scenario(seed, n_mics, steps, noise, missing_rate):
    rng = np.random.default_rng(seed)
    mics = [np.array([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(1.2, 1.8)]) for _ in range(n_mics)]
    atm = {"ref": np.array([0.3, -0.2, 0.4]), "n_r": 1.0 / 342.0, "n_grad": 4.4e-6}
    ts, delay, qa = 0.02, 0.0058, 1e-4
    t = np.arange(steps) * ts
    nominal = np.stack([0.5 + 0.2 * np.cos(0.5 * t), 0.2 * np.sin(0.5 * t), 0.4 + 0.05 * t], axis=1)
    error = np.stack([0.002 * np.sin(0.13 * t + 0.3), -0.0015 + 0.001 * np.cos(0.2 * t), 0.001 * np.sin(0.07 * t)], axis=1)
    readings = []
    for k in range(steps):
        prev = nominal[k - 1] if k > 0 else nominal[k]
        y_del = nominal[k] - (nominal[k] - prev) * (delay / ts)
        sender = y_del + error[k]
        row = []
        for m in mics:
            if rng.uniform() < missing_rate:
                row.append(None)
            else:
                d = np.linalg.norm(m - sender)
                row.append(float(tof(sender, m, atm) + np.sqrt(variance(noise, d)) * rng.standard_normal()))
        readings.append(row)
    return {
        "microphones": mics,
        "atmosphere": {"reference_m": atm["ref"], "n_r_s_per_m": atm["n_r"], "n_grad_s_per_m2": atm["n_grad"]},
        "sample_period_s": ts,
        "acoustic_delay_s": delay,
        "qa_m2_per_s3": qa,
        "initial_position_std_m": 0.01,
        "initial_velocity_std_m_per_s": 0.001,
        "noise": noise,
        "nominal": nominal,
        "tof_s": readings,
    }, atm


def run_filterpy(sc, atm):
    ts, qa = sc["sample_period_s"], sc["qa_m2_per_s3"]
    f, q = fq(ts, qa)
    ekf = ExtendedKalmanFilter(dim_x=6, dim_z=1)
    ekf.x = np.zeros((6, 1))
    ekf.P = np.diag([sc["initial_position_std_m"] ** 2] * 3 + [sc["initial_velocity_std_m_per_s"] ** 2] * 3)
    ekf.F = f
    ekf.Q = q
    a = sc["acoustic_delay_s"] / ts
    out = []
    prev = None
    for k, yn in enumerate(sc["nominal"]):
        if k > 0:
            ekf.predict()
        y_del = yn - (yn - prev) * a if prev is not None else yn
        for m, z in zip(sc["microphones"], sc["tof_s"][k]):
            if z is None:
                continue

            def hx(x, m=m):
                return np.array([[tof(y_del + x[:3, 0], m, atm)]])

            def hj(x, m=m):
                g = tof_grad(y_del + x[:3, 0], m, atm)
                return np.array([[g[0], g[1], g[2], 0.0, 0.0, 0.0]])

            r = variance(sc["noise"], np.linalg.norm(m - (y_del + ekf.x[:3, 0])))
            ekf.update(np.array([[z]]), hj, hx, R=np.array([[r]]))
        prev = yn
        out.append({"x": ekf.x[:, 0].copy(), "p": ekf.P.copy()})
    return out


def run_mpmath(sc, atm):
    """The same equations in mpmath: prediction (7.9)-(7.10), sequential scalar Joseph updates."""
    ts = mp.mpf(sc["sample_period_s"])
    qa = mp.mpf(sc["qa_m2_per_s3"])
    F = mp.eye(6)
    Q = mp.zeros(6, 6)
    for i in range(3):
        F[i, i + 3] = ts
        Q[i, i] = ts ** 3 / 3 * qa
        Q[i, i + 3] = Q[i + 3, i] = ts ** 2 / 2 * qa
        Q[i + 3, i + 3] = ts * qa
    x = mp.zeros(6, 1)
    P = mp.zeros(6, 6)
    for i in range(3):
        P[i, i] = mp.mpf(sc["initial_position_std_m"]) ** 2
        P[i + 3, i + 3] = mp.mpf(sc["initial_velocity_std_m_per_s"]) ** 2
    ref = [mp.mpf(float(v)) for v in atm["ref"]]
    n_r, n_grad = mp.mpf(atm["n_r"]), mp.mpf(atm["n_grad"])
    a = mp.mpf(sc["acoustic_delay_s"]) / ts
    out = []
    prev = None
    eye = mp.eye(6)
    for k, yn in enumerate(sc["nominal"]):
        yn = [mp.mpf(float(v)) for v in yn]
        if k > 0:
            x = F * x
            P = F * P * F.T + Q
        y_del = [yn[i] - (yn[i] - prev[i]) * a for i in range(3)] if prev is not None else yn
        for m, z in zip(sc["microphones"], sc["tof_s"][k]):
            if z is None:
                continue
            m = [mp.mpf(float(v)) for v in m]
            s = [y_del[i] + x[i] for i in range(3)]
            diff = [s[i] - m[i] for i in range(3)]
            d = mp.sqrt(sum(v * v for v in diff))
            n_mean = n_r + (m[2] + s[2] - 2 * ref[2]) * n_grad / 2
            h = d * n_mean
            g = [diff[i] * n_mean / d for i in range(3)]
            g[2] += d * n_grad / 2
            H = mp.matrix([[g[0], g[1], g[2], 0, 0, 0]])
            r = mp_variance(sc["noise"], d)
            S = (H * P * H.T)[0, 0] + r
            K = P * H.T / S
            nu = mp.mpf(z) - h
            x = x + K * nu
            ikh = eye - K * H
            P = ikh * P * ikh.T + K * K.T * r
        prev = yn
        out.append({"x": [x[i] for i in range(6)], "p": P})
    return out


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def generate(root):
    cases = []
    configs = [
        ("per_reading_4mics", 2001, 4, 60, {"kind": "per_reading", "std_s": 2e-5, "correlation_distance_m": 0.3}, 0.0),
        ("per_reading_6mics_missing", 2002, 6, 60, {"kind": "per_reading", "std_s": 1e-5, "correlation_distance_m": 0.3}, 0.15),
        (
            "distance_dependent_5mics",
            2003,
            5,
            60,
            {"kind": "distance", "correlation_distance_m": 0.3, "turbulence_std_at_1m_s": 1e-5, "background_std_s": 5e-6, "reverberation_std_at_1m_s": 2e-6},
            0.1,
        ),
    ]
    for name, seed, n_mics, steps, noise, missing in configs:
        sc, atm = scenario(seed, n_mics, steps, noise, missing)
        peer = run_filterpy(sc, atm)
        ref = run_mpmath(sc, atm)
        reff = [{"x": [float(v) for v in r["x"]], "p": [[float(r["p"][i, j]) for j in range(6)] for i in range(6)]} for r in ref]
        perr = max(max(rel(p["x"], r["x"]), rel(p["p"], r["p"])) for p, r in zip(peer, reff))
        cases.append(
            {
                "name": name,
                "group": "no_gating",
                "scenario": sc,
                "peer": peer,
                "reference": reff,
                "peer_err_vs_reference": perr,
            }
        )
    write(
        root,
        f"{OUT}/ekf.json",
        "ekf",
        "The main EKF on identical data without gating: state x = [e; e_dot] and covariance P "
        "after every controller sample. Peer filterpy.kalman.ExtendedKalmanFilter (predict, then "
        "one scalar update per available reading with Hx = (7.8), HJacobian its gradient, R the "
        "channel variance at the current distance, Joseph form); reference the same equations in "
        "mpmath. The nominal position is delayed by T_D by linear interpolation (none at the first "
        "sample, which is not predicted). noise.kind per_reading: one STD for every reading; "
        "distance: (6.13) turbulence scaled to its 1 m value plus background and reverberation.",
        cases,
    )
