"""The Monte Carlo draws the sensor's clock (``timing.*``, docs/timing.md, docs/montecarlo.md).

- a realisation's clock is the sensor's: its rings sampled at f (1 + epsilon), its stamps and losses drawn
  from its own noise seed's timing stream, so that its samples are GyroSensor's (what ringgyro_sim and the
  node run) bit for bit;
- the measured clock error of a small run regresses on the drawn one with slope 1, within the slope's
  standard error from the per-realisation standard errors (the datasheet's timing formulas); the offset,
  jitter and losses read back their configured values;
- drawn values the clock would refuse are refused up front, in one line naming the parameter.
"""
import csv
import io
import math
import pathlib

import numpy as np
import pytest
import yaml

from conftest import require
from ringgyro_ros import parameters as cfg
from ringgyro_ros.analysis.datasheet.procedures.timing import uncertainties
from ringgyro_ros.mc import draws, simulate, spec, workload
from ringgyro_ros.physics.sensor import GyroSensor
from ringgyro_ros.physics.timing import TimingFigures

ROOT = pathlib.Path(__file__).resolve().parents[2]
PARAMS = str(ROOT / 'config' / 'ringgyro.yaml')
RATE_HZ = 200.0
DURATION_S = 20.0
JITTER_S = 2e-4
OFFSET_S = 0.01
DROP_P, DROP_B = 0.05, 2.0
CLOCK = {'timing.stamp_jitter_s': JITTER_S, 'timing.stamp_offset_s': OFFSET_S,
         'timing.drop_probability': DROP_P, 'timing.drop_burst_mean': DROP_B}
CLOCK_DRAW = {'timing.clock_error_ppm': {'normal': {'mean': 0.0, 'sd': 50.0, 'truncate_sigma': 4}}}


def tree(draws_tree, params=None, realisations=8, duration_s=DURATION_S):
    return {'params_file': PARAMS, 'params': {'fidelity': 'envelope', 'axes': ['z'], **(params or {})},
            'realisations': realisations, 'seed': 5, 'draws': draws_tree,
            'workload': {'profile': 'sine:0.5:1.0', 'duration_s': duration_s}}


def taken_samples(clock_error_ppm, duration_s=DURATION_S):
    """Samples the clock takes in ``duration_s``: its grid points k / (f (1 + epsilon)) <= duration."""
    return math.floor(duration_s * RATE_HZ * (1 + clock_error_ppm * 1e-6) + 1e-9)


def make(draws_tree, params=None, **kw):
    return spec.from_tree(tree(draws_tree, params, **kw), ROOT / 'spec.yaml')


def test_without_a_clock_the_columns_stay_as_they_were():
    s = make({'ring.damping_ratio': {'uniform': [0.9e-4, 1.1e-4]}}, {'timing.drop_burst_mean': 3.0})
    assert not s.clocked        # a burst length without losses is still the ideal clock
    assert not any(c.startswith('measured_') for c in simulate.columns(s))
    assert make(CLOCK_DRAW).clocked and make({}, {'timing.stamp_offset_s': -0.2}).clocked


def test_a_realisation_s_clock_and_samples_are_the_sensor_s():
    """Realisation 1 of a drawn clock run in one task with others, against GyroSensor of its values and seed
    advanced as ringgyro_sim advances it: the same stamps, true instants, lost samples and rates."""
    s = make({**CLOCK_DRAW, 'ring.damping_ratio': {'uniform': [0.9e-4, 1.1e-4]}}, CLOCK, realisations=3,
             duration_s=12.0)
    item = workload.prepare(s)[0]
    result = simulate.run_batch(s, item, [0, 1, 2], keep_outputs=True)
    real = draws.realisation(s, 1)
    sensor = GyroSensor(cfg.sensor_config(real.ring_values[0]))
    assert sensor.sample_rate_hz != RATE_HZ
    stamps, instants, est = [], [], []
    for t_end in item.advance_points('envelope'):
        st, blocks = sensor.advance_blocks(t_end, item.profile(t_end), None, item.profile.at)
        stamps.append(st)
        instants.append(blocks[0].t_s)
        est.append(blocks[0].estimated_rate_rad_s)
    out = result.outputs[1]
    assert sensor.clock.dropped > 0
    np.testing.assert_array_equal(out.stamps_s, np.concatenate(stamps))
    np.testing.assert_array_equal(out.times_s, np.concatenate(instants))
    np.testing.assert_array_equal(out.estimated_rad_s[0], np.concatenate(est))
    row = dict(zip(simulate.columns(s), result.rows[1]))
    assert row['measured_drop_fraction'] == sensor.clock.dropped / sensor.clock.samples


