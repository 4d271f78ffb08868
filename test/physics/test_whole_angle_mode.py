"""sense.mode whole_angle in the kernel, through GyroSensor, against the closed forms of docs/whole_angle.md
(angular gain, rate output, step response, noise) and across the two fidelities; the mode's own figures
are held to independent expressions, never to the simulation's output."""
import math

import numpy as np
import pytest

from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.design import design_ring
from ringgyro_ros.physics.sensor import GyroSensor

K_B_J_K = 1.380649e-23
"""Boltzmann's constant [J/K]."""
BRYAN_GAIN = {'radial': 1.0 / 4.0, 'full': 2.0 / 5.0}
"""The angular gain k of the n = 2 ring: 1/n^2 (radial inertia), Bryan's 2/(n^2 + 1) (full)."""


def _config(fidelity='envelope', **params):
    base = {'axes': ['z'], 'fidelity': fidelity, 'noise.enabled': False, 'sense.mode': 'whole_angle'}
    return sensor_config(resolve({**base, **params}))


def _run(config, segments, rate0=0.0):
    """The z ring's samples over ``segments`` [(t_end [s], rate at t_end [rad/s]), ...] (linear between)."""
    sensor = GyroSensor(config, (0.0, 0.0, rate0))
    rings = []
    for t_end, rate in segments:
        rings += [s.rings[0] for s in sensor.advance_to(t_end, (0.0, 0.0, rate))]
    return rings, sensor


def _series(rings, name):
    return np.array([getattr(r, name) for r in rings])


@pytest.mark.parametrize('inertia', ['radial', 'full'])
def test_angular_gain_of_the_free_pattern(inertia):
    """The pattern turns against the case at -k Omega: k from the pattern angle's slope at a constant rate."""
    rate = 2.0
    rings, _ = _run(_config(**{'model.inertia': inertia}), [(0.3, rate)], rate)
    t = _series(rings, 'sample_time_s') if rings[0].sample_time_s else np.arange(1, len(rings) + 1) / 200.0
    theta = _series(rings, 'pattern_angle_rad')
    k = -np.polyfit(t[10:], theta[10:], 1)[0] / rate
    assert k == pytest.approx(BRYAN_GAIN[inertia], abs=1e-4)


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
@pytest.mark.parametrize('rate', [0.1, 3.0, 30.0])
def test_rate_output_reads_the_true_rate(fidelity, rate):
    """-dtheta / (k T_o) reads the rate within 1e-4 of it from the fifth sample on (the start's transient of
    the loops, a few ms, before)."""
    duration = 0.12 if fidelity == 'carrier' else 0.3
    rings, _ = _run(_config(fidelity, **{'sense.range_rad_s': 40.0}), [(duration, rate)], rate)
    est = _series(rings, 'estimated_rate_rad_s')[4:]
    assert np.all(np.isfinite(est))
    assert np.max(np.abs(est - rate)) < 1e-4 * rate


