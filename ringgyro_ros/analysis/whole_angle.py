"""The whole-angle mode's own figures, measured on the simulated ring (``ringgyro_analyze whole-angle``, the
datasheet's pattern test): the angle-dependent drift against the pattern angle, the dead zone (lock-in), and
the angular gain, each beside the mode's closed forms (docs/whole_angle.md sections 3 and 4). Pure NumPy; no
ROS.

How the pattern is turned: by a **constant input rate**, not by virtual precession. The drift is then the
pattern's own physics, theta' + k Omega = D sin 2n(theta - theta_tau): virtual precession turns the pattern
with a force through the drive electrodes and the forcers, whose own gains and gap terms would add their
errors to what is measured. The runs start on the steady orbit and discard the ring's settling time; the
noise and the configured vibration are off (these are transfer figures, as ``bode``); the rate is read from
the pattern angle's increments, -dtheta / (k T_o) - Omega_v, the mode's estimator before the output layers
(triad, tempcos, range, LSB), so a configured bias or range does not enter the mode's figures.

- :func:`angle_drift`: one full turn of the pattern (360 deg) at a constant rate; per output sample the
  rate-equivalent drift (the reading minus the input) at the angle the sample's increment spans, beside
  :meth:`.sense_modes.whole_angle.WholeAngleSense.drift_rate_rad_s` there (with the sample's own Q / E) and the
  nonlinearity's elliptic turn (:func:`elliptic_drift_rad_s`, with its Q);
- :func:`lock_in`: the mean reading over whole slip periods at inputs about the closed-form threshold (both
  signs), beside :meth:`.sense_modes.whole_angle.WholeAngleSense.locked_rate_rad_s`;
- :func:`fit_drift`, :func:`lock_in_from_sweep`: the amplitude and axis of the drift's 2n-th harmonic, and
  the threshold by Adler's law (reading^2 = W^2 - Omega_L^2 above it), from the measured columns alone;
- :func:`pattern_fit`: the angular gain, the drift's harmonic and a constant from turns at +-Omega fitted
  together on the pattern angle (the datasheet's rows).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ConfigError

PATTERN_FIGURES = ('angular_gain', 'drift_rate_rad_s', 'drift_amplitude_rad_s', 'lock_in_threshold_rad_s',
                   'locked_rate_rad_s')
"""What a sense mode offers for these figures (:func:`offers_pattern`): a mode whose rate is read from a free
pattern's angle."""
TURN_S = 4.0
"""The drift's turn: the input rate turns the pattern through 360 degrees in about this time [s] ..."""
TURN_LOCK_IN_MULTIPLE = 3.0
"""... at least this many lock-in thresholds (so the pattern turns steadily)."""
LOCK_IN_FRACTIONS = (0.3, 0.6, 0.8, 0.9, 0.95, 1.05, 1.1, 1.2, 1.5, 2.0, 3.0)
"""The lock-in sweep's inputs as fractions of the closed-form threshold, each with both signs (and zero)."""
LOCK_IN_FALLBACK_RAD_S = 1.0
"""The sweep's unit where the closed form gives no threshold (no damping split) [rad/s]."""
SLIP_PERIODS = 2.0
"""A slipping input runs this many slip periods (the time the pattern takes over one period pi / n of the
drift) after settling ..."""
MIN_WINDOW_S = 1.0
MAX_WINDOW_S = 60.0
"""... within these bounds [s], but at least 1.1 periods up to MAX_PERIOD_S ..."""
MAX_PERIOD_S = 600.0
"""... [s] (a window that holds no whole period is averaged whole)."""
LOCK_TIME_CONSTANTS = 6.0
"""An input inside the dead zone runs this many of its locking time constants 1 / (|Delta(1/tau)| sqrt(1 -
(W / Omega_L)^2)) before its window (the pattern settles on its stable angle) ..."""
MAX_LOCK_S = 60.0
"""... at most this long [s]."""
SLIPPING_FRACTION = 0.3
"""Adler's law reads the threshold from the inputs whose mean reading (with Omega_v) is at least this fraction
of the input (W): nearer the threshold the reading is too sensitive to its own averaging."""


