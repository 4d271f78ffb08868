"""Thin wrapper of the C kernel (``_ringkernel``, built by setup.py from the files beside this one).

Python owns every buffer: this module allocates them with the right dtype and shape, checks what
callers pass once, and hands the C code nothing but contiguous float64 buffers and scalars. Every
layout comes from the kernel itself (``rg_fields.h``, exported by name): a struct of N rings is a
:class:`Fields` owner over a ``(nfields, N)`` array whose rows are named like the C struct's fields
(``ctrl.wd`` is the drive frequency of every ring, ``ctrl.wd[i]`` ring i's). No offset is written here.

- :class:`Params` (``rg_params``): a ring's modal coefficients and input axis.
- :class:`Controller` (``rg_ctrl``): the closed loops (docs/model.md section 11).
- :class:`CarrierState` (``rg_carrier``), :class:`EnvelopeState` (``rg_envelope``): the steppers' states.
- :class:`Rows` (``rg_row``): what both steppers write per output sample, (N, nmarks) per field.
- :func:`carrier_advance`, :func:`envelope_advance`: N rings to a common time in one call.
"""
from __future__ import annotations

import numpy as np

from . import _ringkernel

DRIVE_MODES = dict(_ringkernel.DRIVE_MODES)
"""Drive mode name -> the kernel's enum value (rg_drive_mode)."""
SENSE_MODES = dict(_ringkernel.SENSE_MODES)
"""Sense mode name -> the kernel's enum value (rg_sense_mode)."""
STOPS = dict(_ringkernel.STOPS)
"""Why a ring stopped (rg_stop): running, pull_in, nonfinite."""
SAT_BITS = dict(_ringkernel.SAT_BITS)
"""The controller's saturation bits: agc, forcer, pll."""
MATS = dict(_ringkernel.MATS)
"""Offsets of the carrier's propagator blocks in one rate's matrix buffer, and its ``length``."""
MATS_LEN = MATS['length']
ENVELOPE_CACHE_LEN = _ringkernel.ENVELOPE_CACHE_LEN
"""Doubles per ring of the envelope's fast-path cache (rg_envlin in rg_steppers.h; opaque here, zeros:
none yet)."""
MAX_THREADS = _ringkernel.MAX_THREADS
"""Most threads one stepper call may share its rings among (kernel/rg_pool.h)."""
CHUNK_RATE_CHANGE_RAD_S = _ringkernel.CHUNK_RATE_CHANGE_RAD_S
"""Largest change of the input rate within one carrier propagator [rad/s] (docs/model.md section 6)."""

FMT_SIG9, FMT_FIXED9, FMT_NAME = 0.0, 1.0, 2.0
"""Column formats of :func:`format_rows`: 9 significant digits (as %.9g), 9 decimals (as %.9f), or a
name from a table indexed by the value."""


class Fields:
    """Named rows of a struct-of-arrays buffer ``data`` of shape (nfields, n): ``obj.<field>`` is the
    (n,) view of that field over the rings. Subclasses are made by :func:`_layout` from the kernel's
    name tables."""

    NAMES: tuple = ()
    INDEX: dict = {}

    def __init__(self, n: int = 1, data: np.ndarray | None = None):
        if data is None:
            data = np.zeros((len(self.NAMES), int(n)))
        if data.dtype != np.float64 or data.ndim != 2 or data.shape[0] != len(self.NAMES) or \
                not data.flags.c_contiguous:
            msg = f'{type(self).__name__} needs a C-contiguous float64 array ({len(self.NAMES)}, n), got {data.shape}'
            raise ValueError(msg)
        self.data = data

    @property
    def n(self) -> int:
        return self.data.shape[1]

    def column(self, i: int) -> dict:
        """Ring ``i``'s fields as a dict (name -> float)."""
        return dict(zip(self.NAMES, self.data[:, i].tolist()))

    def set_rng(self, first: str, i: int, words: np.ndarray) -> None:
        """Ring ``i``'s xoshiro256** state: four uint64 words (as float64 bit patterns) from field ``first``."""
        k = self.INDEX[first]
        self.data[k:k + 4, i] = words

    def take(self, index) -> Fields:
        """The rings ``index`` (a list or slice) as a new owner (a copy)."""
        return type(self)(data=np.ascontiguousarray(self.data[:, index]))

    def put(self, index, other: Fields) -> None:
        """Write ``other``'s rings back into the rings ``index``."""
        self.data[:, index] = other.data


