"""Body-rate inputs as the steppers take them: piecewise-linear breakpoints (docs/model.md section 5).

The kernel takes the true body rate as breakpoints (t_k [s], w_k (x, y, z) [rad/s]) and the specific
force at the same times (f_k [m/s^2]), linear between them; two breakpoints at the same time are a jump.
This module turns what callers have into that form:
a linear ramp between two calls (the node), or a vectorised rate function (a ``ringgyro_sim`` profile,
the bag converter's piecewise-linear recording), sampled uniformly or adaptively to a tolerance.
No ROS imports.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .frozen import frozen
from .quantities import QUANTITIES, STANDARD_GRAVITY_M_S2, TEMPERATURE

ADAPTIVE_BASE_STEP_S = 2e-3
"""Adaptive sampling starts from intervals this long [s], the function evaluated at their ends and
midpoints, and halves them where the midpoint departs from linear (:func:`sample_adaptive`)."""
ADAPTIVE_MIN_STEP_S = 1e-12
"""... down to this spacing [s]: a departure still above the tolerance there is a jump, kept as one."""


FORCE_TOLERANCE_M_S2 = 1e-4
"""Adaptive sampling keeps a specific force within this of its function [m/s^2] (the ring's translation
then within 1e-4 / omega_s^2, about 5e-15 m on the default support)."""


@frozen
class BodyInput:
    """Breakpoints of a piecewise-linear body input: times ``t_s`` (m,) [s], non-decreasing, rates
    ``w_rad_s`` (m, 3) [rad/s] and, where given, the specific force ``f_m_s2`` (m, 3) [m/s^2] (what an
    accelerometer reads: acceleration minus gravity, sensor frame) and the ambient quantities ``ambient``,
    one number per breakpoint (m,) each, keyed by their :attr:`.quantities.Quantity.body_arg` (the ambient
    temperature's ``temps`` [K], :attr:`temp_k`; whatever other one :data:`.quantities.QUANTITIES` declares)."""

    t_s: np.ndarray
    w_rad_s: np.ndarray
    f_m_s2: np.ndarray | None = None
    ambient: dict = dataclasses.field(default_factory=dict, compare=False)

    @classmethod
    def points(cls, times, rates, forces=None, temps=None, **ambient) -> BodyInput:
        """Breakpoints at ``times`` (m,) [s] of ``rates`` (m, 3), ``forces`` (m, 3) and the ambient quantities
        by their ``body_arg`` (``temps`` and any other, (m,) each; None: not given)."""
        t = np.ascontiguousarray(np.atleast_1d(np.asarray(times, dtype=float)))
        w = np.ascontiguousarray(np.asarray(rates, dtype=float).reshape(len(t), 3))
        f = None if forces is None else np.ascontiguousarray(np.asarray(forces, dtype=float).reshape(len(t), 3))
        values = {TEMPERATURE.body_arg: temps, **ambient}
        amb = {k: np.ascontiguousarray(np.asarray(v, dtype=float).reshape(len(t)))
               for k, v in values.items() if v is not None}
        return cls(t, w, f, amb)

    @property
    def temp_k(self) -> np.ndarray | None:
        """The ambient temperature at the breakpoints (m,) [K], or None without one."""
        return self.ambient.get(TEMPERATURE.body_arg)

    def at(self, times_s) -> np.ndarray:
        """The body rate at ``times_s`` (n,) [s], linear between the breakpoints, held beyond them: (n, 3)."""
        return _interp(self.t_s, self.w_rad_s, times_s)

    def force_at(self, times_s) -> np.ndarray | None:
        """The specific force at ``times_s`` (n, 3) [m/s^2], or None without one."""
        return None if self.f_m_s2 is None else _interp(self.t_s, self.f_m_s2, times_s)

    def ambient_at(self, key: str, times_s) -> np.ndarray | None:
        """The ambient quantity ``key`` (its ``body_arg``) at ``times_s`` (n,), linear between the breakpoints and
        held beyond them, or None without it."""
        v = self.ambient.get(key)
        return None if v is None else np.interp(np.asarray(times_s, dtype=float), self.t_s, v)

    def temperature_at(self, times_s) -> np.ndarray | None:
        """The ambient temperature at ``times_s`` (n,) [K], or None without one."""
        return self.ambient_at(TEMPERATURE.body_arg, times_s)

    def with_force(self, f0_m_s2, f1_m_s2, t0_s: float, t1_s: float) -> BodyInput:
        """These breakpoints with a specific force linear from ``f0`` at t0 to ``f1`` at t1 where none is given."""
        if self.f_m_s2 is not None:
            return self
        f0, f1 = np.asarray(f0_m_s2, dtype=float), np.asarray(f1_m_s2, dtype=float)
        frac = (self.t_s - t0_s) / (t1_s - t0_s) if t1_s > t0_s else np.ones_like(self.t_s)
        f = np.ascontiguousarray(f0[None, :] + (f1 - f0)[None, :] * frac[:, None])
        return dataclasses.replace(self, f_m_s2=f)

    def after(self, t_s: float) -> BodyInput:
        """The breakpoints later than ``t_s``."""
        keep = self.t_s > t_s
        return self._take(keep)

    def window(self, t0_s: float, t1_s: float) -> BodyInput:
        """The input on [t0, t1]: its value at t0 (the one after a jump there), the breakpoints inside, and
        its value at t1 (the one before a jump there, unless t1 ends the input)."""
        inside = (self.t_s > t0_s) & (self.t_s < t1_s)
        edges = np.array([t0_s, t1_s])
        parts = self._take(inside)
        w = np.concatenate([self.at(edges[:1]), parts.w_rad_s, self.at(edges[1:])])
        f = None if self.f_m_s2 is None else np.concatenate([self.force_at(edges[:1]), parts.f_m_s2,
                                                              self.force_at(edges[1:])])
        amb = {k: np.concatenate([self.ambient_at(k, edges[:1]), parts.ambient[k], self.ambient_at(k, edges[1:])])
               for k in self.ambient}
        return BodyInput.points(np.concatenate([[t0_s], parts.t_s, [t1_s]]), w, f, **amb)

    def merged(self, times_s) -> BodyInput:
        """These breakpoints and the input's values at ``times_s`` (n,) [s] (not already breakpoints), in time
        order (a stable sort: a jump keeps its two sides)."""
        extra = np.asarray(times_s, dtype=float)
        t = np.concatenate([self.t_s, extra])
        order = np.argsort(t, kind='stable')
        w = np.concatenate([self.w_rad_s, self.at(extra)])[order]
        f = None if self.f_m_s2 is None else np.concatenate([self.f_m_s2, self.force_at(extra)])[order]
        amb = {k: np.concatenate([v, self.ambient_at(k, extra)])[order] for k, v in self.ambient.items()}
        return BodyInput.points(t[order], w, f, **amb)

    def _take(self, keep) -> BodyInput:
        def pick(a):
            return None if a is None else np.ascontiguousarray(a[keep])
        return BodyInput(np.ascontiguousarray(self.t_s[keep]), np.ascontiguousarray(self.w_rad_s[keep]),
                         pick(self.f_m_s2), {k: pick(v) for k, v in self.ambient.items()})

    def about(self, axis_vector) -> np.ndarray:
        """The rate about an axis at every breakpoint (m,) [rad/s]."""
        return self.w_rad_s @ np.asarray(axis_vector, dtype=float)

    def force_moments(self, edges_s) -> tuple:
        """The specific force's mean and mean square over each interval between consecutive ``edges_s``
        (k + 1,) [s], exact for the piecewise-linear force (held beyond the breakpoints): ((k, 3), (k, 3))
        [m/s^2], [(m/s^2)^2]; None without a force."""
        if self.f_m_s2 is None:
            return None
        edges = np.asarray(edges_s, dtype=float)
        t = np.concatenate([self.t_s, edges])
        f = np.concatenate([self.f_m_s2, _interp(self.t_s, self.f_m_s2, edges)])
        order = np.argsort(t, kind='stable')
        t, f = t[order], f[order]
        dt = np.diff(t)[:, None]
        a, b = f[:-1], f[1:]
        # cumulative integrals of f and f^2 over the merged breakpoints (linear pieces: exact)
        i1 = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (a + b) * dt, axis=0)])
        i2 = np.concatenate([np.zeros((1, 3)), np.cumsum((a * a + a * b + b * b) / 3.0 * dt, axis=0)])
        pos = np.searchsorted(t, edges, side='left')
        span = np.diff(edges)[:, None]
        with np.errstate(invalid='ignore', divide='ignore'):
            mean = np.where(span > 0.0, np.diff(i1[pos], axis=0) / np.where(span > 0.0, span, 1.0),
                            _interp(self.t_s, self.f_m_s2, edges[1:]))
            square = np.where(span > 0.0, np.diff(i2[pos], axis=0) / np.where(span > 0.0, span, 1.0),
                              _interp(self.t_s, self.f_m_s2, edges[1:]) ** 2)
        return mean, square


