"""spin_main as a user meets it: the real ringgyro_node process, its signals and its log files."""
import os
import pathlib
import shutil
import signal
import subprocess
import time

import pytest
from ament_index_python.packages import get_package_prefix

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def start(env=None):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_node'
    return subprocess.Popen([str(exe), '--ros-args', '-p', 'axes:=[z]', '-p', 'fidelity:=envelope'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, **(env or {})})


def wait_running(proc, timeout=30.0):
    """Read the node's output until its first tick ("noise seed ..."); return what it printed."""
    lines = []
    deadline = time.monotonic() + timeout
    for line in proc.stdout:
        lines.append(line)
        if 'noise seed' in line or time.monotonic() > deadline:
            break
    return ''.join(lines)


def test_a_burst_of_sigints_ends_the_node_cleanly():
    """issue 17: a second SIGINT within 10 ms (a held Ctrl-C, a launcher's repeated signal) arrived
    during the shutdown and killed the node by the signal. Now exit code 0 each time, no traceback."""
    for _ in range(3):
        proc = start()
        head = wait_running(proc)
        assert 'noise seed' in head, head
        end = time.monotonic() + 0.03
        while time.monotonic() < end and proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            time.sleep(0.001)
        out = proc.communicate(timeout=30)[0]
        assert proc.returncode == 0, (proc.returncode, out[-2000:])
        assert 'Traceback' not in out, out[-2000:]


def _run_with_log_dir(log_dir):
    proc = start({'ROS_LOG_DIR': str(log_dir)})
    head = wait_running(proc)
    proc.send_signal(signal.SIGINT)
    out = head + proc.communicate(timeout=30)[0]
    return proc.returncode, out


def test_an_unusable_log_directory_falls_back_to_console_logging(tmp_path):
    """ROS_LOG_DIR under a regular file: rcl cannot create it. The node says so in one line and runs,
    logging to the console only (before: "invalid ROS arguments: failed to initialize logging", exit 2)."""
    (tmp_path / 'file').write_text('')
    code, out = _run_with_log_dir(tmp_path / 'file' / 'logs')
    assert code == 0, out
    warnings = [line for line in out.splitlines() if 'log files' in line]
    assert len(warnings) == 1 and 'console only' in warnings[0], out
    assert 'noise seed' in out and 'Traceback' not in out


def test_a_read_only_log_directory_falls_back_to_console_logging(tmp_path):
    """issue 17: a read-only ROS_LOG_DIR gave a traceback (rclpy's logging set-up could not open its
    file). Read-only even for root: a read-only bind mount in a private mount namespace."""
    unshare = shutil.which('unshare')
    log_dir = tmp_path / 'logs'
    log_dir.mkdir()
    probe = subprocess.run([unshare or 'unshare', '-m', 'sh', '-c', f'mount --bind {log_dir} {log_dir} && '
                            f'mount -o remount,bind,ro {log_dir}'], capture_output=True, text=True) \
        if unshare else None
    if probe is None or probe.returncode != 0:
        pytest.skip('needs unshare -m and mount (root in a container) for a read-only directory')
    script = (f'mount --bind {log_dir} {log_dir} && mount -o remount,bind,ro {log_dir} && '
              f'exec "$0" "$@"')
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_node'
    proc = subprocess.Popen([unshare, '-m', 'sh', '-c', script, str(exe), '--ros-args', '-p', 'axes:=[z]',
                             '-p', 'fidelity:=envelope'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env={**os.environ, 'ROS_LOG_DIR': str(log_dir)})
    head = wait_running(proc)
    proc.send_signal(signal.SIGINT)
    out = head + proc.communicate(timeout=30)[0]
    assert proc.returncode == 0, out
    assert 'Traceback' not in out and 'noise seed' in out, out
    warnings = [line for line in out.splitlines() if 'log files' in line]
    assert len(warnings) == 1 and 'Read-only file system' in warnings[0], out
    assert list(log_dir.iterdir()) == []
