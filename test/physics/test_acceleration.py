"""Acceleration against its derivation (docs/model.md section 13, issue 15).

A specific force f moves the ring on its support by d = -f m / k_t (quasi-static); electrode j at theta_j
then sees the gap g_j = d0 - d . (cos theta_j, sin theta_j) (plus the centre offset's share). With the
time-mean electrode weight w_j = eps0 a_j (V_dc^2 + V_ac^2 / 2) / 2, each electrode adds to the modal
stiffness K_AA += -2 w_j cos^2(n theta_j) / g_j^3 (+ kappa w_j / g_j^2, 0 here: gamma = 0), and to K_BB
the same with sin^2. From these closed forms, summed over the eight physical electrodes:

- the drive loop's frequency follows the drive mode: Delta f = (sqrt((k + K_AA(d)) / m0) - sqrt((k + K_AA(0))
  / m0)) / 2 pi;
- open loop, a stiffness coupling K_BA (a frequency split at 22.5 deg) appears as quadrature at matched
  modes and as bias once the sense mode is detuned by Delta = K_BB(d) - K_BB(0): the estimate with the
  design's G = -g1 / c is Omega = K_BA c Delta / (g1 (Delta^2 + w^2 c^2)); a centre offset along the pickoff
  axis makes Delta linear in f (the g-sensitivity), otherwise it is quadratic;
- force-to-rebalance reads the rate through the forcers' gain, so its scale factor is
  kf_design / kf(d) = (2 / g^2) / (1 / (g - D)^2 + 1 / (g + D)^2) for D along the forcer axis (45 deg), and
  under vibration the mean of kf: the rectification grows as the amplitude squared.
"""
import math

import numpy as np
import pytest

from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.model import EPSILON0_F_M, ModalCoefficients, push_pull_layout
from ringgyro_ros.physics.quantities import STANDARD_GRAVITY_M_S2
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor

GAP, AREA, V_DC, V_AC, V_BIAS = 5e-6, 4.5e-9, 5.0, 0.1, 5.0
SOFT = 2.0
"""A soft support [N/m] (2.2 kHz) for these tests: 50 m/s^2 moves the ring by 5 % of the gap."""
DIAGONAL = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])


def config(*over, axes=('z',)):
    return sensor_config(resolve({}, [('fidelity', 'envelope'), ('axes', list(axes)), ('noise.enabled', False),
                                      ('model.nonlinear', False), ('ring.translation_stiffness_n_m', SOFT), *over]))


def compliance_s2(cfg):
    return cfg.ring.mass_kg / cfg.ring.translation_stiffness_n_m


def electrode_stiffness(d_xy, mode, v_ac=V_AC, areas=None):
    """K_AA (mode 0) or K_BB (mode 1) of the eight electrodes at in-plane translation d_xy [m] [N/m]."""
    total = 0.0
    for j, e in enumerate(push_pull_layout(GAP, AREA, V_DC, v_ac, V_BIAS)):
        area = AREA if areas is None else areas[j]
        w = 0.5 * EPSILON0_F_M * area * (e.v_dc_v ** 2 + 0.5 * e.v_ac_v ** 2)
        g = GAP - (d_xy[0] * math.cos(e.angle_rad) + d_xy[1] * math.sin(e.angle_rad))
        shape = math.cos(2 * e.angle_rad) if mode == 0 else math.sin(2 * e.angle_rad)
        total += -2.0 * w * shape ** 2 / g ** 3
    return total


def settled(sensor, t_end, omega=(0.0, 0.0, 0.0), force=None, window=0.2):
    """Mean estimate and drive frequency of ring 0 over the last ``window`` s before t_end."""
    samples = sensor.advance_to(t_end, omega, force_m_s2=force)
    last = [s.rings[0] for s in samples if s.t_s > t_end - window]
    assert all(r.status == Status.OK for r in last)
    return (float(np.mean([r.estimated_rate_rad_s for r in last])),
            float(np.mean([r.drive_frequency_hz for r in last])))


