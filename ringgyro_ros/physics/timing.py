"""The sensor's clock: when each sample is really taken, what its stamp says, and which are lost.

One clock per IMU (parameters ``timing.*``; docs/timing.md derives every rule here). No ROS imports.

- **Clock error** epsilon = ``clock_error_ppm`` * 1e-6. The sensor's oscillator runs at (1 + epsilon)
  times nominal, so its clock reads (1 + epsilon) t at true time t since the sensor's start, and it
  takes sample k when that reading is a multiple of the nominal period: the true sampling instants
  are t0 + k / (f (1 + epsilon)), f the nominal output rate, a grid of the same form as the sensor's
  own (:func:`grid_instants`).
- **Stamps** are the sensor clock's reading at the instant, shifted by ``stamp_offset_s`` (t_d,
  either sign) and white jitter j_k: stamp_k = (1 + epsilon) t_k + t_d + j_k. A regression of the
  stamps on the true instants has slope 1 + epsilon and intercept t_d.
- **Jitter** is a normal distribution truncated at +-JITTER_TRUNCATION standard deviations and
  rescaled so that its standard deviation is exactly ``stamp_jitter_s`` (sigma). Each stamp's jitter
  is the first of JITTER_DRAWS standard normal draws that falls inside the truncation (none does with
  probability 4e-11; the last is then clipped), a fixed number of draws per sample. So
  |j| <= JITTER_TRUNCATION sigma / JITTER_TRUNCATED_STD, and sigma is accepted up to
  JITTER_MAX_PERIOD_FRACTION of the nominal period, which keeps |j| within 0.45 of a period:
  neighbouring stamps differ by more than a tenth of a period and stay strictly increasing.
- **Loss** is a two-state Markov (Gilbert) chain over the samples, kept (G) or lost (B):
  P(G -> B) = a, P(B -> G) = r. A run of lost samples is geometric with mean 1 / r = b
  (``drop_burst_mean``) and the stationary lost fraction is a / (a + r) = p (``drop_probability``),
  so r = 1 / b and a = p / (b (1 - p)). Both are probabilities only if b >= 1 and
  b >= p / (1 - p) (runs of kept samples at least one long on average); other pairs are refused.
  (Independent losses, each with probability p, are the chain with b = 1 / (1 - p).) The chain starts
  in its stationary distribution and is drawn as alternating geometric run lengths, one uniform draw
  per run (inversion), so long streams cost one draw per burst, not per sample.

Reproducibility: jitter and loss draw from two children of the clock's own seed sequence
(:func:`timing_stream`; children by spawn key, so the sequence object may be shared), each in fixed
chunks that do not depend on how a caller splits its requests: the same seed gives the same instants,
stamps and losses whether the stream is taken sample by sample (the node) or in one block (the offline
tools). All parameters 0 is the identity: instants on the
nominal grid, stamps equal to the instants, nothing lost, and no generator is ever created.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .frozen import frozen

CLOCK_ERROR_MAX_PPM = 1e4
"""Largest accepted |timing.clock_error_ppm| [ppm] (1 %: beyond any crystal or MEMS oscillator)."""
STAMP_OFFSET_MAX_S = 1.0
"""Largest accepted |timing.stamp_offset_s| [s]."""
JITTER_TRUNCATION = 3.0
"""The stamp jitter's normal distribution is truncated at this many of its (untruncated) standard
deviations."""
JITTER_DRAWS = 4
"""Standard normal draws per stamp; the first inside the truncation is used."""
JITTER_TRUNCATED_STD = math.sqrt(1.0 - 2.0 * JITTER_TRUNCATION * math.exp(-0.5 * JITTER_TRUNCATION**2)
                                 / (math.sqrt(2.0 * math.pi) * math.erf(JITTER_TRUNCATION / math.sqrt(2.0))))
"""Standard deviation of the unit normal truncated at +-JITTER_TRUNCATION (0.98658)."""
JITTER_MAX_SPAN_FRACTION = 0.45
"""The largest jitter, JITTER_TRUNCATION sigma / JITTER_TRUNCATED_STD, is at most this fraction of the
nominal sample period."""
JITTER_MAX_PERIOD_FRACTION = JITTER_MAX_SPAN_FRACTION * JITTER_TRUNCATED_STD / JITTER_TRUNCATION
"""Largest accepted timing.stamp_jitter_s as a fraction of the nominal sample period 1 / f (0.148)."""
TIMING_STREAM_KEY = 0x54494D45
"""The timing stream's tag in ``SeedSequence([seed, TIMING_STREAM_KEY])``: the noise streams are
``[seed, axis 0..2, source]`` (:func:`ringgyro_ros.physics.noise.stream`) and other tools' ``[seed, 15]``
and ``[seed, 99]``, so the entropy words never coincide (SeedSequence pads short entropy with zeros,
so a tag of 0 would have been the x ring's thermal stream)."""
CHUNK_SAMPLES = 4096
"""Draws are taken from each generator in chunks of this many samples' worth (block-size independent)."""


@frozen
class TimingConfig:
    """The sensor's clock (parameters ``timing.*``); all 0: an ideal clock.

    Attributes
    ----------
    clock_error_ppm : float
        epsilon in ppm: the sensor samples at f (1 + epsilon) and its clock runs (1 + epsilon) fast.
    stamp_offset_s : float
        t_d: the stamp minus the sensor clock's reading at the true instant [s], either sign.
    stamp_jitter_s : float
        Standard deviation of the stamps' white jitter [s], >= 0.
    drop_probability : float
        Long-run fraction of samples lost, 0 <= p < 1.
    drop_burst_mean : float
        Mean length of a run of lost samples [samples]; with p > 0 at least max(1, p / (1 - p)).
    """

    clock_error_ppm: float = 0.0
    stamp_offset_s: float = 0.0
    stamp_jitter_s: float = 0.0
    drop_probability: float = 0.0
    drop_burst_mean: float = 0.0

    @property
    def draws(self) -> bool:
        """True if the clock draws random numbers (jitter or losses): it then needs a seed sequence."""
        return self.stamp_jitter_s > 0.0 or self.drop_probability > 0.0

    def validate(self, output_rate_hz: float | None = None) -> None:
        """ConfigError (one line naming the parameter) on a value the clock cannot model; with
        ``output_rate_hz`` [Hz] also a jitter too large to keep the stamps in order at that rate."""
        for name in ('clock_error_ppm', 'stamp_offset_s', 'stamp_jitter_s', 'drop_probability', 'drop_burst_mean'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                msg = f'timing.{name} must be a finite number, got {value!r}'
                raise ConfigError(msg)
        if abs(self.clock_error_ppm) > CLOCK_ERROR_MAX_PPM:
            msg = (f'timing.clock_error_ppm must be within +-{CLOCK_ERROR_MAX_PPM:g} ppm, got '
                   f'{self.clock_error_ppm!r}')
            raise ConfigError(msg)
        if abs(self.stamp_offset_s) > STAMP_OFFSET_MAX_S:
            msg = f'timing.stamp_offset_s must be within +-{STAMP_OFFSET_MAX_S:g} s, got {self.stamp_offset_s!r}'
            raise ConfigError(msg)
        if self.stamp_jitter_s < 0.0:
            msg = f'timing.stamp_jitter_s must be >= 0 s (a standard deviation), got {self.stamp_jitter_s!r}'
            raise ConfigError(msg)
        if output_rate_hz is not None:
            limit = JITTER_MAX_PERIOD_FRACTION / output_rate_hz
            if self.stamp_jitter_s > limit:
                msg = (f'timing.stamp_jitter_s {self.stamp_jitter_s:g} s is more than {limit:.4g} s '
                       f'({JITTER_MAX_PERIOD_FRACTION:.3f} of the {1.0 / output_rate_hz:g} s sample period at '
                       f'{output_rate_hz:g} Hz): the stamps could not stay strictly increasing')
                raise ConfigError(msg)
        p, b = self.drop_probability, self.drop_burst_mean
        if not 0.0 <= p < 1.0:
            msg = f'timing.drop_probability must be >= 0 and < 1 (the fraction of samples lost), got {p!r}'
            raise ConfigError(msg)
        if b < 0.0:
            msg = f'timing.drop_burst_mean must be >= 0 samples, got {b!r}'
            raise ConfigError(msg)
        if p > 0.0 and b < 1.0:
            msg = (f'timing.drop_burst_mean must be >= 1 sample when timing.drop_probability is {p:g} '
                   f'(a burst holds at least one lost sample), got {b!r}')
            raise ConfigError(msg)
        if p > 0.0 and b < p / (1.0 - p):
            msg = (f'timing.drop_burst_mean {b:g} is below p / (1 - p) = {p / (1.0 - p):.4g} for '
                   f'timing.drop_probability {p:g}: losing that fraction in bursts that short leaves no kept '
                   'sample between them')
            raise ConfigError(msg)

    @property
    def epsilon(self) -> float:
        """The clock's fractional rate error (1 + epsilon: the sensor's rate over nominal)."""
        return self.clock_error_ppm * 1e-6

    @property
    def is_identity(self) -> bool:
        """All parameters 0: the ideal clock."""
        return (self.clock_error_ppm == 0.0 and self.stamp_offset_s == 0.0 and self.stamp_jitter_s == 0.0
                and self.drop_probability == 0.0)

    def sample_rate_hz(self, output_rate_hz: float) -> float:
        """The true sampling rate f (1 + epsilon) [Hz] of nominal ``output_rate_hz``; f itself for epsilon 0."""
        return output_rate_hz * (1.0 + self.epsilon)

    def transition_probabilities(self) -> tuple:
        """(a, r): the loss chain's P(kept -> lost) and P(lost -> kept) per sample; (0, 1) without loss."""
        p, b = self.drop_probability, self.drop_burst_mean
        if p == 0.0:
            return 0.0, 1.0
        return p / (b * (1.0 - p)), 1.0 / b


def timing_stream(seed: int) -> np.random.SeedSequence:
    """The seed sequence of the sensor's clock from the sensor's seed (the resolved ``noise.seed``,
    ``GyroSensor.seed``): ``SeedSequence([seed, TIMING_STREAM_KEY])``, disjoint from every noise
    stream of the same seed, which therefore draw exactly what they draw without a clock."""
    return np.random.SeedSequence([int(seed), TIMING_STREAM_KEY])


def grid_instants(t0_s: float, rate_hz: float, after_index: int, t_end_s: float) -> np.ndarray:
    """The instants t0 + k / rate [s] for the integers k > ``after_index`` with instant <= ``t_end_s``.

    The sensor's output grid (a tolerance of 1e-9 of a sample in the count, then the exact comparison).
    """
    if not (math.isfinite(t_end_s) and math.isfinite(t0_s) and rate_hz > 0.0):
        msg = (f'the sample grid needs finite times and a positive rate, got t0 {t0_s!r} s, end {t_end_s!r} s, '
               f'{rate_hz!r} Hz')
        raise ValueError(msg)
    first = after_index + 1
    last = int(math.floor((t_end_s - t0_s) * rate_hz + 1e-9))
    idx = np.arange(first, max(first, last + 1))
    times = t0_s + idx / rate_hz
    return times[times <= t_end_s]


@frozen
class ClockBlock:
    """Consecutive samples of the sensor's clock.

    Attributes
    ----------
    instant_s : ndarray, shape (n,)
        True sampling instants [s since the sensor's start].
    stamp_s : ndarray, shape (n,)
        Their stamps (``header.stamp``, CSV ``t_s``) [s on the same origin], strictly increasing.
    kept : ndarray of bool, shape (n,)
        False where the sample is lost (the stream skips it).
    """

    instant_s: np.ndarray
    stamp_s: np.ndarray
    kept: np.ndarray

    def __len__(self) -> int:
        return len(self.instant_s)


class _Chunked:
    """A generator's output taken in fixed chunks, handed out in any split: ``take(n)`` returns the next
    n values of the same sequence however earlier requests were sized."""

    def __init__(self, draw, chunk: int):
        self._draw, self._chunk = draw, chunk
        self._buf = np.zeros(0)
        self._pos = 0

    def take(self, n: int) -> np.ndarray:
        parts = []
        while n > 0:
            if self._pos == len(self._buf):
                self._buf, self._pos = self._draw(self._chunk), 0
            k = min(n, len(self._buf) - self._pos)
            parts.append(self._buf[self._pos:self._pos + k])
            self._pos += k
            n -= k
        return np.concatenate(parts) if parts else np.zeros(0)


class _LossChain:
    """The Gilbert chain as alternating geometric runs (module docstring), one uniform per run."""

    def __init__(self, config: TimingConfig, rng: np.random.Generator):
        self.a, self.r = config.transition_probabilities()
        self._u = _Chunked(rng.random, CHUNK_SAMPLES)
        self.lost = bool(self._u.take(1)[0] < config.drop_probability)   # stationary start
        self.left = self._run()

    def _run(self) -> int:
        """A run length of the current state: geometric on 1, 2, ... with the state's leaving probability."""
        q = self.r if self.lost else self.a
        if q >= 1.0:
            return 1
        u = 1.0 - float(self._u.take(1)[0])          # in (0, 1]
        return max(1, math.ceil(math.log(u) / math.log1p(-q)))

    def kept(self, n: int) -> np.ndarray:
        out = np.empty(n, dtype=bool)
        i = 0
        while i < n:
            k = min(self.left, n - i)
            out[i:i + k] = not self.lost
            i += k
            self.left -= k
            if self.left == 0:
                self.lost = not self.lost
                self.left = self._run()
        return out


class SensorClock:
    """The clock of one IMU, stepped block by block (module docstring).

    Parameters
    ----------
    config : TimingConfig
        Validated here, with the output rate (ConfigError).
    output_rate_hz : float
        Nominal output rate f [Hz].
    seq : numpy.random.SeedSequence or None
        The clock's stream (:func:`timing_stream` of the sensor's seed); may be None when the
        configuration draws nothing (no jitter, no loss).
    t0_s : float
        Origin of the sample grid [s since the sensor's start] (the first sample is one period later).

    Examples
    --------
    A front end advancing the sensor to ``t`` takes the clock's samples up to ``t`` too::

        block = clock.until(t)          # block.instant_s equals the sensor's sample times
    """

    def __init__(self, config: TimingConfig, output_rate_hz: float, seq: np.random.SeedSequence | None = None,
                 t0_s: float = 0.0):
        config.validate(output_rate_hz)
        self.config = config
        self.output_rate_hz = output_rate_hz
        self._t0_s, self._index = float(t0_s), 0
        self.samples = 0
        """Samples taken since the start (kept and lost)."""
        self.dropped = 0
        """Samples lost since the start."""
        draws_jitter = config.stamp_jitter_s > 0.0
        draws_loss = config.drop_probability > 0.0
        if config.draws and seq is None:
            msg = 'the sensor clock draws jitter or losses and needs a seed sequence (timing_stream(seed))'
            raise ValueError(msg)
        # children by key, not seq.spawn (which counts: the same sequence passed twice would give two streams)
        jitter_seq, loss_seq = ((np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, child))
                                 for child in (0, 1)) if (draws_jitter or draws_loss) else (None, None))
        self._normals = (_Chunked(np.random.default_rng(jitter_seq).standard_normal, CHUNK_SAMPLES * JITTER_DRAWS)
                         if draws_jitter else None)
        self._loss = _LossChain(config, np.random.default_rng(loss_seq)) if draws_loss else None

    @property
    def sample_rate_hz(self) -> float:
        """The true sampling rate f (1 + epsilon) [Hz]: the rate the sensor's physics is sampled at."""
        return self.config.sample_rate_hz(self.output_rate_hz)

    def retime(self, output_rate_hz: float, t0_s: float) -> None:
        """A new nominal output rate [Hz] from ``t0_s`` [s] (the grid restarts there, as the sensor's
        does); the jitter and loss streams go on. ConfigError (nothing changed) if the jitter is too
        large for the new rate."""
        self.config.validate(output_rate_hz)
        self.output_rate_hz = output_rate_hz
        self._t0_s, self._index = float(t0_s), 0

    def next_instant_s(self) -> float:
        """The true instant of the next sample [s]."""
        return self._t0_s + (self._index + 1) / self.sample_rate_hz

    def until(self, t_s: float) -> ClockBlock:
        """Every sample whose true instant is at most ``t_s`` [s] and not yet taken."""
        instants = grid_instants(self._t0_s, self.sample_rate_hz, self._index, t_s)
        return self._block(instants)

    def next(self, n: int) -> ClockBlock:
        """The next ``n`` samples."""
        if n < 0:
            msg = f'the number of samples must be >= 0, got {n!r}'
            raise ValueError(msg)
        idx = np.arange(self._index + 1, self._index + 1 + n)
        return self._block(self._t0_s + idx / self.sample_rate_hz)

    def _block(self, instants: np.ndarray) -> ClockBlock:
        n = len(instants)
        self._index += n
        self.samples += n
        cfg = self.config
        if cfg.clock_error_ppm == 0.0 and cfg.stamp_offset_s == 0.0 and self._normals is None:
            stamps = instants.copy()
        else:
            stamps = instants * (1.0 + cfg.epsilon) + cfg.stamp_offset_s
            if self._normals is not None:
                stamps = stamps + self._jitter(n)
        kept = self._loss.kept(n) if self._loss is not None else np.ones(n, dtype=bool)
        self.dropped += int(n - np.count_nonzero(kept))
        return ClockBlock(instants, stamps, kept)

    def _jitter(self, n: int) -> np.ndarray:
        z = self._normals.take(n * JITTER_DRAWS).reshape(n, JITTER_DRAWS)
        inside = np.abs(z) <= JITTER_TRUNCATION
        pick = np.argmax(inside, axis=1)
        j = z[np.arange(n), pick]
        none = ~inside.any(axis=1)
        j[none] = np.clip(z[none, -1], -JITTER_TRUNCATION, JITTER_TRUNCATION)
        return j * (self.config.stamp_jitter_s / JITTER_TRUNCATED_STD)


