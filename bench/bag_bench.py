"""Benchmark of ringgyro_bag convert: speed-up over real time for a one-minute recording.

Run (after scripts/setup):

    scripts/env python bench/bag_bench.py [--minutes 1]

Writes a 100 Hz Vector3Stamped recording (slow three-axis manoeuvre) with rosbags,
converts it with 1 and 3 rings at the default 200 Hz output (sqlite3 and mcap), in each
fidelity, and
prints a Markdown table: recorded seconds / wall seconds of the whole conversion
(reading, simulating, writing), with the peak RSS of the process.
"""
from __future__ import annotations

import argparse
import math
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
from ringgyro_ros.bag.convert import convert

LOOPS = {'closed': ('pll_agc', 'force_rebalance'), 'open': ('open_loop', 'open_loop')}
"""--loops: (drive.mode, sense.mode); closed is the default configuration."""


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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--minutes', type=float, default=1.0)
    ap.add_argument('--fidelity', nargs='+', default=['carrier', 'envelope'])
    ap.add_argument('--loops', choices=sorted(LOOPS), default='closed')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        record(tmp / 'in', args.minutes * 60)
        print('| fidelity | rings | storage | recorded | wall | speed-up |')
        print('|---|---|---|---|---|---|')
        for fidelity in args.fidelity:
            for axes in (['z'], ['x', 'y', 'z']):
                for storage in ('sqlite3', 'mcap'):
                    values = cfg.resolve({'axes': axes, 'fidelity': fidelity, 'drive.mode': LOOPS[args.loops][0],
                                          'sense.mode': LOOPS[args.loops][1]})
                    out = tmp / f'out-{fidelity}-{len(axes)}-{storage}'
                    t0 = time.perf_counter()
                    s = convert(tmp / 'in', out, '/body_rate', values, storage)
                    wall = time.perf_counter() - t0
                    print(f'| {fidelity} | {len(axes)} | {storage} | {s.recorded_s:.1f} s | {wall:.1f} s | '
                          f'{s.recorded_s / wall:.1f}x |', flush=True)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f'\npeak RSS of the benchmark process: {rss:.0f} MiB', file=sys.stderr)


if __name__ == '__main__':
    main()
