"""Peak memory of long runs: ringgyro_sim's output streams, so RSS does not grow with duration.

Run (after scripts/setup):

    scripts/env python bench/memory.py [--minutes 2 10]

Runs ``ringgyro_sim`` (one ring, default config, the ``demo`` profile) for each duration in a
child process and prints its peak RSS (from the child's rusage) and wall time.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
import time

from ament_index_python.packages import get_package_prefix


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--minutes', type=float, nargs='+', default=[2.0, 10.0])
    args = ap.parse_args()
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_sim'
    print('| simulated | samples written | wall | real-time factor | peak RSS |')
    print('|---|---|---|---|---|')
    for minutes in args.minutes:
        with tempfile.TemporaryDirectory() as tmp:
            out = pathlib.Path(tmp) / 'out.csv'
            t0 = time.perf_counter()
            pid = os.fork()
            if pid == 0:  # child: exec the simulator so its rusage is its own
                os.execv(str(exe), [str(exe), '--profile', 'demo', '--duration', str(minutes * 60), '--out',
                                    str(out), '--param', 'axes:=["z"]', '--quiet'])
            _, status, usage = os.wait4(pid, 0)
            wall = time.perf_counter() - t0
            rows = sum(1 for _ in open(out)) - 1 if status == 0 else 0
            print(f'| {minutes:g} min | {rows} | {wall:.1f} s | {minutes * 60 / wall:.1f}x | '
                  f'{usage.ru_maxrss / 1024:.0f} MiB |', flush=True)


if __name__ == '__main__':
    main()
