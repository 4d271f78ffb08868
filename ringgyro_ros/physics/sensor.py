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
from . import etd, linear, loops, noise
from .model import (
    Electrode,
    ModalCoefficients,
    RingParameters,
    electrode_array,
    merge_equivalent_electrodes,
    push_pull_layout,
)

STATUS_OK = 0
STATUS_SETTLING = 1
STATUS_SATURATED = 2
STATUS_PULL_IN = 3
STATUS_NONFINITE = 4
STATUS_NAMES = {STATUS_OK: 'ok', STATUS_SETTLING: 'settling', STATUS_SATURATED: 'saturated',
                STATUS_PULL_IN: 'pull_in', STATUS_NONFINITE: 'nonfinite'}

AXES = {'x': (1.0, 0.0, 0.0), 'y': (0.0, 1.0, 0.0), 'z': (0.0, 0.0, 1.0)}
LAYOUTS = ('push_pull', 'drive_only', 'custom')
FIDELITIES = ('carrier', 'envelope')
"""``carrier`` resolves every drive cycle (C ETDRK4); ``envelope`` steps the cycle-averaged
amplitude equations at the output rate (docs/model.md section 8)."""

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

    def table(self, mode_number: int) -> np.ndarray:
        """The kernel's electrode table of this configuration, equivalent electrodes merged
        (:func:`.model.merge_equivalent_electrodes`)."""
        return merge_equivalent_electrodes(electrode_array(self.electrodes(mode_number), mode_number,
                                                           self.min_gap_fraction))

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


def _require_finite(section, prefix: str) -> None:
    """ConfigError unless every field of the dataclass ``section`` is finite (named prefix.field)."""
    for field in dataclasses.fields(section):
        value = getattr(section, field.name)
        if not math.isfinite(value):
            msg = f'{prefix}.{field.name} must be finite, got {value!r}'
            raise ConfigError(msg)


@dataclasses.dataclass(frozen=True)
class Imperfections:
    """Manufacturing imperfections of the ring and the readout (docs/model.md section 10).

    The sensor's rate scaling is designed for the perfect ring: these show in its output as
    quadrature and bias, as in a real ring gyro before trimming.

    Attributes
    ----------
    frequency_split_hz : float
        Split Df between the two modes' natural frequencies [Hz].
    stiffness_axis_deg : float
        Physical angle of the stiffer principal axis from the drive axis [deg].
    damping_split_per_s : float
        Split Delta(1/tau) of the modes' amplitude decay rates [1/s].
    damping_axis_deg : float
        Physical angle of the damping principal axis [deg].
    demodulator_phase_error_rad : float
        Phase error of the sense demodulator's reference [rad].
    """

    frequency_split_hz: float = 0.0
    stiffness_axis_deg: float = 0.0
    damping_split_per_s: float = 0.0
    damping_axis_deg: float = 0.0
    demodulator_phase_error_rad: float = 0.0

    def validate(self) -> None:
        _require_finite(self, 'imperfection')
        if self.frequency_split_hz < 0.0 or self.damping_split_per_s < 0.0:
            msg = 'imperfection.frequency_split_hz and damping_split_per_s must be >= 0 (the axis angle sets the sign)'
            raise ConfigError(msg)

    def apply(self, coeffs: ModalCoefficients, mode_number: int) -> ModalCoefficients:
        return coeffs.with_imperfections(self.frequency_split_hz, math.radians(self.stiffness_axis_deg),
                                         self.damping_split_per_s, math.radians(self.damping_axis_deg), mode_number)


@dataclasses.dataclass(frozen=True)
class OutputConfig:
    """The digital output of a real part: ``lowpass_hz`` a second-order Butterworth corner at the
    output rate [Hz] (0 = off), ``lsb_rad_s`` the quantisation step [rad/s] (0 = off)."""

    lowpass_hz: float = 0.0
    lsb_rad_s: float = 0.0

    def validate(self, output_rate_hz: float) -> None:
        if not (math.isfinite(self.lowpass_hz) and 0.0 <= self.lowpass_hz < 0.5 * output_rate_hz):
            msg = (f'output.lowpass_hz must be in [0, output_rate_hz / 2) = [0, {0.5 * output_rate_hz:g}) Hz, '
                   f'got {self.lowpass_hz!r}')
            raise ConfigError(msg)
        if not (math.isfinite(self.lsb_rad_s) and self.lsb_rad_s >= 0.0):
            msg = f'output.lsb_rad_s must be >= 0 rad/s, got {self.lsb_rad_s!r}'
            raise ConfigError(msg)


@dataclasses.dataclass(frozen=True)
class Temperature:
    """The resonator's temperature and what it does (docs/model.md section 10).

    Attributes
    ----------
    k : float
        Operating temperature [K] (also the bath of the thermomechanical noise).
    reference_k : float
        Temperature the sensor was designed and calibrated at: the ring parameters given are
        this temperature's, and so is the rate scaling [K].
    modulus_coefficient_per_k : float
        Temperature coefficient of Young's modulus, dE/(E dT) [1/K]: w0 moves by half of it.
    bias_coefficient_rad_s_per_k : float
        Bias tempco of the electronics [rad/s/K].
    scale_factor_coefficient_per_k : float
        Scale-factor tempco of the electronics [1/K].
    """

    k: float = 300.0
    reference_k: float = 300.0
    modulus_coefficient_per_k: float = -60e-6
    bias_coefficient_rad_s_per_k: float = 0.0
    scale_factor_coefficient_per_k: float = 0.0

    @property
    def delta_k(self) -> float:
        return self.k - self.reference_k

    def validate(self) -> None:
        _require_finite(self, 'temperature')
        if self.k <= 0.0 or self.reference_k <= 0.0:
            msg = 'temperature.k and temperature.reference_k must be > 0 K'
            raise ConfigError(msg)
        if not 1.0 + self.modulus_coefficient_per_k * self.delta_k > 0.1:
            msg = (f'temperature.modulus_coefficient_per_k x (k - reference_k) = '
                   f'{self.modulus_coefficient_per_k * self.delta_k:.3g} leaves no stiffness')
            raise ConfigError(msg)

    def ring(self, ring: RingParameters) -> RingParameters:
        """``ring`` (given at the reference temperature) at the operating temperature."""
        factor = 1.0 + self.modulus_coefficient_per_k * self.delta_k
        return dataclasses.replace(ring, youngs_modulus_pa=ring.youngs_modulus_pa * factor)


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
    fidelity: str = 'carrier'
    noise: noise.NoiseConfig = noise.NoiseConfig()
    imperfections: Imperfections = Imperfections()
    temperature: Temperature = Temperature()
    output: OutputConfig = OutputConfig()
    loops: loops.LoopConfig = loops.LoopConfig()

    def validate(self) -> None:
        """Check the whole configuration, including the pull-in limit; raise ConfigError."""
        self.ring.validate()
        self.electrodes.validate()
        self.loops.validate()
        if self.loops.any_on:
            if self.ring.formulation == 'paper':
                msg = ('drive.mode pll_agc and sense.mode force_rebalance need model.formulation consistent '
                       '(the paper\'s force Vac^2 cos has no linear forcer)')
                raise ConfigError(msg)
            if self.loops.sense_on and self.electrodes.layout != 'push_pull':
                msg = 'sense.mode force_rebalance needs electrodes.layout push_pull (its 45/225 deg forcers)'
                raise ConfigError(msg)
            if self.loops.sense_on and not self.electrodes.pickoff_bias_v > 0.0:
                msg = ('sense.mode force_rebalance needs sense.pickoff_bias_v > 0 V: the forcers\' force is '
                       'linear in their AC voltage through that bias')
                raise ConfigError(msg)
            if self.loops.drive_on and self.electrodes.layout == 'custom':
                msg = 'drive.mode pll_agc needs electrodes.layout push_pull or drive_only (known drive electrodes)'
                raise ConfigError(msg)
        self.noise.validate()
        self.imperfections.validate()
        self.temperature.validate()
        decay = self.ring.damping_ratio * self.ring.omega0_rad_s if self.ring.formulation == 'consistent' else math.inf
        if self.imperfections.damping_split_per_s >= 2.0 * decay:
            msg = (f'imperfection.damping_split_per_s = {self.imperfections.damping_split_per_s:g} 1/s is at least '
                   f'twice the decay rate 1/tau = {decay:.4g} 1/s: one mode would have negative damping')
            raise ConfigError(msg)
        self.output.validate(self.output_rate_hz)
        if self.ring.formulation == 'paper' and self.noise.enabled:
            msg = ('noise needs model.formulation consistent: the paper\'s per-area equations have no physical '
                   'mass or damping to set it (set noise.enabled false)')
            raise ConfigError(msg)
        if not (math.isfinite(self.drive_frequency_hz) and self.drive_frequency_hz >= 0.0):
            msg = f'drive.frequency_hz must be >= 0 (0 = resonance), got {self.drive_frequency_hz!r}'
            raise ConfigError(msg)
        if self.fidelity not in FIDELITIES:
            msg = f'fidelity must be one of {", ".join(FIDELITIES)}, got {self.fidelity!r}'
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
        if margin > 0.0 and self.loops.drive_on:
            margin = dataclasses.replace(self, electrodes=dataclasses.replace(
                self.electrodes, v_ac_v=max(self.electrodes.v_ac_v, self.loops.v_ac_max_v))).pull_in_margin()
        if margin <= 0.0:
            msg = (f'electrode voltages beyond pull-in for gap {self.electrodes.gap_m:.3g} m: the electrostatic '
                   f'softening exceeds the ring stiffness (margin {margin:.3g}; '
                   f'pull-in bias about {pull_in_bias_v(self):.4g} V)')
            raise ConfigError(msg)
        # the perfect ring at the reference temperature (the rate scaling's design) must have a drive too
        n = self.ring.mode_number
        linear.operating_point(ModalCoefficients.from_ring(self.ring), self.electrodes.table(n), None)
        if self.loops.drive_on:
            agc_voltage(self.operating_coefficients(), self.electrodes, n, self.loops.amplitude_m,
                        self.loops.v_ac_max_v)        # a drive the AGC can hold
        f0_hz = self.ring.omega0_rad_s / (2.0 * math.pi)
        if self.drive_frequency_hz > 0.0 and abs(self.drive_frequency_hz / f0_hz - 1.0) > 0.5:
            msg = (f'drive.frequency_hz = {self.drive_frequency_hz:.6g} Hz is not within 50% of the ring '
                   f'frequency {f0_hz:.6g} Hz (0 = drive at resonance)')
            raise ConfigError(msg)


    def operating_coefficients(self) -> ModalCoefficients:
        """The modal coefficients of the ring as simulated: at the operating temperature, with its
        imperfections (the ``ring.*`` values are the reference temperature's, perfect ring)."""
        coeffs = ModalCoefficients.from_ring(self.temperature.ring(self.ring))
        return self.imperfections.apply(coeffs, self.ring.mode_number)

    def pull_in_margin(self) -> float:
        """Linearised stiffness margin to static pull-in of this drive [-] (1: no electrodes), for
        the ring as simulated (temperature and imperfections included)."""
        coeffs = self.operating_coefficients()
        n = self.ring.mode_number
        table = electrode_array(self.electrodes.electrodes(n), n, self.electrodes.min_gap_fraction)
        return linear.pull_in_margin(coeffs, table)


