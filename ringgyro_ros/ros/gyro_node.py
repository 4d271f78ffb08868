"""ringgyro_node: the virtual ring gyroscope in the ROS graph, in real time.

Subscribes ``angular_velocity_cmd`` (the true body rate, sensor frame, rad/s; type from
``input.type``, sensor-data QoS), ``linear_acceleration_cmd`` (the specific force, m/s^2, type from
``input.acceleration_type``; not with ``input.type: imu``, whose linear_acceleration is the specific
force) and ``temperature_cmd`` (sensor_msgs/Temperature, the ambient, degC), integrates every ring to
"now" on each timer tick (ROS clock: wall time, or /clock with ``use_sim_time``), and publishes the
samples that fell due on ``imu/data_raw`` (sensor_msgs/Imu, REP-145), ``ring_state``
(ringgyro_msgs/RingState), plus ``/diagnostics`` periodically. Publishers are reliable. The inputs'
rules: docs/inputs.md.

The node only translates: the physics is :class:`ringgyro_ros.physics.sensor.GyroSensor`,
the command rules are :class:`ringgyro_ros.session.commands.CommandBuffer`, the messages
come from :mod:`ringgyro_ros.formats.messages`.
"""
from __future__ import annotations

import array
import dataclasses
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, Temperature

from ringgyro_msgs.msg import RingState

from .. import config as cfg
from ..errors import ConfigError
from ..formats import messages
from ..paramfile import ros_params_files
from ..physics.samples import STATUS_NAMES, Status
from ..physics.sensor import GyroSensor
from ..session.commands import STATE_STALE, SensorInputs
from .parameters import descriptor
from .spin import spin_main

NODE_NAME = cfg.NODE_NAME
INPUT_TOPIC = 'angular_velocity_cmd'
ACCELERATION_TOPIC = 'linear_acceleration_cmd'
TEMPERATURE_TOPIC = 'temperature_cmd'
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)

DRIVE_PARAMS = ('drive.v_dc', 'drive.v_ac', 'drive.frequency_hz')
WARN_PERIOD_S = 5.0
GRAPH_CHECK_PERIOD_S = 1.0
"""How often the graph is searched for another node of this node's name [s] (steady clock)."""


def _plain(value):
    """rclpy array parameter values -> lists (the schema's types)."""
    return list(value) if isinstance(value, (array.array, tuple)) else value


def _double_of_integer(spec, value):
    """The double (or list of doubles) an integer (or integer list) ``value`` means for the
    floating-point parameter ``spec``, as the CLIs read it; None if that is not the case."""
    default = spec.default
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if (isinstance(default, list) and isinstance(default[0], float)) or (spec.per_axis and isinstance(default, float)):
        items = _plain(value)
        if isinstance(items, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in items):
            return [float(v) for v in items]
    return None


