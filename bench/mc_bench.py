"""Benchmark of ringgyro_mc: realisations per second end to end, and where the time goes.

Run (after scripts/setup):

    scripts/env python bench/mc_bench.py [--case goal small] [--workers 2]

Cases (one envelope ring on z, the default closed loops and noise, the draws of docs/performance.md: damping ratio
normal, frequency split uniform; profile sine:0.5:1.0):

- ``goal``:  1000 realisations x 60 s (the goal: under 15 s on this 2-core machine, cluster start included)
- ``small``: 100 realisations x 10 s
- ``clock-drawn``: ``small`` with the clock error drawn (normal, sd 50 ppm): every realisation samples at its
  own rate, so each is its own RingBatch
- ``clock-fixed``: ``small`` with a fixed clock (300 ppm, 0.2 ms jitter, 5 % lost in bursts of 2): one rate, the
  batching kept; the clock's figures measured per realisation

Each case runs ``ringgyro_mc run`` in-process (a fresh LocalCluster, a fresh results directory) and prints
a Markdown table: wall time of the run (cluster start, tasks, results; without the report), the report's
time, realisations per second, and the tasks' CPU time by phase summed over the workers (setup: draws,
configurations, RingBatch construction; advance: the kernel calls and the readout; metrics), per ring.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import platform
import tempfile

import yaml

from ringgyro_ros.mc import runner, spec

CLOCK_DRAWN = ({}, {'timing.clock_error_ppm': {'normal': {'mean': 0.0, 'sd': 50.0, 'truncate_sigma': 4}}})
CLOCK_FIXED = ({'timing.clock_error_ppm': 300.0, 'timing.stamp_jitter_s': 2e-4, 'timing.drop_probability': 0.05,
                'timing.drop_burst_mean': 2.0}, {})
CASES = {'goal': (1000, 60.0, ({}, {})), 'small': (100, 10.0, ({}, {})), 'clock-drawn': (100, 10.0, CLOCK_DRAWN),
         'clock-fixed': (100, 10.0, CLOCK_FIXED)}


def tree(realisations: int, duration_s: float, clock=({}, {})) -> dict:
    params, draws = clock
    return {'params': {'fidelity': 'envelope', 'axes': ['z'], **params}, 'realisations': realisations, 'seed': 1,
            'draws': {'ring.damping_ratio': {'normal': {'mean': 1.0e-4, 'sd': 1.0e-5, 'truncate_sigma': 3}},
                      'imperfection.frequency_split_hz': {'uniform': [0.0, 0.5]}, **draws},
            'workload': {'profile': 'sine:0.5:1.0', 'duration_s': duration_s}}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return f'{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}'


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--case', nargs='+', choices=sorted(CASES), default=['small', 'goal'])
    ap.add_argument('--repeat', type=int, default=1, help='run the cases this many times, interleaved')
    ap.add_argument('--workers', type=int, default=os.cpu_count())
    args = ap.parse_args()
    print(f'machine: {machine()}; {args.workers} workers\n')
    print('| case | realisations x s | run wall [s] | cluster start [s] | report [s] | realisations/s | '
          'setup [ms/ring] | advance [ms/ring] | metrics [ms/ring] | advance [us per ring and control interval] |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for name in [c for _ in range(args.repeat) for c in args.case]:
        n, duration, clock = CASES[name]
        with tempfile.TemporaryDirectory() as tmp:
            tmp = pathlib.Path(tmp)
            path = tmp / 'spec.yaml'
            path.write_text(yaml.safe_dump(tree(n, duration, clock), sort_keys=False))
            s = spec.load(path)
            out = runner.run(s, tmp / 'out', workers=args.workers)
            phases = out['tasks_s']
            # the envelope's controller runs every 19 drive cycles, T = 0.489 ms for the default ring
            intervals = duration / 0.489e-3
            print(f'| {name} | {n} x {duration:g} | {out["run_s"]:.1f} | {out["cluster_start_s"]:.1f} | '
                  f'{out["wall_s"] - out["run_s"]:.1f} | {n / out["run_s"]:.1f} | '
                  f'{1e3 * phases.get("setup", 0) / n:.2f} | {1e3 * phases.get("advance", 0) / n:.1f} | '
                  f'{1e3 * phases.get("metrics", 0) / n:.2f} | {1e6 * phases.get("advance", 0) / n / intervals:.2f} |',
                  flush=True)


if __name__ == '__main__':
    main()
