"""What a sensor is: every setting of a :class:`SensorConfig` and the checks that make it safe.

Built from parameters by :mod:`ringgyro_ros.parameters` (the registry declares every parameter's
default, range and choices; these types have no defaults of their own). ``validate`` checks what a
range cannot say: relations between settings and pull-in; the modes (:mod:`.drive_modes`,
:mod:`.sense_modes`) check what they need. Each section is a frozen dataclass, made by :func:`.frozen.frozen`
(no code generated at import). Units are SI and stated in every name. No ROS imports.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ConfigError
from . import linear, noise
from .drive_modes import DRIVE_MODES
from .frame import AXES, AXIS_INDEX, PLANE_AXES  # noqa: F401 (the sensor frame, also read from here)
from .frozen import frozen
from .model import (
    Electrode,
    ModalCoefficients,
    RingConfig,
    electrode_array,
    merge_equivalent_electrodes,
    push_pull_layout,
)
from .pull_in import pull_in_hint
from .sense_modes import SENSE_MODES
from .timing import TimingConfig


@frozen
class LoopConfig:
    """The loops' settings (parameters ``drive.mode``, ``drive.amplitude_m``, ``drive.*_bandwidth_hz``,
    ``drive.v_ac_max_v``, ``sense.mode``, ``sense.bandwidth_hz``, ``sense.forcer_v_max_v``).

    Attributes
    ----------
    drive_mode : str
        ``open_loop`` (fixed drive voltage and frequency, the paper's operation) or ``pll_agc``.
    amplitude_m : float
        AGC set point of the drive amplitude [m]; 0: the amplitude ``drive.v_ac`` gives at resonance.
    pll_bandwidth_hz, agc_bandwidth_hz : float
        Closed-loop bandwidths of the PLL and the AGC [Hz].
    v_ac_max_v : float
        Largest AC drive amplitude the AGC may apply [V].
    sense_mode : str
        ``open_loop`` (rate from the sense motion) or ``force_rebalance``.
    bandwidth_hz : float
        Closed-loop bandwidth of force-to-rebalance [Hz].
    forcer_v_max_v : float
        Largest AC amplitude of the forcer electrodes [V].
    virtual_rate_rad_s : float
        Whole-angle's virtual precession rate Omega_v [rad/s] (``sense.virtual_rate_rad_s``).
    quadrature_loop : bool
        Whole-angle's quadrature loop runs (``sense.quadrature_loop``).
    """

    drive_mode: str
    amplitude_m: float
    pll_bandwidth_hz: float
    agc_bandwidth_hz: float
    v_ac_max_v: float
    sense_mode: str
    bandwidth_hz: float
    forcer_v_max_v: float
    virtual_rate_rad_s: float
    quadrature_loop: bool

    @property
    def drive(self):
        """The drive mode (:mod:`.drive_modes`)."""
        return DRIVE_MODES[self.drive_mode]

    @property
    def sense(self):
        """The sense mode (:mod:`.sense_modes`)."""
        return SENSE_MODES[self.sense_mode]


@frozen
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

    layout: str
    gap_m: float
    area_m2: float
    v_dc_v: float
    v_ac_v: float
    pickoff_bias_v: float
    min_gap_fraction: float
    custom_angle_deg: tuple
    custom_v_dc_v: tuple
    custom_v_ac_v: tuple
    custom_phase_deg: tuple

    def electrodes(self, mode_number: int, area_mismatch: float = 0.0, area_axis_deg: float = 0.0) -> list[Electrode]:
        """The electrode list this configuration describes, the areas with the n = 1 tolerance pattern
        a (1 + area_mismatch cos(theta - area_axis)) (:class:`ImperfectionConfig`)."""
        if self.layout == 'push_pull':
            out = push_pull_layout(self.gap_m, self.area_m2, self.v_dc_v, self.v_ac_v,
                                   self.pickoff_bias_v, mode_number)
        elif self.layout == 'drive_only':
            out = push_pull_layout(self.gap_m, self.area_m2, self.v_dc_v, self.v_ac_v, None, mode_number)
        else:
            out = [Electrode(math.radians(a), self.gap_m, self.area_m2, vdc, vac, math.radians(ph), 'custom')
                   for a, vdc, vac, ph in zip(self.custom_angle_deg, self.custom_v_dc_v,
                                              self.custom_v_ac_v, self.custom_phase_deg)]
        if area_mismatch != 0.0:
            axis = math.radians(area_axis_deg)
            out = [dataclasses.replace(e, area_m2=e.area_m2 * (1.0 + area_mismatch * math.cos(e.angle_rad - axis)))
                   for e in out]
        return out

    def table(self, mode_number: int, area_mismatch: float = 0.0, area_axis_deg: float = 0.0) -> np.ndarray:
        """The kernel's electrode table of this configuration, equivalent electrodes merged
        (:func:`.model.merge_equivalent_electrodes`)."""
        return merge_equivalent_electrodes(electrode_array(self.electrodes(mode_number, area_mismatch, area_axis_deg),
                                                           mode_number, self.min_gap_fraction))

    def validate(self) -> None:
        """Raise ConfigError with a one-line reason for an unusable custom layout."""
        if self.layout == 'custom':
            lengths = {len(self.custom_angle_deg), len(self.custom_v_dc_v), len(self.custom_v_ac_v),
                       len(self.custom_phase_deg)}
            if len(lengths) != 1 or 0 in lengths:
                msg = ('electrodes.custom.* must be non-empty lists of equal length '
                       '(angle_deg, v_dc_v, v_ac_v, phase_deg)')
                raise ConfigError(msg)


@frozen
class ImperfectionConfig:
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
    center_offset_m, center_offset_axis_deg : float
        The ring centre's offset from the electrodes' centre [m] and its direction from the drive axis
        [deg]: a gap tolerance, d_i = d - e cos(theta_i - theta_e) (docs/model.md section 13).
    electrode_area_mismatch, electrode_area_axis_deg : float
        An area tolerance with the n = 1 pattern: a_i = a (1 + m cos(theta_i - theta_m)) [-], [deg].
    translation_stiffness_mismatch : float
        The support's stiffness against translation along the drive axis and 90 degrees from it,
        k (1 + m / 2) and k (1 - m / 2) [-].
    """

    frequency_split_hz: float
    stiffness_axis_deg: float
    damping_split_per_s: float
    damping_axis_deg: float
    demodulator_phase_error_rad: float
    center_offset_m: float
    center_offset_axis_deg: float
    electrode_area_mismatch: float
    electrode_area_axis_deg: float
    translation_stiffness_mismatch: float

    @property
    def center_offset_xy_m(self) -> tuple:
        """The offset along the drive axis and 90 degrees from it [m]."""
        a = math.radians(self.center_offset_axis_deg)
        return self.center_offset_m * math.cos(a), self.center_offset_m * math.sin(a)

    def apply(self, coeffs: ModalCoefficients, mode_number: int) -> ModalCoefficients:
        return coeffs.with_imperfections(self.frequency_split_hz, math.radians(self.stiffness_axis_deg),
                                         self.damping_split_per_s, math.radians(self.damping_axis_deg), mode_number)


@frozen
class OutputConfig:
    """The digital output of a real part: ``lowpass_hz`` a second-order Butterworth corner at the
    output rate [Hz] (0 = off), ``lsb_rad_s`` the quantisation step [rad/s] (0 = off)."""

    lowpass_hz: float
    lsb_rad_s: float

    def validate(self, output_rate_hz: float) -> None:
        if not self.lowpass_hz < 0.5 * output_rate_hz:
            msg = (f'output.lowpass_hz must be in [0, output_rate_hz / 2) = [0, {0.5 * output_rate_hz:g}) Hz, '
                   f'got {self.lowpass_hz!r}')
            raise ConfigError(msg)


@frozen
class TemperatureConfig:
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
    time_constant_s : float
        The die's thermal time constant behind the ambient temperature input [s] (0: none; :mod:`.thermal`).
    damping_coefficient_per_k : float
        Tempco of the damping ratio, dzeta / (zeta dT) [1/K] (thermoelastic and gas damping rise with T).
    split_coefficient_hz_per_k : float
        Tempco of the frequency split, along the configured stiffness axis [Hz/K].
    bias_rate_coefficient_rad_s_per_k_s : float
        Bias per rate of change of the die temperature [rad/s per K/s] (IEEE 1431's dT/dt term).
    """

    k: float
    reference_k: float
    modulus_coefficient_per_k: float
    bias_coefficient_rad_s_per_k: float
    scale_factor_coefficient_per_k: float
    time_constant_s: float
    damping_coefficient_per_k: float
    split_coefficient_hz_per_k: float
    bias_rate_coefficient_rad_s_per_k_s: float

    @property
    def delta_k(self) -> float:
        return self.k - self.reference_k

    def validate(self) -> None:
        if not 1.0 + self.modulus_coefficient_per_k * self.delta_k > 0.1:
            msg = (f'temperature.modulus_coefficient_per_k x (k - reference_k) = '
                   f'{self.modulus_coefficient_per_k * self.delta_k:.3g} leaves no stiffness')
            raise ConfigError(msg)
        if not 1.0 + self.damping_coefficient_per_k * self.delta_k > 0.0:
            msg = (f'temperature.damping_coefficient_per_k x (k - reference_k) = '
                   f'{self.damping_coefficient_per_k * self.delta_k:.3g} leaves no damping')
            raise ConfigError(msg)

    def at(self, temperature_k: float) -> TemperatureConfig:
        """The same coefficients at die temperature ``temperature_k`` [K]."""
        return dataclasses.replace(self, k=float(temperature_k))

    def ring(self, ring: RingConfig) -> RingConfig:
        """``ring`` (given at the reference temperature) at the operating temperature: Young's modulus and the
        damping ratio by their tempcos; the suspension's stiffness k_s with the modulus (its spokes are of the ring's
        material), so omega0 moves as sqrt(E) still."""
        factor = 1.0 + self.modulus_coefficient_per_k * self.delta_k
        zeta = ring.damping_ratio * (1.0 + self.damping_coefficient_per_k * self.delta_k)
        return dataclasses.replace(ring, youngs_modulus_pa=ring.youngs_modulus_pa * factor, damping_ratio=zeta,
                                   support_stiffness_n_m=ring.support_stiffness_n_m * factor)


@frozen
class PressureConfig:
    """The gas around the ring and the damping it adds (parameters ``pressure.*``; docs/model.md section 10).

    Attributes
    ----------
    pa : float
        Gas pressure around the ring now [Pa] (the cavity's for a sealed part, the ambient for an unsealed one):
        ``pressure.pa`` until a pressure input gives it (:data:`.quantities.PRESSURE`).
    reference_pa : float
        The pressure at which ``ring.damping_ratio`` is given, and the electronics designed [Pa].
    gas_damping_ratio : float
        The gas's share of ``ring.damping_ratio`` at ``reference_pa`` [-]. It scales with the pressure, as gas
        damping does in the free-molecular regime of a vacuum-packaged resonator (Christian, Vacuum 16, 1966;
        Bao et al., J. Micromech. Microeng. 12, 2002: c_gas proportional to p); the rest (thermoelastic,
        anchor) does not: zeta(p) = zeta - zeta_gas + zeta_gas p / p_ref. 0: the pressure has no effect.
    """

    pa: float
    reference_pa: float
    gas_damping_ratio: float

    def validate(self, ring: RingConfig) -> None:
        if self.gas_damping_ratio >= ring.damping_ratio:
            msg = (f'pressure.gas_damping_ratio = {self.gas_damping_ratio:g} is not below ring.damping_ratio = '
                   f'{ring.damping_ratio:g}, of which it is the share: the ring would have no damping in a vacuum')
            raise ConfigError(msg)

    def ring(self, ring: RingConfig) -> RingConfig:
        """``ring`` (its damping ratio at ``reference_pa``) in gas at ``pa``."""
        if not self.gas_damping_ratio or self.pa == self.reference_pa:
            return ring
        zeta = ring.damping_ratio + self.gas_damping_ratio * (self.pa / self.reference_pa - 1.0)
        return dataclasses.replace(ring, damping_ratio=zeta)


@frozen
class TriadConfig:
    """How the rings sit in the sensor and what the electronics add per axis (parameters ``triad.*``).

    Attributes
    ----------
    misalignment : tuple of 9 float
        The small-angle matrix M, row-major [rad]: the ring on body axis i senses the rate about
        e_i + M[i] (row i), i.e. measured = (I + M) omega before scale-factor errors; the off-diagonal
        entries are the cross-axis sensitivities, the diagonal a scale-factor error of the mounting.
    scale_factor_error : tuple of 3 float
        Per axis x, y, z: the output is (1 + s) times the measured rate [-] (0.001 = +0.1 %).
    turn_on_bias_rad_s : tuple of 3 float
        Per axis: the 1-sigma turn-on bias [rad/s], drawn once per start from the noise seed (its own
        stream) and constant while the sensor runs (bias repeatability, IEEE Std 1431).
    """

    misalignment: tuple
    scale_factor_error: tuple
    turn_on_bias_rad_s: tuple

    def sensitive_axis(self, axis: str) -> np.ndarray:
        """The rate the ring on body ``axis`` senses per body rate: e_axis + M[axis] (3,) [-]."""
        k = AXIS_INDEX[axis]
        return np.array(AXES[axis]) + np.asarray(self.misalignment[3 * k:3 * k + 3], dtype=float)

    def scale_factor(self, axis: str) -> float:
        return 1.0 + float(self.scale_factor_error[AXIS_INDEX[axis]])

    def turn_on_sigma_rad_s(self, axis: str) -> float:
        return float(self.turn_on_bias_rad_s[AXIS_INDEX[axis]])


VIBRATION_SUPPORT_FRACTION = 0.2
"""Vibration is taken quasi-statically by the support (docs/model.md section 13): up to this fraction of
its natural frequency (the response there is 4 % above the static one)."""


@frozen
class AccelerationConfig:
    """IEEE Std 1431's acceleration-sensitive drift as a parametric layer on top of the physics, for matching
    a datasheet (parameters ``acceleration.*``).

    Attributes
    ----------
    g_sensitivity_rad_s_per_m_s2 : tuple of 9 float
        Row-major: the bias of the ring on axis i per specific force along j [rad/s per m/s^2].
    g2_sensitivity_rad_s_per_m2_s4 : tuple of 9 float
        Row-major: the bias of axis i per mean square specific force along j [rad/s per (m/s^2)^2] (the
        anisoelastic, vibration-rectification term).
    """

    g_sensitivity_rad_s_per_m_s2: tuple
    g2_sensitivity_rad_s_per_m2_s4: tuple

    @property
    def active(self) -> bool:
        return any(self.g_sensitivity_rad_s_per_m_s2) or any(self.g2_sensitivity_rad_s_per_m2_s4)

    def rows(self, axis: str) -> tuple:
        """(g row (3,), g^2 row (3,)) of the ring on ``axis``."""
        k = AXIS_INDEX[axis]
        return (np.asarray(self.g_sensitivity_rad_s_per_m_s2[3 * k:3 * k + 3], dtype=float),
                np.asarray(self.g2_sensitivity_rad_s_per_m2_s4[3 * k:3 * k + 3], dtype=float))


@frozen
class VibrationConfig:
    """A vibration added to the specific force (parameters ``vibration.*``; :mod:`.vibration`).

    Attributes
    ----------
    sine_hz : tuple of float
        Frequencies of sinusoidal vibrations [Hz]; 0 entries are none.
    sine_amplitude_m_s2 : tuple of float
        Three amplitudes (x, y, z) per frequency [m/s^2].
    random_psd_m2_s4_hz : tuple of 3 float
        One-sided power spectral density of band-limited random vibration per axis [(m/s^2)^2 / Hz].
    random_band_hz : tuple of 2 float
        Its band [Hz].
    """

    sine_hz: tuple
    sine_amplitude_m_s2: tuple
    random_psd_m2_s4_hz: tuple
    random_band_hz: tuple

    @property
    def sines(self) -> list:
        """[(frequency [Hz], amplitudes (3,) [m/s^2]), ...] of the non-zero sines."""
        out = []
        for k, f in enumerate(self.sine_hz):
            amp = np.asarray(self.sine_amplitude_m_s2[3 * k:3 * k + 3], dtype=float)
            if f > 0.0 and np.any(amp != 0.0):
                out.append((float(f), amp))
        return out

    @property
    def random_on(self) -> bool:
        return any(v > 0.0 for v in self.random_psd_m2_s4_hz)

    @property
    def active(self) -> bool:
        return bool(self.sines) or self.random_on

    @property
    def top_hz(self) -> float:
        """The highest frequency in the vibration [Hz] (0: none)."""
        tops = [f for f, _ in self.sines] + ([self.random_band_hz[1]] if self.random_on else [])
        return max(tops, default=0.0)

    def validate(self, support_hz: float = math.inf) -> None:
        if len(self.sine_amplitude_m_s2) != 3 * len(self.sine_hz):
            msg = (f'vibration.sine_amplitude_m_s2 needs three amplitudes (x, y, z) per entry of vibration.sine_hz: '
                   f'{3 * len(self.sine_hz)} numbers, got {len(self.sine_amplitude_m_s2)}')
            raise ConfigError(msg)
        if not 0.0 < self.random_band_hz[0] < self.random_band_hz[1]:
            msg = (f'vibration.random_band_hz must be two frequencies 0 < low < high [Hz], '
                   f'got {list(self.random_band_hz)!r}')
            raise ConfigError(msg)
        limit = VIBRATION_SUPPORT_FRACTION * support_hz
        if self.top_hz > limit:
            msg = (f'vibration up to {self.top_hz:g} Hz: the support is taken quasi-statically up to a fifth of its '
                   f'frequency, {limit:.4g} Hz (ring.translation_stiffness_n_m sets it)')
            raise ConfigError(msg)


@frozen
class SensorConfig:
    """Everything a :class:`GyroSensor` needs (built from the parameters file by
    :mod:`ringgyro_ros.parameters`)."""

    ring: RingConfig
    electrodes: ElectrodeConfig
    drive_frequency_hz: float     # 0: the drive-mode resonance (softening included)
    steps_per_cycle: int
    output_rate_hz: float
    axes: tuple
    range_rad_s: float
    start_steady_state: bool
    fidelity: str
    noise: noise.NoiseConfig
    imperfections: ImperfectionConfig
    temperature: TemperatureConfig
    pressure: PressureConfig
    output: OutputConfig
    loops: LoopConfig
    triad: TriadConfig
    acceleration: AccelerationConfig
    vibration: VibrationConfig
    timing: TimingConfig
    per_axis: tuple = ()
    """Settings the rings have each their own of: (((section, field), (x, y, z)), ...) (the registry's
    per-axis parameters); the sections above hold the first ring's. :meth:`for_axis` gives a ring's."""

    def for_axis(self, axis: str) -> SensorConfig:
        """The configuration of the ring on body ``axis``: its own values of :attr:`per_axis` applied."""
        if not self.per_axis:
            return self
        k = AXIS_INDEX[axis]
        sections = {}
        for (section, field), values in self.per_axis:
            sections.setdefault(section, {})[field] = values[k]
        changes = {section: dataclasses.replace(getattr(self, section), **fields)
                   for section, fields in sections.items()}
        return dataclasses.replace(self, per_axis=(), **changes)

    def validate(self) -> None:
        """Check the whole configuration, including the pull-in limit; raise ConfigError. The checks are a
        function of the fields alone, so a configuration that passed once is not checked again (the
        parameters' builder, the sensor and its ring batch each ask: 2 ms a time)."""
        if self.__dict__.get('_valid'):
            return
        self._checks()
        self.__dict__['_valid'] = True

    def _checks(self) -> None:
        if self.per_axis:
            for (section, field), values in self.per_axis:
                if len(values) != 3:
                    msg = f'{section}.{field}: three values (x, y, z)'
                    raise ConfigError(msg)
            for axis in self.axes:
                try:
                    self.for_axis(axis).validate()
                except ConfigError as exc:
                    msg = f'the {axis} ring: {exc}'
                    raise ConfigError(msg) from None
            return
        self.ring.validate()
        self.vibration.validate(self.ring.support_frequency_hz)
        self.electrodes.validate()
        drive, sense = self.loops.drive, self.loops.sense
        drive.validate(self)
        sense.validate(self)
        self.temperature.validate()
        self.pressure.validate(self.ring)
        # the least damped the ring can be: in a vacuum where part of its damping is the gas's (a pressure
        # input may take it there)
        least = dataclasses.replace(self.pressure, pa=0.0).ring(self.ring)
        decay = (ModalCoefficients.from_ring(least).decay_rate_per_s if self.ring.formulation == 'consistent'
                 else math.inf)
        if self.imperfections.damping_split_per_s >= 2.0 * decay:
            vacuum = ' in a vacuum (pressure.gas_damping_ratio removed)' if self.pressure.gas_damping_ratio else ''
            msg = (f'imperfection.damping_split_per_s = {self.imperfections.damping_split_per_s:g} 1/s is at least '
                   f'twice the decay rate 1/tau = {decay:.4g} 1/s{vacuum}: one mode would have negative damping')
            raise ConfigError(msg)
        self.output.validate(self.output_rate_hz)
        self.timing.validate(self.output_rate_hz)
        if self.ring.formulation == 'paper' and self.noise.enabled:
            msg = ('noise needs model.formulation consistent: the paper\'s per-area equations have no physical '
                   'mass or damping to set it (set noise.enabled false)')
            raise ConfigError(msg)
        if not self.axes or len(set(self.axes)) != len(self.axes):
            msg = f'axes must be distinct entries of x, y, z, got {list(self.axes)!r}'
            raise ConfigError(msg)
        gap = self.electrodes.gap_m
        free = (1.0 - self.electrodes.min_gap_fraction) * gap
        if self.imperfections.center_offset_m >= free:
            msg = (f'imperfection.center_offset_m = {self.imperfections.center_offset_m:.3g} m leaves the ring within '
                   f'electrodes.min_gap_fraction of an electrode (gap {gap:.3g} m): it must be below {free:.3g} m')
            raise ConfigError(msg)
        margin = self.pull_in_margin()
        if margin <= 0.0:
            msg = (f'electrode voltages beyond pull-in for gap {self.electrodes.gap_m:.3g} m: the electrostatic '
                   f'softening exceeds the ring stiffness (margin {margin:.3g}; {pull_in_hint(self)})')
            raise ConfigError(msg)
        # the perfect ring at the reference temperature (the rate scaling's design) must have a drive too
        linear.operating_point(ModalCoefficients.from_ring(self.ring), self.electrode_table(), None)
        drive.validate_operating(self)
        sense.validate_operating(self)
        f0_hz = self.ring.omega0_rad_s / (2.0 * math.pi)
        if self.drive_frequency_hz > 0.0 and abs(self.drive_frequency_hz / f0_hz - 1.0) > 0.5:
            msg = (f'drive.frequency_hz = {self.drive_frequency_hz:.6g} Hz is not within 50% of the ring '
                   f'frequency {f0_hz:.6g} Hz (0 = drive at resonance)')
            raise ConfigError(msg)


    def electrode_table(self, electrodes: ElectrodeConfig | None = None) -> np.ndarray:
        """The kernel's electrode table of ``electrodes`` (default: the configuration's) on this ring, its
        area tolerance applied (:meth:`ElectrodeConfig.table`)."""
        e = self.electrodes if electrodes is None else electrodes
        imp = self.imperfections
        return e.table(self.ring.mode_number, imp.electrode_area_mismatch, imp.electrode_area_axis_deg)

    def operating_coefficients(self) -> ModalCoefficients:
        """The modal coefficients of the ring as simulated: in its gas, at the operating temperature, with its
        imperfections (the ``ring.*`` values are the reference temperature's and pressure's, perfect ring)."""
        coeffs = ModalCoefficients.from_ring(self.temperature.ring(self.pressure.ring(self.ring)))
        imp = self.imperfections
        split = imp.frequency_split_hz + self.temperature.split_coefficient_hz_per_k * self.temperature.delta_k
        if split != imp.frequency_split_hz:
            imp = dataclasses.replace(imp, frequency_split_hz=split)   # (negative: the other axis is stiffer)
        return imp.apply(coeffs, self.ring.mode_number)

    def pull_in_margin(self) -> float:
        """Linearised stiffness margin to static pull-in of this drive [-] (1: no electrodes), for
        the ring as simulated (temperature and imperfections included); the smallest of the rings'."""
        if self.per_axis:
            return min(self.for_axis(axis).pull_in_margin() for axis in self.axes)
        coeffs = self.operating_coefficients()
        n = self.ring.mode_number
        imp = self.imperfections
        table = electrode_array(self.electrodes.electrodes(n, imp.electrode_area_mismatch, imp.electrode_area_axis_deg),
                                n, self.electrodes.min_gap_fraction)
        return linear.pull_in_margin(coeffs, table)
