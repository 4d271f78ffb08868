"""The envelope's spans over several control intervals against one interval a step, in one build.

Run (after scripts/setup):

    scripts/env python bench/compose_bench.py [--repeats 3]

The same binary steps the locked control intervals one at a time (``state.fast = 1``, the affine
fast path of docs/model.md section 8) or composes those between two samples into one step
(``state.fast = 2``, the default; kernel/rg_compose.c). The two alternate within each repeat, so
they see the same machine load. Each case prints the process CPU time [s] (``time.process_time``,
which a loaded machine changes far less than the wall time) of the kernel calls and of the whole
advance, as ranges over the repeats, and the load average. The cases are the default configuration
(closed loops, noise on, 200 Hz output):

- ``one ring``: 600 s of the ``demo`` profile, one z ring, ``GyroSensor.advance_blocks`` in 10 s
  chunks (the sim's pattern);
- ``batch``: 64 manufactured rings (bench/batch_bench.py's) for 20 s on one thread;
- ``mc``: 60 s of ``sine:0.5:1.0`` on one z ring (a Monte Carlo realisation of bench/mc_bench.py).
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np
from batch_bench import configs

from ringgyro_ros import kernel
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import envelope
from ringgyro_ros.physics.batch import RingBatch
from ringgyro_ros.physics.profiles import parse_profile
from ringgyro_ros.physics.sensor import GyroSensor

MODES = {1.0: 'one interval a step', 2.0: 'composed'}


class KernelClock:
    """Process CPU time spent in kernel.envelope_advance while installed [s]."""

    def __init__(self):
        self.spent = 0.0
        self._advance = kernel.envelope_advance

    def __enter__(self):
        def timed(*args, **kw):
            t0 = time.process_time()
            try:
                return self._advance(*args, **kw)
            finally:
                self.spent += time.process_time() - t0
        envelope.kernel.envelope_advance = timed
        return self

    def __exit__(self, *exc):
        envelope.kernel.envelope_advance = self._advance


def one_ring(fast: float, profile: str, duration_s: float, chunk_s: float) -> tuple[float, float]:
    p = parse_profile(profile)
    sensor = GyroSensor(sensor_config(resolve({}, [('fidelity', 'envelope'), ('axes', ['z'])])), p(0.0))
    sensor.bank.state.fast[:] = fast
    with KernelClock() as k:
        t0 = time.process_time()
        t = 0.0
        while t < duration_s - 1e-9:
            t = min(t + chunk_s, duration_s)
            sensor.advance_blocks(t, p(t), rate_fn=p.at)
        total = time.process_time() - t0
    return k.spent, total


def batch(fast: float, rings: int = 64, seconds: float = 20.0) -> tuple[float, float]:
    p = parse_profile('demo')
    cfgs = configs(rings)
    b = RingBatch(cfgs, ['xyz'[i % 3] for i in range(rings)], list(range(1, rings + 1)), p(0.0), threads=1)
    b.bank.state.fast[:] = fast
    with KernelClock() as k:
        t0 = time.process_time()
        t = 0.0
        while t < seconds - 1e-9:
            t = min(t + 1.0, seconds)
            b.advance_blocks(t, p(t), None, p.at)
        total = time.process_time() - t0
    return k.spent, total


CASES = {
    'one ring, 600 s demo': lambda fast: one_ring(fast, 'demo', 600.0, 10.0),
    'batch, 64 rings x 20 s': batch,
    'mc realisation, 60 s sine:0.5:1.0': lambda fast: one_ring(fast, 'sine:0.5:1.0', 60.0, 60.0),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeats', type=int, default=3)
    ap.add_argument('--cases', nargs='+', choices=sorted(CASES), default=list(CASES))
    args = ap.parse_args()
    for name in args.cases:
        got = {fast: [] for fast in MODES}
        loads = []
        for _ in range(args.repeats):
            for fast in MODES:
                loads.append(os.getloadavg()[0])
                got[fast].append(CASES[name](fast))
        print(f'{name} (load {min(loads):.1f}-{max(loads):.1f}):')
        for fast, label in MODES.items():
            kern = np.array([g[0] for g in got[fast]])
            total = np.array([g[1] for g in got[fast]])
            print(f'  {label:20s} kernel {kern.min():.3f}-{kern.max():.3f} s CPU, '
                  f'advance {total.min():.3f}-{total.max():.3f} s CPU')


if __name__ == '__main__':
    main()
