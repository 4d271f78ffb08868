"""The settings that resolved parameters describe: a :class:`~ringgyro_ros.physics.settings.SensorConfig`.

Each parameter sets the field its declaration names (:attr:`.registry.ParamSpec.setting`); a per-axis
parameter given as three values sets the x ring's in its section and all three in
``SensorConfig.per_axis``; lists become tuples. The settings types have no defaults: every field comes
from a parameter (test/test_registry.py checks that each is set exactly once). No ROS imports.
"""
from __future__ import annotations

import dataclasses
import functools
import typing

from ..physics.settings import SensorConfig
from .registry import SCHEMA

SECTION_TYPES = {name: cls for name, cls in typing.get_type_hints(SensorConfig).items()
                 if dataclasses.is_dataclass(cls)}
"""The sections of SensorConfig by attribute name (its fields whose types are settings types), each built from
the parameters that set its fields."""


def _setting(value):
    return tuple(value) if isinstance(value, list) else value


def settings_fields(values: dict) -> tuple[dict, dict, tuple]:
    """({section: {field: value}}, {SensorConfig field: value}, per_axis) of resolved ``values``."""
    sections = {name: {} for name in SECTION_TYPES}
    top = {}
    per_axis = []
    for spec in SCHEMA:
        value = values[spec.name]
        if spec.per_axis and isinstance(value, list):
            per_axis.append((spec.targets[0], tuple(value)))
            value = value[0]                       # the sections hold the x ring's values
        for section, field in spec.targets:
            (sections[section] if section else top)[field] = _setting(value)
    return sections, top, tuple(per_axis)


def sensor_config(values: dict) -> SensorConfig:
    """Build and validate the :class:`SensorConfig` described by resolved ``values``
    (:func:`.values.resolve`); raises ConfigError with a one-line reason."""
    sections, top, per_axis = settings_fields(values)
    config = SensorConfig(**{name: cls(**sections[name]) for name, cls in SECTION_TYPES.items()}, **top,
                          per_axis=per_axis)
    config.validate()
    return config


@functools.lru_cache(maxsize=1)
def default_settings() -> SensorConfig:
    """The sensor of the registry's defaults (what ``ringgyro_sim`` runs with no parameters)."""
    from .values import resolve

    return sensor_config(resolve({}))
