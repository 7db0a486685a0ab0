"""Cases for crates/turbulence/tests/peers_turbulence.rs: the covariance P_II (thesis (6.10))
of the TOF fluctuations of two straight rays under the kernels (6.6) and (6.7), unit
amplitude, against scipy's nested quadrature (dblquad) with mpmath's tanh-sinh quadrature as
referee."""

import sys
import warnings

import mpmath as mp
import numpy as np
from scipy.integrate import dblquad

from common import write

OUT = "crates/turbulence/tests/peers"
REF_DPS = 18
# The one-dimensional (erf) references of (6.7) are cheap: more digits for a sharper error estimate.
GAUSS_DPS = 34


def kernel(shape, dc):
    if shape == "exponential":
        return lambda r: np.exp(-r / dc)
    return lambda r: np.exp(-((r / dc) ** 2))


def mp_kernel(shape, dc):
    dc = mp.mpf(dc)
    if shape == "exponential":
        return lambda r: mp.exp(-r / dc)
    return lambda r: mp.exp(-((r / dc) ** 2))


def closest_params(a0, e1, b0, e2):
    """Parameters (s, t) of the closest points of the two lines (None if parallel)."""
    c = float(e1 @ e2)
    w = a0 - b0
    den = 1 - c * c
    if den < 1e-12:
        return None
    s = (c * (e2 @ w) - (e1 @ w)) / den
    t = ((e2 @ w) - c * (e1 @ w)) / den
    return s, t


def reference(shape, dc, ra, rb):
    """P_II = int_0^d1 int_0^d2 k(|a(s) - b(t)|) dt ds in mpmath, the rectangle split at the
    parameters of the closest approach (where an exponential kernel's kink sits when the rays
    cross) and into pieces of at most 2 D along each ray."""
    with mp.workdps(REF_DPS):
        a0, a1 = [mp.matrix([mp.mpf(float(v)) for v in p]) for p in ra]
        b0, b1 = [mp.matrix([mp.mpf(float(v)) for v in p]) for p in rb]
        d1 = mp.norm(a1 - a0)
        d2 = mp.norm(b1 - b0)
        e1 = (a1 - a0) / d1
        e2 = (b1 - b0) / d2
        k = mp_kernel(shape, dc)

        def f(s, t):
            d = a0 + e1 * s - b0 - e2 * t
            return k(mp.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2))

        def cuts(length, extra):
            n = max(1, int(mp.ceil(length / (4 * mp.mpf(dc)))))
            pts = {mp.mpf(0), length}
            pts.update(length * i / n for i in range(1, n))
            for x in extra:
                if 0 < x < length:
                    pts.add(x)
            return sorted(pts)

        cp = closest_params(np.array(ra[0]), (np.array(ra[1]) - ra[0]) / np.linalg.norm(np.array(ra[1]) - ra[0]), np.array(rb[0]), (np.array(rb[1]) - rb[0]) / np.linalg.norm(np.array(rb[1]) - rb[0]))
        extra_s, extra_t = ([mp.mpf(cp[0])], [mp.mpf(cp[1])]) if cp else ([], [])
        val, err = mp.quad(f, cuts(d1, extra_s), cuts(d2, extra_t), error=True, maxdegree=6)
        return float(val), float(err / abs(val))


