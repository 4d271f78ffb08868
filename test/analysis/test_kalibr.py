"""Kalibr's imu.yaml (analysis/kalibr.py): the closed-form density against the Allan fit of a long static
run, Kalibr's conventions against its own discrete model simulated here, the flicker mapping's bound,
the file's form and its atomic write."""
import math

import numpy as np
import pytest
import yaml

from ringgyro_ros.analysis import allan, kalibr
from ringgyro_ros.errors import FileError
from ringgyro_ros.parameters import resolve, sensor_config

KEYS = {'accelerometer_noise_density', 'accelerometer_random_walk', 'gyroscope_noise_density',
        'gyroscope_random_walk', 'rostopic', 'update_rate'}
STATIC_S = 1800.0
"""Static record of the density test [s]: 3.6e5 samples at 200 Hz, about 3 s of wall time (envelope)."""


@pytest.fixture(scope='module')
def static_run():
    config = sensor_config(resolve({}, [('axes', ['z']), ('fidelity', 'envelope'), ('noise.seed', 6)]))
    tau0, data, sensor = allan.simulate_static(config, STATIC_S)
    taus, sig, _ = allan.overlapping_adev(data['z'], tau0)
    return config, sensor, {'z': allan.fit_figures(taus, sig, duration_s=STATIC_S)}


def test_closed_form_density_is_the_allan_fit_of_a_long_static_run(static_run):
    config, sensor, fits = static_run
    model = kalibr.from_model(sensor.designs, config.output_rate_hz, '/imu/data_raw')
    measured = kalibr.from_allan(fits, STATIC_S, config.output_rate_hz, '/imu/data_raw')
    assert measured.gyroscope_noise_density == pytest.approx(model.gyroscope_noise_density, rel=0.05)
    # the default ring has no bias drift; the record bounds the walk from above
    assert model.gyroscope_random_walk == 0.0
    tau_max = STATIC_S / allan.MIN_CLUSTERS
    assert measured.gyroscope_random_walk == pytest.approx(math.sqrt(3.0) * measured.gyroscope_noise_density / tau_max)
    assert 'upper bound' in measured.notes['gyroscope_random_walk']


def kalibr_discrete_model(sigma_g, sigma_bg, rate_hz, n, seed):
    """Kalibr's own discretisation (its wiki): n_d = sigma_g sqrt(f) w, b_k = b_(k-1) + sigma_bg / sqrt(f) w."""
    rng = np.random.default_rng(seed)
    white = sigma_g * math.sqrt(rate_hz) * rng.standard_normal(n)
    bias = np.cumsum(sigma_bg / math.sqrt(rate_hz) * rng.standard_normal(n))
    return white + bias


def test_conventions_read_kalibrs_discrete_model_back():
    rate, n = 50.0, 2_000_000
    sigma_g, sigma_bg = 2e-3, 4e-5                        # the walk rises above the white noise within 10 s
    rate_samples = kalibr_discrete_model(sigma_g, sigma_bg, rate, n, seed=2)
    taus, sig, _ = allan.overlapping_adev(rate_samples, 1.0 / rate)
    duration = n / rate
    fits = {'z': allan.fit_figures(taus, sig, duration_s=duration)}
    imu = kalibr.from_allan(fits, duration, rate, '/imu')
    assert imu.gyroscope_noise_density == pytest.approx(sigma_g, rel=0.05)
    assert imu.gyroscope_random_walk == pytest.approx(sigma_bg, rel=0.15)


def test_white_samples_give_their_per_sample_sigma_over_root_rate():
    rate, n, sigma_d = 100.0, 500_000, 0.01
    rng = np.random.default_rng(4)
    taus, sig, _ = allan.overlapping_adev(sigma_d * rng.standard_normal(n), 1.0 / rate)
    fits = {'z': allan.fit_figures(taus, sig, duration_s=n / rate)}
    imu = kalibr.from_allan(fits, n / rate, rate, '/imu')
    assert imu.gyroscope_noise_density == pytest.approx(sigma_d / math.sqrt(rate), rel=0.03)