def test_an_ideal_triad_in_one_g_sags_and_reads_what_it_did():
    """Gravity (0, 0, +g), the default support (200 N/m): the x and y rings, whose planes hold z, sag by
    g m / k_t = 0.51 nm toward -z, their smallest gap shrinks by that, and no rate output moves by more
    than 1e-7 rad/s (the push-pull pairs cancel it to first order)."""
    base = [('fidelity', 'envelope'), ('noise.enabled', False)]
    rigid = GyroSensor(sensor_config(resolve({}, [*base, ('ring.translation_stiffness_n_m', 0.0)])))
    sag = GyroSensor(sensor_config(resolve({}, base)))
    a = rigid.advance_to(0.3, (0.1, -0.2, 0.3))[-1]
    b = sag.advance_to(0.3, (0.1, -0.2, 0.3))[-1]
    ring = sag.designs[0].config.ring
    expected_sag = STANDARD_GRAVITY_M_S2 * ring.mass_kg / ring.translation_stiffness_n_m
    assert expected_sag == pytest.approx(5.1e-10, rel=0.02)
    for k, axis in enumerate('xyz'):
        assert b.rings[k].estimated_rate_rad_s == pytest.approx(a.rings[k].estimated_rate_rad_s, abs=1e-7)
        shrink = a.rings[k].min_gap_m - b.rings[k].min_gap_m
        assert shrink == pytest.approx(expected_sag if axis != 'z' else 0.0, rel=1e-3, abs=1e-15), axis


@pytest.mark.parametrize('force', [30.0, 60.0])
def test_the_drive_loop_follows_the_drive_mode_the_translation_detunes(force):
    """PLL/AGC, in-plane force along 45 deg: the drive frequency moves as sqrt((k + K_AA(d)) / m0)."""
    cfg = config(('sense.mode', 'open_loop'))
    coeffs = ModalCoefficients.from_ring(cfg.ring)
    d = -compliance_s2(cfg) * force * DIAGONAL[:2]
    kaa0, kaa = electrode_stiffness((0.0, 0.0), 0), electrode_stiffness(d, 0)
    expected_hz = (math.sqrt((coeffs.k + kaa) / coeffs.m0) - math.sqrt((coeffs.k + kaa0) / coeffs.m0)) / (2 * math.pi)
    still = GyroSensor(cfg)
    pushed = GyroSensor(cfg)
    pushed.advance_to(0.05, (0.0, 0.0, 0.0), force_m_s2=force * DIAGONAL)
    _, f0 = settled(still, 1.5)
    _, f1 = settled(pushed, 1.5, force=force * DIAGONAL)
    assert abs(expected_hz) > 1e-3                       # 6 mHz and 23 mHz of a 39 kHz drive
    assert f1 - f0 == pytest.approx(expected_hz, rel=2e-3)     # measured 2e-4


def _open_loop_bias(force, offset_m):
    """Open loop, a 0.05 Hz split at 22.5 deg (quadrature 0.314 rad/s), the centre offset along 45 deg:
    (measured settled bias, the closed form) at a force along 45 deg."""
    cfg = config(('drive.mode', 'open_loop'), ('sense.mode', 'open_loop'), ('imperfection.frequency_split_hz', 0.05),
                 ('imperfection.stiffness_axis_deg', 22.5), ('imperfection.center_offset_m', offset_m),
                 ('imperfection.center_offset_axis_deg', 45.0))
    coeffs = ModalCoefficients.from_ring(cfg.ring)
    d = offset_m * DIAGONAL[:2] - compliance_s2(cfg) * force * DIAGONAL[:2]
    sensor = GyroSensor(cfg, (0.0, 0.0, 0.0))
    w = sensor.designs[0].drive_omega_rad_s
    k_ba = 0.5 * (2.0 * coeffs.m0 * cfg.ring.omega0_rad_s * 2 * math.pi * 0.05) * math.sin(math.radians(4 * 22.5))
    delta = electrode_stiffness(d, 1) - electrode_stiffness((0.0, 0.0), 1)
    expected = k_ba * coeffs.c * delta / (coeffs.g1 * (delta ** 2 + (w * coeffs.c) ** 2))
    sensor.advance_to(0.05, (0.0, 0.0, 0.0), force_m_s2=force * DIAGONAL)
    est, _ = settled(sensor, 1.2, force=force * DIAGONAL)
    return est, expected