@frozen
class TimingFigures:
    """The clock as a record shows it (:func:`measure`); nan where the record cannot tell."""

    clock_error_ppm: float       # (slope of the stamps on the true instants - 1) * 1e6
    stamp_offset_s: float        # the regression's intercept [s]
    stamp_jitter_s: float        # standard deviation of its residuals [s]
    drop_fraction: float         # lost / taken
    drop_burst_mean: float       # mean length of a run of lost samples [samples]
    dropped: int                 # samples lost


def measure(instant_s, stamp_s, kept) -> TimingFigures:
    """The timing figures of a record: every sample taken, ``kept`` False where lost.

    Offset and clock error from the least-squares line of the kept stamps on their true instants
    (centred, so long records keep full precision); jitter from its residuals (two fitted
    parameters); losses from the runs of ``~kept`` (a run cut by either end of the record counts).

    Parameters
    ----------
    instant_s, stamp_s : array_like, shape (n,)
        True instants and stamps [s].
    kept : array_like of bool, shape (n,)
    """
    t = np.asarray(instant_s, dtype=float)
    s = np.asarray(stamp_s, dtype=float)
    k = np.asarray(kept, dtype=bool)
    if not (t.shape == s.shape == k.shape and t.ndim == 1):
        msg = f'instants, stamps and the kept mask must be equally long 1-d arrays, got {t.shape}, {s.shape}, {k.shape}'
        raise ValueError(msg)
    lost = int(len(k) - np.count_nonzero(k))
    tk, sk = t[k], s[k]
    ppm = offset = jitter = math.nan
    if len(tk) >= 3:
        tm, sm = tk.mean(), sk.mean()
        dt = tk - tm
        slope = float(np.dot(dt, sk - sm) / np.dot(dt, dt))
        offset = float(sm - slope * tm)
        ppm = (slope - 1.0) * 1e6
        resid = sk - sm - slope * dt
        jitter = float(math.sqrt(np.dot(resid, resid) / (len(tk) - 2)))
    edges = np.diff(np.concatenate([[0], (~k).astype(np.int8), [0]]))
    bursts = int(np.count_nonzero(edges == 1))
    return TimingFigures(ppm, offset, jitter, lost / len(k) if len(k) else math.nan,
                         lost / bursts if bursts else math.nan, lost)


