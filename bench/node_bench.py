"""Benchmark of the live node: CPU use, integration real-time factor, command latency.

Run (after scripts/setup):

    scripts/env python bench/node_bench.py [--seconds 10] [--fidelity carrier envelope] [--no-aux-topics]
                                           [--rings 1 3] [--rates 200 1000] [--bare]

For 1 and 3 axes at 200 Hz and 1 kHz output it starts ``ringgyro_node`` (resolved like
``ros2 run``), feeds it 100 Hz Vector3Stamped commands for ``--seconds``, and reports:

- CPU: the node process's user + system time over the window divided by wall time
  (1.0 = one full core), from /proc/PID/stat;
- RTF: simulated seconds per second of integration wall time, from /diagnostics;
- latency: from publishing a rate step (0 -> 1 rad/s on every axis) to receiving the
  first Imu whose z reading moved by 5% of the step (median of 5 steps).

``--bare`` adds, for each rings/rate row, a bare rclpy publisher of the same stream (a child process: one
200 Hz timer, each tick publishing the Imu messages that fell due and every ``ring_state_rate_hz``-th
RingState, reliable, no sensor): ``objects`` builds each message as Python objects (``imu_message`` /
``ring_state_message`` from a fixed sample) and publishes them; ``bytes`` publishes the same messages'
serialized bytes, made once. Its CPU is measured as the node's, with the bench's subscriber attached.

``--tick-cost`` measures instead, in this process, the process CPU time of a tick's publishing (3 envelope
rings, 1 kHz, 5 ms ticks, noise on; a subscriber in the process so that DDS delivers): the object path
(``imu_message`` / ``ring_state_message`` per sample, published as objects) against the serialized one
(``imu_runs`` / ``ring_state_runs`` for the tick, published as bytes), and the sensor's own tick, over
``--seconds`` of ticks each; CPU time, not wall time, so that a loaded machine changes it less.

Prints a Markdown table (the one in docs/performance.md), the load average at each row's start beside it.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import signal
import statistics
import subprocess
import sys
import time

import rclpy
from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3, Vector3Stamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

ROOT = pathlib.Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


class Driver:
    def __init__(self):
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = Node('ringgyro_bench', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.imu = []
        self.rtf = None
        self.node.create_subscription(Imu, 'imu/data_raw', lambda m: self.imu.append((time.monotonic(), m)), qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diag, qos)
        self.pub = self.node.create_publisher(Vector3Stamped, 'angular_velocity_cmd', 10)
        self.value = 0.0
        self.node.create_timer(0.01, self.publish)

    def _diag(self, msg):
        for s in msg.status:
            for kv in s.values:
                if kv.key == 'real_time_factor':
                    self.rtf = float(kv.value)

    def publish(self):
        m = Vector3Stamped()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.vector = Vector3(x=self.value, y=self.value, z=self.value)
        self.pub.publish(m)

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


LATENCY_THRESHOLD_RAD_S = 0.05
"""The latency ends at the first Imu that moved by 5 % of the 1 rad/s step: 5 times the per-sample
noise of the default (force-to-rebalance) sensor, 0.0099 rad/s (15 times the open loop's 3.4e-3), so
noise does not end it early."""


LOOPS = {'closed': ('pll_agc', 'force_rebalance'), 'open': ('open_loop', 'open_loop')}
"""--loops: (drive.mode, sense.mode); closed is the default configuration."""


def measure(axes, rate_hz, seconds, fidelity, loops='closed', extra=()):
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_node'
    axes_arg = '[' + ','.join(f'"{a}"' for a in axes) + ']'  # a bare y is a YAML boolean
    proc = subprocess.Popen([str(exe), '--ros-args', '--params-file', str(ROOT / 'config' / 'ringgyro.yaml'),
                             '-p', f'axes:={axes_arg}', '-p', f'output_rate_hz:={rate_hz}',
                             '-p', f'fidelity:={fidelity}', '-p', f'drive.mode:={LOOPS[loops][0]}',
                             '-p', f'sense.mode:={LOOPS[loops][1]}', *extra, '--log-level', 'warn'])
    d = Driver()
    try:
        d.spin(3.0)  # discovery and start-up
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        d.spin(seconds)
        cpu = (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
        latencies = []
        for k in range(5):
            target = 1.0 if k % 2 == 0 else 0.0
            base = d.imu[-1][1].angular_velocity.z
            d.value = target
            t_pub = time.monotonic()
            d.publish()
            start = len(d.imu)
            end = t_pub + 1.0
            hit = None
            while hit is None and time.monotonic() < end:
                d.ex.spin_once(timeout_sec=0.001)
                for t_rx, m in d.imu[start:]:
                    if abs(m.angular_velocity.z - base) > LATENCY_THRESHOLD_RAD_S:
                        hit = t_rx
                        break
            if hit is not None:
                latencies.append(hit - t_pub)
            d.spin(0.5)
        return cpu, d.rtf, statistics.median(latencies) if latencies else float('nan')
    finally:
        d.close()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)


def bare_publisher(mode: str, rings: int, rate_hz: float) -> None:
    """The child of ``--bare``: publish the node's stream shape (module docstring) until SIGINT."""
    from rclpy.serialization import serialize_message

    from ringgyro_msgs.msg import RingState
    from ringgyro_ros.formats import messages
    from ringgyro_ros.physics.samples import RingSample, SensorSample

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    rclpy.init()
    node = Node('ringgyro_bare')
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    imu_pub = node.create_publisher(Imu, 'imu/data_raw', qos)
    state_pub = node.create_publisher(RingState, 'ring_state', qos)
    ring = {f: 0.0 for f in RingSample.__dataclass_fields__}
    ring.update(status=0, status_message='', drive_locked=True)
    sample = SensorSample(0.0, [RingSample(**dict(ring, axis=a)) for a in 'xyz'[:rings]])
    per_tick = max(1, round(rate_hz / 200.0))
    every = max(1, round(rate_hz / 200.0))
    count = 0
    imu_raw = serialize_message(messages.imu_message(0, 'imu_link', sample, 1e-6))
    state_raw = serialize_message(messages.ring_state_message(0, 'imu_link', sample))

    def tick():
        nonlocal count
        stamp = node.get_clock().now().nanoseconds
        for _ in range(per_tick):
            if mode == 'objects':
                imu_pub.publish(messages.imu_message(stamp, 'imu_link', sample, 1e-6))
                if count % every == 0:
                    state_pub.publish(messages.ring_state_message(stamp, 'imu_link', sample))
            else:
                imu_pub.publish(imu_raw)
                if count % every == 0:
                    state_pub.publish(state_raw)
            count += 1

    node.create_timer(1.0 / 200.0, tick)
    rclpy.spin(node)


def measure_bare(mode, rings, rate_hz, seconds):
    proc = subprocess.Popen([sys.executable, __file__, '--bare-child', mode, str(rings), str(rate_hz)])
    d = Driver()
    try:
        d.spin(3.0)
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        d.spin(seconds)
        return (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
    finally:
        d.close()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)


def tick_cost(seconds: float, repeats: int) -> None:
    """``--tick-cost`` (module docstring)."""
    import numpy as np

    from ringgyro_msgs.msg import RingState
    from ringgyro_ros import parameters as cfg
    from ringgyro_ros.formats import cdr, messages
    from ringgyro_ros.physics.sensor import GyroSensor, sensor_samples

    rclpy.init()
    node = Node('ringgyro_tick_cost')
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    imu_pub = node.create_publisher(Imu, 'imu/data_raw', qos)
    state_pub = node.create_publisher(RingState, 'ring_state', qos)
    got = []
    node.create_subscription(Imu, 'imu/data_raw', got.append, qos)
    config = cfg.sensor_config(cfg.resolve({'axes': ['x', 'y', 'z'], 'fidelity': 'envelope', 'output_rate_hz': 1000.0}))
    sensor = GyroSensor(config, (0.1, 0.2, 0.3))
    variance, frame = sensor.rate_variance(), 'imu_link'
    ticks = int(seconds * 200)
    tick = 0

    def advance():
        nonlocal tick
        tick += 1
        return sensor.advance_blocks(tick * 0.005, (0.1, 0.2, 0.3))

    def objects(times, blocks, stamps):
        for k, sample in enumerate(sensor_samples(times, blocks)):
            imu_pub.publish(messages.imu_message(int(stamps[k]), frame, sample, variance))
            if k == 0:
                state_pub.publish(messages.ring_state_message(int(stamps[k]), frame, sample))

    def serialized(times, blocks, stamps):
        for raw in cdr.messages_bytes(messages.imu_runs(stamps, frame.encode(), blocks, variance)):
            imu_pub.publish(raw)
        state = cdr.messages_bytes(messages.ring_state_runs(stamps, frame.encode(), blocks))    # as the node: one due
        state_pub.publish(state[0])

    print('| per 5 ms tick (3 rings, 1 kHz: 5 Imu, 1 RingState) | process CPU per tick | cores at 200 ticks/s | load |')
    print('|---|---|---|---|')
    for _ in range(repeats):
        for name, publish in (('the sensor alone (advance_blocks)', None), ('objects: build + publish', objects),
                              ('serialized: encode + publish', serialized)):
            la = '/'.join(f'{x:.1f}' for x in os.getloadavg())
            used = 0.0
            for _ in range(ticks):
                c0 = time.process_time()
                times, blocks = advance()
                if publish is not None:
                    c1 = time.process_time()
                    publish(times, blocks, 1_700_000_000_000_000_000 + np.rint(times * 1e9).astype(np.int64))
                    used += time.process_time() - c1
                else:
                    used += time.process_time() - c0
                rclpy.spin_once(node, timeout_sec=0)
            per_tick = used / ticks
            print(f'| {name} | {per_tick * 1e6:.0f} us | {per_tick * 200:.3f} | {la} |', flush=True)
    node.destroy_node()
    rclpy.shutdown()


def main():
    if len(sys.argv) == 5 and sys.argv[1] == '--bare-child':
        bare_publisher(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--fidelity', nargs='+', default=['carrier', 'envelope'])
    ap.add_argument('--loops', choices=sorted(LOOPS), default='closed')
    ap.add_argument('--rings', type=int, nargs='+', choices=[1, 3], default=[1, 3])
    ap.add_argument('--rates', type=float, nargs='+', default=[200.0, 1000.0])
    ap.add_argument('--bare', action='store_true', help='also a bare rclpy publisher of the same stream')
    ap.add_argument('--tick-cost', action='store_true', help="a tick's publishing CPU in-process, instead")
    ap.add_argument('--repeats', type=int, default=3, help='--tick-cost repeats')
    ap.add_argument('--no-aux-topics', action='store_true',
                    help='input.acceleration_type and input.temperature_type none: only the rate is subscribed')
    args = ap.parse_args()
    extra = (['-p', 'input.acceleration_type:=none', '-p', 'input.temperature_type:=none']
             if args.no_aux_topics else [])
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if args.tick_cost:
        tick_cost(args.seconds, args.repeats)
        return
    print('| fidelity | rings | output | node CPU (cores) | integration RTF | command-to-Imu latency | load |')
    print('|---|---|---|---|---|---|---|')
    for rings in args.rings:
        axes = ['x', 'y', 'z'][-rings:]
        for rate in args.rates:
            for fidelity in args.fidelity:
                la = '/'.join(f'{x:.1f}' for x in os.getloadavg())
                cpu, rtf, lat = measure(axes, rate, args.seconds, fidelity, args.loops, extra)
                print(f'| {fidelity} | {len(axes)} | {rate:g} Hz | {cpu:.2f} | {rtf:.2f}x | {lat * 1e3:.1f} ms '
                      f'| {la} |', flush=True)
            if args.bare:
                for mode in ('objects', 'bytes'):
                    la = '/'.join(f'{x:.1f}' for x in os.getloadavg())
                    cpu = measure_bare(mode, rings, rate, args.seconds)
                    print(f'| bare rclpy publisher, {mode} | {rings} | {rate:g} Hz | {cpu:.2f} | | | {la} |',
                          flush=True)

if __name__ == '__main__':
    main()
