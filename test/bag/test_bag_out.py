"""Bags straight from a profile (ringgyro_sim --bag) and the truth topic of ringgyro_bag convert, run as a
user runs them and read back with rosbags' own deserialiser (independent of the CDR encoders)."""
import csv
import math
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
from test_hostile_inputs import mounts, refused  # noqa: E402, F401  (the tmpfs fixture, the one-line check)

EPOCH_NS = 1_000_000_000          # ringgyro_sim's bag epoch: 1 s (docs/tools.md)
AMP, FREQ_HZ, OFFSET = 0.4, 3.0, 0.1
CLOCK = ['--param', 'timing.stamp_offset_s:=0.0125', '--param', 'noise.seed:=7']


def run(name, *args, cwd):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / name
    return subprocess.run([str(exe), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_a_sim_bag_from_a_csv_profile_with_force_and_temperature_columns_has_the_rate_as_truth(tmp_path):
    """A CSV profile's rows carry the force and temperature after the rate: the truth topic is the rate
    (it stopped with a broadcast error: the rows were written whole)."""
    (tmp_path / 'p.csv').write_text('t,wx,wy,wz,ax,ay,az,temperature_k\n0,0.1,0,0.5,0,0,9.8,300\n'
                                    '1,0.1,0,0.5,0,0,9.8,301\n')
    res = run('ringgyro_sim', '--profile', 'p.csv', '--duration', '1', '--bag', 'b', '--fidelity', 'envelope',
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    truth = read(tmp_path / 'b')['/imu/truth']
    assert len(truth) == 200
    np.testing.assert_array_equal([[m.vector.x, m.vector.y, m.vector.z] for _, m in truth], [[0.1, 0.0, 0.5]] * 200)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_sim_bag_holds_the_csvs_samples_and_the_profile_at_their_true_instants(tmp_path, storage):
    """Same seed: the bag's Imu stamps are the epoch plus the CSV's t_s and its rates the CSV's estimates (to
    the CSV's 9 digits); the truth is OFFSET + AMP sin(2 pi f t) about z at the true instants (RingState's and
    the CSV's sample_time_s), stamped with them, so that the Imu stamps lead the truth stamps by exactly
    timing.stamp_offset_s (to the nanosecond the stamps are rounded to)."""
    res = run('ringgyro_sim', '--profile', f'sine:{AMP}:{FREQ_HZ}:{OFFSET}', '--duration', '1.5',
              '--out', 'a.csv', '--bag', 'b', '--storage', storage, *CLOCK, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    with open(tmp_path / 'a.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    data = read(tmp_path / 'b')
    assert sorted(data) == ['/imu/data_raw', '/imu/truth', '/ring_state']
    imu, states, truth = data['/imu/data_raw'], data['/ring_state'], data['/imu/truth']
    assert len(imu) == len(states) == len(truth) == len(rows) == 300
    stamps = np.array([stamp(m) for _, m in imu])
    assert [t for t, _ in imu] == stamps.tolist() == [stamp(m) for _, m in states]
    csv_ns = np.array([round(float(r['t_s']) * 1e9) for r in rows])
    assert np.abs(stamps - EPOCH_NS - csv_ns).max() <= 1
    for axis, i in (('x', 0), ('y', 1), ('z', 2)):
        bag_rate = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z][i] for _, m in imu])
        np.testing.assert_allclose(bag_rate, [float(r[f'est_rate_{axis}_rad_s']) for r in rows], rtol=1e-8,
                                   atol=1e-15)
    instants = np.array([m.rings[0].sample_time_s for _, m in states])
    np.testing.assert_allclose(instants, [float(r['sample_time_s']) for r in rows], rtol=0.0, atol=1e-9)
    truth_ns = np.array([stamp(m) for _, m in truth])
    assert [t for t, _ in truth] == truth_ns.tolist()
    assert np.abs(truth_ns - EPOCH_NS - np.round(instants * 1e9)).max() <= 1
    assert np.abs(stamps - truth_ns - 12_500_000).max() <= 1
    w = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in truth])
    expected_z = OFFSET + AMP * np.sin(2.0 * math.pi * FREQ_HZ * instants)
    np.testing.assert_allclose(w[:, 2], expected_z, rtol=0.0, atol=1e-12)
    assert not w[:, :2].any()


