"""Parameters of the virtual gyroscope: one schema for the node, the simulator and tools.

``config/ringgyro.yaml`` is a ROS 2 parameters file for the node ``ring_gyro``; the
offline tools read the same file through :func:`load_params_file`, so every front end
runs the same sensor. :data:`SCHEMA` lists every parameter with its type, default, unit,
range and whether it is read-only at run time; the node turns each entry into a
``ParameterDescriptor``. No ROS imports here.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re

import yaml

from . import paramfile
from .errors import ConfigError
from .physics.config import (
    PER_AXIS,
    AccelerationConfig,
    ElectrodeConfig,
    Imperfections,
    LoopConfig,
    OutputConfig,
    SensorConfig,
    Temperature,
    TriadConfig,
    VibrationConfig,
)
from .physics.drive_modes import DRIVE_MODES
from .physics.model import RingParameters
from .physics.noise import NoiseConfig
from .physics.sense_modes import SENSE_MODES

NODE_NAME = 'ring_gyro'


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's type), description
    (with the unit), inclusive range for numbers, read-only flag, choices, ``check``: a
    function of the value that returns why it is refused (None: accepted), and ``per_axis``: the
    value may also be a list of three, the x, y and z rings' own (:data:`.physics.config.PER_AXIS`)."""

    name: str
    default: object
    description: str
    range: tuple | None = None
    read_only: bool = True
    choices: tuple | None = None
    check: object = None
    per_axis: bool = False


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
              'amplitude equations stepped at the output rate, about 1000x faster)',
              choices=('carrier', 'envelope')),
    ParamSpec('output_rate_hz', 200.0, 'Output data rate [Hz]', (1.0, 10000.0), read_only=False),
    ParamSpec('model.formulation', 'consistent',
              'consistent (SI forces, c = 2 zeta omega0 m) or paper (Eqs. 12, 13, 15 as printed)',
              choices=('consistent', 'paper')),
    ParamSpec('model.nonlinear', True, 'Keep the geometric nonlinearity gamma (false: gamma = 0)'),
    ParamSpec('ring.radius_m', 500e-6, 'Mean ring radius r [m]', (1e-6, 1.0)),
    ParamSpec('ring.thickness_m', 12.5e-6, 'Radial thickness h [m]', (1e-8, 1.0)),
    ParamSpec('ring.height_m', 30e-6, 'Axial height b [m]', (1e-8, 1.0)),
    ParamSpec('ring.youngs_modulus_pa', 210e9, "Young's modulus E [Pa]", (1e6, 1e13)),
    ParamSpec('ring.density_kg_m3', 8800.0, 'Density rho [kg/m^3]', (1.0, 1e5)),
    ParamSpec('ring.damping_ratio', 1e-4, 'Modal damping ratio zeta [-] (Q = 1/(2 zeta))', (0.0, 0.5), per_axis=True),
    ParamSpec('ring.mode_number', 2, 'Flexural mode number n [-]', (2, 8)),
    ParamSpec('ring.support_stiffness_n_m3', 0.0, 'Radial support stiffness k_r per unit area [N/m^3]',
              (0.0, 1e15)),
    ParamSpec('electrodes.layout', 'push_pull',
              'push_pull (4 drive + 4 biased pickoffs), drive_only (the paper\'s 4) or custom',
              choices=('push_pull', 'drive_only', 'custom')),
    ParamSpec('electrodes.gap_m', 5e-6, 'Electrode gap d [m]', (1e-8, 1e-2)),
    ParamSpec('electrodes.area_m2', 4.5e-9, 'Electrode overlap area a [m^2]', (1e-14, 1e-4)),
    ParamSpec('electrodes.min_gap_fraction', 0.1,
              'Pull-in is declared when a gap falls below this fraction of nominal [-]', (0.01, 0.9)),
    ParamSpec('electrodes.custom.angle_deg', [0.0], 'custom layout: electrode angles [deg]'),
    ParamSpec('electrodes.custom.v_dc_v', [0.0], 'custom layout: DC voltage per electrode [V]'),
    ParamSpec('electrodes.custom.v_ac_v', [0.0], 'custom layout: AC amplitude per electrode [V]'),
    ParamSpec('electrodes.custom.phase_deg', [0.0], 'custom layout: AC phase per electrode [deg]'),
    ParamSpec('drive.v_dc', 5.0, 'Drive electrode DC bias [V]', (0.0, 1e5), read_only=False),
    ParamSpec('drive.v_ac', 0.1, 'Drive electrode AC amplitude [V]', (0.0, 1e4), read_only=False),
    ParamSpec('drive.frequency_hz', 0.0,
              'Drive frequency [Hz]; 0 = the drive-mode resonance at the operating amplitude '
              '(drive.mode pll_agc: the frequency the PLL starts from, 0 = the computed resonance)',
              (0.0, 1e7), read_only=False),
    ParamSpec('drive.mode', 'pll_agc',
              'open_loop (fixed drive voltage and frequency, the paper\'s operation) or pll_agc (a PLL keeps the '
              'drive at resonance, an AGC holds drive.amplitude_m)', choices=tuple(DRIVE_MODES)),
    ParamSpec('drive.amplitude_m', 0.0,
              'AGC set point of the drive amplitude [m]; 0 = the amplitude drive.v_ac gives at resonance',
              (0.0, 1e-3)),
    ParamSpec('drive.pll_bandwidth_hz', 20.0, 'Closed-loop bandwidth of the drive PLL [Hz]', (1.0, 200.0)),
    ParamSpec('drive.agc_bandwidth_hz', 10.0, 'Closed-loop bandwidth of the drive AGC [Hz]', (1.0, 200.0)),
    ParamSpec('drive.v_ac_max_v', 1.0, 'Largest AC drive amplitude the AGC may apply [V]', (1e-3, 1e4)),
    ParamSpec('sense.mode', 'force_rebalance',
              'open_loop (rate from the sense motion, the paper\'s operation) or force_rebalance (forcers at '
              '45/225 deg null the sense motion; the rate is read from the rebalance force)',
              choices=tuple(SENSE_MODES)),
    ParamSpec('sense.bandwidth_hz', 50.0, 'Closed-loop bandwidth of force-to-rebalance [Hz]', (1.0, 200.0)),
    ParamSpec('sense.forcer_v_max_v', 2.0, 'Largest AC amplitude of the rebalance forcers [V]', (1e-3, 1e4)),
    ParamSpec('sense.pickoff_bias_v', 5.0, 'DC bias of the pickoff electrodes (push_pull layout) [V]',
              (0.0, 1e5)),
    ParamSpec('sense.range_rad_s', math.radians(300.0), 'Full-scale range [rad/s]; beyond it the output saturates',
              (1e-3, 1e3)),
    ParamSpec('integrator.steps_per_cycle', 8, 'Integrator steps per drive period [-]', (8, 1024)),
    ParamSpec('start.steady_state', True,
              'Start each ring on its steady drive orbit (false: from rest, reported as settling)'),
    ParamSpec('noise.enabled', True, 'Master switch of every noise source (false: a deterministic sensor)'),
    ParamSpec('noise.thermomechanical', True,
              'Brownian force noise on both modes, one-sided PSD 4 k_B T c (fluctuation-dissipation)'),
    ParamSpec('output.lowpass_hz', 0.0,
              'Digital low-pass of the output (2nd-order Butterworth at the output rate) [Hz]; 0 = off',
              (0.0, 5000.0)),
    ParamSpec('output.lsb_rad_s', 0.0, 'Output quantisation step [rad/s]; 0 = off', (0.0, 1.0)),
    ParamSpec('temperature.k', 300.0,
              'Ambient (and initial die) temperature [K] while no temperature input is given: the thermal noise '
              'bath and the tempcos', (1.0, 1000.0)),
    ParamSpec('temperature.reference_k', 300.0, 'Design and calibration temperature [K] (the ring.* values are its)',
              (1.0, 1000.0)),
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
    ParamSpec('noise.pickoff_density_m_rthz', 1e-14,
              'Readout displacement noise density on A and B [m/sqrt(Hz)]; 0 = off', (0.0, 1e-6), per_axis=True),
    ParamSpec('noise.seed', 0, 'Noise seed: 0 = fresh from the operating system (logged), > 0 = reproducible',
              (0, 2**31 - 1)),
    ParamSpec('noise.bias_instability_rad_s', 0.0,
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
    ParamSpec('ring.translation_stiffness_n_m', 200.0,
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
              check=lambda v: None if len(v) == 9 else f'nine numbers (row-major 3x3), got {len(v)}'),
    ParamSpec('acceleration.g2_sensitivity_rad_s_per_m2_s4', [0.0] * 9,
              'IEEE 1431 g^2-sensitivity (anisoelastic; vibration rectification): bias of axis i per mean square '
              'specific force along j, nine numbers row-major [rad/s per (m/s^2)^2]',
              check=lambda v: None if len(v) == 9 else f'nine numbers (row-major 3x3), got {len(v)}'),
    ParamSpec('vibration.sine_hz', [0.0], 'Sinusoidal vibrations added to the specific force: frequencies [Hz] '
              '(0 = none)'),
    ParamSpec('vibration.sine_amplitude_m_s2', [0.0, 0.0, 0.0],
              'Their amplitudes, three (x, y, z) per frequency [m/s^2]'),
    ParamSpec('vibration.random_psd_m2_s4_hz', [0.0, 0.0, 0.0],
              'Band-limited random vibration: one-sided PSD per axis x, y, z [(m/s^2)^2/Hz] (0 = none)',
              check=lambda v: None if len(v) == 3 else f'three numbers (x, y, z), got {len(v)}'),
    ParamSpec('vibration.random_band_hz', [20.0, 2000.0], 'Its band [Hz]: low, high',
              check=lambda v: None if len(v) == 2 else f'two numbers (low, high), got {len(v)}'),
    ParamSpec('triad.misalignment', [0.0] * 9,
              'Small-angle misalignment M, nine numbers row-major [rad]: measured = (I + M) body rate before '
              'scale-factor errors; M[i][j] (i != j) is the ring on axis i\'s sensitivity to rate about j (cross-axis)',
              check=lambda v: None if len(v) == 9 else f'nine numbers (row-major 3x3), got {len(v)}'),
    ParamSpec('triad.scale_factor_error', [0.0, 0.0, 0.0],
              'Scale-factor error per axis x, y, z [-]: the output is (1 + s) times the measured rate (0.001 = +0.1 %)',
              check=lambda v: None if len(v) == 3 else f'three numbers (x, y, z), got {len(v)}'),
    ParamSpec('triad.turn_on_bias_rad_s', [0.0, 0.0, 0.0],
              'Turn-on bias per axis, 1 sigma [rad/s]: drawn at each start from the noise seed, constant while '
              'running (repeatability; distinct from the in-run bias instability)',
              check=lambda v: None if len(v) == 3 else f'three numbers (x, y, z), got {len(v)}'),
    ParamSpec('noise.rate_random_walk_rad_s2_rthz', 0.0,
              'Electronics rate random walk K, sigma(tau) = K sqrt(tau/3) [rad/s/sqrt(s)]; 0 = off', (0.0, 1.0),
              per_axis=True),
)
INPUT_TYPES = ('vector3_stamped', 'twist_stamped', 'imu', 'odometry')
ACCELERATION_TYPES = ('accel_stamped', 'vector3_stamped', 'none')
"""input.acceleration_type: the message type on linear_acceleration_cmd, or none (not subscribed)."""
TEMPERATURE_TYPES = ('temperature', 'none')
"""input.temperature_type: sensor_msgs/Temperature on temperature_cmd, or none (not subscribed)."""
INTERPOLATIONS = ('linear', 'hold')
STALE_POLICIES = ('zero', 'hold')

