"""The ring's suspension ``ring.support_stiffness_n_m`` (docs/model.md, "Suspension") against independent figures.

The figures, written here from the ring's parameters: the modal stiffness k = EI n^2 (n^2 - 1) pi / r^3 and mass
m_r = rho h pi b r (full inertia m_r (1 + 1/n^2)), so omega0 = sqrt((k + k_s) / m0); the generalized eigenproblem
of the linearised equations with (k + k_s + kcf Omega^2) I; the potential energy of 4n radial spokes whose tips
move with u_r = A cos n theta + B sin n theta - kappa |q|^2 / 2 (Eq. 2); the electrostatic softening, which does
not depend on the mechanical stiffness (so the drive resonance and the pull-in margin follow from k + k_s alone);
the Brownian floor of docs/model.md section 9 with the stiffer ring's omega0; the true rate under
force-to-rebalance.
"""
import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from conftest import OPEN_LOOP, make_ring
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import linear, noise
from ringgyro_ros.physics.design import design_ring
from ringgyro_ros.physics.model import ModalCoefficients, RingConfig
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor

N = 2
RING = RingConfig()
M_R = RING.density_kg_m3 * RING.thickness_m * math.pi * RING.height_m * RING.radius_m   # [kg]
EI_N_M2 = RING.youngs_modulus_pa * RING.height_m * RING.thickness_m**3 / 12.0
K_N_M = EI_N_M2 * N**2 * (N**2 - 1) * math.pi / RING.radius_m**3          # the free ring's, 309.25 N/m
KS_N_M = 0.44 * K_N_M                  # (k + k_s) / k = 1.44: the frequency +20 %
MASS = {'radial': M_R, 'full': M_R * (1.0 + 1.0 / N**2)}
KCF = {'radial': M_R * (N**2 - 2), 'full': M_R * (N**2 - 3)}
G1 = {'radial': 2.0 * M_R / N, 'full': 4.0 * M_R / N}
NAME = 'ring.support_stiffness_n_m'


