"""The sensor's input quantities, declared once: the body rate, the specific force, the ambient temperature, the
gas pressure around the ring.

Each :class:`Quantity` says what every reader of an input needs of it: its unit and width, the limits a value
must keep (finite and within [``low``, ``high``] per component), its ``rest`` value (before any input, and
the fall-back of ``input.stale_policy: zero``), where a message carries it (:attr:`Quantity.messages`: by
the parameter value that selects the message type, the ROS type name and the attribute path of the field;
read with :meth:`Quantity.read`), its CSV profile columns, its ``ringgyro_bag convert`` option, and its
stale rules (the parameters naming its timeout, stale policy and interpolation, or the fixed rule where
it has no parameter), and where the sensor takes it: its topic, the parameter selecting its message type,
the node's refusal and stale reports, its argument of the sensor's input.

Used by the command buffers (:mod:`ringgyro_ros.session.commands`), the batch's checks
(:mod:`.batch`), the profile readers (:mod:`.profiles`, :mod:`ringgyro_ros.formats.csv_profiles`), the
message builders (:mod:`ringgyro_ros.formats.messages`), the sensor session's topics and stale reports
(:mod:`ringgyro_ros.session.sensor_session`), the node's subscriptions and the bag converter. No ROS
imports: a message is read by attribute names, whatever its class.
"""
from __future__ import annotations

import dataclasses
import math
import operator

import numpy as np

from ..errors import ConfigError
from .frozen import frozen

MAX_INPUT_RATE_RAD_S = 1000.0
"""Largest body rate accepted as input [rad/s] (57 000 deg/s, far beyond any sensor range):
larger values are refused as non-physical instead of overflowing the model."""
STANDARD_GRAVITY_M_S2 = 9.80665
"""g [m/s^2]: the specific force of a sensor at rest, (0, 0, +g) in the sensor frame (z up), when no
acceleration is given."""
DEFAULT_MAX_GAP_S = 600.0
"""Longest gap between consecutive messages of a recording that is simulated through [s] (``ringgyro_bag
convert --max-gap``, a Monte Carlo spec's ``workload.max_gap_s``): a longer one is nearly always two
timelines mixed."""
MAX_SPECIFIC_FORCE_M_S2 = 1e5
"""Largest specific force accepted [m/s^2] (10 000 g: beyond any MEMS shock rating, refused as
non-physical)."""
TEMPERATURE_RANGE_K = (1.0, 1000.0)
"""Accepted temperatures [K]."""
TEMPERATURE_TOLERANCE_K = 1e-3
"""Adaptive sampling keeps an ambient temperature within this of its function [K]."""
ZERO_CELSIUS_K = 273.15
"""0 degC in kelvin: sensor_msgs/Temperature's ``temperature`` is in degrees Celsius."""
STANDARD_ATMOSPHERE_PA = 101325.0
"""The standard atmosphere [Pa]: the gas pressure around the ring by default, and the damping's reference."""
PRESSURE_RANGE_PA = (0.0, 1.0e6)
"""Accepted gas pressures [Pa]: a vacuum to 10 bar."""
PRESSURE_RETUNE_RELATIVE = 1e-3
"""The rings move to a design at a new pressure once it moved by this fraction of the pressure designed at
(the gas damping then moves by at most 1e-3 of itself) ..."""
PRESSURE_RESOLUTION_PA = 1e-3
"""The smallest pressure step the sensor resolves [Pa]: the rings' redesign threshold near a vacuum (the larger of
it and the relative one), and how close adaptive sampling keeps a pressure profile to its function."""


