"""ringgyro_bag play into a live ringgyro_node: the node's Imu follows the bag's profile."""
import pathlib
import subprocess
import sys

import numpy as np
from ament_index_python.packages import get_package_prefix
from test_graph import Harness, start_node, stop

from conftest import require

require('rosbags', 'pip install rosbags==0.11.9; scripts/setup installs it')
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'bag'))
from bagtools import write_bag  # noqa: E402


def test_play_drives_the_node(tmp_path):
    write_bag(tmp_path / 'in', duration_s=3.0, topic='/angular_velocity_cmd',
              profile=lambda t: 0.3 if t < 1.5 else 0.8)
    node = start_node()
    h = Harness('bag_play_test')
    h.publishing = False
    try:
        assert h.spin_until(lambda: len(h.imu) > 10, 20.0)
        exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_bag'
        player = subprocess.Popen([str(exe), 'play', str(tmp_path / 'in'), '--topic', '/angular_velocity_cmd'],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        h.imu.clear()
        assert h.spin_until(lambda: player.poll() is not None, 30.0)
        out = player.stdout.read()
        assert player.returncode == 0, out
        z = np.array([m.angular_velocity.z for _, m in h.imu])
        assert np.any(np.abs(z - 0.3) < 0.01), z[::20]        # the first level, settled
        # the second level at the end (2 %), on the mean of the last 10 samples: one sample of the default
        # (force-to-rebalance) sensor scatters by 0.01 rad/s
        assert abs(np.mean(z[-10:]) - 0.8) < 0.016, z[-20:]
    finally:
        h.close()
        assert stop(node) == 0


def test_an_interrupted_play_says_how_much_it_published(tmp_path):
    """Ctrl-C during playback: one line with the messages published of the topic's (it said nothing)."""
    import signal
    import time

    write_bag(tmp_path / 'in', duration_s=30.0, topic='/angular_velocity_cmd')
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_bag'
    player = subprocess.Popen([str(exe), 'play', str(tmp_path / 'in'), '--topic', '/angular_velocity_cmd'],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = [player.stdout.readline()]             # the node is up and spinning once it says so
        while lines[-1] and 'playing /angular_velocity_cmd (3000 messages)' not in lines[-1]:
            lines.append(player.stdout.readline())
        assert lines[-1], ''.join(lines)
        time.sleep(0.5)
        player.send_signal(signal.SIGINT)
        out = ''.join(lines) + player.communicate(timeout=30)[0]
    finally:
        if player.poll() is None:
            player.kill()
    assert 'no output written' not in out, out
    assert 'ringgyro_bag: interrupted; ' in out and ' of 3000 messages published' in out, out


def test_an_interrupt_before_playback_says_nothing_was_published(tmp_path, monkeypatch, capsys):
    """Ctrl-C while the player starts (rclpy's import takes a second): "no message published", not the
    converter's "no output written"."""
    from ringgyro_ros.cli import bag as bag_cli
    from ringgyro_ros.ros import bag_player

    def interrupted(*args):
        raise KeyboardInterrupt

    import signal

    monkeypatch.setattr(bag_player, 'play', interrupted)
    write_bag(tmp_path / 'in', duration_s=1.0, topic='/angular_velocity_cmd')
    sigterm = signal.getsignal(signal.SIGTERM)          # the CLI's main sets its own handler
    try:
        code = bag_cli.main(['play', str(tmp_path / 'in'), '--topic', '/angular_velocity_cmd'])
    finally:
        signal.signal(signal.SIGTERM, sigterm)
    err = capsys.readouterr().err
    assert code == 130 and err == 'ringgyro_bag: interrupted; no message published\n', err
