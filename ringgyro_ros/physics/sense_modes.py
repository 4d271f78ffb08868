"""Sense modes: how each ring's rate is read (parameter ``sense.mode``; docs/model.md sections 4, 9, 11).

Every mode is one class here, and one case in the kernel (``sense_ops`` in kernel/rg_controller.c),
matched by its ``name`` (:mod:`.modes`). A mode says what it needs of the configuration, which
electrodes it drives, how it fills and starts the controller, its rate estimate from the demodulated
samples, and what the tools need to know of it: its rate response H(f) and bandwidth, its settle time,
its noise (one sample's variance, a mean's, the Allan variance), its saturation rule and message, and
the physics' share of its scale factor:

- :class:`OpenLoopSense` (``open_loop``): the rate from the sense motion, b / a = r0 + G Omega
  (the paper's operation; matched modes answer with the 41 ms lag of the envelope).
- :class:`ForceRebalanceSense` (``force_rebalance``): forcers at 45/225 degrees null the sense motion;
  the rate is the rebalance command (the forcer's force over the Coriolis force per rad/s).
- :class:`WholeAngleSense` (``whole_angle``): the pattern precesses freely; energy and quadrature loops
  and the PLL hold it, and the rate is the pattern angle's increment, -dtheta / (k T_o) - Omega_v
  (docs/whole_angle.md).

:data:`SENSE_MODES` maps parameter values to instances; :func:`rate_response` and :func:`ideal_output`
give the configured sensor's response to any input rate. Units: SI.
"""
from __future__ import annotations

import math

import numpy as np

from .. import kernel
from ..errors import ConfigError
from . import inertia, linear, loops, noise
from .frame import translation_params
from .model import COL, ROLE_DRIVE, ROLE_FORCER, ModalCoefficients, shifted_force_factor
from .modes import Mode, registry

SETTLE_PAD_TIME_CONSTANTS = 12.0
""":func:`ideal_output` pads the record this many of the response's time constants (1 / (2 pi bandwidth))
before (the first true rate: the ideal sensor starts settled) and after (its point reflection): the FFT's
wrap-around decays to below 1e-5 before it reaches the record."""
PAD_MIN_SAMPLES = 512
"""... and at least this many samples each side (the band-limited response's ringing decays as 1 / n)."""


def _boxcar(f, output_interval_s: float):
    """The output decimator's mean over one output interval, referred to the sample's time."""
    if output_interval_s <= 0.0:
        return np.ones(len(f), dtype=complex)
    return np.sinc(f * output_interval_s) * np.exp(-1j * math.pi * f * output_interval_s)