def _layout(cls_name: str, table, doc: str):
    names = tuple(name for name, _ in table)
    attrs = {'NAMES': names, 'INDEX': {name: i for i, name in enumerate(names)}, '__doc__': doc}
    for i, (name, text) in enumerate(table):
        def get(self, i=i):
            return self.data[i]

        def set_(self, value, i=i):
            self.data[i] = value

        attrs[name] = property(get, set_, doc=text or None)
    return type(cls_name, (Fields,), attrs)


Params = _layout('Params', _ringkernel.PARAM_FIELDS, 'Modal coefficients and input axis per ring (rg_params).')
Controller = _layout('Controller', _ringkernel.CTRL_FIELDS, 'The closed loops of each ring (rg_ctrl).')
CarrierState = _layout('CarrierState', _ringkernel.CARRIER_FIELDS, 'The carrier stepper per ring (rg_carrier).')
EnvelopeState = _layout('EnvelopeState', _ringkernel.ENVELOPE_FIELDS,
                        'The envelope stepper per ring (rg_envelope).')
ELECTRODE_FIELDS = tuple(name for name, _ in _ringkernel.ELECTRODE_FIELDS)
"""The columns of an electrode table (rg_electrode), in order."""
ROW_FIELDS = tuple(name for name, _ in _ringkernel.ROW_FIELDS)
ROW_COLUMN = {name: i for i, name in enumerate(ROW_FIELDS)}


class Rows:
    """What the steppers wrote per output sample: ``rows.<field>`` is an (N, nmarks) array
    (rg_row; units in :data:`ROW_FIELDS`' C descriptions)."""

    def __init__(self, n: int, nmarks: int):
        self.data = np.zeros((int(n), int(nmarks), len(ROW_FIELDS)))

    def __getattr__(self, name):
        try:
            return self.data[:, :, ROW_COLUMN[name]]
        except KeyError:
            raise AttributeError(name) from None

    def ring(self, i: int) -> np.ndarray:
        """Ring ``i``'s rows, (nmarks, NROW)."""
        return self.data[i]


def new_controller(n: int, drive_omega_rad_s) -> Controller:
    """Controllers with every loop open (modes open_loop) and the drive at ``drive_omega_rad_s`` [rad/s]."""
    c = Controller(n)
    c.wd = c.wc = drive_omega_rad_s
    c.t_next = np.inf
    c.t_locked = -1.0
    c.locked = 1.0
    c.kf = 1.0
    return c


def _check(name, arr, shape):
    if not isinstance(arr, np.ndarray) or arr.dtype != np.float64 or not arr.flags.c_contiguous:
        msg = f'{name} must be a C-contiguous float64 ndarray'
        raise TypeError(msg)
    if arr.shape != shape:
        msg = f'{name} has shape {arr.shape}, expected {shape}'
        raise ValueError(msg)


def _input(input_t, input_w, input_f=None):
    t = np.ascontiguousarray(input_t, dtype=np.float64)
    w = np.ascontiguousarray(input_w, dtype=np.float64)
    if t.ndim != 1 or w.shape != (t.shape[0], 3):
        msg = f'input_w must have shape ({t.shape[0]}, 3) for {t.shape[0]} breakpoints, got {w.shape}'
        raise ValueError(msg)
    f = None
    if input_f is not None:
        f = np.ascontiguousarray(input_f, dtype=np.float64)
        if f.shape != (t.shape[0], 3):
            msg = f'input_f must have shape ({t.shape[0]}, 3) for {t.shape[0]} breakpoints, got {f.shape}'
            raise ValueError(msg)
    return t, w, f


def _check_rings(params, electrodes, state, ctrl) -> int:
    """The number of rings N of a stepper call, once the electrodes, state and controller all hold N."""
    n = params.n
    check_electrodes(electrodes, n)
    for name, owner in (('state', state), ('ctrl', ctrl)):
        if owner.n != n:
            msg = f'{name} holds {owner.n} rings, params {n}'
            raise ValueError(msg)
    return n


