"""The sensor's response to rate (ringgyro_analyze bode, linearity) against the open-loop model."""
import csv
import math
import pathlib
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

from conftest import OPEN_LOOP
from ringgyro_ros.analysis import response
from ringgyro_ros.parameters import resolve, sensor_config


@pytest.mark.parametrize('fidelity, db, deg', [('envelope', 0.01, 0.05), ('carrier', 0.15, 0.5)])
def test_open_loop_frequency_response_is_the_analytic_one(fidelity, db, deg):
    """H = lambda / (lambda + j w) times the decimator's sinc(f T) e^{-j w T / 2}, from 1 to 60 Hz.
    Measured: the envelope within 4e-5 dB and 2e-4 deg, the carrier within 0.1 dB and 0.3 deg."""
    config = sensor_config(resolve({}, [*OPEN_LOOP, ('fidelity', fidelity)]))
    f = np.array([1.0, 4.0, 20.0, 60.0])
    measured = response.measured_response(config, f, periods=3)
    analytic = response.analytic_response(config, f)
    np.testing.assert_allclose(20 * np.log10(np.abs(measured)), 20 * np.log10(np.abs(analytic)), atol=db)
    np.testing.assert_allclose(np.degrees(np.angle(measured)), np.degrees(np.angle(analytic)), atol=deg)


def test_open_loop_bandwidth_is_the_mechanical_one():
    """The issue: within 10 % of the analytic mechanical bandwidth zeta w0 / (2 pi) = 3.9 Hz."""
    config = sensor_config(resolve({}, [*OPEN_LOOP, ('fidelity', 'envelope')]))
    f = np.logspace(math.log10(1.0), math.log10(10.0), 25)
    bw = response.bandwidth_hz(f, response.measured_response(config, f, periods=3))
    zeta_w0 = 1e-4 * config.ring.omega0_rad_s
    assert response.analytic_bandwidth_hz(config) == pytest.approx(zeta_w0 / (2 * math.pi), rel=1e-3)
    assert bw == pytest.approx(zeta_w0 / (2 * math.pi), rel=0.1)
    assert bw == pytest.approx(zeta_w0 / (2 * math.pi), rel=0.01)             # measured 0.3 %


def test_scale_factor_linearity_to_the_full_range():
    """gamma = 0: linear to 1e-6 up to 300 deg/s; with gamma: the sense motion's own amplitude
    (b = G Omega a, a tenth of a at full scale) shifts the harmonic-balance stiffness, 4e-5 at the
    ends of the range (a finding; under the issue's 0.1 %)."""
    config = sensor_config(resolve({}, [*OPEN_LOOP, ('fidelity', 'envelope'), ('axes', ['z'])]))
    rates = np.array([-5.1, -1.0, 0.3, 2.0, 5.1])
    linear = response.linearity(sensor_config(resolve({}, [*OPEN_LOOP, ('fidelity', 'envelope'),
                                                             ('model.nonlinear', False)])), rates)
    nonlinear = response.linearity(config, rates)
    assert np.max(np.abs(linear)) < 1e-6
    assert np.max(np.abs(nonlinear)) < 1e-3
    assert np.max(np.abs(nonlinear)) > 1e-6                                    # the effect is there


def test_cli_writes_bode_and_linearity(tmp_path):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_analyze'
    for command in ('bode', 'linearity'):
        res = subprocess.run([str(exe), command, '--param', 'fidelity:=envelope', '--out', str(tmp_path / command)],
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        assert (tmp_path / command / f'{command}.png').stat().st_size > 10_000
    with open(tmp_path / 'bode' / 'bode.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    for mode, top_db in (('open_loop', -20.0), ('force_rebalance', -6.0)):
        curve = [r for r in rows if r['sense_mode'] == mode]
        assert len(curve) == 15
        assert float(curve[0]['gain_db']) == pytest.approx(0.0, abs=0.1)
        assert float(curve[-1]['gain_db']) < top_db                # open loop to 60 Hz, FTR to 4 x 50 Hz
    with open(tmp_path / 'linearity' / 'linearity.csv', newline='') as f:
        header = next(csv.reader(f))
    assert 'sf_error_force_rebalance_gamma' in header and 'sf_error_open_loop_linear' in header