class SenseMode(Mode):
    """The interface of a sense mode (the base is also the open loop's defaults)."""

    def validate(self, config) -> None:
        refuse_pattern_settings(config, self.name)

    # ---- running it --------------------------------------------------------------------------------

    def configure(self, ctrl, i: int, design, config) -> None:
        ctrl.kf[i] = 1.0

    def start(self, ctrl, i: int, design, omega_rad_s: float, phasor_a) -> None:
        """Start ring ``i``'s loop at rate ``omega_rad_s`` with the drive phasor ``phasor_a`` [m]."""
        ctrl.ftr_ir[i] = ctrl.ftr_ii[i] = ctrl.sense_out_re[i] = ctrl.sense_out_im[i] = 0.0
        ctrl.u_re[i] = ctrl.u_im[i] = 0.0

    def table_with_outputs(self, table: np.ndarray, ctrl, i: int) -> np.ndarray:
        """``table`` with the loop's present outputs applied (the kernel's apply, for steady starts)."""
        return table.copy()

    def start_phasor(self, phasor, design=None):
        """The complex amplitudes (a, b) [m] a steady start of ``design`` takes, from the linear steady state
        ``phasor`` with the loop's start outputs."""
        return phasor

    def held_amplitude(self, a, b):
        """The vibration amplitude the drive holds [m] of mean envelopes a, b (n,): |a|, the drive mode's."""
        return np.abs(a)

    def estimate(self, design, a, b, a_safe, command, angle_step_rad=None, angle_dt_s=None) -> np.ndarray:
        """The complex rate estimate (rate + i quadrature, rad/s) of samples with mean envelopes a, b [m]
        (``a_safe``: a where it is usable, 1 elsewhere), the loop's mean output ``command`` [rad/s]
        (the rows' ``sense_out_re`` + i ``sense_out_im``), and the pattern angle's increment from the last
        sample ``angle_step_rad`` [rad] over the span between the two samples' centres ``angle_dt_s`` [s]
        ((n,) each; :meth:`.readout.Readout.block`)."""
        return (b / a_safe - design.r0) * design.gain.conjugate() / abs(design.gain) ** 2

    def at_limit(self, sat_bits) -> np.ndarray:
        """Samples whose estimate is not valid because this mode's actuator is at its limit, from the rows'
        saturation bits (n,) (kernel.SAT_BITS)."""
        return np.zeros(len(sat_bits), dtype=bool)

    def limit_message(self, config, axis: str) -> str:
        """The message of a sample :meth:`at_limit`."""
        return f'{axis} ring: sense at its limit; estimate not valid'

    # ---- what it predicts -------------------------------------------------------------------------

    def rate_response(self, design, freqs_hz, output_interval_s: float = 0.0) -> np.ndarray:
        """H(j 2 pi f) of the rate estimate to the input rate at ``freqs_hz`` (n,), complex, with the output
        decimator's boxcar over ``output_interval_s`` (0: none). Open loop the sense envelope's pole
        p = lambda + i Delta (docs/model.md section 9): the estimate reads the component along G, whose
        response to a real rate is the mean of the pole's and its mirror's, (p / (p + s) + conj)/2."""
        f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
        p = design.sense_pole()
        s = 2j * math.pi * f
        mech = 0.5 * (p / (p + s) + p.conjugate() / (p.conjugate() + s))
        return mech * _boxcar(f, output_interval_s)

    def bandwidth_hz(self, design) -> float:
        """The -3 dB frequency of the sense mode alone (no decimator) [Hz]: lambda / (2 pi) for matched modes
        (|p| / (2 pi) for a real pole)."""
        p = design.sense_pole()
        return abs(p) / (2.0 * math.pi) if p.imag == 0.0 else p.real / (2.0 * math.pi)

    def sample_variance(self, design, interval_s: float) -> float:
        """Variance of one rate sample over an output interval [(rad/s)^2] (the Imu covariance)."""
        thermal, pickoff = design.angle_random_walk()
        pole = design.sense_pole()
        return noise.sample_rate_variance(thermal, pickoff, pole.real, interval_s, pole.imag)

    def white_avar(self, design, taus_s) -> np.ndarray:
        """The Allan variance of the white rate noise [(rad/s)^2] at ``taus_s`` [s]: the thermomechanical N
        through the sense pole (:func:`.noise.pole_white_adev`), the pickoff's white N_p^2 / tau."""
        tau = np.asarray(taus_s, dtype=float)
        thermal, pickoff = design.angle_random_walk()
        pole = design.sense_pole()
        return noise.pole_white_adev(thermal, pole.real, tau, pole.imag) ** 2 + pickoff ** 2 / tau

    def white_mean_variance(self, design, average_s: float) -> float:
        """The variance of a mean over ``average_s`` [s] of the white rate noise at rest [(rad/s)^2]: through
        the sense pole N^2 / T (1 - (1 - e^-x) / x), x = lambda T, and the pickoff's N_p^2 / T."""
        thermal, pickoff = design.angle_random_walk()
        x = design.sense_pole().real * average_s
        return thermal ** 2 / average_s * (1.0 - (1.0 - math.exp(-x)) / x) + pickoff ** 2 / average_s

    def allan_variance(self, design, taus_s) -> np.ndarray:
        """The Allan variance the configured noise gives the output [(rad/s)^2] at ``taus_s`` [s]: this mode's
        white part and the electronics' flicker and rate random walk (:func:`.noise.electronics_avar`)."""
        config = design.config
        tau = np.asarray(taus_s, dtype=float)
        white = self.white_avar(design, tau) if config.noise.enabled else np.zeros(len(tau))
        return white + noise.electronics_avar(config.noise, 1.0 / config.output_rate_hz, tau)

    def mean_variance(self, design, start_s: float, average_s: float) -> float:
        """The variance of a mean over ``average_s`` [s] from ``start_s`` [s] of the output at rest that the
        configured in-run noise gives [(rad/s)^2] (white, flicker and rate random walk in closed form)."""
        config = design.config
        if not config.noise.enabled:
            return 0.0
        return self.white_mean_variance(design, average_s) + noise.electronics_mean_variance(
            config.noise, 1.0 / config.output_rate_hz, start_s, average_s)

    def bias_reason(self, config) -> str | None:
        """Why this mode's physics biases the ring at zero rate, beyond what every mode shares (None: it
        does not). Open loop: a frequency split turns quadrature into bias as the sense mode detunes."""
        imp, t = config.imperfections, config.temperature
        if imp.frequency_split_hz or t.split_coefficient_hz_per_k:
            return ('open loop with a frequency split, quadrature turns into bias as the sense mode detunes '
                    '(docs/model.md sections 10, 13); that share has no closed form here')
        return None

    def scale_factor_physics(self, design, temperature_k: float, force_m_s2=(0.0, 0.0, 0.0)) -> tuple:
        """(the physics' share of the scale factor at die temperature ``temperature_k`` [K] and specific force
        ``force_m_s2`` (3,) [m/s^2] (1 at the reference), what it is) or (None, why there is none). Open loop,
        matched modes, the estimate scales as the design's damping coefficient over the ring's,
        c = 2 zeta omega0 m0: 1 / ((1 + d dT) sqrt(1 + a dT)) with the modulus and damping tempcos a, d
        (docs/model.md section 10)."""
        config = design.config
        imp, t = config.imperfections, config.temperature
        if imp.frequency_split_hz or t.split_coefficient_hz_per_k or imp.damping_split_per_s:
            return None, 'open loop with a mode split: its scale factor over temperature has no closed form here'
        dt = temperature_k - t.reference_k
        share = 1.0 / ((1.0 + t.damping_coefficient_per_k * dt) * math.sqrt(1.0 + t.modulus_coefficient_per_k * dt))
        return share, (f'the physics: c_ref / c(T), {share - 1.0:+.3g}; open loop the model\'s own scale factor is '
                       'exact to about 1e-5 (docs/model.md section 11)')

    def tempco_note(self) -> str:
        """What the physics adds to the scale factor's temperature coefficient."""
        return ' and the open-loop physics, c_ref / c(T) (the modulus and damping tempcos), fitted alike'

    def vibration_scale_factor_change(self, design, static_m_s2, amplitude_m_s2, hz: float) -> tuple:
        """(the scale factor's change under a sine of ``amplitude_m_s2`` (3,) at ``hz`` about the static
        specific force ``static_m_s2`` (3,) [m/s^2], against the static force alone, what it is) or (None, why
        there is none)."""
        return None, 'open loop: the sense detuning under vibration has no closed form here'