def test_the_flicker_mapping_stays_within_9_percent_below_and_meets_the_floor_at_tau_star():
    n_arw, b = 1e-3, 2e-5
    k_b = kalibr.equivalent_random_walk(n_arw, b)
    floor = allan.BIAS_INSTABILITY_FACTOR * b
    tau_star = (n_arw / floor) ** 2
    tau = np.geomspace(1e-3 * tau_star, 1e3 * tau_star, 20001)
    flicker_curve = np.sqrt(n_arw**2 / tau + floor**2)
    walk_curve = np.sqrt(n_arw**2 / tau + k_b**2 * tau / 3.0)
    ratio = walk_curve / flicker_curve
    x = math.sqrt(2.0) - 1.0              # d/dx of (1 + x^2) / (1 + x), x = tau / tau*, vanishes here
    assert ratio.min() == pytest.approx(math.sqrt((1.0 + x * x) / (1.0 + x)), rel=1e-4)
    assert ratio.min() > 0.90
    assert tau[np.argmin(ratio)] == pytest.approx((math.sqrt(2.0) - 1.0) * tau_star, rel=1e-3)
    assert k_b * math.sqrt(tau_star / 3.0) == pytest.approx(floor, rel=1e-3)
    assert np.all(ratio[tau > 1.001 * tau_star] > 1.0)
    assert kalibr.equivalent_random_walk(n_arw, 0.0) == 0.0


def test_model_with_drift_adds_the_walks_in_quadrature():
    b, k = 2e-5, 1e-6
    config = sensor_config(resolve({}, [('axes', ['x', 'z']), ('noise.bias_instability_rad_s', b),
                                        ('noise.rate_random_walk_rad_s2_rthz', k)]))
    from ringgyro_ros.physics.sensor import GyroSensor

    designs = GyroSensor(config).designs
    imu = kalibr.from_model(designs, config.output_rate_hz, '/gyro/imu')
    n_arw = max(math.hypot(*d.angle_random_walk()) for d in designs)
    assert imu.gyroscope_noise_density == n_arw
    k_b = math.sqrt(3.0) * (allan.BIAS_INSTABILITY_FACTOR * b) ** 2 / n_arw
    assert imu.gyroscope_random_walk == pytest.approx(math.hypot(k, k_b), rel=1e-12)


def test_yaml_has_kalibrs_keys_and_marks_the_accelerometer_not_modelled(static_run):
    config, sensor, _ = static_run
    text = kalibr.yaml_text(kalibr.from_model(sensor.designs, 200.0, '/ns/imu/data_raw'), 'ringgyro_analyze allan')
    data = yaml.safe_load(text)
    assert set(data) == KEYS
    assert data['rostopic'] == '/ns/imu/data_raw' and data['update_rate'] == 200.0
    assert data['accelerometer_noise_density'] is None and data['accelerometer_random_walk'] is None
    assert '# accelerometer_noise_density: not modelled' in text
    assert '# accelerometer_random_walk: not modelled' in text
    assert text.startswith('# ringgyro_analyze allan\n')


def test_pass_through_accelerometer_density_from_its_covariance(static_run):
    _, sensor, _ = static_run
    accel = kalibr.PassThroughAccel((4e-4, 0, 0, 0, 1e-4, 0, 0, 0, 2.5e-5), 100.0)
    data = yaml.safe_load(kalibr.yaml_text(kalibr.from_model(sensor.designs, 200.0, '/imu', accel)))
    assert data['accelerometer_noise_density'] == pytest.approx(0.02 / 10.0)     # sigma 0.02 m/s^2 at 100 Hz
    assert data['accelerometer_random_walk'] is None
    for unknown in ((-1.0,) + (0.0,) * 8, (0.0,) * 9, (math.nan,) * 9):
        assert kalibr.PassThroughAccel(unknown, 100.0).noise_density() is None