def agc_voltage(coeffs: ModalCoefficients, electrodes: ElectrodeConfig, mode_number: int, amplitude_m: float,
                v_ac_max_v: float):
    """(electrodes with the V_ac that holds ``amplitude_m`` at resonance, the set point [m]) for the
    AGC; amplitude 0: drive.v_ac's own amplitude. Harmonic balance, by rescaling (the amplitude is
    nearly proportional to V_ac). ConfigError when there is no drive to hold or the set point needs
    more than ``v_ac_max_v``."""
    n = mode_number

    def amplitude(e):
        return linear.operating_point(coeffs, e.table(n), None).drive_amplitude_m

    probe = electrodes if amplitude_m <= 0.0 else dataclasses.replace(
        electrodes, v_ac_v=electrodes.v_ac_v if electrodes.v_ac_v > 0.0 else 0.1)
    a0 = amplitude(probe)
    if not (math.isfinite(a0) and a0 > 0.0):
        msg = ('drive.mode pll_agc needs a drive to hold: drive.v_dc > 0 and, with drive.amplitude_m 0, '
               'drive.v_ac > 0 (use drive.mode open_loop for a ring at rest)')
        raise ConfigError(msg)
    if amplitude_m <= 0.0:
        return electrodes, a0
    v = probe.v_ac_v
    for _ in range(6):
        v *= amplitude_m / amplitude(dataclasses.replace(electrodes, v_ac_v=v))
    if not v <= v_ac_max_v:
        msg = (f'drive.amplitude_m = {amplitude_m:.4g} m needs V_ac = {v:.4g} V, beyond '
               f'drive.v_ac_max_v = {v_ac_max_v:g} V')
        raise ConfigError(msg)
    return dataclasses.replace(electrodes, v_ac_v=v), amplitude_m


def pull_in_bias_v(config: SensorConfig) -> float:
    """The drive bias V_dc at which the linearised stiffness of a mode vanishes [V].

    Other voltages are held; found by bisection on :func:`linear.pull_in_margin` so it holds
    for any layout (used in the refusal message).
    """
    coeffs = config.operating_coefficients()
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
    quadrature_rate_rad_s: float = 0.0
    drive_v_ac_v: float = 0.0
    drive_locked: bool = False


@dataclasses.dataclass
class SensorSample:
    """All rings at one output instant ``t_s`` [s since sensor start]."""

    t_s: float
    rings: list


@dataclasses.dataclass
class SampleBlock:
    """One ring's samples of one interval as arrays (n samples; SI units).

    ``kind`` says which status message applies (``MSG_*``); :meth:`ring_samples` turns the
    block into :class:`RingSample` objects, writers that only need numbers use the arrays.
    """

    axis: str
    t_s: np.ndarray
    x: np.ndarray                  # (n, 4): A [m], A' [m/s], B [m], B' [m/s] at t_s
    drive_amplitude_m: np.ndarray
    drive_phase_rad: np.ndarray
    sense_in_phase_m: np.ndarray
    sense_quadrature_m: np.ndarray
    true_rate_rad_s: np.ndarray
    estimated_rate_rad_s: np.ndarray
    min_gap_m: np.ndarray
    status: np.ndarray             # int, STATUS_*
    kind: np.ndarray               # int, MSG_*
    drive_frequency_hz: np.ndarray  # mean over the interval [Hz]
    messages: dict                 # MSG_* -> message text (drive-off: a format with {amp})
    quadrature_rate_rad_s: np.ndarray = None   # quadrature, rate-equivalent [rad/s]
    drive_v_ac_v: np.ndarray = None            # mean AC drive amplitude [V]
    drive_locked: np.ndarray = None            # bool: the drive loop is locked (open loop: True)

    def __len__(self) -> int:
        return len(self.t_s)

    def ring_samples(self) -> list:
        out = []
        for i in range(len(self.t_s)):
            kind = int(self.kind[i])
            message = self.messages.get(kind, '')
            if kind == MSG_DRIVE_OFF:
                message = message.format(amp=float(self.drive_amplitude_m[i]))
            x0, x1, x2, x3 = self.x[i].tolist()
            out.append(RingSample(
                self.axis, x0, x1, x2, x3, float(self.drive_amplitude_m[i]), float(self.drive_phase_rad[i]),
                float(self.sense_in_phase_m[i]), float(self.sense_quadrature_m[i]),
                float(self.true_rate_rad_s[i]), float(self.estimated_rate_rad_s[i]),
                float(self.drive_frequency_hz[i]), float(self.min_gap_m[i]), int(self.status[i]), message,
                float(self.quadrature_rate_rad_s[i]), float(self.drive_v_ac_v[i]), bool(self.drive_locked[i])))
        return out


MSG_NONE, MSG_NO_STEP, MSG_SETTLING, MSG_DRIVE_OFF, MSG_SATURATED, MSG_STOPPED, MSG_UNLOCKED, MSG_FORCER = range(8)


