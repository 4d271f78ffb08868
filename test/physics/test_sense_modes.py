"""What each sense mode predicts of itself (its response, settle time, noise, saturation, scale-factor physics),
against independent figures: the closed forms of docs/model.md, a time-domain run of the sampled loop the docs
describe, and simulations of the sensor."""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.analysis import allan, response
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import sense_modes
from ringgyro_ros.physics.design import design_ring
from ringgyro_ros.physics.inputs import BodyInput
from ringgyro_ros.physics.sensor import GyroSensor

REBALANCE = [('sense.mode', 'force_rebalance')]
MODES = {'open_loop': OPEN_LOOP, 'force_rebalance': REBALANCE}


def configured(overrides, **params):
    return sensor_config(resolve(params, [('axes', ['z']), ('fidelity', 'envelope'), *overrides]))


def design(overrides, **params):
    c = configured(overrides, **params)
    return design_ring(c.for_axis('z'), 'z')


def test_the_open_loop_response_is_the_sense_pole():
    """docs/model.md section 9: matched modes, H = lambda / (lambda + j w) with lambda = zeta w0, times the
    decimator's sinc(f T) e^{-j w T / 2}; bandwidth zeta w0 / (2 pi) (3.9 Hz)."""
    ring = design(OPEN_LOOP)
    config = ring.config
    lam = config.ring.damping_ratio * config.ring.omega0_rad_s
    f = np.array([0.3, 3.9, 20.0, 80.0])
    t_out = 1.0 / config.output_rate_hz
    closed = lam / (lam + 2j * math.pi * f) * np.sinc(f * t_out) * np.exp(-1j * math.pi * f * t_out)
    np.testing.assert_allclose(sense_modes.rate_response(ring, f), closed, rtol=2e-3)
    assert ring.sense.bandwidth_hz(ring) == pytest.approx(lam / (2.0 * math.pi), rel=2e-3)


def _sampled_loop_run(f_hz, lam, interval_s, kp, ki, settle_s=0.6, periods=20, substeps=8):
    """The rebalance loop as docs/model.md section 11 states it, run in time: the plant de/dt = -lam e +
    (Omega - r), Omega = cos(2 pi f t), integrated by RK4; every interval T the PI reads the interval's mean of
    e (Simpson), I += ki T mean, and r = I + kp mean is held over the next interval. Returns the fundamental of
    the held r, (2 / D) int r e^{-j w t} dt over whole periods after ``settle_s`` (complex, per frequency)."""
    f = np.asarray(f_hz, dtype=float)
    w = 2.0 * math.pi * f
    h = interval_s / substeps
    e = np.zeros(len(f))
    integ = np.zeros(len(f))
    r = np.zeros(len(f))
    start = settle_s
    end = settle_s + periods / f
    acc = np.zeros(len(f), dtype=complex)
    simpson = np.array([1.0] + [4.0 if k % 2 else 2.0 for k in range(1, substeps)] + [1.0]) / (3.0 * substeps)
    t = 0.0
    while t < end.max():
        es = np.empty((substeps + 1, len(f)))
        es[0] = e
        def rhs(tt, ee, held=r):
            return -lam * ee + np.cos(w * tt) - held

        for k in range(substeps):
            tk = t + k * h
            k1 = rhs(tk, e)
            k2 = rhs(tk + 0.5 * h, e + 0.5 * h * k1)
            k3 = rhs(tk + 0.5 * h, e + 0.5 * h * k2)
            k4 = rhs(tk + h, e + h * k3)
            e = e + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            es[k + 1] = e
        # the held r over [t, t + T], clipped to the window [start, end]: its integral against e^{-j w t}
        lo, hi = np.clip(t, start, end), np.clip(t + interval_s, start, end)
        acc += r * (np.exp(-1j * w * lo) - np.exp(-1j * w * hi)) / (1j * w)
        mean = simpson @ es
        integ = integ + ki * interval_s * mean
        r = integ + kp * mean
        t += interval_s
    return 2.0 * acc / (end - start)


