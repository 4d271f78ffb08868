"""ringgyro_sim --bag as a user runs it: a static bag for an Allan-variance tool, wall time including
process start, the bag's size and the child's peak memory, extrapolated to a target duration.

Run (after scripts/setup, in a shell where scripts/env has set up the environment):

    scripts/env python bench/bag_out_bench.py [--minutes 10] [--storage mcap sqlite3] [--csv] [--target-h 3]
                                              [--rings 3]

Each case runs the installed ``ringgyro_sim`` (default configuration: three rings unless ``--rings 1`` (z),
200 Hz, closed loops;
``--profile const:0``, envelope fidelity, noise on) in a child process writing ``--bag`` (/imu/data_raw,
/ring_state, /imu/truth) and, with ``--csv``, the same run writing only the CSV, for the bag's share of
the cost. The extrapolation to ``--target-h`` hours is linear in the simulated time (the run streams:
its memory does not grow with the duration, which the RSS column shows across durations).
"""
from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
import time

from ament_index_python.packages import get_package_prefix

AXES = {1: '["z"]', 3: '["x","y","z"]'}


def run_case(exe, minutes: float, storage: str | None, rings: int = 3):
    """(wall [s], output size [MB], peak RSS [MiB], exit status) of one run; ``storage`` None: CSV only."""
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / ('bag' if storage else 'out.csv')
        argv = [str(exe), '--profile', 'const:0', '--duration', str(minutes * 60.0), '--fidelity', 'envelope',
                '--quiet', '--param', f'axes:={AXES[rings]}']
        argv += ['--bag', str(out), '--storage', storage] if storage else ['--out', str(out)]
        t0 = time.perf_counter()
        pid = os.fork()
        if pid == 0:  # child: exec the simulator so its rusage is its own
            os.execv(str(exe), argv)
        _, status, usage = os.wait4(pid, 0)
        wall = time.perf_counter() - t0
        paths = out.rglob('*') if out.is_dir() else [out]
        size_mb = sum(p.stat().st_size for p in paths if p.is_file()) / 1e6 if status == 0 else 0.0
    return wall, size_mb, usage.ru_maxrss / 1024, status


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--minutes', type=float, nargs='+', default=[10.0], help='simulated durations [min]')
    ap.add_argument('--storage', nargs='+', default=['mcap', 'sqlite3'], choices=['mcap', 'sqlite3'])
    ap.add_argument('--csv', action='store_true', help='also the CSV-only run of each duration')
    ap.add_argument('--rings', type=int, choices=sorted(AXES), default=3)
    ap.add_argument('--target-h', type=float, default=3.0, help='extrapolate the wall time to this [h]')
    args = ap.parse_args()
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_sim'
    print(f'{args.rings} ring(s)')
    print(f'| output | simulated | wall (process start included) | extrapolated to {args.target_h:g} h | size | '
          'peak RSS |')
    print('|---|---|---|---|---|---|')
    for minutes in args.minutes:
        for storage in [*args.storage, *([None] if args.csv else [])]:
            wall, size_mb, rss, status = run_case(exe, minutes, storage, args.rings)
            if status != 0:
                print(f'| {storage or "csv"} | {minutes:g} min | failed (status {status}) | | | |')
                continue
            scale = args.target_h * 60.0 / minutes
            print(f'| {"bag " + storage if storage else "CSV"} | {minutes:g} min | {wall:.2f} s | {wall * scale:.0f} s '
                  f'| {size_mb:.0f} MB ({size_mb * scale / 1e3:.1f} GB at {args.target_h:g} h) | {rss:.0f} MiB |',
                  flush=True)


if __name__ == '__main__':
    main()
