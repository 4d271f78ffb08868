"""The whole-angle derivation (docs/whole_angle.md) against a reference integration of the model's own
averaged equations with the whole-angle controls (whole_angle_reference.py): the angular gain, the drift
from a damping split (amplitude, phase), the lock-in threshold, the quadrature and its residual drift, the
geometric nonlinearity's drift, and the angle random walk of the Brownian force."""
import math

import numpy as np
import pytest
import whole_angle_reference as war

from ringgyro_ros.physics.inertia import modal_coefficients
from ringgyro_ros.physics.model import (
    EPSILON0_F_M,
    ModalCoefficients,
    RingConfig,
    electrode_array,
    push_pull_layout,
    rhs,
)

K_B_J_K = 1.380649e-23
"""Boltzmann's constant [J/K]."""


def _coeffs(inertia='radial', nonlinear=False, split_hz=0.0, axis_w_deg=0.0, dsplit=0.0, axis_t_deg=0.0):
    ring = RingConfig(nonlinear=nonlinear)
    return modal_coefficients(ring, inertia).with_imperfections(split_hz, math.radians(axis_w_deg), dsplit,
                                                                math.radians(axis_t_deg), 2)


def _fit_4theta(theta, drift):
    """(amplitude, phase [rad]) of drift = amplitude sin 4 (theta - phase) by least squares."""
    x = np.column_stack([np.sin(4 * theta), np.cos(4 * theta)])
    s, c = np.linalg.lstsq(x, drift, rcond=None)[0]
    return math.hypot(s, c), math.atan2(-c, s) / 4.0


def _drift(out, ring, omega, skip):
    """The pattern's rate less -k Omega per interval, at the intervals' mid angles (from interval ``skip``)."""
    th = out['theta'][:, 0]
    drift = np.diff(th) / ring.interval_s + ring.k_gain * omega
    return 0.5 * (th[1:] + th[:-1])[skip:], drift[skip:]


def test_reference_is_the_models_equations():
    """The reference's acceleration is model.rhs's (no electrodes), and its exact linear first harmonic is
    the K-node quadrature's."""
    rng = np.random.default_rng(3)
    coeffs = _coeffs(nonlinear=True, split_hz=0.3, axis_w_deg=7.0, dsplit=0.4, axis_t_deg=-11.0)
    table = np.zeros((0, 14))
    for _ in range(5):
        x = rng.normal(size=4) * np.array([1e-6, 0.3, 1e-6, 0.3])
        om, omd = rng.normal(size=2) * 10
        expected, _ = rhs(x, 0.0, om, omd, coeffs, table)
        got = war.acceleration(x[[0, 2]], x[[1, 3]], om, omd, coeffs, np.zeros(2))
        assert np.allclose(got, expected[[1, 3]], rtol=1e-12, atol=0.0)
    linear = _coeffs(split_hz=0.3, axis_w_deg=7.0, dsplit=0.4, axis_t_deg=-11.0)
    w = (rng.normal(size=(3, 2)) + 1j * rng.normal(size=(3, 2))) * 1e-7
    force = (rng.normal(size=(3, 2)) + 1j * rng.normal(size=(3, 2))) * 1e-9
    wd = np.full(3, 244_250.0)
    exact = war.averaged_slope(w, wd, 2.0, 30.0, linear, force)
    nodes = war.node_slope(w, wd, 2.0, 30.0, linear, force)
    assert np.allclose(exact, nodes, rtol=1e-9, atol=1e-12 * np.max(np.abs(exact)))


@pytest.mark.parametrize('inertia, axis_deg', [('radial', 10.0), ('full', -25.0)])
def test_damping_split_drift(inertia, axis_deg):
    """theta' = -k Omega + (Delta(1/tau) / (2 n)) sin 2n (theta - theta_tau): amplitude 1/4 of the split
    for n = 2 whatever k, phase the damping axis (the pattern is drawn to the less damped axis)."""
    dsplit = 0.5
    coeffs = _coeffs(inertia, dsplit=dsplit, axis_t_deg=axis_deg)
    ring = war.WholeAngleRing(coeffs)
    omega = 10.0
    out = war.run(ring, war.standing_wave(0.3, ring.amplitude_m), 0.8, rate=lambda t: (omega, 0.0))
    theta, drift = _drift(out, ring, omega, 200)
    amp, phase = _fit_4theta(theta, drift)
    assert amp == pytest.approx(dsplit / 4.0, rel=2e-3)
    assert math.degrees(phase) == pytest.approx(axis_deg, abs=0.1)


