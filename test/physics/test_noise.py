"""Noise from physics against analytic figures: the thermomechanical limit of the open-loop
matched-mode sensor, the readout limit, the sample variance, and reproducibility.

The references are the closed-form results of docs/model.md section 9 (fluctuation-
dissipation, projection on the envelope); the Allan deviation is computed by
ringgyro_ros.analysis.allan from the simulated rate output.
"""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.analysis import allan
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import noise
from ringgyro_ros.physics.sensor import GyroSensor

RATE_HZ = 200.0


def static_run(fidelity, duration_s, settle_s=0.5, **over):
    """Rate estimates of a z ring at rest (after the thermal noise has built up)."""
    values = resolve({}, [*OPEN_LOOP, ('fidelity', fidelity), ('axes', ['z']), ('noise.seed', 11), *over.items()])
    sensor = GyroSensor(sensor_config(values))
    t, est = [], []
    step = 0.5
    k = 0
    while k * step < duration_s + settle_s - 1e-9:
        k += 1
        times, blocks = sensor.advance_blocks(k * step, (0.0, 0.0, 0.0))
        t.append(times)
        est.append(blocks[0].estimated_rate_rad_s)
    t, est = np.concatenate(t), np.concatenate(est)
    return est[t > settle_s], sensor.designs[0]


def sigma_at(rate, tau_s):
    taus, adev, _ = allan.overlapping_adev(rate, 1.0 / RATE_HZ, [tau_s])
    assert taus[0] == pytest.approx(tau_s)
    return adev[0]


def test_thermomechanical_arw_matches_the_analytic_limit():
    """Brownian noise only: sigma(1 s) against (n / (2 A0)) sqrt(4 k_B T / (m w0 Q)) (the issue's
    figure) through the sense mode's first-order response (the exact Gauss-Markov Allan variance,
    3 % below the white-noise line at 1 s). Issue: 15 %. Eight envelope seeds of 300 s average to
    within 3 % (measured 1 %); one carrier run of 120 s within 15 % (measured 3 %); they agree."""
    over = {'noise.pickoff_density_m_rthz': 0.0}
    sigmas = []
    for seed in range(1, 9):
        env, ring = static_run('envelope', 300.0, **over, **{'noise.seed': seed})
        sigmas.append(sigma_at(env, 1.0))
    car, _ = static_run('carrier', 120.0, **over)
    c = ring.coeffs
    a0 = ring.point.drive_amplitude_m
    q = c.m0 * ring.omega0_rad_s / c.c
    issue_formula = (2 / (2 * a0)) * math.sqrt(4 * noise.BOLTZMANN_J_K * 300.0 / (c.m0 * ring.omega0_rad_s * q))
    arw, pickoff = ring.angle_random_walk()
    assert pickoff == 0.0
    assert arw == pytest.approx(issue_formula, rel=1e-3)        # the same limit (w = w0 to 1e-4)
    pole = ring.sense_pole()
    expected = allan.markov_white_adev(arw, pole.real, [1.0], pole.imag)[0]
    s_env, s_car = float(np.mean(sigmas)), sigma_at(car, 1.0)
    assert s_env == pytest.approx(expected, rel=0.03)
    assert s_car == pytest.approx(expected, rel=0.15)
    assert s_env == pytest.approx(s_car, rel=0.15)              # the two fidelities agree
    # and the slope is the random walk's -1/2 between 0.5 s and 5 s
    taus, adev, _ = allan.overlapping_adev(env, 1.0 / RATE_HZ, [0.5, 5.0])
    slope = math.log(adev[1] / adev[0]) / math.log(taus[1] / taus[0])
    assert slope == pytest.approx(-0.5, abs=0.08)


@pytest.mark.parametrize('layout', ['push_pull', 'drive_only'])
def test_sample_variance_follows_the_sense_pole(layout):
    """The Imu covariance formula against the samples' scatter, matched modes and the drive_only
    layout's 12.6 rad/s split (the complex pole: 1.27x the matched-mode formula there)."""
    rates = [static_run('envelope', 200.0, **{'electrodes.layout': layout, 'noise.seed': s}) for s in (1, 2, 3)]
    ring = rates[0][1]
    measured = np.mean([np.var(r) for r, _ in rates])
    assert measured == pytest.approx(ring.sample_variance(1.0 / RATE_HZ), rel=0.05)