def test_a_constant_force_gives_the_derived_bias_linear_with_a_gap_tolerance():
    offset = 0.5e-6                                      # 10 % of the gap
    results = {f: _open_loop_bias(f, offset) for f in (-4.0, 0.0, 4.0)}
    for f, (est, expected) in results.items():
        assert est == pytest.approx(expected, rel=1e-3), f     # measured 1e-5
    slope = (results[4.0][0] - results[-4.0][0]) / 8.0
    expected_slope = (results[4.0][1] - results[-4.0][1]) / 8.0
    assert abs(slope) > 1e-5                               # rad/s per m/s^2: about 0.01 deg/s per g
    assert slope == pytest.approx(expected_slope, rel=1e-3)


def test_without_a_tolerance_the_bias_is_quadratic_in_force():
    (e_minus, _), (e_plus, x_plus) = _open_loop_bias(-20.0, 0.0), _open_loop_bias(20.0, 0.0)
    assert e_minus == pytest.approx(e_plus, rel=1e-3, abs=1e-9)        # even in f
    assert e_plus == pytest.approx(x_plus, rel=1e-3)
    assert abs(e_plus) > 1e-6


def _ftr_scale_factor(force=None, vibration=(), fidelity='envelope'):
    cfg = config(*vibration, ('fidelity', fidelity))
    sensor = GyroSensor(cfg, (0.0, 0.0, 1.0), )
    if force is not None:
        sensor.advance_to(0.02, (0.0, 0.0, 1.0), force_m_s2=force)
    est, _ = settled(sensor, 0.6, (0.0, 0.0, 1.0), force=force)
    return est, cfg


def _forcer_gain(d):
    """kf(d) / kf(0) of the forcer pair at 45 and 225 deg, translation D along 45 deg (signed)."""
    return 0.5 * GAP ** 2 * (1.0 / (GAP - d) ** 2 + 1.0 / (GAP + d) ** 2)


def test_force_to_rebalance_scale_factor_follows_the_forcer_gap():
    ideal, cfg = _ftr_scale_factor()
    pushed, _ = _ftr_scale_factor(50.0 * DIAGONAL)
    d = compliance_s2(cfg) * 50.0
    assert ideal == pytest.approx(1.0, abs=1e-5)
    assert pushed / ideal == pytest.approx(1.0 / _forcer_gain(d), rel=2e-4)
    assert 1.0 - pushed / ideal > 5e-3


@pytest.mark.parametrize('frequency_hz, fidelity', [(120.0, 'envelope'), (400.0, 'envelope'), (400.0, 'carrier')])
def test_vibration_rectifies_as_the_amplitude_squared(frequency_hz, fidelity):
    """A sine along 45 deg: the loop sees the mean forcer gain, 1 / <kf(D sin)>; with D small against the gap
    the change is -3 <D^2> / g^2, four times as large at twice the amplitude."""
    ideal, cfg = _ftr_scale_factor(fidelity=fidelity)
    changes, predicted = [], []
    for amplitude in (20.0, 40.0):
        amp = list(amplitude * DIAGONAL)
        est, _ = _ftr_scale_factor(vibration=[('vibration.sine_hz', [frequency_hz]),
                                              ('vibration.sine_amplitude_m_s2', amp)], fidelity=fidelity)
        changes.append(est / ideal - 1.0)
        d = compliance_s2(cfg) * amplitude * np.sin(np.linspace(0.0, 2 * np.pi, 4001)[:-1])
        predicted.append(1.0 / np.mean(_forcer_gain(d)) - 1.0)
    assert changes[1] / changes[0] == pytest.approx(4.0, rel=0.03)
    np.testing.assert_allclose(changes, predicted, rtol=0.03)
    assert changes[1] < -1e-3


