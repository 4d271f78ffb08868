"""The carrier fidelity: every drive cycle resolved by the kernel's ETDRK4 (docs/model.md sections 5-6).

:class:`CarrierBank` keeps, per ring, the exactly propagated matrices of the linearised ring
(:func:`.etd.etd_matrices`) on a grid of rates OMEGA_GRID_RAD_S apart and hands the kernel those that
cover each call's rates; the kernel interpolates them linearly and splits a call where the rate changes
by more than kernel.CHUNK_RATE_CHANGE_RAD_S. A fast spin-up needs many grid rates at once: a call builds
at most MAX_NEW_PROPAGATORS of them, on a coarser grid where the fine one would need more, so that no
call's cost grows with the rate step (the fine grid returns once the rate settles).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import kernel
from . import etd, linear, noise
from .bank import STOPS, RingBank
from .inputs import BodyInput, RateFunction, linear_ramp, sample_adaptive, sample_uniform

OMEGA_GRID_RAD_S = 2.0
"""The exact propagator (which includes the Coriolis coupling) is computed on a grid of rates this far
apart and interpolated linearly to each chunk's mid-interval rate: the interpolation error is second
order in the spacing (measured 2e-11 to 3e-11 of the step matrices; at most 1.4e-7 rad/s on the rate
estimate)."""

MAX_NEW_PROPAGATORS = 6
"""At most this many grid propagators are built per ring and call; beyond, the call uses a grid
2^k times coarser (the same keys, every 2^k-th), whose interpolation is 4^k times less exact during the
transient."""

MATS_CACHE_SIZE = 256

RATE_FN_STEP_S = 1e-3
"""With a rate function (``ringgyro_sim``), the carrier takes the rate as linear between its values this
far apart [s]; one that declares its knots (piecewise linear: a CSV profile) at exactly those."""


class CarrierBank(RingBank):
    """N rings resolved cycle by cycle (fidelity ``carrier``)."""

    fidelity = 'carrier'

    def _init_state(self) -> None:
        spc = self.config.steps_per_cycle
        self.state = kernel.CarrierState(self.n)
        self.state.mingap = np.inf
        self.state.spacing = OMEGA_GRID_RAD_S
        self.boxcar = np.zeros((self.n, spc + 1, 4))
        self._cache = [dict() for _ in range(self.n)]
        self._force = [None] * self.n

    def _seed_state(self, i: int, seed: int, axis: str) -> None:
        self.state.set_rng('rng0', i, noise.kernel_state(seed, axis, noise.STREAM_THERMAL))

    def _configure_stepper(self, i: int, design) -> None:
        h = design.carrier_step_s
        self.state.h[i] = h
        nc = design.config.noise
        self.state.noise_v[i] = noise.carrier_kick_std(design.coeffs, nc.temperature_k, h) if nc.thermal_on else 0.0
        phasor = linear.drive_force_phasor(design.coeffs, design.table) / design.coeffs.m0
        self._force[i] = np.array([0.0, phasor[0], 0.0, phasor[1]], dtype=complex)
        self._cache[i].clear()

    def time_s(self, i: int) -> float:
        return float(self.state.t[i])

    def _set_time(self, i: int, t_s: float) -> None:
        self.state.t[i] = t_s

    def stop_reason(self, i: int):
        return STOPS.get(int(self.state.stop[i]))

    # ---- propagators ----------------------------------------------------------------------------
    def _grid(self, i: int, key: int) -> np.ndarray:
        cache = self._cache[i]
        mats = cache.get(key)
        if mats is None:
            if len(cache) >= MATS_CACHE_SIZE:
                cache.clear()
            design = self.designs[i]
            lin = linear.linear_model(design.coeffs, design.table, key * OMEGA_GRID_RAD_S)
            mats = etd.etd_matrices(lin.state_matrix(), float(self.state.h[i]), design.omega0_rad_s, self._force[i],
                                    design.drive_omega_rad_s, design.sense.closed)
            cache[key] = mats
        return mats

    def _keys(self, i: int, lo: float, hi: float):
        """(first key, count, stride) of the grid rates covering [lo, hi] [rad/s]: stride 1 unless more
        than MAX_NEW_PROPAGATORS of them are not built yet."""
        stride = 1
        while True:
            step = OMEGA_GRID_RAD_S * stride
            first, last = math.floor(lo / step), math.floor(hi / step) + 1
            missing = sum(1 for k in range(first, last + 1) if k * stride not in self._cache[i])
            if missing <= MAX_NEW_PROPAGATORS or last - first <= 1:
                return first, last - first + 1, stride
            stride *= 2

    def _tables(self, index, body: BodyInput):
        """The propagator tables of the rings ``index`` for a call with input ``body``, (len, nkey, MATS_LEN)."""
        chosen = []
        for i in index:
            rates = body.about(self.designs[i].axis_vector)
            omega = float(self.state.omega[i])
            lo = min(omega, float(rates.min())) if len(rates) else omega
            hi = max(omega, float(rates.max())) if len(rates) else omega
            first, count, stride = self._keys(i, lo, hi)
            chosen.append((i, first, count, stride))
        nkey = max(c[2] for c in chosen)
        mats = np.zeros((len(chosen), nkey, kernel.MATS_LEN))
        for j, (i, first, count, stride) in enumerate(chosen):
            for k in range(count):
                mats[j, k] = self._grid(i, (first + k) * stride)
            mats[j, count:] = mats[j, count - 1]
            self.state.key0[i] = first
            self.state.nkey[i] = count
            self.state.spacing[i] = OMEGA_GRID_RAD_S * stride
        return mats

    # ---- stepping --------------------------------------------------------------------------------
    def _input(self, t0_s, omega0_body, t_end_s, omega_end_body, rate_fn) -> BodyInput:
        # from each ring's own time its rate runs from its present one to the first breakpoint
        if rate_fn is None:
            return linear_ramp(t0_s, omega0_body, t_end_s, omega_end_body, include_start=False)
        if isinstance(rate_fn, RateFunction) and rate_fn.knots(t0_s, t_end_s) is not None:
            # piecewise linear (a CSV profile): its own knots are exact, a grid beside them cuts its corners
            return sample_adaptive(rate_fn, t0_s, t_end_s, 0.0).after(t0_s)
        return sample_uniform(rate_fn, t0_s, t_end_s, RATE_FN_STEP_S, include_start=False)

    def _breakpoints(self, t0_s: float, body: BodyInput) -> BodyInput:
        return body.after(t0_s)

    def _step_impl(self, index, t_end_s: float, body: BodyInput, marks, raw: bool):
        rings = list(range(self.n))[index] if isinstance(index, slice) else list(index)
        whole = len(rings) == self.n
        mats = self._tables(rings, body)
        raw_buf = None
        if raw:
            steps = [max(0.0, t_end_s - self.state.t[i]) / self.state.h[i] for i in rings]
            raw_buf = np.empty((len(rings), int(max(steps, default=0.0)) + 2, 5))
        if whole:
            params, state, ctrl, boxcar, el = self.params, self.state, self.ctrl, self.boxcar, self.electrodes
        else:
            params, state, ctrl = self.params.take(rings), self.state.take(rings), self.ctrl.take(rings)
            boxcar, el = np.ascontiguousarray(self.boxcar[rings]), np.ascontiguousarray(self.electrodes[rings])
        rows, raw_n = kernel.carrier_advance(params, el, state, boxcar, ctrl, mats, body.t_s, body.w_rad_s,
                                             t_end_s, marks, raw_buf, body.f_m_s2, self.threads)
        if not whole:
            self.state.put(rings, state)
            self.ctrl.put(rings, ctrl)
            self.boxcar[rings] = boxcar
        traces = None if raw_buf is None else [raw_buf[j, :int(raw_n[j])] for j in range(len(rings))]
        return rows, traces

    def _reset_impl(self, index, omega_body_rad_s, starts) -> None:
        s = self.state
        spc = self.config.steps_per_cycle
        for i, (q_static, phasor) in zip(index, starts):
            wd = self.designs[i].drive_omega_rad_s
            self.boxcar[i] = 0.0
            s.ringpos[i] = 0.0
            s.phase[i] = 0.0
            s.omega[i] = float(self.designs[i].axis_vector @ omega_body_rad_s)
            s.d1[i], s.d2[i] = self.designs[i].translation_at(self.force_m_s2)
            s.stop[i] = 0.0
            s.x0[i] = phasor[0].real + q_static[0]
            s.x1[i] = (1j * wd * phasor[0]).real
            s.x2[i] = phasor[1].real + q_static[1]
            s.x3[i] = (1j * wd * phasor[1]).real
            # one drive cycle of pre-roll fills the demodulator's boxcar, ending at t = 0
            s.t[i] = -spc * s.h[i]
            s.mingap[i] = np.inf
        loops_before = self.ctrl.take(index)
        self._step_impl(index, 0.0, BodyInput.points([0.0], [omega_body_rad_s], [self.force_m_s2]), np.zeros(0),
                        False)
        self.ctrl.put(index, loops_before)     # the pre-roll is not a control interval (nor an update)
        for i in index:
            s.t[i] = 0.0
            s.acc0[i] = s.acc1[i] = s.acc2[i] = s.acc3[i] = 0.0
            s.count[i] = 0.0
            s.mingap[i] = np.inf


@dataclasses.dataclass
class FixedRun:
    """What :func:`run_fixed` returns: the steps (n, 5) (t [s], A, A', B, B'), why it stopped (a
    kernel.STOPS name), the rows of the sample times asked for, and the final state."""

    steps: np.ndarray
    stop: str
    rows: kernel.Rows
    state: kernel.CarrierState


WIDE_SPACING_RAD_S = 1e9
"""A rate grid so wide that every rate of a run falls between its keys -1 and 1 (:func:`run_fixed`)."""


def run_fixed(coeffs, table: np.ndarray, mats: np.ndarray, step_s: float, drive_omega_rad_s: float, x0,
              nsteps: int, omega_rad_s: float = 0.0, omega_dot_rad_s2: float = 0.0, phase_rad: float = 0.0,
              steps_per_cycle: int = 16, marks_s=(), raw: bool = True, translation_m=(0.0, 0.0)) -> FixedRun:
    """One bare ring in the kernel with one fixed propagator (``mats``, :func:`.etd.etd_matrices`):
    no loops, no noise, the rate ``omega + omega_dot t``; for the kernel's tests and the paper's figures.

    Parameters
    ----------
    coeffs : ModalCoefficients
    table : ndarray, shape (ne, len(ELECTRODE_COLUMNS))
    step_s, drive_omega_rad_s : float
        Step [s] and drive frequency [rad/s].
    x0 : array_like, shape (4,)
        (A [m], A' [m/s], B [m], B' [m/s]) at t = 0.
    nsteps : int
    marks_s : array_like
        Sample times [s] at which the demodulator is read (rows).
    translation_m : (float, float)
        A constant translation of the ring (d1, d2) [m] (the kernel's centre offset).
    """
    params = kernel.Params(1)
    for name, value in coeffs.kernel_values().items():
        getattr(params, name)[0] = value
    params.off1[0], params.off2[0] = translation_m
    el = np.ascontiguousarray(np.asarray(table, dtype=float).reshape(1, -1, len(kernel.ELECTRODE_FIELDS)))
    s = kernel.CarrierState(1)
    s.x0, s.x1, s.x2, s.x3 = (float(v) for v in x0)
    s.h = step_s
    s.phase = phase_rad
    s.omega = omega_rad_s
    s.d1, s.d2 = translation_m
    s.mingap = np.inf
    s.key0, s.nkey, s.spacing = -1.0, 3.0, WIDE_SPACING_RAD_S
    ctrl = kernel.new_controller(1, drive_omega_rad_s)
    t_end = nsteps * step_s
    body = BodyInput.points([t_end], [(0.0, 0.0, omega_rad_s + omega_dot_rad_s2 * t_end)])
    raw_buf = np.empty((1, nsteps + 2, 5)) if raw else None
    table3 = np.ascontiguousarray(np.repeat(np.asarray(mats, dtype=float)[None, None, :], 3, axis=1))
    rows, raw_n = kernel.carrier_advance(params, el, s, np.zeros((1, steps_per_cycle + 1, 4)), ctrl, table3,
                                         body.t_s, body.w_rad_s, t_end, marks_s, raw_buf)
    stop = {v: k for k, v in kernel.STOPS.items()}[int(s.stop[0])]
    steps = raw_buf[0, :int(raw_n[0])] if raw else np.zeros((0, 5))
    return FixedRun(steps, stop, rows, s)
