"""The stepper base: a bank of N rings of one fidelity, advanced together by one kernel call.

In the spirit of scipy's ``integrate/_ivp`` (an ``OdeSolver`` whose ``step`` calls ``_step_impl``):
:meth:`RingBank.advance` prepares the input and the sample times, calls the fidelity's
:meth:`_step_impl` (one C call for all rings, :mod:`ringgyro_ros.kernel`) and returns the demodulated
rows as their own type (:class:`ringgyro_ros.kernel.Rows`). Subclasses: :class:`.carrier.CarrierBank`
(every drive cycle) and :class:`.envelope.EnvelopeBank` (cycle-averaged).

Each ring has its own design (:class:`.design.RingDesign`): coefficients, electrodes, drive point,
loops and noise streams; the buffers hold them as structs of arrays, one column per ring. What the
rings share is the time they are advanced to and the body-rate input (each senses its own axis of it).
"""
from __future__ import annotations

import numpy as np

from .. import kernel
from . import controller, linear
from .inputs import BodyInput
from .model import COL
from .quantities import STANDARD_GRAVITY_M_S2
from .samples import Status

STOPS = {kernel.STOPS['pull_in']: Status.PULL_IN, kernel.STOPS['nonfinite']: Status.NONFINITE}
"""The kernel's stop reasons as sample statuses."""