REBALANCE = {'drive.mode': 'pll_agc', 'sense.mode': 'force_rebalance'}


def test_rebalance_sample_variance_matches_its_covariance():
    """Force-to-rebalance passes the Brownian noise through its 50 Hz loop and the readout noise
    through the loop's response to its measurement: the covariance from the sampled loop model
    against the scatter of three 200 s runs (0.0099 rad/s per sample, 2.9x the open loop's)."""
    runs = [static_run('envelope', 200.0, **REBALANCE, **{'noise.seed': s}) for s in (1, 2, 3)]
    ring = runs[0][1]
    assert ring.config.loops.sense_mode == 'force_rebalance'
    measured = np.mean([np.var(r) for r, _ in runs])
    assert measured == pytest.approx(ring.sample_variance(1.0 / RATE_HZ), rel=0.05)


@pytest.mark.parametrize('source, over', [
    ('thermal', {'noise.pickoff_density_m_rthz': 0.0}),
    ('pickoff', {'noise.thermomechanical': False, 'noise.pickoff_density_m_rthz': 1e-12}),
])
def test_rebalance_keeps_the_open_loop_angle_random_walk(source, over):
    """The loop reads the rate from the force: at low frequency the Brownian and the readout ARW are
    the open-loop closed forms (n/(2 A0)) sqrt(4 k_B T/(m w0 Q)) and s_x / (|G| A0), measured as the
    two-sided rate PSD from 0.05 to 0.5 Hz (N^2). Above the sense pole the readout noise rises with
    frequency up to the loop's bandwidth, which puts sigma(1 s) 34 % above N (a finding: such a
    part's ARW is read at longer tau)."""
    rate, ring = static_run('envelope', 400.0, **REBALANCE, **over)
    thermal, pickoff = ring.angle_random_walk()
    expected = thermal if source == 'thermal' else pickoff
    assert expected > 0.0
    x = rate - rate.mean()
    psd = np.abs(np.fft.rfft(x)) ** 2 / (RATE_HZ * len(x))          # two-sided [(rad/s)^2/Hz]
    f = np.fft.rfftfreq(len(x), 1.0 / RATE_HZ)
    band = (f >= 0.05) & (f <= 0.5)
    assert math.sqrt(np.mean(psd[band])) == pytest.approx(expected, rel=0.1)


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_pickoff_arw_matches_the_readout_limit(fidelity):
    """Readout noise only (thermal off), at 1e-12 m/sqrt(Hz): sigma(1 s) = s_x / (|G| A0); white per
    sample, so no filter correction."""
    over = {'noise.thermomechanical': False, 'noise.pickoff_density_m_rthz': 1e-12}
    rate, ring = static_run(fidelity, 200.0 if fidelity == 'envelope' else 40.0, **over)
    thermal, arw = ring.angle_random_walk()
    assert thermal == 0.0
    assert arw == pytest.approx(1e-12 / (abs(ring.gain) * ring.point.drive_amplitude_m))
    assert sigma_at(rate, 1.0) == pytest.approx(arw, rel=0.15)


def test_seeds_reproduce_and_axes_are_independent():
    def run(seed):
        values = resolve({}, [('fidelity', 'envelope'), ('noise.seed', seed)])
        sensor = GyroSensor(sensor_config(values))
        _, blocks = sensor.advance_blocks(2.0, (0.0, 0.0, 0.0))
        return np.array([b.estimated_rate_rad_s for b in blocks])

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    corr = np.corrcoef(a[:, 100:])
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.3)      # x, y, z: their own streams


def test_seed_zero_draws_a_fresh_seed():
    s1 = GyroSensor(sensor_config(resolve({}, [('noise.seed', 0)])))
    s2 = GyroSensor(sensor_config(resolve({}, [('noise.seed', 0)])))
    assert s1.seed > 0 and s2.seed > 0 and s1.seed != s2.seed


def test_noise_off_is_deterministic_and_zero_variance():
    values = resolve({}, [('noise.enabled', False), ('axes', ['z'])])
    sensor = GyroSensor(sensor_config(values), (0.0, 0.0, 0.5))
    _, blocks = sensor.advance_blocks(0.2, (0.0, 0.0, 0.5))
    assert sensor.rate_variance() == 0.0
    np.testing.assert_allclose(blocks[0].estimated_rate_rad_s, 0.5, rtol=1e-4)