def offers_pattern(mode) -> bool:
    """Whether sense mode ``mode`` reads its rate from a free pattern's angle and offers its closed forms
    (:data:`PATTERN_FIGURES`)."""
    return all(callable(getattr(mode, name, None)) for name in PATTERN_FIGURES)


def lock_in_threshold_rad_s(axis_config) -> float:
    """The lock-in threshold of ring ``axis_config``'s sense mode [rad/s]: its closed form where the mode offers
    one (:data:`PATTERN_FIGURES`), 0 for a mode that holds the pattern still (it has no dead zone)."""
    mode = axis_config.loops.sense
    return float(mode.lock_in_threshold_rad_s(axis_config)) if offers_pattern(mode) else 0.0


def ring_config(config, axis: str = 'z', fidelity: str | None = None, quiet: bool = True):
    """The one ring on ``axis`` of ``config`` as these runs take it: its own per-axis values, the configured
    vibration off, a steady start, the noise off where ``quiet``, ``fidelity`` (None: the configured one);
    ConfigError (one line) if its sense mode does not offer the pattern's figures."""
    c = config.for_axis(axis)
    c = dataclasses.replace(c, axes=(axis,), fidelity=fidelity or c.fidelity, start_steady_state=True,
                            noise=dataclasses.replace(c.noise, enabled=c.noise.enabled and not quiet),
                            vibration=dataclasses.replace(c.vibration, sine_hz=(), sine_amplitude_m_s2=(),
                                                          random_psd_m2_s4_hz=(0.0, 0.0, 0.0)))
    if not offers_pattern(c.loops.sense):
        msg = (f'sense.mode {c.loops.sense_mode} holds the pattern still: the drift against the pattern angle and '
               'the lock-in are figures of a mode that reads the pattern angle')
        raise ConfigError(msg)
    c.validate()
    return c


@dataclasses.dataclass
class Run:
    """One constant-rate run of one ring after its settling: the output samples' times [s], the pattern angle
    [rad] (unwrapped), Q / E [-], Q [m^2], and the ring's design."""

    t_s: np.ndarray
    theta_rad: np.ndarray
    q_over_e: np.ndarray
    quadrature_m2: np.ndarray
    design: object
    omega_rad_s: float


def run_constant(config, omega_rad_s: float, window_s: float, settle_extra_s: float = 0.0) -> Run:
    """``config``'s one ring (:func:`ring_config`) at the constant rate ``omega_rad_s`` about its axis, its
    samples over ``window_s`` [s] after its settling time and ``settle_extra_s``; ConfigError (one line) if a
    sample there is not valid (the drive off its operating point, pull-in, non-finite)."""
    from ..physics.samples import Status
    from ..physics.sensor import GyroSensor
    from ..physics.settings import AXES

    axis = config.axes[0]
    omega = tuple(float(v) * omega_rad_s for v in AXES[axis])
    sensor = GyroSensor(config, omega)
    design = sensor.designs[0]
    start = design.settle_time_s + settle_extra_s
    t, blocks = sensor.advance_blocks(start + window_s, omega)
    b = blocks[0]
    keep = np.asarray(b.t_s) > start - 1e-12
    bad = np.flatnonzero(keep & ~np.isfinite(b.pattern_angle_rad) | keep & (b.pattern_energy_m2 <= 0.0))
    if len(bad) or keep.sum() < 3:
        where = f' at t = {b.t_s[bad[0]]:.3f} s' if len(bad) else ''
        msg = f'the {axis} ring at {omega_rad_s:.4g} rad/s has no valid pattern{where}; nothing to measure'
        raise ConfigError(msg)
    invalid = np.asarray(b.status)[keep] > int(Status.SATURATED)      # pull-in, non-finite
    if invalid.any():
        k = np.flatnonzero(keep)[np.flatnonzero(invalid)[0]]
        msg = f'the {axis} ring at {omega_rad_s:.4g} rad/s: {b.status_messages()[k]}; nothing to measure'
        raise ConfigError(msg)
    energy = np.asarray(b.pattern_energy_m2)[keep]
    quad = np.asarray(b.pattern_quadrature_m2)[keep]
    return Run(np.asarray(b.t_s)[keep], np.asarray(b.pattern_angle_rad)[keep], quad / energy, quad, design,
               float(omega_rad_s))


