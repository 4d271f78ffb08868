"""The sensor under ``model.inertia: full`` (docs/full_inertia.md) against independent figures.

The figures: the true rate (the rate modes scale by the coefficients' g1 and m0, so they read it to the radial
ring's tolerances of test_sensor; force-to-rebalance under both inertias is test_loops'); Bryan's angular gain
2 / (n^2 + 1) of free precession in the C kernel; the eigenproblem of the full ring's matrices written here
from the ring's parameters (m = m_r (1 + 1/n^2), g1 = 4 m_r / n, kcf = m_r (n^2 - 3), m_r = rho h pi b r); the
Brownian floor of docs/model.md section 9 with the Coriolis ratio nu = 2n / (n^2 + 1): N = (1 / (2 nu A0))
sqrt(4 k_B T / (m w0 Q)).
"""
import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from conftest import OPEN_LOOP, make_ring
from ringgyro_ros.analysis import allan
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import linear, noise
from ringgyro_ros.physics.design import design_ring
from ringgyro_ros.physics.model import ModalCoefficients, RingConfig
from ringgyro_ros.physics.sensor import GyroSensor

FULL = [('model.inertia', 'full')]
N = 2
RING = RingConfig()
M_R = RING.density_kg_m3 * RING.thickness_m * math.pi * RING.height_m * RING.radius_m   # radial modal mass [kg]
M_FULL = M_R * (1.0 + 1.0 / N**2)
EI_N_M2 = RING.youngs_modulus_pa * RING.height_m * RING.thickness_m**3 / 12.0
K_N_M = EI_N_M2 * N**2 * (N**2 - 1) * math.pi / RING.radius_m**3     # Eq. 1's stiffness [N/m]
W0_FULL = math.sqrt(K_N_M / M_FULL)      # 218 465.7 rad/s (docs/full_inertia.md section 4)
NU_FULL = 2.0 * N / (N**2 + 1)           # g1 / (2 m): 0.8