class _Channel:
    """What every fidelity shares: drive operating point, rate scaling, demodulation, status.

    Parameters
    ----------
    config : SensorConfig
    axis : str
        ``'x'``, ``'y'`` or ``'z'``: the body axis the ring senses.
    """

    def __init__(self, config: SensorConfig, axis: str, seed: int = 1):
        self.config = config
        self.axis = axis
        self.seed = seed
        nc = config.noise
        self._pickoff = (np.random.default_rng(noise.stream(seed, axis, noise.STREAM_PICKOFF))
                         if nc.pickoff_on else None)
        self._configure_output()
        self.axis_vector = np.array(AXES[axis])
        ring = config.temperature.ring(config.ring)
        self.coeffs = config.imperfections.apply(ModalCoefficients.from_ring(ring), config.ring.mode_number)
        self.design_coeffs = ModalCoefficients.from_ring(config.ring)
        """The perfect ring at the reference temperature: what the rate scaling assumes."""
        self.params = self.coeffs.as_array()
        dt = config.temperature.delta_k
        self._sf = 1.0 + config.temperature.scale_factor_coefficient_per_k * dt
        self._bias = config.temperature.bias_coefficient_rad_s_per_k * dt
        self._demod_turn = complex(math.cos(config.imperfections.demodulator_phase_error_rad),
                                   -math.sin(config.imperfections.demodulator_phase_error_rad))
        self.omega0_rad_s = ring.omega0_rad_s
        self.zeta_eff = self.coeffs.c / (2.0 * self.coeffs.m0 * self.omega0_rad_s)
        self.status = STATUS_OK
        self.status_message = ''
        self.settled_after_s = 0.0
        self.ctrl = None
        """The closed loops' buffer (:func:`.kernel.controller`; docs/model.md section 11)."""
        self.loop_gains = {}
        """Designed (kp, ki) per loop ('pll', 'agc', 'ftr'), as :func:`.loops.design_pi` gives them."""

    def _configure_output(self) -> None:
        """The per-sample processes, which depend on the output rate: electronics noise (retimed on
        a rate change, its state kept) and the output stage (rebuilt: its filter restarts primed)."""
        config = self.config
        nc = config.noise
        if getattr(self, '_electronics', None) is not None:
            self._electronics.retime(1.0 / config.output_rate_hz)   # the processes go on
        else:
            self._electronics = (noise.ElectronicsNoise(nc, 1.0 / config.output_rate_hz,
                                                        noise.stream(self.seed, self.axis, noise.STREAM_ELECTRONICS))
                                 if nc.electronics_on else None)
        out = config.output
        self._output = (noise.OutputStage(out.lowpass_hz, out.lsb_rad_s, config.output_rate_hz)
                        if out.lowpass_hz > 0.0 or out.lsb_rad_s > 0.0 else None)

    def _configure_point(self, electrodes: ElectrodeConfig, drive_frequency_hz: float) -> None:
        n = self.config.ring.mode_number
        lc = self.config.loops
        self.pll_start_hz = drive_frequency_hz if lc.drive_on else 0.0
        if lc.drive_on:
            # the PLL runs at resonance; the AGC holds the set point with V0 (drive.v_ac when the set point is 0)
            drive_frequency_hz = 0.0
            electrodes, self.amplitude_set_m = self._agc_voltage(electrodes, lc.amplitude_m)
        self.electrode_config = electrodes
        self.electrodes = electrodes.table(n)
        fixed = 2.0 * math.pi * drive_frequency_hz if drive_frequency_hz > 0.0 else None
        self.point = linear.operating_point(self.coeffs, self.electrodes, fixed)
        self.drive_omega_rad_s = self.point.drive_omega_rad_s
        # the rate scaling is the design's: the perfect ring at the reference temperature (imperfections
        # show as quadrature and bias, temperature as scale factor)
        design = linear.operating_point(self.design_coeffs, self.electrodes, fixed)
        self.gain, self.r0 = linear.rate_transfer(self.design_coeffs, self.electrodes, design.drive_omega_rad_s,
                                                  design)
        self._gain_conj, self._inv_gain2 = self.gain.conjugate(), 1.0 / abs(self.gain) ** 2
        if not lc.drive_on:
            self.amplitude_set_m = self.point.drive_amplitude_m

    def _agc_voltage(self, electrodes: ElectrodeConfig, amplitude_m: float):
        """:func:`agc_voltage` for this ring."""
        return agc_voltage(self.coeffs, electrodes, self.config.ring.mode_number, amplitude_m,
                           self.config.loops.v_ac_max_v)

    def _setup_loops(self, omega_rad_s: float, phasor_a, restart: bool) -> None:
        """Fill the controller buffer from the design at the current operating point. ``restart``:
        start the loops' state at this point (drive phasor ``phasor_a`` [m], rate ``omega_rad_s``);
        otherwise keep it and re-reference the integrators so that the outputs do not jump."""
        lc = self.config.loops
        C = kernel.CTRL
        wd_point = self.drive_omega_rad_s
        if self.ctrl is None:
            self.ctrl = kernel.controller(wd_point)
            stream = noise.stream(self.seed, self.axis, noise.STREAM_LOOP)
            self.ctrl[C['RNG']:C['RNG'] + 4] = noise.xoshiro_state(stream)
            restart = True
        c = self.ctrl
        cycles = loops.ticks_per_interval(wd_point)
        interval = cycles * 2.0 * math.pi / wd_point
        lam = self.design_coeffs.c / (2.0 * self.design_coeffs.m0)
        self.decay_rate_per_s = lam
        c[C['DRIVE_ON']] = float(lc.drive_on)
        c[C['SENSE_ON']] = float(lc.sense_on)
        c[C['TICK_S']] = interval
        c[C['TICK_STEPS']] = cycles * self.config.steps_per_cycle
        nc = self.config.noise
        # the loops read the pickoffs with their readout noise (as the demodulator does)
        c[C['NOISE_SD']] = nc.pickoff_density_m_rthz / math.sqrt(interval) if nc.pickoff_on and lc.any_on else 0.0
        n_rows = len(self.electrodes)
        drive_rows = np.abs(self.electrodes[:, 0]) > 0.5 if n_rows else np.zeros(0, bool)
        forcer_rows = self.electrodes[:, 1] > 0.5 if n_rows else np.zeros(0, bool)
        c[C['DRIVE_MASK']] = float(sum(1 << i for i in np.flatnonzero(drive_rows)))
        c[C['FORCER_MASK']] = float(sum(1 << i for i in np.flatnonzero(forcer_rows))) if lc.sense_on else 0.0
        v_ac = self.electrode_config.v_ac_v
        c[C['V0']] = c[C['VAC_REF']] = v_ac
        c[C['VAC_MAX']] = lc.v_ac_max_v
        c[C['A_SET']] = self.amplitude_set_m
        force = linear.drive_force_phasor(self.coeffs, self.electrodes)[0]
        c[C['FC']], c[C['FS']] = (force.real / abs(force), force.imag / abs(force)) if abs(force) > 0 else (1.0, 0.0)
        m0, g1 = self.design_coeffs.m0, self.design_coeffs.g1
        c[C['KC']] = g1 / (2.0 * m0)
        c[C['G1M']] = g1 / m0
        e = self.electrodes[forcer_rows] if n_rows else self.electrodes
        kf = float(np.sum(2.0 * e[:, 4] * e[:, 5] * e[:, 1] / e[:, 2] ** 2)) / m0 if len(e) else 0.0
        c[C['KF']] = kf if lc.sense_on else 1.0
        c[C['UMAX']] = lc.forcer_v_max_v
        c[C['WRANGE']] = loops.PLL_RANGE_FRACTION * wd_point
        # the detector's thresholds stand LOCK_NOISE_MARGIN filtered standard deviations of the readout
        # noise above zero, and no lower than LOCK_PHASE_RAD, LOCK_AMPLITUDE_FRACTION
        kf = min(1.0, 4.0 * interval / loops.LOCK_HOLD_S)
        filtered = c[C['NOISE_SD']] / self.amplitude_set_m * math.sqrt(kf / (2.0 - kf))
        c[C['LOCK_PHASE']] = max(loops.LOCK_PHASE_RAD, loops.LOCK_NOISE_MARGIN * filtered)
        c[C['LOCK_AMP']] = max(loops.LOCK_AMPLITUDE_FRACTION, loops.LOCK_NOISE_MARGIN * filtered)
        c[C['LOCK_HOLD_S']] = loops.LOCK_HOLD_S
        self.loop_gains = {}
        if lc.drive_on:
            kp, ki = loops.design_pi(lc.pll_bandwidth_hz, lam, interval, loops.DRIVE_LOOP_DAMPING)
            c[C['PLL_KP']], c[C['PLL_KI']] = kp, ki
            kp, ki = loops.design_pi(lc.agc_bandwidth_hz, lam, interval, loops.DRIVE_LOOP_DAMPING)
            c[C['AGC_KP']], c[C['AGC_KI']] = kp / lam, ki / lam      # the AGC's plant gain is lam
            self.loop_gains['pll'] = (c[C['PLL_KP']], c[C['PLL_KI']])
            self.loop_gains['agc'] = (kp, ki)
        if lc.sense_on:
            c[C['FTR_KP']], c[C['FTR_KI']] = loops.design_pi(lc.bandwidth_hz, lam, interval)
            self.loop_gains['ftr'] = (c[C['FTR_KP']], c[C['FTR_KI']])
        if restart:
            wd = 2.0 * math.pi * self.pll_start_hz if self.pll_start_hz > 0.0 else wd_point
            c[C['WC']] = wd_point
            c[C['WD']] = wd if lc.drive_on else wd_point
            c[C['PLL_I']] = c[C['WD']] - wd_point
            c[C['AGC_I']] = 1.0
            c[C['VAC']] = v_ac
            c[C['ACC']:C['ACC_T'] + 1] = 0.0
            c[C['OUT']:C['OUT_T'] + 1] = 0.0
            c[C['TICK_POS']] = 0.0
            rate = complex(omega_rad_s, 0.0) if lc.sense_on else 0.0
            c[C['FTR_I']], c[C['FTR_I'] + 1] = rate.real, rate.imag
            c[C['R']], c[C['R'] + 1] = rate.real, rate.imag
            u = 1j * c[C['WD']] * c[C['G1M']] * rate * complex(phasor_a) / c[C['KF']]
            c[C['U']], c[C['U'] + 1] = u.real, u.imag
            steady = abs(phasor_a) > 0.0 and self.pll_start_hz == 0.0
            c[C['LOCKED']] = float(steady or not lc.drive_on)
            c[C['LOCK_TIME']] = 0.0
            c[C['T_LOCKED']] = 0.0 if steady or not lc.drive_on else -1.0
            c[C['T_LOST']] = 0.0
            c[C['PHERR_F']], c[C['AMPERR_F']] = (0.0, 0.0) if steady or not lc.drive_on else (math.pi, 1.0)
            c[C['SAT']] = 0.0
        else:
            # bumpless: the integrators take up the change of centre and of V0
            c[C['WC']] = wd_point
            if lc.drive_on:
                # within the PLL's range about its new centre (a frequency beyond it starts at its edge)
                span = c[C['WRANGE']]
                c[C['PLL_I']] = min(max(c[C['WD']] - wd_point, -span), span)
                c[C['WD']] = wd_point + c[C['PLL_I']]
                c[C['AGC_I']] = c[C['VAC']] / v_ac
            else:
                c[C['WD']] = wd_point
                c[C['VAC']] = v_ac

    def _loop_clock_at(self, t_s: float) -> None:
        """A restart at ``t_s``: the acquisition (and a steady start's lock) dates from then."""
        C = kernel.CTRL
        self.ctrl[C['T_LOST']] = t_s
        if self.ctrl[C['T_LOCKED']] >= 0.0:
            self.ctrl[C['T_LOCKED']] = t_s

    def lock_status(self) -> tuple:
        """(locked, time to lock [s]): the drive loop's lock and how long its last acquisition took,
        from the start or the moment the lock was lost (nan while acquiring); (True, 0) open loop."""
        if not self.config.loops.drive_on:
            return True, 0.0
        C = kernel.CTRL
        c = self.ctrl
        locked, t_locked, t_lost = bool(c[C['LOCKED']]), float(c[C['T_LOCKED']]), float(c[C['T_LOST']])
        return locked, (t_locked - t_lost) if locked and t_locked >= t_lost else math.nan

    def forcer_table(self) -> np.ndarray:
        """The electrode table with the loops' present outputs applied (for steady states)."""
        table = self.electrodes.copy()
        if self.ctrl is None or not self.config.loops.sense_on:
            return table
        C = kernel.CTRL
        u = complex(self.ctrl[C['U']], self.ctrl[C['U'] + 1])
        rows = self.electrodes[:, 1] > 0.5
        table[rows, 6] = abs(u)
        table[rows, 7] = u.real / abs(u) if abs(u) > 0 else 1.0
        table[rows, 8] = u.imag / abs(u) if abs(u) > 0 else 0.0
        return table

    def _start_state(self, omega_initial_rad_s: float):
        """Static offset and complex amplitudes to start from, and when the start has settled; sets
        up the loops' state for that start (with force-to-rebalance, the start includes the forcer's
        steady force)."""
        _, phasor, _ = self._steady_start(omega_initial_rad_s, self.electrodes)
        self._setup_loops(omega_initial_rad_s, phasor[0], restart=True)
        q_static, phasor, settle = self._steady_start(omega_initial_rad_s, self.forcer_table())
        if self.config.loops.sense_on:
            # the rebalanced orbit: the loop holds b at zero (the linear start with the forcer's force
            # leaves 1e-4 of the open-loop motion, which the loop's gain turned into a 6e-4 transient)
            phasor = np.array([phasor[0], 0.0], dtype=complex)
        return q_static, phasor, settle

    def _steady_start(self, omega_initial_rad_s: float, table: np.ndarray):
        if self.config.start_steady_state:
            q_static, phasor = linear.steady_state(self.coeffs, table, omega_initial_rad_s,
                                                   self.drive_omega_rad_s, self.point)
            # the harmonic-balance start is close only while the amplitude-dependent
            # (Duffing) frequency shift is small against the half-power bandwidth
            shift = 0.375 * self.coeffs.k3 * float(np.sum(np.abs(phasor) ** 2)) / self.coeffs.k
            return q_static, phasor, self.settle_time_s if shift > self.zeta_eff else 0.0
        return np.zeros(2), np.zeros(2, dtype=complex), self.settle_time_s

    @property
    def settle_time_s(self) -> float:
        """Time for a transient to decay by 10^-SETTLE_DECADES [s]: at the envelope's decay rate, or
        with closed loops at the slowest loop's (a drive left open keeps the decay rate)."""
        lc = self.config.loops
        # the lag stays where a loop is open: the sense's (the estimate) or the drive's (its amplitude)
        closed = lc.sense_on and lc.drive_on and self.loop_gains
        rates = [] if closed else [self.zeta_eff * self.omega0_rad_s]
        if self.ctrl is not None and self.loop_gains:
            tick = float(self.ctrl[kernel.CTRL['TICK_S']])
            if lc.sense_on:
                rates.append(self.loop_gains['ftr'][0])      # kp / (s + kp): the lag is cancelled
            for name in ('pll', 'agc') if lc.drive_on else ():
                kp, ki = self.loop_gains[name]
                poles = loops.closed_loop_poles(self.decay_rate_per_s, tick, kp, ki)
                rates.append(-math.log(float(np.max(np.abs(poles)))) / tick)
        return SETTLE_DECADES * math.log(10.0) / min(rates)

    def angle_random_walk(self) -> tuple:
        """(thermomechanical, pickoff) angle random walk of this ring from the configured noise,
        analytic (:mod:`.noise`) [rad/s/sqrt(Hz)]; 0 for a source that is off."""
        nc = self.config.noise
        amp = self.point.drive_amplitude_m
        thermal = (noise.thermal_arw_rad_s(self.coeffs, nc.temperature_k, amp, self.config.ring.mode_number,
                                           self.drive_omega_rad_s) if nc.thermal_on else 0.0)
        pickoff = noise.pickoff_arw_rad_s(nc.pickoff_density_m_rthz, self.gain, amp) if nc.pickoff_on else 0.0
        return thermal, pickoff

    def sample_variance(self, interval_s: float) -> float:
        """Variance of one rate sample over an output interval [(rad/s)^2] (the Imu covariance)."""
        thermal, pickoff = self.angle_random_walk()
        if self.config.loops.sense_on:
            # force-to-rebalance: the Brownian force through the loop, the readout noise on the
            # loop's measurement e = -(b / a) / kc (per component s_x / sqrt(T) / (|a| kc))
            C = kernel.CTRL
            kp, ki = self.loop_gains['ftr']
            tick = float(self.ctrl[C['TICK_S']])
            e_sd = float(self.ctrl[C['NOISE_SD']]) / (self.amplitude_set_m * float(self.ctrl[C['KC']]))
            return loops.sample_variance(thermal, e_sd, self.decay_rate_per_s, tick, kp, ki, interval_s)
        pole = self.sense_pole()
        return noise.sample_rate_variance(thermal, pickoff, pole.real, interval_s, pole.imag)

    def sense_pole(self) -> complex:
        """The sense envelope's pole p = lambda + i Delta [1/s]: -1 / (n G), G the rate transfer
        (for matched modes lambda = zeta w0 and Delta = 0)."""
        p = -1.0 / (self.config.ring.mode_number * self.gain)
        return complex(abs(p.real), p.imag)

    @property
    def stopped(self) -> bool:
        return self.status in (STATUS_PULL_IN, STATUS_NONFINITE)

    def _stop(self, status: int) -> None:
        self.status = status
        if status == STATUS_PULL_IN:
            self.status_message = (f'{self.axis} ring: an electrode gap fell below '
                                   f'{self.electrode_config.min_gap_fraction:g} of nominal '
                                   f'at t = {self.time_s:.6f} s (pull-in); ring stopped')
        else:
            self.status_message = f'{self.axis} ring: non-finite state at t = {self.time_s:.6f} s; ring stopped'

    def demodulate(self, a, b, valid, x, min_gap, t_s, true_rate_rad_s, before_stop=None,
                   span_s=None, loop_rows=None) -> SampleBlock:
        """Samples from the mean complex envelopes over each output interval.

        Parameters
        ----------
        a, b : ndarray, complex, shape (n,)
            Mean envelopes of A and B over the interval, A = Re(a e^{i phi}) [m].
        valid : ndarray, bool, shape (n,)
            False where no integration step fell into the interval.
        x : ndarray, shape (n, 4)
            State at the sample time; ``min_gap`` (n,) smallest gap in the interval [m].
        t_s, true_rate_rad_s : ndarray, shape (n,)
        before_stop : ndarray, bool, shape (n,), optional
            Intervals that ended before the step at which the ring stopped.
        span_s : ndarray, shape (n,), optional
            Length of each interval [s]: the pickoff noise (if on) is added to a and b with
            s_x / sqrt(span) per component.
        loop_rows : ndarray, shape (n, 7), optional
            The controller's outputs over each interval, as the kernels write them: integrals of
            the rebalance command (rate, quadrature) [rad], of V_ac [V s] and of the drive
            frequency [rad], their span [s], the lock flag and the saturation bits.

        The estimate is Re((b/a - r0) conj(G)) / |G|^2 (module docstring); the status is,
        in this order: stopped, settling (transient), settling (drive off its operating
        point), saturated, ok.
        """
        n = len(t_s)
        valid = np.asarray(valid, dtype=bool)
        if self._pickoff is not None and n and span_s is not None:
            sd = self.config.noise.pickoff_density_m_rthz / np.sqrt(np.where(valid, span_s, 1.0))
            z = self._pickoff.standard_normal((n, 4)).T     # sample by sample: any call pattern
            a = a + np.where(valid, sd * (z[0] + 1j * z[1]), 0.0)
            b = b + np.where(valid, sd * (z[2] + 1j * z[3]), 0.0)
        if self._demod_turn != 1.0:
            b = b * self._demod_turn          # the sense demodulator's reference is off by its phase error
        amp = np.abs(a)
        good = valid & (amp > 0.0)
        a_safe = np.where(good, a, 1.0)
        lc = self.config.loops
        if loop_rows is not None and len(loop_rows):
            span = loop_rows[:, 4]
            has = span > 0.0
            inv = 1.0 / np.where(has, span, 1.0)
            command = np.where(has, (loop_rows[:, 0] + 1j * loop_rows[:, 1]) * inv, 0.0)
            v_ac = np.where(has, loop_rows[:, 2] * inv, self.electrode_config.v_ac_v)
            drive_hz = np.where(has, loop_rows[:, 3] * inv, self.drive_omega_rad_s) / (2.0 * math.pi)
            locked = loop_rows[:, 5] != 0.0
            forcer_limit = (loop_rows[:, 6].astype(np.int64) & kernel.SAT_FORCER) != 0
        else:
            command = np.zeros(n, dtype=complex)
            v_ac = np.full(n, self.electrode_config.v_ac_v)
            drive_hz = np.full(n, self.drive_omega_rad_s / (2.0 * math.pi))
            locked = np.ones(n, dtype=bool)
            forcer_limit = np.zeros(n, dtype=bool)
        if lc.sense_on:
            # force-to-rebalance: the rate is the rebalance command (the forcer's force over the
            # Coriolis force per rad/s, w g1 |a| / m0: docs/model.md section 11)
            complex_est = np.where(good, command, 0.0)
        else:
            complex_est = np.where(good, (b / a_safe - self.r0) * self._gain_conj * self._inv_gain2, 0.0)
        est = complex_est.real
        quad_rate = complex_est.imag
        if self._electronics is not None and n:
            est = est + np.where(good, self._electronics.next(n), 0.0)   # bias instability, rate random walk
        if self._sf != 1.0 or self._bias != 0.0:
            est = np.where(good, est * self._sf + self._bias, 0.0)       # electronics tempcos
        unit = self.gain * a_safe
        proj = b * unit.conjugate() / np.abs(unit)
        in_phase = np.where(good, proj.real, 0.0)
        quadrature = np.where(good, proj.imag, 0.0)
        phase = np.where(valid, np.arctan2(a.imag, a.real), 0.0)
        amp = np.where(valid, amp, 0.0)
        rng = self.config.range_rad_s
        status = np.zeros(n, dtype=np.int64)
        kind = np.zeros(n, dtype=np.int64)
        saturated = np.abs(est) > rng
        est = np.clip(est, -rng, rng)
        if self._output is not None and n:
            est = self._output.apply(est, good)       # the part's digital low-pass and LSB
        status[saturated] = STATUS_SATURATED
        kind[saturated] = MSG_SATURATED
        ratio = amp / self.point.drive_amplitude_m
        off = ~((ratio >= DRIVE_LOST_FRACTION) & (ratio <= 1.0 / DRIVE_LOST_FRACTION))
        status[off] = STATUS_SETTLING
        kind[off] = MSG_DRIVE_OFF
        status[forcer_limit] = STATUS_SATURATED
        kind[forcer_limit] = MSG_FORCER
        unlocked = ~locked
        status[unlocked] = STATUS_SETTLING
        kind[unlocked] = MSG_UNLOCKED
        settling = t_s < self.settled_after_s
        status[settling] = STATUS_SETTLING
        kind[settling] = MSG_SETTLING
        no_step = ~valid
        status[no_step] = STATUS_SETTLING
        kind[no_step] = MSG_NO_STEP
        if self.stopped:
            stopped = np.ones(n, dtype=bool) if before_stop is None else ~np.asarray(before_stop, dtype=bool)
            status[stopped] = self.status
            kind[stopped] = MSG_STOPPED
        messages = {
            MSG_NO_STEP: 'no integrator step in this output interval',
            MSG_SETTLING: f'{self.axis} ring: settling until t = {self.settled_after_s:.3f} s',
            MSG_DRIVE_OFF: (f'{self.axis} ring: drive amplitude {{amp:.3g}} m is off its operating point '
                            f'{self.point.drive_amplitude_m:.3g} m (e.g. a Duffing jump); estimate not valid'),
            MSG_SATURATED: f'{self.axis} ring: rate beyond the {rng:.4g} rad/s range',
            MSG_STOPPED: self.status_message,
            MSG_UNLOCKED: f'{self.axis} ring: drive loop not locked (acquiring)',
            MSG_FORCER: (f'{self.axis} ring: rebalance forcer at its {lc.forcer_v_max_v:g} V limit; '
                         'estimate not valid'),
        }
        return SampleBlock(self.axis, np.asarray(t_s, dtype=float), np.asarray(x, dtype=float), amp, phase,
                           in_phase, quadrature, np.asarray(true_rate_rad_s, dtype=float), est,
                           np.asarray(min_gap, dtype=float), status, kind, drive_hz, messages,
                           np.where(good, quad_rate, 0.0), v_ac, locked)


