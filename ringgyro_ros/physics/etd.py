"""ETDRK4 matrices and the NumPy reference stepper of the C kernel.

The scheme (Cox & Matthews, J. Comput. Phys. 176 (2002) 430; Kassam & Trefethen, SIAM
J. Sci. Comput. 26 (2005) 1214) for dx/dt = L x + u(t) + N(x, t), where the forced linear
part x' = L x + u with u = B (cos phi, sin phi) is propagated exactly (S(dt) below):

    S(dt) x = e^{L dt} x + P(dt) (cos phi, sin phi)      (P from the augmented exponential)
    a   = S(h/2) x + Q N(x, t)
    b   = S(h/2) x + Q N(a, t + h/2)
    c   = S(h/2) a + Q (2 N(b, t + h/2) - N(x, t))
    x'  = S(h) x + F1 N(x) + 2 F2 (N(a) + N(b)) + F3 N(c)

with E = e^{Lh}, E2 = e^{Lh/2}, Q = (h/2) phi1(Lh/2), F1 = h (phi1 - 3 phi2 + 4 phi3),
F2 = h (phi2 - 2 phi3), F3 = h (4 phi3 - phi2), phi_k evaluated at Lh. The phi-functions
come from one matrix exponential of an augmented block matrix (Sidje, ACM TOMS 24 (1998)
130), computed on the state scaled to (A, A'/omega_s, B, B'/omega_s) so that the block
matrix is well conditioned.
"""
from __future__ import annotations

import math

import numpy as np

from .expm import expm
from .model import ModalCoefficients, rhs


def _phi_functions(a: np.ndarray):
    """(e^A, phi1(A), phi2(A), phi3(A)) for a square matrix A."""
    n = a.shape[0]
    big = np.zeros((4 * n, 4 * n))
    big[:n, :n] = a
    big[:n, n:2 * n] = np.eye(n)
    big[n:2 * n, 2 * n:3 * n] = np.eye(n)
    big[2 * n:3 * n, 3 * n:] = np.eye(n)
    ex = expm(big)
    return ex[:n, :n], ex[:n, n:2 * n], ex[:n, 2 * n:3 * n], ex[:n, 3 * n:]


MATS_LEN = 7 * 16 + 3 * 8 + 2 * 3 * 8


def _forced_response(ly: np.ndarray, by: np.ndarray, omega: float, dt: float) -> np.ndarray:
    """Exact response over dt of y' = Ly y + By (cos phi, sin phi), phi' = omega, from y = 0:
    the (4, 2) block P with y(dt) = P (cos phi0, sin phi0) (augmented exponential)."""
    aug = np.zeros((6, 6))
    aug[:4, :4] = ly
    aug[:4, 4:] = by
    aug[4, 5] = -omega
    aug[5, 4] = omega
    return expm(aug * dt)[:4, 4:]


def etd_matrices(lmat: np.ndarray, step_s: float, scale_rad_s: float, force=None,
                 drive_omega_rad_s: float = 0.0, forcer: bool = False) -> np.ndarray:
    """The kernel's matrix buffer, shape (MATS_LEN,): L, E, E2, Q, F1, F2, F3 (4x4 each),
    then B, P, P2 (4x2 each) of the drive, then the same three blocks for the unit force
    phasors (0, 0, 0, 1) and (0, 0, 0, i) on B (``forcer``; zeros otherwise), from which the
    kernel composes the forcer's force.

    Parameters
    ----------
    lmat : ndarray, shape (4, 4)
        Linear part L [1/s].
    step_s : float
        Step h [s].
    scale_rad_s : float
        Frequency used to scale velocities for conditioning (e.g. omega0) [rad/s].
    force : ndarray, complex, shape (4,), optional
        First harmonic of the drive as acceleration: u(t) = Re(force e^{i phi(t)})
        [m/s, m/s^2, ...]; propagated exactly with the linear part. None: no drive.
    drive_omega_rad_s : float
        d phi / dt [rad/s].
    """
    s = np.diag([1.0, 1.0 / scale_rad_s, 1.0, 1.0 / scale_rad_s])
    sinv = np.diag([1.0, scale_rad_s, 1.0, scale_rad_s])
    ly = s @ lmat @ sinv
    e_full, p1, p2, p3 = _phi_functions(ly * step_s)
    e_half, p1h, _, _ = _phi_functions(ly * (0.5 * step_s))

    def back(m):
        return sinv @ m @ s

    def blocks(f):
        bm = np.stack([f.real, -f.imag], axis=1)   # Re(F e^{i phi}) = Re F cos - Im F sin
        by = s @ bm
        return [bm.ravel(), (sinv @ _forced_response(ly, by, drive_omega_rad_s, step_s)).ravel(),
                (sinv @ _forced_response(ly, by, drive_omega_rad_s, 0.5 * step_s)).ravel()]

    force = np.zeros(4, dtype=complex) if force is None else np.asarray(force, dtype=complex)
    if forcer:
        unit = [*blocks(np.array([0, 0, 0, 1], dtype=complex)), *blocks(np.array([0, 0, 0, 1j]))]
    else:
        unit = [np.zeros(8)] * 6
    mats = np.concatenate([
        np.stack([
            lmat,
            back(e_full),
            back(e_half),
            back(0.5 * step_s * p1h),
            back(step_s * (p1 - 3.0 * p2 + 4.0 * p3)),
            back(step_s * (p2 - 2.0 * p3)),
            back(step_s * (4.0 * p3 - p2)),
        ]).ravel(),
        *blocks(force),
        *unit,
    ])
    return np.ascontiguousarray(mats)