def _period_rate(out, ring):
    """The pattern's mean rate over its last whole period of the 4 theta drift (pi / 2 of theta) [rad/s]."""
    th, t = out['theta'][:, 0], out['t']
    end = th[-1]
    # the interval where the pattern was a quarter turn before its end
    sign = np.sign(th[-1] - th[0])
    target = end - sign * 0.5 * math.pi
    i = np.nonzero(sign * (th - target) <= 0.0)[0][-1]
    frac = (target - th[i]) / (th[i + 1] - th[i])
    t_start = t[i] + frac * (t[i + 1] - t[i])
    return (end - target) / (t[-1] - t_start)


def test_lock_in_threshold():
    """Below Omega_L = |Delta(1/tau)| / (2 n k) the pattern stands still; above it slips at the Adler rate
    k sqrt(Omega^2 - Omega_L^2): the threshold read from two slip rates within 5 % (here 1e-3)."""
    dsplit = 8.0
    coeffs = _coeffs(dsplit=dsplit, axis_t_deg=0.0)
    ring = war.WholeAngleRing(coeffs)
    k = ring.k_gain
    omega_l = dsplit / (2 * 2 * k)
    for factor in (1.5, 2.0):
        omega = factor * omega_l
        out = war.run(ring, war.standing_wave(0.0, ring.amplitude_m), 1.2, rate=lambda t, om=omega: (om, 0.0))
        slip = -_period_rate(out, ring) / k
        assert slip == pytest.approx(math.sqrt(omega**2 - omega_l**2), rel=1e-3)
        assert math.sqrt(omega**2 - slip**2) == pytest.approx(omega_l, rel=0.05)
    # at 0.9 Omega_L, started 0.01 rad off its stable angle, the pattern settles there and stays
    omega = 0.9 * omega_l
    stable = (math.pi - math.asin(0.9)) / 4.0
    out = war.run(ring, war.standing_wave(stable + 0.01, ring.amplitude_m), 1.5, rate=lambda t: (omega, 0.0))
    assert out['theta'][-1, 0] == pytest.approx(stable, abs=1e-3)
    assert abs(np.mean(out['rate_out'][-200:, 0])) < 1e-3 * omega


def test_virtual_precession_escapes_lock_in():
    """With Omega_v = 10 Omega_L the pattern turns, and over a whole period the output reads the Adler mean
    sqrt((Omega + Omega_v)^2 - Omega_L^2) - Omega_v: the input below the threshold is seen (to
    Omega_L^2 / (2 Omega_v))."""
    dsplit = 8.0
    coeffs = _coeffs(dsplit=dsplit)
    omega_l = dsplit / (2 * 2 * 0.25)
    omega_v = 10.0 * omega_l
    ring = war.WholeAngleRing(coeffs, virtual_rate_rad_s=omega_v)
    omega = 0.5 * omega_l
    out = war.run(ring, war.standing_wave(0.1, ring.amplitude_m), 0.4, rate=lambda t: (omega, 0.0))
    measured = -_period_rate(out, ring) / ring.k_gain - omega_v
    expected = math.sqrt((omega + omega_v) ** 2 - omega_l**2) - omega_v
    assert measured == pytest.approx(expected, rel=1e-3)
    assert measured > 0.9 * omega


