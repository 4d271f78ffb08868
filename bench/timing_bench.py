"""The sensor's clock alone: wall time to draw the instants, stamps and losses of a long record.

Run (after scripts/setup):

    scripts/env python bench/timing_bench.py [--hours 3] [--rate 200] [--block 1 200 0] [--repeats 3]

A :class:`ringgyro_ros.physics.timing.SensorClock` with every effect on (250 ppm, 5 ms offset, 0.2 ms
jitter, 5 % loss in bursts of 3), taken in blocks of ``--block`` samples (0: one block for the whole
record, as an offline tool; 1: sample by sample, as the node at its slowest). Prints the best and worst
of ``--repeats`` runs per block size: wall time and samples per wall second. Nothing is written.
"""
from __future__ import annotations

import argparse
import time

from ringgyro_ros.physics import timing

CONFIG = timing.TimingConfig(clock_error_ppm=250.0, stamp_offset_s=0.005, stamp_jitter_s=2e-4,
                             drop_probability=0.05, drop_burst_mean=3.0)


def run(samples: int, rate_hz: float, block: int) -> float:
    clock = timing.SensorClock(CONFIG, rate_hz, timing.timing_stream(1))
    start = time.perf_counter()
    if block <= 0:
        clock.next(samples)
    else:
        for _ in range(samples // block):
            clock.next(block)
        clock.next(samples % block)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--hours', type=float, default=3.0)
    parser.add_argument('--rate', type=float, default=200.0, help='nominal output rate [Hz]')
    parser.add_argument('--block', type=int, nargs='+', default=[0, 200, 1], help='samples per call; 0: all at once')
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    samples = int(args.hours * 3600.0 * args.rate)
    for block in args.block:
        if block == 1:
            count = min(samples, 200_000)        # sample by sample: a part of the record, scaled in the rate
        else:
            count = samples
        walls = [run(count, args.rate, block) for _ in range(args.repeats)]
        print(f'block {block or "all"}: {count} samples, {min(walls):.3f}-{max(walls):.3f} s, '
              f'{count / min(walls):.3g} samples per wall second')


if __name__ == '__main__':
    main()
