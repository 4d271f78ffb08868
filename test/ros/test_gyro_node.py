"""The node's pieces in-process: descriptors, parameter validation and application
(private Context, parameter_overrides, spin_once; no other process)."""
import math
import time

import pytest
import rclpy
import rclpy.node
import rclpy.time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu

from ringgyro_ros.parameters import NODE_SCHEMA, SCHEMA
from ringgyro_ros.ros.gyro_node import RingGyroNode


def make_node(**overrides):
    ctx = Context()
    rclpy.init(context=ctx)
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    node = RingGyroNode(context=ctx, parameter_overrides=params)
    return ctx, node


def close(ctx, node):
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def test_every_parameter_declared_with_a_descriptor():
    ctx, node = make_node()
    try:
        for spec in (*SCHEMA, *NODE_SCHEMA):
            d = node.describe_parameter(spec.name)
            assert d.description, spec.name
            assert d.read_only == spec.read_only, spec.name
            if isinstance(spec.default, float) and spec.range:
                assert d.floating_point_range[0].from_value == spec.range[0], spec.name
        assert node.describe_parameter('ring.radius_m').read_only
        assert not node.describe_parameter('drive.v_ac').read_only
    finally:
        close(ctx, node)


def test_unsafe_and_invalid_values_refused_and_old_kept():
    ctx, node = make_node(**{'axes': ['z']})
    try:
        result = node.set_parameters([Parameter('drive.v_dc', value=1e4)])[0]
        assert not result.successful and 'pull-in' in result.reason
        assert node.get_parameter('drive.v_dc').value == 5.0
        result = node.set_parameters([Parameter('drive.v_dc', value=-3.0)])[0]
        assert not result.successful
        result = node.set_parameters([Parameter('input.stale_policy', value='guess')])[0]
        assert not result.successful and 'not one of' in result.reason
        result = node.set_parameters([Parameter('ring.radius_m', value=1e-3)])[0]
        assert not result.successful  # read-only
    finally:
        close(ctx, node)


def test_drive_change_applied_to_the_running_sensor():
    ctx, node = make_node(**{'axes': ['z'], 'output_rate_hz': 500.0})
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        while node.session.sensor is None:
            executor.spin_once(timeout_sec=0.1)
        assert node.set_parameters([Parameter('drive.v_ac', value=0.05)])[0].successful
        assert node.session.sensor.config.electrodes.v_ac_v == 0.05
        assert node.set_parameters([Parameter('output_rate_hz', value=1000.0)])[0].successful
        assert node.session.sensor.config.output_rate_hz == 1000.0
        assert abs(node.timer.timer_period_ns - 5_000_000) < 10     # tick_rate_hz 200 caps the ticks
        assert node.set_parameters([Parameter('tick_rate_hz', value=1000.0)])[0].successful
        assert abs(node.timer.timer_period_ns - 1_000_000) < 10
    finally:
        executor.shutdown()
        close(ctx, node)


def test_restart_after_clock_jump_forgets_old_timeline():
    ctx, node = make_node(**{'axes': ['z']})
    try:
        now = 10**18
        node.session.start(now)
        assert node.session.rate.push(now + 10**8, (0, 0, 0.5), now + 10**8) is None
        node.session.start(now - 5 * 10**9)                  # the clock went back (bag loop)
        assert node.session.rate.push(now - 5 * 10**9 + 10**7, (0, 0, -1.0), now - 5 * 10**9) is None
    finally:
        close(ctx, node)


def test_late_tick_integrates_the_whole_interval_and_counts_an_overrun():
    ctx, node = make_node(**{'axes': ['z']})
    try:
        now = 10**18
        node.session.start(now)
        class LateClock:
            """The node's clock read 50 ms after the start (the tick period is 5 ms)."""

            def now(self):
                return rclpy.time.Time(nanoseconds=now + 50_000_000)

        node.get_clock = LateClock
        node._on_tick()
        assert node.session.stats['overruns'] == 1
        assert node.session.sensor.t_s == 0.05                    # the whole interval integrated
        assert node.session.stats['samples_published'] == 10      # 200 Hz for 50 ms
    finally:
        close(ctx, node)


@pytest.mark.parametrize('kind, fidelity', [('vector3_stamped', 'carrier'), ('twist_stamped', 'carrier'),
                                            ('odometry', 'carrier'), ('imu', 'carrier'),
                                            ('vector3_stamped', 'envelope'), ('imu', 'envelope')])
def test_every_input_type_drives_the_ring(kind, fidelity):
    import time

    from geometry_msgs.msg import TwistStamped, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    cls, set_rate = {
        'vector3_stamped': (Vector3Stamped, lambda m, w: setattr(m.vector, 'z', w)),
        'twist_stamped': (TwistStamped, lambda m, w: setattr(m.twist.angular, 'z', w)),
        'odometry': (Odometry, lambda m, w: setattr(m.twist.twist.angular, 'z', w)),
        'imu': (Imu, lambda m, w: setattr(m.angular_velocity, 'z', w)),
    }[kind]
    ctx, node = make_node(**{'axes': ['z'], 'input.type': kind, 'fidelity': fidelity})
    peer = rclpy.node.Node('rate_source', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(peer)
    got = []
    peer.create_subscription(Imu, 'imu/data_raw', got.append,
                             QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE))
    pub = peer.create_publisher(cls, 'angular_velocity_cmd', 10)
    try:
        end = time.monotonic() + 3.0
        while time.monotonic() < end and not (got and abs(got[-1].angular_velocity.z - 0.4) < 0.004):
            m = cls()
            m.header.stamp = peer.get_clock().now().to_msg()
            set_rate(m, 0.4)
            if kind == 'imu':
                m.linear_acceleration.z = 9.81
                m.linear_acceleration_covariance = [0.04] + [0.0] * 8
            pub.publish(m)
            for _ in range(3):
                executor.spin_once(timeout_sec=0.003)
        assert got and abs(got[-1].angular_velocity.z - 0.4) < 0.004      # within 1 %
        last = got[-1]
        assert last.orientation_covariance[0] == -1.0
        if kind == 'imu':   # input.pass_linear_acceleration (default true) copies the accelerometer
            assert last.linear_acceleration.z == 9.81 and last.linear_acceleration_covariance[0] == 0.04
        else:
            assert last.linear_acceleration_covariance[0] == -1.0
    finally:
        executor.shutdown()
        peer.destroy_node()
        close(ctx, node)


