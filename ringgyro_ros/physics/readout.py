"""The readout of one ring: from the steppers' demodulated rows to samples (docs/model.md sections 4-5, 9-10).

Per sample the kernel gives the mean complex envelopes a, b of A and B over the output interval and
the loops' means (:class:`ringgyro_ros.kernel.Rows`). The readout adds what the electronics do after
the resonator, in this order: the pickoff (readout) noise on a and b, the sense demodulator's phase
error, the rate estimate of the sense mode, the electronics' bias instability and rate random walk,
the axis' scale-factor error and turn-on bias (``triad.*``), their temperature coefficients, the
parametric g and g^2 sensitivities (``acceleration.*``), saturation at the range, the part's digital
low-pass and LSB; then it classifies each sample (:func:`classify`) and names why. No ROS imports.
"""
from __future__ import annotations

import math

import numpy as np

from .. import kernel
from . import noise
from .samples import Message, SampleBlock, Status

DRIVE_LOST_FRACTION = 0.5
"""A settled drive amplitude outside [f, 1/f] times the operating point's means the ring has left its
operating point (e.g. jumped to the lower Duffing branch): the sample is then reported as settling,
not as a measurement."""

TWO_PI = 2.0 * np.pi
"""The period of twice the modal angle [rad] (the pattern's unwrapping)."""


def _increments(first: float, values: np.ndarray) -> np.ndarray:
    """values[k] - values[k - 1] (n,), values[-1] taken as ``first``."""
    out = np.empty(len(values))
    out[0] = values[0] - first
    out[1:] = values[1:] - values[:-1]
    return out


