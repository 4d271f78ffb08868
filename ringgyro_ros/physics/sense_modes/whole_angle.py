"""Whole-angle (``whole_angle``): the pattern precesses freely, held by energy and quadrature loops; the rate
is read from the pattern angle (docs/whole_angle.md)."""
from __future__ import annotations

import math

import numpy as np

from ... import kernel
from ...errors import ConfigError
from .. import inertia, linear, loops
from ..model import COL, ROLE_DRIVE, ROLE_FORCER, ModalCoefficients
from .base import SenseMode, boxcar, forcer_acceleration_per_volt, forcer_rows, require_forcers, with_forcer_phasor


class WholeAngleSense(SenseMode):
    """Whole-angle (rate-integrating) operation (docs/whole_angle.md): the pattern precesses freely at
    -k Omega against the case; an energy loop holds E, a quadrature loop nulls Q, the PLL holds the
    reference on the ring's phase, all from the pattern's frame; the rate is -dtheta / (k T_o) - Omega_v.

    The mode runs the drive electrodes itself (the kernel's whole-angle case: the energy force along the
    antinode is a complex voltage phasor on the drive electrodes for A and on the 45/225 degree forcers for
    B); it needs ``drive.mode`` pll_agc, whose PLL fields and lock detector it uses (the AGC does not run).
    """

    name = 'whole_angle'
    summary = ('the pattern precesses freely, held by energy and quadrature loops; the rate is read from the '
               'pattern angle')
    closed = True
    keeps_lag = False

    def validate(self, config) -> None:
        lc = config.loops
        if lc.drive_mode != 'pll_agc':
            msg = (f'sense.mode whole_angle needs drive.mode pll_agc (its PLL; the mode\'s energy loop replaces the '
                   f'AGC), not {lc.drive_mode}')
            raise ConfigError(msg)
        require_forcers(config, self.name, 'drive electrodes and 45/225 deg forcers')

    def describe(self, config) -> str:
        lc = config.loops
        vp = f', virtual precession {lc.virtual_rate_rad_s:g} rad/s' if lc.virtual_rate_rad_s else ''
        quad = '' if lc.quadrature_loop else ', quadrature loop off'
        return f'{self.name} (k = {self.angular_gain_of(config):.4g}{vp}{quad})'

    def mark_roles(self, table: np.ndarray) -> None:
        table[forcer_rows(table), COL['role']] = ROLE_FORCER

    # ---- its figures -------------------------------------------------------------------------------

    @staticmethod
    def angular_gain_of(config) -> float:
        """The angular gain k [-] of ``config``'s ring (:func:`.inertia.angular_gain`)."""
        return inertia.angular_gain(ModalCoefficients.from_ring(config.ring), config.ring.mode_number)

    def angular_gain(self, design) -> float:
        """The angular gain k = g1 / (2 m0 n) [-] of the design: the pattern turns at -k Omega."""
        return inertia.angular_gain(design.design_coeffs, design.config.ring.mode_number)

    @staticmethod
    def pattern_drift_rad_s(config, theta_rad, q_over_e=0.0):
        """The angle-dependent drift of the pattern angle, d theta / dt at zero rate [rad/s], at pattern angles
        ``theta_rad`` (n,) [rad] (docs/whole_angle.md section 4): the damping split's
        (Delta(1/tau) / (2n)) sin 2n(theta - theta_tau) and, with quadrature ``q_over_e`` = Q/E left (scalar or
        (n,)), the frequency split's -(Delta omega / (2n)) (Q / sqrt(E^2 - Q^2)) cos 2n(theta - theta_omega)."""
        imp, n = config.imperfections, config.ring.mode_number
        th = np.asarray(theta_rad, dtype=float)
        q = np.asarray(q_over_e, dtype=float)
        damping = (imp.damping_split_per_s / (2.0 * n)) * np.sin(2 * n * (th - math.radians(imp.damping_axis_deg)))
        dw = 2.0 * math.pi * imp.frequency_split_hz
        chi = 2 * n * (th - math.radians(imp.stiffness_axis_deg))
        split = -(dw / (2.0 * n)) * q / np.sqrt(1.0 - q * q) * np.cos(chi)
        return damping + split

    def drift_rate_rad_s(self, config, theta_rad, q_over_e=0.0):
        """The angle-dependent drift as the rate output reads it, -(d theta / dt) / k [rad/s], at pattern angles
        ``theta_rad`` (n,) [rad] (:meth:`pattern_drift_rad_s`)."""
        return -self.pattern_drift_rad_s(config, theta_rad, q_over_e) / self.angular_gain_of(config)

    def drift_amplitude_rad_s(self, config) -> float:
        """The damping split's angle-dependent bias amplitude, |Delta(1/tau)| / (2 n k) [rad/s]."""
        return abs(config.imperfections.damping_split_per_s) / (2.0 * config.ring.mode_number
                                                                 * self.angular_gain_of(config))

    def lock_in_threshold_rad_s(self, config) -> float:
        """The dead zone's half width Omega_L = |Delta(1/tau)| / (2 n k) [rad/s] (Adler's equation; the same
        figure as :meth:`drift_amplitude_rad_s`): below it the pattern locks to the less damped axis."""
        return self.drift_amplitude_rad_s(config)

    @staticmethod
    def locked_rate_rad_s(omega_rad_s, lock_in_rad_s: float, virtual_rate_rad_s: float = 0.0):
        """The mean output over whole slip periods at input ``omega_rad_s`` (n,) [rad/s]: sign(W) sqrt(W^2 -
        Omega_L^2) - Omega_v with W = Omega + Omega_v, 0 inside the dead zone (docs/whole_angle.md section 4)."""
        w = np.asarray(omega_rad_s, dtype=float) + virtual_rate_rad_s
        slip = np.sign(w) * np.sqrt(np.maximum(w * w - lock_in_rad_s ** 2, 0.0))
        return slip - virtual_rate_rad_s

    # ---- running it --------------------------------------------------------------------------------

    def configure(self, ctrl, i: int, design, config) -> None:
        e = design.table[forcer_rows(design.table)]
        m0 = design.coeffs.m0
        ctrl.kf[i] = forcer_acceleration_per_volt(design.table, m0)
        ctrl.kc[i] = design.kc
        ctrl.g1m[i] = design.design_coeffs.g1 / design.design_coeffs.m0
        ctrl.umax[i] = config.loops.forcer_v_max_v
        v0 = design.electrode_config.v_ac_v
        drive_rows = design.table[design.table[:, COL['role']] == ROLE_DRIVE]
        ka = complex(linear.drive_force_phasor(design.coeffs, drive_rows)[0]) / (m0 * v0)
        ctrl.wa_kA_re[i], ctrl.wa_kA_im[i] = ka.real, ka.imag
        ctrl.wa_f0[i] = abs(ka) * v0                 # the operating point's drive holds a_set
        lam = design.decay_rate_per_s
        kp, ki = design.loop_gains['energy']
        ctrl.wa_kpE[i], ctrl.wa_kiE[i] = kp / lam, ki / lam       # the plant's gain is lam, as the AGC's
        ctrl.wa_kpQ[i], ctrl.wa_kiQ[i] = design.loop_gains['quadrature']
        ctrl.wa_quad_on[i] = 1.0 if config.loops.quadrature_loop else 0.0
        ctrl.wa_vrate[i] = config.loops.virtual_rate_rad_s
        # the gap's terms of the force's first harmonic, which the electronics linearise (their own gaps and
        # biases): 3 u^2 / d^2 on the linear 2 V_dc v, 2 u / d on v^2
        for side, rows in (('A', drive_rows), ('B', e)):
            gap = float(np.mean(rows[:, COL['gap']]))
            getattr(ctrl, f'wa_nl{side}')[i] = 0.75 / gap ** 2
            getattr(ctrl, f'wa_mu{side}')[i] = 1.0 / (float(np.mean(rows[:, COL['vdc']])) * gap)

    def quadrature_hold_rad_s(self, design, theta_rad: float = 0.0) -> float:
        """The quadrature loop's integrator that holds the frequency split's disturbance with the pattern at
        ``theta_rad``: (Delta omega / 2) sin 2n(theta - theta_omega) [rad/s] (docs/whole_angle.md section 6)."""
        imp, n = design.config.imperfections, design.config.ring.mode_number
        dw = 2.0 * math.pi * imp.frequency_split_hz
        return 0.5 * dw * math.sin(2 * n * (theta_rad - math.radians(imp.stiffness_axis_deg)))

    def start(self, ctrl, i: int, design, omega_rad_s: float, phasor_a) -> None:
        # the standing wave along the drive axis, the energy force at the operating point's, the quadrature
        # integrator holding the split's disturbance there (the loop off: no quadrature force)
        ctrl.ftr_ir[i] = ctrl.ftr_ii[i] = ctrl.sense_out_re[i] = ctrl.sense_out_im[i] = 0.0
        ctrl.wa_iE[i] = 1.0
        ctrl.wa_iQ[i] = self.quadrature_hold_rad_s(design) if design.config.loops.quadrature_loop else 0.0
        # a steady start: the pattern has been turning at -nu (Omega + Omega_v), so the frame's prediction starts
        # with that interval's turn (2 psi half an interval before the first interval's centre); from rest it
        # waits for the first measured angle
        steady = abs(complex(phasor_a)) > 0.0
        turning = design.kc * (omega_rad_s + design.config.loops.virtual_rate_rad_s) * design.interval_s
        ctrl.wa_started[i] = 1.0 if steady else 0.0
        ctrl.wa_psi2[i] = turning if steady else 0.0
        # the first interval's forces (docs/whole_angle.md section 6) on the pattern at that interval's centre,
        # psi_c = -nu (Omega + Omega_v) T / 2 on a steady start: F / m0 = e^{i phi0} (i f0 e + s_Q J e) -
        # i wd (g1 / m0) Omega_v J w, s_Q = -2 wd a0 I_Q
        a = complex(phasor_a)
        unit = a / abs(a) if abs(a) > 0.0 else 1.0
        amp = design.amplitude_set_m
        psi = -0.5 * turning if steady else 0.0
        along = np.array([math.cos(psi), math.sin(psi)])
        across = np.array([-along[1], along[0]])
        wd = ctrl.wd[i]
        w = amp * unit * along
        force = (unit * (1j * ctrl.wa_f0[i] * along - 2.0 * wd * amp * ctrl.wa_iQ[i] * across)
                 - 1j * wd * ctrl.g1m[i] * ctrl.wa_vrate[i] * np.array([-w[1], w[0]]))
        ua = force[0] / complex(ctrl.wa_kA_re[i], ctrl.wa_kA_im[i])
        u = force[1] / ctrl.kf[i]
        ctrl.uA_re[i], ctrl.uA_im[i] = ua.real, ua.imag
        ctrl.u_re[i], ctrl.u_im[i] = u.real, u.imag

    def table_with_outputs(self, table: np.ndarray, ctrl, i: int) -> np.ndarray:
        out = with_forcer_phasor(table, ctrl, i)
        ua = complex(ctrl.uA_re[i], ctrl.uA_im[i])
        rows = out[:, COL['role']] == ROLE_DRIVE
        sign = np.where(out[rows, COL['c']] >= 0.0, 1.0, -1.0)      # the row's own phase, 0 or pi (push-pull)
        out[rows, COL['vac']] = abs(ua)
        out[rows, COL['cph']] = sign * (ua.real / abs(ua) if abs(ua) > 0 else 1.0)
        out[rows, COL['sph']] = sign * (ua.imag / abs(ua) if abs(ua) > 0 else 0.0)
        return out

    def start_phasor(self, phasor, design=None):
        # a standing wave along the drive axis (theta = 0) at the set amplitude and the steady state's phase:
        # the pattern is free, so the linear steady state's share of the rate's Coriolis force on B (which
        # takes amplitude from a) is not its start
        a = complex(phasor[0])
        amp = design.amplitude_set_m if design is not None else abs(a)
        return np.array([amp * a / abs(a) if abs(a) > 0.0 else 0.0, 0.0], dtype=complex)

    def held_amplitude(self, a, b):
        # the energy loop holds sqrt(E), whichever way the pattern points
        return np.sqrt(np.abs(a) ** 2 + np.abs(b) ** 2)

    def estimate(self, design, a, b, a_safe, command, angle_step_rad=None, angle_dt_s=None) -> np.ndarray:
        # the rate from the pattern angle's increment; the quadrature part is the quadrature loop's command
        k = self.angular_gain(design)
        dt = np.asarray(angle_dt_s, dtype=float)
        with np.errstate(divide='ignore', invalid='ignore'):
            rate = np.where(dt > 0.0, -np.asarray(angle_step_rad) / (k * np.where(dt > 0.0, dt, 1.0)), 0.0)
        return rate - design.config.loops.virtual_rate_rad_s + 1j * np.asarray(command).imag

    def at_limit(self, sat_bits) -> np.ndarray:
        bits = kernel.SAT_BITS['forcer'] | kernel.SAT_BITS['agc']
        return (np.asarray(sat_bits).astype(np.int64) & bits) != 0

    def limit_message(self, config, axis: str) -> str:
        return (f'{axis} ring: whole-angle forcers at their {config.loops.forcer_v_max_v:g} V or drive electrodes '
                f'at their {config.loops.v_ac_max_v:g} V limit; estimate not valid')

    def gains(self, config, lam: float, interval_s: float) -> dict:
        # the forces follow the ring's measured phase: the PLL's plant is the phase's integrator alone (no lam)
        lc = config.loops
        return {'pll': loops.design_pi(lc.pll_bandwidth_hz, 0.0, interval_s, loops.DRIVE_LOOP_DAMPING),
                'energy': loops.design_pi(lc.agc_bandwidth_hz, lam, interval_s, loops.DRIVE_LOOP_DAMPING),
                'quadrature': loops.design_pi(lc.bandwidth_hz, lam, interval_s)}

    def decay_rates(self, design) -> list:
        return [design.loop_gains['energy'][0], design.loop_gains['quadrature'][0]]

    # ---- what it predicts -------------------------------------------------------------------------

    def rate_response(self, design, freqs_hz, output_interval_s: float = 0.0) -> np.ndarray:
        """The angle follows the rate at once (no loop on it); the output differences two adjacent window means
        of the angle over T_o, (1 - e^{-sT}) / (sT) times the window's boxcar: the boxcar twice."""
        f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
        return boxcar(f, output_interval_s) ** 2

    def bandwidth_hz(self, design) -> float:
        return math.inf              # no loop bandwidth: the pattern's angle integrates the rate exactly

    def _pickoff_angle_sd(self, design, interval_s: float) -> float:
        """The rate-equivalent angle's readout noise per window mean over ``interval_s``, s_x / (nu a0 sqrt(T))
        [rad] (docs/whole_angle.md section 7)."""
        nc = design.config.noise
        if not nc.pickoff_on:
            return 0.0
        return nc.pickoff_density_m_rthz / (design.kc * design.amplitude_set_m * math.sqrt(interval_s))

    def sample_variance(self, design, interval_s: float) -> float:
        """(2/3) N^2 / T_o (the thermal random walk's window means differenced: the triangular kernel) plus
        2 s_x^2 / (nu^2 a0^2 T_o^3) (the readout's, blue) (docs/whole_angle.md section 7)."""
        thermal, _ = design.angle_random_walk()
        sd = self._pickoff_angle_sd(design, interval_s)
        return (2.0 / 3.0) * thermal ** 2 / interval_s + 2.0 * sd ** 2 / interval_s ** 2

    def white_avar(self, design, taus_s) -> np.ndarray:
        """N^2 / tau of the angle random walk and 3 sigma^2 / tau^2 of the readout's white angle noise."""
        tau = np.asarray(taus_s, dtype=float)
        thermal, _ = design.angle_random_walk()
        sd = self._pickoff_angle_sd(design, 1.0 / design.config.output_rate_hz)
        return thermal ** 2 / tau + 3.0 * sd ** 2 / tau ** 2

    def white_mean_variance(self, design, average_s: float) -> float:
        thermal, _ = design.angle_random_walk()
        sd = self._pickoff_angle_sd(design, 1.0 / design.config.output_rate_hz)
        return thermal ** 2 / average_s + 2.0 * sd ** 2 / average_s ** 2

    def bias_reason(self, config) -> str | None:
        imp = config.imperfections
        if imp.damping_split_per_s:
            return (f'whole_angle with a damping split: an angle-dependent drift of amplitude '
                    f'{self.drift_amplitude_rad_s(config):.3g} rad/s and lock-in below it (docs/whole_angle.md '
                    'section 4)')
        return None

    def scale_factor_physics(self, design, temperature_k: float, force_m_s2=(0.0, 0.0, 0.0)) -> tuple:
        return 1.0, ('the physics: none; the angular gain k = g1 / (2 m0 n) is the ring\'s geometry '
                     '(docs/whole_angle.md section 3)')

    def tempco_note(self) -> str:
        return '; whole-angle: the physics adds none (k is geometric)'

    def vibration_scale_factor_change(self, design, static_m_s2, amplitude_m_s2, hz: float) -> tuple:
        return 0.0, 'whole-angle reads the pattern angle: the forcers\' gain does not scale it'
