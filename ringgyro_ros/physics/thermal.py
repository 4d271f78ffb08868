"""The die's temperature in time (docs/model.md section 10): a first-order lag behind the ambient.

The sensor's die follows the ambient temperature T_a(t) (an input; ``temperature.k`` while none is
given) as dT/dt = (T_a - T) / tau with the die's thermal time constant tau
(``temperature.time_constant_s``; 0: the die is the ambient). For the piecewise-linear ambient of the
steppers' breakpoints, T_a = a + b (t - t0) on a segment, the solution is exact:

    T(t) = a + b (t - t0) - b tau + (T(t0) - a + b tau) e^{-(t - t0) / tau}.

No ROS imports.
"""
from __future__ import annotations

import math

import numpy as np


class DieTemperature:
    """The die's temperature [K], advanced through ambient breakpoints.

    Parameters
    ----------
    initial_k : float
        The die's and the ambient's temperature at t = 0 [K].
    time_constant_s : float
        tau [s]; 0: the die follows the ambient at once.
    """

    def __init__(self, initial_k: float, time_constant_s: float):
        self.tau = float(time_constant_s)
        self.t_s = 0.0
        self.die_k = float(initial_k)
        self.ambient_k = float(initial_k)

    def path(self, t_s, ambient_k):
        """The die over ambient breakpoints (t (m,) [s] from the present time on, T_a (m,) [K]):
        a :class:`DiePath` to evaluate it inside them; the state moves to the last breakpoint."""
        if len(t_s) == 1 and self.die_k == self.ambient_k == float(ambient_k[0]) and t_s[0] > self.t_s:
            # in equilibrium with an ambient that stays (the common case: no temperature input)
            path = DiePath(np.array([self.t_s, float(t_s[0])]), None, None, self.tau, steady_k=self.die_k)
            self.t_s = float(t_s[0])
            return path
        t = np.concatenate([[self.t_s], np.asarray(t_s, dtype=float)])
        ta = np.concatenate([[self.ambient_k], np.asarray(ambient_k, dtype=float)])
        keep = np.concatenate([[True], t[1:] > t[0]])
        t, ta = t[keep], ta[keep]
        die = np.empty(len(t))
        die[0] = self.die_k
        for k in range(1, len(t)):
            die[k] = _solve(die[k - 1], ta[k - 1], ta[k], t[k] - t[k - 1], self.tau)
        path = DiePath(t, ta, die, self.tau)
        self.t_s, self.ambient_k, self.die_k = float(t[-1]), float(ta[-1]), float(die[-1])
        return path


def _solve(die0, a0, a1, dt, tau):
    """T(t0 + dt) for ambient linear from a0 to a1 over dt [s]."""
    if dt <= 0.0:
        return die0 if tau > 0.0 else a1
    if tau <= 0.0:
        return a1
    b = (a1 - a0) / dt
    decay = math.exp(-dt / tau)
    return a1 - b * tau + (die0 - a0 + b * tau) * decay


class DiePath:
    """The die's temperature over one call (breakpoints t, ambient and die there), exact in between."""

    def __init__(self, t, ambient, die, tau, steady_k: float | None = None):
        self.t, self.ambient, self.die, self.tau = t, ambient, die, tau
        self.steady_k = steady_k          # the die and the ambient at this one temperature throughout
        if steady_k is not None:
            self.ambient = self.die = np.full(len(t), steady_k)

    def at(self, times_s) -> tuple:
        """(die temperature (n,) [K], its rate (n,) [K/s]) at ``times_s`` within the path."""
        if self.steady_k is not None:
            n = len(times_s)
            return np.full(n, self.steady_k), np.zeros(n)
        times = np.atleast_1d(np.asarray(times_s, dtype=float))
        if len(self.t) == 1:
            return np.full(len(times), self.die[0]), np.zeros(len(times))
        j = np.clip(np.searchsorted(self.t, times, side='right') - 1, 0, len(self.t) - 2)
        t0, t1 = self.t[j], self.t[j + 1]
        a0, a1 = self.ambient[j], self.ambient[j + 1]
        seg = t1 - t0
        dt = np.clip(times - t0, 0.0, seg)
        slope = np.where(seg > 0.0, (a1 - a0) / np.where(seg > 0.0, seg, 1.0), 0.0)
        a_now = a0 + slope * dt
        if self.tau <= 0.0:
            return a_now, slope
        die = a_now - slope * self.tau + (self.die[j] - a0 + slope * self.tau) * np.exp(-dt / self.tau)
        return die, (a_now - die) / self.tau

    @property
    def span_k(self) -> float:
        """How far the die moves over the path, at most [K] (its range)."""
        if self.steady_k is not None:
            return 0.0
        return float(self.die.max() - self.die.min()) if len(self.die) else 0.0


def die_along(knots_s, ambient_k, tau_s: float, times_s) -> tuple:
    """(die temperature (n,) [K], its rate (n,) [K/s]) at ``times_s`` behind the piecewise-linear ambient
    through the breakpoints (``knots_s`` (m,) from 0 [s], ``ambient_k`` (m,) [K]), the die starting in
    equilibrium with ``ambient_k[0]``: what :class:`DieTemperature` gives the sensor for that ambient."""
    knots = np.asarray(knots_s, dtype=float)
    ambient = np.asarray(ambient_k, dtype=float)
    path = DieTemperature(float(ambient[0]), tau_s).path(knots[1:], ambient[1:])
    return path.at(times_s)
