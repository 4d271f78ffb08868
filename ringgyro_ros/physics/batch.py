"""Many rings at once: :class:`RingBatch`, N independent rings stepped by one kernel call per advance.

Each ring has its own configuration (its own Q, mode split, gaps, temperature, noise, ...: every
physical setting of a :class:`.config.SensorConfig`), its own body axis and its own noise seed; what they
share is the fidelity, its steps per cycle, the output rate, and the body-rate input they are advanced
through (each senses its own axis of it). This is the Monte Carlo layer's engine (a batch of
manufactured gyros over one recorded motion) and the triad's (:class:`.sensor.GyroSensor` is a batch
of up to three rings of one configuration). No ROS imports.
"""
from __future__ import annotations

import math

import numpy as np

from .. import kernel
from ..errors import ConfigError
from .carrier import CarrierBank
from .config import MAX_INPUT_RATE_RAD_S, STANDARD_GRAVITY_M_S2
from .design import design_ring
from .envelope import EnvelopeBank
from .readout import Readout
from .vibration import Vibration

BANKS = {'carrier': CarrierBank, 'envelope': EnvelopeBank}
"""Fidelity -> the stepper of its rings."""

SHARED = ('fidelity', 'steps_per_cycle', 'output_rate_hz')
"""The settings every ring of a batch must share."""


MAX_SPECIFIC_FORCE_M_S2 = 1e5
"""Largest specific force accepted [m/s^2] (10 000 g: beyond any MEMS shock rating, refused as
non-physical)."""


def check_force(force_m_s2) -> np.ndarray:
    """The specific force as a (3,) array; ConfigError unless finite and within MAX_SPECIFIC_FORCE_M_S2."""
    f = np.asarray(force_m_s2, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)) or np.any(np.abs(f) > MAX_SPECIFIC_FORCE_M_S2):
        msg = f'the specific force must be three finite numbers within +-{MAX_SPECIFIC_FORCE_M_S2:g} m/s^2'
        raise ConfigError(msg)
    return f


def check_rate(omega_body_rad_s) -> np.ndarray:
    """The body rate as a (3,) array; ConfigError unless finite and within MAX_INPUT_RATE_RAD_S."""
    w = np.asarray(omega_body_rad_s, dtype=float)
    if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(np.abs(w) > MAX_INPUT_RATE_RAD_S):
        msg = f'the body rate must be three finite numbers within +-{MAX_INPUT_RATE_RAD_S:g} rad/s'
        raise ConfigError(msg)
    return w


