"""The matrix exponential by scaling and squaring with Pade approximants, in NumPy.

N. J. Higham, "The scaling and squaring method for the matrix exponential revisited", SIAM J. Matrix
Anal. Appl. 26 (2005) 1179, Algorithm 2.3: the lowest Pade degree m in (3, 5, 7, 9, 13) whose
backward-error bound theta_m covers ||A||_1, else [13/13] on A / 2^s with s = ceil(log2(||A||_1 /
theta_13)), squared s times. The carrier's propagators (physics/etd.py) need it for 6x6 and 16x16
matrices; scipy.linalg.expm computes the same (the tests hold them together) but importing SciPy
costs a fifth of a second of every carrier start.
"""
from __future__ import annotations

import math

import numpy as np

_PADE = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0, 110880.0, 3960.0,
        90.0, 1.0),
    13: (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
         10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0,
         1.0),
}
"""Coefficients b_0 ... b_m of the [m/m] Pade approximant of e^x (Higham 2005, Table 2.3 ff.)."""

_THETA = {3: 1.495585217958292e-2, 5: 2.539398330063230e-1, 7: 9.504178996162932e-1, 9: 2.097847961257068e0,
          13: 5.371920351148152e0}
"""Largest ||A||_1 for which the [m/m] approximant's backward error is below the unit roundoff 2^-53."""


def expm(a) -> np.ndarray:
    """e^A of a square float64 matrix A (n, n)."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        msg = f'expm needs a square matrix, got shape {a.shape}'
        raise ValueError(msg)
    n = a.shape[0]
    ident = np.eye(n)
    norm = float(np.max(np.sum(np.abs(a), axis=0))) if n else 0.0
    if not math.isfinite(norm):
        msg = 'expm: the matrix is not finite'
        raise ValueError(msg)
    a2 = a @ a
    for m in (3, 5, 7, 9):
        if norm <= _THETA[m]:
            b = _PADE[m]
            powers = [ident, a2]
            while len(powers) < (m + 1) // 2:
                powers.append(powers[-1] @ a2)
            u = a @ sum(b[2 * k + 1] * powers[k] for k in range(len(powers)))
            v = sum(b[2 * k] * powers[k] for k in range(len(powers)))
            return np.linalg.solve(v - u, v + u)
    s = max(0, int(math.ceil(math.log2(norm / _THETA[13]))))
    if s:
        a = a / 2.0 ** s
        a2 = a2 / 4.0 ** s
    b = _PADE[13]
    a4 = a2 @ a2
    a6 = a2 @ a4
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * ident)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * ident
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return r
