"""Cases for crates/lti/tests/peers_*.rs: expm, c2d, tf <-> ss, Lyapunov, DARE, Kalman,
roots, Diophantine. Peers: scipy, python-control, numpy; referee: mpmath."""

import warnings

import control
import mpmath as mp
import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from common import (
    mp_charpoly,
    mp_lyap,
    mpm,
    rel_err,
    tofloat,
    write,
)

EPS = np.finfo(float).eps
OUT = "crates/lti/tests/peers"


def rand_matrix(rng, n, m, scale=1.0):
    return rng.standard_normal((n, m)) * scale


# ---------------------------------------------------------------------------------------
# expm
# ---------------------------------------------------------------------------------------


def gen_expm(root):
    rng = np.random.default_rng(1001)
    cases = []
    mats = []
    for i in range(40):
        n = 1 + i % 6
        scale = 10 ** rng.uniform(-1.0, 1.2)
        mats.append((f"random_{i}", "random", rand_matrix(rng, n, n, scale / np.sqrt(n))))
    # Hard cases of scipy's test_matfuncs.py and of Moler & Van Loan's "Nineteen dubious ways".
    hard = {
        "moler_van_loan_2x2": [[-49.0, 24.0], [-64.0, 31.0]],
        "nilpotent_shift_1e8": [[1e-8, 1.0], [0.0, 1e-8]],
        "nonnormal_1e4": [[-1.0, 1e4], [0.0, -2.0]],
        "jordan_4": [[2.0, 1, 0, 0], [0, 2.0, 1, 0], [0, 0, 2.0, 1], [0, 0, 0, 2.0]],
        "rotation_30": [[0.0, 30.0], [-30.0, 0.0]],
        "stiff_diag": [[-1e3, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1e-3]],
        "scipy_gh_expm_overscaling": [[1.0, 1e10], [0.0, 1.0 + 1e-10]],
        "burkardt_3": [[-49.0, 24.0], [-64.0, 31.0]],
        "burkardt_7": [[1.0 + 1e-8, 1.0], [0.0, 1.0 - 1e-8]],
        "burkardt_8": [[21.0, 17.0, 6.0], [-5.0, -1.0, -6.0], [4.0, 4.0, 16.0]],
        "burkardt_9": [[1.0, 2, 2, 2], [3.0, 1, 1, 2], [3.0, 2, 1, 2], [2.0, 1, 1, 1]],
        "burkardt_10": [[4.0, 2, 0], [1.0, 4, 1], [1.0, 1, 4]],
    }
    for name, a in hard.items():
        mats.append((name, "hard", np.array(a, dtype=float)))
    for name, group, a in mats:
        peer = sla.expm(a)
        ref = tofloat(mp.expm(mpm(a)))
        cond = float(sla.expm_cond(a)) if a.shape[0] > 0 else 1.0
        cases.append(
            {
                "name": name,
                "group": group,
                "a": a,
                "peer": peer,
                "reference": ref,
                "cond": cond,
                "peer_err_vs_reference": rel_err(peer, ref),
            }
        )
    write(
        root,
        f"{OUT}/expm.json",
        "expm",
        "exp(A): peer scipy.linalg.expm, reference mpmath.expm at mpmath_dps digits; cond is "
        "scipy.linalg.expm_cond (relative Frechet condition number, Frobenius norm).",
        cases,
    )


# ---------------------------------------------------------------------------------------
# c2d
# ---------------------------------------------------------------------------------------


def mp_zoh(a, b, ts):
    n, m = a.shape[0], b.shape[1]
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = a
    blk[:n, n:] = b
    # The block scaled by ts in mpmath (exact product of the doubles, then rounded at 50
    # digits), so the reference is the ZOH of the given (A, B, Ts).
    e = mp.expm(mpm(blk) * mp.mpf(ts))
    ad = mp.matrix(n, n)
    bd = mp.matrix(n, m)
    for i in range(n):
        for j in range(n):
            ad[i, j] = e[i, j]
        for j in range(m):
            bd[i, j] = e[i, n + j]
    return ad, bd


def c2d_cond(a, b, ts, method):
    """ZOH: expm_cond of the block [[A, B], [0, 0]] Ts; Tustin: cond_2(I - A Ts/2)."""
    n, m = a.shape[0], b.shape[1]
    if method == "zoh":
        blk = np.zeros((n + m, n + m))
        blk[:n, :n] = a * ts
        blk[:n, n:] = b * ts
        return float(sla.expm_cond(blk))
    return float(np.linalg.cond(np.eye(n) - a * ts / 2))


def mp_tustin(a, b, c, d, ts):
    n = a.shape[0]
    A, B, C, D = mpm(a), mpm(b), mpm(c), mpm(d)
    h = mp.mpf(ts) / 2
    eye = mp.eye(n)
    minv = mp.inverse(eye - A * h)
    ad = minv * (eye + A * h)
    bd = minv * B * mp.mpf(ts)
    cd = C * minv
    dd = D + C * minv * B * h
    return ad, bd, cd, dd


def mp_ss2tf(A, B, C, d):
    """SISO (A, B, C, D) in mpmath: den = det(xI - A), num = det(xI - A + B C) - den + D den.
    Descending coefficients (mpf)."""
    den = mp_charpoly(A)
    closed = mp_charpoly(A - B * C)
    num = [closed[i] - den[i] + d * den[i] for i in range(len(den))]
    return num, den


def asc(desc):
    return list(reversed([float(v) for v in desc]))


def trim_leading_zeros(desc):
    desc = list(desc)
    while len(desc) > 1 and desc[0] == 0:
        desc.pop(0)
    return desc


def random_stable_poly(rng, n, spread):
    """Monic real polynomial with n roots in the left half plane, magnitudes 10^U(-spread, spread)."""
    roots = []
    while len(roots) < n:
        mag = 10 ** rng.uniform(-spread, spread)
        if n - len(roots) >= 2 and rng.uniform() < 0.5:
            ang = rng.uniform(0.1, 1.4)
            roots += [-mag * np.cos(ang) + 1j * mag * np.sin(ang), -mag * np.cos(ang) - 1j * mag * np.sin(ang)]
        else:
            roots.append(-mag)
    return np.real(np.poly(roots))


