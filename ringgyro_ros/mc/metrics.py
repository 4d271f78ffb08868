"""What a realisation is judged by: per ring (axis) figures of its rate output against the true rate.

For one ring with output samples k = 1 .. n at the output interval T = 1 / ``output_rate_hz``, estimate
y_k (``estimated_rate_rad_s``), reference x_k and status s_k, the **settled samples** are those with
s_k = ok (not settling, saturated or stopped). The reference is what an ideal sensor of the ring's own
response reads: the true rate about its axis (``true_rate_rad_s``) through its sense mode's transfer
function and the output decimator (:func:`ringgyro_ros.physics.sense_modes.ideal_output`), so that the
bandwidth acting on a moving input (a recording's own noise, a manoeuvre) is not read as an error of the
sensor; on a constant rate it is the true rate. Over the settled samples, with e_k = y_k - x_k the rate
error:

- ``bias`` [rad/s] and ``scale_factor_error`` [-]: the least-squares line y = b + (1 + s) x; where the
  true rate hardly moves (its standard deviation over the settled samples at most SF_MIN_SPREAD_RAD_S,
  e.g. an axis at rest) the scale factor cannot be told from the bias: s is NaN and b the mean error;
- ``adev_1s`` [rad/s]: the overlapping Allan deviation (IEEE Std 952, :mod:`ringgyro_ros.analysis.allan`)
  of e at tau = m T, m = round(1 s / T) (1 s for a whole-number output rate), over the longest run of
  consecutive settled samples (lost ones aside: its whole clusters only); NaN if that run is shorter than
  2 m samples or has no whole pair of clusters;
- ``rms_error``, ``max_abs_error`` [rad/s]: sqrt(mean e^2) and max |e| (bias and noise together);
- ``quadrature`` [rad/s]: the mean of ``quadrature_rate_rad_s``;
- ``angle_error`` [rad]: T sum(e), the angle a strapdown integration of the settled samples gains; the
  z ring's is the run's ``heading_drift_deg`` (in degrees);
- ``ok_fraction`` [-]: settled samples over all samples; ``worst_status``: the worst status of any sample;
- ``time_to_lock`` [s]: 0 if the drive loop reads locked at the first sample (a steady start, or an open-loop
  drive), else the time of the first sample at which it does; NaN if it never does.

Every figure is NaN where there is no settled sample. Computed for all rings of a batch at once
(arrays (rings, samples)); each ring's figures depend only on its own samples.

With a sensor clock (``timing.*``, docs/timing.md) the samples are those of the clock's grid at its true
instants, and a lost sample (``kept`` False) is not in the stream: it counts nowhere (not among the
samples, not settled); the Allan deviation averages the clusters the losses leave whole. The clock's own
figures, per realisation (:data:`TIMING_METRICS`), are :func:`ringgyro_ros.physics.timing.measure`'s of the
stamps against the true instants, the datasheet's timing test's estimators. No ROS imports.
"""
from __future__ import annotations

import math

import numpy as np

from ..analysis import allan
from ..physics import timing
from ..physics.samples import Status

SF_MIN_SPREAD_RAD_S = 1e-6
"""The true rate must move by more than this (standard deviation over the settled samples) [rad/s] for
the scale factor to be fitted."""
ADEV_TAU_S = 1.0
"""The Allan deviation reported, at this cluster time [s]."""

RING_METRICS = (
    ('bias', 'bias_{axis}_rad_s', 'bias b of the least-squares fit y = b + (1 + s) x [rad/s]'),
    ('scale_factor_error', 'scale_factor_error_{axis}', 'scale-factor error s of that fit [-] (NaN: x constant)'),
    ('adev_1s', 'adev_1s_{axis}_rad_s', 'overlapping Allan deviation of the error at 1 s [rad/s]'),
    ('rms_error', 'rms_error_{axis}_rad_s', 'rms of the error [rad/s]'),
    ('max_abs_error', 'max_abs_error_{axis}_rad_s', 'largest absolute error [rad/s]'),
    ('quadrature', 'quadrature_{axis}_rad_s', 'mean quadrature, rate-equivalent [rad/s]'),
    ('ok_fraction', 'ok_fraction_{axis}', 'fraction of the samples that are settled (status ok) [-]'),
    ('worst_status', 'worst_status_{axis}', 'worst status of any sample (ok, settling, saturated, pull_in, nonfinite)'),
    ('time_to_lock', 'time_to_lock_{axis}_s', 'time until the drive loop first reads locked [s]'),
)
"""Per ring: (key, realisations.csv column, meaning)."""
HEADING = ('heading_drift_deg', 'the z ring\'s error integrated over the run [deg]')
TIMING_METRICS = (
    ('clock_error_ppm', 'measured_clock_error_ppm', 'timing.clock_error_ppm',
     'slope of the stamps on the true instants, minus 1 [ppm]'),
    ('stamp_offset_s', 'measured_stamp_offset_s', 'timing.stamp_offset_s',
     'intercept of that line: the stamp minus the true instant, t_d [s]'),
    ('stamp_jitter_s', 'measured_stamp_jitter_s', 'timing.stamp_jitter_s',
     'standard deviation of the residuals about that line [s]'),
    ('drop_fraction', 'measured_drop_fraction', 'timing.drop_probability', 'samples lost over samples taken [-]'),
    ('drop_burst_mean', 'measured_drop_burst_mean', 'timing.drop_burst_mean',
     'mean length of a run of lost samples [samples] (NaN: none lost)'),
)
"""Per realisation with a sensor clock: (field of :class:`ringgyro_ros.physics.timing.TimingFigures`,
realisations.csv column, the parameter it measures, meaning)."""