def gaussian_reference(dc, ra, rb):
    """Gaussian kernel: the inner integral over t is elementary,
    int_0^d2 exp(-|w - e2 t|^2 / D^2) dt = (sqrt(pi) D / 2) exp(-h^2 / D^2)
    [erf((d2 - p) / D) + erf(p / D)] with p = e2 . w and h^2 = |w|^2 - p^2, w = a(s) - b0;
    the outer integral over s by tanh-sinh, split into pieces of at most D / 2 and at the
    closest approach."""
    with mp.workdps(GAUSS_DPS):
        a0, a1 = [mp.matrix([mp.mpf(float(v)) for v in p]) for p in ra]
        b0, b1 = [mp.matrix([mp.mpf(float(v)) for v in p]) for p in rb]
        d1 = mp.norm(a1 - a0)
        d2 = mp.norm(b1 - b0)
        e1 = (a1 - a0) / d1
        e2 = (b1 - b0) / d2
        D = mp.mpf(dc)

        def inner(s):
            w = a0 + e1 * s - b0
            p = e2[0] * w[0] + e2[1] * w[1] + e2[2] * w[2]
            h2 = w[0] ** 2 + w[1] ** 2 + w[2] ** 2 - p * p
            return mp.sqrt(mp.pi) * D / 2 * mp.exp(-h2 / D ** 2) * (mp.erf((d2 - p) / D) + mp.erf(p / D))

        n = max(1, int(mp.ceil(d1 / (D / 2))))
        pts = {d1 * i / n for i in range(n + 1)}
        ua = (np.array(ra[1], float) - ra[0]) / float(d1)
        ub = (np.array(rb[1], float) - rb[0]) / float(d2)
        cp = closest_params(np.array(ra[0], float), ua, np.array(rb[0], float), ub)
        if cp and 0 < cp[0] < float(d1):
            # The peak of the outer integrand sits at the closest approach.
            pts.add(mp.mpf(cp[0]))
        pts = sorted(pts)
        val, err = mp.quad(inner, pts, error=True, maxdegree=10)
        return float(val), float(err / abs(val))


def collinear_reference(shape, dc, ra, rb):
    """Collinear rays: int k(|u|) w(u) du with w the overlap of the two parameter ranges
    (exact reduction of the double integral), in mpmath with the kink at u = 0 as a breakpoint."""
    with mp.workdps(REF_DPS):
        a0 = np.array(ra[0], float)
        e = (np.array(ra[1]) - a0) / np.linalg.norm(np.array(ra[1]) - a0)
        # Positions along the common line.
        pa = sorted([0.0, float((np.array(ra[1]) - a0) @ e)])
        pb = sorted([float((np.array(rb[0]) - a0) @ e), float((np.array(rb[1]) - a0) @ e)])
        A0, A1 = mp.mpf(pa[0]), mp.mpf(pa[1])
        B0, B1 = mp.mpf(pb[0]), mp.mpf(pb[1])
        k = mp_kernel(shape, dc)

        def w(u):  # length of {x in [A0, A1] : x - u in [B0, B1]}
            return max(mp.mpf(0), min(A1, B1 + u) - max(A0, B0 + u))

        lo, hi = A0 - B1, A1 - B0
        pts = sorted({lo, hi, A0 - B0, A1 - B1, mp.mpf(0)} & set(p for p in [lo, hi, A0 - B0, A1 - B1, mp.mpf(0)] if lo <= p <= hi))
        val, err = mp.quad(lambda u: k(abs(u)) * w(u), pts, error=True)
        return float(val), float(err / abs(val))


def peer(shape, dc, ra, rb):
    a0, a1 = np.array(ra[0], float), np.array(ra[1], float)
    b0, b1 = np.array(rb[0], float), np.array(rb[1], float)
    d1, d2 = np.linalg.norm(a1 - a0), np.linalg.norm(b1 - b0)
    e1, e2 = (a1 - a0) / d1, (b1 - b0) / d2
    k = kernel(shape, dc)
    with warnings.catch_warnings():
        # quadpack warns of roundoff where the kernel's kink lies inside the rectangle:
        # that inaccuracy is what the comparison with the referee shows.
        warnings.simplefilter("ignore")
        val, err = dblquad(lambda t, s: k(np.linalg.norm(a0 + e1 * s - b0 - e2 * t)), 0.0, d1, 0.0, d2, epsabs=0.0, epsrel=1e-12)
    return float(val)


