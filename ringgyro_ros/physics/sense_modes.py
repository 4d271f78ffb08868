"""Sense modes: how each ring's rate is read (parameter ``sense.mode``; docs/model.md sections 4, 9, 11).

Every mode is one class here, and one case in the kernel (``sense_ops`` in kernel/rg_controller.c),
matched by its ``name``. A mode says what it needs of the configuration, which electrodes it drives,
how it fills and starts the controller, its rate estimate from the demodulated samples, the variance of
one output sample, and how fast its transients decay:

- :class:`OpenLoopSense` (``open_loop``): the rate from the sense motion, b / a = r0 + G Omega
  (the paper's operation; matched modes answer with the 41 ms lag of the envelope).
- :class:`ForceRebalanceSense` (``force_rebalance``): forcers at 45/225 degrees null the sense motion;
  the rate is the rebalance command (the forcer's force over the Coriolis force per rad/s).

:data:`SENSE_MODES` maps parameter values to instances. Units: SI.
"""
from __future__ import annotations

import numpy as np

from .. import kernel
from ..errors import ConfigError
from . import loops, noise
from .model import COL, ROLE_FORCER


class SenseMode:
    """The interface of a sense mode (the base is also the open loop's defaults)."""

    name = ''
    closed = False
    """A loop runs (the controller updates every control interval)."""
    keeps_lag = True
    """The envelope's own lag (1 / lambda) still shows in the rate estimate."""

    def validate(self, config) -> None:
        """ConfigError with a one-line reason if ``config`` cannot run this mode (checked first)."""

    def validate_operating(self, config) -> None:
        """ConfigError if the ring as simulated cannot run this mode (checked after the pull-in limit)."""

    def mark_roles(self, table: np.ndarray) -> None:
        """Set the role of the electrodes this mode drives."""

    def configure(self, ctrl, i: int, design, config) -> None:
        """Fill ring ``i``'s controller fields for ``design``."""
        ctrl.kf[i] = 1.0

    def start(self, ctrl, i: int, design, omega_rad_s: float, phasor_a) -> None:
        """Start ring ``i``'s loop at rate ``omega_rad_s`` with the drive phasor ``phasor_a`` [m]."""
        ctrl.ftr_ir[i] = ctrl.ftr_ii[i] = ctrl.r_re[i] = ctrl.r_im[i] = ctrl.u_re[i] = ctrl.u_im[i] = 0.0

    def table_with_outputs(self, table: np.ndarray, ctrl, i: int) -> np.ndarray:
        """``table`` with the loop's present outputs applied (the kernel's apply, for steady starts)."""
        return table.copy()

    def start_phasor(self, phasor):
        """The complex amplitudes (a, b) [m] a steady start takes."""
        return phasor

    def estimate(self, design, a, b, a_safe, command) -> np.ndarray:
        """The complex rate estimate (rate + i quadrature, rad/s) of samples with mean envelopes a, b [m]
        (``a_safe``: a where it is usable, 1 elsewhere) and the loop's mean ``command`` [rad/s]."""
        return (b / a_safe - design.r0) * design.gain.conjugate() / abs(design.gain) ** 2

    def sample_variance(self, design, interval_s: float) -> float:
        """Variance of one rate sample over an output interval [(rad/s)^2] (the Imu covariance)."""
        thermal, pickoff = design.angle_random_walk()
        pole = design.sense_pole()
        return noise.sample_rate_variance(thermal, pickoff, pole.real, interval_s, pole.imag)

    def gains(self, config, lam: float, interval_s: float) -> dict:
        """This mode's loop gains by loop name, (kp [1/s], ki [1/s^2]) (:func:`.loops.design_pi`)."""
        return {}

    def decay_rates(self, design) -> list:
        """Decay rates of this mode's closed-loop transients [1/s] (none for the open loop)."""
        return []


class OpenLoopSense(SenseMode):
    """The rate from b / a (docs/model.md section 4): Re((b/a - r0) conj(G)) / |G|^2."""

    name = 'open_loop'


def forcer_rows(table: np.ndarray) -> np.ndarray:
    """The electrodes at the B antinodes where sin(n theta) = +1 (45 and 225 degrees for n = 2)."""
    return table[:, COL['s']] > 0.5


