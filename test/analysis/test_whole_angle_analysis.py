"""ringgyro_analyze whole-angle as a user runs it: the CSVs' columns, the drift's amplitude and phase fitted
here from angle_drift.csv against the derivation's closed form worked out here from the configured damping
split (docs/whole_angle.md section 4: theta' = -k Omega + (Delta(1/tau) / (2n)) sin 2n(theta - theta_tau),
read as a rate -theta' / k, k = 1/n^2 for the radial ring, 2/(n^2 + 1) with its full inertia), the lock-in
threshold read off lock_in.csv by Adler's law against |Delta(1/tau)| / (2 n k), and refusals."""
import csv
import math
import pathlib
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from matplotlib import image

N = 2
SPLIT_PER_S = 4.0
"""A large damping split (a 4 rad/s threshold, radial): its slip periods near the threshold are seconds."""
CASES = {'radial': (SPLIT_PER_S, 20.0, 1.0 / N ** 2), 'full': (2.0, -25.0, 2.0 / (N ** 2 + 1))}
"""inertia -> (Delta(1/tau) [1/s], theta_tau [deg], the angular gain k)."""


def exe():
    return pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_analyze'


def analyze(*args, cwd):
    return subprocess.run([str(exe()), 'whole-angle', *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


@pytest.fixture(scope='module', params=sorted(CASES))
def result(request, tmp_path_factory):
    inertia = request.param
    split, axis, k = CASES[inertia]
    d = tmp_path_factory.mktemp(f'wa_{inertia}')
    params = d / 'params.yaml'
    params.write_text(f'ring_gyro:\n  ros__parameters:\n    model: {{inertia: "{inertia}"}}\n'
                      f'    imperfection: {{damping_split_per_s: {split}, damping_axis_deg: {axis}}}\n')
    res = analyze('--params-file', params, '--out', d / 'out', cwd=d)
    assert res.returncode == 0, res.stderr
    return d / 'out', split, axis, k, res.stdout


def table(path, columns):
    with open(path, newline='') as f:
        rows = list(csv.reader(f))
    assert rows[0] == columns
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    assert data.ndim == 2 and data.shape[1] == len(columns) and np.all(np.isfinite(data))
    return data


def closed_form_drift(theta_rad, split, axis_deg, k):
    """The rate-equivalent drift -theta'/k - Omega of the derivation at the pattern angles [rad/s]."""
    return -(split / (2 * N)) * np.sin(2 * N * (theta_rad - math.radians(axis_deg))) / k


def test_the_files_and_their_columns(result):
    out, *_ = result
    assert sorted(p.name for p in out.iterdir()) == ['angle_drift.csv', 'angle_drift.png', 'lock_in.csv',
                                                     'lock_in.png']
    drift = table(out / 'angle_drift.csv', ['pattern_angle_deg', 'drift_rad_s', 'expected_drift_rad_s'])
    assert drift[:, 0].min() >= 0.0 and drift[:, 0].max() < 360.0
    # one whole turn: every 10 degrees of the pattern angle holds samples
    assert len(np.unique(np.floor(drift[:, 0] / 10.0))) == 36
    lock = table(out / 'lock_in.csv', ['input_rate_rad_s', 'measured_rate_rad_s'])
    assert np.all(np.diff(lock[:, 0]) > 0.0) and (lock[:, 0] < 0).any() and (lock[:, 0] > 0).any()
    for name in ('angle_drift.png', 'lock_in.png'):
        img = image.imread(out / name)
        assert img.shape[0] > 300 and img.std() > 0.05


def test_drift_amplitude_and_phase_against_the_closed_form(result):
    out, split, axis, k, stdout = result
    drift = table(out / 'angle_drift.csv', ['pattern_angle_deg', 'drift_rad_s', 'expected_drift_rad_s'])
    theta = np.radians(drift[:, 0])
    x = 2 * N * theta
    basis = np.column_stack([np.sin(x), np.cos(x), np.ones_like(x)])
    (a, b, _), *_ = np.linalg.lstsq(basis, drift[:, 1], rcond=None)
    (ea, eb, _), *_ = np.linalg.lstsq(basis, closed_form_drift(theta, split, axis, k), rcond=None)
    amplitude, expected = math.hypot(a, b), split / (2 * N * k)
    assert math.hypot(ea, eb) == pytest.approx(expected, rel=1e-9)
    assert amplitude == pytest.approx(expected, rel=0.02)
    phase = math.degrees(math.atan2(b, a) - math.atan2(eb, ea))
    assert abs((phase + 180.0) % 360.0 - 180.0) < 2.0        # the phase of the 2n-theta harmonic [deg]
    # the tool's own closed-form column is the derivation's
    assert np.max(np.abs(drift[:, 2] - closed_form_drift(theta, split, axis, k))) < 1e-3 * expected
    assert 'closed form' in stdout


def test_lock_in_threshold_read_off_the_sweep(result):
    out, split, _, k, _ = result
    lock = table(out / 'lock_in.csv', ['input_rate_rad_s', 'measured_rate_rad_s'])
    threshold = split / (2 * N * k)
    omega, reading = lock[:, 0], lock[:, 1]
    # Adler's law above the threshold: reading^2 = Omega^2 - Omega_L^2, read where the pattern slips well
    slipping = np.abs(omega) >= 1.2 * threshold
    assert slipping.sum() >= 6
    measured = math.sqrt(np.mean(omega[slipping] ** 2 - reading[slipping] ** 2))
    assert measured == pytest.approx(threshold, rel=0.05)
    # inside the dead zone the pattern stands: the reading is zero
    locked = np.abs(omega) <= 0.9 * threshold
    assert locked.sum() >= 5
    assert np.max(np.abs(reading[locked])) < 0.02 * threshold
    assert np.all(np.sign(reading[slipping]) == np.sign(omega[slipping]))


@pytest.mark.parametrize('args, needle', [
    (['--param', 'electrodes.layout:=drive_only'], 'electrodes.layout'),
    (['--param', 'drive.mode:=open_loop'], 'drive.mode'),
    (['--input', 'x.csv'], 'belongs to the allan'),
    (['--quick'], 'belong to the datasheet'),
])
def test_refused_in_one_line_leaving_nothing(tmp_path, args, needle):
    res = analyze(*args, '--out', 'o', cwd=tmp_path)
    assert res.returncode == 2 and needle in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / 'o').exists()


def test_virtual_precession_removes_the_dead_zone(tmp_path):
    """The pattern's own settings pass (the verb sets the mode first): with Omega_v = 10 Omega_L the inputs
    inside the former dead zone read sqrt((Omega + Omega_v)^2 - Omega_L^2) - Omega_v (docs/whole_angle.md
    section 4), worked out here."""
    virtual = 40.0
    res = analyze('--param', f'imperfection.damping_split_per_s:={SPLIT_PER_S}', '--param',
                  f'sense.virtual_rate_rad_s:={virtual}', '--out', 'o', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lock = table(tmp_path / 'o' / 'lock_in.csv', ['input_rate_rad_s', 'measured_rate_rad_s'])
    threshold = SPLIT_PER_S / (2 * N * CASES['radial'][2])
    inside = np.abs(lock[:, 0]) <= 0.9 * threshold
    expected = np.sqrt((lock[inside, 0] + virtual) ** 2 - threshold ** 2) - virtual
    assert np.max(np.abs(lock[inside, 1] - expected)) < 1e-3 * threshold
    assert np.ptp(lock[inside, 1]) > threshold
