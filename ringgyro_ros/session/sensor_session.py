"""The sensor on one input timeline: what the live node and ``ringgyro_bag convert`` both run (no rclpy).

A :class:`SensorSession` owns the sensor's inputs (:class:`.commands.SensorInputs`, fed whole messages
by :meth:`SensorSession.receive`), the sensor itself and its epoch (the time of its t = 0 on the input
timeline [ns]), and the rules between them:

- **Start and clock jumps.** The rings start at the first tick (the node) or the first usable message (a
  recording) on the rate in force then. A tick whose interval is negative or longer than ``max_catchup_s``
  is a clock jump: the inputs forget their commands and carry their state across
  (:meth:`.commands.SensorInputs.restart`), the die keeps its temperature, and the rings restart at the
  new time (:meth:`SensorSession.tick`).
- **Stale reporting.** Each input's state (``ok``, ``no_input``, ``stale``) is judged at every tick; a
  change to stale is reported once (:class:`Event`), and counted for the rate (``input_timeouts``).
  An Imu input's specific force goes with its rate, whose report says so.
- **The covariance rule** (REP-145): the angular velocity's variance is
  ``imu.angular_velocity_stddev_rad_s`` squared where that is set, else the configured noise's per-sample
  variance at the output rate (:meth:`SensorSession.variance`; 0 without noise: "unknown").
- **The sensor's clock** (``timing.*``, :class:`ringgyro_ros.physics.timing.SensorClock`, one per sensor
  start): the samples handed out are the kept ones at their stamps (:meth:`SensorSession.stamp_ns`); the
  lost ones are counted (``samples_dropped``, over restarts too).
- **Diagnostics** (:meth:`SensorSession.diagnostics`): one status of the sensor (inputs, counters) and one
  per ring, whose values follow the output fields (:func:`ringgyro_ros.physics.samples.diagnostic_values`)
  and the ring's loops.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .. import parameters as cfg
from ..formats import messages
from ..parameters.registry import SPECS
from ..physics.quantities import FORCE, QUANTITIES, RATE, TEMPERATURE
from ..physics.samples import STATUS_NAMES, Status, diagnostic_values
from ..physics.sensor import GyroSensor, sensor_samples
from .commands import STATE_NO_INPUT, STATE_OK, STATE_STALE, SensorInputs

DRIVE_PARAMS = frozenset(name for name, spec in SPECS.items() if spec.live and name.startswith('drive.'))
"""The drive parameters that may change live (the registry's ``live``): a change retunes the running rings."""
PRUNE_NS = 1_000_000_000
"""Commands older than this before the newest live tick are forgotten [ns]."""


@dataclasses.dataclass(frozen=True)
class Event:
    """Something a session reports: ``level`` ('info', 'warning', 'error'; an error, a clock jump's report,
    can recur every tick: a front end may throttle it) and the text."""

    level: str
    text: str


def check(values: dict):
    """The :class:`ringgyro_ros.physics.settings.SensorConfig` of raw parameter ``values`` under the live node's
    rules; ConfigError (one line) where they are refused."""
    resolved = cfg.resolve(values)
    cfg.check_node(resolved)
    return cfg.sensor_config(resolved)


class SensorSession:
    """The sensor, its inputs and its epoch on one input timeline (module docstring).

    Parameters
    ----------
    values : dict
        Parameter values by schema name (resolved here).
    input_type : str, optional
        The rate message type (``input.type``); a recording's converter gives the recorded topic's.
    """

    def __init__(self, values: dict, input_type: str | None = None):
        self.values = dict(values)
        resolved = cfg.resolve(self.values)
        self.config = cfg.sensor_config(resolved)
        self.input_type = input_type or self.values['input.type']
        self.inputs = SensorInputs(resolved)
        self.rate, self.force, self.temperature = self.inputs.rate, self.inputs.force, self.inputs.temperature
        self.sensor: GyroSensor | None = None
        self.epoch_ns: int | None = None
        self.noise_variance = 0.0
        self.pull_in_margin = self.config.pull_in_margin()
        self.stats = {'samples_published': 0, 'samples_dropped': 0, 'overruns': 0, 'time_jumps': 0,
                      'input_timeouts': 0, 'sim_s': 0.0, 'wall_s': 0.0}
        self.last_sample = None
        self.topics = {q.role: self._topic(q) for q in QUANTITIES}
        self.force_topic, self.temperature_topic = self.topics[FORCE.role], self.topics[TEMPERATURE.role]
        self._states = {}

    def _selector(self, quantity) -> str:
        """The parameter value selecting ``quantity``'s message type (the rate's: this session's input type)."""
        return self.input_type if quantity is RATE else self.values[quantity.type_param]

    def _topic(self, quantity) -> str | None:
        """Where ``quantity`` comes from: its own topic, the rate's (its message carries it: an Imu's
        linear_acceleration is the specific force), or None (not subscribed)."""
        if quantity is not RATE and self.input_type in quantity.with_rate:
            return RATE.topic
        return None if self._selector(quantity) == 'none' else quantity.topic

    def subscriptions(self) -> list:
        """(quantity, topic, ROS message type name) of each input that comes on a topic of its own."""
        return [(q, q.topic, q.messages[self._selector(q)][0]) for q in QUANTITIES
                if self.topics[q.role] == q.topic and self._selector(q) in q.messages]

    @property
    def pass_acceleration(self) -> bool:
        """An Imu input's linear acceleration goes through to the output (``input.pass_linear_acceleration``)."""
        return self.input_type == 'imu' and self.values['input.pass_linear_acceleration']

    # ---- input -------------------------------------------------------------------------
    def receive(self, role: str, msg, receive_ns: int, future_ref_ns: int | None = None,
                selector: str | None = None) -> str | None:
        """Push one message of ``role`` (``'rate'``, ``'force'``, ``'temperature'``) received at ``receive_ns``
        on the input timeline; None if accepted, else why it was refused (an Imu's specific force, pushed
        with its rate, is refused silently: its rate says what matters). ``future_ref_ns``:
        :meth:`.commands.CommandBuffer.push`. ``selector``: a specific force's message type
        (``input.acceleration_type`` unless given)."""
        stamp = messages.stamp_ns(msg)
        frame = msg.header.frame_id
        if role != RATE.role:
            buffer = self.inputs.by_role[role]
            q = buffer.quantity
            selector = selector or self._selector(q)
            if selector not in q.messages:    # a recording's topic given while its parameter says none
                selector = next(iter(q.messages))
            return buffer.push(stamp, q.read(msg, selector), receive_ns, None, frame, future_ref_ns)
        accel = None
        if self.input_type == 'imu':     # kept with the rate (passed through by pass_acceleration), and the force
            a = msg.linear_acceleration
            accel = ((a.x, a.y, a.z), msg.linear_acceleration_covariance.tolist())
            force = messages.imu_specific_force(msg)
            if force is not None:
                self.force.push(stamp, force, receive_ns, None, frame, future_ref_ns)
        value = self.rate.quantity.read(msg, self.input_type)
        return self.rate.push(stamp, value, receive_ns, accel, frame, future_ref_ns)

    # ---- the sensor --------------------------------------------------------------------
    def start(self, now_ns: int) -> list[Event]:
        """(Re)start the rings at ``now_ns`` on the rate in force then (a restart carries the inputs' state and
        the die's temperature across, module docstring)."""
        config = self.config
        if self.sensor is not None:
            self.inputs.restart(now_ns)
            die_k = self.sensor.die_temperature_k
            if die_k != config.temperature.k:
                config = dataclasses.replace(config, temperature=config.temperature.at(die_k))
        omega, _ = self.rate.rate_at(now_ns, now_ns)
        self.sensor = GyroSensor(config, omega)
        self.epoch_ns = int(now_ns)
        self.noise_variance = self.sensor.rate_variance()
        self.pull_in_margin = self.config.pull_in_margin()
        if not self.config.noise.enabled:
            return []
        return [Event('info', f'noise seed {self.sensor.seed} (set noise.seed to repeat this run); rate noise '
                              f'{math.sqrt(self.noise_variance):.3g} rad/s per sample')]

    def variance(self) -> float:
        """The angular velocity's variance per measured axis [(rad/s)^2] (the covariance rule, module docstring)."""
        stddev = self.values['imu.angular_velocity_stddev_rad_s']
        return stddev ** 2 if stddev > 0.0 else self.noise_variance

    def stamp_ns(self, t_s: float) -> int:
        """The input-timeline time [ns] of the sensor time ``t_s`` [s] (a sample's stamp: the epoch plus the
        sensor clock's stamp)."""
        return self.epoch_ns + round(t_s * 1e9)

    def stamps_ns(self, t_s) -> np.ndarray:
        """:meth:`stamp_ns` of every sensor time ``t_s`` (n,) [s]: (n,) int64 [ns] (the same rounding, half to
        even, of the same products)."""
        return self.epoch_ns + np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)

    def acceleration_at(self, stamp_ns: int, now_ns: int):
        """The input's acceleration passed through at ``stamp_ns`` ((3) [m/s^2], covariance (9)), judged at
        ``now_ns``; None where none goes through."""
        return self.rate.accel_at(stamp_ns, now_ns) if self.pass_acceleration else None

    def advance(self, t0_ns: int, t1_ns: int, write) -> None:
        """Advance the rings over [t0, t1] on the input timeline (their inputs by the rules, judged at ``t1``)
        and hand their samples to ``write(times (n,) [s since epoch], a SampleBlock per ring)``; then forget
        the commands before ``t1`` (a recording's input is read in order, never asked for earlier)."""
        body = self.inputs.body(t0_ns, t1_ns, t1_ns, self.epoch_ns)
        dropped = self.sensor.clock.dropped
        stamps, blocks = self.sensor.advance_blocks(float(body.t_s[-1]), body.w_rad_s[-1], body=body)
        self.stats['samples_dropped'] += self.sensor.clock.dropped - dropped
        write(stamps, blocks)
        self.inputs.prune(t1_ns)

    def tick(self, now_ns: int, period_s: float, clock):
        """One live tick at ``now_ns`` on the node's clock (``clock()`` [ns], read again once rings are built),
        ticking every ``period_s`` [s]: (the samples due, as :class:`ringgyro_ros.physics.samples.SensorSample`,
        and the :class:`Event` list)."""
        times, blocks, events = self.tick_blocks(now_ns, period_s, clock)
        return sensor_samples(times, blocks), events

    def tick_blocks(self, now_ns: int, period_s: float, clock):
        """:meth:`tick` with the samples due as (their stamps (n,) [s since the epoch], a
        :class:`ringgyro_ros.physics.samples.SampleBlock` per ring), and the :class:`Event` list."""
        none = (np.zeros(0), [])
        if self.sensor is None:
            return *none, self._start_at_tick(now_ns, clock)
        t_s = (now_ns - self.epoch_ns) * 1e-9
        dt = t_s - self.sensor.t_s
        limit = cfg.max_catchup_s(self.values)
        if dt < 0.0 or dt > limit:
            self.stats['time_jumps'] += 1
            jump = Event('error', f'clock jumped by {dt:+.3f} s (limit {limit:g} s): rings restarted on their '
                                  'steady orbit at the current rate')
            return *none, [jump, *self._start_at_tick(now_ns, clock)]
        events = self._stale_events(now_ns)
        wall0 = time.perf_counter()
        body = self.inputs.body(self.stamp_ns(self.sensor.t_s), now_ns, now_ns, self.epoch_ns)
        dropped = self.sensor.clock.dropped
        times, blocks = self.sensor.advance_blocks(t_s, body.w_rad_s[-1], body=body)
        wall = time.perf_counter() - wall0
        self.stats['samples_dropped'] += self.sensor.clock.dropped - dropped
        self.stats['sim_s'] += dt
        self.stats['wall_s'] += wall
        if wall > period_s or dt > 2.0 * period_s:
            # the integration took longer than a tick, or this tick came late: the whole interval was still
            # integrated (simulated time never slips), and it is reported
            self.stats['overruns'] += 1
        self.inputs.prune(now_ns - PRUNE_NS)
        if len(times):
            last = np.arange(len(times)) == len(times) - 1
            self.last_sample = sensor_samples(times[last], [b.take(last) for b in blocks])[0]
        return times, blocks, events

    def _start_at_tick(self, now_ns: int, clock) -> list[Event]:
        """:meth:`start` from a tick; the rings start once built. Building them takes tens of ms of wall time,
        which the next tick must not count as a clock jump (with a small max_catchup_s that restarted them for
        ever)."""
        events = self.start(now_ns)
        built_ns = clock()
        if built_ns > now_ns:
            self.epoch_ns = built_ns
        return events

    def _stale_events(self, now_ns: int) -> list[Event]:
        """Once per input as it goes stale (the rate's also counted)."""
        checks = [(b, b.quantity.stale_report(b.quantity.topic, self.values[b.quantity.timeout_param], b.stale_policy))
                  for b in self.inputs.buffers if b is self.rate or self.topics[b.quantity.role] != RATE.topic]
        events = []
        for buffer, text in checks:
            state = buffer.state(now_ns)
            if state == STATE_STALE and self._states.get(id(buffer)) != STATE_STALE:
                if buffer is self.rate:
                    self.stats['input_timeouts'] += 1
                events.append(Event('warning', text))
            self._states[id(buffer)] = state
        return events

    # ---- parameters --------------------------------------------------------------------
    def configure(self, values: dict, changed: set) -> None:
        """Apply accepted parameter changes (names ``changed``, new ``values``) to the running session."""
        self.values = dict(values)
        resolved = cfg.resolve(self.values)
        self.config = cfg.sensor_config(resolved)
        if self.sensor is not None and changed & DRIVE_PARAMS:
            e = self.config.electrodes
            self.sensor.set_drive(e.v_dc_v, e.v_ac_v, self.config.drive_frequency_hz)
            self.noise_variance = self.sensor.rate_variance()      # the drive amplitude sets the noise
            self.pull_in_margin = self.config.pull_in_margin()
        if 'output_rate_hz' in changed and self.sensor is not None:
            self.sensor.set_output_rate(self.values['output_rate_hz'])
            self.noise_variance = self.sensor.rate_variance()
        if any(name.startswith('input.') for name in changed):
            self.inputs.configure(resolved)

    # ---- diagnostics -------------------------------------------------------------------
    def diagnostics(self, now_ns: int, name: str, duplicate_name: str | None = None) -> list:
        """The DiagnosticStatus list at ``now_ns``: the sensor's (named ``name: sensor``), then one per ring of
        the last sample. ``duplicate_name``: another node's name in the graph, reported as an error. The
        clock-jump count is reset: each jump is reported once."""
        hw = self.values['hardware_id']
        state = self.rate.state(now_ns)
        states = {q.role: self.inputs.by_role[q.role].state(now_ns) for q in QUANTITIES}
        stale = next((q.stale_status for q in QUANTITIES if q is not RATE and states[q.role] == STATE_STALE), None)
        s = self.stats
        level, message = messages.OK, 'running'
        if self.sensor is None:
            level, message = messages.WARN, 'waiting for the clock'
        elif state != STATE_OK:
            level, message = messages.WARN, {STATE_NO_INPUT: 'no input yet', STATE_STALE: 'input timeout'}[state]
        elif stale is not None:
            level, message = messages.WARN, stale
        if s['time_jumps']:
            level, message = messages.ERROR, 'clock jumped: rings restarted'
        if duplicate_name:
            level, message = messages.ERROR, f'another node named {duplicate_name} in the graph'
        r = self.rate
        values = {
            'input_state': state, 'commands_accepted': r.accepted, 'refused_nonfinite': r.refused_nonfinite,
            'refused_out_of_order': r.refused_out_of_order, 'refused_future': r.refused_future,
            'refused_frame': r.refused_frame, 'input_timeouts': s['input_timeouts']}
        for q in QUANTITIES:            # each other input's state and counts, under its own prefix
            if q.diag_prefix:
                b = self.inputs.by_role[q.role]
                values.update({f'{q.diag_prefix}_input_state': states[q.role], f'{q.diag_prefix}_accepted': b.accepted,
                               f'{q.diag_prefix}_refused': b.refused})
        values |= {
            'die_temperature_k': self.sensor.die_temperature_k if self.sensor is not None else math.nan,
            'samples_published': s['samples_published'], 'samples_dropped': s['samples_dropped'],
            'overruns': s['overruns'], 'time_jumps': s['time_jumps'],
            'real_time_factor': s['sim_s'] / s['wall_s'] if s['wall_s'] > 0 else 0.0,
            'pull_in_margin': self.pull_in_margin, 'output_rate_hz': self.values['output_rate_hz'],
            'duplicate_node_name': bool(duplicate_name)}
        statuses = [messages.diagnostic_status(f'{name}: sensor', hw, level, message, values)]
        s['time_jumps'] = 0
        if self.last_sample is not None:
            views = {view.axis: view for view in self.sensor.status()}
            for ring in self.last_sample.rings:
                text = ring.status_message or STATUS_NAMES[ring.status]
                statuses.append(messages.diagnostic_status(
                    f'{name}: {ring.axis} ring', hw, messages.LEVELS[Status(ring.status)], text,
                    {**diagnostic_values(ring), **self.loop_values(views.get(ring.axis))}))
        return statuses

    def loop_values(self, view) -> dict:
        """The closed loops' diagnostics of one ring (a :class:`ringgyro_ros.physics.sensor.RingStatus`): modes,
        time to lock [s] (nan while acquiring)."""
        loops = self.config.loops
        out = {'drive_mode': loops.drive_mode, 'sense_mode': loops.sense_mode}
        if view is not None:
            out['time_to_lock_s'] = view.time_to_lock_s
        return out