def test_the_measured_clock_regresses_on_the_drawn_one(tmp_path, capsys):
    """A small run (8 realisations x 20 s, one ring): measured against drawn clock error has slope 1 and
    intercept 0 within 5 standard errors of the regression, from each realisation's standard error of its
    clock error, 1e6 s sqrt(12 / n) / T (s the jitter, n kept samples over T); offset, jitter, drop fraction
    and burst length average to the configured values within 5 standard errors of the mean (the datasheet's
    formulas, :func:`uncertainties`)."""
    require('distributed', 'scripts/setup installs it (scripts/requirements.lock)')
    from ringgyro_ros.cli import mc as mc_cli

    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(tree(CLOCK_DRAW, CLOCK), sort_keys=False))
    code = mc_cli.main(['run', str(path), '--out', str(tmp_path / 'out'), '--workers', '1', '--keep-outputs',
                        '--quiet'])
    assert code == 0, capsys.readouterr().err
    table = list(csv.DictReader(io.StringIO((tmp_path / 'out' / 'realisations.csv').read_text())))
    assert len(table) == 8 and not any(r['refused'] for r in table)
    col = {k: np.array([float(r[k]) for r in table]) for k in table[0] if k not in ('workload', 'refused',
                                                                                   'worst_status_z')}
    drawn, measured = col['timing.clock_error_ppm'], col['measured_clock_error_ppm']
    sigmas = []
    for r in range(len(table)):
        taken = taken_samples(drawn[r])
        dropped = round(col['measured_drop_fraction'][r] * taken)
        fig = TimingFigures(measured[r], col['measured_stamp_offset_s'][r], col['measured_stamp_jitter_s'][r],
                            col['measured_drop_fraction'][r], col['measured_drop_burst_mean'][r], dropped)
        sigmas.append(uncertainties(fig, taken - dropped, DURATION_S))
    se_ppm = max(s['clock_error_ppm'] for s in sigmas)
    sxx = float(np.sum((drawn - drawn.mean()) ** 2))
    slope, intercept = np.polyfit(drawn, measured, 1)
    assert np.ptp(drawn) > 50.0                              # the draws spread: the slope is identified
    assert slope == pytest.approx(1.0, abs=5 * se_ppm / math.sqrt(sxx))
    assert intercept == pytest.approx(0.0, abs=5 * se_ppm * math.sqrt(1 / len(drawn) + drawn.mean()**2 / sxx))
    n = len(table)
    for column, expected, key in (('measured_stamp_offset_s', OFFSET_S, 'stamp_offset_s'),
                                  ('measured_stamp_jitter_s', JITTER_S, 'stamp_jitter_s'),
                                  ('measured_drop_fraction', DROP_P, 'drop_fraction'),
                                  ('measured_drop_burst_mean', DROP_B, 'drop_burst_mean')):
        sd = math.sqrt(sum(s[key] ** 2 for s in sigmas)) / n
        assert col[column].mean() == pytest.approx(expected, abs=5 * sd), column
    # the rate figures are over the kept samples (a loss every ~40 samples leaves no whole pair of 1 s clusters)
    assert np.all(col['ok_fraction_z'] == 1.0) and np.all(np.isnan(col['adev_1s_z_rad_s']))
    # --keep-outputs: the kept samples only, at their stamps, from a profile's epoch of 1 s
    from rosbags.rosbag2 import Reader

    spec_obj = spec.load(path)
    out = simulate.run_batch(spec_obj, workload.prepare(spec_obj)[0], [2], keep_outputs=True).outputs[2]
    with Reader(tmp_path / 'out' / 'outputs' / 'r0000002') as reader:
        stamps = [t for _, t, _ in reader.messages()]
    assert stamps == [10**9 + round(t * 1e9) for t in out.stamps_s]
    taken = taken_samples(drawn[2])
    assert len(stamps) == taken - round(col['measured_drop_fraction'][2] * taken)
    summary = (tmp_path / 'out' / 'summary.md').read_text()
    assert '## Sensor clock' in summary and '| `measured_clock_error_ppm` | `timing.clock_error_ppm` normal' in summary
    assert '| `measured_stamp_jitter_s` | `timing.stamp_jitter_s` 0.0002 |' in summary


