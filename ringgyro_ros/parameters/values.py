"""Values of parameters checked against the registry (:mod:`.registry`): their type, their range,
their choices and their own check, each refusal one line naming the parameter. No ROS imports."""
from __future__ import annotations

import math

from ..errors import ConfigError
from . import paramfile
from .registry import SPECS, ParamSpec, unknown_parameter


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
        raise unknown_parameter(name) from None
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
            bad = next((k for k, v in enumerate(value) if not math.isfinite(v)), None)
            if bad is not None:
                msg = f'{name}[{bad}] must be finite, got {value[bad]!r}'
                raise ConfigError(msg)
        elif not all(isinstance(v, elem) for v in value):
            msg = f'{name} must be a list of {elem.__name__}, got {value!r}'
            raise ConfigError(msg)
        value = list(value)
    if spec.range is not None:
        lo, hi = spec.range
        if isinstance(value, list):
            bad = next((k for k, v in enumerate(value) if not lo <= v <= hi), None)
            if bad is not None:
                msg = f'{name}[{bad}] = {value[bad]!r} is outside [{lo:g}, {hi:g}]'
                raise ConfigError(msg)
        elif not lo <= value <= hi:
            msg = f'{name} = {value!r} is outside [{lo:g}, {hi:g}]'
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
                    raise unknown_parameter(name) from None
                continue
            values[name] = coerce(name, value)
    return values