def test_white_noise_reads_its_arw_on_every_seed():
    """The N fit on pure white noise over 30 seeds, within 5 % each: no scattered slope at long tau
    may pass for a blue part (review finding: 0.50 on seed 4 with the first joint fit)."""
    for seed in range(30):
        white = np.random.default_rng(seed).standard_normal(400_000) * 0.2
        figures = allan.fit_figures(*allan.overlapping_adev(white, 0.01)[:2])
        assert figures.arw_rad_s_rthz == pytest.approx(0.2 * math.sqrt(0.01), rel=0.05), seed


def test_allan_deviation_of_known_sequences():
    """The estimator itself: white noise of variance s^2 at tau0 gives sigma(tau) = s sqrt(tau0 / tau);
    a random walk of rate increments q per sample gives K = q / sqrt(tau0) on the +1/2 line."""
    rng = np.random.default_rng(3)
    tau0 = 0.01
    white = rng.standard_normal(400_000) * 0.2
    taus, adev, _ = allan.overlapping_adev(white, tau0, [0.1, 1.0, 10.0])
    np.testing.assert_allclose(adev, 0.2 * np.sqrt(tau0 / taus), rtol=0.05)
    figures = allan.fit_figures(*allan.overlapping_adev(white, tau0)[:2])
    assert figures.arw_rad_s_rthz == pytest.approx(0.2 * math.sqrt(tau0), rel=0.05)
    walk = np.cumsum(rng.standard_normal(400_000)) * 1e-4
    taus, adev, _ = allan.overlapping_adev(walk, tau0)
    figures = allan.fit_figures(taus, adev)
    assert figures.rrw_rad_s2_rthz == pytest.approx(1e-4 / math.sqrt(tau0), rel=0.15)
    with pytest.raises(ValueError, match='finite'):
        allan.overlapping_adev([0.0, float('nan'), 1.0, 2.0], tau0)


def electronics_only(fidelity, duration_s, **over):
    quiet = {'noise.thermomechanical': False, 'noise.pickoff_density_m_rthz': 0.0}
    return static_run(fidelity, duration_s, **quiet, **over)[0]


def test_bias_instability_floor_is_0664_b():
    """Flicker only, B = 2e-4 rad/s: a flat Allan floor at sqrt(2 ln 2 / pi) B = 0.664 B (IEEE Std
    952) from 3 s to 100 s, slope 0."""
    b = 2e-4
    rate = electronics_only('envelope', 3000.0, **{'noise.bias_instability_rad_s': b})
    taus, adev, _ = allan.overlapping_adev(rate, 1.0 / RATE_HZ, [3.0, 10.0, 30.0, 100.0])
    np.testing.assert_allclose(adev, allan.BIAS_INSTABILITY_FACTOR * b, rtol=0.15)
    slope = math.log(adev[-1] / adev[0]) / math.log(taus[-1] / taus[0])
    assert abs(slope) < 0.1
    figures = allan.fit_figures(*allan.overlapping_adev(rate, 1.0 / RATE_HZ)[:2], duration_s=3000.0)
    assert figures.bias_instability_rad_s == pytest.approx(b, rel=0.2)


def test_rate_random_walk_rises_as_k_sqrt_tau_over_3():
    k = 1e-5
    rate = electronics_only('envelope', 2000.0, **{'noise.rate_random_walk_rad_s2_rthz': k})
    taus, adev, _ = allan.overlapping_adev(rate, 1.0 / RATE_HZ, [10.0, 30.0, 100.0])
    np.testing.assert_allclose(adev, k * np.sqrt(taus / 3.0), rtol=0.2)
    slope = math.log(adev[-1] / adev[0]) / math.log(taus[-1] / taus[0])
    assert slope == pytest.approx(0.5, abs=0.12)


def test_electronics_noise_is_the_same_in_both_fidelities():
    """Added after demodulation from the same seeded stream: identical sequences."""
    over = {'noise.bias_instability_rad_s': 1e-3, 'noise.rate_random_walk_rad_s2_rthz': 1e-3}
    env = electronics_only('envelope', 2.0, **over)
    car = electronics_only('carrier', 2.0, **over)
    np.testing.assert_allclose(env, car, atol=1e-6)


