"""Benchmark of the bag path: ``ringgyro_bag convert`` over a recording, and ``ringgyro_sim --bag``.

Run (after scripts/setup):

    scripts/env python bench/bag_bench.py [--minutes 1] [--fidelity carrier envelope]
    scripts/env python bench/bag_bench.py --goal [--goal-minutes 60] [--repeats 3]
    scripts/env python bench/bag_bench.py --sim-bag-hours 3 [--repeats 2] [--split-minutes 20]

Without ``--goal`` / ``--sim-bag-hours``: writes a 100 Hz Vector3Stamped recording (slow three-axis
manoeuvre) with rosbags, converts it with 1 and 3 rings at the default 200 Hz output (sqlite3 and mcap), in
each fidelity, and prints a Markdown table: recorded seconds / wall seconds of the whole conversion
(reading, simulating, writing), with the peak RSS of the process.

``--goal``: issue 23's case, a ``--goal-minutes`` (60) recording converted with three envelope rings, each
storage ``--repeats`` times, in-process, the wall time split into the sensor's advance (the simulation), the
output's encoding and writing, and the rest (reading, decoding, the input rules).

``--sim-bag-hours H``: issue 24's case, a static bag of H hours (three envelope rings, 200 Hz,
``--profile const:0``) written by the installed ``ringgyro_sim --bag`` in a child process, wall time from
exec to exit and its CPU time (which a loaded machine changes less), each storage ``--repeats`` times; then
``--split-minutes`` of the same run in-process for the simulation's share. Minutes of wall time: only on
request (CI never runs it).

Every row gives the load average (``os.getloadavg``) at its start beside it.
"""
from __future__ import annotations

import argparse
import math
import os
import pathlib
import resource
import sys
import tempfile
import time

from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer

from ringgyro_ros import parameters as cfg
from ringgyro_ros.bag.bagio import typestore
from ringgyro_ros.bag.convert import BagOutput, convert
from ringgyro_ros.physics.sensor import GyroSensor

LOOPS = {'closed': ('pll_agc', 'force_rebalance'), 'open': ('open_loop', 'open_loop')}
"""--loops: (drive.mode, sense.mode); closed is the default configuration."""
STORAGES = ('mcap', 'sqlite3')


def record(path, seconds):
    ts = typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection('/body_rate', 'geometry_msgs/msg/Vector3Stamped', typestore=ts)
        t0 = 1_700_000_000_000_000_000
        for k in range(int(seconds * 100)):
            t = k / 100.0
            m = Vector3Stamped()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t0 + k * 10_000_000, 10**9)
            m.vector.x = 0.2 * math.sin(2 * math.pi * 0.05 * t)
            m.vector.y = 0.1 * math.cos(2 * math.pi * 0.1 * t)
            m.vector.z = 0.5 + 0.3 * math.sin(2 * math.pi * 0.1 * t)
            w.write(c, t0 + k * 10_000_000, serialize_message(m))


def load() -> str:
    return '/'.join(f'{x:.1f}' for x in os.getloadavg())


class Split:
    """Wall time spent in the sensor's advance and in the bag output's writing, while active."""

    def __init__(self):
        self.sim_s = self.write_s = 0.0
        self._saved = []

    def _timed(self, owner, name, attr):
        orig = getattr(owner, name)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return orig(*args, **kwargs)
            finally:
                setattr(self, attr, getattr(self, attr) + time.perf_counter() - t0)

        self._saved.append((owner, name, orig))
        setattr(owner, name, timed)

    def __enter__(self):
        self._timed(GyroSensor, 'advance_blocks', 'sim_s')
        self._timed(BagOutput, 'write_blocks', 'write_s')
        return self

    def __exit__(self, *exc):
        for owner, name, orig in self._saved:
            setattr(owner, name, orig)


def values_for(fidelity, axes, loops):
    return cfg.resolve({'axes': axes, 'fidelity': fidelity, 'drive.mode': LOOPS[loops][0],
                        'sense.mode': LOOPS[loops][1]})


def table(args, tmp):
    record(tmp / 'in', args.minutes * 60)
    print('| fidelity | rings | storage | recorded | wall | speed-up | load |')
    print('|---|---|---|---|---|---|---|')
    for fidelity in args.fidelity:
        for axes in (['z'], ['x', 'y', 'z']):
            for storage in ('sqlite3', 'mcap'):
                out = tmp / f'out-{fidelity}-{len(axes)}-{storage}'
                la = load()
                t0 = time.perf_counter()
                s = convert(tmp / 'in', out, '/body_rate', values_for(fidelity, axes, args.loops), storage)
                wall = time.perf_counter() - t0
                print(f'| {fidelity} | {len(axes)} | {storage} | {s.recorded_s:.1f} s | {wall:.1f} s | '
                      f'{s.recorded_s / wall:.1f}x | {la} |', flush=True)


