"""ringgyro_analyze datasheet as a user runs it: a sensor configured with known imperfections, every
measured figure against a value worked out here from the configuration and the closed forms of
docs/model.md (not from the tool's own expected column, which is checked against the same values), the
CSV and markdown formats, and refusals."""
import csv
import math
import pathlib
import re
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from matplotlib import image

from ringgyro_ros.parameters import load_params_file, resolve, sensor_config
from ringgyro_ros.physics.sensor import GyroSensor

G = 9.80665
BOLTZMANN = 1.380649e-23
M = [1.0e-3, 2.0e-3, -1.0e-3,
     1.5e-3, 0.0, 3.0e-3,
     -2.0e-3, 1.0e-3, -5.0e-4]
SF = [1.0e-3, -2.0e-3, 5.0e-4]
TURN_ON = [0.05, 0.1, 0.0]
GS = [1.0e-3, 0.0, 3.0e-4,
      0.0, -2.0e-3, 0.0,
      0.0, 0.0, 5.0e-4]
G2 = [1.0e-5, 0.0, 0.0,
      0.0, 0.0, 2.0e-5,
      0.0, 0.0, 0.0]
BIAS_TC = [2.0e-3, 0.0, -1.0e-3]
SF_TC = [2.0e-4, 0.0, -1.0e-4]
RATE_TC = [1.0e-2, 0.0, 0.0]
B_X = 2.0e-3
K_Y = 1.0e-3
SUPPORT = 2.0
"""A soft support [N/m] (2.2 kHz): 1 g sags the x and y rings by 51 nm, so the forcers' gap shows."""


def floats(values):
    return '[' + ', '.join(f'{v:.6e}' for v in values) + ']'


PARAMS = f"""ring_gyro:
  ros__parameters:
    fidelity: "envelope"
    ring: {{translation_stiffness_n_m: {SUPPORT:.1f}}}
    noise: {{seed: 11, bias_instability_rad_s: {floats([B_X, 0.0, 0.0])},
            rate_random_walk_rad_s2_rthz: {floats([0.0, K_Y, 0.0])}}}
    triad: {{misalignment: {floats(M)}, scale_factor_error: {floats(SF)}, turn_on_bias_rad_s: {floats(TURN_ON)}}}
    acceleration: {{g_sensitivity_rad_s_per_m_s2: {floats(GS)}, g2_sensitivity_rad_s_per_m2_s4: {floats(G2)}}}
    temperature: {{time_constant_s: 2.0, bias_coefficient_rad_s_per_k: {floats(BIAS_TC)},
                  scale_factor_coefficient_per_k: {floats(SF_TC)},
                  bias_rate_coefficient_rad_s_per_k_s: {floats(RATE_TC)}}}
"""
COLUMNS = ['quantity', 'axis', 'measured', 'expected', 'unit', 'sigma']


