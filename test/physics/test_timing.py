"""The sensor's clock (physics/timing.py): each effect against its configured value, measured here
independently (numpy's least squares, run lengths counted sample by sample), reproducibility, block-size
independence, the all-zero identity and the refusals."""
import itertools
import math

import numpy as np
import pytest

from ringgyro_ros.errors import ConfigError
from ringgyro_ros.physics import noise, timing
from ringgyro_ros.physics.timing import SensorClock, TimingConfig

RATE_HZ = 200.0
N = 100_000


def clock(seed=7, rate=RATE_HZ, **values):
    return SensorClock(TimingConfig(**values), rate, timing.timing_stream(seed))


def bursts(kept):
    """Lengths of the runs of lost samples, counted one by one."""
    return [len(list(g)) for lost, g in itertools.groupby(~np.asarray(kept)) if lost]


@pytest.mark.parametrize('ppm, offset_s', [(250.0, -0.012), (-480.0, 0.0375), (1e4, 0.9)])
def test_offset_and_drift_by_regression_of_stamps_on_true_instants(ppm, offset_s):
    sigma = 1e-4
    b = clock(clock_error_ppm=ppm, stamp_offset_s=offset_s, stamp_jitter_s=sigma).next(N)
    # the samples fall at output_rate (1 + eps)
    assert np.mean(np.diff(b.instant_s)) == pytest.approx(1.0 / (RATE_HZ * (1.0 + ppm * 1e-6)), rel=1e-12)
    slope, intercept = np.polyfit(b.instant_s, b.stamp_s, 1)
    t = b.instant_s
    sxx = np.sum((t - t.mean()) ** 2)
    se_slope = sigma / math.sqrt(sxx)
    se_intercept = sigma * math.sqrt(1.0 / N + t.mean() ** 2 / sxx)
    assert abs((slope - 1.0) - ppm * 1e-6) < 6.0 * se_slope
    assert abs(intercept - offset_s) < 6.0 * se_intercept


def test_drift_shows_in_the_stamps_without_jitter():
    # the sensor's clock counts nominal periods: its stamps are the nominal grid, the instants are not
    b = clock(clock_error_ppm=300.0).next(1000)
    k = np.arange(1, 1001)
    np.testing.assert_allclose(b.stamp_s, k / RATE_HZ, rtol=1e-13)
    np.testing.assert_allclose(b.instant_s, k / (RATE_HZ * 1.0003), rtol=1e-13)


@pytest.mark.parametrize('sigma_s', [1e-5, 3e-4])
def test_jitter_sigma_within_5_percent_and_stamps_strictly_increasing(sigma_s):
    b = clock(stamp_jitter_s=sigma_s, stamp_offset_s=0.002).next(N)
    j = b.stamp_s - b.instant_s - 0.002
    assert np.std(j) == pytest.approx(sigma_s, rel=0.05)
    assert abs(np.mean(j)) < 5.0 * sigma_s / math.sqrt(N)
    # white: no correlation from one stamp to the next
    assert abs(np.corrcoef(j[:-1], j[1:])[0, 1]) < 5.0 / math.sqrt(N)
    assert np.all(np.diff(b.stamp_s) > 0.0)


def test_the_largest_accepted_jitter_keeps_stamps_in_order():
    sigma = timing.JITTER_MAX_PERIOD_FRACTION / RATE_HZ
    b = clock(stamp_jitter_s=sigma, seed=3).next(N)
    assert np.all(np.diff(b.stamp_s) > 0.1 / RATE_HZ)
    assert np.max(np.abs(b.stamp_s - b.instant_s)) <= 0.45 / RATE_HZ * (1 + 1e-12)
    assert np.std(b.stamp_s - b.instant_s) == pytest.approx(sigma, rel=0.05)


@pytest.mark.parametrize('p, b', [(0.1, 3.0), (0.02, 1.0), (0.3, 8.0)])
def test_drop_rate_and_burst_length_within_10_percent(p, b):
    blk = clock(drop_probability=p, drop_burst_mean=b, seed=11).next(N)
    runs = bursts(blk.kept)
    assert 1.0 - np.mean(blk.kept) == pytest.approx(p, rel=0.10)
    assert np.mean(runs) == pytest.approx(b, rel=0.10)
    assert sum(runs) == N - np.count_nonzero(blk.kept)