def test_closed_loops_by_default_and_a_drive_they_cannot_hold_refused():
    """The node runs the PLL/AGC and force-to-rebalance; a drive voltage of 0 under pll_agc is refused
    at the parameter (the AGC would have nothing to hold), with the reason, and the old value kept."""
    ctx, node = make_node(**{'axes': ['z']})
    try:
        loops = node.session.config.loops
        assert loops.drive_mode == 'pll_agc' and loops.sense_mode == 'force_rebalance'
        result = node.set_parameters([Parameter('drive.v_ac', value=0.0)])[0]
        assert not result.successful and 'needs a drive to hold' in result.reason
        assert node.get_parameter('drive.v_ac').value == 0.1
        assert node.set_parameters([Parameter('drive.v_ac', value=0.05)])[0].successful
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = time.monotonic() + 20.0
        while node.session.last_sample is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert node.session.last_sample is not None, 'no sample within 20 s'
        ring = node.session.last_sample.rings[0]
        values = node.session.loop_values(node.session.sensor.status()[0])
        assert values['drive_mode'] == 'pll_agc' and values['sense_mode'] == 'force_rebalance'
        assert ring.drive_v_ac_v > 0.0 and isinstance(ring.drive_locked, bool)
        node._on_diagnostics()
        executor.shutdown()
    finally:
        close(ctx, node)


