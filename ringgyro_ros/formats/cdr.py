"""CDR (XCDR1, little endian, as rmw writes it) of the messages the project writes and reads, encoded and
decoded in bulk with NumPy: one structured dtype per message layout, a block of messages one array.

A message's layout is fixed once its strings' lengths are known: the header's stamp, its frame id, then
(for the types here) fixed-size fields, and for RingState a sequence of RingSamples whose fields follow
:data:`ringgyro_ros.physics.samples.FIELDS` (two strings each, so a ring sample's layout depends on their
lengths too). :func:`dtype` builds the dtype of a layout (:data:`LAYOUTS`, :func:`ring_state_slots`) for
given string lengths, alignment relative to the payload after the 4-byte encapsulation header, the pad bytes
zero. :func:`encode` fills a block of messages, :func:`decode` reads one (test/bag/test_cdr.py holds both
byte for byte against the generic serializers). No ROS imports: the node and the bag writers both use it.
"""
from __future__ import annotations

import functools
import types

import numpy as np

from ..physics.samples import FIELDS

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR little endian, no options: the first 4 bytes of every message."""
ORIENTATION = (0.0, 0.0, 0.0, 1.0)
"""geometry_msgs/Quaternion's default (the Imu's orientation when it carries none)."""

_ALIGN = {'f8': 8, 'f4': 4, 'i8': 8, 'u8': 8, 'i4': 4, 'u4': 4, 'i2': 2, 'u2': 2, 'i1': 1, 'u1': 1, 'string': 4}
_KIND = {'float64': 'f8', 'float32': 'f4', 'int64': 'i8', 'uint64': 'u8', 'int32': 'i4', 'uint32': 'u4',
         'int16': 'i2', 'uint16': 'u2', 'int8': 'i1', 'uint8': 'u1', 'byte': 'u1', 'char': 'u1', 'bool': 'u1',
         'string': 'string', 'geometry_msgs/Vector3': 'f8'}
"""The NumPy code of each ROS field type a ring sample's field may have (:data:`FIELDS`' ``msg_type``)."""
_COUNT = {'geometry_msgs/Vector3': 3}

HEADER = (('header.stamp.sec', 'i4', 1), ('header.stamp.nanosec', 'u4', 1), ('header.frame_id', 'string', 1))
"""std_msgs/Header's slots: (key, kind, count) with kind a NumPy scalar code or ``string``."""

LAYOUTS = {
    'geometry_msgs/msg/Vector3Stamped': HEADER + (('vector', 'f8', 3),),
    'geometry_msgs/msg/TwistStamped': HEADER + (('twist.linear', 'f8', 3), ('twist.angular', 'f8', 3)),
    'geometry_msgs/msg/AccelStamped': HEADER + (('accel.linear', 'f8', 3), ('accel.angular', 'f8', 3)),
    'sensor_msgs/msg/Imu': HEADER + (('orientation', 'f8', 4), ('orientation_covariance', 'f8', 9),
                                     ('angular_velocity', 'f8', 3), ('angular_velocity_covariance', 'f8', 9),
                                     ('linear_acceleration', 'f8', 3), ('linear_acceleration_covariance', 'f8', 9)),
    'sensor_msgs/msg/Temperature': HEADER + (('temperature', 'f8', 1), ('variance', 'f8', 1)),
    'nav_msgs/msg/Odometry': HEADER + (('child_frame_id', 'string', 1), ('pose.pose.position', 'f8', 3),
                                       ('pose.pose.orientation', 'f8', 4), ('pose.covariance', 'f8', 36),
                                       ('twist.twist.linear', 'f8', 3), ('twist.twist.angular', 'f8', 3),
                                       ('twist.covariance', 'f8', 36)),
}
"""The slots of each message type of fixed layout after its strings (every slot of a message, in order)."""
VECTORS = {'vector', 'twist.linear', 'twist.angular', 'accel.linear', 'accel.angular', 'angular_velocity',
           'linear_acceleration', 'pose.pose.position', 'twist.twist.linear', 'twist.twist.angular'}
