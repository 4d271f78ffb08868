"""Hostile inputs to the offline tools, made at run time: binary, endless, deep, aliased, huge or
out-of-range files, tiny disks (a size-limited tmpfs), read-only directories, device nodes, FIFOs,
killed runs and bags on two timelines.

Every refusal is checked the same way: exit code 2, exactly one ``PROG: error: ...`` line on
stderr, no traceback, and nothing left behind (the directory holds what it held before). The
tools run in-process (their ``main(argv)``), except where a process must be killed. Cases that
need root (mount, mknod) are skipped with the reason where the machine does not allow them.
"""
import contextlib
import os
import pathlib
import signal
import stat
import subprocess
import sys
import threading
import time

import pytest
from ament_index_python.packages import get_package_prefix

from conftest import require
from ringgyro_ros.cli import analyze, sim
from ringgyro_ros.cli import bag as bag_cli
from ringgyro_ros.cli import mc as mc_cli

require('rosbags', 'pip install rosbags==0.11.9; scripts/setup installs it')
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / 'bag'))
from bagtools import T0_NS, typestore, write_bag  # noqa: E402

PROGS = {'ringgyro_sim': sim.main, 'ringgyro_bag': bag_cli.main, 'ringgyro_analyze': analyze.main,
         'ringgyro_mc': mc_cli.main}
FAST = ['--param', 'axes:=[z]', '--param', 'noise.enabled:=false']


# ---- hostile files -------------------------------------------------------------------------

def binary(path):
    path.write_bytes(bytes(range(128, 256)) * 40)


def deep_yaml(path):
    path.write_text('ring_gyro:\n  ros__parameters:\n    ' + 'a: {' * 3000 + 'b: 1' + '}' * 3000 + '\n')


def alias_bomb(path):
    """Nine levels of nine aliases: 9^9 strings if a loader expanded it."""
    lines = ['ring_gyro:', '  ros__parameters:', '    a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]']
    lines += [f'    {k}: &{k} [{", ".join([f"*{j}"] * 9)}]' for j, k in zip('abcdefgh', 'bcdefghi')]
    path.write_text('\n'.join(lines) + '\n')


def listing(directory):
    """Every name under ``directory``, hidden ones included."""
    return sorted(str(p.relative_to(directory)) for p in pathlib.Path(directory).rglob('*'))


def refused(prog, argv, capsys, needle, cwd):
    """Run ``prog argv`` in ``cwd``; assert the one-line refusal and that ``cwd`` is unchanged."""
    before = listing(cwd)
    old = os.getcwd()
    os.chdir(cwd)
    try:
        code = PROGS[prog](list(map(str, argv)))
    finally:
        os.chdir(old)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith(f'{prog}: error: '), err
    assert needle in lines[0], err
    assert 'Traceback' not in err
    assert listing(cwd) == before, 'a file was left behind'
    return lines[0]


def tiny_disk(directory: pathlib.Path, size: str, readonly: bool = False) -> pathlib.Path:
    """A size-limited tmpfs mounted on ``directory`` (skip where mounting is not permitted)."""
    directory.mkdir()
    options = f'size={size}' + (',ro' if readonly else '')
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    res = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(directory)], capture_output=True,
                         text=True)
    if res.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {res.stderr.strip()}')
    return directory


@pytest.fixture
def mounts():
    mounted = []
    yield lambda d, size, readonly=False: mounted.append(tiny_disk(d, size, readonly)) or d
    for d in reversed(mounted):
        # lazily where a file is still open on it (a failed test's tool may not have closed it)
        if subprocess.run(['umount', str(d)], capture_output=True).returncode != 0:
            subprocess.run(['umount', '-l', str(d)], check=False)


# ---- ringgyro_sim ---------------------------------------------------------------------------

