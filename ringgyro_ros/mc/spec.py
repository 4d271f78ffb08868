"""The Monte Carlo spec (``SPEC.yaml``): the base sensor, what is drawn and how, and the workload.

::

    params_file: config/ringgyro.yaml      # the base sensor, as for the node (relative: to the spec's folder)
    params: {fidelity: envelope}           # overrides, ROS parameter names
    realisations: 1000                     # manufactured sensors (>= 1)
    seed: 1                                # the run's root seed (integer >= 0; default 0)
    draws:                                 # real-valued sensor parameters
      ring.damping_ratio: {normal: {mean: 1.0e-4, sd: 1.0e-5, truncate_sigma: 3}}
      imperfection.frequency_split_hz: {uniform: [0.0, 0.5], per_axis: true}
    workload:                              # a profile for a duration, or bags
      profile: sine:0.5:1.0                # as ringgyro_sim --profile (a CSV file too)
      duration_s: 60
      # bags: [a, b]  topic: /imu0  [max_gap_s: 600]

The file is read like a parameters file (:func:`ringgyro_ros.parameters.paramfile.read_yaml_tree`: bounded, no
aliases, ``1e-5`` a number). Every refusal is one :class:`ringgyro_ros.errors.ConfigError` line that
names the key. A draw's whole support (a uniform's bounds, a normal's truncation) must lie inside the
parameter's range, so every drawn value is one the node would accept. No ROS imports.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import pathlib
import re

import numpy as np
import yaml

from .. import files
from .. import parameters as cfg
from ..errors import ConfigError, ProfileError
from ..formats.csv_profiles import parse_profile
from ..parameters import paramfile
from ..physics.batch import SHARED
from ..physics.profiles import ANALYTIC_KINDS, MAX_DURATION_S
from ..physics.quantities import DEFAULT_MAX_GAP_S

SPEC_FORMAT = 1
"""Version of the spec's identity (its hash) and of the results directory's layout."""
MAX_SPEC_BYTES = 1024 * 1024
"""Largest spec file read [bytes]."""
MAX_REALISATIONS = 10_000_000
SEED_LIMIT = 2**64
NORMAL_REACH_SD = 8.209536151601387
"""How far a normal without ``truncate_sigma`` reaches [standard deviations]: the inverse normal CDF of the
smallest and largest float64 uniform numbers, 2^-53 and 1 - 2^-53 (a tail of 1.1e-16 each side)."""
KEYS = ('params_file', 'params', 'realisations', 'seed', 'draws', 'workload')
WORKLOAD_KEYS = ('profile', 'duration_s', 'bags', 'topic', 'max_gap_s')


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


class _Where:
    """Messages that name the spec file and the key."""

    def __init__(self, path):
        self.path = path

    def fail(self, key: str, text: str):
        where = f'spec {self.path}' + (f': {key}' if key else '')
        return ConfigError(f'{where}: {text}')

    def number(self, value, key: str) -> float:
        if not _is_number(value):
            raise self.fail(key, f'must be a finite number, got {value!r}')
        return float(value)

    def mapping(self, value, key: str, what: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f'must be {what}, got {value!r}')
        return value

    def known(self, tree: dict, keys, key: str) -> None:
        for k in tree:
            if k not in keys:
                hint = cfg.did_you_mean(k, keys) or f' (known: {", ".join(keys)})'
                raise self.fail(f'{key}.{k}' if key else k, f'unknown key{hint}')


@dataclasses.dataclass(frozen=True)
class Normal:
    """A normal distribution of ``mean`` and ``sd``, truncated at ``truncate_sigma`` standard deviations
    (None: not truncated); drawn by its inverse CDF, so one uniform number gives one value. Not truncated,
    it reaches :data:`NORMAL_REACH_SD` standard deviations, as far as a float64 uniform number takes it."""

    mean: float
    sd: float
    truncate_sigma: float | None = None

    @property
    def reach_sd(self) -> float:
        """How many standard deviations from the mean a draw can lie [-]."""
        return NORMAL_REACH_SD if self.truncate_sigma is None else self.truncate_sigma

    def support(self) -> tuple:
        half = self.reach_sd * self.sd
        return self.mean - half, self.mean + half

    def quantile(self, u) -> np.ndarray:
        """The values at cumulative probabilities ``u`` in [0, 1) of the truncated distribution."""
        from scipy.special import ndtr, ndtri

        k = self.reach_sd
        lo, hi = (0.0, 1.0) if self.truncate_sigma is None else (ndtr(-k), ndtr(k))
        z = np.clip(ndtri(lo + np.asarray(u, dtype=float) * (hi - lo)), -k, k)
        return self.mean + self.sd * z

    def identity(self) -> dict:
        return {'normal': {'mean': self.mean, 'sd': self.sd, 'truncate_sigma': self.truncate_sigma}}

    def text(self) -> str:
        cut = f', truncated at {self.truncate_sigma:g} sd' if self.truncate_sigma is not None else ''
        return f'normal (mean {self.mean:.6g}, sd {self.sd:.6g}{cut})'


@dataclasses.dataclass(frozen=True)
class Uniform:
    """Uniform on [low, high]."""

    low: float
    high: float

    def support(self) -> tuple:
        return self.low, self.high

    def quantile(self, u) -> np.ndarray:
        return self.low + (self.high - self.low) * np.asarray(u, dtype=float)

    def identity(self) -> dict:
        return {'uniform': [self.low, self.high]}

    def text(self) -> str:
        return f'uniform [{self.low:.6g}, {self.high:.6g}]'


DISTRIBUTIONS = ('normal', 'uniform')


@dataclasses.dataclass(frozen=True)
class Draw:
    """One drawn parameter: its ROS name, its distribution, and whether each ring (axis) of a sensor
    draws its own value (``per_axis``) or the sensor's rings share one."""

    name: str
    dist: object
    per_axis: bool = False

    def columns(self, axes) -> list:
        """Its columns in realisations.csv: ``NAME``, or ``NAME[x]``, ... per axis."""
        return [f'{self.name}[{axis}]' for axis in axes] if self.per_axis else [self.name]

    def identity(self) -> dict:
        return {'name': self.name, 'per_axis': self.per_axis, **self.dist.identity()}


