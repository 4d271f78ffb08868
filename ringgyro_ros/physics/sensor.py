"""The triad: one to three rings on body axes, sampled together at the output rate.

:class:`GyroSensor` is the incremental stepper every front end uses (the offline simulator, the node,
the bag converter)::

    sensor = GyroSensor(config)
    samples = sensor.advance_to(t_s, omega_body_rad_s)   # -> list[SensorSample]

Between calls the body rate is linear from the previous value to the new one (so the angular
acceleration is the slope), or follows a rate function (:meth:`GyroSensor.advance_blocks`); every
output sample that falls due in the interval is returned. Time is seconds since the sensor's start
(callers with an absolute clock subtract their epoch, which keeps full float64 resolution).

The rings are one bank of the configured fidelity (:mod:`.carrier`, :mod:`.envelope`), each with its
design (:mod:`.design`) and readout (:mod:`.readout`); :meth:`GyroSensor.status` is the view of their
loops and faults that front ends report.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import kernel
from ..errors import ConfigError
from . import noise
from .carrier import CarrierBank
from .config import MAX_INPUT_RATE_RAD_S, SensorConfig
from .design import design_ring
from .envelope import EnvelopeBank
from .readout import Readout
from .samples import SensorSample, Status

BANKS = {'carrier': CarrierBank, 'envelope': EnvelopeBank}
"""Fidelity -> the stepper of its rings."""


def check_rate(omega_body_rad_s) -> np.ndarray:
    """The body rate as a (3,) array; ConfigError unless finite and within MAX_INPUT_RATE_RAD_S."""
    w = np.asarray(omega_body_rad_s, dtype=float)
    if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(np.abs(w) > MAX_INPUT_RATE_RAD_S):
        msg = f'the body rate must be three finite numbers within +-{MAX_INPUT_RATE_RAD_S:g} rad/s'
        raise ConfigError(msg)
    return w


@dataclasses.dataclass(frozen=True)
class RingStatus:
    """What a front end reports of one ring between samples (the node's diagnostics)."""

    axis: str
    drive_mode: str
    sense_mode: str
    drive_locked: bool
    time_to_lock_s: float      # how long the last acquisition took [s]; nan while acquiring; 0 open loop
    stopped: Status | None     # PULL_IN or NONFINITE once the ring stopped
    settled_after_s: float     # transients are over after this time [s since start]


class GyroSensor:
    """One to three rings on body axes, sampled together at the output rate.

    Parameters
    ----------
    config : SensorConfig
        Validated on construction (ConfigError on a bad or unsafe configuration).
    omega_initial_rad_s : array_like, shape (3,)
        Body rate at t = 0 (x, y, z) [rad/s].
    """

    def __init__(self, config: SensorConfig, omega_initial_rad_s=(0.0, 0.0, 0.0)):
        config.validate()
        self.config = config
        self.omega_rad_s = check_rate(omega_initial_rad_s)
        self.seed = noise.resolve_seed(config.noise.seed)
        """The noise seed in use (``noise.seed``, or the one drawn for 0): reproduces this run."""
        self.designs = [design_ring(config, axis) for axis in config.axes]
        """Each ring's operating point and design (:class:`.design.RingDesign`), in ``config.axes`` order."""
        self.bank = BANKS[config.fidelity](config, self.designs, self.omega_rad_s, self.seed)
        self.readouts = [Readout(design, self.seed) for design in self.designs]
        self.t_s = 0.0
        self._grid_t0_s = 0.0      # output samples at _grid_t0_s + k / output_rate_hz
        self._grid_index = 0

    @property
    def axes(self) -> tuple:
        return tuple(self.config.axes)

    def status(self) -> list:
        """Every ring's :class:`RingStatus` now."""
        out = []
        for i, design in enumerate(self.bank.designs):
            locked, time_to_lock = self.bank.lock_status(i)
            out.append(RingStatus(design.axis, design.drive.name, design.sense.name, locked, time_to_lock,
                                  self.bank.stop_reason(i), float(self.bank.settled_after_s[i])))
        return out

    def rate_variance(self) -> float:
        """Largest per-sample variance of the rings' rate estimates at the output rate, from the configured
        noise [(rad/s)^2]; 0 without noise."""
        interval = 1.0 / self.config.output_rate_hz
        return max(design.sample_variance(interval) for design in self.bank.designs)

    def next_sample_time_s(self) -> float:
        return self._grid_t0_s + (self._grid_index + 1) / self.config.output_rate_hz

    def set_output_rate(self, output_rate_hz: float) -> None:
        """Change the output data rate [Hz]; the new grid starts at the current time, so the next sample
        closes the interval since the last one (nothing is emitted late)."""
        new = dataclasses.replace(self.config, output_rate_hz=output_rate_hz)
        new.validate()
        self._grid_t0_s = self.t_s
        self._grid_index = 0
        self._adopt(new)
        for readout in self.readouts:
            readout.configure_output(output_rate_hz)

    def _adopt(self, config: SensorConfig) -> None:
        self.config = config
        self.bank.config = config
        for design in self.bank.designs:
            design.config = config

    def set_drive(self, v_dc_v: float | None = None, v_ac_v: float | None = None,
                  drive_frequency_hz: float | None = None) -> None:
        """Change drive voltages [V] or frequency [Hz] while running (validated first; a refusal changes
        nothing). Each ring moves to its new orbit with its transient reported as settling; a ring that
        stopped restarts on it."""
        e = self.config.electrodes
        e = dataclasses.replace(e, v_dc_v=e.v_dc_v if v_dc_v is None else v_dc_v,
                                v_ac_v=e.v_ac_v if v_ac_v is None else v_ac_v)
        f = self.config.drive_frequency_hz if drive_frequency_hz is None else drive_frequency_hz
        new = dataclasses.replace(self.config, electrodes=e, drive_frequency_hz=f)
        new.validate()
        designs = [design_ring(new, axis) for axis in new.axes]     # every ring's, before any changes
        self._adopt(new)
        bank = self.bank
        for i, design in enumerate(designs):
            bank.configure_drive(i, design)
            self.readouts[i].design = design
            t_now = bank.time_s(i)
            if bank.stop_reason(i) is not None:
                bank.restart_at(i, t_now, self.omega_rad_s)
            else:
                bank.settled_after_s[i] = t_now + design.settle_time_s
        self.designs = bank.designs

    def advance_to(self, t_s: float, omega_body_rad_s, raw_sink=None, body=None) -> list[SensorSample]:
        """Integrate every ring to ``t_s`` and return the samples that fell due.

        Parameters
        ----------
        t_s : float
            Target time [s since start]; earlier than the current time is a no-op.
        omega_body_rad_s : array_like, shape (3,)
            Body rate at ``t_s`` (x, y, z) [rad/s]; linear in time since the last call.
        raw_sink : callable, optional
            ``raw_sink(axis, steps)`` receives every integrator step, steps (n, 5): t [s], A [m],
            A' [m/s], B [m], B' [m/s] (the envelope fidelity: its state at the sample times).
        body : BodyInput, optional
            The body rate over the interval as breakpoints (:mod:`.inputs`), instead of linear.
        """
        times, blocks = self.advance_blocks(t_s, omega_body_rad_s, raw_sink, body=body)
        per_ring = [block.ring_samples() for block in blocks]
        return [SensorSample(float(t), [samples[i] for samples in per_ring]) for i, t in enumerate(times)]

    def advance_blocks(self, t_s: float, omega_body_rad_s, raw_sink=None, rate_fn=None, body=None):
        """:meth:`advance_to` returning arrays: (sample times (n,), one :class:`.samples.SampleBlock` per
        ring). ``rate_fn(t) -> (3, len(t))`` [rad/s], vectorised, gives the body rate inside the interval
        (the carrier takes it as linear between its values every millisecond, the envelope at every RK4
        node); ``body`` (a :class:`.inputs.BodyInput` from the current time to ``t_s``) gives it as
        breakpoints, taken exactly by both fidelities. Either must agree with ``omega_body_rad_s`` at
        ``t_s``."""
        omega_end = check_rate(omega_body_rad_s)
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
            bodies = np.asarray(rate_fn(times), dtype=float).reshape(3, -1).T
        rows, traces = bank.advance(t_s, t_start, omega_start, omega_end, times, rate_fn, raw_sink is not None,
                                    body)
        blocks = [self._block(i, rows.ring(i), times, bodies @ bank.designs[i].axis_vector) for i in range(bank.n)]
        if raw_sink is not None:
            for design, steps in zip(bank.designs, traces):
                if len(steps):
                    raw_sink(design.axis, steps)
        self._grid_index += len(times)
        self.t_s, self.omega_rad_s = t_s, omega_end
        return times, blocks

    def _block(self, i: int, rows, times, true_rates):
        bank = self.bank
        return self.readouts[i].block(rows, times, true_rates, bank.stop_reason(i), bank.stop_messages[i],
                                      float(bank.settled_after_s[i]))
