"""The parameter registry: every parameter of the node, the simulator and the tools, declared once.

Each :class:`ParamSpec` gives a parameter's name, default (its type is the parameter's type),
description (its unit in brackets), inclusive range (of every element, for a list), choices, a
``check`` for what a range cannot say, whether it is per axis (a list of three: the x, y and z rings'
own), whether it may change while the node runs (``live``), and ``setting``: the attribute of
:class:`~ringgyro_ros.physics.settings.SensorConfig` it sets. Everything else follows from it: the
node's ``ParameterDescriptor`` (:mod:`ringgyro_ros.ros.parameters`), the checks of values
(:mod:`.values`), the per-axis map :data:`PER_AXIS`, the settings (:mod:`.builder`), and the shipped
``config/ringgyro.yaml`` and the README's table (held equal by test/test_registry.py). The defaults
of the ring's, the noise's and the clock's parameters are read from their settings types (:data:`_RING`);
the other settings types have no defaults of their own. No ROS imports.
"""
from __future__ import annotations

import math
import re

from ..errors import ConfigError
from ..physics.drive_modes import DRIVE_MODES
from ..physics.model import INERTIA_MODELS, RingConfig
from ..physics.modes import choices_text
from ..physics.noise import NoiseConfig
from ..physics.quantities import (
    MAX_INPUT_RATE_RAD_S,
    MAX_SPECIFIC_FORCE_M_S2,
    PRESSURE_RANGE_PA,
    STANDARD_ATMOSPHERE_PA,
    STANDARD_GRAVITY_M_S2,
    TEMPERATURE_RANGE_K,
)
from ..physics.sense_modes import SENSE_MODES
from ..physics.timing import CLOCK_ERROR_MAX_PPM, STAMP_OFFSET_MAX_S, TimingConfig
from ..physics.vibration import RANDOM_PERIOD_S

_RING, _NOISE, _TIMING = RingConfig(), NoiseConfig(), TimingConfig()
"""Where the defaults of the ``ring.*``, ``model.*``, ``noise.*``, ``timing.*`` and ``temperature.k``
parameters are declared: the fields of those three settings types, which the physics, its tests and the
tools also build directly (``RingConfig(nonlinear=False)``). Every other parameter's default is written
here; the other settings types have none. One default per parameter either way."""

SECTIONS = {'imperfection': 'imperfections'}
"""Parameter prefixes whose :class:`SensorConfig` section is named otherwise (the others: the prefix)."""
_UNIT = re.compile(r'\[([^\]]+)\]')


class ParamSpec:
    """One parameter (module docstring). A plain class: the registry costs no dataclass work at import.

    Parameters
    ----------
    name : str
        The parameter's name (dots group it: ``ring.radius_m``).
    default
        Its default; its type is the parameter's (a list: of its first element's type).
    description : str
        What it is, its unit in the first brackets (``[Hz]``); shown by the node's descriptor.
    range : tuple of 2 numbers, optional
        Inclusive bounds of the value (of each element of a list).
    live : bool
        The node accepts a change while it runs (False: read-only).
    choices : tuple of str, optional
        The allowed values (of each element of a list).
    check : callable, optional
        ``check(value)`` -> why the (typed, in range) value is refused, or None.
    per_axis : bool
        The value may also be a list of three: the x, y and z rings' own.
    setting : str or tuple of str
        ``section.field`` (or ``field``) of SensorConfig it sets; '' (default): the name with its prefix
        mapped by :data:`SECTIONS`. Node parameters set none.
    """

    __slots__ = ('name', 'default', 'description', 'range', 'live', 'choices', 'check', 'per_axis', 'setting')

    def __init__(self, name, default, description, range=None, live=False, choices=None, check=None,
                 per_axis=False, setting=''):
        self.name = name
        self.default = default
        self.description = description
        self.range = range
        self.live = live
        self.choices = choices
        self.check = check
        self.per_axis = per_axis
        if not setting:
            prefix, dot, rest = name.partition('.')
            setting = f'{SECTIONS.get(prefix, prefix)}.{rest}' if dot else name
        self.setting = (setting,) if isinstance(setting, str) else tuple(setting)

    @property
    def read_only(self) -> bool:
        return not self.live

    @property
    def unit(self) -> str:
        """The unit, from the description's first brackets ('' for none: strings, switches)."""
        found = _UNIT.search(self.description)
        return found.group(1) if found else ''

    @property
    def targets(self) -> tuple:
        """((section or '', field), ...) of SensorConfig this parameter sets ('' : SensorConfig itself)."""
        return tuple(tuple(s.split('.')) if '.' in s else ('', s) for s in self.setting)

    def __repr__(self) -> str:
        return f'ParamSpec({self.name!r}, {self.default!r})'


