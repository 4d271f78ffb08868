"""The bag converter's CDR encoders against rclpy: the same length as serialize_message and
the same message when rclpy deserialises them (rclpy leaves its padding bytes uninitialised,
so its own output is not byte-reproducible; ours pads with zeros)."""
import numpy as np
from geometry_msgs.msg import Vector3
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu

from ringgyro_msgs.msg import RingSample, RingState
from ringgyro_ros.bag import cdr
from ringgyro_ros.formats.messages import time_msg


def test_imu_bytes_equal_rclpy():
    rng = np.random.default_rng(1)
    for frame in ('', 'a', 'imu_link', 'abc', 'x' * 13):
        stamp = int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 10**9))
        vals = rng.standard_normal(33).tolist()
        m = Imu()
        m.header.stamp = time_msg(stamp)
        m.header.frame_id = frame
        m.orientation_covariance = vals[0:9]
        m.angular_velocity = Vector3(x=vals[9], y=vals[10], z=vals[11])
        m.angular_velocity_covariance = vals[12:21]
        m.linear_acceleration = Vector3(x=vals[21], y=vals[22], z=vals[23])
        m.linear_acceleration_covariance = vals[24:33]
        ours = cdr.imu(stamp, frame.encode(), vals[0:9], vals[9:12], vals[12:21], vals[21:24], vals[24:33])
        assert len(ours) == len(serialize_message(m)), frame
        assert deserialize_message(ours, Imu) == m, frame


def test_ring_state_bytes_equal_rclpy():
    rng = np.random.default_rng(2)
    for n_rings, frame in ((0, 'f'), (1, 'imu_link'), (3, 'ab'), (2, '')):
        stamp = int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 10**9))
        m = RingState()
        m.header.stamp = time_msg(stamp)
        m.header.frame_id = frame
        rings = []
        for k in range(n_rings):
            v = rng.standard_normal(21).tolist()
            locked = bool(k % 2)
            axis = 'xyz'[k]
            status = int(rng.integers(0, 5))
            text = 'msg' * k + ('!' if k == 2 else '')
            m.rings.append(RingSample(
                axis=axis, sensitive_axis=Vector3(x=v[0], y=v[1], z=v[2]), a_m=v[3], a_dot_m_s=v[4], b_m=v[5],
                b_dot_m_s=v[6], drive_amplitude_m=v[7], drive_phase_rad=v[8], sense_in_phase_m=v[9],
                sense_quadrature_m=v[10], true_rate_rad_s=v[11], estimated_rate_rad_s=v[12],
                drive_frequency_hz=v[13], min_gap_m=v[14], quadrature_rate_rad_s=v[15], drive_v_ac_v=v[16],
                drive_locked=locked, status=status, status_message=text, pattern_angle_rad=v[18],
                pattern_energy_m2=v[19], pattern_quadrature_m2=v[20], sample_time_s=v[17]))
            # the fields in .msg order
            rings.append([axis.encode(), *v[:17], locked, status, text.encode(), *v[18:21], v[17]])
        ours = cdr.ring_state(stamp, frame.encode(), rings)
        assert len(ours) == len(serialize_message(m)), (n_rings, frame)
        assert deserialize_message(ours, RingState) == m, (n_rings, frame)


def test_vector3_stamped_bytes_equal_rclpy():
    from geometry_msgs.msg import Vector3Stamped

    rng = np.random.default_rng(3)
    for frame in ('', 'a', 'imu_link', 'abc', 'x' * 13):
        stamp = int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 10**9))
        v = rng.standard_normal(3).tolist()
        m = Vector3Stamped()
        m.header.stamp = time_msg(stamp)
        m.header.frame_id = frame
        m.vector = Vector3(x=v[0], y=v[1], z=v[2])
        ours = cdr.vector3_stamped(stamp, frame.encode(), v)
        assert len(ours) == len(serialize_message(m)), frame
        assert deserialize_message(ours, Vector3Stamped) == m, frame
