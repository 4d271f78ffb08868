"""Allan deviation of rate data and the datasheet figures fitted to it (IEEE Std 952-1997).

Pure NumPy, no ROS. Conventions (IEEE Std 952, Annex C):

- the overlapping Allan variance of a rate sequence w_k sampled every tau0, from the angle
  theta_k = tau0 * sum(w) : sigma^2(tau) = <(theta_{k+2m} - 2 theta_{k+m} + theta_k)^2> / (2 tau^2),
  tau = m tau0, averaged over every k;
- angle random walk N [rad/s/sqrt(Hz) = rad/sqrt(s)]: sigma(tau) = N / sqrt(tau) (slope -1/2),
  read at tau = 1 s of the fitted -1/2 line;
- bias instability B [rad/s]: the flat minimum, sigma_min = sqrt(2 ln 2 / pi) B = 0.664 B;
- rate random walk K [rad/s/sqrt(s)]: sigma(tau) = K sqrt(tau / 3) (slope +1/2), read at
  tau = 3 s of the fitted +1/2 line.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..physics import noise

BIAS_INSTABILITY_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""sigma at the flicker floor over the bias instability B: 0.664 (IEEE Std 952, C.2)."""


def tau_grid(n_samples: int, tau0_s: float, per_decade: int = 10) -> np.ndarray:
    """Cluster times tau = m tau0, logarithmically spaced, m up to n/4 (enough clusters) [s]."""
    m_max = max(1, n_samples // 4)
    m = np.unique(np.round(np.logspace(0.0, math.log10(m_max), max(2, int(per_decade * math.log10(m_max)) + 1))))
    return m.astype(np.int64) * tau0_s


def overlapping_adev(rate, tau0_s: float, taus_s=None, kept=None):
    """Overlapping Allan deviation of a rate sequence, over its whole clusters where samples are lost.

    Parameters
    ----------
    rate : array_like, shape (n,)
        Rate samples [rad/s] on a uniform grid of spacing ``tau0_s`` [s] (the true sampling instants).
    taus_s : array_like, optional
        Cluster times (multiples of tau0); default :func:`tau_grid`.
    kept : array_like of bool, shape (n,), optional
        False where the sample was lost (its ``rate`` is ignored, NaN or not). A term
        (theta_{k+2m} - 2 theta_{k+m} + theta_k) is averaged only where both its clusters are whole (none of
        their 2m samples lost): the loss does not depend on the noise, so the terms kept are a sample of
        all of them, and the estimate is unbiased for any noise (docs/timing.md section 7). None: every
        sample kept (then every term counts, as without the argument).

    Returns
    -------
    taus_s : ndarray
        The cluster times used [s] (with losses: those with at least one whole term).
    adev_rad_s : ndarray
        sigma(tau) [rad/s].
    clusters : ndarray
        Number of overlapping differences averaged at each tau (n + 1 - 2m without losses).
    """
    w = np.asarray(rate, dtype=float)
    lost = None
    if kept is not None:
        kept = np.asarray(kept, dtype=bool)
        if kept.shape != w.shape:
            msg = f'the kept mask must be as long as the rate samples, got {kept.shape} and {w.shape}'
            raise ValueError(msg)
        if kept.all():
            kept = None
        else:
            lost = np.concatenate([[0], np.cumsum(~kept)])
            w = np.where(kept, w, 0.0)
    usable = len(w) if kept is None else int(np.count_nonzero(kept))
    if w.ndim != 1 or usable < 3 or not np.all(np.isfinite(w)):
        msg = 'the Allan deviation needs at least 3 finite rate samples'
        raise ValueError(msg)
    theta = np.concatenate([[0.0], np.cumsum(w) * tau0_s])
    if taus_s is None:
        taus_s = tau_grid(len(w), tau0_s)
    ms = np.unique(np.maximum(1, np.round(np.asarray(taus_s, dtype=float) / tau0_s).astype(np.int64)))
    ms = ms[2 * ms < len(theta)]
    out = np.empty(len(ms))
    counts = np.empty(len(ms), dtype=np.int64)
    for i, m in enumerate(ms):
        d = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
        if lost is not None:
            d = d[lost[2 * m:] == lost[:-2 * m]]        # both clusters whole
        counts[i] = len(d)
        out[i] = math.sqrt(np.mean(d * d) / (2.0 * (m * tau0_s) ** 2)) if len(d) else math.nan
    if lost is not None:
        ms, out, counts = ms[counts > 0], out[counts > 0], counts[counts > 0]
    return ms * tau0_s, out, counts


MIN_TERMS_PER_CLUSTER = 2
"""With losses, a cluster time is reported only where its whole terms number at least this many times its
cluster length m (a lossless record's longest tau_grid point, m = n / 4, has n + 1 - 2m >= 2m)."""


def reliable(taus_s, clusters, tau0_s: float, per_cluster: float = MIN_TERMS_PER_CLUSTER) -> np.ndarray:
    """Mask of the cluster times [s] whose whole terms ``clusters`` (of :func:`overlapping_adev`) number at least
    ``per_cluster`` times their cluster length tau / tau0."""
    m = np.round(np.asarray(taus_s, dtype=float) / tau0_s)
    return np.asarray(clusters) >= per_cluster * m


@dataclasses.dataclass(frozen=True)
class NoiseFigures:
    """Datasheet figures fitted to an Allan deviation curve (SI; NaN where not identifiable)."""

    arw_rad_s_rthz: float          # N: sigma = N / sqrt(tau)
    bias_instability_rad_s: float  # B: sigma_min / 0.664
    rrw_rad_s2_rthz: float         # K: sigma = K sqrt(tau / 3)
    tau_min_s: float               # where sigma is smallest

    @property
    def arw_deg_rt_h(self) -> float:
        """N in deg/sqrt(h) (the usual datasheet unit)."""
        return math.degrees(self.arw_rad_s_rthz) * 60.0

    @property
    def bias_instability_deg_h(self) -> float:
        """B in deg/h."""
        return math.degrees(self.bias_instability_rad_s) * 3600.0


MIN_CLUSTERS = 10
"""B and K are read only where the record holds at least this many independent clusters
(tau <= duration / MIN_CLUSTERS): beyond, sigma's own scatter exceeds 20 %."""


ARW_SLOPE_TOLERANCE = 0.1
"""N is fitted where the local slope is within this of -1/2: closer, the sense mode's bandwidth
(steeper) and the flicker floor (shallower) would bias it."""


def fit_figures(taus_s, adev_rad_s, slope_tolerance: float = 0.15, duration_s: float | None = None) -> NoiseFigures:
    """N, B and K from a sigma(tau) curve (IEEE Std 952 slope method).

    N: the line sigma = N / sqrt(tau) through the points whose local log-log slope is within
    ARW_SLOPE_TOLERANCE of -1/2; where a blue part falls faster than that (force-to-rebalance's
    readout noise), sigma^2 tau = N^2 + c / tau + d tau fitted past it (:func:`_white_coefficient`).
    B: the median sigma on the floor (points whose local slope
    is within the tolerance of 0; at least two) over 0.664 (IEEE Std 952 reads the minimum of
    the true curve; the minimum of an estimate is biased low). K: the line K sqrt(tau / 3)
    fitted to slope +1/2 points beyond the overall minimum (a rise at short tau is the
    sensor's bandwidth, not a rate random walk). A figure without its region is NaN. With ``duration_s`` (the record's
    length), only tau <= duration / MIN_CLUSTERS are used.
    """
    tau = np.asarray(taus_s, dtype=float)
    sig = np.asarray(adev_rad_s, dtype=float)
    if duration_s is not None:
        keep = tau <= duration_s / MIN_CLUSTERS
        tau, sig = tau[keep], sig[keep]
    logt, logs = np.log10(tau), np.log10(sig)
    slope = np.gradient(logs, logt) if len(tau) > 2 else np.full(len(tau), np.nan)
    i_min = int(np.argmin(sig))

    def line(target, sel):
        sel = sel & (np.abs(slope - target) < slope_tolerance)
        if not sel.any():
            return math.nan
        # sigma = C tau^target: C from the mean of log(sigma) - target log(tau)
        return float(10.0 ** np.mean(logs[sel] - target * logt[sel]))

    n_coef = _white_coefficient(tau, sig, slope, i_min)
    if not math.isfinite(n_coef):
        near = np.abs(slope + 0.5) < ARW_SLOPE_TOLERANCE
        n_coef = line(-0.5, near)                              # sigma(1 s) of the -1/2 line
    # K beyond the overall minimum and past the sensor's bandwidth rise (a short record's
    # minimum can sit at its first point)
    k_line = line(0.5, (np.arange(len(tau)) > i_min) & (np.arange(len(tau)) >= _floor_search_start(
        logt, slope, slope_tolerance)))
    flat = (np.abs(slope) < slope_tolerance) & (np.arange(len(tau)) >= _floor_search_start(logt, slope,
                                                                                              slope_tolerance))
    if math.isfinite(n_coef):
        # a floor stands clear of the white-noise line (scatter at long tau can look flat)
        flat &= sig > FLOOR_ABOVE_WHITE * n_coef / np.sqrt(tau)
    if flat.sum() >= 2:                                        # a floor: at least two flat points
        # the floor's median, not its smallest point: the minimum of an estimated curve is
        # biased low by the estimate's own scatter
        b_coef = float(np.median(sig[flat])) / BIAS_INSTABILITY_FACTOR
    else:
        b_coef = _floor_vertex(logt, logs, i_min, flat_from=_floor_search_start(logt, slope, slope_tolerance))
        if math.isfinite(b_coef) and math.isfinite(n_coef) and b_coef * BIAS_INSTABILITY_FACTOR <= (
                FLOOR_ABOVE_WHITE * n_coef / math.sqrt(float(tau[i_min]))):
            b_coef = math.nan
    return NoiseFigures(n_coef, b_coef, k_line * math.sqrt(3.0) if math.isfinite(k_line) else math.nan,
                        float(tau[i_min]))


FLOOR_VERTEX_POINTS = 2
"""Points each side of the minimum the floor's parabola is fitted to where no two points are flat."""


def _floor_vertex(logt, logs, i_min: int, flat_from: int = 0) -> float:
    """B from the vertex of a parabola in log sigma against log tau fitted to the FLOOR_VERTEX_POINTS points
    each side of the curve's minimum ``i_min``, where the local slope steps over the flat band between two
    points (a white noise meeting a rate random walk in a short record: the slope's crossing of 0 between
    two tau of the grid, about one record in six at 300 s); nan where the minimum is at an end, before
    ``flat_from`` or the parabola does not open upward. The vertex, not the smallest point, for the reason
    the flat points' median is taken (the minimum of an estimate is biased low)."""
    k = FLOOR_VERTEX_POINTS
    if i_min < max(k, flat_from) or i_min + k >= len(logt):
        return math.nan
    x, y = logt[i_min - k:i_min + k + 1], logs[i_min - k:i_min + k + 1]
    c2, c1, c0 = np.polyfit(x - x[k], y, 2)
    if not c2 > 0.0:
        return math.nan
    return float(10.0 ** (c0 - c1 * c1 / (4.0 * c2))) / BIAS_INSTABILITY_FACTOR


WHITE_FIT_SLOPES = (-1.25, -0.42)
"""Where the curve holds a blue part, N is fitted on its falling part, local slopes in this range:
sigma^2 tau = N^2 + c / tau + d tau (IEEE 952's white, quantisation-like and flicker-floor terms).
Under force-to-rebalance the readout noise rises up to the loop's bandwidth and puts sigma above the
-1/2 line for decades: there the slope window read N 60 % high for a ring whose sense pole is at
1.5 Hz; the fit reads it within 3 %."""
WHITE_FIT_MIN_POINTS = 6
"""Two points per parameter of the fit."""
BLUE_SLOPE = -0.7
"""A falling stretch with a local slope below this, within BANDWIDTH_PEAK_DECADES of the shortest tau
(where a loop's bandwidth shapes the curve), holds a blue part; the same slope further out is the
estimate's scatter."""
BLUE_SKIP = 1.0
"""Past a blue part, the fit starts this factor in tau beyond its steepest point."""


def _white_coefficient(tau, sig, slope, i_min) -> float:
    """N where the curve's falling part holds a blue part (a local slope below BLUE_SLOPE, as the
    readout noise under force-to-rebalance makes): sigma^2 tau = N^2 + c / tau + d tau fitted past
    its steepest point and before the minimum. nan otherwise (the -1/2 window then reads N)."""
    lo, hi = WHITE_FIT_SLOPES
    idx = np.arange(len(tau))
    early = np.log10(tau) <= np.log10(tau[0]) + BANDWIDTH_PEAK_DECADES
    falling = np.flatnonzero((slope <= hi) & early)
    if not len(falling):
        return math.nan
    start = end = falling[0]
    while end + 1 < len(slope) and slope[end + 1] <= hi and early[end + 1]:
        end += 1
    steepest = start + int(np.argmin(slope[start:end + 1]))
    if slope[steepest] >= BLUE_SLOPE:
        return math.nan
    sel = (slope >= lo) & (slope <= hi) & (idx <= i_min) & (tau >= BLUE_SKIP * tau[steepest])
    if sel.sum() < WHITE_FIT_MIN_POINTS:
        return math.nan
    y = sig[sel] ** 2 * tau[sel]
    # IEEE 952's terms there: N^2 / tau, a quantisation-like c / tau^2 and the floor's (2 ln 2 / pi) B^2
    basis = np.column_stack([np.ones(sel.sum()), 1.0 / tau[sel], tau[sel]])
    # relative residuals, weighted by the estimate's confidence (its relative scatter grows as sqrt(tau))
    w = 1.0 / (y * np.sqrt(tau[sel]))
    (n2, _, _), *_ = np.linalg.lstsq(basis * w[:, None], y * w, rcond=None)
    return math.sqrt(n2) if n2 > 0.0 else math.nan


FLOOR_ABOVE_WHITE = 1.3
"""A flat stretch counts as the bias-instability floor only where sigma is at least this many times
the fitted N / sqrt(tau): otherwise it is the white noise's own scatter."""
BANDWIDTH_PEAK_DECADES = 1.5
"""The sensor-bandwidth peak lies within this many decades of the shortest tau (at tau of the
order of the sense time constant); a later dip is the estimate's scatter."""


def _floor_search_start(logt, slope, tol) -> int:
    """Index from which a flat stretch counts as the bias-instability floor.

    Where sigma first rises (the sensor's bandwidth at short tau) its peak is flat too and is
    not a floor: the search starts after the peak, or, if the curve falls within a decade of
    the peak (white noise beyond the bandwidth), where it has started falling.
    """
    if not len(slope) or slope[0] <= tol:
        return 0
    down = np.flatnonzero(slope <= 0.0)
    if not len(down) or logt[down[0]] > logt[0] + BANDWIDTH_PEAK_DECADES:
        return 0             # no early peak: a rise from the start is a rate random walk
    peak = int(down[0])
    falling = np.flatnonzero((slope < -tol) & (np.arange(len(slope)) > peak) & (logt <= logt[peak] + 1.0))
    return int(falling[0]) if len(falling) else peak + 1


def record_curve(rate, tau0_s: float, duration_s: float | None = None) -> tuple:
    """(taus [s], sigma [rad/s], :class:`NoiseFigures`) of one axis' record on its grid of spacing ``tau0_s``
    [s], NaN where a sample was lost.

    Lossless: :func:`overlapping_adev` at :func:`tau_grid`, fitted over ``duration_s`` (default the record's
    length). With losses: the whole clusters only (:func:`overlapping_adev` with ``kept``), shown where
    :func:`reliable` and fitted where there are MIN_CLUSTERS - 2 whole terms per cluster sample (a lossless
    record's tau <= duration / MIN_CLUSTERS); figures NaN with fewer than three such points. ValueError
    where no two cluster times are left.
    """
    rate = np.asarray(rate, dtype=float)
    kept = ~np.isnan(rate)
    if kept.all():
        taus, sig, _ = overlapping_adev(rate, tau0_s)
        return taus, sig, fit_figures(taus, sig, duration_s=len(rate) * tau0_s if duration_s is None else duration_s)
    taus, sig, counts = overlapping_adev(rate, tau0_s, kept=kept)
    shown = reliable(taus, counts, tau0_s)
    if shown.sum() < 2:
        msg = ('the lost samples leave whole clusters for fewer than two cluster times: no Allan deviation can be '
               'estimated')
        raise ValueError(msg)
    fitted = reliable(taus, counts, tau0_s, MIN_CLUSTERS - 2)
    figures = (fit_figures(taus[fitted], sig[fitted]) if fitted.sum() >= 3 else
               NoiseFigures(math.nan, math.nan, math.nan, float(taus[shown][np.argmin(sig[shown])])))
    return taus[shown], sig[shown], figures


markov_white_adev = noise.pole_white_adev
"""The closed form of white rate noise through the open-loop sense pole (:func:`.noise.pole_white_adev`)."""


STATIC_SPAN_RAD_S = 0.05
"""A record is static only if the means of its rate over each whole STATIC_WINDOW_S stay within this span
[rad/s] (about 3 deg/s) on every axis: at rest a gyro's means move by its drift and noise alone, far less
(2e-4 rad/s at the defaults); a moving platform turns at tenths of a rad/s."""
STATIC_WINDOW_S = 1.0


def motion(tau0_s: float, data: dict) -> tuple | None:
    """(axis, span of its STATIC_WINDOW_S means [rad/s]) of the axis of ``data`` ({axis: rate (n,) at
    ``tau0_s``}) whose means span the most, where that exceeds STATIC_SPAN_RAD_S (the record is not
    static); None for a static record. NaN marks a lost sample."""
    m = max(1, int(round(STATIC_WINDOW_S / tau0_s)))
    worst = None
    for axis, rate in data.items():
        rate = np.asarray(rate, dtype=float)
        k = len(rate) // m
        if k < 2:
            continue
        blocks = rate[:k * m].reshape(k, m)
        if np.isnan(blocks).any():             # lost samples: the means of what each window kept
            whole = ~np.isnan(blocks).all(axis=1)
            if whole.sum() < 2:
                continue
            means = np.nanmean(blocks[whole], axis=1)
        else:
            means = blocks.mean(axis=1)
        span = float(np.ptp(means))
        if span > STATIC_SPAN_RAD_S and (worst is None or span > worst[1]):
            worst = (axis, span)
    return worst


# ---- data sources ------------------------------------------------------------------------

MAX_SAMPLES = 20_000_000
"""Most rate samples per axis an Allan analysis holds (160 MB each; 27.8 h at 200 Hz): a longer
simulation or input is refused before it is run or read to the end."""


def simulate_static(config, duration_s: float, settle_s: float = 1.0, chunk_s: float = 10.0, progress=None):
    """Rate estimates of every ring of ``config`` at rest for ``duration_s`` after ``settle_s``
    (the noise builds up over the sense mode's time constant first). Returns
    (tau0 [s], {axis: rate (n,) [rad/s]}, the sensor). With a sensor clock the samples are on the grid of
    their true sampling instants, tau0 the clock's true interval, and a lost sample is NaN.
    ``progress(done_s, total_s, wall_s)`` is called after every chunk."""
    from ..physics.sensor import GyroSensor

    sensor = GyroSensor(config)
    chunk_s = max(chunk_s, 2000.0 / config.output_rate_hz)
    end = settle_s + duration_s
    out = {ax: [] for ax in config.axes}
    instants = []
    t = 0.0
    wall0 = time.perf_counter()
    while t < end - 1e-12:
        t = min(t + chunk_s, end)
        _, blocks = sensor.advance_blocks(t, (0.0, 0.0, 0.0))
        keep = blocks[0].t_s > settle_s                     # true instants (the stamps without a clock)
        instants.append(blocks[0].t_s[keep])
        for ax, b in zip(config.axes, blocks):
            out[ax].append(b.estimated_rate_rad_s[keep])
        if progress is not None:
            progress(t, end, time.perf_counter() - wall0)
    rate_hz = sensor.sample_rate_hz
    data = {ax: np.concatenate(v) for ax, v in out.items()}
    if sensor.clock.dropped:
        index = np.rint(np.concatenate(instants) * rate_hz).astype(np.int64)
        data = {ax: on_grid(index - index[0], v) for ax, v in data.items()}
    return 1.0 / rate_hz, data, sensor


def on_grid(index, values) -> np.ndarray:
    """``values`` (n,) placed at grid ``index`` (n,) (increasing, from 0), NaN where the grid has no sample."""
    out = np.full(int(index[-1]) + 1 if len(index) else 0, np.nan)
    out[index] = values
    return out


MIN_RECORD_S = 10.0
MIN_SAMPLES = 100


GRID_TOLERANCE = 1e-3
"""A sample's time may lie this fraction of the spacing off its point of the uniform grid."""
GRID_FIT_START = 1000
"""The grid's spacing is fitted on this many samples first, then on twice as many, ... (each fit places the
next samples on the grid exactly, however long the record)."""


def sample_grid(t_s, what: str) -> tuple:
    """(tau0 [s], index (n,) from 0) of samples at times ``t_s`` [s] on a uniform grid, lost samples being the
    grid points without one: tau0 the median spacing where every spacing is within GRID_TOLERANCE of it (no
    loss; index 0 .. n-1), else the least-squares spacing of the times on their grid indices. ValueError (one
    line) for a record too short, or times not on such a grid (jittered stamps: the true sampling instants,
    ringgyro_sim's ``sample_time_s``, are)."""
    t = np.asarray(t_s, dtype=float)
    if len(t) < MIN_SAMPLES or t[-1] - t[0] < MIN_RECORD_S:
        msg = (f'{what}: {len(t)} samples over {t[-1] - t[0] if len(t) else 0.0:.3g} s; an Allan deviation needs at '
               f'least {MIN_SAMPLES} samples and {MIN_RECORD_S:g} s of a static record')
        raise ValueError(msg)
    d = np.diff(t)
    tau0 = float(np.median(d))
    refusal = (f'{what}: samples are not uniformly spaced (median {tau0:.6g} s): the Allan deviation needs a fixed '
               f'rate, its samples (lost ones aside) within {GRID_TOLERANCE:g} of a period of their grid points '
               '(jittered stamps are not; ringgyro_sim\'s sample_time_s, the true sampling instants, are)')
    if not (tau0 > 0.0 and np.all(d > 0.0)):
        raise ValueError(refusal)
    if np.max(np.abs(d - tau0)) <= GRID_TOLERANCE * tau0:
        return tau0, np.arange(len(t))
    n = 0
    while n < len(t):
        n = min(len(t), max(2 * n, GRID_FIT_START))
        k = np.rint((t[:n] - t[0]) / tau0)
        dk = k - k.mean()
        tau0 = float(np.dot(dk, t[:n] - t[:n].mean()) / np.dot(dk, dk))
    k = np.rint((t - t[0]) / tau0)
    resid = t - t.mean() - tau0 * (k - k.mean())
    if not (np.all(np.diff(k) >= 1.0) and np.max(np.abs(resid)) <= GRID_TOLERANCE * tau0):
        raise ValueError(refusal)
    if k[-1] >= MAX_SAMPLES:
        msg = (f'{what}: its gaps put {k[-1] + 1:.0f} points on the {tau0:.6g} s grid, more than the {MAX_SAMPLES} an '
               'Allan analysis here holds')
        raise ValueError(msg)
    return tau0, k.astype(np.int64)


def _placed(t_s, columns: dict, what: str) -> tuple:
    """(tau0 [s], {axis: rate on the grid, NaN where lost}) of rates ``columns`` at times ``t_s``."""
    for axis, rate in columns.items():
        if not np.all(np.isfinite(rate)):
            msg = f'{what}: the {axis} rate is not finite at some sample (a ring that stopped?)'
            raise ValueError(msg)
    tau0, index = sample_grid(t_s, what)
    if index[-1] == len(index) - 1:
        return tau0, columns
    return tau0, {axis: on_grid(index, rate) for axis, rate in columns.items()}


MAX_CSV_LINE_BYTES = 64 * 1024
"""Longest line of an input CSV [bytes] (a ringgyro_sim row of three rings is about 600)."""


def read_csv(path):
    """(tau0 [s], {axis: rate}) from a ringgyro_sim CSV (columns t_s, est_rate_<axis>_rad_s), read
    line by line: lines of at most MAX_CSV_LINE_BYTES, at most MAX_SAMPLES rows. The samples are placed at
    their true sampling instants (``sample_time_s`` where the file has it, else the stamps ``t_s``) on
    their grid (:func:`sample_grid`), a lost sample NaN. ValueError or FileError (one line) otherwise."""
    from .. import files

    lines = files.text_lines(path, 'input', MAX_CSV_LINE_BYTES)
    first = next(lines, None)
    header = [c.strip() for c in first[1].split(',')] if first else []
    cols = [i for i, c in enumerate(header) if c.startswith('est_rate_') and c.endswith('_rad_s')]
    if 't_s' not in header or not cols:
        msg = f'{path}: not a ringgyro_sim CSV (needs t_s and est_rate_<axis>_rad_s columns)'
        raise ValueError(msg)
    wanted = [header.index('sample_time_s' if 'sample_time_s' in header else 't_s'), *cols]
    rows = []
    for number, line in lines:
        if len(rows) >= MAX_SAMPLES:
            msg = f'{path}: more than {MAX_SAMPLES} samples, the most an Allan analysis here holds'
            raise ValueError(msg)
        fields = line.split(',')
        try:
            rows.append([float(fields[i]) for i in wanted])
        except (IndexError, ValueError):
            msg = f'{path} line {number}: a value is missing or not a number'
            raise ValueError(msg) from None
    table = np.array(rows, dtype=float).reshape(-1, len(wanted))
    data = {header[c][len('est_rate_'):-len('_rad_s')]: table[:, j + 1] for j, c in enumerate(cols)}
    return _placed(table[:, 0], data, str(path))


def read_bag(path, topic: str):
    """(tau0 [s], {'x','y','z': rate}) from the sensor_msgs/Imu messages of ``topic`` in a bag, on the grid of
    their stamps (:func:`sample_grid`: lost samples NaN; jittered stamps refused)."""
    from ..bag.bagio import iter_messages, open_reader
    from ..formats import messages

    with open_reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns or conns[0].msgtype != 'sensor_msgs/msg/Imu':
            found = ', '.join(f'{c.topic} ({c.msgtype})' for c in reader.connections) or 'none'
            msg = f'bag {path}: no sensor_msgs/msg/Imu topic {topic!r} (topics: {found})'
            raise ValueError(msg)
        if conns[0].msgcount > MAX_SAMPLES:
            msg = (f'bag {path} {topic}: {conns[0].msgcount} messages, more than the {MAX_SAMPLES} an Allan '
                   'analysis here holds')
            raise ValueError(msg)
        t, w = [], []
        for _, _, raw in iter_messages(reader, conns, path):
            if len(t) >= MAX_SAMPLES:
                msg = f'bag {path} {topic}: more than {MAX_SAMPLES} messages, the most an Allan analysis here holds'
                raise ValueError(msg)
            m = messages.decode(raw, messages.Imu)
            if m is None:
                msg = f'bag {path}: a message on {topic} cannot be decoded (corrupt data)'
                raise ValueError(msg)
            t.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)
            w.append((m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z))
    w = np.array(w).reshape(-1, 3)
    return _placed(t, {ax: w[:, i] for i, ax in enumerate('xyz')}, f'bag {path} {topic}')
