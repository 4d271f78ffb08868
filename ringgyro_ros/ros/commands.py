"""Buffering of body-rate commands for the live node (pure Python, no rclpy).

Commands arrive as (stamp, angular velocity) pairs; the node asks for the rate at the
instants it integrates to. Rules (documented in README.md, "The live node"):

- A stamp of zero means "unstamped": the receive time is used instead.
- Non-finite rates and rates beyond +-MAX_INPUT_RATE_RAD_S are refused (not stored, not
  integrated); the caller warns.
- A stamp more than ``timeout_s`` ahead of the receive time is refused as from the
  future (it would otherwise block every later command as out of order).
- Stamps must increase: a command not newer than the newest one kept is refused as
  out of order (a late duplicate or a reordered packet); the caller counts it.
- ``interpolation='linear'``: between two commands the rate is interpolated linearly;
  ``'hold'``: the latest command at or before the instant holds. Past the newest
  command both hold it (a live robot's next command is not known yet).
- Stale input: when no command has been received for ``timeout_s`` (on the node's
  clock), the rate falls back to ``stale_policy``: ``'zero'`` (the default; the body is
  assumed at rest) or ``'hold'`` (the last command holds).
- Before the first command the rate is zero (state ``'no_input'``).
- A command may carry a linear acceleration (an Imu's, passed through to the output) with
  its covariance: :meth:`CommandBuffer.accel_at` gives it at any instant by the same rules,
  interpolated or held with the rate, the covariance of the command in force; none where
  the rate is zero by the rules (no input, stale under ``'zero'``: the specific force of a
  body assumed at rest is not known), or where the commands have none or a non-finite one.
- A clock jump (:meth:`CommandBuffer.restart`) forgets the commands, whose stamps belong
  to the old timeline, and carries the input state across: stale stays stale (the
  policy's rate), a live input holds its newest rate for ``timeout_s`` on the new clock,
  and no input stays no input.
"""
from __future__ import annotations

import bisect
import math

from ..config import INTERPOLATIONS, STALE_POLICIES
from ..physics.config import MAX_INPUT_RATE_RAD_S

STATE_OK = 'ok'
STATE_NO_INPUT = 'no_input'
STATE_STALE = 'stale'

REFUSED_NONFINITE = f'non-finite rate or beyond +-{MAX_INPUT_RATE_RAD_S:g} rad/s'
REFUSED_OUT_OF_ORDER = 'out-of-order stamp'
REFUSED_FUTURE = 'stamp in the future'

NO_ACCEL = (math.nan,) * 3