def reading(run: Run) -> tuple:
    """Per sample increment: (the angle the increment spans, the mean of its two ends [rad]; the rate the mode
    reads, -dtheta / (k dt) - Omega_v [rad/s]; Q / E there [-]), each (n - 1,)."""
    mode = run.design.sense
    k = mode.angular_gain(run.design)
    rate = -np.diff(run.theta_rad) / (k * np.diff(run.t_s)) - run.design.config.loops.virtual_rate_rad_s
    return 0.5 * (run.theta_rad[1:] + run.theta_rad[:-1]), rate, 0.5 * (run.q_over_e[1:] + run.q_over_e[:-1])


def elliptic_drift_rad_s(design, quadrature_m2) -> np.ndarray:
    """The nonlinearity's turn of an elliptical orbit, theta'_gamma = -((k3 - 2 kv omega^2) / (8 m0 omega)) Q / n
    [rad/s] at the quadrature ``quadrature_m2`` (n,) [m^2] (docs/whole_angle.md section 5); 0 with gamma off.
    The mode's own drift (:meth:`.sense_modes.whole_angle.WholeAngleSense.pattern_drift_rad_s`) leaves it out; with the
    quadrature loop off it is the largest angle term per unit Q."""
    q = np.asarray(quadrature_m2, dtype=float)
    if not design.config.ring.nonlinear:
        return np.zeros_like(q)
    c, w = design.coeffs, design.drive_omega_rad_s
    return -((c.k3 - 2.0 * c.kv * w * w) / (8.0 * c.m0 * w)) * q / design.config.ring.mode_number


def turn_rate_rad_s(config) -> float:
    """The input of the drift's turn [rad/s]: 2 pi / (k TURN_S), at least TURN_LOCK_IN_MULTIPLE thresholds,
    signed with the virtual precession (so the pattern turns at least that fast)."""
    mode = config.loops.sense
    k = mode.angular_gain_of(config)
    need = max(2.0 * math.pi / (k * TURN_S), TURN_LOCK_IN_MULTIPLE * mode.lock_in_threshold_rad_s(config))
    return need if config.loops.virtual_rate_rad_s >= 0.0 else -need


def angle_drift(config, omega_rad_s: float | None = None) -> dict:
    """The drift against the pattern angle over one full turn (module docstring) of ``config``'s ring
    (:func:`ring_config` first). Returns {'angle_rad' (n,), 'drift_rad_s' (n,), 'expected_rad_s' (n,),
    'omega_rad_s', 'window_s'}."""
    mode = config.loops.sense
    omega = turn_rate_rad_s(config) if omega_rad_s is None else float(omega_rad_s)
    k = mode.angular_gain_of(config)
    w = omega + config.loops.virtual_rate_rad_s
    lock = mode.lock_in_threshold_rad_s(config)
    mean_speed = k * math.sqrt(max(w * w - lock * lock, 0.0))
    if not mean_speed > 0.0:
        msg = f'at {omega:.4g} rad/s the pattern is locked (threshold {lock:.4g} rad/s): it does not turn'
        raise ConfigError(msg)
    window = 2.0 * math.pi / mean_speed + 2.0 / config.output_rate_hz
    run = run_constant(config, omega, window)
    angle, rate, qe = reading(run)
    gamma = elliptic_drift_rad_s(run.design, 0.5 * (run.quadrature_m2[1:] + run.quadrature_m2[:-1]))
    expected = mode.drift_rate_rad_s(config, angle, qe) - gamma / k
    return {'angle_rad': angle, 'drift_rad_s': rate - omega, 'expected_rad_s': expected, 'omega_rad_s': omega,
            'window_s': window}


