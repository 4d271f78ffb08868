"""ringgyro_node: the virtual ring gyroscope in the ROS graph, in real time.

Subscribes ``angular_velocity_cmd`` (the true body rate, sensor frame, rad/s; type from
``input.type``, sensor-data QoS), ``linear_acceleration_cmd`` (the specific force, m/s^2, type from
``input.acceleration_type``; not with ``input.type: imu``, whose linear_acceleration is the specific
force) and ``temperature_cmd`` (sensor_msgs/Temperature, the ambient, degC), integrates every ring to
"now" on each timer tick (ROS clock: wall time, or /clock with ``use_sim_time``), and publishes the
samples that fell due on ``imu/data_raw`` (sensor_msgs/Imu, REP-145), ``ring_state``
(ringgyro_msgs/RingState), plus ``/diagnostics`` periodically. Publishers are reliable. The inputs'
rules: docs/inputs.md.

The node only translates: the sensor, its inputs' rules, its epoch and clock jumps, stale reports,
the covariance rule and the diagnostics are :class:`ringgyro_ros.session.sensor_session.SensorSession`
(which ``ringgyro_bag convert`` runs too); the messages come from :mod:`ringgyro_ros.formats.messages`.
"""
from __future__ import annotations

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu

from ringgyro_msgs.msg import RingState

from .. import parameters as cfg
from ..errors import ConfigError
from ..formats import cdr, messages
from ..parameters.paramfile import ros_param_overrides, ros_params_files
from ..physics.quantities import FORCE, QUANTITIES, RATE, TEMPERATURE
from ..physics.samples import IMU_TOPIC, RING_STATE_TOPIC
from ..physics.sensor import GyroSensor
from ..session import sensor_session
from ..session.sensor_session import SensorSession
from .declare import declare, doubles_from_integers, plain
from .spin import spin_main

NODE_NAME = cfg.NODE_NAME
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
WARN_PERIOD_S = 5.0
GRAPH_CHECK_PERIOD_S = 1.0
"""How often the graph is searched for another node of this node's name [s] (steady clock)."""