def measure_stream(instant_s, stamp_s, sample_rate_hz: float, taken: int, t0_s: float = 0.0) -> TimingFigures:
    """:func:`measure` of a stream as the sensor returns it: only the kept samples, each with its true instant
    (``SampleBlock.t_s``, CSV ``sample_time_s``) and its stamp. The lost ones are where the grid
    t0 + k / rate, k = 1 .. ``taken`` (the clock's ``samples``), has no kept instant.

    Parameters
    ----------
    instant_s, stamp_s : array_like, shape (m,)
        The kept samples' true instants and stamps [s since the sensor's start].
    sample_rate_hz : float
        The clock's true rate (:attr:`SensorClock.sample_rate_hz`) [Hz].
    taken : int
        Samples taken since ``t0_s`` [s], the grid's origin, kept and lost.

    Raises
    ------
    ValueError
        An instant that is not on the grid, or a grid index beyond ``taken``.
    """
    t = np.asarray(instant_s, dtype=float)
    s = np.asarray(stamp_s, dtype=float)
    if t.shape != s.shape or t.ndim != 1:
        msg = f'instants and stamps must be equally long 1-d arrays, got {t.shape} and {s.shape}'
        raise ValueError(msg)
    index = np.rint((t - t0_s) * sample_rate_hz).astype(np.int64)
    grid = t0_s + np.arange(1, taken + 1) / sample_rate_hz
    if len(index) and (index.min() < 1 or index.max() > taken
                       or np.max(np.abs(grid[index - 1] - t)) > 1e-6 / sample_rate_hz):
        msg = f'the kept instants are not on the clock\'s grid of {taken} samples at {sample_rate_hz:.9g} Hz'
        raise ValueError(msg)
    kept = np.zeros(taken, dtype=bool)
    kept[index - 1] = True
    stamps = np.full(taken, np.nan)
    stamps[index - 1] = s
    return measure(grid, stamps, kept)
