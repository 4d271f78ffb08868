"""Building the node's messages from sensor samples (message types only, no rclpy).

- ``sensor_msgs/Imu`` per REP-145 (raw gyro: ``imu/data_raw``): angular_velocity from the
  rings; orientation_covariance[0] = -1 (no orientation estimate) and, unless an input
  Imu's linear acceleration is passed through, linear_acceleration_covariance[0] = -1.
  Axes without a ring, and axes whose ring has stopped (pull-in, non-finite state),
  report 0 rad/s with variance UNMEASURED_VARIANCE, so estimators disregard them.
- ``ringgyro_msgs/RingState``: every ring's raw state and demodulator.
- ``diagnostic_msgs/DiagnosticArray`` in diagnostic_updater's conventions (name
  "node: part", hardware_id, OK/WARN/ERROR levels, key/value pairs as strings).
"""
from __future__ import annotations

import importlib
import operator

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3, Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, Temperature

from ringgyro_msgs.msg import RingSample, RingState

from ..physics.quantities import FORCE, RATE, TEMPERATURE
from ..physics.samples import FIELDS, Status
from ..physics.settings import AXES
from . import cdr

STOPPED = tuple(s for s in Status if s.stopped)

AXIS_INDEX = {'x': 0, 'y': 1, 'z': 2}
ABSENT_COVARIANCE = (-1.0,) + (0.0,) * 8
"""A covariance whose field carries no data (REP-145: element 0 is -1): the Imu's orientation, and its linear
acceleration where none is passed through."""
UNMEASURED_VARIANCE = 1e6
"""Variance [(rad/s)^2] reported for a body axis that carries no ring."""

class _MessageClasses(dict):
    """ROS type name ('pkg/msg/Name') -> message class, imported from ``pkg.msg`` the first time a name is asked
    for (an input quantity's message types need no entry here)."""

    def __missing__(self, type_name: str):
        package, _, name = type_name.split('/')
        cls = getattr(importlib.import_module(f'{package}.msg'), name)
        self[type_name] = cls
        return cls


MESSAGE_CLASSES = _MessageClasses({
    'geometry_msgs/msg/Vector3Stamped': Vector3Stamped, 'geometry_msgs/msg/TwistStamped': TwistStamped,
    'geometry_msgs/msg/AccelStamped': AccelStamped, 'sensor_msgs/msg/Imu': Imu, 'nav_msgs/msg/Odometry': Odometry,
    'sensor_msgs/msg/Temperature': Temperature,
})
"""The message class of each input type name of :mod:`ringgyro_ros.physics.quantities` (those the node
imports anyway, and any other on first use)."""


def _sources(quantity, skip=()):
    """selector: (ROS type name, message class, accessor of the field) of ``quantity``'s messages."""
    return {key: (type_name, MESSAGE_CLASSES[type_name], operator.attrgetter(path))
            for key, (type_name, path) in quantity.messages.items() if key not in skip}


INPUT_MESSAGES = _sources(RATE)
"""input.type: (ROS type name, message class, accessor of the angular velocity [rad/s])."""
INPUT_BY_TYPE_NAME = {v[0]: k for k, v in INPUT_MESSAGES.items()}

ACCELERATION_MESSAGES = _sources(FORCE, skip=('imu',))
"""input.acceleration_type: (ROS type name, message class, accessor of the specific force [m/s^2]) (an Imu
input carries its own)."""
ACCELERATION_BY_TYPE_NAME = {v[0]: k for k, v in ACCELERATION_MESSAGES.items()}

TEMPERATURE_TYPE, TEMPERATURE_MESSAGE, _ = _sources(TEMPERATURE)['temperature']
ZERO_CELSIUS_K = TEMPERATURE.message_offset


def kelvin(celsius: float) -> float:
    """A sensor_msgs/Temperature reading [degC] in kelvin."""
    return float(celsius) + ZERO_CELSIUS_K


def imu_specific_force(msg):
    """The specific force an Imu carries (linear_acceleration (x, y, z) [m/s^2]), or None where it says it
    has none (REP-145: linear_acceleration_covariance[0] = -1, no accelerometer)."""
    if msg.linear_acceleration_covariance[0] == -1.0:
        return None
    return FORCE.read(msg, 'imu')


IMU_TYPE = 'sensor_msgs/msg/Imu'
RING_STATE_TYPE = 'ringgyro_msgs/msg/RingState'

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
LEVELS = {Status.OK: OK, Status.SETTLING: WARN, Status.SATURATED: WARN, Status.PULL_IN: ERROR,
          Status.NONFINITE: ERROR}
"""The diagnostics level of each ring status."""


def stamp_ns(msg) -> int:
    """header.stamp of ``msg`` in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def time_msg(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def imu_rate_arrays(axes, estimates, statuses, variance_rad2_s2: float, n: int = 1):
    """angular_velocity (n, 3) and its covariance (n, 9) of n samples from the rings on ``axes`` (one axis
    name per ring), their ``estimates`` [rad/s] and ``statuses`` ((rings, n) each): a stopped ring, or an axis
    without one, reads 0 with UNMEASURED_VARIANCE; measured axes carry ``variance_rad2_s2`` (0: all zeros,
    "unknown"). Where two rings sense one axis, the later running one gives the reading. ``n``: the number of
    samples where there is no ring."""
    shape = (len(axes), -1) if len(axes) else (0, n)
    estimates = np.asarray(estimates, dtype=float).reshape(shape)
    statuses = np.asarray(statuses).reshape(shape)
    n = estimates.shape[1]
    omega = np.zeros((n, 3))
    measured = np.zeros((n, 3), dtype=bool)
    for axis, estimate, status in zip(axes, estimates, statuses):
        running = ~np.isin(status, STOPPED)
        i = AXIS_INDEX[axis]
        omega[running, i] = estimate[running]
        measured[:, i] |= running
    cov = np.zeros((n, 9))
    cov[:, ::4] = np.where(measured, max(variance_rad2_s2, 0.0), UNMEASURED_VARIANCE)
    return omega, cov


NO_ACCELERATION = (0.0, 0.0, 0.0)
"""An Imu's linear acceleration where it carries none (its covariance :data:`ABSENT_COVARIANCE`)."""