def test_per_ring_diagnostics_report_status_lock_and_time_to_lock():
    """Every ring has its own /diagnostics status with its modes, lock and time to lock: acquiring from
    rest the lock time is nan, then the acquisition's duration (0.25 s at the defaults, docs/model.md
    section 11); the levels follow the ring's status (settling: WARN)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    ctx, node = make_node(**{'axes': ['x', 'z'], 'fidelity': 'envelope', 'start.steady_state': False,
                             'diagnostics.period_s': 0.05})
    listener = rclpy.node.Node('diag_listener', context=ctx)
    got = []
    listener.create_subscription(DiagnosticArray, '/diagnostics', got.append, 50)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(listener)

    def rings(msg):
        return {s.name.rsplit(': ', 1)[1]: (s.level, {kv.key: kv.value for kv in s.values}) for s in msg.status
                if s.name.endswith(' ring')}

    try:
        deadline = time.monotonic() + 30.0
        acquiring = locked = None
        while time.monotonic() < deadline and locked is None:
            executor.spin_once(timeout_sec=0.05)
            while got:
                per_ring = rings(got.pop(0))
                if set(per_ring) != {'x ring', 'z ring'}:
                    continue
                values = [v for _, v in per_ring.values()]
                if acquiring is None and all(v['drive_locked'] == 'false' for v in values):
                    acquiring = per_ring
                if all(v['drive_locked'] == 'true' and v['status'] == 'ok' for v in values):
                    locked = per_ring
        assert acquiring is not None and locked is not None, 'no diagnostics of an acquisition and a lock'
        for level, v in acquiring.values():
            assert v['time_to_lock_s'] == 'nan' and level == DiagnosticStatus.WARN and v['status'] == 'settling'
            assert v['drive_mode'] == 'pll_agc' and v['sense_mode'] == 'force_rebalance'
        for level, v in locked.values():
            assert 0.15 < float(v['time_to_lock_s']) < 0.4 and level == DiagnosticStatus.OK
    finally:
        executor.shutdown()
        listener.destroy_node()
        close(ctx, node)


class SimClock:
    """A peer node that drives the gyro on simulated time: /clock in 5 ms steps, commands on demand."""

    def __init__(self, ctx, node, start_s=100.0):
        from geometry_msgs.msg import Vector3Stamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu

        self.Clock, self.Vector3Stamped = Clock, Vector3Stamped
        self.peer = rclpy.node.Node('sim_clock', context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(node)
        self.executor.add_node(self.peer)
        self.node = node
        self.imu = []
        self.peer.create_subscription(Imu, 'imu/data_raw', self.imu.append,
                                      QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.clock_pub = self.peer.create_publisher(Clock, '/clock', 10)
        self.cmd_pub = None           # Vector3Stamped commands, made on first use
        self.t_ns = int(start_s * 1e9)

    def _stamp(self):
        return rclpy.time.Time(nanoseconds=self.t_ns).to_msg()

    def set(self, t_s):
        self.t_ns = int(t_s * 1e9)
        self.clock_pub.publish(self.Clock(clock=self._stamp()))

    def run(self, seconds, rate_z=None, step_ns=5_000_000):
        """Advance simulated time by ``seconds`` (sending ``rate_z`` [rad/s] each step unless None),
        waiting at each step until the node has seen the new time."""
        for _ in range(round(seconds * 1e9 / step_ns)):
            self.t_ns += step_ns
            self.clock_pub.publish(self.Clock(clock=self._stamp()))
            if rate_z is not None:
                if self.cmd_pub is None:
                    self.cmd_pub = self.peer.create_publisher(self.Vector3Stamped, 'angular_velocity_cmd', 10)
                m = self.Vector3Stamped()
                m.header.stamp = self._stamp()
                m.vector.z = rate_z
                self.cmd_pub.publish(m)
            deadline = time.monotonic() + 2.0
            while self.node.get_clock().now().nanoseconds != self.t_ns and time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.01)
            for _ in range(3):
                self.executor.spin_once(timeout_sec=0.0)

    def close(self):
        self.executor.shutdown()
        self.peer.destroy_node()


@pytest.mark.parametrize('policy, jump_s', [('zero', -50.0), ('hold', -50.0), ('hold', 5.0), ('zero', 5.0)])
def test_clock_jump_while_the_input_is_quiet_restarts_and_keeps_publishing(policy, jump_s):
    """issue 17: a backward /clock jump while no new command has arrived, or stale_policy hold and a
    forward jump while the input is stale, raised IndexError in the tick and the node exited."""
    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'use_sim_time': True,
                             'input.stale_policy': policy})
    sim = SimClock(ctx, node)
    try:
        sim.run(0.5, rate_z=0.3)
        assert node.session.sensor is not None and node.session.rate.state(sim.t_ns) == 'ok'
        if jump_s > 0:
            sim.run(1.0)                                        # commands stop: the input goes stale
            assert node.session.rate.state(sim.t_ns) == 'stale'
        before = len(sim.imu)
        epoch = node.session.epoch_ns
        sim.set(sim.t_ns * 1e-9 + jump_s)
        sim.run(0.5)                                            # no command on the new timeline
        assert node.session.epoch_ns != epoch                           # the rings restarted ...
        after = sim.imu[before:]
        assert len(after) > 50                                  # ... and publish (200 Hz on the new clock)
        rates = [m.angular_velocity.z for m in after[-20:]]
        held = policy == 'hold' or jump_s < 0                   # backwards: the newest rate holds (timeout)
        assert all(abs(w - (0.3 if held else 0.0)) < 0.05 for w in rates), (rates, held)
    finally:
        sim.close()
        close(ctx, node)


@pytest.mark.parametrize('overrides', [{'tick_rate_hz': 1.0}, {'output_rate_hz': 1.0}])
def test_a_tick_period_the_catchup_limit_cannot_hold_is_refused_at_start_and_at_run_time(overrides):
    """issue 17: these gave "clock jumped by +1.000 s" on every tick (2 samples in 12 s) with a limit of 1 s."""
    from ringgyro_ros.errors import ConfigError

    with pytest.raises(ConfigError, match='max_catchup_s'):
        make_node(**{'axes': ['z'], 'max_catchup_s': 1.0, **overrides})
    ctx, node = make_node(**{'axes': ['z'], 'max_catchup_s': 1.0})
    try:
        name, value = next(iter(overrides.items()))
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and 'max_catchup_s' in result.reason
        assert node.get_parameter(name).value == 200.0
        assert node.set_parameters_atomically([Parameter(name, value=value),
                                               Parameter('max_catchup_s', value=2.0)]).successful
        result = node.set_parameters([Parameter('max_catchup_s', value=1.0)])[0]
        assert not result.successful and 'tick period' in result.reason
    finally:
        close(ctx, node)


@pytest.mark.parametrize('overrides', [{'tick_rate_hz': 1.0}, {'output_rate_hz': 1.0}])
def test_the_default_catchup_limit_follows_the_tick_period(overrides):
    """max_catchup_s 0 (the default) is the larger of 1 s and two tick periods: a 1 Hz tick starts as it is,
    and a change of the rate at run time moves the limit with it."""
    ctx, node = make_node(**{'axes': ['z'], **overrides})
    try:
        assert node.get_parameter('max_catchup_s').value == 0.0
    finally:
        close(ctx, node)
    ctx, node = make_node(**{'axes': ['z']})
    try:
        name, value = next(iter(overrides.items()))
        assert node.set_parameters([Parameter(name, value=value)])[0].successful
    finally:
        close(ctx, node)


def test_the_smallest_catchup_limit_publishes():
    """issue 17: max_catchup_s 0.01 published nothing: building the rings took longer than the limit, so
    each first tick read as a clock jump and restarted them, for ever."""
    ctx, node = make_node(**{'axes': ['z'], 'max_catchup_s': 0.01})
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 15.0
        while node.session.stats['samples_published'] < 100 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert node.session.stats['samples_published'] >= 100
    finally:
        executor.shutdown()
        close(ctx, node)


def test_slow_ticks_with_a_catchup_limit_to_match_publish_every_sample():
    """tick_rate_hz 1 with max_catchup_s 2: one tick a second, each publishing its 200 samples."""
    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'tick_rate_hz': 1.0, 'max_catchup_s': 2.0})
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    jumps = []
    node.get_logger().error = lambda text, **kw: jumps.append(text)
    try:
        deadline = time.monotonic() + 15.0
        while node.session.stats['samples_published'] < 400 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert node.session.stats['samples_published'] >= 400 and not jumps, jumps
    finally:
        executor.shutdown()
        close(ctx, node)


def test_an_unusable_frame_id_is_refused_at_start_and_at_run_time():
    from ringgyro_ros.errors import ConfigError

    with pytest.raises(ConfigError, match='frame_id'):
        make_node(**{'axes': ['z'], 'frame_id': ''})
    ctx, node = make_node(**{'axes': ['z']})
    try:
        for bad in ('', 'x' * 65536, 'imu\x07link'):
            result = node.set_parameters([Parameter('frame_id', value=bad)])[0]
            assert not result.successful and 'frame_id' in result.reason and len(result.reason) < 200
        assert node.get_parameter('frame_id').value == 'imu_link'
        assert node.set_parameters([Parameter('frame_id', value='robot1/imu')])[0].successful
        assert node.values['frame_id'] == 'robot1/imu'
    finally:
        close(ctx, node)


def test_integers_are_taken_for_double_parameters_and_stored_as_doubles():
    """issue 17: `-p output_rate_hz:=1000` (rcl types it INTEGER) was refused where the CLIs accept it.
    At start-up (overrides, as -p and params files give them) and by set_parameters; strings still refused."""
    from rclpy.exceptions import InvalidParameterTypeException

    ctx, node = make_node(**{'axes': ['z'], 'output_rate_hz': 1000, 'temperature.k': 310,
                             'electrodes.custom.angle_deg': [0, 90]})
    try:
        for name, value in (('output_rate_hz', 1000.0), ('temperature.k', 310.0)):
            p = node.get_parameter(name)
            assert p.type_ == Parameter.Type.DOUBLE and p.value == value and type(p.value) is float, name
        p = node.get_parameter('electrodes.custom.angle_deg')
        assert p.type_ == Parameter.Type.DOUBLE_ARRAY and list(p.value) == [0.0, 90.0]
        assert node.session.config.output_rate_hz == 1000.0
        for value in (500, 400.0):
            assert node.set_parameters([Parameter('output_rate_hz', value=value)])[0].successful
            p = node.get_parameter('output_rate_hz')
            assert p.type_ == Parameter.Type.DOUBLE and p.value == float(value)
        result = node.set_parameters([Parameter('output_rate_hz', value='fast')])[0]
        assert not result.successful and node.get_parameter('output_rate_hz').value == 400.0
        result = node.set_parameters([Parameter('output_rate_hz', value=20000)])[0]
        assert not result.successful and node.get_parameter('output_rate_hz').value == 400.0
    finally:
        close(ctx, node)
    with pytest.raises(InvalidParameterTypeException):
        make_node(**{'axes': ['z'], 'output_rate_hz': 'fast'})


def test_ros2_param_set_with_an_integer_and_a_float():
    """What `ros2 param set /ring_gyro output_rate_hz 500` sends: an INTEGER ParameterValue."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    ctx, node = make_node(**{'axes': ['z']})
    peer = rclpy.node.Node('param_cli', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(peer)
    client = peer.create_client(SetParameters, '/ring_gyro/set_parameters')
    try:
        assert client.wait_for_service(timeout_sec=10.0)
        for value, expected in ((ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=500), 500.0),
                                (ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=250.0), 250.0)):
            future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(name='output_rate_hz',
                                                                                      value=value)]))
            deadline = time.monotonic() + 10.0
            while not future.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            assert future.result().results[0].successful, future.result().results[0].reason
            p = node.get_parameter('output_rate_hz')
            assert p.type_ == Parameter.Type.DOUBLE and p.value == expected
            assert node.session.config.output_rate_hz == expected
    finally:
        executor.shutdown()
        peer.destroy_node()
        close(ctx, node)