def test_independent_losses_are_the_chain_with_burst_mean_one_over_one_minus_p():
    p = 0.2
    kept = clock(drop_probability=p, drop_burst_mean=1.0 / (1.0 - p), seed=5).next(N).kept
    lost = (~kept).astype(float)
    assert np.corrcoef(lost[:-1], lost[1:])[0, 1] == pytest.approx(0.0, abs=5.0 / math.sqrt(N))


def test_the_feasible_extreme_alternates():
    # p = 0.5 with bursts of exactly one: a = r = 1, lost and kept take turns
    kept = clock(drop_probability=0.5, drop_burst_mean=1.0).next(1001).kept
    assert np.all(kept[1:] != kept[:-1])


def test_transition_probabilities_give_the_configured_p_and_b():
    cfg = TimingConfig(drop_probability=0.15, drop_burst_mean=4.0)
    a, r = cfg.transition_probabilities()
    assert 1.0 / r == pytest.approx(4.0)
    assert a / (a + r) == pytest.approx(0.15)


def test_same_seed_same_stream_other_seed_another():
    values = dict(clock_error_ppm=40.0, stamp_jitter_s=2e-4, drop_probability=0.05, drop_burst_mean=2.0)
    one, two, other = (clock(seed=s, **values).next(20_000) for s in (21, 21, 22))
    for field in ('instant_s', 'stamp_s', 'kept'):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field))
    assert not np.array_equal(one.stamp_s, other.stamp_s)
    assert not np.array_equal(one.kept, other.kept)
    shared = timing.timing_stream(21)                      # one sequence object, two clocks: one stream
    first, second = (SensorClock(TimingConfig(**values), RATE_HZ, shared).next(20_000) for _ in range(2))
    np.testing.assert_array_equal(first.stamp_s, one.stamp_s)
    np.testing.assert_array_equal(second.stamp_s, one.stamp_s)


def test_block_size_independence():
    values = dict(clock_error_ppm=-120.0, stamp_offset_s=0.004, stamp_jitter_s=3e-4, drop_probability=0.08,
                  drop_burst_mean=5.0)
    total = 3 * timing.CHUNK_SAMPLES + 517            # across several of the generators' chunks
    bulk = clock(seed=9, **values).next(total)
    stepped = clock(seed=9, **values)
    rng = np.random.default_rng(0)
    parts, taken = [], 0
    while taken < total:
        if rng.random() < 0.5:                        # tick by tick as the node: up to a time
            block = stepped.until(stepped.next_instant_s() + rng.integers(0, 40) / RATE_HZ * 0.999)
        else:
            block = stepped.next(int(min(rng.choice([0, 1, 2, 7, 300, 5000]), total - taken)))
        parts.append(block)
        taken += len(block)
    for field in ('instant_s', 'stamp_s', 'kept'):
        joined = np.concatenate([getattr(b, field) for b in parts])[:total]
        np.testing.assert_array_equal(joined, getattr(bulk, field))
    assert taken >= total


def test_until_takes_exactly_the_samples_due():
    c = clock(clock_error_ppm=500.0)
    rate = RATE_HZ * 1.0005
    b = c.until(1.0)
    assert len(b) == math.floor(rate)                      # 200.1 samples due in the first second
    assert b.instant_s[-1] <= 1.0 < c.next_instant_s()
    assert len(c.until(1.0)) == 0


def test_defaults_are_the_identity_without_random_draws(monkeypatch):
    def no_draws(*args, **kwargs):
        raise AssertionError('the ideal clock drew random numbers')

    monkeypatch.setattr(np.random, 'default_rng', no_draws)
    c = SensorClock(TimingConfig(), RATE_HZ, None)
    b = c.next(5000)
    np.testing.assert_array_equal(b.instant_s, np.arange(1, 5001) / RATE_HZ)
    np.testing.assert_array_equal(b.stamp_s, b.instant_s)
    assert b.kept.all() and b.kept.dtype == bool
    later = c.until(40.0)
    np.testing.assert_array_equal(later.instant_s, np.arange(5001, 8001) / RATE_HZ)
    assert c.dropped == 0 and c.samples == 8000
    assert TimingConfig().is_identity


def test_instants_are_the_sensors_sample_times():
    """The interface the front ends use: the sensor run at the clock's sample_rate_hz samples at the
    clock's instants (bit for bit, also at the identity)."""
    import dataclasses

    from ringgyro_ros.parameters import resolve, sensor_config
    from ringgyro_ros.physics.sensor import GyroSensor

    for ppm in (0.0, 350.0):
        cfg = sensor_config(resolve({}, [('axes', ['z']), ('fidelity', 'envelope'), ('noise.seed', 3)]))
        c = SensorClock(TimingConfig(clock_error_ppm=ppm), cfg.output_rate_hz, None)
        sensor = GyroSensor(dataclasses.replace(cfg, output_rate_hz=c.sample_rate_hz))
        for t in (0.2, 0.2049, 0.5, 1.0):
            times, _ = sensor.advance_blocks(t, (0.0, 0.0, 0.0))
            np.testing.assert_array_equal(times, c.until(t).instant_s)