# Parameters of the live node (and of ringgyro_bag, which runs the node's input rules
# offline); they live in the same parameters file, so every tool accepts them.
NODE_SCHEMA = (
    ParamSpec('frame_id', 'imu_link',
              f'header.frame_id of imu/data_raw and ring_state: a tf2 frame name (printable ASCII, no whitespace, '
              f'no leading /, 1 to {FRAME_ID_MAX_CHARS} characters)', read_only=False, check=frame_id_problem),
    ParamSpec('hardware_id', 'ringgyro', 'hardware_id in /diagnostics'),
    ParamSpec('input.type', 'vector3_stamped',
              'Message type on angular_velocity_cmd: geometry_msgs Vector3Stamped or TwistStamped '
              '(twist.angular), sensor_msgs Imu (angular_velocity) or nav_msgs Odometry (twist.twist.angular); '
              'rad/s in the sensor frame', choices=INPUT_TYPES),
    ParamSpec('input.timeout_s', 0.5,
              'No command for this long [s] makes the input stale (the rate and the specific force, each on its own)',
              (0.001, 3600.0), read_only=False),
    ParamSpec('input.stale_policy', 'zero',
              'Rate and specific force while stale: zero (a body at rest: zero rate, gravity) or hold (the last '
              'command)', read_only=False, choices=STALE_POLICIES),
    ParamSpec('input.interpolation', 'linear', 'Rate and specific force between commands: linear or hold',
              read_only=False, choices=INTERPOLATIONS),
    ParamSpec('input.acceleration_type', 'accel_stamped',
              'Message type on linear_acceleration_cmd, the specific force (what an accelerometer reads, '
              'm/s^2, sensor frame; gravity (0, 0, +9.80665) while none has come): geometry_msgs AccelStamped '
              '(accel.linear) or Vector3Stamped (vector); none: not subscribed (gravity throughout). Not '
              'subscribed with input.type imu, whose linear_acceleration is the specific force',
              choices=ACCELERATION_TYPES),
    ParamSpec('input.temperature_type', 'temperature',
              'temperature_cmd, the ambient temperature: temperature (sensor_msgs/Temperature, deg C) or none '
              '(not subscribed: temperature.k throughout)', choices=TEMPERATURE_TYPES),
    ParamSpec('input.temperature_timeout_s', 10.0,
              'No message on temperature_cmd (sensor_msgs/Temperature, deg C) for this long [s] makes the '
              'temperature input stale: the last ambient temperature holds', (0.001, 86400.0), read_only=False),
    ParamSpec('input.frame_id', '',
              'When set: the header.frame_id that commands on angular_velocity_cmd and linear_acceleration_cmd '
              'must carry (others are refused); empty: any frame is taken as the sensor frame', read_only=False,
              check=lambda v: None if v == '' else frame_id_problem(v)),
    ParamSpec('input.pass_linear_acceleration', True,
              'With input.type imu: copy its linear_acceleration and covariance into imu/data_raw',
              read_only=False),
    ParamSpec('imu.angular_velocity_stddev_rad_s', 0.0,
              'REP-145 override: angular_velocity_covariance diagonal = stddev^2 [rad/s]; 0 = unknown (zeros)',
              (0.0, 10.0), read_only=False),
    ParamSpec('tick_rate_hz', 200.0,
              'Integration ticks per second [Hz] (at most output_rate_hz); samples due between ticks are '
              'published together with exact stamps. Higher: lower latency, more CPU', (1.0, 10000.0),
              read_only=False),
    ParamSpec('ring_state_rate_hz', 200.0,
              'Rate of ring_state [Hz]: every k-th sample, k = round(output_rate_hz / ring_state_rate_hz) >= 1; '
              'imu/data_raw always carries every sample', (1.0, 10000.0), read_only=False),
    ParamSpec('diagnostics.period_s', 1.0, 'Period of /diagnostics [s]', (0.05, 60.0)),
    ParamSpec('max_catchup_s', 1.0,
              'A clock jump longer than this [s] restarts the rings instead of integrating it (reported); '
              'at least 2 tick periods, 2 / min(tick_rate_hz, output_rate_hz)',
              (0.01, 60.0), read_only=False),
)

