"""The gas pressure around the ring (``pressure.*``, the input quantity ``pressure``) against its closed forms.

zeta(p) = zeta - zeta_gas + zeta_gas p / p_ref (free-molecular gas damping, docs/model.md section 10), so
c(p) = 2 zeta(p) omega0 m0 while the electronics keep the reference ring's design. Open loop with matched
modes the estimate is (b / a) / G with G = -g1 / c_ref and b / a = -g1 Omega / c(p): it reads
Omega zeta / zeta(p), the damping's change and nothing else; force-to-rebalance reads Omega whatever the
damping. The thermomechanical force density 4 k_B T c follows c(p).
"""
import math

import numpy as np
import pytest

from conftest import OPEN_LOOP
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.inputs import BodyInput
from ringgyro_ros.physics.model import RingConfig
from ringgyro_ros.physics.quantities import PRESSURE, STANDARD_ATMOSPHERE_PA
from ringgyro_ros.physics.sensor import GyroSensor

ZETA = RingConfig().damping_ratio      # ring.damping_ratio's default (1e-4): at the reference pressure
SHARE = 0.5 * ZETA             # half of it the gas's


def sensor(fidelity='envelope', over=(), rate=0.0):
    """The open-loop z ring, noise and nonlinearity off, half its damping the gas's, started steady at ``rate``
    [rad/s] (the input continuous from there: the carrier takes a jump at a call's start as a ramp)."""
    values = resolve({}, [*OPEN_LOOP, ('fidelity', fidelity), ('axes', ['z']), ('noise.enabled', False),
                          ('model.nonlinear', False), ('pressure.gas_damping_ratio', SHARE), *over])
    return GyroSensor(sensor_config(values), (0.0, 0.0, rate))


def zeta_at(p_pa):
    return ZETA - SHARE + SHARE * p_pa / STANDARD_ATMOSPHERE_PA


def run(s, t_s, rate, p_pa):
    """Advance to ``t_s`` at ``rate`` [rad/s] about z with the pressure held at ``p_pa`` from now on."""
    t0 = s.t_s
    body = BodyInput.points([t0, t_s], [(0.0, 0.0, rate)] * 2, pressures=[p_pa, p_pa])
    return s.advance_to(t_s, (0.0, 0.0, rate), body=body)[-1].rings[0]


@pytest.mark.parametrize('fidelity', ['carrier', 'envelope'])
def test_the_open_loop_scale_factor_follows_the_gas_damping(fidelity):
    s = sensor(fidelity, rate=1.0)
    at_ref = run(s, 1.0, 1.0, STANDARD_ATMOSPHERE_PA).estimated_rate_rad_s
    half = run(s, 2.5, 1.0, 0.5 * STANDARD_ATMOSPHERE_PA).estimated_rate_rad_s   # 27 sense time constants
    assert at_ref == pytest.approx(1.0, rel=1e-4)
    assert half / at_ref == pytest.approx(ZETA / zeta_at(0.5 * STANDARD_ATMOSPHERE_PA), rel=1e-4)   # 4/3
    ring = s.designs[0]
    share, _ = ring.sense.scale_factor_physics(ring, ring.config.temperature.k)   # what the datasheet predicts
    assert share == pytest.approx(ZETA / zeta_at(0.5 * STANDARD_ATMOSPHERE_PA), rel=1e-12)
    assert ring.coeffs.c == pytest.approx(2 * zeta_at(0.5 * STANDARD_ATMOSPHERE_PA) * ring.omega0_rad_s
                                          * ring.coeffs.m0, rel=1e-9)
    assert ring.design_coeffs.c == pytest.approx(2 * ZETA * ring.omega0_rad_s * ring.design_coeffs.m0, rel=1e-9)


def test_force_to_rebalance_reads_the_rate_whatever_the_pressure():
    s = sensor(over=[('drive.mode', 'pll_agc'), ('sense.mode', 'force_rebalance')], rate=2.0)
    run(s, 0.5, 2.0, STANDARD_ATMOSPHERE_PA)
    r = run(s, 1.5, 2.0, 0.01 * STANDARD_ATMOSPHERE_PA)        # nearly a vacuum: half the damping gone
    assert r.estimated_rate_rad_s == pytest.approx(2.0, rel=1e-5)
    assert s.designs[0].coeffs.decay_rate_per_s == pytest.approx(
        zeta_at(0.01 * STANDARD_ATMOSPHERE_PA) * s.designs[0].omega0_rad_s, rel=1e-6)


