"""Realisations: each one a sensor as configured, with its drawn parameters and its own noise seed.

Realisation ``i`` of a run with root seed ``s`` is the child ``numpy.random.SeedSequence(s).spawn(n)[i]``
(the same object as ``SeedSequence(s, spawn_key=(i,))``, so it does not depend on ``n``). From it:

- its **noise seed** (the ``noise.seed`` of its rings, 1 .. 2^31 - 1, so that one realisation can be run
  again with ``ringgyro_sim --param noise.seed:=SEED``): the child's first 32-bit word, folded into range;
- each **drawn value**: the quantile of a uniform number from the child's own child
  ``spawn_key = (i, DRAW_STREAM, key(NAME))``, three of them (x, y, z) for a ``per_axis`` draw, the first
  for a shared one. ``key(NAME)`` is a hash of the parameter's name, so adding, removing or reordering
  draws leaves the others' values unchanged, and a realisation's values depend only on the spec and ``i``.

No ROS imports.
"""
from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from .. import parameters as cfg
from ..physics.noise import AXIS_STREAM

DRAW_STREAM = 1
"""The second spawn-key element of the draws' streams (the realisation's own words give its noise seed)."""
SEED_RANGE = 2**31 - 1
"""Noise seeds are 1 .. SEED_RANGE (the range of the ``noise.seed`` parameter)."""


def realisation_sequence(root_seed: int, index: int) -> np.random.SeedSequence:
    """Realisation ``index``'s seed sequence: ``SeedSequence(root_seed).spawn(n)[index]`` for any n > index."""
    return np.random.SeedSequence(root_seed, spawn_key=(index,))


def noise_seed(seq: np.random.SeedSequence) -> int:
    """The noise seed of a realisation's rings (1 .. SEED_RANGE)."""
    return int(seq.generate_state(1, np.uint32)[0]) % SEED_RANGE + 1


def name_key(name: str) -> int:
    """A parameter name as a 64-bit spawn-key element (the first 8 bytes of its SHA-256)."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], 'little')


@dataclasses.dataclass
class Realisation:
    """One manufactured sensor: ``index``, ``seed`` (its noise seed), ``drawn`` (column -> value, the
    columns of :meth:`.spec.Draw.columns`) and ``ring_values`` (per ring, on ``axes``, its resolved
    parameters: the base with the draws and the seed)."""

    index: int
    seed: int
    drawn: dict
    axes: tuple
    ring_values: list


def draw_values(spec, index: int) -> tuple:
    """(noise seed, {parameter name: (3,) values for x, y, z}) of realisation ``index`` (shared draws repeat
    their value on every axis)."""
    seq = realisation_sequence(spec.seed, index)
    values = {}
    for d in spec.draws:
        child = np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, DRAW_STREAM, name_key(d.name)))
        u = np.random.default_rng(child).random(3)
        v = d.dist.quantile(u if d.per_axis else u[:1])
        values[d.name] = np.asarray(v if d.per_axis else np.repeat(v, 3), dtype=float)
    return noise_seed(seq), values


def realisation(spec, index: int) -> Realisation:
    """Realisation ``index`` of ``spec`` (module docstring)."""
    seed, values = draw_values(spec, index)
    axes = spec.axes
    drawn = {}
    for d in spec.draws:
        v = values[d.name]
        if d.per_axis:
            for axis, column in zip(axes, d.columns(axes)):
                drawn[column] = float(v[AXIS_STREAM[axis]])
        else:
            drawn[d.name] = float(v[0])
    rings = []
    for axis in axes:
        ring = dict(spec.values)
        ring['noise.seed'] = seed
        for d in spec.draws:
            # the schema's own check (type and range); the spec made sure every drawn value passes it
            ring[d.name] = cfg.coerce(d.name, float(values[d.name][AXIS_STREAM[axis]]))
        rings.append(ring)
    return Realisation(index, seed, drawn, axes, rings)
