"""sense.mode whole_angle in the kernel, through GyroSensor, against the closed forms of docs/whole_angle.md
(angular gain, rate output, step response, noise) and across the two fidelities; the mode's own figures
are held to independent expressions, never to the simulation's output."""
import math

import numpy as np
import pytest

from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.design import design_ring
from ringgyro_ros.physics.profiles import parse_profile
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



def _fast_run(fast, profile, duration_s):
    """(pattern angles, rate estimates, the kernel's counts: steps, fast intervals, anchors, linearisations)
    of the envelope's whole-angle ring, noise off, through ``profile``, with ``state.fast`` at ``fast``."""
    p = parse_profile(profile)
    sensor = GyroSensor(_config(**{'sense.range_rad_s': 40.0}), p(0.0))
    sensor.bank.state.fast[:] = fast
    counts = np.zeros(4)
    angles, rates = [], []
    for t_end in np.arange(1, int(duration_s) + 1, dtype=float):
        _, blocks = sensor.advance_blocks(float(t_end), p(t_end), rate_fn=p.at)
        angles.append(blocks[0].pattern_angle_rad)
        rates.append(blocks[0].estimated_rate_rad_s)
        counts += sensor.bank.counts.sum(axis=0)
    return np.concatenate(angles), np.concatenate(rates), counts


@pytest.mark.parametrize('fast', [1.0, 2.0], ids=['one_interval', 'composed'])
@pytest.mark.parametrize('profile, duration_s, angle_tol, rate_tol, lin_share, step_share', [
    ('const:1.0', 8.0, 1e-6, 2e-6, 1e-2, 1.0),         # 2.3e-7 rad, 5.5e-7 rad/s; 54 linearisations in 16375
    ('sine:0.5:2.0:1.0', 4.0, 1e-6, 1e-5, 1e-2, 1.0),  # 1.3e-7 rad, 2.0e-6 rad/s (the rate moving 6 rad/s^2)
    ('const:30.0', 4.0, 1e-6, 3e-6, 0.2, 1.0),         # 4.1e-8 rad, 1.0e-6 rad/s; the modal angle turns 15 rad/s
    ('const:0.0', 4.0, 1e-9, 1e-9, 1e-2, 0.25),        # the pattern at rest: spanned (0.2 steps per interval)
])
def test_fast_path_agrees_with_rk4_on_every_step(profile, duration_s, angle_tol, rate_tol, lin_share, step_share,
                                                 fast):
    """Whole-angle's locked control intervals on the envelope's affine fast path (kernel/rg_affine.c: B_u over
    the drive electrodes' turning phasor and the forcer phasor), one interval a step or offered the spans
    (kernel/rg_compose.c), against RK4 on every interval (``state.fast = 0``), the reference integration of
    the same averaged equations: the pattern angle within ``angle_tol`` [rad] and the rate estimate within
    ``rate_tol`` [rad/s] on every sample, far inside this file's 1e-4 of the rate. The fast path must carry
    the run: nearly every interval on it, linearisations at most ``lin_share`` of them (the pattern's turn
    moves the state out of the linearisation's region), anchors at most one an interval; composed, steps at
    most ``step_share`` of the intervals (a turning pattern moves the envelopes beyond the spans' drift
    bound, so its intervals go one by one; one at rest is spanned)."""
    got_angle, got_rate, counts = _fast_run(fast, profile, duration_s)
    ref_angle, ref_rate, ref_counts = _fast_run(0.0, profile, duration_s)
    assert ref_counts[1] == 0
    steps, fast_steps, anchors, linearisations = counts
    intervals = ref_counts[0]
    assert steps <= (step_share if fast == 2.0 else 1.0) * intervals
    assert fast_steps > 0.99 * intervals
    assert anchors <= fast_steps and linearisations < lin_share * intervals
    assert np.all(np.isfinite(got_angle)) and np.all(np.isfinite(got_rate))
    assert np.max(np.abs(got_angle - ref_angle)) < angle_tol
    assert np.max(np.abs(got_rate - ref_rate)) < rate_tol

