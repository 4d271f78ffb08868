"""CSV profiles with the specific force and the ambient quantities (docs/inputs.md).

A profile file holds rows ``t,wx,wy,wz`` (s, rad/s) as before, optionally followed by the columns of the
other input quantities that have them (:attr:`.quantities.Quantity.csv_columns`), each group whole and in
the order of :data:`.quantities.QUANTITIES`: the specific force ``ax,ay,az`` (m/s^2, sensor frame: what an
accelerometer reads, (0, 0, +9.80665) at rest), the ambient temperature ``temperature_k`` (K), and any
other. A header line names the columns; it is needed where the columns are not 4, 7 (the force) or 8 (the
force and the temperature). Without a quantity's columns it is the sensor's own (gravity, ``temperature.k``,
...). Every column is linear between the rows and held beyond them; the rows are the profile's knots, so the
envelope fidelity takes it exactly.

Refused, with the file and line: a header naming other columns (or the first four in another order),
a row with another number of columns, a value that is not a finite number, times that do not
increase, a value outside its quantity's limits
(:mod:`ringgyro_ros.physics.quantities`, as the node refuses them).

This is the CSV reader of ``ringgyro_sim`` and ``ringgyro_mc``; :func:`parse_profile` hands every other
specification to :func:`ringgyro_ros.physics.profiles.parse_profile`. No ROS imports.
"""
from __future__ import annotations

import math
import pathlib

import numpy as np

from .. import files
from ..errors import FileError, ProfileError
from ..physics import profiles
from ..physics.inputs import RateFunction
from ..physics.quantities import FORCE, QUANTITIES, RATE, TEMPERATURE

RATE_COLUMNS = ('t', *RATE.csv_columns)
GROUPS = tuple(q for q in QUANTITIES if q is not RATE and q.csv_columns)
"""The quantities a profile may carry after the rate, in column order."""
KNOWN = (*RATE_COLUMNS, *(c for q in GROUPS for c in q.csv_columns))
TAILS = tuple(tuple(c for j, q in enumerate(GROUPS) if mask >> j & 1 for c in q.csv_columns)
              for mask in range(1 << len(GROUPS)))
"""What may follow ``t,wx,wy,wz``: any of the groups, each whole, in order."""
POSITIONAL = {len(RATE_COLUMNS): (), len(RATE_COLUMNS) + 3: FORCE.csv_columns,
              len(RATE_COLUMNS) + 4: (*FORCE.csv_columns, *TEMPERATURE.csv_columns)}
"""Column counts that need no header (4, 7, 8: as before the header was possible) and what they mean."""
UNIT_WORDS = {'K': 'kelvin', 'Pa': 'pascals'}
"""A one-number column's unit as a refusal names it."""


class CsvProfile(profiles.Profile):
    """A CSV profile: ``profile(t_s) -> (3,)`` [rad/s] and ``profile.at``, the rate function with the
    file's force and ambient columns (:class:`.inputs.RateFunction`) and its rows as knots; ``columns``: the
    columns it has. :meth:`force_at` and :meth:`temperature_at`: their values at one time (None without)."""

    def __init__(self, t, data, columns, description):
        def rate(ts):
            return [np.interp(ts, t, data[:, k]) for k in (1, 2, 3)]

        def knots(t0, t1):
            return t[(t > t0) & (t < t1)]

        super().__init__(rate, description, knots=knots)
        self.columns = tuple(columns)
        index = {name: k for k, name in enumerate(self.columns)}

        def column(k):
            return lambda ts: np.interp(ts, t, data[:, k])

        force = None
        if FORCE.csv_columns[0] in index:
            k0 = index[FORCE.csv_columns[0]]

            def force(ts):
                return [np.interp(ts, t, data[:, k]) for k in (k0, k0 + 1, k0 + 2)]
        ambient = {q.body_arg: column(index[q.csv_columns[0]]) for q in GROUPS
                   if q.width == 1 and q.csv_columns[0] in index}
        self._force, self._temperature = force, ambient.get(TEMPERATURE.body_arg)
        self.at = RateFunction(rate, knots=knots, force=force, ambient=ambient)

    def force_at(self, t_s: float):
        """The specific force at ``t_s`` (3,) [m/s^2], or None without force columns."""
        return None if self._force is None else np.array([float(v) for v in self._force(float(t_s))])

    def temperature_at(self, t_s: float):
        """The ambient temperature at ``t_s`` [K], or None without a temperature column."""
        return None if self._temperature is None else float(self._temperature(float(t_s)))


