"""The node's pieces in-process: descriptors, parameter validation and application
(private Context, parameter_overrides, spin_once; no other process)."""
import time

import pytest
import rclpy
import rclpy.node
import rclpy.time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from ringgyro_ros.config import NODE_SCHEMA, SCHEMA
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
        while node.sensor is None:
            executor.spin_once(timeout_sec=0.1)
        assert node.set_parameters([Parameter('drive.v_ac', value=0.05)])[0].successful
        assert node.sensor.config.electrodes.v_ac_v == 0.05
        assert node.set_parameters([Parameter('output_rate_hz', value=1000.0)])[0].successful
        assert node.sensor.config.output_rate_hz == 1000.0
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
        node._start(now)
        assert node.buffer.push(now + 10**8, (0, 0, 0.5), now + 10**8) is None
        node._start(now - 5 * 10**9)                  # the clock went back (bag loop)
        assert node.buffer.push(now - 5 * 10**9 + 10**7, (0, 0, -1.0), now - 5 * 10**9) is None
    finally:
        close(ctx, node)


def test_late_tick_integrates_the_whole_interval_and_counts_an_overrun():
    ctx, node = make_node(**{'axes': ['z']})
    try:
        now = 10**18
        node._start(now)
        class LateClock:
            """The node's clock read 50 ms after the start (the tick period is 5 ms)."""

            def now(self):
                return rclpy.time.Time(nanoseconds=now + 50_000_000)

        node.get_clock = LateClock
        node._on_tick()
        assert node.stats['overruns'] == 1
        assert node.sensor.t_s == 0.05                    # the whole interval integrated
        assert node.stats['samples_published'] == 10      # 200 Hz for 50 ms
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
        loops = node.sensor_config.loops
        assert loops.drive_mode == 'pll_agc' and loops.sense_mode == 'force_rebalance'
        result = node.set_parameters([Parameter('drive.v_ac', value=0.0)])[0]
        assert not result.successful and 'needs a drive to hold' in result.reason
        assert node.get_parameter('drive.v_ac').value == 0.1
        assert node.set_parameters([Parameter('drive.v_ac', value=0.05)])[0].successful
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = time.monotonic() + 20.0
        while node._last_samples is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert node._last_samples is not None, 'no sample within 20 s'
        ring = node._last_samples.rings[0]
        values = node._loop_values(node.sensor.status()[0])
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
