"""The full-inertia ring (physics/inertia.py, docs/full_inertia.md) against independent figures: Bryan's
angular gain 2 / (n^2 + 1), the ring's kinetic energy and hoop prestress integrated numerically over the
ring (not the closed forms), the eigenproblem of the linearised modal equations, and an exact
(matrix-exponential) free precession."""
import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from ringgyro_ros.errors import ConfigError
from ringgyro_ros.physics import linear
from ringgyro_ros.physics.inertia import (
    angular_gain,
    bryan_gain,
    coriolis_ratio,
    full_inertia_coefficients,
    modal_coefficients,
)
from ringgyro_ros.physics.model import ModalCoefficients, RingConfig

NODES = 64
"""Quadrature nodes over the ring: exact for the trigonometric polynomials of degree < 64 integrated here."""


def _ring(n):
    return RingConfig(mode_number=n, nonlinear=False)


def _fields(q, qd, n):
    """u_r, u_theta and their rates at the quadrature nodes for the inextensional mode q = (A, B):
    u_r = A cos n th + B sin n th, u_theta' = -u_r (Eq. 3, first order)."""
    th = 2.0 * np.pi * np.arange(NODES) / NODES
    c, s = np.cos(n * th), np.sin(n * th)
    ur = q[0] * c + q[1] * s
    ut = (-q[0] * s + q[1] * c) / n
    urd = qd[0] * c + qd[1] * s
    utd = (-qd[0] * s + qd[1] * c) / n
    return ur, ut, urd, utd


def _kinetic(q, qd, omega, ring, tangential=True):
    """(rho h b r / 2) int |v|^2 dtheta, v the inertial velocity of the mid-surface point in the ring's
    frame: (u_r' - Omega u_theta, u_theta' + Omega (r + u_r)); radial only: the first component."""
    ur, ut, urd, utd = _fields(q, qd, ring.mode_number)
    vr = urd - omega * ut
    vt = utd + omega * (ring.radius_m + ur)
    dens = ring.density_kg_m3 * ring.thickness_m * ring.height_m * ring.radius_m
    integrand = vr**2 + (vt**2 if tangential else 0.0)
    return 0.5 * dens * np.sum(integrand) * 2.0 * np.pi / NODES


def _prestress(q, omega, ring):
    """The hoop tension N0 = rho b h r^2 Omega^2 of the spinning ring working on the second-order membrane
    strain psi^2 / 2, psi = (du_r/dtheta - u_theta) / r: (N0 / (2 r)) int (du_r/dtheta - u_theta)^2 dtheta."""
    n = ring.mode_number
    th = 2.0 * np.pi * np.arange(NODES) / NODES
    dur = n * (-q[0] * np.sin(n * th) + q[1] * np.cos(n * th))
    _, ut, _, _ = _fields(q, (0.0, 0.0), n)
    n0 = ring.density_kg_m3 * ring.height_m * ring.thickness_m * ring.radius_m**2 * omega**2
    return n0 / (2.0 * ring.radius_m) * np.sum((dur - ut) ** 2) * 2.0 * np.pi / NODES


def _second(f, i, j, h=1e-3):
    """d^2 f / dx_i dx_j at 0 of a function of the 4-vector (q, q') (exact for a quadratic form)."""
    e = np.eye(4) * h
    return (f(e[i] + e[j]) - f(e[i] - e[j]) - f(-e[i] + e[j]) + f(-e[i] - e[j])) / (4.0 * h * h)


def _lagrangian_matrices(ring, omega, tangential=True):
    """(M, W, C) of T = q'^T M q' / 2 + Omega q'^T W q + Omega^2 q^T C q / 2 (+ terms free of q) by
    finite differences of the numerically integrated kinetic energy."""
    def t(x):
        return _kinetic(x[:2], x[2:], omega, ring, tangential)
    m = np.array([[_second(t, 2 + i, 2 + j) for j in range(2)] for i in range(2)])
    w = np.array([[_second(t, 2 + i, j) for j in range(2)] for i in range(2)]) / omega
    c = np.array([[_second(t, i, j) for j in range(2)] for i in range(2)]) / omega**2
    return m, w, c


J = np.array([[0.0, -1.0], [1.0, 0.0]])