@pytest.mark.parametrize('inertia', ['radial', 'full'])
def test_rate_output_and_the_control_delay(inertia):
    """Noise-free, the rate -(theta_k - theta_{k-1}) / (k T) reads Omega within 1e-4 at 0.1-30 rad/s with the
    forces' frame turned one interval ahead; without it the force lags the pattern by one interval and
    drags it: Omega / (1 + lam T)."""
    coeffs = _coeffs(inertia)
    for predict in (True, False):
        ring = war.WholeAngleRing(coeffs, predict=predict)
        for omega in (0.1, 3.0, 30.0):
            out = war.run(ring, war.standing_wave(0.2, ring.amplitude_m), 0.15, rate=lambda t, om=omega: (om, 0.0))
            mean = np.mean(out['rate_out'][100:, 0])
            expected = omega if predict else omega / (1.0 + ring.lam * ring.interval_s)
            assert mean == pytest.approx(expected, rel=1e-4)


def test_quadrature_loop_and_residual_drift():
    """A 0.5 Hz split at theta_w feeds Q' = dw sin 2n (theta - theta_w) sqrt(E^2 - Q^2); the loop holds
    Q/E <= 1e-3 at 1 rad/s, and the Q left drifts the pattern by
    -(dw / (2 n)) (Q / sqrt(E^2 - Q^2)) cos 2n (theta - theta_w)."""
    split = 0.5
    dw = 2 * math.pi * split
    axis = math.radians(20.0)
    coeffs = _coeffs(split_hz=split, axis_w_deg=20.0)
    ring = war.WholeAngleRing(coeffs)
    omega = 1.0
    out = war.run(ring, war.standing_wave(0.0, ring.amplitude_m), 1.6, rate=lambda t: (omega, 0.0))
    skip = 300
    ratio = out['Q'][:, 0] / out['E'][:, 0]
    assert np.max(np.abs(ratio[skip:])) <= 1e-3
    # the loop's residual: e = Q / (2E) answers d = (dw / 2) sin(...) through s / ((s + lam)(s + kp))
    kp = ring.gains['quadrature'][0]
    wdist = 2 * 2 * ring.k_gain * omega
    e_amp = 0.5 * dw * wdist / math.hypot(ring.lam, wdist) / math.hypot(kp, wdist)
    assert np.max(np.abs(ratio[skip:])) == pytest.approx(2 * e_amp, rel=0.05)
    theta, drift = _drift(out, ring, omega, skip)
    q = 0.5 * (out['Q'][1:, 0] + out['Q'][:-1, 0])[skip:]
    e = 0.5 * (out['E'][1:, 0] + out['E'][:-1, 0])[skip:]
    predicted = -(dw / 4.0) * q / np.sqrt(e * e - q * q) * np.cos(4 * (theta - axis))
    assert np.sqrt(np.mean((drift - predicted) ** 2)) < 0.02 * np.sqrt(np.mean(predicted**2))


def test_quadrature_loop_off():
    """Loop off, at rest, 2n (theta - theta_w) = pi / 4: Q/E grows as (dw / lam) sin(...) (1 - e^{-lam t})
    (the energy loop holding a0), and drifts the pattern as derived."""
    split = 0.5
    dw = 2 * math.pi * split
    coeffs = _coeffs(split_hz=split, axis_w_deg=0.0)
    ring = war.WholeAngleRing(coeffs, quadrature_bandwidth_hz=0.0)
    theta0 = math.pi / 16
    out = war.run(ring, war.standing_wave(theta0, ring.amplitude_m), 0.3)
    ratio = out['Q'][:, 0] / out['E'][:, 0]
    theta = out['theta'][:, 0]
    t = out['t'] - 0.5 * ring.interval_s          # the interval means' centres
    for i in (40, 80, 200, 500):
        expected = dw / ring.lam * np.sin(4 * theta[i]) * (1 - math.exp(-ring.lam * t[i]))
        assert ratio[i] == pytest.approx(expected, rel=0.03)
    th_mid, drift = _drift(out, ring, 0.0, 20)
    q = 0.5 * (out['Q'][1:, 0] + out['Q'][:-1, 0])[20:]
    e = 0.5 * (out['E'][1:, 0] + out['E'][:-1, 0])[20:]
    predicted = -(dw / 4.0) * q / np.sqrt(e * e - q * q) * np.cos(4 * th_mid)
    assert np.sqrt(np.mean((drift - predicted) ** 2)) < 0.02 * np.sqrt(np.mean(predicted**2))


