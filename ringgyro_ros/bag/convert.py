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
from ..physics.inputs import BodyInput
from ..physics.samples import FIELDS, STATUS_NAMES
from ..physics.sensor import GyroSensor
from ..ros import messages
from ..ros.commands import CommandBuffer
from . import bagio, cdr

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
        self.pass_accel = False   # an Imu input's acceleration goes through (set by convert)

    def write_blocks(self, times, blocks, buffer):
        """Write the samples; the input's acceleration at each sample's own stamp comes from the
        command ``buffer`` by the input rules (:class:`ringgyro_ros.ros.commands.CommandBuffer`)."""
        if not len(times):
            return
        variance = self.variance or self.noise_variance
        none_accel, none_cov = (0.0, 0.0, 0.0), [-1.0] + [0.0] * 8
        stamps = [self.epoch_ns + round(t * 1e9) for t in times.tolist()]
        accels = [buffer.accel_at(stamp, stamp) if self.pass_accel else None for stamp in stamps]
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
    buffer = CommandBuffer(values['input.timeout_s'], values['input.stale_policy'], values['input.interpolation'])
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
            out.pass_accel = kind == 'imu' and values['input.pass_linear_acceleration']
            sensor = None
            chunk_ns = prev_t = None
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
                accel = None
                if out.pass_accel:
                    a = msg.linear_acceleration
                    accel = ((a.x, a.y, a.z), msg.linear_acceleration_covariance.tolist())
                # the node's rules, on the recording's own timeline (each message received at its time)
                if buffer.push(t, w, t, accel) is not None:
                    continue
                if prev_t is not None and t - prev_t > max_gap_ns:
                    stamped = stamp > 0
                    mixed = ''
                    if stamped != prev_stamped:
                        mixed = (' (one of the two is unstamped and sits at its bag receive time, the other at its '
                                 'header.stamp: two timelines)')
                    index = buffer.accepted + buffer.refused_out_of_order + buffer.refused_nonfinite
                    text = (f'message {index} on {topic} comes {(t - prev_t) * 1e-9:.6g} s after the one before'
                            f'{mixed}; gaps longer than --max-gap {max_gap_s:g} s are refused')
                    raise BagError(text)
                if prev_t is not None and t - prev_t > timeout_ns:
                    summary.gaps += 1
                    summary.gap_s += (t - prev_t - timeout_ns) * 1e-9
                prev_stamped = stamp > 0
                summary.messages_in += 1
                if sensor is None:
                    out.epoch_ns = chunk_ns = t
                    sensor = GyroSensor(config, w)
                    out.noise_variance = sensor.rate_variance()
                elif t - chunk_ns >= CHUNK_NS:
                    _advance(sensor, out, buffer, chunk_ns, t)
                    chunk_ns = t
                prev_t = t
                now = time.perf_counter()
                if progress is not None and now - last_progress > 0.5:
                    progress((t - out.epoch_ns) * 1e-9, total_s, now - wall0)
                    last_progress = now
            summary.refused_nonfinite = buffer.refused_nonfinite
            summary.refused_out_of_order = buffer.refused_out_of_order
            if sensor is None:
                msg = f'topic {topic} in bag {in_path} has no usable message'
                raise BagError(msg)
            if prev_t > chunk_ns:
                _advance(sensor, out, buffer, chunk_ns, prev_t)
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


def _advance(sensor, out, buffer, t0_ns: int, t1_ns: int):
    """Advance the sensor over the recording from ``t0_ns`` to ``t1_ns`` (the input by the rules of
    ``buffer``, exactly as breakpoints) and write the samples."""
    times_ns, rates = buffer.breakpoints(t0_ns, t1_ns, t1_ns)
    body = BodyInput.points((times_ns - out.epoch_ns) * 1e-9, rates)
    times, blocks = sensor.advance_blocks(float(body.t_s[-1]), rates[-1], body=body)
    out.write_blocks(times, blocks, buffer)
    buffer.prune(t1_ns)


def status_name(code: int) -> str:
    return STATUS_NAMES.get(code, str(code))