def gen_c2d(root):
    rng = np.random.default_rng(1002)
    ss_cases = []
    for i in range(30):
        n = 1 + i % 5
        m = 1 + (i // 5) % 2
        p = 1 + (i // 10) % 2
        a = rand_matrix(rng, n, n, 10 ** rng.uniform(-1, 1.5) / np.sqrt(n))
        b = rand_matrix(rng, n, m)
        c = rand_matrix(rng, p, n)
        d = rand_matrix(rng, p, m)
        ts = float(10 ** rng.uniform(-3, -0.5))
        ss_cases.append((f"random_{i}", "random", a, b, c, d, ts))
    # The thesis double integrator (Sec. 3.2.3) and a stiff chain sampled at 20 ms.
    ss_cases.append(("double_integrator", "thesis", np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)), 0.02))
    ss_cases.append(("stiff_1e4", "hard", np.array([[-1e4, 1.0, 0], [0, -1.0, 1.0], [0, 0, -1e-2]]), np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1)), 0.02))
    cases = []
    for name, group, a, b, c, d, ts in ss_cases:
        for method, scipy_method in (("zoh", "zoh"), ("tustin", "bilinear")):
            ad, bd, cd, dd, _ = sig.cont2discrete((a, b, c, d), ts, method=scipy_method)
            if method == "zoh":
                rad, rbd = mp_zoh(a, b, ts)
                ref = (tofloat(rad), tofloat(rbd), c, d)
            else:
                ref = tuple(tofloat(x) for x in mp_tustin(a, b, c, d, ts))
            peer = (ad, bd, cd, dd)
            cases.append(
                {
                    "name": f"ss_{name}_{method}",
                    "group": group,
                    "kind": "ss",
                    "method": method,
                    "a": a, "b": b, "c": c, "d": d, "ts": ts,
                    "peer": {"a": ad, "b": bd, "c": cd, "d": dd},
                    "reference": {"a": ref[0], "b": ref[1], "c": ref[2], "d": ref[3]},
                    "peer_err_vs_reference": max(rel_err(x, y) for x, y in zip(peer, ref)),
                    "cond": c2d_cond(a, b, ts, method),
                }
            )
    # Transfer functions: python-control's sample_system against the mpmath referee.
    tf_cases = []
    for i in range(30):
        n = 1 + i % 5
        den = random_stable_poly(rng, n, 1.5)
        nnum = rng.integers(0, n + 1)
        num = rng.standard_normal(nnum + 1)
        ts = float(10 ** rng.uniform(-3, -0.7))
        tf_cases.append((f"random_{i}", "random", num, den, ts))
    tf_cases.append(("double_integrator", "thesis", np.array([1.0]), np.array([1.0, 0.0, 0.0]), 0.02))
    tf_cases.append(("double_integrator_resonance", "thesis",
                     np.array([(2 * np.pi * 20) ** 2]),
                     np.polymul([1.0, 0.0, 0.0], [1.0, 2 * 0.16 * 2 * np.pi * 20, (2 * np.pi * 20) ** 2]), 0.02))
    tf_cases.append(("decades", "hard", np.array([1.0, 37.1275, 0.0216832, 3.08219e-6]),
                     np.array([1.0, 5140.50, 4.34209e6, 2.32788e7, 3.11055e7, 4.03139e5]), 0.02))
    for name, group, num, den, ts in tf_cases:
        for method in ("zoh", "tustin"):
            sysc = control.tf(list(num), list(den))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sysd = control.sample_system(sysc, ts, method=method)
            pnum = np.array(sysd.num[0][0], dtype=float)
            pden = np.array(sysd.den[0][0], dtype=float)
            pnum, pden = pnum / pden[0], pden / pden[0]
            # Referee: controllable canonical realization (exact from the coefficients), then
            # the discretization and the transfer function, all in mpmath.
            a, b, c, d = sig.tf2ss(num, den)
            if method == "zoh":
                ad, bd = mp_zoh(a, b, ts)
                cd, dd = mpm(c), mpm(d)[0, 0]
            else:
                ad, bd, cd, ddm = mp_tustin(a, b, c, d, ts)
                dd = ddm[0, 0]
            rnum, rden = mp_ss2tf(ad, bd, cd, dd)
            rnum = [float(v) for v in rnum]
            rden = [float(v) for v in rden]
            scale = max(abs(v) for v in rnum) if any(rnum) else 1.0
            cases.append(
                {
                    "name": f"tf_{name}_{method}",
                    "group": group,
                    "kind": "tf",
                    "method": method,
                    "num_asc": asc(num), "den_asc": asc(den), "ts": ts,
                    "peer": {"num_asc": asc(trim_leading_zeros(pnum)), "den_asc": asc(pden)},
                    "reference": {"num_asc": asc(rnum), "den_asc": asc(rden)},
                    "peer_err_vs_reference": max(
                        coef_err(asc(pnum), asc(rnum)), coef_err(asc(pden), asc(rden))
                    ),
                    "cond": 1.0,
                    "_num_scale": scale,
                }
            )
    for c in cases:
        c.pop("_num_scale", None)
    write(
        root,
        f"{OUT}/c2d.json",
        "c2d",
        "Discretization. ss: peer scipy.signal.cont2discrete ('zoh', 'bilinear'), reference the "
        "same formulas in mpmath (exp of the block matrix; (I - A Ts/2)^-1 ...). tf: peer "
        "control.sample_system (python-control, through scipy's tf2ss/ss2tf), reference the "
        "controllable canonical realization discretized and converted back in mpmath "
        "(den = det(zI - Ad), num = det(zI - Ad + Bd Cd) - den + Dd den). Coefficients "
        "ascending, denominators monic; a tf error is max |x_k - ref_k| / max |ref| per "
        "polynomial.",
        cases,
    )


