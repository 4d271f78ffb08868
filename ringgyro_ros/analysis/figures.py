"""Figures of the analysis tools (matplotlib, Agg backend: files only, no display)."""
from __future__ import annotations

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

DPI = 110


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def frequencies(path, table, sim, model_label):
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(table[:, 0], table[:, 1], color='tab:brown', label=r'$\omega_1$ (eigenproblem)')
    ax.plot(table[:, 0], table[:, 2], color='tab:blue', label=r'$\omega_2$ (eigenproblem)')
    ax.plot(sim[:, 0], sim[:, 1], 'o', mfc='none', color='tab:brown', label=r'$\omega_1$ (free vibration, simulated)')
    ax.plot(sim[:, 0], sim[:, 2], 's', mfc='none', color='tab:blue', label=r'$\omega_2$ (free vibration, simulated)')
    ax.set_xlabel(r'input rate $\Omega$ [rad/s]')
    ax.set_ylabel('natural frequency [rad/s]')
    ax.set_title(f'Fig. 4: natural frequencies of the rotating ring\n({model_label}, linearised, no electrodes)')
    ax.ticklabel_format(axis='y', useOffset=False)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def amplitude_ratio(path, sweep, omega0, drive_w0, model_label, omega_rad_s):
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(sweep[:, 0], sweep[:, 2], '-', color='tab:gray', label='linearised model (analytic)')
    ax.plot(sweep[:, 0], sweep[:, 1], 'o', ms=4, color='tab:red', label='simulated to steady state')
    ax.axvline(omega0, ls=':', color='k', label=fr'mechanical $\omega_0$ = {omega0:.1f} rad/s')
    ax.axvline(drive_w0, ls='--', color='tab:green', label=f'drive-mode resonance {drive_w0:.1f} rad/s')
    ax.set_xlabel(r'drive frequency $\omega$ [rad/s]')
    ax.set_ylabel(r'$|B_n / A_n|$ [-]')
    ax.set_title(f'Fig. 5: amplitude ratio at $\\Omega$ = {omega_rad_s:.4g} rad/s\n({model_label})')
    ax.ticklabel_format(axis='x', useOffset=False)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def time_response(path, runs, coordinate, title):
    """runs: list of (label, t, x); coordinate 0 (A) or 2 (B)."""
    fig, axes = plt.subplots(len(runs), 1, figsize=(7, 2.3 * len(runs)), sharex=True)
    axes = [axes] if len(runs) == 1 else axes
    name = 'A_n' if coordinate == 0 else 'B_n'
    for ax, (label, t, x) in zip(axes, runs):
        ax.plot(t * 1e3, x[:, coordinate] * 1e6, lw=0.4)
        ax.set_ylabel(f'${name}$ [µm]')
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel('time [ms]')
    fig.suptitle(title, fontsize=10)
    _save(fig, path)


