"""Vibration (IEEE Std 1431): rectification and the scale factor's change under a sine, against the layer's
g^2 term and the sense mode's closed form (:meth:`.sense_modes.SenseMode.vibration_scale_factor_change`)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ....physics.settings import AXES, AXIS_INDEX
from ..harness import (
    AXIS_NAMES,
    GRAVITY,
    SCALE_FACTOR_RATE_FRACTION,
    Durations,
    G,
    Row,
    TestResult,
    bias_free,
    designs,
    window,
)


def vibration(config, d: Durations, progress=None) -> TestResult:
    title = 'Vibration: rectification'
    fs = config.range_rad_s
    w = SCALE_FACTOR_RATE_FRACTION * fs
    a = d.vibration_m_s2
    method = (f'Carrier fidelity. A sine of {a:g} m/s^2 ({a / G:.3g} g) at {d.vibration_hz:g} Hz added to 1 g along '
              f'each body axis in turn, at zero rate and at {w:.4g} rad/s about every axis, each against the same '
              f'run without vibration (the same seed), averaged over {d.average_s:g} s after settling. Rectification: '
              'the bias change over the vibration\'s mean square a^2 / 2 (rad/s per (m/s^2)^2, IEEE Std 1431\'s '
              'g^2 term under vibration); the scale factor\'s change: the change of (out(rate) - out(0)) / rate.')
    carrier = dataclasses.replace(config, fidelity='carrier')
    omega = np.array([w, w, w])

    def runs(vib):
        c = carrier if vib is None else dataclasses.replace(carrier, vibration=vib)
        zero = window(c, (0.0, 0.0, 0.0), d.average_s, 'vibration test')
        rate = window(c, omega, d.average_s, 'vibration test')
        return zero, rate

    ref0, refw = runs(None)
    rows, fig = [], {'bias': {}, 'sf': {}, 'bias_expected': {}, 'sf_expected': {}}
    by_axis = designs(config)
    axes = list(config.axes)
    for j, inp in enumerate(AXIS_NAMES):
        amp = np.array(AXES[inp]) * a
        vib = dataclasses.replace(carrier.vibration, sine_hz=(d.vibration_hz,), sine_amplitude_m_s2=tuple(amp),
                                  random_psd_m2_s4_hz=(0.0, 0.0, 0.0))
        z, r = runs(vib)
        if progress is not None:
            progress(j + 1, 3)
        for i, ax in enumerate(axes):
            cfg = config.for_axis(ax)
            k = AXIS_INDEX[ax]
            dbias = z[i] - ref0[i]
            dsf = ((r[i] - z[i]) - (refw[i] - ref0[i])) / (refw[i] - ref0[i]).mean()
            problem = bias_free(cfg)
            g2 = cfg.acceleration.g2_sensitivity_rad_s_per_m2_s4[3 * k + j]
            mean_square = 0.5 * a * a
            rect = float(dbias.mean() / mean_square)
            rows.append(Row('vibration_rectification', f'{ax}{inp}', rect, g2 if problem is None else None,
                            'rad/s/(m/s^2)^2', float(dbias.std() / math.sqrt(len(dbias)) / mean_square),
                            f'bias change {dbias.mean():.3g} rad/s; expected: acceleration.g2_sensitivity (the layer '
                            'takes the vibration\'s mean square), the physics none at zero rate' if problem is None
                            else problem))
            expected, reason = cfg.loops.sense.vibration_scale_factor_change(by_axis[ax], GRAVITY, amp, d.vibration_hz)
            rows.append(Row('vibration_scale_factor_change', f'{ax}{inp}', float(dsf.mean()), expected, '-',
                            float(dsf.std() / math.sqrt(len(dsf))), reason))
            fig['bias'][(ax, inp)] = float(dbias.mean())
            fig['bias_expected'][(ax, inp)] = None if problem is not None else g2 * mean_square
            fig['sf'][(ax, inp)] = float(dsf.mean())
            fig['sf_expected'][(ax, inp)] = expected
    fig.update({'axes': axes, 'hz': d.vibration_hz, 'amplitude': a})
    return TestResult('vibration', title, method, rows, fig)