def test_output_lowpass_is_a_butterworth_and_lsb_quantises():
    """The output stage against scipy.signal (an independent design): same coefficients' response on
    a random sequence; the LSB rounds every valid sample to a multiple of it."""
    from scipy.signal import butter, lfilter, lfilter_zi

    stage = noise.OutputStage(20.0, 0.0, 200.0)
    x = np.random.default_rng(2).standard_normal(500) + 0.3
    y = stage.apply(x, np.ones(500, dtype=bool))
    b, a = butter(2, 20.0, fs=200.0)
    ref, _ = lfilter(b, a, x, zi=lfilter_zi(b, a) * x[0])
    np.testing.assert_allclose(y, ref, rtol=1e-10, atol=1e-12)
    values = resolve({}, [('axes', ['z']), ('output.lsb_rad_s', 1e-3), ('output.lowpass_hz', 30.0)])
    sensor = GyroSensor(sensor_config(values), (0.0, 0.0, 0.5))
    _, blocks = sensor.advance_blocks(0.5, (0.0, 0.0, 0.5))
    est = blocks[0].estimated_rate_rad_s
    np.testing.assert_allclose(est / 1e-3, np.round(est / 1e-3), atol=1e-9)
    assert abs(np.mean(est) - 0.5) < 0.01


def test_output_stage_state_carries_across_calls_and_skips_invalid_samples():
    x = np.random.default_rng(4).standard_normal(300)
    whole = noise.OutputStage(15.0, 0.0, 200.0).apply(x, np.ones(300, dtype=bool))
    stage = noise.OutputStage(15.0, 0.0, 200.0)
    parts = np.concatenate([stage.apply(x[i:i + 7], np.ones(len(x[i:i + 7]), dtype=bool)) for i in range(0, 300, 7)])
    np.testing.assert_allclose(parts, whole, rtol=1e-12, atol=1e-15)
    valid = np.ones(5, dtype=bool)
    valid[2] = False
    out = noise.OutputStage(15.0, 1e-3, 200.0).apply(np.array([0.1, 0.1, 7.0, 0.1, 0.1]), valid)
    assert out[2] == 7.0                                       # invalid: untouched, not filtered


def test_output_rate_change_keeps_the_electronics_processes():
    """set_output_rate retimes the flicker and rate random walk: the walk goes on from where it was."""
    values = resolve({}, [('axes', ['z']), ('fidelity', 'envelope'), ('noise.thermomechanical', False),
                          ('noise.pickoff_density_m_rthz', 0.0), ('noise.rate_random_walk_rad_s2_rthz', 1e-3),
                          ('noise.seed', 3)])
    sensor = GyroSensor(sensor_config(values))
    _, before = sensor.advance_blocks(20.0, (0.0, 0.0, 0.0))
    sensor.set_output_rate(100.0)
    _, after = sensor.advance_blocks(20.05, (0.0, 0.0, 0.0))
    last, first = before[0].estimated_rate_rad_s[-1], after[0].estimated_rate_rad_s[0]
    assert abs(last) > 10 * 1e-3 * math.sqrt(0.01)               # the walk has wandered off zero
    assert abs(first - last) < 5 * 1e-3 * math.sqrt(0.01)        # and continues from there


def test_ar1_recursion_matches_scipy_lfilter():
    """The flicker processes' vectorised AR(1) against scipy.signal.lfilter (an independent
    implementation), from slow (rho near 1) to fast corners."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(0)
    for rho in (0.999999, 0.73, 0.2):
        z = rng.standard_normal(5000)
        ref, _ = lfilter([1.0], [1.0, -rho], z, zi=[rho * 0.5])
        np.testing.assert_allclose(noise._ar1(rho, z, 0.5), ref, rtol=1e-12, atol=1e-12)


def test_fresh_seeds_fit_the_parameter_range():
    """A seed drawn for noise.seed 0 is logged so that it can be set: it must be a valid value."""
    for _ in range(50):
        seed = noise.resolve_seed(0)
        assert 1 <= seed <= 2**31 - 1
        sensor_config(resolve({}, [('noise.seed', seed)]))