class RingBank:
    """N rings of one fidelity (module docstring).

    Parameters
    ----------
    config : SensorConfig
        What the rings share: the fidelity and its steps per cycle (each ring's own settings are its
        design's configuration).
    designs : list of RingDesign
        One per ring.
    omega_body_rad_s : array_like, shape (3,)
        Body rate at t = 0 [rad/s]; every ring starts on its steady orbit at its axis' share.
    seeds : list of int
        Each ring's noise seed; each of its sources draws its own stream of it and its axis.
    """

    fidelity = ''
    last_input = None
    threads = 1
    """Threads the rings of one kernel call are shared among (results do not depend on it)."""

    def __init__(self, config, designs, omega_body_rad_s, seeds, force_m_s2=None):
        self.force_m_s2 = (np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2]) if force_m_s2 is None
                           else np.asarray(force_m_s2, dtype=float).copy())
        self.config = config
        self.designs = list(designs)
        self.seeds = [int(s) for s in seeds]
        n = len(self.designs)
        self.n = n
        ne = max(len(d.table) for d in self.designs)
        self.params = kernel.Params(n)
        self.electrodes = np.zeros((n, ne, len(kernel.ELECTRODE_FIELDS)))
        self.electrodes[:, :, COL['gap']] = np.inf      # padding rows: no force, never closing
        self.ctrl = kernel.new_controller(n, [d.drive_omega_rad_s for d in self.designs])
        self.settled_after_s = np.zeros(n)
        self.stop_messages = [''] * n
        self._init_state()
        for i, design in enumerate(self.designs):
            controller.seed(self.ctrl, i, self.seeds[i], design.axis)
            self._seed_state(i, self.seeds[i], design.axis)
            self._load_design(i, design, restart=True)
        self.reset(range(n), omega_body_rad_s)

    # ---- what a fidelity provides ------------------------------------------------------------
    def _init_state(self) -> None:
        """Allocate the fidelity's state buffers."""
        raise NotImplementedError

    def _seed_state(self, i: int, seed: int, axis: str) -> None:
        """Ring ``i``'s thermomechanical noise stream."""
        raise NotImplementedError

    def _configure_stepper(self, i: int, design) -> None:
        """The fidelity's part of loading a design (step, noise scale, propagators, ...)."""
        raise NotImplementedError

    def set_spans(self, on: bool) -> None:
        """Whether the stepper may compose the control intervals between two samples into one step (the
        envelope's spans, docs/model.md section 8; on by default). Off, every interval is its own step and
        draws its own noise, so that runs of one seed at different inputs share their noise interval by
        interval (where spans are taken depends on the input). A fidelity without spans ignores it."""

    def _input(self, t0_s, omega0_body, t_end_s, omega_end_body, rate_fn) -> BodyInput:
        """The body-rate input of one call, as this fidelity samples it."""
        raise NotImplementedError

    def sampled_input(self, t0_s, omega0_body, t_end_s, omega_end_body, rate_fn) -> BodyInput:
        """The input of a call from ``t0_s`` to ``t_end_s`` as this fidelity samples it: ``rate_fn`` (a
        :class:`.inputs.RateFunction` or a callable of 3 to 7 rows), or the rate linear between the ends."""
        return self._input(t0_s, np.asarray(omega0_body, float), t_end_s, np.asarray(omega_end_body, float), rate_fn)

    def _breakpoints(self, t0_s: float, body: BodyInput) -> BodyInput:
        """Given breakpoints as this fidelity takes them (the carrier: those after t0)."""
        return body

    def _step_impl(self, index, t_end_s: float, body: BodyInput, marks, raw: bool):
        """Advance the rings ``index`` to ``t_end_s``: (kernel.Rows, raw steps per ring or None)."""
        raise NotImplementedError

    def _reset_impl(self, index, omega_body_rad_s, starts) -> None:
        """Put the rings ``index`` on their start orbits ``starts`` [(q_static, phasor)] at t = 0."""
        raise NotImplementedError

    def time_s(self, i: int) -> float:
        raise NotImplementedError

    def _set_time(self, i: int, t_s: float) -> None:
        raise NotImplementedError

    def stop_reason(self, i: int) -> Status | None:
        raise NotImplementedError

    # ---- the stepper ---------------------------------------------------------------------------
    def advance(self, t_end_s: float, t0_s: float, omega0_body, omega_end_body, marks, rate_fn=None,
                raw: bool = False, body: BodyInput | None = None, force_end_m_s2=None, vibration=None):
        """Advance every ring to ``t_end_s`` and demodulate at the sample times ``marks`` (k,) [s].

        The body rate is ``body`` (breakpoints from ``t0_s`` to ``t_end_s``) where given, else
        ``rate_fn(t) -> (3, len(t))`` [rad/s] where given, else linear from ``omega0_body`` at ``t0_s``
        (the previous call's end) to ``omega_end_body``. The specific force is the input's where it has one,
        else linear from :attr:`force_m_s2` to ``force_end_m_s2`` (None: held); ``vibration`` (a
        :class:`.vibration.Vibration`) is added to it. Returns (Rows, raw) with raw a list of (steps, 5)
        arrays (t, A, A', B, B') per ring, or None; the input taken, as :attr:`last_input`.
        """
        if body is not None:
            body = self._breakpoints(t0_s, body)
        else:
            body = self._input(t0_s, np.asarray(omega0_body, float), t_end_s, np.asarray(omega_end_body, float),
                               rate_fn)
        f_end = self.force_m_s2 if force_end_m_s2 is None else np.asarray(force_end_m_s2, dtype=float)
        body = body.with_force(self.force_m_s2, f_end, t0_s, t_end_s)
        if vibration is not None:
            body = vibration.added(body, t0_s, t_end_s)
        self.last_input = body
        rows, raw_steps = self._step_impl(slice(None), t_end_s, body, np.asarray(marks, dtype=float), raw)
        if len(body.t_s):
            self.force_m_s2 = body.force_at([t_end_s])[0]
        for i in range(self.n):
            self._note_stop(i)
        return rows, raw_steps

    def _note_stop(self, i: int) -> None:
        stop = self.stop_reason(i)
        if stop is None or self.stop_messages[i]:
            return
        axis, t = self.designs[i].axis, self.time_s(i)
        if stop == Status.PULL_IN:
            self.stop_messages[i] = (f'{axis} ring: an electrode gap fell below '
                                     f'{self.designs[i].electrode_config.min_gap_fraction:g} of nominal '
                                     f'at t = {t:.6f} s (pull-in); ring stopped')
        else:
            self.stop_messages[i] = f'{axis} ring: non-finite state at t = {t:.6f} s; ring stopped'

    # ---- designs, starts and restarts ------------------------------------------------------------
    def _load_design(self, i: int, design, restart: bool) -> None:
        """Ring ``i`` runs ``design``: coefficients, electrodes, controller; ``restart``: its loops start
        afresh (else they carry on, rebased: a drive change while running)."""
        self.designs[i] = design
        for name, value in design.kernel_values.items():
            getattr(self.params, name)[i] = value
        self.electrodes[i, :] = 0.0
        self.electrodes[i, :, COL['gap']] = np.inf
        self.electrodes[i, :len(design.table)] = design.table
        controller.configure(self.ctrl, i, design, self.config.steps_per_cycle)
        if not restart:
            design.drive.rebase(self.ctrl, i, design)
        self._configure_stepper(i, design)

    def start_orbit(self, i: int, omega_rad_s: float):
        """Ring ``i``'s start: (static offset (2,) [m], phasors (a, b) [m], settled after [s]), with its
        loops started for it (force-to-rebalance's start includes the forcer's steady force)."""
        design = self.designs[i]
        _, phasor, _ = self._steady(design, omega_rad_s, design.table)
        controller.start(self.ctrl, i, design, omega_rad_s, phasor[0], design.config.start_steady_state)
        q_static, phasor, settle = self._steady(
            design, omega_rad_s, design.sense.table_with_outputs(design.table, self.ctrl, i))
        return q_static, design.sense.start_phasor(phasor, design), settle

    def _steady(self, design, omega_rad_s: float, table):
        if design.config.start_steady_state:
            coeffs = design.coeffs
            q_static, phasor = linear.steady_state(coeffs, table, omega_rad_s, design.drive_omega_rad_s, design.point)
            # the harmonic-balance start is close only while the amplitude-dependent (Duffing) frequency
            # shift is small against the half-power bandwidth
            shift = 0.375 * coeffs.k3 * float(np.sum(np.abs(phasor) ** 2)) / coeffs.k
            return q_static, phasor, design.settle_time_s if shift > design.zeta_eff else 0.0
        return np.zeros(2), np.zeros(2, dtype=complex), design.settle_time_s

    def reset(self, index, omega_body_rad_s) -> None:
        """Restart the rings ``index`` at t = 0 on their steady orbits (or at rest) at the body rate."""
        index = list(index)
        omega = np.asarray(omega_body_rad_s, dtype=float)
        starts = []
        for i in index:
            q_static, phasor, settle = self.start_orbit(i, float(self.designs[i].axis_vector @ omega))
            self.settled_after_s[i] = settle
            self.stop_messages[i] = ''
            starts.append((q_static, phasor))
        self._reset_impl(index, omega, starts)

    def restart_at(self, i: int, t_s: float, omega_body_rad_s) -> None:
        """Restart ring ``i`` (stopped, or after a drive change) on its steady orbit at time ``t_s`` [s]."""
        self.reset([i], omega_body_rad_s)
        self._set_time(i, t_s)
        controller.restart_clock(self.ctrl, i, t_s)
        self.settled_after_s[i] += t_s

    def configure_drive(self, i: int, design) -> None:
        """Ring ``i`` moves to a new drive (``design``) while running: the loops carry on, rebased."""
        self._load_design(i, design, restart=False)

    def lock_status(self, i: int) -> tuple:
        """(locked, time to lock [s], nan while acquiring) of ring ``i``'s drive loop."""
        return self.designs[i].drive.lock_status(self.ctrl, i)

