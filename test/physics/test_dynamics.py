"""Carrier dynamics from the C kernel against analytic results and invariants."""
import math

import numpy as np
import pytest

from conftest import NO_ELECTRODES, make_ring, push_pull_table
from ringgyro_ros.physics.model import mechanical_energy


def test_ring_down_q():
    ring = make_ring(damping_ratio=1e-4)
    raw, status, _ = ring.run([1e-8, 0.0, 0.0, 0.0], int(0.1 / ring.step))
    assert status == 'running'
    envelope = np.hypot(raw[:, 1], raw[:, 2] / ring.omega0)
    slope = np.polyfit(raw[:, 0], np.log(envelope), 1)[0]
    q_eff = ring.omega0 / (-2.0 * slope)
    # the issue asks for 1%; the exact linear propagator gives ~1e-8 (measured 3e-9)
    assert q_eff == pytest.approx(5000.0, rel=1e-4)


STEPS_1E5_CYCLES = 16 * 100_000


@pytest.mark.parametrize('nonlinear, tol', [(False, 2 * STEPS_1E5_CYCLES * np.finfo(float).eps), (True, 1e-6)])
def test_energy_held_over_1e5_cycles(nonlinear, tol):
    """zeta = 0, no drive: T + V conserved. The linear part is exact, so only round-off accumulates:
    below an ulp per step, 3.6e-10 over the 1.6e6 steps (measured 1.4e-10; with scipy's expm, 0.9e-10).
    With gamma the explicit nonlinear stages drift 3.5e-7 at 0.1 um (measured): tolerance 1e-6."""
    ring = make_ring(damping_ratio=0.0, nonlinear=nonlinear, omega_ref=3.0)
    x0 = [1e-7, 0.0, 2e-8, 0.0]
    raw, status, _ = ring.run(x0, STEPS_1E5_CYCLES, omega=3.0)
    assert status == 'running'
    e0 = mechanical_energy(x0, ring.coeffs, 3.0)
    e1 = mechanical_energy(raw[-1, 1:], ring.coeffs, 3.0)
    assert abs(e1 - e0) / e0 < tol


def test_free_precession_angular_gain_is_one_over_n_squared():
    omega, duration = 5.0, 0.2
    ring = make_ring(damping_ratio=0.0, nonlinear=False, omega_ref=omega)
    raw, _, _ = ring.run([1e-8, 0.0, 0.0, 0.0], int(round(duration / ring.step)), omega=omega)
    last = raw[-16 * 4:]               # four cycles
    z = last[:, 1] + 1j * last[:, 3]   # A + iB
    psi = 0.5 * np.angle(np.sum(z * z))  # orientation of the standing wave in (A, B)
    pattern_angle = psi / 2.0            # psi = n theta_pattern
    gain = -pattern_angle / (omega * np.mean(last[:, 0]))  # a window mean: its mid-time
    assert gain == pytest.approx(1.0 / 4.0, rel=1e-4)


def test_linear_model_obeys_superposition_and_nonlinear_does_not():
    x1, x2 = np.array([2e-7, 0.0, 0.0, 0.01]), np.array([0.0, -0.02, 1e-7, 0.0])

    def run(ring, x0):
        raw, _, _ = ring.run(x0, 3000, omega=1.0, omega_dot=50.0)
        return raw[-1, 1:]

    lin = make_ring(nonlinear=False, omega_ref=1.0)
    sum_of = run(lin, x1) + run(lin, x2)
    of_sum = run(lin, x1 + x2)
    scale = np.abs(of_sum).max()
    assert np.abs(sum_of - of_sum).max() / scale < 1e-12
    nl = make_ring(nonlinear=True, omega_ref=1.0)
    assert np.abs(run(nl, x1) + run(nl, x2) - run(nl, x1 + x2)).max() / scale > 1e-6


def test_matched_mode_sense_ratio():
    """|B|/|A| = Omega / (n zeta omega0) for matched modes, from the raw carrier."""
    table = push_pull_table(v_ac=0.02)  # 10 nm drive: linear regime
    ring = make_ring(table, nonlinear=False, omega_ref=0.5)
    from ringgyro_ros.physics import linear
    point = linear.operating_point(ring.coeffs, table)
    ring.drive_omega = point.drive_omega_rad_s
    ring.step = 2 * math.pi / (ring.drive_omega * 16)
    raw, _, _ = ring.run([0, 0, 0, 0], int(0.6 / ring.step), omega=0.5)  # from rest: 14 time constants
    last = raw[-16 * 50:]
    ratio = np.abs(last[:, 3]).max() / np.abs(last[:, 1]).max()
    expected = 0.5 / (2 * 1e-4 * ring.omega0)
    assert ratio == pytest.approx(expected, rel=0.02)


def test_pull_in_is_reported_without_nan():
    table = push_pull_table(v_dc=450.0, v_ac=0.1)
    ring = make_ring(table)
    raw, status, st = ring.run([3e-6, 0, 0, 0], 200_000)  # displaced 3 um toward a 5 um gap
    assert status == 'pull_in'
    assert len(raw) < 200_000
    assert np.all(np.isfinite(raw)) and np.all(np.isfinite(st.state.data))


def test_no_electrodes_table_is_accepted():
    ring = make_ring(NO_ELECTRODES)
    raw, status, _ = ring.run([1e-9, 0, 0, 0], 10)
    assert status == 'running' and raw.shape == (10, 5)


def test_equivalent_electrodes_merge_without_changing_the_motion():
    """For n = 2 the electrodes at theta and theta + pi are one electrode to the modal model:
    the merged table (4 rows for the default 8) drives the same trajectory, to rounding."""
    from ringgyro_ros.physics import linear
    from ringgyro_ros.physics.model import (
        ELECTRODE_COLUMNS,
        electrode_array,
        merge_equivalent_electrodes,
        push_pull_layout,
    )

    full = push_pull_table(v_dc=20.0, v_ac=2.0)
    merged = merge_equivalent_electrodes(full)
    assert merged.shape == (4, len(ELECTRODE_COLUMNS))
    ring = make_ring(full)
    x0 = [3e-7, 0.0, 1e-8, 0.0]
    raw_full, status, _ = ring.run(x0, 5000, omega=1.0)
    ring.electrodes = merged
    raw_merged, status_m, _ = ring.run(x0, 5000, omega=1.0)
    assert status == status_m == 'running'
    scale = np.max(np.abs(raw_full[:, 1:]), axis=0)
    assert np.max(np.abs(raw_merged[:, 1:] - raw_full[:, 1:]) / scale) < 1e-12
    coeffs = ring.coeffs
    k_full = linear.electrostatic_stiffness(coeffs, full)
    np.testing.assert_allclose(linear.electrostatic_stiffness(coeffs, merged), k_full, rtol=0.0,
                               atol=1e-12 * np.max(np.abs(k_full)))
    # different voltages at theta and theta + pi stay apart
    layout = push_pull_layout(5e-6, 4.5e-9, 5.0, 0.1, 5.0)
    layout[2] = layout[2].__class__(layout[2].angle_rad, 5e-6, 4.5e-9, 6.0, 0.1, 0.0, 'drive')
    assert merge_equivalent_electrodes(electrode_array(layout, 2, 0.1)).shape == (5, len(ELECTRODE_COLUMNS))
