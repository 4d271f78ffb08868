"""The C kernel against its NumPy twin (round-off) and a tight DOP853 reference."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import make_ring, push_pull_table
from ringgyro_ros import kernel
from ringgyro_ros.physics import etd
from ringgyro_ros.physics.model import rhs


@pytest.mark.parametrize('formulation', ['consistent', 'paper'])
def test_kernel_equals_numpy_reference(formulation):
    table = push_pull_table(v_ac=1.0)
    ring = make_ring(table, omega_ref=1.0, formulation=formulation)
    x0 = [3e-7, 0.01, 1e-8, 0.0]
    raw, status, st = ring.run(x0, 400, omega=1.0, omega_dot=10.0, phase=0.3)
    assert status == kernel.STATUS_OK
    ref, phase = etd.reference_run(x0, 0.0, ring.step, ring.drive_omega, 0.3, 1.0, 10.0,
                                   ring.coeffs, table, ring.mats(), 400)
    scale = np.abs(ref).max(axis=0)
    assert np.abs(raw[:, 1:] - ref).max(axis=0) / scale == pytest.approx(np.zeros(4), abs=1e-13)
    assert st.io[kernel.IO_PHASE] == pytest.approx(phase, abs=1e-12)


def test_kernel_against_dop853_reference():
    """100 strongly driven, nonlinear cycles (0.3 um, V_ac = 1 V) at 16 steps per cycle."""
    table = push_pull_table(v_ac=1.0)
    ring = make_ring(table, omega_ref=1.0)
    x0 = [3e-7, 0.01, 1e-8, 0.0]
    n = 1600
    raw, _, _ = ring.run(x0, n, omega=1.0, phase=0.3)

    def f(t, x):
        return rhs(x, 0.3 + ring.drive_omega * t, 1.0, 0.0, ring.coeffs, table)[0]

    sol = solve_ivp(f, (0.0, n * ring.step), x0, method='DOP853', rtol=1e-12, atol=1e-22,
                    t_eval=[n * ring.step])
    amp = abs(x0[0])
    scale = np.array([amp, ring.omega0 * amp, amp, ring.omega0 * amp])
    err = np.abs(raw[-1, 1:] - sol.y[:, -1]) / scale
    assert err.max() < 1e-5   # measured 1.8e-6


def test_wrapper_checks_buffers():
    ring = make_ring()
    st = kernel.KernelState(16)
    with pytest.raises(ValueError):
        kernel.run(st, ring.coeffs.as_array()[:-1], ring.electrodes, ring.mats(), 1)
    with pytest.raises(TypeError):
        kernel.run(st, ring.coeffs.as_array().astype(np.float32), ring.electrodes, ring.mats(), 1)
    with pytest.raises(ValueError):
        kernel.run(st, ring.coeffs.as_array(), ring.electrodes, ring.mats(), 5, raw=np.empty((2, 5)))
    with pytest.raises(ValueError):
        kernel.run(st, ring.coeffs.as_array(), ring.electrodes, ring.mats()[:-1].copy(), 1)
    bad = ring.mats()
    bad[2] = 1e-3      # L[0, 2]: the kernel assumes dA/dt = A' exactly
    with pytest.raises(ValueError, match='rows 0 and 2'):
        kernel.run(st, ring.coeffs.as_array(), ring.electrodes, bad, 1)


def test_marked_snapshots_equal_separate_calls():
    """One call with marks = the same accumulators and states as calls ending at each mark."""
    table = push_pull_table()
    ring = make_ring(table, omega_ref=0.5)
    marks = [37, 200, 201, 555]
    x0 = [5e-8, 0.0, 1e-10, 0.0]

    def state():
        st = kernel.KernelState(16)
        st.x[:] = x0
        st.io[kernel.IO_H] = ring.step
        st.io[kernel.IO_WD] = ring.drive_omega
        st.io[kernel.IO_OMEGA] = 0.5
        st.io[kernel.IO_OMEGA_DOT] = 3.0
        return st

    one = state()
    snaps = np.empty((len(marks), kernel.SNAP_COLS))
    kernel.run_trusted(one, ring.coeffs.as_array(), table, ring.mats(), 600, None,
                       np.array(marks, dtype=np.float64), snaps)
    sep = state()
    done = 0
    for k, m in enumerate(marks):
        kernel.run(sep, ring.coeffs.as_array(), table, ring.mats(), m - done)
        sep.io[kernel.IO_OMEGA_DOT] = 3.0
        acc = sep.io[kernel.IO_ACC:kernel.IO_ACC + 4].copy()
        # round-off only: separate calls re-seed the drive-reference rotation from cos(phase)
        np.testing.assert_allclose(snaps[k, :4], acc, rtol=1e-9, atol=0)
        assert snaps[k, 4] == sep.io[kernel.IO_COUNT] == m - done
        np.testing.assert_allclose(snaps[k, 5:9], sep.x, rtol=1e-9, atol=1e-30)
        sep.io[kernel.IO_ACC:kernel.IO_ACC + 4] = 0.0
        sep.io[kernel.IO_COUNT] = 0.0
        done = m
    with pytest.raises(ValueError):
        kernel.run_trusted(state(), ring.coeffs.as_array(), table, ring.mats(), 10, None,
                           np.array([5.0, 3.0]), np.empty((2, kernel.SNAP_COLS)))


def test_format_rows_matches_printf():
    """The C CSV writer against Python's own %.9g and %.9f on values of every magnitude."""
    rng = np.random.default_rng(7)
    x = rng.standard_normal(3000) * 10.0 ** rng.integers(-300, 300, 3000)
    x[:12] = [0.0, 1.0, 0.5, 1e9, 999999999.5, 9.9999999995e-5, 1e-4, 123456789.0, 5.15368798e-08, -2.5,
              1e-310, 1.7976931348623157e308]
    text = kernel.format_rows(x.reshape(-1, 3), [kernel.FMT_SIG9] * 3).decode()
    assert [f for line in text.splitlines() for f in line.split(',')] == [f'{v:.9g}' for v in x]
    t = np.array([[0.005], [3599.995], [-1.5], [1e12]])
    assert kernel.format_rows(t, [kernel.FMT_FIXED9]).decode().split() == \
        ['0.005000000', '3599.995000000', '-1.500000000', '1e+12']
    names = kernel.format_rows(np.array([[0.0, 1.0, 7.0, float('nan')]]), [kernel.FMT_NAME] * 4, ('ok', 'bad'))
    assert names == b'ok,bad,?,?\n'
    special = kernel.format_rows(np.array([[float('nan'), float('inf'), -float('inf')]]), [kernel.FMT_SIG9] * 3)
    assert special == b'nan,inf,-inf\n'
    with pytest.raises(ValueError, match='formats'):
        kernel.format_rows(np.zeros((2, 3)), [kernel.FMT_SIG9] * 2)
    with pytest.raises(ValueError, match='format'):
        kernel.format_rows(np.zeros((1, 1)), [7.0])
