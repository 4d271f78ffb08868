"""The parameter registry is the one place of every parameter's facts: what follows from it (the settings,
the per-axis map, config/ringgyro.yaml, docs/parameters.md, the README's table) agrees with it, and each
test prints every difference it finds, not only the first."""
import dataclasses
import difflib
import math
import pathlib
import re

import pytest

from ringgyro_ros import parameters as cfg
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters.builder import SECTION_TYPES
from ringgyro_ros.parameters.table import parameters_table
from ringgyro_ros.physics import settings
from ringgyro_ros.physics.model import RingConfig
from ringgyro_ros.physics.noise import NoiseConfig
from ringgyro_ros.physics.timing import TimingConfig

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _report(problems):
    assert not problems, '\n' + '\n'.join(problems)


def test_docs_parameters_table_is_the_registrys():
    shipped = (ROOT / 'docs' / 'parameters.md').read_text()
    generated = parameters_table()
    diff = ''.join(difflib.unified_diff(shipped.splitlines(True), generated.splitlines(True),
                                        'docs/parameters.md', 'the registry'))
    assert not diff, ('docs/parameters.md is stale; write it again with `scripts/env python -m '
                      'ringgyro_ros.parameters.table > docs/parameters.md`:\n' + diff)


def test_shipped_params_file_holds_the_registrys_defaults():
    flat = cfg.load_params_file(ROOT / 'config' / 'ringgyro.yaml')
    problems = []
    for name, value in flat.items():
        default = cfg.SPECS[name].default
        same = value == pytest.approx(default, rel=1e-15) if isinstance(default, float) else value == default
        if not same:
            problems.append(f'config/ringgyro.yaml {name}: {value!r}, the registry: {default!r}')
    _report(problems)


def _fields(cls) -> set:
    return {f.name for f in dataclasses.fields(cls)}


def test_every_setting_is_set_by_exactly_one_parameter():
    """The builder leaves no field of a settings type to a default of its own, and sets none twice."""
    set_by = {}
    for spec in cfg.SCHEMA:
        for target in spec.targets:
            set_by.setdefault(target, []).append(spec.name)
    wanted = {(name, f) for name, cls in SECTION_TYPES.items() for f in _fields(cls)}
    wanted |= {('', f) for f in _fields(settings.SensorConfig) - set(SECTION_TYPES) - {'per_axis'}}
    problems = [f'{".".join(t).lstrip(".")}: set by no parameter' for t in sorted(wanted - set(set_by))]
    problems += [f'{".".join(t).lstrip(".")}: no such setting (set by {", ".join(n)})'
                 for t, n in sorted(set_by.items()) if t not in wanted]
    problems += [f'{".".join(t).lstrip(".")}: set by {", ".join(n)}' for t, n in sorted(set_by.items()) if len(n) > 1]
    _report(problems)


def test_settings_types_have_no_defaults_but_the_registrys():
    """One default per parameter. The settings types of physics/settings.py have none; RingConfig,
    NoiseConfig and TimingConfig (physics/model.py, physics/noise.py, physics/timing.py, used directly by
    the physics and its tests) declare theirs, and the registry reads them: each of its parameters that
    sets one of their fields has that field's default object itself as its default (a number or a string
    written again in the registry is another object), and the defaults build the same sections."""
    problems = []
    for cls in (*SECTION_TYPES.values(), settings.SensorConfig):
        if cls in (RingConfig, NoiseConfig, TimingConfig):
            continue
        problems += [f'{cls.__name__}.{f.name} has a default of its own' for f in dataclasses.fields(cls)
                     if f.name != 'per_axis' and (f.default is not dataclasses.MISSING
                                                  or f.default_factory is not dataclasses.MISSING)]
    owners = {'ring': RingConfig, 'noise': NoiseConfig, 'timing': TimingConfig}
    read = set()
    for spec in cfg.SCHEMA:
        for section, name in spec.targets:
            if section in owners:
                field = owners[section].__dataclass_fields__[name]
                read.add((section, name))
                if spec.default is not field.default:
                    problems.append(f'{spec.name}: the registry writes its default {spec.default!r} again; '
                                    f'{owners[section].__name__}.{name} declares {field.default!r}')
    problems += [f'{cls.__name__}.{f.name}: set by no parameter' for section, cls in owners.items()
                 for f in dataclasses.fields(cls) if (section, f.name) not in read]
    defaults = cfg.default_settings()
    for section, cls in owners.items():
        if getattr(defaults, section) != cls():
            problems.append(f'the default {section} section is not {cls.__name__}()')
    _report(problems)


