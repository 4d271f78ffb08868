"""Rate rebalance (``sense.mode rate_rebalance``) against the B row's closed forms (docs/model.md sections 10, 11).

With A = Re(a e^{iwt}) held by the drive, the forcer's first harmonic i w g1 r a and the sense mode's
quadrature pair off resonance by delta (the nonlinearity's: K_BB + k3 a^2 / 4, m0 (1 - kappa^2 a^2)):
(delta + i w c) b = -(K_BA + i w g1 (Omega - r)) a. The rate loop holds Re(b / a) = 0, so b = i beta a:
- the real part: beta w c = K_BA, the quadrature the open loop reads, Omega_q = K_BA / (w g1) =
  (n/2) 2 pi Df sin(2n theta_w);
- the imaginary part: beta delta = -w g1 (Omega - r), so r = Omega + K_BA delta / (w^2 c g1): the open
  quadrature's bias, zero where delta is (no nonlinearity), and independent of Omega (the scale factor is
  force-to-rebalance's).
These are independent of the kernel: the linear model's K_BA and the harmonic balance's delta.
"""
import math

import pytest

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import linear
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sense_modes import SENSE_MODES
from ringgyro_ros.physics.sensor import GyroSensor

N_MODE = 2
SPLIT = [('imperfection.frequency_split_hz', 0.05), ('imperfection.stiffness_axis_deg', 22.5)]
"""0.05 Hz at 22.5 deg: cos(2n theta) = 0, the modes stay matched; 0.314 rad/s of quadrature."""


def settled(fidelity, rate=0.0, mode='rate_rebalance', over=()):
    values = resolve({}, [('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                          ('sense.mode', mode), *over])
    sensor = GyroSensor(sensor_config(values))
    sensor.advance_to(0.05, (0.0, 0.0, rate))                     # (a ramp from rest to the rate, then held)
    r = sensor.advance_to(0.8, (0.0, 0.0, rate))[-1].rings[0]     # 19 sense time constants: settled
    assert r.status == Status.OK, r.status_message
    return r, sensor.designs[0]


def omega_q():
    return N_MODE / 2 * 2 * math.pi * 0.05 * math.sin(math.radians(2 * N_MODE * 22.5))


def predicted_bias(ring):
    """K_BA delta / (w^2 c g1) [rad/s] of the design's ring at its operating amplitude."""
    c, a, w = ring.coeffs, ring.point.drive_amplitude_m, ring.drive_omega_rad_s
    lin = linear.linear_model(c, ring.table, 0.0)
    delta = lin.stiffness[1, 1] + c.k3 * a * a / 4 - c.m0 * (1 - c.kappa ** 2 * a * a) * w * w
    return lin.stiffness[1, 0] * delta / (w * w * c.c * c.g1)


def test_the_mode_is_registered_and_described():
    mode = SENSE_MODES['rate_rebalance']
    assert mode.closed and mode.keeps_lag          # the open quadrature settles at the sense mode's own rate
    assert 'quadrature open' in mode.describe(sensor_config(resolve({}, [('sense.mode', 'rate_rebalance')])))


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_a_steady_start_starts_on_the_open_quadrature(fidelity):
    """The first samples already read the settled quadrature (the start keeps b's quadrature part), and the
    ring reports settling for the sense mode's own decay (SETTLE), not the loop's alone."""
    values = resolve({}, [('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                          ('sense.mode', 'rate_rebalance'), ('model.nonlinear', False), *SPLIT])
    sensor = GyroSensor(sensor_config(values))
    first = sensor.advance_to(0.02, (0.0, 0.0, 0.0))
    for sample in first:
        assert sample.rings[0].quadrature_rate_rad_s == pytest.approx(-omega_q(), rel=1e-3)
    ring = sensor.designs[0]
    assert ring.sense.settle_time_s(ring, 3.0) >= 3.0 * math.log(10.0) / ring.decay_rate_per_s * 0.999


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_the_open_quadrature_is_read_and_gives_no_bias_without_the_nonlinearity(fidelity):
    r, _ = settled(fidelity, over=[('model.nonlinear', False), *SPLIT])
    assert r.quadrature_rate_rad_s == pytest.approx(-omega_q(), rel=0.01)     # the open loop's sign
    assert abs(r.estimated_rate_rad_s) < 1e-3 * omega_q()
    assert abs(r.sense_in_phase_m) < 1e-3 * abs(r.sense_quadrature_m)          # the loop holds Re(b / a) = 0


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_with_the_nonlinearity_the_open_quadrature_biases_the_rate_as_derived(fidelity):
    r, ring = settled(fidelity, over=SPLIT)
    bias = predicted_bias(ring)
    assert abs(bias) > 0.01                                                    # 5 % of the quadrature
    assert r.estimated_rate_rad_s == pytest.approx(bias, rel=0.01)
    closed, _ = settled(fidelity, mode='force_rebalance', over=SPLIT)          # the quadrature loop removes it
    assert abs(closed.estimated_rate_rad_s) < 1e-2 * abs(bias)


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_the_rate_is_read_as_force_to_rebalance_reads_it(fidelity):
    """No split: the quadrature is zero and the rate loop is force-to-rebalance's on the same samples."""
    for rate in (1.0, -5.0):
        r, ring = settled(fidelity, rate=rate)
        ref, _ = settled(fidelity, rate=rate, mode='force_rebalance')
        assert r.estimated_rate_rad_s == pytest.approx(ref.estimated_rate_rad_s, abs=1e-6 * abs(rate))
        # the scale factor force-to-rebalance's physics predicts (the nonlinearity's kappa |a|^2 / (4 gap))
        share, _ = ring.sense.scale_factor_physics(ring, ring.config.temperature.k)
        assert r.estimated_rate_rad_s == pytest.approx(rate * share, rel=1e-5)


def test_the_bias_is_independent_of_the_rate():
    r0, ring = settled('envelope', over=SPLIT)
    r1, _ = settled('envelope', rate=2.0, over=SPLIT)
    ref0, _ = settled('envelope', mode='force_rebalance', over=SPLIT)
    ref1, _ = settled('envelope', rate=2.0, mode='force_rebalance', over=SPLIT)
    # the same scale factor as force-to-rebalance; the offset the derived bias
    assert (r1.estimated_rate_rad_s - r0.estimated_rate_rad_s) == pytest.approx(
        ref1.estimated_rate_rad_s - ref0.estimated_rate_rad_s, rel=1e-4)
    assert r0.estimated_rate_rad_s == pytest.approx(predicted_bias(ring), rel=0.01)
