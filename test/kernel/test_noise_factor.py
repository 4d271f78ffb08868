"""The envelope fast step's noise (kernel/rg_affine.c, rg_affine_noise_factor): the joint covariance of the
end state and the step's mean of z' = L z + w (Van Loan's exact discretisation), held to analytic figures
and to an independent quadrature of the integral it stands for."""
import numpy as np
import pytest
from scipy.integrate import simpson
from scipy.linalg import expm

from ringgyro_ros import kernel

T_S = 0.489e-3
"""A control interval of the default ring [s]."""


def covariance(lmat, span_s):
    s = kernel.noise_factor(lmat, span_s)
    assert s is not None
    assert np.allclose(s, np.tril(s), rtol=0, atol=0)
    return s @ s.T


def test_brownian_motion_and_its_mean():
    # L = 0: z is Brownian motion, var z(T) = T, cov(z(T), mean) = T / 2, var mean = T / 3
    q = covariance(np.zeros((4, 4)), T_S)
    eye = np.eye(4)
    np.testing.assert_allclose(q[:4, :4], T_S * eye, rtol=1e-12, atol=1e-12 * T_S)
    np.testing.assert_allclose(q[:4, 4:], T_S / 2 * eye, rtol=1e-12, atol=1e-12 * T_S)
    np.testing.assert_allclose(q[4:, 4:], T_S / 3 * eye, rtol=1e-12, atol=1e-12 * T_S)


def test_decaying_rotating_envelope():
    # L = -lambda I + a rotation in each mode's plane and a coupling between them (both skew): the end
    # state's variance is that of the decaying envelope, (1 - e^{-2 lambda T}) / (2 lambda), per component
    lam, w, k = 160.0, 40.0, 25.0
    skew = np.array([[0, w, k, 0], [-w, 0, 0, k], [-k, 0, 0, w], [0, -k, -w, 0]], dtype=float)
    q = covariance(-lam * np.eye(4) + skew, T_S)
    np.testing.assert_allclose(q[:4, :4], -np.expm1(-2 * lam * T_S) / (2 * lam) * np.eye(4), rtol=1e-12,
                               atol=1e-12 * T_S)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_any_affine_model_against_a_quadrature(seed):
    """Q = int_0^T e^{A s} G G^T e^{A^T s} ds, A = [[L, 0], [I / T, 0]], G = [I; 0], by Simpson's rule on
    4001 nodes of SciPy's matrix exponential (||L T|| about 0.4, as the fast path allows)."""
    rng = np.random.default_rng(seed)
    lmat = rng.normal(size=(4, 4)) * 0.1 / T_S
    a = np.zeros((8, 8))
    a[:4, :4] = lmat
    a[4:, :4] = np.eye(4) / T_S
    g = np.vstack([np.eye(4), np.zeros((4, 4))])
    s = np.linspace(0.0, T_S, 4001)
    integrand = np.array([expm(a * si) @ g @ g.T @ expm(a * si).T for si in s])
    want = simpson(integrand, x=s, axis=0)
    np.testing.assert_allclose(covariance(lmat, T_S), want, rtol=1e-9, atol=1e-12 * T_S)


def test_a_growing_mode_is_still_a_covariance_and_bad_spans_are_refused():
    q = covariance(np.diag([300.0, -100.0, 50.0, 0.0]), T_S)
    np.testing.assert_allclose(q[0, 0], np.expm1(600.0 * T_S) / 600.0, rtol=1e-12)
    with pytest.raises(ValueError, match='T > 0'):
        kernel.noise_factor(np.zeros((4, 4)), 0.0)
