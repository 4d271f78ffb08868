"""Rate rebalance (``rate_rebalance``): the forcers null the rate part of the sense motion only; the quadrature
is left open, as in electronics that trim the quadrature instead of looping it (docs/model.md section 11).

The loop is force-to-rebalance's PI on the real part of e = -(b / a) / kc alone (the kernel's
``rate_rebalance`` case), so the rate is read as the rebalance command with the same response, bandwidth
and noise; the quadrature is read from the sense motion as the open loop reads it, b / a through the
design's G. What leaving it open costs: the quadrature motion b = i beta a (beta = K_BA / (w c)) sees the
sense mode's detuning delta (the geometric nonlinearity's, docs/model.md section 10), whose in-phase part
the rate loop must rebalance: a bias K_BA delta / (w^2 c g1) [rad/s] (test/physics/test_rate_rebalance.py).
Units: SI.
"""
from __future__ import annotations

import numpy as np

from .base import SenseMode
from .force_rebalance import ForceRebalanceSense


class RateRebalanceSense(ForceRebalanceSense):
    """Force-to-rebalance of the rate only: Re e is nulled by the forcers, Im e (the quadrature) runs free."""

    name = 'rate_rebalance'
    summary = ('forcers at the sense antinodes null the rate part of the sense motion only; the quadrature is '
               'left open and read from the sense motion')
    keeps_lag = True
    """The open quadrature, and the bias it gives with the nonlinearity, settle at the sense mode's own decay
    rate (41 ms at the defaults), not the loop's."""

    def describe(self, config) -> str:
        return f'{self.name} ({config.loops.bandwidth_hz:g} Hz, quadrature open)'

    def configure(self, ctrl, i: int, design, config) -> None:
        self.configure_forcers(ctrl, i, design, config)
        ctrl.rr_kp[i], ctrl.rr_ki[i] = design.loop_gains['ftr']

    def start(self, ctrl, i: int, design, omega_rad_s: float, phasor_a) -> None:
        ctrl.rr_i[i] = omega_rad_s
        self.start_forcers(ctrl, i, complex(omega_rad_s, 0.0), phasor_a)

    def start_phasor(self, phasor, design=None):
        # the rebalanced orbit with the quadrature open: the loop holds Re(b / a) = 0, and b keeps the linear
        # steady state's quadrature part, b = i Im(b / a) a (the rate's part is the forcers')
        a, b = complex(phasor[0]), complex(phasor[1])
        return np.array([a, 1j * (b / a).imag * a if a != 0 else 0.0], dtype=complex)

    def estimate(self, design, a, b, a_safe, command, angle_step_rad=None, angle_dt_s=None) -> np.ndarray:
        # the rate is the rebalance command; the quadrature, which no loop holds, is the sense motion's
        # component along i G, read as the open loop reads it
        motion = SenseMode.estimate(self, design, a, b, a_safe, command)
        return np.real(command) + 1j * motion.imag

    def bias_reason(self, config) -> str | None:
        imp, t = config.imperfections, config.temperature
        if imp.frequency_split_hz or t.split_coefficient_hz_per_k:
            return ('rate rebalance with a frequency split: the open quadrature turns into bias as the ring\'s '
                    'nonlinearity detunes the sense mode, K_BA delta / (w^2 c g1) (docs/model.md section 11)')
        return None