# ---- the angle-dependent errors (docs/whole_angle.md section 4), envelope, noise-free -------------------------

def _angles(rings):
    return _series(rings, 'pattern_angle_rad')


def _drift(rings, k, rate, t_o=0.005, skip=5):
    """(mid angles, d theta / dt + k Omega) per sample pair from sample ``skip`` on [rad], [rad/s]."""
    th = _angles(rings)
    return 0.5 * (th[1:] + th[:-1])[skip:], (np.diff(th) / t_o + k * rate)[skip:]


def _mean_output(rings, k, skip=20, period_rad=math.pi / 2.0, t_o=0.005):
    """The output's mean over whole periods of the pattern's 4 theta drift, -(theta_1 - theta_0) / (k (t_1 -
    t_0)) between the first sample (from ``skip``) and the interpolated time the pattern is whole periods on."""
    th = _angles(rings)[skip:]
    t = t_o * np.arange(len(th))
    periods = math.floor(abs(th[-1] - th[0]) / period_rad)
    target = th[0] + math.copysign(periods * period_rad, th[-1] - th[0])
    t1 = np.interp(target, th[::-1], t[::-1]) if th[-1] < th[0] else np.interp(target, th, t)
    return -(target - th[0]) / (k * t1), periods


@pytest.mark.parametrize('inertia, axis_deg', [('radial', 10.0), ('full', -25.0)])
def test_damping_split_drift_against_angle(inertia, axis_deg):
    """d theta / dt + k Omega = (Delta(1/tau) / (2n)) sin 2n(theta - theta_tau): amplitude and phase fitted."""
    split, rate, k = 0.5, 10.0, BRYAN_GAIN[inertia]
    rings, _ = _run(_config(**{'model.inertia': inertia, 'imperfection.damping_split_per_s': split,
                               'imperfection.damping_axis_deg': axis_deg, 'sense.range_rad_s': 20.0}),
                    [(0.7, rate)], rate)
    mid, drift = _drift(rings, k, rate)
    s, c = np.linalg.lstsq(np.column_stack([np.sin(4 * mid), np.cos(4 * mid)]), drift, rcond=None)[0]
    assert math.hypot(s, c) == pytest.approx(split / 4.0, rel=0.02)
    assert math.degrees(math.atan2(-c, s) / 4.0) == pytest.approx(axis_deg, abs=2.0)


def test_lock_in_threshold_from_the_slip_rate():
    """Above Omega_L = Delta(1/tau) / (2 n k) the mean output over whole slips is sqrt(Omega^2 - Omega_L^2):
    Omega_L from it at 1.5 and 2 Omega_L."""
    split, k = 8.0, BRYAN_GAIN['radial']
    lock_in = split / (4.0 * k)
    config = _config(**{'imperfection.damping_split_per_s': split, 'sense.range_rad_s': 20.0})
    for factor in (1.5, 2.0):
        rate = factor * lock_in
        rings, _ = _run(config, [(2.0, rate)], rate)
        mean, periods = _mean_output(rings, k)
        assert periods >= 2
        assert math.sqrt(rate ** 2 - mean ** 2) == pytest.approx(lock_in, rel=0.05)


