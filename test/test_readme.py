"""The README's figures (and those of the user documents it hands over to: docs/node.md, docs/tools.md),
read from the text and checked against the code that produces them (to the precision they are stated), so
that a figure cannot go stale; the README's Monte Carlo excerpt against a fresh run of its spec."""
import math
import pathlib
import re

import pytest

from conftest import require
from ringgyro_ros import parameters as cfg
from ringgyro_ros.physics.pull_in import pull_in_voltage
from ringgyro_ros.physics.quantities import MAX_INPUT_RATE_RAD_S
from ringgyro_ros.physics.sensor import GyroSensor

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = '\n'.join((ROOT / name).read_text() for name in ('README.md', 'docs/node.md', 'docs/tools.md'))
"""The README and the user documents it points to for the rules, searched as one text."""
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
    for text in stated(r'about ' + NUMBER + r' nm of motion') + stated(NUMBER + ' nm of drive') \
            + stated(r'default drive \(' + NUMBER + ' nm'):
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


def test_monte_carlo_excerpt_is_a_fresh_run(tmp_path):
    """The README promises that a run of config/mc/example.yaml reproduces its summary byte for byte: every
    row of the README's excerpt must be a row of a fresh run's summary.md (on fewer workers than the
    README's run: the results do not depend on them)."""
    require('distributed', 'scripts/setup installs it (scripts/requirements.lock)')
    from ringgyro_ros.cli import mc as mc_cli
    excerpt = README.split('An excerpt of `$T/mc/summary.md`')[1].split('\n\n', 2)[1:]
    rows = [line for block in excerpt[:1] + excerpt[1].split('\n\n')[:1] for line in block.splitlines()
            if line.startswith('| ') and not line.startswith('| metric')]
    assert len(rows) >= 6, rows
    out = tmp_path / 'mc'
    assert mc_cli.main(['run', str(ROOT / 'config' / 'mc' / 'example.yaml'), '--out', str(out),
                        '--workers', '1', '--quiet']) == 0
    summary = (out / 'summary.md').read_text().splitlines()
    missing = [row for row in rows if row not in summary]
    assert not missing, 'README rows not in a fresh run (update the excerpt):\n' + '\n'.join(
        line for line in summary if line.split(' | ')[0] in {row.split(' | ')[0] for row in missing})
