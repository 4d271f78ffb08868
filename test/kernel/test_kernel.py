"""The C kernel against its NumPy twin (round-off), a tight DOP853 reference, and its own layouts."""
import math
import pathlib
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import make_ring, push_pull_table
from ringgyro_ros import kernel
from ringgyro_ros.physics import etd
from ringgyro_ros.physics.inputs import BodyInput
from ringgyro_ros.physics.model import ELECTRODE_COLUMNS, push_pull_layout, rhs

KERNEL_DIR = pathlib.Path(__file__).resolve().parents[2] / 'ringgyro_ros' / 'kernel'


@pytest.mark.parametrize('formulation', ['consistent', 'paper'])
def test_kernel_equals_numpy_reference(formulation):
    table = push_pull_table(v_ac=1.0)
    ring = make_ring(table, omega_ref=1.0, formulation=formulation)
    x0 = [3e-7, 0.01, 1e-8, 0.0]
    raw, status, run = ring.run(x0, 400, omega=1.0, omega_dot=10.0, phase=0.3)
    assert status == 'running'
    ref, phase = etd.reference_run(x0, 0.0, ring.step, ring.drive_omega, 0.3, 1.0, 10.0,
                                   ring.coeffs, table, ring.mats(), 400)
    scale = np.abs(ref).max(axis=0)
    assert np.abs(raw[:, 1:] - ref).max(axis=0) / scale == pytest.approx(np.zeros(4), abs=1e-13)
    assert run.state.phase[0] == pytest.approx(phase, abs=1e-12)


@pytest.mark.parametrize('merged', [False, True])
def test_translated_ring_equals_numpy_reference_of_single_electrodes(merged):
    """The ring displaced on its support (issue 15): the kernel, on the merged table (pairs at theta and
    theta + pi in one row, an area asymmetry in them) or on the eight single electrodes, against the NumPy
    twin on the single electrodes, each with its own shifted gap d - u_r - d . e_theta."""
    from ringgyro_ros.physics.model import Electrode, electrode_array, merge_equivalent_electrodes

    single = [Electrode(e.angle_rad, e.gap_m, e.area_m2 * (1.0 + 0.2 * math.cos(e.angle_rad - 0.4)), e.v_dc_v,
                        e.v_ac_v, e.phase_rad) for e in push_pull_layout(5e-6, 4.5e-9, 5.0, 1.0, 5.0)]
    table = electrode_array(single, 2, 0.1)
    merged_table = merge_equivalent_electrodes(table)
    assert len(merged_table) == 4 and set(merged_table[:, -1]) == {1.0}
    d = (3e-7, -1.2e-7)     # 6 % and 2.4 % of the gap
    ring = make_ring(merged_table if merged else table, omega_ref=1.0)
    x0 = [3e-7, 0.01, 1e-8, 0.0]
    raw, status, _ = ring.run(x0, 400, omega=1.0, omega_dot=10.0, phase=0.3, translation=d)
    assert status == 'running'
    ref, _ = etd.reference_run(x0, 0.0, ring.step, ring.drive_omega, 0.3, 1.0, 10.0, ring.coeffs, table,
                               ring.mats(), 400, translation_m=d)
    unshifted, _ = etd.reference_run(x0, 0.0, ring.step, ring.drive_omega, 0.3, 1.0, 10.0, ring.coeffs, table,
                                     ring.mats(), 400)
    scale = np.abs(ref).max(axis=0)
    assert np.abs(raw[:, 1:] - ref).max(axis=0) / scale == pytest.approx(np.zeros(4), abs=1e-12)
    assert np.abs(unshifted - ref).max() / scale.max() > 1e-6      # the translation matters here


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