class RingBatch:
    """N independent rings sampled together at one output rate (module docstring).

    Parameters
    ----------
    configs : list of SensorConfig
        One per ring (validated here); they must agree on :data:`SHARED`.
    axes : list of str
        The body axis each ring senses (``'x'``, ``'y'``, ``'z'``).
    seeds : list of int
        Each ring's noise seed (> 0; its sources draw their own streams of it and its axis).
    omega_initial_rad_s : array_like, shape (3,)
        Body rate at t = 0 (x, y, z) [rad/s]: every ring starts on its steady orbit at its share.
    threads : int
        Threads the envelope kernel shares the rings among (1 to ``kernel.MAX_THREADS``; each ring
        computes exactly what it would alone). The carrier steps its rings on one.
    """

    def __init__(self, configs, axes, seeds, omega_initial_rad_s=(0.0, 0.0, 0.0), threads: int = 1,
                 force_initial_m_s2=(0.0, 0.0, STANDARD_GRAVITY_M_S2)):
        configs = list(configs)
        if not configs or len(axes) != len(configs) or len(seeds) != len(configs):
            msg = 'a ring batch needs one configuration, axis and seed per ring'
            raise ConfigError(msg)
        for name in SHARED:
            values = {getattr(c, name) for c in configs}
            if len(values) > 1:
                msg = f'the rings of a batch must share {name}, got {sorted(values)}'
                raise ConfigError(msg)
        for c in {id(c): c for c in configs}.values():
            c.validate()
        self.config = configs[0]
        self.omega_rad_s = check_rate(omega_initial_rad_s)
        self.seeds = [int(s) for s in seeds]
        self.designs = [design_ring(c, axis) for c, axis in zip(configs, axes)]
        """Each ring's operating point and design (:class:`.design.RingDesign`)."""
        if not (isinstance(threads, int) and 1 <= threads <= kernel.MAX_THREADS):
            msg = f'threads must be an integer from 1 to {kernel.MAX_THREADS}, got {threads!r}'
            raise ConfigError(msg)
        force = check_force(force_initial_m_s2)
        self.bank = BANKS[self.config.fidelity](self.config, self.designs, self.omega_rad_s, self.seeds, force)
        self.bank.threads = threads
        self.readouts = [Readout(d, s) for d, s in zip(self.designs, self.seeds)]
        self.vibration = Vibration(self.config.vibration, self.seeds[0]) if self.config.vibration.active else None
        """The vibration added to the specific force (:mod:`.vibration`; the first ring's seed), or None."""
        self.t_s = 0.0
        self._last_sample_t_s = 0.0
        self._grid_t0_s = 0.0      # output samples at _grid_t0_s + k / output_rate_hz
        self._grid_index = 0

    @property
    def n(self) -> int:
        return len(self.designs)

    def next_sample_time_s(self) -> float:
        return self._grid_t0_s + (self._grid_index + 1) / self.config.output_rate_hz

    @property
    def force_m_s2(self) -> np.ndarray:
        """The specific force now (3,) [m/s^2], sensor frame."""
        return self.bank.force_m_s2

    def advance_blocks(self, t_s: float, omega_body_rad_s, raw_sink=None, rate_fn=None, body=None,
                       force_m_s2=None):
        """Integrate every ring to ``t_s`` [s since start] and return (sample times (n,), one
        :class:`.samples.SampleBlock` per ring) of the samples that fell due.

        The body rate is linear from the previous call's to ``omega_body_rad_s`` (3,) [rad/s] at ``t_s``,
        or ``rate_fn(t) -> (3, len(t))`` [rad/s] inside the interval (the carrier takes it as linear
        between its values every millisecond, the envelope at every RK4 node), or ``body`` (a
        :class:`.inputs.BodyInput` from the current time to ``t_s``), taken exactly by both fidelities.
        ``raw_sink(axis, steps)`` receives every integrator step (t, A, A', B, B'), (n, 5) (the envelope
        fidelity: its state at the sample times).

        The specific force [m/s^2] is the input's where it carries one (``body.f_m_s2``, a rate function of
        six rows), else linear from the previous call's to ``force_m_s2`` (3,) at ``t_s`` (None: held); the
        configured vibration is added to it.
        """
        omega_end = check_rate(omega_body_rad_s)
        force_end = None if force_m_s2 is None else check_force(force_m_s2)
        t_start, omega_start = self.t_s, self.omega_rad_s
        bank = self.bank
        if t_s <= t_start:
            empty = np.zeros((0, len(kernel.ROW_FIELDS)))
            return np.zeros(0), [self._block(i, empty, np.zeros(0), np.zeros(0)) for i in range(bank.n)]
        rate = self.config.output_rate_hz
        first = self._grid_index + 1
        last = int(math.floor((t_s - self._grid_t0_s) * rate + 1e-9))
        idx = np.arange(first, max(first, last + 1))
        times = self._grid_t0_s + idx / rate
        times = times[times <= t_s]
        if body is not None:
            bodies = body.at(times)
        elif rate_fn is None:
            frac = (times - t_start) / (t_s - t_start)
            bodies = omega_start[None, :] + (omega_end - omega_start)[None, :] * frac[:, None]
        else:
            bodies = np.asarray(rate_fn(times), dtype=float)[:3].reshape(3, -1).T
        rows, traces = bank.advance(t_s, t_start, omega_start, omega_end, times, rate_fn, raw_sink is not None,
                                    body, force_end, self.vibration)
        moments = bank.last_input.force_moments(np.concatenate([[self._last_sample_t_s], times]))
        blocks = [self._block(i, rows.ring(i), times, bodies @ bank.designs[i].nominal_axis, moments)
                  for i in range(bank.n)]
        if raw_sink is not None:
            for design, steps in zip(bank.designs, traces):
                if len(steps):
                    raw_sink(design.axis, steps)
        self._grid_index += len(times)
        if len(times):
            self._last_sample_t_s = float(times[-1])
        self.t_s, self.omega_rad_s = t_s, omega_end
        return times, blocks

    def _block(self, i: int, rows, times, true_rates, moments=None):
        bank = self.bank
        return self.readouts[i].block(rows, times, true_rates, bank.stop_reason(i), bank.stop_messages[i],
                                      float(bank.settled_after_s[i]), moments)