def coef_err(x, ref):
    """max_k |x_k - ref_k| / max |ref| for ascending coefficient lists (zero-padded)."""
    n = max(len(x), len(ref))
    x = list(x) + [0.0] * (n - len(x))
    ref = list(ref) + [0.0] * (n - len(ref))
    s = max(abs(v) for v in ref)
    if s == 0:
        s = 1.0
    return max(abs(a - b) for a, b in zip(x, ref)) / s


# ---------------------------------------------------------------------------------------
# tf <-> ss
# ---------------------------------------------------------------------------------------


def gen_conversions(root):
    rng = np.random.default_rng(1003)
    cases = []
    for i in range(25):
        n = 1 + i % 6
        den = rng.standard_normal(n + 1)
        den[0] = abs(den[0]) + 0.5
        num = rng.standard_normal(rng.integers(1, n + 2))
        a, b, c, d = sig.tf2ss(num, den)
        cases.append(
            {
                "name": f"tf2ss_random_{i}",
                "group": "random",
                "kind": "tf2ss",
                "num_asc": asc(num), "den_asc": asc(den),
                "peer": {"a": a, "b": b, "c": c, "d": d},
                "peer_err_vs_reference": None,
            }
        )
    ss_list = []
    for i in range(25):
        n = 1 + i % 6
        a = rand_matrix(rng, n, n, 1.0 / np.sqrt(n))
        b = rand_matrix(rng, n, 1)
        c = rand_matrix(rng, 1, n)
        d = rand_matrix(rng, 1, 1) if i % 3 == 0 else np.zeros((1, 1))
        ss_list.append((f"ss2tf_random_{i}", "random", a, b, c, d))
    # Poles spanning decades: the controllable canonical realization of a tf whose poles
    # range from -0.013 to -4000 (a compensated plant with a fast sensor pole).
    num = np.array([1.0, 37.1275, 0.0216832, 3.08219e-6])
    den = np.array([1.0, 5140.50, 4.34209e6, 2.32788e7, 3.11055e7, 4.03139e5])
    a, b, c, d = sig.tf2ss(num, den)
    ss_list.append(("ss2tf_decades", "defect_decades", a, b, c, d))
    # The same poles in a balanced (diagonal-ish) realization: poles from 1e-3 to 1e4.
    poles = np.array([-1e-3, -0.1, -10.0, -1e3, -1e4])
    a = np.diag(poles) + np.diag([1.0, 1.0, 1.0, 1.0], k=1)
    b = np.ones((5, 1))
    c = np.array([[1.0, -2.0, 0.5, 3.0, 1.0]])
    ss_list.append(("ss2tf_decades_diag", "defect_decades", a, b, c, np.zeros((1, 1))))
    for name, group, a, b, c, d in ss_list:
        pnum, pden = sig.ss2tf(a, b, c, d)
        pnum = pnum[0]
        rnum, rden = mp_ss2tf(mpm(a), mpm(b), mpm(c), mp.mpf(float(d[0, 0])))
        rnum = [float(v) for v in rnum]
        rden = [float(v) for v in rden]
        cases.append(
            {
                "name": name,
                "group": group,
                "kind": "ss2tf",
                "a": a, "b": b, "c": c, "d": d,
                "peer": {"num_asc": asc(pnum), "den_asc": asc(pden)},
                "reference": {"num_asc": asc(rnum), "den_asc": asc(rden)},
                "peer_err_vs_reference": max(coef_err(asc(pnum), asc(rnum)), coef_err(asc(pden), asc(rden))),
                # Coefficient conditioning of the numerator: the size of the terms that cancel
                # (the largest |coefficient| of den and det(xI - A + BC)) over the result.
                "cond": float(max(max(abs(v) for v in rden), 1.0) / max(max(abs(v) for v in rnum), 1e-300)),
            }
        )
    write(
        root,
        f"{OUT}/conversions.json",
        "tf_ss",
        "tf2ss: peer scipy.signal.tf2ss (the same controllable canonical form, compared "
        "entry by entry). ss2tf: peer scipy.signal.ss2tf (poly(A - BC) - poly(A) in floating "
        "point), reference the same determinants in mpmath. Coefficients ascending, "
        "denominators monic.",
        cases,
    )


# ---------------------------------------------------------------------------------------
# Lyapunov
# ---------------------------------------------------------------------------------------


def kron_cond(a, discrete):
    n = a.shape[0]
    eye = np.eye(n)
    op = np.kron(a, a) - np.eye(n * n) if discrete else np.kron(eye, a) + np.kron(a, eye)
    return float(np.linalg.cond(op))


