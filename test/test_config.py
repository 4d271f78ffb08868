"""Parameter schema and parameters-file loading (shared by the node and the tools)."""
import pathlib

import pytest

from ringgyro_ros import parameters as cfg
from ringgyro_ros.errors import ConfigError

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_shipped_params_file_matches_schema_defaults():
    flat = cfg.load_params_file(ROOT / 'config' / 'ringgyro.yaml')
    values = cfg.resolve(flat)
    for name, value in flat.items():
        assert cfg.SPECS[name].default == pytest.approx(value), name
    config = cfg.sensor_config(values)
    assert config.axes == ('x', 'y', 'z')


def test_overrides_parse_like_ros_args():
    assert cfg.parse_override('drive.v_dc:=1e4') == ('drive.v_dc', 1e4)
    assert cfg.parse_override('axes:=[z]') == ('axes', ['z'])
    assert cfg.parse_override('model.nonlinear:=false') == ('model.nonlinear', False)
    with pytest.raises(ConfigError):
        cfg.parse_override('drive.v_dc=3')


@pytest.mark.parametrize('name, value, reason', [
    ('drive.v_dc', -1.0, 'outside'),
    ('drive.v_ac', 'a lot', 'number'),
    ('electrodes.gap_m', -5e-6, 'outside'),
    ('ring.mode_number', 2.5, 'integer'),
    ('axes', ['x', 'w'], 'not one of'),
    ('model.formulation', 'other', 'not one of'),
    ('no.such', 1, 'unknown'),
])
def test_bad_values_refused_with_reason(name, value, reason):
    with pytest.raises(ConfigError, match=reason):
        cfg.resolve({name: value})


def test_pull_in_refused_in_config():
    with pytest.raises(ConfigError, match='pull-in'):
        cfg.sensor_config(cfg.resolve({'drive.v_dc': 1e4}))


@pytest.mark.parametrize('overrides', [
    {'tick_rate_hz': 1.0, 'max_catchup_s': 1.0}, {'output_rate_hz': 1.0, 'max_catchup_s': 1.0},
    {'max_catchup_s': 0.01, 'tick_rate_hz': 100.0}, {'tick_rate_hz': 1.5, 'max_catchup_s': 1.3},
])
def test_a_catchup_limit_below_two_tick_periods_is_refused(overrides):
    """issue 17: tick_rate_hz 1 (or output_rate_hz 1) with max_catchup_s 1 read every tick as a clock
    jump: the combination is refused with the reason, in one line."""
    with pytest.raises(ConfigError, match='max_catchup_s') as err:
        cfg.check_node(cfg.resolve(overrides))
    assert '\n' not in str(err.value) and 'tick period' in str(err.value)


@pytest.mark.parametrize('overrides', [
    {}, {'max_catchup_s': 0.01}, {'tick_rate_hz': 1.0, 'max_catchup_s': 2.0},
    {'output_rate_hz': 1.0, 'max_catchup_s': 60.0}, {'output_rate_hz': 10000.0, 'tick_rate_hz': 10000.0,
                                                      'max_catchup_s': 0.01},
])
def test_catchup_limits_of_two_tick_periods_or_more_are_accepted(overrides):
    cfg.check_node(cfg.resolve(overrides))


@pytest.mark.parametrize('overrides, limit_s', [
    ({}, 1.0), ({'output_rate_hz': 1.0}, 2.0), ({'tick_rate_hz': 1.5}, 2.0 / 1.5), ({'tick_rate_hz': 10000.0}, 1.0),
    ({'max_catchup_s': 0.3}, 0.3),
])
def test_a_catchup_limit_of_0_follows_the_rates(overrides, limit_s):
    """max_catchup_s 0 (the default) is the larger of 1 s and two tick periods, so that every rate the
    descriptors allow starts without touching it; a limit given is the limit."""
    values = cfg.resolve(overrides)
    cfg.check_node(values)
    assert cfg.max_catchup_s(values) == pytest.approx(limit_s, rel=1e-12)


@pytest.mark.parametrize('value', [0.005, 1e-9, -1.0])
def test_a_catchup_limit_between_0_and_10_ms_is_refused(value):
    with pytest.raises(ConfigError, match='max_catchup_s') as err:
        cfg.resolve({'max_catchup_s': value})
    assert '\n' not in str(err.value)


@pytest.mark.parametrize('frame_id, reason', [
    ('', 'empty'), ('a' * 65536, '65536 characters'), ('imu\nlink', 'control'), ('imu\x00', 'control'),
    ('imu link', 'whitespace'), ('imu\tlink', 'whitespace'), ('imü_link', 'ASCII'), ('/imu_link', "start with a '/'"),
])
def test_unusable_frame_ids_refused_with_reason(frame_id, reason):
    """issue 17: frame_id accepted empty, 64 kB and control characters."""
    with pytest.raises(ConfigError, match=reason) as err:
        cfg.resolve({'frame_id': frame_id})
    assert '\n' not in str(err.value) and len(str(err.value)) < 200


@pytest.mark.parametrize('frame_id', ['imu_link', 'robot1/imu_link', 'base-link.2', 'a' * 256])
def test_usual_frame_ids_accepted(frame_id):
    assert cfg.resolve({'frame_id': frame_id})['frame_id'] == frame_id


def test_every_rate_the_descriptors_allow_has_a_catchup_limit_that_works():
    """Each end of tick_rate_hz and output_rate_hz runs with some max_catchup_s in its range."""
    lo, hi = cfg.SPECS['max_catchup_s'].range
    for name in ('tick_rate_hz', 'output_rate_hz'):
        for rate in cfg.SPECS[name].range:
            period = 1.0 / min(rate, 200.0)
            assert lo <= 2.0 * period <= hi
            cfg.check_node(cfg.resolve({name: rate, 'max_catchup_s': max(lo, 2.0 * period)}))


@pytest.mark.parametrize('text, reason', [
    ('other_node:\n  ros__parameters: {a: 1}\n', 'no section'),
    ('ring_gyro: [1, 2]\n', 'ros__parameters'),
    ('ring_gyro:\n  ros__parameters: {drive: {v_dc: [}\n', 'not valid YAML'),
])
def test_bad_params_files(tmp_path, text, reason):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=reason):
        cfg.load_params_file(path)


def test_wildcard_section_and_missing_file(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    output_rate_hz: 100\n')
    assert cfg.resolve(cfg.load_params_file(path))['output_rate_hz'] == 100.0
    with pytest.raises(ConfigError, match='cannot read'):
        cfg.load_params_file(tmp_path / 'missing.yaml')
