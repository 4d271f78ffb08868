"""The README's figures, read from README.md and checked against the code that produces them (to
the precision the README states them), so that a figure cannot go stale."""
import math
import pathlib
import re

import pytest

from ringgyro_ros import parameters as cfg
from ringgyro_ros.physics.pull_in import pull_in_voltage
from ringgyro_ros.physics.sensor import GyroSensor
from ringgyro_ros.physics.settings import MAX_INPUT_RATE_RAD_S

README = (pathlib.Path(__file__).resolve().parents[1] / 'README.md').read_text()
NUMBER = r'([0-9]+(?:\.[0-9]+)?(?:e-?[0-9]+)?)'


def stated(pattern: str) -> list[str]:
    """Every number the README states in the place ``pattern`` (a regex with NUMBER) matches."""
    found = re.findall(pattern, README)
    assert found, f'the README no longer states {pattern!r}'
    return found


def agrees(text: str, value: float) -> bool:
    """``value`` rounds to the figure ``text`` at the digits it is written with."""
    mantissa = text.split('e')[0]
    digits = len(mantissa.replace('.', '').lstrip('0'))
    stated_value = float(text)
    last_digit = 10.0 ** (math.floor(math.log10(abs(stated_value))) - digits + 1)
    return abs(value - stated_value) <= 0.5 * last_digit * (1 + 1e-9)


@pytest.fixture(scope='module')
def sensor():
    return GyroSensor(cfg.sensor_config(cfg.resolve({})))


def test_default_covariance_is_the_published_one(sensor):
    """What the node publishes in angular_velocity_covariance at the defaults."""
    sigma = math.sqrt(sensor.rate_variance())
    for text in stated(r'\(' + NUMBER + r' rad/s\)² at the defaults'):
        assert agrees(text, sigma), (text, sigma)


def test_default_angle_random_walk(sensor):
    thermal, _ = sensor.designs[0].angle_random_walk()
    for si, deg in re.findall(r'At the defaults N = ' + NUMBER + r' rad/s/√Hz\s+\(' + NUMBER + ' °/√h\\)', README):
        assert agrees(si, thermal) and agrees(deg, math.degrees(thermal) * 60.0), (si, deg, thermal)
    assert stated(r'At the defaults N = ' + NUMBER)


def test_open_loop_bandwidth_and_carrier(sensor):
    ring = sensor.designs[0]
    bandwidths = stated(r'Open loop: ' + NUMBER + r' Hz \(ζω₀/2π\)')
    bandwidths += stated(r'the open-loop ring has ' + NUMBER + ' Hz')
    for text in bandwidths:
        assert agrees(text, ring.sense_pole().real / (2.0 * math.pi)), text
    for text in stated(r'every drive cycle \(' + NUMBER + r' kHz\)'):
        assert agrees(text, ring.drive_omega_rad_s / (2.0 * math.pi) / 1e3), text
    for text in stated(r'about ' + NUMBER + r' nm of motion'):
        assert agrees(text, ring.amplitude_set_m * 1e9), text


def test_pull_in_and_input_limit():
    config = cfg.sensor_config(cfg.resolve({}))
    for text in stated(r'pull-in at ' + NUMBER + ' V') + stated(r'pull-in bias about ' + NUMBER + ' V'):
        assert agrees(text, pull_in_voltage(config, 'v_dc_v')), text
    for text in stated(r'beyond ±' + NUMBER + ' rad/s'):
        assert float(text) == MAX_INPUT_RATE_RAD_S


def test_parameter_table_defaults():
    """Rows of the parameter table naming one parameter and one default (a number, a word or a
    boolean) against the schema."""
    rows = re.findall(r'^\| `([a-z_.]+)` \| `?([^|`]+?)`?(?: \([^|]*\))? \|', README, flags=re.M)
    checked = 0
    for name, default in rows:
        spec = cfg.SPECS.get(name)
        if spec is None or isinstance(spec.default, list):
            continue
        if isinstance(spec.default, bool):
            assert default == str(spec.default).lower(), name
        elif isinstance(spec.default, (int, float)):
            assert agrees(default, spec.default) if spec.default else float(default) == 0.0, (name, default)
        else:
            assert default == spec.default, name
        checked += 1
    assert checked >= 15, rows
