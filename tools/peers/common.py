"""Shared helpers of the peer generators: deterministic JSON, mpmath conversions.

Every file is written with sorted keys, floats as Python's shortest round-trip repr and a
fixed layout, so running a generator twice (or on another machine of the same kind with the
pinned requirements) gives byte-identical files.
"""

import json
import math
import os
import platform
import sys

import mpmath as mp
import numpy as np

# Precision of every mpmath referee (decimal digits). 50 digits leave > 30 digits after the
# worst conditioning met in the cases (about 1e16).
MP_DPS = 50
mp.mp.dps = MP_DPS


def versions():
    """The versions of every peer, recorded in each JSON file."""
    import control
    import filterpy
    import scipy

    out = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "control": control.__version__,
        "filterpy": filterpy.__version__,
        "mpmath": mp.__version__,
    }
    try:
        import roboticstoolbox

        out["roboticstoolbox-python"] = roboticstoolbox.__version__
    except ImportError:  # pragma: no cover - the requirements pin it
        pass
    return out


def clean(x):
    """Converts numpy / mpmath values to plain JSON data (floats, ints, lists)."""
    if isinstance(x, dict):
        return {str(k): clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return clean(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        if not math.isfinite(v):
            raise ValueError(f"non-finite value {v} in the output")
        return v
    if isinstance(x, mp.mpf):
        return clean(float(x))
    if isinstance(x, (complex, np.complexfloating, mp.mpc)):
        return [clean(float(x.real)), clean(float(x.imag))]
    if isinstance(x, mp.matrix):
        return [[clean(x[i, j]) for j in range(x.cols)] for i in range(x.rows)]
    if x is None or isinstance(x, str):
        return x
    raise TypeError(f"cannot write {type(x)}")


def write(root, rel_path, check, description, cases, notes=()):
    """Writes one check's cases to `root/rel_path` deterministically."""
    doc = {
        "check": check,
        "description": description,
        "generated_by": "tools/peers/generate.py (run by .ci/peers; see tools/peers/README.md)",
        "versions": versions(),
        "mpmath_dps": MP_DPS,
        "notes": list(notes),
        "cases": cases,
    }
    text = json.dumps(clean(doc), sort_keys=True, indent=1, allow_nan=False) + "\n"
    path = os.path.join(root, rel_path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
    print(f"{rel_path}: {len(cases)} cases", file=sys.stderr)


def mpm(a):
    """A numpy array (or nested list) as an mpmath matrix (exact conversion of the floats)."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    m = mp.matrix(a.shape[0], a.shape[1])
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            m[i, j] = mp.mpf(float(a[i, j]))
    return m


def tofloat(m):
    """An mpmath matrix as a numpy array, each entry rounded to the nearest double."""
    return np.array([[float(m[i, j]) for j in range(m.cols)] for i in range(m.rows)])


def rel_err(x, ref):
    """||x - ref||_F / ||ref||_F (absolute if ref is zero)."""
    x = np.asarray(x, dtype=float)
    ref = np.asarray(ref, dtype=float)
    d = np.linalg.norm(x - ref)
    n = np.linalg.norm(ref)
    return float(d / n) if n > 0 else float(d)


def mp_charpoly(a):
    """Characteristic polynomial det(xI - A), descending coefficients, by Faddeev-LeVerrier
    in mpmath (exact to the working precision for the small orders used here)."""
    n = a.rows
    coeffs = [mp.mpf(1)]
    m = mp.zeros(n, n)
    eye = mp.eye(n)
    for k in range(1, n + 1):
        m = a * m + coeffs[-1] * eye
        am = a * m
        c = -sum(am[i, i] for i in range(n)) / k
        coeffs.append(c)
    return coeffs


def mp_kron(a, b):
    out = mp.zeros(a.rows * b.rows, a.cols * b.cols)
    for i in range(a.rows):
        for j in range(a.cols):
            for k in range(b.rows):
                for l in range(b.cols):
                    out[i * b.rows + k, j * b.cols + l] = a[i, j] * b[k, l]
    return out


def mp_vec(x):
    """Column-major vec of an mpmath matrix."""
    v = mp.matrix(x.rows * x.cols, 1)
    for j in range(x.cols):
        for i in range(x.rows):
            v[j * x.rows + i] = x[i, j]
    return v


def mp_unvec(v, n, m):
    x = mp.matrix(n, m)
    for j in range(m):
        for i in range(n):
            x[i, j] = v[j * n + i]
    return x


def mp_lyap(a, q, discrete):
    """Solves A X + X A^T + Q = 0 (continuous) or A X A^T - X + Q = 0 (discrete) by the
    Kronecker form in mpmath."""
    n = a.rows
    eye = mp.eye(n)
    if discrete:
        op = mp_kron(a, a) - mp.eye(n * n)
    else:
        op = mp_kron(eye, a) + mp_kron(a, eye)
    v = mp.lu_solve(op, -mp_vec(q))
    return mp_unvec(v, n, n)
