"""CDR (XCDR1, little endian) encoders for the messages the bag writers write (Imu, RingState, and the
truth topic's geometry_msgs/Vector3Stamped).

``rclpy.serialization.serialize_message`` on a message built from Python classes costs about
85 us per Imu + RingState pair, which made the conversion of long recordings slow; these
encoders pack the same bytes with ``struct`` directly (test/bag/test_cdr.py holds them byte
for byte against rclpy for every field). Layouts: sensor_msgs/msg/Imu and
ringgyro_msgs/msg/RingState (Header, RingSample[]), alignment relative to the payload after
the 4-byte encapsulation header, as rmw's CDR.
"""
from __future__ import annotations

import functools
import struct

from ..physics.samples import FIELDS

ENCAPSULATION = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_IMU_BODY = struct.Struct('<37d')          # quaternion 4, cov 9, vector 3, cov 9, vector 3, cov 9
_VECTOR3 = struct.Struct('<3d')
_ORIENTATION = (0.0, 0.0, 0.0, 1.0)        # geometry_msgs/Quaternion's default (no orientation)


def _string(buf: bytearray, text: bytes) -> None:
    pad = -(len(buf) - 4) % 4
    if pad:
        buf += b'\x00' * pad
    buf += _U32.pack(len(text) + 1)
    buf += text
    buf += b'\x00'


def _align(buf: bytearray, n: int) -> None:
    pad = -(len(buf) - 4) % n
    if pad:
        buf += b'\x00' * pad


def _header(buf: bytearray, stamp_ns: int, frame_id: bytes) -> None:
    buf += _STAMP.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
    _string(buf, frame_id)


def imu(stamp_ns: int, frame_id: bytes, orientation_covariance, angular_velocity, angular_velocity_covariance,
        linear_acceleration, linear_acceleration_covariance) -> bytes:
    """sensor_msgs/msg/Imu with the default (unit) orientation quaternion."""
    buf = bytearray(ENCAPSULATION)
    _header(buf, stamp_ns, frame_id)
    _align(buf, 8)
    buf += _IMU_BODY.pack(*_ORIENTATION, *orientation_covariance, *angular_velocity, *angular_velocity_covariance,
                          *linear_acceleration, *linear_acceleration_covariance)
    return bytes(buf)


def vector3_stamped(stamp_ns: int, frame_id: bytes, vector) -> bytes:
    """geometry_msgs/msg/Vector3Stamped: ``vector`` three floats (x, y, z)."""
    buf = bytearray(ENCAPSULATION)
    _header(buf, stamp_ns, frame_id)
    _align(buf, 8)
    buf += _VECTOR3.pack(*vector)
    return bytes(buf)


def _ring_sample_layout():
    """RingSample's CDR layout from the output fields (:data:`ringgyro_ros.physics.samples.FIELDS`): runs
    of consecutive float64 values (a Vector3 is three) packed by one Struct, the other fields one by one."""
    layout = []
    for f in FIELDS:
        width = _DOUBLES.get(f.msg_type)
        if width is not None:
            if layout and layout[-1][0] == 'doubles':
                layout[-1][1] += width
            else:
                layout.append(['doubles', width])
        else:
            layout.append([f.msg_type, 1])
    return [(kind, struct.Struct(f'<{count}d') if kind == 'doubles' else None, count) for kind, count in layout]


_DOUBLES = {'float64': 1, 'geometry_msgs/Vector3': 3}
RING_SAMPLE_LAYOUT = _ring_sample_layout()


def ring_state(stamp_ns: int, frame_id: bytes, rings) -> bytes:
    """ringgyro_msgs/msg/RingState; ``rings`` yields each ring's values in the order of the output fields
    (:data:`ringgyro_ros.physics.samples.FIELDS`): strings as bytes, a Vector3 as three floats, bools and
    uint8 as ints. The whole message is one Struct (:func:`_ring_state_struct`) per frame id and string
    lengths, so that a message costs one pack."""
    args = [stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000, len(frame_id) + 1, frame_id]
    lengths = []
    rings = list(rings)
    args.append(len(rings))
    for values in rings:
        k = 0
        for kind, _, count in RING_SAMPLE_LAYOUT:
            if kind == 'doubles':
                args.extend(values[k:k + count])
            elif kind == 'string':
                text = values[k]
                lengths.append(len(text))
                args.append(len(text) + 1)
                args.append(text)
            else:   # bool, uint8
                args.append(int(values[k]))
            k += count
    return _ring_state_struct(len(frame_id), len(rings), tuple(lengths)).pack(*args)


@functools.lru_cache(maxsize=1024)
def _ring_state_struct(frame_len: int, n_rings: int, string_lengths: tuple) -> struct.Struct:
    """The Struct of a RingState whose frame id has ``frame_len`` bytes and whose strings (ring by ring, in
    field order) have ``string_lengths`` bytes: the encapsulation header as a constant, CDR's alignment
    (relative to the payload after it) as pad bytes, each string as its length and its bytes with the NUL."""
    fmt = ['<']
    offset = 0

    def pad(n):
        nonlocal offset
        p = -offset % n
        if p:
            fmt.append(f'{p}x')
            offset += p

    def string(n):
        nonlocal offset
        pad(4)
        fmt.append(f'I{n + 1}s')
        offset += 4 + n + 1

    fmt.append('iI')
    offset += 8
    string(frame_len)
    pad(4)
    fmt.append('I')
    offset += 4
    lengths = iter(string_lengths)
    for _ in range(n_rings):
        for kind, _, count in RING_SAMPLE_LAYOUT:
            if kind == 'doubles':
                pad(8)
                fmt.append(f'{count}d')
                offset += 8 * count
            elif kind == 'string':
                string(next(lengths))
            else:
                fmt.append('B')
                offset += 1
    return _Prefixed(''.join(fmt))


class _Prefixed(struct.Struct):
    """A Struct whose packed bytes follow the encapsulation header."""

    def pack(self, *args) -> bytes:
        return ENCAPSULATION + super().pack(*args)