def test_demodulator_rows_are_the_boxcar_means_of_the_steps():
    """The rows the kernel writes at sample times: per interval the mean over its steps of the
    one-cycle boxcar of (A cos phi, A sin phi, B cos phi, B sin phi), a = 2 (<A cos> - i <A sin>),
    computed here from the steps themselves; samples at a step boundary, inside one, and two in one."""
    table = push_pull_table()
    ring = make_ring(table, omega_ref=0.5)
    spc = 16
    marks = np.array([37.0, 200.0, 200.5, 555.25]) * ring.step
    raw, status, run = ring.run([5e-8, 0.0, 1e-10, 0.0], 600, omega=0.5, omega_dot=3.0, spc=spc, marks=marks)
    assert status == 'running'
    k = np.arange(1, 601)
    phi = k * ring.drive_omega * ring.step
    prod = np.column_stack([raw[:, 1] * np.cos(phi), raw[:, 1] * np.sin(phi), raw[:, 3] * np.cos(phi),
                            raw[:, 3] * np.sin(phi)])
    csum = np.vstack([np.zeros(4), np.cumsum(prod, axis=0)])
    boxcar = (csum[k] - csum[np.maximum(k - spc, 0)]) / spc       # the buffer starts empty
    edges = [0] + [int(math.floor(m / ring.step + 1e-9)) for m in marks]
    rows = run.rows.ring(0)
    C = kernel.ROW_COLUMN
    for j in range(len(marks)):
        lo, hi = edges[j], edges[j + 1]
        assert rows[j, C['span']] == pytest.approx((hi - lo) * ring.step, rel=1e-12)
        if hi == lo:
            assert rows[j, C['a_re']] == 0.0
            continue
        mean = boxcar[lo:hi].mean(axis=0)
        got = [rows[j, C['a_re']], -rows[j, C['a_im']], rows[j, C['b_re']], -rows[j, C['b_im']]]
        np.testing.assert_allclose(got, 2.0 * mean, rtol=1e-9, atol=1e-22)
        np.testing.assert_allclose(rows[j, [C['x0'], C['x1'], C['x2'], C['x3']]], raw[hi - 1, 1:], rtol=1e-12)


def _buffers(n=1, ne=4, spc=16):
    ring = make_ring(push_pull_table())
    params = kernel.Params(n)
    for name, value in ring.coeffs.kernel_values().items():
        getattr(params, name)[:] = value
    state = kernel.CarrierState(n)
    state.h = ring.step
    state.mingap = np.inf
    state.key0, state.nkey, state.spacing = -1.0, 3.0, 1e9
    ctrl = kernel.new_controller(n, ring.drive_omega)
    mats = np.repeat(ring.mats()[None, None, :], 3, axis=1).repeat(n, axis=0).copy()
    el = np.repeat(push_pull_table()[None], n, axis=0).copy()[:, :ne]
    return params, el, state, np.zeros((n, spc + 1, 4)), ctrl, mats


def test_wrapper_checks_buffers():
    params, el, state, boxcar, ctrl, mats = _buffers()
    body = BodyInput.points([1e-4], [(0.0, 0.0, 0.0)])

    def run(**over):
        args = dict(params=params, electrodes=el, state=state, boxcar=boxcar, ctrl=ctrl, mats=mats,
                    input_t=body.t_s, input_w=body.w_rad_s, t_end_s=1e-4, marks_s=[], raw=None)
        args.update(over)
        return kernel.carrier_advance(**args)

    run()
    with pytest.raises(ValueError, match='electrodes'):
        run(electrodes=el[:, :, :-1].copy())
    with pytest.raises(TypeError):
        run(electrodes=el.astype(np.float32))
    with pytest.raises(ValueError, match='raw'):
        run(raw=np.empty((1, 2, 4)))
    with pytest.raises(ValueError, match='mats'):
        run(mats=mats[:, :, :-1].copy())
    bad = mats.copy()
    bad[:, :, 2] = 1e-3      # L[0, 2]: the kernel assumes dA/dt = A' exactly
    with pytest.raises(ValueError, match='rows 0 and 2'):
        run(mats=bad)
    with pytest.raises(ValueError, match='marks'):
        run(marks_s=[5e-5, 2e-5])
    with pytest.raises(ValueError, match='breakpoints'):
        run(input_t=np.array([2e-5, 1e-5]), input_w=np.zeros((2, 3)))


def test_kernel_refuses_an_unconfigured_controller():
    """A drive loop without a set point (or a mode the kernel does not know) is refused, not run."""
    params, el, state, boxcar, ctrl, mats = _buffers()
    body = BodyInput.points([1e-4], [(0.0, 0.0, 0.0)])
    ctrl.drive_mode = kernel.DRIVE_MODES['pll_agc']
    ctrl.tick_s, ctrl.tick_steps = 1e-3, 152.0
    ctrl.a_set = 0.0
    with pytest.raises(ValueError, match='out of its range'):
        kernel.carrier_advance(params, el, state, boxcar, ctrl, mats, body.t_s, body.w_rad_s, 1e-4, [])
    ctrl.drive_mode = 7.0
    with pytest.raises(ValueError, match='out of its range'):
        kernel.carrier_advance(params, el, state, boxcar, ctrl, mats, body.t_s, body.w_rad_s, 1e-4, [])


def test_a_rate_beyond_the_propagators_is_refused():
    params, el, state, boxcar, ctrl, mats = _buffers()
    state.key0, state.nkey, state.spacing = 0.0, 2.0, 2.0      # covers 0 .. 2 rad/s
    body = BodyInput.points([1e-4], [(0.0, 0.0, 5.0)])
    with pytest.raises(ValueError, match='propagators'):
        kernel.carrier_advance(params, el, state, boxcar, ctrl, mats[:, :2].copy(), body.t_s, body.w_rad_s, 1e-4, [])


