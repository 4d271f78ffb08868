"""The bulk CDR encoders and decoder (:mod:`ringgyro_ros.formats.cdr`) against the generic serializers: each
message encoded in bulk is byte for byte what rosbags' serializer writes for the message the object path
(``formats/messages.py``) builds, and rclpy deserialises it to exactly that message; each message decoded in
bulk has the fields rclpy's deserializer gives. (rclpy leaves its padding bytes uninitialised, so its own
bytes are compared through rosbags, which zeroes them.)"""
import dataclasses
import operator

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from conftest import require

require('rosbags', 'pip install rosbags==0.11.9; scripts/setup installs it')
from ringgyro_ros.bag import bagio  # noqa: E402
from ringgyro_ros.formats import cdr, messages  # noqa: E402
from ringgyro_ros.physics.samples import Message, SampleBlock, SensorSample, Status  # noqa: E402
from ringgyro_ros.physics.settings import AXES  # noqa: E402

STORE = None


def store():
    global STORE
    if STORE is None:
        STORE = bagio.typestore()
    return STORE


def generic(msg, type_name) -> bytes:
    """``msg`` (rclpy) serialized by rclpy, its padding zeroed by a round trip through rosbags."""
    ts = store()
    return bytes(ts.serialize_cdr(ts.deserialize_cdr(serialize_message(msg), type_name), type_name))


def random_block(rng, axis, n, texts):
    """A SampleBlock of ``n`` samples on ``axis``: every status and message kind, random values for every
    per-sample array (whatever fields SampleBlock has)."""
    values = {}
    for f in dataclasses.fields(SampleBlock):
        if f.name == 'axis':
            values[f.name] = axis
        elif f.name == 'axis_vector':
            values[f.name] = np.array(AXES[axis], dtype=float)
        elif f.name == 'x':
            values[f.name] = rng.standard_normal((n, 4)) * 1e-6
        elif f.name == 'status':
            values[f.name] = rng.integers(0, len(Status), n)
        elif f.name == 'kind':
            values[f.name] = rng.integers(0, len(Message), n)
        elif f.name == 'messages':
            values[f.name] = texts
        elif f.name == 'drive_locked':
            values[f.name] = rng.random(n) < 0.5
        else:
            values[f.name] = rng.standard_normal(n)
    return SampleBlock(**values)


TEXTS = {Message.NONE: '', Message.NO_STEP: 'a', Message.SETTLING: 'settling', Message.DRIVE_OFF: 'off {amp:.3g} m',
         Message.SATURATED: 'saturated: ±', Message.STOPPED: 'stopped', Message.UNLOCKED: 'unlocked!',
         Message.FORCER: 'forcer at limit'}


@pytest.mark.parametrize('axes', [(), ('z',), ('x', 'y', 'z'), ('z', 'z')])
@pytest.mark.parametrize('frame', ['', 'imu_link', 'abc'])
def test_ring_state_and_imu_in_bulk_are_the_object_paths_messages(axes, frame):
    rng = np.random.default_rng(len(axes) * 10 + len(frame))
    n = 60
    blocks = [random_block(rng, axis, n, TEXTS) for axis in axes]
    times = np.sort(rng.random(n)) * 100.0
    stamps = 1_700_000_000_000_000_000 + np.round(times * 1e9).astype(np.int64)
    for variance in (0.0, 2.5e-7):
        est = [b.estimated_rate_rad_s for b in blocks]
        status = [b.status for b in blocks]
        omega, cov = messages.imu_rate_arrays(list(axes), est, status, variance, n)
        accel = rng.standard_normal((n, 3))
        accel_cov = np.abs(rng.standard_normal((n, 9)))
        with_accel = rng.random(n) < 0.5
        accel_cov[~with_accel] = messages.ABSENT_COVARIANCE
        accel[~with_accel] = 0.0
        imu = cdr.messages_bytes(cdr.imu_runs(stamps, frame.encode(), omega, cov, accel, accel_cov,
                                              messages.ABSENT_COVARIANCE))
        state = cdr.messages_bytes(cdr.ring_state_runs(stamps, frame.encode(), blocks))
        rings = list(zip(*[b.ring_samples() for b in blocks])) if blocks else [()] * n
        for i in range(n):
            sample = SensorSample(float(times[i]), list(rings[i]))
            a = (accel[i].tolist(), accel_cov[i].tolist()) if with_accel[i] else None
            want = messages.imu_message(int(stamps[i]), frame, sample, variance, a)
            assert deserialize_message(imu[i], type(want)) == want, i
            assert imu[i] == generic(want, messages.IMU_TYPE), i
            want = messages.ring_state_message(int(stamps[i]), frame, sample)
            assert deserialize_message(state[i], type(want)) == want, i
            assert state[i] == generic(want, messages.RING_STATE_TYPE), i