def test_the_rebalance_response_is_the_sampled_loop_run_in_time():
    """The mode's H(f) (the discrete loop model in closed form) against the loop the docs describe, run in
    time: within 5e-5 from 5 to 150 Hz (the run's own floor: its transient and window move it by 3e-5)."""
    ring = design(REBALANCE)
    kp, ki = ring.loop_gains['ftr']
    f = np.array([5.0, 50.0, 150.0])
    run = _sampled_loop_run(f, ring.decay_rate_per_s, ring.interval_s, kp, ki)
    np.testing.assert_allclose(ring.sense.rate_response(ring, f), run, rtol=0.0, atol=5e-5)
    assert abs(ring.sense.rate_response(ring, [ring.sense.bandwidth_hz(ring)])[0]) == pytest.approx(
        1.0 / math.sqrt(2.0), rel=1e-6)
    assert ring.sense.bandwidth_hz(ring) == pytest.approx(ring.config.loops.bandwidth_hz, rel=1e-6)


def test_settle_times():
    """Open loop: the envelope's lag, 4 ln 10 / (zeta w0) (0.38 s); force-to-rebalance its loop's, 4 ln 10 / kp,
    against the sampled loop's own poles (an eigenproblem): no shorter, and within 25 % (kp / (s + kp) is the
    continuous loop; the sampled one decays a little faster); the ring's settle time is the slower of its
    drive's and its sense's."""
    ring = design(OPEN_LOOP)
    zeta_w0 = ring.config.ring.damping_ratio * ring.config.ring.omega0_rad_s
    assert ring.sense.settle_time_s(ring, 4.0) == pytest.approx(4.0 * math.log(10.0) / zeta_w0, rel=2e-3)
    ring = design(REBALANCE)
    # the sampled loop per interval T (docs/model.md section 11), state (e, I, r) with the rate at 0:
    # e' = phi e - g r, mean(e) = (g / T) e - (T - g) / (lam T) r (g = (1 - phi) / lam), I' = I + ki T mean,
    # r' = I' + kp mean; its slowest pole but the lag's own (e^{-lam T}, cancelled by the PI's zero)
    lam, t = ring.decay_rate_per_s, ring.interval_s
    kp, ki = ring.loop_gains['ftr']
    phi = math.exp(-lam * t)
    g = (1.0 - phi) / lam
    mean = np.array([g / t, 0.0, -(t - g) / (lam * t)])
    step = np.array([[phi, 0.0, -g], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    step[1] += ki * t * mean
    step[2] += (ki * t + kp) * mean
    radii = np.sort(np.abs(np.linalg.eigvals(step)))
    assert radii[-1] == pytest.approx(phi, rel=1e-9)
    decay = -math.log(radii[-2]) / t                               # 316 /s at the defaults
    settle = ring.sense.settle_time_s(ring, 4.0)
    assert 4.0 * math.log(10.0) / decay <= settle <= 1.25 * 4.0 * math.log(10.0) / decay   # kp: conservative
    for overrides in (OPEN_LOOP, REBALANCE, [('drive.mode', 'pll_agc'), ('sense.mode', 'open_loop')]):
        ring = design(overrides)
        assert ring.settle_time_s == pytest.approx(max(ring.drive.settle_time_s(ring, 4.0),
                                                       ring.sense.settle_time_s(ring, 4.0)), rel=1e-12)


@pytest.mark.parametrize('mode', sorted(MODES))
def test_allan_prediction_against_a_simulated_record(mode):
    """The mode's Allan deviation of the configured noise against a 100 s static envelope record of the default
    ring from 5 ms (open loop 50 ms) to 2 s, within the estimate's scatter (force-to-rebalance at 5 ms: 7.7e-3
    rad/s predicted and measured, where the open-loop pole would give 1e-3)."""
    config = configured(MODES[mode], **{'noise.seed': 5})
    tau0, data, sensor = allan.simulate_static(config, 100.0)
    ring = sensor.designs[0]
    # open loop from 50 ms: at one 5 ms sample the envelope's record reads 19 % below the pole's Gauss-Markov
    # closed form (N^2 lambda^2 tau / 3 there, the finest scale of the envelope's thermal noise)
    taus = np.array([0.005, 0.05, 0.5, 2.0] if mode == 'force_rebalance' else [0.05, 0.5, 2.0])
    _, measured, _ = allan.overlapping_adev(data['z'], tau0, taus)
    predicted = np.sqrt(ring.sense.allan_variance(ring, taus))
    # three times the estimate's own relative scatter, 1 / sqrt(2 (D / tau - 1)) (IEEE 952 Annex C), at least 5 %
    tolerance = np.maximum(0.05, 3.0 / np.sqrt(2.0 * (100.0 / taus - 1.0)))
    assert np.all(np.abs(measured / predicted - 1.0) < tolerance), (measured, predicted)
    if mode == 'force_rebalance':
        assert predicted[0] > 5.0 * np.sqrt(sense_modes.SENSE_MODES['open_loop'].white_avar(ring, taus[:1]))[0]


@pytest.mark.parametrize('mode', sorted(MODES))
def test_the_ideal_output_is_what_a_noise_free_sensor_reads(mode):
    """:func:`sense_modes.ideal_output` of a moving true rate (a ramp and two sines, 1 and 13 Hz) against the
    noise-free sensor on the same input, started settled: within 1e-4 of the 0.35 rad/s motion (measured 3e-6
    open loop, 3.7e-5 under force-to-rebalance, where the sensor itself departs from its true rate by 0.16 and
    0.06 rad/s)."""
    config = configured(MODES[mode], **{'noise.enabled': False})
    t = np.linspace(0.0, 3.0, 3 * 4000 + 1)
    wave = 0.2 * np.sin(2 * math.pi * 1.0 * t) + 0.1 * np.sin(2 * math.pi * 13.0 * t) + 0.05 * t
    body = BodyInput.points(t, np.column_stack([0.0 * t, 0.0 * t, wave]))
    sensor = GyroSensor(config, (0.0, 0.0, 0.0))
    times, blocks = sensor.advance_blocks(3.0, body.at([3.0])[0], body=body)
    block = blocks[0]
    ideal = sense_modes.ideal_output(sensor.designs[0], block.true_rate_rad_s)
    keep = times > 1.0
    error = block.estimated_rate_rad_s[keep] - ideal[keep]
    assert np.max(np.abs(error)) < 1e-4
    # and far from the true rate itself: the response matters
    assert np.max(np.abs(block.estimated_rate_rad_s[keep] - block.true_rate_rad_s[keep])) > 10 * np.max(np.abs(error))


def test_ideal_output_of_a_constant_and_of_nothing():
    ring = design(REBALANCE)
    np.testing.assert_allclose(sense_modes.ideal_output(ring, np.full(50, 0.3)), 0.3, rtol=1e-9)
    assert len(sense_modes.ideal_output(ring, [])) == 0


def test_the_rebalance_forcer_limit_rule_and_message():
    from ringgyro_ros import kernel

    ring = design(REBALANCE)
    bits = np.array([0, kernel.SAT_BITS['forcer'], kernel.SAT_BITS['forcer'] | kernel.SAT_BITS['agc'],
                     kernel.SAT_BITS['agc']], dtype=float)
    assert ring.sense.at_limit(bits).tolist() == [False, True, True, False]
    assert ring.sense.limit_message(ring.config, 'z') == 'z ring: rebalance forcer at its 2 V limit; estimate not valid'
    assert not design(OPEN_LOOP).sense.at_limit(bits).any()


@pytest.mark.parametrize('nonlinear', [True, False])
def test_the_rebalance_scale_factor_of_the_nonlinear_ring(nonlinear):
    """docs/model.md section 11: u_r's -(kappa/2) A^2 widens the forcers' gap by kappa |a|^2 / 4 on average and
    the command reads high by kappa |a|^2 / (4 gap), kappa = n gamma / (2 r), gamma = n (1 - 1/n^2)^2: 3.0e-7
    at the defaults (gamma = 0: none), as a noise-free rate table measures it."""
    config = configured(REBALANCE, **{'model.nonlinear': nonlinear})
    ring = design_ring(config.for_axis('z'), 'z')
    n = config.ring.mode_number
    kappa = n * n * (1.0 - 1.0 / n ** 2) ** 2 / (2.0 * config.ring.radius_m) if nonlinear else 0.0
    closed = kappa * ring.amplitude_set_m ** 2 / (4.0 * config.electrodes.gap_m)
    assert ring.sense.nonlinear_scale_factor(ring) == pytest.approx(closed, rel=1e-12, abs=1e-20)
    measured = response.linearity(config, np.array([0.5, 2.0]))
    np.testing.assert_allclose(measured, closed, atol=2e-9)
    share, note = ring.sense.scale_factor_physics(ring, config.temperature.k)
    assert share == pytest.approx(1.0 + closed, abs=1e-15) and 'nonlinearity' in note