def phase_portraits(path, runs, coordinate, title):
    fig, axes = plt.subplots(1, len(runs), figsize=(3.6 * len(runs), 3.6))
    axes = [axes] if len(runs) == 1 else axes
    name = 'A_n' if coordinate == 0 else 'B_n'
    for ax, (label, _t, x) in zip(axes, runs):
        ax.plot(x[:, coordinate] * 1e6, x[:, coordinate + 1], lw=0.5)
        ax.locator_params(nbins=5)
        ax.set_xlabel(f'${name}$ [µm]')
        ax.set_ylabel(f'$\\dot {name}$ [m/s]')
        ax.set_title(label, fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    _save(fig, path)


def poincare(path, sections, coordinate, title):
    """sections: list of (label, points (n, 4), spread); panels share their axes, so a
    periodic (converged) section shows as the single point it is."""
    fig, axes = plt.subplots(1, len(sections), figsize=(3.6 * len(sections), 3.6), sharex=True, sharey=True)
    axes = [axes] if len(sections) == 1 else axes
    name = 'A_n' if coordinate == 0 else 'B_n'
    for ax, (label, pts, spread) in zip(axes, sections):
        ax.plot(pts[:, coordinate] * 1e6, pts[:, coordinate + 1], '.', ms=3)
        ax.set_xlabel(f'${name}$ [µm]')
        ax.set_ylabel(f'$\\dot {name}$ [m/s]')
        ax.set_title(f'{label}\nspread {spread:.1e}', fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    _save(fig, path)


def allan(path, curves, fits, analytic=None, title=''):
    """sigma(tau) per axis (log-log) with the fitted N / sqrt(tau), B floor and K sqrt(tau / 3)
    lines; ``analytic`` (tau, sigma) overlays the configured noise's closed form."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4.8))
    colors = {'x': 'tab:red', 'y': 'tab:green', 'z': 'tab:blue'}
    for axis, (taus, adev) in curves.items():
        c = colors.get(axis, 'k')
        ax.loglog(taus, adev, 'o', ms=3, color=c, label=f'{axis}: overlapping Allan deviation')
        f = fits[axis]
        t = np.asarray(taus)
        if np.isfinite(f.arw_rad_s_rthz):
            ax.loglog(t, f.arw_rad_s_rthz / np.sqrt(t), '-', lw=0.8, color=c,
                      label=f'{axis}: N = {f.arw_rad_s_rthz:.3g} rad/s/√Hz ({f.arw_deg_rt_h:.3g} °/√h)')
        if np.isfinite(f.bias_instability_rad_s):
            ax.axhline(f.bias_instability_rad_s * 0.664, ls=':', lw=0.8, color=c,
                       label=f'{axis}: B = {f.bias_instability_rad_s:.3g} rad/s ({f.bias_instability_deg_h:.3g} °/h)')
        if np.isfinite(f.rrw_rad_s2_rthz):
            ax.loglog(t, f.rrw_rad_s2_rthz * np.sqrt(t / 3.0), '--', lw=0.8, color=c,
                      label=f'{axis}: K = {f.rrw_rad_s2_rthz:.3g} rad/s/√s')
    if analytic is not None:
        ax.loglog(analytic[0], analytic[1], 'k-', lw=1.6, alpha=0.4, label='analytic (configured noise)')
    ax.set_xlabel(r'cluster time $\tau$ [s]')
    ax.set_ylabel(r'$\sigma(\tau)$ [rad/s]')
    ax.set_title(title or 'Allan deviation (IEEE Std 952); dotted: 0.664 B', fontsize=9)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=7)
    _save(fig, path)


def bode(path, curves, title):
    """``curves``: (label, freqs [Hz], measured, analytic, -3 dB [Hz]) per sense mode."""
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    colors = ('tab:blue', 'tab:red', *(f'C{k}' for k in range(2, max(2, len(curves)))))   # one per sense mode
    for (label, freqs_hz, measured, analytic, bandwidth_hz), color in zip(curves, colors):
        ax1.semilogx(freqs_hz, 20 * np.log10(np.abs(analytic)), '-', color=color, lw=0.9, alpha=0.6,
                     label=f'{label}: analytic')
        ax1.semilogx(freqs_hz, 20 * np.log10(np.abs(measured)), 'o', color=color, ms=4,
                     label=f'{label}: simulated, -3 dB at {bandwidth_hz:.3g} Hz')
        ax1.axvline(bandwidth_hz, ls=':', color=color, lw=0.8)
        ax2.semilogx(freqs_hz, np.degrees(np.unwrap(np.angle(analytic))), '-', color=color, lw=0.9, alpha=0.6)
        ax2.semilogx(freqs_hz, np.degrees(np.unwrap(np.angle(measured))), 'o', color=color, ms=4)
    ax1.axhline(-3.0103, ls=':', color='k', lw=0.8)
    ax1.set_ylabel('gain [dB]')
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3, which='both')
    ax2.set_xlabel('input rate frequency [Hz]')
    ax2.set_ylabel('phase [deg]')
    ax2.grid(alpha=0.3, which='both')
    ax1.set_title(title, fontsize=8)
    _save(fig, path)


def linearity(path, rates_deg_s, curves, title):
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, err in curves.items():
        ax.plot(rates_deg_s, np.asarray(err) * 1e6, 'o-', ms=3, label=label)
    ax.set_xlabel('input rate [deg/s]')
    ax.set_ylabel('scale-factor error [ppm]')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


# ---- the datasheet (ringgyro_analyze datasheet) ----------------------------------------------------------

AXIS_COLORS = {'x': 'tab:red', 'y': 'tab:green', 'z': 'tab:blue'}


def datasheet_allan(path, curves, title):
    """``curves``: axis -> (taus [s], sigma [rad/s], analytic sigma, NoiseFigures)."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4.8))
    for axis, (taus, sig, analytic, fit) in curves.items():
        c = AXIS_COLORS.get(axis, 'k')
        ax.loglog(taus, sig, 'o', ms=3, color=c, label=f'{axis}: simulated (overlapping)')
        ax.loglog(taus, analytic, '-', lw=1.2, alpha=0.6, color=c, label=f'{axis}: the configured noise (analytic)')
        if np.isfinite(fit.bias_instability_rad_s):
            ax.axhline(0.664 * fit.bias_instability_rad_s, ls=':', lw=0.8, color=c)
    ax.set_xlabel(r'cluster time $\tau$ [s]')
    ax.set_ylabel(r'$\sigma(\tau)$ [rad/s]')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=7)
    _save(fig, path)


def datasheet_rate_table(path, levels, residuals, full_scale, title):
    """Residuals from each ring's least-squares line, in ppm of the full-scale output, against the rate."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for axis, resid in residuals.items():
        ax.plot(np.degrees(levels), np.asarray(resid) * 1e6, 'o-', ms=4, color=AXIS_COLORS.get(axis, 'k'),
                label=f'{axis} ring, rate about {axis}')
    ax.axhline(0.0, color='k', lw=0.6)
    ax.set_xlabel('table rate [deg/s]')
    ax.set_ylabel('residual from the fitted line [ppm of full scale]')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def datasheet_temperature(path, data, title):
    """Bias change (against the run held at the start temperature) and scale-factor change against the die
    temperature on the ramp: measured bins, the fit and the expected model."""
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    temp = data['die_k']
    for axis in data['bias']:
        c = AXIS_COLORS.get(axis, 'k')
        b = data['bias'][axis]
        ax1.plot(temp, b, '.', ms=3, color=c, label=f'{axis}: simulated')
        beta = data['bias_fit'][axis]
        ax1.plot(temp, beta[0] + beta[1] * (temp - data['reference_k']) + beta[2] * data['die_rate'], '-', lw=0.9,
                 color=c, alpha=0.6, label=f'{axis}: fit b0 + b dT + c dT/dt')
        exp = data['bias_expected'][axis]
        if exp is not None:
            ax1.plot(temp, beta[0] + exp[0] * (temp - data['reference_k']) + exp[1] * data['die_rate'], '--', lw=0.9,
                     color=c, label=f'{axis}: expected (tempcos), offset of the fit')
        ax2.plot(temp, np.asarray(data['sf'][axis]) * 1e6, '.', ms=3, color=c, label=f'{axis}: simulated')
        s = data['sf_expected'][axis]
        if s is not None:
            ax2.plot(temp, s * (temp - data['reference_k']) * 1e6, '--', lw=0.9, color=c, label=f'{axis}: expected')
    ax1.set_ylabel('bias change [rad/s]')
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=6, ncol=2)
    ax2.set_xlabel('die temperature [K]')
    ax2.set_ylabel('scale factor change [ppm]')
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=6, ncol=2)
    ax1.set_title(title, fontsize=9)
    _save(fig, path)


def datasheet_vibration(path, data, title):
    """Bias change and scale-factor change per ring and vibration axis: measured and expected."""
    keys = [(ring, inp) for inp in 'xyz' for ring in data['axes']]
    labels = [f'{ring} ring\nvib. {inp}' for ring, inp in keys]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    xs = list(range(len(keys)))
    for ax, what, unit, scale in ((ax1, 'bias', 'bias change [rad/s]', 1.0), (ax2, 'sf', 'scale factor change [ppm]',
                                                                              1e6)):
        ax.plot(xs, [data[what][k] * scale for k in keys], 'o', color='tab:blue', label='simulated (carrier)')
        exp = [(x, data[what + '_expected'][k] * scale) for x, k in zip(xs, keys)
               if data[what + '_expected'][k] is not None]
        if exp:
            ax.plot([e[0] for e in exp], [e[1] for e in exp], 'x', ms=9, color='tab:red', label='expected')
        ax.axhline(0.0, color='k', lw=0.6)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax2.set_xticks(xs)
    ax2.set_xticklabels(labels, fontsize=7)
    ax1.set_title(title, fontsize=9)
    _save(fig, path)


def datasheet_bandwidth(path, data, title):
    """Gain and phase of each ring's output against the analytic response."""
    import numpy as np

    f = data['freqs']
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    for axis in data['measured']:
        c = AXIS_COLORS.get(axis, 'k')
        m, a = data['measured'][axis], data['analytic'][axis]
        ax1.semilogx(f, 20 * np.log10(np.abs(a)), '-', color=c, alpha=0.5, label=f'{axis}: analytic')
        ax1.semilogx(f, 20 * np.log10(np.abs(m)), 'o', ms=3, color=c, label=f'{axis}: simulated')
        ax2.semilogx(f, np.degrees(np.unwrap(np.angle(a))), '-', color=c, alpha=0.5)
        ax2.semilogx(f, np.degrees(np.unwrap(np.angle(m))), 'o', ms=3, color=c)
    ax1.axhline(-3.0103, ls=':', color='k', lw=0.8)
    ax1.set_ylabel('gain [dB]')
    ax1.grid(alpha=0.3, which='both')
    ax1.legend(fontsize=7)
    ax2.set_xlabel('rate frequency [Hz]')
    ax2.set_ylabel('phase [deg]')
    ax2.grid(alpha=0.3, which='both')
    ax1.set_title(title, fontsize=9)
    _save(fig, path)


# ---- the whole-angle mode (ringgyro_analyze whole-angle) ---------------------------------------------------

def angle_drift(path, angle_deg, drift_rad_s, expected_rad_s, title):
    """The rate-equivalent drift against the pattern angle: simulated samples and the closed form."""
    import numpy as np

    order = np.argsort(angle_deg)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(angle_deg, drift_rad_s, 'o', ms=3, mfc='none', color='tab:blue',
            label='simulated: reading minus the input rate')
    ax.plot(np.asarray(angle_deg)[order], np.asarray(expected_rad_s)[order], '-', color='tab:red', lw=0.9,
            label='closed form (docs/whole_angle.md section 4)')
    ax.set_xlabel('pattern angle θ against the case [deg]')
    ax.set_ylabel('rate-equivalent drift [rad/s]')
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(range(0, 361, 45))
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def lock_in(path, input_rad_s, measured_rad_s, closed_form, threshold_rad_s, title):
    """The mean reading against the input rate, the closed form (``closed_form``: (inputs, readings) on a fine
    grid) and the closed-form threshold +-Omega_L marked."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(input_rad_s, input_rad_s, ':', color='k', lw=0.8, label='ideal: reading = input')
    ax.plot(closed_form[0], closed_form[1], '-', color='tab:gray', lw=1.6,
            label='closed form (docs/whole_angle.md section 4)')
    ax.plot(input_rad_s, measured_rad_s, 'o', ms=4, mfc='none', color='tab:blue', label='simulated mean reading')
    if threshold_rad_s > 0.0:
        for sign in (1.0, -1.0):
            ax.axvline(sign * threshold_rad_s, ls='--', color='tab:red', lw=0.9,
                       label=f'closed-form threshold ±{threshold_rad_s:.4g} rad/s' if sign > 0 else None)
    ax.set_xlabel('input rate Ω [rad/s]')
    ax.set_ylabel('mean rate reading [rad/s]')
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)