@dataclasses.dataclass(frozen=True)
class Workload:
    """What every realisation runs over: ``kind`` 'profile' (``profile`` parsed, ``profile_text`` as
    given, ``profile_path`` the CSV file it names or None, for ``duration_s``) or 'bags' (``bags``:
    (as given, resolved path) pairs, each run by every realisation, their ``topic``, ``max_gap_s``)."""

    kind: str
    profile_text: str | None = None
    profile_path: pathlib.Path | None = None
    duration_s: float | None = None
    bags: tuple = ()
    topic: str | None = None
    max_gap_s: float = DEFAULT_MAX_GAP_S
    profile: object = dataclasses.field(default=None, compare=False, repr=False)

    def identity(self) -> dict:
        if self.kind == 'profile':
            return {'profile': self.profile_text, 'duration_s': self.duration_s}
        return {'bags': [label for label, _ in self.bags], 'topic': self.topic, 'max_gap_s': self.max_gap_s}


@dataclasses.dataclass(frozen=True)
class Spec:
    """A validated spec (module docstring). ``values``: the base sensor's resolved parameters."""

    path: pathlib.Path
    values: dict
    draws: tuple
    realisations: int
    seed: int
    workload: Workload
    clocked: bool = False
    """The realisations have a sensor clock (``timing.*`` drawn, or set so that the clock is not the ideal one)."""

    @property
    def axes(self) -> tuple:
        return tuple(self.values['axes'])

    def draw_columns(self) -> list:
        return [c for d in self.draws for c in d.columns(self.axes)]

    def identity(self) -> dict:
        """Everything that decides a realisation's results (not how many there are: a run may be extended)."""
        return {'format': SPEC_FORMAT, 'parameters': {k: self.values[k] for k in sorted(self.values)},
                'seed': self.seed, 'draws': [d.identity() for d in self.draws], 'workload': self.workload.identity()}


