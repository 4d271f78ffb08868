"""The batched kernel path: N rings in one call compute for each ring what one ring alone does.

Each ring carries its own parameters, drive point, loops and noise streams; a bank of three rings
advanced together must give, sample by sample and bit for bit, what three banks of one ring give
(the same seed: every ring's streams depend on the seed and its axis only)."""
import dataclasses

import numpy as np
import pytest

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.profiles import parse_profile
from ringgyro_ros.physics.sensor import GyroSensor

FIELDS = ('estimated_rate_rad_s', 'quadrature_rate_rad_s', 'drive_amplitude_m', 'sense_in_phase_m', 'x',
          'drive_frequency_hz', 'drive_v_ac_v', 'status')


def run(config, profile, duration_s, chunk_s):
    sensor = GyroSensor(config, profile(0.0))
    out = {}
    t = 0.0
    while t < duration_s - 1e-12:
        t = min(t + chunk_s, duration_s)
        _, blocks = sensor.advance_blocks(t, profile(t), None, profile.at)
        for b in blocks:
            for name in FIELDS:
                out.setdefault((b.axis, name), []).append(np.asarray(getattr(b, name)))
    return {k: np.concatenate(v) for k, v in out.items()}


@pytest.mark.parametrize('fidelity, duration_s, chunk_s', [('carrier', 0.2, 0.05), ('envelope', 3.0, 1.0)])
def test_three_rings_together_equal_each_ring_alone(fidelity, duration_s, chunk_s):
    # a different ring per axis would need per-axis parameters (issue 15): here the axes differ by
    # their input (the demo profile moves all three) and their noise streams
    config = sensor_config(resolve({}, [('fidelity', fidelity), ('noise.seed', 11),
                                        ('noise.bias_instability_rad_s', 1e-4)]))
    profile = parse_profile('demo')
    together = run(config, profile, duration_s, chunk_s)
    for axis in config.axes:
        alone = run(dataclasses.replace(config, axes=(axis,)), profile, duration_s, chunk_s)
        for name in FIELDS:
            np.testing.assert_array_equal(together[(axis, name)], alone[(axis, name)], err_msg=f'{axis} {name}')


@pytest.mark.parametrize('fidelity, duration_s', [('carrier', 0.1), ('envelope', 2.0)])
def test_a_batch_of_different_rings_equals_each_ring_alone(fidelity, duration_s):
    """Monte Carlo's batch: each ring its own configuration (Q, mode split, temperature), axis and seed;
    together in one kernel call each computes what it computes alone, bit for bit."""
    from ringgyro_ros.physics.batch import RingBatch

    base = [('fidelity', fidelity), ('noise.bias_instability_rad_s', 1e-4)]
    variants = [[('ring.damping_ratio', 1e-4)],
                [('ring.damping_ratio', 1.3e-4), ('imperfection.frequency_split_hz', 0.2)],
                [('temperature.k', 320.0), ('imperfection.damping_split_per_s', 0.3)]]
    configs = [sensor_config(resolve({}, [*base, *v])) for v in variants]
    axes, seeds = ['z', 'x', 'z'], [5, 6, 7]
    profile = parse_profile('sine:0.3:1.0:0.1')

    def run_batch(cs, ax, sd):
        batch = RingBatch(cs, ax, sd, profile(0.0))
        _, blocks = batch.advance_blocks(duration_s, profile(duration_s), None, profile.at)
        return blocks

    together = run_batch(configs, axes, seeds)
    for i in range(3):
        alone = run_batch([configs[i]], [axes[i]], [seeds[i]])[0]
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(together[i], name), getattr(alone, name), err_msg=f'{i} {name}')
    # and they differ from each other as their configurations do
    assert not np.array_equal(together[0].estimated_rate_rad_s, together[2].estimated_rate_rad_s)


@pytest.mark.parametrize('threads', [2, 3, 8])
def test_threads_do_not_change_what_any_ring_computes(threads):
    """The envelope kernel's rings shared among threads: every ring bit for bit what one thread gives
    (seven rings of three configurations, noise on, through acquisition from rest)."""
    from ringgyro_ros.physics.batch import RingBatch

    base = [('fidelity', 'envelope'), ('noise.seed', 3), ('start.steady_state', False)]
    variants = [[], [('imperfection.frequency_split_hz', 0.2)], [('ring.damping_ratio', 1.3e-4)]]
    configs = [sensor_config(resolve({}, [*base, *variants[i % 3]])) for i in range(7)]
    axes, seeds = ['x', 'y', 'z', 'x', 'y', 'z', 'z'], [1, 2, 3, 4, 5, 6, 7]
    profile = parse_profile('demo')

    def run_batch(n_threads):
        batch = RingBatch(configs, axes, seeds, profile(0.0), threads=n_threads)
        out = []
        for t_end in (0.5, 1.0, 1.5):
            _, blocks = batch.advance_blocks(t_end, profile(t_end), None, profile.at)
            out.append([{name: np.asarray(getattr(b, name)) for name in FIELDS} for b in blocks])
        return out

    one, many = run_batch(1), run_batch(threads)
    for chunk_one, chunk_many in zip(one, many):
        for i, (a, b) in enumerate(zip(chunk_one, chunk_many)):
            for name in FIELDS:
                np.testing.assert_array_equal(b[name], a[name], err_msg=f'ring {i} {name}')


def test_threads_refused_out_of_range():
    from ringgyro_ros.errors import ConfigError
    from ringgyro_ros.physics.batch import RingBatch

    config = sensor_config(resolve({}, [('fidelity', 'envelope')]))
    for bad in (0, -1, 10_000, 1.5):
        with pytest.raises(ConfigError, match='threads'):
            RingBatch([config], ['z'], [1], threads=bad)
