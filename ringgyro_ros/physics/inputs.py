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

ADAPTIVE_BASE_STEP_S = 1e-3
"""Adaptive sampling starts from breakpoints this far apart [s] and halves where the function departs
from linear between two of them (:func:`sample_adaptive`)."""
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


def sample_adaptive(rate_fn, t0_s: float, t1_s: float, tol_rad_s: float) -> BodyInput:
    """Breakpoints of ``rate_fn`` on [t0, t1] whose linear interpolation is within ``tol_rad_s`` of it at
    every interval's midpoint: from ADAPTIVE_BASE_STEP_S, intervals are halved where the midpoint departs
    by more; what still departs at ADAPTIVE_MIN_STEP_S is a jump (kept as its two sides, that close)."""
    n = max(1, int(np.ceil((t1_s - t0_s) / ADAPTIVE_BASE_STEP_S - 1e-9)))
    t = t0_s + (t1_s - t0_s) * np.arange(n + 1) / n
    t[-1] = t1_s
    w = np.asarray(rate_fn(t), dtype=float).reshape(3, -1).T
    # the intervals still to check, by their ends; the points they add are merged once at the end
    lo_t, hi_t, lo_w, hi_w = t[:-1], t[1:], w[:-1], w[1:]
    new_t, new_w = [], []
    while len(lo_t):
        wide = hi_t - lo_t > ADAPTIVE_MIN_STEP_S
        lo_t, hi_t, lo_w, hi_w = lo_t[wide], hi_t[wide], lo_w[wide], hi_w[wide]
        if not len(lo_t):
            break
        mid = 0.5 * (lo_t + hi_t)
        wm = np.asarray(rate_fn(mid), dtype=float).reshape(3, -1).T
        split = np.max(np.abs(wm - 0.5 * (lo_w + hi_w)), axis=1) > tol_rad_s
        mid, wm = mid[split], wm[split]
        new_t.append(mid)
        new_w.append(wm)
        # both halves of every split interval are checked next
        lo_t, hi_t = np.concatenate([lo_t[split], mid]), np.concatenate([mid, hi_t[split]])
        lo_w, hi_w = np.concatenate([lo_w[split], wm]), np.concatenate([wm, hi_w[split]])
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
