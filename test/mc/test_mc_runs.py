"""ringgyro_mc run and report as a user runs them (the command line in-process, a LocalCluster of worker
processes): deterministic, resumable, safe, reproducible, over profiles and bags (issue 16).

- ``--workers 1`` and ``--workers 4`` (and other batch sizes) give byte-identical realisations.csv;
- a run interrupted after some batches keeps them, and the rerun completes only what is missing, to the
  same bytes; more realisations extend a run; another spec in the same directory is refused without --force;
- one row of realisations.csv is ringgyro_sim's run of its drawn values and seed (--keep-outputs' Imu
  stream against ringgyro_sim's CSV), with the covariance the sensor reports;
- the report's percentiles and rank correlations are those of the CSV;
- each realisation runs over every bag, on the recording's input.
"""
import csv
import io
import math
import pathlib
import shutil
import sys

import numpy as np
import pytest
import yaml

from conftest import require
from ringgyro_ros import parameters as cfg
from ringgyro_ros.cli import mc as mc_cli
from ringgyro_ros.cli import sim
from ringgyro_ros.mc import runner, simulate, spec, workload
from ringgyro_ros.physics.sensor import GyroSensor

require('distributed', 'scripts/setup installs it (scripts/requirements.lock)')
require('rosbags', 'pip install rosbags==0.11.9; scripts/setup installs it')
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'bag'))
from bagtools import write_bag  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
PARAMS = str(ROOT / 'config' / 'ringgyro.yaml')

BASE = {'params_file': PARAMS, 'params': {'fidelity': 'envelope', 'axes': ['x', 'z']}, 'realisations': 12, 'seed': 3,
        'draws': {'ring.damping_ratio': {'normal': {'mean': 1.0e-4, 'sd': 1.0e-5, 'truncate_sigma': 3},
                                         'per_axis': True},
                  'imperfection.frequency_split_hz': {'uniform': [0.0, 0.2]}},
        'workload': {'profile': 'sine:0.5:1.0', 'duration_s': 3.0}}


def write_spec(path, tree):
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


def mc(*args, capsys=None):
    code = mc_cli.main([str(a) for a in args])
    err = capsys.readouterr().err if capsys is not None else ''
    return code, err


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """The base spec run once on one worker in batches of 5."""
    d = tmp_path_factory.mktemp('mc')
    s = write_spec(d / 'spec.yaml', BASE)
    assert mc_cli.main(['run', str(s), '--out', str(d / 'ref'), '--workers', '1', '--batch-size', '5', '--quiet']) == 0
    return s, d / 'ref'


def read_csv(path):
    rows = list(csv.reader(io.StringIO(path.read_text())))
    return rows[0], rows[1:]


def test_workers_1_and_4_give_identical_results(reference, tmp_path):
    s, ref = reference
    assert mc('run', s, '--out', tmp_path / 'four', '--workers', 4, '--quiet')[0] == 0
    assert (tmp_path / 'four' / 'realisations.csv').read_bytes() == (ref / 'realisations.csv').read_bytes()
    header, rows = read_csv(ref / 'realisations.csv')
    assert len(rows) == 12 and [int(r[0]) for r in rows] == list(range(12))
    assert header[:6] == ['realisation', 'workload', 'seed', 'ring.damping_ratio[x]', 'ring.damping_ratio[z]',
                          'imperfection.frequency_split_hz']
    for name in ('bias_x_rad_s', 'scale_factor_error_z', 'adev_1s_z_rad_s', 'rms_error_x_rad_s',
                 'max_abs_error_z_rad_s', 'worst_status_x', 'time_to_lock_z_s', 'heading_drift_deg'):
        assert name in header
    # the batches on one worker were 5, 5, 2 realisations; on four workers 1 each
    assert len(list((ref / 'parts').iterdir())) == 3 and len(list((tmp_path / 'four' / 'parts').iterdir())) == 12


def test_an_interrupted_run_completes_only_what_is_missing(reference, tmp_path, capsys):
    s, ref = reference
    out = tmp_path / 'run'
    seen = []

    def interrupt_after_two_batches(done, total, wall):
        seen.append(done)
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        runner.run(spec.load(s), out, workers=1, batch=2, progress=interrupt_after_two_batches)
    assert seen == [0, 2, 4]
    assert len(list((out / 'parts').iterdir())) == 2 and not (out / 'realisations.csv').exists()
    code, err = mc('run', s, '--out', out, '--workers', 2, capsys=capsys)
    assert code == 0, err
    assert '4 of 12 realisation runs already done' in err and 'running the 8 missing' in err
    assert (out / 'realisations.csv').read_bytes() == (ref / 'realisations.csv').read_bytes()
    sessions = runner.store.read_json(out / 'run.json')
    assert [x['runs'] for x in sessions] == [4, 8]