def _check_threads(threads) -> None:
    if not (isinstance(threads, int) and 1 <= threads <= MAX_THREADS):
        msg = f'threads must be an integer from 1 to {MAX_THREADS}, got {threads!r}'
        raise ValueError(msg)


def check_electrodes(electrodes: np.ndarray, n: int) -> int:
    """The electrode count of an (n, ne, NELECTRODE) table (TypeError / ValueError otherwise)."""
    if not isinstance(electrodes, np.ndarray) or electrodes.dtype != np.float64 or not electrodes.flags.c_contiguous:
        msg = 'electrodes must be a C-contiguous float64 ndarray'
        raise TypeError(msg)
    if electrodes.ndim != 3 or electrodes.shape[0] != n or electrodes.shape[2] != len(ELECTRODE_FIELDS):
        msg = f'electrodes must have shape ({n}, ne, {len(ELECTRODE_FIELDS)}), got {electrodes.shape}'
        raise ValueError(msg)
    return electrodes.shape[1]


def carrier_advance(params: Params, electrodes: np.ndarray, state: CarrierState, boxcar: np.ndarray,
                    ctrl: Controller, mats: np.ndarray, input_t, input_w, t_end_s: float, marks_s,
                    raw: np.ndarray | None = None, input_f=None, threads: int = 1) -> tuple[Rows, np.ndarray | None]:
    """Advance N carrier rings to ``t_end_s`` (ETDRK4, docs/model.md section 6).

    Parameters
    ----------
    params, state, ctrl : Params, CarrierState, Controller
        N rings each; ``state`` and ``ctrl`` are updated in place.
    electrodes : ndarray, shape (N, ne, NELECTRODE)
    boxcar : ndarray, shape (N, steps_per_cycle + 1, 4)
        One drive cycle of demodulator products and, in the last row, their running sum.
    mats : ndarray, shape (N, nkey, MATS_LEN)
        Ring i's propagators at the rates (state.key0[i] + j) * state.spacing[i], j < state.nkey[i]
        (:func:`ringgyro_ros.physics.etd.etd_matrices`); they must cover every rate of the call.
    input_t, input_w : array_like, shapes (m,), (m, 3)
        Body-rate breakpoints [s], [rad/s]: linear between them; from each ring's time the rate runs
        linearly from its present one to the next breakpoint after it.
    t_end_s : float
    marks_s : array_like, shape (k,)
        Sample times [s], non-decreasing, at most ``t_end_s``.
    raw : ndarray, shape (N, cap, 5), optional
        Receives (t, A, A', B, B') after every step.
    input_f : array_like, shape (m, 3), optional
        The body specific force at the breakpoints [m/s^2], linear between them: each ring translates on
        its support by its ``tr*`` parameters (quasi-static; docs/model.md section 13). None: no force.
    threads : int
        1 to MAX_THREADS threads share the rings (contiguous shares on the kernel's pool, the GIL
        released); every ring computes exactly what it would alone.

    Returns
    -------
    rows : Rows
    raw_count : ndarray, shape (N,), or None
        Steps written into ``raw`` per ring.
    """
    n = _check_rings(params, electrodes, state, ctrl)
    if boxcar.ndim != 3 or boxcar.shape[0] != n or boxcar.shape[2] != 4:
        msg = f'boxcar must have shape ({n}, steps_per_cycle + 1, 4), got {boxcar.shape}'
        raise ValueError(msg)
    _check('boxcar', boxcar, boxcar.shape)
    if mats.ndim != 3 or mats.shape[0] != n or mats.shape[2] != MATS_LEN:
        msg = f'mats must have shape ({n}, nkey, {MATS_LEN}), got {mats.shape}'
        raise ValueError(msg)
    _check('mats', mats, mats.shape)
    lmat = mats[:, :, :16].reshape(n, -1, 4, 4)
    force = mats[:, :, MATS['B']:MATS['B'] + 8].reshape(n, -1, 4, 2)
    if (lmat[:, :, 0] != (0.0, 1.0, 0.0, 0.0)).any() or (lmat[:, :, 2] != (0.0, 0.0, 0.0, 1.0)).any() or \
            force[:, :, [0, 2]].any():
        msg = ('mats: rows 0 and 2 of L must be (0, 1, 0, 0) and (0, 0, 0, 1) and the drive force must act on '
               'the velocities only (the kernel relies on it)')
        raise ValueError(msg)
    _check_threads(threads)
    t, w, f = _input(input_t, input_w, input_f)
    marks = np.ascontiguousarray(marks_s, dtype=np.float64)
    rows = Rows(n, len(marks))
    raw_n = None
    if raw is not None:
        if raw.ndim != 3 or raw.shape[0] != n or raw.shape[2] != 5:
            msg = f'raw must have shape ({n}, cap, 5), got {raw.shape}'
            raise ValueError(msg)
        _check('raw', raw, raw.shape)
        raw_n = np.zeros(n)
    _ringkernel.carrier_advance(params.data, electrodes, state.data, boxcar, ctrl.data, mats, t, w, float(t_end_s),
                                marks, rows.data, raw, raw_n, f, threads)
    return rows, raw_n


