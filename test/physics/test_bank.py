"""The batched kernel path: N rings in one call compute for each ring what one ring alone does.

Each ring carries its own parameters, drive point, loops and noise streams; a bank of three rings
advanced together must give, sample by sample and bit for bit, what three banks of one ring give
(the same seed: every ring's streams depend on the seed and its axis only)."""
import dataclasses

import numpy as np
import pytest

from ringgyro_ros.config import resolve, sensor_config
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