def test_no_white_slope_is_refused_in_one_line():
    fits = {'y': allan.NoiseFigures(math.nan, 1e-5, math.nan, 100.0)}
    with pytest.raises(ValueError, match='axis y: the Allan fit found no white-noise') as exc:
        kalibr.from_allan(fits, 600.0, 200.0, '/imu')
    assert '\n' not in str(exc.value)


def test_written_atomically(tmp_path, static_run):
    _, sensor, _ = static_run
    imu = kalibr.from_model(sensor.designs, 200.0, '/imu')
    path = tmp_path / 'imu.yaml'
    path.write_text('old\n')
    kalibr.write(path, imu, 'header')
    assert path.read_text() == kalibr.yaml_text(imu, 'header')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['imu.yaml']
    with pytest.raises(FileError, match='does not exist'):
        kalibr.write(tmp_path / 'missing' / 'imu.yaml', imu)
    bad = kalibr.ImuNoise('/imu', 200.0, math.nan, 0.0, None, None)
    with pytest.raises(ValueError, match='gyroscope_noise_density'):
        kalibr.write(tmp_path / 'imu_measured.yaml', bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['imu.yaml']


def test_measured_flicker_maps_as_the_configured_one():
    """White noise N plus the model's flicker B (its own process, :class:`ElectronicsNoise`), 3000 tau* at
    10 Hz: the measured file's random walk is the configured B's equivalent within 30 % (K_B goes as B^2,
    and B from a floor scatters by several percent)."""
    from ringgyro_ros.physics.noise import ElectronicsNoise, NoiseConfig

    rate, n_arw, b = 10.0, 1e-4, 2e-5
    duration = 3000.0 * (n_arw / (allan.BIAS_INSTABILITY_FACTOR * b)) ** 2
    n = int(duration * rate)
    flicker = ElectronicsNoise(NoiseConfig(bias_instability_rad_s=b), 1.0 / rate, np.random.SeedSequence([1, 5]))
    w = flicker.next(n) + n_arw * math.sqrt(rate) * np.random.default_rng(1).standard_normal(n)
    taus, sig, _ = allan.overlapping_adev(w, 1.0 / rate)
    imu = kalibr.from_allan({'z': allan.fit_figures(taus, sig, duration_s=duration)}, duration, rate, '/imu')
    assert imu.gyroscope_noise_density == pytest.approx(n_arw, rel=0.05)
    assert imu.gyroscope_random_walk == pytest.approx(kalibr.equivalent_random_walk(n_arw, b), rel=0.30)


def test_flicker_part_removes_the_white_and_walk_minimum():
    n_arw, k = 1e-3, 1e-5
    sigma_min = math.sqrt(2.0 * n_arw * k / math.sqrt(3.0))        # white + walk alone
    assert kalibr.flicker_part(n_arw, sigma_min / allan.BIAS_INSTABILITY_FACTOR, k) == pytest.approx(0.0, abs=1e-12)
    floor_b = 3e-5                                                   # and with a flicker floor of its own
    total = math.sqrt(sigma_min**2 + (allan.BIAS_INSTABILITY_FACTOR * floor_b) ** 2) / allan.BIAS_INSTABILITY_FACTOR
    assert kalibr.flicker_part(n_arw, total, k) == pytest.approx(floor_b, rel=1e-12)
    assert kalibr.flicker_part(n_arw, floor_b, None) == pytest.approx(floor_b, rel=1e-12)


def test_a_noise_free_model_says_so():
    from ringgyro_ros.physics.sensor import GyroSensor

    config = sensor_config(resolve({}, [('axes', ['z']), ('noise.enabled', False)]))
    imu = kalibr.from_model(GyroSensor(config).designs, config.output_rate_hz, '/imu')
    assert imu.gyroscope_noise_density == 0.0 and imu.gyroscope_random_walk == 0.0
    assert 'noise-free' in imu.notes['gyroscope_noise_density']
    assert 'does not wander' in imu.notes['gyroscope_random_walk']
