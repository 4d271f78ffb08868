"""Ring gyroscope model: parameters, electrodes, modal coefficients, right-hand side.

The model is the two-mode (n-th flexural pair) ring of I. F. Gebrel and S. F. Asokanthan,
"Influence of System and Actuator Nonlinearities on the Dynamics of Ring-Type MEMS
Gyroscopes", Eqs. 2, 12, 13 and 15, with the corrections of docs/model.md:

    M(q) q'' + c q' + [k + k_cf Omega^2 + k3 |q|^2 + kv |q'|^2] q
        + g1 Omega J q' + g2 Omega' J q = Q(q, t),       q = (A, B),  J = [[0, -1], [1, 0]]

with M(q) = m0 I + kv q q^T (the nonlinear inertia of Eq. 12), and Q the generalised
electrode forces (virtual work of F_i = eps0 a_i V_i(t)^2 / (2 g_i^2) through
du_r/dA, du_r/dB of Eq. 2).

Two formulations (``formulation``):

- ``consistent`` (default): Eqs. 12-13 multiplied by the area element b r so that every
  term is a force in N (m0 = rho h pi b r is the generalised modal mass) and the damping
  is c = 2 zeta omega0 m0, i.e. zeta is the damping ratio it claims to be.
- ``paper``: Eqs. 12, 13, 15 exactly as printed: per-unit-area inertia and stiffness
  (rho h pi in kg/m^2), damping 2 zeta omega0 with no mass factor, the force
  V^2 cos(omega t) eps0 a / (2 g^2) of Eq. 15 in N, and f_Nes2 = 0.

This module has no ROS dependency. Units are SI and stated in every name.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ConfigError
from .frozen import frozen

EPSILON0_F_M = 8.8541878128e-12
"""Vacuum permittivity [F/m] (CODATA 2018)."""

FORMULATIONS = ('consistent', 'paper')

INERTIA_MODELS = ('radial', 'full')
"""``model.inertia``: Eq. 1's radial inertia (the paper's, the default) or the full inextensional ring's, radial
plus tangential (docs/full_inertia.md)."""


@frozen
class RingConfig:
    """Geometry, material and damping of the ring (paper section 4.1 by default).

    Attributes
    ----------
    radius_m, thickness_m, height_m : float
        Mean radius r, radial thickness h, axial height b [m].
    youngs_modulus_pa, density_kg_m3 : float
        E [Pa] and rho [kg/m^3].
    damping_ratio : float
        Modal damping ratio zeta [-] (Q = 1 / (2 zeta) in the consistent formulation).
    mode_number : int
        Flexural mode number n (2 for the paper's gyroscope).
    nonlinear : bool
        Keep the geometric nonlinearity gamma = n (1 - 1/n^2)^2; False gives gamma = 0.
    support_stiffness_n_m3 : float
        Radial support stiffness k_r per unit mid-surface area [N/m^3] (as in Eq. 1).
    formulation : str
        ``'consistent'`` or ``'paper'`` (module docstring).
    translation_stiffness_n_m : float
        Stiffness of the support against the ring's in-plane translation, the n = 1 rigid motion [N/m]
        (0: a rigid support). With the ring's mass it sets the support frequency; a specific force f
        moves the ring by -f / omega_s^2 (docs/model.md section 13).
    inertia : str
        ``'radial'`` (Eq. 1: rho h u_r'' alone) or ``'full'`` (with the tangential motion u_theta = u_r' / n^2 of
        the inextensional mode; consistent formulation only): :data:`INERTIA_MODELS`, docs/full_inertia.md.
    support_stiffness_n_m : float
        The suspension's modal stiffness k_s on each n-th mode [N/m] (0: the paper's free ring): 4n radial spokes
        of stiffness k_s / (2n) each, symmetric, so both modes stiffen alike; to the two-mode model exactly the
        support k_r = k_s / (pi b r) (:attr:`radial_support_n_m3`; docs/model.md, "Suspension").
    """

    radius_m: float = 500e-6
    thickness_m: float = 12.5e-6
    height_m: float = 30e-6
    youngs_modulus_pa: float = 210e9
    density_kg_m3: float = 8800.0
    damping_ratio: float = 1e-4
    mode_number: int = 2
    nonlinear: bool = True
    support_stiffness_n_m3: float = 0.0
    formulation: str = 'consistent'
    translation_stiffness_n_m: float = 200.0
    inertia: str = 'radial'
    support_stiffness_n_m: float = 0.0

    def validate(self) -> None:
        """Raise ConfigError with a one-line reason if the parameters are unusable together (each one's
        range is the parameter registry's, :mod:`ringgyro_ros.parameters.registry`)."""
        if self.thickness_m >= self.radius_m:
            msg = 'ring.thickness_m must be much smaller than ring.radius_m (thin-ring model)'
            raise ConfigError(msg)
        if self.inertia not in INERTIA_MODELS:
            msg = f'model.inertia must be one of {", ".join(INERTIA_MODELS)}, got {self.inertia!r}'
            raise ConfigError(msg)
        if self.inertia == 'full' and self.formulation != 'consistent':
            msg = ('model.inertia full needs model.formulation consistent (the paper formulation is Eq. 1 as printed, '
                   'with radial inertia only)')
            raise ConfigError(msg)

    @property
    def mass_kg(self) -> float:
        """The ring's mass rho 2 pi r h b [kg]: what translates on the support."""
        return self.density_kg_m3 * 2.0 * math.pi * self.radius_m * self.thickness_m * self.height_m

    @property
    def support_frequency_hz(self) -> float:
        """The translation's natural frequency sqrt(k_t / m) / (2 pi) [Hz] (inf: rigid)."""
        k = self.translation_stiffness_n_m
        return math.inf if k == 0.0 else math.sqrt(k / self.mass_kg) / (2.0 * math.pi)

    @property
    def gamma(self) -> float:
        """Nonlinearity measure gamma = n (1 - 1/n^2)^2, or 0 for the linear model."""
        n = self.mode_number
        return n * (1.0 - 1.0 / n**2) ** 2 if self.nonlinear else 0.0

    @property
    def kappa_1_m(self) -> float:
        """kappa = n gamma / (2 r) [1/m], the coefficient of the nonlinear mode terms."""
        return self.mode_number * self.gamma / (2.0 * self.radius_m)

    @property
    def radial_support_n_m3(self) -> float:
        """The support per unit mid-surface area, k_r + k_s / (pi b r) [N/m^3]: the suspension's 4n spokes,
        whose tips move with u_r (Eq. 2), add k_s to the modal stiffness and k_s kappa^2 to the cubic one, as a
        foundation k_s / (pi b r) does (docs/model.md, "Suspension"). The paper formulation's modal stiffness is
        per area, k_s / (b r): the same omega0 in both."""
        return self.support_stiffness_n_m3 + self.support_stiffness_n_m / (math.pi * self.height_m * self.radius_m)

    @property
    def bending_stiffness_n_m3(self) -> float:
        """EI / (b r^4) n^2 (n^2 - 1) + the support (:attr:`radial_support_n_m3`) per unit area [N/m^3]
        (I = b h^3 / 12)."""
        n = self.mode_number
        ei_over_b = self.youngs_modulus_pa * self.thickness_m**3 / 12.0
        return ei_over_b / self.radius_m**4 * n**2 * (n**2 - 1) + self.radial_support_n_m3

    @property
    def modal_mass_factor(self) -> float:
        """The modal mass over the radial motion's, m0 / m_r [-]: 1 (``radial``) or 1 + 1/n^2 (``full``: the
        tangential motion u_theta = u_r' / n^2 adds its kinetic energy, docs/full_inertia.md section 3)."""
        return 1.0 + 1.0 / self.mode_number**2 if self.inertia == 'full' else 1.0

    @property
    def omega0_rad_s(self) -> float:
        """Mechanical natural frequency of the stationary ring [rad/s].

        omega0^2 = [EI/(b r^4) n^2 (n^2 - 1) + k_r + k_s / (pi b r)] / (rho h f), f the :attr:`modal_mass_factor`:
        the same in both formulations (the common factor pi, or pi b r, cancels); consistent, (k + k_s) / m0.
        """
        return math.sqrt(self.bending_stiffness_n_m3 / (self.density_kg_m3 * self.thickness_m * self.modal_mass_factor))


@frozen
class ModalCoefficients:
    """Coefficients of the modal equations (module docstring), in the chosen formulation.

    In the consistent formulation every coefficient is per generalised coordinate in N
    (mass kg, damping N s/m, stiffness N/m); in the paper formulation per unit area.
    """

    m0: float      # modal mass coefficient [kg] (paper: [kg/m^2])
    c: float       # damping coefficient [N s/m] (paper: 2 zeta omega0 [1/s], as printed)
    k: float       # linear elastic + support stiffness [N/m] (paper: [N/m^3])
    kcf: float     # centrifugal stiffness per Omega^2 [kg] (k += kcf Omega^2)
    k3: float      # cubic stiffness [N/m^3] (paper: [N/m^5])
    kv: float      # nonlinear inertia 2 m0 kappa^2 [kg/m^2] (paper: [kg/m^4])
    g1: float      # Coriolis coefficient [kg]: 2 m_r / n (radial), 4 m_r / n (full), m_r = rho h pi b r
    g2: float      # angular-acceleration coefficient g1 / 2 [kg]
    kappa: float   # n gamma / (2 r) [1/m]
    physical_force: bool  # force ~ (Vdc + Vac cos)^2 (True) or paper Vac^2 cos (False)
    project_b: bool       # electrode forces act on B (paper: f_Nes2 = 0)
    # imperfections (:meth:`with_imperfections`): K += [[dk_c, dk_s], [dk_s, -dk_c]], C likewise
    dk_c: float = 0.0     # stiffness mismatch, cos part [N/m]
    dk_s: float = 0.0     # stiffness mismatch, sin part [N/m]
    dc_c: float = 0.0     # damping mismatch, cos part [N s/m]
    dc_s: float = 0.0     # damping mismatch, sin part [N s/m]

    @classmethod
    def from_ring(cls, ring: RingConfig) -> ModalCoefficients:
        """Coefficients of Eqs. 12-13 for ``ring`` in its formulation and inertia.

        ``full`` inertia (docs/full_inertia.md section 4), with m_r = rho h pi b r the radial motion's modal mass:
        m0 = m_r (1 + 1/n^2), g1 = 2 g2 = 4 m_r / n (radial: 2 m_r / n) and kcf = m_r (n^2 - 3) (radial:
        m_r (n^2 - 2)); c = 2 zeta omega0 m0 with the full ring's m0 and omega0; k, k3, kv and kappa are Eq. 1's.
        """
        ring.validate()
        n = ring.mode_number
        kappa = ring.kappa_1_m
        rho_h = ring.density_kg_m3 * ring.thickness_m
        # consistent: multiply Eqs. 12-13 by the area element b r (model-notes section 2)
        scale = ring.height_m * ring.radius_m if ring.formulation == 'consistent' else 1.0
        m_r = rho_h * math.pi * scale
        m0 = m_r * ring.modal_mass_factor
        if ring.inertia == 'full':
            # the tangential velocity doubles the gyroscopic terms; the tangential equation's share of the hoop
            # prestress and centrifugal softening takes m_r off the Omega^2 stiffness
            g1, g2, kcf = 4.0 * m_r / n, 2.0 * m_r / n, rho_h * (n**2 - 3) * math.pi * scale
        else:
            g1, g2, kcf = 2.0 * m_r / n, m_r / n, rho_h * (n**2 - 2) * math.pi * scale
        omega0 = ring.omega0_rad_s
        if ring.formulation == 'consistent':
            c = 2.0 * ring.damping_ratio * omega0 * m0
        else:
            c = 2.0 * ring.damping_ratio * omega0  # Eq. 12 as printed: no mass factor
        # EA / (b r^2) with A = b h the cross-section: E h / r^2 [N/m^3]
        ea_over_br2 = ring.youngs_modulus_pa * ring.thickness_m / ring.radius_m**2
        return cls(
            m0=m0,
            c=c,
            k=ring.bending_stiffness_n_m3 * math.pi * scale,
            kcf=kcf,
            k3=(ea_over_br2 + ring.radial_support_n_m3) * kappa**2 * math.pi * scale,
            kv=2.0 * m_r * kappa**2,
            g1=g1,
            g2=g2,
            kappa=kappa,
            physical_force=ring.formulation == 'consistent',
            project_b=ring.formulation == 'consistent',
        )

    def with_imperfections(self, frequency_split_hz: float, stiffness_axis_rad: float,
                           damping_split_per_s: float, damping_axis_rad: float, mode_number: int):
        """These coefficients with the standard imperfect-ring mismatch (D. D. Lynch, "Vibratory gyro
        analysis by the method of averaging", 1995; docs/model.md section 10).

        A frequency split Df between principal axes at physical angle theta_w adds
        (Dk / 2) [[cos 2n theta_w, sin 2n theta_w], [sin 2n theta_w, -cos 2n theta_w]] to the stiffness,
        Dk = 2 m0 w0 (2 pi Df); a split Delta(1/tau) of the amplitude decay rates at theta_tau adds
        the same form with Dc = 2 m0 Delta(1/tau) to the damping.
        """
        dk = 2.0 * self.m0 * math.sqrt(self.k / self.m0) * 2.0 * math.pi * frequency_split_hz
        dc = 2.0 * self.m0 * damping_split_per_s
        n = mode_number
        ws, wd = 2 * n * stiffness_axis_rad, 2 * n * damping_axis_rad
        return dataclasses.replace(self, dk_c=0.5 * dk * math.cos(ws), dk_s=0.5 * dk * math.sin(ws),
                                   dc_c=0.5 * dc * math.cos(wd), dc_s=0.5 * dc * math.sin(wd))

    @property
    def decay_rate_per_s(self) -> float:
        """The modes' amplitude decay rate lambda = c / (2 m0) [1/s] (1 / tau; zeta omega0 in the consistent
        formulation): the ring's linear damping as the envelope, the loops' plant and the thermal noise
        (fluctuation-dissipation: force PSD 4 k_B T c = 8 k_B T m0 lambda) see it."""
        return self.c / (2.0 * self.m0)

    @property
    def coriolis_ratio(self) -> float:
        """nu = g1 / (2 m0) [-]: the rate at which the modal angle of (A, B) turns per rad/s of input, 1/n
        (radial) or 2n/(n^2 + 1) (full). The rate scalings use it: the sense envelope's pole -nu / G (G the rate
        transfer), the thermomechanical ARW sigma_e / (nu A0), force-to-rebalance's kc (docs/full_inertia.md
        section 5); the angular gain is nu / n."""
        return self.g1 / (2.0 * self.m0)

    def nominal(self) -> ModalCoefficients:
        """These coefficients without the imperfections (what the sensor's design assumes)."""
        return dataclasses.replace(self, dk_c=0.0, dk_s=0.0, dc_c=0.0, dc_s=0.0)

    def kernel_values(self, input_axis=(0.0, 0.0, 1.0)) -> dict:
        """These coefficients under the kernel's names (rg_params), with the ring's input axis: the rate
        about the ring's axis per body rate about x, y, z [-]."""
        return {'m0': self.m0, 'c': self.c, 'decay': self.decay_rate_per_s, 'k': self.k, 'kcf': self.kcf,
                'k3': self.k3, 'kv': self.kv,
                'g1': self.g1, 'g2': self.g2, 'kappa': self.kappa,
                'physical': 1.0 if self.physical_force else 0.0, 'project_b': 1.0 if self.project_b else 0.0,
                'dk_c': self.dk_c, 'dk_s': self.dk_s, 'dc_c': self.dc_c, 'dc_s': self.dc_s,
                'input_x': float(input_axis[0]), 'input_y': float(input_axis[1]), 'input_z': float(input_axis[2])}


@frozen
class Electrode:
    """One electrode facing the ring's outer surface.

    V(t) = v_dc_v + v_ac_v cos(drive phase + phase_rad); force toward the electrode
    F = eps0 area_m2 V^2 / (2 g^2), g = gap_m - u_r(angle_rad) (Eq. 2). In the paper
    formulation the force law is Eq. 15's eps0 a v_ac^2 cos(drive phase + phase_rad)/(2 g^2).
    """

    angle_rad: float
    gap_m: float
    area_m2: float
    v_dc_v: float = 0.0
    v_ac_v: float = 0.0
    phase_rad: float = 0.0
    role: str = 'drive'   # 'drive' or 'pickoff' (documentation and diagnostics only)


ELECTRODE_COLUMNS = ('c', 's', 'gap', 'gmin', 'coef', 'vdc', 'vac', 'cph', 'sph', 'role', 'c1', 's1', 'mu', 'pair')
"""The columns of the kernel's electrode table (rg_electrode in kernel/rg_fields.h; a test holds them
equal): cos(n theta) and sin(n theta) [-], nominal and pull-in gap [m], eps0 area / 2 [F m], V_dc and
V_ac [V], cos and sin of the AC phase [-], the role the loops give it (ROLE_*), the electrode's direction
cos(theta), sin(theta) [-] (the ring's translation moves its gap by d . that), and for a row that merges
the electrodes at theta and theta + pi (pair 1) their area asymmetry mu (1 for one electrode)."""
ROLE_FIXED, ROLE_DRIVE, ROLE_FORCER = 0.0, 1.0, 2.0
"""Which electrodes the closed loops set: none, the drive mode's (V_ac) or the sense mode's (the forcer's
AC phasor); see ringgyro_ros.physics.drive_modes and sense_modes."""
COL = {name: i for i, name in enumerate(ELECTRODE_COLUMNS)}


def electrode_array(electrodes, mode_number: int, min_gap_fraction: float) -> np.ndarray:
    """Pack electrodes into the kernel's (n_electrodes, len(ELECTRODE_COLUMNS)) float64 table (role fixed)."""
    rows = []
    for e in electrodes:
        rows.append([
            math.cos(mode_number * e.angle_rad), math.sin(mode_number * e.angle_rad),
            e.gap_m, min_gap_fraction * e.gap_m, 0.5 * EPSILON0_F_M * e.area_m2,
            e.v_dc_v, e.v_ac_v, math.cos(e.phase_rad), math.sin(e.phase_rad), ROLE_FIXED,
            math.cos(e.angle_rad), math.sin(e.angle_rad), 1.0, 0.0,
        ])
    table = np.array(rows, dtype=np.float64).reshape(-1, len(ELECTRODE_COLUMNS))
    return np.ascontiguousarray(table)


def electrode_gaps(a_m, b_m, table: np.ndarray, kappa_1_m: float, translation_m=(0.0, 0.0)) -> np.ndarray:
    """Every electrode's gap d_i - u_r(theta_i) at modal coordinates (A, B) [m] (Eq. 2; the kernel's
    rg_gap), the ring translated by ``translation_m`` (d1, d2) [m]: a merged pair's nearer member.
    ``a_m``, ``b_m`` scalars or arrays (n,): the result is (n_electrodes,) or (n, n_electrodes)."""
    a = np.asarray(a_m, dtype=float)[..., None]
    b = np.asarray(b_m, dtype=float)[..., None]
    ur = a * table[:, COL['c']] + b * table[:, COL['s']] - 0.5 * kappa_1_m * (a * a + b * b)
    shift = electrode_shifts(table, translation_m)
    return table[:, COL['gap']] - ur - np.where(table[:, COL['pair']] != 0.0, np.abs(shift), shift)


def electrode_shifts(table: np.ndarray, translation_m) -> np.ndarray:
    """How far the translation (d1, d2) [m] closes each row's gap (its + member's): d . (cos theta, sin theta)."""
    return translation_m[0] * table[:, COL['c1']] + translation_m[1] * table[:, COL['s1']]


def shifted_force_factor(g, shift, table: np.ndarray):
    """The factor F / coef of every row at gap ``g`` and ``shift`` (the kernel's rg_accel):
    (g^2 + s^2 + 2 mu g s) / (g^2 - s^2)^2, which is 1 / g^2 unshifted and the two members' sum for a pair."""
    mu = table[:, COL['mu']]
    return (g * g + shift * shift + 2.0 * mu * g * shift) / (g * g - shift * shift) ** 2


EQUIVALENT_TOL = 1e-12
"""Electrode rows closer than this (relative) in every column but the area are one electrode
to the modal model (:func:`merge_equivalent_electrodes`)."""


_MERGE_IGNORED = tuple(COL[name] for name in ('coef', 'c1', 's1', 'mu', 'pair'))
_MERGE_KEY = [i for i in range(len(ELECTRODE_COLUMNS)) if i not in _MERGE_IGNORED]


def merge_equivalent_electrodes(table: np.ndarray) -> np.ndarray:
    """Merge electrodes the two-mode model cannot tell apart: equal cos(n theta), sin(n theta),
    gap, pull-in gap, voltages and role, at the same angle or opposite ones (e.g. the electrodes at
    theta and theta + pi for n = 2).

    At one angle their forces share one gap and one voltage, so they add: their eps0 a / 2 is summed.
    Opposite ones share them too while the ring is centred; once it translates their gaps move apart,
    and the row keeps both (``pair`` 1, their area asymmetry ``mu``; :func:`shifted_force_factor`).
    Exact up to rounding; it halves the kernel's electrode work for the default layout (8 rows -> 4).
    """
    keep: list[list] = []       # [row, w+ , w-]
    for row in table:
        key = row[_MERGE_KEY]
        direction = row[[COL['c1'], COL['s1']]]
        for k in keep:
            other = k[0]
            okey = other[_MERGE_KEY]
            scale = np.maximum(np.maximum(np.abs(key), np.abs(okey)), 1.0)
            if not np.all(np.abs(key - okey) <= EQUIVALENT_TOL * scale):
                continue
            odir = other[[COL['c1'], COL['s1']]]
            if np.all(np.abs(direction - odir) <= EQUIVALENT_TOL):
                k[1] += row[COL['coef']]
                break
            if np.all(np.abs(direction + odir) <= EQUIVALENT_TOL):
                k[2] += row[COL['coef']]
                break
        else:
            keep.append([row.copy(), row[COL['coef']], 0.0])
    out = []
    for row, w_plus, w_minus in keep:
        row[COL['coef']] = w_plus + w_minus
        if w_minus > 0.0:
            row[COL['pair']] = 1.0
            row[COL['mu']] = (w_plus - w_minus) / (w_plus + w_minus)
        out.append(row)
    return np.ascontiguousarray(np.array(out, dtype=np.float64).reshape(-1, len(ELECTRODE_COLUMNS)))


def push_pull_layout(gap_m: float, area_m2: float, v_dc_v: float, v_ac_v: float,
                     pickoff_bias_v: float | None, mode_number: int = 2) -> list[Electrode]:
    """The default electrode layout (docs/model.md, "Electrodes").

    Drive: four electrodes on the A-mode antinodes (angles k pi / (2n) for k = 0..3,
    i.e. 0, 90, 180, 270 degrees for n = 2) with V_dc + V_ac cos on those where
    cos(n theta) = +1 and V_dc - V_ac cos where it is -1 (push-pull): the DC and 2 omega
    parts of the modal force cancel, leaving 4 eps0 a V_dc V_ac / d^2 cos(omega t).
    Pickoff (optional): four electrodes on the B-mode antinodes (45, 135, 225, 315 degrees)
    at the DC bias a capacitive readout needs; they soften B as the drive electrodes soften
    A, so the modes stay matched.
    """
    n = mode_number
    out = []
    for k in range(4):
        angle = k * math.pi / n
        out.append(Electrode(angle, gap_m, area_m2, v_dc_v, v_ac_v, 0.0 if k % 2 == 0 else math.pi, 'drive'))
    if pickoff_bias_v is not None:
        for k in range(4):
            angle = (k + 0.5) * math.pi / n
            out.append(Electrode(angle, gap_m, area_m2, pickoff_bias_v, 0.0, 0.0, 'pickoff'))
    return out


def rhs(x, drive_phase_rad, omega_rad_s, omega_dot_rad_s2, coeffs: ModalCoefficients,
        electrodes: np.ndarray, translation_m=None):
    """Full right-hand side dx/dt of the modal equations (NumPy reference).

    Parameters
    ----------
    x : array_like, shape (4,)
        State (A [m], dA/dt [m/s], B [m], dB/dt [m/s]).
    drive_phase_rad : float or (float, float)
        Drive phase phi [rad], or its (cos, sin); electrode i sees cos(phi + phase_i).
    omega_rad_s, omega_dot_rad_s2 : float
        Input rate about the ring axis [rad/s] and its time derivative [rad/s^2].
    coeffs : ModalCoefficients
    electrodes : ndarray, shape (n_electrodes, len(ELECTRODE_COLUMNS))
        Table from :func:`electrode_array`.
    translation_m : (float, float), optional
        The ring's translation on its support (d1, d2) [m]; None: centred.

    Returns
    -------
    dxdt : ndarray, shape (4,)
    min_gap_m : float
        Smallest electrode gap at this state [m] (inf without electrodes).
    """
    a, ad, b, bd = (float(v) for v in x)
    kappa = coeffs.kappa
    q2 = a * a + b * b
    qa = qb = 0.0
    gmin = math.inf
    if electrodes.shape[0]:
        e = electrodes
        g = electrode_gaps(a, b, e, kappa)
        if isinstance(drive_phase_rad, tuple):
            cph, sph = drive_phase_rad
        else:
            cph, sph = math.cos(drive_phase_rad), math.sin(drive_phase_rad)
        cv = cph * e[:, COL['cph']] - sph * e[:, COL['sph']]
        if coeffs.physical_force:
            w = (e[:, COL['vdc']] + e[:, COL['vac']] * cv) ** 2
        else:
            w = e[:, COL['vac']] ** 2 * cv
        if translation_m is None:
            f = e[:, COL['coef']] * w / (g * g)
            gmin = float(np.min(g))
        else:
            shift = electrode_shifts(e, translation_m)
            f = e[:, COL['coef']] * w * shifted_force_factor(g, shift, e)
            gmin = float(np.min(electrode_gaps(a, b, e, kappa, translation_m)))
        qa = float(np.sum(f * (e[:, COL['c']] - kappa * a)))
        qb = float(np.sum(f * (e[:, COL['s']] - kappa * b))) if coeffs.project_b else 0.0
    kl = coeffs.k + coeffs.kcf * omega_rad_s**2
    knl = coeffs.k3 * q2 + coeffs.kv * (ad * ad + bd * bd)
    ra = -coeffs.c * ad - (kl + knl) * a + coeffs.g1 * omega_rad_s * bd + coeffs.g2 * omega_dot_rad_s2 * b + qa
    rb = -coeffs.c * bd - (kl + knl) * b - coeffs.g1 * omega_rad_s * ad - coeffs.g2 * omega_dot_rad_s2 * a + qb
    ra -= coeffs.dk_c * a + coeffs.dk_s * b + coeffs.dc_c * ad + coeffs.dc_s * bd      # imperfections
    rb -= coeffs.dk_s * a - coeffs.dk_c * b + coeffs.dc_s * ad - coeffs.dc_c * bd
    m0, kv = coeffs.m0, coeffs.kv
    det = m0 * m0 + m0 * kv * q2
    add = ((m0 + kv * b * b) * ra - kv * a * b * rb) / det
    bdd = ((m0 + kv * a * a) * rb - kv * a * b * ra) / det
    return np.array([ad, add, bd, bdd]), gmin


def mechanical_energy(x, coeffs: ModalCoefficients, omega_rad_s: float = 0.0) -> float:
    """Conserved energy of the undamped, undriven ring at constant rate [J] (paper: J/m^2).

    Eqs. 12-13 are Lagrange's equations of T = m0 |q'|^2 / 2 + kv (q . q')^2 / 2 and
    V = (k + kcf Omega^2) |q|^2 / 2 + k3 |q|^4 / 4 (the Coriolis terms do no work), so
    T + V is an invariant when zeta = 0, no electrode acts and Omega is constant.
    """
    a, ad, b, bd = (float(v) for v in x)
    q2 = a * a + b * b
    t = 0.5 * coeffs.m0 * (ad * ad + bd * bd) + 0.5 * coeffs.kv * (a * ad + b * bd) ** 2
    v = 0.5 * (coeffs.k + coeffs.kcf * omega_rad_s**2) * q2 + 0.25 * coeffs.k3 * q2 * q2
    return t + v
