"""Vibration rectification of the ring model over frequency and amplitude (docs/model.md section 13).

Run (after scripts/setup; about a minute):

    scripts/env python bench/vibration_rectification.py [--out docs/vibration_rectification.png]

The carrier fidelity at its full rate, noise off (the rectified output is deterministic), one ring on z,
gamma = 0, a soft support (2 N/m, 2.2 kHz: 40 m/s^2 moves the ring by 4 % of its gap; the default 200 N/m
moves it a hundred times less, and the effects below by 1e-4 of what is shown). A sine vibration along
45 deg in the ring's plane (the forcers' axis), of amplitude A at frequency f, is compared with the same
run without it; the mean over whole periods after the transient is the rectified output.

- **Force-to-rebalance** (the default loops). At zero rate the output is the rebalance force, which
  no electrode on the 45 deg grid couples to the translation: the bias stays zero. The scale factor is
  the forcers' gain kf(D) = (g^2 / 2) (1 / (g - D)^2 + 1 / (g + D)^2) at the translation D = -(m / k) A sin:
  above the loop's 50 Hz the loop sees its mean, kf(0) / <kf> - 1; below, it follows, <kf(0) / kf> - 1
  (docs/model.md section 13); both -3 <D^2> / g^2 to leading order: the amplitude squared, flat in
  frequency (the support is quasi-static).
- **Open loop** with a quadrature error (a 0.05 Hz split at 22.5 deg: 0.314 rad/s) and a centre offset of
  0.5 um along 45 deg (drive and sense open loop, as test/physics/test_acceleration.py). The translation
  detunes the sense mode, Delta(d) = K_BB(e + D) - K_BB(0) summed over the eight electrodes, and the
  quadrature turns into the bias Omega(Delta) = K_BA c Delta / (g1 (Delta^2 + w^2 c^2)). Far below the sense
  mode's 3.9 Hz the output follows quasi-statically, <Omega(Delta(t))>; far above it the sense envelope
  averages the detuning first, Omega(<Delta>). Either way the rectified bias grows as A^2 (the offset's
  linear term averages out).

Prints a Markdown table of every point against its closed form and writes the figure.
"""
from __future__ import annotations

import argparse
import math
import pathlib

import numpy as np

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics.model import EPSILON0_F_M, ModalCoefficients, push_pull_layout
from ringgyro_ros.physics.sensor import GyroSensor

ROOT = pathlib.Path(__file__).resolve().parents[1]
SUPPORT_N_M = 2.0
DIAGONAL = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])
RATE_RAD_S = 1.0
AMPLITUDES_M_S2 = (5.0, 10.0, 15.0, 20.0, 30.0, 40.0)
FREQUENCIES_HZ = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 400.0)
SWEEP_HZ = 200.0
SWEEP_M_S2 = 20.0
SPLIT_HZ, SPLIT_AXIS_DEG, OFFSET_M = 0.05, 22.5, 0.5e-6
PHASES = 2000


def config(mode, vibration=None):
    over = [('fidelity', 'carrier'), ('axes', ['z']), ('noise.enabled', False), ('model.nonlinear', False),
            ('ring.translation_stiffness_n_m', SUPPORT_N_M)]
    if mode == 'open_loop':
        over += [('drive.mode', 'open_loop'), ('sense.mode', 'open_loop'),
                 ('imperfection.frequency_split_hz', SPLIT_HZ), ('imperfection.stiffness_axis_deg', SPLIT_AXIS_DEG),
                 ('imperfection.center_offset_m', OFFSET_M), ('imperfection.center_offset_axis_deg', 45.0)]
    if vibration is not None:
        hz, amplitude = vibration
        over += [('vibration.sine_hz', [hz]), ('vibration.sine_amplitude_m_s2', list(amplitude * DIAGONAL))]
    return sensor_config(resolve({}, over))


def rectified(mode, hz, amplitude, rate):
    """The mean output over whole periods after the transient, with the vibration and without [rad/s]."""
    out = []
    for vib in ((hz, amplitude), None):
        c = config(mode, vib)
        sensor = GyroSensor(c, (0.0, 0.0, rate))
        ring = sensor.designs[0]
        settle = max(12.0 / ring.sense_pole().real, ring.settle_time_s)
        span = math.ceil(max(0.5, 4.0 / hz) * hz - 1e-9) / hz        # whole periods, at least four
        times, blocks = sensor.advance_blocks(settle + span, (0.0, 0.0, rate))
        keep = times > settle + 1e-12
        out.append(float(np.mean(blocks[0].estimated_rate_rad_s[keep])))
    return out[0] - out[1], out[1]


