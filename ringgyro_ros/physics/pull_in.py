"""Static pull-in: the voltages at which the electrostatic softening cancels a mode's stiffness.

The margin itself is :func:`.linear.pull_in_margin`; these find, for a refusal message, which voltage
reaches the limit and where (docs/model.md section 2). ``config`` is a :class:`.config.SensorConfig`.
"""
from __future__ import annotations

import dataclasses

from . import linear
from .model import electrode_array


def pull_in_voltage(config, name: str) -> float | None:
    """The value of the voltage ``name`` (``v_dc_v`` or ``v_ac_v`` of the electrodes) at which the
    linearised stiffness of a mode vanishes, the others held [V]; None if the others alone are beyond
    pull-in. Bisection on :func:`linear.pull_in_margin`, so it holds for any layout."""
    coeffs = config.operating_coefficients()
    base = config.electrodes
    n = config.ring.mode_number

    def margin(v):
        e = dataclasses.replace(base, **{name: v})
        return linear.pull_in_margin(coeffs, electrode_array(e.electrodes(n), n, e.min_gap_fraction))

    if margin(0.0) <= 0.0:
        return None
    lo, hi = 0.0, 1.0
    while margin(hi) > 0.0 and hi < 1e7:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin(mid) > 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def pull_in_hint(config) -> str:
    """Which voltage to lower and to what, for a refusal message: the pull-in bias at this V_ac, else the
    pull-in AC amplitude at this V_dc, else the pickoff bias."""
    e = config.electrodes
    v_dc = pull_in_voltage(config, 'v_dc_v')
    if v_dc is not None:
        return f'pull-in bias about {v_dc:.4g} V at drive.v_ac = {e.v_ac_v:.4g} V'
    v_ac = pull_in_voltage(config, 'v_ac_v')
    if v_ac is not None:
        return (f'drive.v_ac alone is beyond pull-in: pull-in AC amplitude about {v_ac:.4g} V at '
                f'drive.v_dc = {e.v_dc_v:.4g} V')
    return f'sense.pickoff_bias_v = {e.pickoff_bias_v:.4g} V alone is beyond pull-in'