def test_default_loops_are_the_registrys():
    """The settings once defaulted to open loops where the parameters default to closed ones."""
    with pytest.raises(TypeError):
        settings.LoopConfig()
    loops = cfg.default_settings().loops
    assert (loops.drive_mode, loops.sense_mode) == (cfg.SPECS['drive.mode'].default, cfg.SPECS['sense.mode'].default)


@pytest.mark.parametrize('name', sorted(cfg.PER_AXIS))
def test_each_per_axis_parameter_gives_each_ring_its_own(name):
    spec = cfg.SPECS[name]
    lo, hi = spec.range
    values = [spec.default + k * 1e-6 * (hi - lo) for k in (1, 2, 3)]     # three rings, near the default
    config = cfg.sensor_config(cfg.resolve({}, [(name, values)]))
    section, field = cfg.PER_AXIS[name]
    for axis, value in zip('xyz', values):
        assert getattr(getattr(config.for_axis(axis), section), field) == pytest.approx(value, rel=1e-12), axis


def test_every_number_parameter_states_its_unit():
    exempt = {'noise.seed'}                     # a count
    problems = []
    for spec in cfg.SPECS.values():
        number = isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool)
        numbers = isinstance(spec.default, list) and isinstance(spec.default[0], float)
        if (number or numbers) and not spec.unit and spec.name not in exempt:
            problems.append(f'{spec.name}: no [unit] in its description')
    _report(problems)


def test_the_damping_ratio_range_is_one():
    """[0, 0.5] in the registry, [0, 1) once in physics/model.py: the registry's holds (Q >= 1) and the
    physics accepts its end."""
    assert cfg.SPECS['ring.damping_ratio'].range == (0.0, 0.5)
    assert cfg.sensor_config(cfg.resolve({'ring.damping_ratio': 0.5})).ring.damping_ratio == 0.5
    with pytest.raises(ConfigError, match=r'ring.damping_ratio = 0.6 is outside \[0, 0.5\]'):
        cfg.resolve({'ring.damping_ratio': 0.6})
    with pytest.raises(ConfigError, match=r'ring.damping_ratio\[y\] = 0.7 is outside'):
        cfg.resolve({'ring.damping_ratio': [1e-4, 0.7, 1e-4]})


@pytest.mark.parametrize('name', ['output_rate_hz', 'integrator.steps_per_cycle', 'sense.bandwidth_hz',
                                  'drive.pll_bandwidth_hz', 'drive.agc_bandwidth_hz'])
def test_the_physics_takes_each_end_of_a_range_once_written_twice(name):
    """These ranges were written in the registry and again in the settings' checks."""
    for end in cfg.SPECS[name].range:
        cfg.sensor_config(cfg.resolve({name: end}))
    lo, hi = cfg.SPECS[name].range
    for beyond in (lo - 1, hi + 1):
        with pytest.raises(ConfigError, match=f'{re.escape(name)} = .* is outside'):
            cfg.resolve({name: type(cfg.SPECS[name].default)(beyond)})


@pytest.mark.parametrize('name, value', [
    ('vibration.sine_amplitude_m_s2', [0.0, 0.0, 1e300]), ('vibration.sine_amplitude_m_s2', [-2e5, 0.0, 0.0]),
    ('vibration.random_psd_m2_s4_hz', [1e300, 0.0, 0.0]), ('vibration.random_psd_m2_s4_hz', [0.0, 5e10, 0.0]),
    ('vibration.sine_hz', [-1.0]), ('vibration.random_psd_m2_s4_hz', [0.0, math.inf, 0.0]),
])
def test_vibrations_beyond_the_messages_specific_force_are_refused_in_one_line(name, value):
    with pytest.raises(ConfigError, match=re.escape(name)) as err:
        cfg.resolve({name: value})
    assert '\n' not in str(err.value) and len(str(err.value)) < 200