def test_the_rings_follow_a_pressure_ramp_within_the_retune_threshold():
    """A ramp from 1 atm to 0.2 atm over 2 s in 0.1 s calls: the rings move to a design at each piece's start
    where the pressure moved past the threshold, so at a call's end the design is within two thresholds of the
    input (one of the pieces' cut, one of the retune's), and the damping is the closed form's at it."""
    s = sensor()
    p0, p1 = STANDARD_ATMOSPHERE_PA, 0.2 * STANDARD_ATMOSPHERE_PA
    for k in range(1, 21):
        t0, t1 = (k - 1) * 0.1, k * 0.1
        pa, pb = p0 + (p1 - p0) * t0 / 2.0, p0 + (p1 - p0) * t1 / 2.0
        s.advance_to(t1, (0.0, 0.0, 0.0), body=BodyInput.points([t0, t1], [(0.0, 0.0, 0.0)] * 2, pressures=[pa, pb]))
        designed = s.designs[0].config.pressure.pa
        assert abs(designed - pb) <= 2.0 * PRESSURE.retune_threshold(designed)
        zeta = s.designs[0].coeffs.decay_rate_per_s / s.designs[0].omega0_rad_s
        assert zeta == pytest.approx(zeta_at(designed), rel=1e-9)
    assert s.conditions[0]['pressures'] == pytest.approx(p1)


def test_the_brownian_floor_follows_the_damping():
    """The thermal ARW, sqrt(4 k_B T c) over the Coriolis force per rad/s, scales as sqrt(c) at a held drive
    amplitude: at a tenth of an atmosphere it is sqrt(zeta(p) / zeta) of the reference's (the AGC's set point
    given, else the open drive's amplitude grows as 1 / c too)."""
    held = [('axes', ['z']), ('pressure.gas_damping_ratio', SHARE), ('drive.amplitude_m', 5e-8)]
    ref = sensor_config(resolve({}, held))
    low = sensor_config(resolve({}, [*held, ('pressure.pa', 0.1 * STANDARD_ATMOSPHERE_PA)]))
    from ringgyro_ros.physics.design import design_ring

    arw_ref, _ = design_ring(ref, 'z').angle_random_walk()
    arw_low, _ = design_ring(low, 'z').angle_random_walk()
    assert arw_low / arw_ref == pytest.approx(math.sqrt(zeta_at(0.1 * STANDARD_ATMOSPHERE_PA) / ZETA), rel=1e-6)


def test_no_gas_share_means_the_pressure_changes_nothing():
    a = sensor(over=[('pressure.gas_damping_ratio', 0.0)])
    b = sensor(over=[('pressure.gas_damping_ratio', 0.0)])
    ra = run(a, 0.5, 1.0, STANDARD_ATMOSPHERE_PA)
    rb = run(b, 0.5, 1.0, 1.0)
    assert ra.estimated_rate_rad_s == rb.estimated_rate_rad_s


def test_a_gas_share_above_the_damping_is_refused_and_pressures_are_checked():
    for share in (2 * ZETA, ZETA):                  # all of it the gas's: no damping in a vacuum
        with pytest.raises(ConfigError, match=f'gas_damping_ratio = {share:g} is not below ring.damping_ratio'):
            sensor_config(resolve({}, [('pressure.gas_damping_ratio', share)]))
    # a damping split the ring takes at 1 atm but not in a vacuum, where half its damping is gone (1/tau 24.4 /s
    # at the defaults, 12.2 /s without the gas): refused, as a pressure input may take it there
    split = [('imperfection.damping_split_per_s', 30.0), ('imperfection.damping_axis_deg', 22.5)]
    sensor_config(resolve({}, split))
    with pytest.raises(ConfigError, match='in a vacuum'):
        sensor_config(resolve({}, [*split, ('pressure.gas_damping_ratio', SHARE)]))
    with pytest.raises(ConfigError, match='pressure.pa'):
        resolve({}, [('pressure.pa', -1.0)])
    for bad in (-1.0, math.nan, 2e6):
        assert not PRESSURE.accepts([bad])
    assert PRESSURE.accepts([0.0]) and PRESSURE.refused == 'non-finite pressure or outside [0, 1e+06] Pa'
    np.testing.assert_equal(PRESSURE.rest, (STANDARD_ATMOSPHERE_PA,))


