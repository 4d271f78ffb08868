"""Monte Carlo statistics against independent figures (issue 16), through the task a worker runs.

- **Brownian noise.** With only the thermomechanical noise (pickoff 0, no electronics noise) and a drawn
  damping ratio, each realisation's adev_1s follows the Brownian angle random walk of its own Q
  (docs/model.md section 9): N = (n / A0) sqrt(k_B T c) / (m0 w), written out here from the ring's mass,
  damping, drive amplitude and frequency. Open loop the rate estimate sees it through the sense mode's
  first-order lag, so sigma(1 s) is the Gauss-Markov form N sqrt(1 - (3 - 4 e^-l + e^-2l) / (2 l)),
  l = lambda * 1 s, lambda = c / (2 m0) (3 to 6 % under N here). Under the closed loops (PLL/AGC drive,
  force-to-rebalance) the Brownian force enters where the rate does and passes the 50 Hz loop flat: the
  same N, without the lag's reduction. The drawn Q spans a factor 4, so N spans a factor 8 (A0 grows
  with Q at a fixed drive voltage): a run that ignored the draws would miss by far more than the tolerance.
- **Frequency split.** A drawn split at stiffness axis 22.5 deg (the modes stay matched) gives the
  quadrature Omega_q = (n / 2) 2 pi df sin(2 n theta) = 2 pi df for n = 2 (docs/model.md section 10), read
  with the opposite sign, and no bias (gamma = 0, no noise). Open loop it holds to 1e-4; under
  force-to-rebalance the quadrature channel reads 0.18 % low (the rate channel stays exact).
- **Damping split.** A drawn damping split and axis give the bias Omega_b = (n / 2) d(1/tau) sin(2 n theta_tau)
  (docs/model.md section 10) ring by ring, open loop, within 1 %.
"""
import math
import pathlib

import numpy as np
import pytest

from ringgyro_ros import parameters as cfg
from ringgyro_ros.mc import simulate, spec, workload
from ringgyro_ros.physics.design import design_ring
from ringgyro_ros.physics.noise import BOLTZMANN_J_K

ROOT = pathlib.Path(__file__).resolve().parents[2]
OPEN = {'drive.mode': 'open_loop', 'sense.mode': 'open_loop'}


def run(params, draws_tree, realisations, duration_s, profile='const:0', seed=5):
    tree = {'params': {'fidelity': 'envelope', 'axes': ['z'], **params}, 'realisations': realisations,
            'seed': seed, 'draws': draws_tree, 'workload': {'profile': profile, 'duration_s': duration_s}}
    s = spec.from_tree(tree, ROOT / 'spec.yaml')
    item = workload.prepare(s)[0]
    result = simulate.run_batch(s, item, list(range(realisations)))
    cols = simulate.columns(s)
    return s, [dict(zip(cols, row)) for row in result.rows]


def brownian_n(values):
    """The thermomechanical ARW of the ring the parameters describe [rad/s/sqrt(Hz)], and its lag rate."""
    design = design_ring(cfg.sensor_config(values), 'z')
    c, m0 = design.coeffs.c, design.coeffs.m0
    a0, w = design.point.drive_amplitude_m, design.drive_omega_rad_s
    n = values['ring.mode_number']
    return n / a0 * math.sqrt(BOLTZMANN_J_K * values['temperature.k'] * c) / (m0 * w), c / (2.0 * m0)


def ratios(s, rows, lag: bool):
    out, zetas = [], []
    for row in rows:
        values = {**s.values, 'ring.damping_ratio': row['ring.damping_ratio']}
        n_arw, lam = brownian_n(values)
        expected = n_arw * math.sqrt(1 - (3 - 4 * math.exp(-lam) + math.exp(-2 * lam)) / (2 * lam)) if lag else n_arw
        out.append(row['adev_1s_z_rad_s'] / expected)
        zetas.append(row['ring.damping_ratio'])
    return np.array(out), np.array(zetas)


THERMAL_ONLY = {'noise.pickoff_density_m_rthz': 0.0, 'noise.bias_instability_rad_s': 0.0,
                'noise.rate_random_walk_rad_s2_rthz': 0.0}
ZETA = {'ring.damping_ratio': {'uniform': [0.5e-4, 2.0e-4]}}