@pytest.mark.parametrize('profile, needle', [
    ('sine:1500:1', 'reaches 1500 rad/s'),
    ('sine:600:1:600', 'reaches 1200 rad/s'),
    ('step:0.1:-2000', 'reaches 2000 rad/s'),
    ('big.csv', 'big.csv:3: a rate of 2000 rad/s is beyond'),
    ('binary.csv', 'is not UTF-8'),
    ('/dev/zero', 'larger than 64 MiB'),
    ('names.csv', "names.csv:1: the header names columns 't,wx,wy,wz,temperature_c'"),
    ('force.csv', 'force.csv:3: a specific force of -1e+06 m/s^2 is beyond +-100000 m/s^2'),
    ('kelvin.csv', 'kelvin.csv:2: a temperature of -20 K is outside [1, 1000] K'),
    ('short.csv', 'short.csv:3: expected 8 columns t,wx,wy,wz,ax,ay,az,temperature_k, got 7'),
    ('five.csv', 'five.csv:1: 5 columns without a header'),
])
def test_sim_profiles(tmp_path, capsys, profile, needle):
    (tmp_path / 'big.csv').write_text('t,wx,wy,wz\n0,0,0,1\n1,0,0,2000\n')
    binary(tmp_path / 'binary.csv')
    # issue 15: the force and temperature columns
    (tmp_path / 'names.csv').write_text('t,wx,wy,wz,temperature_c\n0,0,0,1,20\n')
    (tmp_path / 'force.csv').write_text('t,wx,wy,wz,ax,ay,az\n0,0,0,1,0,0,9.8\n1,0,0,1,0,0,-1e6\n')
    (tmp_path / 'kelvin.csv').write_text('t,wx,wy,wz,temperature_k\n0,0,0,1,-20\n')
    (tmp_path / 'short.csv').write_text('0,0,0,1,0,0,9.8,300\n1,0,0,1,0,0,9.8,300\n2,0,0,1,0,0,9.8\n')
    (tmp_path / 'five.csv').write_text('0,0,0,1,300\n')
    refused('ringgyro_sim', ['--profile', profile, '--duration', '2', '--out', 'o.csv', *FAST], capsys, needle,
            tmp_path)


@pytest.mark.parametrize('make, needle', [
    (binary, 'not UTF-8'),
    (None, 'larger than 4 MiB'),                   # /dev/zero
    (deep_yaml, 'nested deeper than 64'),
    (alias_bomb, 'aliases'),
])
def test_sim_params_files(tmp_path, capsys, make, needle):
    params = '/dev/zero'
    if make is not None:
        params = tmp_path / 'p.yaml'
        make(params)
    refused('ringgyro_sim', ['--params-file', params, '--profile', 'const:1', '--duration', '0.1', '--out', 'o.csv'],
            capsys, needle, tmp_path)


def test_sim_duration_without_bound(tmp_path, capsys):
    refused('ringgyro_sim', ['--profile', 'const:1', '--duration', '1e12', '--out', 'o.csv'], capsys,
            'up to 4194304', tmp_path)


def test_sim_duration_beyond_the_free_space(tmp_path, capsys, mounts):
    disk = mounts(tmp_path / 'disk', '4m')            # room for the first chunk (10 s), not for 1e6 s
    refused('ringgyro_sim', ['--profile', 'const:1', '--duration', '1e6', '--fidelity', 'envelope',
                             '--out', 'o.csv', *FAST], capsys, 'would write about', disk)


@pytest.mark.parametrize('size', ['64k', '128k'])
def test_sim_disk_full_with_raw(tmp_path, capsys, mounts, size):
    disk = mounts(tmp_path / 'disk', size)
    refused('ringgyro_sim', ['--profile', 'const:1', '--duration', '0.2', '--out', 'o.csv', '--raw', 'r.csv',
                             *FAST], capsys, 'No space left on device', disk)


def test_sim_read_only_directory(tmp_path, capsys, mounts):
    disk = mounts(tmp_path / 'disk', '64k', readonly=True)
    refused('ringgyro_sim', ['--profile', 'const:1', '--duration', '0.1', '--out', 'o.csv'], capsys,
            'Read-only file system', disk)


def test_sim_writes_through_a_character_device(tmp_path):
    """A private copy of /dev/null: written through, still the device afterwards (as root, renaming a
    temporary file over it replaced the node with a regular file)."""
    null = tmp_path / 'null'
    try:
        os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip('mknod is not permitted here')
    code = sim.main(['--profile', 'const:1', '--duration', '0.05', '--out', str(null), '--quiet', *FAST])
    assert code == 0
    st = os.stat(null)
    assert stat.S_ISCHR(st.st_mode) and st.st_rdev == os.makedev(1, 3)
    assert listing(tmp_path) == ['null']


