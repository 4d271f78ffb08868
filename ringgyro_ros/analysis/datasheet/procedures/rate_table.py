"""Rate table (IEEE Std 952 / 1431): scale factor, nonlinearity, asymmetry and cross-axis sensitivity, against
the configured triad and the sense mode's own scale-factor physics
(:meth:`.sense_modes.SenseMode.scale_factor_physics`)."""
from __future__ import annotations

import math

import numpy as np

from ....physics.settings import AXES, AXIS_INDEX
from ..harness import (
    AXIS_NAMES,
    GRAVITY,
    SCALE_FACTOR_BATCHES,
    Durations,
    Row,
    TestResult,
    batch_standard_error,
    dead_zone,
    designs,
    fit,
    window,
)


def rate_table(config, d: Durations, progress=None) -> TestResult:
    title = 'Rate table: scale factor, nonlinearity, asymmetry, cross-axis'
    fs = config.range_rad_s
    levels = np.array(sorted({0.0, *(s * f * fs for f in d.rate_fractions for s in (1.0, -1.0))}))
    method = (f'{len(levels)} rates from -{max(d.rate_fractions):g} to +{max(d.rate_fractions):g} of the '
              f'{math.degrees(fs):.4g} deg/s range about each body axis in turn, at rest in 1 g, each a run from '
              f'the same seed started on its steady orbit, averaged over {d.average_s:g} s after settling. Per ring '
              'and input axis a least-squares line: its slope on the ring\'s own axis is the scale factor (error: '
              'slope - 1), on the others the cross-axis sensitivity (slope over the own slope); nonlinearity: '
              'the largest residual from the own-axis line over the full-scale output (IEEE Std 952); '
              'asymmetry: the slopes of lines through the positive and through the negative levels (zero '
              'included), their difference over the slope. The scale factor\'s 1σ: the scatter of the slopes '
              f'fitted on {SCALE_FACTOR_BATCHES} consecutive sub-windows, over sqrt({SCALE_FACTOR_BATCHES}) (batch '
              'means; it holds the noise the levels share, which the line\'s residuals do not show), and the '
              'line\'s standard error, in quadrature.')
    axes = list(config.axes)
    samples = []
    count = 0
    for inp in AXIS_NAMES:
        for r in levels:
            omega = np.array(AXES[inp]) * r
            samples.append(window(config, omega, d.average_s, f'rate table at {r:.4g} rad/s about {inp}'))
            count += 1
            if progress is not None:
                progress(count, 3 * len(levels))
    n_samples = min(s.shape[1] for s in samples)
    series = np.array([s[:, :n_samples] for s in samples]).reshape(3, len(levels), len(axes), n_samples)
    series = series.transpose(2, 0, 1, 3)              # (ring, input axis, level, sample)
    out = series.mean(axis=3)
    centred = levels - levels.mean()
    slope_weights = centred / float(centred @ centred)  # the least-squares slope as a weighted sum of the levels
    rows, residuals = [], {}
    by_axis = designs(config)
    x = np.column_stack([levels, np.ones_like(levels)])
    for i, ax in enumerate(axes):
        cfg = config.for_axis(ax)
        j = AXIS_INDEX[ax]
        m = cfg.triad.misalignment
        slopes, ses = np.zeros(3), np.zeros(3)
        for jj in range(3):
            beta, se = fit(x, out[i, jj])
            slopes[jj], ses[jj] = beta[0], se[0]
        own = slopes[j]
        beta, _ = fit(x, out[i, j])
        resid = out[i, j] - x @ beta
        residuals[ax] = resid / (abs(own) * fs * max(d.rate_fractions))
        dt = cfg.temperature.delta_k
        # the sense mode's physics at the operating temperature in 1 g
        phys, share = cfg.loops.sense.scale_factor_physics(by_axis[ax], cfg.temperature.k, GRAVITY)
        m_ii = m[3 * j + j]
        expected_sf = (None if phys is None else
                       cfg.triad.scale_factor(ax) * (1.0 + m_ii) * (1.0 + cfg.temperature.scale_factor_coefficient_per_k
                                                                    * dt) * phys - 1.0)
        # the slope at every sample (linear in the outputs: its mean is the slope), its standard error by batch
        # means, with the line's own in quadrature
        se_batch = batch_standard_error(slope_weights @ series[i, j])
        se_sf = float(math.hypot(ses[j], se_batch)) if math.isfinite(se_batch) else float(ses[j])
        # a dead zone that reaches the lowest levels bends the line: none of its three figures is expected
        locked = dead_zone(cfg, float(np.min(np.abs(levels[levels != 0.0]))))
        rows.append(Row('scale_factor_error', ax, float(own - 1.0), None if locked else expected_sf, '-', se_sf,
                        locked or ('(1 + triad.scale_factor_error)(1 + M_ii)(1 + tempco dT) times the physics\' '
                                   'share, - 1; ' + share if phys is not None else share)))
        nl = float(np.max(np.abs(residuals[ax])))
        rows.append(Row('scale_factor_nonlinearity', ax, nl, None if locked else 0.0, 'of full scale', None,
                        locked or ('no nonlinear term is configured; under force-to-rebalance the model is linear to '
                                   '1e-8, open loop with gamma to about 4e-5 (docs/model.md section 11)')))
        pos, neg = levels >= 0.0, levels <= 0.0
        bp, _ = fit(x[pos], out[i, j, pos])
        bn, _ = fit(x[neg], out[i, j, neg])
        rows.append(Row('scale_factor_asymmetry', ax, float((bp[0] - bn[0]) / own), None if locked else 0.0, '-',
                        None, locked or 'no term of the model is even in rate at the output'))
        for jj, inp in enumerate(AXIS_NAMES):
            if jj == j:
                continue
            expected = m[3 * j + jj] / (1.0 + m_ii)
            rows.append(Row('cross_axis_sensitivity', f'{ax}{inp}', float(slopes[jj] / own), expected, '-',
                            float(ses[jj] / abs(own)),
                            f'the {ax} ring\'s output per rate about {inp}, over its scale factor: '
                            f'M[{ax}][{inp}] / (1 + M[{ax}][{ax}]) (triad.misalignment)'))
    return TestResult('rate_table', title, method, rows,
                      {'levels': levels, 'residuals': residuals, 'full_scale': fs * max(d.rate_fractions)})
