"""Process start: from exec to exit of a tool that does (almost) nothing, against the interpreter's floor.

Run (after scripts/setup):

    scripts/env python bench/start_bench.py [--repeats 10]

Each row is the best and the median of ``--repeats`` runs of a child process, from fork/exec to exit,
in wall time and in the child's CPU time (user + system, from ``wait4``: less moved by other processes
on a loaded machine than the wall time):

- ``python -c pass`` (the interpreter and site, the ROS wheels' path set-up included: the floor);
- ``python -c "import numpy"`` (what every tool needs);
- ``ringgyro_sim`` for 10 ms of one envelope ring to /dev/null (argument parsing, parameters, the
  sensor's design, the kernel, one call: "process start to the first step" of docs/performance.md);
- ``ringgyro_sim --help`` (the imports of the command line alone).
"""
from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time

from ament_index_python.packages import get_package_prefix


def run_s(argv) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of ``argv``, its output discarded."""
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.execv(argv[0], argv)
    _, status, usage = os.wait4(pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        msg = f'{argv} exited with status {status}'
        raise SystemExit(msg)
    return wall, usage.ru_utime + usage.ru_stime


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeats', type=int, default=10)
    args = ap.parse_args()
    sim = str(pathlib.Path(get_package_prefix('ringgyro_ros')) / 'lib' / 'ringgyro_ros' / 'ringgyro_sim')
    cases = [
        ('python -c pass', [sys.executable, '-c', 'pass']),
        ('python -c "import numpy"', [sys.executable, '-c', 'import numpy']),
        ('ringgyro_sim, 10 ms, one envelope ring', [sim, '--profile', 'demo', '--duration', '0.01',
                                                    '--fidelity', 'envelope', '--param', 'axes:=["z"]',
                                                    '--out', os.devnull, '--quiet']),
        ('ringgyro_sim --help', [sim, '--help']),
    ]
    print('| process | wall, best | wall, median | CPU, best | CPU, median |')
    print('|---|---|---|---|---|')
    for name, argv in cases:
        walls, cpus = zip(*[run_s(argv) for _ in range(args.repeats)])
        print(f'| {name} | {min(walls) * 1e3:.0f} ms | {statistics.median(walls) * 1e3:.0f} ms '
              f'| {min(cpus) * 1e3:.0f} ms | {statistics.median(cpus) * 1e3:.0f} ms |', flush=True)


if __name__ == '__main__':
    main()
