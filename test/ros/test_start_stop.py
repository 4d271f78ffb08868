"""Starting and stopping in quick succession: a signal during start-up, a clean-up that hangs, and
scripts/run's children. Every process here must end within its limit; signals are sent with their
default disposition (the children reset theirs, ros/spin.py)."""
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import psutil
from ament_index_python.packages import get_package_prefix

from ringgyro_ros.ros import spin

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'

ROOT = pathlib.Path(__file__).resolve().parents[2]
NODE = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_node'
STOP_LIMIT_S = spin.SHUTDOWN_TIMEOUT_S + spin.BACKSTOP_S + 10.0
"""Longest a process may take to end after its signal [s]: the watchdog's deadlines and a margin for
a loaded machine."""


def _wait(proc, limit_s, what):
    try:
        out = proc.communicate(timeout=limit_s)[0]
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        raise AssertionError(f'{what} outlived its limit of {limit_s:g} s') from None
    return out


def _kill_group(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.communicate()


def _group_left(pgid):
    """The processes of process group ``pgid`` still alive (zombies included: not yet reaped)."""
    left = []
    for p in psutil.process_iter(['pid']):
        try:
            if os.getpgid(p.pid) == pgid and p.status() != psutil.STATUS_ZOMBIE:
                left.append(p.pid)
        except (ProcessLookupError, psutil.NoSuchProcess):
            pass
    return left


PROBE = textwrap.dedent('''
    import sys, time
    import rclpy.node
    from ringgyro_ros.ros.spin import spin_main

    class Probe(rclpy.node.Node):
        def destroy_node(self):
            print('destroyed', flush=True)
            {hang}
            return super().destroy_node()

    def build():
        node = Probe('start_stop_probe')
        print('constructing', flush=True)
        time.sleep({build_s})
        print('built', flush=True)
        return node

    sys.exit(spin_main(build, 'probe', args=[]))
''')


def _probe(tmp_path, hang='pass', build_s=0.0):
    script = tmp_path / 'probe.py'
    script.write_text(PROBE.format(hang=hang, build_s=build_s))
    ready = tmp_path / 'ready'
    env = {**os.environ, spin.READY_FILE_ENV: str(ready)}
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env, start_new_session=True)
    return proc, ready


def _read_until(proc, word, limit_s=60.0):
    lines = []
    deadline = time.monotonic() + limit_s
    for line in proc.stdout:
        lines.append(line)
        if word in line or time.monotonic() > deadline:
            break
    return ''.join(lines)


def _wait_file(path, proc, limit_s=60.0):
    deadline = time.monotonic() + limit_s
    while not path.exists():
        assert proc.poll() is None, proc.communicate()[0]
        assert time.monotonic() < deadline, f'{path} not written within {limit_s:g} s'
        time.sleep(0.02)


def test_a_sigint_during_start_up_lets_the_node_be_built_whole_then_ends_it(tmp_path):
    """A SIGINT while the node is being built used to raise KeyboardInterrupt in the middle of its
    construction, leaving a half-built node to the middleware's clean-up at exit (where ringgyro_node
    once spun for ever). It is recorded instead: construction completes, the node is destroyed, no spin."""
    proc, ready = _probe(tmp_path, build_s=1.0)
    head = _read_until(proc, 'constructing')
    proc.send_signal(signal.SIGINT)
    out = head + _wait(proc, STOP_LIMIT_S, 'the probe')
    assert proc.returncode == 0, out
    assert 'built' in out and 'destroyed' in out and 'Traceback' not in out, out
    assert not ready.exists(), 'it was stopped during start-up: never ready, never spun'


def test_a_clean_up_that_hangs_is_cut_short_with_a_message(tmp_path):
    """destroy_node never returns (it waits on an event that never comes): the watchdog ends the process
    after SHUTDOWN_TIMEOUT_S with one line and its own exit code."""
    proc, ready = _probe(tmp_path, hang='import threading; threading.Event().wait()')
    _wait_file(ready, proc)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out = _wait(proc, STOP_LIMIT_S, 'the probe with a hanging clean-up')
    assert time.monotonic() - t0 >= spin.SHUTDOWN_TIMEOUT_S * 0.9, out
    assert proc.returncode == spin.SHUTDOWN_TIMEOUT_CODE, out
    assert 'destroyed' in out and "probe: error: the middleware's clean-up did not finish" in out, out