def gen_lyapunov(root):
    rng = np.random.default_rng(1004)
    probs = []
    for i in range(24):
        n = 1 + i % 6
        discrete = i % 2 == 1
        a = rand_matrix(rng, n, n, 1.0 / np.sqrt(n))
        rad = max(abs(np.linalg.eigvals(a)))
        if discrete:
            a = a * rng.uniform(0.2, 0.98) / rad
        else:
            a = a - (max(np.linalg.eigvals(a).real) + rng.uniform(0.05, 2.0)) * np.eye(n)
        g = rand_matrix(rng, n, n)
        q = g @ g.T if i % 3 else (g + g.T)
        probs.append((f"random_{i}", "random", discrete, a, q))
    # Unstable but uniquely solvable (no l_i + l_j = 0 / l_i l_j = 1).
    for i in range(6):
        n = 2 + i % 3
        discrete = i % 2 == 1
        a = rand_matrix(rng, n, n, 1.5)
        g = rand_matrix(rng, n, n)
        probs.append((f"unstable_{i}", "unstable", discrete, a, g @ g.T))
    # Nearly singular operators: eigenvalues with l_i + l_j ~ 0 (continuous), |l| ~ 1 (discrete).
    for k, eps in enumerate((1e-4, 1e-6, 1e-8)):
        a = np.array([[-eps, 1.0, 0.0], [0.0, -1.0, 2.0], [0.0, 0.0, -3.0]])
        probs.append((f"near_singular_c_{k}", "near_singular", False, a, np.eye(3)))
        ad = np.array([[1.0 - eps, 0.5], [0.0, 0.3]])
        probs.append((f"near_singular_d_{k}", "near_singular", True, ad, np.array([[1.0, 0.2], [0.2, 1.0]])))
        # A lightly damped oscillator: l = -eps +- 2i.
        osc = np.array([[-eps, 2.0], [-2.0, -eps]])
        probs.append((f"near_singular_osc_{k}", "near_singular", False, osc, np.array([[0.0, 0.0], [0.0, 1.0]])))
    cases = []
    for name, group, discrete, a, q in probs:
        if discrete:
            peer = sla.solve_discrete_lyapunov(a, q)
        else:
            peer = sla.solve_continuous_lyapunov(a, -q)
        ref = tofloat(mp_lyap(mpm(a), mpm(q), discrete))
        cases.append(
            {
                "name": name,
                "group": group,
                "discrete": discrete,
                "a": a, "q": q,
                "peer": peer,
                "reference": ref,
                "cond": kron_cond(a, discrete),
                "peer_err_vs_reference": rel_err(peer, ref),
            }
        )
    write(
        root,
        f"{OUT}/lyapunov.json",
        "lyapunov",
        "A X + X A^T + Q = 0 and A X A^T - X + Q = 0: peer scipy.linalg.solve_continuous_lyapunov "
        "(with -Q) / solve_discrete_lyapunov, reference the Kronecker system in mpmath; cond is "
        "the 2-norm condition number of the Kronecker operator.",
        cases,
    )


# ---------------------------------------------------------------------------------------
# DARE and Kalman
# ---------------------------------------------------------------------------------------


def mp_dare_newton(a, b, q, r, x0, iters=30):
    """Refines a stabilizing X0 of the control DARE by Newton-Kleinman in mpmath. Returns
    (X, K, converged)."""
    A, B, Q, R = mpm(a), mpm(b), mpm(q), mpm(r)
    X = mpm(x0)
    X = (X + X.T) / 2
    tol = mp.mpf(10) ** (-(mp.mp.dps - 8))
    converged = False
    for _ in range(iters):
        K = mp.inverse(R + B.T * X * B) * (B.T * X * A)
        acl = A - B * K
        qk = Q + K.T * R * K
        # X = Acl^T X Acl + Qk  <=>  (Acl^T) X (Acl^T)^T - X + Qk = 0.
        xn = mp_lyap(acl.T, qk, True)
        xn = (xn + xn.T) / 2
        diff = mp.mnorm(xn - X, 1)
        X = xn
        if diff <= tol * max(mp.mnorm(X, 1), mp.mpf(1)):
            converged = True
            break
    K = mp.inverse(R + B.T * X * B) * (B.T * X * A)
    acl = A - B * K
    rad = max(abs(v) for v in mp.eig(acl, left=False, right=False))
    return X, K, converged and rad < 1


def dare_cond(a, b, q, r, x):
    """First-order relative condition estimate of the stabilizing DARE solution:
    ||L^-1||_2 (||Q|| + 2 ||A||^2 ||X|| + ||A||^2 ||X||^2 ||B||^2 / s_min(R + B^T X B)) / ||X||
    with L = I - Acl^T (x) Acl^T the closed-loop Stein operator (Frobenius norms)."""
    n = a.shape[0]
    s = r + b.T @ x @ b
    k = np.linalg.solve(s, b.T @ x @ a)
    acl = a - b @ k
    op = np.eye(n * n) - np.kron(acl.T, acl.T)
    linv = 1.0 / np.linalg.svd(op, compute_uv=False)[-1]
    na, nb, nx = np.linalg.norm(a), np.linalg.norm(b), np.linalg.norm(x)
    smin = np.linalg.svd(s, compute_uv=False)[-1]
    num = np.linalg.norm(q) + 2 * na * na * nx + na * na * nx * nx * nb * nb / smin
    return float(linv * num / max(nx, 1e-300))


