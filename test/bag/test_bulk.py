"""The bag path in bulk against the generic one: ``ringgyro_bag convert`` with its NumPy decoder
(:func:`ringgyro_ros.formats.cdr.decode`) and encoders and the batched writer
(:meth:`ringgyro_ros.bag.bagio.AtomicBagWriter.write_interleaved`), against the same conversion with every
input message deserialized by rclpy and every output message built by the object path
(``formats/messages.py``'s ``imu_message`` / ``ring_state_message``), serialized by rclpy, its padding
normalised by rosbags' serializer, and written one message at a time by rosbags' ``Writer.write``. The two
bags hold the same messages, byte for byte, in the same order; for mcap the storage files are byte-identical.
Every input type the converter takes (each rate type, an acceleration topic of each type, a temperature
topic), both storages."""
import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, Vector3Stamped
from sensor_msgs.msg import Temperature

from conftest import require

require('rosbags', 'pip install rosbags==0.11.9; scripts/setup installs it')
from bagtools import T0_NS, stamped, write_bag, write_streams  # noqa: E402

from ringgyro_ros import parameters as cfg  # noqa: E402
from ringgyro_ros.bag import bagio, convert  # noqa: E402
from ringgyro_ros.formats import messages  # noqa: E402
from ringgyro_ros.physics.samples import SensorSample  # noqa: E402


def generic_decoded(reader, connections, in_path):
    """The converter's input, every message deserialized by rclpy."""
    for conn, bag_ns, raw in bagio.iter_messages(reader, connections, in_path):
        msg = messages.decode(raw, messages.MESSAGE_CLASSES[conn.msgtype])
        assert msg is not None
        yield conn, bag_ns, raw, msg


def generic_write_blocks(self, times, blocks, truth_rad_s=None):
    """BagOutput.write_blocks by the object path, one message at a time."""
    from rclpy.serialization import serialize_message

    store = self.writer.store
    frame = self.frame.decode()
    rings = list(zip(*[b.ring_samples() for b in blocks]))
    variance = self.variance()

    def normalised(msg, type_name):    # rclpy leaves its padding bytes uninitialised; rosbags zeroes them
        return store.serialize_cdr(store.deserialize_cdr(serialize_message(msg), type_name), type_name)

    stamps = self.stamps_ns(times).tolist()
    instants = self.stamps_ns(blocks[0].t_s).tolist()

    def write(topic, type_name, stamp, msg):      # rosbags' own writer, one message at a time
        self.writer.writer.write(self.writer.connection(topic, type_name), stamp, normalised(msg, type_name))

    for i, t in enumerate(times.tolist()):
        stamp = stamps[i]
        sample = SensorSample(t, list(rings[i]))
        accel = self.acceleration_at(stamp, stamp) if self.acceleration_at is not None else None
        write(convert.IMU_TOPIC, messages.IMU_TYPE, stamp, messages.imu_message(stamp, frame, sample, variance, accel))
        write(convert.RING_STATE_TOPIC, messages.RING_STATE_TYPE, stamp,
              messages.ring_state_message(stamp, frame, sample))
        if self.truth_topic is not None:
            msg = stamped(Vector3Stamped(), instants[i])
            msg.header.frame_id = frame
            msg.vector.x, msg.vector.y, msg.vector.z = map(float, truth_rad_s[i])
            write(self.truth_topic, convert.TRUTH_TYPE, instants[i], msg)
        self.summary.samples_out += 1
    for b in blocks:
        self.summary.worst_status = max(self.summary.worst_status, int(b.status.max()))


def raw_messages(path):
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        return [(conn.topic, t, bytes(raw)) for conn, t, raw in reader.messages()]


def aux_bag(path, storage, accel_type):
    """A Vector3Stamped rate at 100 Hz with a temperature topic (10 Hz) and a specific force of
    ``accel_type`` (50 Hz) beside it."""
    rates, temps, forces = [], [], []
    for k in range(250):
        t_ns = T0_NS + k * 10_000_000
        m = stamped(Vector3Stamped(), t_ns)
        m.vector.z = 0.3 + 0.1 * np.sin(k / 20.0)
        rates.append((t_ns, m))
        if k % 10 == 0:
            temp = stamped(Temperature(), t_ns)
            temp.temperature = 25.0 + 0.5 * k / 10
            temps.append((t_ns + 1_000, temp))
        if k % 2 == 0:
            if accel_type == 'accel_stamped':
                f = stamped(AccelStamped(), t_ns)
                vector = f.accel.linear
            else:
                f = stamped(Vector3Stamped(), t_ns)
                vector = f.vector
            vector.x, vector.z = 0.01 * k, 9.80665
            forces.append((t_ns + 2_000, f))
    force_type = messages.ACCELERATION_MESSAGES[accel_type][0]
    write_streams(path, {'/body_rate': ('geometry_msgs/msg/Vector3Stamped', rates),
                         '/temperature': ('sensor_msgs/msg/Temperature', temps),
                         '/force': (force_type, forces)}, storage)


CASES = [('vector3_stamped', {}), ('twist_stamped', {}), ('imu', {'truth_topic': '/imu/truth'}), ('odometry', {}),
         ('aux:accel_stamped', {'input_topics': {'temperature': '/temperature', 'force': '/force'}}),
         ('aux:vector3_stamped', {'input_topics': {'temperature': '/temperature', 'force': '/force'},
                                  'truth_topic': 'truth'})]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize(('kind', 'options'), CASES, ids=[c[0] for c in CASES])
def test_the_bulk_path_writes_the_generic_paths_bytes(tmp_path, monkeypatch, kind, options, storage):
    if kind.startswith('aux:'):
        aux_bag(tmp_path / 'in', storage, kind[4:])
    else:
        write_bag(tmp_path / 'in', kind, storage, duration_s=2.5, accel=lambda t: (0.1 * t, 0.0, 9.81))
    values = cfg.resolve({'axes': ['x', 'y', 'z'], 'fidelity': 'envelope', 'noise.seed': 7,
                          'input.pass_linear_acceleration': kind == 'imu'})
    for d in ('bulk', 'generic'):
        (tmp_path / d).mkdir()
    with monkeypatch.context() as m:      # every input message decoded in bulk: none left to rclpy
        m.setattr(convert.messages, 'decode', lambda raw, cls: pytest.fail(f'a {cls.__name__} left to rclpy'))
        bulk = convert.convert(tmp_path / 'in', tmp_path / 'bulk' / 'out', '/body_rate', values, **options)
    with monkeypatch.context() as m:
        m.setattr(convert, '_decoded', generic_decoded)
        m.setattr(convert.BagOutput, 'write_blocks', generic_write_blocks)
        generic = convert.convert(tmp_path / 'in', tmp_path / 'generic' / 'out', '/body_rate', values, **options)
    assert bulk.samples_out == generic.samples_out == 498      # 200 Hz over the 2.49 s recorded
    assert (bulk.messages_in, bulk.inputs_in, bulk.inputs_refused) == (
        generic.messages_in, generic.inputs_in, generic.inputs_refused)
    ours, theirs = raw_messages(tmp_path / 'bulk' / 'out'), raw_messages(tmp_path / 'generic' / 'out')
    assert len(ours) == len(theirs) == 498 * (3 if 'truth_topic' in options else 2)
    for k, (a, b) in enumerate(zip(ours, theirs)):
        assert a == b, k
    if storage == 'mcap':
        assert (tmp_path / 'bulk' / 'out' / 'out.mcap').read_bytes() == (
            tmp_path / 'generic' / 'out' / 'out.mcap').read_bytes()