def test_another_spec_is_refused_unless_forced_and_more_realisations_extend(reference, tmp_path, capsys):
    s, ref = reference
    out = tmp_path / 'ref'
    shutil.copytree(ref, out)
    other = write_spec(tmp_path / 'other.yaml', {**BASE, 'seed': 4})
    before = sorted(p.name for p in out.rglob('*'))
    code, err = mc('run', other, '--out', out, capsys=capsys)
    assert code == 2 and err.count('\n') == 1 and 'holds results of another spec' in err and '--force' in err
    assert sorted(p.name for p in out.rglob('*')) == before                  # nothing touched
    more = write_spec(tmp_path / 'more.yaml', {**BASE, 'realisations': 16})
    code, err = mc('run', more, '--out', out, '--workers', 2, capsys=capsys)
    assert code == 0 and '12 of 16 realisation runs already done' in err
    ref_lines = (ref / 'realisations.csv').read_text().splitlines()
    assert (out / 'realisations.csv').read_text().splitlines()[:13] == ref_lines
    code, err = mc('run', other, '--out', out, '--force', '--workers', 2, '--quiet', capsys=capsys)
    assert code == 0, err
    header, rows = read_csv(out / 'realisations.csv')
    assert len(rows) == 12 and rows[0][2] != read_csv(ref / 'realisations.csv')[1][0][2]   # seed 4's draws
    assert runner.store.read_json(out / 'spec.json')['identity']['seed'] == 4


def bag_messages(path):
    from rosbags.rosbag2 import Reader

    from ringgyro_ros.bag.bagio import typestore
    ts = typestore()
    with Reader(path) as reader:
        return [(t, ts.deserialize_cdr(raw, conn.msgtype)) for conn, t, raw in reader.messages()]


def test_a_realisation_is_ringgyro_sim_s_run_of_its_values_and_seed(tmp_path, capsys):
    tree = {**BASE, 'params': {'fidelity': 'envelope'}, 'realisations': 3,
            'draws': {'ring.damping_ratio': {'uniform': [0.8e-4, 1.2e-4]},
                      'electrodes.gap_m': {'uniform': [4.8e-6, 5.2e-6]}}}
    s = write_spec(tmp_path / 'spec.yaml', tree)
    code, err = mc('run', s, '--out', tmp_path / 'out', '--keep-outputs', '--workers', 2, '--quiet', capsys=capsys)
    assert code == 0, err
    header, rows = read_csv(tmp_path / 'out' / 'realisations.csv')
    row = dict(zip(header, rows[1]))
    sim_csv = tmp_path / 'sim.csv'
    argv = ['--params-file', PARAMS, '--param', 'fidelity:=envelope', '--param', f'noise.seed:={row["seed"]}',
            '--param', f'ring.damping_ratio:={row["ring.damping_ratio"]}', '--param',
            f'electrodes.gap_m:={row["electrodes.gap_m"]}', '--profile', 'sine:0.5:1.0', '--duration', '3',
            '--out', str(sim_csv), '--quiet']
    assert sim.main(argv) == 0
    sim_header, sim_rows = read_csv(sim_csv)
    simulated = np.array(sim_rows, dtype=object)
    msgs = bag_messages(tmp_path / 'out' / 'outputs' / 'r0000001')
    assert len(msgs) == len(sim_rows) == 600
    for axis in 'xyz':
        col = sim_header.index(f'est_rate_{axis}_rad_s')
        expected = simulated[:, col].astype(float)
        got = np.array([getattr(m.angular_velocity, axis) for _, m in msgs])
        np.testing.assert_allclose(got, expected, rtol=1e-8, atol=1e-12)       # the CSV's 9 digits
    t = simulated[:, 0].astype(float)
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs] == [round(x * 1e9) for x in t]
    values = cfg.resolve(cfg.load_params_file(PARAMS), [('fidelity', 'envelope'), ('noise.seed', int(row['seed'])),
                                                        ('ring.damping_ratio', float(row['ring.damping_ratio'])),
                                                        ('electrodes.gap_m', float(row['electrodes.gap_m']))])
    variance = GyroSensor(cfg.sensor_config(values)).rate_variance()
    assert msgs[0][1].angular_velocity_covariance[0] == pytest.approx(variance, rel=1e-12)
    assert len(list((tmp_path / 'out' / 'outputs').iterdir())) == 3