def load(path) -> Spec:
    """Read and validate the spec file ``path`` (module docstring); ConfigError naming the key."""
    path = pathlib.Path(path)
    tree = paramfile.read_yaml_tree(path, 'spec', MAX_SPEC_BYTES)
    if isinstance(tree, dict) and isinstance(tree.get('seed'), float):
        tree = {**tree, 'seed': _exact_seed(path, tree['seed'])}
    return from_tree(tree, path)


def _exact_seed(path: pathlib.Path, value: float):
    """The seed as written when it is a plain integer beyond int64 (2^63 .. 2^64 - 1), which rcl's rules read
    as a float; ``value`` otherwise. The spec is read again, within the same bounds, its YAML composed (not
    constructed: no value is built)."""
    text = files.read_text(path, 'spec', MAX_SPEC_BYTES)
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    for key, item in node.value if isinstance(node, yaml.MappingNode) else ():
        if key.value == 'seed' and isinstance(item, yaml.ScalarNode) and item.style is None \
                and re.fullmatch(r'\+?[0-9]+', item.value):
            return int(item.value)
    return value


def from_tree(tree, path) -> Spec:
    """Validate a spec given as plain data (as read from ``path``, whose folder relative paths start from)."""
    path = pathlib.Path(path)
    w = _Where(path)
    if tree is None:
        raise w.fail('', 'is empty')
    w.mapping(tree, '', 'a mapping of ' + ', '.join(KEYS))
    w.known(tree, KEYS, '')
    base_dir = path.parent
    flat = {}
    if 'params_file' in tree:
        name = tree['params_file']
        if not isinstance(name, str) or not name:
            raise w.fail('params_file', f'must be a file name, got {name!r}')
        try:
            flat = cfg.load_params_file(base_dir / name)
        except ConfigError as exc:
            raise w.fail('params_file', str(exc)) from None
    params = w.mapping(tree.get('params', {}), 'params', 'a mapping of parameter names to values')
    if 'noise.seed' in params:
        raise w.fail('params.noise.seed', "each realisation's noise seed comes from the spec's seed")
    try:
        values = cfg.resolve(flat, list(params.items()))
    except ConfigError as exc:
        raise w.fail('params', str(exc)) from None
    draws = _draws(w, tree.get('draws', {}), params)
    # the base sensor with each drawn parameter at its draw's median (its own value is never used)
    medians = {d.name: cfg.coerce(d.name, float(d.dist.quantile([0.5])[0])) for d in draws}
    try:
        base = cfg.sensor_config({**values, **medians})
    except ConfigError as exc:
        raise w.fail('the base sensor (params_file and params)', str(exc)) from None
    _check_clock(w, base, draws)
    realisations = tree.get('realisations')
    if realisations is None:
        raise w.fail('realisations', 'is missing (how many sensors to draw)')
    if isinstance(realisations, bool) or not isinstance(realisations, int) or not \
            1 <= realisations <= MAX_REALISATIONS:
        raise w.fail('realisations', f'must be an integer from 1 to {MAX_REALISATIONS}, got {realisations!r}')
    seed = tree.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        raise w.fail('seed', f'must be an integer from 0 to 2^64 - 1, got {seed!r}')
    clocked = not base.timing.is_identity or any(d.name.startswith(CLOCK_PREFIX) for d in draws)
    if 'workload' not in tree:
        raise w.fail('workload', 'is missing: give a profile (with duration_s) or bags (with topic)')
    workload = _workload(w, tree['workload'], base_dir)
    return Spec(path=path, values=values, draws=tuple(draws), realisations=realisations, seed=seed,
                workload=workload, clocked=clocked)


CLOCK_PREFIX = 'timing.'
"""The sensor clock's parameters (docs/timing.md): one clock per sensor, so never drawn per axis."""


