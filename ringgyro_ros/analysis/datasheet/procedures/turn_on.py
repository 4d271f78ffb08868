"""Turn-on bias (IEEE Std 1431 bias repeatability): the scatter of the bias over starts from their own seeds,
against the configured turn-on bias and what the in-run noise gives a mean (the sense mode's closed form)."""
from __future__ import annotations

import math

import numpy as np

from ..harness import GRAVITY, Durations, Row, TestResult, bias_free, check_ok, layer_bias, seeds, settle_s_of


def turn_on(config, d: Durations, progress=None) -> TestResult:
    from .... import kernel
    from ....physics.batch import RingBatch

    title = 'Turn-on bias (repeatability)'
    method = (f'{d.starts} starts, each from its own seed (derived from the run\'s), at rest in 1 g; each start\'s '
              f'bias is the mean over {d.average_s:g} s after the sensor\'s settling time. Repeatability: the '
              'standard deviation over the starts (IEEE Std 1431). Expected: the configured 1-sigma '
              'triad.turn_on_bias_rad_s and, in quadrature, the scatter the in-run noise gives a '
              f'{d.average_s:g} s mean (white, flicker and rate random walk in closed form).')
    axes = list(config.axes)
    starts = seeds(config.noise.seed, d.starts)
    threads = max(1, min(kernel.MAX_THREADS, 4))
    batch = RingBatch([config] * (len(axes) * d.starts), axes * d.starts, [s for s in starts for _ in axes],
                      threads=threads)
    settle = settle_s_of(batch)
    times, blocks = batch.advance_blocks(settle + d.average_s, (0.0, 0.0, 0.0))
    keep = times > settle + 1e-12
    check_ok(blocks, keep, 'turn-on test')
    means = np.array([b.estimated_rate_rad_s[keep].mean() for b in blocks]).reshape(d.starts, len(axes))
    rows = []
    for i, ax in enumerate(axes):
        cfg = config.for_axis(ax)
        design = batch.designs[i]
        sigma_to = cfg.triad.turn_on_sigma_rad_s(ax)
        run_var = design.sense.mean_variance(design, settle, d.average_s)
        expected = math.sqrt(sigma_to ** 2 + run_var)
        measured = float(np.std(means[:, i], ddof=1))
        rows.append(Row('turn_on_bias_repeatability', ax, measured, expected, 'rad/s',
                        measured / math.sqrt(2.0 * (d.starts - 1)),
                        f'configured {sigma_to:.3g} (1 sigma), in-run noise of the mean {math.sqrt(run_var):.3g}'))
        problem = bias_free(cfg)
        dt = cfg.temperature.delta_k
        expected_bias = (layer_bias(cfg, ax, GRAVITY) + cfg.temperature.bias_coefficient_rad_s_per_k * dt
                         if problem is None else None)
        rows.append(Row('bias', ax, float(np.mean(means[:, i])), expected_bias, 'rad/s',
                        measured / math.sqrt(d.starts),
                        'mean over the starts, at rest in 1 g at temperature.k: the IEEE 1431 layer at (0, 0, g) and '
                        'the bias tempco; the physics of this ring gives none' if problem is None else problem))
    return TestResult('turn_on', title, method, rows, {'means': means, 'axes': axes})
