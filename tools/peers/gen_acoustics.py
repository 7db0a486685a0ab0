"""Cases for crates/acoustics/tests/peers_acoustics.rs: the position fix (multilateration,
thesis (1.1)-(1.2), (7.3)-(7.4)) against scipy.optimize.least_squares, with the minimizer
refined by Gauss-Newton in mpmath as referee."""

import mpmath as mp
import numpy as np
from scipy.optimize import least_squares

from common import write

OUT = "crates/acoustics/tests/peers"
C = 343.0


def residuals(s, mics, tofs, sigma):
    return (np.linalg.norm(mics - s, axis=1) / C - tofs) / sigma


def jac(s, mics, tofs, sigma):
    d = s - mics
    return d / (np.linalg.norm(d, axis=1)[:, None] * C * sigma)


def linear_fix(mics, ranges):
    """(1.2): differences of |S - M_i|^2 = r_i^2 against the first microphone, least squares."""
    a = 2 * (mics[1:] - mics[0])
    b = (np.sum(mics[1:] ** 2, axis=1) - np.sum(mics[0] ** 2)) - (ranges[1:] ** 2 - ranges[0] ** 2)
    return np.linalg.lstsq(a, b, rcond=None)[0]


def solve(start, mics, tofs, sigma):
    r = least_squares(
        residuals, start, jac=jac, args=(mics, tofs, sigma), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000
    )
    return r.x, float(np.sum(r.fun ** 2)), bool(r.success)


def mp_refine(s, mics, tofs, sigma, iters=400):
    """Gauss-Newton on the same weighted residuals in mpmath from `s` (linear convergence at
    a nonzero residual: iterated until the step is below 1e-35 m)."""
    S = [mp.mpf(float(v)) for v in s]
    M = [[mp.mpf(float(v)) for v in m] for m in mics]
    T = [mp.mpf(float(v)) for v in tofs]
    sg = mp.mpf(float(sigma))
    c = mp.mpf(C)
    for _ in range(iters):
        J = mp.matrix(len(M), 3)
        r = mp.matrix(len(M), 1)
        for i, m in enumerate(M):
            d = [S[k] - m[k] for k in range(3)]
            n = mp.sqrt(sum(v * v for v in d))
            r[i] = (n / c - T[i]) / sg
            for k in range(3):
                J[i, k] = d[k] / (n * c * sg)
        step = mp.lu_solve(J.T * J, J.T * r)
        S = [S[k] - step[k] for k in range(3)]
        if mp.norm(step) < mp.mpf(10) ** -35:
            break
    cost = mp.mpf(0)
    for i, m in enumerate(M):
        n = mp.sqrt(sum((S[k] - m[k]) ** 2 for k in range(3)))
        cost += ((n / c - T[i]) / sg) ** 2
    return [float(v) for v in S], float(cost), float(mp.norm(step))


LAYOUTS = {
    # Five microphones around and above the workspace (z from 1.6 to 2.1 m).
    "five": np.array([[-1.0, -1.0, 2.0], [1.0, -1.0, 2.1], [1.0, 1.0, 1.9], [-1.0, 1.0, 2.0], [0.1, 0.0, 1.6]]),
    # Four ceiling microphones, 10 cm out of plane: the mirror image of the workspace in their
    # plane is nearly as good a fit under gross noise.
    "four_flat": np.array([[-1.0, -1.0, 2.0], [1.0, -1.0, 2.05], [1.0, 1.0, 1.95], [-1.0, 1.0, 2.0]]),
}


def generate(root):
    rng = np.random.default_rng(3001)
    corners = [np.array([x, y, z]) for x in (-0.8, 0.8) for y in (-0.8, 0.8) for z in (0.0, 1.0)]
    cases = []
    plan = [("five", "normal_noise", 1e-6, 40), ("five", "gross_noise", 1e-3, 60), ("four_flat", "normal_noise", 1e-6, 20), ("four_flat", "defect_gross_noise", 1e-3, 60)]
    i = 0
    for layout, group, sigma, count in plan:
      mics = LAYOUTS[layout]
      for _ in range(count):
        i += 1
        truth = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(0.2, 0.8)])
        tofs = np.linalg.norm(mics - truth, axis=1) / C + sigma * rng.standard_normal(len(mics))
        start = linear_fix(mics, tofs * C)
        px, pcost, pok = solve(start, mics, tofs, sigma)
        minima = []
        zc = mics[:, 2].mean()
        mirror = np.array([start[0], start[1], 2 * zc - start[2]])
        above = mics.mean(axis=0) + np.array([0, 0, 1.0])
        for s0 in [start, mirror, mics.mean(axis=0) - np.array([0, 0, 1.0]), above] + corners:
            x, cost, ok = solve(s0, mics, tofs, sigma)
            g = jac(x, mics, tofs, sigma).T @ residuals(x, mics, tofs, sigma)
            if ok and np.linalg.norm(g) < 1e-6 * max(1.0, cost) and not any(np.linalg.norm(x - m["position_m"]) < 1e-6 for m in minima):
                minima.append({"position_m": x, "chi_square": cost})
        minima.sort(key=lambda m: m["chi_square"])
        best = minima[0]
        rx, rcost, last_step = mp_refine(best["position_m"], mics, tofs, sigma)
        jm = jac(np.array(rx), mics, tofs, sigma)
        cases.append(
            {
                "name": f"{layout}_{group}_{i}",
                "group": group,
                "layout": layout,
                "microphones_m": mics,
                "tofs_s": tofs,
                "sigma_s": sigma,
                "sound_speed_m_per_s": C,
                "truth_m": truth,
                "peer": {"position_m": px, "chi_square": pcost, "converged": pok, "start_m": start},
                "peer_minima": minima,
                "reference": {"position_m": rx, "chi_square": rcost, "last_step_m": last_step},
                "cond": float(np.linalg.cond(jm)),
                "peer_err_vs_reference": float(np.linalg.norm(px - np.array(rx))),
            }
        )
    write(
        root,
        f"{OUT}/locate.json",
        "locate",
        "Position fix from TOFs, homogeneous atmosphere c = 343 m/s, layouts five (non-coplanar) "
        "and four_flat (four ceiling microphones 10 cm out of plane), independent noise sigma_s (1 us: normal_noise; 1 ms: gross_noise, and defect_gross_noise for four_flat). Peer "
        "scipy.optimize.least_squares (method lm, tolerances 1e-15) from the linear fix (1.2); "
        "peer_minima: the distinct minima least_squares reaches from that start, its mirror image in "
        "the microphones' mean height, the centroid 1 m lower and 1 m higher, and the 8 corners of the workspace box, by chi-square; reference: the "
        "lowest of them refined by Gauss-Newton in mpmath. cond: cond_2 of the weighted "
        "Jacobian at the reference. Errors in metres.",
        cases,
    )
