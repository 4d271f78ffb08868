"""Temperature in time (issue 15; docs/model.md section 10): the die follows the ambient input through its
thermal time constant (exact first-order solution), the electronics' tempcos and the dT/dt term follow the
die, and so does the physics (omega0 through Young's modulus, the frequency split).

Independent figures: T_die(t) = T0 + DT (1 - e^{-t / tau}) after an ambient step DT, so the bias tempco b
gives b DT (1 - e^{-t/tau}) and the rate term c gives c (DT / tau) e^{-t/tau}; the drive loop's frequency
moves as sqrt(1 + alpha DT) / 2 and the quadrature as (n/2) 2 pi (Df + beta DT) sin(2 n theta).
"""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.inputs import BodyInput
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor


def sensor(*over, axes=('z',)):
    return GyroSensor(sensor_config(resolve({}, [('fidelity', 'envelope'), ('axes', list(axes)),
                                                 ('noise.enabled', False), *over])))


def step_input(t0, t1, temp0, temp1, t_step):
    """An ambient temperature stepping from temp0 to temp1 at t_step (a jump: two breakpoints at one time)."""
    t = [t0, t_step, t_step, t1]
    return BodyInput.points(t, np.zeros((4, 3)), [[0.0, 0.0, 9.80665]] * 4, [temp0, temp0, temp1, temp1])


@pytest.mark.parametrize('tau', [0.3, 1.0])
def test_a_temperature_step_reaches_the_output_through_the_die_time_constant(tau):
    b, c = 2e-3, 5e-3           # rad/s per K, rad/s per K/s
    s = sensor(('temperature.time_constant_s', tau), ('temperature.modulus_coefficient_per_k', 0.0),
               ('temperature.bias_coefficient_rad_s_per_k', b), ('temperature.bias_rate_coefficient_rad_s_per_k_s', c))
    s.advance_to(0.5, (0.0, 0.0, 0.0))
    samples = s.advance_to(3.0, (0.0, 0.0, 0.0), body=step_input(0.5, 3.0, 300.0, 310.0, 0.5))
    t = np.array([x.t_s for x in samples])
    est = np.array([x.rings[0].estimated_rate_rad_s for x in samples])
    rise = 1.0 - np.exp(-(t - 0.5) / tau)
    np.testing.assert_allclose(est, b * 10.0 * rise + c * (10.0 / tau) * (1.0 - rise), rtol=1e-6, atol=1e-9)
    assert s.die_temperature_k == pytest.approx(300.0 + 10.0 * (1.0 - math.exp(-2.5 / tau)), rel=1e-12)


def test_without_a_temperature_input_nothing_moves():
    s = sensor(('temperature.bias_coefficient_rad_s_per_k', 1e-3), ('temperature.k', 310.0))
    samples = s.advance_to(0.5, (0.0, 0.0, 0.0))
    # the static offset of temperature.k from the reference, as before (issue 10's figures)
    np.testing.assert_allclose([x.rings[0].estimated_rate_rad_s for x in samples[20:]], 1e-3 * 10.0, rtol=1e-6)
    assert s.die_temperature_k == 310.0


def test_the_drive_loop_follows_omega0_as_the_die_warms():
    alpha = -60e-6
    s = sensor(('temperature.time_constant_s', 0.05), ('temperature.modulus_coefficient_per_k', alpha))
    f_ref = s.designs[0].drive_omega_rad_s / (2 * math.pi)
    s.advance_to(0.2, (0.0, 0.0, 0.0))
    s.advance_to(0.2 + 1e-3, (0.0, 0.0, 0.0), temperature_k=304.0)
    samples = s.advance_to(1.6, (0.0, 0.0, 0.0), temperature_k=304.0)
    last = [x.rings[0] for x in samples if x.t_s > 1.4]
    assert all(r.status == Status.OK for r in last)
    measured = np.mean([r.drive_frequency_hz for r in last]) / f_ref - 1.0
    assert measured == pytest.approx(math.sqrt(1.0 + alpha * 4.0) - 1.0, rel=2e-3)      # -1.2e-4: -4.7 Hz
    assert abs(s.designs[0].config.temperature.k - 304.0) < 0.011


def test_the_frequency_split_follows_its_tempco():
    beta, split0, theta = 0.01, 0.05, 22.5      # Hz/K, Hz, deg
    s = sensor(*OPEN_LOOP, ('model.nonlinear', False), ('imperfection.frequency_split_hz', split0),
               ('imperfection.stiffness_axis_deg', theta), ('temperature.split_coefficient_hz_per_k', beta),
               ('temperature.modulus_coefficient_per_k', 0.0), ('temperature.time_constant_s', 0.0))
    s.advance_to(0.01, (0.0, 0.0, 0.0), temperature_k=305.0)
    last = s.advance_to(1.0, (0.0, 0.0, 0.0), temperature_k=305.0)[-1].rings[0]
    ring = s.designs[0]
    quad = last.sense_quadrature_m / (abs(ring.gain) * last.drive_amplitude_m)
    expected = 2 / 2 * 2 * math.pi * (split0 + beta * 5.0) * math.sin(math.radians(4 * theta))
    assert quad == pytest.approx(-expected, rel=0.01)


@pytest.mark.parametrize('value', [float('nan'), 0.5, 5000.0, 'hot'])
def test_an_unusable_temperature_is_refused_and_changes_nothing(value):
    s = sensor()
    s.advance_to(0.1, (0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match='temperature'):
        s.advance_to(0.2, (0.0, 0.0, 0.0), temperature_k=value)
    assert s.t_s == pytest.approx(0.1)


def test_a_negative_time_constant_is_refused():
    with pytest.raises(ConfigError, match='time_constant'):
        sensor(('temperature.time_constant_s', -1.0))
