"""Declaring the schema's parameters on a node, with rcl's integer literals taken as the doubles they mean.

rcl types an integer literal (``-p output_rate_hz:=1000``, a YAML ``1000``, ``ros2 param set ... 500``) as
INTEGER, which a DOUBLE parameter refuses; the command-line tools take it as 1000.0, and so does the node.
"""
from __future__ import annotations

import array

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.parameter import Parameter

from .. import parameters as cfg
from .parameters import descriptor


def plain(value):
    """rclpy array parameter values -> lists (the schema's types)."""
    return list(value) if isinstance(value, (array.array, tuple)) else value


def double_of_integer(spec, value):
    """The double (or list of doubles) an integer (or integer list) ``value`` means for the
    floating-point parameter ``spec``, as the CLIs read it; None if that is not the case."""
    default = spec.default
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if (isinstance(default, list) and isinstance(default[0], float)) or (spec.per_axis and isinstance(default, float)):
        items = plain(value)
        if isinstance(items, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in items):
            return [float(v) for v in items]
    return None


def declare(node, spec) -> None:
    """Declare one schema parameter on ``node``. rcl types an integer literal (``-p output_rate_hz:=1000``, a
    YAML ``1000``) as INTEGER, which a DOUBLE parameter refuses; the CLIs take it as 1000.0, and so
    does the node: the override is read untyped and the parameter declared with that double."""
    try:
        node.declare_parameter(spec.name, spec.default, descriptor(spec))
        return
    except InvalidParameterTypeException:
        untyped = ParameterDescriptor(dynamic_typing=True)
        given = node.declare_parameter(spec.name, spec.default, untyped).value
        node.undeclare_parameter(spec.name)
        value = double_of_integer(spec, given)
        if value is None:
            raise
    node.declare_parameter(spec.name, value, descriptor(spec), ignore_override=True)


def doubles_from_integers(params):
    """The node's pre-set callback: an INTEGER for a double parameter (``ros2 param set ... 500``) becomes the
    double it means, so the stored value stays a double; anything else goes on unchanged."""
    out = []
    for p in params:
        spec = cfg.SPECS.get(p.name)
        value = double_of_integer(spec, p.value) if spec is not None else None
        if value is not None:
            kind = Parameter.Type.DOUBLE if isinstance(value, float) else Parameter.Type.DOUBLE_ARRAY
            p = Parameter(p.name, kind, value)
        out.append(p)
    return out
