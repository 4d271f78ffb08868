"""physics/expm.py against scipy.linalg.expm and against closed forms."""
import numpy as np
import pytest
import scipy.linalg

from ringgyro_ros.physics import etd
from ringgyro_ros.physics.expm import expm


def _taylor_reference(a):
    """e^A in extended precision (x86 long double, 64-bit mantissa): 40 Taylor terms of A / 2^12, squared
    12 times. Independent of the Pade code and about 1000 times more precise than float64."""
    x = a.astype(np.longdouble) / 2**12
    r = term = np.eye(len(a), dtype=np.longdouble)
    for k in range(1, 40):
        term = term @ x / k
        r = r + term
    for _ in range(12):
        r = r @ r
    return r


@pytest.mark.parametrize('scale', [1e-4, 0.01, 0.2, 0.9, 2.0, 5.0, 40.0, 1e3])
def test_matches_extended_precision_at_every_pade_degree(scale):
    """Random matrices scaled across every degree's range (3 ... 13 and the squarings): within 1e-13 of
    the largest element (measured: 2e-16 ... 8e-14), and scipy.linalg.expm within its own error
    (measured up to 4e-12 of it, on a 2x2 of norm 1000)."""
    rng = np.random.default_rng(int(scale * 1000) % 2**32)
    for n in (2, 6, 16):
        a = rng.standard_normal((n, n))
        a *= scale / np.max(np.sum(np.abs(a), axis=0))
        want = _taylor_reference(a)
        size = float(np.max(np.abs(want)))
        got = expm(a)
        assert float(np.max(np.abs(got - want))) <= 1e-13 * size * max(1.0, scale / 100.0)
        assert float(np.max(np.abs(got - scipy.linalg.expm(a)))) <= 1e-11 * size


def test_closed_forms():
    """A rotation generator, a nilpotent Jordan block and a diagonal."""
    w = 3.7
    np.testing.assert_allclose(expm(np.array([[0.0, -w], [w, 0.0]])),
                               [[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]], atol=1e-15)
    np.testing.assert_allclose(expm(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])),
                               [[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(expm(np.diag([-30.0, 0.5, 2.0])), np.diag(np.exp([-30.0, 0.5, 2.0])), rtol=1e-13)


def test_carrier_propagators_match_scipy():
    """The augmented block matrices the carrier builds (phi functions, forced response) at its step."""
    omega = 2 * np.pi * 38872.0
    lmat = np.array([[0.0, 1.0, 0.0, 0.0], [-omega**2, -3.0, 0.0, 2.0], [0.0, 0.0, 0.0, 1.0],
                     [0.0, -2.0, -(omega * 1.0001)**2, -3.1]])
    h = 2 * np.pi / omega / 8
    s = np.diag([1.0, 1.0 / omega, 1.0, 1.0 / omega])
    ly = s @ lmat @ np.linalg.inv(s) * h
    big = np.zeros((16, 16))
    big[:4, :4] = ly
    for k in range(3):
        big[4 * k:4 * k + 4, 4 * k + 4:4 * k + 8] = np.eye(4)
    np.testing.assert_allclose(expm(big), scipy.linalg.expm(big), rtol=1e-12, atol=1e-15)
    mats = etd.etd_matrices(lmat, h, omega, force=np.array([0, 1e3, 0, 0], dtype=complex), drive_omega_rad_s=omega)
    assert np.all(np.isfinite(mats))


def test_bad_input_refused():
    with pytest.raises(ValueError, match='square'):
        expm(np.zeros((2, 3)))
    with pytest.raises(ValueError, match='finite'):
        expm(np.array([[np.nan]]))
