"""Temperature ramp (IEEE Std 1431): bias and scale factor over the die temperature, against the configured
tempcos and the sense mode's scale-factor physics; the die is the sensor's own first-order lag
(:func:`.thermal.die_along`)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ....physics import thermal
from ..harness import (
    GRAVITY,
    SCALE_FACTOR_RATE_FRACTION,
    Durations,
    Row,
    TestResult,
    bias_free,
    check_ok,
    designs,
    fit,
    settle_s_of,
    triad,
)

TEMPERATURE_BIN_S = 0.5
"""The temperature ramp is fitted on means over bins this long [s] (their noise is independent)."""


def ramp_profile(config, d: Durations):
    t = config.temperature
    lo, hi = t.reference_k - d.temperature_span_k, t.reference_k + d.temperature_span_k
    hold0 = max(1.0, 2.0 * d.average_s)
    ramp = (hi - lo) / d.temperature_rate_k_s
    hold1 = d.temperature_hold_time_constants * t.time_constant_s
    knots = np.array([0.0, hold0, hold0 + ramp, hold0 + ramp + hold1])
    return knots, np.array([lo, lo, hi, hi])


def temperature_ramp(config, d: Durations, progress=None) -> TestResult:
    title = 'Temperature ramp: bias and scale factor over temperature'
    t = config.temperature
    knots, ambient = ramp_profile(config, d)
    fs = config.range_rad_s
    w = SCALE_FACTOR_RATE_FRACTION * fs
    method = (f'The ambient held at {ambient[0]:g} K (the die there from the start) for {knots[1]:g} s, ramped at '
              f'{d.temperature_rate_k_s:g} K/s to {ambient[-1]:g} K and held {knots[3] - knots[2]:g} s '
              f'({d.temperature_hold_time_constants:g} die time constants of {t.time_constant_s:g} s): once at zero '
              f'rate, once at {w:.4g} rad/s about every axis, and once at zero rate with the ambient held at the '
              'start, all from the same seed. The die temperature is the exact first-order lag behind the ambient. '
              f'On {TEMPERATURE_BIN_S:g} s means: the zero-rate output less the held run\'s (the in-run noise the two '
              'share cancels; the thermomechanical stream parts once the ring retunes) fitted as b0 + b (T - T_ref) '
              '+ c dT/dt (the bias tempco and IEEE Std 1431\'s dT/dt term), the scale factor (out(rate) - out(0)) / '
              'rate as s0 (1 + s (T - T_ref)) (its tempco).')
    base = dataclasses.replace(config, temperature=dataclasses.replace(t, k=float(ambient[0])))
    omega = np.array([w, w, w])
    outputs = []
    edges = np.unique(np.concatenate([knots, np.arange(0.0, knots[-1], 1.0)]))
    runs = (((0.0, 0.0, 0.0), True), (omega, True), ((0.0, 0.0, 0.0), False))
    for n_run, (om, ramped) in enumerate(runs):
        batch = triad(base, om)
        settle = settle_s_of(batch)
        ts, os_ = [], []
        for tb in edges[1:]:
            temp = float(np.interp(tb, knots, ambient)) if ramped else None
            times, blocks = batch.advance_blocks(float(tb), om, temperature_k=temp)
            check_ok(blocks, times > settle, 'temperature ramp')
            ts.append(times)
            os_.append(np.array([b.estimated_rate_rad_s for b in blocks]))
            if progress is not None:
                progress(n_run * knots[-1] + tb, len(runs) * knots[-1])
        outputs.append((np.concatenate(ts), np.concatenate(os_, axis=1)))
    times, zero = outputs[0]
    rated, still = outputs[1][1], outputs[2][1]
    keep = times > settle
    times, zero, rated, still = times[keep], zero[:, keep], rated[:, keep], still[:, keep]
    die, die_rate = thermal.die_along(knots, ambient, t.time_constant_s, times)
    n_bin = max(1, int(round(TEMPERATURE_BIN_S * config.output_rate_hz)))
    m = len(times) // n_bin

    def binned(v):
        return v[..., :m * n_bin].reshape(*v.shape[:-1], m, n_bin).mean(axis=-1)

    dT, rate_b = binned(die) - t.reference_k, binned(die_rate)
    sf = (rated - zero) / w
    rows, fig = [], {'die_k': dT + t.reference_k, 'bias': {}, 'sf': {}, 'bias_fit': {}, 'sf_fit': {},
                     'bias_expected': {}, 'sf_expected': {}}
    x_bias = np.column_stack([np.ones(m), dT, rate_b])
    x_sf = np.column_stack([np.ones(m), dT])
    by_axis = designs(config)
    for i, ax in enumerate(config.axes):
        cfg = config.for_axis(ax)
        tc = cfg.temperature
        yb = binned(zero[i] - still[i])        # the in-run noise common to both runs cancels
        beta, se = fit(x_bias, yb)
        problem = bias_free(cfg)
        rows.append(Row('bias_tempco', ax, float(beta[1]), tc.bias_coefficient_rad_s_per_k if problem is None else None,
                        'rad/s/K', float(se[1]), 'temperature.bias_coefficient_rad_s_per_k; the physics of this ring '
                        'adds none' if problem is None else problem))
        rows.append(Row('bias_temperature_rate_coefficient', ax, float(beta[2]),
                        tc.bias_rate_coefficient_rad_s_per_k_s if problem is None else None, 'rad/s/(K/s)',
                        float(se[2]), 'temperature.bias_rate_coefficient_rad_s_per_k_s (IEEE 1431 dT/dt)'
                        if problem is None else problem))
        ys = binned(sf[i])
        bs, ses = fit(x_sf, ys)
        sense = cfg.loops.sense
        shares = [sense.scale_factor_physics(by_axis[ax], tc.reference_k + v, GRAVITY) for v in dT]
        phys = np.array([math.nan if share is None else share for share, _ in shares])
        expected_curve = (1.0 + tc.scale_factor_coefficient_per_k * dT) * phys
        if np.all(np.isfinite(expected_curve)):
            be, _ = fit(x_sf, expected_curve)
            expected_s = float(be[1] / be[0]) if np.ptp(expected_curve) > 0.0 else 0.0
            note = 'temperature.scale_factor_coefficient_per_k' + sense.tempco_note()
        else:
            expected_s, note = None, shares[0][1]
        rows.append(Row('scale_factor_tempco', ax, float(bs[1] / bs[0]), expected_s, '1/K',
                        float(ses[1] / abs(bs[0])), note))
        fig['bias'][ax] = yb
        fig['bias_fit'][ax] = beta
        fig['bias_expected'][ax] = (None if problem is not None else
                                    (tc.bias_coefficient_rad_s_per_k, tc.bias_rate_coefficient_rad_s_per_k_s))
        fig['sf'][ax] = ys / bs[0] - 1.0
        fig['sf_expected'][ax] = expected_s
    fig['die_rate'] = rate_b
    fig['reference_k'] = t.reference_k
    return TestResult('temperature', title, method, rows, fig)
