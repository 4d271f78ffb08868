"""Force-to-rebalance (``force_rebalance``): forcers at the sense antinodes null the sense motion; the rate
is the rebalance command (docs/model.md section 11)."""
from __future__ import annotations

import math

import numpy as np

from ... import kernel
from .. import loops
from ..frame import translation_params
from ..model import COL, ROLE_FORCER, shifted_force_factor
from .base import SenseMode, forcer_acceleration_per_volt, forcer_rows, require_forcers, with_forcer_phasor

VIBRATION_PHASES = 720
"""Points per period of the forcer gain's average over a sine."""


class ForceRebalanceSense(SenseMode):
    """Force-to-rebalance (docs/model.md section 11): e = -(b / a) / kc is nulled by the forcers."""

    name = 'force_rebalance'
    summary = 'forcers at the sense antinodes null the sense motion; the rate is read from the rebalance force'
    closed = True
    keeps_lag = False

    def validate(self, config) -> None:
        super().validate(config)
        require_forcers(config, self.name, 'its 45/225 deg forcers')

    def describe(self, config) -> str:
        return f'{self.name} ({config.loops.bandwidth_hz:g} Hz)'

    def mark_roles(self, table: np.ndarray) -> None:
        table[forcer_rows(table), COL['role']] = ROLE_FORCER

    def configure(self, ctrl, i: int, design, config) -> None:
        self.configure_forcers(ctrl, i, design, config)
        ctrl.ftr_kp[i], ctrl.ftr_ki[i] = design.loop_gains['ftr']

    @staticmethod
    def configure_forcers(ctrl, i: int, design, config) -> None:
        """The forcer fields every rebalancing mode fills (kernel/rg_fields.h, RG_CTRL_FORCER_FIELDS): the
        forcers' gain [m/s^2 per V], the error's scale kc, g1 / m0 and the voltage limit [V]."""
        m0 = design.design_coeffs.m0
        ctrl.kf[i] = forcer_acceleration_per_volt(design.table, m0)
        ctrl.kc[i] = design.kc
        ctrl.g1m[i] = design.design_coeffs.g1 / m0
        ctrl.umax[i] = config.loops.forcer_v_max_v

    def start(self, ctrl, i: int, design, omega_rad_s: float, phasor_a) -> None:
        rate = complex(omega_rad_s, 0.0)
        ctrl.ftr_ir[i], ctrl.ftr_ii[i] = rate.real, rate.imag
        self.start_forcers(ctrl, i, rate, phasor_a)

    @staticmethod
    def start_forcers(ctrl, i: int, command, phasor_a) -> None:
        """Ring ``i``'s output and forcer phasor at the rebalance ``command`` (rate + i quadrature) [rad/s] with
        the drive phasor ``phasor_a`` [m]: u = i wd (g1 / m0) r a / kf, the kernel's forcer_command."""
        command = complex(command)
        ctrl.sense_out_re[i], ctrl.sense_out_im[i] = command.real, command.imag
        u = 1j * ctrl.wd[i] * ctrl.g1m[i] * command * complex(phasor_a) / ctrl.kf[i]
        ctrl.u_re[i], ctrl.u_im[i] = u.real, u.imag

    def table_with_outputs(self, table: np.ndarray, ctrl, i: int) -> np.ndarray:
        return with_forcer_phasor(table, ctrl, i)

    def start_phasor(self, phasor, design=None):
        # the rebalanced orbit: the loop holds b at zero (the linear start with the forcer's force leaves
        # 1e-4 of the open-loop motion, which the loop's gain turned into a 6e-4 transient)
        return np.array([phasor[0], 0.0], dtype=complex)

    def estimate(self, design, a, b, a_safe, command, angle_step_rad=None, angle_dt_s=None) -> np.ndarray:
        # the rate is the rebalance command (the forcer's force over the Coriolis force per rad/s,
        # w g1 |a| / m0: docs/model.md section 11)
        return command

    def at_limit(self, sat_bits) -> np.ndarray:
        return (np.asarray(sat_bits).astype(np.int64) & kernel.SAT_BITS['forcer']) != 0

    def limit_message(self, config, axis: str) -> str:
        return f'{axis} ring: rebalance forcer at its {config.loops.forcer_v_max_v:g} V limit; estimate not valid'

    def gains(self, config, lam: float, interval_s: float) -> dict:
        return {'ftr': loops.design_pi(config.loops.bandwidth_hz, lam, interval_s)}

    def decay_rates(self, design) -> list:
        return [design.loop_gains['ftr'][0]]       # kp / (s + kp): the lag is cancelled

    # ---- what it predicts -------------------------------------------------------------------------

    def rate_response(self, design, freqs_hz, output_interval_s: float = 0.0) -> np.ndarray:
        """The sampled rebalance loop's r / Omega (:func:`.loops.loop_response`) with the design's gains."""
        kp, ki = design.loop_gains['ftr']
        return loops.loop_response(freqs_hz, design.decay_rate_per_s, design.interval_s, kp, ki, output_interval_s)

    def bandwidth_hz(self, design) -> float:
        kp, ki = design.loop_gains['ftr']
        tick = design.interval_s
        return loops.minus_3db_hz(lambda f: loops.loop_response(f, design.decay_rate_per_s, tick, kp, ki),
                                  0.45 / tick)

    def sample_variance(self, design, interval_s: float) -> float:
        # the Brownian force through the loop, the readout noise on the loop's measurement e = -(b / a) / kc
        # (per component s_x / sqrt(T) / (|a| kc))
        thermal, _ = design.angle_random_walk()
        kp, ki = design.loop_gains['ftr']
        e_sd = design.loop_noise_sd_m / (design.amplitude_set_m * design.kc)
        return loops.sample_variance(thermal, e_sd, design.decay_rate_per_s, design.interval_s, kp, ki, interval_s)

    def white_avar(self, design, taus_s) -> np.ndarray:
        """sigma^2 = 2 int S(f) sin^4(pi f tau) / (pi f tau)^2 df over the one-sided rate PSD: the Brownian N^2
        through the sampled loop (docs/model.md section 11) and the pickoff's N_p^2 through
        (1 + j 2 pi f / lambda) times it (it enters on the measured error; white at low frequency)."""
        thermal, pickoff = design.angle_random_walk()
        tau = np.atleast_1d(np.asarray(taus_s, dtype=float))
        lam = design.decay_rate_per_s
        f = np.geomspace(1e-3 / tau.max(), 1.0 / design.interval_s, 6000)
        h2 = np.abs(self.rate_response(design, f)) ** 2
        psd = 2.0 * h2 * (thermal ** 2 + pickoff ** 2 * (1.0 + (2.0 * math.pi * f / lam) ** 2 if lam > 0 else 1.0))
        out = np.empty(len(tau))
        for k, t in enumerate(tau):
            x = math.pi * f * t
            kern = np.where(x < 20.0, np.sin(np.minimum(x, 20.0)) ** 4, 0.375) / x ** 2
            out[k] = 2.0 * np.trapezoid(psd * kern, f)
        return out

    def white_mean_variance(self, design, average_s: float) -> float:
        # the loop passes the white noise flat far beyond 1 / T: N^2 / T for both sources
        thermal, pickoff = design.angle_random_walk()
        return (thermal ** 2 + pickoff ** 2) / average_s

    def bias_reason(self, config) -> str | None:
        return None           # the loop nulls the quadrature a frequency split makes

    def forcer_gain(self, config, axis: str, force_m_s2) -> np.ndarray:
        """The rebalance forcers' first-harmonic gain at specific forces ``force_m_s2`` (n, 3), relative to
        the centred ring [-] (docs/model.md section 13): over the forcer rows of the ring's electrode table
        (:func:`forcer_rows`, their areas with the n = 1 tolerance), each eps0 a_j / 2 / g_j^2 with the gap
        g_j = d - t . (cos theta_j, sin theta_j) (a merged opposite pair as the kernel takes it,
        :func:`.model.shifted_force_factor`), the ring's quasi-static translation t = offset - (m / k) (e_k . f)
        along its plane axes (support stiffness k (1 +- m_k / 2))."""
        f = np.atleast_2d(np.asarray(force_m_s2, dtype=float))
        tp = translation_params(config, axis)
        trans = [tp[f'off{k}'] + f @ np.array([tp[f'tr{k}{name}'] for name in 'xyz']) for k in (1, 2)]
        table = config.electrode_table()
        rows = table[forcer_rows(table)]
        gap, coef = rows[:, COL['gap']], rows[:, COL['coef']]
        shift = trans[0][:, None] * rows[:, COL['c1']] + trans[1][:, None] * rows[:, COL['s1']]
        return (coef * shifted_force_factor(gap, shift, rows)).sum(axis=-1) / (coef / gap ** 2).sum()

    def nonlinear_scale_factor(self, design) -> float:
        """The scale-factor error the ring's nonlinearity gives the rebalance [-]: u_r's -(kappa/2) A^2 moves
        the forcers' gap (cos n theta = 0 there) by kappa |a|^2 / 4 (1 + cos 2 w t); to first order in it the
        forcer's first harmonic (a phasor u in quadrature with a) is u (1 - 2 d0 / g) + (d0 / g) u = u
        (1 - d0 / g), d0 = kappa |a|^2 / 4, and the command reads high by d0 / g (docs/model.md section 11)."""
        d0 = design.coeffs.kappa * design.amplitude_set_m ** 2 / 4.0
        return d0 / design.config.electrodes.gap_m

    def scale_factor_physics(self, design, temperature_k: float, force_m_s2=(0.0, 0.0, 0.0)) -> tuple:
        """The rebalance force equals the Coriolis force whatever the ring's frequency and damping
        (docs/model.md section 11); the command is scaled by the forcers' gain at the specific force (the ring
        sags on its support, section 13) and reads high by :meth:`nonlinear_scale_factor`."""
        config = design.config
        sag = 1.0 / float(self.forcer_gain(config, design.axis, [force_m_s2])[0])
        nonlinear = self.nonlinear_scale_factor(design)
        return sag * (1.0 + nonlinear), (f'the physics: the forcers\' gain at the specific force, {sag - 1.0:+.3g} '
                                         f'(docs/model.md section 13), and the ring\'s nonlinearity, kappa |a|^2 / '
                                         f'(4 gap) = {nonlinear:+.3g} (section 11)')

    def tempco_note(self) -> str:
        return '; force-to-rebalance: the physics adds none'

    def vibration_scale_factor_change(self, design, static_m_s2, amplitude_m_s2, hz: float) -> tuple:
        """Above the loop's bandwidth the loop sees the mean forcer gain, kf(g) / <kf(g + a sin)> - 1; below
        it, it follows, <kf(g) / kf(g + a sin)> - 1 (the two agree to leading order, -3 <D^2> / gap^2)."""
        config = design.config
        gravity = np.asarray(static_m_s2, dtype=float)
        phase = np.linspace(0.0, 2.0 * math.pi, VIBRATION_PHASES, endpoint=False)
        forces = gravity + np.sin(phase)[:, None] * np.asarray(amplitude_m_s2)[None, :]
        kf = self.forcer_gain(config, design.axis, forces)
        ref = self.forcer_gain(config, design.axis, [gravity])[0]
        change = float(ref / np.mean(kf) - 1.0) if hz >= config.loops.bandwidth_hz else float(np.mean(ref / kf) - 1.0)
        return change, 'the forcer pair\'s mean gain under the ring\'s translation, in closed form (docs/model.md ' \
                       'section 13)'