def test_every_status_and_covariance_case_of_the_imu_rule():
    """imu_rate_arrays against the rule written out: a stopped ring or an axis without one reads 0 with
    UNMEASURED_VARIANCE, a measured axis the variance (0: unknown)."""
    stopped = {s for s in Status if s.stopped}
    for status_x in Status:
        for status_z in Status:
            for variance in (0.0, 1e-6):
                omega, cov = messages.imu_rate_arrays(['x', 'z'], [[0.25], [-0.5]], [[status_x], [status_z]],
                                                      variance)
                want_w = [0.0 if status_x in stopped else 0.25, 0.0, 0.0 if status_z in stopped else -0.5]
                want_c = [messages.UNMEASURED_VARIANCE if status_x in stopped else variance,
                          messages.UNMEASURED_VARIANCE,
                          messages.UNMEASURED_VARIANCE if status_z in stopped else variance]
                assert omega[0].tolist() == want_w
                assert cov[0].reshape(3, 3).tolist() == np.diag(want_c).tolist()


def test_vector3_stamped_in_bulk_is_the_generic_message():
    from geometry_msgs.msg import Vector3Stamped

    rng = np.random.default_rng(3)
    stamps = rng.integers(0, 2**62, 20)
    vectors = rng.standard_normal((20, 3))
    for frame in ('', 'a', 'imu_link', 'x' * 13):
        raws = cdr.messages_bytes(cdr.vector3_stamped_runs(stamps, frame.encode(), vectors))
        for i, raw in enumerate(raws):
            m = Vector3Stamped()
            m.header.stamp = messages.time_msg(int(stamps[i]))
            m.header.frame_id = frame
            m.vector.x, m.vector.y, m.vector.z = vectors[i].tolist()
            assert raw == generic(m, 'geometry_msgs/msg/Vector3Stamped')
            assert raw == cdr.vector3_stamped(int(stamps[i]), frame.encode(), vectors[i])


def _random_message(cls, type_name, rng, frame, child):
    msg = cls()
    msg.header.stamp = messages.time_msg(int(rng.integers(0, 2**62)))
    msg.header.frame_id = frame
    for key, kind, count in cdr.LAYOUTS[type_name][3:]:
        parent, _, name = key.rpartition('.')
        owner = operator.attrgetter(parent)(msg) if parent else msg
        if kind == 'string':
            setattr(owner, name, child)
        elif key in cdr.VECTORS or count == 4:
            for axis in 'xyzw'[:count]:
                setattr(getattr(owner, name), axis, float(rng.standard_normal()))
        elif count == 1:
            setattr(owner, name, float(rng.standard_normal()))
        else:
            setattr(owner, name, rng.standard_normal(count).tolist())
    return msg


@pytest.mark.parametrize('type_name', sorted(cdr.LAYOUTS))
def test_decoding_in_bulk_gives_rclpys_fields(type_name):
    """Frames and child frames of several lengths in one block; a truncated message, a big-endian one and
    one with trailing bytes are left to the generic deserializer (ok False)."""
    cls = messages.MESSAGE_CLASSES[type_name]
    rng = np.random.default_rng(len(type_name))
    msgs = [_random_message(cls, type_name, rng, frame, child)
            for frame in ('', 'a', 'imu_link', 'long_frame_name')
            for child in ('', 'b', 'base_link')
            for _ in range(3)]
    raws = [serialize_message(m) for m in msgs]
    bad = [raws[0][:-1], b'\x00\x00' + raws[1][2:], raws[2] + b'\x00' * 4]
    fields, ok = cdr.decode(type_name, raws + bad)
    assert ok.tolist() == [True] * len(raws) + [False] * 3
    views = cdr.views(type_name, fields, np.arange(len(raws)))
    for raw, view in zip(raws, views):
        want = deserialize_message(raw, cls)
        assert messages.stamp_ns(view) == messages.stamp_ns(want) and view.header.frame_id == want.header.frame_id
        for key, kind, count in cdr.LAYOUTS[type_name][3:]:
            got, exp = operator.attrgetter(key)(view), operator.attrgetter(key)(want)
            if kind == 'string' or count == 1:
                assert got == exp, key
            elif key in cdr.VECTORS or count == 4:
                assert [getattr(got, a) for a in 'xyzw'[:count]] == [getattr(exp, a) for a in 'xyzw'[:count]], key
            else:
                assert got.tolist() == list(exp), key