def forcer_gain(gap, d):
    return 0.5 * gap ** 2 * (1.0 / (gap - d) ** 2 + 1.0 / (gap + d) ** 2)


def ftr_closed_form(hz, amplitude):
    c = config('force_rebalance')
    d = -c.ring.mass_kg / SUPPORT_N_M * amplitude * np.sin(np.linspace(0.0, 2 * np.pi, PHASES, endpoint=False))
    kf = forcer_gain(c.electrodes.gap_m, d)
    return float(1.0 / np.mean(kf) - 1.0) if hz >= c.loops.bandwidth_hz else float(np.mean(1.0 / kf) - 1.0)


def sense_stiffness(c, d_xy):
    """K_BB of the eight electrodes at the ring's translation d_xy [m] from the electrodes' centre [N/m]."""
    e = c.electrodes
    total = 0.0
    for el in push_pull_layout(e.gap_m, e.area_m2, e.v_dc_v, e.v_ac_v, e.pickoff_bias_v):
        w = 0.5 * EPSILON0_F_M * el.area_m2 * (el.v_dc_v ** 2 + 0.5 * el.v_ac_v ** 2)
        g = e.gap_m - (d_xy[0] * math.cos(el.angle_rad) + d_xy[1] * math.sin(el.angle_rad))
        total += -2.0 * w * math.sin(2 * el.angle_rad) ** 2 / g ** 3
    return total


def open_loop_closed_forms(amplitude):
    """(quasi-static <Omega(Delta(t))>, mean-detuning Omega(<Delta>)) minus the bias without vibration [rad/s]."""
    c = config('open_loop')
    coeffs = ModalCoefficients.from_ring(c.ring)
    w = GyroSensor(c).designs[0].drive_omega_rad_s
    split_stiffness = 2.0 * coeffs.m0 * c.ring.omega0_rad_s * 2 * math.pi * SPLIT_HZ
    k_ba = 0.5 * split_stiffness * math.sin(math.radians(4 * SPLIT_AXIS_DEG))

    def omega(delta):
        return k_ba * coeffs.c * delta / (coeffs.g1 * (delta ** 2 + (w * coeffs.c) ** 2))

    k0 = sense_stiffness(c, (0.0, 0.0))
    move = -c.ring.mass_kg / SUPPORT_N_M * amplitude * np.sin(np.linspace(0.0, 2 * np.pi, PHASES, endpoint=False))
    deltas = np.array([sense_stiffness(c, (OFFSET_M + m) * DIAGONAL[:2]) - k0 for m in move])
    ref = omega(sense_stiffness(c, OFFSET_M * DIAGONAL[:2]) - k0)
    return float(np.mean(omega(deltas)) - ref), float(omega(np.mean(deltas)) - ref)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--out', type=pathlib.Path, default=ROOT / 'docs' / 'vibration_rectification.png')
    args = p.parse_args(argv)

    sweeps = {'amplitude': [(SWEEP_HZ, a) for a in AMPLITUDES_M_S2],
              'frequency': [(f, SWEEP_M_S2) for f in FREQUENCIES_HZ]}
    data = {}
    print('| case | f [Hz] | A [m/s^2] | simulated | closed form |')
    print('|---|---|---|---|---|')
    for name, points in sweeps.items():
        rows = []
        for hz, amp in points:
            sf = rectified('force_rebalance', hz, amp, RATE_RAD_S)[0] / RATE_RAD_S
            bias = rectified('force_rebalance', hz, amp, 0.0)[0]
            ol = rectified('open_loop', hz, amp, 0.0)[0]
            sf_cf = ftr_closed_form(hz, amp)
            quasi, averaged = open_loop_closed_forms(amp)
            rows.append((hz, amp, sf, sf_cf, bias, ol, quasi, averaged))
            print(f'| rebalance, scale factor change | {hz:g} | {amp:g} | {sf:.4e} | {sf_cf:.4e} |')
            print(f'| rebalance, bias at zero rate [rad/s] | {hz:g} | {amp:g} | {bias:.2e} | 0 |')
            print(f'| open loop, bias [rad/s] | {hz:g} | {amp:g} | {ol:.4e} | {quasi:.4e} (quasi-static), '
                  f'{averaged:.4e} (mean detuning) |')
        data[name] = np.array(rows)
    figure(args.out, data)
    print(f'-> {args.out}')