def _c_fields(macro):
    """The field names of an X-macro list in rg_fields.h, read from the header itself (a list made of
    other lists, as the controller's of its modes' blocks, expanded in order)."""
    text = (KERNEL_DIR / 'rg_fields.h').read_text()
    start = text.index(f'#define {macro}(X)') + len(f'#define {macro}(X)')
    body = text[start:text.index('\n\n', start)]
    names = []
    for part, name in re.findall(r'(RG_\w+_FIELDS)\(X\)|X\((\w+),', body):
        names += _c_fields(part) if part else [name]
    return names


def test_each_sense_and_drive_mode_has_its_own_controller_block():
    """The controller's fields: the shared ones, then one block per closed-loop mode, named for it."""
    from ringgyro_ros.physics.drive_modes import DRIVE_MODES
    from ringgyro_ros.physics.sense_modes import SENSE_MODES

    blocks = [f'RG_CTRL_{mode.name.upper()}_FIELDS' for mode in (*DRIVE_MODES.values(), *SENSE_MODES.values())
              if mode.closed]
    assert blocks and _c_fields('RG_CTRL_FIELDS') == _c_fields('RG_CTRL_COMMON_FIELDS') + sum(
        (_c_fields(b) for b in blocks), [])


def _c_functions(text):
    """{name: body} of the function definitions in a C source."""
    found = re.findall(r'^[a-z][\w \*]*?\b(\w+)\([^;{]*?\)\s*\{\n(.*?)^\}', text, re.MULTILINE | re.DOTALL)
    return dict(found)


def _mode_functions(text):
    """{controller block: the functions of that mode's ops table}, the block named from the mode's case in
    drive_ops / sense_ops (case RG_DRIVE_<mode>: return &<table>;)."""
    tables = {name: re.findall(r'\w+', members)
              for name, members in re.findall(r'static const rg_\w+_ops (\w+) = \{([^}]*)\};', text)}
    return {f'RG_CTRL_{mode.upper()}_FIELDS': set(tables[table])
            for mode, table in re.findall(r'case RG_(?:DRIVE|SENSE)_(\w+):\s*return &(\w+);', text)}


def test_a_field_one_mode_uses_is_in_that_modes_block():
    """Read from the C: a controller field that only one mode's functions use (its ops table's, in
    rg_controller.c) is in that mode's block, and a field of a mode's block is used by no other function of
    the kernel (another mode's, the shared update, the steppers)."""
    fields = set(_c_fields('RG_CTRL_FIELDS'))
    users = {f: set() for f in fields}
    for path in sorted(KERNEL_DIR.glob('*.[ch]')):
        for function, body in _c_functions(path.read_text()).items():
            for field in set(re.findall(r'(?:->|\.)(\w+)', body)) & fields:
                users[field].add(function)
    modes = _mode_functions((KERNEL_DIR / 'rg_controller.c').read_text())
    assert {'RG_CTRL_PLL_AGC_FIELDS', 'RG_CTRL_FORCE_REBALANCE_FIELDS'} <= set(modes)
    misplaced = []
    for block, functions in modes.items():
        own = set(_c_fields(block)) if f'#define {block}(X)' in (KERNEL_DIR / 'rg_fields.h').read_text() else set()
        for field in sorted(fields):
            only_this_mode = users[field] and users[field] <= functions
            if only_this_mode and field not in own:
                misplaced.append(f'{field}: used only by {sorted(users[field])}, not in {block}')
            if field in own and not users[field] <= functions:
                misplaced.append(f'{field} in {block}: also used by {sorted(users[field] - functions)}')
    assert not misplaced, '\n'.join(misplaced)


@pytest.mark.parametrize('owner, macro', [(kernel.Params, 'RG_PARAM_FIELDS'), (kernel.Controller, 'RG_CTRL_FIELDS'),
                                          (kernel.CarrierState, 'RG_CARRIER_FIELDS'),
                                          (kernel.EnvelopeState, 'RG_ENVELOPE_FIELDS')])
def test_python_owners_have_the_c_structs_fields_by_name(owner, macro):
    names = _c_fields(macro)
    assert owner.NAMES == tuple(names)
    o = owner(2)
    for k, name in enumerate(names):
        getattr(o, name)[1] = k + 0.5
    assert o.data[:, 1].tolist() == [k + 0.5 for k in range(len(names))]


def test_electrode_and_row_columns_match_the_kernel():
    assert kernel.ELECTRODE_FIELDS == tuple(_c_fields('RG_ELECTRODE_FIELDS')) == ELECTRODE_COLUMNS
    assert kernel.ROW_FIELDS == tuple(_c_fields('RG_ROW_FIELDS'))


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
