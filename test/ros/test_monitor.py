"""ringgyro_monitor's console lines, in-process (private Context; no other process)."""
import rclpy
from rclpy.context import Context

from ringgyro_msgs.msg import RingSample, RingState
from ringgyro_ros.ros.monitor_node import MonitorNode

T0_S = 1_766_000_000          # a Unix-epoch stamp, as a live node's samples carry


def state(sec, nanosec, true_rate, estimate):
    msg = RingState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.rings = [RingSample(axis='z', true_rate_rad_s=true_rate, estimated_rate_rad_s=estimate)]
    return msg


def test_the_monitor_prints_seconds_since_its_first_sample_not_epoch_stamps(capsys):
    ctx = Context()
    rclpy.init(context=ctx)
    node = MonitorNode(context=ctx)
    try:
        node._on_state(state(T0_S, 500_000_000, 0.1, 0.1))
        node._on_state(state(T0_S + 1, 250_000_000, 0.2, 0.19))
        node._print()
        node._on_state(state(T0_S + 3, 0, 0.3, 0.31))
        node._print()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    header, first, second = capsys.readouterr().out.splitlines()
    assert header.split()[:2] == ['t', '[s]']
    assert float(first.split()[0]) == 0.75 and float(second.split()[0]) == 2.5
    assert first.split()[1:4] == ['+0.20000', '/', '+0.19000']