def test_sim_writes_through_a_fifo(tmp_path):
    fifo = tmp_path / 'fifo'
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()), daemon=True)
    reader.start()
    try:
        code = sim.main(['--profile', 'const:1', '--duration', '0.05', '--out', str(fifo), '--quiet', *FAST])
    finally:
        if stat.S_ISFIFO(os.stat(fifo).st_mode) and reader.is_alive() and not received:
            with contextlib.suppress(OSError):               # release a reader still waiting for a writer
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        reader.join(timeout=30)
    assert code == 0 and stat.S_ISFIFO(os.stat(fifo).st_mode)
    text = received[0].decode()
    assert text.startswith('t_s,') and text.count('\n') == 11           # the header and 10 samples at 200 Hz
    assert listing(tmp_path) == ['fifo']


def test_sim_refuses_a_socket(tmp_path, capsys):
    import socket
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(tmp_path / 's'))
        refused('ringgyro_sim', ['--profile', 'const:1', '--duration', '0.05', '--out', 's'], capsys,
                'is a socket; refusing to replace it', tmp_path)
    finally:
        sock.close()


# ---- ringgyro_analyze -----------------------------------------------------------------------

@pytest.mark.parametrize('make, needle', [
    (binary, 'not UTF-8'),
    (None, 'longer than 64 KiB'),                 # /dev/zero: one endless line
    (lambda p: p.write_text('t_s,est_rate_z_rad_s\n' + '0,1\n' * 5 + '0.1,x\n'), 'line 7: a value is missing'),
])
def test_allan_inputs(tmp_path, capsys, make, needle):
    path = '/dev/zero'
    if make is not None:
        path = tmp_path / 'in.csv'
        make(path)
    refused('ringgyro_analyze', ['allan', '--input', path, '--out', 'a'], capsys, needle, tmp_path)


def test_allan_duration_without_bound(tmp_path, capsys):
    refused('ringgyro_analyze', ['allan', '--duration', '1e12', '--out', 'a'], capsys,
            'holds at most 20000000 (--duration up to 100000 s', tmp_path)


def test_allan_params_file_alias_bomb(tmp_path, capsys):
    alias_bomb(tmp_path / 'p.yaml')
    refused('ringgyro_analyze', ['allan', '--params-file', 'p.yaml', '--out', 'a'], capsys, 'aliases', tmp_path)


def test_allan_disk_full(tmp_path, capsys, mounts):
    disk = mounts(tmp_path / 'disk', '64k')
    refused('ringgyro_analyze', ['allan', '--duration', '10', '--out', 'a'], capsys,
            'No space left on device', disk)


# ---- ringgyro_bag ---------------------------------------------------------------------------

@pytest.fixture
def bag(tmp_path):
    write_bag(tmp_path / 'in', duration_s=0.5)
    return tmp_path


CONVERT = ['convert', 'in', 'out', '--topic', '/body_rate', '--quiet', *FAST]


@pytest.mark.parametrize('make, needle', [
    (binary, 'not UTF-8'),
    (deep_yaml, 'nested deeper than 32'),
    (alias_bomb, 'aliases'),
])
def test_bag_metadata(bag, capsys, make, needle):
    make(bag / 'in' / 'metadata.yaml')
    refused('ringgyro_bag', CONVERT, capsys, needle, bag)
    refused('ringgyro_bag', ['info', 'in'], capsys, needle, bag)


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
@pytest.mark.parametrize('size', ['24k', '128k'])
def test_bag_disk_full(tmp_path, capsys, mounts, storage, size):
    write_bag(tmp_path / 'in', duration_s=2.0)
    disk = mounts(tmp_path / 'disk', size)
    refused('ringgyro_bag', ['convert', tmp_path / 'in', 'out', '--topic', '/body_rate', '--storage', storage,
                             '--quiet', *FAST], capsys, 'cannot write out', disk)


def test_bag_read_only_directory(tmp_path, capsys, mounts):
    write_bag(tmp_path / 'in', duration_s=0.5)
    disk = mounts(tmp_path / 'disk', '64k', readonly=True)
    refused('ringgyro_bag', ['convert', tmp_path / 'in', 'out', '--topic', '/body_rate', '--quiet'], capsys,
            'Read-only file system', disk)


def test_bag_force_never_replaces_a_file(bag, capsys):
    (bag / 'out').write_text('not a bag')
    refused('ringgyro_bag', [*CONVERT, '--force'], capsys, 'is not a directory', bag)
    assert (bag / 'out').read_text() == 'not a bag'


