"""Closed-loop operation: drive PLL and AGC, force-to-rebalance sensing (docs/model.md section 11).

The loops themselves run in the C kernel (``rg_ctrl_update`` in kernel/rg_controller.c), once per
control interval T (an integer number of drive cycles, about :data:`CONTROL_RATE_HZ`), on the mean
complex envelopes a, b of the drive and sense coordinates over the interval, with a zero-order hold on
their outputs; the modes (:mod:`.drive_modes`, :mod:`.sense_modes`) set them up. This module holds
their constants and analytic model:

* every loop sees the same reduced plant, a first-order lag at the envelope's decay rate
  lambda = c / (2 m0) [1/s]: for the PLL the phase error eps of the pickoff against the drive
  force, d eps/dt = -lambda eps + (w_r - w_d); for the AGC the relative amplitude error; for
  force-to-rebalance e = -(b / a) / (g1 / (2 m0)) [rad], de/dt = -lambda e + (Omega - r);
* each controller is a PI whose zero cancels that lag (Ki = lambda Kp), so the continuous loop is
  the first-order low-pass Kp / (s + Kp); Kp is then tuned on the exact discrete model (sampled
  plant, mean over the interval, one interval of delay, zero-order hold: :func:`loop_response`)
  so that the closed loop is 3 dB down exactly at the requested bandwidth.

Units: SI; rates and frequencies in rad/s unless a name ends in ``_hz``.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import ConfigError

CONTROL_RATE_HZ = 2000.0
"""Target rate of the loops' updates [Hz]; the interval is the nearest whole number of drive
cycles (19 cycles, 2046 Hz, for the default ring). It sets the envelope fidelity's step with the
loops closed (about 460x real time per ring, against 3500x open loop)."""

PLL_RANGE_FRACTION = 0.02
"""The PLL holds the drive within this fraction of its centre frequency."""
LOCK_PHASE_RAD = 1e-3
LOCK_AMPLITUDE_FRACTION = 1e-3
LOCK_HOLD_S = 0.02
LOCK_NOISE_MARGIN = 6.0
"""With readout noise the lock thresholds rise to this many standard deviations of the low-passed
errors (a single interval's phase scatters by s_x / (sqrt(T) |a|))."""
"""Lock: phase error below LOCK_PHASE_RAD and amplitude within LOCK_AMPLITUDE_FRACTION of the set
point, for LOCK_HOLD_S without a break."""
DRIVE_LOOP_DAMPING = 1.0
"""Damping ratio of the PLL's and the AGC's closed-loop poles (critically damped)."""


def ticks_per_interval(drive_omega_rad_s: float) -> int:
    """Drive cycles per control interval: the whole number nearest f_d / CONTROL_RATE_HZ (>= 1)."""
    return max(1, round(drive_omega_rad_s / (2.0 * math.pi * CONTROL_RATE_HZ)))


# ---- the analytic loop model -------------------------------------------------------------------

def _blocks(lam: float, interval_s: float):
    """Sampled first-order lag over one interval: (phi, gamma, alpha, beta) with
    e(T) = phi e(0) + gamma w and mean(e) = alpha e(0) + beta w for a constant input w."""
    lt = lam * interval_s
    phi = math.exp(-lt)
    gamma = -math.expm1(-lt) / lam if lam > 0.0 else interval_s
    alpha = gamma / interval_s
    beta = (interval_s - gamma) / (lam * interval_s) if lam > 0.0 else 0.5 * interval_s
    return phi, gamma, alpha, beta


def _held_command(f_hz, lam: float, interval_s: float, kp: float, ki: float, measurement: bool) -> np.ndarray:
    """R(f): the command per interval for an input e^{i w t} (rate, or ``measurement`` noise
    e^{i w k T} added to the interval's mean of e), from the sampled loop (see loop_response)."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    w = 2.0 * math.pi * f
    t = interval_s
    phi, gamma, alpha, beta = _blocks(lam, t)
    z = np.exp(1j * w * t)
    if measurement:
        j, m = np.zeros_like(z), np.ones_like(z)
    else:
        s = 1j * w
        j = (z - math.exp(-lam * t)) / (lam + s)
        # (z - 1) / s -> T at DC (a constant rate: the loop's DC gain)
        held = np.where(w == 0.0, t, (z - 1.0) / np.where(w == 0.0, 1.0, s))
        m = (held - (-math.expm1(-lam * t) / lam if lam > 0 else t)) / ((lam + s) * t)
    # unknowns E, I, R (e_k = E z^k, ...):  z E = phi E - gamma R + j
    #   z I = I + ki t ebar,  z R = z I + kp ebar,  ebar = alpha E - beta R + m
    a = ((z - phi, 0.0, gamma), (-ki * t * alpha, z - 1.0, ki * t * beta), (-kp * alpha, -z, z + kp * beta))
    b = (j, ki * t * m, kp * m)
    return _third_unknown(a, b)


def _third_unknown(a, b):
    """The third unknown of the 3x3 systems a x = b (entries scalars or arrays), by Cramer's rule."""
    def det(r0, r1, r2):
        return (r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
                + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0]))

    return det(*((row[0], row[1], bi) for row, bi in zip(a, b))) / det(*a)


