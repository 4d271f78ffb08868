"""Many independent envelope rings in one process: ring-seconds simulated per wall second.

Run (after scripts/setup):

    scripts/env python bench/batch_bench.py [--rings 64] [--seconds 20] [--threads 1 2] [--repeats 3]

A :class:`ringgyro_ros.physics.batch.RingBatch` of ``--rings`` rings, each its own manufactured ring
(damping, mode split and its axis, temperature drawn per ring), default closed loops and noise, on the
``demo`` profile in 10 s calls (as ``ringgyro_sim`` advances), 200 Hz output. For each thread count it
prints the best and worst of ``--repeats`` runs: wall time, ring-seconds per wall second, and the
kernel's share (the rest is the per-ring readout in Python). Nothing is written to disk.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ringgyro_ros import kernel
from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import envelope
from ringgyro_ros.physics.batch import RingBatch
from ringgyro_ros.physics.profiles import parse_profile

CHUNK_S = 10.0


def configs(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append(sensor_config(resolve({}, [
            ('fidelity', 'envelope'),
            ('ring.damping_ratio', float(1e-4 * rng.uniform(0.8, 1.2))),
            ('imperfection.frequency_split_hz', float(rng.uniform(0.0, 0.5))),
            ('imperfection.stiffness_axis_deg', float(rng.uniform(0.0, 45.0))),
            ('temperature.k', float(rng.uniform(290.0, 320.0)))])))
    return out


def run(cfgs, seconds: float, threads: int):
    profile = parse_profile('demo')
    axes = ['xyz'[i % 3] for i in range(len(cfgs))]
    batch = RingBatch(cfgs, axes, list(range(1, len(cfgs) + 1)), profile(0.0), threads=threads)
    spent = [0.0]
    advance = kernel.envelope_advance

    def timed(*args, **kw):
        t0 = time.perf_counter()
        try:
            return advance(*args, **kw)
        finally:
            spent[0] += time.perf_counter() - t0

    envelope.kernel.envelope_advance = timed
    try:
        t0 = time.perf_counter()
        t = 0.0
        while t < seconds - 1e-9:
            t = min(t + CHUNK_S, seconds)
            batch.advance_blocks(t, profile(t), None, profile.at)
        wall = time.perf_counter() - t0
    finally:
        envelope.kernel.envelope_advance = advance
    return wall, spent[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rings', type=int, default=64)
    ap.add_argument('--seconds', type=float, default=20.0)
    ap.add_argument('--threads', type=int, nargs='+', default=[1, 2])
    ap.add_argument('--repeats', type=int, default=3)
    args = ap.parse_args()
    cfgs = configs(args.rings)
    print(f'{args.rings} rings x {args.seconds:g} s, envelope, closed loops, noise on; {os.cpu_count()} CPUs')
    print('| threads | wall (best / worst) | ring-s per wall s (best / worst) | kernel share |')
    print('|---|---|---|---|')
    for threads in args.threads:
        runs = [run(cfgs, args.seconds, threads) for _ in range(args.repeats)]
        walls = sorted(w for w, _ in runs)
        share = min(runs)[1] / min(runs)[0]
        rs = args.rings * args.seconds
        print(f'| {threads} | {walls[0]:.2f} / {walls[-1]:.2f} s | {rs / walls[0]:.0f} / {rs / walls[-1]:.0f} | '
              f'{share:.0%} |')


if __name__ == '__main__':
    main()
