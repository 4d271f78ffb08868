"""One worker task: a batch of realisations over one workload item, all their rings in ONE RingBatch.

:func:`run_batch` draws the batch's realisations (:mod:`.draws`), builds each one's configuration (a
refused one, e.g. a drawn gap that reaches pull-in, is kept as a row with its reason and no figures),
steps every ring of every realisation together (one kernel call per advance), and computes the figures
of all rings at once (:mod:`.metrics`). A ring's samples do not depend on the others in its batch (a
physics test holds a batch equal, bit for bit, to each ring alone), so results depend only on the spec
and the realisation's index, not on how realisations are grouped into batches or on which worker runs
them. Pure: no files written, no ROS imports.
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
from . import draws, metrics, pattern_metrics

FIXED_COLUMNS = ('realisation', 'workload', 'seed')
REFUSED_COLUMN = 'refused'


def columns(spec) -> list:
    """The columns of realisations.csv, in order."""
    return [*FIXED_COLUMNS, *spec.draw_columns(), *metrics.columns(spec.axes),
            *pattern_metrics.columns(spec.values, spec.axes), REFUSED_COLUMN]


@dataclasses.dataclass(frozen=True)
class Output:
    """One realisation's output stream over one workload item (``--keep-outputs``, the report's series)."""

    times_s: np.ndarray
    """Sample times since the sensor's start, shape (n,) [s]."""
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


def _build(members, item):
    """The RingBatch of ``members`` [(realisation, configs)]; a realisation whose rings cannot be designed
    (the drive mode cannot hold its drive, ...) is taken out, with its reason: (batch or None, members kept,
    {index: reason})."""
    refused = {}
    while members:
        configs = [c for _, cs in members for c in cs]
        axes = [axis for real, _ in members for axis in real.axes]
        seeds = [real.seed for real, cs in members for _ in cs]
        try:
            return RingBatch(configs, axes, seeds, item.omega0()), members, refused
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


def run_batch(spec, item, indices, keep_outputs: bool = False) -> BatchResult:
    """Run realisations ``indices`` of ``spec`` over workload ``item`` (module docstring)."""
    wall0 = time.perf_counter()
    reals = [draws.realisation(spec, int(i)) for i in indices]
    refused = {}
    members = []
    for real in reals:
        try:
            members.append((real, _configs(spec, real)))
        except ConfigError as exc:
            refused[real.index] = str(exc)
    batch, members, more = _build(members, item)
    refused.update(more)
    phases = {'setup': time.perf_counter() - wall0}
    figures, offsets, outputs = {}, {}, {} if keep_outputs else None
    rings = 0
    if batch is not None:
        rings = batch.n
        fidelity = batch.config.fidelity
        parts = {name: [] for name in ('est', 'true', 'status', 'locked', 'quad')}
        chunks = []
        for t, blocks in item.run(batch, fidelity):
            chunks.append(t)
            parts['est'].append(np.array([b.estimated_rate_rad_s for b in blocks]).reshape(rings, -1))
            parts['true'].append(np.array([b.true_rate_rad_s for b in blocks]).reshape(rings, -1))
            parts['status'].append(np.array([b.status for b in blocks], dtype=np.int8).reshape(rings, -1))
            parts['locked'].append(np.array([b.drive_locked for b in blocks], dtype=bool).reshape(rings, -1))
            parts['quad'].append(np.array([b.quadrature_rate_rad_s for b in blocks]).reshape(rings, -1))
        phases['advance'] = time.perf_counter() - wall0 - phases['setup']
        times = np.concatenate(chunks) if chunks else np.zeros(0)
        data = {k: np.concatenate(v, axis=1) if v else np.zeros((rings, 0)) for k, v in parts.items()}
        rate = batch.config.output_rate_hz
        # the reference an estimate is judged against: what an ideal sensor of each ring's response reads
        start = item.omega0()
        ideal = np.array([ideal_output(d, data['true'][j], start[AXIS_INDEX[d.axis]])
                          for j, d in enumerate(batch.designs)]).reshape(rings, -1)
        figures = metrics.compute(times, data['est'], ideal, data['status'], data['locked'], data['quad'], rate)
        j = 0
        for real, _ in members:
            k = len(real.axes)
            offsets[real.index] = j
            if keep_outputs:
                variance = max(d.sample_variance(1.0 / rate) for d in batch.designs[j:j + k])
                outputs[real.index] = Output(times, data['est'][j:j + k].copy(), data['true'][j:j + k].copy(),
                                             ideal[j:j + k].copy(), data['status'][j:j + k].copy(), float(variance))
            j += k
    rows = [_row(item, real, figures, offsets.get(real.index), refused.get(real.index)) for real in reals]
    if pattern_metrics.applies(spec.values):          # the free pattern's closed forms, before REFUSED_COLUMN
        configs = {real.index: cs for real, cs in members}
        rows = [[*row[:-1], *pattern_metrics.values(configs.get(real.index) if not row[-1] else None, real.axes),
                 row[-1]] for real, row in zip(reals, rows)]
    wall = time.perf_counter() - wall0
    phases['metrics'] = wall - sum(phases.values())
    return BatchResult(item.index, [int(i) for i in indices], rows, outputs, wall, rings, phases)


def _row(item, real, figures, j0, reason) -> list:
    """A realisation's row; its rings are ``j0`` .. of the batch's figures (None: refused for ``reason``)."""
    row = [real.index, item.label, real.seed, *(real.drawn[c] for c in real.drawn)]
    axes = real.axes
    if reason is not None:
        for _axis in axes:
            for key, _, _ in metrics.RING_METRICS:
                row.append('' if key == 'worst_status' else math.nan)
        if 'z' in axes:
            row.append(math.nan)
        return [*row, reason]
    for k, _axis in enumerate(axes):
        for key, _, _ in metrics.RING_METRICS:
            value = figures[key][j0 + k]
            row.append(STATUS_NAMES[int(value)] if key == 'worst_status' else float(value))
    if 'z' in axes:
        row.append(metrics.heading_drift_deg(float(figures['angle_error'][j0 + axes.index('z')])))
    return [*row, '']
