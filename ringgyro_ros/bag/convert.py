"""Convert recorded body rates to what the virtual gyro would have reported.

The sensor runs on the recording's own timeline: each input message sits at its
``header.stamp``, or at the bag's receive timestamp where the stamp is zero. The output's
epoch is the first input time, and its samples fall at epoch + k / output_rate_hz
exactly. Between messages the rate follows the node's rules (docs/node.md "Commands"):
- linear interpolation (``input.interpolation: linear``) or a step at the next message
  (``hold``);
- a gap longer than ``input.timeout_s`` holds the last rate for the timeout, then falls to
  zero (``input.stale_policy: zero``) or holds it (``hold``); gaps are counted and
  reported;
- non-finite rates, rates beyond the limits of :data:`ringgyro_ros.physics.quantities.RATE` and stamps
  that do not increase are refused and counted;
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

The sensor's other inputs (docs/inputs.md), by the same rules on the same timeline:
- the **specific force**: an Imu input's linear_acceleration (unless its covariance[0] is -1: no
  accelerometer), or the messages of ``acceleration_topic`` (``--acceleration-topic``: AccelStamped
  or Vector3Stamped) for the other input types; gravity (0, 0, +9.80665 m/s^2) before the first and
  where ``stale_policy: zero`` falls back;
- the **ambient temperature**: the sensor_msgs/Temperature messages of ``temperature_topic``
  (``--temperature-topic``, degC), linear between them, held when stale (``input.temperature_timeout_s``);
  ``temperature.k`` before the first.
Messages are read in the bag's order, a chunk of the recording advanced once the rate messages read are
LOOKAHEAD_NS past its end: a message on those topics recorded later than that after its stamp counts from
the next chunk on (as the node would hear it late).
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .. import parameters as cfg
from ..errors import BagError
from ..formats import cdr, messages
from ..physics import samples
from ..physics.inputs import BodyInput
from ..physics.quantities import DEFAULT_MAX_GAP_S, FORCE, QUANTITIES, RATE
from ..physics.samples import STATUS_NAMES
from ..session.commands import CommandBuffer, SensorInputs, merged_breakpoints
from ..session.sensor_session import SensorSession
from . import bagio

IMU_TOPIC = '/' + samples.IMU_TOPIC
RING_STATE_TOPIC = '/' + samples.RING_STATE_TOPIC


@dataclasses.dataclass
class Summary:
    """What a conversion did (printed by ``ringgyro_bag convert``)."""

    messages_in: int = 0
    refused_nonfinite: int = 0
    refused_out_of_order: int = 0
    refused_frame: int = 0
    inputs_in: dict = dataclasses.field(default_factory=dict)       # role -> messages accepted (BAG_INPUTS)
    inputs_refused: dict = dataclasses.field(default_factory=dict)  # role -> messages refused
    gaps: int = 0
    gap_s: float = 0.0
    samples_out: int = 0
    samples_dropped: int = 0
    recorded_s: float = 0.0
    wall_s: float = 0.0
    worst_status: int = 0
    warnings: set = dataclasses.field(default_factory=set)

    @property
    def speedup(self) -> float:
        return self.recorded_s / self.wall_s if self.wall_s > 0 else math.inf


def _normalise(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


TRUTH_TYPE = 'geometry_msgs/msg/Vector3Stamped'
"""The truth topic's type: the true body rate [rad/s] at each kept sample's true sampling instant."""


class BagOutput:
    """Writes the samples of each sensor call as /imu/data_raw and /ring_state, encoded by :mod:`.cdr` (the
    messages rclpy would build, at a tenth of the cost), and, with a ``truth_topic``, the true body rate at
    each of those samples' true sampling instants (:data:`TRUTH_TYPE`, stamped with the instant).

    Parameters
    ----------
    writer : bagio.AtomicBagWriter
    frame_id : str
    variance : callable
        ``variance()``: the angular velocity's variance per measured axis [(rad/s)^2].
    stamps_ns : callable
        ``stamps_ns(t_s)``: the bag times (n,) int64 [ns] of the sensor times ``t_s`` (n,) [s since the
        sensor's start] (:meth:`SensorSession.stamps_ns`).
    summary : Summary
        Counts the samples written and the worst status.
    acceleration_at : callable, optional
        ``acceleration_at(stamp_ns, now_ns)``: the linear acceleration passed through, or None.
    truth_topic : str, optional
    """

    def __init__(self, writer, frame_id: str, variance, stamps_ns, summary, acceleration_at=None, truth_topic=None):
        self.writer = writer
        self.frame = frame_id.encode()
        self.variance = variance
        self.stamps_ns = stamps_ns
        self.acceleration_at = acceleration_at
        self.summary = summary
        self.truth_topic = truth_topic

    def write_blocks(self, times, blocks, truth_rad_s=None):
        """Write the samples at their stamps ``times`` (n,) [s], as the node would publish them (the covariance
        rule, and the input's acceleration at each sample's own stamp where it goes through); ``truth_rad_s``
        (n, 3) the true body rate at the blocks' true instants ``t_s`` (written with a truth topic). The block's
        messages are encoded together (:mod:`ringgyro_ros.formats.cdr`) and written in one batch."""
        n = len(times)
        if not n:
            return
        stamps = self.stamps_ns(times)
        accels = None
        if self.acceleration_at is not None:
            accels = [self.acceleration_at(stamp, stamp) for stamp in stamps.tolist()]
        streams = [(IMU_TOPIC, messages.IMU_TYPE, stamps,
                    messages.imu_runs(stamps, self.frame, blocks, self.variance(), accels)),
                   (RING_STATE_TOPIC, messages.RING_STATE_TYPE, stamps,
                    messages.ring_state_runs(stamps, self.frame, blocks))]
        if self.truth_topic is not None:
            instants = self.stamps_ns(blocks[0].t_s)
            streams.append((self.truth_topic, TRUTH_TYPE, instants,
                            cdr.vector3_stamped_runs(instants, self.frame, np.asarray(truth_rad_s, dtype=float))))
        self.writer.write_interleaved(streams)
        self.summary.samples_out += n
        for b in blocks:
            self.summary.worst_status = max(self.summary.worst_status, int(b.status.max()))


def truth_topic_name(name: str | None, *taken: str) -> str | None:
    """The truth topic ``name`` with a leading slash; BagError (one line) if it is empty or one of ``taken``."""
    if name is None:
        return None
    topic = _normalise(name.strip())
    if topic == '/' or any(c.isspace() for c in topic):
        msg = f'--truth-topic must be a topic name, got {name!r}'
        raise BagError(msg)
    if topic in (IMU_TOPIC, RING_STATE_TOPIC, *taken):
        msg = f'--truth-topic {topic} is already a topic of the bag; name another'
        raise BagError(msg)
    return topic


CHUNK_NS = 1_000_000_000
"""The input is advanced in chunks of this much recorded time [ns]: the sensor takes the
piecewise-linear input of the chunk as a rate function (envelope: at every stage; carrier:
every millisecond)."""
LOOKAHEAD_NS = 500_000_000
"""With a temperature or acceleration topic, a chunk is advanced once the rate messages read reach this
far past its end [ns], so that their messages stamped inside it (or just after it, for the interpolation
to its end) but recorded up to this much later are in."""


DEFAULT_STORAGE = 'mcap'
"""The output storage where the input's is not one the writer knows (rosbag2's default on Jazzy)."""


def output_storage(in_path, storage: str | None) -> str:
    """``storage``, or without it the storage of the input bag (DEFAULT_STORAGE where that is unknown)."""
    if storage is not None:
        return storage
    given = bagio.storage_identifier(in_path)
    return given if given in bagio.STORAGES else DEFAULT_STORAGE


def convert(in_path, out_path, topic: str, values: dict, storage: str | None = None, copy_input: bool = False,
            force: bool = False, progress=None, max_gap_s: float = DEFAULT_MAX_GAP_S,
            input_topics: dict | None = None, truth_topic: str | None = None) -> Summary:
    """Run the sensor over ``topic`` of the bag ``in_path`` and write ``out_path``.

    Parameters
    ----------
    values : dict
        Resolved parameters (:func:`ringgyro_ros.parameters.resolve`).
    storage : str, optional
        ``sqlite3`` or ``mcap``; default the input's (:func:`output_storage`).
    progress : callable, optional
        ``progress(recorded_s_done, recorded_s_total, wall_s)``, called about twice a second.
    max_gap_s : float
        Longest gap between consecutive usable messages [s]; a longer one is a BagError.
    input_topics : dict, optional
        Quantity role -> its topic in the same bag, for the quantities of
        :data:`ringgyro_ros.physics.quantities.BAG_INPUTS` (``temperature``: sensor_msgs/Temperature; ``force``,
        for an input that is not an Imu: geometry_msgs AccelStamped or Vector3Stamped; module docstring).

    Raises
    ------
    BagError, ConfigError
        With a one-line message; nothing is left at ``out_path`` then.
    """
    config = cfg.sensor_config(values)
    store = bagio.typestore()
    topic = _normalise(topic)
    summary = Summary()
    wall0 = time.perf_counter()
    with bagio.open_reader(in_path) as reader:
        conns, msgtype, kind = _input_connections(reader, topic, in_path)
        session = SensorSession(values, input_type=kind)      # the node's, on the recording's timeline
        aux = _aux_inputs(reader, in_path, topic, kind, session.inputs, input_topics or {})
        total_s = reader.duration * 1e-9 if reader.message_count else 0.0
        if copy_input and topic in (IMU_TOPIC, RING_STATE_TOPIC):
            msg = f'--copy-input: the input topic {topic} is also an output topic; rename it when recording'
            raise BagError(msg)
        truth = truth_topic_name(truth_topic, *([topic] if copy_input else []))
        writer = bagio.AtomicBagWriter(out_path, output_storage(in_path, storage), force, store, protect=[in_path])
        try:
            out = BagOutput(writer, session.values['frame_id'], session.variance, session.stamps_ns, summary,
                            session.acceleration_at if session.pass_acceleration else None, truth)

            def advance(t0_ns, t1_ns):
                def write(times, blocks):
                    rates = None
                    if truth is not None and len(times):   # the rules' input over the chunk, before it is pruned
                        rates = session.inputs.body(t0_ns, t1_ns, t1_ns, session.epoch_ns).at(blocks[0].t_s)
                    out.write_blocks(times, blocks, rates)
                session.advance(t0_ns, t1_ns, write)

            chunk_ns = prev_t = None
            pending = []             # a chunk read, waiting for the other topics' messages (LOOKAHEAD_NS)
            lookahead_ns = LOOKAHEAD_NS if aux.topics else 0
            last_progress = wall0
            copy = (lambda bag_ns, raw: writer.write(topic, msgtype, bag_ns, raw)) if copy_input else None
            for t in _accepted(reader, conns, in_path, topic, session, summary, max_gap_s, copy, aux):
                if session.sensor is None:
                    chunk_ns = t
                    session.start(t)       # epoch: the first usable message
                elif t - chunk_ns >= CHUNK_NS:
                    pending.append((chunk_ns, t))
                    chunk_ns = t
                while pending and t - pending[0][1] >= lookahead_ns:
                    advance(*pending.pop(0))
                prev_t = t
                now = time.perf_counter()
                if progress is not None and now - last_progress > 0.5:
                    progress((t - session.epoch_ns) * 1e-9, total_s, now - wall0)
                    last_progress = now
            _count(summary, session.rate, aux)
            if session.sensor is None:
                msg = f'topic {topic} in bag {in_path} has no usable message'
                raise BagError(msg)
            for chunk in pending:
                advance(*chunk)
            if prev_t > chunk_ns:
                advance(chunk_ns, prev_t)
            if not summary.samples_out:
                why = _why_no_sample(summary, prev_t - session.epoch_ns, config)
                msg = f'topic {topic} in bag {in_path} gives no output sample: {why}'
                raise BagError(msg)
            summary.recorded_s = (prev_t - session.epoch_ns) * 1e-9
            summary.samples_dropped = session.stats['samples_dropped']
            writer.commit()
        except BaseException:
            writer.discard()
            raise
    summary.wall_s = time.perf_counter() - wall0
    _warn_gaps(summary)
    return summary


@dataclasses.dataclass
class AuxInputs:
    """The input quantities beside the rate (:data:`ringgyro_ros.physics.quantities.BAG_INPUTS`): their buffers
    by role (of the conversion's :class:`SensorInputs`), and the bag connections they come from, by topic (an
    Imu input's specific force comes with its rate: no topic, ``imu_force``)."""

    buffers: dict                                             # role -> CommandBuffer
    imu_force: bool = False
    topics: dict = dataclasses.field(default_factory=dict)    # topic -> (connections, class, role, selector)
    last: dict = dataclasses.field(default_factory=dict)      # role -> (last accepted stamp, its bag time) [ns]

    @property
    def force(self) -> CommandBuffer:
        return self.buffers[FORCE.role]


def _aux_inputs(reader, in_path, topic: str, kind: str, inputs: SensorInputs, input_topics: dict):
    """The :class:`AuxInputs` of a conversion (``input_topics``: role -> topic); BagError (one line) for a topic
    that is missing, of another type, the input topic itself, or a quantity the input's own messages carry
    (an Imu's specific force)."""
    aux = AuxInputs({q.role: inputs.by_role[q.role] for q in QUANTITIES if q.bag_option},
                    imu_force=kind in FORCE.with_rate)
    for q in QUANTITIES:
        name = input_topics.get(q.role) if q.bag_option else None
        if name is None:
            continue
        name = _normalise(name)
        option = q.bag_option
        if kind in q.with_rate:
            type_name = RATE.messages[kind][0].rsplit('/', 1)[-1]
            article = 'an' if type_name[0] in 'AEIOU' else 'a'
            msg = (f'{option}: the input {topic} is {article} {type_name}, whose {q.messages[kind][1]} is the '
                   f'{q.name}')
            raise BagError(msg)
        if name == topic or name in aux.topics:
            msg = f'{option} {name} is already an input topic; name another'
            raise BagError(msg)
        conns, msgtype = _topic_connections(reader, name, in_path, f'{option}: ')
        types = q.own_messages()
        if msgtype not in types:
            msg = f'{option}: topic {name} has type {msgtype}, not {" or ".join(sorted(types))}'
            raise BagError(msg)
        aux.topics[name] = (conns, messages.MESSAGE_CLASSES[msgtype], q.role, types[msgtype])
    return aux


def _count(summary: Summary, buffer: CommandBuffer, aux: AuxInputs) -> None:
    summary.refused_nonfinite = buffer.refused_nonfinite
    summary.refused_out_of_order = buffer.refused_out_of_order
    summary.refused_frame = buffer.refused_frame
    for q in QUANTITIES:
        if q.role not in aux.buffers:
            continue
        b = aux.buffers[q.role]
        summary.inputs_in[q.role], summary.inputs_refused[q.role] = b.accepted, b.refused
        if b.refused:
            summary.warnings.add(f'refused {b.refused} {q.counted} (non-finite, out of range, out of order or another '
                                 'frame)')


def _push_aux(session: SensorSession, aux: AuxInputs, conn, bag_ns: int, msg) -> None:
    """A message of the specific-force or temperature topic into its buffer, on the recording's timeline."""
    _, _, role, selector = aux.topics[conn.topic]
    stamp = messages.stamp_ns(msg)
    t = stamp if stamp > 0 else int(bag_ns)
    # received at its stamp (staleness on one timeline); "from the future" judged as the node would, on
    # the stamps' timeline: the topic's last accepted stamp plus the recording time since it
    last = aux.last.get(role)
    ref = t if last is None else last[0] + (int(bag_ns) - last[1])
    refused = session.receive(role, msg, t, future_ref_ns=ref, selector=selector)
    if refused is None:
        aux.last[role] = (t, int(bag_ns))


DECODE_BLOCK = 4096
"""Messages read and decoded together (:func:`_decoded`)."""


def _decoded(reader, connections, in_path):
    """(connection, bag time [ns], raw CDR, message) of every message of ``connections`` in the bag's order,
    decoded in blocks of DECODE_BLOCK by :func:`.cdr.decode` (the message an object with its attributes,
    :func:`.cdr.views`); a message of a layout it does not read goes to the generic deserializer; one that
    does not decode is a BagError (one line) at its turn."""
    block = []
    for item in bagio.iter_messages(reader, connections, in_path):
        block.append(item)
        if len(block) == DECODE_BLOCK:
            yield from _decode_block(block, in_path)
            block = []
    yield from _decode_block(block, in_path)


def _decode_block(block, in_path):
    decoded = [None] * len(block)
    by_type = {}
    for i, (conn, _, _) in enumerate(block):
        by_type.setdefault(conn.msgtype, []).append(i)
    for msgtype, rows in by_type.items():
        if msgtype not in cdr.LAYOUTS:
            continue                  # a type without a fixed layout here: decoded one by one below
        fields, ok = cdr.decode(msgtype, [block[i][2] for i in rows])
        good = np.flatnonzero(ok)
        for i, view in zip([rows[k] for k in good.tolist()], cdr.views(msgtype, fields, good)):
            decoded[i] = view
    for (conn, bag_ns, raw), msg in zip(block, decoded):
        if msg is None:
            msg = messages.decode(raw, messages.MESSAGE_CLASSES[conn.msgtype])
        if msg is None:
            text = f'bag {in_path}: a message on {conn.topic} cannot be decoded (corrupt data)'
            raise BagError(text)
        yield conn, bag_ns, raw, msg


def _warn_gaps(summary: Summary) -> None:
    if summary.gaps:
        summary.warnings.add(f'{summary.gaps} input gaps longer than input.timeout_s, {summary.gap_s:.3f} s in all')


def _why_no_sample(summary: Summary, span_ns: int, config) -> str:
    refused = summary.refused_out_of_order + summary.refused_nonfinite
    why = (f'{summary.messages_in} usable message{"s" if summary.messages_in != 1 else ""} spanning '
           f'{span_ns * 1e-9:.6g} s, less than one output period ({1.0 / config.output_rate_hz:g} s)')
    if summary.refused_out_of_order:
        why += (f'; {summary.refused_out_of_order} refused as out of order (stamps must increase; a zero '
                'header.stamp falls back to the bag time)')
    elif refused:
        why += f'; {refused} refused (non-finite or beyond {RATE.range_text})'
    return why


def _topic_connections(reader, topic: str, in_path, prefix: str = ''):
    """(connections of ``topic``, its type name); BagError (``prefix`` first) if the bag has no such topic."""
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
        msg = f'{prefix}topic {topic} is not in bag {in_path} (topics: {have})'
        raise BagError(msg)
    return conns, conns[0].msgtype


def _input_connections(reader, topic: str, in_path):
    """(connections of ``topic``, its type name, its ``input.type``); BagError if missing or of another type."""
    conns, msgtype = _topic_connections(reader, topic, in_path)
    kind = messages.INPUT_BY_TYPE_NAME.get(msgtype)
    if kind is None:
        supported = ', '.join(messages.INPUT_BY_TYPE_NAME)
        msg = f'topic {topic} has type {msgtype}, not one of {supported}'
        raise BagError(msg)
    return conns, msgtype, kind


def _accepted(reader, conns, in_path, topic: str, session: SensorSession, summary: Summary, max_gap_s: float,
              copy=None, aux: AuxInputs | None = None, gap_name: str = '--max-gap'):
    """Yield the time [ns] of every message of ``topic`` that the input rules of the ``session`` accept
    (received by it), on the recording's own timeline: its ``header.stamp``, or the bag time where that is
    zero. Gaps longer than ``input.timeout_s`` are counted in ``summary``; one longer
    than ``max_gap_s`` [s] is a BagError. ``copy(bag_ns, raw)`` receives every message as recorded.
    ``aux``: the specific force (an Imu input's, or its topic's messages) and the temperature topic's
    messages go into its buffers, in the bag's order."""
    buffer = session.rate
    timeout_ns = buffer.timeout_ns
    max_gap_ns = max_gap_s * 1e9
    prev_t = None
    prev_stamped = True
    every = list(conns) + [c for topic_conns, *_ in (aux.topics.values() if aux else ()) for c in topic_conns]
    for conn, bag_ns, raw, msg in _decoded(reader, every, in_path):
        if aux is not None and conn.topic in aux.topics:
            _push_aux(session, aux, conn, bag_ns, msg)
            continue
        if copy is not None:
            copy(bag_ns, raw)
        stamp = messages.stamp_ns(msg)
        t = stamp if stamp > 0 else int(bag_ns)
        # the node's rules, on the recording's own timeline (each message received at its time)
        if session.receive('rate', msg, t) is not None:
            continue
        if prev_t is not None and t - prev_t > max_gap_ns:
            stamped = stamp > 0
            mixed = ''
            if stamped != prev_stamped:
                mixed = (' (one of the two is unstamped and sits at its bag receive time, the other at its '
                         'header.stamp: two timelines)')
            index = buffer.accepted + buffer.refused_out_of_order + buffer.refused_nonfinite
            text = (f'message {index} on {topic} comes {(t - prev_t) * 1e-9:.6g} s after the one before'
                    f'{mixed}; gaps longer than {gap_name} {max_gap_s:g} s are refused')
            raise BagError(text)
        if prev_t is not None and t - prev_t > timeout_ns:
            summary.gaps += 1
            summary.gap_s += (t - prev_t - timeout_ns) * 1e-9
        prev_stamped = stamp > 0
        summary.messages_in += 1
        prev_t = t
        yield t


@dataclasses.dataclass
class RecordedInput:
    """A recording as the sensor's input (:func:`recorded_input`): the body rate the node's input rules
    give, as breakpoints in seconds since ``epoch_ns`` (the first usable message's time), with an Imu
    input's specific force on them (``body.f_m_s2``), and, for an Imu input with
    ``input.pass_linear_acceleration``, its linear acceleration at every output sample time
    (``accel_t_s`` (n,) [s since epoch], ``accel`` (n, 3) [m/s^2], ``accel_cov`` (n, 9), ``accel_ok`` (n,)
    False where there is none, as :meth:`CommandBuffer.accel_at` says)."""

    epoch_ns: int
    body: BodyInput
    summary: Summary
    accel_t_s: np.ndarray | None = None
    accel: np.ndarray | None = None
    accel_cov: np.ndarray | None = None
    accel_ok: np.ndarray | None = None

    @property
    def duration_s(self) -> float:
        return float(self.body.t_s[-1])


def recorded_input(in_path, topic: str, values: dict, max_gap_s: float = DEFAULT_MAX_GAP_S,
                   gap_name: str = '--max-gap') -> RecordedInput:
    """The body rate of ``topic`` in the bag ``in_path`` as the node's input rules give it, the whole
    recording at once, read exactly as :func:`convert` reads it (chunks of CHUNK_NS); for Monte Carlo runs
    of many sensors over one recording. ``values``: resolved parameters (the ``input.*`` rules, the output
    rate for the acceleration's sample times). BagError, one line, on what :func:`convert` refuses.
    (The temperature and acceleration topics of :func:`convert` are not read here.)"""
    config = cfg.sensor_config(values)
    rate_hz = config.output_rate_hz
    topic = _normalise(topic)
    summary = Summary()
    times, rates, forces = [], [], []
    acc_t, acc, acc_cov, acc_ok = [], [], [], []
    with bagio.open_reader(in_path) as reader:
        conns, _, kind = _input_connections(reader, topic, in_path)
        session = SensorSession(values, input_type=kind)      # its inputs only: no sensor runs here
        buffer = session.rate
        pass_accel = session.pass_acceleration
        aux = _aux_inputs(reader, in_path, topic, kind, session.inputs, {})
        epoch = chunk_ns = prev_t = None
        next_sample = 1

        def chunk(t0_ns, t1_ns):
            nonlocal next_sample
            # an Imu's specific force on the rate's grid (gravity, the sensor's own, before the first)
            ts, grid = merged_breakpoints([buffer, aux.force] if aux.imu_force else [buffer], t0_ns, t1_ns, t1_ns)
            start = 1 if times else 0              # the chunk's first point is the last one's end
            times.append(ts[start:] - epoch)
            rates.append(grid[0][start:])
            if aux.imu_force:
                forces.append(grid[1][start:])
            if pass_accel:
                last = int(math.floor((t1_ns - epoch) * 1e-9 * rate_hz + 1e-9))
                for k in range(next_sample, last + 1):
                    t_s = k / rate_hz
                    stamp = epoch + round(t_s * 1e9)
                    a = buffer.accel_at(stamp, stamp)
                    acc_t.append(t_s)
                    acc_ok.append(a is not None)
                    acc.append(a[0] if a is not None else (0.0, 0.0, 0.0))
                    acc_cov.append(a[1] if a is not None else (-1.0,) + (0.0,) * 8)
                next_sample = max(next_sample, last + 1)
            buffer.prune(t1_ns)
            aux.force.prune(t1_ns)

        for t in _accepted(reader, conns, in_path, topic, session, summary, max_gap_s, aux=aux, gap_name=gap_name):
            if epoch is None:
                epoch = chunk_ns = t
            elif t - chunk_ns >= CHUNK_NS:
                chunk(chunk_ns, t)
                chunk_ns = t
            prev_t = t
        _count(summary, buffer, aux)
        if epoch is None:
            msg = f'topic {topic} in bag {in_path} has no usable message'
            raise BagError(msg)
        if prev_t > chunk_ns:
            chunk(chunk_ns, prev_t)
    if (prev_t - epoch) * 1e-9 * rate_hz < 1.0 - 1e-9:
        why = _why_no_sample(summary, prev_t - epoch, config)
        msg = f'topic {topic} in bag {in_path} gives no output sample: {why}'
        raise BagError(msg)
    summary.recorded_s = (prev_t - epoch) * 1e-9
    _warn_gaps(summary)
    body = BodyInput.points(np.concatenate(times) * 1e-9, np.concatenate(rates),
                            np.concatenate(forces) if forces else None)
    out = RecordedInput(epoch, body, summary)
    if pass_accel:
        out.accel_t_s, out.accel = np.array(acc_t), np.array(acc, dtype=float).reshape(-1, 3)
        out.accel_cov, out.accel_ok = np.array(acc_cov, dtype=float).reshape(-1, 9), np.array(acc_ok, dtype=bool)
    return out


def status_name(code: int) -> str:
    return STATUS_NAMES.get(code, str(code))