def fit_drift(angle_rad, drift_rad_s, mode_number: int) -> dict:
    """The least-squares c + a sin 2n theta + b cos 2n theta of a drift against the pattern angle, read as
    c - A sin 2n(theta - theta_tau): {'amplitude_rad_s': A >= 0, 'axis_deg': theta_tau in [0, 180 / n) [deg]
    (the more damped axis of a damping split, modulo its period), 'offset_rad_s': c}."""
    x = 2 * mode_number * np.asarray(angle_rad, dtype=float)
    basis = np.column_stack([np.sin(x), np.cos(x), np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(basis, np.asarray(drift_rad_s, dtype=float), rcond=None)
    axis = math.degrees(math.atan2(b, -a)) / (2 * mode_number) % (180.0 / mode_number)
    return {'amplitude_rad_s': math.hypot(a, b), 'axis_deg': axis, 'offset_rad_s': float(c)}


def _sweep_inputs(config) -> np.ndarray:
    lock = config.loops.sense.lock_in_threshold_rad_s(config)
    unit = lock if lock > 0.0 else LOCK_IN_FALLBACK_RAD_S
    return np.array(sorted({0.0, *(s * f * unit for f in LOCK_IN_FRACTIONS for s in (1.0, -1.0))}))


def mean_reading(config, omega_rad_s: float) -> float:
    """The mean rate the mode reads at the constant input ``omega_rad_s`` [rad/s]: over whole slip periods
    where the window holds one, else over the whole window (locked: after the pattern
    settled on its stable angle). The run's length comes from the closed forms (SLIP_PERIODS, the locking time
    constant), only to size it."""
    mode = config.loops.sense
    n = config.ring.mode_number
    k = mode.angular_gain_of(config)
    lock = mode.lock_in_threshold_rad_s(config)
    w = omega_rad_s + config.loops.virtual_rate_rad_s
    extra = 0.0
    window = MIN_WINDOW_S
    if abs(w) > lock:
        period = (math.pi / n) / (k * math.sqrt(w * w - lock * lock))
        window = min(max(SLIP_PERIODS * period, MIN_WINDOW_S), max(MAX_WINDOW_S, min(1.1 * period, MAX_PERIOD_S)))
    elif lock > 0.0:
        split = abs(config.imperfections.damping_split_per_s)
        x = abs(w) / lock
        extra = min(LOCK_TIME_CONSTANTS / (split * math.sqrt(max(1.0 - x * x, 1e-12))), MAX_LOCK_S)
    run = run_constant(config, omega_rad_s, window, extra)
    return whole_period_mean(run, n)


def whole_period_mean(run: Run, mode_number: int) -> float:
    """The mean reading of ``run`` from its first sample to the last at which the pattern has turned a further
    multiple of pi / n from it (whole periods of the drift), or over all of it if it never has [rad/s]."""
    k = run.design.sense.angular_gain(run.design)
    # the first sample is at the drift's phase 0 by definition; each further pi / n the pattern has turned
    # from it is the same phase again
    period = math.pi / mode_number
    theta, t = run.theta_rad - run.theta_rad[0], run.t_s - run.t_s[0]
    turns = np.floor(np.abs(theta) / period)
    crossings = np.flatnonzero(np.diff(turns) > 0) + 1
    if len(crossings):
        # the instant the pattern reaches the last whole period, between its two samples (linear)
        i = crossings[-1]
        target = math.copysign(turns[i] * period, theta[i])
        span_s = t[i - 1] + (target - theta[i - 1]) / (theta[i] - theta[i - 1]) * (t[i] - t[i - 1])
        turned = target
    else:
        span_s, turned = t[-1], theta[-1]
    return float(-turned / (k * span_s) - run.design.config.loops.virtual_rate_rad_s)


def lock_in(config, progress=None) -> dict:
    """The dead zone of ``config``'s ring (:func:`ring_config` first): {'input_rad_s' (n,), 'measured_rad_s'
    (n,), 'expected_rad_s' (n,) (:meth:`locked_rate_rad_s`), 'threshold_rad_s' (the closed form)}."""
    mode = config.loops.sense
    inputs = _sweep_inputs(config)
    measured = []
    for i, omega in enumerate(inputs):
        measured.append(mean_reading(config, float(omega)))
        if progress is not None:
            progress(i + 1, len(inputs))
    lock = mode.lock_in_threshold_rad_s(config)
    return {'input_rad_s': inputs, 'measured_rad_s': np.array(measured), 'threshold_rad_s': lock,
            'expected_rad_s': mode.locked_rate_rad_s(inputs, lock, config.loops.virtual_rate_rad_s)}


def lock_in_from_sweep(input_rad_s, measured_rad_s, virtual_rate_rad_s: float = 0.0) -> float:
    """The lock-in threshold read off a sweep by Adler's law, Omega_L^2 = W^2 - (reading + Omega_v)^2 with
    W = input + Omega_v, averaged over the slipping inputs (SLIPPING_FRACTION) [rad/s]; NaN with none."""
    w = np.asarray(input_rad_s, dtype=float) + virtual_rate_rad_s
    r = np.asarray(measured_rad_s, dtype=float) + virtual_rate_rad_s
    slipping = (np.abs(r) >= SLIPPING_FRACTION * np.abs(w)) & (w != 0.0)
    if not slipping.any():
        return math.nan
    return math.sqrt(max(float(np.mean(w[slipping] ** 2 - r[slipping] ** 2)), 0.0))


def pattern_fit(runs) -> dict:
    """The angular gain, the drift's 2n-th harmonic and a constant, fitted together on the pattern angle of
    constant-rate ``runs`` (at least two inputs): dtheta/dt = -k Omega + c + a sin 2n theta + b cos 2n theta.
    Returns {'gain': k, 'gain_se', 'amplitude_rad_s': sqrt(a^2 + b^2) / k (rate-equivalent),
    'amplitude_se_rad_s', 'axis_deg'} (standard errors from the residuals)."""
    n = runs[0].design.config.ring.mode_number
    rows, ys = [], []
    for run in runs:
        speed = np.diff(run.theta_rad) / np.diff(run.t_s)
        mid = 0.5 * (run.theta_rad[1:] + run.theta_rad[:-1])
        w = run.omega_rad_s + run.design.config.loops.virtual_rate_rad_s
        rows.append(np.column_stack([-np.full(len(mid), w), np.ones(len(mid)), np.sin(2 * n * mid),
                                     np.cos(2 * n * mid)]))
        ys.append(speed)
    x, y = np.vstack(rows), np.concatenate(ys)
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    resid = y - x @ beta
    dof = max(len(y) - x.shape[1], 1)
    cov = np.linalg.pinv(x.T @ x) * float(resid @ resid) / dof
    k, _, a, b = beta
    harmonic = math.hypot(a, b)
    se_h = math.sqrt(max((a * a * cov[2, 2] + b * b * cov[3, 3] + 2 * a * b * cov[2, 3]) / harmonic ** 2, 0.0)) \
        if harmonic > 0 else math.sqrt(max(cov[2, 2], 0.0))
    # the pattern's drift is +D sin 2n(theta - theta_tau); the rate-equivalent -D/k sin: the same axis
    axis = math.degrees(math.atan2(-b, a)) / (2 * n) % (180.0 / n)
    amp = harmonic / k
    amp_se = amp * math.hypot(se_h / harmonic if harmonic > 0 else 0.0, math.sqrt(max(cov[0, 0], 0.0)) / k)
    return {'gain': float(k), 'gain_se': math.sqrt(max(cov[0, 0], 0.0)), 'amplitude_rad_s': amp,
            'amplitude_se_rad_s': amp_se if harmonic > 0 else se_h / k, 'axis_deg': axis}


ANGLE_DRIFT_COLUMNS = ('pattern_angle_deg', 'drift_rad_s', 'expected_drift_rad_s')
LOCK_IN_COLUMNS = ('input_rate_rad_s', 'measured_rate_rad_s')


def write(out, config, progress=None) -> dict:
    """angle_drift.csv / .png and lock_in.csv / .png of ``config``'s ring (:func:`ring_config` first) into
    directory ``out``; returns the summary: the drift's fitted amplitude and axis, measured and closed-form,
    and the threshold read off the sweep (:func:`lock_in_from_sweep`) beside the closed form."""
    from . import figures
    from .run import write_csv

    mode = config.loops.sense
    n = config.ring.mode_number
    drift = angle_drift(config)
    angle_deg = np.degrees(drift['angle_rad']) % 360.0
    write_csv(out / 'angle_drift.csv', ANGLE_DRIFT_COLUMNS,
              [[float(a), float(d), float(e)] for a, d, e in zip(angle_deg, drift['drift_rad_s'],
                                                                 drift['expected_rad_s'])])
    measured = fit_drift(drift['angle_rad'], drift['drift_rad_s'], n)
    expected = fit_drift(drift['angle_rad'], drift['expected_rad_s'], n)
    sweep = lock_in(config, progress)
    write_csv(out / 'lock_in.csv', LOCK_IN_COLUMNS,
              [[float(i), float(m)] for i, m in zip(sweep['input_rad_s'], sweep['measured_rad_s'])])
    threshold = lock_in_from_sweep(sweep['input_rad_s'], sweep['measured_rad_s'], config.loops.virtual_rate_rad_s)
    label = f'{config.fidelity} fidelity, {mode.describe(config)}'
    figures.angle_drift(out / 'angle_drift.png', angle_deg, drift['drift_rad_s'], drift['expected_rad_s'],
                        f'Rate-equivalent drift against the pattern angle over one turn at {drift["omega_rad_s"]:.4g} '
                        f'rad/s ({label})\nfitted amplitude {measured["amplitude_rad_s"]:.4g} rad/s at '
                        f'{measured["axis_deg"]:.2f} deg; closed form {expected["amplitude_rad_s"]:.4g} rad/s at '
                        f'{expected["axis_deg"]:.2f} deg')
    fine = np.linspace(sweep['input_rad_s'][0], sweep['input_rad_s'][-1], 801)
    closed = (fine, mode.locked_rate_rad_s(fine, sweep['threshold_rad_s'], config.loops.virtual_rate_rad_s))
    figures.lock_in(out / 'lock_in.png', sweep['input_rad_s'], sweep['measured_rad_s'], closed,
                    sweep['threshold_rad_s'], f'Lock-in: mean reading over whole slip periods ({label})\n'
                    f'threshold read by Adler\'s law {threshold:.4g} rad/s; closed form '
                    f'{sweep["threshold_rad_s"]:.4g} rad/s')
    return {'drift_amplitude_rad_s': measured['amplitude_rad_s'], 'drift_axis_deg': measured['axis_deg'],
            'expected_drift_amplitude_rad_s': expected['amplitude_rad_s'],
            'expected_drift_axis_deg': expected['axis_deg'],
            'lock_in_threshold_rad_s': threshold, 'expected_lock_in_threshold_rad_s': sweep['threshold_rad_s'],
            'turn_rate_rad_s': drift['omega_rad_s']}