def test_another_node_of_the_same_name_is_reported_once():
    """issue 17: two nodes of the same name published interleaved without a warning. The node finds
    the other in the graph, logs one error naming it, and /diagnostics reports it as an ERROR."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope'})
    errors = []
    logger = node.get_logger()
    original_error = logger.error
    logger.error = lambda text, **kw: errors.append(text)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    diags = []
    other = None
    try:
        executor.spin_once(timeout_sec=0.1)
        other = rclpy.node.Node('ring_gyro', context=ctx)          # a second /ring_gyro joins
        other.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
        executor.add_node(other)

        def reported():
            return any(s.level == DiagnosticStatus.ERROR and 'another node' in s.message
                       for d in diags for s in d.status if s.name.endswith(': sensor'))

        deadline = time.monotonic() + 15.0
        while not (errors and reported()) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert reported(), [s.message for d in diags for s in d.status]
        named = [e for e in errors if '/ring_gyro' in e and 'another node' in e]
        assert len(named) == 1, errors
        end = time.monotonic() + 2.5                                 # further graph checks: no repeat
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert len([e for e in errors if 'another node' in e]) == 1, errors
    finally:
        logger.error = original_error
        executor.shutdown()
        if other is not None:
            other.destroy_node()
        close(ctx, node)


def _accel_of(t_ns):
    """A specific force [m/s^2] that changes at every instant (x strictly increasing)."""
    t = (t_ns - 100 * 10**9) * 1e-9
    return (0.5 * t + 0.01 * math.sin(9.0 * t), 0.2 * math.cos(5.0 * t), 9.81 + 0.3 * t * t)


@pytest.mark.parametrize('interpolation', ['linear', 'hold'])
def test_each_sample_carries_the_acceleration_at_its_own_stamp(interpolation):
    """issue 17: the node copied the last message's linear_acceleration onto every sample of a tick.
    Imu commands at 100 Hz on simulated time (stamped 30 ms ahead of the clock, so every sample lies
    between two of them), output at 200 Hz: each sample's acceleration is the commands' interpolated
    (or held) value at its stamp, to 1e-9, with the covariance of the command in force."""
    import numpy as np
    from sensor_msgs.msg import Imu

    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'use_sim_time': True, 'input.type': 'imu',
                             'input.interpolation': interpolation})
    sim = SimClock(ctx, node)
    pub = sim.peer.create_publisher(Imu, 'angular_velocity_cmd', 100)
    sent_t, sent_a = [], []
    try:
        sim.run(0.005)                                         # the node on simulated time first
        next_cmd = sim.t_ns
        for _ in range(300):                                   # 1.5 s of simulated time
            while next_cmd <= sim.t_ns + 30_000_000:
                m = Imu()
                m.header.stamp = rclpy.time.Time(nanoseconds=next_cmd).to_msg()
                m.angular_velocity.z = 0.3
                a = _accel_of(next_cmd)
                m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = a
                m.linear_acceleration_covariance = [0.04] + [0.0] * 8
                pub.publish(m)
                sent_t.append(next_cmd)
                sent_a.append(a)
                next_cmd += 10_000_000
            deadline = time.monotonic() + 5.0
            while node.session.rate.accepted < len(sent_t) and time.monotonic() < deadline:
                sim.executor.spin_once(timeout_sec=0.01)
            rate = node.session.rate
            assert rate.accepted == len(sent_t), (rate.accepted, rate.refused_future)
            sim.run(0.005)
        samples = [m for m in sim.imu if m.linear_acceleration_covariance[0] != -1.0]
        assert len(samples) > 250, len(sim.imu)
        stamps = np.array([rclpy.time.Time.from_msg(m.header.stamp).nanoseconds for m in samples]) - sent_t[0]
        got = np.array([(m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z)
                        for m in samples])
        t = np.array(sent_t) - sent_t[0]
        a = np.array(sent_a)
        if interpolation == 'linear':
            expected = np.column_stack([np.interp(stamps, t, a[:, k]) for k in range(3)])
            assert len(np.unique(got[:, 0])) == len(samples)
        else:
            expected = a[np.searchsorted(t, stamps, side='right') - 1]
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-9)
        assert all(m.linear_acceleration_covariance[0] == 0.04 for m in samples)
        assert len(samples) >= len(sim.imu) - 2                 # at most the first tick(s) without input
    finally:
        sim.close()
        close(ctx, node)


def test_per_axis_parameters_take_one_value_or_three():
    """issue 15: every imperfection, tolerance and noise setting is one value for all rings or x, y, z."""
    from ringgyro_ros.errors import ConfigError

    ctx, node = make_node(**{'fidelity': 'envelope', 'imperfection.frequency_split_hz': [0.0, 0.05, 0.1],
                             'ring.damping_ratio': 2e-4, 'noise.bias_instability_rad_s': [0.0, 1e-4, 0.0]})
    try:
        d = node.describe_parameter('imperfection.frequency_split_hz')
        assert d.dynamic_typing and 'list of three' in d.description
        rings = [node.session.config.for_axis(axis) for axis in 'xyz']
        assert [x.imperfections.frequency_split_hz for x in rings] == [0.0, 0.05, 0.1]
        assert [x.ring.damping_ratio for x in rings] == [2e-4] * 3
        assert [x.noise.bias_instability_rad_s for x in rings] == [0.0, 1e-4, 0.0]
    finally:
        close(ctx, node)
    with pytest.raises(ConfigError, match='list of three'):
        make_node(**{'imperfection.frequency_split_hz': [0.0, 0.05]})


# ---- issue 15: the specific force and the ambient temperature as inputs --------------------------------------

G_ROW_Z = (2e-3, -1e-3, 5e-4)
"""The z ring's IEEE 1431 g-sensitivity row [rad/s per m/s^2]: its bias is G_ROW_Z . f exactly
(docs/model.md section 13, the parametric layer), so the force the sensor took is read off its output."""
G_SENSITIVE = {'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False,
               'acceleration.g_sensitivity_rad_s_per_m_s2': [0.0] * 6 + list(G_ROW_Z)}


def drive(sim, seconds, publish, step_ns=5_000_000, settle=None):
    """Advance simulated time in 5 ms steps; ``publish(t_ns)`` sends the step's messages (stamped by it);
    each step waits until the node's clock is there, ``settle()`` (if given) holds and every Imu the node
    published has arrived. First it steps until the test's subscription has an Imu (the graph matched:
    reliable but volatile, nothing published before is resent); ``seconds`` then count from there."""
    lost = None

    def done():
        node = sim.node
        if node.get_clock().now().nanoseconds != sim.t_ns or (settle is not None and not settle()):
            return False
        if node.session.sensor is not None and node.session.epoch_ns + round(node.session.sensor.t_s * 1e9) != sim.t_ns:
            return False                                        # the tick at t_ns has not run yet
        return lost is None or len(sim.imu) + lost == node.session.stats['samples_published']

    def step():
        sim.t_ns += step_ns
        sim.clock_pub.publish(sim.Clock(clock=sim._stamp()))
        publish(sim.t_ns)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not done():
            sim.executor.spin_once(timeout_sec=0.01)
        assert done(), f'the node did not take the step to {sim.t_ns} ns'

    deadline = time.monotonic() + 10.0
    while not sim.imu and time.monotonic() < deadline:
        step()
        for _ in range(5):
            sim.executor.spin_once(timeout_sec=0.0)
    assert sim.imu, 'no Imu from the node within 10 s'
    lost = sim.node.session.stats['samples_published'] - len(sim.imu)
    for _ in range(round(seconds * 1e9 / step_ns)):
        step()


def stamp_of(msg):
    return rclpy.time.Time.from_msg(msg.header.stamp).nanoseconds


@pytest.mark.parametrize('source', ['accel_stamped', 'vector3_stamped', 'imu'])
def test_a_constant_specific_force_is_the_sensors_force(source):
    """issue 15: a specific force on linear_acceleration_cmd (AccelStamped or Vector3Stamped), or an Imu
    input's linear_acceleration, is the force the sensor integrates. Independent figures: the bias of the
    configured g-sensitivity, G_z . f (12.25 mrad/s; gravity alone would give 4.9), and a GyroSensor run
    given that force directly, sample for sample."""
    import numpy as np
    from geometry_msgs.msg import AccelStamped, Vector3Stamped
    from sensor_msgs.msg import Imu

    from ringgyro_ros.physics.inputs import BodyInput
    from ringgyro_ros.physics.sensor import GyroSensor

    f = (3.0, -2.0, 8.5)
    overrides = {**G_SENSITIVE, 'use_sim_time': True}
    if source == 'imu':
        overrides['input.type'] = 'imu'
    else:
        overrides['input.acceleration_type'] = source
    ctx, node = make_node(**overrides)
    sim = SimClock(ctx, node)
    rate_pub = (sim.peer.create_publisher(Imu, 'angular_velocity_cmd', 10) if source == 'imu' else
                sim.peer.create_publisher(Vector3Stamped, 'angular_velocity_cmd', 10))
    cls = {'accel_stamped': AccelStamped, 'vector3_stamped': Vector3Stamped}.get(source)
    force_pub = None if cls is None else sim.peer.create_publisher(cls, 'linear_acceleration_cmd', 10)

    def publish(t_ns):
        stamp = rclpy.time.Time(nanoseconds=t_ns).to_msg()
        if source == 'imu':
            m = Imu()
            m.header.stamp = stamp
            m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = f
            rate_pub.publish(m)
            return
        m = Vector3Stamped()
        m.header.stamp = stamp
        rate_pub.publish(m)
        a = cls()
        a.header.stamp = stamp
        v = a.accel.linear if source == 'accel_stamped' else a.vector
        v.x, v.y, v.z = f
        force_pub.publish(a)

    try:
        drive(sim, 0.3, publish)
        assert node.session.force.accepted > 50 and node.session.force.refused == 0
        samples = [m for m in sim.imu if stamp_of(m) >= node.session.epoch_ns + 50_000_000]   # the force well in
        assert len(samples) > 40
        est = np.array([m.angular_velocity.z for m in samples])
        expected = float(np.dot(G_ROW_Z, f))
        np.testing.assert_allclose(est, expected, rtol=1e-9)
        sensor = GyroSensor(node.session.config)
        end_s = (sim.t_ns - node.session.epoch_ns) * 1e-9
        constant = BodyInput.points([0.0, end_s], np.zeros((2, 3)), [f, f])
        direct = {round(s.t_s * 1e9): s.rings[0].estimated_rate_rad_s
                  for s in sensor.advance_to(end_s, (0.0, 0.0, 0.0), body=constant)}
        for m, value in zip(samples, est):
            assert value == pytest.approx(direct[stamp_of(m) - node.session.epoch_ns], rel=1e-9)
    finally:
        sim.close()
        close(ctx, node)


def test_a_temperature_step_on_temperature_cmd_reaches_the_output_through_the_die():
    """issue 15: sensor_msgs/Temperature on temperature_cmd, in degC (its definition): 26.85 degC, then
    36.85 degC (300 K, then 310 K; stamped a step ahead, so the ambient ramps over the 5 ms between the
    last 300 K and the first 310 K), then silence, stale after input.temperature_timeout_s: the last
    ambient holds. Independent figure: the die's first-order response to that ramp (tau = 0.2 s),
    T = 310 - 10 (tau / r) (1 - e^{-r/tau}) e^{-(t - t_b)/tau}, read through the electronics' bias tempco b
    as b (T - 300) (to 1e-6), and the Imu's stamps stay epoch + k * 5 ms throughout."""
    import numpy as np
    from sensor_msgs.msg import Temperature

    tau, b = 0.2, 1e-3
    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False, 'use_sim_time': True,
                             'temperature.time_constant_s': tau, 'temperature.modulus_coefficient_per_k': 0.0,
                             'temperature.bias_coefficient_rad_s_per_k': b, 'input.temperature_timeout_s': 0.1})
    sim = SimClock(ctx, node)
    pub = sim.peer.create_publisher(Temperature, 'temperature_cmd', 10)
    rate_pub = sim.peer.create_publisher(sim.Vector3Stamped, 'angular_velocity_cmd', 10)
    sent = []
    celsius = [26.85]

    def publish(t_ns):
        m = sim.Vector3Stamped()
        m.header.stamp = rclpy.time.Time(nanoseconds=t_ns).to_msg()
        rate_pub.publish(m)
        if celsius[0] is None:
            return
        m = Temperature(temperature=celsius[0], variance=0.0)
        m.header.stamp = rclpy.time.Time(nanoseconds=t_ns + 5_000_000).to_msg()
        pub.publish(m)
        sent.append((t_ns + 5_000_000, celsius[0]))

    def settle():
        return node.session.temperature.accepted == len(sent)

    try:
        drive(sim, 0.2, publish, settle=settle)
        celsius[0] = 36.85
        drive(sim, 1.0, publish, settle=settle)
        celsius[0] = None
        drive(sim, 0.3, publish)
        assert node.session.temperature.state(sim.t_ns) == 'stale' and node.session.temperature.refused == 0
        t_a = max(t for t, c in sent if c == 26.85)
        t_b = min(t for t, c in sent if c == 36.85)
        assert t_b - t_a == 5_000_000
        stamps = np.array([stamp_of(m) for m in sim.imu])
        est = np.array([m.angular_velocity.z for m in sim.imu])
        # the timeline: every 5 ms from the epoch, none missing, none doubled, across the step
        assert np.all((stamps - node.session.epoch_ns) % 5_000_000 == 0) and np.all(np.diff(stamps) == 5_000_000)
        assert stamps[-1] == sim.t_ns and stamps[0] < t_a - 100_000_000
        t = (stamps - t_b) * 1e-9
        r = (t_b - t_a) * 1e-9
        after = 310.0 - 10.0 * (tau / r) * (1.0 - math.exp(-r / tau)) * np.exp(-t / tau)
        u = np.clip(t + r, 0.0, r)                                      # into the ramp
        during = 300.0 + (10.0 / r) * (u - tau * (1.0 - np.exp(-u / tau)))
        die = np.where(t >= 0.0, after, during)
        np.testing.assert_allclose(est, b * (die - 300.0), rtol=1e-6, atol=1e-10)
        assert node.session.sensor.die_temperature_k == pytest.approx(after[-1], abs=1e-9)
    finally:
        sim.close()
        close(ctx, node)


