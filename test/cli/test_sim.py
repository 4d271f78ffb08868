"""ringgyro_sim as a user runs it: resolved through the ament index like `ros2 run`."""
import csv
import math
import os
import pathlib
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

ROOT = pathlib.Path(__file__).resolve().parents[2]
PARAMS = ROOT / 'config' / 'ringgyro.yaml'


def executable(name):
    """What `ros2 run ringgyro_ros NAME` would start: <prefix>/lib/ringgyro_ros/NAME."""
    path = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / name
    assert path.is_file() and os.access(path, os.X_OK), path
    return str(path)


def sim(*args, cwd, noise=False):
    """Run ringgyro_sim; noise off unless asked (most tests hold deterministic figures)."""
    extra = [] if noise else ['--param', 'noise.enabled:=false']
    return subprocess.run([executable('ringgyro_sim'), *args, *extra], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def read(path):
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    return rows


@pytest.mark.parametrize('rate', [0.5, 2.0])
def test_const_profile_settles_within_one_percent(tmp_path, rate):
    out = tmp_path / 'out.csv'
    res = sim('--params-file', str(PARAMS), '--profile', f'const:{rate}', '--duration', '0.5',
              '--out', str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rows = read(out)
    assert len(rows) == 100                       # 200 Hz for 0.5 s
    assert list(rows[0])[:3] == ['t_s', 'true_rate_x_rad_s', 'est_rate_x_rad_s']
    est = np.array([float(r['est_rate_z_rad_s']) for r in rows[-40:]])
    np.testing.assert_allclose(est, rate, rtol=0.01)
    assert {r['status_z'] for r in rows} == {'ok'}
    assert max(abs(float(r['est_rate_x_rad_s'])) for r in rows) < 1e-6


def test_step_profile_and_raw_output(tmp_path):
    out, raw = tmp_path / 'o.csv', tmp_path / 'raw.csv'
    res = sim('--profile', 'step:0.01:1.0', '--duration', '0.02', '--out', str(out), '--raw', str(raw),
              '--param', 'axes:=[z]', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rows = read(raw)
    assert list(rows[0]) == ['t_s', 'axis', 'a_m', 'a_dot_m_s', 'b_m', 'b_dot_m_s']
    t = np.array([float(r['t_s']) for r in rows])
    # default 8 steps per drive cycle at the 38.87 kHz drive
    assert np.all(np.diff(t) > 0) and len(rows) == pytest.approx(0.02 * 244241 / (2 * np.pi) * 8, rel=1e-3)
    est = [float(r['est_rate_z_rad_s']) for r in read(out)]
    assert est[0] == pytest.approx(0.0, abs=1e-6) and est[-1] > 0.1   # responding to the step


def test_csv_profile(tmp_path):
    prof = tmp_path / 'p.csv'
    prof.write_text('t,wx,wy,wz\n0,0.1,0,0.3\n1,0.1,0,0.3\n')
    out = tmp_path / 'o.csv'
    res = sim('--profile', str(prof), '--duration', '0.1', '--out', str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    last = read(out)[-1]
    assert float(last['est_rate_x_rad_s']) == pytest.approx(0.1, rel=0.01)
    assert float(last['est_rate_z_rad_s']) == pytest.approx(0.3, rel=0.01)


@pytest.mark.parametrize('args, needle', [
    (['--profile', 'wobble:1', '--duration', '1'], 'unknown profile'),
    (['--profile', 'const:x', '--duration', '1'], 'not a number'),
    (['--profile', 'const:1', '--duration', '-1'], '--duration'),
    (['--profile', 'const:1', '--duration', '1', '--param', 'drive.v_dc:=1e4'], 'pull-in'),
    (['--profile', 'const:1', '--duration', '1', '--params-file', 'missing.yaml'], 'cannot read'),
    (['--profile', 'const:1', '--duration', '1', '--fidelity', 'magic'], 'invalid choice'),
    (['--profile', 'const:1', '--duration', '1', '--param', 'ring.damping_ratio:=-1'], 'outside'),
    (['--profile', 'const:1e300', '--duration', '1'], '1000 rad/s'),
    (['--profile', 'const:1', '--duration', '1', '--raw', 'out.csv'], 'different files'),
    (['--profile', 'const:1', '--duration', '1', '--param', 'imperfection.center_offset_m:=6.0e-6'],
     'must be below 4.5e-06 m'),
    (['--profile', 'const:1', '--live'], '--live prints to the terminal and writes no file'),
    (['--profile', 'const:1', '--duration', '1', '--param', 'ring.dampng_ratio:=1e-4'],
     "unknown parameter 'ring.dampng_ratio' (did you mean ring.damping_ratio?)"),
    (['--profile', 'const:1', '--duration', '1', '--param', 'vibration.sine_hz:=[100.0]', '--param',
      'vibration.sine_amplitude_m_s2:=[1e300, 0.0, 0.0]'], 'vibration.sine_amplitude_m_s2[0] = 1e+300 is outside'),
    (['--profile', 'const:1', '--duration', '1', '--param', 'vibration.random_psd_m2_s4_hz:=[0.0, 0.0, 1e300]'],
     'vibration.random_psd_m2_s4_hz[2] = 1e+300 is outside [0, 4e+10]'),
])
def test_bad_arguments_one_line_error_no_output(tmp_path, args, needle):
    out = tmp_path / 'out.csv'
    res = sim(*args, '--out', str(out), cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('ringgyro_sim: error:') and needle in lines[0], res.stderr
    assert 'Traceback' not in res.stderr
    assert list(tmp_path.iterdir()) == []          # nothing written, no partial file


@pytest.mark.parametrize('quiet', [[], ['--quiet']])
def test_pull_in_run_exits_one_with_warning(tmp_path, quiet):
    """A ring that pulls in: exit 1 with the warning, --quiet or not (it silences the summary only)."""
    out = tmp_path / 'o.csv'
    res = sim('--profile', 'const:0.5', '--duration', '0.05', '--out', str(out), '--param', 'drive.v_dc:=450.0',
              '--param', 'axes:=[z]', *quiet, cwd=tmp_path)
    assert res.returncode == 1
    assert 'warning:' in res.stderr and 'pull-in' in res.stderr
    assert ('samples,' in res.stderr) != bool(quiet)
    rows = read(out)
    assert rows[-1]['status_z'] == 'pull_in'
    assert all(np.isfinite(float(r['est_rate_z_rad_s'])) for r in rows)


def test_output_onto_a_directory_refused(tmp_path):
    (tmp_path / 'd').mkdir()
    res = sim('--profile', 'const:1', '--duration', '0.01', '--out', 'd', cwd=tmp_path)
    assert res.returncode == 2 and 'is a directory' in res.stderr and 'Traceback' not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['d']


def test_sigterm_leaves_no_partial_file(tmp_path):
    import signal
    import time
    proc = subprocess.Popen([executable('ringgyro_sim'), '--profile', 'const:1', '--duration', '600', '--out',
                             'long.csv'], cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60.0
    while not any(p.name.endswith('.part') for p in tmp_path.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.02)             # until it writes: the partial file is there
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)
    assert proc.returncode != 0 and 'no output written' in proc.stderr.read()
    assert list(tmp_path.iterdir()) == []


def test_envelope_fidelity_follows_the_carrier(tmp_path):
    """The same run in both fidelities: estimates within 5e-4 of the rate once settled
    (test/physics/test_envelope.py holds the figures), the envelope's raw output at the samples."""
    est = {}
    for fidelity in ('carrier', 'envelope'):
        out = tmp_path / f'{fidelity}.csv'
        res = sim('--profile', 'sine:0.5:1.0:0.5', '--duration', '0.8', '--out', str(out), '--fidelity', fidelity,
                  '--param', 'axes:=[z]', '--raw', str(tmp_path / f'{fidelity}-raw.csv'), cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        rows = read(out)
        assert len(rows) == 160 and {r['status_z'] for r in rows} == {'ok'}
        est[fidelity] = np.array([float(r['est_rate_z_rad_s']) for r in rows])
        t = np.array([float(r['t_s']) for r in rows])
    settled = t > 0.3
    assert np.max(np.abs(est['envelope'][settled] - est['carrier'][settled])) < 5e-4
    raw = read(tmp_path / 'envelope-raw.csv')
    assert len(raw) == 160 and raw[-1]['axis'] == 'z'
    assert float(raw[-1]['t_s']) == pytest.approx(0.8)


def test_noise_seed_reproduces_a_run_exactly(tmp_path):
    """noise.seed > 0: the same CSV byte for byte; another seed: other numbers, same statistics."""
    texts = []
    for name, seed in (('a', 7), ('b', 7), ('c', 8)):
        out = tmp_path / f'{name}.csv'
        res = sim('--profile', 'const:0.5', '--duration', '0.3', '--out', str(out), '--param', f'noise.seed:={seed}',
                  cwd=tmp_path, noise=True)
        assert res.returncode == 0, res.stderr
        texts.append(out.read_text())
    assert texts[0] == texts[1]
    assert texts[0] != texts[2]
    rows = read(tmp_path / 'c.csv')
    est = np.array([float(r['est_rate_z_rad_s']) for r in rows])
    assert abs(np.mean(est) - 0.5) < 0.01 and np.std(est) > 0.0


def test_a_csv_with_force_and_temperature_columns_is_the_run_given_them_directly(tmp_path):
    """issue 15: t,wx,wy,wz,ax,ay,az,temperature_k rows every 0.25 s (the first at gravity and 300 K). The
    simulator's output is (a) a GyroSensor given the same rows directly, by its own API (each row's rate,
    force and temperature at the row's time, linear between calls), to 1e-9 rad/s (the CSV's 9 digits)
    once the loops' start transient (5e-8, where the two runs cut their calls differently) is over; and
    (b) the derived figure:
    rate + G_z . <f> over each sample interval + b (T - 300 K), with tau = 0 (the die is the ambient),
    to 2e-7 rad/s (dropping either column would be off by 5e-3 or more)."""
    import math

    import yaml

    from ringgyro_ros.parameters import resolve, sensor_config
    from ringgyro_ros.physics.sensor import GyroSensor

    g_row, b = (2e-3, -1e-3, 5e-4), 1e-3
    rows = [(0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 9.80665, 300.0)]
    rows += [(t, 0.0, 0.0, 0.2, 2.0 * math.sin(t), t - 1.0, 9.8, 300.0 + 5.0 * t) for t in np.arange(1, 9) * 0.25]
    prof = tmp_path / 'p.csv'
    prof.write_text('t,wx,wy,wz,ax,ay,az,temperature_k\n' + ''.join(','.join(repr(float(v)) for v in r) + '\n'
                                                                      for r in rows))
    params = ['axes:=[z]', 'fidelity:=envelope', 'temperature.time_constant_s:=0.0',
              'temperature.modulus_coefficient_per_k:=0.0', f'temperature.bias_coefficient_rad_s_per_k:={b}',
              'acceleration.g_sensitivity_rad_s_per_m_s2:=[' + ', '.join(['0.0'] * 6 + [repr(g) for g in g_row]) + ']']
    out = tmp_path / 'o.csv'
    res = sim('--profile', str(prof), '--duration', '2', '--out', str(out),
              *(arg for p in params for arg in ('--param', p)), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    got = read(out)
    t = np.array([float(r['t_s']) for r in got])
    est = np.array([float(r['est_rate_z_rad_s']) for r in got])
    assert len(t) == 400
    values = resolve({}, [(k, yaml.safe_load(v)) for k, v in (p.split(':=') for p in params)]
                     + [('noise.enabled', False)])
    sensor = GyroSensor(sensor_config(values), rows[0][1:4])
    direct = [s for r in rows[1:] for s in sensor.advance_to(r[0], r[1:4], force_m_s2=r[4:7], temperature_k=r[7])]
    np.testing.assert_array_equal([s.t_s for s in direct], t)
    direct_est = np.array([s.rings[0].estimated_rate_rad_s for s in direct])
    later = t > 0.5
    np.testing.assert_allclose(est[later], direct_est[later], rtol=0.0, atol=1e-9)   # the CSV: 9 digits
    data = np.array(rows)
    mid = t - 0.5 / 200.0                         # the force's mean over a sample's interval: its midpoint's
    force = np.column_stack([np.interp(mid, data[:, 0], data[:, k]) for k in (4, 5, 6)])
    ambient = np.interp(t, data[:, 0], data[:, 7])
    settled = t > 0.3
    expected = 0.2 + force @ np.array(g_row) + b * (ambient - 300.0)
    np.testing.assert_allclose(est[settled], expected[settled], rtol=0.0, atol=2e-7)


def test_the_sensors_clock_reaches_the_csv_stamps_and_the_lost_samples_have_no_row(tmp_path):
    """timing.*: t_s is the stamp and sample_time_s the true instant, a regression of one on the other
    gives the configured drift and offset (six standard errors) and jitter (5 %); the lost samples' rows are
    missing, as many as the summary says, and the same seed writes the same file. At the defaults the CSV
    has no sample_time_s column (it would equal t_s)."""
    from ringgyro_ros.physics.samples import csv_columns

    clock = ['--param', 'timing.clock_error_ppm:=-400.0', '--param', 'timing.stamp_offset_s:=0.0125',
             '--param', 'timing.stamp_jitter_s:=1e-4', '--param', 'timing.drop_probability:=0.05',
             '--param', 'timing.drop_burst_mean:=2.0', '--param', 'axes:=[z]', '--param', 'noise.seed:=5',
             '--fidelity', 'envelope']
    texts = []
    for name in ('a', 'b'):
        out = tmp_path / f'{name}.csv'
        res = sim('--profile', 'const:0.2', '--duration', '50', '--out', str(out), *clock, cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        texts.append(out.read_text())
    assert texts[0] == texts[1]
    rows = read(tmp_path / 'a.csv')
    assert list(rows[0])[:2] == ['t_s', 'sample_time_s']
    stamp = np.array([float(r['t_s']) for r in rows])
    true = np.array([float(r['sample_time_s']) for r in rows])
    eps = -400e-6
    k = np.round(true * 200.0 * (1.0 + eps)).astype(int)
    np.testing.assert_allclose(true, k / (200.0 * (1.0 + eps)), rtol=0.0, atol=2e-9)   # 9 decimals
    taken = int(np.floor(50.0 * 200.0 * (1.0 + eps)))
    lost = taken - len(rows)
    assert lost == len(np.setdiff1d(np.arange(1, taken + 1), k)) and 0.03 < lost / taken < 0.07
    assert f'({lost} lost' in res.stderr
    (slope, intercept), cov = np.polyfit(true, stamp, 1, cov=True)
    assert abs(slope - 1.0 - eps) < 6.0 * math.sqrt(cov[0, 0])
    assert abs(intercept - 0.0125) < 6.0 * math.sqrt(cov[1, 1])
    resid = stamp - np.polyval((slope, intercept), true)
    assert np.std(resid, ddof=2) == pytest.approx(1e-4, rel=0.05)
    plain = tmp_path / 'plain.csv'
    res = sim('--profile', 'const:0.2', '--duration', '0.1', '--out', str(plain), '--param', 'axes:=[z]',
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert plain.read_text().splitlines()[0] == ','.join(csv_columns(['z']))
    assert len(read(plain)) == 20


@pytest.mark.parametrize('fidelity', ['envelope', 'carrier'])
def test_whole_angle_csv_has_the_pattern_angle_turning_at_the_angular_gain(tmp_path, fidelity):
    """sense.mode whole_angle through ringgyro_sim: the CSV's pattern_angle_z_rad turns by -k Omega per second
    (k = 1/n^2 = 0.25 for the radial ring, issue 22) and est_rate reads the 2 rad/s input, noise-free."""
    out = tmp_path / 'wa.csv'
    duration = '0.3' if fidelity == 'carrier' else '1.0'
    res = sim('--profile', 'const:2.0', '--duration', duration, '--fidelity', fidelity, '--out', str(out),
              '--param', 'axes:=[z]', '--param', 'sense.mode:=whole_angle', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rows = read(out)[20:]                         # past the start's first 0.1 s
    t = np.array([float(r['t_s']) for r in rows])
    angle = np.array([float(r['pattern_angle_z_rad']) for r in rows])
    est = np.array([float(r['est_rate_z_rad_s']) for r in rows])
    slope = np.polyfit(t, angle, 1)[0]
    assert slope == pytest.approx(-0.25 * 2.0, rel=1e-4)
    np.testing.assert_allclose(est, 2.0, rtol=1e-4)


def test_live_refuses_a_profile_column_it_cannot_pass(tmp_path):
    """--live passes a profile's force and temperature at each call's end; a pressure column it would drop is
    refused in one line instead."""
    (tmp_path / 'p.csv').write_text('t,wx,wy,wz,pressure_pa\n0,0,0,0.5,101325\n1,0,0,0.5,101325\n')
    res = sim('--profile', 'p.csv', '--live', '--duration', '0.5', cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.strip().splitlines() == [
        "ringgyro_sim: error: --live takes a profile's force and temperature columns, not pressure_pa: run without "
        '--live']