MAX_RANDOM_PSD_M2_S4_HZ = MAX_SPECIFIC_FORCE_M_S2 ** 2 * RANDOM_PERIOD_S / 2.0
"""Largest one-sided PSD of the random vibration [(m/s^2)^2/Hz], 4e10: the narrowest band holds one line
of the synthesised series (lines 1 / RANDOM_PERIOD_S Hz apart, each of amplitude sqrt(2 S df),
:mod:`.physics.vibration`), and that line's amplitude stays within the specific force a message may
carry, MAX_SPECIFIC_FORCE_M_S2 (1e5 m/s^2): S <= a_max^2 / (2 df)."""

def _length(count: int, what: str):
    """The check of a list of ``count`` values (``what`` in the reason)."""
    return lambda value: None if len(value) == count else f'{what}, got {len(value)}'


FRAME_ID_MAX_CHARS = 256
_FRAME_ID = re.compile(r'[!-~]+')   # printable ASCII, no whitespace


def frame_id_problem(value: str) -> str | None:
    """Why ``value`` is not a usable frame id (tf2 names, as URDF links are), or None.

    Refused: empty (tf2 refuses it), a leading '/' (tf2: "frame_ids cannot start with a '/'"),
    whitespace, control or non-ASCII characters, and more than FRAME_ID_MAX_CHARS characters.
    """
    if not value:
        return 'a frame id cannot be empty'
    if len(value) > FRAME_ID_MAX_CHARS:
        return f'{len(value)} characters, more than {FRAME_ID_MAX_CHARS}'
    if not _FRAME_ID.fullmatch(value):
        return 'only printable ASCII without whitespace or control characters'
    if value.startswith('/'):
        return "tf2 frame ids cannot start with a '/'"
    return None