def config(fidelity='envelope', ks=KS_N_M, inertia='radial', over=()):
    return sensor_config(resolve({}, [('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                                      ('model.inertia', inertia), (NAME, ks), *over]))


@pytest.mark.parametrize('inertia', ['radial', 'full'])
def test_frequency_is_the_stiffness_sum_over_the_mass(inertia):
    w0 = math.sqrt((K_N_M + KS_N_M) / MASS[inertia])
    free = math.sqrt(K_N_M / MASS[inertia])
    assert w0 / free == pytest.approx(1.2, rel=1e-12)
    ring = dataclasses.replace(RING, inertia=inertia, support_stiffness_n_m=KS_N_M)
    assert ring.omega0_rad_s == pytest.approx(w0, rel=1e-12)
    c = ModalCoefficients.from_ring(ring)
    assert (c.k, c.m0) == pytest.approx((K_N_M + KS_N_M, MASS[inertia]), rel=1e-12)
    assert c.decay_rate_per_s == pytest.approx(RING.damping_ratio * w0, rel=1e-12)     # c = 2 zeta omega0 m0
    design = design_ring(config(inertia=inertia).for_axis('z'), 'z')
    assert design.omega0_rad_s == pytest.approx(w0, rel=1e-12)


@pytest.mark.parametrize('omega', [0.0, 300.0])
@pytest.mark.parametrize('inertia', ['radial', 'full'])
def test_frequencies_are_the_eigenproblem_of_the_suspended_ring(inertia, omega):
    """The sensor's linear model (no electrodes) against the generalized eigenproblem of matrices written here."""
    design = design_ring(config(inertia=inertia).for_axis('z'), 'z')
    freqs = linear.natural_frequencies(design.coeffs, np.zeros((0, design.table.shape[1])), omega)
    mass = MASS[inertia] * np.eye(2)
    gyro = G1[inertia] * omega * np.array([[0.0, -1.0], [1.0, 0.0]])
    stiff = (K_N_M + KS_N_M + KCF[inertia] * omega**2) * np.eye(2)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-stiff, -gyro]])
    b = np.block([[np.eye(2), np.zeros((2, 2))], [np.zeros((2, 2)), mass]])
    eig = scipy.linalg.eigvals(a, b)
    np.testing.assert_allclose(freqs, np.sort(np.abs(eig.imag[eig.imag > 0.0])), rtol=1e-10)


def test_paper_formulation_takes_it_per_unit_area():
    """Per unit area (divided by b r), so the same suspension gives the same omega0 in both formulations."""
    ring = dataclasses.replace(RING, support_stiffness_n_m=KS_N_M)
    cons = ModalCoefficients.from_ring(ring)
    paper = ModalCoefficients.from_ring(dataclasses.replace(ring, formulation='paper'))
    area = RING.height_m * RING.radius_m
    assert paper.k == pytest.approx((K_N_M + KS_N_M) / area, rel=1e-12)
    assert paper.k3 == pytest.approx(cons.k3 / area, rel=1e-12)
    assert math.sqrt(paper.k / paper.m0) == pytest.approx(math.sqrt(cons.k / cons.m0), rel=1e-12)


def _spoke_energy(a, b, count, k_spoke, kappa, n, offset_rad=0.0):
    theta = offset_rad + 2.0 * math.pi * np.arange(count) / count
    ur = a * np.cos(n * theta) + b * np.sin(n * theta) - 0.5 * kappa * (a * a + b * b)
    return 0.5 * k_spoke * float(np.sum(ur * ur))


@pytest.mark.parametrize('n', [2, 3])
def test_4n_spokes_are_the_models_stiffness_and_cubic_term(n):
    """4n spokes of k_s / (2n) each store (k_s / 2) |q|^2 + (k_s kappa^2 / 4) |q|^4 in any direction of q: what the
    coefficients add to V = k |q|^2 / 2 + k3 |q|^4 / 4 (model.mechanical_energy). 2n spokes would not: the
    asymmetric suspension docs/model.md describes and the model does not build."""
    free = ModalCoefficients.from_ring(dataclasses.replace(RING, mode_number=n))
    hung = ModalCoefficients.from_ring(dataclasses.replace(RING, mode_number=n, support_stiffness_n_m=KS_N_M))
    assert hung.k - free.k == pytest.approx(KS_N_M, rel=1e-12)
    assert hung.k3 - free.k3 == pytest.approx(KS_N_M * free.kappa**2, rel=1e-9)
    for q in (1e-6, 3e-6):
        for angle in (0.0, 0.3, 1.1):
            a, b = q * math.cos(angle), q * math.sin(angle)
            got = _spoke_energy(a, b, 4 * n, KS_N_M / (2 * n), free.kappa, n, offset_rad=0.2)
            expected = 0.5 * KS_N_M * q**2 + 0.25 * KS_N_M * free.kappa**2 * q**4
            assert got == pytest.approx(expected, rel=1e-12)
    along_a = _spoke_energy(1e-6, 0.0, 2 * n, KS_N_M / n, 0.0, n)
    along_b = _spoke_energy(0.0, 1e-6, 2 * n, KS_N_M / n, 0.0, n)
    assert along_a == pytest.approx(2.0 * 0.5 * KS_N_M * 1e-12, rel=1e-12) and along_b == pytest.approx(0.0, abs=1e-30)


def test_kernel_free_oscillation_is_the_suspended_rings():
    """The C kernel's carrier, undamped and linear, over 200 cycles: the period of sqrt((k + k_s) / m0)."""
    ring = make_ring(damping_ratio=0.0, nonlinear=False, support_stiffness_n_m=KS_N_M)
    raw, _, _ = ring.run([1e-8, 0.0, 0.0, 0.0], 200 * 16)
    t, a, ad = raw[:, 0], raw[:, 1], raw[:, 2]
    cross = []
    for i in np.where((a[:-1] > 0.0) & (a[1:] <= 0.0))[0]:     # cubic Hermite root over the step
        h = t[i + 1] - t[i]
        p0, p1, m0, m1 = a[i], a[i + 1], ad[i] * h, ad[i + 1] * h
        roots = np.roots([2 * p0 - 2 * p1 + m0 + m1, -3 * p0 + 3 * p1 - 2 * m0 - m1, m0, p0])
        cross.append(t[i] + h * min(r.real for r in roots if abs(r.imag) < 1e-12 and -1e-9 <= r.real <= 1 + 1e-9))
    measured = 2.0 * math.pi * (len(cross) - 1) / (cross[-1] - cross[0])
    assert measured == pytest.approx(math.sqrt((K_N_M + KS_N_M) / M_R), rel=1e-7)


def test_drive_resonance_and_pull_in_follow_the_stiffness():
    """The electrodes soften the ring by the same k_e with or without the suspension (it depends on the voltages and
    gaps): the linear ring's drive resonance is sqrt((k + k_s - k_e) / m0), the pull-in margin 1 - k_e / (k + k_s)."""
    designs, margins = [], []
    for ks in (0.0, KS_N_M):
        c = config(ks=ks, over=[('model.nonlinear', False)])
        designs.append(design_ring(c.for_axis('z'), 'z'))
        margins.append(c.pull_in_margin())
    k_e = M_R * (designs[0].omega0_rad_s ** 2 - designs[0].point.drive_omega_rad_s ** 2)
    assert 0.0 < k_e < 1e-3 * K_N_M
    assert designs[1].point.drive_omega_rad_s == pytest.approx(math.sqrt((K_N_M + KS_N_M - k_e) / M_R), rel=1e-12)
    assert margins[1] == pytest.approx(1.0 - (1.0 - margins[0]) * K_N_M / (K_N_M + KS_N_M), rel=1e-12)


def test_thermal_floor_is_the_stiffer_rings():
    """N = (1 / (2 nu A0)) sqrt(4 k_B T / (m w0 Q)), nu = 1/n, with the suspended ring's w0."""
    ring = design_ring(sensor_config(resolve({}, [*OPEN_LOOP, ('axes', ['z']), (NAME, KS_N_M),
                                                  ('noise.pickoff_density_m_rthz', 0.0)])).for_axis('z'), 'z')
    w0 = math.sqrt((K_N_M + KS_N_M) / M_R)
    q = 1.0 / (2.0 * RING.damping_ratio)
    floor = N / (2.0 * ring.point.drive_amplitude_m) * math.sqrt(4 * noise.BOLTZMANN_J_K * 300.0 / (M_R * w0 * q))
    arw, pickoff = ring.angle_random_walk()
    assert pickoff == 0.0
    assert arw == pytest.approx(floor, rel=1e-3)


def test_the_suspension_follows_the_modulus_over_temperature():
    """Spokes of the ring's material: omega0 moves as sqrt(E) (the open-loop scale factor's c_ref / c(T) assumes it)."""
    hot = config(over=[('temperature.k', 350.0)]).for_axis('z')
    coeffs = hot.operating_coefficients()
    factor = 1.0 + hot.temperature.modulus_coefficient_per_k * 50.0
    assert coeffs.k == pytest.approx((K_N_M + KS_N_M) * factor, rel=1e-12)
    assert design_ring(hot, 'z').omega0_rad_s == pytest.approx(math.sqrt((K_N_M + KS_N_M) * factor / M_R), rel=1e-12)


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_force_rebalance_reads_the_true_rate_on_a_stiff_suspension(fidelity):
    """+20 % frequency: the drive, the loops and the rate scaling follow; the command is the rate (as test_loops's
    free ring, 2e-6)."""
    for rate in (0.5, -3.0):
        sensor = GyroSensor(config(fidelity), (0.0, 0.0, rate))
        assert sensor.designs[0].point.drive_omega_rad_s == pytest.approx(1.2 * 244252.1, rel=1e-4)
        times, blocks = sensor.advance_blocks(0.1, (0.0, 0.0, rate))
        b = blocks[0]
        tail = slice(len(times) // 2, None)
        assert np.all(b.status[tail] == Status.OK)
        np.testing.assert_allclose(b.estimated_rate_rad_s[tail], rate, rtol=2e-6)


@pytest.mark.parametrize('value, words', [(-1.0, r'ring.support_stiffness_n_m = -1.0 is outside \[0, 1e\+12\]'),
                                          (2e12, r'ring.support_stiffness_n_m = 2000000000000.0 is outside'),
                                          ([0.0, -5.0, 0.0], r'ring.support_stiffness_n_m\[y\] = -5.0 is outside')])
def test_bad_values_are_refused_in_one_line(value, words):
    with pytest.raises(ConfigError, match=words) as err:
        resolve({NAME: value})
    assert '\n' not in str(err.value)
