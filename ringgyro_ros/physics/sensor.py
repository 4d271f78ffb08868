"""The sensor chain: rings driven at resonance, demodulated, scaled to rate.

:class:`RingChannel` is one ring (one sensitive axis) stepped by the C kernel;
:class:`GyroSensor` holds one to three of them and is the incremental stepper every
front end uses (the offline simulator, the node, the bag converter)::

    sensor = GyroSensor(config)
    samples = sensor.advance_to(t_s, omega_body_rad_s)   # -> list[SensorSample]

Between calls the body rate is interpolated linearly from the previous value to the new
one (so the angular acceleration is the slope), and every output sample that falls due
in the interval is returned. Time is seconds since the sensor's start (callers with an
absolute clock subtract their epoch, which keeps full float64 resolution).

Signal chain per ring (docs/model.md, "Sensor chain"):

1. Drive at the drive-mode resonance of the simulated model (electrostatic softening
   included) unless a frequency is given; the integrator step is an integer fraction
   (1 / steps_per_cycle) of the drive period.
2. Demodulate A and B against the drive reference (cos, sin of the drive phase), with a
   one-cycle boxcar (exact carrier rejection) and integrate-and-dump over the output
   interval (the decimator): complex envelopes a, b with A(t) = Re(a e^{i phi(t)}).
3. Rate: b / a = r0 + G Omega (linearised model, :func:`.linear.rate_transfer`); the
   estimate is Re((b/a - r0) conj(G)) / |G|^2, ratiometric in the drive amplitude.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import kernel
from ..errors import ConfigError
from . import etd, linear
from .model import Electrode, ModalCoefficients, RingParameters, electrode_array, push_pull_layout

STATUS_OK = 0
STATUS_SETTLING = 1
STATUS_SATURATED = 2
STATUS_PULL_IN = 3
STATUS_NONFINITE = 4
STATUS_NAMES = {STATUS_OK: 'ok', STATUS_SETTLING: 'settling', STATUS_SATURATED: 'saturated',
                STATUS_PULL_IN: 'pull_in', STATUS_NONFINITE: 'nonfinite'}

AXES = {'x': (1.0, 0.0, 0.0), 'y': (0.0, 1.0, 0.0), 'z': (0.0, 0.0, 1.0)}
LAYOUTS = ('push_pull', 'drive_only', 'custom')

OMEGA_GRID_RAD_S = 2.0
"""The exact propagator (which includes the Coriolis coupling) is computed on a grid of rates
this far apart and interpolated linearly to each kernel call's mid-interval rate: the
interpolation error is second order in the spacing (measured 2e-11 to 3e-11 of the step
matrices; at most 1.4e-7 rad/s on the rate estimate)."""

DRIVE_LOST_FRACTION = 0.5
"""A settled drive amplitude outside [f, 1/f] times the operating point's means the ring has
left its operating point (e.g. jumped to the lower Duffing branch): the sample is then
reported as settling, not as a measurement."""

CHUNK_RATE_CHANGE_RAD_S = 0.1
"""Largest change of the input rate within one kernel call; the difference from the
call's mid-interval rate is treated by the explicit ETD stages (docs/model.md §6)."""

MAX_INPUT_RATE_RAD_S = 1000.0
"""Largest body rate accepted as input [rad/s] (57 000 deg/s, far beyond any sensor range):
larger values are refused as non-physical instead of overflowing the model."""

MATS_CACHE_SIZE = 256

SETTLE_DECADES = 4.0
"""A transient is over when it has decayed by 10^-4 (ln(1e4) amplitude time constants)."""