SCHEMA = (
    ParamSpec('axes', ['x', 'y', 'z'], 'Body axes that carry a ring (each its own ring model)',
              choices=('x', 'y', 'z')),
    ParamSpec('fidelity', 'carrier',
              'Integration fidelity: carrier (resolves every drive cycle) or envelope (cycle-averaged '
              'amplitude equations stepped at the output rate, about 50x faster than the carrier: '
              'docs/performance.md)',
              choices=('carrier', 'envelope')),
    ParamSpec('output_rate_hz', 200.0, 'Output data rate [Hz]', (1.0, 10000.0), live=True),
    ParamSpec('model.formulation', _RING.formulation,
              'consistent (SI forces, c = 2 zeta omega0 m) or paper (Eqs. 12, 13, 15 as printed)',
              choices=('consistent', 'paper'), setting='ring.formulation'),
    ParamSpec('model.nonlinear', _RING.nonlinear, 'Keep the geometric nonlinearity gamma (false: gamma = 0)',
              setting='ring.nonlinear'),
    ParamSpec('model.inertia', _RING.inertia,
              'radial (Eq. 1: the radial motion\'s inertia alone, angular gain 1/n^2) or full (with the tangential '
              'motion of the inextensional mode: Bryan\'s gain 2/(n^2 + 1), omega0 lower by n/sqrt(n^2 + 1); '
              'model.formulation consistent only)', choices=INERTIA_MODELS, setting='ring.inertia'),
    ParamSpec('ring.radius_m', _RING.radius_m, 'Mean ring radius r [m]', (1e-6, 1.0)),
    ParamSpec('ring.thickness_m', _RING.thickness_m, 'Radial thickness h [m]', (1e-8, 1.0)),
    ParamSpec('ring.height_m', _RING.height_m, 'Axial height b [m]', (1e-8, 1.0)),
    ParamSpec('ring.youngs_modulus_pa', _RING.youngs_modulus_pa, "Young's modulus E [Pa]", (1e6, 1e13)),
    ParamSpec('ring.density_kg_m3', _RING.density_kg_m3, 'Density rho [kg/m^3]', (1.0, 1e5)),
    ParamSpec('ring.damping_ratio', _RING.damping_ratio, 'Modal damping ratio zeta [-] (Q = 1/(2 zeta))', (0.0, 0.5),
              per_axis=True),
    ParamSpec('ring.mode_number', _RING.mode_number, 'Flexural mode number n [-]', (2, 8)),
    ParamSpec('ring.support_stiffness_n_m3', _RING.support_stiffness_n_m3,
              'Radial support stiffness k_r per unit area [N/m^3]', (0.0, 1e15)),
    ParamSpec('electrodes.layout', 'push_pull',
              'push_pull (4 drive + 4 biased pickoffs), drive_only (the paper\'s 4) or custom',
              choices=('push_pull', 'drive_only', 'custom')),
    ParamSpec('electrodes.gap_m', 5e-6, 'Electrode gap d [m]', (1e-8, 1e-2)),
    ParamSpec('electrodes.area_m2', 4.5e-9, 'Electrode overlap area a [m^2]', (1e-14, 1e-4)),
    ParamSpec('electrodes.min_gap_fraction', 0.1,
              'Pull-in is declared when a gap falls below this fraction of nominal [-]', (0.01, 0.9)),
    ParamSpec('electrodes.custom.angle_deg', [0.0], 'custom layout: electrode angles [deg]',
              setting='electrodes.custom_angle_deg'),
    ParamSpec('electrodes.custom.v_dc_v', [0.0], 'custom layout: DC voltage per electrode [V]',
              setting='electrodes.custom_v_dc_v'),
    ParamSpec('electrodes.custom.v_ac_v', [0.0], 'custom layout: AC amplitude per electrode [V]',
              setting='electrodes.custom_v_ac_v'),
    ParamSpec('electrodes.custom.phase_deg', [0.0], 'custom layout: AC phase per electrode [deg]',
              setting='electrodes.custom_phase_deg'),
    ParamSpec('drive.v_dc', 5.0, 'Drive electrode DC bias [V]', (0.0, 1e5), live=True, setting='electrodes.v_dc_v'),
    ParamSpec('drive.v_ac', 0.1, 'Drive electrode AC amplitude [V]', (0.0, 1e4), live=True,
              setting='electrodes.v_ac_v'),
    ParamSpec('drive.frequency_hz', 0.0,
              'Drive frequency [Hz]; 0 = the drive-mode resonance at the operating amplitude '
              '(drive.mode pll_agc: the frequency the PLL starts from, 0 = the computed resonance)',
              (0.0, 1e7), live=True, setting='drive_frequency_hz'),
    ParamSpec('drive.mode', 'pll_agc', choices_text(DRIVE_MODES), choices=tuple(DRIVE_MODES),
              setting='loops.drive_mode'),
    ParamSpec('drive.amplitude_m', 0.0,
              'AGC set point of the drive amplitude [m]; 0 = the amplitude drive.v_ac gives at resonance',
              (0.0, 1e-3), setting='loops.amplitude_m'),
    ParamSpec('drive.pll_bandwidth_hz', 20.0, 'Closed-loop bandwidth of the drive PLL [Hz]', (1.0, 200.0),
              setting='loops.pll_bandwidth_hz'),
    ParamSpec('drive.agc_bandwidth_hz', 10.0,
              'Closed-loop bandwidth of the drive AGC (sense.mode whole_angle: of its energy loop) [Hz]', (1.0, 200.0),
              setting='loops.agc_bandwidth_hz'),
    ParamSpec('drive.v_ac_max_v', 1.0, 'Largest AC drive amplitude the AGC may apply [V]', (1e-3, 1e4),
              setting='loops.v_ac_max_v'),
    ParamSpec('sense.mode', 'force_rebalance', choices_text(SENSE_MODES), choices=tuple(SENSE_MODES),
              setting='loops.sense_mode'),
    ParamSpec('sense.bandwidth_hz', 50.0,
              'Closed-loop bandwidth of force-to-rebalance (sense.mode whole_angle: of its quadrature loop) [Hz]',
              (1.0, 200.0),
              setting='loops.bandwidth_hz'),
    ParamSpec('sense.forcer_v_max_v', 2.0, 'Largest AC amplitude of the rebalance forcers [V]', (1e-3, 1e4),
              setting='loops.forcer_v_max_v'),
    ParamSpec('sense.pickoff_bias_v', 5.0, 'DC bias of the pickoff electrodes (push_pull layout) [V]',
              (0.0, 1e5), setting='electrodes.pickoff_bias_v'),
    ParamSpec('sense.range_rad_s', math.radians(300.0), 'Full-scale range [rad/s]; beyond it the output saturates',
              (1e-3, MAX_INPUT_RATE_RAD_S), setting='range_rad_s'),
    ParamSpec('sense.virtual_rate_rad_s', 0.0,
              'Virtual precession rate of sense.mode whole_angle [rad/s]: the pattern is turned as by this input '
              'rate and the output takes it out (escapes lock-in, averages the angle-dependent drift); 0 = off',
              (-400.0, 400.0), setting='loops.virtual_rate_rad_s'),
    ParamSpec('sense.quadrature_loop', True,
              'Run the quadrature loop of sense.mode whole_angle (false: no quadrature force)',
              setting='loops.quadrature_loop'),
    ParamSpec('integrator.steps_per_cycle', 8, 'Integrator steps per drive period [-]', (8, 1024),
              setting='steps_per_cycle'),
    ParamSpec('start.steady_state', True,
              'Start each ring on its steady drive orbit (false: from rest, reported as settling)',
              setting='start_steady_state'),
    ParamSpec('noise.enabled', _NOISE.enabled, 'Master switch of every noise source (false: a deterministic sensor)'),
    ParamSpec('noise.thermomechanical', _NOISE.thermomechanical,
              'Brownian force noise on both modes, one-sided PSD 4 k_B T c (fluctuation-dissipation)'),
    ParamSpec('output.lowpass_hz', 0.0,
              'Digital low-pass of the output (2nd-order Butterworth at the output rate) [Hz]; 0 = off',
              (0.0, 5000.0)),
    ParamSpec('output.lsb_rad_s', 0.0, 'Output quantisation step [rad/s]; 0 = off', (0.0, 1.0)),
    ParamSpec('temperature.k', _NOISE.temperature_k,
              'Ambient (and initial die) temperature [K] while no temperature input is given: the thermal noise '
              'bath and the tempcos', TEMPERATURE_RANGE_K, setting=('temperature.k', 'noise.temperature_k')),
    ParamSpec('temperature.reference_k', 300.0, 'Design and calibration temperature [K] (the ring.* values are its)',
              TEMPERATURE_RANGE_K),
    ParamSpec('temperature.modulus_coefficient_per_k', -60e-6,
              "Young's modulus tempco dE/(E dT) [1/K] (silicon about -60e-6): w0 moves by half", (-1e-2, 1e-2),
              per_axis=True),
    ParamSpec('temperature.bias_coefficient_rad_s_per_k', 0.0, 'Bias tempco of the electronics [rad/s/K]',
              (-1.0, 1.0), per_axis=True),
    ParamSpec('temperature.scale_factor_coefficient_per_k', 0.0, 'Scale-factor tempco of the electronics [1/K]',
              (-1e-1, 1e-1), per_axis=True),
    ParamSpec('temperature.time_constant_s', 30.0,
              "The die's thermal time constant behind the ambient temperature input [s]; 0 = the die is the ambient",
              (0.0, 1e6)),
    ParamSpec('temperature.damping_coefficient_per_k', 0.0, 'Tempco of the damping ratio dzeta / (zeta dT) [1/K]',
              (-0.1, 0.1), per_axis=True),
    ParamSpec('temperature.split_coefficient_hz_per_k', 0.0,
              'Tempco of the frequency split, along imperfection.stiffness_axis_deg [Hz/K]', (-100.0, 100.0),
              per_axis=True),
    ParamSpec('temperature.bias_rate_coefficient_rad_s_per_k_s', 0.0,
              'Bias per rate of change of the die temperature [rad/s per K/s] (IEEE 1431 dT/dt term)', (-10.0, 10.0),
              per_axis=True),
    ParamSpec('noise.pickoff_density_m_rthz', _NOISE.pickoff_density_m_rthz,
              'Readout displacement noise density on A and B [m/sqrt(Hz)]; 0 = off', (0.0, 1e-6), per_axis=True),
    ParamSpec('noise.seed', _NOISE.seed, 'Noise seed: 0 = fresh from the operating system (logged), > 0 = reproducible',
              (0, 2**31 - 1)),
    ParamSpec('noise.bias_instability_rad_s', _NOISE.bias_instability_rad_s,
              'Electronics flicker noise as the IEEE 952 bias instability B (Allan floor 0.664 B) [rad/s]; 0 = off',
              (0.0, 1.0), per_axis=True),
    ParamSpec('imperfection.frequency_split_hz', 0.0, 'Frequency split between the two modes [Hz]', (0.0, 1e3),
              per_axis=True),
    ParamSpec('imperfection.stiffness_axis_deg', 0.0, 'Principal stiffness axis from the drive axis [deg]',
              (-180.0, 180.0), per_axis=True),
    ParamSpec('imperfection.damping_split_per_s', 0.0, 'Split of the modes\' amplitude decay rates Delta(1/tau) [1/s]',
              (0.0, 1e4), per_axis=True),
    ParamSpec('imperfection.damping_axis_deg', 0.0, 'Principal damping axis from the drive axis [deg]',
              (-180.0, 180.0), per_axis=True),
    ParamSpec('imperfection.demodulator_phase_error_rad', 0.0, 'Phase error of the sense demodulator reference [rad]',
              (-math.pi, math.pi), per_axis=True),
    ParamSpec('ring.translation_stiffness_n_m', _RING.translation_stiffness_n_m,
              'Stiffness of the support against the ring\'s in-plane translation (the n = 1 rigid motion) [N/m]; '
              '0 = rigid. With the ring\'s mass it sets the support frequency (22 kHz by default); a specific force f '
              'moves the ring by -f / omega_s^2, which moves every electrode gap', (0.0, 1e12), per_axis=True),
    ParamSpec('imperfection.center_offset_m', 0.0,
              'Gap tolerance: the ring centre\'s offset from the electrodes\' centre [m] (gaps d - e cos(theta - '
              'theta_e))', (0.0, 1e-3), per_axis=True),
    ParamSpec('imperfection.center_offset_axis_deg', 0.0, 'Direction of that offset from the drive axis [deg]',
              (-180.0, 180.0), per_axis=True),
    ParamSpec('imperfection.electrode_area_mismatch', 0.0,
              'Area tolerance with the n = 1 pattern: electrode areas a (1 + m cos(theta - theta_m)) [-]',
              (-0.5, 0.5), per_axis=True),
    ParamSpec('imperfection.electrode_area_axis_deg', 0.0, 'Direction theta_m of that pattern [deg]',
              (-180.0, 180.0), per_axis=True),
    ParamSpec('imperfection.translation_stiffness_mismatch', 0.0,
              'Support tolerance: the translation stiffness along the drive axis and 90 deg from it, k (1 +- m/2) [-]',
              (-1.0, 1.0), per_axis=True),
    ParamSpec('acceleration.g_sensitivity_rad_s_per_m_s2', [0.0] * 9,
              'IEEE 1431 g-sensitivity, a parametric layer over the physics: bias of axis i per specific force along '
              'j, nine numbers row-major [rad/s per m/s^2]',
              check=_length(9, 'nine numbers (row-major 3x3)')),
    ParamSpec('acceleration.g2_sensitivity_rad_s_per_m2_s4', [0.0] * 9,
              'IEEE 1431 g^2-sensitivity (anisoelastic; vibration rectification): bias of axis i per mean square '
              'specific force along j, nine numbers row-major [rad/s per (m/s^2)^2]',
              check=_length(9, 'nine numbers (row-major 3x3)')),
    ParamSpec('vibration.sine_hz', [0.0], 'Sinusoidal vibrations added to the specific force: frequencies [Hz] '
              '(0 = none)', (0.0, math.inf)),
    ParamSpec('vibration.sine_amplitude_m_s2', [0.0, 0.0, 0.0],
              'Their amplitudes, three (x, y, z) per frequency [m/s^2]',
              (-MAX_SPECIFIC_FORCE_M_S2, MAX_SPECIFIC_FORCE_M_S2)),
    ParamSpec('vibration.random_psd_m2_s4_hz', [0.0, 0.0, 0.0],
              'Band-limited random vibration: one-sided PSD per axis x, y, z [(m/s^2)^2/Hz] (0 = none)',
              (0.0, MAX_RANDOM_PSD_M2_S4_HZ), check=_length(3, 'three numbers (x, y, z)')),
    ParamSpec('vibration.random_band_hz', [20.0, 2000.0], 'Its band [Hz]: low, high',
              check=_length(2, 'two numbers (low, high)')),
    ParamSpec('triad.misalignment', [0.0] * 9,
              'Small-angle misalignment M, nine numbers row-major [rad]: measured = (I + M) body rate before '
              'scale-factor errors; M[i][j] (i != j) is the ring on axis i\'s sensitivity to rate about j (cross-axis)',
              (-0.1, 0.1),
              check=_length(9, 'nine numbers (row-major 3x3)')),
    ParamSpec('triad.scale_factor_error', [0.0, 0.0, 0.0],
              'Scale-factor error per axis x, y, z [-]: the output is (1 + s) times the measured rate (0.001 = +0.1 %)',
              (-0.5, 0.5), check=_length(3, 'three numbers (x, y, z)')),
    ParamSpec('triad.turn_on_bias_rad_s', [0.0, 0.0, 0.0],
              'Turn-on bias per axis, 1 sigma [rad/s]: drawn at each start from the noise seed, constant while '
              'running (repeatability; distinct from the in-run bias instability)', (0.0, 1.0),
              check=_length(3, 'three numbers (x, y, z)')),
    ParamSpec('noise.rate_random_walk_rad_s2_rthz', _NOISE.rate_random_walk_rad_s2_rthz,
              'Electronics rate random walk K, sigma(tau) = K sqrt(tau/3) [rad/s/sqrt(s)]; 0 = off', (0.0, 1.0),
              per_axis=True),
    ParamSpec('timing.clock_error_ppm', _TIMING.clock_error_ppm,
              "The sensor's clock error epsilon [ppm]: it samples at output_rate_hz (1 + epsilon) and its stamps "
              'run (1 + epsilon) fast (docs/timing.md)', (-CLOCK_ERROR_MAX_PPM, CLOCK_ERROR_MAX_PPM)),
    ParamSpec('timing.stamp_offset_s', _TIMING.stamp_offset_s,
              'Stamp minus the sensor clock at the true sampling instant, t_d [s], either sign',
              (-STAMP_OFFSET_MAX_S, STAMP_OFFSET_MAX_S)),
    ParamSpec('timing.stamp_jitter_s', _TIMING.stamp_jitter_s,
              'White jitter of the stamps, standard deviation [s] (bounded: the stamps stay strictly increasing; '
              'at most 0.148 / output_rate_hz)', (0.0, math.inf)),
    ParamSpec('timing.drop_probability', _TIMING.drop_probability,
              'Long-run fraction of samples lost [-] (the stream skips them)', (0.0, 1.0),
              check=lambda v: 'the fraction of samples lost must be below 1' if v >= 1.0 else None),
    ParamSpec('timing.drop_burst_mean', _TIMING.drop_burst_mean,
              'Mean length of a run of lost samples [samples]; with losses at least max(1, p / (1 - p)), '
              'p = timing.drop_probability', (0.0, math.inf)),
    ParamSpec('pressure.pa', STANDARD_ATMOSPHERE_PA,
              'Gas pressure around the ring [Pa] (the cavity\'s for a sealed part, the ambient for an unsealed one) '
              'while no pressure input is given', PRESSURE_RANGE_PA),
    ParamSpec('pressure.reference_pa', STANDARD_ATMOSPHERE_PA,
              'Pressure at which ring.damping_ratio is given and the electronics designed [Pa]',
              (1e-6, PRESSURE_RANGE_PA[1])),
    ParamSpec('pressure.gas_damping_ratio', 0.0,
              "The gas's share of ring.damping_ratio at pressure.reference_pa [-], proportional to the pressure "
              '(free-molecular gas damping; the rest of the damping is not); 0 = the pressure has no effect',
              (0.0, 0.5)),
    ParamSpec('ring.support_stiffness_n_m', _RING.support_stiffness_n_m,
              'The suspension (4n radial spokes to the anchor) as a stiffness added to each n-th mode [N/m] (paper '
              'formulation: per unit area, divided by b r); 0 = the paper\'s free ring. Both modes stiffen alike: '
              'omega0 = sqrt((k + k_s) / m0). Bounded as ring.translation_stiffness_n_m, the same spokes\' stiffness '
              'against translation', (0.0, 1e12), per_axis=True),
)
INPUT_TYPES = ('vector3_stamped', 'twist_stamped', 'imu', 'odometry')
ACCELERATION_TYPES = ('accel_stamped', 'vector3_stamped', 'none')
"""input.acceleration_type: the message type on linear_acceleration_cmd, or none (not subscribed)."""
TEMPERATURE_TYPES = ('temperature', 'none')
"""input.temperature_type: sensor_msgs/Temperature on temperature_cmd, or none (not subscribed)."""
PRESSURE_TYPES = ('fluid_pressure', 'none')
"""input.pressure_type: sensor_msgs/FluidPressure on pressure_cmd, or none (not subscribed)."""
INTERPOLATIONS = ('linear', 'hold')
STALE_POLICIES = ('zero', 'hold')