class Readout:
    """The electronics of one ring (its own noise streams of the run's ``seed``; docs/model.md section 9).

    Parameters
    ----------
    design : RingDesign
    seed : int
    """

    def __init__(self, design, seed: int):
        self.design = design
        self.seed = seed
        config = design.config
        nc = config.noise
        self._pickoff = (np.random.default_rng(noise.stream(seed, design.axis, noise.STREAM_PICKOFF))
                         if nc.pickoff_on else None)
        self._electronics = None
        self._output = None
        self.configure_output(config.output_rate_hz)
        dt = config.temperature.delta_k
        triad = config.triad
        sigma = triad.turn_on_sigma_rad_s(design.axis)
        self.turn_on_bias_rad_s = (sigma * float(np.random.default_rng(
            noise.stream(seed, design.axis, noise.STREAM_TURN_ON)).standard_normal()) if sigma > 0.0 else 0.0)
        """This start's turn-on bias [rad/s]: drawn once from the seed (triad.turn_on_bias_rad_s, 1 sigma)."""
        self._sf_triad = triad.scale_factor(design.axis)
        self._sf = self._sf_triad * (1.0 + config.temperature.scale_factor_coefficient_per_k * dt)
        self._bias = config.temperature.bias_coefficient_rad_s_per_k * dt + self.turn_on_bias_rad_s
        self._g_rows = config.acceleration.rows(design.axis) if config.acceleration.active else None
        phase_error = config.imperfections.demodulator_phase_error_rad
        self._demod_turn = complex(math.cos(phase_error), -math.sin(phase_error))
        self._psi2 = 0.0
        """Twice the modal angle of the last sample with a pattern, unwrapped [rad] (the start: 0, the drive axis)."""
        self._angle_t = None
        """Its window's centre [s] (None: the start, the first window's beginning)."""
        self._window_end = None
        """The end of the last sample's window [s]: the windows are contiguous, so their centres follow from
        their spans (the carrier's end on a step, not on the sample's stamp)."""

    def restart(self, t_s: float) -> None:
        """The ring restarted at ``t_s`` [s] on its start orbit: the pattern angle starts again from the drive
        axis there (its unwrapping and the next increment do not reach across the restart)."""
        self._psi2 = 0.0
        self._angle_t = None
        self._window_end = t_s

    def pattern(self, a, b, t_s, span, valid):
        """(pattern angle unwrapped [rad], its increment from the last sample with a pattern [rad], the span
        between the two windows' centres [s], E [m^2], Q [m^2]) of samples with mean envelopes ``a``, ``b`` (n,)
        over windows of ``span`` (n,) [s] ending at ``t_s`` (n,) (docs/whole_angle.md section 1): 2 psi =
        atan2(S, R) unwrapped from sample to sample (and across calls), theta = psi / n. Samples not ``valid``
        or without a vibration (E = 0) hold the last angle (increment and span 0)."""
        n = len(t_s)
        ab = a * np.conj(b)
        aa = a.real * a.real + a.imag * a.imag
        bb = b.real * b.real + b.imag * b.imag
        energy = aa + bb
        ok = valid & (energy > 0.0)
        quadrature = 2.0 * ab.imag
        psi2 = np.arctan2(2.0 * ab.real, aa - bb)
        start = (t_s[0] - span[0] if n else 0.0) if self._window_end is None else self._window_end
        ends = start + np.cumsum(span)
        centre = ends - 0.5 * span
        twice_n = 2.0 * self.design.config.ring.mode_number
        if n:
            self._window_end = float(ends[-1])
        every = bool(ok.all())      # the running ring: no holds to place
        psi2_ok, centre_ok = (psi2, centre) if every else (psi2[ok], centre[ok])
        before = self._psi2
        if not len(psi2_ok):
            return np.full(n, before / twice_n), np.zeros(n), np.zeros(n), energy, quadrature
        first = int(np.argmax(ok))
        step = _increments(before, psi2_ok)
        step -= TWO_PI * np.rint(step / TWO_PI)          # the unwrapping: increments within +-pi
        angle = before + np.cumsum(step)
        dt = _increments(ends[first] - span[first] if self._angle_t is None else self._angle_t, centre_ok)
        self._psi2, self._angle_t = float(angle[-1]), float(centre_ok[-1])
        if every:
            return angle / twice_n, step / twice_n, dt, energy, quadrature
        held, steps, dts = np.full(n, before), np.zeros(n), np.zeros(n)
        held[ok], steps[ok], dts[ok] = angle, step, dt
        last = np.maximum.accumulate(np.where(ok, np.arange(n), -1))     # the held angle after each pattern sample
        held = np.where(last >= 0, held[np.maximum(last, 0)], before)
        return held / twice_n, steps / twice_n, dts, energy, quadrature

    def configure_output(self, output_rate_hz: float) -> None:
        """The per-sample processes, which depend on the output rate: electronics noise (retimed on a rate
        change, its state kept) and the output stage (rebuilt: its filter restarts primed)."""
        config = self.design.config
        nc = config.noise
        if self._electronics is not None:
            self._electronics.retime(1.0 / output_rate_hz)   # the processes go on
        elif nc.electronics_on:
            self._electronics = noise.ElectronicsNoise(
                nc, 1.0 / output_rate_hz, noise.stream(self.seed, self.design.axis, noise.STREAM_ELECTRONICS))
        out = config.output
        self._output = (noise.OutputStage(out.lowpass_hz, out.lsb_rad_s, output_rate_hz)
                        if out.lowpass_hz > 0.0 or out.lsb_rad_s > 0.0 else None)

    def block(self, rows: np.ndarray, t_s, true_rate_rad_s, stopped: Status | None, stop_message: str,
              settled_after_s: float, force_moments=None, die=None) -> SampleBlock:
        """Samples from one ring's kernel rows (nmarks, NROW) at times ``t_s`` (n,) [s].

        ``stopped``: the ring's status if it has stopped (PULL_IN, NONFINITE), with its message; rows whose
        ``before_stop`` is 0 carry it. ``force_moments``: the specific force's mean and mean square over each
        sample's interval ((n, 3) each; :meth:`.inputs.BodyInput.force_moments`), for the parametric g and
        g^2 sensitivities (``acceleration.*``). ``die``: (temperature (n,) [K], its rate (n,) [K/s]) of the
        die at the samples, for the electronics' tempcos (None: ``temperature.k`` throughout). The estimate
        is the sense mode's; the status is the first that applies of: stopped, no step in the interval,
        settling (a transient), drive loop not locked, the sense mode at its limit, drive off its operating point,
        saturated, ok (:func:`classify`).
        """
        design = self.design
        config = design.config
        C = kernel.ROW_COLUMN
        n = len(t_s)
        t_s = np.asarray(t_s, dtype=float)
        span = rows[:, C['span']]
        valid = span > 0.0
        a = rows[:, C['a_re']] + 1j * rows[:, C['a_im']]
        b = rows[:, C['b_re']] + 1j * rows[:, C['b_im']]
        if self._pickoff is not None and n:
            sd = config.noise.pickoff_density_m_rthz / np.sqrt(np.where(valid, span, 1.0))
            z = self._pickoff.standard_normal((n, 4)).T     # sample by sample: any call pattern
            a = a + np.where(valid, sd * (z[0] + 1j * z[1]), 0.0)
            b = b + np.where(valid, sd * (z[2] + 1j * z[3]), 0.0)
        if self._demod_turn != 1.0:
            b = b * self._demod_turn          # the sense demodulator's reference is off by its phase error
        amp = np.abs(a)
        good = valid & (amp > 0.0)
        a_safe = np.where(good, a, 1.0)
        loop_span = rows[:, C['loop_span']]
        has = loop_span > 0.0
        command = np.where(has, rows[:, C['sense_out_re']] + 1j * rows[:, C['sense_out_im']], 0.0)
        v_ac = np.where(has, rows[:, C['vac']], design.electrode_config.v_ac_v)
        drive_hz = np.where(has, rows[:, C['wd']], design.drive_omega_rad_s) / (2.0 * math.pi)
        locked = rows[:, C['locked']] != 0.0
        at_limit = design.sense.at_limit(rows[:, C['sat']])
        angle, angle_step, angle_dt, energy, quad_m2 = self.pattern(a, b, t_s, span, valid)
        complex_est = np.where(good, design.sense.estimate(design, a, b, a_safe, command, angle_step, angle_dt), 0.0)
        est = complex_est.real
        quad_rate = complex_est.imag
        if self._electronics is not None and n:
            est = est + np.where(good, self._electronics.next(n), 0.0)   # bias instability, rate random walk
        if die is not None and n:
            tc = config.temperature
            dt = die[0] - tc.reference_k
            sf = self._sf_triad * (1.0 + tc.scale_factor_coefficient_per_k * dt)
            bias = tc.bias_coefficient_rad_s_per_k * dt + tc.bias_rate_coefficient_rad_s_per_k_s * die[1]
            est = np.where(good, est * sf + bias + self.turn_on_bias_rad_s, 0.0)   # scale factor, turn-on, tempcos
        elif self._sf != 1.0 or self._bias != 0.0:
            est = np.where(good, est * self._sf + self._bias, 0.0)       # scale factor, turn-on bias, tempcos
        if self._g_rows is not None and force_moments is not None and n:
            mean, square = force_moments                                 # IEEE 1431 g and g^2 sensitivity
            est = np.where(good, est + mean @ self._g_rows[0] + square @ self._g_rows[1], 0.0)
        unit = design.gain * a_safe
        proj = b * unit.conjugate() / np.abs(unit)
        in_phase = np.where(good, proj.real, 0.0)
        quadrature = np.where(good, proj.imag, 0.0)
        phase = np.where(valid, np.arctan2(a.imag, a.real), 0.0)
        amp = np.where(valid, amp, 0.0)
        rng = config.range_rad_s
        saturated = np.abs(est) > rng
        est = np.clip(est, -rng, rng)
        if self._output is not None and n:
            est = self._output.apply(est, good)       # the part's digital low-pass and LSB
        min_gap = rows[:, C['min_gap']]
        min_gap = np.where(np.isfinite(min_gap) | valid, min_gap, 0.0)
        before_stop = rows[:, C['before_stop']] != 0.0
        with np.errstate(divide='ignore', invalid='ignore'):   # no operating amplitude (a layout with no AC drive)
            ratio = np.where(valid, design.sense.held_amplitude(a, b), 0.0) / design.point.drive_amplitude_m
        status, kind = classify(n, saturated, ratio, at_limit, locked,
                                t_s < settled_after_s, valid, None if stopped is None else ~before_stop,
                                stopped)
        ax = design.axis
        messages = {
            Message.NO_STEP: 'no integrator step in this output interval',
            Message.SETTLING: f'{ax} ring: settling until t = {settled_after_s:.3f} s',
            Message.DRIVE_OFF: (f'{ax} ring: drive amplitude {{amp:.3g}} m is off its operating point '
                                f'{design.point.drive_amplitude_m:.3g} m (e.g. a Duffing jump); estimate not valid'),
            Message.SATURATED: f'{ax} ring: rate beyond the {rng:.4g} rad/s range',
            Message.STOPPED: stop_message,
            Message.UNLOCKED: f'{ax} ring: drive loop not locked (acquiring)',
            Message.FORCER: design.sense.limit_message(config, ax),
        }
        x = np.ascontiguousarray(rows[:, [C['x0'], C['x1'], C['x2'], C['x3']]])
        return SampleBlock(axis=ax, axis_vector=design.nominal_axis, t_s=t_s, x=x, drive_amplitude_m=amp,
                           drive_phase_rad=phase, sense_in_phase_m=in_phase, sense_quadrature_m=quadrature,
                           true_rate_rad_s=np.asarray(true_rate_rad_s, dtype=float), estimated_rate_rad_s=est,
                           min_gap_m=min_gap, status=status, kind=kind, drive_frequency_hz=drive_hz,
                           messages=messages, quadrature_rate_rad_s=np.where(good, quad_rate, 0.0),
                           drive_v_ac_v=v_ac, drive_locked=locked, pattern_angle_rad=angle,
                           pattern_energy_m2=np.where(valid, energy, 0.0),
                           pattern_quadrature_m2=np.where(valid, quad_m2, 0.0))


def classify(n, saturated, amplitude_ratio, at_limit, locked, settling, valid, stopped_rows, stopped):
    """(status (n,), message kind (n,)) of the samples; a later condition overrides an earlier one
    (``at_limit``: the sense mode's actuator at its limit, :meth:`.sense_modes.SenseMode.at_limit`)."""
    status = np.zeros(n, dtype=np.int64)
    kind = np.zeros(n, dtype=np.int64)
    off = ~((amplitude_ratio >= DRIVE_LOST_FRACTION) & (amplitude_ratio <= 1.0 / DRIVE_LOST_FRACTION))
    for mask, code, message in ((saturated, Status.SATURATED, Message.SATURATED),
                                (off, Status.SETTLING, Message.DRIVE_OFF),
                                (at_limit, Status.SATURATED, Message.FORCER),
                                (~locked, Status.SETTLING, Message.UNLOCKED),
                                (settling, Status.SETTLING, Message.SETTLING),
                                (~valid, Status.SETTLING, Message.NO_STEP)):
        status[mask] = code
        kind[mask] = message
    if stopped is not None:
        status[stopped_rows] = stopped
        kind[stopped_rows] = Message.STOPPED
    return status, kind