"""The slots that are a geometry_msgs/Vector3 (x, y, z); ``orientation`` slots are quaternions (x, y, z, w)."""

RING_STATE_TYPE = 'ringgyro_msgs/msg/RingState'


def ring_state_slots(n_rings: int) -> tuple:
    """RingState's slots with ``n_rings`` rings: the header, the sequence length ``rings``, then per ring
    ``rings.{i}.{field}`` for every output field (:data:`ringgyro_ros.physics.samples.FIELDS`)."""
    ring = tuple((f.name, _KIND[f.msg_type], _COUNT.get(f.msg_type, 1)) for f in FIELDS)
    slots = [*HEADER, ('rings', 'u4', 1)]
    for i in range(n_rings):
        slots += [(f'rings.{i}.{key}', kind, count) for key, kind, count in ring]
    return tuple(slots)


def slots_of(type_name: str, n_rings: int = 0) -> tuple:
    return ring_state_slots(n_rings) if type_name == RING_STATE_TYPE else LAYOUTS[type_name]


@functools.lru_cache(maxsize=4096)
def dtype(slots: tuple, string_lengths: tuple) -> np.dtype:
    """The structured dtype of a message of ``slots`` whose strings hold ``string_lengths`` bytes each (in
    slot order, the NUL not counted): ``encapsulation`` (4 bytes), each slot under its key (a string as
    ``key.length``, uint32 with the NUL, and ``key``, its bytes with the NUL), packed at CDR's alignment;
    the itemsize is the serialized length."""
    names, formats, offsets = ['encapsulation'], [('u1', 4)], [0]
    offset = 4
    lengths = iter(string_lengths)

    def add(name, fmt, size, align):
        nonlocal offset
        offset += -(offset - 4) % align
        names.append(name)
        formats.append(fmt)
        offsets.append(offset)
        offset += size

    for key, kind, count in slots:
        if kind == 'string':
            n = next(lengths)
            add(f'{key}.length', '<u4', 4, 4)
            add(key, f'S{n + 1}', n + 1, 1)
        else:
            size = np.dtype(kind).itemsize
            add(key, f'<{kind}' if count == 1 else (f'<{kind}', (count,)), size * count, _ALIGN[kind])
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': offset})


@functools.lru_cache(maxsize=256)
def _double_runs(slots: tuple) -> tuple:
    """The runs of two or more consecutive float64 slots (contiguous in every layout: each is 8-aligned and a
    multiple of 8 long): ((index of the first slot, ((key, count), ...), doubles in all), ...)."""
    runs, current = [], []
    for i, (key, kind, count) in enumerate((*slots, (None, None, 0))):
        if kind == 'f8':
            current.append((i, key, count))
            continue
        if len(current) > 1:
            runs.append((current[0][0], tuple((k, c) for _, k, c in current), sum(c for *_, c in current)))
        current = []
    return tuple(runs)


@functools.lru_cache(maxsize=4096)
def _encode_dtype(slots: tuple, string_lengths: tuple) -> np.dtype:
    """:func:`dtype` with one more field per run of doubles (:func:`_double_runs`), ``run.{i}`` (doubles,)
    over the run's slots, so that a run is filled in one assignment."""
    dt = dtype(slots, string_lengths)
    names, formats, offsets = list(dt.names), [dt.fields[n][0] for n in dt.names], [dt.fields[n][1] for n in dt.names]
    for first, _, total in _double_runs(slots):
        names.append(f'run.{first}')
        formats.append(('<f8', (total,)))
        offsets.append(dt.fields[slots[first][0]][1])
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': dt.itemsize})


def _string_keys(slots) -> list:
    return [key for key, kind, _ in slots if kind == 'string']


