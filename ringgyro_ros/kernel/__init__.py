"""Thin wrapper of the C integration kernel (``_ringkernel``, built by setup.py).

Python owns every buffer: this module allocates them with the right dtype and shape,
checks what callers pass, and hands the C code nothing but contiguous float64 buffers
and scalars. Buffer layouts mirror the enums at the top of ``ringkernel.c``.
"""
from __future__ import annotations

import numpy as np

from . import _ringkernel

NPARAM = _ringkernel.NPARAM
ECOLS = _ringkernel.ECOLS
NIO = _ringkernel.NIO
MATS_LEN = 7 * 16 + 3 * 8 + 2 * 3 * 8
OFF_B = 7 * 16

# envelope model (enum S_*, R_* in ringkernel.c)
ENV_NSTATE = _ringkernel.ENV_NSTATE
ENV_NROW = _ringkernel.ENV_NROW
ENV_K = _ringkernel.ENV_K
"""Quadrature nodes per drive cycle of the envelope model's first-harmonic projection."""
ENV_K_MAX = _ringkernel.ENV_K_MAX
ENV_S_A0, ENV_S_K1OK, ENV_S_ACC, ENV_S_SPAN, ENV_S_GMIN, ENV_S_NOISE, ENV_S_RNG, ENV_S_K = 4, 10, 11, 15, 16, 17, 18, 22
ENV_S_PHASE, ENV_S_OMD = 23, 24
ENV_R_SPAN, ENV_R_GMIN, ENV_R_STATE, ENV_R_PHASE, ENV_R_OUT, ENV_R_OUT_T, ENV_R_LOCK, ENV_R_SAT = (
    4, 5, 6, 12, 13, 17, 18, 19)

# carrier snapshot rows (enum SNAP_* in ringkernel.c)
SNAP_COLS = _ringkernel.SNAP_COLS
SNAP_OUT, SNAP_OUT_T, SNAP_LOCK, SNAP_SAT = 10, 14, 15, 16

# the controller buffer of the closed loops (enum C_* in ringkernel.c; docs/model.md section 11)
_CTRL_NAMES = (
    'DRIVE_ON', 'SENSE_ON', 'TICK_S', 'TICK_STEPS', 'TICK_POS', 'T_NEXT', 'ACC', None, None, None, 'ACC_T',
    'WD', 'WC', 'WRANGE', 'PLL_KP', 'PLL_KI', 'PLL_I', 'FC', 'FS', 'A_SET', 'AGC_KP', 'AGC_KI', 'AGC_I', 'V0',
    'VAC', 'VAC_REF', 'VAC_MAX', 'FTR_KP', 'FTR_KI', 'FTR_I', None, 'R', None, 'U', None, 'KC', 'G1M', 'KF',
    'UMAX', 'DRIVE_MASK', 'FORCER_MASK', 'LOCK_PHASE', 'LOCK_AMP', 'LOCK_HOLD_S', 'LOCK_TIME', 'LOCKED',
    'T_LOCKED', 'PHERR', 'AMPERR', 'SAT', 'OUT', None, None, None, 'OUT_T', 'T_LOST', 'PHERR_F', 'AMPERR_F',
    'NOISE_SD', 'RNG', None, None, None)
CTRL = {name: i for i, name in enumerate(_CTRL_NAMES) if name is not None}
"""Index of each slot of the controller buffer by name (C_<name> in ringkernel.c)."""
NCTRL = _ringkernel.NCTRL
if len(_CTRL_NAMES) != NCTRL or SNAP_COLS != 17 or ENV_NROW != 20 or ENV_NSTATE != 25:
    raise ImportError('ringgyro_ros.kernel: the buffer layouts do not match the compiled _ringkernel; rebuild it')
SAT_AGC, SAT_FORCER, SAT_PLL = 1, 2, 4


def controller(drive_omega_rad_s: float) -> np.ndarray:
    """A controller buffer with every loop off and the drive at ``drive_omega_rad_s`` [rad/s]."""
    ctrl = np.zeros(NCTRL)
    ctrl[CTRL['WD']] = ctrl[CTRL['WC']] = drive_omega_rad_s
    ctrl[CTRL['T_NEXT']] = np.inf
    ctrl[CTRL['T_LOCKED']] = -1.0
    return ctrl

# io slots (enum IO_* in ringkernel.c)
IO_T, IO_H, IO_WD, IO_PHASE, IO_OMEGA, IO_OMEGA_DOT, IO_RINGPOS, IO_MINGAP = range(8)
IO_ACC = 8
IO_COUNT = 12
IO_NOISE_V = 13
IO_RNG = 14

FMT_SIG9, FMT_FIXED9, FMT_NAME = 0.0, 1.0, 2.0
"""Column formats of :func:`format_rows`: 9 significant digits (as %.9g), 9 decimals
(as %.9f), or a name from a table indexed by the value."""

STATUS_OK = 0
STATUS_PULL_IN = 3
STATUS_NONFINITE = 4


