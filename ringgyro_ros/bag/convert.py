"""Convert recorded body rates to what the virtual gyro would have reported.

The sensor runs on the recording's own timeline: each input message sits at its
``header.stamp``, or at the bag's receive timestamp where the stamp is zero. The output's
epoch is the first input time, and its samples fall at epoch + k / output_rate_hz
exactly. Between messages the rate follows the node's rules (README "Commands"):
- linear interpolation (``input.interpolation: linear``) or a step at the next message
  (``hold``);
- a gap longer than ``input.timeout_s`` holds the last rate for the timeout, then falls to
  zero (``input.stale_policy: zero``) or holds it (``hold``); gaps are counted and
  reported;
- non-finite rates, rates beyond +-1000 rad/s and stamps that do not increase are
  refused and counted;
- a gap longer than ``max_gap_s`` (``--max-gap``) is refused: the conversion would simulate
  all of it, and such a gap is nearly always two timelines mixed (a zero ``header.stamp``
  falls back to the bag's receive time, which on simulated time is decades away);
- a conversion that gives no output sample (one usable message, or every later one refused)
  is an error: nothing is written.

An Imu input's linear acceleration (``input.pass_linear_acceleration``) follows each output
sample by the same rules, at the sample's own stamp: interpolated linearly between messages
or held from the earlier one, held for ``input.timeout_s`` into a gap, then held
(``stale_policy: hold``) or absent (``zero``: covariance[0] = -1, as without an
accelerometer). The covariance is that of the message in force.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from rclpy.serialization import deserialize_message

from .. import config as cfg
from ..errors import BagError
from ..physics.config import MAX_INPUT_RATE_RAD_S
from ..physics.samples import FIELDS, STATUS_NAMES
from ..physics.sensor import GyroSensor
from ..ros import messages
from . import bagio, cdr

STEP_RAMP_NS = 1_000_000
"""A rate step (stale fall-back, hold interpolation) is a 1 ms ramp: the sensor's input is
piecewise linear."""

DEFAULT_MAX_GAP_S = 600.0
"""Longest gap between consecutive input messages converted [s] (``--max-gap``)."""

IMU_TOPIC = '/imu/data_raw'
RING_STATE_TOPIC = '/ring_state'


@dataclasses.dataclass
class Summary:
    """What a conversion did (printed by ``ringgyro_bag convert``)."""

    messages_in: int = 0
    refused_nonfinite: int = 0
    refused_out_of_order: int = 0
    gaps: int = 0
    gap_s: float = 0.0
    samples_out: int = 0
    recorded_s: float = 0.0
    wall_s: float = 0.0
    worst_status: int = 0
    warnings: set = dataclasses.field(default_factory=set)

    @property
    def speedup(self) -> float:
        return self.recorded_s / self.wall_s if self.wall_s > 0 else math.inf


def _normalise(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


class _Output:
    """Writes the samples of each sensor call as /imu/data_raw and /ring_state, encoded by
    :mod:`.cdr` (the messages rclpy would build, at a tenth of the cost)."""

    def __init__(self, writer, values, summary):
        self.writer = writer
        self.frame_id = values['frame_id']
        self.frame = self.frame_id.encode()
        self.variance = values['imu.angular_velocity_stddev_rad_s'] ** 2
        self.noise_variance = 0.0     # the configured noise's (set when the sensor starts), as the node
        self.summary = summary
        self.epoch_ns = 0
        self.timeout_ns = int(values['input.timeout_s'] * 1e9)
        self.hold_when_stale = values['input.stale_policy'] == 'hold'
        self.linear = values['input.interpolation'] == 'linear'
        self.accel_track = []    # (t [ns], linear_acceleration [m/s^2], covariance) of the messages in reach

    def add_accel(self, t_ns: int, msg) -> None:
        """Keep an input Imu's acceleration (a non-finite one counts as none) for the samples near it."""
        a = msg.linear_acceleration
        self.accel_track.append((t_ns, (a.x, a.y, a.z), msg.linear_acceleration_covariance.tolist()))

    def _accel(self, stamps):
        """Per sample at ``stamps`` [ns]: (linear_acceleration, covariance) as lists, None where there
        is none, by the input rules of the module docstring."""
        track = self.accel_track
        if not track:
            return [None] * len(stamps)
        t = np.array([p[0] for p in track], dtype=np.int64)
        acc = np.array([p[1] for p in track], dtype=float)
        cov = np.array([p[2] for p in track], dtype=float)
        known = np.isfinite(acc).all(axis=1) & np.isfinite(cov).all(axis=1)
        s = np.asarray(stamps, dtype=np.int64)
        i = np.clip(np.searchsorted(t, s, side='right') - 1, 0, len(t) - 1)
        j = np.minimum(i + 1, len(t) - 1)
        since = s - t[i]
        span = t[j] - t[i]
        between = self.linear & (j > i) & known[j] & (span <= self.timeout_ns) & (since > 0)
        f = np.where(between, since / np.where(span > 0, span, 1), 0.0)
        value = np.where(between[:, None], acc[i] + (acc[j] - acc[i]) * f[:, None], acc[i])
        none = ~known[i] | ((since > self.timeout_ns) & (not self.hold_when_stale))
        return [None if n else (v, c) for n, v, c in zip(none.tolist(), value.tolist(), cov[i].tolist())]

    def keep_last_accel(self) -> None:
        """After a chunk: only the newest message is needed for the samples after it."""
        del self.accel_track[:-1]

    def write_blocks(self, times, blocks):
        if not len(times):
            return
        variance = self.variance or self.noise_variance
        none_accel, none_cov = (0.0, 0.0, 0.0), [-1.0] + [0.0] * 8
        stamps = [self.epoch_ns + round(t * 1e9) for t in times.tolist()]
        accels = self._accel(stamps)
        orientation_cov = [-1.0] + [0.0] * 8
        per_ring = [(b, sample_values(b), b.estimated_rate_rad_s.tolist(), b.status.tolist()) for b in blocks]
        for i, stamp in enumerate(stamps):
            omega, cov = messages.imu_rate_fields(((b.axis, est[i], status[i]) for b, _, est, status in per_ring),
                                                  variance)
            accel, accel_cov = accels[i] or (none_accel, none_cov)
            self.writer.write(IMU_TOPIC, messages.IMU_TYPE, stamp,
                              cdr.imu(stamp, self.frame, orientation_cov, omega, cov, accel, accel_cov))
            self.writer.write(RING_STATE_TOPIC, messages.RING_STATE_TYPE, stamp,
                              cdr.ring_state(stamp, self.frame, (values[i] for _, values, _, _ in per_ring)))
            self.summary.samples_out += 1
        for b in blocks:
            if len(b.status):
                self.summary.worst_status = max(self.summary.worst_status, int(b.status.max()))