def unpack(mats: np.ndarray):
    """(L, E, E2, Q, F1, F2, F3, B, P, P2) views of a matrix buffer."""
    square = mats[:7 * 16].reshape(7, 4, 4)
    blocks = mats[7 * 16:7 * 16 + 24].reshape(3, 4, 2)
    return (*square, *blocks)


def reference_run(x, t_s, step_s, drive_omega_rad_s, phase_rad, omega_rad_s, omega_dot_rad_s2,
                  coeffs: ModalCoefficients, electrodes: np.ndarray, mats: np.ndarray,
                  nsteps: int, translation_m=None):
    """Pure-NumPy twin of the C kernel's stepping (no demodulator): the test oracle; ``translation_m``
    (d1, d2) [m] a constant translation of the ring on its support.

    Returns the array of states after each step, shape (nsteps, 4), and the final phase.
    """
    lmat, e_full, e_half, q, f1, f2, f3, bmat, pf, pf2 = unpack(mats)
    x = np.array(x, dtype=np.float64)
    out = np.empty((nsteps, 4))
    dphi_half = 0.5 * drive_omega_rad_s * step_s
    two_pi = 2.0 * math.pi
    # the drive reference by renormalised rotation, as the kernel does it
    cr, sr = math.cos(dphi_half), math.sin(dphi_half)
    c0, s0 = math.cos(phase_rad), math.sin(phase_rad)

    def n_of(state, c, s, om):
        f, _ = rhs(state, (c, s), om, omega_dot_rad_s2, coeffs, electrodes, translation_m)
        return f - lmat @ state - bmat @ (c, s)

    for k in range(nsteps):
        t = t_s + k * step_s
        om0 = omega_rad_s + omega_dot_rad_s2 * (t - t_s)
        omh = om0 + omega_dot_rad_s2 * 0.5 * step_s
        om1 = om0 + omega_dot_rad_s2 * step_s
        ch, sh = c0 * cr - s0 * sr, s0 * cr + c0 * sr
        c1, s1 = ch * cr - sh * sr, sh * cr + ch * sr
        norm = 0.5 * (3.0 - (c1 * c1 + s1 * s1))
        c1, s1 = c1 * norm, s1 * norm
        next_phase = phase_rad + 2.0 * dphi_half
        if next_phase >= two_pi:
            next_phase -= two_pi
        nx = n_of(x, c0, s0, om0)
        e2x = e_half @ x + pf2 @ (c0, s0)
        a = e2x + q @ nx
        na = n_of(a, ch, sh, omh)
        b = e2x + q @ na
        nb = n_of(b, ch, sh, omh)
        c = e_half @ a + pf2 @ (ch, sh) + q @ (2.0 * nb - nx)
        nc = n_of(c, c1, s1, om1)
        x = e_full @ x + pf @ (c0, s0) + f1 @ nx + 2.0 * (f2 @ (na + nb)) + f3 @ nc
        out[k] = x
        phase_rad = next_phase
        c0, s0 = c1, s1
    return out, phase_rad
