"""The ring's inertia: radial only (Eq. 1 as printed) or radial plus tangential (docs/full_inertia.md).

Eq. 1 keeps only rho h u_r'' in the inertia. The inextensional mode of Eq. 2 also moves tangentially,
u_theta = u_r' / n^2 (u_theta' = -u_r), and with that motion in the kinetic energy of the rotating ring,

    T = (rho h b r / 2) int [(u_r' - Omega u_theta)^2 + (u_theta' + Omega (r + u_r))^2] dtheta

(dots are time derivatives here), Lagrange's equations of the mode give, with m_r = rho h pi b r the
radial model's modal mass:

    mass            m = m_r (1 + 1/n^2)            (radial: m_r)
    Coriolis        g1 = 4 m_r / n                 (radial: 2 m_r / n)
    angular accel.  g2 = 2 m_r / n                 (radial: m_r / n)
    Omega^2 terms   kcf = m_r (n^2 - 3)            (radial: m_r (n^2 - 2))

kcf is the hoop prestress rho h r^2 Omega^2 on the inextensional mode, m_r (n^2 - 1)^2 / n^2, less the
centrifugal softening of both components, m_r (1 + 1/n^2). The angular gain g1 / (2 m n) is then
Bryan's 2 / (n^2 + 1) (0.4 for n = 2) instead of 1 / n^2.

The elastic terms (k, k3) and the nonlinear inertia kv of u_r's second-order part are the radial
model's; the tangential second-order inertia, of relative size (kappa a)^2 / (8 n^2), is left out
(docs/full_inertia.md). No ROS dependency; SI units.
"""
from __future__ import annotations

import dataclasses

from .model import ModalCoefficients, RingConfig


def full_inertia_coefficients(ring: RingConfig) -> ModalCoefficients:
    """The modal coefficients of ``ring`` with its tangential inertia (module docstring).

    :meth:`ModalCoefficients.from_ring` of ``ring`` with ``inertia='full'``: m0 is the full modal mass [kg],
    c = 2 zeta omega0 m0 with omega0 = sqrt(k / m0) of the full ring [N s/m], kcf [kg], g1 and g2 [kg]; k, k3,
    kv and kappa are the radial model's.

    Raises
    ------
    ConfigError
        For the paper formulation, which is Eq. 1 as printed (radial inertia only).
    """
    return modal_coefficients(ring, 'full')


def modal_coefficients(ring: RingConfig, inertia: str = 'radial') -> ModalCoefficients:
    """The modal coefficients of ``ring`` for ``model.inertia`` ``inertia`` (:data:`.model.INERTIA_MODELS`; ConfigError
    for another)."""
    return ModalCoefficients.from_ring(dataclasses.replace(ring, inertia=inertia))


def coriolis_ratio(coeffs: ModalCoefficients) -> float:
    """nu = g1 / (2 m0) [-] (:attr:`ModalCoefficients.coriolis_ratio`)."""
    return coeffs.coriolis_ratio


def angular_gain(coeffs: ModalCoefficients, mode_number: int) -> float:
    """The angular gain k = g1 / (2 m0 n) [-]: the pattern turns against the case at -k Omega.

    The modal angle of (A, B) turns at -g1 Omega / (2 m0) (docs/whole_angle.md section 2) and the
    pattern's physical angle is the modal angle over n: 1/n^2 for the radial ring, 2/(n^2 + 1) for the
    full one.
    """
    return coriolis_ratio(coeffs) / mode_number


def bryan_gain(mode_number: int) -> float:
    """Bryan's angular gain of the inextensional thin ring, 2 / (n^2 + 1) [-] (G. H. Bryan, 1890)."""
    return 2.0 / (mode_number**2 + 1.0)