class RingGyroNode(Node):
    """The virtual gyroscope node (module docstring)."""

    def __init__(self, params_files=(), **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # the tools' verdict on the parameters files rcl has read (README "Parameters files"): a key
        # of this node's own section that is no parameter of it is refused, not silently ignored
        for path in params_files:
            cfg.load_params_file(path, self.get_fully_qualified_name(), require_section=False)
        for spec in cfg.SPECS.values():
            self._declare(spec)
        self.values = {name: _plain(self.get_parameter(name).value) for name in cfg.SPECS}
        resolved = cfg.resolve(self.values)
        cfg.check_node(resolved)
        self.sensor_config = cfg.sensor_config(resolved)
        # built once here and dropped, so that the first tick does not pay the one-time set-up
        # (deferred imports, propagators) and publish late: the rings start at the first tick
        GyroSensor(self.sensor_config)
        self.sensor: GyroSensor | None = None
        self._noise_variance = 0.0
        self.epoch_ns: int | None = None
        # the body rate, the specific force and the ambient temperature, each by the input rules
        self.inputs = SensorInputs(resolved)
        self.buffer, self.force_buffer, self.temperature_buffer = self.inputs.buffers
        self._last_aux_states = {}
        self.stats = {'samples_published': 0, 'overruns': 0, 'time_jumps': 0, 'input_timeouts': 0,
                      'sim_s': 0.0, 'wall_s': 0.0}
        self._last_input_state = None
        self._last_samples = None
        self._pull_in_margin = self._margin()

        _, msg_type, self._extract = messages.INPUT_MESSAGES[self.values['input.type']]
        self.create_subscription(msg_type, INPUT_TOPIC, self._on_command, qos_profile_sensor_data)
        # the specific force and the temperature topics unless turned off (input.*_type: none)
        self._force_topic = INPUT_TOPIC if self.values['input.type'] == 'imu' else None
        accel_source = messages.ACCELERATION_MESSAGES.get(self.values['input.acceleration_type'])
        if self._force_topic is None and accel_source is not None:
            _, accel_type, self._extract_force = accel_source
            self.create_subscription(accel_type, ACCELERATION_TOPIC, self._on_force, qos_profile_sensor_data)
            self._force_topic = ACCELERATION_TOPIC
        self._temperature_topic = None
        if self.values['input.temperature_type'] != 'none':
            self.create_subscription(Temperature, TEMPERATURE_TOPIC, self._on_temperature, qos_profile_sensor_data)
            self._temperature_topic = TEMPERATURE_TOPIC
        self.imu_pub = self.create_publisher(Imu, 'imu/data_raw', RELIABLE)
        self.state_pub = self.create_publisher(RingState, 'ring_state', RELIABLE)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        self.timer = self.create_timer(self._tick_period_s(), self._on_tick)
        self.diag_timer = self.create_timer(self.values['diagnostics.period_s'], self._on_diagnostics)
        self._duplicate_name = False
        self.graph_timer = self.create_timer(GRAPH_CHECK_PERIOD_S, self._check_name_unique,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_pre_set_parameters_callback(self._doubles_from_integers)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        axes = ','.join(self.sensor_config.axes)
        self.get_logger().info(
            f'ring gyro on axes {axes}, fidelity {self.values["fidelity"]}, output {self.values["output_rate_hz"]:g} '
            f'Hz, input {self.values["input.type"]} on {self.resolve_topic_name(INPUT_TOPIC)}, specific force '
            f'{self._topic_text(self._force_topic, "gravity")}, temperature '
            f'{self._topic_text(self._temperature_topic, "temperature.k")}')

    def _topic_text(self, topic, otherwise: str) -> str:
        return f'on {self.resolve_topic_name(topic)}' if topic else f'not subscribed ({otherwise} throughout)'

    # ---- parameters ------------------------------------------------------------------
    def _declare(self, spec) -> None:
        """Declare one schema parameter. rcl types an integer literal (``-p output_rate_hz:=1000``, a
        YAML ``1000``) as INTEGER, which a DOUBLE parameter refuses; the CLIs take it as 1000.0, and so
        does the node: the override is read untyped and the parameter declared with that double."""
        try:
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
            return
        except InvalidParameterTypeException:
            untyped = ParameterDescriptor(dynamic_typing=True)
            given = self.declare_parameter(spec.name, spec.default, untyped).value
            self.undeclare_parameter(spec.name)
            value = _double_of_integer(spec, given)
            if value is None:
                raise
        self.declare_parameter(spec.name, value, descriptor(spec), ignore_override=True)

    def _doubles_from_integers(self, params):
        """Pre-set callback: an INTEGER for a double parameter (``ros2 param set ... 500``) becomes the
        double it means, so the stored value stays a double; anything else goes on unchanged."""
        out = []
        for p in params:
            spec = cfg.SPECS.get(p.name)
            value = _double_of_integer(spec, p.value) if spec is not None else None
            if value is not None:
                kind = Parameter.Type.DOUBLE if isinstance(value, float) else Parameter.Type.DOUBLE_ARRAY
                p = Parameter(p.name, kind, value)
            out.append(p)
        return out

    def _tick_period_s(self) -> float:
        return cfg.tick_period_s(self.values)

    def _margin(self) -> float:
        return self.sensor_config.pull_in_margin()

    def _validate_parameters(self, params) -> SetParametersResult:
        """Refuse (with the reason) any change that would make the sensor invalid or unsafe."""
        candidate = dict(self.values)
        for p in params:
            if p.name not in cfg.SPECS:
                continue
            candidate[p.name] = _plain(p.value)
        try:
            resolved = cfg.resolve(candidate)
            cfg.check_node(resolved)
            cfg.sensor_config(resolved)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        """Apply accepted changes (after validation)."""
        changed = {p.name for p in params if p.name in cfg.SPECS}
        for p in params:
            if p.name in cfg.SPECS:
                self.values[p.name] = _plain(p.value)
        self.sensor_config = cfg.sensor_config(cfg.resolve(self.values))
        if self.sensor is not None and changed & set(DRIVE_PARAMS):
            e = self.sensor_config.electrodes
            self.sensor.set_drive(e.v_dc_v, e.v_ac_v, self.sensor_config.drive_frequency_hz)
            self._noise_variance = self.sensor.rate_variance()   # the drive amplitude sets the noise
            self._pull_in_margin = self._margin()
        if 'output_rate_hz' in changed and self.sensor is not None:
            self.sensor.set_output_rate(self.values['output_rate_hz'])
            self._noise_variance = self.sensor.rate_variance()
        if changed & {'output_rate_hz', 'tick_rate_hz'}:
            self.timer.cancel()
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(self._tick_period_s(), self._on_tick)
        if any(name.startswith('input.') for name in changed):
            self.inputs.configure(self.values)

    # ---- input -----------------------------------------------------------------------
    def _on_command(self, msg) -> None:
        now_ns = self.get_clock().now().nanoseconds
        w = self._extract(msg)
        accel = None
        if isinstance(msg, Imu):      # kept with the rate; passed through by input.pass_linear_acceleration
            a = msg.linear_acceleration
            accel = ((a.x, a.y, a.z), msg.linear_acceleration_covariance.tolist())
        refused = self.buffer.push(messages.stamp_ns(msg), (w.x, w.y, w.z), now_ns, accel, msg.header.frame_id)
        if refused:
            self.get_logger().warning(f'command refused ({refused}); not integrated',
                                      throttle_duration_sec=WARN_PERIOD_S)
        if isinstance(msg, Imu):      # and the specific force, where the Imu has an accelerometer
            force = messages.imu_specific_force(msg)
            if force is not None:
                self._push_force(msg, force, now_ns)

    def _on_force(self, msg) -> None:
        f = self._extract_force(msg)
        self._push_force(msg, (f.x, f.y, f.z), self.get_clock().now().nanoseconds)

    def _push_force(self, msg, force, now_ns: int) -> None:
        refused = self.force_buffer.push(messages.stamp_ns(msg), force, now_ns, None, msg.header.frame_id)
        if refused:
            self.get_logger().warning(f'specific force on {self._force_topic} refused ({refused}); not integrated',
                                      throttle_duration_sec=WARN_PERIOD_S)

    def _on_temperature(self, msg) -> None:
        now_ns = self.get_clock().now().nanoseconds
        refused = self.temperature_buffer.push(messages.stamp_ns(msg), (messages.kelvin(msg.temperature),), now_ns)
        if refused:
            self.get_logger().warning(
                f'temperature on {TEMPERATURE_TOPIC} refused ({refused}; the message is in degC); not integrated',
                throttle_duration_sec=WARN_PERIOD_S)

    # ---- integration -----------------------------------------------------------------
    def _start(self, now_ns: int) -> None:
        """(Re)start the rings at ``now_ns`` on the current rate. A restart after a clock jump
        also forgets the commands, whose stamps belong to the old timeline, and carries the input
        state across (:meth:`CommandBuffer.restart`): the rings start on the rate the next tick
        integrates, so the stale policy holds across the jump."""
        config = self.sensor_config
        if self.sensor is not None:
            self.inputs.restart(now_ns)
            # the die keeps its temperature across the jump (the restarted rings start with it there, their
            # ambient then from the temperature input's carried state)
            die_k = self.sensor.die_temperature_k
            if die_k != config.temperature.k:
                config = dataclasses.replace(config, temperature=config.temperature.at(die_k))
        omega, _ = self.buffer.rate_at(now_ns, now_ns)
        self.sensor = GyroSensor(config, omega)
        self.epoch_ns = now_ns
        # REP-145: the covariance of the configured noise at the output rate, unless overridden
        self._noise_variance = self.sensor.rate_variance()
        if self.sensor_config.noise.enabled:
            self.get_logger().info(f'noise seed {self.sensor.seed} (set noise.seed to repeat this run); rate '
                                   f'noise {math.sqrt(self._noise_variance):.3g} rad/s per sample')
        self._pull_in_margin = self._margin()

    def _start_from_tick(self, now_ns: int) -> None:
        """:meth:`_start` from a tick; the rings start once built. Building them takes tens of ms of
        wall time, which the next tick must not count as a clock jump (with a small max_catchup_s
        that restarted them for ever)."""
        self._start(now_ns)
        built_ns = self.get_clock().now().nanoseconds
        if built_ns > now_ns:
            self.epoch_ns = built_ns

    def _on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns <= 0:
            return  # use_sim_time and no /clock yet
        if self.sensor is None:
            self._start_from_tick(now_ns)
            return
        t_s = (now_ns - self.epoch_ns) * 1e-9
        dt = t_s - self.sensor.t_s
        if dt < 0.0 or dt > self.values['max_catchup_s']:
            self.stats['time_jumps'] += 1
            self.get_logger().error(
                f'clock jumped by {dt:+.3f} s (limit {self.values["max_catchup_s"]:g} s): rings restarted '
                'on their steady orbit at the current rate', throttle_duration_sec=WARN_PERIOD_S)
            self._start_from_tick(now_ns)
            return
        # the input since the last tick, by the input rules (commands between ticks included)
        start_ns = self.epoch_ns + round(self.sensor.t_s * 1e9)
        body = self.inputs.body(start_ns, now_ns, now_ns, self.epoch_ns)
        state = self.buffer.state(now_ns)
        if state != self._last_input_state:
            if state == 'stale':
                self.stats['input_timeouts'] += 1
                self.get_logger().warning(
                    f'no command on {INPUT_TOPIC} for {self.values["input.timeout_s"]:g} s: input stale, rate '
                    f'{"held" if self.buffer.stale_policy == "hold" else "zero"}')
            self._last_input_state = state
        self._warn_aux_stale(now_ns)
        wall0 = time.perf_counter()
        samples = self.sensor.advance_to(t_s, body.w_rad_s[-1], body=body)
        wall = time.perf_counter() - wall0
        self.stats['sim_s'] += dt
        self.stats['wall_s'] += wall
        period_s = self.timer.timer_period_ns * 1e-9
        if wall > period_s or dt > 2.0 * period_s:
            # the integration took longer than a tick, or this tick came late: the whole interval
            # was still integrated (simulated time never slips), and it is reported
            self.stats['overruns'] += 1
        self.inputs.prune(now_ns - int(1e9))
        pass_accel = self.values['input.type'] == 'imu' and self.values['input.pass_linear_acceleration']
        stddev = self.values['imu.angular_velocity_stddev_rad_s']
        variance = stddev**2 if stddev > 0.0 else self._noise_variance
        every = max(1, round(self.values['output_rate_hz'] / self.values['ring_state_rate_hz']))
        for sample in samples:
            stamp_ns = self.epoch_ns + round(sample.t_s * 1e9)
            # the input's acceleration at this sample's own stamp, by the rate's rules
            accel = self.buffer.accel_at(stamp_ns, now_ns) if pass_accel else None
            if accel is not None:
                accel = (Vector3(x=accel[0][0], y=accel[0][1], z=accel[0][2]), accel[1])
            self.imu_pub.publish(messages.imu_message(stamp_ns, self.values['frame_id'], sample, variance, accel))
            if self.stats['samples_published'] % every == 0:
                self.state_pub.publish(messages.ring_state_message(stamp_ns, self.values['frame_id'], sample))
            self.stats['samples_published'] += 1
        if samples:
            self._last_samples = samples[-1]

    def _warn_aux_stale(self, now_ns: int) -> None:
        """Once when the specific force or the temperature input goes stale (an Imu input's force goes
        with its rate, which says so)."""
        checks = [(self.temperature_buffer, f'no message on {TEMPERATURE_TOPIC} for '
                   f'{self.values["input.temperature_timeout_s"]:g} s: ambient temperature held')]
        if self._force_topic != INPUT_TOPIC:
            fallback = 'held' if self.force_buffer.stale_policy == 'hold' else 'gravity assumed (at rest)'
            checks.append((self.force_buffer, f'no specific force on {ACCELERATION_TOPIC} for '
                           f'{self.values["input.timeout_s"]:g} s: input stale, {fallback}'))
        for buffer, text in checks:
            state = buffer.state(now_ns)
            if state == STATE_STALE and self._last_aux_states.get(id(buffer)) != STATE_STALE:
                self.get_logger().warning(text)
            self._last_aux_states[id(buffer)] = state

    # ---- graph -----------------------------------------------------------------------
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

    # ---- diagnostics -----------------------------------------------------------------
    def _on_diagnostics(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        hw = self.values['hardware_id']
        state = self.buffer.state(now_ns)
        s = self.stats
        rtf = s['sim_s'] / s['wall_s'] if s['wall_s'] > 0 else 0.0
        force_state = self.force_buffer.state(now_ns)
        temperature_state = self.temperature_buffer.state(now_ns)
        level, message = messages.OK, 'running'
        if self.sensor is None:
            level, message = messages.WARN, 'waiting for the clock'
        elif state != 'ok':
            level, message = messages.WARN, {'no_input': 'no input yet', 'stale': 'input timeout'}[state]
        elif force_state == STATE_STALE:
            level, message = messages.WARN, 'specific force input timeout'
        elif temperature_state == STATE_STALE:
            level, message = messages.WARN, 'temperature input timeout'
        if s['time_jumps']:
            level, message = messages.ERROR, 'clock jumped: rings restarted'
        if self._duplicate_name:
            level, message = messages.ERROR, f'another node named {self.get_fully_qualified_name()} in the graph'
        statuses = [messages.diagnostic_status(
            f'{self.get_name()}: sensor', hw, level, message,
            {'input_state': state, 'commands_accepted': self.buffer.accepted,
             'refused_nonfinite': self.buffer.refused_nonfinite,
             'refused_out_of_order': self.buffer.refused_out_of_order,
             'refused_future': self.buffer.refused_future, 'refused_frame': self.buffer.refused_frame,
             'input_timeouts': s['input_timeouts'],
             'acceleration_input_state': force_state, 'acceleration_accepted': self.force_buffer.accepted,
             'acceleration_refused': self.force_buffer.refused,
             'temperature_input_state': temperature_state, 'temperature_accepted': self.temperature_buffer.accepted,
             'temperature_refused': self.temperature_buffer.refused,
             'die_temperature_k': self.sensor.die_temperature_k if self.sensor is not None else math.nan,
             'samples_published': s['samples_published'], 'overruns': s['overruns'], 'time_jumps': s['time_jumps'],
             'real_time_factor': rtf, 'pull_in_margin': self._pull_in_margin,
             'output_rate_hz': self.values['output_rate_hz'], 'duplicate_node_name': self._duplicate_name})]
        s['time_jumps'] = 0
        if self._last_samples is not None:
            views = {view.axis: view for view in self.sensor.status()} if self.sensor is not None else {}
            for r in self._last_samples.rings:
                loops = self._loop_values(views.get(r.axis))
                rlevel = messages.LEVELS[Status(r.status)]
                statuses.append(messages.diagnostic_status(
                    f'{self.get_name()}: {r.axis} ring', hw, rlevel, r.status_message or STATUS_NAMES[r.status],
                    {'status': STATUS_NAMES[r.status], 'settling': r.status == Status.SETTLING,
                     'saturated': r.status == Status.SATURATED, 'estimated_rate_rad_s': r.estimated_rate_rad_s,
                     'true_rate_rad_s': r.true_rate_rad_s, 'drive_amplitude_m': r.drive_amplitude_m,
                     'drive_frequency_hz': r.drive_frequency_hz, 'sense_quadrature_m': r.sense_quadrature_m,
                     'min_gap_m': r.min_gap_m, 'drive_locked': bool(r.drive_locked), 'drive_v_ac_v': r.drive_v_ac_v,
                     'quadrature_rate_rad_s': r.quadrature_rate_rad_s, **loops}))
        self.diag_pub.publish(messages.diagnostic_array(now_ns, statuses))


    def _loop_values(self, view) -> dict:
        """The closed loops' diagnostics of one ring (a :class:`RingStatus`): modes, time to lock [s] (nan
        while acquiring)."""
        loops = self.sensor_config.loops
        out = {'drive_mode': loops.drive_mode, 'sense_mode': loops.sense_mode}
        if view is not None:
            out['time_to_lock_s'] = view.time_to_lock_s
        return out


def main(args=None) -> int:
    """Entry point of ``ringgyro_node``."""
    files = ros_params_files(sys.argv if args is None else args)
    return spin_main(lambda: RingGyroNode(params_files=files), 'ringgyro_node', args)


if __name__ == '__main__':
    sys.exit(main())