def test_parametric_g_and_g2_coefficients_add_exactly():
    """IEEE 1431's layer: bias_i = sum_j G_ij <f_j> + G2_ij <f_j^2>, over each sample's interval (here a
    force ramp and a sine vibration: <f^2> holds the sine's A^2 / 2)."""
    g = [0.0] * 9
    g2 = [0.0] * 9
    g[8], g[6] = 1e-4, -2e-4        # the z ring: per f_z and per f_x
    g2[8] = 1e-6
    over = [('ring.translation_stiffness_n_m', 0.0), ('acceleration.g_sensitivity_rad_s_per_m_s2', g),
            ('acceleration.g2_sensitivity_rad_s_per_m2_s4', g2)]
    plain = GyroSensor(config(('ring.translation_stiffness_n_m', 0.0)))
    layered = GyroSensor(config(*over, ('vibration.sine_hz', [50.0]),
                                ('vibration.sine_amplitude_m_s2', [0.0, 0.0, 3.0])))
    plain_vib = GyroSensor(config(('ring.translation_stiffness_n_m', 0.0), ('vibration.sine_hz', [50.0]),
                                  ('vibration.sine_amplitude_m_s2', [0.0, 0.0, 3.0])))
    f_end = np.array([5.0, 0.0, STANDARD_GRAVITY_M_S2])
    for s in (plain, layered, plain_vib):
        s.advance_to(0.2, (0.0, 0.0, 0.0))
    a = layered.advance_to(0.6, (0.0, 0.0, 0.0), force_m_s2=f_end)
    b = plain_vib.advance_to(0.6, (0.0, 0.0, 0.0), force_m_s2=f_end)
    t = np.array([s.t_s for s in a])
    diff = np.array([x.rings[0].estimated_rate_rad_s - y.rings[0].estimated_rate_rad_s for x, y in zip(a, b)])
    # the force runs linearly from (0, 0, g) at 0.2 s to f_end at 0.6 s, the sine on z on top: the exact
    # interval means of that input
    moments = layered.bank.last_input.force_moments(np.concatenate([[0.2], t]))
    expected = moments[0] @ np.array([-2e-4, 0.0, 1e-4]) + moments[1] @ np.array([0.0, 0.0, 1e-6])
    np.testing.assert_allclose(diff, expected, rtol=1e-9, atol=1e-12)
    # and the mean square holds the vibration: g^2 sensitivity is the vibration rectification
    assert np.mean(moments[1][:, 2]) - STANDARD_GRAVITY_M_S2 ** 2 == pytest.approx(4.5, rel=0.02)


@pytest.mark.parametrize('over, reason', [
    ([('vibration.sine_hz', [500.0]), ('vibration.sine_amplitude_m_s2', [1.0, 0.0, 0.0])], 'quasi-statically'),
    ([('vibration.sine_hz', [50.0, 60.0]), ('vibration.sine_amplitude_m_s2', [1.0, 0.0, 0.0])], 'three amplitudes'),
    ([('vibration.random_band_hz', [300.0, 100.0]), ('vibration.random_psd_m2_s4_hz', [1.0, 0.0, 0.0])], 'low < high'),
    ([('imperfection.translation_stiffness_mismatch', 1.5)], 'outside'),
])
def test_bad_acceleration_settings_refused(over, reason):
    with pytest.raises(ConfigError, match=reason):
        config(*over)


def test_a_non_finite_specific_force_is_refused_and_changes_nothing():
    sensor = GyroSensor(config())
    sensor.advance_to(0.1, (0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match='specific force'):
        sensor.advance_to(0.2, (0.0, 0.0, 0.0), force_m_s2=(0.0, float('nan'), 0.0))
    assert sensor.t_s == pytest.approx(0.1)