def _response_magnitude(f_hz: float, lam: float, interval_s: float, kp: float, ki: float) -> float:
    """|loop_response| at one frequency, without a decimator, in scalar complex arithmetic (the same
    sampled loop as :func:`_held_command`, solved by Cramer's rule: the design's bisection calls it
    hundreds of times)."""
    w = 2.0 * math.pi * f_hz
    t = interval_s
    phi, gamma, alpha, beta = _blocks(lam, t)
    z = complex(math.cos(w * t), math.sin(w * t))
    s = 1j * w
    j = (z - math.exp(-lam * t)) / (lam + s)
    m = ((z - 1.0) / s - (-math.expm1(-lam * t) / lam if lam > 0 else t)) / ((lam + s) * t)
    a = ((z - phi, 0.0, gamma), (-ki * t * alpha, z - 1.0, ki * t * beta), (-kp * alpha, -z, z + kp * beta))
    r = _third_unknown(a, (j, ki * t * m, kp * m))
    hold = math.sin(math.pi * f_hz * t) / (math.pi * f_hz * t) if f_hz * t != 0.0 else 1.0
    return abs(r) * abs(hold)


def _hold_and_boxcar(f, interval_s: float, output_interval_s: float) -> np.ndarray:
    s = 2j * math.pi * f
    out = np.sinc(f * interval_s) * np.exp(-0.5 * s * interval_s)
    if output_interval_s > 0.0:
        out = out * np.sinc(f * output_interval_s) * np.exp(-0.5 * s * output_interval_s)
    return out


