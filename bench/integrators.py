"""Work-precision benchmark of the carrier integrators against a tight reference.

Run (after scripts/setup):

    scripts/env python bench/integrators.py [--duration 0.5] [--out docs/integrators.png]

The same equations (Eqs. 12-15 in the consistent formulation, default electrodes) are
integrated from rest for ``--duration`` seconds with Omega = 0.5 rad/s:

- the reference: scipy ``solve_ivp`` DOP853, rtol 1e-12, atol 1e-22 m, cached in
  ``bench/.cache`` (it takes minutes);
- scipy ``solve_ivp`` RK45 with a Python right-hand side (what the paper did with ode45),
  at rtol 1e-6 over a short span (its real-time factor is what matters);
- the C kernel (ETDRK4 around the exactly propagated forced linear ring) at 6 to 32
  steps per drive cycle;
- the envelope model (``fidelity: envelope``), stepped as the sensor steps it (RK4 on the
  cycle-averaged equations, steps of up to 12 ms), one call for the whole span.

The real-time factor for three rings is the whole sensor (``GyroSensor``, three axes,
demodulation included) advanced in 5 ms ticks as the node does.

Accuracy is the relative error of the drive and sense amplitudes and phases at the end:
the first-harmonic phasors (a, b) fitted over the last 10 drive cycles, compared as
|a - a_ref| / |a_ref| and |b - b_ref| / |b_ref|. That covers the rate estimate, which is
Re(b/a conj(G)) / |G|^2. The real-time factor is simulated seconds per wall second,
one ring. Cases: the default drive (0.1 V AC) and a large drive (1 V AC, strongly
nonlinear). Prints a Markdown table and writes a work-precision diagram.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import time

import numpy as np
from scipy.integrate import solve_ivp

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import etd, linear
from ringgyro_ros.physics.carrier import run_fixed
from ringgyro_ros.physics.model import ModalCoefficients, electrode_array, merge_equivalent_electrodes, rhs
from ringgyro_ros.physics.sensor import GyroSensor

ROOT = pathlib.Path(__file__).resolve().parents[1]
OMEGA_RAD_S = 0.5


def setup(v_ac):
    c = sensor_config(resolve({'drive.v_ac': v_ac, 'axes': ['z']}))
    coeffs = ModalCoefficients.from_ring(c.ring)
    # as the sensor does: electrodes the modal model cannot tell apart merged (8 -> 4 rows)
    table = merge_equivalent_electrodes(electrode_array(c.electrodes.electrodes(2), 2, 0.1))
    wd = linear.operating_point(coeffs, table).drive_omega_rad_s
    return coeffs, table, wd


def phasors(t, x, wd):
    """Least-squares first-harmonic fit A ~ Re(a e^{i wd t}) over the samples given."""
    basis = np.column_stack([np.cos(wd * t), -np.sin(wd * t)])
    out = []
    for col in (0, 2):
        coef, *_ = np.linalg.lstsq(basis, x[:, col], rcond=None)
        out.append(coef[0] + 1j * coef[1])
    return np.array(out)


def estimate(v_ac, ab):
    """The sensor's rate estimate Re((b/a) conj G) / |G|^2 from phasors (a, b) [rad/s]."""
    coeffs, table, wd = setup(v_ac)
    gain, r0 = linear.rate_transfer(coeffs, table, wd, linear.operating_point(coeffs, table))
    return (((ab[1] / ab[0]) - r0) * gain.conjugate()).real / abs(gain) ** 2


def reference(v_ac, duration, cache_dir):
    cache = cache_dir / f'dop853-vac{v_ac:g}-T{duration:g}.npz'
    if cache.exists():
        d = np.load(cache)
        return d['t'], d['x'], float(d['wall'])
    coeffs, table, wd = setup(v_ac)
    t_eval = np.linspace(duration - 10 * 2 * math.pi / wd, duration, 400)

    def f(t, x):
        return rhs(x, wd * t, OMEGA_RAD_S, 0.0, coeffs, table)[0]

    t0 = time.perf_counter()
    sol = solve_ivp(f, (0.0, duration), [0.0, 0.0, 0.0, 0.0], method='DOP853', rtol=1e-12, atol=1e-22,
                    t_eval=t_eval)
    wall = time.perf_counter() - t0
    cache_dir.mkdir(exist_ok=True)
    np.savez(cache, t=sol.t, x=sol.y.T, wall=wall)
    return sol.t, sol.y.T, wall


def kernel_run(v_ac, duration, spc):
    coeffs, table, wd = setup(v_ac)
    step = 2 * math.pi / (wd * spc)
    lin = linear.linear_model(coeffs, table, OMEGA_RAD_S)
    force = linear.drive_force_phasor(coeffs, table) / coeffs.m0
    mats = etd.etd_matrices(lin.state_matrix(), step, math.sqrt(coeffs.k / coeffs.m0),
                            np.array([0, force[0], 0, force[1]]), wd)
    n = int(round(duration / step))
    t0 = time.perf_counter()
    run = run_fixed(coeffs, table, mats, step, wd, [0.0, 0.0, 0.0, 0.0], n, OMEGA_RAD_S, steps_per_cycle=spc)
    wall = time.perf_counter() - t0
    tail = run.steps[-10 * spc:]
    return tail[:, 0], tail[:, 1:], duration / wall