@pytest.mark.parametrize('n', [2, 3, 4])
def test_full_ring_gives_bryans_gain(n):
    coeffs = full_inertia_coefficients(_ring(n))
    assert angular_gain(coeffs, n) == pytest.approx(2.0 / (n**2 + 1), rel=1e-12)
    assert bryan_gain(n) == pytest.approx(2.0 / (n**2 + 1), rel=1e-15)
    radial = modal_coefficients(_ring(n), 'radial')
    assert angular_gain(radial, n) == pytest.approx(1.0 / n**2, rel=1e-12)


@pytest.mark.parametrize('n', [2, 3])
def test_coefficients_are_the_lagrangian_of_the_rings_kinetic_energy(n):
    """Lagrange's equations of T give M q'' + Omega (W - W^T) q' + Omega' W q - Omega^2 C q: the mass, the
    Coriolis and Omega' coefficients and the centrifugal softening; the hoop prestress adds its stiffness."""
    ring = _ring(n)
    omega = 3.0
    full = full_inertia_coefficients(ring)
    m, w, c = _lagrangian_matrices(ring, omega)
    assert np.allclose(m, full.m0 * np.eye(2), rtol=1e-9, atol=1e-9 * full.m0)
    assert np.allclose(w - w.T, full.g1 * J, rtol=1e-9, atol=1e-9 * full.g1)
    assert np.allclose(w, full.g2 * J, rtol=1e-9, atol=1e-9 * full.g2)

    def v(x):
        return _prestress(x[:2], omega, ring)
    k_pre = np.array([[_second(v, i, j) for j in range(2)] for i in range(2)]) / omega**2
    assert np.allclose(k_pre - c, full.kcf * np.eye(2), rtol=1e-9, atol=1e-9 * abs(full.m0))


@pytest.mark.parametrize('n', [2, 3])
def test_radial_model_is_the_radial_velocity_alone(n):
    """Eq. 1's inertia rho h (u_r'' - Omega' u_theta - 2 Omega u_theta') is the Lagrangian of the radial
    velocity component only: its mass, Coriolis and Omega' coefficients are ModalCoefficients.from_ring's."""
    ring = _ring(n)
    radial = ModalCoefficients.from_ring(ring)
    assert modal_coefficients(ring, 'radial') == radial
    m, w, _ = _lagrangian_matrices(ring, 2.0, tangential=False)
    assert np.allclose(m, radial.m0 * np.eye(2), rtol=1e-9, atol=1e-9 * radial.m0)
    assert np.allclose(w - w.T, radial.g1 * J, rtol=1e-9, atol=1e-9 * radial.g1)
    assert np.allclose(w, radial.g2 * J, rtol=1e-9, atol=1e-9 * radial.g2)
    # the Omega^2 term is Eq. 1's rho h Omega^2 (2 u_theta' - u_r'') projected on cos n theta (Galerkin)
    th = 2.0 * np.pi * np.arange(NODES) / NODES
    term = 2.0 * (-np.cos(n * th)) + n**2 * np.cos(n * th)         # u_r = cos n th, u_theta' = -u_r
    galerkin = np.sum(term * np.cos(n * th)) * 2.0 * np.pi / NODES
    rho_h_br = ring.density_kg_m3 * ring.thickness_m * ring.height_m * ring.radius_m
    assert radial.kcf == pytest.approx(rho_h_br * galerkin, rel=1e-12)


def _first_order(coeffs, omega):
    """The 4x4 matrix of x' = L x, x = (A, B, A', B'), of the linearised modal equations at constant Omega."""
    m = coeffs.m0 * np.eye(2)
    g = coeffs.g1 * omega * J
    k = (coeffs.k + coeffs.kcf * omega**2) * np.eye(2)
    minv = np.linalg.inv(m)
    return np.block([[np.zeros((2, 2)), np.eye(2)], [-minv @ k, -minv @ g]])


@pytest.mark.parametrize('inertia', ['radial', 'full'])
@pytest.mark.parametrize('omega', [6.283, 300.0])
def test_eigenfrequencies_split_by_2nk_omega(inertia, omega):
    """scipy.linalg.eig of the generalized eigenproblem (M s^2 + G s + K) x = 0: the two modes split by
    g1 Omega / m = 2 n k Omega (exactly, for an isotropic ring) about sqrt(Omega^2 g1^2/(4 m^2) + (k + kcf
    Omega^2)/m); for n = 2 the split is 4 k Omega: 1.6 Omega (full) or Omega (radial)."""
    n = 2
    coeffs = modal_coefficients(_ring(n), inertia)
    big_m = np.block([[np.eye(2), np.zeros((2, 2))], [np.zeros((2, 2)), coeffs.m0 * np.eye(2)]])
    big_a = np.block([[np.zeros((2, 2)), np.eye(2)],
                      [-(coeffs.k + coeffs.kcf * omega**2) * np.eye(2), -coeffs.g1 * omega * J]])
    lam = scipy.linalg.eig(big_a, big_m, right=False)
    freqs = np.sort(lam.imag[lam.imag > 0.0])
    k_gain = 0.4 if inertia == 'full' else 0.25
    assert freqs[1] - freqs[0] == pytest.approx(2 * n * k_gain * omega, rel=1e-6)
    nu = coeffs.g1 / (2.0 * coeffs.m0)
    centre = math.sqrt(nu**2 * omega**2 + (coeffs.k + coeffs.kcf * omega**2) / coeffs.m0)
    assert 0.5 * (freqs[0] + freqs[1]) == pytest.approx(centre, rel=1e-10)