SPECS = {spec.name: spec for spec in (*SCHEMA, *NODE_SCHEMA)}
SENSOR_SPECS = {spec.name for spec in SCHEMA}

CATCHUP_TICK_PERIODS = 2.0
"""``max_catchup_s`` must span at least this many tick periods: a tick that comes late by up to a
period (counted as an overrun) is integrated, not taken for a clock jump."""


def tick_period_s(values: dict) -> float:
    """The live node's tick period [s]: ``tick_rate_hz``, capped at ``output_rate_hz``."""
    return 1.0 / min(values['tick_rate_hz'], values['output_rate_hz'])


def check_node(values: dict) -> None:
    """The live node's rules across parameters (resolved ``values``); raises ConfigError with a
    one-line reason. Only the node ticks, so the offline tools do not apply them."""
    period = tick_period_s(values)
    need = CATCHUP_TICK_PERIODS * period
    if values['max_catchup_s'] < need * (1.0 - 1e-12):
        msg = (f'max_catchup_s = {values["max_catchup_s"]:g} s is below {CATCHUP_TICK_PERIODS:g} tick periods '
               f'({need:g} s; tick period 1/min(tick_rate_hz, output_rate_hz) = {period:g} s): every tick '
               'would read as a clock jump; raise max_catchup_s or the rates')
        raise ConfigError(msg)


