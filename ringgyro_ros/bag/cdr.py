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
    uint8 as ints."""
    buf = bytearray(ENCAPSULATION)
    _header(buf, stamp_ns, frame_id)
    rings = list(rings)
    _align(buf, 4)
    buf += _U32.pack(len(rings))
    for values in rings:
        k = 0
        for kind, packer, count in RING_SAMPLE_LAYOUT:
            if kind == 'doubles':
                _align(buf, 8)
                buf += packer.pack(*values[k:k + count])
            elif kind == 'string':
                _string(buf, values[k])
            else:   # bool, uint8
                buf.append(int(values[k]))
            k += count
    return bytes(buf)