def analyze(*args, cwd):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_analyze'
    return subprocess.run([str(exe), 'datasheet', *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def read(path):
    with open(path, newline='') as f:
        rows = list(csv.reader(f))
    assert rows[0] == COLUMNS
    table = {}
    for r in rows[1:]:
        assert len(r) == 6, r
        quantity, axis, measured, expected, unit, sigma = r
        table[(quantity, axis)] = (float(measured) if measured else None, float(expected) if expected else None, unit)
        SIGMA[(quantity, axis)] = float(sigma) if sigma else None
    return table


SIGMA = {}
"""(quantity, axis) -> the CSV's 1-sigma of the rows :func:`read` read last (None: none)."""


@pytest.fixture(scope='module')
def sheet(tmp_path_factory):
    d = tmp_path_factory.mktemp('datasheet')
    (d / 'sensor.yaml').write_text(PARAMS)
    res = analyze('--params-file', 'sensor.yaml', '--quick', '--allan-duration', '600', '--starts', '48',
                  '--out', 'out', cwd=d)
    assert res.returncode == 0, res.stderr
    config = sensor_config(resolve(load_params_file(d / 'sensor.yaml')))
    return d / 'out', read(d / 'out' / 'datasheet.csv'), config


def thermal_arw(config):
    """(n / 2 A0) sqrt(4 k_B T / (m0 omega0 Q)) (docs/model.md section 9), with A0 the operating point's."""
    ring = config.ring
    a0 = GyroSensor(config).designs[0].amplitude_set_m
    m0 = ring.density_kg_m3 * ring.thickness_m * math.pi * ring.height_m * ring.radius_m
    q = 0.5 / ring.damping_ratio
    return ring.mode_number / (2 * a0) * math.sqrt(4 * BOLTZMANN * config.temperature.k / (m0 * ring.omega0_rad_s * q))


def forcer_gain(config, d_45):
    """kf(D) / kf(0) of the forcer pair at 45/225 deg for a translation D along 45 deg."""
    g0 = config.electrodes.gap_m
    return 0.5 * g0 ** 2 * (1.0 / (g0 - d_45) ** 2 + 1.0 / (g0 + d_45) ** 2)


PLANES = {'x': ('y', 'z'), 'y': ('z', 'x'), 'z': ('x', 'y')}


def translation_45(config, ring_axis, force):
    """The ring's translation along its plane's 45 deg direction for a specific force (x, y, z) [m]."""
    compliance = config.ring.mass_kg / SUPPORT
    e1, e2 = PLANES[ring_axis]
    f = dict(zip('xyz', force))
    return -compliance * (f[e1] + f[e2]) / math.sqrt(2.0)


def test_csv_and_markdown_formats(sheet):
    out, table, config = sheet
    assert {p.name for p in out.iterdir()} == {'datasheet.md', 'datasheet.csv', 'datasheet_allan.png',
                                              'datasheet_rate_table.png', 'datasheet_temperature.png',
                                              'datasheet_vibration.png', 'datasheet_bandwidth.png', 'imu.yaml',
                                              'imu_measured.yaml'}
    per_axis = ('angle_random_walk', 'bias_instability', 'rate_random_walk', 'turn_on_bias_repeatability', 'bias',
                'scale_factor_error', 'scale_factor_nonlinearity', 'scale_factor_asymmetry', 'bias_tempco',
                'bias_temperature_rate_coefficient', 'scale_factor_tempco', 'bandwidth', 'group_delay')
    matrix = ('g_sensitivity', 'g2_sensitivity', 'vibration_rectification', 'vibration_scale_factor_change')
    for ax in 'xyz':
        for q in per_axis:
            assert (q, ax) in table, (q, ax)
        for j in 'xyz':
            for q in matrix:
                assert (q, ax + j) in table
            if j != ax:
                assert ('cross_axis_sensitivity', ax + j) in table
    timing = ('clock_error', 'stamp_offset', 'stamp_jitter', 'drop_fraction', 'drop_burst_mean')
    assert all((q, 'clock') in table for q in timing)
    assert len(table) == 3 * (len(per_axis) + 3 * len(matrix) + 2) + len(timing)
    md = (out / 'datasheet.md').read_text()
    assert '| quantity | axis | measured | expected | unit |' in md and '## Summary' in md
    # the CSV's 1-sigma is the markdown's, and the summary shows it beside each measured figure
    for line in md.splitlines():
        cells = [c.strip() for c in line.strip('|').split('|')]
        if len(cells) == 8 and (cells[0], cells[1]) in SIGMA:
            sigma = SIGMA[(cells[0], cells[1])]
            assert (cells[6] == '–') == (sigma is None or not math.isfinite(sigma)), line
            if cells[6] != '–':
                assert float(cells[6]) == pytest.approx(sigma, rel=0.06, abs=1e-300), line
    bias = next(line for line in md.splitlines() if line.startswith('| bias | deg/h |'))
    x_sigma = SIGMA[('bias', 'x')] * math.degrees(1.0) * 3600.0
    first = re.match(r'\| bias \| deg/h \| (-?[0-9.e+-]+) ± ([0-9.e+-]+) \((-?[0-9.e+-]+)\) \|', bias)
    assert first, bias
    assert float(first.group(2)) == pytest.approx(x_sigma, rel=0.06)
    assert '--params-file sensor.yaml' in md and 'seed 11' in md
    for png in out.glob('*.png'):
        assert f'({png.name})' in md
        img = image.imread(png)
        ink = (img[..., :3].mean(axis=2) < 0.5).mean()
        assert png.stat().st_size > 10_000 and 0.005 < ink < 0.6, png.name
    # every row of the CSV is in the markdown
    for q, ax in table:
        assert f'| {q} | {ax} | ' in md
    # an expected value is left empty only with a reason: this configuration defines every one but the burst length
    # of a clock that loses nothing
    assert all(v[1] is not None for k, v in table.items() if k != ('drop_burst_mean', 'clock'))
    assert table[('drop_burst_mean', 'clock')] == (None, None, 'samples')


def test_kalibr_files_are_the_configured_model_and_the_static_tests_fit(sheet):
    """Wiring: imu.yaml is kalibr.from_model of the configured rings; imu_measured.yaml's density is the largest
    angle_random_walk the static test measured (kalibr.from_allan takes the largest axis)."""
    import yaml

    from ringgyro_ros.analysis import kalibr

    out, table, config = sheet
    model = yaml.safe_load((out / 'imu.yaml').read_text())
    measured = yaml.safe_load((out / 'imu_measured.yaml').read_text())
    keys = {'accelerometer_noise_density', 'accelerometer_random_walk', 'gyroscope_noise_density',
            'gyroscope_random_walk', 'rostopic', 'update_rate'}
    assert set(model) == set(measured) == keys
    assert model['rostopic'] == measured['rostopic'] == '/imu/data_raw'
    assert model['update_rate'] == measured['update_rate'] == config.output_rate_hz
    expected = kalibr.from_model(GyroSensor(config).designs, config.output_rate_hz, '/imu/data_raw')
    assert model['gyroscope_noise_density'] == pytest.approx(expected.gyroscope_noise_density, rel=1e-12)
    assert model['gyroscope_random_walk'] == pytest.approx(expected.gyroscope_random_walk, rel=1e-12)
    arw = max(table[('angle_random_walk', ax)][0] for ax in 'xyz')
    assert measured['gyroscope_noise_density'] == pytest.approx(arw, rel=1e-12)
    assert measured['gyroscope_random_walk'] > 0.0


TIMING = {'clock_error_ppm': 150.0, 'stamp_offset_s': -4e-3, 'stamp_jitter_s': 2e-4, 'drop_probability': 0.02,
          'drop_burst_mean': 3.0}


def timing_config(seed):
    return sensor_config(resolve({}, [('axes', ['z']), ('noise.seed', seed),
                                      *((f'timing.{k}', v) for k, v in TIMING.items())]))


def test_timing_reads_the_configured_clock():
    """500 s at 200 Hz (1e5 samples): each figure within 4 of its 1-sigma of the configured value, the jitter within
    5 % and the drop fraction and burst length within 10 % (issue 24's tolerances)."""
    from ringgyro_ros.analysis import datasheet

    rows = {r.quantity: r for r in datasheet.timing(timing_config(4), datasheet.Durations(allan_s=500.0)).rows}
    for q, name in (('clock_error', 'clock_error_ppm'), ('stamp_offset', 'stamp_offset_s'),
                    ('stamp_jitter', 'stamp_jitter_s'), ('drop_fraction', 'drop_probability'),
                    ('drop_burst_mean', 'drop_burst_mean')):
        row = rows[q]
        assert row.expected == TIMING[name]
        assert abs(row.measured - TIMING[name]) < 4.0 * row.uncertainty, row
    assert rows['stamp_jitter'].measured == pytest.approx(TIMING['stamp_jitter_s'], rel=0.05)
    assert rows['drop_fraction'].measured == pytest.approx(TIMING['drop_probability'], rel=0.1)
    assert rows['drop_burst_mean'].measured == pytest.approx(TIMING['drop_burst_mean'], rel=0.1)
    # an ideal clock reads as one, and no burst is expected of it
    ideal = {r.quantity: r for r in datasheet.timing(sensor_config(resolve({}, [('axes', ['z'])])),
                                                      datasheet.Durations(allan_s=20.0)).rows}
    assert abs(ideal['clock_error'].measured) < 1e-6 and abs(ideal['stamp_offset'].measured) < 1e-12
    assert ideal['drop_fraction'].measured == 0.0 and ideal['drop_burst_mean'].expected is None


def test_timing_uncertainties_are_the_scatter_over_seeds():
    """The 1-sigma the test reports against the standard deviation of its figures over 32 seeds (a factor 1.5
    either way: about 3 times the chi distribution's spread at 31 degrees of freedom, 13 %)."""
    from ringgyro_ros.analysis import datasheet

    runs = [{r.quantity: r for r in datasheet.timing(timing_config(100 + k), datasheet.Durations(allan_s=60.0)).rows}
            for k in range(32)]
    for q in ('clock_error', 'stamp_offset', 'stamp_jitter', 'drop_fraction', 'drop_burst_mean'):
        scatter = float(np.std([r[q].measured for r in runs], ddof=1))
        sigma = float(np.mean([r[q].uncertainty for r in runs]))
        assert sigma / 1.5 < scatter < 1.5 * sigma, (q, scatter, sigma)


def test_noise_figures(sheet):
    _, table, config = sheet
    n = thermal_arw(config)
    for ax in 'xyz':
        measured, expected, unit = table[('angle_random_walk', ax)]
        assert unit == 'rad/s/sqrt(Hz)'
        assert expected == pytest.approx(n, rel=0.01)            # the pickoff adds 1e-4 in quadrature
        assert measured == pytest.approx(n, rel=0.15)
    measured, expected, _ = table[('bias_instability', 'x')]
    assert expected == pytest.approx(B_X, rel=0.05)             # the Gauss-Markov sum's floor ripples
    assert measured == pytest.approx(B_X, rel=0.25)
    # y: no flicker, white and rate random walk: the slope method's floor is where they meet
    floor = math.sqrt(2.0 * n * K_Y / math.sqrt(3.0)) / math.sqrt(2.0 * math.log(2.0) / math.pi)
    measured, expected, _ = table[('bias_instability', 'y')]
    assert expected == pytest.approx(floor, rel=0.03)
    assert measured == pytest.approx(floor, rel=0.3)
    measured, expected, _ = table[('rate_random_walk', 'y')]
    assert expected == K_Y and measured == pytest.approx(K_Y, rel=0.35)
    assert table[('bias_instability', 'z')][0] is None and table[('rate_random_walk', 'z')][0] is None
    for ax, sigma in zip('xy', TURN_ON):
        measured, expected, _ = table[('turn_on_bias_repeatability', ax)]
        assert expected == pytest.approx(sigma, rel=0.02)       # the in-run noise of a 0.25 s mean adds < 2 %
        assert measured == pytest.approx(sigma, rel=0.3)        # 48 starts: 10 % sampling error


def nonlinear_scale_factor(config):
    """The rebalance's own scale-factor error from the ring's nonlinearity, kappa |a|^2 / (4 gap) (docs/model.md
    section 11), kappa = n gamma / (2 r), gamma = n (1 - 1 / n^2)^2, |a| the drive amplitude the AGC holds."""
    ring = config.ring
    n = ring.mode_number
    kappa = n * n * (1.0 - 1.0 / n ** 2) ** 2 / (2.0 * ring.radius_m)
    a0 = GyroSensor(config).designs[0].amplitude_set_m
    return kappa * a0 ** 2 / (4.0 * config.electrodes.gap_m)


def test_rate_table_against_the_configured_triad(sheet):
    _, table, config = sheet
    own = nonlinear_scale_factor(config)
    assert own == pytest.approx(3.0e-7, rel=0.05)               # the default ring at its 51.5 nm
    for i, ax in enumerate('xyz'):
        m_ii = M[4 * i]
        sag = translation_45(config, ax, (0.0, 0.0, G))
        expected = (1 + SF[i]) * (1 + m_ii) * (1 + own) / forcer_gain(config, sag) - 1
        measured, tool, _ = table[('scale_factor_error', ax)]
        assert tool == pytest.approx(expected, rel=1e-9, abs=1e-12)
        sigma = SIGMA[('scale_factor_error', ax)]
        assert 0.0 < sigma < 2e-6
        assert abs(measured - expected) < max(4.0 * sigma, 2e-7)
        if ax != 'z':
            assert abs(1 / forcer_gain(config, sag) - 1) > 1e-4  # the sag shows
        assert abs(table[('scale_factor_nonlinearity', ax)][0]) < 1e-6
        assert abs(table[('scale_factor_asymmetry', ax)][0]) < 1e-6
        for j, inp in enumerate('xyz'):
            if j == i:
                continue
            measured, tool, _ = table[('cross_axis_sensitivity', ax + inp)]
            assert tool == pytest.approx(M[3 * i + j] / (1 + m_ii), rel=1e-12)
            assert measured == pytest.approx(M[3 * i + j] / (1 + m_ii), abs=1e-8)


def test_tumble_reads_the_ieee_1431_coefficients(sheet):
    _, table, _ = sheet
    for i, ax in enumerate('xyz'):
        for j, inp in enumerate('xyz'):
            measured, expected, _ = table[('g_sensitivity', ax + inp)]
            assert expected == GS[3 * i + j] and measured == pytest.approx(GS[3 * i + j], rel=1e-6, abs=1e-9)
            measured, expected, _ = table[('g2_sensitivity', ax + inp)]
            # the soft support's physics adds 3e-9 at most (force-to-rebalance reads no force at zero rate)
            assert expected == G2[3 * i + j] and measured == pytest.approx(G2[3 * i + j], abs=2e-8)


def test_vibration_rectification_and_the_forcers_mean_gain(sheet):
    _, table, config = sheet
    amplitude, hz = 5 * G, 200.0
    phase = np.linspace(0.0, 2 * np.pi, 4000, endpoint=False)
    for i, ax in enumerate('xyz'):
        for j, inp in enumerate('xyz'):
            measured, expected, _ = table[('vibration_rectification', ax + inp)]
            assert expected == G2[3 * i + j] and measured == pytest.approx(G2[3 * i + j], rel=0.02, abs=5e-8)
            vib = np.zeros((len(phase), 3))
            vib[:, j] = amplitude * np.sin(phase)
            static = translation_45(config, ax, (0.0, 0.0, G))
            moving = np.array([translation_45(config, ax, (v[0], v[1], v[2] + G)) for v in vib])
            # above the 50 Hz loop the rebalance sees the forcers' mean gain
            change = forcer_gain(config, static) / np.mean(forcer_gain(config, moving)) - 1
            measured, tool, _ = table[('vibration_scale_factor_change', ax + inp)]
            assert hz > config.loops.bandwidth_hz
            assert tool == pytest.approx(change, rel=1e-6, abs=1e-15)
            assert measured == pytest.approx(change, rel=0.01, abs=1e-9)
            if inp in PLANES[ax]:
                assert change < -1e-3                           # the ring's plane holds the vibration


def test_temperature_ramp_reads_the_tempcos(sheet):
    _, table, _ = sheet
    for i, ax in enumerate('xyz'):
        for q, configured in (('bias_tempco', BIAS_TC), ('bias_temperature_rate_coefficient', RATE_TC)):
            measured, expected, _ = table[(q, ax)]
            assert expected == configured[i]
            # the ramp's noise: 1.3e-4 rad/s/K and 8e-4 rad/s/(K/s) (1 sigma) in the quick ramp
            tolerance = 5e-4 if q == 'bias_tempco' else 4e-3
            assert measured == pytest.approx(configured[i], abs=tolerance), q
        measured, expected, _ = table[('scale_factor_tempco', ax)]
        assert expected == pytest.approx(SF_TC[i], abs=1e-15)
        assert measured == pytest.approx(SF_TC[i], abs=2e-6)


def test_bandwidth_of_the_rebalance_loop_at_the_output(sheet):
    _, table, _ = sheet
    for ax in 'xyz':
        measured, expected, _ = table[('bandwidth', ax)]
        assert 41.0 < expected < 44.0            # a 50 Hz loop behind the 200 Hz decimator (docs/model.md 11)
        assert measured == pytest.approx(expected, rel=2e-3)
        measured, expected, _ = table[('group_delay', ax)]
        assert measured == pytest.approx(expected, rel=0.01)


def test_open_loop_sensor_against_its_closed_forms(tmp_path):
    """Sense open loop (matched modes): the scale factor follows c_ref / c(T), -(d + a / 2) per kelvin with
    the damping tempco d and the modulus tempco a (docs/model.md section 10); the bandwidth is the sense
    pole's zeta omega0 / 2 pi; the group delay the pole's phase slope plus half an output interval."""
    d_tc = 1e-3
    res = analyze('--quick', '--allan-duration', '20', '--starts', '4', '--param', 'axes:=[z]', '--param',
                  'fidelity:=envelope', '--param', 'sense.mode:=open_loop', '--param',
                  f'temperature.damping_coefficient_per_k:={d_tc}', '--param', 'noise.seed:=5', '--out', 'o',
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    table = read(tmp_path / 'o' / 'datasheet.csv')
    config = sensor_config(resolve({}))
    alpha = config.temperature.modulus_coefficient_per_k
    measured, expected, _ = table[('scale_factor_tempco', 'z')]
    assert measured == pytest.approx(-(d_tc + alpha / 2), rel=0.02)
    assert expected == pytest.approx(-(d_tc + alpha / 2), rel=0.02)
    lam = config.ring.damping_ratio * config.ring.omega0_rad_s
    measured, expected, _ = table[('bandwidth', 'z')]
    assert measured == pytest.approx(lam / (2 * math.pi), rel=0.01)
    # the two lowest frequencies of the sine-response test, as the datasheet states them
    f1, f2 = map(float, re.search(r'\| group_delay \| z \|.*between ([0-9.]+) and ([0-9.]+) Hz',
                                  (tmp_path / 'o' / 'datasheet.md').read_text()).groups())
    w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
    delay = (math.atan(w2 / lam) - math.atan(w1 / lam)) / (w2 - w1) + 0.5 / config.output_rate_hz
    measured, _, _ = table[('group_delay', 'z')]
    assert measured == pytest.approx(delay, rel=0.02)


@pytest.mark.parametrize('args, needle', [
    (['--starts', '2'], 'starts'),
    (['--allan-duration', '5'], 'at least 10 s'),
    (['--average', '0.001'], 'at least 10 samples'),
    (['--vibration-hz', '10000'], 'a fifth of the support frequency'),
    (['--temperature-span', '400'], 'temperature span must be in'),
    (['--param', 'temperature.reference_k:=150.0', '--temperature-span', '160'], 'outside the accepted'),
    (['--param', 'temperature.modulus_coefficient_per_k:=-0.005', '--temperature-span', '190'], 'temperature ramp'),
    (['--input', 'x.csv'], 'belongs to the allan'),
    (['--param', 'bogus:=1'], 'unknown parameter'),
    (['--arw', '1'], 'belong to the match subcommand'),
])
def test_bad_arguments_refused_in_one_line_leaving_nothing(tmp_path, args, needle):
    res = analyze('--quick', '--out', 'o', *args, cwd=tmp_path)
    assert res.returncode == 2
    assert needle in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / 'o').exists()


def test_datasheet_options_belong_to_it(tmp_path):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_analyze'
    for args, needle in ((['allan', '--quick'], 'belong to the datasheet subcommand'),
                         (['bode', '--fidelity', 'envelope'], 'belongs to the allan, datasheet and whole-angle')):
        res = subprocess.run([str(exe), *args, '--out', 'o'], cwd=tmp_path, capture_output=True, text=True)
        assert res.returncode == 2 and needle in res.stderr, res.stderr
        assert not (tmp_path / 'o').exists()


def test_a_failure_midway_leaves_no_partial_datasheet(tmp_path, monkeypatch, capsys):
    """A test that fails after others have run (here the third raises): exit 2, one line, and the
    previous datasheet in the directory untouched."""
    from ringgyro_ros.analysis import datasheet
    from ringgyro_ros.cli import analyze as cli
    from ringgyro_ros.errors import ConfigError

    def broken(config, d, progress=None):
        msg = 'rate table: the z ring reports saturated'
        raise ConfigError(msg)

    tests = list(datasheet.TESTS)
    tests[2] = ('rate_table', broken)
    monkeypatch.setattr(datasheet, 'TESTS', tuple(tests))
    out = tmp_path / 'o'
    out.mkdir()
    (out / 'datasheet.md').write_text('the previous datasheet\n')
    code = cli.main(['datasheet', '--quick', '--allan-duration', '10', '--starts', '3', '--param', 'axes:=[z]',
                     '--param', 'fidelity:=envelope', '--out', str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert 'saturated' in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in out.iterdir()) == ['datasheet.md']
    assert (out / 'datasheet.md').read_text() == 'the previous datasheet\n'


def test_batch_standard_error_of_known_batches():
    from ringgyro_ros.analysis.datasheet import batch_standard_error

    # four batches of three samples with means 1, 2, 3, 6 (a 13th sample left out): std 2.160 / sqrt(4)
    series = np.concatenate([[0.0, 1.0, 2.0], [2.0, 2.0, 2.0], [1.0, 3.0, 5.0], [6.0, 6.0, 6.0], [100.0]])
    means = np.array([1.0, 2.0, 3.0, 6.0])
    assert batch_standard_error(series, 4) == pytest.approx(np.std(means, ddof=1) / 2.0, rel=1e-12)
    assert math.isnan(batch_standard_error([1.0], 4))


def test_scale_factor_uncertainty_holds_the_noise_the_levels_share():
    """The rate table's levels share one seed, so the pickoff noise on the drive amplitude, by which the
    rebalance command is scaled (u = i w_d (g1/m0) r a_measured / k_f), multiplies every level alike: the
    scale factor of a T-window scatters by s_x / (A0 sqrt(T)) and the line keeps no residual of it. With a
    pickoff noise that dominates (1e-12 m/sqrt(Hz): 3.9e-5 at T = 0.25 s), the scatter over seeds and the
    1-sigma the datasheet reports both follow that closed form (the line's standard error alone: 2e-10)."""
    from ringgyro_ros.analysis import datasheet

    pickoff = 1e-12
    d = datasheet.Durations.quick()
    errors, sigmas = [], []
    for seed in range(1, 21):
        config = datasheet.prepared(sensor_config(resolve({
            'axes': ['z'], 'fidelity': 'envelope', 'noise.seed': seed, 'noise.pickoff_density_m_rthz': pickoff})))
        row = next(r for r in datasheet.rate_table(config, d).rows if r.quantity == 'scale_factor_error')
        errors.append(row.measured - row.expected)
        sigmas.append(row.uncertainty)
    a0 = GyroSensor(config).designs[0].amplitude_set_m
    closed = pickoff / (a0 * math.sqrt(d.average_s))
    assert np.std(errors, ddof=1) == pytest.approx(closed, rel=0.4)          # 20 seeds: 16 % sampling error
    assert np.sqrt(np.mean(np.square(sigmas))) == pytest.approx(closed, rel=0.25)
    assert abs(np.mean(errors)) < 3.0 * closed / math.sqrt(len(errors))
