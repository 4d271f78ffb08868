"""One parameters file, one verdict: the real ringgyro_node (rcl reads its file) and
ringgyro_sim (the tools' reader) accept and refuse the same files (README "Parameters files")."""
import pathlib
import queue
import signal
import subprocess
import threading

import pytest
from ament_index_python.packages import get_package_prefix

ACCEPTED = ('/**:\n  ros__parameters:\n    use_sim_time: false\n    robot_description: "<robot/>"\n'
            'ring_gyro:\n  ros__parameters:\n    axes: [z]\n    fidelity: envelope\n    noise:\n      enabled: n\n')
UNKNOWN_KEY = 'ring_gyro:\n  ros__parameters:\n    axes: [z]\n    drive:\n      vdc: 3.0\n'
BARE_Y = 'ring_gyro:\n  ros__parameters:\n    axes: [x, y]\n'


def executable(name):
    return str(pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / name)


def run_node(params, wait_for='ring gyro on axes', timeout=30.0):
    """Start ringgyro_node on ``params``; stop it (SIGINT) once ``wait_for`` is logged.
    Returns (exit code, output lines)."""
    proc = subprocess.Popen([executable('ringgyro_node'), '--ros-args', '--params-file', str(params)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = queue.Queue()
    threading.Thread(target=lambda: [*map(lines.put, proc.stdout), lines.put(None)], daemon=True).start()
    seen = []
    try:
        while (line := lines.get(timeout=timeout)) is not None:
            seen.append(line.rstrip('\n'))
            if wait_for in line:
                proc.send_signal(signal.SIGINT)
        return proc.wait(timeout=timeout), seen
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def run_sim(params, cwd):
    return subprocess.run([executable('ringgyro_sim'), '--params-file', str(params), '--profile', 'const:0.1',
                           '--duration', '0.02', '--out', 'o.csv', '--quiet'], cwd=cwd, capture_output=True, text=True,
                          timeout=60)


def test_accepted_by_both(tmp_path):
    """rclpy's own parameter and other nodes' parameters under /**, and rcl's bare n (false)."""
    path = tmp_path / 'p.yaml'
    path.write_text(ACCEPTED)
    code, lines = run_node(path)
    assert code == 0 and any('ring gyro on axes z' in line for line in lines), lines
    res = run_sim(path, tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / 'o.csv').read_text().count('\n') == 5           # 4 samples at 200 Hz and the header


@pytest.mark.parametrize('text, needle', [
    (UNKNOWN_KEY, "'drive.vdc' is not a parameter of /ring_gyro"),
    (BARE_Y, ''),                        # rcl's own message for the node; the tools say how to quote it
])
def test_refused_by_both(tmp_path, text, needle):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    code, lines = run_node(path)
    errors = [line for line in lines if line.startswith('ringgyro_node: error:')]
    # (rcl logs its own "[ERROR] [rcl]: Failed to parse global arguments" first where it refuses the file)
    assert code == 2 and len(errors) == 1 and needle in errors[0], lines
    assert not any('Traceback' in line for line in lines)
    res = run_sim(path, tmp_path)
    err = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(err) == 1 and err[0].startswith('ringgyro_sim: error:'), res.stderr
    assert needle in err[0] and 'Traceback' not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['p.yaml']