# Parameters of the live node (and of ringgyro_bag, which runs the node's input rules
# offline); they live in the same parameters file, so every tool accepts them.
CATCHUP_TICK_PERIODS = 2.0
"""``max_catchup_s`` must span at least this many tick periods: a tick that comes late by up to a
period (counted as an overrun) is integrated, not taken for a clock jump."""
AUTO_CATCHUP_S = 1.0
"""``max_catchup_s: 0`` means the larger of this [s] and CATCHUP_TICK_PERIODS tick periods."""
MIN_CATCHUP_S = 0.01
"""The smallest ``max_catchup_s`` other than 0 [s]: building the rings at a start takes tens of ms."""

NODE_SCHEMA = (
    ParamSpec('frame_id', 'imu_link',
              f'header.frame_id of imu/data_raw and ring_state: a tf2 frame name (printable ASCII, no whitespace, '
              f'no leading /, 1 to {FRAME_ID_MAX_CHARS} characters)', live=True, check=frame_id_problem),
    ParamSpec('hardware_id', 'ringgyro', 'hardware_id in /diagnostics'),
    ParamSpec('input.type', 'vector3_stamped',
              'Message type on angular_velocity_cmd: geometry_msgs Vector3Stamped or TwistStamped '
              '(twist.angular), sensor_msgs Imu (angular_velocity) or nav_msgs Odometry (twist.twist.angular); '
              'rad/s in the sensor frame', choices=INPUT_TYPES),
    ParamSpec('input.timeout_s', 0.5,
              'No command for this long [s] makes the input stale (the rate and the specific force, each on its own)',
              (0.001, 3600.0), live=True),
    ParamSpec('input.stale_policy', 'zero',
              'Rate and specific force while stale: zero (a body at rest: zero rate, gravity) or hold (the last '
              'command)', live=True, choices=STALE_POLICIES),
    ParamSpec('input.interpolation', 'linear', 'Rate and specific force between commands: linear or hold',
              live=True, choices=INTERPOLATIONS),
    ParamSpec('input.acceleration_type', 'accel_stamped',
              'Message type on linear_acceleration_cmd, the specific force (what an accelerometer reads, '
              f'm/s^2, sensor frame; gravity (0, 0, +{STANDARD_GRAVITY_M_S2:g}) while none has come): '
              'geometry_msgs AccelStamped '
              '(accel.linear) or Vector3Stamped (vector); none: not subscribed (gravity throughout). Not '
              'subscribed with input.type imu, whose linear_acceleration is the specific force',
              choices=ACCELERATION_TYPES),
    ParamSpec('input.temperature_type', 'temperature',
              'temperature_cmd, the ambient temperature: temperature (sensor_msgs/Temperature, deg C) or none '
              '(not subscribed: temperature.k throughout)', choices=TEMPERATURE_TYPES),
    ParamSpec('input.temperature_timeout_s', 10.0,
              'No message on temperature_cmd (sensor_msgs/Temperature, deg C) for this long [s] makes the '
              'temperature input stale: the last ambient temperature holds', (0.001, 86400.0), live=True),
    ParamSpec('input.pressure_type', 'none',
              'pressure_cmd, the gas pressure around the ring: fluid_pressure (sensor_msgs/FluidPressure, Pa) or none '
              '(not subscribed: pressure.pa throughout)', choices=PRESSURE_TYPES),
    ParamSpec('input.pressure_timeout_s', 10.0,
              'No message on pressure_cmd (sensor_msgs/FluidPressure, Pa) for this long [s] makes the pressure input '
              'stale: the last pressure holds', (0.001, 86400.0), live=True),
    ParamSpec('input.frame_id', '',
              'When set: the header.frame_id that commands on angular_velocity_cmd and linear_acceleration_cmd '
              'must carry (others are refused); empty: any frame is taken as the sensor frame', live=True,
              check=lambda v: None if v == '' else frame_id_problem(v)),
    ParamSpec('input.pass_linear_acceleration', True,
              'With input.type imu: copy its linear_acceleration and covariance into imu/data_raw',
              live=True),
    ParamSpec('imu.angular_velocity_stddev_rad_s', 0.0,
              'REP-145 override: angular_velocity_covariance diagonal = stddev^2 [rad/s]; 0 = unknown (zeros)',
              (0.0, 10.0), live=True),
    ParamSpec('tick_rate_hz', 200.0,
              'Integration ticks per second [Hz] (at most output_rate_hz); samples due between ticks are '
              'published together with exact stamps. Higher: lower latency, more CPU', (1.0, 10000.0),
              live=True),
    ParamSpec('ring_state_rate_hz', 200.0,
              'Rate of ring_state [Hz]: every k-th sample, k = round(output_rate_hz / ring_state_rate_hz) >= 1; '
              'imu/data_raw always carries every sample', (1.0, 10000.0), live=True),
    ParamSpec('diagnostics.period_s', 1.0, 'Period of /diagnostics [s]', (0.05, 60.0)),
    ParamSpec('max_catchup_s', 0.0,
              'A clock jump longer than this [s] restarts the rings instead of integrating it (reported); '
              f'at least {CATCHUP_TICK_PERIODS:g} tick periods, {CATCHUP_TICK_PERIODS:g} / min(tick_rate_hz, '
              f'output_rate_hz); 0 = the larger of {AUTO_CATCHUP_S:g} s and {CATCHUP_TICK_PERIODS:g} tick periods',
              (0.0, 60.0), live=True,
              check=lambda v: None if v == 0.0 or v >= MIN_CATCHUP_S else f'0 (automatic) or at least '
                                                                          f'{MIN_CATCHUP_S:g} s'),
)