def columns(axes, clocked: bool = False) -> list:
    """The metric columns of realisations.csv for a sensor on ``axes`` (``clocked``: with a sensor clock,
    its :data:`TIMING_METRICS` too)."""
    out = [template.format(axis=axis) for axis in axes for _, template, _ in RING_METRICS]
    out += [HEADING[0]] if 'z' in axes else []
    return out + ([column for _, column, _, _ in TIMING_METRICS] if clocked else [])


def timing_figures(instant_s, stamp_s, kept) -> list:
    """The :data:`TIMING_METRICS` values of one realisation's clock over a workload item: every sample
    taken, its true instant and stamp [s], ``kept`` False where lost (:func:`.timing.measure`)."""
    figures = timing.measure(instant_s, stamp_s, kept)
    return [float(getattr(figures, key)) for key, _, _, _ in TIMING_METRICS]


def longest_run(mask) -> tuple:
    """(start, length) of the longest run of True in ``mask`` (n,); (0, 0) if none."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    if not len(edges):
        return 0, 0
    starts, ends = edges[0::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    return int(starts[k]), int(ends[k] - starts[k])


def compute(t_s, est, true, status, locked, quadrature, output_rate_hz: float, kept=None) -> dict:
    """Every ring's figures (module docstring).

    Parameters
    ----------
    t_s : ndarray (n,)
        Sample times [s since start].
    est, true, quadrature : ndarray (rings, n)
        Estimated rate, the reference (module docstring) about the ring's axis, quadrature rate [rad/s].
    status : ndarray (rings, n) of int
        :class:`ringgyro_ros.physics.samples.Status` codes.
    locked : ndarray (rings, n) of bool
        The drive loop reads locked.
    output_rate_hz : float
        The nominal output rate [Hz]: T = 1 / output_rate_hz.
    kept : ndarray (rings, n) of bool, optional
        False where the sensor clock lost the sample (module docstring); None: every sample kept.

    Returns
    -------
    dict
        key of :data:`RING_METRICS` (and ``angle_error`` [rad]) -> (rings,) array.
    """
    est = np.asarray(est, dtype=float)
    true = np.asarray(true, dtype=float)
    status = np.asarray(status)
    rings, n = est.shape
    kept = np.ones((rings, n), dtype=bool) if kept is None else np.asarray(kept, dtype=bool)
    ok = (status == int(Status.OK)) & kept
    n_kept = kept.sum(axis=1)
    n_ok = ok.sum(axis=1)
    count = np.where(n_ok > 0, n_ok, np.nan)
    interval = 1.0 / output_rate_hz
    with np.errstate(invalid='ignore', divide='ignore'):
        x_mean = np.where(ok, true, 0.0).sum(axis=1) / count
        y_mean = np.where(ok, est, 0.0).sum(axis=1) / count
        dx = np.where(ok, true - x_mean[:, None], 0.0)
        dy = np.where(ok, est - y_mean[:, None], 0.0)
        sxx = (dx * dx).sum(axis=1)
        sxy = (dx * dy).sum(axis=1)
        fitted = np.sqrt(sxx / count) > SF_MIN_SPREAD_RAD_S
        slope = np.where(fitted, sxy / np.where(fitted, sxx, 1.0), np.nan)
        bias = np.where(fitted, y_mean - slope * x_mean, y_mean - x_mean)
        error = np.where(ok, est - true, 0.0)
        rms = np.sqrt((error * error).sum(axis=1) / count)
        max_abs = np.where(n_ok > 0, np.where(ok, np.abs(est - true), -np.inf).max(axis=1, initial=-np.inf), np.nan)
        quad = np.where(ok, quadrature, 0.0).sum(axis=1) / count
        angle = np.where(n_ok > 0, error.sum(axis=1) * interval, np.nan)
    m = max(1, round(ADEV_TAU_S * output_rate_hz))
    adev = np.full(rings, np.nan)
    bridged = ok | ~kept                    # a lost sample does not end a run of settled ones
    for r in range(rings):
        start, length = longest_run(bridged[r])
        whole = kept[r, start:start + length]
        if length >= 2 * m and whole.sum() >= 3:
            seg = est[r, start:start + length] - true[r, start:start + length]
            _, value, _ = allan.overlapping_adev(seg, interval, [m * interval], kept=whole)
            adev[r] = value[0] if len(value) else np.nan
    locked = np.asarray(locked, dtype=bool) & kept
    first = np.argmax(locked, axis=1) if n else np.zeros(rings, dtype=np.int64)
    first_kept = np.argmax(kept, axis=1) if n else np.zeros(rings, dtype=np.int64)
    ever = locked.any(axis=1) if n else np.zeros(rings, dtype=bool)
    t = np.asarray(t_s, dtype=float)
    lock = np.where(~ever, np.nan, np.where(first == first_kept, 0.0, t[first] if n else np.nan))
    worst = np.where(kept, status, 0).max(axis=1) if n else np.zeros(rings, dtype=np.int64)
    return {'bias': bias, 'scale_factor_error': slope - 1.0, 'adev_1s': adev, 'rms_error': rms,
            'max_abs_error': max_abs, 'quadrature': quad, 'ok_fraction': n_ok / np.maximum(n_kept, 1),
            'worst_status': worst.astype(np.int64), 'time_to_lock': lock, 'angle_error': angle}


def heading_drift_deg(angle_error_rad: float) -> float:
    return math.degrees(angle_error_rad)