def test_the_report_is_the_csv_s_percentiles_and_rank_correlations(reference, tmp_path, capsys):
    from scipy.stats import spearmanr

    _, ref = reference
    out = tmp_path / 'ref'
    shutil.copytree(ref, out)
    (out / 'summary.md').unlink()
    shutil.rmtree(out / 'figures')
    code, err = mc('report', out, capsys=capsys)
    assert code == 0, err
    text = (out / 'summary.md').read_text()
    meta = runner.store.read_json(out / 'spec.json')
    assert meta['hash'] in text and 'distributed 2026.8.0' in text and 'wall time' in text
    header, rows = read_csv(out / 'realisations.csv')
    table = {name: np.array([float(r[i]) if r[i] not in ('', 'ok') else math.nan for r in rows])
             for i, name in enumerate(header) if not name.startswith(('worst_status', 'workload', 'refused'))}
    lines = {}
    for line in text.splitlines():
        if line.startswith('| '):
            lines.setdefault(line.split('|')[1].strip(), line)          # the percentile table comes first
    for name in ('bias_z_rad_s', 'rms_error_x_rad_s', 'adev_1s_z_rad_s', 'heading_drift_deg'):
        v = table[name]
        cells = [c.strip() for c in lines[name].split('|')[2:-1]]
        assert cells[0] == '12'
        assert [float(c) for c in cells[1:]] == pytest.approx(np.percentile(v, [1, 5, 50, 95, 99]), rel=1e-3)
    rho_line = [line for line in text.splitlines() if line.startswith('| rms_error_z_rad_s |')][-1]
    cells = [c.strip() for c in rho_line.split('|')[3:-1]]
    params = ('ring.damping_ratio[x]', 'ring.damping_ratio[z]', 'imperfection.frequency_split_hz')
    for cell, param in zip(cells, params):
        assert float(cell) == pytest.approx(spearmanr(table['rms_error_z_rad_s'], table[param]).statistic, abs=0.006)
    for name in ('histograms_x.png', 'histograms_z.png', 'histogram_heading_drift_deg.png',
                 'vs_ring.damping_ratio_x.png', 'vs_imperfection.frequency_split_hz.png', 'series_w0.png'):
        assert (out / 'figures' / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name
    assert '`figures/series_w0.png`: realisation 0 in time' in text


def test_the_report_without_its_spec_file_says_why_it_has_no_series(reference, tmp_path, capsys):
    s, ref = reference
    out = tmp_path / 'ref'
    shutil.copytree(ref, out)
    moved = tmp_path / 'elsewhere.yaml'
    shutil.copy(s, moved)
    s.unlink()
    try:
        code, err = mc('report', out, capsys=capsys)
    finally:
        shutil.copy(moved, s)
    assert code == 0, err
    text = (out / 'summary.md').read_text()
    assert '- no series figures: the spec ' in text and 'no longer loads' in text
    assert not (out / 'figures' / 'series_w0.png').exists()


def test_scatter_panels_only_where_rho_is_worth_showing():
    from ringgyro_ros.mc import report

    values = np.arange(10.0)
    stats = {'a_rad_s': {'values': values, 'rho': {'p': 0.95, 'q': 0.1}},
             'b_rad_s': {'values': values, 'rho': {'p': -0.31, 'q': float('nan')}},
             'c_s': {'values': np.ones(10), 'rho': {'p': 0.9, 'q': 0.9}}}
    assert report.shown_pairs({'draw_columns': ['p', 'q']}, stats) == {'p': ['a_rad_s', 'b_rad_s'], 'q': []}
    assert [report.unit_of(n) for n in ('bias_z_rad_s', 'heading_drift_deg', 'time_to_lock_x_s',
                                        'ring.damping_ratio[x]', 'scale_factor_error_z')] == \
        ['rad/s', 'deg', 's', '1', '1']


def test_each_realisation_runs_over_every_bag_on_its_recorded_input(tmp_path, capsys):
    write_bag(tmp_path / 'a', 'vector3_stamped', duration_s=4.0, rate_hz=100.0)
    write_bag(tmp_path / 'b', 'imu', 'mcap', duration_s=3.0, rate_hz=200.0, profile=lambda t: -0.3 + 0.0 * t)
    tree = {'params_file': PARAMS, 'params': {'fidelity': 'envelope', 'axes': ['z'], 'noise.enabled': False},
            'realisations': 3, 'seed': 2, 'draws': {'ring.damping_ratio': {'uniform': [0.8e-4, 1.2e-4]}},
            'workload': {'bags': ['a', 'b'], 'topic': '/body_rate'}}
    s = write_spec(tmp_path / 'spec.yaml', tree)
    code, err = mc('run', s, '--out', tmp_path / 'out', '--workers', 2, '--keep-outputs', '--quiet', capsys=capsys)
    assert code == 0, err
    header, rows = read_csv(tmp_path / 'out' / 'realisations.csv')
    col = {name: i for i, name in enumerate(header)}
    assert [(r[0], r[1]) for r in rows] == [(str(i), b) for i in range(3) for b in ('a', 'b')]
    items = workload.prepare(spec.load(s))
    assert [it.duration_s for it in items] == pytest.approx([3.99, 2.995])
    # noise off: over bag a the sensor does what it does over the profile the bag recorded, 0.5 + 0.2 sin(0.2 pi t)
    # (its 6 ms group delay, a 0.8 mrad/s error against the true rate, is the ideal sensor's too: the metrics'
    # reference, so what is left is the start and the envelope's own error)
    same = spec.from_tree({**tree, 'workload': {'profile': 'sine:0.2:0.1:0.5', 'duration_s': 3.99}}, s)
    profile_rows = simulate.run_batch(same, workload.prepare(same)[0], [0, 1, 2]).rows
    metric_cols = [c for c in header if c.endswith(('_rad_s', '_error_z'))]
    for r, p in zip([r for r in rows if r[1] == 'a'], profile_rows):
        for c in metric_cols:
            assert float(r[col[c]]) == pytest.approx(p[col[c]], rel=1e-3, abs=1e-6), c
        assert float(r[col['max_abs_error_z_rad_s']]) < 1e-4
    for r in [r for r in rows if r[1] == 'b']:
        # a constant -0.3 rad/s: no bias, and no scale factor to fit
        assert abs(float(r[col['bias_z_rad_s']])) < 1e-6 and r[col['worst_status_z']] == 'ok'
        assert math.isnan(float(r[col['scale_factor_error_z']]))
    imu = bag_messages(tmp_path / 'out' / 'outputs' / 'r0000002-w1')
    assert len(imu) == 599
    assert imu[10][1].linear_acceleration.z == pytest.approx(9.81)        # the Imu recording's, passed through
    assert imu[10][1].angular_velocity.z == pytest.approx(-0.3, abs=1e-3)


def test_a_refused_configuration_is_a_row_with_its_reason_and_spares_the_others():
    # drive.v_dc beyond about 494 V pulls the ring in: those realisations are refused, the rest run
    tree = {'params': {'fidelity': 'envelope', 'axes': ['z']}, 'realisations': 10, 'seed': 1,
            'draws': {'drive.v_dc': {'uniform': [5.0, 900.0]}}, 'workload': {'profile': 'const:0.1', 'duration_s': 1.0}}
    s = spec.from_tree(tree, ROOT / 'spec.yaml')
    item = workload.prepare(s)[0]
    cols = simulate.columns(s)
    rows = [dict(zip(cols, r)) for r in simulate.run_batch(s, item, range(10)).rows]
    refused = [r for r in rows if r['refused']]
    kept = [r for r in rows if not r['refused']]
    assert refused and kept
    for r in refused:
        assert r['drive.v_dc'] > 450.0 and 'pull-in' in r['refused'] and '\n' not in r['refused']
        assert math.isnan(r['bias_z_rad_s']) and r['worst_status_z'] == ''
    # the others are what they are without the refused ones in their batch
    alone = simulate.run_batch(s, item, [r['realisation'] for r in kept]).rows
    assert runner.store.csv_text([[*r.values()] for r in kept]) == runner.store.csv_text(alone)


def test_an_imu_bags_specific_force_goes_with_its_rate_and_a_csv_profiles_columns_are_read(tmp_path):
    """issue 15: over an Imu recording every realisation takes its linear_acceleration as the specific force,
    as ringgyro_bag convert does (on the rate's breakpoints, every chunk's ends too); a CSV profile's force
    and temperature columns are read as ringgyro_sim reads them."""
    write_bag(tmp_path / 'b', 'imu', duration_s=2.0, rate_hz=100.0, accel=lambda t: (0.1 * t, -0.2, 9.8))
    tree = {'params': {'fidelity': 'envelope', 'axes': ['z']}, 'realisations': 1, 'seed': 1,
            'draws': {'ring.damping_ratio': {'uniform': [0.9e-4, 1.1e-4]}},
            'workload': {'bags': ['b'], 'topic': '/body_rate'}}
    item = workload.prepare(spec.from_tree(tree, tmp_path / 'spec.yaml'))[0]
    body = item.body
    np.testing.assert_allclose(body.f_m_s2, np.column_stack([0.1 * body.t_s, np.full(len(body.t_s), -0.2),
                                                             np.full(len(body.t_s), 9.8)]), atol=1e-12)
    part = workload.segment(body, 0.255, 0.5)
    assert part.t_s[0] == 0.255 and part.f_m_s2[0, 0] == pytest.approx(0.0255, abs=1e-12)
    (tmp_path / 'p.csv').write_text('t,wx,wy,wz,temperature_k\n0,0,0,0.1,300\n1,0,0,0.1,305\n')
    tree['workload'] = {'profile': 'p.csv', 'duration_s': 1.0}
    item = workload.prepare(spec.from_tree(tree, tmp_path / 'spec.yaml'))[0]
    assert item.profile.at(np.array([0.5]))[6, 0] == pytest.approx(302.5)