class FakeClock:
    """The node's clock, set by the test (ROS time in ns)."""

    def __init__(self, t_ns):
        self.t_ns = t_ns

    def now(self):
        return rclpy.time.Time(nanoseconds=self.t_ns)


def test_bad_forces_and_temperatures_are_refused_with_a_warning_and_nothing_nan_is_published():
    """issue 15: non-finite or non-physical specific forces, a frame other than input.frame_id, temperatures
    below absolute zero or non-finite: refused, counted in /diagnostics, one throttled warning line per
    input, and the samples published stay finite (on the input's own last good value)."""
    from geometry_msgs.msg import AccelStamped
    from sensor_msgs.msg import Temperature

    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False,
                             'input.frame_id': 'imu_link'})
    clock = FakeClock(10**18)
    node.get_clock = lambda: clock
    warnings, published, diagnostics = [], [], []
    node.get_logger().warning = lambda text, **kw: warnings.append((text, kw))
    node.imu_pub.publish = lambda raw: published.append(deserialize_message(raw, Imu))    # what it publishes: CDR
    node.diag_pub.publish = diagnostics.append

    def accel(x, frame='imu_link'):
        m = AccelStamped()
        m.header.frame_id = frame
        m.accel.linear.x, m.accel.linear.z = x, 9.8
        return m

    try:
        node.session.start(clock.t_ns)
        for bad in (math.nan, math.inf, 1e6):
            node._on_force(accel(bad))
        node._on_force(accel(1.0, frame='base_link'))
        node._on_force(accel(1.0))                                  # a good one
        for celsius in (-300.0, math.nan, 1e4):
            node._on_temperature(Temperature(temperature=celsius))
        clock.t_ns += 50_000_000
        node._on_tick()
        node._on_diagnostics()
        assert node.session.force.accepted == 1 and node.session.force.refused == 4
        assert node.session.force.refused_frame == 1 and node.session.temperature.refused == 3
        texts = [text for text, _ in warnings]
        assert any('specific force on linear_acceleration_cmd refused (non-finite' in t for t in texts)
        assert any("header.frame_id is not input.frame_id 'imu_link': 'base_link'" in t for t in texts)
        assert any('temperature on temperature_cmd refused' in t and 'degC' in t for t in texts)
        assert all('\n' not in t and kw.get('throttle_duration_sec') for t, kw in warnings)
        assert len(published) == 10 and all(math.isfinite(m.angular_velocity.z) for m in published)
        assert node.session.force.value_at(clock.t_ns, clock.t_ns)[0] == (1.0, 0.0, 9.8)
        values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
        assert (values['acceleration_refused'], values['temperature_refused']) == ('4', '3')
        assert values['acceleration_input_state'] == 'ok' and values['temperature_input_state'] == 'no_input'
        assert values['die_temperature_k'] == '300'
    finally:
        close(ctx, node)