def encode(slots: tuple, n: int, values: dict) -> list:
    """``n`` messages of ``slots`` as runs of consecutive messages of one layout: [(start, stop, rows
    ((stop - start), itemsize) uint8)], in order, covering 0..n.

    ``values``: key -> the slot's values: a scalar or (count,) for every message, or (n,) / (n, count) per
    message; a string slot's values are bytes (every message) or a sequence of n bytes. Header stamps come
    as ``header.stamp.sec`` / ``header.stamp.nanosec`` (use :func:`stamp_values`). Slots not given stay 0
    (an empty string where a string).
    """
    keys = _string_keys(slots)
    texts = [values.get(key, b'') for key in keys]
    per_message = [k for k, t in enumerate(texts) if not isinstance(t, (bytes, bytearray))]
    lengths = np.zeros((n, len(keys)), dtype=np.int64)
    for k, t in enumerate(texts):
        lengths[:, k] = len(t) if k not in per_message else np.fromiter(map(len, t), np.int64, n)
    if n == 0:
        return []
    change = np.flatnonzero((lengths[1:] != lengths[:-1]).any(axis=1)) + 1
    bounds = [0, *change.tolist(), n]
    runs = []
    doubles = _double_runs(slots)
    in_run = {key for _, members, _ in doubles for key, _ in members}
    for a, b in zip(bounds[:-1], bounds[1:]):
        dt = _encode_dtype(slots, tuple(lengths[a].tolist()))
        out = np.zeros(b - a, dtype=dt)
        out['encapsulation'] = np.frombuffer(ENCAPSULATION, np.uint8)
        for first, members, total in doubles:
            block = np.zeros((b - a, total))
            j = 0
            for key, count in members:
                v = values.get(key)
                if v is not None:
                    v = np.asarray(v, dtype=float)
                    if v.ndim > (0 if count == 1 else 1):
                        v = v[a:b].reshape(-1, count)
                    block[:, j:j + count] = v
                j += count
            out[f'run.{first}'] = block
        for key, kind, count in slots:
            if key in in_run:
                continue
            if kind == 'string':
                text = values.get(key, b'')
                out[f'{key}.length'] = lengths[a, keys.index(key)] + 1
                out[key] = text if isinstance(text, (bytes, bytearray)) else text[a:b]
                continue
            v = values.get(key)
            if v is None:
                continue
            v = np.asarray(v)
            if v.ndim > (0 if count == 1 else 1):
                v = v[a:b]
            out[key] = v
        runs.append((a, b, out.view(np.uint8).reshape(b - a, dt.itemsize)))
    return runs


def stamp_values(stamps_ns) -> dict:
    """header.stamp's slot values from integer nanoseconds (n,)."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    sec, nanosec = np.divmod(stamps_ns, 1_000_000_000)
    return {'header.stamp.sec': sec, 'header.stamp.nanosec': nanosec}


def messages_bytes(runs) -> list:
    """The messages of :func:`encode`'s runs as bytes, in order."""
    return [row.tobytes() for _, _, rows in runs for row in rows]


