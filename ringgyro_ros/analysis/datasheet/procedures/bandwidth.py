"""Bandwidth and group delay (the sine response), against the sense mode's analytic response with the output
decimator and the part's digital low-pass."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..harness import Durations, Row, TestResult, check_ok, dead_zone, designs, finite, triad

BANDWIDTH_AMPLITUDE_RAD_S = 0.1
BANDWIDTH_LOW_HZ = 0.5
"""The lowest frequency of the sine-response test [Hz]: the DC gain and the group delay are read there."""
BANDWIDTH_BREAKPOINTS_PER_PERIOD = 256
"""The sine's breakpoints per period (both fidelities take them exactly; linear between them the sine's
fundamental is sinc^2(1/256) = 1 - 5e-5 of itself, with no phase error)."""
BANDWIDTH_BISECTIONS = 8
"""Further measured frequencies that bisect (geometrically) the interval where the output crosses -3 dB..."""
BANDWIDTH_RESOLUTION = 1.005
"""... until its ends are this close (a ratio): the crossing is then interpolated to about 0.1 %."""
SETTLE_TIME_CONSTANTS = 12.0
"""Each sine-response run discards this many sense time constants (as ``ringgyro_analyze bode``)."""


def output_filter(axis_config, freqs_hz) -> np.ndarray:
    """The part's digital low-pass (output.lowpass_hz: second-order Butterworth, bilinear, pre-warped) at
    ``freqs_hz``; 1 where off."""
    f = np.asarray(freqs_hz, dtype=float)
    lp = axis_config.output.lowpass_hz
    if lp <= 0.0:
        return np.ones(len(f), dtype=complex)
    from scipy import signal

    b, a = signal.butter(2, lp, fs=axis_config.output_rate_hz)
    _, h = signal.freqz(b, a, worN=f, fs=axis_config.output_rate_hz)
    return h


def analytic_output_response(axis_config, freqs_hz) -> np.ndarray:
    """The analytic response of the ring's output to rate: the sense mode's (``response.analytic_response``:
    the open-loop pole or the sampled rebalance loop, with the output decimator) and the digital low-pass."""
    from ... import response

    c = dataclasses.replace(axis_config, axes=('z',))
    return response.analytic_response(c, freqs_hz) * output_filter(axis_config, freqs_hz)


def sine_response(config, freqs_hz, progress=None) -> np.ndarray:
    """Each ring's measured response (rings, n) to a sine of BANDWIDTH_AMPLITUDE_RAD_S about every body axis
    at once (noise off; the first harmonic fitted over two whole periods after SETTLE_TIME_CONSTANTS)."""
    from ....physics.inputs import BodyInput

    quiet = dataclasses.replace(config, noise=dataclasses.replace(config.noise, enabled=False))
    out = np.zeros((len(config.axes), len(freqs_hz)), dtype=complex)
    for k, f in enumerate(freqs_hz):
        batch = triad(quiet)
        settle = max(SETTLE_TIME_CONSTANTS / d.sense_pole().real for d in batch.designs)
        periods = 2.0 if f * settle > 1.0 else 1.0
        t_end = settle + periods / f
        n = int(math.ceil(t_end * f * BANDWIDTH_BREAKPOINTS_PER_PERIOD)) + 1
        tt = np.linspace(0.0, t_end, n)
        wave = BANDWIDTH_AMPLITUDE_RAD_S * np.sin(2.0 * math.pi * f * tt)
        body = BodyInput.points(tt, np.column_stack([wave, wave, wave]))
        times, blocks = batch.advance_blocks(t_end, body.at([t_end])[0], body=body)
        keep = times > settle
        check_ok(blocks, keep, f'sine response at {f:.3g} Hz')
        tk = times[keep]
        basis = np.column_stack([np.sin(2 * math.pi * f * tk), np.cos(2 * math.pi * f * tk), np.ones_like(tk)])
        for i, b in enumerate(blocks):
            coef, *_ = np.linalg.lstsq(basis, b.estimated_rate_rad_s[keep], rcond=None)
            out[i, k] = complex(coef[0], coef[1]) / BANDWIDTH_AMPLITUDE_RAD_S
        if progress is not None:
            progress(k + 1, len(freqs_hz))
    return out


def bandwidth(config, d: Durations, progress=None) -> TestResult:
    from ....physics import loops
    from ... import response

    title = 'Bandwidth and group delay'
    axes = list(config.axes)
    expected_bw, an_funcs = {}, {}
    for ax in axes:
        cfg = config.for_axis(ax)
        an_funcs[ax] = (lambda f, cfg=cfg: analytic_output_response(cfg, f))
        expected_bw[ax] = loops.minus_3db_hz(an_funcs[ax], 0.5 * config.output_rate_hz)
    crossed = [v for v in expected_bw.values() if math.isfinite(v)]
    top = min(0.45 * config.output_rate_hz, 4.0 * max(crossed) if crossed else 0.45 * config.output_rate_hz)
    freqs = np.geomspace(BANDWIDTH_LOW_HZ, max(top, 4.0 * BANDWIDTH_LOW_HZ), d.bandwidth_points)
    method = (f'A sine of {BANDWIDTH_AMPLITUDE_RAD_S:g} rad/s about every body axis at once, {len(freqs)} frequencies '
              f'from {freqs[0]:.3g} to {freqs[-1]:.3g} Hz, noise off (a transfer figure), each run after '
              f'{SETTLE_TIME_CONSTANTS:g} sense time constants; the output\'s first harmonic, relative to its gain at '
              f'{freqs[0]:.3g} Hz (the analytic model\'s there is its DC gain\'s). Bandwidth: the -3 dB frequency of '
              'the output (decimator and digital low-pass included), bisected on further measured frequencies to '
              f'{BANDWIDTH_RESOLUTION - 1:.1%} and interpolated; group delay: -d(phase)/d(omega) between the two '
              'lowest frequencies. Expected: the analytic sense response (open-loop pole or the sampled rebalance '
              'loop, docs/model.md section 11) with the output decimator and low-pass.')
    points = dict(zip(freqs.tolist(), sine_response(config, freqs, progress).T))
    for i in range(len(axes)):
        # the -3 dB crossing of each ring's output, bisected on further measured frequencies
        for _ in range(BANDWIDTH_BISECTIONS):
            f = np.array(sorted(points))
            mags = np.abs([points[v][i] for v in f]) / abs(points[f[0]][i])
            below = np.flatnonzero(mags < 1.0 / math.sqrt(2.0))
            if not len(below) or below[0] == 0 or f[below[0]] / f[below[0] - 1] < BANDWIDTH_RESOLUTION:
                break
            mid = math.sqrt(f[below[0]] * f[below[0] - 1])
            points[mid] = sine_response(config, [mid])[:, 0]
    freqs = np.array(sorted(points))
    measured = np.array([points[f] for f in freqs]).T
    rows, fig = [], {'freqs': freqs, 'measured': {}, 'analytic': {}}
    by_axis = designs(config)
    w = 2.0 * math.pi * freqs[:2]
    for i, ax in enumerate(axes):
        an = an_funcs[ax](freqs)
        h = measured[i] * abs(an[0]) / abs(measured[i, 0])        # relative to the low-frequency gain
        bw = response.bandwidth_hz(freqs, h)
        cfg = config.for_axis(ax)
        note = (f'{cfg.loops.sense_mode}; '
                + ('not crossed within the frequencies tested' if not math.isfinite(bw) else
                   f'{20 * math.log10(abs(h[-1])):.1f} dB at {freqs[-1]:.3g} Hz'))
        design = by_axis[ax]
        if math.isinf(design.sense.bandwidth_hz(design)):
            note += ('; the sense mode has no loop bandwidth (the pattern angle integrates the rate): this is the '
                     'output decimator\'s and low-pass\'s')
        gd = -float(np.diff(np.unwrap(np.angle(h[:2])))[0] / np.diff(w)[0])
        gd_an = -float(np.diff(np.unwrap(np.angle(an[:2])))[0] / np.diff(w)[0])
        gd_note = f'between {freqs[0]:.3g} and {freqs[1]:.3g} Hz'
        locked = dead_zone(cfg, BANDWIDTH_AMPLITUDE_RAD_S)
        if locked is not None:
            # the sine stays inside the dead zone: the output is no transfer of it
            bw = gd = None
            note = gd_note = f'not measured: the sine of {BANDWIDTH_AMPLITUDE_RAD_S:g} rad/s, {locked}'
        rows.append(Row('bandwidth', ax, finite(bw) if bw is not None else None, finite(expected_bw[ax]), 'Hz', None,
                        note))
        rows.append(Row('group_delay', ax, gd, gd_an, 's', None, gd_note))
        fig['measured'][ax] = h
        fig['analytic'][ax] = an
    return TestResult('bandwidth', title, method, rows, fig)