def test_geometric_nonlinearity_drift():
    """With gamma, an orbit with quadrature precesses (the ring's Airy precession):
    theta' = -(k3 - 2 kv w^2) Q / (8 n m0 w), held to 2 % with the quadrature decaying freely."""
    coeffs = _coeffs(nonlinear=True)
    ring = war.WholeAngleRing(coeffs, quadrature_bandwidth_hz=0.0)
    w = ring.w_c
    out = war.run(ring, war.standing_wave(0.1, ring.amplitude_m, 0.05 * ring.amplitude_m), 0.1)
    th_mid, drift = _drift(out, ring, 0.0, 5)
    q = 0.5 * (out['Q'][1:, 0] + out['Q'][:-1, 0])[5:]
    predicted = -(coeffs.k3 - 2.0 * coeffs.kv * w**2) * q / (8 * 2 * coeffs.m0 * w)
    assert np.max(np.abs(predicted)) > 1e-3                     # rad/s: a visible drift
    assert np.sqrt(np.mean((drift - predicted) ** 2)) < 0.02 * np.sqrt(np.mean(predicted**2))


def test_angle_random_walk_of_the_brownian_force():
    """The Brownian force (docs/model.md section 9) walks the rate-equivalent angle theta / k with
    N = sigma_e / (nu a0), nu = g1 / (2 m0): the rate mode's N = n sigma_e / A0 for the radial ring."""
    coeffs = _coeffs()
    ring = war.WholeAngleRing(coeffs)
    sigma_e = math.sqrt(K_B_J_K * 300.0 * coeffs.c) / (ring.w_c * coeffs.m0)
    rings = 64
    w0 = np.tile(war.standing_wave(0.0, ring.amplitude_m), (rings, 1))
    out = war.run(ring, w0, 2.0, noise_sd_m_rs=sigma_e, seed=7)
    nu = coeffs.g1 / (2 * coeffs.m0)
    n_expected = sigma_e / (nu * ring.amplitude_m)
    assert n_expected == pytest.approx(2 * sigma_e / ring.amplitude_m, rel=1e-12)
    angle = out['theta'] / ring.k_gain
    window = int(round(0.25 / ring.interval_s))
    steps = np.diff(angle[::window], axis=0)[1:]               # skip the first window (the start)
    n_measured = math.sqrt(np.mean(steps**2) / (window * ring.interval_s))
    assert n_measured == pytest.approx(n_expected, rel=0.1)


@pytest.mark.parametrize('omega_dot', [200.0])
def test_angular_acceleration_pumps_quadrature(omega_dot):
    """The Omega' term adds Q' = -(g2 Omega' / (m0 w)) E: a ramp of the rate, quadrature loop off, from Q = 0."""
    coeffs = ModalCoefficients.from_ring(RingConfig(nonlinear=False))
    ring = war.WholeAngleRing(coeffs, quadrature_bandwidth_hz=0.0)
    out = war.run(ring, war.standing_wave(0.0, ring.amplitude_m), 0.05, rate=lambda t: (omega_dot * t, omega_dot))
    ratio = out['Q'][:, 0] / out['E'][:, 0]
    beta2 = coeffs.g2 * omega_dot / (coeffs.m0 * ring.w_c)
    t = out['t'] - 0.5 * ring.interval_s
    expected = -beta2 / ring.lam * (1 - np.exp(-ring.lam * t))
    assert ratio[-1] == pytest.approx(expected[-1], rel=0.02)


