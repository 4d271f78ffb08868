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

:data:`SENSE_MODES` maps parameter values to instances; :func:`rate_response` and :func:`ideal_output`
give the configured sensor's response to any input rate. Units: SI.
"""
from __future__ import annotations

import math

import numpy as np

from .. import kernel
from ..errors import ConfigError
from . import loops, noise
from .frame import translation_params
from .model import COL, ROLE_FORCER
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

    def start_phasor(self, phasor):
        """The complex amplitudes (a, b) [m] a steady start takes."""
        return phasor

    def estimate(self, design, a, b, a_safe, command) -> np.ndarray:
        """The complex rate estimate (rate + i quadrature, rad/s) of samples with mean envelopes a, b [m]
        (``a_safe``: a where it is usable, 1 elsewhere) and the loop's mean output ``command`` [rad/s]
        (the rows' ``sense_out_re`` + i ``sense_out_im``)."""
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

    def describe(self, config) -> str:
        return f'{self.name} ({config.loops.bandwidth_hz:g} Hz)'

    def mark_roles(self, table: np.ndarray) -> None:
        table[forcer_rows(table), COL['role']] = ROLE_FORCER

    def configure(self, ctrl, i: int, design, config) -> None:
        e = design.table[forcer_rows(design.table)]
        m0 = design.design_coeffs.m0
        # B acceleration per forcer volt: the cross term 2 V_f v of (V_f + v)^2
        kf = float(np.sum(2.0 * e[:, COL['coef']] * e[:, COL['vdc']] * e[:, COL['s']] / e[:, COL['gap']] ** 2)) / m0
        ctrl.kf[i] = kf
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
        the centred ring [-] (docs/model.md section 13): the pair at 45 and 225 deg in the ring's plane, each
        a_j / g_j^2 with the gap g_j = d - t . (cos theta_j, sin theta_j), the ring's quasi-static translation
        t = offset - (m / k) (e_k . f) along its plane axes (support stiffness k (1 +- m_k / 2)), the areas
        with their n = 1 tolerance."""
        imp, e = config.imperfections, config.electrodes
        f = np.atleast_2d(np.asarray(force_m_s2, dtype=float))
        tp = translation_params(config, axis)
        trans = [tp[f'off{k}'] + f @ np.array([tp[f'tr{k}{name}'] for name in 'xyz']) for k in (1, 2)]
        gain = np.zeros(len(f))
        for theta_deg in (45.0, 225.0):
            th = math.radians(theta_deg)
            area = 1.0 + imp.electrode_area_mismatch * math.cos(th - math.radians(imp.electrode_area_axis_deg))
            gap = e.gap_m - (trans[0] * math.cos(th) + trans[1] * math.sin(th))
            gain += area / gap ** 2
        return gain / (2.0 / e.gap_m ** 2)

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


SENSE_MODES = registry((OpenLoopSense(), ForceRebalanceSense()), kernel.SENSE_MODES, 'sense')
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
