"""ringgyro_bag convert/info as a user runs them (installed executable), on bags
written by the tests with rosbags, read back with rosbags' own deserialiser."""
import math
import os
import pathlib
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

from conftest import require

require('rosbags', 'pip install rosbags==0.11.9; scripts/setup installs it')
from bagtools import T0_NS, slow_profile, write_bag  # noqa: E402
from bagtools import read_bag as read  # noqa: E402
from bagtools import stamp_ns as stamp  # noqa: E402

from ringgyro_ros.bag.bagio import typestore  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def bag_cli(*args, cwd):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_bag'
    return subprocess.run([str(exe), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
@pytest.mark.parametrize('kind', ['vector3_stamped', 'twist_stamped', 'imu', 'odometry'])
def test_convert_follows_recorded_profile(tmp_path, kind, storage):
    write_bag(tmp_path / 'in', kind, storage, duration_s=3.0)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--storage', storage,
                  '--params-file', ROOT / 'config' / 'ringgyro.yaml', '--param', 'axes:=["z"]', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = read(tmp_path / 'out')
    imu = data['/imu/data_raw']
    stamps = np.array([stamp(m) for _, m in imu])
    # output rate 200 Hz on the input's own epoch: T0 + k * 5 ms, k = 1 .. floor(2.99 s * 200)
    np.testing.assert_array_equal(stamps, T0_NS + 5_000_000 * np.arange(1, 599))
    assert all(t == s for (t, _), s in zip(imu, stamps))            # bag time = sample time
    t = (stamps - T0_NS) * 1e-9
    est = np.array([m.angular_velocity.z for _, m in imu])
    settled = t > 0.3
    rms = np.sqrt(np.mean((est[settled] - slow_profile(t[settled])) ** 2))
    m = imu[-1][1]
    # the profile is followed to within the sensor's own noise (the covariance it reports: 50 Hz of
    # force-to-rebalance bandwidth passes more of it per sample than the open loop's 3.9 Hz)
    sigma = math.sqrt(m.angular_velocity_covariance[8])
    assert 0.0 < sigma < 0.02
    assert rms < 1.2 * sigma + 1e-3, (rms, sigma)
    assert m.orientation_covariance[0] == -1.0 and m.header.frame_id == 'imu_link'
    if kind == 'imu':
        assert m.linear_acceleration.z == 9.81 and m.linear_acceleration_covariance[0] == 0.01
    else:
        assert m.linear_acceleration_covariance[0] == -1.0
    states = data['/ring_state']
    assert len(states) == len(imu)
    ring = states[-1][1].rings[0]
    assert ring.axis == 'z' and ring.status == 0
    assert ring.drive_amplitude_m == pytest.approx(5.15e-8, rel=0.01)
    assert ring.true_rate_rad_s == pytest.approx(slow_profile(t[-1]), abs=0.01)


def test_convert_with_the_envelope_fidelity(tmp_path):
    write_bag(tmp_path / 'in', 'vector3_stamped', 'sqlite3', duration_s=3.0)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--fidelity', 'envelope',
                  '--param', 'axes:=["z"]', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    imu = read(tmp_path / 'out')['/imu/data_raw']
    t = np.array([(stamp(m) - T0_NS) * 1e-9 for _, m in imu])
    est = np.array([m.angular_velocity.z for _, m in imu])
    settled = t > 0.3
    assert len(imu) == 598
    # REP-145 covariance from the configured noise, as the node publishes it
    variance = imu[-1][1].angular_velocity_covariance[8]
    assert variance > 0.0 and 0.3 < np.std(est[settled] - slow_profile(t[settled])) / np.sqrt(variance) < 3.0
    # the profile is followed to within the sensor's own noise (0.0099 rad/s per sample closed loop,
    # on a fresh seed each run: a fixed 0.01 rad/s bound failed now and then)
    rms = np.sqrt(np.mean((est[settled] - slow_profile(t[settled])) ** 2))
    assert rms < 1.2 * np.sqrt(variance) + 1e-3, (rms, np.sqrt(variance))


def test_convert_in_whole_angle_mode(tmp_path):
    """sense.mode whole_angle through the converter: finite rates following the profile, the pattern angle,
    E and Q in ring_state (the CDR writer's new fields), the pattern turning against the rate."""
    write_bag(tmp_path / 'in', 'vector3_stamped', 'sqlite3', duration_s=2.0)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--fidelity', 'envelope', '--param', 'axes:=["z"]',
                  '--param', 'sense.mode:=whole_angle', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = read(tmp_path / 'out')
    imu = data['/imu/data_raw']
    t = np.array([(stamp(m) - T0_NS) * 1e-9 for _, m in imu])
    est = np.array([m.angular_velocity.z for _, m in imu])
    assert np.all(np.isfinite(est)) and len(imu) > 300
    sigma = math.sqrt(imu[-1][1].angular_velocity_covariance[8])
    settled = t > 0.3
    assert np.sqrt(np.mean((est[settled] - slow_profile(t[settled])) ** 2)) < 1.5 * sigma + 1e-3
    rings = [m.rings[0] for _, m in data['/ring_state']]
    angle = np.array([r.pattern_angle_rad for r in rings])
    assert np.all(np.isfinite(angle)) and all(r.pattern_energy_m2 > 0.0 for r in rings)
    assert all(math.isfinite(r.pattern_quadrature_m2) for r in rings)
    # the pattern turns at -k Omega (k = 1/4): its angle is -k times the integrated rate, to the noise's walk
    integrated = np.cumsum(slow_profile(t)) * (t[1] - t[0])
    assert angle[-1] == pytest.approx(-0.25 * integrated[-1], abs=0.01)


def test_zero_stamps_use_bag_time_and_copy_input(tmp_path):
    write_bag(tmp_path / 'in', zero_stamps=True, duration_s=1.0)
    res = bag_cli('convert', 'in', 'out', '--topic', 'body_rate', '--copy-input', '--param', 'axes:=["z"]',
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = read(tmp_path / 'out')
    assert stamp(data['/imu/data_raw'][0][1]) == T0_NS + 5_000_000
    assert len(data['/body_rate']) == 100


def test_gap_is_handled_and_reported(tmp_path):
    write_bag(tmp_path / 'in', duration_s=4.0, profile=lambda t: 1.0, skip=lambda t: 1.0 <= t < 3.0)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--param', 'axes:=["z"]',
                  '--param', 'noise.enabled:=false', cwd=tmp_path)         # single samples are compared
    assert res.returncode == 0, res.stderr
    assert 'gap' in res.stderr
    imu = read(tmp_path / 'out')['/imu/data_raw']
    t = np.array([(stamp(m) - T0_NS) * 1e-9 for _, m in imu])
    est = np.array([m.angular_velocity.z for _, m in imu])
    assert np.all(np.diff(t) > 0)
    assert abs(est[np.argmin(abs(t - 0.95))] - 1.0) < 0.01      # before the gap
    assert abs(est[np.argmin(abs(t - 2.9))]) < 0.01              # stale -> zero (input.stale_policy)
    assert abs(est[-1] - 1.0) < 0.01                             # recovered


def euroc_accel(t):
    """A specific force [m/s^2] that changes at every instant (x strictly increasing)."""
    return (0.2 * t + 0.05 * np.sin(2 * np.pi * 1.3 * t), 0.3 * np.cos(2 * np.pi * 0.7 * t), 9.81 + 0.1 * t * t)


@pytest.mark.parametrize('interpolation', ['linear', 'hold'])
def test_acceleration_follows_each_sample_by_the_rate_rules(tmp_path, interpolation):
    """issue 17: convert held the last message's linear_acceleration for a whole one-second block
    (29 changes in 30 s of a 200 Hz recording). A 200 Hz Imu recording (EuRoC's rate) converted at
    500 Hz: every sample carries the input's acceleration at its own stamp, interpolated (or held) as
    the rate is, with the covariance passed through."""
    write_bag(tmp_path / 'in', 'imu', duration_s=3.0, rate_hz=200.0, accel=euroc_accel)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--fidelity', 'envelope',
                  '--param', 'axes:=["z"]', '--param', 'output_rate_hz:=500.0',
                  '--param', f'input.interpolation:={interpolation}', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = read(tmp_path / 'out')
    msg_t = np.array([T0_NS + round(k / 200.0 * 1e9) for k in range(600)])       # as write_bag stamps them
    msg_a = np.array([euroc_accel((t - T0_NS) * 1e-9) for t in msg_t])
    imu = data['/imu/data_raw']
    stamps = np.array([stamp(m) for _, m in imu])
    got = np.array([(m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) for _, m in imu])
    assert len(imu) == 1497                                     # 500 Hz over 2.995 s
    if interpolation == 'linear':
        # relative to T0: float64 resolves 1.7e18 ns only to 256 ns
        expected = np.column_stack([np.interp(stamps - T0_NS, msg_t - T0_NS, msg_a[:, k]) for k in range(3)])
        assert len(np.unique(got[:, 0])) == len(imu)          # a new value on every sample
    else:
        expected = msg_a[np.searchsorted(msg_t, stamps, side='right') - 1]
        assert len(np.unique(got[:, 0])) == len(np.unique(np.searchsorted(msg_t, stamps, side='right')))
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-9)
    assert all(m.linear_acceleration_covariance[0] == 0.01 for _, m in imu)


@pytest.mark.parametrize('policy', ['zero', 'hold'])
def test_acceleration_in_a_gap_follows_the_stale_policy(tmp_path, policy):
    """In a gap longer than input.timeout_s the acceleration holds for the timeout, then is held (hold)
    or absent (zero: covariance -1, as without an accelerometer), as the rate falls or holds."""
    write_bag(tmp_path / 'in', 'imu', duration_s=3.0, rate_hz=200.0, accel=euroc_accel,
              skip=lambda t: 1.0 < t < 2.0)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--fidelity', 'envelope',
                  '--param', 'axes:=["z"]', '--param', f'input.stale_policy:={policy}', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    imu = read(tmp_path / 'out')['/imu/data_raw']
    t = np.array([(stamp(m) - T0_NS) * 1e-9 for _, m in imu])
    ax = np.array([m.linear_acceleration.x for _, m in imu])
    cov0 = np.array([m.linear_acceleration_covariance[0] for _, m in imu])
    last = euroc_accel(1.0)[0]                                  # the message before the gap
    held = (t > 1.0) & (t <= 1.5)                               # within input.timeout_s (0.5 s)
    stale = (t > 1.5 + 1e-6) & (t < 2.0)
    assert np.all(ax[held] == last) and np.all(cov0[held] == 0.01)
    if policy == 'hold':
        assert np.all(ax[stale] == last) and np.all(cov0[stale] == 0.01)
    else:
        assert np.all(ax[stale] == 0.0) and np.all(cov0[stale] == -1.0)
    after = t >= 2.0
    np.testing.assert_allclose(ax[after], [euroc_accel(x)[0] for x in t[after]], atol=1e-9)


G_ROW_Z = (2e-3, -1e-3, 5e-4)
"""The z ring's g-sensitivity row [rad/s per m/s^2] (IEEE 1431's parametric layer): its bias is G_ROW_Z . <f>
over each sample's interval, exactly (docs/model.md section 13), so the force the sensor took is read off."""
G_PARAMS = ['--fidelity', 'envelope', '--param', 'axes:=["z"]', '--param', 'noise.enabled:=false',
            '--param', 'acceleration.g_sensitivity_rad_s_per_m_s2:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, '
            + ', '.join(map(repr, G_ROW_Z)) + ']']


def test_an_imu_recordings_linear_acceleration_is_the_specific_force(tmp_path):
    """issue 15: a EuRoC-style Imu recording (200 Hz, the specific force changing at every message) at zero
    rate: the z output is G_z . <f> with <f> the mean of the piecewise-linear force over each 5 ms sample
    interval, here (f(t - 5 ms) + f(t)) / 2, to 1e-12 rad/s; with gravity alone it would be 4.9 mrad/s."""
    write_bag(tmp_path / 'in', 'imu', duration_s=2.0, rate_hz=200.0, accel=euroc_accel, profile=lambda t: 0.0)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', *G_PARAMS, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert 'ringgyro_bag: 400 specific forces in\n' in res.stderr       # (no temperature topic: not named)
    imu = read(tmp_path / 'out')['/imu/data_raw']
    t = np.array([(stamp(m) - T0_NS) * 1e-9 for _, m in imu])
    est = np.array([m.angular_velocity.z for _, m in imu])
    mean_force = 0.5 * (np.array(euroc_accel(t - 0.005)) + np.array(euroc_accel(t)))
    np.testing.assert_allclose(est, np.array(G_ROW_Z) @ mean_force, rtol=0.0, atol=1e-12)


def test_a_temperature_topic_and_an_acceleration_topic_are_the_sensors_ambient_and_force(tmp_path):
    """issue 15: beside a Vector3Stamped rate (zero, 100 Hz), sensor_msgs/Temperature at 10 Hz (25 degC,
    then 35 degC from 1 s: the ambient ramps over the 0.1 s between) and AccelStamped (constant) in the same
    bag. Independent figures: the die's response to that ramp, through its time constant (0.2 s) and the
    bias tempco b, plus G_z . f, to 1e-8 rad/s; and the output's timeline, epoch + k * 5 ms."""
    from bagtools import stamped, write_streams
    from geometry_msgs.msg import AccelStamped, Vector3Stamped
    from sensor_msgs.msg import Temperature

    f = (3.0, -2.0, 8.5)
    tau, b, r = 0.2, 1e-3, 0.1
    rate = [(T0_NS + k * 10_000_000, stamped(Vector3Stamped(), T0_NS + k * 10_000_000)) for k in range(300)]
    temps = [(T0_NS + k * 100_000_000, stamped(Temperature(temperature=25.0 if k < 10 else 35.0),
                                               T0_NS + k * 100_000_000)) for k in range(30)]
    accels = []
    for k in range(150):
        a = stamped(AccelStamped(), T0_NS + k * 20_000_000)
        a.accel.linear.x, a.accel.linear.y, a.accel.linear.z = f
        accels.append((T0_NS + k * 20_000_000, a))
    write_streams(tmp_path / 'in', {'/body_rate': ('geometry_msgs/msg/Vector3Stamped', rate),
                                    '/temp': ('sensor_msgs/msg/Temperature', temps),
                                    '/accel': ('geometry_msgs/msg/AccelStamped', accels)})
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--temperature-topic', 'temp',
                  '--acceleration-topic', '/accel', *G_PARAMS, '--param', 'temperature.k:=298.15',
                  '--param', f'temperature.time_constant_s:={tau}',
                  '--param', 'temperature.modulus_coefficient_per_k:=0.0',
                  '--param', f'temperature.bias_coefficient_rad_s_per_k:={b}', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert 'ringgyro_bag: 150 specific forces and 30 temperatures in\n' in res.stderr
    imu = read(tmp_path / 'out')['/imu/data_raw']
    stamps = np.array([stamp(m) for _, m in imu])
    np.testing.assert_array_equal(stamps, T0_NS + 5_000_000 * np.arange(1, len(imu) + 1))
    assert len(imu) == 598
    t = (stamps - T0_NS) * 1e-9 - 1.0                            # since the first 35 degC
    after = 308.15 - 10.0 * (tau / r) * (1.0 - math.exp(-r / tau)) * np.exp(-t / tau)
    u = np.clip(t + r, 0.0, r)
    during = 298.15 + (10.0 / r) * (u - tau * (1.0 - np.exp(-u / tau)))
    die = np.where(t >= 0.0, after, during)
    est = np.array([m.angular_velocity.z for _, m in imu])
    np.testing.assert_allclose(est, np.dot(G_ROW_Z, f) + b * (die - 300.0), rtol=0.0, atol=1e-8)


def test_a_pressure_topic_sets_the_gas_damping(tmp_path):
    """sensor_msgs/FluidPressure beside the rate (1 rad/s about z, 100 Hz): one atmosphere, then half from 1 s,
    with half the damping the gas's. Open loop the rate reads zeta / zeta(p) (docs/model.md section 10): 1, then
    zeta / (zeta - zeta_gas / 2) = 4/3 once the sense mode settled (its 41-55 ms time constant)."""
    from bagtools import stamped, write_streams
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import FluidPressure

    def body(k):
        m = stamped(Vector3Stamped(), T0_NS + k * 10_000_000)
        m.vector.z = 1.0
        return m

    rate = [(T0_NS + k * 10_000_000, body(k)) for k in range(300)]
    pressures = [(T0_NS + k * 100_000_000, stamped(FluidPressure(fluid_pressure=101325.0 if k < 10 else 50662.5),
                                                   T0_NS + k * 100_000_000)) for k in range(30)]
    write_streams(tmp_path / 'in', {'/body_rate': ('geometry_msgs/msg/Vector3Stamped', rate),
                                    '/p': ('sensor_msgs/msg/FluidPressure', pressures)})
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--pressure-topic', '/p', '--param', 'axes:=[z]',
                  '--param', 'noise.enabled:=false', '--param', 'model.nonlinear:=false',
                  '--param', 'drive.mode:=open_loop', '--param', 'sense.mode:=open_loop',
                  '--param', 'pressure.gas_damping_ratio:=5e-5', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert '30 pressures in' in res.stderr
    imu = read(tmp_path / 'out')['/imu/data_raw']
    t = np.array([(stamp(m) - T0_NS) * 1e-9 for _, m in imu])
    est = np.array([m.angular_velocity.z for _, m in imu])
    np.testing.assert_allclose(est[(t > 0.5) & (t < 0.9)], 1.0, rtol=1e-4)
    np.testing.assert_allclose(est[t > 2.0], 4.0 / 3.0, rtol=1e-4)


def test_unusable_forces_and_temperatures_are_refused_and_counted(tmp_path):
    """Non-finite forces in an Imu recording, temperatures below absolute zero: refused and counted in a
    warning; the conversion goes on (gravity, temperature.k), nothing non-finite written."""
    from bagtools import stamped, write_streams
    from sensor_msgs.msg import Imu, Temperature

    imus = []
    for k in range(100):
        m = stamped(Imu(), T0_NS + k * 10_000_000)
        m.linear_acceleration.z = math.nan if k % 2 else 9.8
        imus.append((T0_NS + k * 10_000_000, m))
    temps = [(T0_NS + k * 100_000_000, stamped(Temperature(temperature=-300.0), T0_NS + k * 100_000_000))
             for k in range(10)]
    write_streams(tmp_path / 'in', {'/imu0': ('sensor_msgs/msg/Imu', imus),
                                    '/temp': ('sensor_msgs/msg/Temperature', temps)})
    res = bag_cli('convert', 'in', 'out', '--topic', '/imu0', '--temperature-topic', '/temp', *G_PARAMS, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert 'warning: refused 50 specific forces' in res.stderr and 'warning: refused 10 temperatures' in res.stderr
    imu = read(tmp_path / 'out')['/imu/data_raw']
    est = np.array([m.angular_velocity.z for _, m in imu])
    assert len(imu) == 198 and np.all(np.isfinite(est))
    np.testing.assert_allclose(est, G_ROW_Z[2] * 9.8, rtol=0.0, atol=1e-12)     # the good forces, held between


def _rate_and_accels(tmp_path, accels, frame=''):
    """A 3 s, 100 Hz zero-rate Vector3Stamped recording beside the AccelStamped ``accels`` [(stamp [ns],
    bag time [ns], (fx, fy, fz))]; every rate message in ``frame``."""
    from bagtools import stamped, write_streams
    from geometry_msgs.msg import AccelStamped, Vector3Stamped

    rate = []
    for k in range(300):
        m = stamped(Vector3Stamped(), T0_NS + k * 10_000_000)
        m.header.frame_id = frame if k % 2 else ''
        rate.append((T0_NS + k * 10_000_000, m))
    msgs = []
    for t_stamp, t_bag, f in accels:
        a = stamped(AccelStamped(), t_stamp)
        a.accel.linear.x, a.accel.linear.y, a.accel.linear.z = f
        msgs.append((t_bag, a))
    write_streams(tmp_path / 'in', {'/body_rate': ('geometry_msgs/msg/Vector3Stamped', rate),
                                    '/accel': ('geometry_msgs/msg/AccelStamped', msgs)})


def test_a_force_stamped_far_in_the_future_is_refused_alone(tmp_path):
    """The node's rule on the recording: one AccelStamped stamped an hour ahead of its recording time is
    refused as from the future (the others, all 5 m/s^2 along z, are kept: not refused as out of order
    behind it), so the output reads G_z . (0, 0, 5) throughout."""
    accels = [(T0_NS + k * 20_000_000 + (3600 * 10**9 if k == 30 else 0), T0_NS + k * 20_000_000, (0.0, 0.0, 5.0))
              for k in range(150)]
    _rate_and_accels(tmp_path, accels)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--acceleration-topic', '/accel', *G_PARAMS,
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert '149 specific forces' in res.stderr and 'refused 1 specific forces' in res.stderr
    est = np.array([m.angular_velocity.z for _, m in read(tmp_path / 'out')['/imu/data_raw']])
    np.testing.assert_allclose(est, G_ROW_Z[2] * 5.0, rtol=0.0, atol=1e-12)


def test_a_force_topic_that_starts_late_leaves_gravity_until_its_first_message(tmp_path):
    """Free fall (f = 0) announced from 1.8 s on: before it the sensor sits in gravity (the input before
    the first message, docs/inputs.md), not in the first message's value carried back over its chunk;
    from 1.8 s on G_z . 0 = 0 (with the 1 ms ramp before the first message inside one 5 ms sample)."""
    accels = [(T0_NS + 1_800_000_000 + k * 20_000_000,) * 2 + ((0.0, 0.0, 0.0),) for k in range(50)]
    _rate_and_accels(tmp_path, accels)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--acceleration-topic', '/accel', *G_PARAMS,
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    imu = read(tmp_path / 'out')['/imu/data_raw']
    t = np.array([stamp(m) - T0_NS for _, m in imu]) * 1e-9
    est = np.array([m.angular_velocity.z for _, m in imu])
    g = 9.80665
    np.testing.assert_allclose(est[t <= 1.795 + 1e-9], G_ROW_Z[2] * g, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(est[t >= 1.805 - 1e-9], 0.0, rtol=0.0, atol=1e-12)
    assert np.count_nonzero((t > 1.795 + 1e-9) & (t < 1.805 - 1e-9)) == 1


def test_rates_of_another_frame_are_refused_and_said(tmp_path):
    """With input.frame_id set, rate messages of another frame are refused and the summary says how many
    (every other one of the 300 carries 'imu_link', the rest none: '' is another frame)."""
    _rate_and_accels(tmp_path, [(T0_NS, T0_NS, (0.0, 0.0, 9.8))], frame='imu_link')
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', *G_PARAMS, '--param', 'input.frame_id:=imu_link',
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert '150 of another frame than input.frame_id' in res.stderr, res.stderr


def test_a_rate_gap_just_over_the_timeout_converts(tmp_path):
    """Two rate messages 0.5005 s apart (the timeout and half a millisecond: a 2 Hz publisher's jitter):
    the conversion runs (its input's times never go back) and the output is finite."""
    write_bag(tmp_path / 'in', duration_s=2.0, skip=lambda t: 0.5 < t < 1.0)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--param', 'input.timeout_s:=0.4995',
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    est = np.array([m.angular_velocity.z for _, m in read(tmp_path / 'out')['/imu/data_raw']])
    assert len(est) > 300 and np.all(np.isfinite(est))


def test_info(tmp_path):
    write_bag(tmp_path / 'in', storage='mcap', duration_s=1.0)
    res = bag_cli('info', 'in', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert 'mcap' in res.stdout and '/body_rate | geometry_msgs/msg/Vector3Stamped | 100 messages' in res.stdout


@pytest.mark.parametrize('storage, option, expected', [('mcap', [], 'mcap'), ('sqlite3', [], 'sqlite3'),
                                                      ('mcap', ['--storage', 'sqlite3'], 'sqlite3')])
def test_the_output_is_written_in_the_inputs_storage_unless_told(tmp_path, storage, option, expected):
    """Without --storage the output bag has the input's storage (an mcap recording gave sqlite3 before)."""
    import yaml

    write_bag(tmp_path / 'in', storage=storage, duration_s=0.5)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--param', 'axes:=["z"]', *option, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    meta = yaml.safe_load((tmp_path / 'out' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == expected
    suffix = {'mcap': '.mcap', 'sqlite3': '.db3'}[expected]
    assert [p.suffix for p in (tmp_path / 'out').iterdir() if p.name != 'metadata.yaml'] == [suffix]
    assert len(read(tmp_path / 'out')['/imu/data_raw']) == 98        # 0.49 s of messages at 200 Hz


@pytest.mark.parametrize('storage, suffix', [('sqlite3', '.db3'), ('mcap', '.mcap')])
def test_truncated_bag_refused_without_output(tmp_path, storage, suffix):
    write_bag(tmp_path / 'in', storage=storage, duration_s=2.0)
    data_file = next((tmp_path / 'in').glob('*' + suffix))
    size = data_file.stat().st_size
    with open(data_file, 'r+b') as f:
        f.truncate(size // 2)
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('ringgyro_bag: error:'), res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['in']     # no OUT, no partial directory


@pytest.mark.parametrize('args, needle', [
    (['convert', 'in', 'out', '--topic', '/missing'], 'not in bag'),
    (['convert', 'nope', 'out', '--topic', '/body_rate'], 'does not exist'),
    (['convert', 'in', 'out', '--topic', '/body_rate', '--param', 'drive.v_dc:=1e4'], 'pull-in'),
    (['convert', 'in', 'out', '--topic', '/body_rate', '--storage', 'tape'], 'invalid choice'),
    (['info', 'nope'], 'does not exist'),
    (['convert', 'in', 'out', '--topic', '/body_rate', '--temperature-topic', '/missing'], 'topic /missing is not in'),
    (['convert', 'in', 'out', '--topic', '/body_rate', '--temperature-topic', '/body_rate'], 'already an input topic'),
    (['convert', 'in', 'out', '--topic', '/body_rate', '--acceleration-topic', '/body_rate'], 'already an input'),
])
def test_bad_input_one_line_no_output(tmp_path, args, needle):
    write_bag(tmp_path / 'in', duration_s=0.5)
    res = bag_cli(*args, cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['in']


def test_unsupported_type_refused(tmp_path):
    from rosbags.rosbag2 import Writer
    ts = typestore()
    with Writer(tmp_path / 'in', version=9) as w:
        c = w.add_connection('/chatter', 'std_msgs/msg/String', typestore=ts)
        w.write(c, T0_NS, ts.serialize_cdr(ts.types['std_msgs/msg/String'](data='hi'), 'std_msgs/msg/String'))
    res = bag_cli('convert', 'in', 'out', '--topic', '/chatter', cwd=tmp_path)
    assert res.returncode == 2 and 'std_msgs/msg/String' in res.stderr
    assert not (tmp_path / 'out').exists()


def test_force_respected(tmp_path):
    write_bag(tmp_path / 'in', duration_s=0.5)
    (tmp_path / 'out').mkdir()
    (tmp_path / 'out' / 'keep.txt').write_text('mine')
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', cwd=tmp_path)
    assert res.returncode == 2 and '--force' in res.stderr
    assert (tmp_path / 'out' / 'keep.txt').read_text() == 'mine'
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--force', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert not (tmp_path / 'out' / 'keep.txt').exists()
    assert len(read(tmp_path / 'out')['/imu/data_raw']) == 98
    assert sorted(p.name for p in tmp_path.iterdir()) == ['in', 'out']
    assert os.access(tmp_path / 'out' / 'metadata.yaml', os.R_OK)


def test_output_onto_the_input_refused_even_with_force(tmp_path):
    write_bag(tmp_path / 'in', duration_s=0.5)
    before = sorted(p.name for p in (tmp_path / 'in').iterdir())
    res = bag_cli('convert', 'in', 'in', '--topic', '/body_rate', '--force', cwd=tmp_path)
    assert res.returncode == 2 and 'input' in res.stderr
    assert sorted(p.name for p in (tmp_path / 'in').iterdir()) == before
    assert len(read(tmp_path / 'in')['/body_rate']) == 50


def test_bag_without_metadata_refused_in_one_line(tmp_path):
    write_bag(tmp_path / 'in', duration_s=0.5)
    (tmp_path / 'in' / 'metadata.yaml').unlink()
    for args in (['convert', 'in', 'out', '--topic', '/body_rate'], ['info', 'in']):
        res = bag_cli(*args, cwd=tmp_path)
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert 'Traceback' not in res.stderr
    assert not (tmp_path / 'out').exists()


def test_copy_input_onto_an_output_topic_refused(tmp_path):
    write_bag(tmp_path / 'in', kind='imu', duration_s=0.5, topic='/imu/data_raw')
    res = bag_cli('convert', 'in', 'out', '--topic', '/imu/data_raw', '--copy-input', cwd=tmp_path)
    assert res.returncode == 2 and 'output topic' in res.stderr
    res = bag_cli('convert', 'in', 'out', '--topic', '/imu/data_raw', cwd=tmp_path)   # without copying: fine
    assert res.returncode == 0, res.stderr


def test_output_storage_files_carry_the_output_name(tmp_path):
    write_bag(tmp_path / 'in', duration_s=0.5)
    assert bag_cli('convert', 'in', 'out', '--topic', '/body_rate', cwd=tmp_path).returncode == 0
    names = sorted(p.name for p in (tmp_path / 'out').iterdir())
    assert 'metadata.yaml' in names and all(not n.startswith('.') for n in names), names


def test_the_sensors_clock_stamps_the_converted_samples_and_loses_some(tmp_path):
    """timing.*: the output's stamps (and bag times) are the input's epoch plus the clock's stamps of the
    true instants (ring_state's sample_time_s): offset and drift by regression within six standard errors,
    the lost samples missing from the grid k / (f (1 + epsilon)) and counted in the summary."""
    write_bag(tmp_path / 'in', 'vector3_stamped', 'sqlite3', duration_s=10.0)
    eps, offset_s = 2000e-6, -0.02
    res = bag_cli('convert', 'in', 'out', '--topic', '/body_rate', '--fidelity', 'envelope', '--param', 'axes:=["z"]',
                  '--param', 'noise.seed:=4', '--param', 'timing.clock_error_ppm:=2000.0',
                  '--param', f'timing.stamp_offset_s:={offset_s}', '--param', 'timing.stamp_jitter_s:=5e-5',
                  '--param', 'timing.drop_probability:=0.1', '--param', 'timing.drop_burst_mean:=1.5', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = read(tmp_path / 'out')
    imu, states = data['/imu/data_raw'], data['/ring_state']
    stamps = np.array([stamp(m) for _, m in imu])
    assert [t for t, _ in imu] == stamps.tolist() == [stamp(m) for _, m in states]
    true = np.array([m.rings[0].sample_time_s for _, m in states])
    (slope, intercept), cov = np.polyfit(true, (stamps - T0_NS) * 1e-9, 1, cov=True)
    assert abs(slope - 1.0 - eps) < 6.0 * math.sqrt(cov[0, 0])
    assert abs(intercept - offset_s) < 6.0 * math.sqrt(cov[1, 1])
    k = np.round(true * 200.0 * (1.0 + eps)).astype(int)
    np.testing.assert_allclose(true, k / (200.0 * (1.0 + eps)), rtol=0.0, atol=1e-12)
    taken = math.floor(9.99 * 200.0 * (1.0 + eps))          # the recording's 9.99 s on the clock's grid
    lost = taken - len(imu)
    assert len(np.setdiff1d(np.arange(1, k.max() + 1), k)) == lost - (taken - k.max())   # (a burst at the end)
    assert 0.05 < lost / taken < 0.15
    assert f'{lost} samples lost by the sensor' in res.stderr