def _exact_free_ring(coeffs, omega, x0, duration_s, samples):
    """The linear modal equations (no electrodes, no control) at constant Omega propagated exactly by expm:
    the states (samples + 1, 4) at the sample times, x = (A, A', B, B')."""
    from scipy.linalg import expm
    c = coeffs
    stiff = np.array([[c.k + c.dk_c, c.dk_s], [c.dk_s, c.k - c.dk_c]])
    damp = np.array([[c.c + c.dc_c, c.dc_s], [c.dc_s, c.c - c.dc_c]]) + c.g1 * omega * war.J
    lmat = np.zeros((4, 4))
    lmat[0, 1] = lmat[2, 3] = 1.0
    idx = [0, 2]
    vel = [1, 3]
    lmat[np.ix_(vel, idx)] = -stiff / c.m0
    lmat[np.ix_(vel, vel)] = -damp / c.m0
    step = expm(lmat * duration_s / samples)
    xs = [np.asarray(x0, dtype=float)]
    for _ in range(samples):
        xs.append(step @ xs[-1])
    return np.array(xs)


def test_averaging_against_the_exact_linear_ring():
    """The averaged closed forms against the model's linear equations solved exactly (no averaging):
    a free ring (zeta 1e-5) with a damping split drifts by (Delta(1/tau) / (2n)) sin 2n (theta - theta_tau),
    and a frequency split pumps Q' = dw sin 2n (theta - theta_w) sqrt(E^2 - Q^2) - 2 lam Q (free: E decays at 2 lam)."""
    ring = RingConfig(nonlinear=False, damping_ratio=1e-5)
    base = ModalCoefficients.from_ring(ring)
    w0 = math.sqrt(base.k / base.m0)
    omega, dsplit, axis = 10.0, 2.0, math.radians(12.0)
    coeffs = base.with_imperfections(0.0, 0.0, dsplit, axis, 2)
    duration, samples = 0.7, 7000
    x = _exact_free_ring(coeffs, omega, [1e-7, 0.0, 0.0, 0.0], duration, samples)
    a = x[:, 0] - 1j * x[:, 1] / w0            # envelopes up to a common phase, which E, Q, R, S do not see
    b = x[:, 2] - 1j * x[:, 3] / w0
    e, q, _r, _s, psi, _ = war.pendulum(np.stack([a, b], axis=1))
    theta = np.unwrap(2.0 * psi) / 4.0
    dt = duration / samples
    drift = np.gradient(theta, dt) + 0.25 * omega
    amp, phase = _fit_4theta(theta[10:-10], drift[10:-10])
    assert amp == pytest.approx(dsplit / 4.0, rel=2e-3)
    assert math.degrees(phase) == pytest.approx(math.degrees(axis), abs=0.2)
    # frequency split, no rate: Q from 0 along the split's law
    split, axis_w = 0.5, math.radians(-8.0)
    coeffs = base.with_imperfections(split, axis_w, 0.0, 0.0, 2)
    start = war.standing_wave(math.radians(5.0), 1e-7)
    x0 = [start[0].real, -w0 * start[0].imag, start[1].real, -w0 * start[1].imag]   # A = Re(a), A' = Re(i w a)
    x = _exact_free_ring(coeffs, 0.0, x0, 0.05, 2000)
    a = x[:, 0] - 1j * x[:, 1] / w0
    b = x[:, 2] - 1j * x[:, 3] / w0
    e, q, _r, _s, psi, _ = war.pendulum(np.stack([a, b], axis=1))
    lam = base.c / (2.0 * base.m0)
    t = np.linspace(0.0, 0.05, 2001)
    chi = 4.0 * (psi / 2.0 - axis_w)
    # Q' + 2 lam Q = dw sin(chi) E with E = E0 e^{-2 lam t} and chi nearly still: Q = dw sin(chi) E0 t e^{-2 lam t}
    predicted = 2 * math.pi * split * np.sin(chi) * e[0] * t * np.exp(-2 * lam * t)
    for i in (200, 1000, 2000):
        assert q[i] == pytest.approx(predicted[i], rel=2e-3)


