"""Cases for crates/kinematics/tests/peers_kinematics.rs: PUMA 600 positioning arm (Craig's
modified DH, thesis App. B) forward kinematics, Jacobian, inverse kinematics and joint rates
against a Robotics Toolbox modified-DH chain, with mpmath products of the DH transforms as
referee."""

import warnings

import mpmath as mp
import numpy as np
import roboticstoolbox as rtb

from common import write

OUT = "crates/kinematics/tests/peers"
A2, A3, D3, D4 = 0.432, 0.020, 0.149, 0.432
# (alpha_{i-1}, a_{i-1}, d_i) of the four links; the wrist centre is the origin of frame 4.
DH = [(0.0, 0.0, 0.0), (-np.pi / 2, 0.0, 0.0), (0.0, A2, D3), (-np.pi / 2, A3, D4)]


def robot():
    links = [rtb.RevoluteMDH(alpha=al, a=a, d=d) for al, a, d in DH]
    return rtb.DHRobot(links, name="puma600")


def mp_fk(q):
    """Origin of frame 4: product of Craig's transforms Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    t = mp.eye(4)
    qq = [mp.mpf(v) for v in q] + [mp.mpf(0)]
    for (al, a, d), th in zip(DH, qq):
        al = -mp.pi / 2 if al != 0 else mp.mpf(0)
        ca, sa, ct, st = mp.cos(al), mp.sin(al), mp.cos(th), mp.sin(th)
        m = mp.matrix(
            [
                [ct, -st, 0, mp.mpf(a)],
                [st * ca, ct * ca, -sa, -sa * mp.mpf(d)],
                [st * sa, ct * sa, ca, ca * mp.mpf(d)],
                [0, 0, 0, 1],
            ]
        )
        t = t * m
    return [t[0, 3], t[1, 3], t[2, 3]]


def mp_jac(q):
    q = [mp.mpf(float(v)) for v in q]
    cols = []
    for j in range(3):
        cols.append([mp.diff(lambda x, j=j, i=i: mp_fk([x if k == j else q[k] for k in range(3)])[i], q[j]) for i in range(3)])
    return mp.matrix([[cols[j][i] for j in range(3)] for i in range(3)])


def elbow_distance(p):
    """Distance in the arm plane to the stretched / folded elbow circles (as the crate defines it)."""
    horizontal = np.hypot(p[0], p[1])
    rho = np.hypot(np.sqrt(max(horizontal ** 2 - D3 ** 2, 0.0)), p[2])
    L = np.hypot(A3, D4)
    return min(abs(A2 + L - rho), abs(rho - abs(A2 - L)))


def generate(root):
    rng = np.random.default_rng(4001)
    r = robot()
    beta = np.arctan2(D4, A3)
    qs = []
    for i in range(40):
        q = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-3.5, 0.7), rng.uniform(-0.7, 3.5)])
        qs.append((f"random_{i}", "random", q))
    # Approaching the elbow singularity (arm stretched: q3 + beta = 0): distance ~ a2 L / (a2 + L) d^2 / 2.
    for k, d in enumerate((1e-1, 1e-2, 1e-3)):
        qs.append((f"near_elbow_{k}", "near_singular", np.array([0.4, -0.6, -beta + d])))
    for k, d in enumerate((3e-4, 1.5e-4)):
        qs.append((f"elbow_band_{k}", "defect_band", np.array([0.4, -0.6, -beta + d])))
    cases = []
    for name, group, q in qs:
        q4 = np.append(q, 0.0)
        fk = r.fkine(q4).t
        jac = r.jacob0(q4)[:3, :3]
        mfk = mp_fk(q)
        mj = mp_jac(q)
        target = np.array([float(v) for v in mfk])
        # Inverse kinematics: Robotics Toolbox's Levenberg-Marquardt on the position, started
        # 0.05 rad away from the joints that produced the target.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = r.ikine_LM(target_se3(target), q0=q4 + 0.05, mask=[1, 1, 1, 0, 0, 0], tol=1e-30, ilimit=500, slimit=1, joint_limits=False)
        q_ik = np.array(sol.q[:3])
        ik_residual = float(np.linalg.norm(r.fkine(np.append(q_ik, 0.0)).t - target))
        v = rng.standard_normal(3) * 0.1
        qdot_peer = np.linalg.solve(jac, v)
        qdot_ref = mp.lu_solve(mj, mp.matrix([[mp.mpf(float(x))] for x in v]))
        jf = np.array([[float(mj[i, j]) for j in range(3)] for i in range(3)])
        if group != "random" and elbow_distance(target) < 1e-6:
            group = "defect_band"
        cases.append(
            {
                "name": name,
                "group": group,
                "q_rad": q,
                "peer": {
                    "position_m": fk,
                    "jacobian": jac,
                    "ik_q_rad": q_ik,
                    "ik_residual_m": ik_residual,
                    "qdot_rad_per_s": qdot_peer,
                },
                "reference": {
                    "position_m": target,
                    "jacobian": jf,
                    "qdot_rad_per_s": [qdot_ref[i] for i in range(3)],
                },
                "velocity_m_per_s": v,
                "jacobian_cond": float(np.linalg.cond(jf)),
                "elbow_distance_m": float(elbow_distance(target)),
                "peer_err_vs_reference": float(np.linalg.norm(fk - target)),
            }
        )
    write(
        root,
        f"{OUT}/puma.json",
        "puma",
        "PUMA 600 positioning arm, Craig's modified DH (alpha_{i-1}, a_{i-1}, d_i): "
        "(0, 0, 0), (-90 deg, 0, 0), (0, 0.432, 0.149), (-90 deg, 0.020, 0.432); wrist centre = "
        "origin of frame 4. Peer: roboticstoolbox DHRobot of RevoluteMDH links (fkine, jacob0 "
        "rows 0-2, ikine_LM on the position from q + 0.05 rad, numpy.linalg.solve for the "
        "joint rates). Reference: the product of the DH transforms in mpmath, its derivative "
        "by mpmath.diff, the rates by mpmath.lu_solve. Groups: random, near_singular (q3 + beta "
        "= 0.1 and 0.01 rad: 1 mm and 10 um from the stretched arm), defect_band (within the "
        "1 um singularity band: 108 nm, 9.7 nm, 2.4 nm).",
        cases,
    )


def target_se3(p):
    from spatialmath import SE3

    return SE3(*p)
