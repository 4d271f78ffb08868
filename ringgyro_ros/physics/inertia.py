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
import math

from ..errors import ConfigError
from .model import ModalCoefficients, RingConfig

INERTIA_MODELS = ('radial', 'full')
"""``model.inertia``: Eq. 1's radial inertia (the paper's, the default) or the full inextensional ring's."""


def full_inertia_coefficients(ring: RingConfig) -> ModalCoefficients:
    """The modal coefficients of ``ring`` with its tangential inertia (module docstring).

    Same names and units as :meth:`ModalCoefficients.from_ring` (consistent formulation): m0 is the
    full modal mass [kg], c = 2 zeta omega0 m0 with omega0 = sqrt(k / m0) of the full ring [N s/m],
    kcf [kg], g1 and g2 [kg]; k, k3, kv and kappa are the radial model's.

    Raises
    ------
    ConfigError
        For the paper formulation, which is Eq. 1 as printed (radial inertia only).
    """
    if ring.formulation != 'consistent':
        msg = ('model.inertia full needs model.formulation consistent (the paper formulation is Eq. 1 as printed, '
               'with radial inertia only)')
        raise ConfigError(msg)
    radial = ModalCoefficients.from_ring(ring)
    n = ring.mode_number
    m_r = radial.m0
    m = m_r * (1.0 + 1.0 / n**2)
    return dataclasses.replace(
        radial,
        m0=m,
        c=2.0 * ring.damping_ratio * math.sqrt(radial.k / m) * m,
        kcf=m_r * (n**2 - 3),
        g1=4.0 * m_r / n,
        g2=2.0 * m_r / n,
    )


def modal_coefficients(ring: RingConfig, inertia: str = 'radial') -> ModalCoefficients:
    """The modal coefficients of ``ring`` for ``model.inertia`` (:data:`INERTIA_MODELS`)."""
    if inertia == 'radial':
        return ModalCoefficients.from_ring(ring)
    if inertia == 'full':
        return full_inertia_coefficients(ring)
    msg = f'model.inertia must be one of {", ".join(INERTIA_MODELS)}, got {inertia!r}'
    raise ConfigError(msg)


def coriolis_ratio(coeffs: ModalCoefficients) -> float:
    """nu = g1 / (2 m0) [-]: the rate at which the modal angle of (A, B) turns per rad/s of input.

    1/n for the radial ring, 2n/(n^2 + 1) for the full one. Where the radial model's formulas write n they
    mean 1/nu: the sense envelope's pole -nu / G (G the rate transfer) and the thermomechanical ARW
    sigma_e / (nu A0) (docs/full_inertia.md section 5).
    """
    return coeffs.g1 / (2.0 * coeffs.m0)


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
