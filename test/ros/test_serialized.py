"""The node's serialized messages: what ``ringgyro_node`` publishes each tick as CDR bytes
(``formats/messages.py``'s ``imu_runs`` / ``ring_state_runs``, one vectorised pass) deserializes with
rclpy's own ``deserialize_message`` to exactly the message the object path (``imu_message`` /
``ring_state_message``) builds for the same sample, compared field by field, for every ring status (and so
every stopped and measured axis), with and without a variance, with and without an acceleration passed
through, on samples a real sensor produced and on samples of every status and message kind."""
import dataclasses

import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from ringgyro_ros import parameters as cfg
from ringgyro_ros.formats import cdr, messages
from ringgyro_ros.physics.samples import FIELDS, Message, SampleBlock, Status
from ringgyro_ros.physics.sensor import GyroSensor, sensor_samples
from ringgyro_ros.physics.settings import AXES

STAMP0_NS = 1_700_000_000_123_456_789


def flat_fields(msg):
    """Every leaf field of a ROS message: {dotted path: value} (arrays and sequences element by element)."""
    out = {}

    def walk(value, path):
        if hasattr(value, 'get_fields_and_field_types'):
            for name in value.get_fields_and_field_types():
                walk(getattr(value, name), f'{path}.{name}' if path else name)
        elif isinstance(value, (list, tuple, np.ndarray)):
            out[f'{path}.len'] = len(value)
            for i, v in enumerate(value):
                walk(v.item() if isinstance(v, np.generic) else v, f'{path}[{i}]')
        else:
            out[path] = value

    walk(msg, '')
    return out


def assert_same(got, want):
    a, b = flat_fields(got), flat_fields(want)
    assert a.keys() == b.keys()
    for key in a:
        same = a[key] == b[key] or (isinstance(a[key], float) and np.isnan(a[key]) and np.isnan(b[key]))
        assert same, (key, a[key], b[key])
        assert type(a[key]) is type(b[key]), key


def random_block(rng, axis, n):
    """n samples on ``axis`` of every status and message kind, random values in every other array (whatever
    fields SampleBlock has)."""
    values = {}
    for f in dataclasses.fields(SampleBlock):
        values[f.name] = {
            'axis': lambda: axis, 'axis_vector': lambda: np.array(AXES[axis], dtype=float),
            'x': lambda: rng.standard_normal((n, 4)) * 1e-6, 'status': lambda: np.arange(n) % len(Status),
            'kind': lambda: rng.permutation(np.arange(n) % len(Message)),
            'messages': lambda: {m: f'{m.name.lower()} {{amp:.3g}} m' if m == Message.DRIVE_OFF else
                                 ('' if m == Message.NONE else m.name.lower() * (1 + m % 3)) for m in Message},
            'drive_locked': lambda: rng.random(n) < 0.5,
        }.get(f.name, lambda: rng.standard_normal(n))()
    return SampleBlock(**values)


def check(times, blocks, variance, accels):
    stamps = STAMP0_NS + np.rint(np.asarray(times) * 1e9).astype(np.int64)
    imu = cdr.messages_bytes(messages.imu_runs(stamps, b'imu_link', blocks, variance, accels))
    state = cdr.messages_bytes(messages.ring_state_runs(stamps, b'imu_link', blocks))
    samples = sensor_samples(times, blocks)
    assert len(imu) == len(state) == len(samples) == len(times)
    for i, sample in enumerate(samples):
        accel = accels[i] if accels is not None else None
        want = messages.imu_message(int(stamps[i]), 'imu_link', sample, variance, accel)
        assert_same(deserialize_message(imu[i], type(want)), want)
        want = messages.ring_state_message(int(stamps[i]), 'imu_link', sample)
        assert_same(deserialize_message(state[i], type(want)), want)


@pytest.mark.parametrize('variance', [0.0, 2.5e-7])
@pytest.mark.parametrize('axes', [('x', 'y', 'z'), ('z',), ('y', 'y'), ()])
@pytest.mark.parametrize('with_accel', [False, True])
def test_serialized_messages_are_the_object_paths_for_every_status(axes, variance, with_accel):
    rng = np.random.default_rng(len(axes) + int(with_accel))
    n = 4 * len(Status) * len(Message)
    blocks = [random_block(rng, axis, n) for axis in axes]
    for k, b in enumerate(blocks):       # every pair of statuses on two rings
        b.status[:] = (np.arange(n) // len(Status) ** k) % len(Status)
    times = np.arange(1, n + 1) * 1e-3
    accels = None
    if with_accel:
        accels = [None if i % 3 == 0 else (rng.standard_normal(3).tolist(), np.abs(rng.standard_normal(9)).tolist())
                  for i in range(n)]
    check(times, blocks, variance, accels)


def test_a_real_sensors_tick_serializes_to_the_object_paths_messages():
    """The samples of a sensor started off its operating point (settling, drive-off messages with their
    amplitude formatted in), three envelope rings, noise on, 5 ms of samples at a time as the node ticks."""
    config = cfg.sensor_config(cfg.resolve({'axes': ['x', 'y', 'z'], 'fidelity': 'envelope', 'noise.seed': 3,
                                            'output_rate_hz': 1000.0}))
    sensor = GyroSensor(config, (0.1, -0.2, 0.3))
    for k in range(1, 40):
        times, blocks = sensor.advance_blocks(k * 0.005, (0.1, -0.2, 0.3))
        check(times, blocks, sensor.rate_variance(), None)
    assert any(f.name == 'status_message' for f in FIELDS)
