"""The envelope fidelity: the cycle-averaged amplitude equations (docs/model.md section 8).

The drive cycle is averaged out: the kernel steps the complex envelopes a, b of A and B
(A = A0 + Re(a e^{i phi})) with steps of milliseconds instead of a fraction of a microsecond, every
force of the carrier model projected on the first harmonic by quadrature; samples inside a step come
from its cubic Hermite interpolant (kernel/rg_envelope.c; the affine fast path kernel/rg_affine.c).
:class:`EnvelopeBank` sets the rings up and turns rate functions into breakpoints the kernel evaluates at
every RK4 node.
"""
from __future__ import annotations

import numpy as np

from .. import kernel
from . import controller, linear, noise
from .bank import STOPS, RingBank
from .inputs import BodyInput, linear_ramp, sample_adaptive

INPUT_TOLERANCE_RAD_S = 1e-7
"""A rate function is sampled to breakpoints whose linear interpolation is within this of it [rad/s]
(:func:`.inputs.sample_adaptive`): the envelope sees it at every RK4 node as if it were the function."""


class EnvelopeBank(RingBank):
    """N rings as slowly varying envelopes (fidelity ``envelope``)."""

    fidelity = 'envelope'

    def _init_state(self) -> None:
        self.state = kernel.EnvelopeState(self.n)
        self.state.gmin = np.inf
        self.state.fast = 2.0        # the affine model, composed between samples (docs/model.md section 8)
        self.cache = np.zeros((self.n, kernel.ENVELOPE_CACHE_LEN))
        self.counts = np.zeros((self.n, 4))
        """The last call's steps (a composed span one), intervals on the fast path, anchors and linearisations per
        ring (docs/performance.md)."""

    def set_spans(self, on: bool) -> None:
        fast = self.state.fast            # (a ring held on RK4, fast 0, stays there)
        fast[fast >= 1.0] = 2.0 if on else 1.0

    def _seed_state(self, i: int, seed: int, axis: str) -> None:
        self.state.set_rng('rng0', i, noise.kernel_state(seed, axis, noise.STREAM_THERMAL))

    def _configure_stepper(self, i: int, design) -> None:
        """Electrode voltages and drive frequency (the motion goes on: the drive phase continues from where
        it is and the envelopes are relative to it)."""
        s = self.state
        s.k1ok[i] = 0.0
        self.cache[i] = 0.0          # the fast path linearises afresh
        nc = design.config.noise
        coeffs, w = design.coeffs, design.drive_omega_rad_s
        s.noise[i] = noise.envelope_density(coeffs, nc.temperature_k, w) if nc.thermal_on else 0.0
        lin = linear.linear_model(coeffs, design.table, 0.0)
        detuning = float(np.abs(np.sqrt(np.abs(np.diag(lin.stiffness)) / coeffs.m0) - w).max())
        s.rate_floor[i] = coeffs.decay_rate_per_s + detuning
        s.coriolis[i] = coeffs.coriolis_ratio
        s.duffing[i] = 0.375 * abs(coeffs.k3) / (coeffs.m0 * w)

    def time_s(self, i: int) -> float:
        return float(self.state.t[i])

    def _set_time(self, i: int, t_s: float) -> None:
        self.state.t[i] = t_s
        controller.schedule(self.ctrl, i, t_s)

    def stop_reason(self, i: int):
        return STOPS.get(int(self.state.stop[i]))

    def _input(self, t0_s, omega0_body, t_end_s, omega_end_body, rate_fn) -> BodyInput:
        if rate_fn is None:
            return linear_ramp(t0_s, omega0_body, t_end_s, omega_end_body, include_start=True)
        return sample_adaptive(rate_fn, t0_s, t_end_s, INPUT_TOLERANCE_RAD_S)

    def _step_impl(self, index, t_end_s: float, body: BodyInput, marks, raw: bool):
        assert index == slice(None), 'the envelope steps every ring of the bank'  # noqa: S101 - internal
        rows = kernel.envelope_advance(self.params, self.electrodes, self.state, self.ctrl, self.cache, body.t_s,
                                       body.w_rad_s, t_end_s, marks, self.counts, self.threads, body.f_m_s2)
        traces = None
        if raw:
            # the step ends are not kept: the state at the sample times instead (reconstructed coordinates)
            before = rows.before_stop != 0.0
            C = kernel.ROW_COLUMN
            cols = [C['x0'], C['x1'], C['x2'], C['x3']]
            traces = [np.column_stack([marks[before[i]], rows.ring(i)[before[i]][:, cols]]) for i in range(self.n)]
        return rows, traces

    def _reset_impl(self, index, omega_body_rad_s, starts) -> None:
        s = self.state
        for i, (q_static, phasor) in zip(index, starts):
            s.ar[i], s.ai[i], s.br[i], s.bi[i] = phasor[0].real, phasor[0].imag, phasor[1].real, phasor[1].imag
            s.a0[i], s.b0[i] = q_static
            for name in ('k1_0', 'k1_1', 'k1_2', 'k1_3', 'k1ok', 'acc0', 'acc1', 'acc2', 'acc3', 'span', 'nodes',
                         'phase', 'omd', 't', 'stop', 't_stop', 'span_wait', 'span_backoff'):
                getattr(s, name)[i] = 0.0
            s.gmin[i] = np.inf
            s.omega[i] = float(self.designs[i].axis_vector @ omega_body_rad_s)
            s.d1[i], s.d2[i] = self.designs[i].translation_at(self.force_m_s2)
            self.cache[i] = 0.0
            controller.schedule(self.ctrl, i, 0.0)


def run_fixed(coeffs, table: np.ndarray, drive_omega_rad_s: float, envelope0, t_end_s: float, marks_s,
              max_step_s: float, omega_rad_s: float = 0.0) -> tuple[kernel.Rows, kernel.EnvelopeState]:
    """One bare ring's envelope in the kernel (no loops, no noise) from ``envelope0`` = (Re a, Im a, Re b,
    Im b, A0, B0) [m] to ``t_end_s`` at a constant rate, with steps of at most ``max_step_s`` [s]; for the
    kernel's tests. Returns (rows at ``marks_s``, final state)."""
    params = kernel.Params(1)
    for name, value in coeffs.kernel_values().items():
        getattr(params, name)[0] = value
    el = np.ascontiguousarray(np.asarray(table, dtype=float).reshape(1, -1, len(kernel.ELECTRODE_FIELDS)))
    s = kernel.EnvelopeState(1)
    s.ar, s.ai, s.br, s.bi, s.a0, s.b0 = (float(v) for v in envelope0)
    s.gmin = np.inf
    s.omega = omega_rad_s
    s.rate_floor = 0.3 / max_step_s           # the step rule: 0.3 rad over the fastest rate
    ctrl = kernel.new_controller(1, drive_omega_rad_s)
    body = BodyInput.points([0.0, t_end_s], [(0.0, 0.0, omega_rad_s)] * 2)
    rows = kernel.envelope_advance(params, el, s, ctrl, np.zeros((1, kernel.ENVELOPE_CACHE_LEN)), body.t_s,
                                   body.w_rad_s, t_end_s, marks_s)
    return rows, s
