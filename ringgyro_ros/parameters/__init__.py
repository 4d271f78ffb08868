"""The parameters of the virtual gyroscope: one registry for the node, the simulator and the tools.

:mod:`.registry` declares every parameter once (name, unit, range, choices, per-axis flag, default,
description, live or read-only, and the setting it sets); :mod:`.values` checks and resolves values
against it; :mod:`.paramfile` reads and writes ROS 2 parameters files as rcl does; :mod:`.builder`
builds the :class:`~ringgyro_ros.physics.settings.SensorConfig` they describe. No ROS imports.
"""
from .builder import default_settings, sensor_config
from .paramfile import NODE_NAME, ROS_NODE_PARAMETERS, load_params_file, params_file_text
from .registry import (
    ACCELERATION_TYPES,
    AUTO_CATCHUP_S,
    CATCHUP_TICK_PERIODS,
    FRAME_ID_MAX_CHARS,
    INPUT_TYPES,
    INTERPOLATIONS,
    MAX_RANDOM_PSD_M2_S4_HZ,
    MIN_CATCHUP_S,
    NODE_SCHEMA,
    PER_AXIS,
    SCHEMA,
    SENSOR_SPECS,
    SPECS,
    STALE_POLICIES,
    TEMPERATURE_TYPES,
    ParamSpec,
    check_node,
    did_you_mean,
    frame_id_problem,
    max_catchup_s,
    tick_period_s,
    unknown_parameter,
)
from .values import coerce, coerce_scalar, parse_override, resolve

__all__ = [
    'AUTO_CATCHUP_S', 'MAX_RANDOM_PSD_M2_S4_HZ', 'MIN_CATCHUP_S',
    'ACCELERATION_TYPES', 'CATCHUP_TICK_PERIODS', 'FRAME_ID_MAX_CHARS', 'INPUT_TYPES', 'INTERPOLATIONS',
    'NODE_NAME', 'NODE_SCHEMA', 'PER_AXIS', 'ROS_NODE_PARAMETERS', 'SCHEMA', 'SENSOR_SPECS', 'SPECS',
    'STALE_POLICIES', 'TEMPERATURE_TYPES', 'ParamSpec', 'check_node', 'coerce', 'coerce_scalar',
    'default_settings', 'did_you_mean', 'frame_id_problem', 'load_params_file', 'max_catchup_s',
    'params_file_text', 'parse_override', 'resolve', 'sensor_config', 'tick_period_s', 'unknown_parameter',
]
