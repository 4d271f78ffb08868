"""The linearised ring: matrices, frequencies, steady drive state, scale factor.

Linearising the modal equations of :mod:`.model` about q = 0 at a constant rate Omega,
with the electrode forces replaced by their mean over a drive cycle (a constant
electrostatic stiffness) and their first harmonic (the drive):

    m0 q'' + (c I + g1 Omega J) q' + (K_mech(Omega) - K_es) q = Re(F e^{i phi(t)})

K_es = dQ/dq at q = 0 averaged over a drive cycle is the electrostatic softening.
Everything here is analytic or a small dense linear-algebra problem (no integration).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ConfigError
from .frozen import frozen
from .model import COL, ModalCoefficients

J = np.array([[0.0, -1.0], [1.0, 0.0]])


def mean_square_voltage(electrodes: np.ndarray, physical_force: bool) -> np.ndarray:
    """Cycle mean of the force factor w(t) per electrode [V^2].

    Physical: (V_dc + V_ac cos)^2 averages to V_dc^2 + V_ac^2 / 2; paper: V_ac^2 cos
    averages to 0.
    """
    if not physical_force:
        return np.zeros(electrodes.shape[0])
    return electrodes[:, COL['vdc']] ** 2 + 0.5 * electrodes[:, COL['vac']] ** 2


def electrostatic_stiffness(coeffs: ModalCoefficients, electrodes: np.ndarray) -> np.ndarray:
    """Mean electrostatic stiffness K_es = dQ/dq at q = 0 [N/m], shape (2, 2).

    With F_i = coef_i w_i / g_i^2, g_i = d_i - u_r and Q_A = sum F_i (c_i - kappa A):
    dQ_A/dA = sum 2 coef_i w_i c_i^2 / d_i^3 - kappa sum coef_i w_i / d_i^2, etc.
    Positive entries soften the ring.
    """
    if electrodes.shape[0] == 0:
        return np.zeros((2, 2))
    w = mean_square_voltage(electrodes, coeffs.physical_force)
    ci, si, d, coef = (electrodes[:, COL[k]] for k in ('c', 's', 'gap', 'coef'))
    s3 = 2.0 * coef * w / d**3
    s2 = coef * w / d**2
    k = np.array([
        [np.sum(s3 * ci * ci) - coeffs.kappa * np.sum(s2), np.sum(s3 * ci * si)],
        [np.sum(s3 * si * ci), np.sum(s3 * si * si) - coeffs.kappa * np.sum(s2)],
    ])
    if not coeffs.project_b:
        k[1, :] = 0.0
    return k


def mean_force(coeffs: ModalCoefficients, electrodes: np.ndarray) -> np.ndarray:
    """Cycle-mean generalised electrode force at q = 0 [N], shape (2,)."""
    if electrodes.shape[0] == 0:
        return np.zeros(2)
    w = mean_square_voltage(electrodes, coeffs.physical_force)
    f = electrodes[:, COL['coef']] * w / electrodes[:, COL['gap']] ** 2
    out = np.array([np.sum(f * electrodes[:, COL['c']]), np.sum(f * electrodes[:, COL['s']])])
    if not coeffs.project_b:
        out[1] = 0.0
    return out


def drive_force_phasor(coeffs: ModalCoefficients, electrodes: np.ndarray) -> np.ndarray:
    """First-harmonic generalised force at q = 0, complex (F_A, F_B) [N].

    The modal force is Re(F e^{i phi}) with phi the drive phase. Physical: the cross term
    2 V_dc V_ac cos(phi + phase_i); paper: V_ac^2 cos(phi + phase_i).
    """
    if electrodes.shape[0] == 0:
        return np.zeros(2, dtype=complex)
    ph = electrodes[:, COL['cph']] + 1j * electrodes[:, COL['sph']]  # e^{i phase_i}
    if coeffs.physical_force:
        amp = 2.0 * electrodes[:, COL['vdc']] * electrodes[:, COL['vac']]
    else:
        amp = electrodes[:, COL['vac']] ** 2
    f = electrodes[:, COL['coef']] * amp / electrodes[:, COL['gap']] ** 2 * ph
    out = np.array([np.sum(f * electrodes[:, COL['c']]), np.sum(f * electrodes[:, COL['s']])], dtype=complex)
    if not coeffs.project_b:
        out[1] = 0.0
    return out


@frozen
class LinearModel:
    """Second-order linear matrices of one ring at a reference rate."""

    mass: np.ndarray        # (2, 2) [kg]
    damping: np.ndarray     # (2, 2) [N s/m], includes the Coriolis term g1 Omega J
    stiffness: np.ndarray   # (2, 2) [N/m], mechanical + centrifugal - electrostatic
    omega_rad_s: float

    def state_matrix(self) -> np.ndarray:
        """First-order 4x4 matrix L for x = (A, A', B, B')."""
        minv = np.linalg.inv(self.mass)
        kk = minv @ self.stiffness
        cc = minv @ self.damping
        lmat = np.zeros((4, 4))
        lmat[0, 1] = 1.0
        lmat[2, 3] = 1.0
        for i, row in ((0, 1), (1, 3)):
            lmat[row, 0] = -kk[i, 0]
            lmat[row, 2] = -kk[i, 1]
            lmat[row, 1] = -cc[i, 0]
            lmat[row, 3] = -cc[i, 1]
        return lmat


def linear_model(coeffs: ModalCoefficients, electrodes: np.ndarray, omega_rad_s: float) -> LinearModel:
    """Linearise about q = 0 at constant rate ``omega_rad_s`` with mean electrostatic stiffness."""
    mass = coeffs.m0 * np.eye(2)
    damping = (coeffs.c * np.eye(2) + coeffs.g1 * omega_rad_s * J
               + np.array([[coeffs.dc_c, coeffs.dc_s], [coeffs.dc_s, -coeffs.dc_c]]))
    k_mech = ((coeffs.k + coeffs.kcf * omega_rad_s**2) * np.eye(2)
              + np.array([[coeffs.dk_c, coeffs.dk_s], [coeffs.dk_s, -coeffs.dk_c]]))
    return LinearModel(mass, damping, k_mech - electrostatic_stiffness(coeffs, electrodes), omega_rad_s)


def natural_frequencies(coeffs: ModalCoefficients, electrodes: np.ndarray, omega_rad_s: float,
                        undamped: bool = True) -> np.ndarray:
    """The two natural frequencies omega1 <= omega2 [rad/s] from the 4x4 eigenproblem."""
    lin = linear_model(coeffs, electrodes, omega_rad_s)
    if undamped:
        lin = dataclasses.replace(lin, damping=coeffs.g1 * omega_rad_s * J)
    eig = np.linalg.eigvals(lin.state_matrix())
    freqs = np.sort(np.abs(eig.imag[eig.imag > 0.0]))
    return freqs


def steady_state(coeffs: ModalCoefficients, electrodes: np.ndarray, omega_rad_s: float,
                 drive_omega_rad_s: float, point: OperatingPoint | None = None):
    """Linear steady state: static offset and complex amplitudes of A and B.

    Returns
    -------
    q_static_m : ndarray, shape (2,)
        Deflection under the mean electrode force [m].
    phasor_m : ndarray, complex, shape (2,)
        (a, b) with A(t) = Re(a e^{i phi(t)}), phi the drive phase [m].

    With ``point`` the effective (harmonic-balance) drive stiffness, mass and sense
    stiffness replace the linear ones, which starts a nonlinear ring near its orbit.
    """
    lin = linear_model(coeffs, electrodes, omega_rad_s)
    w = drive_omega_rad_s
    stiffness, mass = lin.stiffness.copy(), lin.mass.copy()
    if point is not None:
        stiffness[0, 0] = point.drive_stiffness_n_m + coeffs.kcf * omega_rad_s**2
        stiffness[1, 1] = point.sense_stiffness_n_m + coeffs.kcf * omega_rad_s**2
        mass[:] = point.drive_mass_kg * np.eye(2)
    dyn = stiffness - w * w * mass + 1j * w * lin.damping
    phasor = np.linalg.solve(dyn, drive_force_phasor(coeffs, electrodes))
    q_static = np.linalg.solve(lin.stiffness, mean_force(coeffs, electrodes))
    return q_static, phasor


def rate_transfer(coeffs: ModalCoefficients, electrodes: np.ndarray, drive_omega_rad_s: float,
                  point: OperatingPoint | None = None):
    """Sense response per unit drive amplitude: b / a = r0 + G Omega (linearised).

    From the B row of the linear model with A = Re(a e^{i omega t}) prescribed:
    (K_BB - m0 w^2 + i w c) b = -(K_BA + i w g1 Omega) a. Returns (G [s/rad], r0 [-]):
    G is the complex scale factor used by the demodulator, r0 the zero-rate offset
    (quadrature and bias from electrode cross-coupling; 0 for symmetric layouts).
    For matched modes G = -1 / (n zeta omega0) exactly. With ``point`` the sense stiffness
    and mass are the harmonic-balance ones at the drive amplitude (:class:`OperatingPoint`).
    """
    lin = linear_model(coeffs, electrodes, 0.0)
    w = drive_omega_rad_s
    kbb, mass = lin.stiffness[1, 1], coeffs.m0
    if point is not None:
        kbb, mass = point.sense_stiffness_n_m, point.drive_mass_kg
    den = kbb - mass * w * w + 1j * w * coeffs.c
    gain = -1j * w * coeffs.g1 / den
    r0 = -lin.stiffness[1, 0] / den
    return complex(gain), complex(r0)


def pull_in_margin(coeffs: ModalCoefficients, electrodes: np.ndarray) -> float:
    """Smallest eigenvalue of the linearised stiffness over the mechanical one [-].

    1 without electrodes; 0 at the static pull-in of the symmetric layout (the
    electrostatic softening cancels the ring's stiffness); negative beyond it.
    """
    lin = linear_model(coeffs, electrodes, 0.0)
    return float(np.min(np.linalg.eigvalsh(0.5 * (lin.stiffness + lin.stiffness.T))) / coeffs.k)


@frozen
class OperatingPoint:
    """Steady drive of the nonlinear ring by first-order harmonic balance.

    With A = a cos(phi) the first harmonic of Eq. 12 gives an effective drive stiffness
    K_AA + (3/4) k3 |a|^2 and mass m0 + kv |a|^2 / 2 (the nonlinear inertia and velocity terms
    combined; m0 (1 + kappa^2 |a|^2) for the radial ring, whose kv is 2 m0 kappa^2). In Eq. 13 the
    2 omega parts of A^2 pump B parametrically:
    the part of B in phase with A (where matched-mode Coriolis motion lies) sees
    K_BB + (3/4) k3 |a|^2 and m0 + kv |a|^2 / 2, the quadrature part
    K_BB + k3 |a|^2 / 4 and m0 - kv |a|^2 / 2; the rate scale factor uses the
    in-phase pair (checked against a shooting solution of the full equations,
    docs/model.md). For gamma = 0 this reduces to the linear model.
    """

    drive_omega_rad_s: float    # phase resonance of the drive mode at amplitude |a|
    drive_amplitude_m: float    # |a| at that frequency
    sense_stiffness_n_m: float  # K_BB + (3/4) k3 |a|^2 (in-phase part)
    drive_stiffness_n_m: float  # K_AA + (3/4) k3 |a|^2
    drive_mass_kg: float        # m0 + kv |a|^2 / 2, also the in-phase sense mass


def operating_point(coeffs: ModalCoefficients, electrodes: np.ndarray,
                    drive_omega_rad_s: float | None = None, iterations: int = 50) -> OperatingPoint:
    """Drive amplitude and effective stiffnesses at the steady drive (harmonic balance).

    If ``drive_omega_rad_s`` is None the drive sits at the amplitude-dependent phase
    resonance (the backbone), found by fixed-point iteration; otherwise the amplitude
    is the Duffing response at that frequency (the branch reached from the linear start).
    """
    lin = linear_model(coeffs, electrodes, 0.0)
    kaa, kbb = lin.stiffness[0, 0], lin.stiffness[1, 1]
    if kaa <= 0.0:
        msg = 'the electrostatic softening exceeds the drive-mode stiffness (beyond pull-in)'
        raise ConfigError(msg)
    force = abs(drive_force_phasor(coeffs, electrodes)[0])
    amp = 0.0
    w = math.sqrt(kaa / coeffs.m0) if drive_omega_rad_s is None else drive_omega_rad_s
    for _ in range(iterations):
        k_eff = kaa + 0.75 * coeffs.k3 * amp * amp
        m_eff = coeffs.m0 + 0.5 * coeffs.kv * amp * amp
        if drive_omega_rad_s is None:
            w = math.sqrt(k_eff / m_eff)
        new = force / abs(k_eff - m_eff * w * w + 1j * w * lin.damping[0, 0])
        if abs(new - amp) <= 1e-12 * max(new, 1e-300):
            amp = new
            break
        amp = 0.5 * (amp + new) if drive_omega_rad_s is not None else new
    k_eff = kaa + 0.75 * coeffs.k3 * amp * amp
    m_eff = coeffs.m0 + 0.5 * coeffs.kv * amp * amp
    return OperatingPoint(w, amp, kbb + 0.75 * coeffs.k3 * amp * amp, k_eff, m_eff)