@frozen
class Quantity:
    """One input quantity (module docstring).

    ``name`` and ``unit`` as messages write them; ``width`` numbers per value, each finite and within
    [``low``, ``high``]; ``rest`` (``width``,) with no input. ``messages``: selector -> (ROS type name,
    attribute path of the field in that message); ``message_offset`` is added to what the message
    holds (degC -> K). ``csv_columns``: its columns in a CSV profile. ``bag_option``: the option of
    ``ringgyro_bag convert`` naming its topic (None: it comes with the rate's topic). ``timeout_param``,
    ``stale_policy_param``, ``interpolation_param``: the parameters of its stale rules (None: the fixed
    ``stale_policy`` / ``interpolation`` given here). ``short``: its name in a refusal, where shorter.
    ``checks_frame``: a command's header.frame_id must be ``input.frame_id`` (where set). Values are one
    number or three (a vector).

    Where the sensor takes it: ``role``, its key in the session's inputs; ``topic``, the node's
    subscription; ``type_param``, the parameter whose value selects its message type in :attr:`messages`
    (``none``: not subscribed); ``with_rate``, the rate's message types that carry it too (it then comes
    with the rate, not on its own topic); ``refusal``, the node's warning when a message is refused
    (``{topic}`` and ``{reason}`` filled in); ``rest_param``, the parameter holding its rest value (None:
    ``rest``); ``body_arg``, its argument of :meth:`ringgyro_ros.physics.inputs.BodyInput.points`;
    ``stale_text``, the report as it goes stale (``{topic}``, ``{timeout_s}`` and ``{fallback}``, the word
    of ``stale_fallbacks`` for its stale policy, filled in by :meth:`stale_report`).

    In ``ringgyro_bag convert`` (where ``bag_option`` is set): the option's ``bag_metavar`` and ``bag_help``,
    and ``counted``, the plural its summary counts the messages in with.

    What the sensor does with it: ``setting``, for an ambient condition of the ring (:data:`CONDITIONS`), the
    settings field its value sets (``section.field`` of :class:`.settings.SensorConfig`; the physics reads it
    from there), and the change that moves the rings to a design at the new value: ``retune_step`` in its
    unit or ``retune_relative`` of the value, the larger (:meth:`moved`); the temperature is set through its
    die instead (:mod:`.thermal`). ``diag_prefix``: its keys in
    the sensor's diagnostics (``<prefix>_input_state``, ``_accepted``, ``_refused``; empty: the rate's own
    keys); ``stale_status``: the sensor status message while it is stale. ``tolerance``: how
    close adaptive sampling keeps a profile of it to its function, in its unit (:func:`.inputs.sample_adaptive`).
    """

    name: str
    unit: str
    width: int
    low: float
    high: float
    rest: tuple
    messages: dict
    csv_columns: tuple
    bag_option: str | None = None
    timeout_param: str = 'input.timeout_s'
    stale_policy_param: str | None = 'input.stale_policy'
    interpolation_param: str | None = 'input.interpolation'
    stale_policy: str = 'hold'
    interpolation: str = 'linear'
    message_offset: float = 0.0
    short: str = ''
    checks_frame: bool = True
    role: str = ''
    topic: str = ''
    type_param: str = ''
    with_rate: tuple = ()
    refusal: str = '{topic}: message refused ({reason}); not integrated'
    rest_param: str | None = None
    body_arg: str = ''
    stale_text: str = 'no message on {topic} for {timeout_s:g} s: input stale, {fallback}'
    stale_fallbacks: tuple = (('hold', 'held'), ('zero', 'zero'))
    bag_metavar: str = ''
    bag_help: str = ''
    counted: str = ''
    setting: str | None = None
    retune_step: float = math.inf
    retune_relative: float = 0.0
    diag_prefix: str = ''
    stale_status: str = 'input timeout'
    tolerance: float = math.inf

    @property
    def bag_dest(self) -> str:
        """The attribute of ``bag_option`` in parsed arguments (``--temperature-topic``: temperature_topic)."""
        return self.bag_option.lstrip('-').replace('-', '_')

    def own_messages(self) -> dict:
        """ROS type name: selector of the messages that carry it on a topic of its own (not with the rate)."""
        return {type_name: key for key, (type_name, _) in self.messages.items() if key not in self.with_rate}

    @property
    def range_text(self) -> str:
        """The accepted range, as messages write it."""
        if self.low == -self.high:
            return f'+-{self.high:g} {self.unit}'
        return f'[{self.low:g}, {self.high:g}] {self.unit}'

    @property
    def refused(self) -> str:
        """Why a command buffer refuses a value outside the limits."""
        word = 'beyond' if self.low == -self.high else 'outside'
        return f'non-finite {self.short or self.name} or {word} {self.range_text}'

    def accepts(self, value) -> bool:
        """Whether ``value`` (``width`` numbers) is finite and within the limits."""
        return len(value) == self.width and all(math.isfinite(v) and self.low <= v <= self.high for v in value)

    def check(self, value) -> np.ndarray:
        """``value`` as a (``width``,) array (a float for width 1); ConfigError unless finite and within the
        limits."""
        try:
            v = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            v = np.array([math.nan])
        if v.shape != (self.width,) or not self.accepts(v.tolist()):
            if self.width == 1:
                msg = f'the {self.name} must be a finite number in {self.range_text}, got {value!r}'
            else:
                msg = f'the {self.name} must be three finite numbers within {self.range_text}'
            raise ConfigError(msg)
        return float(v[0]) if self.width == 1 else v

    def worst(self, values) -> float | None:
        """The value of ``values`` furthest outside the limits (the first non-finite one first), or None
        where every value is accepted."""
        bad = [v for v in values if not (math.isfinite(v) and self.low <= v <= self.high)]
        if not bad:
            return None
        return next((v for v in bad if not math.isfinite(v)), max(bad, key=lambda v: max(self.low - v, v - self.high)))

    def read(self, msg, selector: str) -> tuple:
        """The quantity's value (``width`` numbers, its unit) in ``msg``, the message type that
        ``selector`` names in :attr:`messages`."""
        field = operator.attrgetter(self.messages[selector][1])(msg)
        if self.width == 1:
            return (float(field) + self.message_offset,)
        return (field.x + self.message_offset, field.y + self.message_offset, field.z + self.message_offset)

    def stale_report(self, topic: str, timeout_s: float, policy: str) -> str:
        """The report as it goes stale on ``topic`` after ``timeout_s`` [s] under stale ``policy``."""
        return self.stale_text.format(topic=topic, timeout_s=timeout_s, fallback=dict(self.stale_fallbacks)[policy])

    def at_rest(self, rest) -> Quantity:
        """This quantity with another rest value (the temperature's is ``temperature.k``)."""
        return dataclasses.replace(self, rest=tuple(float(v) for v in rest))

    def setting_of(self, config) -> float:
        """The value its :attr:`setting` holds in ``config`` (a :class:`.settings.SensorConfig`)."""
        section, field = self.setting.split('.')
        return float(getattr(getattr(config, section), field))

    def applied(self, config, value: float):
        """``config`` with its :attr:`setting` at ``value`` (a ring's configuration in that ambient)."""
        section, field = self.setting.split('.')
        return dataclasses.replace(config, **{section: dataclasses.replace(getattr(config, section),
                                                                            **{field: float(value)})})

    def retune_threshold(self, value: float) -> float:
        """The change from ``value`` that moves the rings to a new design (in its unit)."""
        return max(self.retune_step, self.retune_relative * abs(value))

    def moved(self, value: float, design_value: float) -> bool:
        """Whether the rings designed at ``design_value`` move to a design at ``value``."""
        return abs(value - design_value) >= self.retune_threshold(design_value)

    def retune_steps(self, body, t0_s: float, t1_s: float) -> float:
        """How many retune thresholds its value spans over [t0, t1] in ``body`` (a :class:`.inputs.BodyInput`
        that gives it)."""
        inside = body.ambient_at(self.body_arg, np.concatenate([body.t_s[(body.t_s > t0_s) & (body.t_s < t1_s)],
                                                                [t0_s, t1_s]]))
        return float(inside.max() - inside.min()) / self.retune_threshold(float(inside.min()))

    def rules(self, values: dict) -> dict:
        """Its rules from resolved parameters: ``timeout_s``, ``stale_policy``, ``interpolation``, ``frame_id``."""
        return {'timeout_s': values[self.timeout_param],
                'frame_id': values['input.frame_id'] if self.checks_frame else '',
                'stale_policy': values[self.stale_policy_param] if self.stale_policy_param else self.stale_policy,
                'interpolation': values[self.interpolation_param] if self.interpolation_param else self.interpolation}