def test_electrode_gap_nonlinearity_pumps_quadrature():
    """The default layout's electrodes (all at 5 V DC) on a standing wave at theta, projected by the model's own
    electrode forces (model.rhs, 48 nodes a cycle): they leave theta alone and pump quadrature by
    q0'/a0 = -(3 eps0 a V^2 a0^2 / (4 m0 w d^5)) sin 4n theta, the cubic term of 1/(d - u)^2."""
    ring = RingConfig(nonlinear=False)
    coeffs = ModalCoefficients.from_ring(ring)
    gap, area, volts = 5e-6, 4.5e-9, 5.0
    table = electrode_array(push_pull_layout(gap, area, volts, 0.0, volts), 2, 0.1)
    none = np.zeros((0, table.shape[1]))
    w = math.sqrt(coeffs.k / coeffs.m0)
    a0 = 51.5e-9
    nodes = 48
    phis = 2 * np.pi * np.arange(nodes) / nodes
    expected_amp = 3 * EPSILON0_F_M * area * volts**2 * a0**2 / (4 * coeffs.m0 * w * gap**5)
    for theta in np.radians([7.5, 15.0, 22.5, 33.0]):
        psi = 2 * theta
        u = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
        env = -1j * u @ np.array([a0, 0.0])
        f1 = np.zeros(2, dtype=complex)
        for phi in phis:
            q = (env * np.exp(1j * phi)).real
            qd = (1j * w * env * np.exp(1j * phi)).real
            x = np.array([q[0], qd[0], q[1], qd[1]])
            with_e, _ = rhs(x, phi, 0.0, 0.0, coeffs, table)
            without, _ = rhs(x, phi, 0.0, 0.0, coeffs, none)
            f1 += (2.0 / nodes) * (with_e - without)[[1, 3]] * np.exp(-1j * phi)
        r = 1j * u.T @ (f1 / (2j * w))                     # the pattern frame, phi0 = -pi / 2
        assert -r[1].imag / a0 == pytest.approx(-expected_amp * math.sin(8 * theta), rel=1e-2, abs=1e-3 * expected_amp)
        assert abs(r[1].real / a0) < 1e-6 * expected_amp   # no turn of the pattern (rounding)


@pytest.mark.parametrize('inertia', ['radial', 'full'])
def test_rate_step_has_no_bandwidth_limit(inertia):
    """A step 0 -> 20 rad/s (a ramp over one control interval): output samples of 10 intervals read the ideal
    ring's windowed rate -(mean theta_j - mean theta_{j-1}) / (k T_o), theta = theta0 - k int Omega, within 1e-3
    from the first sample wholly after the step, and the angle stays within 5e-5 rad of the ideal (the loops'
    frame lags the pattern for two intervals after the step)."""
    ring = war.WholeAngleRing(_coeffs(inertia))
    h, top = ring.interval_s, 20.0
    ts = 100 * h

    def rate(t):
        if t <= ts:
            return 0.0, 0.0
        if t >= ts + h:
            return top, 0.0
        return top * (t - ts) / h, top / h
    out = war.run(ring, war.standing_wave(0.2, ring.amplitude_m), 200 * h, rate=rate)
    # the ideal angle's interval means: G(t) = int_ts^t int_ts^s Omega, cubic on the ramp, quadratic after it
    ends = out['t']
    starts = ends - h

    def g(t):
        x = np.asarray(t) - ts
        return np.where(x <= 0.0, 0.0, np.where(x >= h, top * h * h / 6 + top * (x - 0.5 * h) ** 2 / 2
                                                 - top * h * h / 8, top * x**3 / (6 * h)))
    ideal = out['theta'][0, 0] - ring.k_gain * (g(ends) - g(starts)) / h
    assert np.max(np.abs(out['theta'][:, 0] - ideal)) < 5e-5
    blocks = out['theta'][:, 0].reshape(20, 10).mean(axis=1)
    ideal_blocks = ideal.reshape(20, 10).mean(axis=1)
    sample = -np.diff(blocks) / (ring.k_gain * 10 * h)
    ideal_sample = -np.diff(ideal_blocks) / (ring.k_gain * 10 * h)
    after = 10                                              # the sample of blocks 10 and 11: the first wholly after
    assert np.all(np.abs(sample[after:] - ideal_sample[after:]) < 1e-3 * top)
    assert np.all(np.abs(sample[after + 1:] - top) < 1e-4 * top)
