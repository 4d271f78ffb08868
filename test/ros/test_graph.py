"""Graph tests: the real ringgyro_node executable, started as a process the way
`ros2 run` resolves it, driven by a test node on a private Context."""
import math
import os
import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from ament_index_python.packages import get_package_prefix
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3, Vector3Stamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from ringgyro_msgs.msg import RingSample, RingState

ROOT = pathlib.Path(__file__).resolve().parents[2]
PARAMS = ROOT / 'config' / 'ringgyro.yaml'
RATE_HZ = 200.0
assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def executable(name):
    return str(pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / name)


def start_node(*extra):
    return subprocess.Popen([executable('ringgyro_node'), '--ros-args', '--params-file', str(PARAMS),
                             '-p', f'output_rate_hz:={RATE_HZ}', *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(proc, timeout=10.0):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None


class Harness:
    """A test node: publishes commands (and /clock), records everything the gyro says."""

    def __init__(self, name):
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = Node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.imu, self.states, self.diags = [], [], []
        self.node.create_subscription(Imu, 'imu/data_raw', lambda m: self.imu.append((time.monotonic(), m)), qos)
        self.node.create_subscription(RingState, 'ring_state', self.states.append, qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, qos)
        self.cmd_pub = self.node.create_publisher(Vector3Stamped, 'angular_velocity_cmd', 10)
        self.clock_pub = self.node.create_publisher(Clock, '/clock', 10)
        self.command = (0.0, 0.0, 0.0)
        self.publishing = True
        self.sim_time_ns = None
        self.node.create_timer(0.01, self._tick)

    def _tick(self):
        if self.sim_time_ns is not None:
            self.sim_time_ns += 10_000_000
            self.clock_pub.publish(Clock(clock=Time(sec=self.sim_time_ns // 10**9,
                                                    nanosec=self.sim_time_ns % 10**9)))
            stamp = Time(sec=self.sim_time_ns // 10**9, nanosec=self.sim_time_ns % 10**9)
        else:
            stamp = self.node.get_clock().now().to_msg()
        if not self.publishing:
            return
        msg = Vector3Stamped()
        msg.header.stamp = stamp
        msg.header.frame_id = 'imu_link'
        msg.vector = Vector3(x=self.command[0], y=self.command[1], z=self.command[2])
        self.cmd_pub.publish(msg)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, cond, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return cond()

    def set_parameter(self, name, value):
        client = self.node.create_client(SetParameters, '/ring_gyro/set_parameters')
        assert client.wait_for_service(timeout_sec=10.0)
        req = SetParameters.Request()
        req.parameters = [ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                         double_value=value))]
        future = client.call_async(req)
        assert self.spin_until(future.done, 10.0)
        self.node.destroy_client(client)
        return future.result().results[0]

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture(scope='module')
def node():
    """One ringgyro_node process and its driver for the module (starting one takes seconds)."""
    proc = start_node()
    h = Harness('gyro_test_driver')
    try:
        assert h.spin_until(lambda: len(h.imu) > 10, 20.0), 'no Imu from ringgyro_node'
        yield h, proc
    finally:
        h.close()
        code = stop(proc)
        out = proc.stdout.read()
        assert code == 0, out
        assert 'Traceback' not in out, out


@pytest.fixture
def graph(node):
    """The shared node as each test finds it, whatever ran before: its driver publishing a rest command,
    the drive at its configured voltages. A test sets what it needs and counts from its own start."""
    h, proc = node
    h.command = (0.0, 0.0, 0.0)
    h.publishing = True
    yield h, proc
    h.command = (0.0, 0.0, 0.0)
    h.publishing = True


def sensor_values(h):
    """The latest 'ring_gyro: sensor' diagnostics values received ({} before the first)."""
    for d in reversed(h.diags):
        for st in d.status:
            if st.name == 'ring_gyro: sensor':
                return {kv.key: kv.value for kv in st.values}
    return {}


def z_rates(h, n):
    return [m.angular_velocity.z for _, m in h.imu[-n:]]


def test_follows_commanded_rate_and_rep145(graph):
    h, _ = graph
    h.command = (0.0, 0.0, 0.5)
    h.spin_for(1.0)                              # 24 time constants of the open-loop sense mode
    rates = z_rates(h, 40)
    assert abs(np.mean(rates) - 0.5) < 0.01, rates[-5:]   # 2 %, on the mean: the default sensor is noisy
    _, m = h.imu[-1]
    assert m.header.frame_id == 'imu_link'
    assert m.orientation_covariance[0] == -1.0
    assert m.linear_acceleration_covariance[0] == -1.0
    # REP-145 covariance from the configured noise; the samples scatter by about its root
    variance = m.angular_velocity_covariance[8]
    assert variance > 0.0 and m.angular_velocity_covariance[0] == variance
    assert 0.3 < np.std(rates) / np.sqrt(variance) < 3.0
    assert abs(m.angular_velocity.x) < 10 * np.sqrt(variance) and abs(m.angular_velocity.y) < 10 * np.sqrt(variance)


def test_stamps_strictly_increasing_and_rate(graph):
    """The stamps on the output grid, strictly increasing; and the node keeps real time: over 2.5 s the
    samples received span as much stamped time as received time. (The messages queued before the window
    arrive in a burst at its start, so the receive count alone over-reads the rate: they are skipped.)"""
    h, _ = graph
    h.imu.clear()
    h.spin_for(2.5)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in h.imu]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert all(abs((b - a) - 1e9 / RATE_HZ) < 1e3 for a, b in zip(stamps, stamps[1:]))  # on the output grid
    t0 = h.imu[0][0] + 0.25
    kept = [(r, s) for (r, _), s in zip(h.imu, stamps) if r >= t0]
    received_s = kept[-1][0] - kept[0][0]
    stamped_s = (kept[-1][1] - kept[0][1]) * 1e-9
    assert len(kept) > 1.5 * RATE_HZ
    assert stamped_s == pytest.approx(received_s, rel=0.05, abs=0.05)


