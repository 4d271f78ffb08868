"""Timing: the sensor clock's figures read off its stamped stream (:func:`.timing.measure_stream`), against the
configured ``timing.*`` (docs/timing.md)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..harness import Durations, Row, TestResult, finite

CHUNK_S = 50.0
"""The static run is advanced in steps of this length [s]."""


def uncertainties(figures, n_kept: int, duration_s: float) -> dict:
    """1-sigma of each figure of ``figures`` (:class:`.timing.TimingFigures`) from the record itself.

    - clock error and offset: the least-squares line's standard errors with residual sigma s over n kept
      stamps spread evenly over T (sum of squared centred instants n T^2 / 12; the intercept at t = 0, T / 2
      from the centre): s sqrt(12 / n) / T (x 1e6 for ppm) and s sqrt(1 / n + 3 / n) = 2 s / sqrt(n);
    - jitter: s / sqrt(2 (n - 2)) (a normal sample's; the jitter is truncated at 3 sigma, whose smaller
      kurtosis makes this an upper bound);
    - drop fraction p of the Gilbert chain (transition probabilities a, r; second eigenvalue 1 - a - r): the
      variance of a mean of N correlated indicators, p (1 - p) / N (2 - a - r) / (a + r);
    - burst length b, a mean of M geometric runs with P(end) r = 1 / b: sqrt(1 - r) / r / sqrt(M).
    None where the record cannot give one.
    """
    out = dict.fromkeys(('clock_error_ppm', 'stamp_offset_s', 'stamp_jitter_s', 'drop_fraction', 'drop_burst_mean'))
    s = figures.stamp_jitter_s
    if n_kept > 2 and math.isfinite(s) and duration_s > 0.0:
        out['clock_error_ppm'] = 1e6 * s * math.sqrt(12.0 / n_kept) / duration_s
        out['stamp_offset_s'] = 2.0 * s / math.sqrt(n_kept)
        out['stamp_jitter_s'] = s / math.sqrt(2.0 * (n_kept - 2))
    p, b = figures.drop_fraction, figures.drop_burst_mean
    taken = n_kept + figures.dropped
    if figures.dropped and math.isfinite(b) and 0.0 < p < 1.0:
        r = 1.0 / b
        a = p * r / (1.0 - p)
        if 0.0 < a + r <= 2.0:
            out['drop_fraction'] = math.sqrt(p * (1.0 - p) / taken * (2.0 - a - r) / (a + r))
        bursts = figures.dropped / b
        out['drop_burst_mean'] = math.sqrt(max(1.0 - r, 0.0)) / r / math.sqrt(bursts)
    return out


def timing(config, d: Durations, progress=None) -> TestResult:
    from ....physics.sensor import GyroSensor
    from ....physics.timing import measure_stream

    title = 'Timing: the sensor clock'
    duration = d.allan_s
    method = (f'{duration:g} s at rest, envelope fidelity (the clock does not depend on the fidelity: the samples '
              f'fall on its grid in both), at the output rate {config.output_rate_hz:g} Hz; the stamps and true '
              'sampling instants of the samples the sensor returns. Clock error and stamp offset: the least-squares '
              'line of the stamps on the true instants (slope - 1, intercept); jitter: its residuals\' standard '
              'deviation; drops: the grid points with no sample, their fraction and the mean length of their runs '
              '(docs/timing.md). Expected: the configured timing.*.')
    sensor = GyroSensor(dataclasses.replace(config, fidelity='envelope'))
    instants, stamps = [], []
    t = 0.0
    while t < duration - 1e-12:
        t = min(t + CHUNK_S, duration)
        stamp, blocks = sensor.advance_blocks(t, (0.0, 0.0, 0.0))
        stamps.append(stamp)
        instants.append(np.asarray(blocks[0].t_s, dtype=float))
        if progress is not None:
            progress(t, duration)
    instants, stamps = np.concatenate(instants), np.concatenate(stamps)
    clock = sensor.clock
    fig = measure_stream(instants, stamps, clock.sample_rate_hz, clock.samples)
    sigma = uncertainties(fig, len(instants), duration)
    tc = config.timing
    lossy = tc.drop_probability > 0.0
    rows = [
        Row('clock_error', 'clock', finite(fig.clock_error_ppm), tc.clock_error_ppm, 'ppm', sigma['clock_error_ppm'],
            'slope of the stamps on the true instants, minus 1 (timing.clock_error_ppm)'),
        Row('stamp_offset', 'clock', finite(fig.stamp_offset_s), tc.stamp_offset_s, 's', sigma['stamp_offset_s'],
            'intercept of that line: the stamp minus the true instant at the start, t_d (timing.stamp_offset_s)'),
        Row('stamp_jitter', 'clock', finite(fig.stamp_jitter_s), tc.stamp_jitter_s, 's', sigma['stamp_jitter_s'],
            'standard deviation of the residuals about that line (timing.stamp_jitter_s)'),
        Row('drop_fraction', 'clock', finite(fig.drop_fraction), tc.drop_probability, '1', sigma['drop_fraction'],
            f'{fig.dropped} of {clock.samples} samples lost (timing.drop_probability)'),
        Row('drop_burst_mean', 'clock', finite(fig.drop_burst_mean), tc.drop_burst_mean if lossy else None, 'samples',
            sigma['drop_burst_mean'], 'mean length of a run of lost samples (timing.drop_burst_mean)' if lossy else
            'timing.drop_probability 0: no sample is lost, so no burst' + ('' if not fig.dropped else
                                                                          ' configured, yet some were')),
    ]
    return TestResult('timing', title, method, rows, {})
