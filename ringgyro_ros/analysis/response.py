"""The sensor's response to input rate: frequency response (Bode) and scale-factor linearity.

Measured by simulation of the configured sensor (noise off: these are transfer figures), with
the sense mode's analytic response beside them. No ROS imports.

Open loop (matched modes), the sense envelope is a first-order system with the pole
p = -1/(n G) = lambda + i Delta (docs/model.md section 9) and the estimator scales by its DC gain,
so H(j w) = Re-projection of p / (p + j w); for Delta = 0: H = lambda / (lambda + j w), the
-3 dB bandwidth lambda / (2 pi) = zeta w0 / (2 pi) (3.9 Hz at the defaults) and the group delay
1 / lambda at low frequency. The output decimator (the mean over an output interval T) adds
sinc(f T) e^{-j w T / 2}. Each sense mode gives its own (``SenseMode.rate_response``).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

SETTLE_TIME_CONSTANTS = 12.0
"""Each frequency's run discards this many sense time constants before it measures."""


def _sensor(config, omega0=(0.0, 0.0, 0.0)):
    from ..physics.sensor import GyroSensor

    quiet = dataclasses.replace(config, axes=('z',), noise=dataclasses.replace(config.noise, enabled=False),
                                start_steady_state=True)
    return GyroSensor(quiet, omega0)


def analytic_response(config, freqs_hz) -> np.ndarray:
    """The analytic response of the configured sense mode (its ``rate_response``: the open-loop pole, the
    sampled rebalance loop, ...) with the output decimator's boxcar; complex, shape (n,)."""
    from ..physics import sense_modes

    return sense_modes.rate_response(_sensor(config).designs[0], freqs_hz)


def analytic_bandwidth_hz(config) -> float:
    """The analytic -3 dB frequency of the configured sense mode alone (no decimator) [Hz]: lambda / (2 pi)
    open loop with matched modes (the boxcar lowers it by 0.05 % at 200 Hz output), the discrete loop's under
    force-to-rebalance."""
    ring = _sensor(config).designs[0]
    return ring.sense.bandwidth_hz(ring)


def measured_response(config, freqs_hz, amplitude_rad_s: float = 0.1, periods: int = 4):
    """H(j 2 pi f) measured: a sine of ``amplitude_rad_s`` about z, the output's first harmonic
    fitted over ``periods`` whole periods after the transient. Returns complex (n,)."""
    out = []
    for f in np.asarray(freqs_hz, dtype=float):
        sensor = _sensor(config)
        ring = sensor.designs[0]
        settle = SETTLE_TIME_CONSTANTS / ring.sense_pole().real
        t_end = settle + periods / f
        w = 2.0 * math.pi * f

        def rate_fn(t, w=w):
            t = np.asarray(t, dtype=float)
            zero = np.zeros_like(t)
            return np.array([zero, zero, amplitude_rad_s * np.sin(w * t)])

        times, blocks = sensor.advance_blocks(t_end, rate_fn(np.array([t_end]))[:, 0], rate_fn=rate_fn)
        keep = times > settle
        t, y = times[keep], blocks[0].estimated_rate_rad_s[keep]
        # y = Re(H A e^{i w t}) / ... fitted: y = c cos + s sin with the input A sin(w t)
        basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
        coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
        out.append(complex(coef[0], coef[1]) / amplitude_rad_s)   # A sin -> |H| sin(wt + arg H)
    return np.array(out)


def bandwidth_hz(freqs_hz, response, dc_gain: float = 1.0) -> float:
    """The frequency where |H| falls 3 dB below ``dc_gain`` (the estimator's, 1 by design), by
    log-log interpolation [Hz] (NaN if not crossed)."""
    f = np.asarray(freqs_hz, dtype=float)
    g = np.abs(np.asarray(response)) / dc_gain
    below = np.flatnonzero(g < 1.0 / math.sqrt(2.0))
    if not len(below) or below[0] == 0:
        return math.nan
    i = below[0]
    x0, x1 = math.log(f[i - 1]), math.log(f[i])
    y0, y1 = math.log(g[i - 1]), math.log(g[i])
    target = math.log(1.0 / math.sqrt(2.0))
    return math.exp(x0 + (target - y0) * (x1 - x0) / (y1 - y0))


def group_delay_s(freqs_hz, response) -> np.ndarray:
    """-d(arg H)/d(w) by finite differences [s], shape (n,)."""
    w = 2.0 * math.pi * np.asarray(freqs_hz, dtype=float)
    return -np.gradient(np.unwrap(np.angle(response)), w)


def linearity(config, rates_rad_s, settle_time_constants: float = 12.0, average_s: float = 0.2) -> np.ndarray:
    """Scale-factor error est/true - 1 at constant rates (started on the steady orbit at each rate,
    averaged over ``average_s`` after settling), shape (n,)."""
    out = []
    for r in np.asarray(rates_rad_s, dtype=float):
        sensor = _sensor(config, (0.0, 0.0, r))
        ring = sensor.designs[0]
        settle = settle_time_constants / ring.sense_pole().real
        times, blocks = sensor.advance_blocks(settle + average_s, (0.0, 0.0, r))
        est = blocks[0].estimated_rate_rad_s[times > settle]
        out.append(float(np.mean(est)) / r - 1.0 if r != 0.0 else float(np.mean(est)))
    return np.array(out)