def figure(path, data):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(10, 10.5))
    amp, freq = data['amplitude'], data['frequency']
    a_fine = np.linspace(AMPLITUDES_M_S2[0], AMPLITUDES_M_S2[-1], 60)
    # force-to-rebalance: the scale factor
    ax = axes[0, 0]
    ax.loglog(amp[:, 1], -amp[:, 2] * 1e6, 'o', color='tab:blue', label='simulated (carrier)')
    ax.loglog(a_fine, [-ftr_closed_form(SWEEP_HZ, a) * 1e6 for a in a_fine], '-', color='tab:blue', alpha=0.5,
              label=r'closed form $k_f(0)/\langle k_f\rangle - 1$')
    ax.set_ylabel('scale factor decrease [ppm]')
    ax.set_title(f'force-to-rebalance: scale factor, {SWEEP_HZ:g} Hz', fontsize=9)
    ax = axes[0, 1]
    ax.semilogx(freq[:, 0], freq[:, 2] * 1e6, 'o', color='tab:blue', label='simulated (carrier)')
    ax.semilogx(freq[:, 0], freq[:, 3] * 1e6, '-', color='tab:blue', alpha=0.5,
                label=r'closed form ($\langle k_f(0)/k_f\rangle$ below the 50 Hz loop)')
    ax.set_ylabel('scale factor change [ppm]')
    ax.set_ylim(1.3 * freq[:, 3].min() * 1e6, 0.0)
    worst = np.max(np.abs(np.concatenate([freq[:, 2] / freq[:, 3], amp[:, 2] / amp[:, 3]]) - 1.0))
    ax.set_title(f'force-to-rebalance: scale factor, {SWEEP_M_S2:g} m/s²\n(all within {worst:.1%} of the closed '
                 'form)', fontsize=9)
    # force-to-rebalance: the bias at zero rate
    for ax, d, x in ((axes[1, 0], amp, 1), (axes[1, 1], freq, 0)):
        ax.plot(d[:, x], d[:, 4] * 1e9, 'o', color='tab:green', label='simulated (carrier)')
        ax.axhline(0.0, color='tab:green', alpha=0.5, label='closed form: 0')
        ax.set_ylabel('bias at zero rate [nrad/s]')
        if x == 0:
            ax.set_xscale('log')
    axes[1, 0].set_title(f'force-to-rebalance: bias, {SWEEP_HZ:g} Hz', fontsize=9)
    axes[1, 1].set_title(f'force-to-rebalance: bias, {SWEEP_M_S2:g} m/s²', fontsize=9)
    # open loop: the bias
    ax = axes[2, 0]
    ax.loglog(amp[:, 1], np.abs(amp[:, 5]) * 1e6, 'o', color='tab:red', label='simulated (carrier)')
    forms = np.array([open_loop_closed_forms(a) for a in a_fine])
    ax.loglog(a_fine, np.abs(forms[:, 1]) * 1e6, '-', color='tab:red', alpha=0.5,
              label=r'closed form, mean detuning $\Omega(\langle\Delta\rangle)$')
    ax.loglog(a_fine, np.abs(forms[:, 0]) * 1e6, ':', color='tab:red', alpha=0.7,
              label=r'closed form, quasi-static $\langle\Omega(\Delta)\rangle$')
    ax.set_ylabel('|rectified bias| [µrad/s]')
    ax.set_title(f'open loop, quadrature 0.314 rad/s, offset 0.5 µm: bias, {SWEEP_HZ:g} Hz', fontsize=9)
    ax = axes[2, 1]
    ax.semilogx(freq[:, 0], freq[:, 5] * 1e6, 'o', color='tab:red', label='simulated (carrier)')
    ax.semilogx(freq[:, 0], freq[:, 7] * 1e6, '-', color='tab:red', alpha=0.5, label='closed form, mean detuning')
    ax.semilogx(freq[:, 0], freq[:, 6] * 1e6, ':', color='tab:red', alpha=0.7, label='closed form, quasi-static')
    ax.axvline(3.89, ls='--', color='k', lw=0.7, label='sense mode 3.9 Hz')
    ax.set_ylabel('rectified bias [µrad/s]')
    ax.set_ylim(1.3 * freq[:, 5].min() * 1e6, 0.0)
    worst = np.max(np.abs(np.concatenate([freq[:, 5] / freq[:, 7], amp[:, 5] / amp[:, 7]]) - 1.0))
    ax.set_title(f'open loop: bias, {SWEEP_M_S2:g} m/s²\n(all within {worst:.1%} of the mean-detuning form)',
                 fontsize=9)
    for ax in axes[:, 0]:
        ax.set_xlabel('vibration amplitude along 45° [m/s²]')
    for ax in axes[:, 1]:
        ax.set_xlabel('vibration frequency [Hz]')
    for ax in axes.flat:
        ax.grid(alpha=0.3, which='both')
        ax.legend(fontsize=7)
    fig.suptitle(f'Vibration rectification, one ring, carrier fidelity, noise off, support {SUPPORT_N_M:g} N/m '
                 '(bench/vibration_rectification.py)', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == '__main__':
    main()
