"""ringgyro_profile: publish a body-rate profile on angular_velocity_cmd (for HIL tests).

Publishes geometry_msgs/Vector3Stamped (rad/s, sensor frame) at ``rate_hz`` from a
profile specification (``profile`` parameter: const:W, sine:AMP:FREQ_HZ[:OFFSET],
step:T:W, demo or a CSV file t,wx,wy,wz; see ringgyro_sim), stamped with the node's
clock, reliable QoS (reaches sensor-data subscribers too).
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import Vector3, Vector3Stamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node

from ..formats.csv_profiles import parse_profile
from .spin import spin_main


class ProfileNode(Node):
    """Publishes ``profile(t)`` with t the time since the first tick."""

    def __init__(self, **kwargs):
        super().__init__('ringgyro_profile', **kwargs)
        self.declare_parameter('profile', 'demo', ParameterDescriptor(
            description='Body-rate profile: const:W | sine:AMP:FREQ_HZ[:OFFSET] | step:T:W | demo | FILE.csv (rad/s)',
            read_only=True))
        self.declare_parameter('rate_hz', 100.0, ParameterDescriptor(
            description='Publish rate [Hz]', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=10000.0, step=0.0)]))
        self.declare_parameter('frame_id', 'imu_link', ParameterDescriptor(description='header.frame_id'))
        self.profile = parse_profile(self.get_parameter('profile').value)
        self.pub = self.create_publisher(Vector3Stamped, 'angular_velocity_cmd', 10)
        self.start_ns = None
        self.create_timer(1.0 / self.get_parameter('rate_hz').value, self._on_tick)
        self.get_logger().info(f'publishing {self.profile.description} on {self.pub.topic_name}')

    def _on_tick(self):
        now = self.get_clock().now()
        if now.nanoseconds <= 0:
            return
        if self.start_ns is None:
            self.start_ns = now.nanoseconds
        w = self.profile((now.nanoseconds - self.start_ns) * 1e-9)
        msg = Vector3Stamped()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = self.get_parameter('frame_id').value
        msg.vector = Vector3(x=float(w[0]), y=float(w[1]), z=float(w[2]))
        self.pub.publish(msg)


def main(args=None) -> int:
    """Entry point of ``ringgyro_profile``."""
    return spin_main(ProfileNode, 'ringgyro_profile', args)


if __name__ == '__main__':
    sys.exit(main())