def params_file_text(values: dict, header: str = '', node_name: str = NODE_NAME) -> str:
    """A ROS 2 parameters file (the node's section) holding the flat ``values``, nested by the
    dots of their names, with ``header`` as comment lines on top. Floats are written so that
    YAML 1.1 and rcl both read them as floats (``1.0e-14``, not ``1e-14``)."""
    tree: dict = {}
    for name, value in values.items():
        node = tree
        parts = name.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value

    def scalar(v):
        if isinstance(v, bool):
            return 'true' if v else 'false'
        if isinstance(v, float):
            text = repr(v)
            if 'e' in text and '.' not in text.split('e')[0]:
                mant, exp = text.split('e')
                text = f'{mant}.0e{exp}'
            return text
        if isinstance(v, str):
            return yaml.safe_dump(v, default_style='"').strip()
        if isinstance(v, list):
            return '[' + ', '.join(scalar(x) for x in v) + ']'
        return str(v)

    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    lines += [f'{node_name}:', '  ros__parameters:']

    def emit(node, indent):
        for key, value in node.items():
            if isinstance(value, dict):
                lines.append(f'{" " * indent}{key}:')
                emit(value, indent + 2)
            else:
                lines.append(f'{" " * indent}{key}: {scalar(value)}')

    emit(tree, 4)
    return '\n'.join(lines) + '\n'


