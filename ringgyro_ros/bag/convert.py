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
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from rclpy.serialization import deserialize_message

from .. import config as cfg
from ..errors import BagError
from ..physics.sensor import MAX_INPUT_RATE_RAD_S, MSG_DRIVE_OFF, STATUS_NAMES, GyroSensor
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
        self.accel = None

    def write_blocks(self, times, blocks):
        if not len(times):
            return
        variance = self.variance or self.noise_variance
        if self.accel is None:
            accel, accel_cov = (0.0, 0.0, 0.0), [-1.0] + [0.0] * 8
        else:
            accel = (self.accel[0].x, self.accel[0].y, self.accel[0].z)
            accel_cov = [float(v) for v in self.accel[1]]
        orientation_cov = [-1.0] + [0.0] * 8
        per_ring = []
        for b in blocks:
            axis_vec = messages.AXES[b.axis]
            table = np.column_stack([np.broadcast_to(axis_vec, (len(times), 3)), b.x, b.drive_amplitude_m,
                                     b.drive_phase_rad, b.sense_in_phase_m, b.sense_quadrature_m,
                                     b.true_rate_rad_s, b.estimated_rate_rad_s,
                                     np.broadcast_to(b.drive_frequency_hz, len(times)), b.min_gap_m,
                                     b.quadrature_rate_rad_s, b.drive_v_ac_v]).tolist()
            per_ring.append((b, b.axis.encode(), table, b.status.tolist(), b.kind.tolist(), b.drive_locked.tolist()))
        for i, t in enumerate(times.tolist()):
            stamp = self.epoch_ns + round(t * 1e9)
            omega, cov = messages.imu_rate_fields(((b.axis, row[i][12], status[i])
                                                   for b, _, row, status, _, _ in per_ring), variance)
            self.writer.write(IMU_TOPIC, messages.IMU_TYPE, stamp,
                              cdr.imu(stamp, self.frame, orientation_cov, omega, cov, accel, accel_cov))
            rings = []
            for b, axis, row, status, kind, locked in per_ring:
                text = b.messages.get(kind[i], '')
                if kind[i] == MSG_DRIVE_OFF:
                    text = text.format(amp=row[i][7])
                rings.append((axis, row[i], locked[i], status[i], text.encode()))
                if status[i] > self.summary.worst_status:
                    self.summary.worst_status = status[i]
            self.writer.write(RING_STATE_TOPIC, messages.RING_STATE_TYPE, stamp,
                              cdr.ring_state(stamp, self.frame, rings))
            self.summary.samples_out += 1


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
                if kind == 'imu' and values['input.pass_linear_acceleration']:
                    out.accel = (msg.linear_acceleration, list(msg.linear_acceleration_covariance))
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