SPECS = {spec.name: spec for spec in (*SCHEMA, *NODE_SCHEMA)}
SENSOR_SPECS = {spec.name for spec in SCHEMA}
PER_AXIS = {spec.name: spec.targets[0] for spec in SCHEMA if spec.per_axis}
"""The settings the rings of a triad may each have their own of: parameter name -> (section, field)."""


def did_you_mean(name: str, known=SPECS) -> str:
    """`` (did you mean NAME?)`` for the known name nearest to a misspelt ``name``, or ''."""
    import difflib  # here: only a misspelt name needs it (1 ms of every start otherwise)

    near = difflib.get_close_matches(name, known, n=1)
    return f' (did you mean {near[0]}?)' if near else ''


def unknown_parameter(name: str) -> ConfigError:
    """The error of a name that is no parameter, with the nearest one."""
    return ConfigError(f'unknown parameter {name!r}{did_you_mean(name)}')


def tick_period_s(values: dict) -> float:
    """The live node's tick period [s]: ``tick_rate_hz``, capped at ``output_rate_hz``."""
    return 1.0 / min(values['tick_rate_hz'], values['output_rate_hz'])


def max_catchup_s(values: dict) -> float:
    """The clock jump [s] beyond which the node restarts the rings: ``max_catchup_s``, or when it is 0 the
    larger of AUTO_CATCHUP_S and CATCHUP_TICK_PERIODS tick periods."""
    given = values['max_catchup_s']
    return given if given > 0.0 else max(AUTO_CATCHUP_S, CATCHUP_TICK_PERIODS * tick_period_s(values))


def check_node(values: dict) -> None:
    """The live node's rules across parameters (resolved ``values``); raises ConfigError with a
    one-line reason. Only the node ticks, so the offline tools do not apply them."""
    period = tick_period_s(values)
    need = CATCHUP_TICK_PERIODS * period
    if max_catchup_s(values) < need * (1.0 - 1e-12):
        msg = (f'max_catchup_s = {values["max_catchup_s"]:g} s is below {CATCHUP_TICK_PERIODS:g} tick periods '
               f'({need:g} s; tick period 1/min(tick_rate_hz, output_rate_hz) = {period:g} s): every tick '
               'would read as a clock jump; raise max_catchup_s or the rates')
        raise ConfigError(msg)
