"""The sensor's clock in the sensor (physics/sensor.py with physics/timing.py): the rings sampled at the
clock's true instants, the samples handed out at their stamps, the lost ones skipped. Each effect is
checked against its configured value or an independent figure (the nominal grid k / (f (1 + epsilon)), a
ramp's rate at the true instant, a regression's standard errors), never against the clock's own output."""
import math

import numpy as np
import pytest

from ringgyro_ros import parameters as cfg
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.physics.sensor import GyroSensor

F_HZ = 200.0
BASE = {'axes': ['z'], 'fidelity': 'envelope', 'noise.seed': 11, 'output_rate_hz': F_HZ}
CLOCK = {'timing.clock_error_ppm': 350.0, 'timing.stamp_offset_s': -0.004, 'timing.stamp_jitter_s': 2e-4,
         'timing.drop_probability': 0.1, 'timing.drop_burst_mean': 3.0}


def sensor(**overrides):
    return GyroSensor(cfg.sensor_config(cfg.resolve({**BASE, **overrides})))


def run(s, duration_s, rate_fn=None, step_s=1.0):
    """(stamps, true instants, true rates) of the z ring over ``duration_s`` in calls of ``step_s``."""
    stamps, instants, rates = [], [], []
    t = 0.0
    while t < duration_s - 1e-12:
        t = min(t + step_s, duration_s)
        omega = (0.0, 0.0, 0.0) if rate_fn is None else rate_fn(np.array([t]))[:, 0]
        got, blocks = s.advance_blocks(t, omega, rate_fn=rate_fn)
        stamps.append(got)
        instants.append(blocks[0].values('sample_time_s'))
        rates.append(blocks[0].values('true_rate_rad_s'))
    return np.concatenate(stamps), np.concatenate(instants), np.concatenate(rates)


def regression(x, y):
    """(slope, intercept, their standard errors, residual sd) of the least-squares line of y on x."""
    xm, ym = x.mean(), y.mean()
    dx = x - xm
    sxx = float(dx @ dx)
    slope = float(dx @ (y - ym)) / sxx
    resid = y - ym - slope * dx
    sd = math.sqrt(float(resid @ resid) / (len(x) - 2))
    return slope, ym - slope * xm, sd / math.sqrt(sxx), sd * math.sqrt(1.0 / len(x) + xm * xm / sxx), sd


def test_the_defaults_stamp_each_sample_at_its_instant_on_the_nominal_grid_and_lose_none():
    stamps, instants, _ = run(sensor(), 5.0)
    k = np.arange(1, len(stamps) + 1)
    assert len(stamps) == 5 * F_HZ
    np.testing.assert_array_equal(stamps, instants)
    np.testing.assert_allclose(instants, k / F_HZ, rtol=0.0, atol=1e-12)


def test_offset_drift_and_jitter_reach_the_stamps_and_the_instants_fall_on_the_fast_grid():
    s = sensor(**CLOCK)
    stamps, instants, _ = run(s, 60.0)
    eps = CLOCK['timing.clock_error_ppm'] * 1e-6
    k = instants * F_HZ * (1.0 + eps)                      # the true grid: k / (f (1 + eps))
    np.testing.assert_allclose(k, np.round(k), rtol=0.0, atol=1e-6)
    assert s.clock.samples == math.floor(60.0 * F_HZ * (1.0 + eps) + 1e-9)
    slope, intercept, se_slope, se_intercept, sd = regression(instants, stamps)
    assert abs((slope - 1.0) - eps) < 6.0 * se_slope
    assert abs(intercept - CLOCK['timing.stamp_offset_s']) < 6.0 * se_intercept
    assert sd == pytest.approx(CLOCK['timing.stamp_jitter_s'], rel=0.05)
    assert np.all(np.diff(stamps) > 0.0)


def test_lost_samples_are_skipped_and_counted():
    s = sensor(**CLOCK)
    stamps, instants, _ = run(s, 100.0, step_s=0.37)
    eps = CLOCK['timing.clock_error_ppm'] * 1e-6
    k = np.round(instants * F_HZ * (1.0 + eps)).astype(int)
    missing = np.setdiff1d(np.arange(1, s.clock.samples + 1), k)
    assert len(np.unique(k)) == len(k) == len(stamps)
    assert len(missing) == s.clock.dropped == s.clock.samples - len(stamps)
    runs = np.count_nonzero(np.diff(missing) != 1) + 1
    # 20000 samples: the fraction within 4 sd of the Gilbert chain's (0.0045 here), the mean burst within 4 sd (3 %)
    assert len(missing) / s.clock.samples == pytest.approx(CLOCK['timing.drop_probability'], abs=0.02)
    assert len(missing) / runs == pytest.approx(CLOCK['timing.drop_burst_mean'], rel=0.12)


