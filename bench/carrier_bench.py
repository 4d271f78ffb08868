"""The carrier kernel in-process: process CPU and wall time of ``RingBatch.advance_blocks`` per simulated second.

Run (after scripts/setup):

    scripts/env python bench/carrier_bench.py [--axes z | xyz] [--threads 1 2] [--seconds 1] [--repeats 5]
                                              [--against DIR ...]

Each run is a fresh process: the default configuration with ``fidelity: carrier`` on ``--axes``, seed 1,
the ``demo`` profile, one ``advance_blocks`` call over ``--seconds``; it reports the call's process CPU
(less moved by other processes than the wall time on a loaded machine) and wall time. The variants
(each ``--threads`` value, and each ``--against DIR``: a directory holding another build's ``ringgyro_ros``
package, e.g. a copy of ``install/ringgyro_ros/lib/python3.11/site-packages`` with another kernel) run
alternately, repeat by repeat, so that they see the same load. Rows: best and median over the repeats.
"""
from __future__ import annotations

import argparse
import ast
import os
import statistics
import subprocess
import sys
import time

CHILD = 'RINGGYRO_CARRIER_BENCH_CHILD'


def child(axes: str, threads: int, seconds: float) -> None:
    """One run (in the child process): print (CPU s, wall s) of the advance."""
    from ringgyro_ros import parameters as cfg
    from ringgyro_ros.formats.csv_profiles import parse_profile
    from ringgyro_ros.physics.batch import RingBatch

    config = cfg.sensor_config(cfg.resolve({}, [('fidelity', 'carrier'), ('axes', list(axes))]))
    profile = parse_profile('demo')
    batch = RingBatch([config.for_axis(a) for a in config.axes], list(config.axes), [1] * len(config.axes),
                      profile(0.0), threads=threads)
    c0, w0 = time.process_time(), time.perf_counter()
    batch.advance_blocks(seconds, profile(seconds), None, profile.at)
    print(repr((time.process_time() - c0, time.perf_counter() - w0)))


def run(package_dir: str | None, axes: str, threads: int, seconds: float) -> tuple[float, float]:
    env = dict(os.environ)
    env[CHILD] = '1'
    if package_dir is not None:
        env['PYTHONPATH'] = package_dir + os.pathsep + env.get('PYTHONPATH', '')
    argv = [sys.executable, __file__, '--axes', axes, '--threads', str(threads), '--seconds', str(seconds)]
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        msg = f'{argv} failed: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else proc.returncode}'
        raise SystemExit(msg)
    return ast.literal_eval(proc.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--axes', default='z', help='the rings: z (one ring) or xyz (the triad)')
    ap.add_argument('--threads', type=int, nargs='+', default=[1])
    ap.add_argument('--seconds', type=float, default=1.0, help='simulated time per run [s]')
    ap.add_argument('--repeats', type=int, default=5)
    ap.add_argument('--against', nargs='*', default=[], metavar='DIR',
                    help="directories holding other builds' ringgyro_ros package, run alternately with this one")
    args = ap.parse_args()
    if os.environ.get(CHILD):
        child(args.axes, args.threads[0], args.seconds)
        return
    variants = [(None, t) for t in args.threads] + [(d, t) for d in args.against for t in args.threads]
    results = {v: [] for v in variants}
    print(f'load: {os.getloadavg()[0]:.2f}', flush=True)
    for _ in range(args.repeats):
        for package_dir, threads in variants:
            results[(package_dir, threads)].append(run(package_dir, args.axes, threads, args.seconds))
    print(f'load: {os.getloadavg()[0]:.2f}')
    print('| build | rings | threads | CPU per simulated s, best / median | wall, best / median |')
    print('|---|---|---|---|---|')
    for (package_dir, threads), runs in results.items():
        cpu, wall = zip(*runs)
        print(f'| {package_dir or "this tree"} | {args.axes} | {threads} | {min(cpu) / args.seconds:.3f} / '
              f'{statistics.median(cpu) / args.seconds:.3f} s | {min(wall) / args.seconds:.3f} / '
              f'{statistics.median(wall) / args.seconds:.3f} s |')


if __name__ == '__main__':
    main()
