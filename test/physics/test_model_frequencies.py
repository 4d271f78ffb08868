"""Natural frequencies of the ring against independent figures (paper section 4.1)."""
import math

import numpy as np
import pytest

from ringgyro_ros.physics import linear
from ringgyro_ros.physics.model import ModalCoefficients, RingConfig

E, RHO, R, H, N = 210e9, 8800.0, 500e-6, 12.5e-6, 2


def test_omega0_from_section_4_1():
    # omega0^2 = E h^2 n^2 (n^2 - 1) / (12 rho r^4), from Eq. 12 with k_r = 0
    expected = math.sqrt(E * H**2 * N**2 * (N**2 - 1) / (12.0 * RHO * R**4))
    assert expected == pytest.approx(244252.0, rel=1e-4)
    assert RingConfig().omega0_rad_s == pytest.approx(expected, rel=1e-12)


def paper_eigenfrequencies(omega):
    """Independent 4x4 eigenproblem of linearised Eqs. 12-13 per unit area (paper form)."""
    rho_h_pi = RHO * H * math.pi
    k = (E * H**3 / 12.0 / R**4 * N**2 * (N**2 - 1) + RHO * H * omega**2 * (N**2 - 2)) * math.pi
    g = 2.0 * rho_h_pi * omega / N
    # rho_h_pi A'' - g B' + k A = 0 ; rho_h_pi B'' + g A' + k B = 0
    m = np.array([[0, 1, 0, 0],
                  [-k / rho_h_pi, 0, 0, g / rho_h_pi],
                  [0, 0, 0, 1],
                  [0, -g / rho_h_pi, -k / rho_h_pi, 0]])
    ev = np.linalg.eigvals(m)
    return np.sort(ev.imag[ev.imag > 0])


@pytest.mark.parametrize('formulation', ['consistent', 'paper'])
@pytest.mark.parametrize('omega', [2.0 * math.pi, 60.0])
def test_split_frequencies_against_eigenproblem(omega, formulation):
    coeffs = ModalCoefficients.from_ring(RingConfig(formulation=formulation))
    got = linear.natural_frequencies(coeffs, np.zeros((0, 9)), omega)
    np.testing.assert_allclose(got, paper_eigenfrequencies(omega), atol=0.01)


def test_split_at_two_pi_and_the_papers_quoted_values():
    coeffs = ModalCoefficients.from_ring(RingConfig())
    np.testing.assert_allclose(linear.natural_frequencies(coeffs, np.zeros((0, 9)), 2.0 * math.pi),
                               [244248.96, 244255.25], atol=0.02)
    w1, w2 = paper_eigenfrequencies(2.0 * math.pi)
    # model-notes section 1: 244 248.96 and 244 255.25 rad/s (rounded to 0.01)
    assert w1 == pytest.approx(244248.96, abs=0.02)
    assert w2 == pytest.approx(244255.25, abs=0.02)
    assert (w2 - w1) == pytest.approx(2.0 * 2.0 * math.pi / N, rel=1e-3)
    # the paper's "2.4422e5 / 2.4428e5 at 2 pi rad/s" is what Omega = 60 rad/s gives
    w1_60, w2_60 = paper_eigenfrequencies(60.0)
    assert round(w1_60, -1) == pytest.approx(2.4422e5, abs=10)
    assert round(w2_60, -1) == pytest.approx(2.4428e5, abs=10)
    assert abs(w1 - 2.4422e5) > 20.0  # ...and is not what 2 pi rad/s gives


def test_cubic_stiffness_ratio_is_r2_over_h2_kappa2():
    """The cubic term relative to the linear one: (E h / r^2) kappa^2 / (E h^3 / r^4) = (r/h)^2 kappa^2.

    model-notes section 4 quotes 8.1e6 X^2; the paper's equations give 8.1e9 X^2.
    """
    coeffs = ModalCoefficients.from_ring(RingConfig())
    gamma = N * (1 - 1 / N**2) ** 2
    kappa = N * gamma / (2 * R)
    ratio = (R / H) ** 2 * kappa**2 / (N**2 * (N**2 - 1) / 12.0)
    assert coeffs.k3 / coeffs.k == pytest.approx(ratio, rel=1e-12)
    assert ratio == pytest.approx(8.1e9, rel=1e-3)
