"""Subcommands of ``ringgyro_analyze``: compute, write CSV and PNG, return a summary.

Drives (the paper gives no voltages, gap or area; docs/model.md):

- ``default``: the configured sensor (about 52 nm of drive, the linear regime);
- ``large``: gap 20 um, V_dc 40 V (pickoffs 40 V), V_ac 20 V, driven at the linear
  drive-mode resonance: 5.3 um of drive with gamma = 0, where the geometric
  nonlinearity (8.1e9 X^2 of the stiffness) is plainly visible when gamma is on.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import pathlib

import numpy as np

from ..physics import linear
from ..physics.model import ModalCoefficients, electrode_array
from . import compute

PAPER_RATE_RAD_S = 2.0 * math.pi
FIGURE_STEPS_PER_CYCLE = 64
"""Trajectories for figures are integrated (and drawn) at 64 points per drive cycle."""
LARGE_DRIVE = {'gap_m': 20e-6, 'v_dc_v': 40.0, 'pickoff_bias_v': 40.0, 'v_ac_v': 20.0}


def model_label(config, gamma=None) -> str:
    nl = config.ring.nonlinear if gamma is None else gamma
    return f'{config.ring.formulation} formulation, {"nonlinear" if nl else "gamma = 0"}'


def linear_drive_omega(config) -> float:
    coeffs = ModalCoefficients.from_ring(config.ring)
    n = config.ring.mode_number
    table = electrode_array(config.electrodes.electrodes(n), n, config.electrodes.min_gap_fraction)
    return math.sqrt(linear.linear_model(coeffs, table, 0.0).stiffness[0, 0] / coeffs.m0)


def large_drive(config, nonlinear: bool):
    """The ``large`` drive (module docstring), at the linear drive-mode resonance."""
    e = dataclasses.replace(config.electrodes, **LARGE_DRIVE)
    c = dataclasses.replace(config, electrodes=e, ring=dataclasses.replace(config.ring, nonlinear=nonlinear))
    c = dataclasses.replace(c, drive_frequency_hz=linear_drive_omega(c) / (2.0 * math.pi))
    c.validate()
    return c


def write_csv(path, header, rows):
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in rows:
            w.writerow([repr(v) if isinstance(v, float) else v for v in row])  # round-trip exact


def frequencies(config, out: pathlib.Path, omega_max_rad_s: float = 100.0, sim_rates=(0.0, 2 * math.pi, 30.0, 60.0,
                100.0)):
    from . import figures  # here: matplotlib costs about half a second of every start
    grid = sorted(set(np.round(np.arange(0.0, omega_max_rad_s + 1e-9, 2.5), 9)) | {PAPER_RATE_RAD_S})
    table = compute.frequency_table(config, grid)
    sim = compute.simulated_frequencies(config, list(sim_rates))
    write_csv(out / 'frequencies.csv', ['omega_rad_s', 'omega1_rad_s', 'omega2_rad_s'], table.tolist())
    write_csv(out / 'frequencies_simulated.csv',
              ['omega_rad_s', 'omega1_sim_rad_s', 'omega2_sim_rad_s', 'omega1_eig_rad_s', 'omega2_eig_rad_s',
               'resolution_rad_s'], sim.tolist())
    figures.frequencies(out / 'frequencies.png', table, sim, model_label(config))
    row = table[np.argmin(np.abs(table[:, 0] - PAPER_RATE_RAD_S))]
    return {'table': table, 'sim': sim, 'at_2pi': row,
            'at_60': compute.frequency_table(config, [60.0])[0]}


def amplitude_ratio(config, out: pathlib.Path, points: int = 41, half_widths: float = 6.0, progress=None):
    from . import figures  # here: matplotlib costs about half a second of every start
    c = dataclasses.replace(config, axes=('z',))
    wd = compute.drive_omega(c)
    w0 = config.ring.omega0_rad_s
    zeta_w0 = config.ring.damping_ratio * w0
    freqs = wd + np.linspace(-half_widths, half_widths, points) * zeta_w0
    sweep = compute.amplitude_ratio_sweep(c, PAPER_RATE_RAD_S, freqs, progress=progress)
    write_csv(out / 'amplitude_ratio.csv', ['drive_omega_rad_s', 'ratio_simulated', 'ratio_linearised'],
              sweep.tolist())
    figures.amplitude_ratio(out / 'amplitude_ratio.png', sweep, w0, wd, model_label(config), PAPER_RATE_RAD_S)
    peak = sweep[np.argmax(sweep[:, 1]), 0]
    return {'sweep': sweep, 'peak_rad_s': float(peak), 'drive_resonance_rad_s': wd, 'half_bandwidth_rad_s': zeta_w0}


def fine(config):
    """``config`` integrated at FIGURE_STEPS_PER_CYCLE at least (smooth curves)."""
    return dataclasses.replace(config, steps_per_cycle=max(config.steps_per_cycle, FIGURE_STEPS_PER_CYCLE))


def _cases(config):
    return [
        ('default drive (52 nm), nonlinear', fine(dataclasses.replace(config, axes=('z',)))),
        ('large drive, gamma = 0', fine(large_drive(config, False))),
        ('large drive, nonlinear', fine(large_drive(config, True))),
    ]


def time_response(config, out: pathlib.Path, duration_s: float = 0.2):
    from . import figures  # here: matplotlib costs about half a second of every start
    runs, rows = [], []
    for label, c in _cases(config):
        t, x, _ = compute.trajectory(c, PAPER_RATE_RAD_S, duration_s)
        stride = max(1, len(t) // 20000)
        runs.append((label, t[::stride], x[::stride]))
        rows += [(label, *r) for r in np.column_stack([t[::stride], x[::stride]]).tolist()]
    write_csv(out / 'time_response.csv', ['case', 't_s', 'a_m', 'a_dot_m_s', 'b_m', 'b_dot_m_s'], rows)
    title = f'from rest at $\\Omega$ = 2$\\pi$ rad/s ({config.ring.formulation} formulation)'
    figures.time_response(out / 'time_response_A.png', runs, 0, 'Fig. 6: drive coordinate $A_n$ ' + title)
    figures.time_response(out / 'time_response_B.png', runs, 2, 'Fig. 7: sense coordinate $B_n$ ' + title)
    return {label: float(np.abs(x[:, 0]).max()) for label, _, x in runs}


def phase(config, out: pathlib.Path, settle_s: float = 0.6, cycles: int = 40):
    from . import figures  # here: matplotlib costs about half a second of every start
    runs, rows = [], []
    for label, c in _cases(config):
        wd = compute.drive_omega(c)
        t, x, _ = compute.trajectory(c, PAPER_RATE_RAD_S, settle_s + cycles * 2 * math.pi / wd, keep_from_s=settle_s)
        runs.append((label, t, x))
        rows += [(label, *r) for r in np.column_stack([t, x]).tolist()]
    write_csv(out / 'phase.csv', ['case', 't_s', 'a_m', 'a_dot_m_s', 'b_m', 'b_dot_m_s'], rows)
    figures.phase_portraits(out / 'phase_A.png', runs, 0, f'Fig. 8: steady-state phase portraits of $A_n$ '
                            f'after {settle_s:g} s ({config.ring.formulation})')
    figures.phase_portraits(out / 'phase_B.png', runs, 2, f'Fig. 9: steady-state phase portraits of $B_n$ '
                            f'after {settle_s:g} s ({config.ring.formulation})')
    return {}


def poincare(config, out: pathlib.Path, settle_s: float = 1.0, periods: int = 2000):
    """Sections at steady state (after ``settle_s``) and, for contrast, from the start."""
    from . import figures  # here: matplotlib costs about half a second of every start
    sections, rows = [], []
    for gamma in (True, False):
        c = fine(large_drive(config, gamma))
        for settle, when in ((settle_s, f'after {settle_s:g} s'), (0.0, 'from rest (transient)')):
            pts, spread = compute.poincare_section(c, PAPER_RATE_RAD_S, settle, periods)
            label = f'{"nonlinear" if gamma else "gamma = 0"}, {when}'
            sections.append((label, pts, spread))
            rows += [(label, k, *p) for k, p in enumerate(pts.tolist())]
    write_csv(out / 'poincare.csv', ['case', 'period', 'a_m', 'a_dot_m_s', 'b_m', 'b_dot_m_s'], rows)
    write_csv(out / 'poincare_spread.csv', ['case', 'spread'], [(label, s) for label, _, s in sections])
    title = f'large drive, $\\Omega$ = 2$\\pi$ rad/s, {periods} drive periods'
    by = {label: (label, p, s) for label, p, s in sections}
    nl = [v for k, v in by.items() if k.startswith('nonlinear')]
    lin = [v for k, v in by.items() if k.startswith('gamma')]
    figures.poincare(out / 'poincare_nonlinear_A.png', nl, 0, 'Fig. 10: Poincaré map of $A_n$, nonlinear, ' + title)
    figures.poincare(out / 'poincare_nonlinear_B.png', nl, 2, 'Fig. 11: Poincaré map of $B_n$, nonlinear, ' + title)
    figures.poincare(out / 'poincare_linear_A.png', lin, 0, 'Fig. 12: Poincaré map of $A_n$, gamma = 0, ' + title)
    figures.poincare(out / 'poincare_linear_B.png', lin, 2, 'Fig. 13: Poincaré map of $B_n$, gamma = 0, ' + title)
    return {label: s for label, _, s in sections}


PERIODIC_SPREAD = 1e-6
"""A section spread below this (relative to the motion's amplitude) reads as periodic."""


def _length(x_m: float) -> str:
    for unit, scale in (('µm', 1e-6), ('nm', 1e-9), ('pm', 1e-12)):
        if abs(x_m) >= scale:
            return f'{x_m / scale:.3g} {unit}'
    return f'{x_m:.3g} m'


def _verdict(spread: float) -> str:
    return 'periodic: one point' if spread < PERIODIC_SPREAD else f'not periodic (spread {spread:.1e})'


def report(config, out: pathlib.Path, results: dict) -> pathlib.Path:
    f = results['frequencies']
    a = results['amplitude_ratio']
    p = results['poincare']
    amps = list(results['time_response'].values())   # default, large gamma = 0, large nonlinear
    w0 = config.ring.omega0_rad_s
    coeffs = ModalCoefficients.from_ring(config.ring)
    tau_ms = 1e3 / coeffs.decay_rate_per_s
    e = config.electrodes
    lines = [
        '# ringgyro: the paper\'s section 4 reproduced from its equations',
        '',
        f'Model: {model_label(config)}; ring r = {config.ring.radius_m * 1e6:.4g} µm, '
        f'h = {config.ring.thickness_m * 1e6:.4g} µm, b = {config.ring.height_m * 1e6:.4g} µm, '
        f'E = {config.ring.youngs_modulus_pa / 1e9:.4g} GPa, ρ = {config.ring.density_kg_m3:.4g} kg/m³, '
        f'ζ = {config.ring.damping_ratio:g}, n = {config.ring.mode_number} (paper §4.1 by default). '
        'Electrode drives (the paper gives none): '
        f'**default** = the configured sensor (gap {e.gap_m * 1e6:.3g} µm, {e.v_dc_v:g} V DC ± {e.v_ac_v:g} V AC, '
        f'{_length(amps[0])} of drive); **large** = gap 20 µm, 40 V DC ± 20 V AC at the linear drive-mode '
        f'resonance ({_length(amps[1])} of drive with γ = 0, {_length(amps[2])} with γ). '
        f'Amplitude time constant 2m/c = {tau_ms:.3g} ms.',
        '',
        '## The paper\'s numbers beside the model\'s',
        '',
        '| quantity | paper | model (its equations) | reading |',
        '|---|---|---|---|',
        f'| ω0 | 2.4425e5 rad/s | {w0:.1f} rad/s | the paper rounds |',
        f'| f0 | 38 873.59 Hz | {w0 / (2 * math.pi):.2f} Hz | the paper\'s Hz is its rounded rad/s over 2π |',
        f'| ω1, ω2 at Ω = 2π rad/s | 2.4422e5, 2.4428e5 rad/s | {f["at_2pi"][1]:.2f}, {f["at_2pi"][2]:.2f} '
        f'rad/s (split {f["at_2pi"][2] - f["at_2pi"][1]:.3f} = 2Ω/n) | the paper\'s values are Ω = 60 '
        f'rad/s: {f["at_60"][1]:.2f}, {f["at_60"][2]:.2f} (60 rpm entered as 60 rad/s) |',
        f'| \\|B/A\\| peak | at ω0 | at {a["peak_rad_s"]:.1f} rad/s; drive-mode resonance '
        f'{a["drive_resonance_rad_s"]:.1f} (half bandwidth {a["half_bandwidth_rad_s"]:.1f}) | electrostatic '
        f'softening lowers it {w0 - a["drive_resonance_rad_s"]:.1f} rad/s below the mechanical ω0 |',
        f'| Poincaré, γ = 0 | quasi-periodic | spread {p["gamma = 0, after 1 s"]:.1e} after 1 s | '
        f'{_verdict(p["gamma = 0, after 1 s"])} |',
        f'| Poincaré, nonlinear | multiple equilibria | spread {p["nonlinear, after 1 s"]:.1e} after 1 s | '
        f'{_verdict(p["nonlinear, after 1 s"])}; from rest (the transient) the spread is '
        f'{p["nonlinear, from rest (transient)"]:.1e} |',
        '',
        'Discrepancies (docs/model.md §7): per-area Eqs. 12-13 with a force in N (6.7e7 too weak a drive as '
        'printed), damping without mass (ζ 2.9e-4 effective), a sign-changing V² cos ωt force, flipped gap '
        'signs in Eq. 16. The simulated Poincaré spread is the RMS distance of the section points from their '
        f'mean over the RMS amplitude; below {PERIODIC_SPREAD:g} reads as periodic.',
        '',
        '## Figures',
        '',
    ]
    readings = [
        ('frequencies.png', 'ω1, ω2 split as ω0 ∓ Ω/n; simulated free vibration (markers) against the '
         f'eigenproblem (lines): largest difference '
         f'{max(abs(f["sim"][:, 1] - f["sim"][:, 3]).max(), abs(f["sim"][:, 2] - f["sim"][:, 4]).max()):.1e} '
         'rad/s.'),
        ('amplitude_ratio.png', f'|B/A| at Ω = 2π peaks at {a["peak_rad_s"]:.1f} rad/s; the drive-mode '
         f'resonance is {a["drive_resonance_rad_s"]:.1f} rad/s; markers are simulation, the line the '
         'linearised model.'),
        ('time_response_A.png', f'From rest: the default drive builds up to {_length(amps[0])} with the '
         f'{tau_ms:.3g} ms time constant; the large drive reaches {_length(amps[1])} with γ = 0 and '
         f'{_length(amps[2])} when γ is on.'),
        ('time_response_B.png', 'The Coriolis-excited sense coordinate follows the drive envelope.'),
        ('phase_A.png', 'Steady-state orbits of the drive coordinate for the three cases.'),
        ('phase_B.png', 'Sense-mode orbits: closed curves (periodic motion).'),
        ('poincare_nonlinear_A.png', f'Nonlinear, after 1 s: {_verdict(p["nonlinear, after 1 s"])}; from rest '
         'the section traces the transient.'),
        ('poincare_nonlinear_B.png', 'Same for the sense coordinate.'),
        ('poincare_linear_A.png', f'γ = 0, after 1 s: {_verdict(p["gamma = 0, after 1 s"])}; from rest the '
         'section traces the transient.'),
        ('poincare_linear_B.png', 'Same for the sense coordinate.'),
    ]
    for name, reading in readings:
        lines += [f'![{name}]({name})', '', reading, '']
    path = out / 'report.md'
    path.write_text('\n'.join(lines))
    return path


def allan(out: pathlib.Path, tau0_s: float, data: dict, analytic=None, title: str = '') -> dict:
    """Overlapping Allan deviation per axis, the fitted N, B, K (IEEE Std 952), CSV and PNG.

    ``data`` maps an axis name to its rate samples [rad/s] spaced by ``tau0_s``, NaN where a sample was
    lost (:func:`.allan.record_curve`: then the whole clusters only); axes whose
    samples are all equal (no ring there, or no noise) are skipped. ``analytic`` is an optional
    (tau, sigma) curve of the configured noise. Writes allan.csv (sigma per axis at every
    tau), allan_figures.csv and allan.png; returns {axis: NoiseFigures}.
    """
    from . import allan as adev_mod
    from . import figures  # here: matplotlib costs about half a second of every start

    curves, fits = {}, {}
    for axis, rate in data.items():
        rate = np.asarray(rate, dtype=float)
        kept = ~np.isnan(rate)
        if kept.sum() < 8 or np.ptp(rate[kept]) == 0.0:
            continue
        try:
            taus, sig, fits[axis] = adev_mod.record_curve(rate, tau0_s)
        except ValueError as exc:
            msg = f'{axis}: {exc}'
            raise ValueError(msg) from None
        curves[axis] = (taus, sig)
    if not curves:
        msg = 'no axis has varying rate samples: nothing to analyse (is the noise off?)'
        raise ValueError(msg)
    axes = list(curves)
    taus = curves[axes[0]][0]
    write_csv(out / 'allan.csv', ['tau_s', *[f'sigma_{a}_rad_s' for a in axes]],
              [[float(t), *[float(curves[a][1][i]) for a in axes]] for i, t in enumerate(taus)])
    write_csv(out / 'allan_figures.csv',
              ['axis', 'arw_rad_s_rthz', 'arw_deg_rt_h', 'bias_instability_rad_s', 'bias_instability_deg_h',
               'rrw_rad_s2_rthz', 'tau_at_minimum_s'],
              [[a, f.arw_rad_s_rthz, f.arw_deg_rt_h, f.bias_instability_rad_s, f.bias_instability_deg_h,
                f.rrw_rad_s2_rthz, f.tau_min_s] for a, f in fits.items()])
    figures.allan(out / 'allan.png', curves, fits, analytic, title)
    return fits


def sense_modes(config) -> list:
    """(mode name, config) for each sense mode (:data:`..physics.sense_modes.SENSE_MODES`) this configuration
    can run (open loop always; force-to-rebalance where the formulation and layout allow it)."""
    from ..errors import ConfigError
    from ..physics.sense_modes import SENSE_MODES

    out = []
    for mode in SENSE_MODES:
        c = dataclasses.replace(config, loops=dataclasses.replace(config.loops, sense_mode=mode))
        try:
            c.validate()
        except ConfigError:
            continue
        out.append((mode, c))
    return out


def bode(config, out: pathlib.Path, points: int = 15, f_min_hz: float = 0.2, f_max_hz: float | None = None) -> dict:
    """Frequency response of the rate output in both sense modes, simulated and analytic (the
    open-loop sense pole; the sampled rebalance loop), with the output decimator: bode.csv, bode.png.
    The summary has each mode's -3 dB frequency of the output and of the loop alone (decimator
    divided out; what ``sense.bandwidth_hz`` sets), the analytic loop's and the group delay."""
    from . import figures, response  # here: matplotlib costs about half a second of every start

    rows, curves, summary = [], [], {}
    for mode, c in sense_modes(config):
        bw_analytic = response.analytic_bandwidth_hz(c)
        # up to four bandwidths (at least 60 Hz), below the output's Nyquist
        top = f_max_hz or min(0.45 * c.output_rate_hz, max(60.0, 4.0 * bw_analytic))
        freqs = np.logspace(math.log10(f_min_hz), math.log10(top), points)
        measured = response.measured_response(c, freqs)
        analytic = response.analytic_response(c, freqs)
        bw = response.bandwidth_hz(freqs, measured)
        # the sense loop alone: the output decimator's boxcar divided out (at 200 Hz it costs 0.9 dB at 50 Hz)
        interval = 1.0 / c.output_rate_hz
        loop = measured / (np.sinc(freqs * interval) * np.exp(-1j * math.pi * freqs * interval))
        bw_loop = response.bandwidth_hz(freqs, loop)
        delay = response.group_delay_s(freqs, measured)
        rows += [[mode, float(f), float(20 * np.log10(abs(m))), float(np.degrees(np.angle(m))), float(d),
                  float(20 * np.log10(abs(a))), float(np.degrees(np.angle(a)))]
                 for f, m, d, a in zip(freqs, measured, delay, analytic)]
        curves.append((mode, freqs, measured, analytic, bw))
        summary.update({f'{mode}_bandwidth_hz': bw, f'{mode}_loop_bandwidth_hz': bw_loop,
                        f'{mode}_analytic_bandwidth_hz': bw_analytic, f'{mode}_group_delay_s': float(delay[0])})
    write_csv(out / 'bode.csv', ['sense_mode', 'frequency_hz', 'gain_db', 'phase_deg', 'group_delay_s',
                                 'analytic_gain_db', 'analytic_phase_deg'], rows)
    lines = '\n'.join(f'{m}: -3 dB {summary[m + "_bandwidth_hz"]:.3g} Hz, loop alone '
                      f'{summary[m + "_loop_bandwidth_hz"]:.3g} '
                      f'(analytic {summary[m + "_analytic_bandwidth_hz"]:.3g}), '
                      f'delay {summary[m + "_group_delay_s"] * 1e3:.1f} ms' for m, *_ in curves)
    figures.bode(out / 'bode.png', curves,
                 f'Rate frequency response ({config.fidelity} fidelity, {model_label(config)}, output '
                 f'{config.output_rate_hz:g} Hz)\n{lines}')
    return summary


def linearity(config, out: pathlib.Path, points: int = 13) -> dict:
    """Scale-factor error against rate up to the range, both sense modes, with and without gamma:
    linearity.csv/.png."""
    from . import figures, response  # here: matplotlib costs about half a second of every start

    rates = np.linspace(-config.range_rad_s, config.range_rad_s, points) * 0.98
    rates = rates[rates != 0.0]
    curves, names = {}, []
    for mode, cm in sense_modes(config):
        for nonlinear in (True, False):
            c = dataclasses.replace(cm, ring=dataclasses.replace(cm.ring, nonlinear=nonlinear))
            curves[f'{mode}, {model_label(c)}'] = response.linearity(c, rates)
            names.append(f'sf_error_{mode}_{"gamma" if nonlinear else "linear"}')
    labels = list(curves)
    write_csv(out / 'linearity.csv', ['rate_rad_s', 'rate_deg_s', *names],
              [[float(r), float(np.degrees(r)), *[float(curves[k][i]) for k in labels]] for i, r in enumerate(rates)])
    figures.linearity(out / 'linearity.png', np.degrees(rates), curves,
                      f'Scale-factor error against rate ({config.fidelity} fidelity), to '
                      f'{np.degrees(config.range_rad_s):.0f} deg/s')
    return {k: float(np.max(np.abs(v))) for k, v in curves.items()}