def config(fidelity, overrides=(), **params):
    return sensor_config(resolve(params, [('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                                          *FULL, *overrides]))


def test_full_ring_frequency_and_coefficients_from_the_ring():
    assert W0_FULL == pytest.approx(218465.7, abs=0.1)
    full = dataclasses.replace(RING, inertia='full')
    assert full.omega0_rad_s == pytest.approx(W0_FULL, rel=1e-12)
    c = ModalCoefficients.from_ring(full)
    assert (c.m0, c.g1, c.g2, c.kcf) == pytest.approx((M_FULL, 4 * M_R / N, 2 * M_R / N, M_R * (N**2 - 3)), rel=1e-12)
    assert c.decay_rate_per_s == pytest.approx(RING.damping_ratio * W0_FULL, rel=1e-12)
    assert c.coriolis_ratio == pytest.approx(NU_FULL, rel=1e-12)


@pytest.mark.parametrize('omega', [0.0, 300.0])
def test_design_frequencies_are_the_full_rings_eigenproblem(omega):
    """The sensor's linear model (the configured ring, no electrodes) against the generalized eigenproblem
    of the matrices above: omega+- = +-g1 Omega / (2m) + sqrt(...), split 2 n k Omega = 1.6 Omega."""
    design = design_ring(config('envelope').for_axis('z'), 'z')
    assert design.omega0_rad_s == pytest.approx(W0_FULL, rel=1e-12)
    freqs = linear.natural_frequencies(design.coeffs, np.zeros((0, design.table.shape[1])), omega)
    mass = M_FULL * np.eye(2)
    gyro = 4 * M_R / N * omega * np.array([[0.0, -1.0], [1.0, 0.0]])
    stiff = (K_N_M + M_R * (N**2 - 3) * omega**2) * np.eye(2)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-stiff, -gyro]])
    b = np.block([[np.eye(2), np.zeros((2, 2))], [np.zeros((2, 2)), mass]])
    eig = scipy.linalg.eigvals(a, b)
    expected = np.sort(np.abs(eig.imag[eig.imag > 0.0]))
    np.testing.assert_allclose(freqs, expected, rtol=1e-10)
    assert freqs[1] - freqs[0] == pytest.approx(2 * N * 0.4 * omega, abs=1e-6)


def test_kernel_free_precession_reads_bryans_gain():
    """The C kernel's carrier with the full coefficients: the pattern turns at -0.4 Omega (radial: -0.25,
    test_dynamics)."""
    omega, duration = 5.0, 0.2
    ring = make_ring(damping_ratio=0.0, nonlinear=False, omega_ref=omega, inertia='full')
    raw, _, _ = ring.run([1e-8, 0.0, 0.0, 0.0], int(round(duration / ring.step)), omega=omega)
    last = raw[-16 * 4:]
    z = last[:, 1] + 1j * last[:, 3]
    pattern_angle = 0.5 * np.angle(np.sum(z * z)) / N
    gain = -pattern_angle / (omega * np.mean(last[:, 0]))
    assert gain == pytest.approx(2.0 / (N**2 + 1), rel=1e-4)


def _downward_crossings(raw):
    """Times of A's downward zero crossings [s], by the cubic Hermite interpolant of (A, A') over each step."""
    t, a, ad = raw[:, 0], raw[:, 1], raw[:, 2]
    out = []
    for i in np.where((a[:-1] > 0.0) & (a[1:] <= 0.0))[0]:
        h = t[i + 1] - t[i]
        p0, p1, m0, m1 = a[i], a[i + 1], ad[i] * h, ad[i + 1] * h
        roots = np.roots([2 * p0 - 2 * p1 + m0 + m1, -3 * p0 + 3 * p1 - 2 * m0 - m1, m0, p0])
        s = [r.real for r in roots if abs(r.imag) < 1e-12 and -1e-9 <= r.real <= 1.0 + 1e-9]
        out.append(t[i] + h * s[0])
    return np.array(out)


def test_harmonic_balance_mass_is_the_kernels_backbone():
    """The drive's effective mass is m0 + kv a^2 / 2 (kv = 2 m_r kappa^2 stays the radial motion's): the
    C kernel's free oscillation of the full ring at a = 10 um (k3 = 0, undamped) over 200 cycles has
    w = sqrt(k / (m0 + kv a^2 / 2)) to 1.7e-8, where m0 (1 + kappa^2 a^2), the radial ring's form, is 5e-5 off;
    and the operating point uses that mass."""
    amp = 1e-5
    ring = make_ring(damping_ratio=0.0, nonlinear=True, inertia='full')
    ring.coeffs = c = dataclasses.replace(ring.coeffs, k3=0.0)
    raw, _, _ = ring.run([amp, 0.0, 0.0, 0.0], 200 * 16)
    cross = _downward_crossings(raw)
    measured = 2 * math.pi * (len(cross) - 1) / (cross[-1] - cross[0])
    assert c.kv == pytest.approx(2 * M_R * c.kappa**2, rel=1e-12)
    assert measured == pytest.approx(math.sqrt(c.k / (M_FULL + M_R * c.kappa**2 * amp**2)), rel=1e-7)
    assert abs(measured / math.sqrt(c.k / (M_FULL * (1 + c.kappa**2 * amp**2))) - 1) > 4e-5
    design = design_ring(config('envelope', [('drive.amplitude_m', 1e-6), ('drive.v_ac_max_v', 100.0)])
                         .for_axis('z'), 'z')
    a0 = design.point.drive_amplitude_m
    assert a0 == pytest.approx(1e-6, rel=1e-3)
    assert design.point.drive_mass_kg == pytest.approx(M_FULL + M_R * c.kappa**2 * a0**2, rel=1e-14)


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
@pytest.mark.parametrize('rate', [0.37, 1.3])
def test_open_loop_reads_the_true_rate(fidelity, rate):
    """As test_sensor's radial ring (gamma on, PLL/AGC drive, open-loop sense): the true rate to 2e-5 after
    0.3 s, the sense pole at zeta w0 of the full ring."""
    cfg = config(fidelity, [('sense.mode', 'open_loop')])
    sensor = GyroSensor(cfg, (0.0, 0.0, rate))
    times, blocks = sensor.advance_blocks(0.3, (0.0, 0.0, rate))
    assert blocks[0].estimated_rate_rad_s[-1] == pytest.approx(rate, rel=2e-5)
    assert sensor.designs[0].sense_pole().real == pytest.approx(RING.damping_ratio * W0_FULL, rel=1e-3)


def test_thermal_arw_is_the_full_rings_brownian_floor():
    """The analytic ARW against N = (1 / (2 nu A0)) sqrt(4 k_B T / (m w0 Q)) with the full ring's m, w0 and nu
    (w = w0 to 1e-4); the simulated sigma(1 s) of four envelope seeds of 200 s within 5 % of it through the
    sense pole's Gauss-Markov Allan variance (test_noise holds the radial ring to 3 % over eight)."""
    sigmas = []
    for seed in range(1, 5):
        values = resolve({}, [*OPEN_LOOP, *FULL, ('fidelity', 'envelope'), ('axes', ['z']), ('noise.seed', seed),
                              ('noise.pickoff_density_m_rthz', 0.0)])
        sensor = GyroSensor(sensor_config(values))
        times, blocks = sensor.advance_blocks(200.5, (0.0, 0.0, 0.0))
        rate = blocks[0].estimated_rate_rad_s[times > 0.5]
        sigmas.append(allan.overlapping_adev(rate, 1.0 / 200.0, [1.0])[1][0])
    ring = sensor.designs[0]
    a0 = ring.point.drive_amplitude_m
    q = 1.0 / (2.0 * RING.damping_ratio)
    floor = 1.0 / (2.0 * NU_FULL * a0) * math.sqrt(4 * noise.BOLTZMANN_J_K * 300.0 / (M_FULL * W0_FULL * q))
    arw, pickoff = ring.angle_random_walk()
    assert pickoff == 0.0
    assert arw == pytest.approx(floor, rel=1e-3)
    pole = ring.sense_pole()
    expected = allan.markov_white_adev(floor, pole.real, [1.0], pole.imag)[0]
    assert float(np.mean(sigmas)) == pytest.approx(expected, rel=0.05)


def test_full_with_the_paper_formulation_is_refused():
    with pytest.raises(ConfigError, match='model.inertia full needs model.formulation consistent'):
        sensor_config(resolve({}, [*FULL, ('model.formulation', 'paper'), ('noise.enabled', False)]))
