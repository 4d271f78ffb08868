"""ringgyro_analyze allan as a user runs it: simulated, from a ringgyro_sim CSV, refusals."""
import csv
import math
import pathlib
import re
import subprocess

import pytest
from ament_index_python.packages import get_package_prefix

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.sensor import GyroSensor


def tool(name, *args, cwd):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / name
    return subprocess.run([str(exe), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)


def figures(path):
    with open(path / 'allan_figures.csv', newline='') as f:
        return {r['axis']: r for r in csv.DictReader(f)}


def analytic_arw():
    """N of the default ring's thermomechanical + pickoff noise (independent closed forms)."""
    ring = GyroSensor(sensor_config(resolve({}, [('axes', ['z'])]))).designs[0]
    thermal, pickoff = ring.angle_random_walk()
    return math.hypot(thermal, pickoff)


def test_simulated_static_run_gives_the_analytic_arw(tmp_path):
    res = tool('ringgyro_analyze', 'allan', '--duration', '200', '--out', 'a', '--param', 'noise.seed:=4',
               '--param', 'axes:=[z]', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert {p.name for p in (tmp_path / 'a').iterdir()} == {'allan.csv', 'allan_figures.csv', 'allan.png', 'imu.yaml',
                                                            'imu_measured.yaml'}
    z = figures(tmp_path / 'a')['z']
    assert float(z['arw_rad_s_rthz']) == pytest.approx(analytic_arw(), rel=0.15)
    assert float(z['arw_deg_rt_h']) == pytest.approx(math.degrees(float(z['arw_rad_s_rthz'])) * 60, rel=1e-9)
    assert 'N = ' in res.stdout and 'no floor' in res.stdout      # white noise only: no bias floor yet


def test_csv_from_ringgyro_sim(tmp_path):
    res = tool('ringgyro_sim', '--profile', 'const:0', '--duration', '100', '--fidelity', 'envelope',
               '--param', 'axes:=[z]', '--param', 'noise.seed:=9', '--out', 'run.csv', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    res = tool('ringgyro_analyze', 'allan', '--input', 'run.csv', '--out', 'b', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    z = figures(tmp_path / 'b')['z']
    assert float(z['arw_rad_s_rthz']) == pytest.approx(analytic_arw(), rel=0.2)
    assert 'not static' not in res.stderr
    # a recording's model is unknown: only the fit's Kalibr file
    assert (tmp_path / 'b' / 'imu_measured.yaml').is_file() and not (tmp_path / 'b' / 'imu.yaml').exists()


def test_a_moving_input_is_said_to_be_not_static(tmp_path):
    """A record that turns (0.5 rad/s at 0.2 Hz about y) is analysed, with one warning line that names the axis,
    the span of its 1 s means and the criterion."""
    lines = ['t_s,est_rate_x_rad_s,est_rate_y_rad_s']
    for k in range(4000):                       # 20 s at 200 Hz
        t = k / 200.0
        lines.append(f'{t!r},{1e-4 * math.sin(7.0 * k)!r},{0.5 * math.sin(2.0 * math.pi * 0.2 * t)!r}')
    (tmp_path / 'moving.csv').write_text('\n'.join(lines) + '\n')
    res = tool('ringgyro_analyze', 'allan', '--input', 'moving.csv', '--out', 'm', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    warnings = [line for line in res.stderr.splitlines() if 'warning' in line]
    assert len(warnings) == 1 and 'moving.csv is not static' in warnings[0], res.stderr
    span = float(re.search(r'its y rate span ([0-9.e+-]+) rad/s', warnings[0]).group(1))
    # the 1 s mean over [k, k + 1] of A sin(w t) is A sinc(0.2) sin(w (k + 1/2))
    means = [0.5 * math.sin(0.2 * math.pi) / (0.2 * math.pi) * math.sin(2.0 * math.pi * 0.2 * (k + 0.5))
             for k in range(20)]
    assert span == pytest.approx(max(means) - min(means), rel=2e-3)
    assert 'within 0.05 rad/s' in warnings[0]


@pytest.mark.parametrize('args, needle', [
    (['--input', 'missing.csv'], 'cannot read'),
    (['--input', 'bad.csv'], 'not a ringgyro_sim CSV'),
    (['--input', 'gappy.csv'], 'not uniformly spaced'),
    (['--input', 'short.csv'], 'at least 100 samples and 10 s'),
    (['--duration', '1'], 'at least 10 s'),
    (['--param', 'noise.enabled:=false'], 'noise-free'),
])
def test_bad_input_refused_in_one_line_without_output(tmp_path, args, needle):
    (tmp_path / 'bad.csv').write_text('a,b\n1,2\n')
    times = [0.005 * k for k in range(1, 3001)]
    times[1500:] = [t + 0.0525 for t in times[1500:]]               # 10.5 samples: off the 5 ms grid
    (tmp_path / 'gappy.csv').write_text('t_s,est_rate_z_rad_s\n' + ''.join(
        f'{t:.3f},{0.001 * (-1) ** k}\n' for k, t in enumerate(times)))
    (tmp_path / 'short.csv').write_text('t_s,est_rate_z_rad_s\n' + ''.join(
        f'{0.005 * k:.3f},{0.001 * (-1) ** k}\n' for k in range(1, 201)))
    res = tool('ringgyro_analyze', 'allan', '--out', 'o', *args, cwd=tmp_path)
    assert res.returncode == 2
    assert needle in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / 'o').exists() or not any((tmp_path / 'o').iterdir())


ROOT = pathlib.Path(__file__).resolve().parents[2]
BASE_RING = """ring_gyro:
  ros__parameters:
    axes: ["z"]
    ring: {radius_m: 3.0e-3, thickness_m: 100.0e-6, height_m: 100.0e-6, youngs_modulus_pa: 169.0e+9,
           density_kg_m3: 2330.0}
    electrodes: {gap_m: 10.0e-6, area_m2: 5.0e-8}
    drive: {v_dc: 10.0, v_ac: 1.0}
    sense: {pickoff_bias_v: 10.0}
"""


def check_figures(tmp_path, params, arw, bias, floor_s, seed):
    """N (600 s at the configured 200 Hz) and B (floor_s at 10 Hz) measured by ringgyro_analyze
    allan on ``params`` with another seed: within 10 % of the targets (the issue's tolerance)."""
    for name, args in (('n', ['--duration', '600']), ('b', ['--duration', floor_s, '--param', 'output_rate_hz:=10'])):
        res = tool('ringgyro_analyze', 'allan', '--params-file', params, '--param', 'axes:=[z]',
                   '--param', f'noise.seed:={seed}', '--out', name, *args, cwd=tmp_path)
        assert res.returncode == 0, res.stderr
    assert float(figures(tmp_path / 'n')['z']['arw_deg_rt_h']) == pytest.approx(arw, rel=0.1)
    assert float(figures(tmp_path / 'b')['z']['bias_instability_deg_h']) == pytest.approx(bias, rel=0.1)


def test_match_hits_the_targets_checked_by_an_independent_run(tmp_path):
    """match chooses the electronics noise on seed 1; allan runs on another seed measure the
    written file."""
    (tmp_path / 'ring.yaml').write_text(BASE_RING)
    res = tool('ringgyro_analyze', 'match', '--params-file', 'ring.yaml', '--arw', '0.4', '--bias-instability', '12',
               '--output', 'matched.yaml', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    check_figures(tmp_path, 'matched.yaml', 0.4, 12.0, 30000, seed=77)


def test_match_refuses_a_target_below_the_brownian_limit(tmp_path):
    res = tool('ringgyro_analyze', 'match', '--arw', '0.5', '--bias-instability', '10', '--output', 'x.yaml',
               cwd=tmp_path)       # the default small ring: 3.4 deg/sqrt(h) of Brownian noise
    assert res.returncode == 2
    assert 'thermomechanical limit 3.41' in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / 'x.yaml').exists()


@pytest.mark.parametrize('preset, arw, bias, floor_s', [('rate_grade', 0.3, 10.0, 22000),
                                                         ('consumer', 0.8, 20.0, 39000)])
def test_shipped_presets_meet_their_stated_figures(tmp_path, preset, arw, bias, floor_s):
    """The tactical preset needs 48 simulated hours to show its floor (its match run is recorded
    in the file); the other two are measured here on another seed."""
    path = ROOT / 'config' / 'presets' / f'{preset}.yaml'
    assert f'--arw {arw:g} --bias-instability {bias:g}' in path.read_text()
    check_figures(tmp_path, path, arw, bias, floor_s, seed=5)


def test_match_with_a_rate_random_walk_target(tmp_path):
    """--rrw: K is set and verified on the rate random walk process itself (its line rises above the
    floor only after hours); the file carries it."""
    (tmp_path / 'ring.yaml').write_text(BASE_RING)
    res = tool('ringgyro_analyze', 'match', '--params-file', 'ring.yaml', '--arw', '0.4', '--bias-instability', '12',
               '--rrw', '5', '--param', 'output.lowpass_hz:=40', '--output', 'm.yaml', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    from ringgyro_ros import parameters as cfg
    values = cfg.resolve(cfg.load_params_file(tmp_path / 'm.yaml'))
    assert values['noise.rate_random_walk_rad_s2_rthz'] == pytest.approx(5 * math.pi / 180 / 3600 / 60, rel=1e-9)
    assert values['output.lowpass_hz'] == 40.0                  # kept; the 10 Hz verification runs without it


def test_match_refuses_to_write_unverified_numbers(monkeypatch):
    """If the passes run out before the figures are within tolerance, match raises and writes
    nothing (it used to return parameters it had rescaled but never measured)."""
    from ringgyro_ros.analysis import match as match_mod
    from ringgyro_ros.errors import ConfigError
    from ringgyro_ros.parameters import load_params_file

    monkeypatch.setattr(match_mod, 'MAX_ITERATIONS', 1)
    monkeypatch.setattr(match_mod, 'MATCH_TOLERANCE', 1e-9)
    monkeypatch.setattr(match_mod, 'FLOOR_CLUSTERS', 300.0)
    config = sensor_config(resolve(load_params_file(ROOT / 'config' / 'presets' / 'rate_grade.yaml')))
    with pytest.raises(ConfigError, match='did not converge'):
        match_mod.match(config, 0.3, 10.0)


def test_options_of_another_subcommand_are_refused(tmp_path):
    res = tool('ringgyro_analyze', 'allan', '--arw', '5', '--out', 'o', cwd=tmp_path)
    assert res.returncode == 2 and 'belong to the match subcommand' in res.stderr


def test_the_analytic_curve_follows_the_configured_sense_mode(tmp_path, monkeypatch):
    """The default sense mode is force-to-rebalance at 50 Hz: the "analytic (configured noise)" curve follows the
    simulated one down to one 5 ms sample (7.7e-3 rad/s, where the open-loop 3.9 Hz pole would give 1e-3)."""
    from ringgyro_ros.analysis import figures as figures_mod
    from ringgyro_ros.cli import analyze as cli

    seen = {}

    def capture(path, curves, fits, analytic=None, title=''):
        seen.update(curves=curves, analytic=analytic, title=title)

    monkeypatch.setattr(figures_mod, 'allan', capture)
    assert cli.main(['allan', '--duration', '20', '--param', 'axes:=[z]', '--param', 'noise.seed:=3',
                     '--out', str(tmp_path / 'a')]) in (0, None)
    taus, sigma = seen['curves']['z']
    a_taus, a_sigma = seen['analytic']
    assert a_taus[0] == pytest.approx(0.005) and taus[0] == pytest.approx(0.005)
    assert a_sigma[0] == pytest.approx(sigma[0], rel=0.1) and a_sigma[0] > 5e-3
    assert 'force_rebalance (50 Hz)' in seen['title']


KALIBR_KEYS = {'accelerometer_noise_density', 'accelerometer_random_walk', 'gyroscope_noise_density',
               'gyroscope_random_walk', 'rostopic', 'update_rate'}


def test_kalibr_files_of_a_simulated_run_are_its_model_and_its_fit(tmp_path):
    """The files are wired to the run: imu.yaml is kalibr.from_model of the configured rings, imu_measured.yaml
    kalibr.from_allan of this run's fit (the physics of the density: test_kalibr)."""
    import yaml

    from ringgyro_ros.analysis import allan, kalibr
    from ringgyro_ros.cli import analyze as cli

    params = ['--param', 'axes:=[z]', '--param', 'noise.seed:=3', '--param', 'output_rate_hz:=100.0']
    assert cli.main(['allan', '--duration', '20', *params, '--out', str(tmp_path / 'a')]) in (0, None)
    model = yaml.safe_load((tmp_path / 'a' / 'imu.yaml').read_text())
    measured = yaml.safe_load((tmp_path / 'a' / 'imu_measured.yaml').read_text())
    assert set(model) == set(measured) == KALIBR_KEYS
    assert model['rostopic'] == measured['rostopic'] == '/imu/data_raw'
    assert model['update_rate'] == measured['update_rate'] == pytest.approx(100.0)
    config = sensor_config(resolve({}, [('axes', ['z']), ('noise.seed', 3), ('output_rate_hz', 100.0),
                                        ('fidelity', 'envelope')]))
    expected = kalibr.from_model(GyroSensor(config).designs, 100.0, '/imu/data_raw')
    assert model['gyroscope_noise_density'] == expected.gyroscope_noise_density
    assert model['gyroscope_random_walk'] == expected.gyroscope_random_walk
    tau0, data, _ = allan.simulate_static(config, 20.0)
    taus, sig, _ = allan.overlapping_adev(data['z'], tau0)
    fit = kalibr.from_allan({'z': allan.fit_figures(taus, sig, duration_s=20.0)}, 20.0, 100.0, '/imu/data_raw')
    assert measured['gyroscope_noise_density'] == pytest.approx(fit.gyroscope_noise_density, rel=1e-12)
    assert measured['gyroscope_random_walk'] == pytest.approx(fit.gyroscope_random_walk, rel=1e-12)
    assert measured['accelerometer_noise_density'] is None and '# accelerometer_noise_density: not modelled' in \
        (tmp_path / 'a' / 'imu_measured.yaml').read_text()


def test_floor_where_the_slope_steps_over_the_flat_band():
    """White noise meeting a rate random walk on a coarse tau grid (4 per decade): only one point's local slope
    is within 0.15 of 0, yet the curve has its minimum sqrt(2 N K / sqrt 3) at tau = sqrt(3) N / K; the floor
    is read off the parabola through the points about it (allan._floor_vertex), within 1 % of that minimum."""
    import numpy as np

    from ringgyro_ros.analysis import allan as allan_mod

    n, k = 1e-3, 1e-3
    tau = 10.0 ** np.arange(-2.0, 2.0001, 0.25) * 1.07
    sig = np.sqrt(n ** 2 / tau + k ** 2 * tau / 3.0)
    slope = np.gradient(np.log10(sig), np.log10(tau))
    assert (np.abs(slope) < 0.15).sum() == 1                  # the case: no two flat points
    fit = allan_mod.fit_figures(tau, sig)
    assert fit.bias_instability_rad_s * allan_mod.BIAS_INSTABILITY_FACTOR == pytest.approx(
        math.sqrt(2.0 * n * k / math.sqrt(3.0)), rel=0.01)
    assert fit.arw_rad_s_rthz == pytest.approx(n, rel=0.01)
