"""Body-rate profiles: the true angular velocity fed to the sensor.

A profile maps time [s] to the body angular velocity (x, y, z) [rad/s]. Specifications
(``ringgyro_sim --profile``):

- ``const:W``                   W rad/s about z
- ``sine:AMP:FREQ_HZ[:OFFSET]`` OFFSET + AMP sin(2 pi FREQ_HZ t) rad/s about z
- ``step:T:W``                  0 before T seconds, W rad/s about z from T on
- ``demo``                      the built-in default of ``scripts/run``: slow manoeuvres on
  all three axes (z: 0.5 + 0.3 sin(2 pi 0.1 t), x: 0.2 sin(2 pi 0.05 t),
  y: +0.3 / -0.3 rad/s, switching every 4 s)
- a CSV file with columns ``t,wx,wy,wz[,ax,ay,az][,temperature_k]`` (s, rad/s, m/s^2, K; one header
  line optional), linearly interpolated and held at its ends; at most MAX_PROFILE_BYTES. Its reader is
  :mod:`ringgyro_ros.formats.csv_profiles`, whose ``parse_profile`` takes every specification (it hands
  the built-in ones to this module's); this module reads no file.

Every profile follows the node's input rules: finite rates within the limits of
:data:`.quantities.RATE` on
every axis at every time (a sine's offset plus its amplitude; every CSV value), checked when
the specification is parsed.
"""
from __future__ import annotations

import math
import pathlib

import numpy as np

from ..errors import ProfileError
from .inputs import RateFunction
from .quantities import RATE

MAX_PROFILE_BYTES = 64 * 1024 * 1024
"""Largest CSV profile read [bytes]: about 1.5 million rows (4 hours at 100 Hz)."""
ANALYTIC_KINDS = ('const', 'sine', 'step', 'demo')
"""The built-in profiles' names (the specification's part before the first ``:``), as parsed below."""
MAX_DURATION_S = 2.0**22
"""Longest run of a profile [s] (48.5 days: ``ringgyro_sim --duration``, a Monte Carlo workload's
``duration_s``): up to it a float64 time in seconds resolves 1 ns (2^-30 s)."""


class Profile:
    """Callable profile: ``profile(t_s) -> ndarray (3,)`` [rad/s]; ``profile.at`` is its vectorised
    :class:`.inputs.RateFunction` (``profile.at(t) -> (3, len(t))``, with the profile's jumps and, for a
    CSV, its rows as knots). ``fn`` must accept arrays (NumPy ufuncs)."""

    def __init__(self, fn, description: str, jumps=None, knots=None):
        self._fn = fn
        self.description = description
        self.at = RateFunction(fn, jumps=jumps, knots=knots)

    def __call__(self, t_s: float) -> np.ndarray:
        return np.asarray(self._fn(float(t_s)), dtype=float).reshape(3)


def _numbers(spec: str, parts, count_min: int, count_max: int):
    if not count_min <= len(parts) <= count_max:
        msg = f'profile {spec!r}: expected {count_min} to {count_max} numbers after the kind'
        raise ProfileError(msg)
    try:
        values = [float(p) for p in parts]
    except ValueError:
        msg = f'profile {spec!r}: not a number in {":".join(parts)!r}'
        raise ProfileError(msg) from None
    if not all(math.isfinite(v) for v in values):
        msg = f'profile {spec!r}: values must be finite'
        raise ProfileError(msg)
    return values


def _check_peak(spec: str, peak_rad_s: float) -> None:
    if RATE.worst((peak_rad_s,)) is not None:
        msg = (f'profile {spec!r} reaches {peak_rad_s:g} rad/s; input rates beyond {RATE.range_text} '
               'are refused (non-physical), as the node refuses them')
        raise ProfileError(msg)


def parse_profile(spec: str) -> Profile:
    """Parse a profile specification (module docstring); raise ProfileError if invalid."""
    kind, _, rest = spec.partition(':')
    parts = rest.split(':') if rest else []
    if kind == 'const':
        (w,) = _numbers(spec, parts, 1, 1)
        _check_peak(spec, abs(w))
        return Profile(lambda t: (0.0, 0.0, w), f'constant {w:g} rad/s about z')
    if kind == 'sine':
        values = _numbers(spec, parts, 2, 3)
        amp, freq = values[0], values[1]
        offset = values[2] if len(values) == 3 else 0.0
        if freq < 0.0:
            msg = f'profile {spec!r}: frequency must be >= 0 Hz'
            raise ProfileError(msg)
        _check_peak(spec, abs(offset) + abs(amp))
        return Profile(lambda t: (0.0, 0.0, offset + amp * np.sin(2.0 * math.pi * freq * t)),
                       f'{offset:g} + {amp:g} sin(2 pi {freq:g} Hz t) rad/s about z')
    if kind == 'demo' and not parts:
        return Profile(_demo, 'built-in demo manoeuvre on x, y, z', jumps=_demo_jumps)
    if kind == 'step':
        t_step, w = _numbers(spec, parts, 2, 2)
        _check_peak(spec, abs(w))
        return Profile(lambda t: (0.0, 0.0, np.where(t >= t_step, w, 0.0)), f'step to {w:g} rad/s at {t_step:g} s',
                       jumps=lambda t0, t1: [t_step] if t0 < t_step <= t1 else [])
    path = pathlib.Path(spec)
    if path.suffix.lower() == '.csv' or path.exists():
        msg = (f'profile {spec!r} is a file: CSV profiles are read by '
               'ringgyro_ros.formats.csv_profiles.parse_profile (docs/inputs.md)')
        raise ProfileError(msg)
    msg = f'unknown profile {spec!r}: use const:W, sine:AMP:FREQ_HZ[:OFFSET], step:T:W, demo or a CSV file'
    raise ProfileError(msg)


DEMO_SWITCH_S = 4.0
"""The demo's y rate switches sign every this many seconds."""


def _demo(t):
    return (0.2 * np.sin(2.0 * math.pi * 0.05 * t),
            np.where(np.floor_divide(t, DEMO_SWITCH_S) % 2 == 0, 0.3, -0.3),
            0.5 + 0.3 * np.sin(2.0 * math.pi * 0.1 * t))


def _demo_jumps(t0_s: float, t1_s: float):
    """The demo's switching times in (t0, t1] [s]."""
    k = np.arange(math.floor(t0_s / DEMO_SWITCH_S) + 1, math.floor(t1_s / DEMO_SWITCH_S) + 1)
    return k * DEMO_SWITCH_S