def _window_means_reading(t_o, t_step, ramp_s, rate, k):
    """The ideal window-mean reading of the two samples after a ramp 0 -> ``rate`` over ``ramp_s`` from
    ``t_step`` (a sample boundary): -(mean over W_j of theta - mean over W_(j-1)) / (k T_o), theta = -k int
    Omega; the ramp's int Omega = rate t^2 / (2 ramp) lies rate ramp^2 / 6 above the line it joins, in the
    first window's mean by that over T_o."""
    excess = rate * ramp_s ** 2 / (6.0 * t_o)
    first = rate * (0.5 * t_o - 0.5 * ramp_s) / t_o + excess / t_o
    second = rate - excess / t_o
    return first, second


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_rate_step_has_no_bandwidth_limit(fidelity):
    """0 -> 20 rad/s within one carrier step (3.2 us) at a sample boundary: the second sample after it reads 20
    within 1e-3 (the pattern is dragged once while the frame's one-interval prediction catches up: 2.7e-5 rad,
    docs/whole_angle.md section 6), the later ones within 1e-4; the first, half after the step, about half (its
    window edges lie on the carrier's steps, within 0.1)."""
    config = _config(fidelity, **{'sense.range_rad_s': 40.0})
    t_o = 1.0 / config.output_rate_hz
    # the step over one carrier step, on the carrier's grid of steps next to the sample boundary at 0.05 s
    # (the carrier takes its input at its steps)
    ramp = design_ring(config, 'z').carrier_step_s
    t_step = round(0.05 / ramp) * ramp
    rings, _ = _run(config, [(t_step, 0.0), (t_step + ramp, 20.0), (t_step + 8 * t_o, 20.0)])
    est = _series(rings, 'estimated_rate_rad_s')
    first = int(round(t_step / t_o))          # the first sample after the step
    _, second = _window_means_reading(t_o, t_step, ramp, 20.0, BRYAN_GAIN['radial'])
    assert second == pytest.approx(20.0, abs=1e-5)
    assert abs(est[first + 1] - 20.0) < 1e-3 * 20.0
    assert np.max(np.abs(est[first + 2:] - 20.0)) < 1e-4 * 20.0
    assert np.max(np.abs(est[first - 5:first])) < 1e-6
    assert est[first] == pytest.approx(_window_means_reading(t_o, t_step, ramp, 20.0, 0.25)[0], abs=0.1)


def test_fidelities_agree_on_the_angle():
    rate = 1.0
    angles = []
    for fidelity in ('envelope', 'carrier'):
        rings, _ = _run(_config(fidelity), [(10.0, rate)], rate)
        angles.append(rings[-1].pattern_angle_rad)
    assert angles[0] == pytest.approx(-BRYAN_GAIN['radial'] * rate * 10.0, abs=5e-3)
    assert abs(angles[0] - angles[1]) < 1e-4


def test_covariance_is_the_modes_own_noise():
    """var = (2/3) N^2 / T_o + 2 s_x^2 / (nu^2 a0^2 T_o^3), N = sigma_e / (nu a0), sigma_e = sqrt(k_B T c) /
    (omega m0) (docs/whole_angle.md section 7), from the design's coefficients."""
    config = sensor_config(resolve({'axes': ['z'], 'sense.mode': 'whole_angle'}))
    design = design_ring(config, 'z')
    c = design.coeffs
    nu = c.g1 / (2.0 * c.m0)
    a0 = design.point.drive_amplitude_m
    sigma_e = math.sqrt(K_B_J_K * config.noise.temperature_k * c.c) / (design.drive_omega_rad_s * c.m0)
    arw = sigma_e / (nu * a0)
    t_o = 1.0 / config.output_rate_hz
    s_x = config.noise.pickoff_density_m_rthz
    expected = (2.0 / 3.0) * arw ** 2 / t_o + 2.0 * s_x ** 2 / (nu ** 2 * design.amplitude_set_m ** 2 * t_o ** 3)
    assert design.sample_variance(t_o) == pytest.approx(expected, rel=1e-3)
    assert GyroSensor(config).rate_variance() == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize('params, word', [
    ({'drive.mode': 'open_loop'}, 'drive.mode'),
    ({'electrodes.layout': 'drive_only'}, 'electrodes.layout'),
])
def test_bad_combinations_are_refused(params, word):
    with pytest.raises(ConfigError, match=word):
        _config(**params)


@pytest.mark.parametrize('params, word', [
    ({'sense.virtual_rate_rad_s': 5.0}, 'sense.virtual_rate_rad_s'),
    ({'sense.quadrature_loop': False}, 'sense.quadrature_loop'),
])
def test_whole_angle_settings_need_the_mode(params, word):
    with pytest.raises(ConfigError, match=word):
        sensor_config(resolve({'axes': ['z'], 'sense.mode': 'force_rebalance', **params}))
