"""Imperfections against the imperfect-ring sense equation (docs/model.md section 10).

From the B row of the linear model with A = Re(a e^{iwt}) prescribed, matched modes:
(K_BB - m w^2 + i w c) b = -(K_BA + i w C_BA + i w g1 Omega) a. The sensor scales with the
perfect ring's G = -i w g1 / den, so
- a stiffness coupling K_BA = (Dk/2) sin(2n theta_w) appears as quadrature: b/a = -i Omega_q G with
  Omega_q = K_BA / (w g1) = (n/2) 2 pi Df sin(2n theta_w);
- a damping coupling C_BA = (Dc/2) sin(2n theta_tau) as bias: Omega_b = C_BA / g1
  = (n/2) Delta(1/tau) sin(2n theta_tau);
- a demodulator phase error phi_e turns quadrature into bias: -Omega_q sin(phi_e).
"""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor

N_MODE = 2


def resolve_open(values, over=()):
    """The open-loop sensor these closed forms are of (force-to-rebalance: test_loops.py)."""
    return resolve(values, [*OPEN_LOOP, *over])


def settled(fidelity, **over):
    values = resolve_open({}, [('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                               ('model.nonlinear', False), *over.items()])
    sensor = GyroSensor(sensor_config(values))
    samples = sensor.advance_to(0.8, (0.0, 0.0, 0.0))         # 19 time constants: settled
    r = samples[-1].rings[0]
    ring = sensor.designs[0]
    assert r.status == Status.OK
    return r.estimated_rate_rad_s, r.sense_quadrature_m / (abs(ring.gain) * r.drive_amplitude_m)


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_frequency_split_gives_the_analytic_quadrature(fidelity):
    split, axis = 0.05, 22.5           # Hz, deg: cos(2n theta) = 0, the modes stay matched
    est, quad = settled(fidelity, **{'imperfection.frequency_split_hz': split,
                                     'imperfection.stiffness_axis_deg': axis})
    omega_q = N_MODE / 2 * 2 * math.pi * split * math.sin(math.radians(2 * N_MODE * axis))
    assert quad == pytest.approx(-omega_q, rel=0.01)           # 0.314 rad/s of quadrature
    assert abs(est) < 1e-3 * omega_q                            # and no bias


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_damping_split_gives_the_analytic_bias(fidelity):
    split, axis = 0.1, 22.5            # 1/s, deg
    est, quad = settled(fidelity, **{'imperfection.damping_split_per_s': split,
                                     'imperfection.damping_axis_deg': axis})
    omega_b = N_MODE / 2 * split * math.sin(math.radians(2 * N_MODE * axis))
    assert est == pytest.approx(omega_b, rel=0.01)             # 0.1 rad/s of bias
    assert abs(quad) < 1e-2 * omega_b


def test_demodulator_phase_error_turns_quadrature_into_bias():
    over = {'imperfection.frequency_split_hz': 0.05, 'imperfection.stiffness_axis_deg': 22.5}
    est0, quad0 = settled('envelope', **over)
    est, _ = settled('envelope', **over, **{'imperfection.demodulator_phase_error_rad': 0.01})
    assert est - est0 == pytest.approx(quad0 * math.sin(0.01), rel=0.01)     # -Omega_q sin(phi_e)


def test_imperfections_refused_when_not_finite_negative_or_undamping():
    from ringgyro_ros.errors import ConfigError

    for name, bad in (('imperfection.frequency_split_hz', float('nan')), ('imperfection.frequency_split_hz', -1.0),
                      ('imperfection.damping_split_per_s', -0.1)):
        with pytest.raises(ConfigError, match=name):
            resolve_open({}, [(name, bad)])
    with pytest.raises(ConfigError, match='negative damping'):     # 1/tau = 24.4 /s at the defaults
        sensor_config(resolve_open({}, [('imperfection.damping_split_per_s', 50.0)]))
    np.testing.assert_equal(sensor_config(resolve_open({})).imperfections.frequency_split_hz, 0.0)


def test_pull_in_margin_is_the_operating_ring_s():
    """Validation judges the ring as simulated: hot (softer) and split, a bias that the reference
    ring would take is refused, and a refused drive change leaves every ring as it was."""
    from ringgyro_ros.errors import ConfigError

    hot = [('temperature.k', 400.0), ('temperature.modulus_coefficient_per_k', -1e-3), ('axes', ['x', 'z'])]
    sensor = GyroSensor(sensor_config(resolve_open({}, hot)))
    before = [r.drive_omega_rad_s for r in sensor.designs]
    with pytest.raises(ConfigError, match='pull-in'):
        sensor.set_drive(v_dc_v=484.0)                         # 98 % of the reference ring's pull-in
    assert [r.drive_omega_rad_s for r in sensor.designs] == before
    assert sensor.config.electrodes.v_dc_v == 5.0


def test_with_gamma_quadrature_leaks_into_bias_as_harmonic_balance_predicts():
    """With the geometric nonlinearity the sense motion in quadrature with A sees K_BB + k3 a^2/4 and
    m0 (1 - kappa^2 a^2), not the in-phase pair the rate scaling uses (section 3), so it is off
    resonance by delta and 5 % of the quadrature appears as bias: b/a = -K_BA / (delta + i w c)."""
    from ringgyro_ros.physics import linear

    values = resolve_open({}, [('fidelity', 'envelope'), ('axes', ['z']), ('noise.enabled', False),
                          ('imperfection.frequency_split_hz', 0.05), ('imperfection.stiffness_axis_deg', 22.5)])
    sensor = GyroSensor(sensor_config(values))
    est = sensor.advance_to(0.8, (0.0, 0.0, 0.0))[-1].rings[0].estimated_rate_rad_s
    ring = sensor.designs[0]
    c, a, w = ring.coeffs, ring.point.drive_amplitude_m, ring.drive_omega_rad_s
    lin = linear.linear_model(c, ring.table, 0.0)
    delta = lin.stiffness[1, 1] + c.k3 * a * a / 4 - c.m0 * (1 - c.kappa**2 * a * a) * w * w
    ba = -lin.stiffness[1, 0] / (delta + 1j * w * c.c)
    predicted = ((ba - ring.r0) * ring.gain.conjugate()).real / abs(ring.gain) ** 2
    assert abs(predicted) > 0.01
    assert est == pytest.approx(predicted, rel=0.01)            # measured 0.3 %


def test_temperature_moves_w0_by_half_the_modulus_coefficient():
    """w0 is proportional to sqrt(E): at 50 K above the reference, with dE/(E dT) = -60e-6, w0 moves
    by sqrt(1 - 3e-3) exactly; the resonance-tracking drive moves with it to 2e-5 (the electrostatic
    softening does not scale with E)."""
    base = [('axes', ['z']), ('noise.enabled', False)]
    cold = GyroSensor(sensor_config(resolve_open({}, base))).designs[0]
    hot = GyroSensor(sensor_config(resolve_open({}, [*base, ('temperature.k', 350.0)]))).designs[0]
    assert hot.omega0_rad_s / cold.omega0_rad_s == pytest.approx(math.sqrt(1.0 - 60e-6 * 50.0), rel=1e-12)
    assert hot.drive_omega_rad_s / cold.drive_omega_rad_s == pytest.approx(math.sqrt(1.0 - 60e-6 * 50.0), rel=2e-5)


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_electronics_tempcos_and_the_physical_scale_factor_shift(fidelity):
    """At +40 K with a bias tempco of 1e-4 rad/s/K and a scale-factor tempco of 1e-4 /K the estimate of
    0.5 rad/s is 0.5 (1 + 4e-3) s_phys + 4e-3, with the physical scale-factor change the design's G
    does not follow: the Coriolis response goes as 1/(n zeta w0) and w0 moved by
    sqrt(1 + alpha dT), so s_phys = 1/sqrt(1 - 2.4e-3) = 1 + 1.2e-3."""
    over = {'temperature.k': 340.0, 'temperature.bias_coefficient_rad_s_per_k': 1e-4,
            'temperature.scale_factor_coefficient_per_k': 1e-4, 'model.nonlinear': False}
    values = resolve_open({}, [('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False), *over.items()])
    sensor = GyroSensor(sensor_config(values), (0.0, 0.0, 0.5))
    est = sensor.advance_to(0.3, (0.0, 0.0, 0.5))[-1].rings[0].estimated_rate_rad_s
    s_phys = 1.0 / math.sqrt(1.0 - 60e-6 * 40.0)
    expected = 0.5 * (1.0 + 4e-3) * s_phys + 4e-3
    assert est == pytest.approx(expected, abs=2e-5)


def test_damping_split_on_the_drive_axis_sets_the_drive_amplitude():
    """A damping split on the drive axis (theta_tau = 0) changes the drive mode's damping: the
    operating point (and with it the reported noise) must use it (review: 4.5e-7 reported against
    2.95e-7 simulated on the rate-grade ring)."""
    values = resolve_open({}, [('fidelity', 'envelope'), ('axes', ['z']), ('noise.enabled', False),
                          ('imperfection.damping_split_per_s', 20.0), ('imperfection.damping_axis_deg', 0.0)])
    sensor = GyroSensor(sensor_config(values))
    amp = sensor.advance_to(0.8, (0.0, 0.0, 0.0))[-1].rings[0].drive_amplitude_m
    assert sensor.designs[0].point.drive_amplitude_m == pytest.approx(amp, rel=1e-3)