def test_the_random_vibration_bound_keeps_its_narrowest_line_within_the_message_bound():
    """The synthesised series has lines 1/8 Hz apart, each of amplitude sqrt(2 S df): at the bound
    S = 4e10 (m/s^2)^2/Hz one line reaches 1e5 m/s^2, the largest specific force a message may carry."""
    assert cfg.SPECS['vibration.random_psd_m2_s4_hz'].range == (0.0, 4e10)
    assert math.sqrt(2.0 * 4e10 * (1.0 / 8.0)) == pytest.approx(1e5, rel=1e-12)
    assert cfg.SPECS['vibration.sine_amplitude_m_s2'].range == (-1e5, 1e5)


def test_a_misspelt_parameter_names_the_nearest():
    hint = r"unknown parameter 'ring.dampng_ratio' \(did you mean ring.damping_ratio\?\)"
    with pytest.raises(ConfigError, match=hint):
        cfg.resolve({}, [('ring.dampng_ratio', 1e-4)])


# ---- the README's table of the main parameters --------------------------------------------------------------

README = (ROOT / 'README.md').read_text()
_SPLIT = re.compile(r',\s*(?![^\[]*\])(?![^`]*`(?:[^`]*`[^`]*`)*[^`]*$)')
_NUMBER = re.compile(r'^([+-]?[0-9.]+(?:e[+-]?[0-9]+)?)\s*([A-Za-z/^0-9]*)(?:\s*\(.*\))?$')


def _readme_rows():
    text = README[README.index('| parameter | default | meaning |'):]
    text = text[:text.index('\n\n')]
    for line in text.splitlines()[2:]:
        cells = [c.strip() for c in line.strip('|').split(' | ')]
        yield re.findall(r'`([^`]+)`', cells[0]), cells[1]


def _readme_value(text: str):
    """A default as the README writes it -> (value, unit), or None for prose (``paper §4.1``, ``none``)."""
    text = text.strip()
    if text == 'nine zeros':
        return [0.0] * 9, ''
    if text in ('true', 'false'):
        return text == 'true', ''
    if text.startswith('`') and text.endswith('`'):
        inner = text[1:-1]
        if inner.startswith('['):
            items = [v.strip() for v in inner[1:-1].split(',')]
            return [float(v) if re.fullmatch(r'[-+0-9.e]+', v) else v for v in items], ''
        return inner, ''
    found = _NUMBER.match(text)
    return (float(found.group(1)), found.group(2)) if found else None


def _same(value, default) -> bool:
    if isinstance(default, bool) or isinstance(default, str):
        return value == default
    if isinstance(default, list):
        return len(value) == len(default) and all(_same(v, d) for v, d in zip(value, default))
    return value == pytest.approx(default, rel=1e-3, abs=0.0)   # the README rounds to 4 figures


def test_readme_table_agrees_with_the_registry():
    problems = []
    for names, default_text in _readme_rows():
        for name in names:
            if name.endswith('.*'):
                if not any(n.startswith(name[:-1]) for n in cfg.SPECS):
                    problems.append(f'README {name}: no such parameters')
            elif name not in cfg.SPECS:
                problems.append(f'README {name}: not a parameter{cfg.did_you_mean(name)}')
        names = [n for n in names if n in cfg.SPECS]
        parts = [p for p in _SPLIT.split(default_text)]
        if len(parts) != len(names):
            parts = parts[:1] * len(names)
        for name, part in zip(names, parts):
            parsed = _readme_value(part)
            if parsed is None:
                continue
            value, unit = parsed
            spec = cfg.SPECS[name]
            if not _same(value, spec.default):
                problems.append(f'README {name}: default {part!r}, the registry {spec.default!r}')
            if unit and unit != spec.unit:
                problems.append(f'README {name}: unit {unit!r}, the registry {spec.unit!r}')
    _report(problems)