def decode(type_name: str, raws) -> tuple:
    """The messages ``raws`` (a sequence of bytes, each one serialized message of ``type_name``, a type of
    :data:`LAYOUTS`) in bulk: (fields, ok). ``fields``: key -> (n,) or (n, count) array for every non-string
    slot, and the strings as lists of str; ``ok`` (n,) bool: False where a message is not of a layout this
    module reads (big-endian, truncated, padded, a string not UTF-8): its fields are zeros and empty
    strings, and it is for a generic deserializer to decode or refuse."""
    slots = LAYOUTS[type_name]
    n = len(raws)
    lengths = np.fromiter(map(len, raws), np.int64, n)
    starts = np.zeros(n, dtype=np.int64)
    if n > 1:
        np.cumsum(lengths[:-1], out=starts[1:])
    flat = np.frombuffer(b''.join(raws), np.uint8)
    ok = lengths >= 16
    idx = np.flatnonzero(ok)
    ok[idx] = (flat[starts[idx]] == 0) & (flat[starts[idx] + 1] == 1)
    fields = {}
    for key, kind, count in slots:
        if kind == 'string':
            fields[key] = [''] * n
        else:
            fields[key] = np.zeros((n,) if count == 1 else (n, count), dtype=kind)
    keys = _string_keys(slots)

    def fill(rows, known):
        """Decode ``rows`` (message indices) whose first ``len(known)`` strings have lengths ``known``."""
        if len(known) < len(keys):
            # the next string's length: after the slots up to it, at the layout's offset
            dt = dtype(slots[:_slot_index(slots, keys[len(known)]) + 1], (*known, 0))
            at = dt.fields[f'{keys[len(known)]}.length'][1]
            inside = lengths[rows] >= at + 4
            ok[rows[~inside]] = False
            rows = rows[inside]
            size = _gather(flat, starts[rows] + at, 4).view('<u4').ravel().astype(np.int64)
            ok[rows[size == 0]] = False
            rows, size = rows[size > 0], size[size > 0]
            for s in np.unique(size).tolist():
                fill(rows[size == s], (*known, s - 1))
            return
        dt = dtype(slots, tuple(known))
        exact = lengths[rows] == dt.itemsize
        ok[rows[~exact]] = False
        rows = rows[exact]
        if not len(rows):
            return
        rec = _gather(flat, starts[rows], dt.itemsize).view(dt).ravel()
        for key, kind, _ in slots:
            if kind != 'string':
                fields[key][rows] = rec[key]
                continue
            nul = rec[f'{key}.length'] - 1
            texts = rec[key].tolist()
            for i, text, at in zip(rows.tolist(), texts, nul.tolist()):
                try:
                    fields[key][i] = text.decode()
                except UnicodeDecodeError:
                    ok[i] = False
                if len(text) != at:      # a NUL inside, or none where its length says
                    ok[i] = False
            raw_nul = _gather(flat, starts[rows] + dt.fields[key][1] + nul, 1).ravel()
            ok[rows[raw_nul != 0]] = False

    rows = np.flatnonzero(ok)
    frame = _gather(flat, starts[rows] + 12, 4).view('<u4').ravel().astype(np.int64)
    ok[rows[frame == 0]] = False
    rows, frame = rows[frame > 0], frame[frame > 0]
    for s in np.unique(frame).tolist():
        fill(rows[frame == s], (s - 1,))
    return fields, ok


def views(type_name: str, fields: dict, rows) -> list:
    """The decoded messages ``rows`` (indices into :func:`decode`'s ``fields``) as objects with the message's
    attributes (``msg.header.stamp.sec``, ``msg.twist.angular.z``, ``msg.linear_acceleration_covariance[0]``):
    what code that reads a message by attribute takes. A Vector3 has x, y, z; a quaternion x, y, z, w; an array
    is a NumPy row."""
    rows = np.asarray(rows, dtype=np.int64)
    tree = {}
    for key, kind, count in LAYOUTS[type_name]:
        v = fields[key]
        if kind == 'string':
            col = [v[i] for i in rows.tolist()]
        elif count == 1:
            col = v[rows].tolist()
        elif key in VECTORS:
            col = [types.SimpleNamespace(x=x, y=y, z=z) for x, y, z in v[rows].tolist()]
        elif count == 4:
            col = [types.SimpleNamespace(x=x, y=y, z=z, w=w) for x, y, z, w in v[rows].tolist()]
        else:
            col = list(v[rows])
        *parents, name = key.split('.')
        node = tree
        for parent in parents:
            node = node.setdefault(parent, {})
        node[name] = col

    def build(node) -> list:         # one object per message for this level, from its children's columns
        names = list(node)
        columns = [build(child) if isinstance(child, dict) else child for child in node.values()]
        return [types.SimpleNamespace(**dict(zip(names, values))) for values in zip(*columns)]

    return build(tree) if len(rows) else []


def _slot_index(slots, key) -> int:
    return next(i for i, s in enumerate(slots) if s[0] == key)


