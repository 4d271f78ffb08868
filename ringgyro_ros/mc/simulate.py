"""One worker task: a batch of realisations over one workload item, all their rings in ONE RingBatch.

:func:`run_batch` draws the batch's realisations (:mod:`.draws`), builds each one's configuration (a
refused one, e.g. a drawn gap that reaches pull-in, is kept as a row with its reason and no figures),
steps every ring of every realisation together (one kernel call per advance), and computes the figures
of all rings at once (:mod:`.metrics`). A ring's samples do not depend on the others in its batch (a
physics test holds a batch equal, bit for bit, to each ring alone), so results depend only on the spec
and the realisation's index, not on how realisations are grouped into batches or on which worker runs
them.

With a sensor clock (``timing.*``, docs/timing.md) a realisation's rings are sampled at its clock's true
rate f (1 + epsilon), as :class:`ringgyro_ros.physics.sensor.GyroSensor` samples them: the task's
realisations are grouped by that rate, one RingBatch per group (a drawn clock error gives every
realisation its own), and each realisation's :class:`ringgyro_ros.physics.timing.SensorClock`, seeded
from its own noise seed's timing stream (:func:`ringgyro_ros.physics.timing.timing_stream`, the sensor's),
stamps its samples and loses some. Pure: no files written, no ROS imports.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .. import parameters as cfg
from ..errors import ConfigError
from ..physics.batch import RingBatch
from ..physics.design import design_ring
from ..physics.samples import STATUS_NAMES
from ..physics.sense_modes import ideal_output
from ..physics.settings import AXIS_INDEX
from ..physics.timing import SensorClock, timing_stream
from . import draws, metrics, pattern_metrics

FIXED_COLUMNS = ('realisation', 'workload', 'seed')
REFUSED_COLUMN = 'refused'


def columns(spec) -> list:
    """The columns of realisations.csv, in order (the clock's figures only where the spec has a clock, the free
    pattern's only in a mode that reads one)."""
    return [*FIXED_COLUMNS, *spec.draw_columns(), *metrics.columns(spec.axes, spec.clocked),
            *pattern_metrics.columns(spec.values, spec.axes), REFUSED_COLUMN]


@dataclasses.dataclass(frozen=True)
class Output:
    """One realisation's output stream over one workload item (``--keep-outputs``, the report's series)."""

    times_s: np.ndarray
    """The samples' true sampling instants since the sensor's start, shape (n,) [s] (with a sensor clock the
    kept samples only)."""
    estimated_rad_s: np.ndarray
    """The measured rate of each of its rings, shape (axes, n) [rad/s]."""
    true_rad_s: np.ndarray
    """The true body rate about each ring's axis at the sample times, shape (axes, n) [rad/s]."""
    ideal_rad_s: np.ndarray
    """What an ideal sensor of each ring's response reads of it (the metrics' reference), shape (axes, n)
    [rad/s]."""
    status: np.ndarray
    """Each sample's status code, shape (axes, n)."""
    variance: float
    """The Imu's angular-velocity variance of one sample [(rad/s)^2]."""
    stamps_s: np.ndarray | None = None
    """With a sensor clock, the kept samples' stamps (``header.stamp``) on the same origin, shape (n,) [s];
    None without one (the stamps are the instants)."""
    sample_index: np.ndarray | None = None
    """With a sensor clock, the kept samples' indices among all the samples taken, shape (n,); None without."""


@dataclasses.dataclass
class BatchResult:
    """What a task returns: the rows of its realisations (in the order asked, values in :func:`columns`'
    order), with ``--keep-outputs`` each realisation's :class:`Output`, its wall time [s] and ring count,
    and where the time went [s]: ``setup`` (draws, configurations, the RingBatch), ``advance`` (the kernel
    calls and the readout), ``metrics``."""

    item: int
    indices: list
    rows: list
    outputs: dict | None
    wall_s: float
    rings: int
    phases: dict = dataclasses.field(default_factory=dict)


def _configs(spec, real) -> list:
    """One SensorConfig per ring of a realisation (one shared object unless a draw is per axis)."""
    if any(d.per_axis for d in spec.draws):
        return [cfg.sensor_config(values) for values in real.ring_values]
    return [cfg.sensor_config(real.ring_values[0])] * len(real.axes)


class ClockedBatch(RingBatch):
    """A RingBatch whose rings are sampled at ``sample_rate_hz`` [Hz] in true time, their sensors' clock rate
    f (1 + epsilon) (:attr:`.timing.SensorClock.sample_rate_hz`), as GyroSensor samples its rings."""

    def __init__(self, sample_rate_hz: float, *args):
        self._clock_rate_hz = float(sample_rate_hz)
        super().__init__(*args)

    @property
    def sample_rate_hz(self) -> float:
        return self._clock_rate_hz


def _sample_rate_hz(configs) -> float:
    """The true sampling rate [Hz] of a realisation's rings (its clock is one per sensor: timing.* is not
    drawn per axis)."""
    c = configs[0]
    return c.timing.sample_rate_hz(c.output_rate_hz)


def _build(members, item, rate_hz: float | None = None):
    """The RingBatch of ``members`` [(realisation, configs)], sampled at ``rate_hz`` (None: the output rate); a
    realisation whose rings cannot be designed (the drive mode cannot hold its drive, ...) is taken out,
    with its reason: (batch or None, members kept, {index: reason})."""
    refused = {}
    while members:
        configs = [c for _, cs in members for c in cs]
        axes = [axis for real, _ in members for axis in real.axes]
        seeds = [real.seed for real, cs in members for _ in cs]
        try:
            args = (configs, axes, seeds, item.omega0())
            return (RingBatch(*args) if rate_hz is None else ClockedBatch(rate_hz, *args)), members, refused
        except ConfigError:
            pass
        kept = []
        for real, cs in members:
            try:
                for c, axis in zip(cs, real.axes):
                    design_ring(c, axis)
                kept.append((real, cs))
            except ConfigError as exc:
                refused[real.index] = str(exc)
        if len(kept) == len(members):
            raise ConfigError('a ring batch was refused although each of its realisations designs alone')
        members = kept
    return None, [], refused


def _clock_blocks(members, times):
    """Each realisation's clock over the samples ``times`` (n,) [s] its batch returned: {index: ClockBlock}.
    The clock's grid is the batch's (the same formula at the same rate), so its instants are the sample
    times bit for bit."""
    out = {}
    for real, cs in members:
        c = cs[0]
        clock = SensorClock(c.timing, c.output_rate_hz, timing_stream(real.seed))
        block = clock.next(len(times))
        if not np.array_equal(block.instant_s, times):
            msg = f'realisation {real.index}: its clock\'s instants are not its batch\'s sample times'
            raise RuntimeError(msg)
        out[real.index] = block
    return out


def _run_group(spec, item, members, rate_hz, keep_outputs: bool, phases: dict):
    """Run ``members`` (one sampling rate) as one RingBatch: ({index: ring figures {key: (axes,)}},
    {index: timing figures}, {index: Output}, {index: reason refused})."""
    t0 = time.perf_counter()
    batch, members, refused = _build(members, item, None if rate_hz == batch_rate(spec) else rate_hz)
    phases['setup'] += time.perf_counter() - t0
    if batch is None:
        return {}, {}, {}, refused
    t0 = time.perf_counter()
    rings = batch.n
    parts = {name: [] for name in ('est', 'true', 'status', 'locked', 'quad')}
    chunks = []
    for t, blocks in item.run(batch, batch.config.fidelity):
        chunks.append(t)
        parts['est'].append(np.array([b.estimated_rate_rad_s for b in blocks]).reshape(rings, -1))
        parts['true'].append(np.array([b.true_rate_rad_s for b in blocks]).reshape(rings, -1))
        parts['status'].append(np.array([b.status for b in blocks], dtype=np.int8).reshape(rings, -1))
        parts['locked'].append(np.array([b.drive_locked for b in blocks], dtype=bool).reshape(rings, -1))
        parts['quad'].append(np.array([b.quadrature_rate_rad_s for b in blocks]).reshape(rings, -1))
    phases['advance'] += time.perf_counter() - t0
    t0 = time.perf_counter()
    times = np.concatenate(chunks) if chunks else np.zeros(0)
    data = {k: np.concatenate(v, axis=1) if v else np.zeros((rings, 0)) for k, v in parts.items()}
    # the reference an estimate is judged against: what an ideal sensor of each ring's response reads
    start = item.omega0()
    ideal = np.array([ideal_output(d, data['true'][j], start[AXIS_INDEX[d.axis]])
                      for j, d in enumerate(batch.designs)]).reshape(rings, -1)
    clocks = _clock_blocks(members, times) if spec.clocked else {}
    kept = None
    if clocks:
        kept = np.concatenate([np.broadcast_to(clocks[real.index].kept, (len(real.axes), len(times)))
                               for real, _ in members])
    figures = metrics.compute(times, data['est'], ideal, data['status'], data['locked'], data['quad'],
                              batch.sample_rate_hz, kept)
    ring_figures, timing_figures, outputs = {}, {}, {}
    j = 0
    for real, _ in members:
        k = len(real.axes)
        ring_figures[real.index] = {key: v[j:j + k] for key, v in figures.items()}
        block = clocks.get(real.index)
        if block is not None:
            timing_figures[real.index] = metrics.timing_figures(block.instant_s, block.stamp_s, block.kept)
        if keep_outputs:
            take = slice(None) if block is None else block.kept
            variance = max(d.sample_variance(1.0 / batch.config.output_rate_hz) for d in batch.designs[j:j + k])
            outputs[real.index] = Output(times[take], data['est'][j:j + k, take], data['true'][j:j + k, take],
                                         ideal[j:j + k, take], data['status'][j:j + k, take], float(variance),
                                         None if block is None else block.stamp_s[take],
                                         None if block is None else np.flatnonzero(take))
        j += k
    phases['metrics'] += time.perf_counter() - t0
    return ring_figures, timing_figures, outputs, refused


def batch_rate(spec) -> float:
    """The nominal output rate [Hz] of the spec's sensors (every ring of a batch shares it)."""
    return float(spec.values['output_rate_hz'])


def run_batch(spec, item, indices, keep_outputs: bool = False) -> BatchResult:
    """Run realisations ``indices`` of ``spec`` over workload ``item`` (module docstring)."""
    wall0 = time.perf_counter()
    reals = [draws.realisation(spec, int(i)) for i in indices]
    refused = {}
    groups = {}
    for real in reals:
        try:
            cs = _configs(spec, real)
        except ConfigError as exc:
            refused[real.index] = str(exc)
            continue
        groups.setdefault(_sample_rate_hz(cs), []).append((real, cs))
    phases = {'setup': time.perf_counter() - wall0, 'advance': 0.0, 'metrics': 0.0}
    ring_figures, timing_figures, outputs = {}, {}, {} if keep_outputs else None
    rings = 0
    for rate_hz, members in groups.items():
        figs, timing, outs, more = _run_group(spec, item, members, rate_hz, keep_outputs, phases)
        ring_figures.update(figs)
        timing_figures.update(timing)
        refused.update(more)
        rings += sum(len(real.axes) for real, _ in members if real.index in figs)
        if keep_outputs:
            outputs.update(outs)
    t0 = time.perf_counter()
    rows = [_row(spec, item, real, ring_figures.get(real.index), timing_figures.get(real.index),
                 refused.get(real.index)) for real in reals]
    if pattern_metrics.applies(spec.values):          # the free pattern's closed forms, before REFUSED_COLUMN
        configs = {real.index: cs for members in groups.values() for real, cs in members}
        rows = [[*row[:-1], *pattern_metrics.values(configs.get(real.index) if not row[-1] else None, real.axes),
                 row[-1]] for real, row in zip(reals, rows)]
    phases['metrics'] += time.perf_counter() - t0
    return BatchResult(item.index, [int(i) for i in indices], rows, outputs, time.perf_counter() - wall0, rings,
                       phases)


def _row(spec, item, real, figures, timing, reason) -> list:
    """A realisation's row: its rings' ``figures`` ({key: (axes,)}), its clock's ``timing`` figures (with a
    clock), or None and the ``reason`` it was refused."""
    row = [real.index, item.label, real.seed, *(real.drawn[c] for c in real.drawn)]
    axes = real.axes
    clock = [math.nan] * len(metrics.TIMING_METRICS) if spec.clocked else []
    if reason is not None:
        for _axis in axes:
            for key, _, _ in metrics.RING_METRICS:
                row.append('' if key == 'worst_status' else math.nan)
        if 'z' in axes:
            row.append(math.nan)
        return [*row, *clock, reason]
    for k, _axis in enumerate(axes):
        for key, _, _ in metrics.RING_METRICS:
            value = figures[key][k]
            row.append(STATUS_NAMES[int(value)] if key == 'worst_status' else float(value))
    if 'z' in axes:
        row.append(metrics.heading_drift_deg(float(figures['angle_error'][axes.index('z')])))
    return [*row, *(timing if spec.clocked else []), '']