class OpenLoopSense(SenseMode):
    """The rate from b / a (docs/model.md section 4): Re((b/a - r0) conj(G)) / |G|^2."""

    name = 'open_loop'
    summary = "rate from the sense motion, the paper's operation"


def forcer_acceleration_per_volt(table: np.ndarray, m0: float) -> float:
    """The forcers' (:func:`forcer_rows`) B acceleration per volt of their AC phasor [m/s^2 per V]: the cross
    term 2 V_f v of (V_f + v)^2 over the gap squared, on modal mass ``m0`` [kg]."""
    e = table[forcer_rows(table)]
    return float(np.sum(2.0 * e[:, COL['coef']] * e[:, COL['vdc']] * e[:, COL['s']] / e[:, COL['gap']] ** 2)) / m0


def require_forcers(config, mode_name: str, layout_why: str) -> None:
    """ConfigError unless ``config`` has linear forcers: the consistent formulation, the push-pull layout
    (``layout_why`` says what of it the mode uses) and a pickoff bias."""
    if config.ring.formulation == 'paper':
        msg = (f'sense.mode {mode_name} needs model.formulation consistent (the paper\'s force Vac^2 cos has no '
               'linear forcer)')
        raise ConfigError(msg)
    if config.electrodes.layout != 'push_pull':
        msg = f'sense.mode {mode_name} needs electrodes.layout push_pull ({layout_why})'
        raise ConfigError(msg)
    if not config.electrodes.pickoff_bias_v > 0.0:
        msg = (f'sense.mode {mode_name} needs sense.pickoff_bias_v > 0 V: the forcers\' force is linear in their AC '
               'voltage through that bias')
        raise ConfigError(msg)


def with_forcer_phasor(table: np.ndarray, ctrl, i: int) -> np.ndarray:
    """``table`` (a copy) with ring ``i``'s forcer phasor u (ctrl.u_re + i ctrl.u_im) on its forcer rows."""
    out = table.copy()
    u = complex(ctrl.u_re[i], ctrl.u_im[i])
    rows = out[:, COL['role']] == ROLE_FORCER
    out[rows, COL['vac']] = abs(u)
    out[rows, COL['cph']] = u.real / abs(u) if abs(u) > 0 else 1.0
    out[rows, COL['sph']] = u.imag / abs(u) if abs(u) > 0 else 0.0
    return out


