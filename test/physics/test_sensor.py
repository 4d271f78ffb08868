"""The sensor chain: drive, demodulation and rate estimate, incremental API.

Every test runs in both fidelities (the ``fidelity`` fixture): the envelope model must
keep every promise the carrier model makes."""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor


@pytest.fixture(params=['carrier', 'envelope'])
def fidelity(request):
    return request.param


def make(fidelity, **over):
    """Noise off: these tests hold the deterministic chain (test_noise.py has the noise)."""
    return sensor_config(resolve({}, [('fidelity', fidelity), ('noise.enabled', False), *over.items()]))


def run(sensor, duration, omega, step=0.005):
    out = []
    t = sensor.t_s
    while t < duration - 1e-12:
        t = min(t + step, duration)
        out += sensor.advance_to(t, omega)
    return out


@pytest.mark.parametrize('nonlinear', [False, True])
@pytest.mark.parametrize('rate', [0.5, -2.0])
def test_estimate_equals_true_rate_after_settling(rate, nonlinear, fidelity):
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'model.nonlinear': nonlinear}))
    samples = run(sensor, 0.6, (0.0, 0.0, rate))     # step from 0 at t = 0: 14 time constants
    last = samples[-20:]
    est = np.array([s.rings[0].estimated_rate_rad_s for s in last])
    assert all(s.rings[0].status == Status.OK for s in last)
    np.testing.assert_allclose(est, rate, rtol=0.01)


def test_samples_on_the_output_grid_and_no_transient_at_start(fidelity):
    sensor = GyroSensor(make(fidelity, output_rate_hz=250.0), (0.1, 0.2, 0.3))
    samples = run(sensor, 0.1, (0.1, 0.2, 0.3), step=0.0033)
    t = np.array([s.t_s for s in samples])
    np.testing.assert_allclose(t, np.arange(1, len(t) + 1) / 250.0, atol=1e-12)
    assert len(t) == 25
    # started on the steady orbit at the initial rate: the first sample is a measurement
    first = samples[0]
    for ring, w in zip(first.rings, (0.1, 0.2, 0.3)):
        assert ring.status == Status.OK
        assert ring.estimated_rate_rad_s == pytest.approx(w, rel=0.01)


def test_start_from_rest_reports_settling(fidelity):
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'start.steady_state': False}))
    samples = run(sensor, 0.05, (0.0, 0.0, 0.5))
    assert all(s.rings[0].status == Status.SETTLING for s in samples)


def test_drive_voltage_change_while_running(fidelity):
    sensor = GyroSensor(make(fidelity, axes=['z']))
    before = run(sensor, 0.05, (0, 0, 0.5))[-1].rings[0].drive_amplitude_m
    sensor.set_drive(v_ac_v=0.05)
    after = run(sensor, 0.6, (0, 0, 0.5))[-1].rings[0]
    assert after.drive_amplitude_m == pytest.approx(before / 2, rel=0.01)
    assert after.estimated_rate_rad_s == pytest.approx(0.5, rel=0.01)


def test_unsafe_voltage_refused_with_reason(fidelity):
    sensor = GyroSensor(make(fidelity, axes=['z']))
    with pytest.raises(ConfigError, match='pull-in'):
        sensor.set_drive(v_dc_v=1e4)
    assert sensor.config.electrodes.v_dc_v == 5.0


def test_dynamic_pull_in_reported_and_outputs_finite(fidelity):
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'drive.v_dc': 450.0}))
    samples = run(sensor, 0.05, (0, 0, 0.5))
    ring = samples[-1].rings[0]
    assert ring.status == Status.PULL_IN and 'pull-in' in ring.status_message
    for s in samples:
        r = s.rings[0]
        values = [r.a_m, r.b_m, r.estimated_rate_rad_s, r.drive_amplitude_m, r.min_gap_m]
        assert all(math.isfinite(v) for v in values)


def test_non_finite_rate_refused(fidelity):
    sensor = GyroSensor(make(fidelity, axes=['z']))
    with pytest.raises(ConfigError):
        sensor.advance_to(0.01, (0.0, 0.0, float('nan')))


@pytest.mark.parametrize('delta', [5e-324, 1e-300, 1e-17, 50.0])
def test_any_rate_slope_is_integrated(delta, fidelity):
    """Tiny (subnormal) and large rate changes between calls both integrate."""
    sensor = GyroSensor(make(fidelity, axes=['z']), (0.0, 0.0, 0.5))
    sensor.advance_to(0.005, (0.0, 0.0, 0.5))
    samples = sensor.advance_to(0.010, (0.0, 0.0, 0.5 + delta))
    assert len(samples) == 1 and math.isfinite(samples[0].rings[0].estimated_rate_rad_s)


def test_rate_beyond_range_saturates_with_status(fidelity):
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'sense.range_rad_s': 1.0}), (0.0, 0.0, 2.0))
    samples = run(sensor, 0.05, (0.0, 0.0, 2.0))
    ring = samples[-1].rings[0]
    assert ring.status == Status.SATURATED and ring.estimated_rate_rad_s == 1.0
    assert 'range' in ring.status_message