def test_drive_voltage_change_shows_in_ring_state(graph):
    h, _ = graph
    before = h.states[-1].rings[2].drive_amplitude_m
    result = h.set_parameter('drive.v_ac', 0.05)
    try:
        assert result.successful, result.reason
        h.spin_for(0.6)
        after = h.states[-1].rings[2].drive_amplitude_m
        assert after == pytest.approx(before / 2, rel=0.02)
    finally:
        assert h.set_parameter('drive.v_ac', 0.1).successful      # config/ringgyro.yaml's
        h.spin_for(0.6)


def test_unsafe_voltage_refused_with_reason(graph):
    h, _ = graph
    result = h.set_parameter('drive.v_dc', 1e4)
    assert not result.successful and 'pull-in' in result.reason
    h.spin_for(0.2)
    # the refused value had no effect: no pull-in, the drive where it was
    assert all(r.status != RingSample.STATUS_PULL_IN for r in h.states[-1].rings)
    assert h.states[-1].rings[2].drive_amplitude_m == pytest.approx(5.15e-8, rel=0.02)


def test_nan_input_survived(graph):
    h, proc = graph
    h.command = (0.0, 0.0, 0.5)
    h.spin_for(0.2)
    h.command = (0.0, 0.0, math.nan)
    h.spin_for(0.3)
    h.command = (0.0, 0.0, 0.5)
    n = len(h.imu)
    h.spin_for(0.5)
    assert proc.poll() is None
    assert len(h.imu) > n + 50
    assert all(math.isfinite(m.angular_velocity.z) for _, m in h.imu)


