"""ringgyro_sim as a user runs it: wall time including process start, and peak memory.

Run (after scripts/setup, in a shell where scripts/env has set up the environment):

    scripts/env python bench/sim_bench.py [--cases envelope:3:10 carrier:1:2 ...] [--repeats N]

Each case ``FIDELITY:RINGS:MINUTES`` runs the installed ``ringgyro_sim`` (default config, the
``demo`` profile, 200 Hz CSV output) in a child process, from exec to exit, and prints:
the wall time, the real-time factor per ring (rings x simulated s / wall s, process start
included) and the child's peak RSS (rusage). The output is streamed, so the RSS must not
grow with the duration.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
import time

from ament_index_python.packages import get_package_prefix

AXES = {1: '["z"]', 2: '["x","y"]', 3: '["x","y","z"]'}
DEFAULT_CASES = ['carrier:1:2', 'carrier:1:10', 'envelope:1:10', 'envelope:3:10', 'envelope:3:60']
LOOPS = {'closed': ('pll_agc', 'force_rebalance'), 'open': ('open_loop', 'open_loop')}
"""--loops: (drive.mode, sense.mode); closed is the default configuration."""


def run_case(exe, fidelity, rings, minutes, loops='closed'):
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / 'out.csv'
        t0 = time.perf_counter()
        pid = os.fork()
        if pid == 0:  # child: exec the simulator so its rusage is its own
            os.execv(str(exe), [str(exe), '--profile', 'demo', '--duration', str(minutes * 60), '--out',
                                str(out), '--param', f'axes:={AXES[rings]}', '--fidelity', fidelity, '--quiet',
                                '--param', f'drive.mode:={LOOPS[loops][0]}',
                                '--param', f'sense.mode:={LOOPS[loops][1]}'])
        _, status, usage = os.wait4(pid, 0)
        wall = time.perf_counter() - t0
        with open(out, 'rb') as f:
            rows = sum(1 for _ in f) - 1 if status == 0 else 0
        size_mb = out.stat().st_size / 1e6 if status == 0 else 0.0
    return wall, rows, size_mb, usage.ru_maxrss / 1024, status


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cases', nargs='+', default=DEFAULT_CASES, metavar='FIDELITY:RINGS:MINUTES')
    ap.add_argument('--loops', choices=sorted(LOOPS), default='closed')
    ap.add_argument('--repeats', type=int, default=1, help='runs per case: the best and worst wall time')
    args = ap.parse_args()
    exe = pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_sim'
    print('| fidelity | rings | simulated | samples | CSV | wall (process start included) | RTF per ring | '
          'peak RSS |')
    print('|---|---|---|---|---|---|---|---|')
    for case in args.cases:
        fidelity, rings, minutes = case.split(':')
        rings, minutes = int(rings), float(minutes)
        walls = []
        for _ in range(args.repeats):
            wall, rows, size_mb, rss, status = run_case(exe, fidelity, rings, minutes, args.loops)
            if status != 0:
                break
            walls.append(wall)
        if status != 0:
            print(f'| {fidelity} | {rings} | {minutes:g} min | failed (status {status}) | | | | |')
            continue
        best, worst = min(walls), max(walls)
        spread = f'{best:.2f} s' if len(walls) == 1 else f'{best:.2f}–{worst:.2f} s'
        rtf = f'{rings * minutes * 60 / best:.0f}x' if len(walls) == 1 else \
            f'{rings * minutes * 60 / worst:.0f}–{rings * minutes * 60 / best:.0f}x'
        print(f'| {fidelity} | {rings} | {minutes:g} min | {rows} | {size_mb:.0f} MB | {spread} | '
              f'{rtf} | {rss:.0f} MiB |', flush=True)


if __name__ == '__main__':
    main()