def test_full_ring_frequency_is_the_radial_one_over_sqrt_of_the_mass_ratio():
    """The elastic stiffness is the radial model's, so omega0 falls by n / sqrt(n^2 + 1)."""
    ring = RingConfig()
    radial, full = ModalCoefficients.from_ring(ring), full_inertia_coefficients(ring)
    w_r, w_f = math.sqrt(radial.k / radial.m0), math.sqrt(full.k / full.m0)
    assert w_f / w_r == pytest.approx(2.0 / math.sqrt(5.0), rel=1e-12)
    assert full.c / (2.0 * full.m0 * w_f) == pytest.approx(ring.damping_ratio, rel=1e-12)
    assert (full.k3, full.kv, full.kappa) == (radial.k3, radial.kv, radial.kappa)


@pytest.mark.parametrize('n', [2, 3, 4])
@pytest.mark.parametrize('inertia', ['radial', 'full'])
def test_free_precession_gain(n, inertia):
    """The undamped, undriven ring at constant Omega, propagated exactly (expm): a standing wave's pattern
    turns against the case at -k Omega, k = 1/n^2 (radial) or 2/(n^2 + 1) (full), within 1e-4."""
    coeffs = modal_coefficients(_ring(n), inertia)
    omega = 200.0
    w0 = math.sqrt(coeffs.k / coeffs.m0)
    lmat = _first_order(coeffs, omega)
    k_expected = 1.0 / n**2 if inertia == 'radial' else 2.0 / (n**2 + 1)
    duration = 10.0 / (k_expected * omega)                 # the pattern turns by 10 rad
    steps = 400
    step = scipy.linalg.expm(lmat * duration / steps)
    x = np.array([1e-7, 0.0, 0.0, 0.0])
    angles = []
    for _ in range(steps + 1):
        a = x[0] - 1j * x[2] / w0                          # the envelopes at the carrier's phase
        b = x[1] - 1j * x[3] / w0
        psi2 = math.atan2(2.0 * (a * b.conjugate()).real, abs(a) ** 2 - abs(b) ** 2)
        angles.append(psi2)
        x = step @ x
    turned = np.unwrap(angles)[-1] / (2.0 * n)             # the physical angle: the modal angle over n
    assert -turned / (omega * duration) == pytest.approx(k_expected, abs=1e-4 * k_expected)


def test_refusals():
    with pytest.raises(ConfigError, match='formulation consistent'):
        full_inertia_coefficients(dataclasses.replace(RingConfig(), formulation='paper'))
    with pytest.raises(ConfigError, match='model.inertia must be one of radial, full'):
        modal_coefficients(RingConfig(), 'tangential')


@pytest.mark.parametrize('inertia', ['radial', 'full'])
def test_sense_pole_is_minus_nu_over_g(inertia):
    """For matched modes the sense envelope decays at lam = c / (2 m0) (docs/model.md section 8), and the rate
    transfer G of linear.rate_transfer gives it as -nu / G with nu = g1 / (2 m0); -1 / (n G), the radial
    ring's form, is 0.625 lam for the full ring."""
    coeffs = modal_coefficients(RingConfig(), inertia)
    w0 = math.sqrt(coeffs.k / coeffs.m0)
    gain, _ = linear.rate_transfer(coeffs, np.zeros((0, 14)), w0)
    lam = coeffs.c / (2.0 * coeffs.m0)
    assert -coriolis_ratio(coeffs) / gain == pytest.approx(lam, rel=1e-12)
    radial_form = (-1.0 / (2 * gain)).real
    assert radial_form / lam == pytest.approx(1.0 if inertia == 'radial' else 0.625, rel=1e-12)