@dataclasses.dataclass(frozen=True)
class ElectrodeConfig:
    """Electrode layout and voltages (docs/model.md, "Electrodes").

    Attributes
    ----------
    layout : str
        ``push_pull`` (4 push-pull drive + 4 biased pickoffs), ``drive_only`` (the
        paper's four drive electrodes) or ``custom`` (the ``custom_*`` lists).
    gap_m, area_m2 : float
        Nominal gap d [m] and overlap area a [m^2] of every electrode.
    v_dc_v, v_ac_v : float
        Drive bias and drive amplitude [V].
    pickoff_bias_v : float
        DC bias of the pickoff electrodes (``push_pull``) [V].
    min_gap_fraction : float
        Pull-in is declared when a gap falls below this fraction of its nominal value.
    custom_angle_deg, custom_v_dc_v, custom_v_ac_v, custom_phase_deg : tuple of float
        One entry per electrode for ``custom``; drive voltages do not apply there.
    """

    layout: str = 'push_pull'
    gap_m: float = 5e-6
    area_m2: float = 30e-6 * 150e-6
    v_dc_v: float = 5.0
    v_ac_v: float = 0.1
    pickoff_bias_v: float = 5.0
    min_gap_fraction: float = 0.1
    custom_angle_deg: tuple = ()
    custom_v_dc_v: tuple = ()
    custom_v_ac_v: tuple = ()
    custom_phase_deg: tuple = ()

    def electrodes(self, mode_number: int) -> list[Electrode]:
        """The electrode list this configuration describes."""
        if self.layout == 'push_pull':
            return push_pull_layout(self.gap_m, self.area_m2, self.v_dc_v, self.v_ac_v,
                                    self.pickoff_bias_v, mode_number)
        if self.layout == 'drive_only':
            return push_pull_layout(self.gap_m, self.area_m2, self.v_dc_v, self.v_ac_v, None, mode_number)
        return [Electrode(math.radians(a), self.gap_m, self.area_m2, vdc, vac, math.radians(ph), 'custom')
                for a, vdc, vac, ph in zip(self.custom_angle_deg, self.custom_v_dc_v,
                                           self.custom_v_ac_v, self.custom_phase_deg)]

    def validate(self) -> None:
        """Raise ConfigError with a one-line reason for an unusable layout."""
        if self.layout not in LAYOUTS:
            msg = f'electrodes.layout must be one of {", ".join(LAYOUTS)}, got {self.layout!r}'
            raise ConfigError(msg)
        for name in ('gap_m', 'area_m2'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                msg = f'electrodes.{name} must be a positive finite number, got {value!r}'
                raise ConfigError(msg)
        for name, value in (('drive.v_dc', self.v_dc_v), ('drive.v_ac', self.v_ac_v),
                            ('sense.pickoff_bias_v', self.pickoff_bias_v)):
            if not (math.isfinite(value) and value >= 0.0):
                msg = f'{name} must be a finite voltage >= 0 V, got {value!r}'
                raise ConfigError(msg)
        if not 0.0 < self.min_gap_fraction < 1.0:
            msg = f'electrodes.min_gap_fraction must be in (0, 1), got {self.min_gap_fraction!r}'
            raise ConfigError(msg)
        if self.layout == 'custom':
            lengths = {len(self.custom_angle_deg), len(self.custom_v_dc_v), len(self.custom_v_ac_v),
                       len(self.custom_phase_deg)}
            if len(lengths) != 1 or 0 in lengths:
                msg = ('electrodes.custom.* must be non-empty lists of equal length '
                       '(angle_deg, v_dc_v, v_ac_v, phase_deg)')
                raise ConfigError(msg)
            values = (*self.custom_angle_deg, *self.custom_v_dc_v, *self.custom_v_ac_v, *self.custom_phase_deg)
            if not all(math.isfinite(v) for v in values):
                msg = 'electrodes.custom.* must contain finite numbers only'
                raise ConfigError(msg)


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Everything a :class:`GyroSensor` needs (built from the parameters file by
    :mod:`ringgyro_ros.config`)."""

    ring: RingParameters = RingParameters()
    electrodes: ElectrodeConfig = ElectrodeConfig()
    drive_frequency_hz: float = 0.0     # 0: the drive-mode resonance (softening included)
    steps_per_cycle: int = 8
    output_rate_hz: float = 200.0
    axes: tuple = ('x', 'y', 'z')
    range_rad_s: float = math.radians(300.0)
    start_steady_state: bool = True

    def validate(self) -> None:
        """Check the whole configuration, including the pull-in limit; raise ConfigError."""
        self.ring.validate()
        self.electrodes.validate()
        if not (math.isfinite(self.drive_frequency_hz) and self.drive_frequency_hz >= 0.0):
            msg = f'drive.frequency_hz must be >= 0 (0 = resonance), got {self.drive_frequency_hz!r}'
            raise ConfigError(msg)
        if int(self.steps_per_cycle) != self.steps_per_cycle or not 8 <= self.steps_per_cycle <= 1024:
            msg = f'integrator.steps_per_cycle must be an integer in [8, 1024], got {self.steps_per_cycle!r}'
            raise ConfigError(msg)
        if not (math.isfinite(self.output_rate_hz) and 1.0 <= self.output_rate_hz <= 10000.0):
            msg = f'output_rate_hz must be in [1, 10000] Hz, got {self.output_rate_hz!r}'
            raise ConfigError(msg)
        if not self.axes or len(set(self.axes)) != len(self.axes) or any(a not in AXES for a in self.axes):
            msg = f'axes must be distinct entries of x, y, z, got {list(self.axes)!r}'
            raise ConfigError(msg)
        if not (math.isfinite(self.range_rad_s) and self.range_rad_s > 0.0):
            msg = f'sense.range_rad_s must be > 0, got {self.range_rad_s!r}'
            raise ConfigError(msg)
        margin = self.pull_in_margin()
        if margin <= 0.0:
            msg = (f'electrode voltages beyond pull-in for gap {self.electrodes.gap_m:.3g} m: the electrostatic '
                   f'softening exceeds the ring stiffness (margin {margin:.3g}; '
                   f'pull-in bias about {pull_in_bias_v(self):.4g} V)')
            raise ConfigError(msg)
        f0_hz = self.ring.omega0_rad_s / (2.0 * math.pi)
        if self.drive_frequency_hz > 0.0 and abs(self.drive_frequency_hz / f0_hz - 1.0) > 0.5:
            msg = (f'drive.frequency_hz = {self.drive_frequency_hz:.6g} Hz is not within 50% of the ring '
                   f'frequency {f0_hz:.6g} Hz (0 = drive at resonance)')
            raise ConfigError(msg)


    def pull_in_margin(self) -> float:
        """Linearised stiffness margin to static pull-in of this drive [-] (1: no electrodes)."""
        coeffs = ModalCoefficients.from_ring(self.ring)
        n = self.ring.mode_number
        table = electrode_array(self.electrodes.electrodes(n), n, self.electrodes.min_gap_fraction)
        return linear.pull_in_margin(coeffs, table)


def pull_in_bias_v(config: SensorConfig) -> float:
    """The drive bias V_dc at which the linearised stiffness of a mode vanishes [V].

    Other voltages are held; found by bisection on :func:`linear.pull_in_margin` so it holds
    for any layout (used in the refusal message).
    """
    coeffs = ModalCoefficients.from_ring(config.ring)
    base = config.electrodes

    def margin(v):
        e = dataclasses.replace(base, v_dc_v=v)
        table = electrode_array(e.electrodes(config.ring.mode_number), config.ring.mode_number, e.min_gap_fraction)
        return linear.pull_in_margin(coeffs, table)

    lo, hi = 0.0, 1.0
    while margin(hi) > 0.0 and hi < 1e7:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin(mid) > 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


@dataclasses.dataclass
class RingSample:
    """One ring at one output sample (SI units; see ringgyro_msgs/msg/RingSample.msg)."""

    axis: str
    a_m: float
    a_dot_m_s: float
    b_m: float
    b_dot_m_s: float
    drive_amplitude_m: float
    drive_phase_rad: float
    sense_in_phase_m: float
    sense_quadrature_m: float
    true_rate_rad_s: float
    estimated_rate_rad_s: float
    drive_frequency_hz: float
    min_gap_m: float
    status: int
    status_message: str


@dataclasses.dataclass
class SensorSample:
    """All rings at one output instant ``t_s`` [s since sensor start]."""

    t_s: float
    rings: list


class RingChannel:
    """One ring: kernel state, drive, demodulator and rate scaling.

    Parameters
    ----------
    config : SensorConfig
    axis : str
        ``'x'``, ``'y'`` or ``'z'``: the body axis the ring senses.
    omega_initial_rad_s : float
        Rate about the axis at t = 0 (the steady start is computed for it) [rad/s].
    """

    def __init__(self, config: SensorConfig, axis: str, omega_initial_rad_s: float = 0.0):
        self.config = config
        self.axis = axis
        self.axis_vector = np.array(AXES[axis])
        self.coeffs = ModalCoefficients.from_ring(config.ring)
        self.params = self.coeffs.as_array()
        self.omega0_rad_s = config.ring.omega0_rad_s
        self.zeta_eff = self.coeffs.c / (2.0 * self.coeffs.m0 * self.omega0_rad_s)
        self.kstate = kernel.KernelState(config.steps_per_cycle)
        self.status = STATUS_OK
        self.status_message = ''
        self.settled_after_s = 0.0
        self._mats_cache: dict = {}
        self.configure_drive(config.electrodes, config.drive_frequency_hz)
        self.reset(omega_initial_rad_s)

    # ---- configuration -------------------------------------------------------------
    def configure_drive(self, electrodes: ElectrodeConfig, drive_frequency_hz: float) -> None:
        """Apply electrode voltages and drive frequency (keeps the ring's motion)."""
        n = self.config.ring.mode_number
        self.electrode_config = electrodes
        self.electrodes = electrode_array(electrodes.electrodes(n), n, electrodes.min_gap_fraction)
        fixed = 2.0 * math.pi * drive_frequency_hz if drive_frequency_hz > 0.0 else None
        self.point = linear.operating_point(self.coeffs, self.electrodes, fixed)
        wd = self.point.drive_omega_rad_s
        self.drive_omega_rad_s = wd
        self.step_s = 2.0 * math.pi / (wd * self.config.steps_per_cycle)
        self.kstate.io[kernel.IO_H] = self.step_s
        self.kstate.io[kernel.IO_WD] = wd
        self._last_mats = None
        self.gain, self.r0 = linear.rate_transfer(self.coeffs, self.electrodes, wd, self.point)
        self._gain_conj, self._inv_gain2 = self.gain.conjugate(), 1.0 / abs(self.gain) ** 2
        phasor = linear.drive_force_phasor(self.coeffs, self.electrodes) / self.coeffs.m0
        self.force = np.array([0.0, phasor[0], 0.0, phasor[1]], dtype=complex)
        self._mats_cache.clear()

    def _grid_matrices(self, key: int) -> np.ndarray:
        mats = self._mats_cache.get(key)
        if mats is None:
            if len(self._mats_cache) >= MATS_CACHE_SIZE:
                self._mats_cache.clear()
            lin = linear.linear_model(self.coeffs, self.electrodes, key * OMEGA_GRID_RAD_S)
            mats = etd.etd_matrices(lin.state_matrix(), self.step_s, self.omega0_rad_s, self.force,
                                    self.drive_omega_rad_s)
            self._mats_cache[key] = mats
        return mats

    def _matrices(self, omega_rad_s: float) -> np.ndarray:
        """Propagator at ``omega_rad_s``, linear between the grid rates around it."""
        if self._last_mats is not None and self._last_mats[0] == omega_rad_s:
            return self._last_mats[1]
        mats = self._interpolated(omega_rad_s)
        self._last_mats = (omega_rad_s, mats)
        return mats

    def _interpolated(self, omega_rad_s: float) -> np.ndarray:
        pos = omega_rad_s / OMEGA_GRID_RAD_S
        key = math.floor(pos)
        w = pos - key
        lo = self._grid_matrices(key)
        if w == 0.0:
            return lo
        return lo + w * (self._grid_matrices(key + 1) - lo)

    def reset(self, omega_initial_rad_s: float = 0.0) -> None:
        """Restart at t = 0: from the linear steady drive state (or rest), demodulator primed."""
        ks = self.kstate
        spc = self.config.steps_per_cycle
        ks.ring[:] = 0.0
        ks.io[kernel.IO_RINGPOS] = 0.0
        ks.io[kernel.IO_PHASE] = 0.0
        ks.io[kernel.IO_OMEGA] = omega_initial_rad_s
        ks.io[kernel.IO_OMEGA_DOT] = 0.0
        self.status = STATUS_OK
        self.status_message = ''
        if self.config.start_steady_state:
            q_static, phasor = linear.steady_state(self.coeffs, self.electrodes, omega_initial_rad_s,
                                                   self.drive_omega_rad_s, self.point)
            wd = self.drive_omega_rad_s
            ks.x[:] = [phasor[0].real + q_static[0], (1j * wd * phasor[0]).real,
                       phasor[1].real + q_static[1], (1j * wd * phasor[1]).real]
            # the harmonic-balance start is close only while the amplitude-dependent
            # (Duffing) frequency shift is small against the half-power bandwidth
            shift = 0.375 * self.coeffs.k3 * float(np.sum(np.abs(phasor) ** 2)) / self.coeffs.k
            self.settled_after_s = self.settle_time_s if shift > self.zeta_eff else 0.0
        else:
            ks.x[:] = 0.0
            self.settled_after_s = self.settle_time_s
        # one drive cycle of pre-roll fills the demodulator's boxcar, ending at t = 0
        ks.io[kernel.IO_T] = -spc * self.step_s
        ks.io[kernel.IO_MINGAP] = math.inf
        self._run(spc, 0.0)
        ks.io[kernel.IO_T] = 0.0
        ks.take_accumulated()

    @property
    def settle_time_s(self) -> float:
        """Time for a transient to decay by 10^-SETTLE_DECADES [s]."""
        return SETTLE_DECADES * math.log(10.0) / (self.zeta_eff * self.omega0_rad_s)

    @property
    def time_s(self) -> float:
        return float(self.kstate.io[kernel.IO_T])

    @property
    def stopped(self) -> bool:
        return self.status in (STATUS_PULL_IN, STATUS_NONFINITE)

    # ---- stepping ------------------------------------------------------------------
    def _run(self, nsteps: int, omega_dot: float, raw=None, marks=None, snaps=None) -> int:
        ks = self.kstate
        ks.io[kernel.IO_OMEGA_DOT] = omega_dot
        mid_rate = float(ks.io[kernel.IO_OMEGA]) + 0.5 * omega_dot * nsteps * self.step_s
        mats = self._matrices(mid_rate)
        status, done = kernel.run_trusted(ks, self.params, self.electrodes, mats, nsteps, raw, marks, snaps)
        if status == kernel.STATUS_PULL_IN:
            self.status = STATUS_PULL_IN
            self.status_message = (f'{self.axis} ring: an electrode gap fell below '
                                   f'{self.electrode_config.min_gap_fraction:g} of nominal '
                                   f'at t = {self.time_s:.6f} s (pull-in); ring stopped')
        elif status == kernel.STATUS_NONFINITE:
            self.status = STATUS_NONFINITE
            self.status_message = f'{self.axis} ring: non-finite state at t = {self.time_s:.6f} s; ring stopped'
        return done

    def sample(self, t_s: float, true_rate_rad_s: float) -> RingSample:
        """Close the current output interval (from the kernel's io) and return the sample."""
        acc, count, min_gap = self.kstate.take_accumulated()
        return self._sample_from(acc, count, self.kstate.x.tolist(), min_gap, t_s, true_rate_rad_s)

    def _sample_from(self, acc, count, x, min_gap, t_s, true_rate_rad_s, before_stop=False) -> RingSample:
        """The demodulated sample from accumulated boxcar sums ``acc`` (A cos, A sin, B cos,
        B sin) over ``count`` steps, the state ``x`` and the smallest gap. ``before_stop``:
        the interval ended before the step at which the ring stopped (not a stopped sample)."""
        x0, x1, x2, x3 = x
        wd_hz = self.drive_omega_rad_s / (2.0 * math.pi)
        stopped = self.stopped and not before_stop
        if count == 0:
            status = self.status if stopped else STATUS_SETTLING
            message = self.status_message if stopped else 'no integrator step in this output interval'
            return RingSample(self.axis, x0, x1, x2, x3, 0.0, 0.0, 0.0, 0.0, true_rate_rad_s, 0.0, wd_hz,
                              min_gap if math.isfinite(min_gap) else 0.0, status, message)
        ac, as_, bc, bs = (v / count for v in acc)
        a = complex(2.0 * ac, -2.0 * as_)
        b = complex(2.0 * bc, -2.0 * bs)
        amp = abs(a)
        if amp > 0.0:
            estimate = ((b / a - self.r0) * self._gain_conj).real * self._inv_gain2
            unit = self.gain * a
            unit_conj = unit.conjugate() / abs(unit)
            in_phase, quadrature = (b * unit_conj).real, (b * unit_conj).imag
        else:
            estimate = in_phase = quadrature = 0.0
        status, message = STATUS_OK, ''
        rng = self.config.range_rad_s
        if abs(estimate) > rng:
            estimate = math.copysign(rng, estimate)
            status, message = STATUS_SATURATED, f'{self.axis} ring: rate beyond the {rng:.4g} rad/s range'
        if stopped:
            status, message = self.status, self.status_message
        elif t_s < self.settled_after_s:
            status, message = STATUS_SETTLING, f'{self.axis} ring: settling until t = {self.settled_after_s:.3f} s'
        elif not DRIVE_LOST_FRACTION <= amp / self.point.drive_amplitude_m <= 1.0 / DRIVE_LOST_FRACTION:
            status = STATUS_SETTLING
            message = (f'{self.axis} ring: drive amplitude {amp:.3g} m is off its operating point '
                       f'{self.point.drive_amplitude_m:.3g} m (e.g. a Duffing jump); estimate not valid')
        return RingSample(self.axis, x0, x1, x2, x3, amp, math.atan2(a.imag, a.real), in_phase, quadrature,
                          true_rate_rad_s, estimate, wd_hz, min_gap, status, message)

    def advance_marked(self, t_s: float, omega_rad_s: float, sample_times, true_rates, raw_sink=None):
        """Integrate to ``t_s`` (rate linear to ``omega_rad_s``) and return the samples at
        ``sample_times`` (increasing, within the interval), in as few kernel calls as the
        rate's change allows: the kernel snapshots the demodulator at each sample's step."""
        ks = self.kstate
        t0 = self.time_s
        dt = t_s - t0
        samples = [None] * len(sample_times)
        if self.stopped or dt <= 0.0:
            if self.stopped:
                ks.io[kernel.IO_T] = max(t0, t_s)
            return [self.sample(t, w) for t, w in zip(sample_times, true_rates)]
        h = self.step_s
        omega_dot = (omega_rad_s - float(ks.io[kernel.IO_OMEGA])) / dt
        total = int(math.floor(dt / h + 1e-9))
        marks = [int(math.floor((t - t0) / h + 1e-9)) for t in sample_times]
        j = 0
        while j < len(marks) and marks[j] <= 0:       # a sample due before the next step
            samples[j] = self.sample(sample_times[j], true_rates[j])
            j += 1
        done_total = 0
        while done_total < total and not self.stopped:
            chunk = min(total - done_total, 1 << 16)
            drift = abs(omega_dot) * h * chunk
            if drift > CHUNK_RATE_CHANGE_RAD_S:
                chunk = max(1, int(chunk * CHUNK_RATE_CHANGE_RAD_S / drift))
            k = j
            while k < len(marks) and marks[k] <= done_total + chunk:
                k += 1
            rel = np.array(marks[j:k], dtype=np.float64) - done_total
            snaps = np.empty((k - j, 10))
            raw = np.empty((chunk, 5)) if raw_sink is not None else None
            done = self._run(chunk, omega_dot, raw, rel, snaps)
            if raw_sink is not None and done:
                raw_sink(raw[:done])
            for i in range(j, k):
                if marks[i] - done_total <= done:
                    row = snaps[i - j].tolist()
                    samples[i] = self._sample_from(row[0:4], row[4], row[5:9], row[9], sample_times[i],
                                                   true_rates[i], before_stop=marks[i] - done_total < done)
            j = k
            done_total += done
        for i, sample in enumerate(samples):           # not reached: the ring stopped
            if sample is None:
                samples[i] = self.sample(sample_times[i], true_rates[i])
        return samples

def check_rate(omega_body_rad_s) -> np.ndarray:
    """The body rate as a (3,) array; ConfigError unless finite and within MAX_INPUT_RATE_RAD_S."""
    w = np.asarray(omega_body_rad_s, dtype=float)
    if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(np.abs(w) > MAX_INPUT_RATE_RAD_S):
        msg = f'the body rate must be three finite numbers within +-{MAX_INPUT_RATE_RAD_S:g} rad/s'
        raise ConfigError(msg)
    return w


class GyroSensor:
    """One to three rings on body axes, sampled together at the output rate.

    Parameters
    ----------
    config : SensorConfig
        Validated on construction (ConfigError on a bad or unsafe configuration).
    omega_initial_rad_s : array_like, shape (3,)
        Body rate at t = 0 (x, y, z) [rad/s].
    """

    def __init__(self, config: SensorConfig, omega_initial_rad_s=(0.0, 0.0, 0.0)):
        config.validate()
        self.config = config
        self.omega_rad_s = check_rate(omega_initial_rad_s)
        self.rings = [RingChannel(config, ax, float(np.dot(AXES[ax], self.omega_rad_s))) for ax in config.axes]
        self.t_s = 0.0
        self._grid_t0_s = 0.0      # output samples at _grid_t0_s + k / output_rate_hz
        self._grid_index = 0

    def next_sample_time_s(self) -> float:
        return self._grid_t0_s + (self._grid_index + 1) / self.config.output_rate_hz

    def set_output_rate(self, output_rate_hz: float) -> None:
        """Change the output data rate [Hz]; the new grid starts at the current time, so the
        next sample closes the interval since the last one (nothing is emitted late)."""
        new = dataclasses.replace(self.config, output_rate_hz=output_rate_hz)
        new.validate()
        self._grid_t0_s = self.t_s
        self._grid_index = 0
        self.config = new
        for ring in self.rings:
            ring.config = new

    def set_drive(self, v_dc_v: float | None = None, v_ac_v: float | None = None,
                  drive_frequency_hz: float | None = None) -> None:
        """Change drive voltages [V] or frequency [Hz] while running (validated first)."""
        e = self.config.electrodes
        e = dataclasses.replace(e, v_dc_v=e.v_dc_v if v_dc_v is None else v_dc_v,
                                v_ac_v=e.v_ac_v if v_ac_v is None else v_ac_v)
        f = self.config.drive_frequency_hz if drive_frequency_hz is None else drive_frequency_hz
        new = dataclasses.replace(self.config, electrodes=e, drive_frequency_hz=f)
        new.validate()
        self.config = new
        for ring in self.rings:
            ring.config = new
            ring.configure_drive(e, f)
            t_now = ring.time_s
            if ring.stopped:
                # a ring that pulled in restarts on its (new) steady orbit, at the current time
                ring.reset(float(np.dot(ring.axis_vector, self.omega_rad_s)))
                ring.kstate.io[kernel.IO_T] = t_now
                ring.settled_after_s += t_now
            else:
                # the ring moves to its new orbit with the mode's time constant
                ring.settled_after_s = t_now + ring.settle_time_s

    def advance_to(self, t_s: float, omega_body_rad_s, raw_sink=None) -> list[SensorSample]:
        """Integrate every ring to ``t_s`` and return the samples that fell due.

        Parameters
        ----------
        t_s : float
            Target time [s since start]; earlier than the current time is a no-op.
        omega_body_rad_s : array_like, shape (3,)
            Body rate at ``t_s`` (x, y, z) [rad/s]; linear in time since the last call.
        raw_sink : callable, optional
            ``raw_sink(axis, steps)`` receives every integrator step, steps (n, 5).
        """
        omega_end = check_rate(omega_body_rad_s)
        t_start, omega_start = self.t_s, self.omega_rad_s
        if t_s <= t_start:
            return []
        rate = self.config.output_rate_hz
        times = []
        while True:
            t_next = self._grid_t0_s + (self._grid_index + 1 + len(times)) / rate
            if t_next > t_s:
                break
            times.append(t_next)
        bodies = [omega_start + (omega_end - omega_start) * ((t - t_start) / (t_s - t_start)) for t in times]
        per_ring = []
        for ring in self.rings:
            sink = (lambda steps, ax=ring.axis: raw_sink(ax, steps)) if raw_sink else None
            true_rates = [float(np.dot(ring.axis_vector, w)) for w in bodies]
            per_ring.append(ring.advance_marked(t_s, float(np.dot(ring.axis_vector, omega_end)), times,
                                                true_rates, sink))
        self._grid_index += len(times)
        self.t_s, self.omega_rad_s = t_s, omega_end
        return [SensorSample(t, [samples[i] for samples in per_ring]) for i, t in enumerate(times)]

