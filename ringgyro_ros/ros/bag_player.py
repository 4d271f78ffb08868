"""``ringgyro_bag play``: publish a recorded body-rate topic into the graph on its timeline.

Messages are published with their recorded header stamps at the pace of their bag
timestamps (times ``rate``), reliable QoS (reaches sensor-data subscribers as well). With
``clock`` the bag time is published on /clock too, so a node with ``use_sim_time``
lives on the recording's timeline. On a real install ``ros2 bag play IN --topics TOPIC
[--clock]`` does the same. The player exits 0 when the topic is exhausted, or when interrupted (Ctrl-C),
saying then how many of the topic's messages it published.

Playback starts once a subscriber has matched (at most WAIT_FOR_SUBSCRIBER_S later):
DDS discovery of a new process can take seconds, and messages published before it
completes are lost.
"""
from __future__ import annotations

import sys
import time

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from ..bag import bagio
from ..errors import BagError
from ..formats import messages
from .spin import spin_main

TICK_S = 0.005
WAIT_FOR_SUBSCRIBER_S = 10.0


def bag_time_ns(start_ns: int, end_ns: int, wall_s: float, rate: float) -> int:
    """The bag time [ns] reached ``wall_s`` after playback started at speed ``rate``, held at the
    bag's end: any finite rate > 0 works (at 1e308 the product overflows to inf, which is past the
    end, not an error)."""
    elapsed_ns = wall_s * rate * 1e9
    if not elapsed_ns < end_ns - start_ns:
        return end_ns
    return start_ns + int(elapsed_ns)


class BagPlayer(Node):
    """Publishes ``topic`` of the bag at ``path``; see the module docstring."""

    def __init__(self, path, topic: str, rate: float, clock: bool):
        super().__init__('ringgyro_bag_player')
        topic = topic if topic.startswith('/') else '/' + topic
        self._reader_cm = bagio.open_reader(path)
        reader = self._reader_cm.__enter__()
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            self._reader_cm.__exit__(None, None, None)
            msg = f'topic {topic} is not in bag {path}'
            raise BagError(msg)
        kind = messages.INPUT_BY_TYPE_NAME.get(conns[0].msgtype)
        if kind is None:
            self._reader_cm.__exit__(None, None, None)
            msg = f'topic {topic} has type {conns[0].msgtype}, which the gyro does not take'
            raise BagError(msg)
        self.msg_class = messages.INPUT_MESSAGES[kind][1]
        self.pub = self.create_publisher(self.msg_class, topic, QoSProfile(depth=100,
                                                                           reliability=ReliabilityPolicy.RELIABLE))
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if clock else None
        self.messages = bagio.iter_messages(reader, conns, path)
        self.pending = next(self.messages, None)
        self.rate = rate
        self.bag_start = self.pending[1] if self.pending else 0
        self.bag_end = max(self.bag_start, reader.end_time if reader.message_count else 0)
        self.wall_start = None
        self.created = time.monotonic()
        self.published = 0
        self.total = sum(c.msgcount for c in conns)
        self.create_timer(TICK_S, self._tick)
        self.get_logger().info(f'playing {topic} ({conns[0].msgcount} messages) at {rate:g}x'
                               f'{" with /clock" if clock else ""}')

    def _tick(self):
        if self.wall_start is None:
            waited = time.monotonic() - self.created
            if self.pub.get_subscription_count() == 0 and waited < WAIT_FOR_SUBSCRIBER_S:
                return
            if waited >= WAIT_FOR_SUBSCRIBER_S:
                self.get_logger().warning(f'no subscriber after {WAIT_FOR_SUBSCRIBER_S:g} s; playing anyway')
            self.wall_start = time.monotonic()
        bag_now = bag_time_ns(self.bag_start, self.bag_end, time.monotonic() - self.wall_start, self.rate)
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=Time(sec=bag_now // 10**9, nanosec=bag_now % 10**9)))
        while self.pending is not None and self.pending[1] <= bag_now:
            try:
                msg = deserialize_message(bytes(self.pending[2]), self.msg_class)
            except RuntimeError:  # rclpy's RMWError on malformed CDR; ends the run with one line
                text = f'a message on {self.pub.topic_name} cannot be decoded (corrupt data)'
                self.pending = None        # the run ends on this error, not on an interrupt
                raise BagError(text) from None
            self.pub.publish(msg)
            self.published += 1
            self.pending = next(self.messages, None)
        if self.pending is None:
            self.get_logger().info(f'done: {self.published} messages')
            self.context.try_shutdown()

    def destroy_node(self):
        if self.pending is not None:       # stopped before the topic was exhausted (Ctrl-C, SIGTERM)
            print(f'ringgyro_bag: interrupted; {self.published} of {self.total} messages published', file=sys.stderr)
        self._reader_cm.__exit__(None, None, None)
        return super().destroy_node()


def play(path, topic: str, rate: float, clock: bool) -> int:
    """Run the player until the topic is exhausted or Ctrl-C; return the exit code."""
    return spin_main(lambda: BagPlayer(path, topic, rate, clock), 'ringgyro_bag', args=[])