class RingChannel(_Channel):
    """One ring resolved cycle by cycle (fidelity ``carrier``): the C kernel's ETDRK4.

    Parameters
    ----------
    config : SensorConfig
    axis : str
        ``'x'``, ``'y'`` or ``'z'``: the body axis the ring senses.
    omega_initial_rad_s : float
        Rate about the axis at t = 0 (the steady start is computed for it) [rad/s].
    """

    def __init__(self, config: SensorConfig, axis: str, omega_initial_rad_s: float = 0.0, seed: int = 1):
        super().__init__(config, axis, seed)
        self.kstate = kernel.KernelState(config.steps_per_cycle)
        self.kstate.io[kernel.IO_RNG:kernel.IO_RNG + 4] = noise.xoshiro_state(
            noise.stream(seed, axis, noise.STREAM_THERMAL))
        self._mats_cache: dict = {}
        self.configure_drive(config.electrodes, config.drive_frequency_hz)
        self.reset(omega_initial_rad_s)

    # ---- configuration -------------------------------------------------------------
    def configure_drive(self, electrodes: ElectrodeConfig, drive_frequency_hz: float) -> None:
        """Apply electrode voltages and drive frequency (keeps the ring's motion)."""
        self._configure_point(electrodes, drive_frequency_hz)
        wd = self.drive_omega_rad_s
        self.step_s = 2.0 * math.pi / (wd * self.config.steps_per_cycle)
        self.kstate.io[kernel.IO_H] = self.step_s
        self.kstate.io[kernel.IO_WD] = wd
        nc = self.config.noise
        self.kstate.io[kernel.IO_NOISE_V] = (noise.carrier_kick_std(self.coeffs, nc.temperature_k, self.step_s)
                                             if nc.thermal_on else 0.0)
        self._last_mats = None
        phasor = linear.drive_force_phasor(self.coeffs, self.electrodes) / self.coeffs.m0
        self.force = np.array([0.0, phasor[0], 0.0, phasor[1]], dtype=complex)
        self._mats_cache.clear()
        if self.ctrl is not None:
            self._setup_loops(0.0, 0.0, restart=False)

    def _grid_matrices(self, key: int) -> np.ndarray:
        mats = self._mats_cache.get(key)
        if mats is None:
            if len(self._mats_cache) >= MATS_CACHE_SIZE:
                self._mats_cache.clear()
            lin = linear.linear_model(self.coeffs, self.electrodes, key * OMEGA_GRID_RAD_S)
            mats = etd.etd_matrices(lin.state_matrix(), self.step_s, self.omega0_rad_s, self.force,
                                    self.drive_omega_rad_s, self.config.loops.sense_on)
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
        q_static, phasor, self.settled_after_s = self._start_state(omega_initial_rad_s)
        wd = self.drive_omega_rad_s
        ks.x[:] = [phasor[0].real + q_static[0], (1j * wd * phasor[0]).real,
                   phasor[1].real + q_static[1], (1j * wd * phasor[1]).real]
        # one drive cycle of pre-roll fills the demodulator's boxcar, ending at t = 0
        ks.io[kernel.IO_T] = -spc * self.step_s
        ks.io[kernel.IO_MINGAP] = math.inf
        loops_before = self.ctrl.copy()
        self._run(spc, 0.0)
        ks.io[kernel.IO_T] = 0.0
        ks.take_accumulated()
        self.ctrl[:] = loops_before        # the pre-roll is not a control interval (nor an update)

    def restart_at(self, t_s: float, omega_rad_s: float) -> None:
        """Restart a stopped ring on its steady orbit at time ``t_s`` [s]."""
        self.reset(omega_rad_s)
        self.kstate.io[kernel.IO_T] = t_s
        self._loop_clock_at(t_s)
        self.settled_after_s += t_s

    @property
    def time_s(self) -> float:
        return float(self.kstate.io[kernel.IO_T])

    # ---- stepping ------------------------------------------------------------------
    def _run(self, nsteps: int, omega_dot: float, raw=None, marks=None, snaps=None) -> int:
        ks = self.kstate
        ks.io[kernel.IO_OMEGA_DOT] = omega_dot
        mid_rate = float(ks.io[kernel.IO_OMEGA]) + 0.5 * omega_dot * nsteps * self.step_s
        mats = self._matrices(mid_rate)
        status, done = kernel.run_trusted(ks, self.params, self.electrodes, mats, nsteps, raw, marks, snaps,
                                          self.ctrl)
        if status in (kernel.STATUS_PULL_IN, kernel.STATUS_NONFINITE):
            self._stop(STATUS_PULL_IN if status == kernel.STATUS_PULL_IN else STATUS_NONFINITE)
        return done

    def _current_row(self) -> np.ndarray:
        """A snapshot row (as the kernel writes them) closing the interval at the current state."""
        acc, count, min_gap = self.kstate.take_accumulated()
        return np.array([*acc, count, *self.kstate.x.tolist(), min_gap, *_take_loop_outputs(self.ctrl)])

    def _block(self, rows: np.ndarray, sample_times, true_rates, before_stop) -> SampleBlock:
        """Demodulate kernel snapshot rows (n, SNAP_COLS): sums, count, state, smallest gap, loops."""
        count = rows[:, 4]
        valid = count > 0.0
        mean = rows[:, 0:4] / np.where(valid, count, 1.0)[:, None]
        a = 2.0 * (mean[:, 0] - 1j * mean[:, 1])
        b = 2.0 * (mean[:, 2] - 1j * mean[:, 3])
        min_gap = np.where(np.isfinite(rows[:, 9]) | valid, rows[:, 9], 0.0)
        return self.demodulate(a, b, valid, rows[:, 5:9], min_gap, np.asarray(sample_times, dtype=float),
                               np.asarray(true_rates, dtype=float), before_stop, count * self.step_s,
                               rows[:, kernel.SNAP_OUT:])

    def advance_marked(self, t_s: float, omega_rad_s: float, sample_times, true_rates, raw_sink=None,
                       rate_fn=None) -> SampleBlock:
        """Integrate to ``t_s`` and return the samples at ``sample_times`` (increasing, within
        the interval). The rate is linear to ``omega_rad_s``, or, with ``rate_fn(t)``
        (vectorised, rad/s about this ring's axis), linear between its values every
        RATE_FN_STEP_S. The kernel snapshots the demodulator at each sample's step, so a
        call needs only as many kernel calls as the rate's change requires."""
        ks = self.kstate
        t0 = self.time_s
        nsamp = len(sample_times)
        rows = np.empty((nsamp, kernel.SNAP_COLS))
        before_stop = np.zeros(nsamp, dtype=bool)
        filled = np.zeros(nsamp, dtype=bool)
        if self.stopped or t_s <= t0:
            if self.stopped:
                ks.io[kernel.IO_T] = max(t0, t_s)
            for i in range(nsamp):
                rows[i] = self._current_row()
            return self._block(rows, sample_times, true_rates, before_stop)
        if rate_fn is None:
            segments = [(t_s, omega_rad_s)]
        else:
            n = max(1, int(math.ceil((t_s - t0) / RATE_FN_STEP_S - 1e-9)))
            ends = t0 + (t_s - t0) * np.arange(1, n + 1) / n
            ends[-1] = t_s
            segments = zip(ends.tolist(), np.asarray(rate_fn(ends), dtype=float).tolist())
        j = 0
        for t_end, omega_end in segments:
            j = self._integrate(t_end, omega_end, sample_times, j, rows, filled, before_stop, raw_sink)
            if self.stopped:
                break
        for i in np.flatnonzero(~filled):          # not reached: the ring stopped
            rows[i] = self._current_row()
        return self._block(rows, sample_times, true_rates, before_stop)

    def _integrate(self, t_end, omega_end, sample_times, j, rows, filled, before_stop, raw_sink) -> int:
        """Integrate to ``t_end`` with the rate linear to ``omega_end``; fill the snapshot rows
        of the samples from index ``j`` that fall due; return the index of the next sample."""
        ks = self.kstate
        t0 = self.time_s
        dt = t_end - t0
        nsamp = len(sample_times)
        h = self.step_s
        if dt <= 0.0:
            return j
        omega_dot = (omega_end - float(ks.io[kernel.IO_OMEGA])) / dt
        total = int(math.floor(dt / h + 1e-9))
        if total == 0:
            # no step fits before t_end: the rate there is taken now (at most one step early), not
            # spread over the next call as a ramp (a jump given as two calls 1 ns apart)
            ks.io[kernel.IO_OMEGA] = omega_end
        last = j
        while last < nsamp and sample_times[last] <= t_end:
            last += 1
        marks = [int(math.floor((t - t0) / h + 1e-9)) for t in sample_times[j:last]]
        base = j
        while j < last and marks[j - base] <= 0:       # a sample due before the next step
            rows[j] = self._current_row()
            filled[j] = True
            j += 1
        done_total = 0
        while done_total < total and not self.stopped:
            chunk = min(total - done_total, 1 << 16)
            drift = abs(omega_dot) * h * chunk
            if drift > CHUNK_RATE_CHANGE_RAD_S:
                chunk = max(1, int(chunk * CHUNK_RATE_CHANGE_RAD_S / drift))
            k = j
            while k < last and marks[k - base] <= done_total + chunk:
                k += 1
            rel = np.array(marks[j - base:k - base], dtype=np.float64) - done_total
            snaps = np.empty((k - j, kernel.SNAP_COLS))
            raw = np.empty((chunk, 5)) if raw_sink is not None else None
            done = self._run(chunk, omega_dot, raw, rel, snaps)
            if raw_sink is not None and done:
                raw_sink(raw[:done])
            reached = rel <= done
            idx = np.arange(j, k)[reached]
            rows[idx] = snaps[reached]
            filled[idx] = True
            # before the stop: every sample of a chunk that did not stop, else those before its end
            before_stop[idx] = (rel[reached] < done) if self.stopped else True
            j = k
            done_total += done
        return j