def refuse_pattern_settings(config, mode_name: str) -> None:
    """ConfigError if ``config`` sets what only whole-angle runs: virtual precession, the quadrature loop off."""
    lc = config.loops
    if lc.virtual_rate_rad_s != 0.0:
        msg = (f'sense.virtual_rate_rad_s = {lc.virtual_rate_rad_s:g} rad/s needs sense.mode whole_angle '
               f'(sense.mode {mode_name} holds the pattern still)')
        raise ConfigError(msg)
    if not lc.quadrature_loop:
        msg = f'sense.quadrature_loop false needs sense.mode whole_angle (sense.mode {mode_name} has no such loop)'
        raise ConfigError(msg)


def forcer_rows(table: np.ndarray) -> np.ndarray:
    """The electrodes at the B antinodes where sin(n theta) = +1 (45 and 225 degrees for n = 2)."""
    return table[:, COL['s']] > 0.5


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
        m0 = design.design_coeffs.m0
        ctrl.kf[i] = forcer_acceleration_per_volt(design.table, m0)
        ctrl.kc[i] = design.kc
        ctrl.g1m[i] = design.design_coeffs.g1 / m0
        ctrl.umax[i] = config.loops.forcer_v_max_v
        ctrl.ftr_kp[i], ctrl.ftr_ki[i] = design.loop_gains['ftr']

    def start(self, ctrl, i: int, design, omega_rad_s: float, phasor_a) -> None:
        rate = complex(omega_rad_s, 0.0)
        ctrl.ftr_ir[i], ctrl.ftr_ii[i] = rate.real, rate.imag
        ctrl.sense_out_re[i], ctrl.sense_out_im[i] = rate.real, rate.imag
        u = 1j * ctrl.wd[i] * ctrl.g1m[i] * rate * complex(phasor_a) / ctrl.kf[i]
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
        return _boxcar(f, output_interval_s) ** 2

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


SENSE_MODES = registry((OpenLoopSense(), ForceRebalanceSense(), WholeAngleSense()), kernel.SENSE_MODES, 'sense')
"""``sense.mode`` -> the mode; every name is also a case of the kernel's (kernel.SENSE_MODES)."""


# ---- the configured sensor's response ---------------------------------------------------------------

def rate_response(design, freqs_hz) -> np.ndarray:
    """H(j 2 pi f) of ring ``design``'s rate output to its input rate at ``freqs_hz`` (n,), complex: its sense
    mode's response with the output decimator's boxcar (the part's digital low-pass not included)."""
    return design.sense.rate_response(design, freqs_hz, 1.0 / design.config.output_rate_hz)


def ideal_output(design, true_rate_rad_s, start_rad_s: float | None = None) -> np.ndarray:
    """What a noise-free sensor with ring ``design``'s response reads for the true rate about its axis
    ``true_rate_rad_s`` (n,) [rad/s], sampled at the output rate: the series through :func:`rate_response`
    (by FFT), the ideal sensor settled before the record on ``start_rad_s``, the rate one output interval
    before the first sample (a sensor's start: the first sample falls an interval after it), or on the first
    value where it is None (held there SETTLE_PAD_TIME_CONSTANTS or PAD_MIN_SAMPLES; the record's
    continuation after it is its point reflection). Shape (n,)."""
    x = np.asarray(true_rate_rad_s, dtype=float)
    n = len(x)
    if n == 0:
        return x.copy()
    x0 = x[0] if start_rad_s is None else float(start_rad_s)
    rate_hz = design.config.output_rate_hz
    bandwidth = design.sense.bandwidth_hz(design)
    pad = int(math.ceil(SETTLE_PAD_TIME_CONSTANTS * rate_hz / (2.0 * math.pi * bandwidth))) if bandwidth > 0 else n
    pad = max(pad, PAD_MIN_SAMPLES)
    total = 1 << int(math.ceil(math.log2(n + 2 * pad)))
    # ahead of the record: settled on the start value; past its end: its point reflection about its last
    # sample (value and slope continuous, so the band limit rings nowhere near the record's end)
    padded = np.pad(np.concatenate([np.full(pad, x0), x]), (0, total - n - pad), mode='reflect', reflect_type='odd')
    f = np.fft.rfftfreq(total, 1.0 / rate_hz)
    y = np.fft.irfft(np.fft.rfft(padded) * rate_response(design, f), total)
    return y[pad:pad + n]
