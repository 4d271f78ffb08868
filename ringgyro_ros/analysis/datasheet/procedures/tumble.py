"""Tumble in gravity (IEEE Std 1431): the g- and g^2-sensitivities, against the configured acceleration layer."""
from __future__ import annotations

import math

import numpy as np

from ....physics.settings import AXES, AXIS_INDEX
from ..harness import AXIS_NAMES, Durations, G, Row, TestResult, bias_free, window


def tumble(config, d: Durations, progress=None) -> TestResult:
    title = 'Tumble in gravity: g- and g^2-sensitivity'
    method = (f'At zero rate, the specific force +g and -g along each body axis in turn and, as a reference, 0 '
              f'(free fall, which a simulation can hold and a laboratory cannot); each position a run from the '
              f'same seed, averaged over {d.average_s:g} s after settling. g-sensitivity of ring i to axis j: '
              '(out(+g e_j) - out(-g e_j)) / 2g; g^2-sensitivity: ((out(+g e_j) + out(-g e_j)) / 2 - out(0)) / g^2 '
              '(IEEE Std 1431\'s acceleration-sensitive drift terms).')
    axes = list(config.axes)
    zero = window(config, (0.0, 0.0, 0.0), d.average_s, 'tumble at 0 g', force=(0.0, 0.0, 0.0))
    plus, minus = {}, {}
    for j, inp in enumerate(AXIS_NAMES):
        e = np.array(AXES[inp]) * G
        plus[inp] = window(config, (0.0, 0.0, 0.0), d.average_s, f'tumble at +g along {inp}', force=e)
        minus[inp] = window(config, (0.0, 0.0, 0.0), d.average_s, f'tumble at -g along {inp}', force=-e)
        if progress is not None:
            progress(j + 1, 3)
    rows = []
    n = zero.shape[1]
    for i, ax in enumerate(axes):
        cfg = config.for_axis(ax)
        k = AXIS_INDEX[ax]
        problem = bias_free(cfg)
        ga = cfg.acceleration.g_sensitivity_rad_s_per_m_s2
        g2a = cfg.acceleration.g2_sensitivity_rad_s_per_m2_s4
        for j, inp in enumerate(AXIS_NAMES):
            diff = plus[inp][i] - minus[inp][i]
            summ = 0.5 * (plus[inp][i] + minus[inp][i]) - zero[i]
            note = ('acceleration.g_sensitivity_rad_s_per_m_s2 (the IEEE 1431 layer); the physics of this ring adds '
                    'none at zero rate (docs/model.md section 13)' if problem is None else problem)
            rows.append(Row('g_sensitivity', f'{ax}{inp}', float(diff.mean() / (2 * G)),
                            ga[3 * k + j] if problem is None else None, 'rad/s/(m/s^2)',
                            float(diff.std() / math.sqrt(n) / (2 * G)), note))
            note2 = ('acceleration.g2_sensitivity_rad_s_per_m2_s4; the push-pull pairs\' quadratic term reaches no '
                     'bias at zero rate' if problem is None else problem)
            rows.append(Row('g2_sensitivity', f'{ax}{inp}', float(summ.mean() / G ** 2),
                            g2a[3 * k + j] if problem is None else None, 'rad/s/(m/s^2)^2',
                            float(summ.std() / math.sqrt(n) / G ** 2), note2))
    return TestResult('tumble', title, method, rows, {})