class KernelState:
    """The buffers one ring carries between kernel calls.

    Attributes
    ----------
    x : ndarray, shape (4,)
        (A [m], A' [m/s], B [m], B' [m/s]).
    io : ndarray, shape (NIO,)
        Time, step, drive frequency and phase, rate, demodulator accumulators, the
        thermal velocity kick per step (IO_NOISE_V, 0 = off) and the generator's state
        (IO_RNG, 4 uint64 words as float64 bit patterns).
    ring : ndarray, shape (steps_per_cycle + 1, 4)
        One drive cycle of mixed products and, in the last row, their running sum.
    """

    def __init__(self, steps_per_cycle: int):
        if steps_per_cycle < 2:
            msg = f'steps_per_cycle must be >= 2, got {steps_per_cycle}'
            raise ValueError(msg)
        self.x = np.zeros(4)
        self.io = np.zeros(NIO)
        self.ring = np.zeros((steps_per_cycle + 1, 4))
        self.io[IO_MINGAP] = np.inf

    @property
    def steps_per_cycle(self) -> int:
        return self.ring.shape[0] - 1

    def take_accumulated(self):
        """Close the demodulator interval, as a kernel snapshot row does: return the summed
        boxcar products (A cos, A sin, B cos, B sin) as a list, their count and the smallest
        gap since the last call [m], and reset all three."""
        io = self.io
        acc = io[IO_ACC:IO_ACC + 4].tolist()
        count = float(io[IO_COUNT])
        min_gap = float(io[IO_MINGAP])
        io[IO_ACC:IO_ACC + 4] = 0.0
        io[IO_COUNT] = 0.0
        io[IO_MINGAP] = np.inf
        return acc, count, min_gap


def _check(name, arr, shape=None):
    if not isinstance(arr, np.ndarray) or arr.dtype != np.float64 or not arr.flags.c_contiguous:
        msg = f'{name} must be a C-contiguous float64 ndarray'
        raise TypeError(msg)
    if shape is not None and arr.shape != shape:
        msg = f'{name} has shape {arr.shape}, expected {shape}'
        raise ValueError(msg)


def run(state: KernelState, params: np.ndarray, electrodes: np.ndarray, mats: np.ndarray,
        nsteps: int, raw: np.ndarray | None = None):
    """Advance ``state`` by ``nsteps`` ETDRK4 steps in C.

    Parameters
    ----------
    state : KernelState
        Updated in place (x, io time/phase/rate, demodulator buffers).
    params : ndarray, shape (NPARAM,)
        :meth:`ModalCoefficients.as_array`.
    electrodes : ndarray, shape (n_electrodes, ECOLS)
    mats : ndarray, shape (MATS_LEN,)
        :func:`ringgyro_ros.physics.etd.etd_matrices`.
    nsteps : int
    raw : ndarray, shape (>= nsteps, 5), optional
        Receives (t [s], A, A', B, B') after every step.

    Returns
    -------
    status : int
        STATUS_OK, STATUS_PULL_IN or STATUS_NONFINITE (the state is left at the last good step).
    done : int
        Steps completed.
    """
    _check('params', params, (NPARAM,))
    _check('electrodes', electrodes)
    if electrodes.ndim != 2 or electrodes.shape[1] != ECOLS:
        msg = f'electrodes must have shape (n, {ECOLS}), got {electrodes.shape}'
        raise ValueError(msg)
    _check('mats', mats, (MATS_LEN,))
    lmat, force = mats[:16].reshape(4, 4), mats[OFF_B:OFF_B + 8].reshape(4, 2)
    if lmat[0].tolist() != [0.0, 1.0, 0.0, 0.0] or lmat[2].tolist() != [0.0, 0.0, 0.0, 1.0] or force[[0, 2]].any():
        msg = ('mats: rows 0 and 2 of L must be (0, 1, 0, 0) and (0, 0, 0, 1) and the drive force must act on '
               'the velocities only (the kernel relies on it)')
        raise ValueError(msg)
    if raw is not None:
        _check('raw', raw)
        if raw.ndim != 2 or raw.shape[1] != 5 or raw.shape[0] < nsteps:
            msg = f'raw must have shape (>= {nsteps}, 5), got {raw.shape}'
            raise ValueError(msg)
    nsteps = int(nsteps)
    if nsteps < 0:
        msg = f'nsteps must be >= 0, got {nsteps}'
        raise ValueError(msg)
    return _ringkernel.run(state.x, state.io, params, electrodes, mats, state.ring, raw, nsteps)