def _check_clock(w: _Where, base, draws) -> None:
    """Refuse drawn clock parameters some of whose values the clock refuses together (a jitter too large for
    the output rate, a burst too short for the drop probability): :meth:`.timing.TimingConfig.validate` at
    every corner of the drawn supports (its conditions are monotone in each parameter, so the corners are the
    worst cases), the key named the first drawn parameter its message names."""
    drawn = [d for d in draws if d.name.startswith(CLOCK_PREFIX)]
    if not drawn:
        return
    fields = [d.name[len(CLOCK_PREFIX):] for d in drawn]
    for corner in itertools.product(*(d.dist.support() for d in drawn)):
        timing = dataclasses.replace(base.timing, **dict(zip(fields, corner)))
        try:
            timing.validate(base.output_rate_hz)
        except ConfigError as exc:
            text = str(exc)
            named = sorted((text.find(d.name), d.name) for d in drawn if d.name in text)
            key = named[0][1] if named else drawn[0].name
            where = ', '.join(f'{d.name} {v:.6g}' for d, v in zip(drawn, corner))
            raise w.fail(f'draws.{key}', f'the draws reach {where}, which the clock refuses: {text}') from None


def _draws(w: _Where, tree, params: dict) -> list:
    tree = w.mapping(tree, 'draws', 'a mapping of parameter names to distributions')
    out = []
    for name, body in tree.items():
        key = f'draws.{name}'
        spec = cfg.SPECS.get(name)
        if spec is None:
            raise w.fail(key, f'{name!r} is not a parameter{cfg.did_you_mean(name)}')
        if name not in cfg.SENSOR_SPECS:
            raise w.fail(key, 'is a parameter of the node, not of the simulated sensor; it cannot be drawn')
        if name == 'noise.seed':
            raise w.fail(key, "each realisation's noise seed comes from the spec's seed; it cannot be drawn")
        if name in SHARED:
            raise w.fail(key, 'every ring of a batch shares it; it cannot be drawn (set it in params)')
        if not isinstance(spec.default, float):
            kind = paramfile.TYPE_NAMES.get(type(spec.default), 'list')
            article = 'an' if kind[0] in 'aeiou' else 'a'
            raise w.fail(key, f'is {article} {kind} parameter; only real-valued parameters can be drawn')
        if name in params:
            raise w.fail(key, 'is also set in params; a drawn parameter takes its value from the draw')
        dist, per_axis = _distribution(w, body, key)
        if per_axis and name.startswith(CLOCK_PREFIX):
            raise w.fail(f'{key}.per_axis', 'the sensor has one clock for all its rings; draw it without per_axis')
        lo, hi = dist.support()
        if spec.range is not None and (lo < spec.range[0] or hi > spec.range[1]):
            raise w.fail(key, f'{dist.text()} reaches [{lo:.6g}, {hi:.6g}], outside the range of {name}, '
                         f'[{spec.range[0]:g}, {spec.range[1]:g}]')
        for bound in (lo, hi):
            try:
                cfg.coerce(name, bound)       # the parameter's own check (e.g. a drop probability below 1)
            except ConfigError as exc:
                raise w.fail(key, f'{dist.text()} reaches {bound:.6g}: {exc}') from None
        out.append(Draw(name, dist, per_axis))
    return out


def _distribution(w: _Where, body, key: str):
    if not isinstance(body, dict):
        raise w.fail(key, f'a draw is {{normal: {{mean: M, sd: S, truncate_sigma: K}}}} or {{uniform: [LOW, HIGH]}}, '
                     f'got {body!r}')
    per_axis = body.get('per_axis', False)
    if not isinstance(per_axis, bool):
        raise w.fail(f'{key}.per_axis', f'must be true or false, got {per_axis!r}')
    kinds = [k for k in body if k != 'per_axis']
    if len(kinds) != 1 or kinds[0] not in DISTRIBUTIONS:
        bad = [k for k in kinds if k not in DISTRIBUTIONS]
        what = f'unknown distribution {bad[0]!r}' if bad else 'give exactly one distribution'
        raise w.fail(key, f'{what} (one of: {", ".join(DISTRIBUTIONS)}; and optionally per_axis)')
    kind = kinds[0]
    args = body[kind]
    if kind == 'uniform':
        if not (isinstance(args, list) and len(args) == 2):
            raise w.fail(f'{key}.uniform', f'must be [LOW, HIGH], got {args!r}')
        low, high = (w.number(v, f'{key}.uniform') for v in args)
        if low > high:
            raise w.fail(f'{key}.uniform', f'bounds reversed: LOW {low:g} > HIGH {high:g}')
        return Uniform(low, high), per_axis
    w.mapping(args, f'{key}.normal', '{mean: M, sd: S, truncate_sigma: K}')
    w.known(args, ('mean', 'sd', 'truncate_sigma'), f'{key}.normal')
    for need in ('mean', 'sd'):
        if need not in args:
            raise w.fail(f'{key}.normal.{need}', 'is missing')
    mean = w.number(args['mean'], f'{key}.normal.mean')
    sd = w.number(args['sd'], f'{key}.normal.sd')
    if sd < 0.0:
        raise w.fail(f'{key}.normal.sd', f'must be >= 0, got {sd:g}')
    cut = None
    if 'truncate_sigma' in args:
        cut = w.number(args['truncate_sigma'], f'{key}.normal.truncate_sigma')
        if cut <= 0.0:
            raise w.fail(f'{key}.normal.truncate_sigma', f'must be > 0 (standard deviations), got {cut:g}')
    return Normal(mean, sd, cut), per_axis


