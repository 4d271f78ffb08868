"""Sense modes: how each ring's rate is read (parameter ``sense.mode``; docs/model.md sections 4, 9, 11).

Every mode is one module of this package, holding its class, and one case in the kernel (``sense_ops`` in
kernel/rg_controller.c), matched by its ``name`` (:mod:`..modes`); the package finds its modes, so no list
here names them (each module's docstring says what its mode is). A mode says what it needs of the
configuration, which electrodes it drives, how it fills and starts the controller, its rate estimate from
the demodulated samples, and what the tools need to know of it: its rate response H(f) and bandwidth, its
settle time, its noise (one sample's variance, a mean's, the Allan variance), its saturation rule and
message, and the physics' share of its scale factor (:class:`.base.SenseMode`).

:data:`SENSE_MODES` maps parameter values to instances; :func:`rate_response` and :func:`ideal_output`
give the configured sensor's response to any input rate. Units: SI.
"""
from __future__ import annotations

import importlib
import math
import pathlib

import numpy as np

from ... import kernel
from ..modes import registry
from .base import PAD_MIN_SAMPLES, SETTLE_PAD_TIME_CONSTANTS, SenseMode

__all__ = ['SENSE_MODES', 'SenseMode', 'ideal_output', 'rate_response']


def _discovered() -> list:
    """One instance of every named :class:`SenseMode` class defined in this package's modules (a new mode is
    a new module here and its kernel case: nothing else lists it), in the kernel's enum order."""
    found = {}
    # (the package's modules by their files: pkgutil's scan costs a millisecond of every start)
    for name in sorted(path.stem for path in pathlib.Path(__file__).parent.glob('*.py') if path.stem != '__init__'):
        module = importlib.import_module(f'{__name__}.{name}')
        for value in vars(module).values():
            if isinstance(value, type) and issubclass(value, SenseMode) and value.__module__ == module.__name__ \
                    and value.name:
                found[value.name] = value()
    return sorted(found.values(), key=lambda mode: kernel.SENSE_MODES.get(mode.name, math.inf))


SENSE_MODES = registry(_discovered(), kernel.SENSE_MODES, 'sense')
"""``sense.mode`` -> the mode; every name is also a case of the kernel's (kernel.SENSE_MODES)."""


# ---- the configured sensor's response ---------------------------------------------------------------

def rate_response(design, freqs_hz) -> np.ndarray:
    """H(j 2 pi f) of ring ``design``'s rate output to its input rate at ``freqs_hz`` (n,), complex: its sense
    mode's response with the output decimator's boxcar (the part's digital low-pass not included)."""
    return design.sense.rate_response(design, freqs_hz, 1.0 / design.config.output_rate_hz)


def ideal_output(design, true_rate_rad_s, start_rad_s: float | None = None) -> np.ndarray:
    """What a noise-free sensor with ring ``design``'s response reads for the true rate about its axis
    ``true_rate_rad_s`` (n,) [rad/s], sampled at the output rate: the series through :func:`rate_response`
    (by FFT), the ideal sensor settled before the record on ``start_rad_s``, the rate one output interval
    before the first sample (a sensor's start: the first sample falls an interval after it), or on the first
    value where it is None (held there SETTLE_PAD_TIME_CONSTANTS or PAD_MIN_SAMPLES; the record's
    continuation after it is its point reflection). Shape (n,)."""
    x = np.asarray(true_rate_rad_s, dtype=float)
    n = len(x)
    if n == 0:
        return x.copy()
    x0 = x[0] if start_rad_s is None else float(start_rad_s)
    rate_hz = design.config.output_rate_hz
    bandwidth = design.sense.bandwidth_hz(design)
    pad = int(math.ceil(SETTLE_PAD_TIME_CONSTANTS * rate_hz / (2.0 * math.pi * bandwidth))) if bandwidth > 0 else n
    pad = max(pad, PAD_MIN_SAMPLES)
    total = 1 << int(math.ceil(math.log2(n + 2 * pad)))
    # ahead of the record: settled on the start value; past its end: its point reflection about its last
    # sample (value and slope continuous, so the band limit rings nowhere near the record's end)
    padded = np.pad(np.concatenate([np.full(pad, x0), x]), (0, total - n - pad), mode='reflect', reflect_type='odd')
    f = np.fft.rfftfreq(total, 1.0 / rate_hz)
    y = np.fft.irfft(np.fft.rfft(padded) * rate_response(design, f), total)
    return y[pad:pad + n]
