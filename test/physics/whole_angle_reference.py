"""A pure NumPy reference of the whole-angle ring (docs/whole_angle.md), to test the derivation and, later,
the kernel's mode against it.

The ring is the model's own averaged equations (docs/model.md section 8): with A = Re(a e^{i phi}),
B = Re(b e^{i phi}), w = (a, b),

    w' = (f1 + w_d^2 w) / (2 i w_d),      f1 = (2 / K) sum_j f(q_j, q'_j) e^{-i phi_j},

f the modal acceleration of docs/model.md Eqs. 12-13 (mass matrix solved, Coriolis, Omega', the cubic
stiffness and nonlinear inertia, the frequency and damping splits) with the controls' modal force phasor
F (N) added as Re(F e^{i phi}), at K nodes phi_j of the cycle. Nothing of the pendulum-variable
derivation is used here: the closed forms are what the tests hold this integration to.

The integration is RK4 with one step per control interval; the interval's mean envelopes, which the
controls read, are the Hermite rule on that step (exact for cubics).

The controls (docs/whole_angle.md section 6) run once per control interval T, a whole number of drive
cycles near 2 kHz, on the interval's mean envelopes, and their force is held over the next interval:

- PLL: eps = arg(-(a^2 + b^2)) / 2 (the ring's phase phi0 + pi / 2), w_d = w_c + I + kp eps;
- the pattern's frame at the measured phase: e^{-i phi0} w = a0 u_a + i q0 J u_a, u_a the antinode's unit vector,
  turned by the last interval's turn of the pattern (one interval ahead, where the force acts);
- energy: e_E = (A_set - sqrt(E)) / A_set, f_E = f0 (I + kp e_E / lam), in phase with the velocity along
  the antinode, F_E = i f_E e^{i phi0} u_a;
- quadrature: e_Q = Q / (2 E), r = -(I + kp e_Q), in phase with the displacement across the antinode,
  F_Q = 2 m w_d sqrt(E) r e^{i phi0} J u_a;
- virtual precession: the Coriolis force of the rate Omega_v, F_V = -i w_d g1 Omega_v J w.

Arrays carry a leading batch axis (rings integrated side by side). SI units throughout.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ringgyro_ros.physics import loops
from ringgyro_ros.physics.model import ModalCoefficients

NODES = 6
"""Quadrature nodes per cycle for f1 (the kernel's envelope uses 6 too: exact for the cubic terms)."""

J = np.array([[0.0, -1.0], [1.0, 0.0]])


def acceleration(q, qd, omega, omega_dot, coeffs: ModalCoefficients, force):
    """(A'', B'') of docs/model.md Eqs. 12-13 without electrodes, plus the modal force ``force`` [N].

    ``q``, ``qd``, ``force``: (..., 2) [m], [m/s], [N]; ``omega`` [rad/s], ``omega_dot`` [rad/s^2]: scalars or
    broadcastable to (...).
    """
    a, b = q[..., 0], q[..., 1]
    ad, bd = qd[..., 0], qd[..., 1]
    q2 = a * a + b * b
    kl = coeffs.k + coeffs.kcf * omega**2
    knl = coeffs.k3 * q2 + coeffs.kv * (ad * ad + bd * bd)
    ra = (-coeffs.c * ad - (kl + knl) * a + coeffs.g1 * omega * bd + coeffs.g2 * omega_dot * b + force[..., 0]
          - (coeffs.dk_c * a + coeffs.dk_s * b + coeffs.dc_c * ad + coeffs.dc_s * bd))
    rb = (-coeffs.c * bd - (kl + knl) * b - coeffs.g1 * omega * ad - coeffs.g2 * omega_dot * a + force[..., 1]
          - (coeffs.dk_s * a - coeffs.dk_c * b + coeffs.dc_s * ad - coeffs.dc_c * bd))
    m0, kv = coeffs.m0, coeffs.kv
    det = m0 * m0 + m0 * kv * q2
    add = ((m0 + kv * b * b) * ra - kv * a * b * rb) / det
    bdd = ((m0 + kv * a * a) * rb - kv * a * b * ra) / det
    return np.stack([add, bdd], axis=-1)


_PHI = 2.0 * np.pi * np.arange(NODES) / NODES
_EIP = np.exp(1j * _PHI)


def averaged_slope(w, wd, omega, omega_dot, coeffs: ModalCoefficients, force):
    """dw/dt of the averaged model (module docstring). ``w``, ``force``: (N, 2) complex [m], [N];
    ``wd`` (N,) [rad/s]. Without the geometric nonlinearity (k3 = kv = 0) f is linear and its first
    harmonic is taken exactly (:func:`linear_first_harmonic`), else by the K-node quadrature."""
    if coeffs.k3 == 0.0 and coeffs.kv == 0.0:
        f1 = linear_first_harmonic(w, wd, omega, omega_dot, coeffs, force)
        return (f1 + wd[:, None] ** 2 * w) / (2j * wd[:, None])
    return node_slope(w, wd, omega, omega_dot, coeffs, force)


def linear_first_harmonic(w, wd, omega, omega_dot, coeffs: ModalCoefficients, force):
    """The first-harmonic phasor of the linear modal acceleration (k3 = kv = 0) on the orbit w e^{i phi}:
    q -> w, q' -> i w_d w, term by term of :func:`acceleration`."""
    c = coeffs
    stiff = np.array([[c.k + c.kcf * omega**2 + c.dk_c, c.dk_s], [c.dk_s, c.k + c.kcf * omega**2 - c.dk_c]])
    damp = np.array([[c.c + c.dc_c, c.dc_s], [c.dc_s, c.c - c.dc_c]])
    vel = 1j * wd[:, None] * w
    f = (-(vel @ damp.T) - w @ stiff.T - c.g1 * omega * (vel @ J.T) - c.g2 * omega_dot * (w @ J.T) + force)
    return f / c.m0


def node_slope(w, wd, omega, omega_dot, coeffs: ModalCoefficients, force):
    """dw/dt with f1 by the K-node quadrature of :func:`acceleration` (module docstring)."""
    e = _EIP[None, :, None]
    q = (w[:, None, :] * e).real
    qd = (1j * wd[:, None, None] * w[:, None, :] * e).real
    f = (force[:, None, :] * e).real
    acc = acceleration(q, qd, omega, omega_dot, coeffs, f)
    f1 = (2.0 / NODES) * np.sum(acc * np.conj(e), axis=1)
    return (f1 + wd[:, None] ** 2 * w) / (2j * wd[:, None])


def pendulum(w):
    """The pendulum variables of envelopes ``w`` (..., 2): E, Q, R, S [m^2], the modal angle
    psi = atan2(S, R) / 2 [rad] and the phase phi0 = arg(a^2 + b^2) / 2 [rad] (docs/whole_angle.md section 1)."""
    a, b = w[..., 0], w[..., 1]
    ab = a * np.conj(b)
    e = np.abs(a) ** 2 + np.abs(b) ** 2
    q = 2.0 * ab.imag
    r = np.abs(a) ** 2 - np.abs(b) ** 2
    s = 2.0 * ab.real
    return e, q, r, s, 0.5 * np.arctan2(s, r), 0.5 * np.angle(a * a + b * b)


def standing_wave(theta_rad, amplitude_m, quadrature_m=0.0, mode_number=2, phase_rad=-0.5 * math.pi):
    """Envelopes (2,) of a standing wave at physical angle ``theta_rad`` with amplitude a0 and quadrature q0:
    w = e^{i phi0} U(n theta) (a0, -i q0)."""
    psi = mode_number * theta_rad
    c, s = math.cos(psi), math.sin(psi)
    v = np.array([amplitude_m, -1j * quadrature_m])
    return np.exp(1j * phase_rad) * np.array([[c, -s], [s, c]]) @ v


def _turned(v, angle):
    """The modal vectors ``v`` (N, 2) turned by ``angle`` (N,) [rad]: U(angle) v."""
    ct, st = np.cos(angle), np.sin(angle)
    return np.stack([ct * v[:, 0] - st * v[:, 1], st * v[:, 0] + ct * v[:, 1]], axis=1)


@dataclasses.dataclass
class WholeAngleRing:
    """One whole-angle ring and its controls (module docstring).

    coeffs : the modal coefficients, imperfections included; mode_number : n; amplitude_m : A_set [m];
    bandwidths [Hz] of the PLL, the energy loop and the quadrature loop (0: that loop off, its force held at
    its start); virtual_rate_rad_s : Omega_v.
    """

    coeffs: ModalCoefficients
    mode_number: int = 2
    amplitude_m: float = 51.5e-9
    pll_bandwidth_hz: float = 20.0
    energy_bandwidth_hz: float = 10.0
    quadrature_bandwidth_hz: float = 50.0
    virtual_rate_rad_s: float = 0.0
    predict: bool = True
    """Turn the forces' pattern frame by the last interval's turn of the pattern (its angle one interval
    ahead, where the force acts); False: the measured angle, whose lag of one interval T drags the pattern
    (docs/whole_angle.md section 6)."""

    def __post_init__(self):
        c = self.coeffs
        self.w_c = math.sqrt(c.k / c.m0)
        self.lam = c.c / (2.0 * c.m0)
        self.cycles = loops.ticks_per_interval(self.w_c)
        self.interval_s = self.cycles * 2.0 * math.pi / self.w_c
        self.k_gain = c.g1 / (2.0 * c.m0 * self.mode_number)
        damp = loops.DRIVE_LOOP_DAMPING
        t = self.interval_s
        self.gains = {
            # the forces follow the ring's own phase, so the PLL's plant is the phase's integrator alone
            'pll': loops.design_pi(self.pll_bandwidth_hz, 0.0, t, damp) if self.pll_bandwidth_hz else None,
            'energy': loops.design_pi(self.energy_bandwidth_hz, self.lam, t, damp) if self.energy_bandwidth_hz
            else None,
            'quadrature': loops.design_pi(self.quadrature_bandwidth_hz, self.lam, t) if self.quadrature_bandwidth_hz
            else None,
        }
        self.f0 = c.c * self.w_c * self.amplitude_m      # the force that holds A_set against the damping


def _slope(w, t, rate, wd, coeffs, force):
    om, omd = rate(t)
    return averaged_slope(w, wd, om, omd, coeffs, force)


def run(ring: WholeAngleRing, w0, duration_s: float, rate=lambda t: (0.0, 0.0), noise_sd_m_rs: float = 0.0,
        seed: int = 1, quadrature_start=None):
    """Integrate the averaged ring with its controls over ``duration_s`` from envelopes ``w0`` (N, 2) or (2,).

    ``rate(t)`` -> (Omega [rad/s], Omega' [rad/s^2]). ``noise_sd_m_rs``: the Brownian envelope density sigma_e
    [m/sqrt(s)] per component (docs/model.md section 9), added per interval with variance sigma_e^2 T.
    ``quadrature_start``: the quadrature loop's integrator at the start (its held command if the loop is off).

    Returns a dict of per-interval arrays (n_intervals, N): ``t`` (n,) the intervals' ends [s], the interval
    means' ``E``, ``Q``, the unwrapped physical pattern angle ``theta`` [rad], the PLL's ``wd`` [rad/s], and
    ``rate_out`` = -(theta_k - theta_{k-1}) / (k T) - Omega_v [rad/s] (the first interval's is nan).
    """
    c = ring.coeffs
    w = np.atleast_2d(np.asarray(w0, dtype=complex)).copy()
    nb = w.shape[0]
    t_int = ring.interval_s
    steps = int(round(duration_s / t_int))
    wd = np.full(nb, ring.w_c)
    pll_i = np.zeros(nb)
    energy_i = np.ones(nb)
    quad_i = np.full(nb, 0.0 if quadrature_start is None else quadrature_start)
    force = np.zeros((nb, 2), dtype=complex)
    rng = np.random.default_rng(seed)
    out = {name: np.empty((steps, nb)) for name in ('E', 'Q', 'theta', 'wd', 'rate_out')}
    psi2_prev = None
    psi2_unwrapped = np.zeros(nb)
    n = ring.mode_number
    for step in range(steps):
        t0 = step * t_int
        h = t_int

        k1 = _slope(w, t0, rate, wd, c, force)
        k2 = _slope(w + 0.5 * h * k1, t0 + 0.5 * h, rate, wd, c, force)
        k3 = _slope(w + 0.5 * h * k2, t0 + 0.5 * h, rate, wd, c, force)
        k4 = _slope(w + h * k3, t0 + h, rate, wd, c, force)
        w_new = w + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if noise_sd_m_rs > 0.0:
            z = rng.standard_normal((nb, 2)) + 1j * rng.standard_normal((nb, 2))
            w_new = w_new + noise_sd_m_rs * math.sqrt(h) * z
        # the interval's mean by the Hermite rule (exact for cubics, as the kernel's envelope sample)
        mean = 0.5 * (w + w_new) + (h / 12.0) * (k1 - _slope(w_new, t0 + h, rate, wd, c, force))
        w = w_new
        e, q, _r, _s, psi, _ = pendulum(mean)
        # the modal angle doubled, unwrapped from interval to interval (a standing wave repeats every pi)
        psi2 = 2.0 * psi
        turn = np.zeros(nb)
        if psi2_prev is None:
            psi2_unwrapped = psi2.copy()
        else:
            dpsi2 = (psi2 - psi2_prev + np.pi) % (2.0 * np.pi) - np.pi
            psi2_unwrapped = psi2_unwrapped + dpsi2
            if ring.predict:
                turn = 0.5 * dpsi2                   # the modal angle's turn over the last interval
        psi2_prev = psi2
        theta = psi2_unwrapped / (2.0 * n)
        out['E'][step], out['Q'][step], out['theta'][step], out['wd'][step] = e, q, theta, wd
        out['rate_out'][step] = (np.nan if step == 0 else
                                 -(theta - out['theta'][step - 1]) / (ring.k_gain * t_int) - ring.virtual_rate_rad_s)
        # ---- the controls, on the interval's means, held over the next interval
        a, b = mean[:, 0], mean[:, 1]
        z2 = a * a + b * b
        eps = 0.5 * np.arctan2(-z2.imag, -z2.real)    # the ring's phase phi0 + pi / 2 against the reference
        if ring.gains['pll'] is not None:
            kp, ki = ring.gains['pll']
            pll_i = pll_i + ki * eps * t_int
            wd = ring.w_c + pll_i + kp * eps
        # the pattern's frame at the measured phase phi0 = eps - pi / 2: e^{-i phi0} w = a0 along + i q0 across
        frame = np.exp(1j * (eps - 0.5 * math.pi))
        along = (mean / frame[:, None]).real
        along = _turned(along / np.linalg.norm(along, axis=1)[:, None], turn)
        across = along @ J.T
        amp = np.sqrt(e)
        if ring.gains['energy'] is not None:
            kp, ki = ring.gains['energy']
            ea = (ring.amplitude_m - amp) / ring.amplitude_m
            energy_i = energy_i + (ki / ring.lam) * ea * t_int
            f_e = ring.f0 * (energy_i + (kp / ring.lam) * ea)
        else:
            f_e = ring.f0 * energy_i
        if ring.gains['quadrature'] is not None:
            kp, ki = ring.gains['quadrature']
            eq = q / (2.0 * e)
            quad_i = quad_i + ki * eq * t_int
            r_q = -(quad_i + kp * eq)
        else:
            r_q = -quad_i
        s_q = 2.0 * c.m0 * wd * amp * r_q
        force = (frame[:, None] * (1j * f_e[:, None] * along + s_q[:, None] * across)
                 - 1j * (wd * c.g1 * ring.virtual_rate_rad_s)[:, None] * (_turned(mean, turn) @ J.T))
    out['t'] = (np.arange(steps) + 1) * t_int
    return out
