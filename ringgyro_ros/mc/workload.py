"""What every realisation runs over: workload items, each a body-rate input for the sensor.

- a **profile** (``workload.profile`` for ``duration_s``): one item, advanced as ``ringgyro_sim`` advances
  it (CHUNK_S of the fidelity per call, the profile as a rate function inside each call), so that one
  realisation is the ``ringgyro_sim`` run of its parameters and seed, sample for sample;
- **bags** (``workload.bags``): one item per recording, its ``topic`` read once, here, by the node's input
  rules (:func:`ringgyro_ros.bag.convert.recorded_input`) and handed to the workers as breakpoints,
  taken exactly by both fidelities.

Each item has a digest of what it feeds the sensor (the profile's text and CSV file, the recording's
breakpoints), part of the run's identity. No ROS imports (reading a bag imports :mod:`ringgyro_ros.bag`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np

from ..files import read_text
from ..physics.inputs import BodyInput
from ..physics.profiles import MAX_PROFILE_BYTES

CHUNK_S = {'carrier': 0.5, 'envelope': 10.0}
"""Simulated time per sensor call [s], as ``ringgyro_sim``'s (a test holds them equal)."""


@dataclasses.dataclass
class Item:
    """One workload item (module docstring). ``label``: the realisations.csv ``workload`` column (the
    profile or the bag as the spec gives it); times in seconds since the sensor's start."""

    index: int
    label: str
    duration_s: float
    digest: str
    profile: object = None
    body: BodyInput | None = None
    epoch_ns: int = 0
    accel: tuple | None = None
    notes: tuple = ()

    def omega0(self) -> np.ndarray:
        """The body rate at the start (x, y, z) [rad/s]."""
        return self.profile(0.0) if self.profile is not None else self.body.w_rad_s[0].copy()

    def advance_points(self, fidelity: str):
        """The times each call advances to [s]."""
        step = CHUNK_S[fidelity]
        n = int(math.ceil(self.duration_s / step - 1e-9))
        return [min(k * step, self.duration_s) for k in range(1, n + 1)]

    def run(self, batch, fidelity: str):
        """Advance ``batch`` over the item: yields (times (n,), one SampleBlock per ring) per call."""
        t_prev = 0.0
        for t_end in self.advance_points(fidelity):
            if self.profile is not None:
                yield batch.advance_blocks(t_end, self.profile(t_end), None, self.profile.at)
            else:
                body = segment(self.body, t_prev, t_end)
                yield batch.advance_blocks(t_end, body.w_rad_s[-1], body=body)
            t_prev = t_end


def segment(body: BodyInput, t0_s: float, t1_s: float) -> BodyInput:
    """The breakpoints of ``body`` on [t0, t1]: its values at both ends and every breakpoint between (the
    specific force with them where it has one)."""
    i0 = int(np.searchsorted(body.t_s, t0_s, side='right'))
    i1 = int(np.searchsorted(body.t_s, t1_s, side='left'))
    ends = body.at([t0_s, t1_s])
    t = np.concatenate([[t0_s], body.t_s[i0:i1], [t1_s]])
    w = np.concatenate([ends[:1], body.w_rad_s[i0:i1], ends[1:]])
    f = None
    if body.f_m_s2 is not None:
        f_ends = body.force_at([t0_s, t1_s])
        f = np.concatenate([f_ends[:1], body.f_m_s2[i0:i1], f_ends[1:]])
    return BodyInput.points(t, w, f)


def _digest(*parts) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part if isinstance(part, bytes) else str(part).encode())
        h.update(b'\0')
    return h.hexdigest()


def prepare(spec) -> list:
    """The workload items of ``spec`` (BagError, ConfigError or FileError, one line, where a bag or a
    profile cannot be used)."""
    w = spec.workload
    if w.kind == 'profile':
        parts = [w.profile_text, repr(w.duration_s)]
        if w.profile_path is not None:
            parts.append(read_text(w.profile_path, 'profile', MAX_PROFILE_BYTES))
        return [Item(0, w.profile_text, w.duration_s, _digest(*parts), profile=w.profile)]
    from ..bag.convert import recorded_input

    items = []
    for k, (label, path) in enumerate(w.bags):
        rec = recorded_input(path, w.topic, spec.values, w.max_gap_s, gap_name='workload.max_gap_s')
        accel = None
        parts = [label, rec.epoch_ns, rec.body.t_s.tobytes(), rec.body.w_rad_s.tobytes()]
        if rec.body.f_m_s2 is not None:
            parts.append(rec.body.f_m_s2.tobytes())
        if rec.accel is not None:
            accel = (rec.accel_t_s, rec.accel, rec.accel_cov, rec.accel_ok)
            parts += [a.tobytes() for a in accel]
        notes = tuple(f'bag {label}: {text}' for text in sorted(rec.summary.warnings))
        items.append(Item(k, label, rec.duration_s, _digest(*parts), body=rec.body, epoch_ns=rec.epoch_ns,
                          accel=accel, notes=notes))
    return items