RATE = Quantity(
    'body rate', 'rad/s', 3, -MAX_INPUT_RATE_RAD_S, MAX_INPUT_RATE_RAD_S, (0.0, 0.0, 0.0),
    messages={'vector3_stamped': ('geometry_msgs/msg/Vector3Stamped', 'vector'),
              'twist_stamped': ('geometry_msgs/msg/TwistStamped', 'twist.angular'),
              'imu': ('sensor_msgs/msg/Imu', 'angular_velocity'),
              'odometry': ('nav_msgs/msg/Odometry', 'twist.twist.angular')},
    csv_columns=('wx', 'wy', 'wz'), short='rate', role='rate', topic='angular_velocity_cmd', type_param='input.type',
    refusal='command refused ({reason}); not integrated', body_arg='rates',
    stale_text='no command on {topic} for {timeout_s:g} s: input stale, rate {fallback}')
"""The body rate [rad/s] about the sensor's axes (``input.type`` selects the message); at rest zero."""

FORCE = Quantity(
    'specific force', 'm/s^2', 3, -MAX_SPECIFIC_FORCE_M_S2, MAX_SPECIFIC_FORCE_M_S2, (0.0, 0.0, STANDARD_GRAVITY_M_S2),
    messages={'accel_stamped': ('geometry_msgs/msg/AccelStamped', 'accel.linear'),
              'vector3_stamped': ('geometry_msgs/msg/Vector3Stamped', 'vector'),
              'imu': ('sensor_msgs/msg/Imu', 'linear_acceleration')},
    csv_columns=('ax', 'ay', 'az'), bag_option='--acceleration-topic', role='force', topic='linear_acceleration_cmd',
    type_param='input.acceleration_type', with_rate=('imu',),
    refusal='specific force on {topic} refused ({reason}); not integrated', body_arg='forces',
    stale_text='no specific force on {topic} for {timeout_s:g} s: input stale, {fallback}',
    stale_fallbacks=(('hold', 'held'), ('zero', 'gravity assumed (at rest)')), bag_metavar='A',
    bag_help=("AccelStamped or Vector3Stamped topic in the bag: the specific force [m/s^2] (default: an Imu input's "
              'linear_acceleration, else gravity)'), counted='specific forces', diag_prefix='acceleration',
    stale_status='specific force input timeout')
