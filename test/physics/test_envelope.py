"""The envelope (cycle-averaged) model against analytic figures and against the carrier model.

The carrier model integrates every drive cycle and is the reference here; the analytic
checks (free decay, the Duffing backbone, harmonic balance) are independent of both.
"""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import linear
from ringgyro_ros.physics.envelope import run_fixed
from ringgyro_ros.physics.model import ELECTRODE_COLUMNS, ModalCoefficients, RingConfig
from ringgyro_ros.physics.profiles import parse_profile
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor

NO_ELECTRODES = np.zeros((0, len(ELECTRODE_COLUMNS)))


def make(fidelity, **over):
    """One z ring, noise off (these tests compare deterministic dynamics)."""
    return sensor_config(resolve({}, [*OPEN_LOOP, ('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                                      *over.items()]))


def series(fidelity, profile, duration_s, tick_s=1e-3, **over):
    """(t, estimate, drive amplitude, status) of one ring on a profile, advanced every tick_s."""
    p = parse_profile(profile)
    sensor = GyroSensor(make(fidelity, **over), p(0.0))
    out = []
    t = 0.0
    while t < duration_s - 1e-12:
        t = min(t + tick_s, duration_s)
        out += sensor.advance_to(t, p(t))
    r = [s.rings[0] for s in out]
    return (np.array([s.t_s for s in out]), np.array([x.estimated_rate_rad_s for x in r]),
            np.array([x.drive_amplitude_m for x in r]), np.array([x.status for x in r]))


CUSTOM_WITH_DC_PULL = {
    # an unbalanced pickoff bias: a static deflection of B the envelope model carries as B0
    'electrodes.layout': 'custom', 'electrodes.custom.angle_deg': [0.0, 90.0, 45.0, 135.0],
    'electrodes.custom.v_dc_v': [5.0, 5.0, 3.0, 5.0], 'electrodes.custom.v_ac_v': [0.1, 0.1, 0.0, 0.0],
    'electrodes.custom.phase_deg': [0.0, 180.0, 0.0, 0.0]}


@pytest.mark.parametrize('profile, over', [
    ('const:0.5', {}),
    ('const:-3.0', {}),
    ('step:0.2:1.0', {}),
    ('sine:1.0:2.0:0.5', {}),
    ('const:0.5', {'model.nonlinear': False}),
    ('const:0.5', {'electrodes.layout': 'drive_only'}),       # modes split by 12.4 rad/s
    ('const:0.5', CUSTOM_WITH_DC_PULL),
    ('const:0.5', {'model.formulation': 'paper'}),
])
def test_rate_estimate_agrees_with_the_carrier_model(profile, over):
    """Issue goal: within 0.5 % of the rate in the linear regime. Measured: 2e-6 of the rate
    for constant rates and steps, 1.4e-4 on a 2 Hz sine (the carrier's one-cycle boxcar delays
    its estimate by half a drive period, 13 us, the envelope model has no such delay)."""
    t, est_c, amp_c, st_c = series('carrier', profile, 0.6, **over)
    _, est_e, amp_e, st_e = series('envelope', profile, 0.6, **over)
    settled = t > 0.3
    scale = max(np.max(np.abs(est_c[settled])), 0.1)
    assert np.all(st_c[settled] == Status.OK) and np.all(st_e[settled] == Status.OK)
    assert np.max(np.abs(est_e[settled] - est_c[settled])) < 5e-4 * scale
    np.testing.assert_allclose(amp_e[settled], amp_c[settled], rtol=1e-5)


F0_HZ = 38871.949    # drive-mode resonance at a small amplitude, default electrodes [Hz]


@pytest.mark.parametrize('detune_hz', [-6.0, -3.0, 0.0, 3.0, 6.0, 9.0])
def test_duffing_response_curve_agrees_with_carrier_and_harmonic_balance(detune_hz):
    """0.5 V AC: the backbone bends by about 2 half-bandwidths (3.9 Hz each). Driven from rest
    at fixed frequencies, both models reach the same branch; the issue asks 2 % on the drive
    amplitude, measured about 1e-4 between the models and 3e-3 against harmonic balance."""
    over = {'drive.v_ac': 0.5, 'drive.frequency_hz': F0_HZ + detune_hz, 'start.steady_state': False}
    _, _, amp_c, _ = series('carrier', 'const:0.0', 0.8, tick_s=0.05, **over)
    _, _, amp_e, _ = series('envelope', 'const:0.0', 0.8, tick_s=0.05, **over)
    assert amp_e[-1] == pytest.approx(amp_c[-1], rel=0.02)
    assert amp_e[-1] == pytest.approx(amp_c[-1], rel=1e-3)
    config = make('envelope', **over)
    ring = GyroSensor(config).designs[0]
    point = linear.operating_point(ring.coeffs, ring.table, 2.0 * math.pi * (F0_HZ + detune_hz))
    assert amp_e[-1] == pytest.approx(point.drive_amplitude_m, rel=0.02)


def test_large_drive_jumps_to_the_same_lower_branch_as_the_carrier():
    """Gap 20 um, 40 V DC, 20 V AC: started on the linear orbit (4 um), both fall to the lower
    Duffing branch (the carrier reaches 7 nm)."""
    over = {'electrodes.gap_m': 20e-6, 'drive.v_dc': 40.0, 'sense.pickoff_bias_v': 40.0, 'drive.v_ac': 20.0}
    _, _, amp_c, _ = series('carrier', 'const:0.0', 0.6, tick_s=0.05, **over)
    _, _, amp_e, _ = series('envelope', 'const:0.0', 0.6, tick_s=0.05, **over)
    assert amp_c[-1] < 1e-7 and amp_e[-1] == pytest.approx(amp_c[-1], rel=0.02)


def _free_envelope(amplitude_m, drive_omega, duration_s, steps, **ring_kw):
    """Run the bare envelope kernel (no electrodes) from a = amplitude, in steps of duration / steps;
    return a(t) at the step ends, recovered from the state there: a e^{i phi} = A - i A' / w."""
    coeffs = ModalCoefficients.from_ring(RingConfig(**ring_kw))
    h = duration_s / steps
    marks = h * np.arange(1, steps + 1)
    rows, state = run_fixed(coeffs, NO_ELECTRODES, drive_omega, [amplitude_m, 0, 0, 0, 0, 0], duration_s, marks,
                            1.0001 * h)
    assert state.stop[0] == 0
    a = (rows.x0[0] - 1j * rows.x1[0] / drive_omega) * np.exp(-1j * drive_omega * marks)
    return marks, a, coeffs


def test_free_decay_and_detuning_are_the_analytic_ones():
    """Linear ring: da/dt = -(c / 2m) a - i (w^2 - w0^2) / (2 w) a exactly (averaging a linear
    oscillator): |a| decays at zeta w0 and the phase turns at (w0^2 - w^2) / (2 w)."""
    ring = RingConfig(nonlinear=False)
    w0 = ring.omega0_rad_s
    wd = w0 * (1.0 + 2e-4)
    t, a, coeffs = _free_envelope(1e-8, wd, 0.1, 200, nonlinear=False)
    decay = coeffs.c / (2.0 * coeffs.m0)
    np.testing.assert_allclose(np.abs(a), 1e-8 * np.exp(-decay * t), rtol=1e-7)
    turn = np.unwrap(np.angle(a))
    np.testing.assert_allclose(turn, (w0**2 - wd**2) / (2.0 * wd) * t, rtol=1e-7)


def test_free_oscillation_follows_the_duffing_backbone():
    """Undamped nonlinear ring at 200 nm: the envelope turns at w_nl - w with
    w_nl^2 = (k + 3/4 k3 a^2) / (m0 (1 + kappa^2 a^2)), the first-order harmonic balance of
    Eq. 12 (an independent, analytic figure; the shift is 7.3 rad/s here)."""
    amp = 2e-7
    ring = RingConfig(damping_ratio=0.0)
    coeffs = ModalCoefficients.from_ring(ring)
    w0 = ring.omega0_rad_s
    w_nl = math.sqrt((coeffs.k + 0.75 * coeffs.k3 * amp**2) / (coeffs.m0 * (1.0 + coeffs.kappa**2 * amp**2)))
    t, a, _ = _free_envelope(amp, w0, 0.05, 100, damping_ratio=0.0)
    np.testing.assert_allclose(np.abs(a), amp, rtol=1e-7)             # no damping: no decay
    rate = np.polyfit(t, np.unwrap(np.angle(a)), 1)[0]
    shift = w_nl - w0
    assert abs(shift) > 1.0
    assert rate == pytest.approx(shift, rel=2e-3)


def test_samples_do_not_depend_on_how_time_is_advanced():
    """A transient from rest at a constant rate, advanced in one call for 0.5 s, or in ticks
    of 1 ms or of 7.3 ms: the same samples within the integrator's tolerance (the step plans
    differ: 12 ms steps with dense output against 1 ms steps). Measured: 1.1e-4 rad/s at the
    first sample (the amplitude rising from zero), 2e-5 rad/s after 0.1 s, 7e-5 on the
    amplitude."""
    results = []
    for tick in (0.5, 1e-3, 7.3e-3):
        t, est, amp, _ = series('envelope', 'const:0.7', 0.5, tick_s=tick, **{'start.steady_state': False})
        results.append((t, est, amp))
    for t, est, amp in results[1:]:
        np.testing.assert_array_equal(t, results[0][0])
        np.testing.assert_allclose(est, results[0][1], atol=3e-4)
        np.testing.assert_allclose(est[20:], results[0][1][20:], atol=5e-5)
        np.testing.assert_allclose(amp, results[0][2], rtol=2e-4)


def test_vectorised_profile_path_matches_linear_interpolation():
    """advance_blocks with the profile evaluated at every RK4 stage (steps refined until the input is
    linear across each to 1e-5 rad/s) agrees with advancing every millisecond, rate linear in
    between, on a 3 Hz sine: within the ticks' own interpolation error, (2 pi 3 Hz)^2 (1 ms)^2 / 8
    = 4.4e-5 rad/s."""
    p = parse_profile('sine:1.0:3.0')
    config = make('envelope')
    a = GyroSensor(config)
    times, blocks = a.advance_blocks(0.5, p(0.5), rate_fn=p.at)
    _, est_ticks, _, _ = series('envelope', 'sine:1.0:3.0', 0.5)
    np.testing.assert_allclose(blocks[0].estimated_rate_rad_s, est_ticks, atol=5e-5)
    assert len(times) == 100


def test_bad_buffers_refused():
    coeffs = ModalCoefficients.from_ring(RingConfig())
    with pytest.raises(ValueError, match='marks'):
        run_fixed(coeffs, NO_ELECTRODES, 1e5, np.zeros(6), 1.0, [0.5, 0.2], 1e-3)
    with pytest.raises(ValueError, match='marks'):
        run_fixed(coeffs, NO_ELECTRODES, 1e5, np.zeros(6), 1.0, [2.0], 1e-3)
    with pytest.raises(ValueError, match='out of its range'):
        run_fixed(coeffs, NO_ELECTRODES, -1.0, np.zeros(6), 1.0, [], 1e-3)


@pytest.mark.parametrize('t_change', [0.7, 1.28])
def test_drive_change_keeps_the_phase_continuous(t_change):
    """set_drive moves the drive frequency (the resonance follows the voltage): the envelope's
    drive phase must stay continuous as the carrier's does. Before the fix the envelope's force
    jumped by (w_old - w_new) t (about pi at 1.28 s) and its estimate swung by +-5 rad/s."""
    out = {}
    for fidelity in ('carrier', 'envelope'):
        sensor = GyroSensor(make(fidelity), (0.0, 0.0, 0.5))
        t = 0.0
        while t < t_change - 1e-9:
            t = round(t + 0.01, 9)
            sensor.advance_to(t, (0.0, 0.0, 0.5))
        sensor.set_drive(v_ac_v=0.15)
        samples = []
        while t < t_change + 0.6 - 1e-9:
            t = round(t + 0.01, 9)
            samples += sensor.advance_to(t, (0.0, 0.0, 0.5))
        out[fidelity] = np.array([[s.rings[0].estimated_rate_rad_s, s.rings[0].drive_amplitude_m] for s in samples])
    np.testing.assert_allclose(out['envelope'][:, 1], out['carrier'][:, 1], rtol=2e-3)
    np.testing.assert_allclose(out['envelope'][:, 0], out['carrier'][:, 0], atol=5e-3)


def test_envelope_gap_is_the_analytic_minimum_over_the_cycle():
    """The envelope's smallest gap is d - (A0 c + B0 s) - |a c + b s| per electrode (its six
    nodes missed up to 13 % of the amplitude): at the default drive it equals the carrier's
    smallest gap over an interval to 1e-4 of the amplitude."""
    gaps = {}
    for fidelity in ('carrier', 'envelope'):
        sensor = GyroSensor(make(fidelity, **{'drive.v_ac': 2.0, 'start.steady_state': False}))
        samples = sensor.advance_to(0.6, (0.0, 0.0, 0.0))
        r = samples[-1].rings[0]
        gaps[fidelity] = (r.min_gap_m, r.drive_amplitude_m)
    gap_c, amp = gaps['carrier']
    assert gaps['envelope'][0] <= gap_c + 1e-4 * amp          # conservative
    assert gaps['envelope'][0] == pytest.approx(gap_c, abs=2e-3 * amp)


def _closed_loop_run(fast, profile, duration_s, **over):
    """(estimates per ring, the kernel's step counts) of the default closed-loop triad, noise off, on the
    affine fast path or with RK4 on every step."""
    p = parse_profile(profile)
    config = sensor_config(resolve({}, [('fidelity', 'envelope'), ('noise.enabled', False), *over.items()]))
    sensor = GyroSensor(config, p(0.0))
    sensor.bank.state.fast[:] = fast
    counts = np.zeros(4)
    estimates = []
    for t_end in np.arange(1, int(duration_s / 2.0) + 1) * 2.0:
        _, blocks = sensor.advance_blocks(float(t_end), p(t_end), rate_fn=p.at)
        estimates.append(np.array([b.estimated_rate_rad_s for b in blocks]))
        counts += sensor.bank.counts.sum(axis=0)
    return np.concatenate(estimates, axis=1), counts


def test_spans_carry_a_noisy_closed_loop_run():
    """With the noise on (the default configuration), the settled intervals between samples are still
    composed (their drift bound allows the noise's own spread): a step per sample and one between, as
    noise-free. The spans' noise statistics are test_noise.py's closed-loop cases."""
    p = parse_profile('const:0.1')
    config = sensor_config(resolve({}, [('fidelity', 'envelope'), ('axes', ['z'])]))
    counts = {}
    for fast in (1.0, 2.0):
        sensor = GyroSensor(config, p(0.0))
        sensor.bank.state.fast[:] = fast
        total = np.zeros(4)
        for t_end in (1.0, 2.0, 3.0):
            sensor.advance_blocks(t_end, p(t_end), rate_fn=p.at)
            total += sensor.bank.counts.sum(axis=0)
        counts[fast] = total
    intervals = counts[1.0][0]
    assert counts[1.0][1] > 0.99 * intervals and counts[2.0][1] > 0.99 * intervals
    assert counts[2.0][0] < 0.25 * intervals


@pytest.mark.parametrize('fast', [1.0, 2.0], ids=['one_interval', 'composed'])
@pytest.mark.parametrize('profile, over, tol, steps_share', [
    ('demo', {}, 5e-7, 0.3),                         # 3.8e-7 / 1.1e-7 (jumps of 0.6 rad/s every 4 s); 0.2 steps
    ('demo', {'start.steady_state': False}, 2e-6, 0.3),  # from rest, through acquisition: 4.4e-7 / 5.8e-7; 0.23
    ('sine:0.5:2.0:0.1', {'axes': ['z']}, 5e-6, 0.9),    # 1.7e-6 / 1.6e-6, the rate moving 6 rad/s^2: 0.78
])
def test_fast_path_agrees_with_rk4_on_every_step(profile, over, tol, steps_share, fast):
    """The locked control intervals' affine model (kernel/rg_envelope.c, docs/model.md section 8), one
    interval a step or composed over the intervals between two samples (kernel/rg_compose.c), against
    the envelope's RK4 on every interval, the reference integration of the same averaged equations:
    the rate estimates within ``tol`` [rad/s], far inside the envelope's agreement with the carrier
    (2e-6 of the rate settled, 1.4e-4 of the amplitude on a 2 Hz sine). The fast path must carry the
    run: most intervals on it, few linearisations; composed, the settled intervals in spans (a step
    per sample and one between: 200 Hz output, 2046 intervals per second, so a share of 0.2 steps per
    interval where all are settled; the noise-free 2 Hz sine moves the envelopes too fast for most).
    RK4's steps are the intervals (or their parts)."""
    got, counts = _closed_loop_run(fast, profile, 8.0, **over)
    exact, exact_counts = _closed_loop_run(0.0, profile, 8.0, **over)
    assert exact_counts[1] == 0
    steps, fast_steps, anchors, linearisations = counts
    intervals = exact_counts[0]
    assert fast_steps > 0.9 * intervals
    assert linearisations < 1e-3 * intervals and anchors < 0.2 * intervals
    if fast == 2.0:
        assert steps < steps_share * intervals
    else:
        assert steps > 0.99 * intervals
    assert np.max(np.abs(got - exact)) < tol
