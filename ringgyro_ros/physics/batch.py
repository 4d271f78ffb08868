"""Many rings at once: :class:`RingBatch`, N independent rings stepped by one kernel call per advance.

Each ring has its own configuration (its own Q, mode split, gaps, temperature, noise, ...: every
physical setting of a :class:`.config.SensorConfig`), its own body axis and its own noise seed; what they
share is the fidelity, its steps per cycle, the output rate, and the body-rate input they are advanced
through (each senses its own axis of it). This is the Monte Carlo layer's engine (a batch of
manufactured gyros over one recorded motion) and the triad's (:class:`.sensor.GyroSensor` is a batch
of up to three rings of one configuration). No ROS imports.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import kernel
from ..errors import ConfigError
from .carrier import CarrierBank
from .design import design_ring
from .envelope import EnvelopeBank
from .quantities import CONDITIONS, FORCE, RATE, STANDARD_GRAVITY_M_S2, TEMPERATURE
from .readout import Readout
from .thermal import DieTemperature
from .timing import grid_instants
from .vibration import Vibration

BANKS = {'carrier': CarrierBank, 'envelope': EnvelopeBank}
"""Fidelity -> the stepper of its rings."""

SHARED = ('fidelity', 'steps_per_cycle', 'output_rate_hz')
"""The settings every ring of a batch must share."""


def check_force(force_m_s2) -> np.ndarray:
    """The specific force as a (3,) array; ConfigError unless :data:`.quantities.FORCE` accepts it."""
    return FORCE.check(force_m_s2)


TEMPERATURE_STEP_K = 0.01
"""A ring moves to a design at the die's temperature once the die is this far from its present one [K]
(omega0 then steps by 3e-7 of itself, well inside the drive loop's tracking)."""
MAX_TEMPERATURE_PIECES = 200
"""At most this many such steps per call."""


def check_temperature(temperature_k) -> float:
    """The temperature [K] as a float; ConfigError unless :data:`.quantities.TEMPERATURE` accepts it."""
    return TEMPERATURE.check(temperature_k)


def check_rate(omega_body_rad_s) -> np.ndarray:
    """The body rate as a (3,) array; ConfigError unless :data:`.quantities.RATE` accepts it."""
    return RATE.check(omega_body_rad_s)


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
        Threads the kernel shares the rings among, either fidelity (1 to ``kernel.MAX_THREADS``; each
        ring computes exactly what it would alone).
    force_initial_m_s2 : array_like, shape (3,)
        Body specific force at t = 0 [m/s^2] (1 g along +z by default).
    spans : bool
        Whether the envelope may step over the control intervals between two samples at once (the default;
        :meth:`.bank.RingBank.set_spans`). False where runs of one seed at different inputs must draw the
        same noise (common random numbers, as the datasheet's paired runs).
    """

    def __init__(self, configs, axes, seeds, omega_initial_rad_s=(0.0, 0.0, 0.0), threads: int = 1,
                 force_initial_m_s2=(0.0, 0.0, STANDARD_GRAVITY_M_S2), spans: bool = True):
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
        configs = [c.for_axis(axis) for c, axis in zip(configs, axes)]     # each ring its own of per-axis values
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
        self.bank.set_spans(spans)
        self.readouts = [Readout(d, s) for d, s in zip(self.designs, self.seeds)]
        self.configs = configs
        self.dies = [DieTemperature(c.temperature.k, c.temperature.time_constant_s) for c in configs]
        """Each ring's die temperature (:mod:`.thermal`): its physics is designed at it."""
        self._design_k = [c.temperature.k for c in configs]
        self.conditions = [{q.body_arg: q.setting_of(c) for q in CONDITIONS} for c in configs]
        """Each ring's ambient conditions now beside the temperature (:data:`.quantities.CONDITIONS`, by
        ``body_arg``): its settings' values (a Monte Carlo draws them per ring) until an input gives them (one
        value for every ring: the sensor's ambient), then the input's last."""
        self._design_cond = [dict(c) for c in self.conditions]
        self._g_layer = any(c.acceleration.active for c in configs)
        self.last_input = None
        self.vibration = Vibration(self.config.vibration, self.seeds[0]) if self.config.vibration.active else None
        """The vibration added to the specific force (:mod:`.vibration`; the first ring's seed), or None."""
        self.t_s = 0.0
        self._last_sample_t_s = 0.0
        self._grid_t0_s = 0.0      # output samples at _grid_t0_s + k / sample_rate_hz
        self._grid_index = 0

    @property
    def sample_rate_hz(self) -> float:
        """The rate the rings are sampled at in true time [Hz]: the output rate (a sensor with a clock
        error samples at its own, :class:`.sensor.GyroSensor`)."""
        return self.config.output_rate_hz

    @property
    def n(self) -> int:
        return len(self.designs)

    @property
    def force_m_s2(self) -> np.ndarray:
        """The specific force now (3,) [m/s^2], sensor frame."""
        return self.bank.force_m_s2

    def advance_blocks(self, t_s: float, omega_body_rad_s, raw_sink=None, rate_fn=None, body=None,
                       force_m_s2=None, temperature_k=None):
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
        configured vibration is added to it. The ambient temperature [K] likewise (``body.temp_k``, a
        seventh row, or ``temperature_k``; ``temperature.k`` until one is given): the die follows it
        (:mod:`.thermal`), the rings' physics and tempcos follow the die.
        """
        omega_end = check_rate(omega_body_rad_s)
        force_end = None if force_m_s2 is None else check_force(force_m_s2)
        temp_end = None if temperature_k is None else check_temperature(temperature_k)
        t_start, omega_start = self.t_s, self.omega_rad_s
        bank = self.bank
        if t_s <= t_start:
            empty = np.zeros((0, len(kernel.ROW_FIELDS)))
            return np.zeros(0), [self._block(i, empty, np.zeros(0), np.zeros(0)) for i in range(bank.n)]
        times = grid_instants(self._grid_t0_s, self.sample_rate_hz, self._grid_index, t_s)
        # the call's whole input as the fidelity samples it, with the specific force, the ambient
        # temperature and the vibration
        if body is None:
            body = bank.sampled_input(t_start, omega_start, t_s, omega_end, rate_fn)
        body = body.with_force(bank.force_m_s2, bank.force_m_s2 if force_end is None else force_end, t_start, t_s)
        if self.vibration is not None:
            body = self.vibration.added(body, t_start, t_s)
        paths = self._die_paths(body, t_start, t_s, temp_end)
        # the die's temperature moves the ring's physics: the call is cut where it moved by TEMPERATURE_STEP_K
        span = max(p.span_k for p in paths)
        steps = max([span / TEMPERATURE_STEP_K] + [q.retune_steps(body, t_start, t_s) for q in CONDITIONS
                                                    if q.body_arg in body.ambient])
        pieces = min(MAX_TEMPERATURE_PIECES, max(1, math.ceil(steps)))
        if pieces == 1:
            edges = (t_start, t_s)
        else:
            edges = np.linspace(t_start, t_s, pieces + 1)
            edges[-1] = t_s
        parts, raws = [], []
        for ta, tb in zip(edges[:-1], edges[1:]):
            self._retune([float(p.at([ta])[0][0]) for p in paths], self._conditions_at(body, ta))
            marks = times[(times > ta) & (times <= tb)] if ta > t_start else times[times <= tb]
            window = body if pieces == 1 else body.window(ta, tb)
            w_a, w_b = window.at([ta])[0], window.at([tb])[0]
            rows, traces = bank.advance(tb, ta, w_a, w_b, marks, None, raw_sink is not None, window)
            parts.append(rows)
            raws.append(traces)
        bank.force_m_s2 = body.force_at([t_s])[0]
        self.conditions = self._conditions_at(body, t_s)
        self.last_input = body
        bodies = body.at(times)
        moments = (body.force_moments(np.concatenate([[self._last_sample_t_s], times]))
                   if self._g_layer else None)   # (only the parametric g layer reads them)
        blocks = []
        for i in range(bank.n):
            rows_i = np.concatenate([p.ring(i) for p in parts]) if len(parts) > 1 else parts[0].ring(i)
            blocks.append(self._block(i, rows_i, times, bodies @ bank.designs[i].nominal_axis, moments,
                                      paths[i].at(times)))
        if raw_sink is not None:
            for i, design in enumerate(bank.designs):
                steps = np.concatenate([r[i] for r in raws]) if len(raws) > 1 else raws[0][i]
                if len(steps):
                    raw_sink(design.axis, steps)
        self._grid_index += len(times)
        if len(times):
            self._last_sample_t_s = float(times[-1])
        self.t_s, self.omega_rad_s = t_s, omega_end
        return times, blocks

    @property
    def die_temperature_k(self) -> float:
        """The (first ring's) die temperature now [K] (:mod:`.thermal`)."""
        return self.dies[0].die_k

    def _die_paths(self, body, t_start: float, t_s: float, temp_end):
        """Each ring's die over the call: behind the input's ambient temperature where it has one, else behind
        its own ambient, linear to ``temp_end`` (None: held)."""
        later = body.t_s > t_start
        paths = []
        at_start = np.flatnonzero(body.t_s <= t_start)
        for die in self.dies:
            if body.temp_k is not None and len(at_start):
                die.ambient_k = float(body.temp_k[at_start[-1]])   # the ambient there (after a jump at t_start)
            if body.temp_k is not None:
                t, ambient = np.append(body.t_s[later], t_s), np.append(body.temp_k[later], body.temperature_at([t_s]))
            else:
                t, ambient = np.array([t_s]), np.array([die.ambient_k if temp_end is None else temp_end])
            paths.append(die.path(t, ambient))
        return paths

    def _conditions_at(self, body, t_s: float) -> list:
        """Each ring's ambient conditions at ``t_s`` [s]: the input's where it gives them, else those held."""
        given = {q.body_arg: float(body.ambient_at(q.body_arg, [t_s])[0]) for q in CONDITIONS
                 if q.body_arg in body.ambient}
        return [{**held, **given} for held in self.conditions]

    def config_at(self, config, temperature_k: float, conditions: dict | None = None):
        """``config`` with its ring at die temperature ``temperature_k`` [K] (and its noise bath there) and in
        the ambient ``conditions`` (one ring's, by ``body_arg``; None: those ``config`` has), each set where its
        quantity says (:meth:`.quantities.Quantity.applied`)."""
        out = dataclasses.replace(config, temperature=config.temperature.at(temperature_k),
                                  noise=dataclasses.replace(config.noise, temperature_k=float(temperature_k)))
        if conditions is None:
            return out
        for q in CONDITIONS:
            out = q.applied(out, conditions[q.body_arg])
        return out

    def _retune(self, die_k, conditions: list) -> None:
        """Each ring whose design is TEMPERATURE_STEP_K or more from its die's temperature (``die_k`` per ring),
        or whose ambient ``conditions`` (per ring) moved past a quantity's threshold
        (:meth:`.quantities.Quantity.moved`), moves to a design there (its loops carry on, rebased; a drive loop
        follows the new resonance)."""
        for i, design_k in enumerate(self._design_k):
            moved = any(q.moved(conditions[i][q.body_arg], self._design_cond[i][q.body_arg])
                        for q in CONDITIONS)
            if abs(die_k[i] - design_k) < TEMPERATURE_STEP_K and not moved:
                continue
            die_k_i = die_k[i]
            design = design_ring(self.config_at(self.configs[i], die_k_i, conditions[i]), self.designs[i].axis)
            self.bank.configure_drive(i, design)
            self.readouts[i].design = design
            self.designs[i] = design
            self._design_k[i] = die_k_i
            self._design_cond[i] = dict(conditions[i])

    def _block(self, i: int, rows, times, true_rates, moments=None, die=None):
        bank = self.bank
        return self.readouts[i].block(rows, times, true_rates, bank.stop_reason(i), bank.stop_messages[i],
                                      float(bank.settled_after_s[i]), moments, die)