def test_bag_killed_convert_leaves_a_partial_the_next_run_removes(tmp_path):
    """SIGKILL mid-conversion leaves .out.partial-PID; the next conversion removes it (its PID is dead)
    and leaves a live process's own partial alone."""
    write_bag(tmp_path / 'long', duration_s=60.0, rate_hz=50.0)
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_bag'
    proc = subprocess.Popen([str(exe), 'convert', 'long', 'out', '--topic', '/body_rate', '--quiet'], cwd=tmp_path,
                            stderr=subprocess.DEVNULL)
    partial = tmp_path / f'.out.partial-{proc.pid}'
    deadline = time.monotonic() + 60.0
    while not (partial / 'out').exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert partial.is_dir()
    alive = tmp_path / '.out.partial-1'                      # PID 1 (init) is alive
    alive.mkdir()
    write_bag(tmp_path / 'in', duration_s=0.5)
    code = bag_cli.main(['convert', str(tmp_path / 'in'), str(tmp_path / 'out'), '--topic', '/body_rate', '--quiet',
                         *FAST])
    assert code == 0
    assert not partial.exists() and alive.is_dir()


def write_stamps(path, stamps_ns):
    """A bag of Vector3Stamped at bag times T0 + 10 ms k with the given header stamps (0: none)."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import Writer
    ts = typestore()
    with Writer(path, version=9) as w:
        conn = w.add_connection('/body_rate', 'geometry_msgs/msg/Vector3Stamped', typestore=ts)
        for k, s in enumerate(stamps_ns):
            m = Vector3Stamped()
            m.vector.z = 0.5
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(s, 1_000_000_000)
            w.write(conn, T0_NS + 10_000_000 * k, serialize_message(m))


SIM_S = 100 * 10**9
"""A stamp on simulated time: 100 s since the simulation started (the bag times are in 2023)."""


@pytest.mark.parametrize('stamps, needle', [
    ([SIM_S + 10**7 * k if k != 20 else 0 for k in range(40)], 'two timelines); gaps longer than --max-gap 600 s'),
    ([SIM_S], 'gives no output sample: 1 usable message'),
    ([SIM_S - 10**7 * k for k in range(30)], '29 refused as out of order'),
])
def test_bag_timelines(tmp_path, capsys, stamps, needle):
    write_stamps(tmp_path / 'in', stamps)
    refused('ringgyro_bag', CONVERT, capsys, needle, tmp_path)


@pytest.mark.parametrize('rate_type, extra, needle', [
    ('imu', ['--temperature-topic', '/body_rate'], '--temperature-topic /body_rate is already an input topic'),
    ('imu', ['--temperature-topic', '/accel'], 'topic /accel has type geometry_msgs/msg/AccelStamped, not sensor_msgs'),
    ('imu', ['--acceleration-topic', '/accel'], 'is an Imu, whose linear_acceleration is the specific force'),
    ('vector3', ['--acceleration-topic', '/temp'], 'topic /temp has type sensor_msgs/msg/Temperature, not geometry'),
    ('vector3', ['--acceleration-topic', '/none'], '--acceleration-topic: topic /none is not in bag'),
    ('vector3', ['--acceleration-topic', '/accel', '--temperature-topic', '/accel'], 'already an input topic'),
])
def test_bag_temperature_and_acceleration_topics(tmp_path, capsys, rate_type, extra, needle):
    """issue 15: the other inputs' topics must be in the bag, of their type, and not the rate's."""
    from bagtools import stamped, write_streams
    from geometry_msgs.msg import AccelStamped, Vector3Stamped
    from sensor_msgs.msg import Imu, Temperature

    cls, name = ((Imu, 'sensor_msgs/msg/Imu') if rate_type == 'imu'
                 else (Vector3Stamped, 'geometry_msgs/msg/Vector3Stamped'))
    times = [T0_NS + k * 10_000_000 for k in range(20)]
    write_streams(tmp_path / 'in', {'/body_rate': (name, [(t, stamped(cls(), t)) for t in times]),
                                    '/accel': ('geometry_msgs/msg/AccelStamped', [(t, stamped(AccelStamped(), t))
                                                                                 for t in times]),
                                    '/temp': ('sensor_msgs/msg/Temperature', [(t, stamped(Temperature(), t))
                                                                              for t in times])})
    refused('ringgyro_bag', [*CONVERT, *extra], capsys, needle, tmp_path)


def test_bag_info_reads_every_message(tmp_path, capsys):
    write_bag(tmp_path / 'in', storage='mcap', duration_s=2.0)
    data = next((tmp_path / 'in').glob('*.mcap'))
    size = data.stat().st_size
    with open(data, 'r+b') as f:                   # the data section; the summary at the end stays intact
        f.seek(size // 3)
        f.write(b'\xff' * 200)
    refused('ringgyro_bag', ['info', 'in'], capsys, 'is corrupt or truncated', tmp_path)


def test_bag_play_clock_at_any_rate():
    """The player's bag clock is held at the bag's end: --rate 1e308 overflowed int() before."""
    from ringgyro_ros.ros.bag_player import bag_time_ns
    start, end = T0_NS, T0_NS + 3 * 10**9
    assert bag_time_ns(start, end, 0.5, 2.0) == start + 10**9
    assert bag_time_ns(start, end, 10.0, 1.0) == end
    assert bag_time_ns(start, end, 0.01, 1e308) == end


# ---- ringgyro_mc -----------------------------------------------------------------------------

MC_DRAWS = '  ring.damping_ratio: {normal: {mean: 1.0e-4, sd: 1.0e-5, truncate_sigma: 3}}\n'
MC_WORKLOAD = 'workload: {profile: "const:0", duration_s: 1}\n'


def mc_spec(draws=MC_DRAWS, workload=MC_WORKLOAD, head='realisations: 2\nseed: 1\n', params='params: {axes: [z]}\n'):
    return f'{head}{params}draws:\n{draws}{workload}'


@pytest.mark.parametrize('text, needle', [
    (mc_spec(head='realisatons: 2\n'), 'realisatons: unknown key (did you mean realisations?)'),
    (mc_spec(draws='  ring.dampng_ratio: {uniform: [1.0e-4, 2.0e-4]}\n'),
     "draws.ring.dampng_ratio: 'ring.dampng_ratio' is not a parameter (did you mean ring.damping_ratio?)"),
    (mc_spec(params='params: {ring.dampng_ratio: 1.0e-4}\n'),
     "params: unknown parameter 'ring.dampng_ratio' (did you mean ring.damping_ratio?)"),
    (mc_spec(draws='  drive.mode: {uniform: [0, 1]}\n'), 'draws.drive.mode: is a string parameter; only real-valued'),
    (mc_spec(draws='  fidelity: {uniform: [0, 1]}\n'), 'draws.fidelity: every ring of a batch shares it'),
    (mc_spec(draws='  ring.mode_number: {uniform: [2, 3]}\n'), 'draws.ring.mode_number: is an integer parameter'),
    (mc_spec(draws='  tick_rate_hz: {uniform: [100, 200]}\n'), 'is a parameter of the node, not of the simulated'),
    (mc_spec(draws='  output_rate_hz: {uniform: [100, 200]}\n'), 'every ring of a batch shares it'),
    (mc_spec(draws='  noise.seed: {uniform: [1, 2]}\n'), "noise seed comes from the spec's seed"),
    (mc_spec(draws='  ring.damping_ratio: {gaussian: {mean: 1.0e-4, sd: 1.0e-5}}\n'),
     "draws.ring.damping_ratio: unknown distribution 'gaussian' (one of: normal, uniform"),
    (mc_spec(draws='  ring.damping_ratio: {normal: {mean: 1.0e-4, sd: -1.0e-5, truncate_sigma: 3}}\n'),
     'draws.ring.damping_ratio.normal.sd: must be >= 0, got -1e-05'),
    (mc_spec(draws='  ring.damping_ratio: {normal: {mean: 1.0e-4, sd: 1.0e-5, truncate_sigma: 0}}\n'),
     'draws.ring.damping_ratio.normal.truncate_sigma: must be > 0'),
    (mc_spec(draws='  ring.damping_ratio: {normal: {mean: 1.0e-4, sd: 2.0e-5}}\n'),
     'normal (mean 0.0001, sd 2e-05) reaches [-6.41907e-05, 0.000264191], outside the range of ring.damping_ratio'),
    (mc_spec(draws='  imperfection.frequency_split_hz: {uniform: [0.5, 0.1]}\n'),
     'draws.imperfection.frequency_split_hz.uniform: bounds reversed: LOW 0.5 > HIGH 0.1'),
    (mc_spec(draws='  imperfection.frequency_split_hz: {uniform: [-0.1, 0.1]}\n'),
     'outside the range of imperfection.frequency_split_hz, [0, 1000]'),
    (mc_spec(head='realisations: 0\n'), 'realisations: must be an integer from 1 to 10000000, got 0'),
    (mc_spec(head='seed: 1\n'), 'realisations: is missing'),
    (mc_spec(workload=''), 'workload: is missing: give a profile (with duration_s) or bags (with topic)'),
    (mc_spec(workload='workload: {profile: "const:0", duration_s: 1, bags: [b], topic: /t}\n'),
     'workload: give a profile or bags, not both'),
    (mc_spec(workload='workload: {profile: "const:0"}\n'), 'workload.duration_s: is missing'),
    (mc_spec(workload='workload: {profile: "spin:3", duration_s: 1}\n'), "workload.profile: unknown profile 'spin:3'"),
    (mc_spec(workload='workload: {bags: [nowhere], topic: /t}\n'), 'workload.bags[0]: bag'),
    (mc_spec(params='params: {noise.seed: 3}\n'), "params.noise.seed: each realisation's noise seed"),
    (mc_spec(params='params: {ring.damping_ratio: 1.0e-4}\n'), 'draws.ring.damping_ratio: is also set in params'),
    (mc_spec(params='params: {drive.v_dc: 5000.0}\n'), 'the base sensor (params_file and params): electrode voltages '
     'beyond pull-in'),
    (mc_spec(head='realisations: 2\nrealisations: 3\n'), 'realisations is given twice'),
])
def test_mc_bad_specs(tmp_path, capsys, text, needle):
    (tmp_path / 'spec.yaml').write_text(text)
    line = refused('ringgyro_mc', ['run', 'spec.yaml', '--out', 'out'], capsys, needle, tmp_path)
    assert line.startswith('ringgyro_mc: error: spec spec.yaml')


@pytest.mark.parametrize('make, needle', [
    (binary, 'not UTF-8'),
    (None, 'larger than 1 MiB'),                   # /dev/zero
    (deep_yaml, 'nested deeper than 64'),
    (alias_bomb, 'aliases'),
])
def test_mc_hostile_spec_files(tmp_path, capsys, make, needle):
    spec = 'spec.yaml'
    if make is None:
        spec = '/dev/zero'
    else:
        make(tmp_path / spec)
    refused('ringgyro_mc', ['run', spec, '--out', 'out'], capsys, needle, tmp_path)


def test_mc_refuses_outputs_it_must_not_touch(tmp_path, capsys):
    import fcntl
    (tmp_path / 'spec.yaml').write_text(mc_spec())
    (tmp_path / 'file').write_text('x')
    refused('ringgyro_mc', ['run', 'spec.yaml', '--out', 'file'], capsys, 'exists and is not a directory', tmp_path)
    (tmp_path / 'mine').mkdir()
    (tmp_path / 'mine' / 'notes.txt').write_text('keep')
    refused('ringgyro_mc', ['run', 'spec.yaml', '--out', 'mine', '--force'], capsys, 'holds no ringgyro_mc results',
            tmp_path)
    refused('ringgyro_mc', ['run', 'spec.yaml', '--out', 'missing/out'], capsys, 'does not exist', tmp_path)
    (tmp_path / 'busy').mkdir()
    with open(tmp_path / 'busy' / '.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)              # another run holds it
        refused('ringgyro_mc', ['run', 'spec.yaml', '--out', 'busy'], capsys, 'in use by another ringgyro_mc run',
                tmp_path)


@pytest.mark.parametrize('args, needle', [
    (['--workers', '0'], '--workers must be from 1 to 1024, got 0'),
    (['--workers', '2', '--scheduler', 'tcp://127.0.0.1:1'], 'with --scheduler the cluster has its own workers'),
    (['--batch-size', '0'], '--batch-size must be >= 1'),
    (['--scheduler', 'tcp://127.0.0.1:{port}'], 'cannot reach the Dask scheduler at tcp://127.0.0.1:'),
])
def test_mc_bad_arguments(tmp_path, capsys, monkeypatch, args, needle):
    import socket

    from ringgyro_ros.mc import runner
    monkeypatch.setattr(runner, 'CONNECT_TIMEOUT_S', 1.0)
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]          # nothing listens there
    (tmp_path / 'spec.yaml').write_text(mc_spec())
    refused('ringgyro_mc', ['run', 'spec.yaml', '--out', 'out', *(a.format(port=port) for a in args)], capsys, needle,
            tmp_path)


def test_mc_report_of_a_directory_without_results(tmp_path, capsys):
    (tmp_path / 'empty').mkdir()
    refused('ringgyro_mc', ['report', 'empty'], capsys, 'holds no finished ringgyro_mc run', tmp_path)