def envelope_bench(v_ac, duration):
    """The envelope model from rest at constant Omega: (phasors (a, b) at the end, RTF)."""
    # the reference integrates the open-loop equations at this drive, noise-free: so does the envelope here
    # (the loops' agreement between the fidelities is test/physics/test_envelope.py's)
    c = sensor_config(resolve({'drive.v_ac': v_ac, 'axes': ['z'], 'fidelity': 'envelope',
                               'drive.mode': 'open_loop', 'sense.mode': 'open_loop',
                               'start.steady_state': False, 'noise.enabled': False}))
    sensor = GyroSensor(c, (0.0, 0.0, OMEGA_RAD_S))
    t0 = time.perf_counter()
    sensor.advance_blocks(duration, (0.0, 0.0, OMEGA_RAD_S))
    wall = time.perf_counter() - t0
    st = sensor.bank.state
    return np.array([st.ar[0] + 1j * st.ai[0], st.br[0] + 1j * st.bi[0]]), duration / wall


def three_ring_rtf(fidelity, span=0.5, tick=0.005):
    """Real-time factor of the whole three-axis sensor advanced in node-like ticks."""
    sensor = GyroSensor(sensor_config(resolve({'fidelity': fidelity})), (0.1, 0.2, OMEGA_RAD_S))
    sensor.advance_to(tick, (0.1, 0.2, OMEGA_RAD_S))
    n = int(round(span / tick))
    t0 = time.perf_counter()
    for k in range(2, n + 2):
        sensor.advance_to(k * tick, (0.1, 0.2, OMEGA_RAD_S))
    return span / (time.perf_counter() - t0)


def rk45_rtf(v_ac, span=2e-3):
    coeffs, table, wd = setup(v_ac)

    def f(t, x):
        return rhs(x, wd * t, OMEGA_RAD_S, 0.0, coeffs, table)[0]

    t0 = time.perf_counter()
    solve_ivp(f, (0.0, span), [0.0, 0.0, 0.0, 0.0], method='RK45', rtol=1e-6, atol=1e-15)
    return span / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=0.5)
    ap.add_argument('--out', type=pathlib.Path, default=ROOT / 'docs' / 'integrators.png')
    args = ap.parse_args()
    print('| case | method | steps/cycle | RTF (one ring) | drive phasor error | sense phasor error | '
          'drive / sense amplitude error | rate estimate error |')
    print('|---|---|---|---|---|---|---|---|')
    points = {}
    envelope_points = []
    for v_ac, label in ((0.1, 'default drive'), (1.0, 'large drive')):
        t_ref, x_ref, ref_wall = reference(v_ac, args.duration, ROOT / 'bench' / '.cache')
        _, _, wd = setup(v_ac)
        ref = phasors(t_ref, x_ref, wd)
        est_ref = estimate(v_ac, ref)
        print(f'| {label} | DOP853 rtol 1e-12 (reference) | - | {args.duration / ref_wall:.2g}x | 0 | 0 | 0 | 0 |')
        print(f'| {label} | RK45, Python RHS (the paper\'s ode45) | adaptive | {rk45_rtf(v_ac):.2g}x | - | - | - '
              '| - |')
        for spc in (6, 8, 12, 16, 32):
            t, x, rtf = kernel_run(v_ac, args.duration, spc)
            got = phasors(t, x, wd)
            err = np.abs(got - ref) / np.abs(ref)
            rate_err = abs(estimate(v_ac, got) / est_ref - 1.0)
            amp_err = np.abs(np.abs(got) / np.abs(ref) - 1.0)
            points.setdefault(label, []).append((rtf, max(err)))
            print(f'| {label} | C kernel, ETDRK4 + exact forced linear part | {spc} | {rtf:.1f}x | {err[0]:.1e} | '
                  f'{err[1]:.1e} | {amp_err[0]:.1e} / {amp_err[1]:.1e} | {rate_err:.1e} |', flush=True)
        got, rtf = envelope_bench(v_ac, args.duration)
        err = np.abs(got - ref) / np.abs(ref)
        rate_err = abs(estimate(v_ac, got) / est_ref - 1.0)
        amp_err = np.abs(np.abs(got) / np.abs(ref) - 1.0)
        envelope_points.append((label, rtf, max(err)))
        print(f'| {label} | envelope model (RK4, averaged) | - | {rtf:.0f}x | {err[0]:.1e} | {err[1]:.1e} | '
              f'{amp_err[0]:.1e} / {amp_err[1]:.1e} | {rate_err:.1e} |', flush=True)
    for fidelity in ('carrier', 'envelope'):
        print(f'| three rings, 5 ms ticks | whole sensor, fidelity {fidelity} | - | '
              f'{three_ring_rtf(fidelity):.1f}x for all three | | | | |', flush=True)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, pts in points.items():
        pts = np.array(pts)
        ax.loglog(pts[:, 0], pts[:, 1], 'o-', label=f'C kernel, {label}')
        for (rtf, err), spc in zip(pts, (6, 8, 12, 16, 32)):
            ax.annotate(str(spc), (rtf, err), textcoords='offset points', xytext=(4, 4), fontsize=7)
    for label, rtf, err in envelope_points:
        ax.loglog([rtf], [err], 's', label=f'envelope model, {label}')
    ax.set_xlabel('real-time factor (simulated s per wall s, one ring)')
    ax.set_ylabel('max relative phasor error vs DOP853 rtol 1e-12')
    ax.set_title(f'Work-precision, {args.duration:g} s from rest, $\\Omega$ = {OMEGA_RAD_S} rad/s\n'
                 '(labels: steps per drive cycle)', fontsize=9)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f'\nwork-precision diagram: {args.out}')


if __name__ == '__main__':
    main()
