"""ringgyro_mc in a sense mode that reads a free pattern (sense.mode whole_angle) with the damping split and
its axis drawn: each row's free-pattern figures are the closed forms worked out here from that row's drawn
values (docs/whole_angle.md sections 3, 4: k = 1/n^2 radial; |Delta(1/tau)| / (2 n k) for the bias amplitude
and the threshold), and the summary's percentiles carry them; a mode that holds the pattern still has none."""
import csv
import io
import pathlib

import pytest
import yaml

from conftest import require
from ringgyro_ros.cli import mc as mc_cli

require('distributed', 'scripts/setup installs it (scripts/requirements.lock)')

ROOT = pathlib.Path(__file__).resolve().parents[2]
N = 2
SPEC = {'params_file': str(ROOT / 'config' / 'ringgyro.yaml'),
        'params': {'fidelity': 'envelope', 'axes': ['x', 'z'], 'sense.mode': 'whole_angle'},
        'realisations': 5, 'seed': 7,
        'draws': {'imperfection.damping_split_per_s': {'uniform': [0.1, 1.0], 'per_axis': True},
                  'imperfection.damping_axis_deg': {'uniform': [0.0, 90.0]}},
        'workload': {'profile': 'const:0.5', 'duration_s': 1.0}}


def run(tmp_path, tree):
    s = tmp_path / 'spec.yaml'
    s.write_text(yaml.safe_dump(tree, sort_keys=False))
    assert mc_cli.main(['run', str(s), '--out', str(tmp_path / 'out'), '--workers', '1', '--quiet']) == 0
    rows = list(csv.reader(io.StringIO((tmp_path / 'out' / 'realisations.csv').read_text())))
    return rows[0], rows[1:], tmp_path / 'out'


def test_rows_carry_the_closed_forms_of_their_draws(tmp_path):
    header, rows, out = run(tmp_path, SPEC)
    assert header[-1] == 'refused'
    k = 1.0 / N ** 2
    for row in rows:
        r = dict(zip(header, row))
        assert r['refused'] == ''
        for axis in ('x', 'z'):
            split = float(r[f'imperfection.damping_split_per_s[{axis}]'])
            assert float(r[f'angular_gain_{axis}']) == pytest.approx(k, rel=1e-12)
            assert float(r[f'drift_amplitude_{axis}_rad_s']) == pytest.approx(split / (2 * N * k), rel=1e-12)
            assert float(r[f'lock_in_threshold_{axis}_rad_s']) == pytest.approx(split / (2 * N * k), rel=1e-12)
    summary = (out / 'summary.md').read_text()
    assert 'lock_in_threshold_z_rad_s' in summary and 'drift_amplitude_x_rad_s' in summary


def test_none_where_the_pattern_is_held(tmp_path):
    tree = {**SPEC, 'params': {'fidelity': 'envelope', 'axes': ['z']}, 'realisations': 2,
            'draws': {'imperfection.damping_split_per_s': {'uniform': [0.1, 1.0]}}}
    header, _, _ = run(tmp_path, tree)
    assert not [c for c in header if c.startswith(('angular_gain', 'lock_in', 'drift_amplitude'))]