ROS_NODE_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""Parameters rclpy declares on every node: accepted in the node's section (the node uses them),
unused by the offline tools."""


def load_params_file(path, node_name: str = NODE_NAME, require_section: bool = True) -> dict:
    """Read a ROS 2 parameters file as rcl does; return the parameters it gives this node (flat).

    The file is parsed by rcl's rules (:mod:`ringgyro_ros.paramfile`): every section whose name
    matches the node (``ring_gyro``, ``/ring_gyro``, ``/**``, ``/*``, ...) applies, in file order.
    One verdict for the node and the tools (README "Parameters files"):

    - a key in the node's own section that is no parameter of it is refused (a typo would
      otherwise be silently ignored, as rclpy ignores undeclared parameters);
    - a key under a wildcard section that the node does not have is ignored: it configures
      other nodes;
    - ``use_sim_time`` and ``start_type_description_service`` (rclpy's own) are accepted and
      not returned.

    Parameters
    ----------
    node_name : str
        The node's name or fully qualified name (``/ns/ring_gyro``).
    require_section : bool
        Refuse a file with no section for the node (the tools; the node accepts it, a launch
        may pass files for other nodes).

    Raises
    ------
    ConfigError, FileError
        With a one-line reason (file, line, what).
    """
    fqn = node_name if node_name.startswith('/') else '/' + node_name
    sections = [s for s in paramfile.read_params_file(path) if s.applies_to(fqn)]
    if not sections and require_section:
        msg = f'parameters file {path} has no section for node {fqn} (or /**)'
        raise ConfigError(msg)
    flat = {}
    for section in sections:
        for name, value in section.params.items():
            if name in SPECS:
                flat[name] = value
            elif name not in ROS_NODE_PARAMETERS and not section.wildcard:
                near = difflib.get_close_matches(name, SPECS, n=1)
                hint = f' (did you mean {near[0]}?)' if near else ''
                msg = (f'parameters file {path} line {section.lines[name]}: {name!r} is not a parameter of '
                       f'{fqn}{hint}')
                raise ConfigError(msg)
    return flat


def parse_override(text: str) -> tuple[str, object]:
    """``NAME:=VALUE`` (VALUE read as rcl reads ``--ros-args -p``) -> (name, value)."""
    name, sep, value = text.partition(':=')
    if not sep or not name.strip():
        msg = f'--param expects NAME:=VALUE, got {text!r}'
        raise ConfigError(msg)
    name = name.strip()
    return name, paramfile.parse_value(value, name)


def coerce(name: str, value):
    """Check ``value`` against the schema entry ``name``; return it in the schema's type.

    Integers are accepted for floating-point parameters (YAML writes 5 for 5.0), and
    nothing else is converted. Raises ConfigError with a one-line reason.
    """
    spec = SPECS.get(name)
    if spec is None:
        msg = f'unknown parameter {name!r}'
        raise ConfigError(msg)
    if spec.per_axis and isinstance(value, (list, tuple)):
        if len(value) != 3:
            msg = f'{name} takes one value for every ring or a list of three (x, y, z), got {len(value)} values'
            raise ConfigError(msg)
        return [coerce_scalar(spec, v, f'{name}[{"xyz"[k]}]') for k, v in enumerate(value)]
    return coerce_scalar(spec, value, name)


def coerce_scalar(spec: ParamSpec, value, name: str):
    """:func:`coerce` of one value of ``spec``'s type (``name`` in messages)."""
    default = spec.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            msg = f'{name} must be true or false, got {value!r}'
            raise ConfigError(msg)
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            msg = f'{name} must be an integer, got {value!r}'
            raise ConfigError(msg)
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            msg = f'{name} must be a number, got {value!r}'
            raise ConfigError(msg)
        value = float(value)
        if not math.isfinite(value):
            msg = f'{name} must be finite, got {value!r}'
            raise ConfigError(msg)
    elif isinstance(default, str):
        if not isinstance(value, str):
            msg = f'{name} must be a string, got {value!r}'
            raise ConfigError(msg)
    elif isinstance(default, list):
        if not isinstance(value, (list, tuple)):
            msg = f'{name} must be a list, got {value!r}'
            raise ConfigError(msg)
        elem = type(default[0])
        if elem is float:
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                msg = f'{name} must be a list of numbers, got {value!r}'
                raise ConfigError(msg)
            value = [float(v) for v in value]
        elif not all(isinstance(v, elem) for v in value):
            msg = f'{name} must be a list of {elem.__name__}, got {value!r}'
            raise ConfigError(msg)
        value = list(value)
    if spec.range is not None and not (spec.range[0] <= value <= spec.range[1]):
        msg = f'{name} = {value!r} is outside [{spec.range[0]:g}, {spec.range[1]:g}]'
        raise ConfigError(msg)
    if spec.check is not None:
        problem = spec.check(value)
        if problem:
            shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:36] + '...'
            msg = f'{name} = {shown} is refused: {problem}'
            raise ConfigError(msg)
    if spec.choices is not None:
        items = value if isinstance(value, list) else [value]
        bad = [v for v in items if v not in spec.choices]
        if bad:
            msg = f'{name}: {bad[0]!r} is not one of {", ".join(spec.choices)}'
            raise ConfigError(msg)
    return value


def resolve(flat: dict, overrides=(), strict: bool = True) -> dict:
    """Defaults, then ``flat`` (from a file), then ``overrides``; each checked by :func:`coerce`.

    Unknown names are an error when ``strict``; ``strict=False`` skips them (e.g. a
    parameters file that also configures other nodes' wildcard entries).
    """
    values = {spec.name: spec.default for spec in SPECS.values()}
    for source in (flat, dict(overrides)):
        for name, value in source.items():
            if name not in SPECS:
                if strict:
                    msg = f'unknown parameter {name!r}'
                    raise ConfigError(msg)
                continue
            values[name] = coerce(name, value)
    return values


def _section(cls, values: dict, prefix: str, **given):
    """``cls`` built from the parameters ``prefix.<field>`` named as its fields (``given`` fields
    come from elsewhere)."""
    return cls(**given, **{f.name: values[f'{prefix}.{f.name}'] for f in dataclasses.fields(cls)
                           if f.name not in given})


def sensor_config(values: dict) -> SensorConfig:
    """Build and validate the :class:`SensorConfig` described by resolved ``values``."""
    ring = RingParameters(
        radius_m=values['ring.radius_m'],
        thickness_m=values['ring.thickness_m'],
        height_m=values['ring.height_m'],
        youngs_modulus_pa=values['ring.youngs_modulus_pa'],
        density_kg_m3=values['ring.density_kg_m3'],
        damping_ratio=values['ring.damping_ratio'],
        mode_number=values['ring.mode_number'],
        nonlinear=values['model.nonlinear'],
        support_stiffness_n_m3=values['ring.support_stiffness_n_m3'],
        formulation=values['model.formulation'],
    )
    electrodes = ElectrodeConfig(
        layout=values['electrodes.layout'],
        gap_m=values['electrodes.gap_m'],
        area_m2=values['electrodes.area_m2'],
        v_dc_v=values['drive.v_dc'],
        v_ac_v=values['drive.v_ac'],
        pickoff_bias_v=values['sense.pickoff_bias_v'],
        min_gap_fraction=values['electrodes.min_gap_fraction'],
        custom_angle_deg=tuple(values['electrodes.custom.angle_deg']),
        custom_v_dc_v=tuple(values['electrodes.custom.v_dc_v']),
        custom_v_ac_v=tuple(values['electrodes.custom.v_ac_v']),
        custom_phase_deg=tuple(values['electrodes.custom.phase_deg']),
    )
    per_axis = tuple((name, tuple(values[name])) for name in PER_AXIS if isinstance(values[name], list))
    first = {name: value[0] for name, value in per_axis}     # the sections hold the x ring's values
    values = {**values, **first}
    ring = dataclasses.replace(ring, damping_ratio=values['ring.damping_ratio'],
                               translation_stiffness_n_m=values['ring.translation_stiffness_n_m'])
    config = SensorConfig(
        ring=ring,
        electrodes=electrodes,
        drive_frequency_hz=values['drive.frequency_hz'],
        steps_per_cycle=values['integrator.steps_per_cycle'],
        output_rate_hz=values['output_rate_hz'],
        axes=tuple(values['axes']),
        range_rad_s=values['sense.range_rad_s'],
        start_steady_state=values['start.steady_state'],
        fidelity=values['fidelity'],
        output=_section(OutputConfig, values, 'output'),
        temperature=_section(Temperature, values, 'temperature'),
        imperfections=_section(Imperfections, values, 'imperfection'),
        # the noise bath is the resonator's temperature
        noise=_section(NoiseConfig, values, 'noise', temperature_k=values['temperature.k']),
        loops=LoopConfig(
            drive_mode=values['drive.mode'], amplitude_m=values['drive.amplitude_m'],
            pll_bandwidth_hz=values['drive.pll_bandwidth_hz'], agc_bandwidth_hz=values['drive.agc_bandwidth_hz'],
            v_ac_max_v=values['drive.v_ac_max_v'], sense_mode=values['sense.mode'],
            bandwidth_hz=values['sense.bandwidth_hz'], forcer_v_max_v=values['sense.forcer_v_max_v']),
        triad=TriadConfig(misalignment=tuple(values['triad.misalignment']),
                          scale_factor_error=tuple(values['triad.scale_factor_error']),
                          turn_on_bias_rad_s=tuple(values['triad.turn_on_bias_rad_s'])),
        acceleration=AccelerationConfig(
            g_sensitivity_rad_s_per_m_s2=tuple(values['acceleration.g_sensitivity_rad_s_per_m_s2']),
            g2_sensitivity_rad_s_per_m2_s4=tuple(values['acceleration.g2_sensitivity_rad_s_per_m2_s4'])),
        vibration=VibrationConfig(sine_hz=tuple(values['vibration.sine_hz']),
                                  sine_amplitude_m_s2=tuple(values['vibration.sine_amplitude_m_s2']),
                                  random_psd_m2_s4_hz=tuple(values['vibration.random_psd_m2_s4_hz']),
                                  random_band_hz=tuple(values['vibration.random_band_hz'])),
        per_axis=per_axis,
    )
    config.validate()
    return config