def _gather(flat: np.ndarray, starts: np.ndarray, size: int) -> np.ndarray:
    """(len(starts), size) uint8: the ``size`` bytes at each of ``starts`` of ``flat``, contiguous."""
    return np.ascontiguousarray(flat[starts[:, None] + np.arange(size)])


def imu_runs(stamps_ns, frame_id: bytes, angular_velocity, angular_velocity_covariance, linear_acceleration,
             linear_acceleration_covariance, orientation_covariance) -> list:
    """sensor_msgs/msg/Imu messages at ``stamps_ns`` (n,) [ns] (:func:`encode`'s runs: one, the layout being
    fixed by the frame id), the default (unit) orientation; every other argument (n, 3) / (n, 9) or one value
    for all."""
    values = {**stamp_values(stamps_ns), 'header.frame_id': frame_id, 'orientation': ORIENTATION,
              'orientation_covariance': orientation_covariance, 'angular_velocity': angular_velocity,
              'angular_velocity_covariance': angular_velocity_covariance, 'linear_acceleration': linear_acceleration,
              'linear_acceleration_covariance': linear_acceleration_covariance}
    return encode(LAYOUTS['sensor_msgs/msg/Imu'], len(values['header.stamp.sec']), values)


def vector3_stamped_runs(stamps_ns, frame_id: bytes, vectors) -> list:
    """geometry_msgs/msg/Vector3Stamped messages at ``stamps_ns`` (n,) [ns], ``vectors`` (n, 3)."""
    values = {**stamp_values(stamps_ns), 'header.frame_id': frame_id, 'vector': vectors}
    return encode(LAYOUTS['geometry_msgs/msg/Vector3Stamped'], len(values['header.stamp.sec']), values)


def ring_state_runs(stamps_ns, frame_id: bytes, blocks) -> list:
    """ringgyro_msgs/msg/RingState messages at ``stamps_ns`` (n,) [ns], the rings' samples ``blocks``
    (:class:`ringgyro_ros.physics.samples.SampleBlock`, n samples each), every output field of
    :data:`ringgyro_ros.physics.samples.FIELDS` from :meth:`SampleBlock.values`."""
    values = {**stamp_values(stamps_ns), 'header.frame_id': frame_id, 'rings': len(blocks)}
    for i, b in enumerate(blocks):
        for f in FIELDS:
            v = b.values(f.name)
            if f.msg_type == 'string':
                encoded = {text: text.encode() for text in set(v)}
                v = next(iter(encoded.values())) if len(encoded) == 1 else [encoded[text] for text in v]
            values[f'rings.{i}.{f.name}'] = v
    return encode(ring_state_slots(len(blocks)), len(values['header.stamp.sec']), values)


# ---- one message at a time (the Monte Carlo's Imu bags, and tests) -----------------------------------------

def imu(stamp_ns: int, frame_id: bytes, orientation_covariance, angular_velocity, angular_velocity_covariance,
        linear_acceleration, linear_acceleration_covariance) -> bytes:
    """One sensor_msgs/msg/Imu with the default (unit) orientation quaternion."""
    values = {**stamp_values([stamp_ns]), 'header.frame_id': frame_id, 'orientation': ORIENTATION,
              'orientation_covariance': orientation_covariance, 'angular_velocity': angular_velocity,
              'angular_velocity_covariance': angular_velocity_covariance, 'linear_acceleration': linear_acceleration,
              'linear_acceleration_covariance': linear_acceleration_covariance}
    return messages_bytes(encode(LAYOUTS['sensor_msgs/msg/Imu'], 1, values))[0]


def vector3_stamped(stamp_ns: int, frame_id: bytes, vector) -> bytes:
    """One geometry_msgs/msg/Vector3Stamped: ``vector`` three floats (x, y, z)."""
    values = {**stamp_values([stamp_ns]), 'header.frame_id': frame_id, 'vector': vector}
    return messages_bytes(encode(LAYOUTS['geometry_msgs/msg/Vector3Stamped'], 1, values))[0]
