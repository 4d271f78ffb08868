"""ringgyro_monitor: print true vs measured rate per ring from ring_state (a console view), each line at the
seconds elapsed since the first sample it received (its header.stamp)."""
from __future__ import annotations

import sys

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from ringgyro_msgs.msg import RingState

from ..formats.display import Elapsed, rates_header, rates_row
from ..formats.messages import stamp_ns
from ..physics.samples import RING_STATE_TOPIC
from .spin import spin_main


class MonitorNode(Node):
    """Prints one line per ``period_s`` with every ring's true and estimated rate."""

    def __init__(self, **kwargs):
        super().__init__('ringgyro_monitor', **kwargs)
        self.declare_parameter('period_s', 0.25, ParameterDescriptor(
            description='Print period [s]',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0, step=0.0)]))
        self.latest = None
        self.header_done = False
        self.elapsed = Elapsed()
        self.create_subscription(RingState, RING_STATE_TOPIC, self._on_state, qos_profile_sensor_data)
        self.create_timer(self.get_parameter('period_s').value, self._print)

    def _on_state(self, msg):
        self.latest = msg
        self.elapsed(stamp_ns(msg))           # the first sample received is t = 0

    def _print(self):
        msg = self.latest
        if msg is None:
            return
        if not self.header_done:
            print(f'{"t [s]":>10}  {rates_header(r.axis for r in msg.rings)}', flush=True)
            self.header_done = True
        print(f'{self.elapsed(stamp_ns(msg)):10.3f}  {rates_row(msg.rings)}', flush=True)


def main(args=None) -> int:
    """Entry point of ``ringgyro_monitor``."""
    return spin_main(MonitorNode, 'ringgyro_monitor', args)


if __name__ == '__main__':
    sys.exit(main())
