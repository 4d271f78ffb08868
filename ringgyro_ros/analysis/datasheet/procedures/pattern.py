"""The free pattern (a sense mode that reads the pattern angle, docs/whole_angle.md): the angular gain, the
angle-dependent bias amplitude and the lock-in threshold, measured on the pattern angle against the mode's
closed forms (:mod:`...whole_angle`). Not run for a mode that holds the pattern still."""
from __future__ import annotations

import math

from ... import whole_angle
from ..harness import Durations, Row, TestResult, finite

LOCK_IN_INPUTS = (1.5, 2.0)
"""The lock-in threshold is read by Adler's law from the mean readings at these multiples of the closed-form
threshold (of LOCK_IN_FALLBACK_RAD_S without one), both slipping (docs/whole_angle.md section 4)."""


def applies(config) -> bool:
    """Whether any ring of ``config`` runs a sense mode that offers the pattern's figures."""
    return any(whole_angle.offers_pattern(config.for_axis(ax).loops.sense) for ax in config.axes)


def pattern(config, d: Durations, progress=None) -> TestResult | None:
    title = 'Free pattern: angular gain, angle-dependent bias, lock-in'
    if not applies(config):
        return None
    method = ('Each ring alone, started on its steady orbit, the configured noise on, the settling discarded; the '
              'rate read from the pattern angle (the mode\'s -dtheta / (k T_o) - Omega_v before the output\'s '
              'layers). Gain and bias: two turns of the pattern through 360 deg at +-Omega (Omega = 2 pi / (k '
              f'{whole_angle.TURN_S:g} s), at least {whole_angle.TURN_LOCK_IN_MULTIPLE:g} thresholds), '
              'dtheta/dt = -k Omega + c + a sin 2n theta + b cos 2n theta fitted on both at once: k, and the '
              'rate-equivalent amplitude sqrt(a^2 + b^2) / k. Lock-in: the mean reading over whole slip periods at '
              f'{" and ".join(f"{f:g}" for f in LOCK_IN_INPUTS)} closed-form thresholds (1 rad/s units without '
              'one), Omega_L^2 = W^2 - reading^2 (Adler). Expected: k = g1 / (2 m0 n) (1/n^2 radial, 2/(n^2 + 1) '
              'full), |Delta(1/tau)| / (2 n k) for both (docs/whole_angle.md sections 3, 4).')
    rows = []
    for count, ax in enumerate(config.axes, start=1):
        cfg = whole_angle.ring_config(config, ax, quiet=False)
        mode = cfg.loops.sense
        omega = whole_angle.turn_rate_rad_s(cfg)
        k_cf = mode.angular_gain_of(cfg)
        lock = mode.lock_in_threshold_rad_s(cfg)
        turns = []
        for sign in (1.0, -1.0):
            w = sign * omega + cfg.loops.virtual_rate_rad_s
            window = 2.0 * math.pi / (k_cf * math.sqrt(max(w * w - lock * lock, (0.5 * w) ** 2)))
            turns.append(whole_angle.run_constant(cfg, sign * omega, window))
        fit = whole_angle.pattern_fit(turns)
        rows.append(Row('angular_gain', ax, fit['gain'], k_cf, '-', fit['gain_se'],
                        f'-dtheta/dt / Omega of the pattern, turned at +-{omega:.4g} rad/s; expected g1 / (2 m0 n) '
                        f'of the {cfg.ring.inertia} ring (docs/whole_angle.md section 3)'))
        imp = cfg.imperfections
        rows.append(Row('angle_dependent_bias_amplitude', ax, fit['amplitude_rad_s'],
                        mode.drift_amplitude_rad_s(cfg), 'rad/s', fit['amplitude_se_rad_s'],
                        'rate-equivalent amplitude of the 2n-theta drift, its axis at '
                        f'{fit["axis_deg"]:.2f} deg '
                        f'(imperfection.damping_axis_deg {imp.damping_axis_deg:g}, modulo '
                        f'{180 / cfg.ring.mode_number:g}); expected |Delta(1/tau)| / (2 n k) of '
                        'imperfection.damping_split_per_s '
                        f'{imp.damping_split_per_s:g} /s'))
        unit = lock if lock > 0.0 else whole_angle.LOCK_IN_FALLBACK_RAD_S
        inputs = [f * unit for f in LOCK_IN_INPUTS]
        readings = [whole_angle.mean_reading(cfg, w) for w in inputs]
        measured = whole_angle.lock_in_from_sweep(inputs, readings, cfg.loops.virtual_rate_rad_s)
        rows.append(Row('lock_in_threshold', ax, finite(measured), lock, 'rad/s', None,
                        'mean readings ' + ', '.join(f'{r:.4g} at {w:.4g}' for r, w in zip(readings, inputs))
                        + ' rad/s; expected |Delta(1/tau)| / (2 n k)'
                        + (f', the dead zone shifted by the virtual precession {cfg.loops.virtual_rate_rad_s:g} rad/s'
                           if cfg.loops.virtual_rate_rad_s else '')))
        if progress is not None:
            progress(count, len(config.axes))
    return TestResult('pattern', title, method, rows, {})