def test_an_imu_without_accelerometer_leaves_gravity_and_a_clock_jump_keeps_the_die():
    """An Imu input with linear_acceleration_covariance[0] = -1 (REP-145: no accelerometer) gives no specific
    force (gravity stays); after a clock jump the restarted rings keep the die's temperature and the
    temperature input's state (the ambient held), as the rate's."""
    from sensor_msgs.msg import Imu, Temperature

    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False, 'input.type': 'imu',
                             'temperature.time_constant_s': 0.1})
    clock = FakeClock(10**18)
    node.get_clock = lambda: clock
    try:
        node.session.start(clock.t_ns)
        m = Imu()
        m.linear_acceleration.z = 3.0
        m.linear_acceleration_covariance[0] = -1.0
        node._on_command(m)
        node._on_temperature(Temperature(temperature=46.85))        # 320 K
        assert node.session.rate.accepted == 1 and node.session.force.accepted == 0
        assert node.session.force.value_at(clock.t_ns, clock.t_ns) == ((0.0, 0.0, 9.80665), 'no_input')
        for _ in range(20):
            clock.t_ns += 5_000_000
            node._on_tick()
        die = node.session.sensor.die_temperature_k
        assert die == pytest.approx(320.0 - 20.0 * math.exp(-0.1 / 0.1), abs=1e-9)     # 0.1 s at tau 0.1 s
        clock.t_ns -= 5 * 10**9                                      # the clock jumps back
        node._on_tick()
        assert node.session.stats['time_jumps'] == 1 and node.session.sensor.die_temperature_k == die
        assert node.session.temperature.value_at(clock.t_ns, clock.t_ns) == ((320.0,), 'ok')
        clock.t_ns += 100_000_000
        node._on_tick()
        assert node.session.sensor.die_temperature_k == pytest.approx(320.0 - (320.0 - die) * math.exp(-1.0), abs=1e-6)
    finally:
        close(ctx, node)