class CommandBuffer:
    """Time-ordered body-rate commands with the node's hold/interpolate/stale rules.

    Times are integer nanoseconds on the node's clock (ROS time); rates in rad/s.
    """

    def __init__(self, timeout_s: float = 0.5, stale_policy: str = 'zero', interpolation: str = 'linear',
                 capacity: int = 1024):
        if stale_policy not in STALE_POLICIES:
            msg = f'stale policy must be one of {STALE_POLICIES}, got {stale_policy!r}'
            raise ValueError(msg)
        if interpolation not in INTERPOLATIONS:
            msg = f'interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}'
            raise ValueError(msg)
        self.timeout_ns = int(timeout_s * 1e9)
        self.stale_policy = stale_policy
        self.interpolation = interpolation
        self.capacity = capacity
        self._t: list[int] = []
        self._w: list[tuple] = []    # per command: rate (3) + acceleration (3, nan where none)
        self._c: list = []           # per command: the acceleration's covariance (9) or None
        self.last_receive_ns: int | None = None
        self._held: tuple | None = None   # (vector, covariance) carried across a restart, until the next command
        self.refused_nonfinite = 0
        self.refused_out_of_order = 0
        self.refused_future = 0
        self.accepted = 0

    def push(self, stamp_ns: int, omega_rad_s, receive_ns: int, accel=None) -> str | None:
        """Add a command; return None if accepted, else the reason it was refused.

        ``accel``: optional (linear acceleration (3) [m/s^2], covariance (9)) that goes with it.
        """
        w = tuple(float(v) for v in omega_rad_s)
        if len(w) != 3 or not all(math.isfinite(v) and abs(v) <= MAX_INPUT_RATE_RAD_S for v in w):
            self.refused_nonfinite += 1
            return REFUSED_NONFINITE
        t = int(stamp_ns) if stamp_ns > 0 else int(receive_ns)
        if t > receive_ns + self.timeout_ns:
            self.refused_future += 1
            return REFUSED_FUTURE
        if self._t and t <= self._t[-1]:
            self.refused_out_of_order += 1
            return REFUSED_OUT_OF_ORDER
        a, cov = (NO_ACCEL, None) if accel is None else (tuple(float(v) for v in accel[0]),
                                                          tuple(float(v) for v in accel[1]))
        if not all(math.isfinite(v) for v in (*a, *(cov or ()))):
            a, cov = NO_ACCEL, None
        self._t.append(t)
        self._w.append(w + a)
        self._c.append(cov)
        if len(self._t) > self.capacity:
            del self._t[0], self._w[0], self._c[0]
        self.last_receive_ns = int(receive_ns)
        self._held = None
        self.accepted += 1
        return None

    def state(self, now_ns: int) -> str:
        """``'ok'``, ``'no_input'`` or ``'stale'`` at the node clock time ``now_ns``."""
        if self.last_receive_ns is None:
            return STATE_NO_INPUT if self._held is None else STATE_STALE
        if now_ns - self.last_receive_ns > self.timeout_ns:
            return STATE_STALE
        return STATE_OK

    def _at(self, t_ns: int, now_ns: int):
        """(rate + acceleration vector, covariance, state) in force at ``t_ns``; the vector is None
        where the rules give a zero rate."""
        state = self.state(now_ns)
        if state == STATE_NO_INPUT or (state == STATE_STALE and self.stale_policy == 'zero'):
            return None, None, state
        if not self._t:
            return (*self._held, state)
        if state == STATE_STALE:
            return self._w[-1], self._c[-1], state
        i = bisect.bisect_right(self._t, t_ns)
        if i == 0:
            return self._w[0], self._c[0], state
        if i == len(self._t) or self.interpolation == 'hold':
            return self._w[i - 1], self._c[i - 1], state
        t0, t1 = self._t[i - 1], self._t[i]
        f = (t_ns - t0) / (t1 - t0)
        w0, w1 = self._w[i - 1], self._w[i]
        return tuple(a + (b - a) * f for a, b in zip(w0, w1)), self._c[i - 1], state

    def rate_at(self, t_ns: int, now_ns: int):
        """Body rate (x, y, z) [rad/s] at ``t_ns`` and the input state at ``now_ns``."""
        v, _, state = self._at(t_ns, now_ns)
        return ((0.0, 0.0, 0.0) if v is None else v[:3]), state

    def accel_at(self, t_ns: int, now_ns: int):
        """(linear acceleration (x, y, z) [m/s^2], covariance (9)) pushed with the commands, at
        ``t_ns`` by the rate's rules, the input judged at ``now_ns``; None where there is none."""
        v, cov, _ = self._at(t_ns, now_ns)
        if v is None or cov is None or not all(math.isfinite(x) for x in v[3:]):
            return None
        return v[3:], cov

    def prune(self, t_ns: int) -> None:
        """Forget commands no longer needed for instants at or after ``t_ns``."""
        i = bisect.bisect_right(self._t, t_ns) - 1
        if i > 0:
            del self._t[:i], self._w[:i], self._c[:i]

    def clear(self) -> None:
        """Forget every command and the receive time: the state is ``'no_input'`` again."""
        self._t.clear()
        self._w.clear()
        self._c.clear()
        self.last_receive_ns = None
        self._held = None

    def restart(self, now_ns: int) -> None:
        """The node's clock jumped to ``now_ns``: forget the commands, whose stamps belong to the
        old timeline, and carry the input state (judged at ``now_ns``) across the jump.

        - no input: stays so;
        - stale: stays stale until the next command (rate from ``stale_policy``);
        - ok (e.g. a jump backwards): the newest rate holds as if received at ``now_ns``, so it goes
          stale after ``timeout_s`` on the new clock unless a command comes.
        """
        state = self.state(now_ns)
        held = (self._w[-1], self._c[-1]) if self._t else self._held
        self.clear()
        if state == STATE_NO_INPUT:
            return
        self._held = held
        if state == STATE_OK:
            self.last_receive_ns = int(now_ns)