def darex_cases():
    """The real darex examples of scipy's test_solvers.py (TestSolveDiscreteAre.cases 3-17)."""
    out = []
    out.append(("scipy_case3_gh2251", np.array([[0.63399379, 0.54906824, 0.76253406], [0.5404729, 0.53745766, 0.08731853], [0.27524045, 0.84922129, 0.4681622]]), np.array([[0.96861695], [0.05532739], [0.78934047]]), np.eye(3), np.eye(1)))
    out.append(("darex1", np.array([[4.0, 3], [-4.5, -3.5]]), np.array([[1.0], [-1]]), np.array([[9.0, 6], [6, 4]]), np.array([[1.0]])))
    out.append(("darex2", np.array([[0.9512, 0], [0, 0.9048]]), np.array([[4.877, 4.877], [-1.1895, 3.569]]), np.array([[0.005, 0], [0, 0.02]]), np.array([[1 / 3, 0], [0, 3]])))
    out.append(("darex3_r_zero", np.array([[2.0, -1], [1, 0]]), np.array([[1.0], [0]]), np.array([[0.0, 0], [0, 1]]), np.array([[0.0]])))
    out.append(("darex4_q_indefinite", np.array([[0.0, 1], [0, -1]]), np.array([[1.0, 0], [2, 1]]), np.array([[-4.0, -4], [-4, 7]]) * (1 / 11), np.array([[9.0, 3], [3, 1]])))
    out.append(("darex5", np.array([[0.0, 1], [0, 0]]), np.array([[0.0], [1]]), np.array([[1.0, 2], [2, 4]]), np.array([[1.0]])))
    out.append(("darex6", np.array([[0.998, 0.067, 0, 0], [-.067, 0.998, 0, 0], [0, 0, 0.998, 0.153], [0, 0, -.153, 0.998]]), np.array([[0.0033, 0.0200], [0.1000, -.0007], [0.0400, 0.0073], [-.0028, 0.1000]]), np.array([[1.87, 0, 0, -0.244], [0, 0.744, 0.205, 0], [0, 0.205, 0.589, 0], [-0.244, 0, 0, 1.048]]), np.eye(2)))
    out.append(("darex7", np.array([[0.984750, -.079903, 0.0009054, -.0010765], [0.041588, 0.998990, -.0358550, 0.0126840], [-.546620, 0.044916, -.3299100, 0.1931800], [2.662400, -.100450, -.9245500, -.2632500]]), np.array([[0.0037112, 0.0007361], [-.0870510, 9.3411e-6], [-1.198440, -4.1378e-4], [-3.192700, 9.2535e-4]]), np.eye(4) * 1e-2, np.eye(2)))
    out.append(("darex8", np.array([[-0.6, -2.2, -3.6, -5.400018], [1.0, 0.6, 0.8, 3.399982], [0.0, 1.0, 1.8, 3.799982], [0.0, 0.0, 0.0, -0.999982]]), np.array([[1.0, -1.0, -1.0, -1.0], [0.0, 1.0, -1.0, -1.0], [0.0, 0.0, 1.0, -1.0], [0.0, 0.0, 0.0, 1.0]]), np.array([[2.0, 1, 3, 6], [1, 2, 2, 5], [3, 2, 6, 11], [6, 5, 11, 22]]), np.eye(4)))
    out.append(("darex9", np.array([[95.4070, 1.9643, 0.3597, 0.0673, 0.0190], [40.8490, 41.3170, 16.0840, 4.4679, 1.1971], [12.2170, 26.3260, 36.1490, 15.9300, 12.3830], [4.1118, 12.8580, 27.2090, 21.4420, 40.9760], [0.1305, 0.5808, 1.8750, 3.6162, 94.2800]]) * 0.01, np.array([[0.0434, -0.0122], [2.6606, -1.0453], [3.7530, -5.5100], [3.6076, -6.6000], [0.4617, -0.9148]]) * 0.01, np.eye(5), np.eye(2)))
    out.append(("darex10", np.kron(np.eye(2), np.diag([1.0, 1.0], k=1)), np.kron(np.eye(2), np.array([[0.0], [0], [1]])), np.array([[1.0, 1, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [0, 0, 0, 1, -1, 0], [0, 0, 0, -1, 1, 0], [0, 0, 0, 0, 0, 0]]), np.array([[3.0, 0], [0, 1]])))
    out.append(("darex11", 0.001 * np.array([[870.1, 135.0, 11.59, .5014, -37.22, .3484, 0, 4.242, 7.249], [76.55, 897.4, 12.72, 0.5504, -40.16, .3743, 0, 4.53, 7.499], [-127.2, 357.5, 817, 1.455, -102.8, .987, 0, 11.85, 18.72], [-363.5, 633.9, 74.91, 796.6, -273.5, 2.653, 0, 31.72, 48.82], [-960, 1645.9, -128.9, -5.597, 71.42, 7.108, 0, 84.52, 125.9], [-664.4, 112.96, -88.89, -3.854, 84.47, 13.6, 0, 144.3, 101.6], [-410.2, 693, -54.71, -2.371, 66.49, 12.49, .1063, 99.97, 69.67], [-179.9, 301.7, -23.93, -1.035, 60.59, 22.16, 0, 213.9, 35.54], [-345.1, 580.4, -45.96, -1.989, 105.6, 19.86, 0, 219.1, 215.2]]), np.array([[4.7600, -0.5701, -83.6800], [0.8790, -4.7730, -2.7300], [1.4820, -13.1200, 8.8760], [3.8920, -35.1300, 24.8000], [10.3400, -92.7500, 66.8000], [7.2030, -61.5900, 38.3400], [4.4540, -36.8300, 20.2900], [1.9710, -15.5400, 6.9370], [3.7730, -30.2800, 14.6900]]) * 0.001, np.diag([50.0, 0, 0, 0, 50, 0, 0, 0, 0]), np.eye(3)))
    out.append(("darex12_least_accurate", np.array([[0.0, 1e6], [0, 0]]), np.array([[0.0], [1]]), np.eye(2), np.array([[1.0]])))
    out.append(("darex13", np.array([[16.0, 10, -2], [10, 13, -8], [-2, -8, 7]]) * (1 / 9), np.eye(3), 1e6 * np.eye(3), 1e6 * np.eye(3)))
    out.append(("darex14", np.array([[1 - 1 / 1e8, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]), np.array([[1e-08], [0], [0], [0]]), np.diag([0.0, 0, 0, 1]), np.array([[0.25]])))
    return out


def dare_case(name, group, a, b, q, r, note=None):
    case = {"name": name, "group": group, "a": a, "b": b, "q": q, "r": r}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            px = sla.solve_discrete_are(a, b, q, r)
        pk = np.linalg.solve(r + b.T @ px @ b, b.T @ px @ a)
        prad = float(max(abs(np.linalg.eigvals(a - b @ pk))))
        case["peer"] = {"x": px, "k": pk, "closed_loop_radius": prad}
    except Exception as e:  # noqa: BLE001 - the peer's refusal is data
        case["peer"] = None
        case["peer_error"] = type(e).__name__
        px = None
    case["reference"] = None
    if a.shape == (1, 1) and b.shape == (1, 1) and r[0, 0] > 0:
        # Scalar: X is the positive root of b^2 X^2 + (r - a^2 r - q b^2) X - q r = 0.
        A, B, Q, R = (mp.mpf(float(v[0, 0])) for v in (a, b, q, r))
        h = A * A * R + Q * B * B - R
        X = (h + mp.sqrt(h * h + 4 * B * B * Q * R)) / (2 * B * B)
        K = B * X * A / (R + B * B * X)
        case["reference"] = {"x": [[X]], "k": [[K]]}
        xr = np.array([[float(X)]])
        if px is not None:
            case["peer_err_vs_reference"] = rel_err(px, xr)
        case["cond"] = dare_cond(a, b, q, r, xr)
    elif px is not None and case["peer"]["closed_loop_radius"] < 1 and np.all(np.linalg.eigvalsh(r) > 0):
        X, K, ok = mp_dare_newton(a, b, q, r, px)
        if ok:
            case["reference"] = {"x": tofloat(X), "k": tofloat(K)}
            case["peer_err_vs_reference"] = rel_err(px, tofloat(X))
            case["cond"] = dare_cond(a, b, q, r, tofloat(X))
    if note:
        case["note"] = note
    return case


def gen_dare(root):
    rng = np.random.default_rng(1005)
    cases = []
    for i in range(30):
        n = 1 + i % 5
        m = 1 + (i // 5) % 3
        a = rand_matrix(rng, n, n)
        a = a * rng.uniform(0.5, 1.5) / max(abs(np.linalg.eigvals(a)))
        b = rand_matrix(rng, n, m)
        g = rand_matrix(rng, n, rng.integers(1, n + 1))
        h = rand_matrix(rng, m, m)
        cases.append(dare_case(f"random_{i}", "random", a, b, g @ g.T, h @ h.T + 0.1 * np.eye(m)))
    for name, a, b, q, r in darex_cases():
        group = "darex"
        note = None
        if name == "darex3_r_zero":
            group, note = "outside_domain", "R = 0 is singular: outside dare's documented domain (R positive definite)"
        if name == "darex4_q_indefinite":
            group, note = "outside_domain", "Q is indefinite: outside dare's documented domain (Q positive semi-definite)"
        cases.append(dare_case(name, group, a, b, q, r, note))
    # Scale: the same problem with Q and R multiplied by s has the solution s X(1).
    a = np.array([[1.2, 0.3], [0.0, 0.9]])
    b = np.array([[0.0], [1.0]])
    for e in (-4, -6, -8, -10, -11, -12, -14):
        s = 10.0 ** e
        cases.append(dare_case(f"scaled_qr_1e{e}", "defect_scale", a, b, s * np.eye(2), s * np.eye(1)))
    for e in (-9, -11, -13):
        cases.append(dare_case(f"scalar_a2_b1e{e}", "defect_scale", np.array([[2.0]]), np.array([[10.0 ** e]]), np.eye(1), np.eye(1)))
    # Q = 0 with an unstable A: the stabilizing solution exists (it moves the unstable poles
    # to their mirror images 1/conj(l)) whenever (A, B) is stabilizable.
    for i in range(30):
        n = 2 + i % 3
        m = 1 + i % 2
        a = rand_matrix(rng, n, n)
        a = a * rng.uniform(1.05, 1.8) / max(abs(np.linalg.eigvals(a)))
        b = rand_matrix(rng, n, m)
        cases.append(dare_case(f"q_zero_{i}", "defect_q_zero", a, b, np.zeros((n, n)), np.eye(m)))
    write(
        root,
        f"{OUT}/dare.json",
        "dare",
        "X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q: peer scipy.linalg.solve_discrete_are, "
        "reference Newton-Kleinman refinement of the peer's stabilizing X in mpmath (null where "
        "the peer found no stabilizing X or R is singular). Groups: random, darex (scipy's "
        "test_solvers.py benchmark, real cases), outside_domain, defect_scale, defect_q_zero.",
        cases,
    )


def gen_kalman(root):
    rng = np.random.default_rng(1006)
    probs = []
    ts = 0.02
    a = np.array([[1.0, ts], [0.0, 1.0]])
    c = np.array([[1.0, 0.0]])
    qa = 3e-10
    q = qa * np.array([[ts ** 3 / 3, ts ** 2 / 2], [ts ** 2 / 2, ts]])
    for e in (-12, -11, -10, -9, -8, -7, -6):
        probs.append((f"double_integrator_r1e{e}", "defect_scale", a, c, q, np.array([[10.0 ** e]])))
    for i in range(20):
        n = 1 + i % 4
        p = 1 + i % 2
        aa = rand_matrix(rng, n, n)
        aa = aa * rng.uniform(0.5, 1.3) / max(abs(np.linalg.eigvals(aa)))
        cc = rand_matrix(rng, p, n)
        g = rand_matrix(rng, n, n)
        h = rand_matrix(rng, p, p)
        probs.append((f"random_{i}", "random", aa, cc, g @ g.T, h @ h.T + 0.1 * np.eye(p)))
    cases = []
    for name, group, a, c, q, r in probs:
        n = a.shape[0]
        case = {"name": name, "group": group, "a": a, "c": c, "q": q, "r": r}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lgain, p, _ = control.dlqe(a, np.eye(n), c, q, r)
        case["peer"] = {"predictor_gain": np.asarray(lgain), "p_prior": np.asarray(p)}
        X, _, ok = mp_dare_newton(a.T, c.T, q, r, np.asarray(p))
        case["reference"] = None
        if ok:
            C, R, A = mpm(c), mpm(r), mpm(a)
            gain = X * C.T * mp.inverse(C * X * C.T + R)
            case["reference"] = {"p_prior": tofloat(X), "gain": tofloat(gain), "predictor_gain": tofloat(A * gain)}
            case["peer_err_vs_reference"] = max(rel_err(p, tofloat(X)), rel_err(lgain, tofloat(A * gain)))
            case["cond"] = dare_cond(a.T, c.T, q, r, tofloat(X))
        cases.append(case)
    write(
        root,
        f"{OUT}/kalman.json",
        "kalman",
        "Steady-state Kalman filter of x' = A x + w, y = C x + v: peer control.dlqe (python-control; "
        "predictor gain L = A P C^T (C P C^T + R)^-1 and the prior P), reference the dual DARE "
        "refined by Newton-Kleinman in mpmath. defect_scale: the double integrator of "
        "estimation's doc example (Ts = 0.02 s, q_a = 3e-10 m^2/s^3, R from 1e-12 to 1e-6 s^2... m^2).",
        cases,
    )


# ---------------------------------------------------------------------------------------
# Roots
# ---------------------------------------------------------------------------------------


def mp_roots(desc):
    coeffs = [mp.mpf(float(v)) for v in desc]
    return mp.polyroots(coeffs, maxsteps=2000, extraprec=3000)


def backward_error_mp(desc, roots):
    """||lead * prod(x - r_i) - p||_2 / ||p||_2 with the product expanded in mpmath."""
    poly = [mp.mpc(1)]
    for r in roots:
        r = mp.mpc(r)
        new = [mp.mpc(0)] * (len(poly) + 1)
        for i, c in enumerate(poly):
            new[i] += c
            new[i + 1] -= c * r
        poly = new
    lead = mp.mpf(float(desc[0]))
    d = mp.sqrt(sum(abs(lead * poly[i] - mp.mpf(float(desc[i]))) ** 2 for i in range(len(desc))))
    nrm = mp.sqrt(sum(mp.mpf(float(v)) ** 2 for v in desc))
    return float(d / nrm)


def gen_roots(root):
    rng = np.random.default_rng(1007)
    probs = []
    for i in range(40):
        n = 1 + i % 14
        desc = rng.standard_normal(n + 1)
        if desc[0] == 0:
            desc[0] = 1.0
        probs.append((f"random_coeffs_{i}", "random", desc))
    for i in range(20):
        n = 2 + i % 10
        rr = rng.uniform(-3, 3, n)
        probs.append((f"random_real_roots_{i}", "random", np.poly(rr)))
    probs.append(("wilkinson_10", "hard", np.poly(np.arange(1.0, 11.0))))
    probs.append(("wilkinson_20", "hard", np.poly(np.arange(1.0, 21.0))))
    probs.append(("unit_circle_16", "hard", np.array([1.0] + [0.0] * 15 + [-1.0])))
    probs.append(("scaled_1e-8", "hard", np.poly([1e-8, 2e-8, -3e-8])))
    probs.append(("spread_1e6", "hard", np.poly([1e-3, 1.0, 1e3])))
    probs.append(("cluster_3_at_-0.37", "defect_cluster", np.poly([-0.37, -0.37, -0.37])))
    p = np.polymul(np.polymul(np.poly([0.5] * 8), np.poly([-1.5, -1.5])), [1.0, -0.4, 0.53])
    probs.append(("cluster_8_2_pair", "defect_cluster", p))
    probs.append(("double_at_2", "cluster", np.poly([2.0, 2.0, -1.0])))
    probs.append(("thesis_inner_closed_loop", "cluster", np.polymul(np.poly([np.exp(-2 * np.pi * 2 * 0.02)] * 2), np.poly([0.0, 0.0, np.exp(-8 * 0.02)]))))
    cases = []
    for name, group, desc in probs:
        desc = np.asarray(desc, dtype=float)
        peer = np.roots(desc)
        ref = mp_roots(desc)
        # Conditioning of each reference root (Wilkinson): sum |a_k| |r|^k / |p'(r)|.
        n = len(desc) - 1
        conds = []
        for r in ref:
            num = sum(abs(mp.mpf(float(desc[n - k]))) * abs(r) ** k for k in range(n + 1))
            dp = mp.polyval([mp.mpf(float(desc[i])) * (n - i) for i in range(n)], r)
            conds.append(float(num / abs(dp)) if dp != 0 else float("inf"))
        conds = [c if np.isfinite(c) and c < 1e300 else 1e300 for c in conds]
        cases.append(
            {
                "name": name,
                "group": group,
                "coeffs_desc": desc,
                "peer": [complex(v) for v in peer],
                "reference": [mp.mpc(v) for v in ref],
                "reference_cond": conds,
                "peer_backward_error": backward_error_mp(desc, [complex(v) for v in peer]),
                "peer_err_vs_reference": max_root_err(peer, ref),
            }
        )
    write(
        root,
        f"{OUT}/roots.json",
        "roots",
        "Polynomial roots: peer numpy.roots (companion eigenvalues), reference mpmath.polyroots "
        "of the same double coefficients; reference_cond is each reference root's condition "
        "number sum |a_k| |r|^k / |p'(r)|; peer_backward_error is ||lead prod(x - r_i) - p|| / "
        "||p|| expanded in mpmath.",
        cases,
    )


def max_root_err(found, ref):
    found = [complex(v) for v in found]
    ref = [complex(v) for v in ref]
    worst = 0.0
    rest = list(found)
    for r in ref:
        j = min(range(len(rest)), key=lambda k: abs(rest[k] - r))
        worst = max(worst, abs(rest[j] - r) / max(1.0, abs(r)))
        rest.pop(j)
    return worst


# ---------------------------------------------------------------------------------------
# Diophantine
# ---------------------------------------------------------------------------------------


def sylvester(a_asc, b_asc, c_asc):
    """Unknowns X (deg C - deg A + 1 coefficients) then Y (deg A coefficients), equations the
    powers 0..deg C of A X + B Y = C."""
    na = len(a_asc) - 1
    nc = len(c_asc) - 1
    nx = nc - na + 1
    ny = na
    m = np.zeros((nc + 1, nx + ny))
    for j in range(nx):
        for i, v in enumerate(a_asc):
            m[i + j, j] = v
    for j in range(ny):
        for i, v in enumerate(b_asc):
            if i + j <= nc:
                m[i + j, nx + j] = v
    return m, nx


def gen_diophantine(root):
    rng = np.random.default_rng(1008)
    probs = []
    for i in range(25):
        na = 1 + i % 4
        nb = rng.integers(0, na + 1)
        nc = max(na + nb - 1, na) + rng.integers(0, 3)
        a = rng.standard_normal(na + 1)
        b = rng.standard_normal(nb + 1)
        c = rng.standard_normal(nc + 1)
        probs.append((f"random_{i}", "random", a, b, c))
    ts = 0.02
    zc = np.exp(-2 * np.pi * 2 * ts)
    a_inner = np.polymul([1.0, 0.0], np.poly([1.0, 1.0]))
    b_inner = np.array([ts * ts / 2, ts * ts / 2])
    c_inner = np.polymul(np.polymul([1.0, 0.0], np.poly([zc, zc])), np.polymul([1.0, 0.0], [1.0, -np.exp(-8 * ts)]))
    probs.append(("thesis_inner", "thesis", a_inner[::-1], b_inner[::-1], c_inner[::-1]))
    for k, d in enumerate((1e-2, 1e-4, 1e-6)):
        a = np.poly([0.5, 0.9, -0.3])[::-1]
        b = np.poly([0.5 + d, 0.2])[::-1]
        c = np.poly([0.1, 0.2, 0.3, 0.1, -0.1])[::-1]
        probs.append((f"near_common_root_{k}", "hard", a, b, c))
    cases = []
    for name, group, a, b, c in probs:
        m, nx = sylvester(list(a), list(b), list(c))
        sol = np.linalg.solve(m, c)
        msol = mp.lu_solve(mpm(m), mpm(np.asarray(c).reshape(-1, 1)))
        ref = np.array([float(msol[i]) for i in range(msol.rows)])
        cases.append(
            {
                "name": name,
                "group": group,
                "a_asc": a, "b_asc": b, "c_asc": c,
                "peer": {"x_asc": sol[:nx], "y_asc": sol[nx:]},
                "reference": {"x_asc": ref[:nx], "y_asc": ref[nx:]},
                "cond": float(np.linalg.cond(m)),
                "peer_err_vs_reference": rel_err(sol, ref),
            }
        )
    write(
        root,
        f"{OUT}/diophantine.json",
        "diophantine",
        "A X + B Y = C with deg Y = deg A - 1: peer numpy.linalg.solve of the Sylvester system, "
        "reference the same system solved in mpmath; cond is the Sylvester matrix's 2-norm "
        "condition number.",
        cases,
    )


def mp_polymul(a, b):
    out = [mp.mpf(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def gen_rst(root):
    """RST pole placement A R + B S = Am Ao with R = Rf R', S = Sf S', T = t0 Ao, R monic."""
    rng = np.random.default_rng(1009)
    probs = []
    for i in range(16):
        na = 2 + i % 2
        a = np.poly(rng.uniform(-0.9, 1.0, na))
        b = rng.standard_normal(rng.integers(1, na + 1)) * 0.1
        rf = [1.0, -1.0] if i % 2 else [1.0]
        am = np.poly(rng.uniform(0.1, 0.8, na))
        na1 = na + len(rf) - 1
        required = 2 * na1 - 1 - (len(rf) - 1)
        ao = np.poly(rng.uniform(0.0, 0.5, max(required - na, 0) + rng.integers(0, 2)))
        probs.append((f"random_{i}", "random", a, b, am, ao, rf))
    ts = 0.02
    zc = np.exp(-2 * np.pi * 2 * ts)
    probs.append(("thesis_inner", "thesis", np.polymul([1.0, 0.0], np.poly([1.0, 1.0])), np.array([ts * ts / 2, ts * ts / 2]),
                  np.polymul([1.0, 0.0], np.poly([zc, zc])), np.array([1.0, -np.exp(-8 * ts), 0.0]), [1.0]))
    cases = []
    for name, group, a, b, am, ao, rf in probs:
        # Descending coefficients -> ascending for the Sylvester system.
        a1 = np.polymul(a, rf)
        acl = np.polymul(am, ao)
        m, nx = sylvester(list(a1[::-1]), list(np.asarray(b)[::-1]), list(acl[::-1]))
        sol = np.linalg.solve(m, acl[::-1])
        msol = mp.lu_solve(mpm(m), mpm(acl[::-1].reshape(-1, 1)))
        # R = Rf R', S = S', T = t0 Ao with t0 = Am(1) / B(1); all scaled so that R is monic.
        def build(xs, ys, lib):
            rp = list(xs)[::-1]  # descending
            sp = list(ys)[::-1]
            if lib == "mp":
                rfm = [mp.mpf(v) for v in rf]
                r = mp_polymul(rfm, rp)
                t0 = sum(mp.mpf(float(v)) for v in am) / sum(mp.mpf(float(v)) for v in b)
                t = [t0 * mp.mpf(float(v)) for v in ao]
            else:
                r = list(np.polymul(rf, rp))
                t0 = np.sum(am) / np.sum(b)
                t = list(t0 * np.asarray(ao))
            lead = r[0]
            return {"r_desc": [v / lead for v in r], "s_desc": [v / lead for v in sp], "t_desc": [v / lead for v in t]}
        peer = build(sol[:nx], sol[nx:], "np")
        ref = build([msol[i] for i in range(nx)], [msol[nx + i] for i in range(msol.rows - nx)], "mp")
        ref = {k: [float(v) for v in vals] for k, vals in ref.items()}
        perr = max(coef_err(peer[k][::-1], ref[k][::-1]) for k in ref)
        cases.append(
            {
                "name": name,
                "group": group,
                "plant_num_desc": b, "plant_den_desc": a, "ts": ts,
                "am_desc": am, "ao_desc": ao, "r_fixed_desc": rf,
                "peer": peer,
                "reference": ref,
                "cond": float(np.linalg.cond(m)),
                "peer_err_vs_reference": perr,
            }
        )
    write(
        root,
        f"{OUT}/rst.json",
        "rst",
        "RST pole placement for the discrete plant B/A: A Rf R' + B S' = Am Ao, R = Rf R', "
        "S = S', T = t0 Ao with t0 = Am(1)/B(1), scaled so that R is monic. Peer numpy "
        "(Sylvester system and polymul), reference the same in mpmath; cond is the Sylvester "
        "matrix's condition number. Coefficients descending.",
        cases,
    )


def generate(root):
    gen_rst(root)
    gen_expm(root)
    gen_c2d(root)
    gen_conversions(root)
    gen_lyapunov(root)
    gen_dare(root)
    gen_kalman(root)
    gen_roots(root)
    gen_diophantine(root)
