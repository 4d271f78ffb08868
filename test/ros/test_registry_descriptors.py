"""The node's parameters are the registry's: every declared descriptor and default, read back from a
running node, agrees with its declaration (each difference printed)."""
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.context import Context

from ringgyro_ros.parameters import NODE_SCHEMA, SCHEMA
from ringgyro_ros.ros.gyro_node import RingGyroNode

TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
         float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def _expected_type(spec):
    if spec.per_axis:
        return None                               # dynamically typed: a number or three
    if isinstance(spec.default, list):
        return (ParameterType.PARAMETER_STRING_ARRAY if isinstance(spec.default[0], str)
                else ParameterType.PARAMETER_DOUBLE_ARRAY)
    return TYPES[type(spec.default)]


def test_the_nodes_descriptors_and_defaults_are_the_registrys():
    ctx = Context()
    rclpy.init(context=ctx)
    node = RingGyroNode(context=ctx)
    problems = []
    try:
        for spec in (*SCHEMA, *NODE_SCHEMA):
            d = node.describe_parameter(spec.name)
            value = node.get_parameter(spec.name).value
            value = list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value
            if value != spec.default:
                problems.append(f'{spec.name}: the node defaults to {value!r}, the registry to {spec.default!r}')
            if d.read_only != spec.read_only:
                problems.append(f'{spec.name}: read_only {d.read_only}, the registry {spec.read_only}')
            if not d.description.startswith(spec.description):
                problems.append(f'{spec.name}: description {d.description!r}')
            if (d.dynamic_typing if spec.per_axis else d.type != _expected_type(spec)) is not bool(spec.per_axis):
                problems.append(f'{spec.name}: type {d.type} (dynamic {d.dynamic_typing})')
            ranges = list(d.floating_point_range) + list(d.integer_range)
            numeric_scalar = (isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool))
            if spec.range and numeric_scalar:
                got = (ranges[0].from_value, ranges[0].to_value) if ranges else None
                if got != tuple(spec.range):
                    problems.append(f'{spec.name}: range {got}, the registry {spec.range}')
            if spec.choices and d.additional_constraints != 'one of: ' + ', '.join(spec.choices):
                problems.append(f'{spec.name}: constraints {d.additional_constraints!r}, choices {spec.choices}')
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert not problems, '\n' + '\n'.join(problems)