def loop_response(f_hz, lam: float, interval_s: float, kp: float, ki: float, output_interval_s: float = 0.0):
    """Closed-loop response r / Omega of a loop of this module at frequencies ``f_hz`` (n,), complex.

    The plant de/dt = -lam e + (Omega - r) is sampled exactly over each control interval T for a
    sinusoidal Omega; the controller sees mean(e) over the interval and its PI output
    (I += ki T mean(e), r = I + kp mean(e)) is held over the next one. The result is the
    fundamental of the held r relative to Omega, times the output decimator's boxcar over
    ``output_interval_s`` (0: none), referred to the sample's time.
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    return _held_command(f, lam, interval_s, kp, ki, False) * _hold_and_boxcar(f, interval_s, output_interval_s)


@functools.lru_cache(maxsize=256)
def sample_variance(arw_rad_s: float, e_noise_sd_rad: float, lam: float, interval_s: float, kp: float, ki: float,
                    output_interval_s: float) -> float:
    """Variance of one output sample of a rebalance loop's rate [(rad/s)^2].

    ``arw_rad_s``: white rate-equivalent noise N at the plant's input (the Brownian force), two-sided
    PSD N^2, seen through :func:`loop_response`; ``e_noise_sd_rad``: white noise of the interval's
    measured e (the readout), standard deviation per interval, seen through the loop's response
    to it (PSD sd^2 T, periodic in the interval rate). Integrated numerically over frequency up to
    400 output rates (what the boxcar passes beyond is below 3e-4 of the total).
    """
    t_o = output_interval_s
    df = 0.05 / t_o
    f = (np.arange(int(400.0 / (t_o * df))) + 0.5) * df
    hold = _hold_and_boxcar(f, interval_s, t_o)
    power = np.zeros_like(f)
    if arw_rad_s > 0.0:
        power += arw_rad_s ** 2 * np.abs(_held_command(f, lam, interval_s, kp, ki, False) * hold) ** 2
    if e_noise_sd_rad > 0.0:
        power += e_noise_sd_rad ** 2 * interval_s * np.abs(_held_command(f, lam, interval_s, kp, ki, True) * hold) ** 2
    return 2.0 * float(np.sum(power)) * df


def closed_loop_poles(lam: float, interval_s: float, kp: float, ki: float) -> np.ndarray:
    """Eigenvalues of the discrete loop (state e, I, r per interval); stable when all |z| < 1."""
    t = interval_s
    phi, gamma, alpha, beta = _blocks(lam, t)
    g = ki * t + kp
    a = np.array([[phi, 0.0, -gamma],
                  [ki * t * alpha, 1.0, -ki * t * beta],
                  [g * alpha, 1.0, -g * beta]])
    if ki == 0.0:
        a = a[np.ix_([0, 2], [0, 2])]       # no integral action (an undamped ring): I is not a state
    return np.linalg.eigvals(a)


def phase_margin_deg(lam: float, interval_s: float, kp: float, ki: float) -> float:
    """Phase margin of the discrete loop [deg]: 180 + arg L at the frequency where |L| = 1, with
    L(z) = (ki T / (z - 1) + kp / z) (alpha gamma / (z - phi) + beta) the loop gain opened at r."""
    t = interval_s
    phi, gamma, alpha, beta = _blocks(lam, t)

    def gain(om):
        z = complex(math.cos(om * t), math.sin(om * t))
        return (ki * t / (z - 1.0) + kp / z) * (alpha * gamma / (z - phi) + beta)

    lo, hi = 1e-3, math.pi / t
    if abs(gain(hi)) > 1.0:
        return 0.0
    for _ in range(100):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if abs(gain(mid)) > 1.0 else (lo, mid)
    return 180.0 + math.degrees(np.angle(gain(hi)))


DESIGN_BISECTIONS = 80
"""Halvings of kp's bracket [1e-3, 5] x 2 pi bandwidth in the design (on a log scale: far below 1e-15
relative at the end)."""


def _integral_gain(kp: float, lam: float, zeta: float | None, interval_s: float) -> float:
    """ki for kp: zeta None puts the controller's zero kp / (kp + ki T) on the sampled lag's pole
    e^{-lam T} exactly (ki = kp (e^{lam T} - 1) / T, lam kp as T -> 0); else the damping zeta."""
    if zeta is None:
        return kp * math.expm1(lam * interval_s) / interval_s
    return ((kp + lam) / (2.0 * zeta)) ** 2


@functools.lru_cache(maxsize=256)
def design_pi(bandwidth_hz: float, lam: float, interval_s: float, zeta: float | None = None) -> tuple:
    """(kp [1/s], ki [1/s^2]) of a PI loop around the lag lam, with kp such that the discrete closed
    loop (:func:`loop_response`, no decimator) is 3 dB down at ``bandwidth_hz``.

    ``zeta`` None: the zero cancels the lag (ki = lam kp, exactly so for the sampled lag), the
    closed loop is first order
    kp / (s + kp) (force-to-rebalance: the rate enters where the command does, so its output has
    no trace of the lag). A number: the two closed-loop poles get this damping ratio,
    ki = ((kp + lam) / (2 zeta))^2, so that a disturbance of the plant's own state dies out with the
    loop rather than with the lag (the PLL's phase, the AGC's amplitude); where the lag is too fast
    for that (lam / 2 above the bandwidth) the zero cancels it instead.
    """
    target = 1.0 / math.sqrt(2.0)
    wb = 2.0 * math.pi * bandwidth_hz
    lo, hi = 1e-3 * wb, 5.0 * wb
    if zeta is not None and _response_magnitude(bandwidth_hz, lam, interval_s, lo,
                                                _integral_gain(lo, lam, zeta, interval_s)) > target:
        zeta = None        # the lag is faster than the loop: no slow state to speed up, cancel it
    for _ in range(DESIGN_BISECTIONS):
        mid = math.sqrt(lo * hi)
        mag = _response_magnitude(bandwidth_hz, lam, interval_s, mid, _integral_gain(mid, lam, zeta, interval_s))
        lo, hi = (mid, hi) if mag < target else (lo, mid)
    kp = math.sqrt(lo * hi)
    ki = _integral_gain(kp, lam, zeta, interval_s)
    if max(abs(closed_loop_poles(lam, interval_s, kp, ki))) >= 1.0:
        msg = f'no stable loop reaches {bandwidth_hz:g} Hz at the control interval {interval_s:.3g} s'
        raise ConfigError(msg)
    return kp, ki


def minus_3db_hz(response_fn, f_max_hz: float) -> float:
    """Lowest frequency at which ``|response_fn(f)|`` falls to 1/sqrt(2) [Hz] (bisection on a
    log grid up to ``f_max_hz``; nan if it does not)."""
    grid = np.geomspace(0.01, f_max_hz, 400)
    mags = np.abs(response_fn(grid))
    below = np.flatnonzero(mags < 1.0 / math.sqrt(2.0))
    if len(below) == 0 or below[0] == 0:
        return math.nan
    lo, hi = grid[below[0] - 1], grid[below[0]]
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if abs(response_fn([mid])[0]) >= 1.0 / math.sqrt(2.0) else (lo, mid)
    return math.sqrt(lo * hi)
