"""ROS parameter descriptors of the node, from the registry in :mod:`ringgyro_ros.parameters.registry`.

Each :class:`~ringgyro_ros.parameters.registry.ParamSpec` becomes a ``ParameterDescriptor`` with its
description (and unit), its range (``FloatingPointRange`` / ``IntegerRange``), its
choices (in ``additional_constraints``) and ``read_only`` unless the declaration is ``live``
(geometry, layout and integrator are not). A per-axis parameter is dynamically typed (a number
or a list of three). No rclpy import: message types only.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ..parameters.registry import ParamSpec


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one schema entry."""
    d = ParameterDescriptor(name=spec.name, description=spec.description, read_only=spec.read_only)
    default = spec.default
    if spec.per_axis:
        # one number for every ring, or three (x, y, z): either type, checked by the node's on-set callback
        d.dynamic_typing = True
        d.description += ' (one value for every ring, or a list of three: x, y, z)'
        if spec.range is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]),
                                                         to_value=float(spec.range[1]), step=0.0)]
        return d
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