def test_retime_restarts_the_grid_and_checks_the_jitter():
    c = clock(stamp_jitter_s=5e-4)
    c.until(1.0)
    with pytest.raises(ConfigError, match='timing.stamp_jitter_s'):
        c.retime(1000.0, 1.0)                       # 5e-4 s is too much at 1 ms
    assert c.output_rate_hz == RATE_HZ
    c.retime(100.0, 1.0)
    b = c.next(3)
    np.testing.assert_allclose(b.instant_s, 1.0 + np.arange(1, 4) / 100.0, rtol=1e-14)


def test_the_timing_stream_is_disjoint_from_the_noise_streams():
    for seed in (1, 12345, 2**40 + 3):
        mine = tuple(timing.timing_stream(seed).generate_state(4))
        theirs = {tuple(noise.stream(seed, ax, src).generate_state(4)) for ax in 'xyz' for src in range(8)}
        theirs |= {tuple(np.random.SeedSequence([seed, tag]).generate_state(4)) for tag in (15, 99)}
        assert mine not in theirs


def test_measure_on_a_known_record():
    t = np.arange(1, 1001) / 100.0
    s = t * (1.0 + 2e-4) + 0.25
    kept = np.ones(1000, dtype=bool)
    kept[[0, 10, 11, 12, 500, 501, 999]] = False          # bursts 1, 3, 2, 1
    f = timing.measure(t, s, kept)
    assert f.clock_error_ppm == pytest.approx(200.0, abs=1e-6)
    assert f.stamp_offset_s == pytest.approx(0.25, abs=1e-12)
    assert f.stamp_jitter_s < 1e-12
    assert f.dropped == 7 and f.drop_fraction == pytest.approx(0.007)
    assert f.drop_burst_mean == pytest.approx(7 / 4)


@pytest.mark.parametrize('values, needle', [
    ({'stamp_jitter_s': -1e-6}, 'timing.stamp_jitter_s must be >= 0'),
    ({'drop_probability': 1.0, 'drop_burst_mean': 5.0}, 'timing.drop_probability'),
    ({'drop_probability': 1.5, 'drop_burst_mean': 5.0}, 'timing.drop_probability'),
    ({'drop_probability': -0.01}, 'timing.drop_probability'),
    ({'stamp_offset_s': 1.5}, 'timing.stamp_offset_s'),
    ({'stamp_offset_s': -1.0001}, 'timing.stamp_offset_s'),
    ({'clock_error_ppm': 1.0001e4}, 'timing.clock_error_ppm'),
    ({'clock_error_ppm': -2e4}, 'timing.clock_error_ppm'),
    ({'drop_probability': 0.1}, 'timing.drop_burst_mean must be >= 1'),
    ({'drop_probability': 0.1, 'drop_burst_mean': 0.5}, 'timing.drop_burst_mean must be >= 1'),
    ({'drop_probability': 0.6, 'drop_burst_mean': 1.2}, 'timing.drop_burst_mean 1.2 is below'),
    ({'drop_burst_mean': -1.0}, 'timing.drop_burst_mean'),
    ({'clock_error_ppm': math.nan}, 'timing.clock_error_ppm must be a finite number'),
    ({'stamp_jitter_s': 1e-3}, 'timing.stamp_jitter_s 0.001 s is more than'),     # at 200 Hz
])
def test_refusals_are_one_line_naming_the_parameter(values, needle):
    with pytest.raises(ConfigError) as exc:
        SensorClock(TimingConfig(**values), RATE_HZ, timing.timing_stream(1))
    assert needle in str(exc.value)
    assert '\n' not in str(exc.value)


def test_the_limits_themselves_are_accepted():
    for values in ({'clock_error_ppm': -1e4}, {'stamp_offset_s': 1.0}, {'drop_probability': 0.6,
                                                                         'drop_burst_mean': 1.5},
                   {'stamp_jitter_s': timing.JITTER_MAX_PERIOD_FRACTION / RATE_HZ}):
        TimingConfig(**values).validate(RATE_HZ)
