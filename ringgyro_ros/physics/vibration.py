"""Vibration added to the specific force (parameters ``vibration.*``; docs/model.md section 13).

Sines: x, y, z amplitudes per frequency, A sin(2 pi f t). Random: a band-limited Gaussian vibration of
one-sided PSD S per axis over [f_lo, f_hi], synthesised once per sensor as a periodic time series:
lines every 1 / RANDOM_PERIOD_S Hz across the band, each of amplitude sqrt(2 S df) and a random phase
from the seed's own stream, summed by one inverse FFT on a grid of RANDOM_POINTS_PER_TOP points per
period of f_hi and read back linearly (the breakpoints are that grid, so the input is exactly that
series). Its PSD is S in the band and 0 outside, its variance S (f_hi - f_lo); it repeats every
RANDOM_PERIOD_S. No ROS imports.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import noise
from .inputs import BodyInput

SINE_POINTS_PER_PERIOD = 64
"""Breakpoints per period of the fastest sine (linear between them: the sine within 0.12 % of its amplitude)."""
RANDOM_POINTS_PER_TOP = 32
"""Grid points per period of the random band's top frequency."""
RANDOM_PERIOD_S = 8.0
"""The random vibration's series repeats after this long [s] (its lines are 1/8 Hz apart)."""


class Vibration:
    """The configured vibration of one sensor: :meth:`value` at any time, :meth:`added` to an input.

    Parameters
    ----------
    config : VibrationConfig
    seed : int
        The sensor's noise seed (the random vibration's phases are its own stream of it).
    """

    def __init__(self, config, seed: int):
        self.config = config
        self._sines = config.sines
        self._series = None
        steps = [1.0 / (SINE_POINTS_PER_PERIOD * f) for f, _ in self._sines]
        if config.random_on:
            lo, hi = config.random_band_hz
            self._fs = RANDOM_POINTS_PER_TOP * hi
            n = int(round(RANDOM_PERIOD_S * self._fs))
            freqs = np.fft.rfftfreq(n, 1.0 / self._fs)
            band = (freqs >= lo) & (freqs <= hi)
            df = 1.0 / RANDOM_PERIOD_S
            rng = np.random.default_rng(noise.stream(seed, 'z', noise.STREAM_VIBRATION))
            series = np.zeros((n + 1, 3))
            for k, psd in enumerate(config.random_psd_m2_s4_hz):
                phase = rng.uniform(0.0, 2.0 * math.pi, band.sum())
                if psd <= 0.0:
                    continue
                spectrum = np.zeros(len(freqs), dtype=complex)
                # a line of amplitude A at f is (A / 2) n in the n-point spectrum (the series' sum of cosines)
                spectrum[band] = math.sqrt(2.0 * psd * df) * 0.5 * n * np.exp(1j * phase)
                series[:n, k] = np.fft.irfft(spectrum, n)
            series[n] = series[0]
            self._series = series
            self._period_n = n
            steps.append(1.0 / self._fs)
        self.step_s = min(steps) if steps else math.inf
        """The breakpoint spacing the vibration needs [s]."""

    def value(self, t_s) -> np.ndarray:
        """The vibration at times ``t_s`` (n,) [s]: (n, 3) [m/s^2]."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = np.zeros((len(t), 3))
        for f, amp in self._sines:
            out += np.sin(2.0 * math.pi * f * t)[:, None] * amp[None, :]
        if self._series is not None:
            pos = np.mod(t * self._fs, self._period_n)
            j = np.minimum(np.floor(pos).astype(np.int64), self._period_n - 1)
            frac = (pos - j)[:, None]
            out += self._series[j] * (1.0 - frac) + self._series[j + 1] * frac
        return out

    def added(self, body: BodyInput, t0_s: float, t1_s: float) -> BodyInput:
        """``body`` (with its specific force) with the vibration added, on breakpoints at least every
        :attr:`step_s` of a grid fixed in time, in (t0, t1] (and t0 if ``body`` starts there)."""
        first = math.floor(t0_s / self.step_s) + 1
        last = math.floor(t1_s / self.step_s)
        grid = np.arange(first, last + 1) * self.step_s
        grid = grid[(grid > t0_s) & (grid < t1_s) & ~np.isin(grid, body.t_s)]
        merged = body.merged(grid)
        return dataclasses.replace(merged, f_m_s2=merged.f_m_s2 + self.value(merged.t_s))