def test_diagnostics(graph):
    """The sensor's and each ring's diagnostics; a non-finite command is counted as refused (counted from
    this test's own start: the node is shared with the module's other tests)."""
    h, _ = graph
    h.diags.clear()
    assert h.spin_until(lambda: len(h.diags) >= 1, 5.0)
    refused_before = int(sensor_values(h).get('refused_nonfinite', 0))
    h.command = (0.0, 0.0, math.nan)
    try:
        assert h.spin_until(lambda: int(sensor_values(h).get('refused_nonfinite', -1)) > refused_before, 10.0), \
            (refused_before, sensor_values(h))
    finally:
        h.command = (0.0, 0.0, 0.0)
    names = {s.name: s for s in h.diags[-1].status}
    sensor = names['ring_gyro: sensor']
    values = {kv.key: kv.value for kv in sensor.values}
    for key in ('real_time_factor', 'overruns', 'input_state', 'pull_in_margin', 'refused_nonfinite'):
        assert key in values
    assert float(values['real_time_factor']) > 1.0
    assert sensor.hardware_id == 'ringgyro'
    for axis in 'xyz':
        ring = names[f'ring_gyro: {axis} ring']
        assert {kv.key for kv in ring.values} >= {'settling', 'saturated', 'min_gap_m'}


def test_specific_force_and_temperature_inputs_in_the_graph(graph):
    """issue 15: the node subscribes linear_acceleration_cmd (AccelStamped by default) and temperature_cmd
    (sensor_msgs/Temperature); bad messages there are refused and counted in /diagnostics, good ones
    taken, the node stays up and publishes nothing non-finite."""
    from geometry_msgs.msg import AccelStamped
    from sensor_msgs.msg import Temperature

    h, proc = graph
    for topic, type_name in (('/linear_acceleration_cmd', 'geometry_msgs/msg/AccelStamped'),
                             ('/temperature_cmd', 'sensor_msgs/msg/Temperature')):
        assert h.spin_until(lambda t=topic: h.node.get_subscriptions_info_by_topic(t), 10.0), topic
        assert {i.topic_type for i in h.node.get_subscriptions_info_by_topic(topic)} == {type_name}
    accel_pub = h.node.create_publisher(AccelStamped, 'linear_acceleration_cmd', 10)
    temp_pub = h.node.create_publisher(Temperature, 'temperature_cmd', 10)
    keys = ('acceleration_refused', 'acceleration_accepted', 'temperature_refused', 'temperature_accepted')
    h.diags.clear()
    assert h.spin_until(lambda: sensor_values(h), 5.0)
    before = {k: int(sensor_values(h).get(k, 0)) for k in keys}
    n = len(h.imu)

    def counted():
        v = sensor_values(h)
        return all(int(v.get(k, 0)) > before[k] for k in keys)

    end = time.monotonic() + 10.0
    while time.monotonic() < end and not counted():
        stamp = h.node.get_clock().now().to_msg()
        for x in (math.nan, 0.1):
            m = AccelStamped()
            m.header.stamp = stamp
            m.accel.linear.x, m.accel.linear.z = x, 9.8
            accel_pub.publish(m)
        for celsius in (-300.0, 27.0):
            m = Temperature(temperature=celsius)
            m.header.stamp = stamp
            temp_pub.publish(m)
        h.spin_for(0.05)
    assert counted(), (before, sensor_values(h))
    assert proc.poll() is None and len(h.imu) > n
    assert all(math.isfinite(m.angular_velocity.z) for _, m in h.imu)
    h.node.destroy_publisher(accel_pub)
    h.node.destroy_publisher(temp_pub)


def test_stale_input_reported(graph):
    h, _ = graph
    h.command = (0.0, 0.0, 0.5)
    assert h.spin_until(lambda: len(h.imu) > 20 and np.mean(z_rates(h, 20)) > 0.45, 5.0), z_rates(h, 20)
    h.publishing = False
    h.diags.clear()
    try:
        assert h.spin_until(lambda: any(s.message == 'input timeout' for d in h.diags for s in d.status), 5.0)
        # decaying toward zero (stale policy "zero"), in the samples published after the timeout
        assert h.spin_until(lambda: abs(h.imu[-1][1].angular_velocity.z) < 0.4, 5.0), z_rates(h, 5)
    finally:
        h.publishing = True