def test_a_sim_bag_alone_skips_the_lost_samples_and_its_truth_follows_the_kept_ones(tmp_path):
    """--bag without --out, sqlite3, a named truth topic, lost samples and a drifting clock: one truth message
    per kept sample, at its true instant (not at the lost ones'); the same count the summary gives."""
    res = run('ringgyro_sim', '--profile', 'const:0.3', '--duration', '5', '--bag', 'b', '--storage', 'sqlite3',
              '--truth-topic', 'truth', '--fidelity', 'envelope', '--param', 'timing.drop_probability:=0.2',
              '--param', 'timing.drop_burst_mean:=2.0', '--param', 'timing.clock_error_ppm:=500.0', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = read(tmp_path / 'b')
    states, truth = data['/ring_state'], data['/truth']
    k = np.round(np.array([m.rings[0].sample_time_s for _, m in states]) * 200.0 * (1 + 500e-6)).astype(int)
    taken = math.floor(5.0 * 200.0 * (1 + 500e-6))
    lost = taken - len(states)
    assert 0.1 < lost / taken < 0.3 and f'({lost} lost' in res.stderr
    assert len(truth) == len(states) == len(np.unique(k))
    instants_ns = EPOCH_NS + np.round(k / (200.0 * (1 + 500e-6)) * 1e9)
    assert np.abs(np.array([stamp(m) for _, m in truth]) - instants_ns).max() <= 1
    assert all(m.vector.z == 0.3 and m.vector.x == m.vector.y == 0.0 for _, m in truth)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_converts_truth_topic_is_the_recorded_rate_at_each_samples_true_instant(tmp_path, storage):
    """The recording's body rate (slow_profile about z, 100 Hz, linear between messages: within its
    interpolation bound dt^2/8 max|w''| = 1e-6 rad/s of the analytic curve) at each written sample's true
    instant on the output's epoch (the first message's time), stamped with it: the Imu stamps lead by
    timing.stamp_offset_s."""
    write_bag(tmp_path / 'in', 'vector3_stamped', storage, duration_s=4.0)
    res = run('ringgyro_bag', 'convert', 'in', 'out', '--topic', '/body_rate', '--truth-topic', '/gyro_truth',
              '--fidelity', 'envelope', '--param', 'timing.stamp_offset_s:=-0.004',
              '--param', 'timing.drop_probability:=0.1', '--param', 'timing.drop_burst_mean:=1.5', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = read(tmp_path / 'out')
    imu, states, truth = data['/imu/data_raw'], data['/ring_state'], data['/gyro_truth']
    assert len(imu) == len(states) == len(truth) > 600
    instants = np.array([m.rings[0].sample_time_s for _, m in states])
    truth_ns = np.array([stamp(m) for _, m in truth])
    assert [t for t, _ in truth] == truth_ns.tolist()
    assert np.abs(truth_ns - T0_NS - np.round(instants * 1e9)).max() <= 1
    assert np.abs(np.array([stamp(m) for _, m in imu]) - truth_ns + 4_000_000).max() <= 1
    w = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in truth])
    np.testing.assert_allclose(w[:, 2], slow_profile(instants), rtol=0.0, atol=1.1e-6)
    assert not w[:, :2].any()
    plain = run('ringgyro_bag', 'convert', 'in', 'plain', '--topic', '/body_rate', '--fidelity', 'envelope',
                cwd=tmp_path)
    assert plain.returncode == 0 and sorted(read(tmp_path / 'plain')) == ['/imu/data_raw', '/ring_state']


def test_an_existing_bag_is_refused_and_replaced_with_force(tmp_path):
    args = ('--profile', 'const:0.1', '--duration', '0.2', '--bag', 'b')
    assert run('ringgyro_sim', *args, cwd=tmp_path).returncode == 0
    first = read(tmp_path / 'b')['/imu/truth']
    res = run('ringgyro_sim', *args, '--param', 'timing.stamp_offset_s:=0.5', cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip() == 'ringgyro_sim: error: output b exists (use --force to overwrite)'
    assert read(tmp_path / 'b')['/imu/truth'] == first
    res = run('ringgyro_sim', *args, '--duration', '0.3', '--force', cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert len(read(tmp_path / 'b')['/imu/truth']) == 60
    assert sorted(p.name for p in tmp_path.iterdir()) == ['b']


@pytest.mark.parametrize(('args', 'needle'), [
    (['--out', 'a.csv', '--storage', 'mcap'], '--storage, --truth-topic and --force apply to --bag'),
    (['--out', 'a.csv', '--truth-topic', 't'], '--storage, --truth-topic and --force apply to --bag'),
    (['--bag', 'b', '--truth-topic', '/ring_state'], '--truth-topic /ring_state is already a topic of the bag'),
    (['--bag', 'b', '--truth-topic', 'a b'], '--truth-topic must be a topic name'),
    (['--bag', 'b', '--storage', 'ros1'], "invalid choice: 'ros1'"),
    (['--bag', 'nowhere/b'], 'output directory nowhere does not exist'),
])
def test_bad_bag_options_one_line_nothing_written(tmp_path, args, needle):
    res = run('ringgyro_sim', '--profile', 'const:0.1', '--duration', '0.2', *args, cwd=tmp_path)
    assert res.returncode == 2 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert list(tmp_path.iterdir()) == []


def test_converts_truth_topic_onto_an_output_or_copied_topic_is_refused(tmp_path):
    write_bag(tmp_path / 'in', 'vector3_stamped', 'sqlite3', duration_s=1.0)
    for extra in (['--truth-topic', 'imu/data_raw'], ['--truth-topic', '/body_rate', '--copy-input']):
        res = run('ringgyro_bag', 'convert', 'in', 'out', '--topic', '/body_rate', *extra, cwd=tmp_path)
        assert res.returncode == 2 and 'is already a topic of the bag' in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ['in']


def test_a_bag_beyond_the_free_space_is_refused_after_its_first_chunk(tmp_path, capsys, mounts):  # noqa: F811
    disk = mounts(tmp_path / 'disk', '8m')            # room for the first chunk (10 s), not for 1e5 s
    refused('ringgyro_sim', ['--profile', 'const:1', '--duration', '1e5', '--fidelity', 'envelope', '--bag', 'b',
                             '--param', 'axes:=[z]'], capsys, 'would write about', disk)


def test_a_full_disk_leaves_no_bag(tmp_path, capsys, mounts):  # noqa: F811
    disk = mounts(tmp_path / 'disk', '64k')
    refused('ringgyro_sim', ['--profile', 'const:1', '--duration', '2', '--fidelity', 'envelope', '--bag', 'b',
                             '--param', 'axes:=[z]'], capsys, 'cannot write b', disk)