def test_locked_below_the_threshold_and_virtual_precession_frees_it():
    """At Omega_L / 2 the pattern locks where -k Omega + D sin 4 theta = 0 on the stable side (the output reads
    0); with Omega_v = 10 Omega_L it reads sqrt((Omega + Omega_v)^2 - Omega_L^2) - Omega_v over whole slips."""
    split, k = 8.0, BRYAN_GAIN['radial']
    lock_in = split / (4.0 * k)
    rate = 0.5 * lock_in
    params = {'imperfection.damping_split_per_s': split, 'sense.range_rad_s': 20.0}
    rings, _ = _run(_config(**params), [(3.0, rate)], rate)      # it settles at 4 D cos(4 theta) = 6.9 /s
    locked = (-math.pi - math.asin(k * rate / (split / 4.0))) / 4.0       # 4 theta = -pi - asin(k Omega / D)
    assert rings[-1].pattern_angle_rad == pytest.approx(locked, abs=1e-3)
    assert np.max(np.abs(_series(rings, 'estimated_rate_rad_s')[-20:])) < 1e-3
    virtual = 10.0 * lock_in
    rings, _ = _run(_config(**params, **{'sense.virtual_rate_rad_s': virtual}), [(1.0, rate)], rate)
    mean, periods = _mean_output(rings, k)
    assert periods >= 5
    expected = math.sqrt((rate + virtual) ** 2 - lock_in ** 2) - virtual
    assert mean - virtual == pytest.approx(expected, abs=1e-3)


def _quadrature_run(**params):
    config = _config(**{'imperfection.frequency_split_hz': 0.5, 'model.nonlinear': False, **params})
    return config


def test_quadrature_loop_holds_q_and_the_residual_drift_is_the_splits():
    """0.5 Hz split at 20 deg, 1 rad/s, the loop on: Q/E <= 1e-3 (the loop model's Delta w 2nk Omega /
    (sqrt(lam^2 + (2nk Omega)^2) sqrt(kp^2 + (2nk Omega)^2)) within 5 %), and the drift is the split's
    -(Delta w / 2n) (Q / sqrt(E^2 - Q^2)) cos 2n(theta - theta_w) at each sample (rms within 2 %). Without
    gamma (model.nonlinear false), whose elliptic precession adds its own Q term (section 5)."""
    rate, k, n, axis = 1.0, BRYAN_GAIN['radial'], 2, math.radians(20.0)
    dw = 2.0 * math.pi * 0.5
    config = _quadrature_run(**{'imperfection.stiffness_axis_deg': 20.0})
    rings, _ = _run(config, [(3.0, rate)], rate)
    q = _series(rings, 'pattern_quadrature_m2') / _series(rings, 'pattern_energy_m2')
    design = design_ring(config, 'z')
    lam, kp = design.decay_rate_per_s, design.loop_gains['quadrature'][0]
    w = 2 * n * k * rate
    bound = dw * w / (math.hypot(lam, w) * math.hypot(kp, w))
    assert np.max(np.abs(q[40:])) <= 1e-3
    assert np.max(np.abs(q[40:])) == pytest.approx(bound, rel=0.05)
    mid, drift = _drift(rings, k, rate, skip=40)
    qm = (0.5 * (q[1:] + q[:-1]))[40:]
    expected = -(dw / (2 * n)) * qm / np.sqrt(1.0 - qm ** 2) * np.cos(2 * n * (mid - axis))
    assert np.sqrt(np.mean((drift - expected) ** 2)) < 0.02 * np.sqrt(np.mean(expected ** 2))


def test_quadrature_loop_off_the_drift_grows_as_derived():
    """At rest, 2n(theta - theta_w) = pi/4, no quadrature force: Q/E = (Delta w / lam) sin 2n(theta - theta_w)
    (1 - e^{-lam t}) (within 3 %) and the drift is -(Delta w / 2n) (Q / sqrt(E^2 - Q^2)) cos 2n(theta -
    theta_w) (rms within 2 %): 0.05 rad/s at 0.5 Hz."""
    k, n = BRYAN_GAIN['radial'], 2
    dw = 2.0 * math.pi * 0.5
    axis = -math.pi / 16.0
    config = _quadrature_run(**{'imperfection.stiffness_axis_deg': math.degrees(axis), 'sense.quadrature_loop': False})
    rings, _ = _run(config, [(0.3, 0.0)])
    t_o = 1.0 / config.output_rate_hz
    th = _angles(rings)
    q = _series(rings, 'pattern_quadrature_m2') / _series(rings, 'pattern_energy_m2')
    lam = design_ring(config, 'z').decay_rate_per_s
    t = t_o * np.arange(1, len(th) + 1) - 0.5 * t_o
    expected_q = (dw / lam) * np.sin(2 * n * (th - axis)) * (1.0 - np.exp(-lam * t))
    assert np.max(np.abs(q[5:] / expected_q[5:] - 1.0)) < 0.03
    mid, drift = _drift(rings, k, 0.0)
    qm = (0.5 * (q[1:] + q[:-1]))[5:]
    expected = -(dw / (2 * n)) * qm / np.sqrt(1.0 - qm ** 2) * np.cos(2 * n * (mid - axis))
    assert np.sqrt(np.mean((drift - expected) ** 2)) < 0.02 * np.sqrt(np.mean(expected ** 2))
    assert np.mean(drift[-10:]) == pytest.approx(-(dw ** 2 / (4 * n * lam)) * math.sin(math.pi / 2.0), rel=0.05)


