"""Whole-angle's cost against force-to-rebalance's: the same sensor, in process, one mode after the other.

Run (after scripts/setup):

    scripts/env python bench/whole_angle_bench.py [--repeats N] [--envelope-s S] [--carrier-s S] [--no-spans]

Each case runs a one-ring GyroSensor (default configuration, noise on, ``sense.mode`` the case's) through
a body rate 1 + 0.5 sin(2 pi 0.2 t) rad/s in calls of 20 ms (as the node's ticks) and, for the envelope,
also of 1 s (where the kernel's share dominates), and prints the wall
time per simulated second (min .. max over the repeats; the two modes interleaved, so they share the
machine's load) and the load average beside it. Both modes' envelopes take the affine fast path once
locked; force-to-rebalance's settled intervals are composed into spans between samples, whole-angle's go
one by one (its turning pattern moves the envelopes beyond the spans' drift bound). ``--no-spans`` steps both
modes one interval at a time (``RingBank.set_spans(False)``), which separates the mode's own cost from the spans'.
"""
from __future__ import annotations

import argparse
import math
import os
import time

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.sensor import GyroSensor

MODES = ('force_rebalance', 'whole_angle')
NODE_CALL_S = 0.02
"""Simulated time per call [s] (the node's tick)."""


def run(fidelity: str, mode: str, duration_s: float, call_s: float = NODE_CALL_S, spans: bool = True) -> float:
    """Wall time [s] of ``duration_s`` simulated seconds (the sensor's construction not included)."""
    config = sensor_config(resolve({'axes': ['z'], 'fidelity': fidelity, 'sense.mode': mode, 'noise.seed': 3}))
    sensor = GyroSensor(config, (0.0, 0.0, 1.0))
    sensor.bank.set_spans(spans)
    steps = int(round(duration_s / call_s))
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        t = k * call_s
        sensor.advance_to(t, (0.0, 0.0, 1.0 + 0.5 * math.sin(2.0 * math.pi * 0.2 * t)))
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--envelope-s', type=float, default=60.0, help='simulated seconds per envelope run')
    parser.add_argument('--carrier-s', type=float, default=5.0, help='simulated seconds per carrier run')
    parser.add_argument('--no-spans', action='store_true', help='both modes one control interval a step')
    args = parser.parse_args()
    cases = (('envelope', args.envelope_s, NODE_CALL_S), ('envelope', args.envelope_s, 1.0),
             ('carrier', args.carrier_s, NODE_CALL_S))
    for fidelity, duration, call_s in cases:
        times = {mode: [] for mode in MODES}
        loads = []
        for _ in range(args.repeats):
            for mode in MODES:
                times[mode].append(run(fidelity, mode, duration, call_s, not args.no_spans) / duration)
            loads.append(os.getloadavg()[0])
        name = f'{fidelity} {1e3 * call_s:g} ms calls'
        for mode in MODES:
            ms = [1e3 * t for t in times[mode]]
            print(f'{name:24s} {mode:16s} {min(ms):8.2f} .. {max(ms):8.2f} ms per simulated s '
                  f'({args.repeats} runs of {duration:g} s; load {min(loads):.2f} .. {max(loads):.2f})')
        ratio = [w / f for w, f in zip(times['whole_angle'], times['force_rebalance'])]
        print(f'{name:24s} whole_angle / force_rebalance: {min(ratio):.2f} .. {max(ratio):.2f}')


if __name__ == '__main__':
    main()