RATE_FN_STEP_S = 1e-3
"""With a rate function (``ringgyro_sim``), the carrier takes the rate as linear between its
values this far apart [s] (the kernel's rate is linear within a call)."""


ENVELOPE_STEP_PHASE_MAX = 0.3
"""The envelope model's RK4 step is at most this over the fastest rate of the envelope
(decay, detuning from the drive, Coriolis coupling, Duffing shift) [rad]: the local error
is then about 0.3^5 / 120 = 2e-5 of the change per step."""


ENVELOPE_RATE_CURVATURE_RAD_S = 1e-5
"""Largest departure of the input rate from linear across one envelope step [rad/s]: a fast input
(e.g. a 60 Hz sine) refines the steps, so the envelope follows it as the carrier does."""
ENVELOPE_MAX_REFINEMENTS = 8

ENVELOPE_QUADRATURE = ((0.1, 6), (0.35, 12), (math.inf, 24))
"""(excursion / gap below, nodes per cycle): the first-harmonic error of the electrode forces
is (u/d)^(K-2)-like: K = 6 at the default drive (u/d = 0.01), 12 and 24 toward pull-in (at
u/d = 0.65, K = 6 was off by 30 %, 12 by 3e-4; review of the envelope model)."""


class EnvelopeChannel(_Channel):
    """One ring as slowly varying envelopes (fidelity ``envelope``, docs/model.md section 8).

    The drive cycle is averaged out: the kernel steps the complex envelopes a, b of A and B
    (A = A0 + Re(a e^{i w t})) with steps of milliseconds instead of a fraction of a
    microsecond, every force of the carrier model projected on the first harmonic by
    quadrature; samples inside a step come from its cubic Hermite interpolant.
    """

    def __init__(self, config: SensorConfig, axis: str, omega_initial_rad_s: float = 0.0, seed: int = 1):
        super().__init__(config, axis, seed)
        self.state = kernel.envelope_state()
        self.state[kernel.ENV_S_RNG:kernel.ENV_S_RNG + 4] = noise.xoshiro_state(
            noise.stream(seed, axis, noise.STREAM_THERMAL))
        self._t_s = 0.0
        self._omega_rad_s = omega_initial_rad_s
        self.configure_drive(config.electrodes, config.drive_frequency_hz)
        self.reset(omega_initial_rad_s)

    def configure_drive(self, electrodes: ElectrodeConfig, drive_frequency_hz: float) -> None:
        """Apply electrode voltages and drive frequency (keeps the motion continuous: the drive
        phase, state slot ENV_S_PHASE, goes on from where it is; the envelopes are relative to it)."""
        self._configure_point(electrodes, drive_frequency_hz)
        if self.ctrl is not None:
            self._setup_loops(0.0, 0.0, restart=False)
        self.state[kernel.ENV_S_K1OK] = 0.0
        nc = self.config.noise
        self.state[kernel.ENV_S_NOISE] = (noise.envelope_density(self.coeffs, nc.temperature_k, self.drive_omega_rad_s)
                                          if nc.thermal_on else 0.0)
        lin = linear.linear_model(self.coeffs, self.electrodes, 0.0)
        w = self.drive_omega_rad_s
        detuning = float(np.abs(np.sqrt(np.abs(np.diag(lin.stiffness)) / self.coeffs.m0) - w).max())
        self._rate_floor = self.coeffs.c / (2.0 * self.coeffs.m0) + detuning
        self._coriolis = self.coeffs.g1 / (2.0 * self.coeffs.m0)

    def reset(self, omega_initial_rad_s: float = 0.0) -> None:
        """Restart at t = 0 from the steady drive state (or rest)."""
        self.status = STATUS_OK
        self.status_message = ''
        q_static, phasor, self.settled_after_s = self._start_state(omega_initial_rad_s)
        kept = self.state[kernel.ENV_S_NOISE:].copy()       # the noise density and generator go on
        self.state[:] = kernel.envelope_state()
        self.state[kernel.ENV_S_NOISE:] = kept
        self.state[kernel.ENV_S_PHASE] = 0.0
        self.state[0:6] = [phasor[0].real, phasor[0].imag, phasor[1].real, phasor[1].imag, *q_static]
        self._t_s = 0.0
        self._omega_rad_s = omega_initial_rad_s
        self._schedule_loops()

    def _schedule_loops(self) -> None:
        C = kernel.CTRL
        self.ctrl[C['T_NEXT']] = self._t_s + self.ctrl[C['TICK_S']] if self.config.loops.any_on else math.inf

    def restart_at(self, t_s: float, omega_rad_s: float) -> None:
        """Restart a stopped ring on its steady orbit at time ``t_s`` [s] (drive phase 0 there,
        as the carrier's restart)."""
        self.reset(omega_rad_s)
        self._t_s = t_s
        self._schedule_loops()
        self._loop_clock_at(t_s)
        self.settled_after_s += t_s

    @property
    def time_s(self) -> float:
        return self._t_s

    def _choose_quadrature(self) -> None:
        """Quadrature nodes per cycle from the largest excursion over the gap (ENVELOPE_QUADRATURE):
        the first harmonic of 1/g^2 converges like (u/d)^(K-2)."""
        gap = float(np.min(self.electrodes[:, 2])) if len(self.electrodes) else math.inf
        excursion = float(np.sum(np.abs(self.state[0:6])))
        ratio = excursion / gap
        k = next(k for limit, k in ENVELOPE_QUADRATURE if ratio < limit)
        if self.state[kernel.ENV_S_K] != k:
            self.state[kernel.ENV_S_K] = k
            self.state[kernel.ENV_S_K1OK] = 0.0

    def max_step_s(self, omega_max_rad_s: float) -> float:
        """Longest RK4 step for rates up to ``omega_max_rad_s`` (ENVELOPE_STEP_PHASE_MAX) [s]."""
        amp2 = float(np.sum(self.state[0:4] ** 2))
        duffing = 0.375 * abs(self.coeffs.k3) * amp2 / (self.coeffs.m0 * self.drive_omega_rad_s)
        fastest = self._rate_floor + self._coriolis * omega_max_rad_s + duffing
        return ENVELOPE_STEP_PHASE_MAX / fastest

    def coordinates(self, phase, state, w=None) -> np.ndarray:
        """(A, A', B, B') at drive phases ``phase`` (n,) [rad] from envelope states (n, 6) [m, m/s];
        ``w`` (n,) the drive frequency there [rad/s] (default: the present one)."""
        w = float(self.ctrl[kernel.CTRL['WD']]) if w is None else w
        c, s = np.cos(phase), np.sin(phase)
        ar, ai, br, bi, a0, b0 = state.T
        return np.stack([a0 + ar * c - ai * s, -w * (ar * s + ai * c),
                         b0 + br * c - bi * s, -w * (br * s + bi * c)], axis=1)

    def advance_marked(self, t_s: float, omega_rad_s: float, sample_times, true_rates, raw_sink=None,
                       rate_fn=None) -> SampleBlock:
        """Integrate to ``t_s`` and return the samples at ``sample_times`` (in (t, t_s]).

        The rate is linear from the previous call's to ``omega_rad_s``, or ``rate_fn(t)``
        (vectorised, rad/s about this ring's axis) where given. The sample is the mean
        envelope over its output interval. ``raw_sink`` receives (t, A, A', B, B') at the
        end of every RK4 step (reconstructed from the envelopes).
        """
        t0 = self._t_s
        times = np.asarray(sample_times, dtype=float)
        true_rates = np.asarray(true_rates, dtype=float)
        n = len(times)
        state0 = self.state[0:6].copy()
        if self.stopped or t_s <= t0:
            if self.stopped:
                self._t_s = max(t0, t_s)
            return self.demodulate(np.zeros(n, complex), np.zeros(n, complex), np.zeros(n, bool),
                                   self.coordinates(np.full(n, self.state[kernel.ENV_S_PHASE]),
                                                    np.repeat(state0[None, :], n, axis=0)),
                                   np.zeros(n), times, true_rates)
        omega0 = self._omega_rad_s

        def rates_at(t):
            if rate_fn is not None:
                return rate_fn(t)
            return omega0 + (omega_rad_s - omega0) * ((t - t0) / (t_s - t0))

        self._choose_quadrature()
        omega_max = max(abs(omega0), abs(omega_rad_s), float(np.max(np.abs(true_rates))) if n else 0.0)
        steps = max(1, int(math.ceil((t_s - t0) / self.max_step_s(omega_max) - 1e-9)))
        edges = t0 + (t_s - t0) * np.arange(steps + 1) / steps
        edges[-1] = t_s
        if self.config.loops.any_on:
            edges = self._with_ticks(edges, t0, t_s)
        # the input must be resolved too: a step across which the rate departs from linear by more
        # than ENVELOPE_RATE_CURVATURE_RAD_S is halved (RK4 sees it at a step's ends and middle), up
        # to ENVELOPE_MAX_REFINEMENTS times (a jump in the input ends at a 1/256 step)
        for refinement in range(ENVELOPE_MAX_REFINEMENTS + 1):
            mids = 0.5 * (edges[:-1] + edges[1:])
            nodes = np.empty(2 * len(mids) + 1)
            nodes[0::2] = edges
            nodes[1::2] = mids
            rates = np.asarray(rates_at(nodes), dtype=float)
            if rate_fn is None or refinement == ENVELOPE_MAX_REFINEMENTS:
                break
            curvature = np.abs(rates[1::2] - 0.5 * (rates[0:-1:2] + rates[2::2]))
            split = curvature > ENVELOPE_RATE_CURVATURE_RAD_S
            if not split.any():
                break
            edges = np.sort(np.concatenate([edges, mids[split]]))
        hs = np.diff(edges)
        status, done, marks_done, rows = kernel.envelope_run(
            self.state, self.params, self.electrodes, self.ctrl, t0, hs, rates, times)
        if status != kernel.STATUS_OK:
            self._t_s = float(edges[done])
            self._stop(STATUS_PULL_IN if status == kernel.STATUS_PULL_IN else STATUS_NONFINITE)
        else:
            self._t_s = t_s
        self._omega_rad_s = float(rates_at(np.array([self._t_s]))[0])
        if raw_sink is not None and marks_done:
            # the step ends are not kept: report the state at the sample times instead
            ends = times[:marks_done]
            states = rows[:marks_done, kernel.ENV_R_STATE:kernel.ENV_R_PHASE]
            w = self._sample_drive(rows[:marks_done, kernel.ENV_R_OUT:kernel.ENV_R_SAT + 1])
            raw_sink(np.column_stack([ends, self.coordinates(rows[:marks_done, kernel.ENV_R_PHASE], states, w)]))
        reached = np.arange(n) < marks_done
        span = np.where(reached, rows[:, kernel.ENV_R_SPAN], 0.0) if n else np.zeros(0)
        valid = reached & (span > 0.0)
        mean = rows[:, 0:4] / np.where(valid, span, 1.0)[:, None]
        states = np.where(reached[:, None], rows[:, kernel.ENV_R_STATE:kernel.ENV_R_PHASE], self.state[None, 0:6])
        phases = np.where(reached, rows[:, kernel.ENV_R_PHASE], self.state[kernel.ENV_S_PHASE])
        loop_rows = rows[:, kernel.ENV_R_OUT:kernel.ENV_R_SAT + 1].copy()
        if (~reached).any():
            loop_rows[~reached] = _take_loop_outputs(self.ctrl)
        gaps = np.where(reached & np.isfinite(rows[:, kernel.ENV_R_GMIN]), rows[:, kernel.ENV_R_GMIN], 0.0)
        # a sample is before the stop when the stopping step ended after it
        before_stop = reached & (times < self._t_s) if status != kernel.STATUS_OK else None
        return self.demodulate(mean[:, 0] + 1j * mean[:, 1], mean[:, 2] + 1j * mean[:, 3], valid,
                               self.coordinates(phases, states, self._sample_drive(loop_rows)), gaps, times,
                               true_rates, before_stop, span, loop_rows)

    def _sample_drive(self, loop_rows):
        """The drive frequency over each sample's interval from the loop rows [rad/s]."""
        span = loop_rows[:, 4]
        return np.where(span > 0.0, loop_rows[:, 3] / np.where(span > 0.0, span, 1.0),
                        float(self.ctrl[kernel.CTRL['WD']]))

    def _with_ticks(self, edges: np.ndarray, t0: float, t1: float) -> np.ndarray:
        """``edges`` with every control update in (t0, t1] among them (the kernel updates the loops
        at step ends): edges within 1e-6 of an interval from an update are replaced by it."""
        C = kernel.CTRL
        tick, t_next = float(self.ctrl[C['TICK_S']]), float(self.ctrl[C['T_NEXT']])
        tol = 1e-6 * tick
        count = int(math.floor((t1 + tol - t_next) / tick)) + 1
        if count <= 0:
            return edges
        ticks = t_next + tick * np.arange(count)
        if abs(ticks[-1] - t1) <= tol:
            ticks[-1] = t1
        merged = np.concatenate([edges, ticks])
        merged.sort()
        keep = np.ones(len(merged), dtype=bool)
        keep[1:] = np.diff(merged) > tol
        out = merged[keep]
        out[0], out[-1] = t0, t1
        return out