def run_trusted(state: KernelState, params, electrodes, mats, nsteps: int, raw=None, marks=None, snaps=None,
                ctrl=None):
    """:func:`run` without the Python-side checks, for buffers this package allocated itself
    (the C side still checks every size and dtype). ``marks`` (float64 step counts, increasing,
    within 1..nsteps) make the kernel write a demodulator snapshot per mark into ``snaps``
    (shape (len(marks), SNAP_COLS): the 4 accumulated sums, their count, the state, the smallest
    gap, then the controller's outputs) and reset the accumulators there. ``ctrl`` (a
    :func:`controller` buffer) runs the closed loops and sets the drive frequency."""
    if marks is None or len(marks) == 0:
        return _ringkernel.run(state.x, state.io, params, electrodes, mats, state.ring, raw, nsteps, None, None,
                               ctrl)
    return _ringkernel.run(state.x, state.io, params, electrodes, mats, state.ring, raw, nsteps, marks, snaps, ctrl)


def envelope_state() -> np.ndarray:
    """A fresh envelope state buffer: a (re, im), b (re, im) [m], offsets A0, B0 [m], the
    kernel's cached slope (clear slot ENV_S_K1OK after changing anything else), and the
    demodulator's integral since the last sample (slots ENV_S_ACC..ENV_S_GMIN)."""
    state = np.zeros(ENV_NSTATE)
    state[ENV_S_GMIN] = np.inf
    return state


def envelope_run(state: np.ndarray, params: np.ndarray, electrodes: np.ndarray, drive,
                 t0_s: float, hs: np.ndarray, rates: np.ndarray, marks: np.ndarray, rows: np.ndarray | None = None):
    """Advance the averaged (envelope) model of one ring by ``len(hs)`` RK4 steps in C.

    Parameters
    ----------
    state : ndarray, shape (ENV_NSTATE,)
        :func:`envelope_state`, updated in place.
    params, electrodes : ndarray
        As for :func:`run`.
    drive : float or ndarray, shape (NCTRL,)
        Drive angular frequency w [rad/s] (> 0; the envelopes are relative to the drive phase,
        slot ENV_S_PHASE, which advances by w), or a :func:`controller` buffer that holds it and
        the closed loops (updated in place).
    t0_s : float
        Time at the start [s].
    hs : ndarray, shape (n,)
        Step lengths [s], each > 0.
    rates : ndarray, shape (2 n + 1,)
        Input rate at the start, middle and end of every step [rad/s].
    marks : ndarray, shape (m,)
        Sample times [s], non-decreasing, from ``t0_s`` to the end of the last step.
    rows : ndarray, shape (>= m, ENV_NROW), optional
        Receives per sample: the integral of (Re a, Im a, Re b, Im b) since the previous
        sample [m s], the interval's length [s], its smallest gap [m], and the state at the
        sample time (6; dense output by cubic Hermite interpolation).

    Returns
    -------
    status : int
        STATUS_OK, STATUS_PULL_IN or STATUS_NONFINITE.
    done : int
        Steps completed.
    marks_done : int
        Rows written.
    rows : ndarray
    """
    _check('state', state, (ENV_NSTATE,))
    _check('params', params, (NPARAM,))
    _check('electrodes', electrodes)
    if electrodes.ndim != 2 or electrodes.shape[1] != ECOLS:
        msg = f'electrodes must have shape (n, {ECOLS}), got {electrodes.shape}'
        raise ValueError(msg)
    hs = np.ascontiguousarray(hs, dtype=np.float64)
    rates = np.ascontiguousarray(rates, dtype=np.float64)
    marks = np.ascontiguousarray(marks, dtype=np.float64)
    if hs.ndim != 1 or rates.shape != (2 * hs.shape[0] + 1,):
        msg = f'rates must have shape ({2 * hs.shape[0] + 1},) for {hs.shape[0]} steps, got {rates.shape}'
        raise ValueError(msg)
    if rows is None:
        rows = np.empty((marks.shape[0], ENV_NROW))
    else:
        _check('rows', rows)
        if rows.ndim != 2 or rows.shape[1] != ENV_NROW or rows.shape[0] < marks.shape[0]:
            msg = f'rows must have shape (>= {marks.shape[0]}, {ENV_NROW}), got {rows.shape}'
            raise ValueError(msg)
    ctrl = drive if isinstance(drive, np.ndarray) else controller(float(drive))
    _check('ctrl', ctrl, (NCTRL,))
    status, done, marks_done = _ringkernel.envelope_run(state, params, electrodes, ctrl, float(t0_s), hs, rates,
                                                        marks, rows)
    return status, done, marks_done, rows


def format_rows(values, formats, names=()) -> bytes:
    """CSV text of ``values`` (n, m), one line per row, in C (about 60 ns per value).

    ``formats`` (m,) gives each column's format (``FMT_*``); ``names`` (tuple of str) the
    table of ``FMT_NAME`` columns (an index outside it is written as ``?``).
    """
    values = np.ascontiguousarray(values, dtype=np.float64)
    formats = np.ascontiguousarray(formats, dtype=np.float64)
    if values.ndim != 2 or formats.shape != (values.shape[1],):
        msg = f'formats must have one entry per column of values {values.shape}, got {formats.shape}'
        raise ValueError(msg)
    return _ringkernel.format_rows(values, formats, tuple(names))
