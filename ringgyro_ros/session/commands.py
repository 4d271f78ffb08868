"""The input rules: commands (body rate, specific force, ambient temperature) to the sensor's input over
time (pure Python, no rclpy).

One implementation for every front end: the live node pushes commands as they arrive, the bag
converter pushes a recording's messages at their own times; both read back the same piecewise-linear
input (:meth:`CommandBuffer.breakpoints`, which the sensor integrates; :func:`merged_breakpoints` puts
several inputs on one time grid) and values at instants (:meth:`CommandBuffer.rate_at`,
:meth:`CommandBuffer.accel_at`). A buffer holds one :class:`Quantity`: the body rate (:data:`RATE`, the
default), the specific force (:data:`FORCE`) or the ambient temperature (:func:`temperature`); the rules
below are written for the rate and hold for each (docs/inputs.md). Rules (README.md, "Commands"):

- A stamp of zero means "unstamped": the receive time is used instead.
- Non-finite values and values beyond the quantity's limits are refused (not stored, not
  integrated); the caller warns.
- With ``frame_id`` set (``input.frame_id``), a command whose header.frame_id differs is refused.
- A stamp more than ``timeout_s`` ahead of the receive time is refused as from the
  future (it would otherwise block every later command as out of order).
- Stamps must increase: a command not newer than the newest one kept is refused as
  out of order (a late duplicate or a reordered packet); the caller counts it.
- ``interpolation='linear'``: between two commands the rate is interpolated linearly;
  ``'hold'``: the earlier one holds until the later one (a STEP_RAMP_NS ramp: the sensor's input is
  piecewise linear). Past the newest command it holds (a live robot's next command is not known yet).
  Before the first command (since the buffer was made or restarted) the input is what it was without
  it (the rest value, or the state carried across a restart), then a STEP_RAMP_NS ramp to it.
- Stale input. Two commands further apart than ``timeout_s`` leave a gap: the earlier rate holds for
  ``timeout_s``, then the rate falls back to ``stale_policy`` (``'zero'``, the default: the body is
  assumed at rest; ``'hold'``: the last command holds) until the later command. Past the newest
  command, the input is stale once none has been received for ``timeout_s`` (on the node's clock;
  :meth:`CommandBuffer.state`), and the rate falls back from then on.
- Before the first command the rate is zero (state ``'no_input'``). The quantity's ``rest`` value is
  this value and the fall-back of ``stale_policy: zero``: zero rate, gravity (0, 0, +g) for the
  specific force (a body at rest), ``temperature.k`` for the temperature (whose buffers the callers
  make with ``stale_policy: hold``, ``interpolation: linear``).
- A command may carry a linear acceleration (an Imu's, passed through to the output) with its
  covariance: it follows the same rules, interpolated or held with the rate, the covariance of the
  command in force; none where the rate falls back to zero (the specific force of a body assumed at
  rest is not known), or where the commands have none or a non-finite one.
- A clock jump (:meth:`CommandBuffer.restart`) forgets the commands, whose stamps belong to the old
  timeline, and carries the input state across: stale stays stale (the policy's rate), a live input
  holds its newest rate for ``timeout_s`` on the new clock, and no input stays no input.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from ..parameters import INTERPOLATIONS, STALE_POLICIES
from ..physics.inputs import BodyInput
from ..physics.quantities import FORCE, QUANTITIES, RATE, TEMPERATURE, Quantity

STATE_OK = 'ok'
STATE_NO_INPUT = 'no_input'
STATE_STALE = 'stale'

REFUSED_NONFINITE = RATE.refused
REFUSED_OUT_OF_ORDER = 'out-of-order stamp'
REFUSED_FUTURE = 'stamp in the future'
REFUSED_FRAME = 'header.frame_id is not input.frame_id'

STEP_RAMP_NS = 1_000_000
"""A step of the input (a hold, a fall-back, a return from one) is a ramp this long [ns] (at most a
quarter of the gap it closes): the sensor's input is piecewise linear."""