def _interp(t_s, values, times_s) -> np.ndarray:
    t = np.asarray(times_s, dtype=float)
    return np.column_stack([np.interp(t, t_s, values[:, k]) for k in range(values.shape[1])]).reshape(-1,
                                                                                                      values.shape[1])


def sample_uniform(rate_fn, t0_s: float, t1_s: float, step_s: float, include_start: bool) -> BodyInput:
    """``rate_fn`` at whole fractions of (t0, t1] no more than ``step_s`` apart (and at t0 if asked):
    ``rate_fn(t) -> (3, len(t))`` [rad/s], vectorised."""
    n = max(1, int(np.ceil((t1_s - t0_s) / step_s - 1e-9)))
    k = np.arange(0 if include_start else 1, n + 1)
    t = t0_s + (t1_s - t0_s) * k / n
    t[-1] = t1_s
    return _body(t, _rows(rate_fn, t), _ambient_keys(rate_fn))


AMBIENT = {q.body_arg: q for q in QUANTITIES if q.width == 1}
"""The ambient quantities (one number each) by their ``body_arg``: a :class:`RateFunction` may carry them."""


def _body(t, rows, ambient=()) -> BodyInput:
    """A BodyInput of times and rows (m, 3) (rates), (m, 6) (and specific force) or (m, 6 + k) (and the
    ambient quantities ``ambient``, k ``body_arg`` names, in that order)."""
    extra = {key: rows[:, 6 + j] for j, key in enumerate(ambient)} if rows.shape[1] > 6 else {}
    return BodyInput.points(t, rows[:, :3], rows[:, 3:6] if rows.shape[1] >= 6 else None, **extra)


