"""ringgyro_analyze reproduce, as a user runs it, checked at the data level."""
import csv
import math
import pathlib
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from matplotlib import image

E, RHO, R, H, N, ZETA = 210e9, 8800.0, 500e-6, 12.5e-6, 2, 1e-4
OMEGA0 = math.sqrt(E * H**2 * N**2 * (N**2 - 1) / (12.0 * RHO * R**4))
FIGURES = ('frequencies', 'amplitude_ratio', 'time_response_A', 'time_response_B', 'phase_A', 'phase_B',
           'poincare_nonlinear_A', 'poincare_nonlinear_B', 'poincare_linear_A', 'poincare_linear_B')


@pytest.fixture(scope='module')
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp('repro')
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_analyze'
    res = subprocess.run([str(exe), 'reproduce', '--out', str(d / 'out')], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    return d / 'out'


def rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def eigen(omega):
    """Independent 4x4 eigenproblem of the linearised Eqs. 12-13 (per unit area)."""
    m = RHO * H * math.pi
    k = (E * H**3 / 12.0 / R**4 * N**2 * (N**2 - 1) + RHO * H * omega**2 * (N**2 - 2)) * math.pi
    g = 2.0 * m * omega / N
    a = np.array([[0, 1, 0, 0], [-k / m, 0, 0, g / m], [0, 0, 0, 1], [0, -g / m, -k / m, 0]])
    ev = np.linalg.eigvals(a)
    return np.sort(ev.imag[ev.imag > 0])


def test_frequency_table_against_eigenproblem(out):
    table = rows(out / 'frequencies.csv')
    assert list(table[0]) == ['omega_rad_s', 'omega1_rad_s', 'omega2_rad_s']
    omegas = [float(r['omega_rad_s']) for r in table]
    assert 2 * math.pi in omegas                         # a row at 2 pi exactly
    for r in table:
        w1, w2 = eigen(float(r['omega_rad_s']))
        assert abs(float(r['omega1_rad_s']) - w1) < 0.01 and abs(float(r['omega2_rad_s']) - w2) < 0.01
    r = table[omegas.index(2 * math.pi)]
    split = float(r['omega2_rad_s']) - float(r['omega1_rad_s'])
    assert split == pytest.approx(2 * (2 * math.pi) / N, rel=1e-3)


def test_simulated_frequencies_agree_within_resolution(out):
    for r in rows(out / 'frequencies_simulated.csv'):
        w1, w2 = eigen(float(r['omega_rad_s']))
        res = float(r['resolution_rad_s'])
        assert res <= 0.01
        assert abs(float(r['omega1_sim_rad_s']) - w1) <= res and abs(float(r['omega2_sim_rad_s']) - w2) <= res


def test_amplitude_ratio_peak_and_curve(out):
    data = np.array([[float(v) for v in r.values()] for r in rows(out / 'amplitude_ratio.csv')])
    peak = data[np.argmax(data[:, 1]), 0]
    assert abs(peak - OMEGA0) < ZETA * OMEGA0                      # within one half-power bandwidth
    np.testing.assert_allclose(data[:, 1], data[:, 2], rtol=0.02)  # simulation on the linearised curve
    # the matched-mode peak value Omega / (n zeta omega0) at Omega = 2 pi
    assert data[:, 1].max() == pytest.approx(2 * math.pi / (N * ZETA * OMEGA0), rel=0.02)


def test_poincare_sections(out):
    spread = {r['case']: float(r['spread']) for r in rows(out / 'poincare_spread.csv')}
    assert spread['gamma = 0, after 1 s'] < 1e-9                   # linear, periodically driven: a point
    # the model's finding (docs/model.md, report.md): the nonlinear steady state is periodic too
    assert spread['nonlinear, after 1 s'] < 1e-9
    # and the measure does see motion that is not periodic: the start-up transient
    assert spread['gamma = 0, from rest (transient)'] > 1e-2
    assert spread['nonlinear, from rest (transient)'] > 1e-2


def test_every_figure_produced_and_non_trivial(out):
    for name in FIGURES:
        path = out / f'{name}.png'
        assert path.stat().st_size > 10_000, name
        img = image.imread(path)
        ink = (img[..., :3].mean(axis=2) < 0.5).mean()     # fraction of dark pixels: axes, text, curves
        assert 0.005 < ink < 0.6, (name, ink)
    report = (out / 'report.md').read_text()
    for name in FIGURES:
        assert f'({name}.png)' in report
    assert '244248.96' in report and '244222.12' in report       # 2 pi and the paper's 60 rad/s values
    assert not list(out.glob('.partial-*'))


def test_bad_arguments(tmp_path):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_analyze'
    res = subprocess.run([str(exe), 'frequencies', '--param', 'ring.radius_m:=-1', '--out', str(tmp_path / 'o')],
                         capture_output=True, text=True)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / 'o').exists()