def test_the_physics_is_sampled_at_the_true_instant_not_at_the_stamp():
    """A ramp of 0.5 rad/s^2: each kept sample's true rate is the ramp's at its sample_time_s; at the
    stamp it would be off by 0.5 * |t_d| = 2 mrad/s."""
    def ramp(t):
        t = np.asarray(t, dtype=float)
        return np.vstack([np.zeros_like(t), np.zeros_like(t), 0.5 * t])
    stamps, instants, rates = run(sensor(**CLOCK), 4.0, ramp)
    np.testing.assert_allclose(rates, 0.5 * instants, rtol=0.0, atol=1e-9)
    assert np.max(np.abs(rates - 0.5 * stamps)) > 1e-3


def test_the_same_seed_gives_the_same_stream_and_the_clock_leaves_the_noise_alone():
    a = run(sensor(**CLOCK), 10.0, step_s=0.5)
    b = run(sensor(**CLOCK), 10.0, step_s=2.5)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = run(sensor(**{**CLOCK, 'noise.seed': 12}), 10.0)
    assert len(c[0]) != len(a[0]) or not np.array_equal(c[0], a[0])
    # jitter only: the same samples (the timing stream is disjoint from the noise streams), other stamps
    plain = sensor()
    jittered = sensor(**{'timing.stamp_jitter_s': 1e-4})
    t0, b0 = plain.advance_blocks(3.0, (0.0, 0.0, 0.2))
    t1, b1 = jittered.advance_blocks(3.0, (0.0, 0.0, 0.2))
    np.testing.assert_array_equal(b0[0].estimated_rate_rad_s, b1[0].estimated_rate_rad_s)
    np.testing.assert_array_equal(b0[0].t_s, b1[0].t_s)
    assert np.std(t1 - t0) == pytest.approx(1e-4, rel=0.2)


def test_a_new_output_rate_restarts_the_clocks_grid_and_a_jitter_too_large_for_it_is_refused():
    eps = 1e-3
    s = sensor(**{'timing.clock_error_ppm': 1e3, 'timing.stamp_jitter_s': 1e-4})
    s.advance_blocks(1.0, (0.0, 0.0, 0.0))
    t_change = s.t_s
    s.set_output_rate(400.0)
    _, blocks = s.advance_blocks(2.0, (0.0, 0.0, 0.0))
    k = (blocks[0].t_s - t_change) * 400.0 * (1.0 + eps)
    np.testing.assert_allclose(k, np.arange(1, len(k) + 1), rtol=0.0, atol=1e-6)
    with pytest.raises(ConfigError, match=r'^timing\.stamp_jitter_s .* sample period at 2000 Hz'):
        s.set_output_rate(2000.0)
    assert s.config.output_rate_hz == 400.0


@pytest.mark.parametrize('name, value, needle', [
    ('timing.stamp_jitter_s', -1e-6, r'timing\.stamp_jitter_s = -1e-06 is outside'),
    ('timing.drop_probability', 1.0, r'timing\.drop_probability = 1\.0 is refused'),
    ('timing.drop_probability', 1.5, r'timing\.drop_probability = 1\.5 is outside'),
    ('timing.stamp_offset_s', 1.5, r'timing\.stamp_offset_s = 1\.5 is outside \[-1, 1\]'),
    ('timing.stamp_offset_s', -1.01, r'timing\.stamp_offset_s = -1\.01 is outside'),
    ('timing.clock_error_ppm', 2e4, r'timing\.clock_error_ppm = 20000\.0 is outside \[-10000, 10000\]'),
    ('timing.stamp_jitter_s', 1e-3, r'timing\.stamp_jitter_s 0\.001 s is more than'),
    ('timing.drop_burst_mean', 0.5, r'timing\.drop_burst_mean must be >= 1 sample'),
])
def test_a_clock_the_sensor_cannot_have_is_refused_in_one_line_naming_the_parameter(name, value, needle):
    overrides = {name: value}
    if name == 'timing.drop_burst_mean':
        overrides['timing.drop_probability'] = 0.1
    with pytest.raises(ConfigError, match=needle) as info:
        cfg.sensor_config(cfg.resolve({**BASE, **overrides}))
    assert '\n' not in str(info.value)