class RingGyroNode(Node):
    """The virtual gyroscope node (module docstring): subscriptions, timers, publishers and parameter
    callbacks around one :class:`SensorSession` (``session``)."""

    def __init__(self, params_files=(), overrides=(), **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # the tools' verdict on the parameters files rcl has read (README "Parameters files") and on the
        # command line's -p overrides: a name that is no parameter of this node is refused, not silently
        # ignored (rclpy would run the default)
        for path in params_files:
            cfg.load_params_file(path, self.get_fully_qualified_name(), require_section=False)
        for name in overrides:
            if name not in cfg.SPECS and name not in cfg.ROS_NODE_PARAMETERS:
                raise cfg.unknown_parameter(name)
        for spec in cfg.SPECS.values():
            declare(self, spec)
        self.values = {name: plain(self.get_parameter(name).value) for name in cfg.SPECS}
        # built once here and dropped, so that the first tick does not pay the one-time set-up
        # (deferred imports, propagators) and publish late: the rings start at the first tick
        GyroSensor(sensor_session.check(self.values))
        self.session = SensorSession(self.values)
        # one receiver per input quantity, subscribed where it comes on a topic of its own
        self.receivers = {q.role: self._receiver(q.role, q.refusal.format(topic=q.topic, reason='{}'))
                          for q in QUANTITIES}
        self._on_command, self._on_force, self._on_temperature = (self.receivers[q.role]
                                                                  for q in (RATE, FORCE, TEMPERATURE))
        for quantity, topic, type_name in self.session.subscriptions():
            self.create_subscription(messages.MESSAGE_CLASSES[type_name], topic, self.receivers[quantity.role],
                                     qos_profile_sensor_data)
        self.imu_pub = self.create_publisher(Imu, IMU_TOPIC, RELIABLE)
        self.state_pub = self.create_publisher(RingState, RING_STATE_TOPIC, RELIABLE)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        self.timer = self.create_timer(cfg.tick_period_s(self.values), self._on_tick)
        self.diag_timer = self.create_timer(self.values['diagnostics.period_s'], self._on_diagnostics)
        self._duplicate_name = False
        self.graph_timer = self.create_timer(GRAPH_CHECK_PERIOD_S, self._check_name_unique,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_pre_set_parameters_callback(doubles_from_integers)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        force = self._topic_text(self.session.force_topic, 'gravity')
        temperature = self._topic_text(self.session.temperature_topic, 'temperature.k')
        self.get_logger().info(
            f'ring gyro on axes {",".join(self.session.config.axes)}, fidelity {self.values["fidelity"]}, output '
            f'{self.values["output_rate_hz"]:g} Hz, input {self.values["input.type"]} on '
            f'{self.resolve_topic_name(RATE.topic)}, specific force {force}, temperature {temperature}')

    def _topic_text(self, topic, otherwise: str) -> str:
        return f'on {self.resolve_topic_name(topic)}' if topic else f'not subscribed ({otherwise} throughout)'

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # ---- parameters ------------------------------------------------------------------
    def _validate_parameters(self, params) -> SetParametersResult:
        """Refuse (with the reason) any change that would make the sensor invalid or unsafe."""
        candidate = dict(self.values, **{p.name: plain(p.value) for p in params if p.name in cfg.SPECS})
        try:
            sensor_session.check(candidate)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        """Apply accepted changes (after validation)."""
        changed = {p.name for p in params if p.name in cfg.SPECS}
        self.values.update({p.name: plain(p.value) for p in params if p.name in cfg.SPECS})
        self.session.configure(self.values, changed)
        if changed & {'output_rate_hz', 'tick_rate_hz'}:
            self.timer.cancel()
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(cfg.tick_period_s(self.values), self._on_tick)

    # ---- input -----------------------------------------------------------------------
    def _receiver(self, role: str, refused_text: str):
        """The subscription callback of the ``role`` input; a refusal is one throttled warning."""
        def on_message(msg) -> None:
            refused = self.session.receive(role, msg, self._now_ns())
            if refused:
                self.get_logger().warning(refused_text.format(refused), throttle_duration_sec=WARN_PERIOD_S)
        return on_message

    # ---- output ----------------------------------------------------------------------
    def _on_tick(self) -> None:
        now_ns = self._now_ns()
        if now_ns <= 0:
            return  # use_sim_time and no /clock yet
        s = self.session
        times, blocks, events = s.tick_blocks(now_ns, self.timer.timer_period_ns * 1e-9, self._now_ns)
        for event in events:    # one call site per level: rclpy keys a logger's severity by its caller
            if event.level == 'error':
                self.get_logger().error(event.text, throttle_duration_sec=WARN_PERIOD_S)
            elif event.level == 'warning':
                self.get_logger().warning(event.text)
            else:
                self.get_logger().info(event.text)
        if not len(times):
            return
        # the tick's messages serialized together (formats/cdr.py), published as their bytes
        frame = self.values['frame_id'].encode()
        stamps = s.stamps_ns(times)
        accels = [s.acceleration_at(stamp, now_ns) for stamp in stamps.tolist()] if s.pass_acceleration else None
        for raw in cdr.messages_bytes(messages.imu_runs(stamps, frame, blocks, s.variance(), accels)):
            self.imu_pub.publish(raw)
        every = max(1, round(self.values['output_rate_hz'] / self.values['ring_state_rate_hz']))
        due = ((s.stats['samples_published'] + np.arange(len(times))) % every == 0).tolist()
        if any(due):
            for raw, publish in zip(cdr.messages_bytes(messages.ring_state_runs(stamps, frame, blocks)), due):
                if publish:
                    self.state_pub.publish(raw)
        s.stats['samples_published'] += len(times)

    def _check_name_unique(self) -> None:
        """Another node of this fully-qualified name publishes on the same topics, interleaved with
        this one's samples: log an error once it appears (again only after it went away), and
        report it in /diagnostics while it is there."""
        me = (self.get_name(), self.get_namespace())
        duplicate = sum(1 for entry in self.get_node_names_and_namespaces() if tuple(entry) == me) > 1
        if duplicate and not self._duplicate_name:
            self.get_logger().error(
                f'another node named {self.get_fully_qualified_name()} is in the graph: its topics interleave '
                'with this one\'s; rename one (--ros-args -r __node:=NAME or -r __ns:=/NAMESPACE)')
        self._duplicate_name = duplicate

    def _on_diagnostics(self) -> None:
        now_ns = self._now_ns()
        duplicate = self.get_fully_qualified_name() if self._duplicate_name else None
        statuses = self.session.diagnostics(now_ns, self.get_name(), duplicate)
        self.diag_pub.publish(messages.diagnostic_array(now_ns, statuses))


def main(args=None) -> int:
    """Entry point of ``ringgyro_node``."""
    argv = sys.argv if args is None else args
    files, overrides = ros_params_files(argv), ros_param_overrides(argv, NODE_NAME)
    return spin_main(lambda: RingGyroNode(params_files=files, overrides=overrides), 'ringgyro_node', args)


if __name__ == '__main__':
    sys.exit(main())
