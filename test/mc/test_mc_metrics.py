"""The figures of a realisation (ringgyro_ros.mc.metrics) on made-up samples with known answers.

Each figure is checked against what it is defined to be, computed here independently: a line fitted to
noise-free data recovers its bias and scale factor exactly; white rate noise of density N has the Allan
deviation N / sqrt(tau) (IEEE Std 952); samples that are not settled are left out of every figure; the
figures of one ring do not depend on the other rings of its batch (the runner's determinism rests on it).
"""
import math

import numpy as np
import pytest

from ringgyro_ros.mc import metrics
from ringgyro_ros.physics.samples import Status

RATE = 200.0


def samples(n, rings=1):
    t = np.arange(1, n + 1) / RATE
    true = np.tile(0.5 * np.sin(2 * np.pi * 1.0 * t), (rings, 1))
    return t, true


def compute(t, est, true, status=None, locked=None, quad=None):
    rings, n = est.shape
    status = np.zeros((rings, n), dtype=np.int8) if status is None else status
    locked = np.ones((rings, n), dtype=bool) if locked is None else locked
    quad = np.zeros((rings, n)) if quad is None else quad
    return metrics.compute(t, est, true, status, locked, quad, RATE)


def test_bias_and_scale_factor_of_a_line_rms_max_and_angle():
    t, true = samples(2000)
    est = 3e-3 + (1 + 2e-3) * true
    f = compute(t, est, true)
    assert f['bias'][0] == pytest.approx(3e-3, rel=1e-9)
    assert f['scale_factor_error'][0] == pytest.approx(2e-3, rel=1e-7)
    e = est[0] - true[0]
    assert f['rms_error'][0] == pytest.approx(math.sqrt(np.mean(e * e)), rel=1e-12)
    assert f['max_abs_error'][0] == pytest.approx(np.max(np.abs(e)), rel=1e-15)
    assert f['angle_error'][0] == pytest.approx(e.sum() / RATE, rel=1e-12)
    assert f['ok_fraction'][0] == 1.0 and f['worst_status'][0] == Status.OK and f['time_to_lock'][0] == 0.0


def test_a_constant_true_rate_leaves_the_scale_factor_unidentified():
    t = np.arange(1, 801) / RATE
    true = np.full((1, 800), 0.2)
    f = compute(t, true + 1e-4, true)
    assert math.isnan(f['scale_factor_error'][0])
    assert f['bias'][0] == pytest.approx(1e-4, rel=1e-9)           # the mean error


def test_allan_deviation_of_white_rate_noise_is_n_over_root_tau():
    n_density = 1e-3                                               # rad/s/sqrt(Hz)
    rng = np.random.default_rng(4)
    t, true = samples(200 * 300)
    est = true + rng.standard_normal(true.shape) * n_density * math.sqrt(RATE)
    f = compute(t, est, true)
    assert f['adev_1s'][0] == pytest.approx(n_density, rel=0.06)   # 300 s: about 2 % scatter


def test_samples_that_are_not_settled_are_left_out():
    t, true = samples(1200)
    est = true + 1e-3
    status = np.zeros((1, 1200), dtype=np.int8)
    status[0, :200] = Status.SETTLING                              # 1 s of start transient
    est[0, :200] = 7.0                                             # garbage while settling
    status[0, 500:510] = Status.SATURATED                          # a saturated burst
    est[0, 500:510] = -7.0
    locked = np.ones((1, 1200), dtype=bool)
    locked[0, :150] = False                                        # the loop locks at sample 151
    f = compute(t, est, true, status, locked)
    assert f['bias'][0] == pytest.approx(1e-3, rel=1e-9)
    assert f['max_abs_error'][0] == pytest.approx(1e-3, rel=1e-9)
    assert f['ok_fraction'][0] == pytest.approx(990 / 1200)
    assert f['worst_status'][0] == Status.SATURATED
    assert f['time_to_lock'][0] == pytest.approx(151 / RATE)
    # the longest settled run is samples 510 .. 1199 (690 samples >= 2 s): a constant error has no deviation
    assert f['adev_1s'][0] == pytest.approx(0.0, abs=1e-15)
    # runs of 300, 290 and 399 settled samples, all shorter than 2 s: no Allan deviation
    status[0, 800] = Status.SETTLING
    assert math.isnan(compute(t, est, true, status, locked)['adev_1s'][0])


def test_no_settled_sample_gives_nan_and_a_loop_that_never_locks_no_lock_time():
    t, true = samples(400)
    status = np.full((1, 400), Status.PULL_IN, dtype=np.int8)
    f = compute(t, true.copy(), true, status, np.zeros((1, 400), dtype=bool))
    for key in ('bias', 'scale_factor_error', 'adev_1s', 'rms_error', 'max_abs_error', 'quadrature', 'time_to_lock'):
        assert math.isnan(f[key][0]), key
    assert f['ok_fraction'][0] == 0.0 and f['worst_status'][0] == Status.PULL_IN


def test_each_ring_s_figures_are_its_own_bit_for_bit():
    rng = np.random.default_rng(9)
    t, true = samples(1000, rings=5)
    est = true * (1 + rng.normal(0, 1e-3, (5, 1))) + rng.normal(0, 1e-2, (5, 1000))
    status = np.zeros((5, 1000), dtype=np.int8)
    status[2, 300:320] = Status.SETTLING
    together = compute(t, est, true, status, quad=est * 0.1)
    for r in range(5):
        alone = compute(t, est[r:r + 1], true[r:r + 1], status[r:r + 1], quad=est[r:r + 1] * 0.1)
        for key, value in together.items():
            np.testing.assert_array_equal(value[r:r + 1], alone[key], err_msg=f'{key} ring {r}')