NO_ACCEL = (math.nan,) * 3
"""No acceleration with a command (none passed through)."""


def temperature(rest_k: float) -> Quantity:
    """The ambient temperature [K] (:data:`ringgyro_ros.physics.quantities.TEMPERATURE`), ``rest_k``
    (``temperature.k``) without input."""
    return TEMPERATURE.at_rest((rest_k,))


class CommandBuffer:
    """Time-ordered commands of one :class:`Quantity` (the body rate unless ``quantity`` says otherwise)
    with the input rules (module docstring).

    Times are integer nanoseconds on the node's clock (ROS time, or the recording's timeline); rates in
    rad/s, accelerations in m/s^2, temperatures in K. ``frame_id``: when not empty, the header.frame_id
    every command must carry.
    """

    def __init__(self, timeout_s: float = 0.5, stale_policy: str = 'zero', interpolation: str = 'linear',
                 capacity: int = 100_000, quantity: Quantity = RATE, frame_id: str = ''):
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
        self.quantity = quantity
        self.frame_id = frame_id
        self._w = quantity.width
        self._rest = tuple(float(v) for v in quantity.rest) + NO_ACCEL
        self._t: list[int] = []
        self._v: list[tuple] = []    # per command: value (width) + acceleration (3, nan where none)
        self._c: list = []           # per command: the acceleration's covariance (9) or None
        self._head = True            # the first command held is the first since the last clear
        self._before = None          # then: the input's points before it (as without it)
        self.last_receive_ns: int | None = None
        self._stale_carried = False  # the input was stale at the last restart and no command came since
        self._carried = (self._rest, None)  # the newest command's value and covariance at the last restart
        self.refused_nonfinite = 0   # non-finite or out of range
        self.refused_out_of_order = 0
        self.refused_future = 0
        self.refused_frame = 0
        self.accepted = 0

    @property
    def refused(self) -> int:
        """Commands refused, for every reason."""
        return self.refused_nonfinite + self.refused_out_of_order + self.refused_future + self.refused_frame

    def push(self, stamp_ns: int, omega_rad_s, receive_ns: int, accel=None, frame_id: str | None = None,
             future_ref_ns: int | None = None) -> str | None:
        """Add a command (its value: ``omega_rad_s``, ``width`` numbers of the quantity); return None if
        accepted, else the reason it was refused.

        ``accel``: optional (linear acceleration (3) [m/s^2], covariance (9)) that goes with it.
        ``frame_id``: its header.frame_id (checked against :attr:`frame_id` where that is set).
        ``future_ref_ns``: the time a stamp may not exceed by more than the timeout (default: the receive
        time; a recording's converter gives its own estimate of the receive time on the stamps' timeline).
        """
        w = tuple(float(v) for v in omega_rad_s)
        if not self.quantity.accepts(w):
            self.refused_nonfinite += 1
            return self.quantity.refused
        if self.frame_id and frame_id is not None and frame_id != self.frame_id:
            self.refused_frame += 1
            return f'{REFUSED_FRAME} {self.frame_id!r}: {frame_id[:64]!r}'
        t = int(stamp_ns) if stamp_ns > 0 else int(receive_ns)
        if t > (receive_ns if future_ref_ns is None else future_ref_ns) + self.timeout_ns:
            self.refused_future += 1
            return REFUSED_FUTURE
        if self._t and t <= self._t[-1]:
            self.refused_out_of_order += 1
            return REFUSED_OUT_OF_ORDER
        a, cov = (NO_ACCEL, None) if accel is None else (tuple(float(v) for v in accel[0]),
                                                          tuple(float(v) for v in accel[1]))
        if not all(math.isfinite(v) for v in (*a, *(cov or ()))):
            a, cov = NO_ACCEL, None
        if not self._t and self._head:
            self._before = self._carried_points(t)   # the input before this first command, as it was
        self._t.append(t)
        self._v.append(w + a)
        self._c.append(cov)
        if len(self._t) > self.capacity:
            del self._t[0], self._v[0], self._c[0]
            self._head, self._before = False, None
        self.last_receive_ns = int(receive_ns)
        self._stale_carried = False
        self.accepted += 1
        return None

    def state(self, now_ns: int) -> str:
        """``'ok'``, ``'no_input'`` or ``'stale'`` at the node clock time ``now_ns``."""
        if self._stale_carried:
            return STATE_STALE
        if self.last_receive_ns is None:
            return STATE_NO_INPUT
        if now_ns - self.last_receive_ns > self.timeout_ns:
            return STATE_STALE
        return STATE_OK

    def _fallback(self, v, c):
        return (self._rest, None) if self.stale_policy == 'zero' else (v, c)

    def _points(self, i0: int, i1: int, now_ns: int) -> list:
        """The input's breakpoints [(t [ns], value (width + 3), covariance)] from command i0 to command i1 and on
        past the newest if i1 is the last, linear between them; held before the first and after the last."""
        if not self._t:
            return self._carried_points(now_ns)
        t, v, c = self._t, self._v, self._c
        points = [(t[i0], v[i0], c[i0])]
        if i0 == 0 and self._before is not None:
            # the first command since a clear: the input before it as it was without it, then a ramp to it
            ramp = STEP_RAMP_NS
            points = [p for p in self._before if p[0] < t[0] - ramp]
            points += [(t[0] - ramp, *self._eval(self._before, t[0] - ramp)), (t[0], v[0], c[0])]
        for k in range(i0, i1):
            t0, t1 = t[k], t[k + 1]
            ramp = min(STEP_RAMP_NS, (t1 - t0) // 4)
            # the gap's ramps fit in the part of it past the timeout (the times must not go back)
            gap_ramp = min(STEP_RAMP_NS, (t1 - t0 - self.timeout_ns) // 2)
            if gap_ramp > 0:
                fb = self._fallback(v[k], c[k])
                points += [(t0 + self.timeout_ns, v[k], c[k]), (t0 + self.timeout_ns + gap_ramp, *fb)]
                if t1 - gap_ramp > t0 + self.timeout_ns + gap_ramp:
                    points.append((t1 - gap_ramp, *fb))
            elif self.interpolation == 'hold':
                points.append((t1 - ramp, v[k], c[k]))
            points.append((t1, v[k + 1], c[k + 1]))
        if i1 == len(t) - 1:
            points += self._stale_end(t[-1], v[-1], c[-1], now_ns)
        return points

    def _stale_end(self, t_last: int, v, c, now_ns: int) -> list:
        """Past the newest command: once stale, from its receive time plus the timeout (not before the
        command itself), the rate falls back."""
        if self.state(now_ns) != STATE_STALE:
            return []
        t_stale = max(self.last_receive_ns + self.timeout_ns, t_last)
        return [(t_stale, v, c), (t_stale + STEP_RAMP_NS, *self._fallback(v, c))]

    def _carried_points(self, now_ns: int) -> list:
        """The input with no command since a restart (or ever)."""
        state = self.state(now_ns)
        if state == STATE_NO_INPUT:
            return [(0, self._rest, None)]
        v, c = self._carried
        if self._stale_carried:
            return [(0, *self._fallback(v, c))]
        return [(self.last_receive_ns, v, c), *self._stale_end(self.last_receive_ns, v, c, now_ns)]

    def _window(self, t0_ns: int, t1_ns: int) -> tuple:
        """The command indices whose points cover [t0, t1]."""
        n = len(self._t)
        i0 = max(0, bisect.bisect_right(self._t, t0_ns) - 1)
        i1 = min(n - 1, bisect.bisect_left(self._t, t1_ns))
        return i0, i1

    def _eval(self, points, t_ns: int):
        """The value and covariance of the points' piecewise-linear function at ``t_ns``."""
        times = [p[0] for p in points]
        j = bisect.bisect_right(times, t_ns)
        if j == 0:
            return points[0][1], points[0][2]
        if j == len(points):
            return points[-1][1], points[-1][2]
        (ta, va, ca), (tb, vb, _) = points[j - 1], points[j]
        f = (t_ns - ta) / (tb - ta)
        n = self._w
        rate = tuple(a + (b - a) * f for a, b in zip(va[:n], vb[:n]))
        if all(math.isfinite(x) for x in (*va[n:], *vb[n:])):
            return rate + tuple(a + (b - a) * f for a, b in zip(va[n:], vb[n:])), ca
        return rate + tuple(va[n:]), ca       # toward or from no acceleration: the earlier one's holds

    def _at(self, t_ns: int, now_ns: int):
        i0, i1 = self._window(t_ns, t_ns) if self._t else (0, 0)
        return self._eval(self._points(i0, i1, now_ns), t_ns)

    def rate_at(self, t_ns: int, now_ns: int):
        """The value at ``t_ns`` (the body rate (x, y, z) [rad/s]; for another quantity its ``width``
        numbers) and the input state at ``now_ns``."""
        v, _ = self._at(t_ns, now_ns)
        return tuple(v[:self._w]), self.state(now_ns)

    value_at = rate_at

    def accel_at(self, t_ns: int, now_ns: int):
        """(linear acceleration (x, y, z) [m/s^2], covariance (9)) pushed with the commands, at ``t_ns``
        by the rules, the input judged at ``now_ns``; None where there is none."""
        v, cov = self._at(t_ns, now_ns)
        if cov is None or not all(math.isfinite(x) for x in v[self._w:]):
            return None
        return tuple(v[self._w:]), cov

    def breakpoints(self, t0_ns: int, t1_ns: int, now_ns: int):
        """The input on [t0, t1] as the sensor takes it: (times (m,) [ns], values (m, width): the body
        rate [rad/s] (or the quantity's values)), linear between, the first at t0 and the last at t1."""
        n = self._w
        i0, i1 = self._window(t0_ns, t1_ns) if self._t else (0, 0)
        points = self._points(i0, i1, now_ns)
        inner = [p for p in points if t0_ns < p[0] < t1_ns]
        times = [t0_ns, *(p[0] for p in inner), t1_ns]
        rates = [self._eval(points, t0_ns)[0][:n], *(p[1][:n] for p in inner), self._eval(points, t1_ns)[0][:n]]
        return np.array(times, dtype=np.int64), np.array(rates, dtype=float).reshape(len(times), n)

    def prune(self, t_ns: int) -> None:
        """Forget commands no longer needed for instants at or after ``t_ns``."""
        i = bisect.bisect_right(self._t, t_ns) - 1
        if i > 0:
            del self._t[:i], self._v[:i], self._c[:i]
            self._head, self._before = False, None

    def clear(self) -> None:
        """Forget every command and the receive time: the state is ``'no_input'`` again."""
        self._t.clear()
        self._v.clear()
        self._c.clear()
        self._head, self._before = True, None
        self.last_receive_ns = None
        self._stale_carried = False
        self._carried = (self._rest, None)

    def restart(self, now_ns: int) -> None:
        """The node's clock jumped to ``now_ns``: forget the commands, whose stamps belong to the old
        timeline, and carry the input state (judged at ``now_ns``) across the jump.

        - no input: stays so;
        - stale: stays stale until the next command (rate from ``stale_policy``);
        - ok (e.g. a jump backwards): the newest rate holds as if received at ``now_ns``, so it goes stale
          after ``timeout_s`` on the new clock unless a command comes.
        """
        state = self.state(now_ns)
        carried = (self._v[-1], self._c[-1]) if self._t else self._carried
        self.clear()
        self._carried = carried
        if state == STATE_STALE:
            self._stale_carried = True
        elif state == STATE_OK:
            self.last_receive_ns = int(now_ns)     # the newest command, as if received again now


def merged_breakpoints(buffers, t0_ns: int, t1_ns: int, now_ns: int):
    """The inputs of several buffers on [t0, t1] on one time grid, as the sensor takes them (one time
    axis for the rate, the specific force and the temperature): (times (m,) [ns], [values (m, width) per
    buffer]), each buffer's input linear between its own breakpoints, which are all on the grid.

    (A buffer's zero-length step, two breakpoints at one time, only arises from commands less than 4 ns
    apart; on the merged grid it is the value after it.)"""
    parts = [b.breakpoints(t0_ns, t1_ns, now_ns) for b in buffers]
    times = parts[0][0]
    if any(len(t) != len(times) or not np.array_equal(t, times) for t, _ in parts[1:]):
        times = np.unique(np.concatenate([t for t, _ in parts]))
    rel = (times - t0_ns).astype(float)      # relative: float64 resolves a nanosecond within 100 days
    out = []
    for t, v in parts:
        if len(t) == len(times) and np.array_equal(t, times):
            out.append(v)
            continue
        trel = (t - t0_ns).astype(float)
        out.append(np.column_stack([np.interp(rel, trel, v[:, k]) for k in range(v.shape[1])]))
    return times, out


class SensorInputs:
    """The sensor's inputs, a :class:`CommandBuffer` per input quantity (``by_role``) with the rules the
    parameters set: ``rate``
    (the body rate, with an Imu's acceleration for the pass-through), ``force`` (the specific force: the
    rate's timeout, stale policy, interpolation and frame) and ``temperature`` (the ambient: its own
    timeout ``input.temperature_timeout_s``, linear, held when stale, ``temperature.k`` before any).

    ``values``: resolved parameters (:func:`ringgyro_ros.parameters.resolve`)."""

    def __init__(self, values: dict):
        self.by_role = {q.role: CommandBuffer(quantity=q, **q.rules(values)) for q in self.quantities(values)}
        self.rate, self.force, self.temperature = (self.by_role[q.role] for q in (RATE, FORCE, TEMPERATURE))

    @staticmethod
    def quantities(values: dict) -> tuple:
        """Every input quantity (:data:`ringgyro_ros.physics.quantities.QUANTITIES`), each at its rest value
        (the temperature's ``temperature.k``)."""
        return tuple(q.at_rest((values[q.rest_param],)) if q.rest_param else q for q in QUANTITIES)

    @property
    def buffers(self) -> tuple:
        return tuple(self.by_role.values())

    def configure(self, values: dict) -> None:
        """Apply changed input rules (the run-time parameters ``input.*``)."""
        for buffer in self.buffers:
            rules = buffer.quantity.rules(values)
            buffer.timeout_ns = int(rules['timeout_s'] * 1e9)
            buffer.stale_policy = rules['stale_policy']
            buffer.interpolation = rules['interpolation']
            buffer.frame_id = rules['frame_id']

    def body(self, t0_ns: int, t1_ns: int, now_ns: int, epoch_ns: int) -> BodyInput:
        """The sensor's input on [t0, t1] by the rules, judged at ``now_ns``: the body rate, and the specific
        force and the ambient temperature where they have had input (else None: the sensor's own, gravity
        and ``temperature.k`` or its present ambient), on one time grid in seconds since ``epoch_ns``."""
        given = [b for b in self.buffers if b is self.rate or b.state(now_ns) != STATE_NO_INPUT]
        times_ns, values = merged_breakpoints(given, t0_ns, t1_ns, now_ns)
        return BodyInput.points((times_ns - epoch_ns) * 1e-9, **{
            b.quantity.body_arg: v if b.quantity.width > 1 else v[:, 0] for b, v in zip(given, values)})

    def restart(self, now_ns: int) -> None:
        """A clock jump: every input's :meth:`CommandBuffer.restart`."""
        for buffer in self.buffers:
            buffer.restart(now_ns)

    def prune(self, t_ns: int) -> None:
        for buffer in self.buffers:
            buffer.prune(t_ns)
