"""The triad: one to three rings on body axes, sampled together at the output rate.

:class:`GyroSensor` is the incremental stepper every front end uses (the offline simulator, the node,
the bag converter)::

    sensor = GyroSensor(config)
    samples = sensor.advance_to(t_s, omega_body_rad_s)   # -> list[SensorSample]

Between calls the body rate is linear from the previous value to the new one (so the angular
acceleration is the slope), or follows a rate function (:meth:`GyroSensor.advance_blocks`); every
output sample that falls due in the interval is returned. Time is seconds since the sensor's start
(callers with an absolute clock subtract their epoch, which keeps full float64 resolution).

The rings are a :class:`.batch.RingBatch` of one configuration and seed: one bank of the configured
fidelity (:mod:`.carrier`, :mod:`.envelope`), each ring with its design (:mod:`.design`) and readout
(:mod:`.readout`). :meth:`GyroSensor.status` is the view of their loops and faults that front ends
report; drive and output-rate changes are the triad's own.

The triad has one clock (:class:`.timing.SensorClock`, parameters ``timing.*``, docs/timing.md): the
rings are sampled at its true instants (the rate f (1 + epsilon)), each sample is stamped by it, and
the samples it loses are not returned. So the times a front end gets are the stamps (``header.stamp``,
the CSV's ``t_s``) and each block's ``t_s`` the true sampling instants (the output field
``sample_time_s``). All ``timing.*`` 0: the stamps are the instants, nothing is lost.
"""
from __future__ import annotations

import dataclasses

from . import noise
from .batch import BANKS, RingBatch, check_rate
from .design import design_ring
from .frozen import frozen
from .samples import SensorSample, Status
from .settings import SensorConfig
from .timing import SensorClock, timing_stream

__all__ = ['BANKS', 'GyroSensor', 'RingStatus', 'check_rate']


@frozen
class RingStatus:
    """What a front end reports of one ring between samples (the node's diagnostics)."""

    axis: str
    drive_mode: str
    sense_mode: str
    drive_locked: bool
    time_to_lock_s: float      # how long the last acquisition took [s]; nan while acquiring; 0 open loop
    stopped: Status | None     # PULL_IN or NONFINITE once the ring stopped
    settled_after_s: float     # transients are over after this time [s since start]


class GyroSensor(RingBatch):
    """One to three rings on body axes, sampled together at the output rate.

    Parameters
    ----------
    config : SensorConfig
        Validated on construction (ConfigError on a bad or unsafe configuration).
    omega_initial_rad_s : array_like, shape (3,)
        Body rate at t = 0 (x, y, z) [rad/s].
    """

    def __init__(self, config: SensorConfig, omega_initial_rad_s=(0.0, 0.0, 0.0)):
        self.seed = noise.resolve_seed(config.noise.seed)
        """The noise seed in use (``noise.seed``, or the one drawn for 0): reproduces this run."""
        config.validate()
        super().__init__([config.for_axis(axis) for axis in config.axes], list(config.axes),
                         [self.seed] * len(config.axes), omega_initial_rad_s)
        self.config = config
        self.clock = SensorClock(config.timing, config.output_rate_hz,
                                 timing_stream(self.seed) if config.timing.draws else None)
        """The sensor's clock (:mod:`.timing`): true instants, stamps, losses (``clock.dropped``)."""

    @property
    def sample_rate_hz(self) -> float:
        """The true sampling rate f (1 + epsilon) [Hz] of the sensor's clock (f at epsilon 0)."""
        return self.clock.sample_rate_hz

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

    def set_output_rate(self, output_rate_hz: float) -> None:
        """Change the output data rate [Hz]; the new grid starts at the current time, so the next sample
        closes the interval since the last one (nothing is emitted late)."""
        new = dataclasses.replace(self.config, output_rate_hz=output_rate_hz)
        new.validate()
        self.clock.retime(output_rate_hz, self.t_s)
        self._grid_t0_s = self.t_s
        self._grid_index = 0
        self._adopt(new)
        for readout in self.readouts:
            readout.configure_output(output_rate_hz)

    def _adopt(self, config: SensorConfig) -> None:
        self.config = config
        self.bank.config = config.for_axis(config.axes[0])
        self.configs = [config.for_axis(axis) for axis in config.axes]
        for i, design in enumerate(self.bank.designs):
            design.config = self.config_at(self.configs[i], self._design_k[i], self._design_cond[i])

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
        die_k = [d.die_k for d in self.dies]   # every ring's, at its die's temperature, before any changes
        designs = [design_ring(self.config_at(new.for_axis(axis), t, c), axis)
                   for axis, t, c in zip(new.axes, die_k, self.conditions)]
        self._design_k = die_k
        self._design_cond = [dict(c) for c in self.conditions]
        self._adopt(new)
        bank = self.bank
        for i, design in enumerate(designs):
            bank.configure_drive(i, design)
            self.readouts[i].design = design
            t_now = bank.time_s(i)
            if bank.stop_reason(i) is not None:
                bank.restart_at(i, t_now, self.omega_rad_s)
                self.readouts[i].restart(t_now)
            else:
                bank.settled_after_s[i] = t_now + design.settle_time_s
        self.designs = bank.designs

    def advance_blocks(self, t_s: float, omega_body_rad_s, raw_sink=None, rate_fn=None, body=None,
                       force_m_s2=None, temperature_k=None):
        """Integrate every ring to ``t_s`` [s since start] (:meth:`.batch.RingBatch.advance_blocks`, the
        arguments alike) and return (the stamps (n,) [s on the same origin], one
        :class:`.samples.SampleBlock` per ring) of the samples that fell due and were not lost; each
        block's ``t_s`` holds their true sampling instants."""
        _, blocks = super().advance_blocks(t_s, omega_body_rad_s, raw_sink, rate_fn, body, force_m_s2, temperature_k)
        taken = self.clock.until(t_s)          # the same grid as the rings': its instants are theirs
        if taken.kept.all():
            return taken.stamp_s, blocks
        return taken.stamp_s[taken.kept], [block.take(taken.kept) for block in blocks]

    def advance_to(self, t_s: float, omega_body_rad_s, raw_sink=None, body=None,
                   force_m_s2=None, temperature_k=None) -> list[SensorSample]:
        """Integrate every ring to ``t_s`` and return the samples that fell due (and were not lost),
        each at its stamp (:meth:`advance_blocks`).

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
        force_m_s2 : array_like, shape (3,), optional
            Specific force at ``t_s`` [m/s^2] (sensor frame: what an accelerometer reads; (0, 0, +g) at rest),
            linear since the last call; None: held (gravity until one is given).
        temperature_k : float, optional
            Ambient temperature at ``t_s`` [K], linear since the last call; None: held (``temperature.k``
            until one is given). The die follows it with its time constant.
        """
        times, blocks = self.advance_blocks(t_s, omega_body_rad_s, raw_sink, body=body, force_m_s2=force_m_s2,
                                            temperature_k=temperature_k)
        return sensor_samples(times, blocks)


def sensor_samples(times, blocks) -> list[SensorSample]:
    """The samples of :meth:`GyroSensor.advance_blocks` (stamps ``times`` (n,) [s], a block per ring) as
    :class:`SensorSample` objects."""
    per_ring = [block.ring_samples() for block in blocks]
    return [SensorSample(float(t), [samples[i] for samples in per_ring]) for i, t in enumerate(times)]