SPLIT_HEADER = ('| storage | wall | simulation | output (encode + write) | rest (convert: read, decode, input rules) '
                '| load |\n|---|---|---|---|---|---|')


def split_row(storage: str, run) -> None:
    """Run ``run()`` under :class:`Split` and print its row of SPLIT_HEADER's table."""
    la = load()
    with Split() as split:
        t0 = time.perf_counter()
        run()
        wall = time.perf_counter() - t0
    rest = wall - split.sim_s - split.write_s
    print(f'| {storage} | {wall:.2f} s | {split.sim_s:.2f} s ({100 * split.sim_s / wall:.0f} %) | '
          f'{split.write_s:.2f} s | {rest:.2f} s | {la} |', flush=True)


def goal(args, tmp):
    record(tmp / 'in', args.goal_minutes * 60)
    values = values_for('envelope', ['x', 'y', 'z'], args.loops)
    print(f'`ringgyro_bag convert`, {args.goal_minutes:g} min recorded at 100 Hz, 3 envelope rings, 200 Hz out')
    print(SPLIT_HEADER)
    for _ in range(args.repeats):
        for storage in STORAGES:
            split_row(storage, lambda s=storage: convert(tmp / 'in', tmp / f'goal-{s}', '/body_rate', values, s,
                                                         force=True))


def sim_argv(seconds, bag, storage):
    return ['--profile', 'const:0', '--duration', str(seconds), '--fidelity', 'envelope', '--quiet',
            '--param', 'axes:=["x","y","z"]', '--bag', str(bag), '--storage', storage, '--force']


def sim_bag(args, tmp):
    from ament_index_python.packages import get_package_prefix

    from ringgyro_ros.cli import sim

    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_sim'
    seconds = args.sim_bag_hours * 3600.0
    print(f'`ringgyro_sim --bag`, {args.sim_bag_hours:g} h static, 3 envelope rings, 200 Hz, whole process')
    print('| storage | wall | process CPU (user + system) | bag size | peak RSS | load |')
    print('|---|---|---|---|---|---|')
    for _ in range(args.repeats):
        for storage in STORAGES:
            bag = tmp / f'sim-{storage}'
            la = load()
            t0 = time.perf_counter()
            pid = os.fork()
            if pid == 0:  # child: exec the simulator so its rusage is its own
                os.execv(str(exe), [str(exe), *sim_argv(seconds, bag, storage)])
            _, status, usage = os.wait4(pid, 0)
            wall = time.perf_counter() - t0
            size = sum(p.stat().st_size for p in bag.rglob('*') if p.is_file()) / 1e9 if status == 0 else 0.0
            cpu = usage.ru_utime + usage.ru_stime
            print(f'| {storage} | {wall:.1f} s{"" if status == 0 else f" (failed: {status})"} | {cpu:.1f} s | '
                  f'{size:.2f} GB | {usage.ru_maxrss / 1024:.0f} MiB | {la} |', flush=True)
    print(f'\nIn-process, {args.split_minutes:g} min of the same run (the simulation\'s share):')
    print(SPLIT_HEADER)
    for storage in STORAGES:
        argv = sim_argv(args.split_minutes * 60.0, tmp / f'split-{storage}', storage)
        split_row(storage, lambda a=argv: sim.run(sim.build_parser().parse_args(a)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--minutes', type=float, default=1.0)
    ap.add_argument('--fidelity', nargs='+', default=['carrier', 'envelope'])
    ap.add_argument('--loops', choices=sorted(LOOPS), default='closed')
    ap.add_argument('--goal', action='store_true', help="issue 23's convert case (module docstring)")
    ap.add_argument('--goal-minutes', type=float, default=60.0)
    ap.add_argument('--sim-bag-hours', type=float, default=None, help="issue 24's ringgyro_sim --bag case")
    ap.add_argument('--split-minutes', type=float, default=20.0)
    ap.add_argument('--repeats', type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        if args.goal:
            goal(args, tmp)
        if args.sim_bag_hours is not None:
            sim_bag(args, tmp)
        if not args.goal and args.sim_bag_hours is None:
            table(args, tmp)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f'\npeak RSS of the benchmark process: {rss:.0f} MiB', file=sys.stderr)


if __name__ == '__main__':
    main()