def _workload(w: _Where, tree, base_dir: pathlib.Path) -> Workload:
    tree = w.mapping(tree, 'workload', '{profile: SPEC, duration_s: S} or {bags: [PATH, ...], topic: TOPIC}')
    w.known(tree, WORKLOAD_KEYS, 'workload')
    has_profile, has_bags = 'profile' in tree, 'bags' in tree
    if has_profile and has_bags:
        raise w.fail('workload', 'give a profile or bags, not both')
    if not has_profile and not has_bags:
        raise w.fail('workload', 'give a profile (with duration_s) or bags (with topic)')
    if has_profile:
        for other in ('topic', 'max_gap_s'):
            if other in tree:
                raise w.fail(f'workload.{other}', 'applies to bags, not to a profile')
        text = tree['profile']
        if not isinstance(text, str) or not text:
            raise w.fail('workload.profile', f'must be a profile (as ringgyro_sim --profile), got {text!r}')
        if 'duration_s' not in tree:
            raise w.fail('workload.duration_s', 'is missing (how long each realisation runs the profile)')
        duration = w.number(tree['duration_s'], 'workload.duration_s')
        if not 0.0 < duration <= MAX_DURATION_S:
            raise w.fail('workload.duration_s', f'must be a positive number of seconds up to {MAX_DURATION_S:.0f}, '
                         f'got {duration:g}')
        csv = text.partition(':')[0] not in ANALYTIC_KINDS
        where = base_dir / text if csv else None
        try:
            profile = parse_profile(str(where) if csv else text)
        except ProfileError as exc:
            raise w.fail('workload.profile', str(exc)) from None
        return Workload('profile', profile_text=text, profile_path=where, duration_s=duration, profile=profile)
    if 'duration_s' in tree:
        raise w.fail('workload.duration_s', 'applies to a profile; a bag runs for its whole recording')
    bags = tree['bags']
    if not isinstance(bags, list) or not bags:
        raise w.fail('workload.bags', f'must be a list of rosbag2 directories, got {bags!r}')
    pairs = []
    for i, name in enumerate(bags):
        if not isinstance(name, str) or not name:
            raise w.fail(f'workload.bags[{i}]', f'must be a bag directory, got {name!r}')
        where = base_dir / name
        if not where.exists():
            raise w.fail(f'workload.bags[{i}]', f'bag {where} does not exist')
        pairs.append((name, where))
    topic = tree.get('topic')
    if not isinstance(topic, str) or not topic:
        raise w.fail('workload.topic', 'is missing: the body-rate topic in the bags (e.g. /imu0)')
    max_gap = DEFAULT_MAX_GAP_S
    if 'max_gap_s' in tree:
        max_gap = w.number(tree['max_gap_s'], 'workload.max_gap_s')
        if max_gap <= 0.0:
            raise w.fail('workload.max_gap_s', f'must be > 0 s, got {max_gap:g}')
    return Workload('bags', bags=tuple(pairs), topic=topic, max_gap_s=max_gap)