def envelope_advance(params: Params, electrodes: np.ndarray, state: EnvelopeState, ctrl: Controller,
                     cache: np.ndarray, input_t, input_w, t_end_s: float, marks_s,
                     counts: np.ndarray | None = None, threads: int = 1, input_f=None) -> Rows:
    """Advance N envelope rings to ``t_end_s`` (docs/model.md section 8).

    Parameters as for :func:`carrier_advance`; the input is evaluated at every RK4 node. ``cache``
    (N, ENVELOPE_CACHE_LEN) holds each ring's fast-path linearisation between calls (zeros: none; clear
    a ring's whenever its design changes). ``counts`` (N, 4) receives each ring's steps (a span of
    intervals composed into one step counts one), control intervals on the fast path, anchors and
    linearisations of the call. ``threads`` (1 to MAX_THREADS) share the rings (contiguous
    shares, the GIL released); every ring computes exactly what it would alone.
    """
    n = _check_rings(params, electrodes, state, ctrl)
    _check('cache', cache, (n, ENVELOPE_CACHE_LEN))
    t, w, f = _input(input_t, input_w, input_f)
    marks = np.ascontiguousarray(marks_s, dtype=np.float64)
    rows = Rows(n, len(marks))
    if counts is not None:
        _check('counts', counts, (n, 4))
    _check_threads(threads)
    _ringkernel.envelope_advance(params.data, electrodes, state.data, ctrl.data, cache, t, w, float(t_end_s), marks,
                                 rows.data, counts, threads, f)
    return rows


def format_rows(values, formats, names=()) -> bytes:
    """CSV text of ``values`` (n, m), one line per row, in C (about 45 ns per value).

    ``formats`` (m,) gives each column's format (``FMT_*``); ``names`` (tuple of str) the table of
    ``FMT_NAME`` columns (an index outside it is written as ``?``).
    """
    values = np.ascontiguousarray(values, dtype=np.float64)
    formats = np.ascontiguousarray(formats, dtype=np.float64)
    if values.ndim != 2 or formats.shape != (values.shape[1],):
        msg = f'formats must have one entry per column of values {values.shape}, got {formats.shape}'
        raise ValueError(msg)
    return _ringkernel.format_rows(values, formats, tuple(names))


def noise_factor(lmat: np.ndarray, span_s: float) -> np.ndarray | None:
    """The envelope fast step's noise (kernel/rg_affine.c, Van Loan's exact discretisation): for
    z' = L z + w with ``lmat`` = L (4, 4) [1/s] and w unit white noise on each component, the lower Cholesky
    factor (8, 8) of the joint covariance of (z(T), the mean of z over [0, T]) at T = ``span_s`` [s]
    (multiply by the noise density squared for the variance); None where it is not positive definite.
    For tests."""
    lmat = np.ascontiguousarray(lmat, dtype=np.float64)
    _check('lmat', lmat, (4, 4))
    out = np.zeros(64)
    if not _ringkernel.noise_factor(lmat, float(span_s), out):
        return None
    return out.reshape(8, 8)


def normals(state: np.ndarray, n: int) -> np.ndarray:
    """``n`` standard normal deviates as the steppers draw them (xoshiro256** and the ziggurat,
    kernel/rg_rng.h) from ``state`` (4,) float64 (uint64 bit patterns, :func:`.physics.noise.xoshiro_state`),
    which advances; for tests."""
    _check('state', state, (4,))
    out = np.empty(int(n))
    _ringkernel.normals(state, out)
    return out