def test_brownian_adev_follows_each_realisation_s_own_q_open_loop():
    s, rows = run({**OPEN, **THERMAL_ONLY}, ZETA, realisations=20, duration_s=60.0)
    r, zeta = ratios(s, rows, lag=True)
    adev = np.array([row['adev_1s_z_rad_s'] for row in rows])
    assert adev.max() / adev.min() > 4.0                 # the draws really spread the noise
    # 60 s gives sigma(1 s) to about 8 % per realisation, their median to about 2 %
    assert np.median(r) == pytest.approx(1.0, abs=0.06), r
    assert np.all(np.abs(r - 1.0) < 0.3), r
    assert all(row['ok_fraction_z'] == 1.0 for row in rows)


def test_brownian_adev_under_the_closed_loops_is_the_open_loop_arw():
    s, rows = run(THERMAL_ONLY, ZETA, realisations=8, duration_s=30.0)
    r, _ = ratios(s, rows, lag=False)
    assert np.median(r) == pytest.approx(1.0, abs=0.1), r
    assert np.all(np.abs(r - 1.0) < 0.4), r


@pytest.mark.parametrize('loops, rel', [(OPEN, 1e-4), ({}, 3e-3)])
def test_a_drawn_frequency_split_gives_the_closed_form_quadrature(loops, rel):
    params = {**loops, 'noise.enabled': False, 'model.nonlinear': False, 'imperfection.stiffness_axis_deg': 22.5}
    _, rows = run(params, {'imperfection.frequency_split_hz': {'uniform': [0.0, 0.1]}}, realisations=8,
                  duration_s=2.0)
    for row in rows:
        omega_q = 2.0 / 2.0 * 2.0 * math.pi * row['imperfection.frequency_split_hz'] * math.sin(math.radians(90.0))
        assert row['quadrature_z_rad_s'] == pytest.approx(-omega_q, rel=rel)
        assert abs(row['bias_z_rad_s']) < 1e-5 * omega_q + 1e-12
    assert len({row['quadrature_z_rad_s'] for row in rows}) == 8


def test_a_drawn_damping_split_and_axis_give_the_closed_form_bias():
    """Both damping imperfections drawn (the split per ring, the axis per sensor), open loop, no noise, gamma = 0:
    each ring's bias against Omega_b = (n / 2) d(1/tau) sin(2 n theta_tau) (docs/model.md section 10) within the
    physics test's 1 %, so a run that dropped either draw would miss."""
    params = {**OPEN, 'axes': ['x', 'z'], 'noise.enabled': False, 'model.nonlinear': False}
    _, rows = run(params, {'imperfection.damping_split_per_s': {'uniform': [0.02, 0.1], 'per_axis': True},
                           'imperfection.damping_axis_deg': {'uniform': [5.0, 40.0]}}, realisations=6, duration_s=2.0)
    for row in rows:
        theta = math.radians(row['imperfection.damping_axis_deg'])
        for axis in 'xz':
            omega_b = 2.0 / 2.0 * row[f'imperfection.damping_split_per_s[{axis}]'] * math.sin(2 * 2 * theta)
            assert row[f'bias_{axis}_rad_s'] == pytest.approx(omega_b, rel=0.01), (axis, row)
    assert len({row['imperfection.damping_axis_deg'] for row in rows}) == 6


@pytest.mark.parametrize('sense', ['force_rebalance', 'open_loop'])
def test_a_moving_input_is_scored_against_the_sensor_s_own_response(sense):
    """A noise-free, perfect ring on a 5 Hz sine: read against the true rate its lag (force-to-rebalance's
    ~6 ms, the open loop's 41 ms) would be a scale-factor 'error' of -1 % to -40 % and an rms error of 2-20 %
    of the amplitude (issue 25 B: the EuRoC bags' -11.6 % was this); against an ideal sensor of its own
    response both vanish. The raw figures are recomputed here from the true rate, to show the size of what
    the reference takes out."""
    params = {'noise.enabled': False, 'sense.mode': sense}
    s, rows = run(params, {}, 1, 4.0, profile='sine:0.5:5.0')
    row = rows[0]
    assert abs(row['scale_factor_error_z']) < 2e-3, row
    assert row["rms_error_z_rad_s"] < 1e-3 * 0.5, row
    assert abs(row['bias_z_rad_s']) < 1e-4, row
    item = workload.prepare(s)[0]
    res = simulate.run_batch(s, item, [0], keep_outputs=True)
    out = res.outputs[0]
    ok = out.status[0] == 0
    raw = out.estimated_rad_s[0][ok] - out.true_rad_s[0][ok]
    assert math.sqrt(np.mean(raw ** 2)) > 10 * row['rms_error_z_rad_s']
