"""The interface every sense mode shares (:class:`SenseMode`, also the open loop's defaults) and the
helpers of the modes that drive the forcers. Units: SI."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...errors import ConfigError
from .. import noise
from ..model import COL, ROLE_FORCER, ModalCoefficients
from ..modes import Mode

SETTLE_PAD_TIME_CONSTANTS = 12.0
""":func:`ideal_output` pads the record this many of the response's time constants (1 / (2 pi bandwidth))
before (the first true rate: the ideal sensor starts settled) and after (its point reflection): the FFT's
wrap-around decays to below 1e-5 before it reaches the record."""
PAD_MIN_SAMPLES = 512
"""... and at least this many samples each side (the band-limited response's ringing decays as 1 / n)."""


def boxcar(f, output_interval_s: float):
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
        return mech * boxcar(f, output_interval_s)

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
                    '(docs/model.md sections 10, 13: harmonic balance gives it at the operating point, '
                    'b/a = -K_BA / (delta + i w c))')
        return None

    def scale_factor_physics(self, design, temperature_k: float, force_m_s2=(0.0, 0.0, 0.0)) -> tuple:
        """(the physics' share of the scale factor at die temperature ``temperature_k`` [K] and specific force
        ``force_m_s2`` (3,) [m/s^2] (1 at the reference), what it is) or (None, why there is none). Open loop,
        matched modes, the estimate scales as the design's damping coefficient over the ring's, c_ref / c with
        c = 2 zeta omega0 m0 of the ring as simulated at that temperature (the modulus and damping tempcos, the
        gas's damping at the design's pressure, any ambient condition the configuration holds; docs/model.md
        section 10): taken from the coefficients, so that no condition is written here again."""
        config = design.config
        imp, t = config.imperfections, config.temperature
        if imp.frequency_split_hz or t.split_coefficient_hz_per_k or imp.damping_split_per_s:
            return None, 'open loop with a mode split: its scale factor over temperature has no closed form here'
        there = dataclasses.replace(config, temperature=t.at(temperature_k))
        share = ModalCoefficients.from_ring(config.ring).c / there.operating_coefficients().c
        return share, (f'the physics: c_ref / c(T, p), {share - 1.0:+.3g}; open loop the model\'s own scale factor is '
                       'exact to about 1e-5 (docs/model.md section 11)')

    def tempco_note(self) -> str:
        """What the physics adds to the scale factor's temperature coefficient."""
        return ' and the open-loop physics, c_ref / c(T) (the modulus and damping tempcos), fitted alike'

    def vibration_scale_factor_change(self, design, static_m_s2, amplitude_m_s2, hz: float) -> tuple:
        """(the scale factor's change under a sine of ``amplitude_m_s2`` (3,) at ``hz`` about the static
        specific force ``static_m_s2`` (3,) [m/s^2], against the static force alone, what it is) or (None, why
        there is none)."""
        return None, 'open loop: the sense detuning under vibration has no closed form here'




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