def _brownian_arw(config, axis='z'):
    """N = sigma_e / (nu a0) [rad/sqrt(s)], sigma_e = sqrt(k_B T c) / (omega m0) (docs/model.md section 9,
    docs/whole_angle.md section 7), from the ring's coefficients."""
    design = design_ring(config, axis)
    c = design.coeffs
    sigma_e = math.sqrt(K_B_J_K * config.noise.temperature_k * c.c) / (design.drive_omega_rad_s * c.m0)
    return sigma_e / (c.g1 / (2.0 * c.m0) * design.point.drive_amplitude_m)


def test_angle_random_walk_is_the_brownian_floor():
    """The Brownian force alone (no pickoff or electronics noise): the integrated output's increments over
    tau = 50 ms, differences of two window means of a random walk, have variance N^2 (tau - T_o / 3); three
    rings x 20 s (1200 increments: the estimate's own scatter is 4 %)."""
    config = sensor_config(resolve({'axes': ['x', 'y', 'z'], 'fidelity': 'envelope', 'sense.mode': 'whole_angle',
                                    'noise.pickoff_density_m_rthz': 0.0, 'noise.seed': 7}))
    sensor = GyroSensor(config)
    samples = sensor.advance_to(20.0, (0.0, 0.0, 0.0))
    t_o = 1.0 / config.output_rate_hz
    m = 10
    increments = []
    for ring in range(3):
        est = np.array([s.rings[ring].estimated_rate_rad_s for s in samples])[20:]
        angle = np.cumsum(est) * t_o
        increments.append(np.diff(angle[::m]))
    var = np.var(np.concatenate(increments))
    arw = _brownian_arw(config)
    expected = arw ** 2 * (m * t_o - t_o / 3.0)
    assert var == pytest.approx(expected, rel=0.2)


def test_a_restarted_ring_reads_from_its_new_start():
    """A ring that stopped and restarts on a drive change starts its pattern angle again from the drive axis:
    the first sample after it reads the rate within its start's transient (1 %, as at the sensor's own start),
    not the jump back to 0 (-10 rad/s here, clipped at the range), the later ones within 1e-3."""
    rate = 3.0
    config = _config(**{'sense.range_rad_s': 10.0})
    sensor = GyroSensor(config, (0.0, 0.0, rate))
    sensor.advance_to(0.1, (0.0, 0.0, rate))
    sensor.bank.state.stop[0] = 1.0                       # as if it had pulled in
    sensor.set_drive(v_ac_v=0.1)
    rings = [s.rings[0] for s in sensor.advance_to(0.2, (0.0, 0.0, rate))]
    est = _series(rings, 'estimated_rate_rad_s')
    assert rings[0].pattern_angle_rad == pytest.approx(-BRYAN_GAIN['radial'] * rate * 0.0025, abs=1e-4)
    assert abs(est[0] - rate) < 1e-2 * rate
    assert np.max(np.abs(est[1:] - rate)) < 1e-3 * rate