def test_a_csv_profile_column_pressure_pa_is_the_pressure(tmp_path):
    """``t,wx,wy,wz,pressure_pa``: 1 rad/s about z, one atmosphere then half from 1 s (linear between the rows,
    a 1 ms step): open loop the rate reads 1, then 4/3 (the closed form above); columns in another order are
    refused with the allowed ones, a negative pressure with its line."""
    from ringgyro_ros.errors import ProfileError
    from ringgyro_ros.formats.csv_profiles import load_csv_profile

    path = tmp_path / 'p.csv'
    path.write_text('t,wx,wy,wz,pressure_pa\n0,0,0,1,101325\n1.0,0,0,1,101325\n1.001,0,0,1,50662.5\n3,0,0,1,50662.5\n')
    profile = load_csv_profile(path)
    s = sensor(rate=1.0)
    times, blocks = s.advance_blocks(3.0, (0.0, 0.0, 1.0), None, profile.at)
    est = blocks[0].estimated_rate_rad_s
    np.testing.assert_allclose(est[(times > 0.5) & (times < 1.0)], 1.0, rtol=1e-4)
    np.testing.assert_allclose(est[times > 2.0], ZETA / zeta_at(0.5 * STANDARD_ATMOSPHERE_PA), rtol=1e-4)
    assert s.designs[0].config.pressure.pa == pytest.approx(50662.5)
    both = tmp_path / 'both.csv'
    both.write_text('t,wx,wy,wz,ax,ay,az,temperature_k,pressure_pa\n0,0,0,1,0,0,9.8,300,101325\n1,0,0,1,0,0,9.8,300,1e5\n')
    assert load_csv_profile(both).at.ambient_keys == ('temps', 'pressures')
    swapped = tmp_path / 'swapped.csv'
    swapped.write_text('t,wx,wy,wz,pressure_pa,temperature_k\n0,0,0,1,101325,300\n')
    with pytest.raises(ProfileError, match='t,wx,wy,wz,temperature_k,pressure_pa'):
        load_csv_profile(swapped)
    bad = tmp_path / 'bad.csv'
    bad.write_text('t,wx,wy,wz,pressure_pa\n0,0,0,1,101325\n1,0,0,1,-5\n')
    with pytest.raises(ProfileError, match=r'bad.csv:3: a pressure of -5 Pa is outside \[0, 1e\+06\] Pa \(the column '
                                           r'pressure_pa is in pascals\)'):
        load_csv_profile(bad)


def test_each_ring_of_a_batch_keeps_its_own_pressure_through_a_redesign():
    """A batch of two rings at 1 and 1/2 atm (pressure.pa per ring, as a Monte Carlo draws it): a temperature
    step moves both to new designs, each in its own gas; a pressure input then sets both."""
    from ringgyro_ros.physics.batch import RingBatch

    configs = [sensor_config(resolve({}, [*OPEN_LOOP, ('axes', ['z']), ('noise.enabled', False),
                                          ('pressure.gas_damping_ratio', SHARE), ('temperature.time_constant_s', 0.0),
                                          ('pressure.pa', p)])).for_axis('z')
               for p in (STANDARD_ATMOSPHERE_PA, 0.5 * STANDARD_ATMOSPHERE_PA)]
    batch = RingBatch(configs, ['z', 'z'], [1, 2])
    batch.advance_blocks(0.1, (0.0, 0.0, 0.0), temperature_k=301.0)
    for design, p in zip(batch.designs, (STANDARD_ATMOSPHERE_PA, 0.5 * STANDARD_ATMOSPHERE_PA)):
        assert design.config.temperature.k == pytest.approx(301.0, abs=0.011)    # (within TEMPERATURE_STEP_K)
        assert design.config.pressure.pa == p
    batch.advance_blocks(0.2, (0.0, 0.0, 0.0), body=BodyInput.points([0.1, 0.2], [(0.0, 0.0, 0.0)] * 2,
                                                                      pressures=[2e4, 2e4]))
    assert [d.config.pressure.pa for d in batch.designs] == [2e4, 2e4]