"""The specific force [m/s^2] (sensor frame, what an accelerometer reads; ``input.acceleration_type``
selects the message, an Imu input carries its own); at rest (0, 0, +g). The rate's stale rules."""

TEMPERATURE = Quantity(
    'temperature', 'K', 1, *TEMPERATURE_RANGE_K, (math.nan,),
    messages={'temperature': ('sensor_msgs/msg/Temperature', 'temperature')}, message_offset=ZERO_CELSIUS_K,
    csv_columns=('temperature_k',), bag_option='--temperature-topic', timeout_param='input.temperature_timeout_s',
    stale_policy_param=None, interpolation_param=None, checks_frame=False, role='temperature', topic='temperature_cmd',
    type_param='input.temperature_type',
    refusal='temperature on {topic} refused ({reason}; the message is in degC); not integrated',
    rest_param='temperature.k', body_arg='temps',
    stale_text='no message on {topic} for {timeout_s:g} s: ambient temperature held', bag_metavar='T',
    bag_help='sensor_msgs/Temperature topic (degC) in the bag: the ambient temperature (default: temperature.k)',
    counted='temperatures', diag_prefix='temperature', stale_status='temperature input timeout',
    tolerance=TEMPERATURE_TOLERANCE_K)
"""The ambient temperature [K] (sensor_msgs/Temperature carries degC); its rest value is ``temperature.k``
(:meth:`Quantity.at_rest`); linear between messages and held when stale, after its own timeout."""

PRESSURE = Quantity(
    'pressure', 'Pa', 1, *PRESSURE_RANGE_PA, (STANDARD_ATMOSPHERE_PA,),
    messages={'fluid_pressure': ('sensor_msgs/msg/FluidPressure', 'fluid_pressure')}, csv_columns=('pressure_pa',),
    bag_option='--pressure-topic', timeout_param='input.pressure_timeout_s', stale_policy_param=None,
    interpolation_param=None, checks_frame=False, role='pressure', topic='pressure_cmd',
    type_param='input.pressure_type', rest_param='pressure.pa', body_arg='pressures',
    refusal='pressure on {topic} refused ({reason}; the message is in Pa); not integrated',
    stale_text='no message on {topic} for {timeout_s:g} s: pressure held', bag_metavar='P',
    bag_help=('sensor_msgs/FluidPressure topic (Pa) in the bag: the gas pressure around the ring (default: '
              'pressure.pa)'), counted='pressures', setting='pressure.pa', retune_step=PRESSURE_RESOLUTION_PA,
    retune_relative=PRESSURE_RETUNE_RELATIVE, diag_prefix='pressure', stale_status='pressure input timeout',
    tolerance=PRESSURE_RESOLUTION_PA)
"""The gas pressure around the ring [Pa] (sensor_msgs/FluidPressure; the cavity's for a sealed part, the
ambient for an unsealed one); its rest value is ``pressure.pa``, linear between messages and held when stale,
after its own timeout. It sets ``pressure.pa``, from which the gas damping follows
(:class:`.settings.PressureConfig`); a CSV profile's column ``pressure_pa``."""

QUANTITIES = (RATE, FORCE, TEMPERATURE, PRESSURE)
"""Every input quantity, in the order the sensor takes them."""
BAG_INPUTS = (TEMPERATURE, FORCE, PRESSURE)
"""The quantities a recording may carry on topics of their own (``bag_option``), in the order ``ringgyro_bag
convert`` lists their options."""
CONDITIONS = tuple(q for q in QUANTITIES if q.setting)
"""The ambient conditions of the rings that set a settings field (:attr:`Quantity.setting`): the batch holds
each, takes it from the input and moves the rings to a design at it (:class:`.batch.RingBatch`)."""