def generate(root):
    rng = np.random.default_rng(5001)
    geoms = []

    def mic():
        return [rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(1.4, 2.2)]

    def sender():
        return [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(0.2, 0.9)]

    for i in range(8):
        s = sender()
        geoms.append((f"shared_sender_{i}", "shared_endpoint", (s, mic()), (s, mic())))
    for i in range(5):
        geoms.append((f"disjoint_{i}", "general", (sender(), mic()), (sender(), mic())))
    # Two rays crossing at an interior point (the exponential kernel's kink inside).
    for i in range(2):
        c = np.array(sender()) + np.array([0, 0, 0.4])
        u, v = rng.standard_normal(3), rng.standard_normal(3)
        u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
        geoms.append((f"crossing_{i}", "general", (list(c - 0.6 * u), list(c + 0.9 * u)), (list(c - 0.4 * v), list(c + 1.1 * v))))
    # Nearly parallel rays 20 cm apart (angles 1e-2 and 1e-3 rad).
    for i, ang in enumerate((1e-2, 1e-3)):
        a0 = np.array([0.0, 0.0, 0.5])
        a1 = a0 + np.array([1.5, 0.0, 0.0])
        b0 = a0 + np.array([0.1, 0.2, 0.0])
        b1 = b0 + 1.2 * np.array([np.cos(ang), np.sin(ang), 0.0])
        geoms.append((f"nearly_parallel_{i}", "general", (list(a0), list(a1)), (list(b0), list(b1))))
    # Collinear overlapping rays (one sender, two microphones on one line), reduced exactly.
    for i, (l1, off, l2) in enumerate(((1.5, 0.0, 2.0), (1.2, 0.3, 0.8))):
        a0 = np.array([0.2, -0.1, 0.5])
        e = np.array([0.6, 0.0, 0.8])
        geoms.append((f"collinear_{i}", "collinear", (list(a0), list(a0 + l1 * e)), (list(a0 + off * e), list(a0 + (off + l2) * e))))
    cases = []
    for name, group, ra, rb in geoms:
        for shape, dc in (("exponential", 0.3), ("exponential", 1.0), ("gaussian", 0.2), ("gaussian", 0.05)):
            if group == "collinear":
                ref, rerr = collinear_reference(shape, dc, ra, rb)
            elif shape == "gaussian":
                ref, rerr = gaussian_reference(dc, ra, rb)
            else:
                ref, rerr = reference(shape, dc, ra, rb)
            print(f"  {name} {shape} {dc}: {ref!r} (error estimate {rerr:.1e})", file=sys.stderr)
            d1 = np.linalg.norm(np.array(ra[1]) - ra[0])
            d2 = np.linalg.norm(np.array(rb[1]) - rb[0])
            if ref < 1e-20 * d1 * d2:
                # Rays many correlation distances apart: the covariance is nil (below 1e-20 of
                # its largest possible value) and a relative comparison means nothing.
                continue
            if not rerr < 1e-13:
                raise RuntimeError(f"{name} {shape} {dc}: referee error estimate {rerr:.1e}")
            p = peer(shape, dc, ra, rb)
            cases.append(
                {
                    "name": f"{name}_{shape}_{dc}",
                    "group": group,
                    "kernel": shape,
                    "correlation_distance_m": dc,
                    "ray_a": {"sender_m": ra[0], "microphone_m": ra[1]},
                    "ray_b": {"sender_m": rb[0], "microphone_m": rb[1]},
                    "peer": p,
                    "reference": ref,
                    "reference_rel_error_estimate": rerr,
                    "peer_err_vs_reference": abs(p - ref) / abs(ref),
                }
            )
    write(
        root,
        f"{OUT}/p_ii.json",
        "p_ii",
        "P_II (6.10) with unit amplitude, m^2: the double integral over the two rays' arc lengths "
        "of the kernel (6.6) exp(-r/D1) or (6.7) exp(-(r/D2)^2). Peer scipy.integrate.dblquad "
        "(epsrel 1e-12); reference mpmath tanh-sinh quadrature (18 digits; 34 for (6.7)) with its error "
        "estimate: (6.6) on the rectangle split at the closest approach and into pieces of "
        "4 D; (6.7) with the inner integral in closed form (erf); collinear rays by the exact "
        "reduction to one integral over the parameter difference. Pairs whose covariance is "
        "below 1e-20 d1 d2 (rays many correlation distances apart) are left out.",
        cases,
    )
