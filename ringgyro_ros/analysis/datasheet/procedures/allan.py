"""Static: the Allan deviation at rest (IEEE Std 952), against what the configured noise gives through the
sense mode (:meth:`.sense_modes.SenseMode.allan_variance`)."""
from __future__ import annotations

import math

import numpy as np

from ..harness import Durations, Row, TestResult, adev_relative_error, dead_zone, finite, rel


def analytic_adev(design, taus) -> np.ndarray:
    """The Allan deviation the configured noise gives ring ``design``'s output [rad/s] at ``taus`` [s]."""
    return np.sqrt(design.sense.allan_variance(design, taus))


def static_allan(config, d: Durations, progress=None) -> TestResult:
    from ... import allan

    title = 'Static: Allan deviation'
    method = (f'{d.allan_s:g} s at rest in 1 g after 1 s of settling, {config.fidelity} fidelity, at the output '
              f'rate {config.output_rate_hz:g} Hz; overlapping Allan deviation, IEEE Std 952 slopes (N at 1 s of '
              'the -1/2 line, B from the floor / 0.664, K at 3 s of the +1/2 line), read where at least 10 '
              'clusters exist.')
    rows = []
    if not config.noise.enabled:
        for ax in config.axes:
            for q, unit in (('angle_random_walk', 'rad/s/sqrt(Hz)'), ('bias_instability', 'rad/s'),
                            ('rate_random_walk', 'rad/s/sqrt(s)')):
                rows.append(Row(q, ax, None, 0.0, unit, note='noise.enabled is false: a noise-free sensor has no '
                                'Allan deviation'))
        return TestResult('allan', title, method, rows, {})
    tau0, data, sensor = allan.simulate_static(config, d.allan_s, progress=progress)
    curves = {}
    for i, ax in enumerate(config.axes):
        cfg = config.for_axis(ax)
        design = sensor.designs[i]
        taus, sig, fit = allan.record_curve(data[ax], tau0)
        thermal, pickoff = design.angle_random_walk()
        n_exp = math.hypot(thermal, pickoff)
        b_exp = cfg.noise.bias_instability_rad_s
        k_exp = cfg.noise.rate_random_walk_rad_s2_rthz
        curves[ax] = (taus, sig, analytic_adev(design, taus), fit)
        deg = math.degrees(1.0) * 60.0
        rows.append(Row('angle_random_walk', ax, finite(fit.arw_rad_s_rthz), n_exp, 'rad/s/sqrt(Hz)',
                        rel(fit.arw_rad_s_rthz, adev_relative_error(d.allan_s, 1.0)),
                        f'{fit.arw_rad_s_rthz * deg:.4g} deg/sqrt(h) (expected {n_exp * deg:.4g}): thermomechanical '
                        f'{thermal:.3g} and pickoff {pickoff:.3g} in quadrature (docs/model.md section 9)'))
        tau_b = fit.tau_min_s
        # what the slope method reads off the configured noise's own curve: its minimum over 0.664, where
        # it has one inside the record (flicker alone: about B; white and rate random walk alone: where they
        # meet, sqrt(2 N K / sqrt(3)))
        fine = np.geomspace(taus[0], d.allan_s / allan.MIN_CLUSTERS, 400)
        curve = analytic_adev(design, fine)
        k_min = int(np.argmin(curve))
        interior = 0 < k_min < len(fine) - 1
        if interior and (b_exp > 0.0 or k_exp > 0.0):
            b_read = float(curve[k_min]) / allan.BIAS_INSTABILITY_FACTOR
            how = (f'the configured noise\'s Allan minimum {curve[k_min]:.3g} rad/s at tau = {fine[k_min]:.3g} s over '
                   f'0.664 (configured B = {b_exp:.3g})')
        else:
            b_read, how = b_exp, 'the configured noise.bias_instability_rad_s'
        if math.isfinite(fit.bias_instability_rad_s):
            note = f'{fit.bias_instability_deg_h:.4g} deg/h, floor at tau = {tau_b:.3g} s; expected: {how}'
        elif b_exp > 0.0 and not interior:
            tau_star = (n_exp / (allan.BIAS_INSTABILITY_FACTOR * b_exp)) ** 2
            note = (f'no floor up to tau = {d.allan_s / allan.MIN_CLUSTERS:.3g} s: the white noise still dominates '
                    f'(it meets 0.664 B at tau* = {tau_star:.3g} s; record at least 10 tau*)')
        elif b_read > 0.0:
            note = f'no floor found in the record; expected: {how}'
        else:
            note = 'none configured (noise.bias_instability_rad_s 0) and no floor in the record'
        locked = dead_zone(cfg)
        rows.append(Row('bias_instability', ax, finite(fit.bias_instability_rad_s), None if locked else b_read,
                        'rad/s', rel(fit.bias_instability_rad_s, adev_relative_error(d.allan_s, tau_b)),
                        locked or note))
        if math.isfinite(fit.rrw_rad_s2_rthz):
            note = f'{math.degrees(fit.rrw_rad_s2_rthz) * 3600 * 60:.4g} deg/h/sqrt(h) (expected ' \
                   f'{math.degrees(k_exp) * 3600 * 60:.4g})'
            u = rel(fit.rrw_rad_s2_rthz, adev_relative_error(d.allan_s, d.allan_s / allan.MIN_CLUSTERS))
        else:
            note = ('none configured and no +1/2 slope in the record' if k_exp == 0.0 else
                    'no +1/2 slope within the record: it rises above the other terms later; record longer')
            u = None
        rows.append(Row('rate_random_walk', ax, finite(fit.rrw_rad_s2_rthz), None if locked else k_exp,
                        'rad/s/sqrt(s)', u, locked or note))
    return TestResult('allan', title, method, rows, {'curves': curves, 'seed': sensor.seed})