def parse_profile(spec: str):
    """A profile specification as ``ringgyro_sim --profile`` takes it: a CSV file by :func:`load_csv_profile`,
    anything else by :func:`ringgyro_ros.physics.profiles.parse_profile`; ProfileError if invalid."""
    if spec.partition(':')[0] not in profiles.ANALYTIC_KINDS:
        path = pathlib.Path(spec)
        if path.suffix.lower() == '.csv' or path.exists():
            return load_csv_profile(path)
    return profiles.parse_profile(spec)


def _header(path, number: int, names) -> tuple:
    """The columns a header line names; ProfileError unless ``t,wx,wy,wz`` and an allowed tail."""
    allowed = ' | '.join(','.join((*RATE_COLUMNS, *tail)) for tail in TAILS)
    first, tail = tuple(names[:4]), tuple(names[4:])
    if len(names) < 4 or tail not in TAILS or (set(first) <= set(KNOWN) and first != RATE_COLUMNS):
        msg = f'profile {path}:{number}: the header names columns {",".join(names)[:80]!r}; use {allowed}'
        raise ProfileError(msg)
    return (*RATE_COLUMNS, *tail)     # the first four by position, whatever a rate-only header calls them


def _row_checks(columns) -> list:
    """(quantity, its first column, why a refusal names) of every quantity a profile of ``columns`` carries:
    what each of its rows is checked against (once per file)."""
    index = {name: k for k, name in enumerate(columns)}
    checks = [(RATE, 1, '(non-physical; the node refuses it too)')]
    for q in GROUPS:
        if q.csv_columns[0] in index:
            why = f'(the column {q.csv_columns[0]} is in {UNIT_WORDS.get(q.unit, q.unit)})' if q.width == 1 else \
                '(non-physical; the node refuses it too)'
            checks.append((q, index[q.csv_columns[0]], why))
    return checks


def _check_row(path, number: int, checks, values) -> None:
    if not all(math.isfinite(v) for v in values):
        msg = f'profile {path}:{number}: values must be finite'
        raise ProfileError(msg)
    for quantity, k, why in checks:
        given = values[k:k + quantity.width]
        bad = quantity.worst(given)
        if bad is not None:
            word = 'beyond' if quantity.low == -quantity.high else 'outside'
            msg = (f'profile {path}:{number}: a {quantity.short or quantity.name} of {bad:g} {quantity.unit} is '
                   f'{word} {quantity.range_text} {why}')
            raise ProfileError(msg)


def load_csv_profile(path) -> CsvProfile:
    """Read a CSV profile (module docstring): at most MAX_PROFILE_BYTES of UTF-8 text, one header line at
    most. ProfileError (with the line) where it cannot be used."""
    path = pathlib.Path(path)
    try:
        lines = files.read_text(path, 'profile', profiles.MAX_PROFILE_BYTES).splitlines()
    except FileError as exc:
        raise ProfileError(str(exc)) from None
    rows = []
    columns = checks = None
    for number, line in enumerate(lines, start=1):
        line = line.strip()
        if not line or line.startswith('#'):
            continue
        fields = [f.strip() for f in line.split(',')]
        try:
            values = [float(f) for f in fields]
        except ValueError:
            if not rows and columns is None:
                columns = _header(path, number, fields)
                continue  # the header line before the data
            msg = f'profile {path}:{number}: not a number in {line[:80]!r}'
            raise ProfileError(msg) from None
        if columns is None:
            if len(values) not in POSITIONAL:
                msg = (f'profile {path}:{number}: {len(values)} columns without a header; 4, 7 or 8 '
                       f'({",".join(RATE_COLUMNS + POSITIONAL[8])}) are read in that order, others need a header '
                       'naming them')
                raise ProfileError(msg)
            columns = (*RATE_COLUMNS, *POSITIONAL[len(values)])
        if checks is None:
            checks = _row_checks(columns)
        if len(values) != len(columns):
            msg = f'profile {path}:{number}: expected {len(columns)} columns {",".join(columns)}, got {len(values)}'
            raise ProfileError(msg)
        _check_row(path, number, checks, values)
        if rows and values[0] <= rows[-1][0]:
            msg = f'profile {path}:{number}: times must be strictly increasing'
            raise ProfileError(msg)
        rows.append(values)
    if not rows:
        msg = f'profile {path}: no data rows ({",".join(columns or RATE_COLUMNS)})'
        raise ProfileError(msg)
    data = np.array(rows)
    t = data[:, 0]
    extra = f', {",".join(columns[4:])}' if len(columns) > 4 else ''
    return CsvProfile(t, data, columns, f'CSV {path} ({len(rows)} rows, {t[0]:g} to {t[-1]:g} s{extra})')
