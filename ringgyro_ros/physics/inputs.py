"""Body-rate inputs as the steppers take them: piecewise-linear breakpoints (docs/model.md section 5).

The kernel takes the true body rate as breakpoints (t_k [s], w_k (x, y, z) [rad/s]), linear between
them; two breakpoints at the same time are a jump. This module turns what callers have into that form:
a linear ramp between two calls (the node), or a vectorised rate function (a ``ringgyro_sim`` profile,
the bag converter's piecewise-linear recording), sampled uniformly or adaptively to a tolerance.
No ROS imports.
"""
from __future__ import annotations

import dataclasses

import numpy as np

ADAPTIVE_BASE_STEP_S = 2e-3
"""Adaptive sampling starts from intervals this long [s], the function evaluated at their ends and
midpoints, and halves them where the midpoint departs from linear (:func:`sample_adaptive`)."""
ADAPTIVE_MIN_STEP_S = 1e-12
"""... down to this spacing [s]: a departure still above the tolerance there is a jump, kept as one."""


@dataclasses.dataclass(frozen=True)
class BodyInput:
    """Breakpoints of a piecewise-linear body rate: times ``t_s`` (m,) [s], non-decreasing, and rates
    ``w_rad_s`` (m, 3) [rad/s]."""

    t_s: np.ndarray
    w_rad_s: np.ndarray

    @classmethod
    def points(cls, times, rates) -> BodyInput:
        t = np.ascontiguousarray(np.atleast_1d(np.asarray(times, dtype=float)))
        w = np.ascontiguousarray(np.asarray(rates, dtype=float).reshape(len(t), 3))
        return cls(t, w)

    def at(self, times_s) -> np.ndarray:
        """The body rate at ``times_s`` (n,) [s], linear between the breakpoints, held beyond them: (n, 3)."""
        t = np.asarray(times_s, dtype=float)
        return np.column_stack([np.interp(t, self.t_s, self.w_rad_s[:, k]) for k in range(3)]).reshape(-1, 3)

    def after(self, t_s: float) -> BodyInput:
        """The breakpoints later than ``t_s``."""
        keep = self.t_s > t_s
        return BodyInput(np.ascontiguousarray(self.t_s[keep]), np.ascontiguousarray(self.w_rad_s[keep]))

    def about(self, axis_vector) -> np.ndarray:
        """The rate about an axis at every breakpoint (m,) [rad/s]."""
        return self.w_rad_s @ np.asarray(axis_vector, dtype=float)


def sample_uniform(rate_fn, t0_s: float, t1_s: float, step_s: float, include_start: bool) -> BodyInput:
    """``rate_fn`` at whole fractions of (t0, t1] no more than ``step_s`` apart (and at t0 if asked):
    ``rate_fn(t) -> (3, len(t))`` [rad/s], vectorised."""
    n = max(1, int(np.ceil((t1_s - t0_s) / step_s - 1e-9)))
    k = np.arange(0 if include_start else 1, n + 1)
    t = t0_s + (t1_s - t0_s) * k / n
    t[-1] = t1_s
    return BodyInput.points(t, np.asarray(rate_fn(t), dtype=float).reshape(3, -1).T)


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
    """

    def __init__(self, fn, jumps=None, knots=None):
        self._fn = fn
        self._jumps = jumps
        self._knots = knots

    def __call__(self, t_s) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        return np.array([np.broadcast_to(np.asarray(v, dtype=float), t.shape) for v in self._fn(t)])

    def jumps(self, t0_s: float, t1_s: float) -> np.ndarray:
        return np.empty(0) if self._jumps is None else np.asarray(self._jumps(t0_s, t1_s), dtype=float)

    def knots(self, t0_s: float, t1_s: float):
        return None if self._knots is None else np.asarray(self._knots(t0_s, t1_s), dtype=float)


def _rows(rate_fn, t) -> np.ndarray:
    return np.asarray(rate_fn(t), dtype=float).reshape(3, -1).T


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
        return BodyInput.points(t, _rows(rate_fn, t))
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
        d[1:-1] = np.max(np.abs(v[:-2] - 2.0 * v[1:-1] + v[2:]), axis=1)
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
        shared = np.max(np.abs(w1 - 2.0 * mid_w + w3), axis=1)
        c1 = 0.5 * np.maximum(np.max(np.abs(lo_w - 2.0 * w1 + mid_w), axis=1), shared)
        c3 = 0.5 * np.maximum(np.max(np.abs(mid_w - 2.0 * w3 + hi_w), axis=1), shared)
        lo_t, mid_t, hi_t = np.concatenate([lo_t, mid_t]), np.concatenate([q1, q3]), np.concatenate([mid_t, hi_t])
        lo_w, mid_w, hi_w = np.concatenate([lo_w, mid_w]), np.concatenate([w1, w3]), np.concatenate([mid_w, hi_w])
        crit = np.concatenate([c1, c3])
    if new_t:
        t = np.concatenate([t, *new_t])
        w = np.concatenate([w, *new_w])
        order = np.argsort(t, kind='stable')
        t, w = t[order], w[order]
    return BodyInput.points(t, w)


def linear_ramp(t0_s: float, w0_rad_s, t1_s: float, w1_rad_s, include_start: bool) -> BodyInput:
    """The rate linear from ``w0`` at t0 to ``w1`` at t1 (only the end point unless ``include_start``)."""
    if include_start:
        return BodyInput.points([t0_s, t1_s], [w0_rad_s, w1_rad_s])
    return BodyInput.points([t1_s], [w1_rad_s])
