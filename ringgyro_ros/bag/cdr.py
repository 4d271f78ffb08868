"""CDR (XCDR1, little endian) encoders for the two messages the bag converter writes.

``rclpy.serialization.serialize_message`` on a message built from Python classes costs about
85 us per Imu + RingState pair, which made the conversion of long recordings slow; these
encoders pack the same bytes with ``struct`` directly (test/bag/test_cdr.py holds them byte
for byte against rclpy for every field). Layouts: sensor_msgs/msg/Imu and
ringgyro_msgs/msg/RingState (Header, RingSample[]), alignment relative to the payload after
the 4-byte encapsulation header, as rmw's CDR.
"""
from __future__ import annotations

import struct

ENCAPSULATION = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_IMU_BODY = struct.Struct('<37d')          # quaternion 4, cov 9, vector 3, cov 9, vector 3, cov 9
_RING_DOUBLES = struct.Struct('<17d')      # sensitive_axis 3 + 14 float64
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


def ring_state(stamp_ns: int, frame_id: bytes, rings) -> bytes:
    """ringgyro_msgs/msg/RingState; ``rings`` yields (axis bytes, 17 floats, locked, status, message
    bytes): the floats are sensitive_axis (3), a_m, a_dot_m_s, b_m, b_dot_m_s, drive_amplitude_m,
    drive_phase_rad, sense_in_phase_m, sense_quadrature_m, true_rate_rad_s,
    estimated_rate_rad_s, drive_frequency_hz, min_gap_m, quadrature_rate_rad_s, drive_v_ac_v
    (the .msg order), then drive_locked (bool)."""
    buf = bytearray(ENCAPSULATION)
    _header(buf, stamp_ns, frame_id)
    rings = list(rings)
    _align(buf, 4)
    buf += _U32.pack(len(rings))
    for axis, doubles, locked, status, message in rings:
        _string(buf, axis)
        _align(buf, 8)
        buf += _RING_DOUBLES.pack(*doubles)
        buf.append(1 if locked else 0)
        buf.append(status)
        _string(buf, message)
    return bytes(buf)