def sample_values(block) -> list:
    """A ring's samples as :func:`.cdr.ring_state` takes them: per sample the values of every output field
    (:data:`ringgyro_ros.physics.samples.FIELDS`), strings encoded, a Vector3 as three floats."""
    columns = []
    for f in FIELDS:
        values = block.values(f.name)
        if f.msg_type == 'string':
            columns.append([text.encode() for text in values])
        elif f.msg_type == 'geometry_msgs/Vector3':
            columns.extend(np.asarray(values, dtype=float).T.tolist())
        else:
            columns.append(np.asarray(values).tolist())
    return [list(row) for row in zip(*columns)]


CHUNK_NS = 1_000_000_000
"""The input is advanced in chunks of this much recorded time [ns]: the sensor takes the
piecewise-linear input of the chunk as a rate function (envelope: at every stage; carrier:
every millisecond)."""


def convert(in_path, out_path, topic: str, values: dict, storage: str = 'sqlite3', copy_input: bool = False,
            force: bool = False, progress=None, max_gap_s: float = DEFAULT_MAX_GAP_S) -> Summary:
    """Run the sensor over ``topic`` of the bag ``in_path`` and write ``out_path``.

    Parameters
    ----------
    values : dict
        Resolved parameters (:func:`ringgyro_ros.config.resolve`).
    progress : callable, optional
        ``progress(recorded_s_done, recorded_s_total, wall_s)``, called about twice a second.
    max_gap_s : float
        Longest gap between consecutive usable messages [s]; a longer one is a BagError.

    Raises
    ------
    BagError, ConfigError
        With a one-line message; nothing is left at ``out_path`` then.
    """
    config = cfg.sensor_config(values)
    timeout_ns = int(values['input.timeout_s'] * 1e9)
    hold_when_stale = values['input.stale_policy'] == 'hold'
    linear = values['input.interpolation'] == 'linear'
    store = bagio.typestore()
    topic = _normalise(topic)
    summary = Summary()
    wall0 = time.perf_counter()
    with bagio.open_reader(in_path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            have = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
            msg = f'topic {topic} is not in bag {in_path} (topics: {have})'
            raise BagError(msg)
        msgtype = conns[0].msgtype
        kind = messages.INPUT_BY_TYPE_NAME.get(msgtype)
        if kind is None:
            supported = ', '.join(messages.INPUT_BY_TYPE_NAME)
            msg = f'topic {topic} has type {msgtype}, not one of {supported}'
            raise BagError(msg)
        _, msg_class, extract = messages.INPUT_MESSAGES[kind]
        total_s = reader.duration * 1e-9 if reader.message_count else 0.0
        if copy_input and topic in (IMU_TOPIC, RING_STATE_TOPIC):
            msg = f'--copy-input: the input topic {topic} is also an output topic; rename it when recording'
            raise BagError(msg)
        writer = bagio.AtomicBagWriter(out_path, storage, force, store, protect=[in_path])
        try:
            out = _Output(writer, values, summary)
            sensor = None
            points = []
            prev_t = prev_w = None
            prev_stamped = True
            max_gap_ns = max_gap_s * 1e9
            last_progress = wall0
            for _conn, bag_ns, raw in bagio.iter_messages(reader, conns, in_path):
                try:
                    msg = deserialize_message(bytes(raw), msg_class)
                except RuntimeError:  # rclpy's RMWError on malformed CDR
                    text = f'bag {in_path}: a message on {topic} cannot be decoded (corrupt data)'
                    raise BagError(text) from None
                if copy_input:
                    writer.write(topic, msgtype, bag_ns, raw)
                stamp = messages.stamp_ns(msg)
                t = stamp if stamp > 0 else int(bag_ns)
                v = extract(msg)
                w = (v.x, v.y, v.z)
                if not all(math.isfinite(c) and abs(c) <= MAX_INPUT_RATE_RAD_S for c in w):
                    summary.refused_nonfinite += 1
                    continue
                if prev_t is not None and t <= prev_t:
                    summary.refused_out_of_order += 1
                    continue
                if prev_t is not None and t - prev_t > max_gap_ns:
                    stamped = stamp > 0
                    mixed = ''
                    if stamped != prev_stamped:
                        mixed = (' (one of the two is unstamped and sits at its bag receive time, the other at its '
                                 'header.stamp: two timelines)')
                    index = summary.messages_in + summary.refused_out_of_order + summary.refused_nonfinite + 1
                    text = (f'message {index} on {topic} comes {(t - prev_t) * 1e-9:.6g} s after the one before'
                            f'{mixed}; gaps longer than --max-gap {max_gap_s:g} s are refused')
                    raise BagError(text)
                prev_stamped = stamp > 0
                summary.messages_in += 1
                if kind == 'imu' and values['input.pass_linear_acceleration']:
                    out.add_accel(t, msg)    # before the chunk it ends is written
                if sensor is None:
                    out.epoch_ns = t
                    sensor = GyroSensor(config, w)
                    out.noise_variance = sensor.rate_variance()
                    points = [(t, w)]
                else:
                    points += _segment(prev_t, prev_w, t, w, timeout_ns, hold_when_stale, linear, summary)
                    if points[-1][0] - points[0][0] >= CHUNK_NS:
                        _advance(sensor, out, points)
                        points = points[-1:]
                        out.keep_last_accel()
                prev_t, prev_w = t, w
                now = time.perf_counter()
                if progress is not None and now - last_progress > 0.5:
                    progress((t - out.epoch_ns) * 1e-9, total_s, now - wall0)
                    last_progress = now
            if sensor is None:
                msg = f'topic {topic} in bag {in_path} has no usable message'
                raise BagError(msg)
            if len(points) > 1:
                _advance(sensor, out, points)
            if not summary.samples_out:
                refused = summary.refused_out_of_order + summary.refused_nonfinite
                why = (f'{summary.messages_in} usable message{"s" if summary.messages_in != 1 else ""} spanning '
                       f'{(prev_t - out.epoch_ns) * 1e-9:.6g} s, less than one output period '
                       f'({1.0 / config.output_rate_hz:g} s)')
                if summary.refused_out_of_order:
                    why += (f'; {summary.refused_out_of_order} refused as out of order (stamps must increase; a zero '
                            'header.stamp falls back to the bag time)')
                elif refused:
                    why += f'; {refused} refused (non-finite or beyond +-{MAX_INPUT_RATE_RAD_S:g} rad/s)'
                msg = f'topic {topic} in bag {in_path} gives no output sample: {why}'
                raise BagError(msg)
            summary.recorded_s = (prev_t - out.epoch_ns) * 1e-9
            writer.commit()
        except BaseException:
            writer.discard()
            raise
    summary.wall_s = time.perf_counter() - wall0
    if summary.gaps:
        summary.warnings.add(f'{summary.gaps} input gaps longer than input.timeout_s, {summary.gap_s:.3f} s in all')
    return summary


def _advance(sensor, out, points):
    """Advance the sensor over the break points [(t_ns, rate)] (piecewise linear) and write."""
    t_s = np.array([(p[0] - out.epoch_ns) * 1e-9 for p in points])
    w = np.array([p[1] for p in points], dtype=float)

    def rate_fn(t):
        t = np.asarray(t, dtype=float)
        return np.array([np.interp(t, t_s, w[:, k]) for k in range(3)])

    times, blocks = sensor.advance_blocks(float(t_s[-1]), w[-1], rate_fn=rate_fn)
    out.write_blocks(times, blocks)


def _segment(t0, w0, t1, w1, timeout_ns, hold_when_stale, linear, summary):
    """Break points (t [ns], rate) of the piecewise-linear input from (t0, w0) to (t1, w1)."""
    ramp = min(STEP_RAMP_NS, (t1 - t0) // 4)
    if t1 - t0 > timeout_ns:
        summary.gaps += 1
        summary.gap_s += (t1 - t0 - timeout_ns) * 1e-9
        fallback = w0 if hold_when_stale else (0.0, 0.0, 0.0)
        points = [(t0 + timeout_ns, w0), (t0 + timeout_ns + ramp, fallback), (t1 - ramp, fallback), (t1, w1)]
        return [p for i, p in enumerate(points) if i == len(points) - 1 or t0 < p[0] < points[i + 1][0]]
    if linear:
        return [(t1, w1)]
    return [(t1 - ramp, w0), (t1, w1)]


def status_name(code: int) -> str:
    return STATUS_NAMES.get(code, str(code))