@pytest.mark.parametrize('draws_tree, params, key, says', [
    ({'timing.clock_error_ppm': {'normal': {'mean': 0.0, 'sd': 2000.0}}}, None,
     'draws.timing.clock_error_ppm', 'reaches [-16419.1, 16419.1], outside the range'),
    ({'timing.clock_error_ppm': {'uniform': [-2e4, 0.0]}}, None, 'draws.timing.clock_error_ppm', 'outside the range'),
    ({'timing.stamp_jitter_s': {'normal': {'mean': 1e-4, 'sd': 1e-4, 'truncate_sigma': 3}}}, None,
     'draws.timing.stamp_jitter_s', 'outside the range'),
    ({'timing.stamp_jitter_s': {'uniform': [0.0, 1e-3]}}, None, 'draws.timing.stamp_jitter_s',
     'could not stay strictly increasing'),
    ({'timing.drop_probability': {'uniform': [0.0, 1.0]}}, {'timing.drop_burst_mean': 2.0},
     'draws.timing.drop_probability', 'below 1'),
    ({'timing.drop_probability': {'uniform': [0.1, 0.6]}}, {'timing.drop_burst_mean': 1.0},
     'draws.timing.drop_probability', 'p / (1 - p)'),
    ({'timing.drop_burst_mean': {'uniform': [0.5, 3.0]}}, {'timing.drop_probability': 0.1},
     'draws.timing.drop_burst_mean', '>= 1 sample'),
    ({'timing.stamp_offset_s': {'uniform': [0.0, 0.1], 'per_axis': True}}, None,
     'draws.timing.stamp_offset_s.per_axis', 'one clock'),
])
def test_drawn_values_the_clock_refuses_are_refused_up_front_in_one_line(draws_tree, params, key, says):
    with pytest.raises(spec.ConfigError) as err:
        make(draws_tree, params)
    text = str(err.value)
    assert '\n' not in text and f': {key}: ' in text and says in text, text


def test_a_drawn_clock_within_its_limits_is_accepted():
    s = make({'timing.stamp_jitter_s': {'uniform': [0.0, 7e-4]}, 'timing.drop_probability': {'uniform': [0.0, 0.5]},
              'timing.drop_burst_mean': {'uniform': [1.0, 4.0]}})
    assert s.clocked and len(s.draws) == 3


def test_the_allan_point_averages_the_clusters_the_losses_leave_whole():
    """White error of 0.01 rad/s per sample at 200 Hz for 120 s, 40 isolated samples lost (their values made
    1e3 rad/s, so that reading one would show): adev_1s against 0.01 / sqrt(200) within three times the
    estimate's relative scatter, 1 / sqrt(2 terms / m)."""
    from ringgyro_ros.mc import metrics

    rng = np.random.default_rng(8)
    n = 200 * 120
    est = 0.01 * rng.standard_normal((1, n))
    kept = np.ones((1, n), dtype=bool)
    lost = rng.choice(n, 40, replace=False)
    kept[0, lost] = False
    est[0, lost] = 1e3
    zeros = np.zeros((1, n))
    fig = metrics.compute(np.arange(1, n + 1) / RATE_HZ, est, zeros, zeros.astype(np.int8), np.ones((1, n), bool),
                          zeros, RATE_HZ, kept)
    m = 200
    whole = sum(kept[0, k:k + 2 * m].all() for k in range(0, n - 2 * m + 1))
    assert whole > 0.3 * (n - 2 * m)              # each loss takes 2m starts: (1 - 2m/n)^40 of them are left
    assert fig['adev_1s'][0] == pytest.approx(0.01 / math.sqrt(m), rel=3.0 / math.sqrt(2.0 * whole / m))
    assert fig['ok_fraction'][0] == 1.0 and fig['max_abs_error'][0] < 1.0