CHANNELS = {'carrier': RingChannel, 'envelope': EnvelopeChannel}


def _take_loop_outputs(ctrl) -> list:
    """The controller's output integrals since the last sample, lock flag and saturation bits (as
    a kernel row has them), resetting the integrals."""
    C = kernel.CTRL
    out = [*ctrl[C['OUT']:C['OUT_T'] + 1].tolist(), float(ctrl[C['LOCKED']]), float(ctrl[C['SAT']])]
    ctrl[C['OUT']:C['OUT_T'] + 1] = 0.0
    return out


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
        channel = CHANNELS[config.fidelity]
        self.seed = noise.resolve_seed(config.noise.seed)
        """The noise seed in use (``noise.seed``, or the one drawn for 0): reproduces this run."""
        self.rings = [channel(config, ax, float(np.dot(AXES[ax], self.omega_rad_s)), self.seed)
                      for ax in config.axes]
        self.t_s = 0.0
        self._grid_t0_s = 0.0      # output samples at _grid_t0_s + k / output_rate_hz
        self._grid_index = 0

    def rate_variance(self) -> float:
        """Largest per-sample variance of the rings' rate estimates at the output rate, from the
        configured noise [(rad/s)^2]; 0 without noise."""
        interval = 1.0 / self.config.output_rate_hz
        return max(ring.sample_variance(interval) for ring in self.rings)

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
            ring._configure_output()

    def set_drive(self, v_dc_v: float | None = None, v_ac_v: float | None = None,
                  drive_frequency_hz: float | None = None) -> None:
        """Change drive voltages [V] or frequency [Hz] while running (validated first)."""
        e = self.config.electrodes
        e = dataclasses.replace(e, v_dc_v=e.v_dc_v if v_dc_v is None else v_dc_v,
                                v_ac_v=e.v_ac_v if v_ac_v is None else v_ac_v)
        f = self.config.drive_frequency_hz if drive_frequency_hz is None else drive_frequency_hz
        new = dataclasses.replace(self.config, electrodes=e, drive_frequency_hz=f)
        new.validate()
        # every ring's new operating point first, so that a refusal changes nothing
        n = new.ring.mode_number
        table = e.table(n)
        fixed = 2.0 * math.pi * f if f > 0.0 and not new.loops.drive_on else None
        for ring in self.rings:
            linear.operating_point(ring.coeffs, table, fixed)
            linear.operating_point(ring.design_coeffs, table, fixed)
            if new.loops.drive_on:
                agc_e, _ = ring._agc_voltage(e, new.loops.amplitude_m)        # refuses a set point out of reach
                agc_table = agc_e.table(n)
                linear.operating_point(ring.coeffs, agc_table, None)
                linear.operating_point(ring.design_coeffs, agc_table, None)
        self.config = new
        for ring in self.rings:
            ring.config = new
            ring.configure_drive(e, f)
            t_now = ring.time_s
            if ring.stopped:
                # a ring that pulled in restarts on its (new) steady orbit, at the current time
                ring.restart_at(t_now, float(np.dot(ring.axis_vector, self.omega_rad_s)))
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
            ``raw_sink(axis, steps)`` receives every integrator step, steps (n, 5):
            t [s], A [m], A' [m/s], B [m], B' [m/s].
        """
        times, blocks = self.advance_blocks(t_s, omega_body_rad_s, raw_sink)
        per_ring = [block.ring_samples() for block in blocks]
        return [SensorSample(float(t), [samples[i] for samples in per_ring]) for i, t in enumerate(times)]

    def advance_blocks(self, t_s: float, omega_body_rad_s, raw_sink=None, rate_fn=None):
        """:meth:`advance_to` returning arrays: (sample times (n,), one :class:`SampleBlock`
        per ring). ``rate_fn(t) -> (3, len(t))`` [rad/s], vectorised, gives the body rate
        inside the interval where the fidelity can use it (envelope); it must agree with
        ``omega_body_rad_s`` at ``t_s``."""
        omega_end = check_rate(omega_body_rad_s)
        t_start, omega_start = self.t_s, self.omega_rad_s
        if t_s <= t_start:
            return np.zeros(0), [ring.demodulate(*_empty_block()) for ring in self.rings]
        rate = self.config.output_rate_hz
        first = self._grid_index + 1
        last = int(math.floor((t_s - self._grid_t0_s) * rate + 1e-9))
        idx = np.arange(first, max(first, last + 1))
        times = self._grid_t0_s + idx / rate
        times = times[times <= t_s]
        if rate_fn is None:
            frac = (times - t_start) / (t_s - t_start)
            bodies = omega_start[None, :] + (omega_end - omega_start)[None, :] * frac[:, None]
        else:
            bodies = np.asarray(rate_fn(times), dtype=float).reshape(3, -1).T
        blocks = []
        for ring in self.rings:
            sink = (lambda steps, ax=ring.axis: raw_sink(ax, steps)) if raw_sink else None
            ring_fn = None
            if rate_fn is not None:
                def ring_fn(t, v=ring.axis_vector):
                    return v @ np.asarray(rate_fn(t), dtype=float).reshape(3, -1)
            blocks.append(ring.advance_marked(t_s, float(np.dot(ring.axis_vector, omega_end)), times,
                                              bodies @ ring.axis_vector, sink, ring_fn))
        self._grid_index += len(times)
        self.t_s, self.omega_rad_s = t_s, omega_end
        return times, blocks


def _empty_block():
    z = np.zeros(0)
    return z.astype(complex), z.astype(complex), z.astype(bool), np.zeros((0, 4)), z, z, z
