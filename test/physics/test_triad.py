"""The triad (issue 15): each ring its own settings, misalignment and cross-axis sensitivity, per-axis
scale-factor error and the turn-on bias, against their defining figures.

- Per-axis settings: each ring shows the analytic quadrature of its own frequency split,
  Omega_q = (n/2) 2 pi Df sin(2n theta) (docs/model.md section 10).
- Misalignment: measured = (1 + s) (I + M) omega, so a rate on x alone reads M[1][0] omega on y and
  M[2][0] omega on z (the configured cross-axis sensitivity).
- Turn-on bias: one draw per start from the seed's own stream, normal with the configured sigma.
"""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.readout import Readout
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor


def settled_outputs(overrides, omega=(0.0, 0.0, 0.0), fidelity='envelope', t_s=0.6):
    """(estimate, quadrature rate) per ring of the last sample after ``t_s`` at a constant rate."""
    config = sensor_config(resolve({}, [('fidelity', fidelity), ('noise.enabled', False), *overrides]))
    sensor = GyroSensor(config, omega)
    last = sensor.advance_to(t_s, omega)[-1]
    assert all(r.status == Status.OK for r in last.rings)
    return (np.array([r.estimated_rate_rad_s for r in last.rings]),
            np.array([r.quadrature_rate_rad_s for r in last.rings]), sensor)


def test_each_ring_has_its_own_frequency_split():
    splits = [0.0, 0.05, 0.1]
    est, quad, sensor = settled_outputs([*OPEN_LOOP, ('model.nonlinear', False),
                                         ('imperfection.frequency_split_hz', splits),
                                         ('imperfection.stiffness_axis_deg', 22.5)], t_s=0.8)
    expected = [2 / 2 * 2 * math.pi * s * math.sin(math.radians(2 * 2 * 22.5)) for s in splits]
    assert [d.config.imperfections.frequency_split_hz for d in sensor.designs] == splits
    np.testing.assert_allclose(-quad, expected, rtol=0.01, atol=1e-4)
    assert np.all(np.abs(est) < 1e-3 * max(expected))


def test_per_axis_values_reach_each_ring_and_a_scalar_all():
    config = sensor_config(resolve({}, [('ring.damping_ratio', [1e-4, 2e-4, 3e-4]),
                                        ('noise.bias_instability_rad_s', 1e-4)]))
    sensor = GyroSensor(config)
    assert [d.config.ring.damping_ratio for d in sensor.designs] == [1e-4, 2e-4, 3e-4]
    assert [d.config.noise.bias_instability_rad_s for d in sensor.designs] == [1e-4] * 3
    q = [1 / (2 * d.zeta_eff) for d in sensor.designs]
    np.testing.assert_allclose(q, [5000, 2500, 5000 / 3], rtol=1e-3)


@pytest.mark.parametrize('value, reason', [
    ([0.0, 0.1], 'list of three'),
    ([0.0, 0.1, -1.0], r'frequency_split_hz\[z\]'),
    (['a', 0.0, 0.0], 'number'),
])
def test_bad_per_axis_values_refused(value, reason):
    with pytest.raises(ConfigError, match=reason):
        resolve({}, [('imperfection.frequency_split_hz', value)])


def test_a_per_axis_value_that_breaks_one_ring_names_it():
    with pytest.raises(ConfigError, match='the y ring'):
        sensor_config(resolve({}, [('imperfection.damping_split_per_s', [0.0, 1e4, 0.0])]))


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_rate_on_x_alone_gives_the_configured_cross_axis_outputs(fidelity):
    m = [4e-4, 0.0, 0.0,
         2e-3, 0.0, 0.0,
         -1e-3, 0.0, 0.0]
    s = [1e-3, -2e-3, 0.0]
    w = 0.5
    est, _, sensor = settled_outputs([('triad.misalignment', m), ('triad.scale_factor_error', s)], (w, 0.0, 0.0),
                                     fidelity, t_s=0.3 if fidelity == 'carrier' else 0.6)
    expected = [(1 + s[0]) * (1 + m[0]) * w, (1 + s[1]) * m[3] * w, (1 + s[2]) * m[6] * w]
    # the rings' own accuracy: 2e-6 of the rate (docs/model.md section 8); the cross-axis figures are 1e-3 of it
    np.testing.assert_allclose(est, expected, rtol=0, atol=5e-6 * w)
    # the true rate stays the body rate about each nominal axis
    assert sensor.designs[1].nominal_axis.tolist() == [0.0, 1.0, 0.0]


def test_misalignment_refused_beyond_small_angles():
    with pytest.raises(ConfigError, match=r'triad.misalignment\[8\] = 0.2 is outside \[-0.1, 0.1\]'):
        resolve({}, [('triad.misalignment', [0.0] * 8 + [0.2])])     # the small-angle model's range
    with pytest.raises(ConfigError, match='nine numbers'):
        resolve({}, [('triad.misalignment', [0.0] * 3)])


def test_turn_on_bias_is_one_draw_per_start_with_the_configured_sigma():
    sigma = (1e-3, 2e-3, 0.0)
    config = sensor_config(resolve({}, [('fidelity', 'envelope'), ('triad.turn_on_bias_rad_s', list(sigma)),
                                        ('noise.enabled', False)]))
    sensor = GyroSensor(config)
    design = sensor.designs[0]
    draws = np.array([[Readout(d, seed).turn_on_bias_rad_s for d in sensor.designs] for seed in range(1, 2001)])
    n = len(draws)
    for k in range(2):
        assert abs(draws[:, k].mean()) < 4 * sigma[k] / math.sqrt(n)
        assert abs(draws[:, k].std() / sigma[k] - 1.0) < 4 / math.sqrt(2 * n)
    assert np.all(draws[:, 2] == 0.0)
    assert abs(np.corrcoef(draws[:, 0], draws[:, 1])[0, 1]) < 4 / math.sqrt(n)   # each axis its own stream
    # repeatable per seed, and the output carries it
    assert Readout(design, 7).turn_on_bias_rad_s == Readout(design, 7).turn_on_bias_rad_s
    seeded = sensor_config(resolve({}, [('fidelity', 'envelope'), ('triad.turn_on_bias_rad_s', list(sigma)),
                                        ('noise.thermomechanical', False), ('noise.pickoff_density_m_rthz', 0.0),
                                        ('noise.seed', 7)]))
    run = GyroSensor(seeded)
    last = run.advance_to(0.3, (0.0, 0.0, 0.0))[-1]
    got = [r.estimated_rate_rad_s for r in last.rings]
    want = [r.turn_on_bias_rad_s for r in run.readouts]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)
    assert abs(want[0]) > 0.0