@pytest.mark.parametrize('accel, temperature, expected', [
    ('accel_stamped', 'temperature', {'/angular_velocity_cmd', '/linear_acceleration_cmd', '/temperature_cmd'}),
    ('none', 'temperature', {'/angular_velocity_cmd', '/temperature_cmd'}),
    ('vector3_stamped', 'none', {'/angular_velocity_cmd', '/linear_acceleration_cmd'}),
    ('none', 'none', {'/angular_velocity_cmd'}),
])
def test_the_force_and_temperature_topics_can_be_left_unsubscribed(accel, temperature, expected):
    """input.acceleration_type / input.temperature_type none: no subscription, so nothing can change the
    sensor's environment (gravity, temperature.k) by mistake."""
    ctx, node = make_node(**{'axes': ['z'], 'input.acceleration_type': accel, 'input.temperature_type': temperature})
    try:
        assert {s.topic_name for s in node.subscriptions} == expected
        assert node.get_parameter('input.temperature_type').value == temperature
    finally:
        close(ctx, node)


def test_the_sensors_clock_reaches_the_published_stamps_and_lost_samples_are_counted():
    """timing.*: on simulated time, every Imu and RingState stamp is the node's epoch plus the clock's
    stamp of the sample's true instant (each ring's sample_time_s): a regression of the stamps on the
    instants gives the configured drift and offset within six standard errors; the lost samples are not
    published (their instants missing from the grid k / (f (1 + epsilon))) and /diagnostics counts them."""
    import numpy as np
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ringgyro_msgs.msg import RingState

    eps, offset_s = 800e-6, 0.003
    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'use_sim_time': True, 'noise.seed': 3,
                             'timing.clock_error_ppm': 800.0, 'timing.stamp_offset_s': offset_s,
                             'timing.stamp_jitter_s': 2e-5, 'timing.drop_probability': 0.2,
                             'timing.drop_burst_mean': 2.0})
    sim = SimClock(ctx, node)
    states = []
    sim.peer.create_subscription(RingState, 'ring_state', states.append,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    try:
        deadline = time.monotonic() + 10.0           # both subscriptions matched before the first sample
        while (node.imu_pub.get_subscription_count() < 1 or node.state_pub.get_subscription_count() < 1) and (
                time.monotonic() < deadline):
            sim.executor.spin_once(timeout_sec=0.01)
        sim.run(2.0)
        deadline = time.monotonic() + 5.0
        while len(states) < node.session.stats['samples_published'] and time.monotonic() < deadline:
            sim.executor.spin_once(timeout_sec=0.01)
        s = node.session
        assert len(sim.imu) == len(states) == s.stats['samples_published'] > 250
        imu_ns = np.array([stamp_of(m) for m in sim.imu])
        state_ns = np.array([stamp_of(m) for m in states])
        np.testing.assert_array_equal(imu_ns, state_ns)
        assert np.all(np.diff(imu_ns) > 0)
        true = np.array([m.rings[0].sample_time_s for m in states])
        stamp = (state_ns - s.epoch_ns) * 1e-9
        (slope, intercept), cov = np.polyfit(true, stamp, 1, cov=True)
        assert abs(slope - 1.0 - eps) < 6.0 * math.sqrt(cov[0, 0])
        assert abs(intercept - offset_s) < 6.0 * math.sqrt(cov[1, 1])
        k = np.round(true * 200.0 * (1.0 + eps)).astype(int)
        np.testing.assert_allclose(true, k / (200.0 * (1.0 + eps)), rtol=0.0, atol=1e-12)
        taken = s.sensor.clock.samples
        lost = len(np.setdiff1d(np.arange(1, taken + 1), k))
        assert lost == s.stats['samples_dropped'] == taken - len(states) > 0
        sensor_status = s.diagnostics(node.get_clock().now().nanoseconds, node.get_name())[0]
        assert {kv.key: kv.value for kv in sensor_status.values}['samples_dropped'] == str(lost)
    finally:
        sim.close()
        close(ctx, node)


def test_whole_angle_publishes_finite_rates_pattern_angles_and_its_covariance():
    """sense.mode whole_angle in the node: imu/data_raw's rate and covariance (the mode's own noise,
    docs/whole_angle.md section 7) and ring_state's pattern angle, E and Q are finite; the pattern turns at
    -k Omega (k = 1/4) under a commanded rate."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from ringgyro_msgs.msg import RingState

    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'sense.mode': 'whole_angle'})
    peer = rclpy.node.Node('whole_angle_listener', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(peer)
    qos = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
    imu, states = [], []
    peer.create_subscription(Imu, 'imu/data_raw', imu.append, qos)
    peer.create_subscription(RingState, 'ring_state', states.append, qos)
    pub = peer.create_publisher(Vector3Stamped, 'angular_velocity_cmd', 10)
    try:
        end = time.monotonic() + 10.0
        while time.monotonic() < end and len(states) < 60:
            m = Vector3Stamped()
            m.header.stamp = peer.get_clock().now().to_msg()
            m.vector.z = 2.0
            pub.publish(m)
            for _ in range(3):
                executor.spin_once(timeout_sec=0.003)
        assert len(imu) >= 60 and len(states) >= 60
        rings = [s.rings[0] for s in states]
        values = [(r.pattern_angle_rad, r.pattern_energy_m2, r.pattern_quadrature_m2, r.estimated_rate_rad_s)
                  for r in rings]
        assert all(math.isfinite(v) for row in values for v in row)
        assert all(math.isfinite(m.angular_velocity.z) for m in imu)
        assert imu[-1].angular_velocity_covariance[8] == pytest.approx(node.session.sensor.rate_variance())
        assert 0.0 < imu[-1].angular_velocity_covariance[8] < 1e-3
        assert rings[-1].pattern_angle_rad < rings[0].pattern_angle_rad          # turned against the rate
        assert rings[-1].pattern_energy_m2 > 0.0
    finally:
        executor.shutdown()
        peer.destroy_node()
        close(ctx, node)


def test_a_pressure_input_is_subscribed_only_when_asked_and_sets_the_gas_damping():
    """input.pressure_type fluid_pressure subscribes pressure_cmd (sensor_msgs/FluidPressure, Pa); by default
    nothing is (the graph as before). Pressures below zero, non-finite or beyond 10 bar are refused with one
    throttled warning line; a good one moves the rings to a design in that gas, whose damping ratio is the
    closed form's, zeta - zeta_gas + zeta_gas p / p_ref; /diagnostics count them under pressure_*."""
    from sensor_msgs.msg import FluidPressure

    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False})
    try:
        assert '/pressure_cmd' not in {s.topic_name for s in node.subscriptions}
    finally:
        close(ctx, node)
    ctx, node = make_node(**{'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False,
                             'input.pressure_type': 'fluid_pressure', 'pressure.gas_damping_ratio': 5e-5})
    clock = FakeClock(10**18)
    node.get_clock = lambda: clock
    warnings, diagnostics = [], []
    node.get_logger().warning = lambda text, **kw: warnings.append((text, kw))
    node.diag_pub.publish = diagnostics.append
    try:
        assert {s.topic_name: s.msg_type for s in node.subscriptions}['/pressure_cmd'] is FluidPressure
        node.session.start(clock.t_ns)
        for bad in (-1.0, math.nan, 2e6):
            node.receivers['pressure'](FluidPressure(fluid_pressure=bad))
        good = FluidPressure(fluid_pressure=50662.5)
        good.header.stamp = rclpy.time.Time(nanoseconds=clock.t_ns).to_msg()
        node.receivers['pressure'](good)
        for _ in range(10):
            clock.t_ns += 5_000_000
            node._on_tick()
        node._on_diagnostics()
        ring = node.session.sensor.designs[0]
        assert ring.config.pressure.pa == pytest.approx(50662.5)
        assert ring.coeffs.decay_rate_per_s / ring.omega0_rad_s == pytest.approx(1e-4 - 5e-5 + 5e-5 * 0.5, rel=1e-9)
        values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
        assert (values['pressure_accepted'], values['pressure_refused'], values['pressure_input_state']) == \
            ('1', '3', 'ok')
        texts = [text for text, _ in warnings]
        assert any('pressure on pressure_cmd refused' in t and 'in Pa' in t for t in texts)
        assert all('\n' not in t and kw.get('throttle_duration_sec') for t, kw in warnings)
    finally:
        close(ctx, node)