class ForceRebalanceSense(SenseMode):
    """Force-to-rebalance (docs/model.md section 11): e = -(b / a) / kc is nulled by the forcers."""

    name = 'force_rebalance'
    closed = True
    keeps_lag = False

    def validate(self, config) -> None:
        if config.ring.formulation == 'paper':
            msg = ('sense.mode force_rebalance needs model.formulation consistent (the paper\'s force Vac^2 cos '
                   'has no linear forcer)')
            raise ConfigError(msg)
        if config.electrodes.layout != 'push_pull':
            msg = 'sense.mode force_rebalance needs electrodes.layout push_pull (its 45/225 deg forcers)'
            raise ConfigError(msg)
        if not config.electrodes.pickoff_bias_v > 0.0:
            msg = ('sense.mode force_rebalance needs sense.pickoff_bias_v > 0 V: the forcers\' force is linear in '
                   'their AC voltage through that bias')
            raise ConfigError(msg)

    def mark_roles(self, table: np.ndarray) -> None:
        table[forcer_rows(table), COL['role']] = ROLE_FORCER

    def configure(self, ctrl, i: int, design, config) -> None:
        e = design.table[forcer_rows(design.table)]
        m0 = design.design_coeffs.m0
        # B acceleration per forcer volt: the cross term 2 V_f v of (V_f + v)^2
        kf = float(np.sum(2.0 * e[:, COL['coef']] * e[:, COL['vdc']] * e[:, COL['s']] / e[:, COL['gap']] ** 2)) / m0
        ctrl.kf[i] = kf
        ctrl.umax[i] = config.loops.forcer_v_max_v
        ctrl.ftr_kp[i], ctrl.ftr_ki[i] = design.loop_gains['ftr']

    def start(self, ctrl, i: int, design, omega_rad_s: float, phasor_a) -> None:
        rate = complex(omega_rad_s, 0.0)
        ctrl.ftr_ir[i], ctrl.ftr_ii[i] = rate.real, rate.imag
        ctrl.r_re[i], ctrl.r_im[i] = rate.real, rate.imag
        u = 1j * ctrl.wd[i] * ctrl.g1m[i] * rate * complex(phasor_a) / ctrl.kf[i]
        ctrl.u_re[i], ctrl.u_im[i] = u.real, u.imag

    def table_with_outputs(self, table: np.ndarray, ctrl, i: int) -> np.ndarray:
        out = table.copy()
        u = complex(ctrl.u_re[i], ctrl.u_im[i])
        rows = out[:, COL['role']] == ROLE_FORCER
        out[rows, COL['vac']] = abs(u)
        out[rows, COL['cph']] = u.real / abs(u) if abs(u) > 0 else 1.0
        out[rows, COL['sph']] = u.imag / abs(u) if abs(u) > 0 else 0.0
        return out

    def start_phasor(self, phasor):
        # the rebalanced orbit: the loop holds b at zero (the linear start with the forcer's force leaves
        # 1e-4 of the open-loop motion, which the loop's gain turned into a 6e-4 transient)
        return np.array([phasor[0], 0.0], dtype=complex)

    def estimate(self, design, a, b, a_safe, command) -> np.ndarray:
        # the rate is the rebalance command (the forcer's force over the Coriolis force per rad/s,
        # w g1 |a| / m0: docs/model.md section 11)
        return command

    def sample_variance(self, design, interval_s: float) -> float:
        # the Brownian force through the loop, the readout noise on the loop's measurement e = -(b / a) / kc
        # (per component s_x / sqrt(T) / (|a| kc))
        thermal, _ = design.angle_random_walk()
        kp, ki = design.loop_gains['ftr']
        e_sd = design.loop_noise_sd_m / (design.amplitude_set_m * design.kc)
        return loops.sample_variance(thermal, e_sd, design.decay_rate_per_s, design.interval_s, kp, ki, interval_s)

    def gains(self, config, lam: float, interval_s: float) -> dict:
        return {'ftr': loops.design_pi(config.loops.bandwidth_hz, lam, interval_s)}

    def decay_rates(self, design) -> list:
        return [design.loop_gains['ftr'][0]]       # kp / (s + kp): the lag is cancelled


SENSE_MODES = {mode.name: mode for mode in (OpenLoopSense(), ForceRebalanceSense())}
"""``sense.mode`` -> the mode; every name is also a case of the kernel's (kernel.SENSE_MODES)."""
if set(SENSE_MODES) != set(kernel.SENSE_MODES):
    raise ImportError(f'sense modes {sorted(SENSE_MODES)} do not match the kernel\'s {sorted(kernel.SENSE_MODES)}')