def imu_runs(stamps_ns, frame_id: bytes, blocks, variance_rad2_s2: float, accels=None) -> list:
    """REP-145 raw Imu messages of the rings' samples ``blocks`` (:class:`ringgyro_ros.physics.samples.SampleBlock`,
    n each) at ``stamps_ns`` (n,) [ns], serialized in one pass (:func:`.cdr.imu_runs`): what
    :func:`imu_message` builds for each sample, as bytes.

    Parameters
    ----------
    variance_rad2_s2 : float
        As :func:`imu_message`.
    accels : sequence, optional
        Per sample the linear acceleration passed through ((3) [m/s^2], covariance (9)) or None; None: none.
    """
    omega, cov = imu_rate_arrays([b.axis for b in blocks], [b.estimated_rate_rad_s for b in blocks],
                                 [b.status for b in blocks], variance_rad2_s2, len(stamps_ns))
    accel, accel_cov = NO_ACCELERATION, ABSENT_COVARIANCE
    if accels is not None:
        accel = np.array([a[0] if a else NO_ACCELERATION for a in accels], dtype=float).reshape(-1, 3)
        accel_cov = np.array([a[1] if a else ABSENT_COVARIANCE for a in accels], dtype=float).reshape(-1, 9)
    return cdr.imu_runs(stamps_ns, frame_id, omega, cov, accel, accel_cov, ABSENT_COVARIANCE)


def ring_state_runs(stamps_ns, frame_id: bytes, blocks) -> list:
    """RingState messages of the rings' samples ``blocks`` at ``stamps_ns`` (n,) [ns], serialized in one pass
    (:func:`.cdr.ring_state_runs`): what :func:`ring_state_message` builds for each sample, as bytes."""
    return cdr.ring_state_runs(stamps_ns, frame_id, blocks)


def imu_rate_fields(rings, variance_rad2_s2: float):
    """angular_velocity (3) and its covariance (9) of one sample from (axis, estimate [rad/s], status) per
    ring, by the rule of :func:`imu_rate_arrays`."""
    rings = list(rings)
    omega, cov = imu_rate_arrays([r[0] for r in rings], [r[1] for r in rings], [int(r[2]) for r in rings],
                                 variance_rad2_s2)
    return omega[0].tolist(), cov[0].tolist()


def imu_message(stamp_ns: int, frame_id: str, sample, variance_rad2_s2: float, accel=None) -> Imu:
    """REP-145 raw Imu from a :class:`SensorSample`.

    Parameters
    ----------
    variance_rad2_s2 : float
        Diagonal of angular_velocity_covariance for measured axes [(rad/s)^2]; 0 leaves the
        matrix all zeros ("covariance unknown", sensor_msgs convention).
    accel : tuple of (Vector3 or sequence of 3 float, sequence of 9 float), optional
        Linear acceleration [m/s^2] and covariance passed through from an input Imu.
    """
    msg = Imu()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    omega, cov = imu_rate_fields(((r.axis, r.estimated_rate_rad_s, r.status) for r in sample.rings), variance_rad2_s2)
    msg.angular_velocity = Vector3(x=omega[0], y=omega[1], z=omega[2])
    msg.angular_velocity_covariance = cov
    msg.orientation_covariance = list(ABSENT_COVARIANCE)
    if accel is None:
        msg.linear_acceleration_covariance = list(ABSENT_COVARIANCE)
    else:
        a = accel[0]
        msg.linear_acceleration = a if isinstance(a, Vector3) else Vector3(x=a[0], y=a[1], z=a[2])
        msg.linear_acceleration_covariance = [float(v) for v in accel[1]]
    return msg


def ring_state_message(stamp_ns: int, frame_id: str, sample) -> RingState:
    """ringgyro_msgs/RingState from a :class:`SensorSample`."""
    msg = RingState()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    for r in sample.rings:
        msg.rings.append(ring_sample_message(r))
    return msg


def ring_sample_message(r) -> RingSample:
    """ringgyro_msgs/RingSample from a :class:`ringgyro_ros.physics.samples.RingSample`, field by field of
    :data:`ringgyro_ros.physics.samples.FIELDS`."""
    values = {}
    for f in FIELDS:
        if f.name == 'sensitive_axis':
            ax = AXES[r.axis]
            values[f.name] = Vector3(x=ax[0], y=ax[1], z=ax[2])
        else:
            values[f.name] = getattr(r, f.name)
    return RingSample(**values)


def diagnostic_status(name: str, hardware_id: str, level: int, message: str, values: dict) -> DiagnosticStatus:
    """One DiagnosticStatus; values are formatted as strings (diagnostic_updater style)."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
    return status


def diagnostic_array(stamp_ns: int, statuses) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = time_msg(stamp_ns)
    msg.status = list(statuses)
    return msg


def _fmt(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def decode(raw, cls):
    """The message of type ``cls`` from its serialized (CDR) bytes ``raw``, or None when they do not decode
    (rclpy's RMWError on malformed CDR): for the bag tools and analyses, which read recordings."""
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(bytes(raw), cls)
    except RuntimeError:
        return None
