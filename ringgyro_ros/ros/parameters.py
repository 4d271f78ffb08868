"""ROS parameter declarations of the node: the shared schema plus the node's own entries.

Each :class:`ringgyro_ros.config.ParamSpec` becomes a ``ParameterDescriptor`` with its
description (and unit), its range (``FloatingPointRange`` / ``IntegerRange``), its
choices (in ``additional_constraints``) and ``read_only`` where a change at run time
makes no sense (geometry, layout, integrator). No rclpy import: message types only.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ..config import SCHEMA, ParamSpec
from ..ros.commands import INTERPOLATIONS, STALE_POLICIES

INPUT_TYPES = ('vector3_stamped', 'twist_stamped', 'imu', 'odometry')

NODE_SCHEMA = (
    ParamSpec('frame_id', 'imu_link', 'header.frame_id of imu/data_raw and ring_state', read_only=False),
    ParamSpec('hardware_id', 'ringgyro', 'hardware_id in /diagnostics'),
    ParamSpec('input.type', 'vector3_stamped',
              'Message type on angular_velocity_cmd: geometry_msgs Vector3Stamped or TwistStamped '
              '(twist.angular), sensor_msgs Imu (angular_velocity) or nav_msgs Odometry (twist.twist.angular); '
              'rad/s in the sensor frame', choices=INPUT_TYPES),
    ParamSpec('input.timeout_s', 0.5, 'No command for this long [s] makes the input stale', (0.001, 3600.0),
              read_only=False),
    ParamSpec('input.stale_policy', 'zero', 'Rate used while the input is stale: zero or hold (the last command)',
              read_only=False, choices=STALE_POLICIES),
    ParamSpec('input.interpolation', 'linear', 'Rate between commands: linear or hold', read_only=False,
              choices=INTERPOLATIONS),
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
    ParamSpec('diagnostics.period_s', 1.0, 'Period of /diagnostics [s]', (0.05, 60.0)),
    ParamSpec('max_catchup_s', 1.0,
              'A clock jump longer than this [s] restarts the rings instead of integrating it (reported)',
              (0.01, 60.0), read_only=False),
)

ALL_SPECS = {spec.name: spec for spec in (*SCHEMA, *NODE_SCHEMA)}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one schema entry."""
    d = ParameterDescriptor(name=spec.name, description=spec.description, read_only=spec.read_only)
    default = spec.default
    if isinstance(default, bool):
        d.type = ParameterType.PARAMETER_BOOL
    elif isinstance(default, int):
        d.type = ParameterType.PARAMETER_INTEGER
        if spec.range is not None:
            d.integer_range = [IntegerRange(from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=1)]
    elif isinstance(default, float):
        d.type = ParameterType.PARAMETER_DOUBLE
        if spec.range is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]),
                                                         to_value=float(spec.range[1]), step=0.0)]
    elif isinstance(default, str):
        d.type = ParameterType.PARAMETER_STRING
    elif isinstance(default, list) and isinstance(default[0], str):
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    else:
        d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return d
