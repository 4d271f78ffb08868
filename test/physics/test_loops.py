"""Closed loops (docs/model.md section 11): drive PLL and AGC, force-to-rebalance.

Independent figures: the continuous first-order loop kp / (s + kp) that the discrete design tends
to for a short interval; the computed resonance of the new operating point (harmonic balance)
after a bias step; the AGC's set point; the true rate (at B = 0 the forcer's first harmonic must
equal the Coriolis force g1 Omega w a, so the rebalance command is the rate); the analytic
quadrature of a frequency split, (n/2) 2 pi Df sin(2n theta).
"""
import math

import numpy as np
import pytest

from ringgyro_ros.analysis import response
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import carrier, linear, loops
from ringgyro_ros.physics.model import COL, ROLE_DRIVE
from ringgyro_ros.physics.samples import Message, Status
from ringgyro_ros.physics.sensor import GyroSensor

LAM = 244252.1 / (2 * 5000)           # the default ring's envelope decay rate c / (2 m0) [1/s]


def config(fidelity='envelope', **over):
    return sensor_config(resolve({}, [('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                                      *over.items()]))


# ---- the loop model ----------------------------------------------------------------------------

@pytest.mark.parametrize('bw', [1.0, 50.0, 200.0])
def test_the_design_is_the_continuous_first_order_loop_for_a_short_interval(bw):
    """kp / (s + kp): kp = 2 pi f_bw as the interval goes to 0 (1e-7 s: the delay costs 1e-5)."""
    kp, ki = loops.design_pi(bw, LAM, 1e-7)
    assert kp == pytest.approx(2 * math.pi * bw, rel=5e-4)
    assert ki == pytest.approx(LAM * kp, rel=1e-5)     # (e^{lam T} - 1) / T
    f = np.array([0.1, 1.0, 10.0, 100.0]) * bw
    h, first_order = loops.loop_response(f, LAM, 1e-7, kp, ki), kp / (kp + 2j * math.pi * f)
    np.testing.assert_allclose(np.abs(h), np.abs(first_order), rtol=5e-4)
    # what is left is the interval's delay (of the order of T: 3e-3 rad at 5 kHz)
    assert np.all(np.abs(np.angle(h) - np.angle(first_order)) < 2 * 2 * math.pi * f * 1e-7)


@pytest.mark.parametrize('zeta', [None, 1.0])
@pytest.mark.parametrize('bw', [1.0, 20.0, 200.0])
@pytest.mark.parametrize('lam', [0.0, LAM, 2000.0])
def test_designed_loops_are_stable_with_margin_at_the_corners(bw, lam, zeta):
    """Every bandwidth the descriptors allow, from an undamped ring to Q = 60, at the default
    control interval: poles inside the unit circle, 3 dB down at the bandwidth, phase margin."""
    interval = 10 / 38874.0
    kp, ki = loops.design_pi(bw, lam, interval, zeta)
    assert max(abs(loops.closed_loop_poles(lam, interval, kp, ki))) < 1.0
    assert abs(loops.loop_response([bw], lam, interval, kp, ki)[0]) == pytest.approx(1 / math.sqrt(2), rel=1e-6)
    assert loops.phase_margin_deg(lam, interval, kp, ki) > 45.0


# ---- force-to-rebalance ------------------------------------------------------------------------

@pytest.mark.parametrize('inertia', ['radial', 'full'])
@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_rebalance_reads_the_rate_at_constant_rate(fidelity, inertia):
    """At B = 0 the forcer balances g1 Omega w a exactly: the command is the rate (3e-7 with gamma,
    the gap's mean widening by kappa |a|^2 / 4 at the forcers), with the radial ring's inertia and the
    full one's (model.inertia: the rate scaling follows the Coriolis ratio)."""
    for rate in (0.5, -3.0):
        sensor = GyroSensor(config(fidelity, **{'model.inertia': inertia}), (0.0, 0.0, rate))
        times, blocks = sensor.advance_blocks(0.1, (0.0, 0.0, rate))
        b = blocks[0]
        tail = slice(len(times) // 2, None)
        assert np.all(b.status[tail] == Status.OK)
        np.testing.assert_allclose(b.estimated_rate_rad_s[tail], rate, rtol=2e-6)
        # the sense motion is nulled (what is left decays with the envelope's lag: the loop cancels it)
        open_loop_motion = abs(rate * sensor.designs[0].gain) * b.drive_amplitude_m[tail]
        assert np.all(np.abs(b.sense_in_phase_m[tail]) < 1e-3 * open_loop_motion)


def test_scale_factor_nonlinearity_to_300_deg_s():
    """The issue: under 0.1 % up to 300 deg/s with the default parameters (gamma on). Measured
    about 3e-7 of scale-factor error, its spread over the range 3e-9."""
    rates = np.radians([-294.0, -100.0, -10.0, 1.0, 30.0, 294.0])
    err = response.linearity(config(), rates, settle_time_constants=4.0, average_s=0.05)
    assert np.max(np.abs(err)) < 1e-3
    assert np.max(np.abs(err)) < 2e-6
    assert np.ptp(err) < 1e-7


def test_closed_loop_bandwidth_is_the_configured_one():
    """The issue: -3 dB within 10 % of sense.bandwidth_hz (at a 1 kHz output rate, where the
    decimator's boxcar costs 0.4 % at 50 Hz); the simulated response follows the discrete loop
    model to 0.05 dB and 0.3 deg from 5 to 150 Hz."""
    c = config(output_rate_hz=1000.0)
    f = np.array([5.0, 30.0, 45.0, 50.0, 55.0, 150.0])
    measured = response.measured_response(c, f, periods=3)
    analytic = response.analytic_response(c, f)
    np.testing.assert_allclose(20 * np.log10(np.abs(measured)), 20 * np.log10(np.abs(analytic)), atol=0.05)
    np.testing.assert_allclose(np.degrees(np.angle(measured)), np.degrees(np.angle(analytic)), atol=0.3)
    bw = response.bandwidth_hz(f, measured)
    assert bw == pytest.approx(50.0, rel=0.1)
    assert bw == pytest.approx(50.0, rel=0.01)


def test_carrier_closed_loop_response_is_the_analytic_one():
    """The carrier takes a rate function as linear between its values RATE_FN_STEP_S apart: that
    interpolation passes a sine's fundamental with sinc^2(f dt) and no phase, so the analytic
    response is compared with that factor (3 % at 100 Hz)."""
    c = config('carrier', output_rate_hz=1000.0)
    f = np.array([20.0, 80.0])
    measured = response.measured_response(c, f, periods=2)
    analytic = response.analytic_response(c, f) * np.sinc(f * carrier.RATE_FN_STEP_S) ** 2
    np.testing.assert_allclose(np.abs(measured), np.abs(analytic), rtol=1e-3)
    np.testing.assert_allclose(np.angle(measured), np.angle(analytic), atol=1e-3)


@pytest.mark.parametrize('bw', [1.0, 200.0])
def test_rebalance_is_stable_at_the_bandwidth_corners(bw):
    """A rate step at the loop's slowest and fastest settings: no ringing left, the rate read."""
    sensor = GyroSensor(config(**{'sense.bandwidth_hz': bw}), (0.0, 0.0, 0.0))
    sensor.advance_blocks(0.05, (0.0, 0.0, 0.0))
    sensor.advance_blocks(0.05 + 1e-5, (0.0, 0.0, 2.0))                 # the step
    times, blocks = sensor.advance_blocks(0.05 + 14.0 / (2 * math.pi * bw), (0.0, 0.0, 2.0))
    times, blocks = sensor.advance_blocks(times[-1] + 0.1, (0.0, 0.0, 2.0))
    np.testing.assert_allclose(blocks[0].estimated_rate_rad_s, 2.0, rtol=2e-6)


def test_rebalance_nulls_the_quadrature_of_a_frequency_split():
    """The quadrature loop holds the mismatch-driven motion at zero; its command is the analytic
    quadrature (n/2) 2 pi Df sin(2n theta), and no bias appears."""
    split, axis = 0.05, 22.5
    c = config(**{'imperfection.frequency_split_hz': split, 'imperfection.stiffness_axis_deg': axis,
                  'model.nonlinear': False})
    times, blocks = GyroSensor(c).advance_blocks(0.3, (0.0, 0.0, 0.0))
    b = blocks[0]
    omega_q = 2 / 2 * 2 * math.pi * split * math.sin(math.radians(4 * axis))
    assert abs(b.quadrature_rate_rad_s[-1]) == pytest.approx(omega_q, rel=0.01)
    assert abs(b.estimated_rate_rad_s[-1]) < 1e-3 * omega_q
    assert abs(b.sense_quadrature_m[-1]) < 2e-3 * omega_q * abs(GyroSensor(c).designs[0].gain) * b.drive_amplitude_m[-1]


def test_forcer_limit_is_reported_as_saturation():
    sensor = GyroSensor(config(**{'sense.forcer_v_max_v': 1e-3}), (0.0, 0.0, 0.0))
    times, blocks = sensor.advance_blocks(0.2, (0.0, 0.0, 1.0))      # needs 4 mV of forcer
    b = blocks[0]
    assert b.status[-1] == Status.SATURATED and b.kind[-1] == Message.FORCER
    assert np.all(np.isfinite(b.estimated_rate_rad_s))
    assert 'forcer' in b.messages[Message.FORCER]


# ---- drive loops -------------------------------------------------------------------------------

@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_agc_holds_the_set_point(fidelity):
    """The issue: the amplitude to 1e-4 in steady state; here 1e-7 m, twice what drive.v_ac gives."""
    sensor = GyroSensor(config(fidelity, **{'drive.amplitude_m': 1e-7}), (0.0, 0.0, 1.0))
    times, blocks = sensor.advance_blocks(0.4, (0.0, 0.0, 1.0))
    amp = blocks[0].drive_amplitude_m[times > 0.2]
    assert np.max(np.abs(amp / 1e-7 - 1.0)) < 1e-4
    # the voltage it settles at drives 1e-7 m by harmonic balance too
    design = sensor.designs[0]
    table = design.table.copy()
    table[table[:, COL['role']] == ROLE_DRIVE, COL['vac']] = blocks[0].drive_v_ac_v[-1]
    assert linear.operating_point(design.coeffs, table).drive_amplitude_m == pytest.approx(1e-7, rel=1e-3)


def test_pll_relocks_after_a_bias_step():
    """V_dc 5 -> 20 V softens the drive mode by 190 rad/s (7.8 half-bandwidths): the PLL follows to
    the new resonance (harmonic balance, to 0.1 rad/s), the lock is lost and regained within
    0.5 s (measured 0.28 s), and the drive frequency reported is the PLL's."""
    sensor = GyroSensor(config(**{'drive.amplitude_m': 5e-8}), (0.0, 0.0, 0.0))
    _, blocks = sensor.advance_blocks(0.1, (0.0, 0.0, 0.0))
    before = 2 * math.pi * blocks[0].drive_frequency_hz[-1]
    sensor.set_drive(v_dc_v=20.0)
    times, blocks = sensor.advance_blocks(0.7, (0.0, 0.0, 0.0))
    b = blocks[0]
    design = sensor.designs[0]
    resonance = linear.operating_point(design.coeffs, design.table).drive_omega_rad_s
    assert before - resonance > 150.0
    assert b.drive_frequency_hz[-1] == pytest.approx(resonance / (2 * math.pi), abs=0.02)
    assert not b.drive_locked[0] and b.status[0] == Status.SETTLING
    view = sensor.status()[0]
    relock = view.time_to_lock_s      # from the loss of lock (one interval after the step)
    assert view.drive_locked and 0.0 < relock < 0.5
    assert np.all(b.drive_locked[times > 0.1 + relock + 0.01])
    assert abs(b.drive_phase_rad[-1] + math.pi / 2) < loops.LOCK_PHASE_RAD       # pickoff 90 deg behind


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_acquisition_from_rest(fidelity):
    """From rest at the computed resonance: the AGC rises at its voltage limit, the PLL locks once
    there is a phase to measure, the lock time is reported, then the rate is read."""
    c = config(fidelity, **{'start.steady_state': False, 'drive.amplitude_m': 5e-8})
    sensor = GyroSensor(c, (0.0, 0.0, 1.0))
    times, blocks = sensor.advance_blocks(0.6, (0.0, 0.0, 1.0))
    view, b = sensor.status()[0], blocks[0]
    t_lock = view.time_to_lock_s      # acquisition began at t = 0
    assert 0.0 < t_lock < 0.5
    assert b.status[0] == Status.SETTLING
    done = times > max(t_lock, view.settled_after_s) + 0.05
    assert np.all(b.status[done] == Status.OK)
    np.testing.assert_allclose(b.estimated_rate_rad_s[done], 1.0, rtol=1e-5)


def test_pll_starts_from_an_offset_frequency():
    """drive.frequency_hz is where the PLL starts: 20 Hz off resonance (3 bandwidths) it pulls in."""
    c0 = config()
    f0 = GyroSensor(c0).designs[0].drive_omega_rad_s / (2 * math.pi)
    sensor = GyroSensor(config(**{'drive.frequency_hz': f0 + 20.0}))
    times, blocks = sensor.advance_blocks(0.8, (0.0, 0.0, 0.0))
    assert blocks[0].drive_frequency_hz[-1] == pytest.approx(f0, abs=1e-3)
    assert blocks[0].drive_locked[-1]


# ---- refusals ----------------------------------------------------------------------------------

@pytest.mark.parametrize('over, words', [
    ({'model.formulation': 'paper'}, 'formulation consistent'),
    ({'electrodes.layout': 'drive_only', 'drive.mode': 'open_loop'}, 'layout push_pull'),
    ({'drive.amplitude_m': 1e-5}, 'drive.v_ac_max_v'),
    ({'sense.bandwidth_hz': 500.0}, 'sense.bandwidth_hz'),
])
def test_unusable_loop_settings_are_refused(over, words):
    with pytest.raises(ConfigError, match=words):
        GyroSensor(config(**over))


@pytest.mark.parametrize('density', [1e-12, 5e-12, 2e-11])
def test_lock_holds_under_readout_noise(density):
    """The lock detector reads the errors low-passed over 5 ms, against thresholds 6 filtered
    standard deviations of the readout noise above zero: at 1e-12 m/sqrt(Hz) a single interval's
    phase scatters by 9e-4 rad, at 2e-11 by 0.018 rad (review findings: no lock ever, then none
    beyond 3e-12)."""
    for seed in (1, 3):
        sensor = GyroSensor(config(**{'noise.enabled': True, 'noise.seed': seed,
                                      'noise.pickoff_density_m_rthz': density}))
        times, blocks = sensor.advance_blocks(2.0, (0.0, 0.0, 0.0))
        # (at 2e-11 the readout's blue noise reaches the 300 deg/s range now and then: saturated)
        assert np.all(blocks[0].drive_locked) and not np.any(blocks[0].status == Status.SETTLING)


def test_pll_recovers_from_a_shift_beyond_its_range():
    """V_dc 5 -> 200 V moves the resonance by 8.6 %, beyond the 2 % range about the old centre: the PLL
    re-centres on the new computed resonance, starts at the edge of its range and pulls in."""
    sensor = GyroSensor(config(**{'drive.amplitude_m': 5e-8}))
    sensor.advance_blocks(0.05, (0.0, 0.0, 0.0))
    sensor.set_drive(v_dc_v=200.0)
    _, blocks = sensor.advance_blocks(1.5, (0.0, 0.0, 0.0))
    design = sensor.designs[0]
    resonance = linear.operating_point(design.coeffs, design.table).drive_omega_rad_s
    # at 200 V the harmonic balance's resonance is 3 rad/s (0.13 half-bandwidths) off the model's own
    assert 2 * math.pi * blocks[0].drive_frequency_hz[-1] == pytest.approx(resonance, abs=0.2 * LAM)
    assert sensor.status()[0].drive_locked


def test_a_refused_drive_change_changes_no_ring():
    """Cold (100 K) with weak pickoff bias, 495 V pulls in the perfect design ring (at the reference
    temperature) but not the operating one: refused before any ring changes (review finding)."""
    sensor = GyroSensor(config(**{'temperature.k': 100.0, 'sense.pickoff_bias_v': 0.5, 'axes': ['x', 'y', 'z']}))
    before = sensor.config
    with pytest.raises(ConfigError):
        sensor.set_drive(v_dc_v=495.36)
    assert sensor.config == before
    assert all(d.electrode_config.v_dc_v == 5.0 and d.config == before for d in sensor.designs)


def test_refusals_leave_the_sensor_as_it_was():
    """A drive the AGC cannot hold is refused with a reason, before anything changes."""
    with pytest.raises(ConfigError, match='needs a drive to hold'):
        GyroSensor(config(**{'drive.v_ac': 0.0}))
    with pytest.raises(ConfigError, match='pickoff_bias_v > 0'):
        GyroSensor(config(**{'sense.pickoff_bias_v': 0.0}))
    sensor = GyroSensor(config(**{'drive.amplitude_m': 5e-8}))
    before = sensor.config
    for change in ({'v_dc_v': 0.3}, {'v_dc_v': 0.0}):
        with pytest.raises(ConfigError):
            sensor.set_drive(**change)
        assert sensor.config == before
    times, blocks = sensor.advance_blocks(0.1, (0.0, 0.0, 1.0))
    assert blocks[0].status[-1] == Status.OK


def test_time_to_lock_counts_from_a_restart():
    sensor = GyroSensor(config(**{'start.steady_state': False, 'drive.amplitude_m': 5e-8}))
    sensor.advance_blocks(0.6, (0.0, 0.0, 0.0))
    first = sensor.status()[0].time_to_lock_s
    sensor.bank.restart_at(0, 1.0, (0.0, 0.0, 0.0))          # as a drive change restarts a stopped ring
    sensor.advance_blocks(1.6, (0.0, 0.0, 0.0))
    view = sensor.status()[0]
    assert view.drive_locked and view.time_to_lock_s == pytest.approx(first, abs=1e-3)


@pytest.mark.parametrize('drive, sense', [('pll_agc', 'open_loop'), ('open_loop', 'force_rebalance')])
def test_settled_samples_carry_no_drive_transient(drive, sense):
    """One loop open: after a bias step the samples reported ok have settled to 1e-3 (the settle
    time keeps the open sense mode's lag, or the open drive's, and the closed loops' slowest poles)."""
    c = config(**{'sense.mode': sense, 'drive.mode': drive, 'drive.amplitude_m': 5e-8 if drive == 'pll_agc' else 0.0})
    sensor = GyroSensor(c, (0.0, 0.0, 1.0))
    sensor.advance_blocks(0.2, (0.0, 0.0, 1.0))
    sensor.set_drive(v_dc_v=7.0)
    times, blocks = sensor.advance_blocks(1.5, (0.0, 0.0, 1.0))
    ok = blocks[0].status == Status.OK
    assert ok.any()
    # (the settled value itself is 2 % off: 7 V on the drive and 5 V on the pickoffs split the modes,
    # and the open-loop scale factor is sensitive to that)
    settled = blocks[0].estimated_rate_rad_s[-1]
    assert np.max(np.abs(blocks[0].estimated_rate_rad_s[ok] - settled)) < 1e-3 * abs(settled)


@pytest.mark.parametrize('pll_hz, agc_hz', [(1.0, 1.0), (200.0, 200.0), (1.0, 200.0), (200.0, 1.0)])
def test_drive_loops_are_stable_at_the_bandwidth_corners(pll_hz, agc_hz):
    """A bias step at the drive loops' slowest and fastest settings: both settle at the new
    resonance and the set point, and lock."""
    c = config(**{'drive.pll_bandwidth_hz': pll_hz, 'drive.agc_bandwidth_hz': agc_hz, 'drive.amplitude_m': 5e-8})
    sensor = GyroSensor(c)
    sensor.advance_blocks(0.05, (0.0, 0.0, 0.0))
    sensor.set_drive(v_dc_v=6.0)
    slowest = min(pll_hz, agc_hz)
    times, blocks = sensor.advance_blocks(0.05 + 3.0 / slowest + 0.5, (0.0, 0.0, 0.0))
    design = sensor.designs[0]
    resonance = linear.operating_point(design.coeffs, design.table).drive_omega_rad_s
    assert 2 * math.pi * blocks[0].drive_frequency_hz[-1] == pytest.approx(resonance, abs=0.05)
    assert blocks[0].drive_amplitude_m[-1] == pytest.approx(5e-8, rel=1e-4)
    assert sensor.status()[0].drive_locked


def _reference_step_response(lam, interval, kp, ki, jump_tick, ticks, sub=400):
    """The sampled loop integrated tick by tick (exact lag over sub-intervals): r over each interval
    for a unit rate step at the start of interval ``jump_tick``."""
    e = integ = r = 0.0
    out = []
    dt = interval / sub
    decay = math.exp(-lam * dt)
    for k in range(ticks):
        omega = 1.0 if k >= jump_tick else 0.0
        acc = 0.0
        for _ in range(sub):
            e1 = e * decay + (1.0 - decay) / lam * (omega - r)
            acc += 0.5 * (e + e1) * dt
            e = e1
        out.append(r)
        ebar = acc / interval
        integ += ki * interval * ebar
        r = integ + kp * ebar
    return np.array(out)


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_rate_step_response_is_the_sampled_loops(fidelity):
    """A rate jump given as two calls 1 ns apart (as a node sees a new command): the rebalance
    command interval by interval against the tick-by-tick reference of the sampled loop, to 1e-3.
    (The envelope model's first slope of a step once kept the 1 ns ramp's Euler force: 17 % low.)"""
    interval = GyroSensor(config(fidelity)).designs[0].interval_s
    sensor = GyroSensor(config(fidelity, output_rate_hz=1.0 / interval))
    jump = 200 * interval
    sensor.advance_blocks(jump, (0.0, 0.0, 0.0))
    sensor.advance_blocks(jump + 1e-9, (0.0, 0.0, 1.0))
    times, blocks = sensor.advance_blocks(jump + 12 * interval, (0.0, 0.0, 1.0))
    design = sensor.designs[0]
    kp, ki = design.loop_gains['ftr']
    ref = _reference_step_response(design.decay_rate_per_s, interval, kp, ki, 200, 212)[200:]
    # sample k closes interval 200 + k, whose command was set at the end of the interval before
    np.testing.assert_allclose(blocks[0].estimated_rate_rad_s[:12], ref, atol=1e-3)


def test_rebalance_removes_the_quadrature_to_bias_conversion_of_gamma():
    """With gamma the open-loop sense motion in quadrature sees another stiffness than the motion in
    phase, so quadrature turns into bias: at 1 V of drive a 0.05 Hz split gives -2.96 rad/s of bias
    open loop. Held at b = 0 the sense stiffness no longer matters: the bias is gone (1e-9 rad/s)
    and the quadrature command is the analytic (n/2) 2 pi Df sin(2n theta)."""
    over = {'imperfection.frequency_split_hz': 0.05, 'imperfection.stiffness_axis_deg': 22.5, 'drive.v_ac': 1.0,
            'drive.mode': 'open_loop'}
    omega_q = 2 / 2 * 2 * math.pi * 0.05
    biases = {}
    for mode in ('open_loop', 'force_rebalance'):
        times, blocks = GyroSensor(config(**over, **{'sense.mode': mode})).advance_blocks(0.8, (0.0, 0.0, 0.0))
        biases[mode] = blocks[0].estimated_rate_rad_s[-1]
        if mode == 'force_rebalance':
            assert abs(blocks[0].quadrature_rate_rad_s[-1]) == pytest.approx(omega_q, rel=0.01)
    assert abs(biases['open_loop']) > omega_q
    assert abs(biases['force_rebalance']) < 1e-6 * omega_q


def test_a_drive_the_agc_can_never_reach_is_refused():
    """issue 17: drive.v_ac 50 V with drive.amplitude_m 0 sets the AGC the amplitude 50 V gives, which it
    may never apply (drive.v_ac_max_v 1 V): it stayed acquiring for ever. Refused, with the reason."""
    with pytest.raises(ConfigError, match='drive.v_ac_max_v'):
        GyroSensor(config(**{'drive.v_ac': 50.0}))
    sensor = GyroSensor(config())
    with pytest.raises(ConfigError, match='can never hold'):
        sensor.set_drive(v_ac_v=50.0)
    assert sensor.config.electrodes.v_ac_v == 0.1


def test_the_pull_in_refusal_names_the_voltage_that_reaches_it():
    """issue 17: drive.v_ac 1e4 V named a pull-in bias of 4.3e-19 V (the bisection on V_dc had nowhere to
    go). The mean squared voltage V_dc^2 + V_ac^2 / 2 of the drive electrodes reaches the static pull-in
    (V_dc = 493.9 V at V_ac = 0.1, docs/model.md section 2) at V_ac = sqrt(2 (493.9^2 + 0.1^2 / 2 - 5^2))."""
    import re
    with pytest.raises(ConfigError) as err:
        GyroSensor(config(**{'drive.mode': 'open_loop', 'drive.v_ac': 1e4}))
    found = re.search(r'pull-in AC amplitude about ([0-9.]+) V', str(err.value))
    assert found, str(err.value)
    expected = math.sqrt(2.0 * (493.9**2 + 0.005 - 25.0))
    assert float(found.group(1)) == pytest.approx(expected, rel=2e-3)
    with pytest.raises(ConfigError, match=r'pull-in bias about 49[34]\.\d V'):
        GyroSensor(config(**{'drive.mode': 'open_loop', 'drive.v_dc': 1e4}))
