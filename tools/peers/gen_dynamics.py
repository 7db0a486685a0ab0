"""Cases for crates/dynamics/tests/peers_dynamics.rs: PUMA 560 inverse dynamics (rne), the
joint-space inertia matrix (inertia), gravity torques (gravload) and Coriolis/centrifugal
torques against Robotics Toolbox's standard-DH `Puma560` (Armstrong, Khatib and Burdick 1986
parameters) with motor inertia and friction set to zero (the crate models the links only)."""

import numpy as np
import roboticstoolbox as rtb

from common import write

OUT = "crates/dynamics/tests/peers"


def robot():
    r = rtb.models.DH.Puma560()
    for link in r.links:
        link.Jm = 0.0
        link.B = 0.0
        link.Tc = [0.0, 0.0]
    return r


def generate(root):
    rng = np.random.default_rng(4101)
    r = robot()
    gravity = np.array(r.gravity, dtype=float)
    cases = []
    for i in range(200):
        q = rng.uniform(-np.pi, np.pi, 6)
        qd = rng.uniform(-2.0, 2.0, 6)
        qdd = rng.uniform(-5.0, 5.0, 6)
        tau = r.rne(q, qd, qdd)
        m = r.inertia(q)
        g = r.gravload(q)
        c = r.rne(q, qd, np.zeros(6), gravity=[0.0, 0.0, 0.0])
        cases.append(
            {
                "name": f"random_{i}",
                "group": "random",
                "q_rad": q,
                "qd_rad_per_s": qd,
                "qdd_rad_per_s2": qdd,
                "peer": {"tau_n_m": tau, "inertia": m, "gravity_n_m": g, "coriolis_n_m": c},
            }
        )
    write(
        root,
        f"{OUT}/dynamics.json",
        "puma560_dynamics",
        "PUMA 560 (roboticstoolbox.models.DH.Puma560: standard DH, Armstrong, Khatib and "
        "Burdick 1986 inertial parameters, base height 26.45 inch) with Jm = B = Tc = 0. "
        "Peer: rne(q, qd, qdd) with the model's gravity, inertia(q), gravload(q), and "
        "rne(q, qd, 0, gravity = 0) for the Coriolis/centrifugal torques. States: q uniform "
        "in [-pi, pi], qd in [-2, 2] rad/s, qdd in [-5, 5] rad/s^2 (numpy default_rng(4101)).",
        cases,
        notes=[f"gravity_m_per_s2 = {gravity.tolist()}"],
    )