class RateFunction:
    """A vectorised body rate ``w(t) -> (3, len(t))`` [rad/s] that may say where it is not smooth.

    Parameters
    ----------
    fn : callable
        ``fn(t)`` for an array ``t`` [s]: three arrays (or scalars, broadcast) x, y, z [rad/s].
    jumps : callable, optional
        ``jumps(t0_s, t1_s)``: the times in (t0, t1] where ``fn`` jumps [s] (its value there is the
        one after the jump). :func:`sample_adaptive` takes them exactly instead of halving towards them.
    knots : callable, optional
        ``knots(t0_s, t1_s)``: for a piecewise-linear ``fn``, its breakpoint times in (t0, t1) [s];
        :func:`sample_adaptive` then takes ``fn`` at exactly those (and the ends).
    force : callable, optional
        ``force(t)``: the body specific force x, y, z [m/s^2], as ``fn``; then the function gives six rows.
    temperature : callable, optional
        ``temperature(t)``: the ambient temperature [K] (the ambient quantity ``temps``).
    ambient : dict, optional
        ``{body_arg: f(t)}``: other ambient quantities (:data:`AMBIENT`), each in its unit.
    """

    def __init__(self, fn, jumps=None, knots=None, force=None, temperature=None, ambient=None):
        self._fn = fn
        self._jumps = jumps
        self._knots = knots
        self._force = force
        if temperature is not None and TEMPERATURE.body_arg in (ambient or {}):
            msg = f'RateFunction: the temperature given twice (temperature= and ambient[{TEMPERATURE.body_arg!r}])'
            raise ValueError(msg)
        funcs = {TEMPERATURE.body_arg: temperature, **(ambient or {})}
        self._ambient = {key: f for key, f in funcs.items() if f is not None}
        unknown = set(self._ambient) - set(AMBIENT)
        if unknown:
            msg = f'RateFunction: no ambient quantity {sorted(unknown)} (known: {sorted(AMBIENT)})'
            raise ValueError(msg)
        self.ambient_keys = tuple(self._ambient)
        """The ambient quantities its rows carry after the force, in row order (``body_arg`` names)."""

    def __call__(self, t_s) -> np.ndarray:
        """(3, n) rates [rad/s], or (6, n) with the specific force [m/s^2] below them where it has one, or
        (6 + k, n) with its k ambient quantities (:attr:`ambient_keys`) last (the force then gravity where
        it has none)."""
        t = np.asarray(t_s, dtype=float)
        rows = list(self._fn(t))
        if self._force is not None:
            rows += list(self._force(t))
        elif self._ambient:
            rows += [0.0, 0.0, STANDARD_GRAVITY_M_S2]
        rows += [f(t) for f in self._ambient.values()]
        return np.array([np.broadcast_to(np.asarray(v, dtype=float), t.shape) for v in rows])

    def jumps(self, t0_s: float, t1_s: float) -> np.ndarray:
        return np.empty(0) if self._jumps is None else np.asarray(self._jumps(t0_s, t1_s), dtype=float)

    def knots(self, t0_s: float, t1_s: float):
        return None if self._knots is None else np.asarray(self._knots(t0_s, t1_s), dtype=float)


