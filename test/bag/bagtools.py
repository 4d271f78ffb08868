"""Writing test bags with rosbags (the way a user's recording would look)."""
import numpy as np
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from sensor_msgs.msg import Imu

from ringgyro_ros.bag.bagio import typestore

T0_NS = 1_700_000_000_000_000_000
TYPES = {
    'vector3_stamped': ('geometry_msgs/msg/Vector3Stamped', Vector3Stamped, lambda m: m.vector),
    'twist_stamped': ('geometry_msgs/msg/TwistStamped', TwistStamped, lambda m: m.twist.angular),
    'imu': ('sensor_msgs/msg/Imu', Imu, lambda m: m.angular_velocity),
    'odometry': ('nav_msgs/msg/Odometry', Odometry, lambda m: m.twist.twist.angular),
}


def slow_profile(t):
    """Body rate about z [rad/s]: slow enough for the 41 ms open-loop response."""
    return 0.5 + 0.2 * np.sin(2 * np.pi * 0.1 * t)


def write_bag(path, kind='vector3_stamped', storage='sqlite3', duration_s=3.0, rate_hz=100.0, topic='/body_rate',
              profile=slow_profile, zero_stamps=False, skip=None, accel=None):
    """A rosbag2 of body rates; ``skip(t)`` true drops a message (to make gaps); an Imu's
    linear_acceleration is ``accel(t)`` [m/s^2] (default: 9.81 along z)."""
    type_name, cls, field = TYPES[kind]
    ts = typestore()
    n = int(round(duration_s * rate_hz))
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage.upper())) as w:
        conn = w.add_connection(topic, type_name, typestore=ts)
        for k in range(n):
            t = k / rate_hz
            if skip is not None and skip(t):
                continue
            t_ns = T0_NS + round(t * 1e9)
            msg = cls()
            if not zero_stamps:
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
            field(msg).z = profile(t)
            if kind == 'imu':
                a = (0.0, 0.0, 9.81) if accel is None else accel(t)
                msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = map(float, a)
                msg.linear_acceleration_covariance[0] = 0.01
            w.write(conn, t_ns, serialize_message(msg))
    return n


def write_streams(path, streams, storage='sqlite3'):
    """A rosbag2 of several topics: ``streams`` {topic: (type name, [(bag time [ns], rclpy message)])}, written
    in bag-time order."""
    ts = typestore()
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage.upper())) as w:
        conns = {topic: w.add_connection(topic, type_name, typestore=ts) for topic, (type_name, _) in streams.items()}
        every = sorted(((t_ns, topic, msg) for topic, (_, msgs) in streams.items() for t_ns, msg in msgs),
                       key=lambda item: item[:2])
        for t_ns, topic, msg in every:
            w.write(conns[topic], t_ns, serialize_message(msg))


def stamped(msg, t_ns):
    """``msg`` with header.stamp = ``t_ns``."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    return msg


def read_bag(path):
    """{topic: [(bag_ns, message)]} deserialised by rosbags (independent of rclpy)."""
    from rosbags.rosbag2 import Reader
    ts = typestore()
    out = {}
    with Reader(path) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    return out


def stamp_ns(msg):
    """A message's header.stamp [ns]."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
