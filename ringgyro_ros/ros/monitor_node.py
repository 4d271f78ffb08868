"""ringgyro_monitor: print true vs measured rate per ring from ring_state (a console view)."""
from __future__ import annotations

import sys

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from ringgyro_msgs.msg import RingState

from ..formats.display import rates_header, rates_row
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
        self.create_subscription(RingState, 'ring_state', self._on_state, qos_profile_sensor_data)
        self.create_timer(self.get_parameter('period_s').value, self._print)

    def _on_state(self, msg):
        self.latest = msg

    def _print(self):
        msg = self.latest
        if msg is None:
            return
        if not self.header_done:
            print(f'{"stamp [s]":>14}  {rates_header(r.axis for r in msg.rings)}', flush=True)
            self.header_done = True
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        print(f'{t:14.3f}  {rates_row(msg.rings)}', flush=True)


def main(args=None) -> int:
    """Entry point of ``ringgyro_monitor``."""
    return spin_main(MonitorNode, 'ringgyro_monitor', args)


if __name__ == '__main__':
    sys.exit(main())