def _ambient_keys(rate_fn) -> tuple:
    """The ambient quantities of ``rate_fn``'s rows after the force: a :class:`RateFunction`'s own; a plain
    callable's seventh row is the temperature (as before there were others)."""
    return rate_fn.ambient_keys if isinstance(rate_fn, RateFunction) else (TEMPERATURE.body_arg,)


def _rows(rate_fn, t) -> np.ndarray:
    """(m, 3), (m, 6) or (m, 6 + k) rows of ``rate_fn`` at ``t`` (m,)."""
    v = np.asarray(rate_fn(t), dtype=float)
    k = len(_ambient_keys(rate_fn))
    return v.reshape(v.shape[0] if v.ndim == 2 and v.shape[0] in (3, 6, 6 + k) else 3, -1).T


def sample_adaptive(rate_fn, t0_s: float, t1_s: float, tol_rad_s: float) -> BodyInput:
    """Breakpoints of ``rate_fn`` on [t0, t1] whose linear interpolation is within ``tol_rad_s`` of it:
    from intervals of ADAPTIVE_BASE_STEP_S (their midpoints evaluated with their ends, in one call), an
    interval is halved while half the largest second difference at its midpoint and ends (the midpoint's
    departure from the chord, and the neighbours'; an inflection at the midpoint is seen at the ends)
    exceeds the tolerance; what still departs at ADAPTIVE_MIN_STEP_S is a jump (kept as its two sides,
    that close).

    A :class:`RateFunction` that declares its jumps has them as exact jumps (two breakpoints at one
    time: the value just before and the value at it), and no interval spans one; one that declares its
    knots is taken at exactly those.
    """
    is_rf = isinstance(rate_fn, RateFunction)
    knots = rate_fn.knots(t0_s, t1_s) if is_rf else None
    if knots is not None:
        t = np.concatenate([[t0_s], knots[(knots > t0_s) & (knots < t1_s)], [t1_s]])
        return _body(t, _rows(rate_fn, t), _ambient_keys(rate_fn))
    jumps = rate_fn.jumps(t0_s, t1_s) if is_rf else np.empty(0)
    jumps = np.sort(jumps[(jumps > t0_s) & (jumps <= t1_s)])
    jumps = jumps[np.r_[True, np.diff(jumps) > 0]] if len(jumps) else jumps
    at_end = len(jumps) > 0 and jumps[-1] == t1_s
    # the smooth pieces between the jumps, each a grid of whole base intervals at half steps; a piece
    # that ends at a jump takes the value just before it there (the next piece starts with the one at it)
    ends = np.concatenate([[t0_s], jumps if at_end else np.append(jumps, t1_s)])
    grids, probe = [], []
    for a, b in zip(ends[:-1], ends[1:]):
        n = max(1, int(np.ceil((b - a) / ADAPTIVE_BASE_STEP_S - 1e-9)))
        g = a + (b - a) * np.arange(2 * n + 1) / (2 * n)
        g[-1] = b
        grids.append(g)
        e = g.copy()
        if b in jumps:
            e[-1] = np.nextafter(b, -np.inf)
        probe.append(e)
    if at_end:
        grids.append(np.array([t1_s]))     # the value at a jump that ends the call, after it
        probe.append(np.array([t1_s]))
    values = _rows(rate_fn, np.concatenate(probe))
    # a specific force (columns 3-5) is held to its own tolerance: its departures weighed against the rates'
    weight = np.ones(values.shape[1])
    weight[3:6] = tol_rad_s / FORCE_TOLERANCE_M_S2
    for j, key in enumerate(_ambient_keys(rate_fn)[:values.shape[1] - 6]):   # each ambient to its own tolerance
        weight[6 + j] = tol_rad_s / AMBIENT[key].tolerance
    cut = np.cumsum([0] + [len(g) for g in grids])
    pieces = [(grids[j], values[cut[j]:cut[j + 1]]) for j in range(len(grids) - (1 if at_end else 0))]
    t = np.concatenate([g[0::2] for g, _ in pieces] + ([grids[-1]] if at_end else []))
    w = np.concatenate([v[0::2] for _, v in pieces] + ([values[-1:]] if at_end else []))
    # every base interval (lo, mid, hi) and its test: the largest second difference at its three points
    # (half a base step apart) over 2, i.e. the midpoint's departure from the chord there and at the
    # neighbouring midpoints; the ends' terms catch an inflection at the midpoint, where it alone is 0
    parts = {key: [] for key in ('lo_t', 'mid_t', 'hi_t', 'lo_w', 'mid_w', 'hi_w', 'crit')}
    for g, v in pieces:
        d = np.zeros(len(g))
        d[1:-1] = np.max(np.abs(v[:-2] - 2.0 * v[1:-1] + v[2:]) * weight, axis=1)
        parts['crit'].append(0.5 * np.maximum(np.maximum(d[0:-1:2], d[1::2]), d[2::2]))
        for key, sl in (('lo', np.s_[0:-1:2]), ('mid', np.s_[1::2]), ('hi', np.s_[2::2])):
            parts[key + '_t'].append(g[sl])
            parts[key + '_w'].append(v[sl])
    lo_t, mid_t, hi_t, lo_w, mid_w, hi_w, crit = (np.concatenate(parts[key]) for key in parts)
    new_t, new_w = [], []
    # halve the intervals that fail, while wider than the smallest step: the midpoint is kept, the halves'
    # midpoints evaluated, and each half tested by the second differences at its midpoint and at the
    # parent's; the points added are merged once at the end
    while True:
        split = (crit > tol_rad_s) & (hi_t - lo_t > ADAPTIVE_MIN_STEP_S)
        if not split.any():
            break
        lo_t, mid_t, hi_t, lo_w, mid_w, hi_w = (x[split] for x in (lo_t, mid_t, hi_t, lo_w, mid_w, hi_w))
        new_t.append(mid_t)
        new_w.append(mid_w)
        q1, q3 = 0.5 * (lo_t + mid_t), 0.5 * (mid_t + hi_t)
        wq = _rows(rate_fn, np.concatenate([q1, q3]))
        w1, w3 = wq[:len(q1)], wq[len(q1):]
        shared = np.max(np.abs(w1 - 2.0 * mid_w + w3) * weight, axis=1)
        c1 = 0.5 * np.maximum(np.max(np.abs(lo_w - 2.0 * w1 + mid_w) * weight, axis=1), shared)
        c3 = 0.5 * np.maximum(np.max(np.abs(mid_w - 2.0 * w3 + hi_w) * weight, axis=1), shared)
        lo_t, mid_t, hi_t = np.concatenate([lo_t, mid_t]), np.concatenate([q1, q3]), np.concatenate([mid_t, hi_t])
        lo_w, mid_w, hi_w = np.concatenate([lo_w, mid_w]), np.concatenate([w1, w3]), np.concatenate([mid_w, hi_w])
        crit = np.concatenate([c1, c3])
    if new_t:
        t = np.concatenate([t, *new_t])
        w = np.concatenate([w, *new_w])
        order = np.argsort(t, kind='stable')
        t, w = t[order], w[order]
    return _body(t, w, _ambient_keys(rate_fn))


def linear_ramp(t0_s: float, w0_rad_s, t1_s: float, w1_rad_s, include_start: bool, f0_m_s2=None,
                f1_m_s2=None) -> BodyInput:
    """The rate (and the specific force, where given) linear from t0 to t1 (only the end point unless
    ``include_start``)."""
    forces = None if f0_m_s2 is None else [f0_m_s2, f1_m_s2]
    if include_start:
        return BodyInput.points([t0_s, t1_s], [w0_rad_s, w1_rad_s], forces)
    return BodyInput.points([t1_s], [w1_rad_s], None if forces is None else forces[1:])