def test_pulled_in_ring_restarts_on_a_safe_drive_change(fidelity):
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'drive.v_dc': 450.0}))
    run(sensor, 0.05, (0, 0, 0.5))
    assert sensor.status()[0].stopped == Status.PULL_IN      # stopped by pull-in, not a non-finite state
    sensor.set_drive(v_dc_v=5.0)
    samples = run(sensor, 0.1, (0, 0, 0.5))
    assert samples[-1].t_s == pytest.approx(0.1)
    assert samples[-1].rings[0].status == Status.OK
    assert samples[-1].rings[0].estimated_rate_rad_s == pytest.approx(0.5, rel=0.01)


@pytest.mark.parametrize('rate', [1e300, -1000.5])
def test_non_physical_rate_refused(rate, fidelity):
    sensor = GyroSensor(make(fidelity, axes=['z']))
    with pytest.raises(ConfigError, match='1000'):
        sensor.advance_to(0.01, (0.0, 0.0, rate))


def test_large_rate_step_integrates(fidelity):
    sensor = GyroSensor(make(fidelity, axes=['z']))
    samples = sensor.advance_to(0.005, (0.0, 0.0, 1000.0))
    r = samples[0].rings[0]
    # not stalled: a sample, not a measurement. Closed loop the forcer hits its limit and the Coriolis
    # force at 1000 rad/s throws the drive off its lock (reported first, as settling); open loop the
    # estimate saturates at the range
    assert len(samples) == 1 and r.status in (Status.SATURATED, Status.SETTLING)
    assert math.isfinite(r.estimated_rate_rad_s)
    open_loop = GyroSensor(make(fidelity, axes=['z'], **dict(OPEN_LOOP))).advance_to(0.005, (0.0, 0.0, 1000.0))
    assert open_loop[0].rings[0].status == Status.SATURATED
    assert open_loop[0].rings[0].estimated_rate_rad_s == pytest.approx(math.radians(300.0))


@pytest.mark.parametrize('freq', [1.0, 1e6])
def test_far_off_drive_frequency_refused(freq, fidelity):
    with pytest.raises(ConfigError, match='50%'):
        make(fidelity, **{'drive.frequency_hz': freq})


@pytest.mark.parametrize('nonlinear, tol', [(False, 1e-5), (True, 2e-5)])
@pytest.mark.parametrize('rate', [0.37, 1.3])
def test_settled_scale_factor_is_exact_to_1e5(rate, nonlinear, tol, fidelity):
    """Constant rate from the steady start: the estimate equals the true rate to 1e-5.

    Measured 4e-7 (gamma = 0) and 5e-6 (gamma on: harmonic-balance scale factor) at the default 8
    steps per cycle. Rates off the propagator's rate grid: with the Coriolis term left to the explicit
    stages this was 3.9e-4 (a regression this test guards against).
    """
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'model.nonlinear': nonlinear}), (0.0, 0.0, rate))
    samples = run(sensor, 0.3, (0.0, 0.0, rate))
    assert samples[-1].rings[0].estimated_rate_rad_s == pytest.approx(rate, rel=tol)


def test_output_rate_change_emits_nothing_late(fidelity):
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'output_rate_hz': 2.0}), (0.0, 0.0, 0.5))
    run(sensor, 0.9, (0.0, 0.0, 0.5), step=0.1)
    sensor.set_output_rate(100.0)
    samples = sensor.advance_to(1.0, (0.0, 0.0, 0.5))
    t = [s.t_s for s in samples]
    assert t[0] == pytest.approx(0.91) and len(samples) == 10       # from now on, every 10 ms
    assert all(s.rings[0].status == Status.OK for s in samples)
    assert all(s.rings[0].estimated_rate_rad_s == pytest.approx(0.5, rel=1e-3) for s in samples)


def test_drive_change_is_reported_as_settling(fidelity):
    sensor = GyroSensor(make(fidelity, axes=['z']), (0.0, 0.0, 0.5))
    run(sensor, 0.1, (0.0, 0.0, 0.5))
    sensor.set_drive(v_ac_v=0.3)
    soon = run(sensor, 0.2, (0.0, 0.0, 0.5))
    assert all(s.rings[0].status == Status.SETTLING for s in soon)
    later = run(sensor, 0.6, (0.0, 0.0, 0.5))
    assert later[-1].rings[0].status == Status.OK
    assert later[-1].rings[0].estimated_rate_rad_s == pytest.approx(0.5, rel=0.01)


def test_drive_off_its_operating_point_is_not_a_measurement(fidelity):
    """A large drive from its linear start jumps to the lower Duffing branch (4.2 um -> 7 nm)."""
    sensor = GyroSensor(make(fidelity, **{'axes': ['z'], 'electrodes.gap_m': 20e-6, 'drive.v_dc': 40.0,
                                'sense.pickoff_bias_v': 40.0, 'drive.v_ac': 20.0, **dict(OPEN_LOOP)}), (0.0, 0.0, 0.5))
    samples = run(sensor, 0.6, (0.0, 0.0, 0.5))
    last = samples[-1].rings[0]
    assert last.status == Status.SETTLING and 'operating point' in last.status_message