def test_a_clean_up_that_hangs_holding_the_gil_is_cut_short_too(tmp_path):
    """destroy_node blocks in C without releasing the GIL (libc sleep called through PyDLL, as the
    middleware's loop in rcl_node_fini would): no Python thread can run, faulthandler's timer ends it."""
    proc, ready = _probe(tmp_path, hang='import ctypes; ctypes.PyDLL(None).sleep(3600)')
    _wait_file(ready, proc)
    proc.send_signal(signal.SIGINT)
    out = _wait(proc, STOP_LIMIT_S, 'the probe with a clean-up holding the GIL')
    assert proc.returncode == 1, out
    assert 'destroyed' in out and 'Timeout' in out, out


def test_the_node_started_and_stopped_in_quick_succession_always_ends(tmp_path):
    """Ten starts of ringgyro_node, each sent SIGINT or SIGTERM at a different point of its start-up
    (from at once to after its first tick); each ends within its limit, by itself (0) or, for a
    signal that arrives before the node is built (a SIGTERM) or before Python is up (either), by the
    signal's default action."""
    delays_s = [0.0, 0.05, 0.2, 0.5, 0.8, 1.2, 1.6, 2.0, 3.0, 4.0]
    for k, delay in enumerate(delays_s):
        sig = signal.SIGINT if k % 2 == 0 else signal.SIGTERM
        proc = subprocess.Popen([str(NODE), '--ros-args', '-p', 'axes:=[z]', '-p', 'fidelity:=envelope',
                                 '--log-level', 'warn'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        time.sleep(delay)
        proc.send_signal(sig)
        out = _wait(proc, STOP_LIMIT_S, f'ringgyro_node sent {sig.name} after {delay:g} s')
        assert proc.returncode in (0, -signal.SIGTERM, -signal.SIGINT), (delay, sig.name, proc.returncode, out[-2000:])
        assert 'Traceback' not in out, out[-2000:]


def _scripts_run(*args):
    env = {**os.environ, 'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', '0')}
    return subprocess.Popen([str(ROOT / 'scripts' / 'run'), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)


RUN_LIMIT_S = 60.0 + STOP_LIMIT_S
"""scripts/run's limit [s]: setup's check and the node's start-up, then its children's stop."""


def test_scripts_run_with_a_bad_profile_returns_its_error_and_leaves_nothing_running():
    """The issue's typo, twice: the profile exits at once with its error; scripts/run stops the
    others and returns the profile's exit code, every child gone."""
    for _ in range(2):
        proc = _scripts_run('-p', 'profile:=sin:1.0')
        out = _wait(proc, RUN_LIMIT_S, 'scripts/run -p profile:=sin:1.0')
        assert proc.returncode == 2, out
        assert "unknown profile 'sin:1.0'" in out, out
        assert _group_left(proc.pid) == [], out


def test_scripts_run_stopped_in_quick_succession_always_returns_and_leaves_nothing_running():
    """scripts/run sent SIGINT or SIGTERM (to it alone, as `kill` would) while its node starts and once
    all three run: it returns 0 within its limit and no child outlives it."""
    for k, delay in enumerate([0.5, 2.0, 6.0, 10.0]):
        sig = signal.SIGINT if k % 2 == 0 else signal.SIGTERM
        proc = _scripts_run()
        time.sleep(delay)
        proc.send_signal(sig)
        out = _wait(proc, RUN_LIMIT_S, f'scripts/run sent {sig.name} after {delay:g} s')
        assert proc.returncode == 0, (delay, sig.name, out[-2000:])
        assert 'Traceback' not in out and 'killed it' not in out, out[-2000:]
        assert _group_left(proc.pid) == [], (delay, sig.name, out[-2000:])


def test_a_misspelt_command_line_parameter_stops_the_node_in_one_line():
    """``-p drive.vdc:=10.0`` used to run the default drive without a word (rclpy ignores an override it
    does not declare); it is refused as a parameters file's unknown key is, with the nearest name."""
    proc = subprocess.run([str(NODE), '--ros-args', '-p', 'drive.vdc:=10.0'], capture_output=True, text=True,
                          timeout=STOP_LIMIT_S)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "unknown parameter 'drive.vdc' (did you mean drive.v_dc?)" in lines[0], proc.stderr
