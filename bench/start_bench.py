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

``--against DIR`` (another checkout, set up with its own ``scripts/setup``) adds the same rows for
DIR's ``ringgyro_sim``, each run alternating with this tree's, so that both see the same load:

    scripts/env python bench/start_bench.py --repeats 20 --against /work/main [--noise-off]

``--noise-off`` runs the ringgyro_sim rows with ``noise.enabled:=false`` as well.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix


def run_s(argv, env=None) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of ``argv`` (in ``env``, default ours), its output discarded."""
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.execve(argv[0], argv, os.environ if env is None else env)
    _, status, usage = os.wait4(pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        msg = f'{argv} exited with status {status}'
        raise SystemExit(msg)
    return wall, usage.ru_utime + usage.ru_stime


def checkout_env(root: pathlib.Path) -> dict:
    """The environment ``root/scripts/env`` gives its commands (its venv and its install)."""
    show = 'import json, os; print(json.dumps(dict(os.environ)))'
    out = subprocess.run([str(root / 'scripts' / 'env'), 'python', '-c', show],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def sim_cases(prefix: pathlib.Path, noise_off: bool) -> list:
    sim = str(prefix / 'lib' / 'ringgyro_ros' / 'ringgyro_sim')
    run = [sim, '--profile', 'demo', '--duration', '0.01', '--fidelity', 'envelope', '--param', 'axes:=["z"]',
           '--out', os.devnull, '--quiet']
    cases = [('ringgyro_sim, 10 ms, one envelope ring', run)]
    if noise_off:
        cases.append(('the same, noise.enabled:=false', [*run, '--param', 'noise.enabled:=false']))
    return [*cases, ('ringgyro_sim --help', [sim, '--help'])]


def row(name: str, runs) -> str:
    walls, cpus = zip(*runs)
    return (f'| {name} | {min(walls) * 1e3:.0f} ms | {statistics.median(walls) * 1e3:.0f} ms '
            f'| {min(cpus) * 1e3:.0f} ms | {statistics.median(cpus) * 1e3:.0f} ms |')


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeats', type=int, default=10)
    ap.add_argument('--against', type=pathlib.Path, metavar='DIR', help='another checkout to run alternately')
    ap.add_argument('--noise-off', action='store_true', help='also run ringgyro_sim with noise.enabled:=false')
    args = ap.parse_args()
    ours = sim_cases(pathlib.Path(get_package_prefix('ringgyro_ros')), args.noise_off)
    floor = [('python -c pass', [sys.executable, '-c', 'pass']),
             ('python -c "import numpy"', [sys.executable, '-c', 'import numpy'])]
    print('| process | wall, best | wall, median | CPU, best | CPU, median |')
    print('|---|---|---|---|---|')
    for name, argv in floor:
        print(row(name, [run_s(argv) for _ in range(args.repeats)]), flush=True)
    if args.against is None:
        for name, argv in ours:
            print(row(name, [run_s(argv) for _ in range(args.repeats)]), flush=True)
        return
    env = checkout_env(args.against)
    theirs = sim_cases(args.against / 'install' / 'ringgyro_ros', args.noise_off)
    for (name, argv), (_, other) in zip(ours, theirs):
        mine, them = [], []
        for _ in range(args.repeats):
            mine.append(run_s(argv))
            them.append(run_s(other, env))
        print(row(f'{name} ({args.against})', them), flush=True)
        print(row(f'{name} (this tree)', mine), flush=True)


if __name__ == '__main__':
    main()
