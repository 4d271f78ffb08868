"""The datasheet's harness: its sizes (:class:`Durations`), its rows and results, and what its tests share:
the runs (one seed, a steady start, the settling discarded, every sample checked OK), the seeds of
repeated starts, the fits and the standard errors. Pure NumPy; no ROS.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...errors import ConfigError
from ...physics import noise as noise_mod
from ...physics.quantities import STANDARD_GRAVITY_M_S2
from ...physics.settings import VIBRATION_SUPPORT_FRACTION

G = STANDARD_GRAVITY_M_S2
GRAVITY = (0.0, 0.0, STANDARD_GRAVITY_M_S2)
AXIS_NAMES = ('x', 'y', 'z')
RATE_TABLE_FRACTIONS = (0.01, 0.03, 0.1, 0.3, 0.6, 0.9)
"""Rate-table levels as fractions of the range, each with both signs (and zero)."""
QUICK_RATE_TABLE_FRACTIONS = (0.05, 0.3, 0.9)
SCALE_FACTOR_RATE_FRACTION = 0.25
"""The rate of the scale-factor runs of the vibration and temperature tests, as a fraction of the range
(about every axis at once)."""
MIN_AVERAGE_SAMPLES = 10
SCALE_FACTOR_BATCHES = 10
"""The rate table's scale factor is also fitted on this many consecutive sub-windows of the averaging window;
their scatter gives its 1-sigma (batch means). The levels share one seed, so the noise that multiplies the
rate (the pickoff noise on the drive amplitude the rebalance command is scaled by, s_x / (A0 sqrt(T)) over a
window T) is common to every level: it moves the slope and leaves no residual, which the line's standard
error alone would miss."""
TURN_ON_STARTS_MAX = 1000
TEMPERATURE_SPAN_MAX_K = 200.0
VIBRATION_AMPLITUDE_MAX_M_S2 = 1000.0


@dataclasses.dataclass(frozen=True)
class Durations:
    """How long and how many: every test's size (``--quick`` and the options of ``datasheet``).

    Attributes
    ----------
    allan_s : float
        The static record of the Allan test after its settling [s].
    average_s : float
        Each rate-table level's, tumble position's and vibration run's averaging window [s].
    starts : int
        Turn-on test: the number of starts (seeds).
    rate_fractions : tuple of float
        Rate-table levels, fractions of the range (each with both signs, and zero).
    temperature_span_k : float
        The ramp runs from reference_k - span to reference_k + span [K].
    temperature_rate_k_s : float
        Its ambient ramp rate [K/s].
    temperature_hold_time_constants : float
        The hold at the top, in die time constants (the die settles; dT/dt decays to 0).
    vibration_hz, vibration_m_s2 : float
        The vibration test's sine: frequency [Hz] and amplitude [m/s^2] along each axis in turn.
    bandwidth_points : int
        Frequencies of the sine-response test.
    """

    allan_s: float = 600.0
    average_s: float = 1.0
    starts: int = 32
    rate_fractions: tuple = RATE_TABLE_FRACTIONS
    temperature_span_k: float = 20.0
    temperature_rate_k_s: float = 0.5
    temperature_hold_time_constants: float = 3.0
    vibration_hz: float = 200.0
    vibration_m_s2: float = 5.0 * STANDARD_GRAVITY_M_S2
    bandwidth_points: int = 10

    @classmethod
    def quick(cls, **changes) -> Durations:
        """Small runs for a look and for tests (about 10 s with the envelope fidelity)."""
        base = cls(allan_s=100.0, average_s=0.25, starts=12, rate_fractions=QUICK_RATE_TABLE_FRACTIONS,
                   temperature_span_k=3.0, temperature_rate_k_s=1.0, temperature_hold_time_constants=1.0,
                   bandwidth_points=6)
        return dataclasses.replace(base, **changes)

    def validate(self, config) -> None:
        """ConfigError with a one-line reason for sizes the tests cannot use on ``config``."""
        from .. import allan

        rate = config.output_rate_hz
        if not (math.isfinite(self.allan_s) and self.allan_s >= 10.0):
            msg = f'the Allan record must be at least 10 s, got {self.allan_s!r}'
            raise ConfigError(msg)
        if self.allan_s * rate > allan.MAX_SAMPLES:
            msg = (f'an Allan record of {self.allan_s:g} s at {rate:g} Hz is more than the {allan.MAX_SAMPLES} samples '
                   f'an Allan analysis here holds (at most {allan.MAX_SAMPLES / rate:g} s)')
            raise ConfigError(msg)
        if not (math.isfinite(self.average_s) and self.average_s * rate >= MIN_AVERAGE_SAMPLES
                and self.average_s <= 600.0):
            msg = (f'the averaging window must hold at least {MIN_AVERAGE_SAMPLES} samples at {rate:g} Hz '
                   f'({MIN_AVERAGE_SAMPLES / rate:g} s) and be at most 600 s, got {self.average_s!r}')
            raise ConfigError(msg)
        if not (isinstance(self.starts, int) and 3 <= self.starts <= TURN_ON_STARTS_MAX):
            msg = f'the turn-on test needs 3 to {TURN_ON_STARTS_MAX} starts, got {self.starts!r}'
            raise ConfigError(msg)
        if not self.rate_fractions or not all(0.0 < f < 1.0 for f in self.rate_fractions):
            msg = f'rate-table levels must be fractions of the range in (0, 1), got {list(self.rate_fractions)!r}'
            raise ConfigError(msg)
        if not (math.isfinite(self.temperature_span_k) and 0.0 < self.temperature_span_k <= TEMPERATURE_SPAN_MAX_K):
            msg = (f'the temperature span must be in (0, {TEMPERATURE_SPAN_MAX_K:g}] K (reference +- span), '
                   f'got {self.temperature_span_k!r}')
            raise ConfigError(msg)
        if not (math.isfinite(self.temperature_rate_k_s) and 1e-4 <= self.temperature_rate_k_s <= 100.0):
            msg = f'the temperature ramp rate must be in [1e-4, 100] K/s, got {self.temperature_rate_k_s!r}'
            raise ConfigError(msg)
        if not (math.isfinite(self.temperature_hold_time_constants) and 0.0 <= self.temperature_hold_time_constants
                <= 20.0):
            msg = (f'the hold at the top of the ramp must be 0 to 20 die time constants, '
                   f'got {self.temperature_hold_time_constants!r}')
            raise ConfigError(msg)
        support_hz = config.ring.support_frequency_hz
        top_hz = VIBRATION_SUPPORT_FRACTION * support_hz
        if not (math.isfinite(self.vibration_hz) and 0.0 < self.vibration_hz <= top_hz):
            msg = (f'the vibration frequency must be in (0, {VIBRATION_SUPPORT_FRACTION * support_hz:.4g}] Hz (a fifth '
                   f'of the support frequency, where the model takes vibration quasi-statically), '
                   f'got {self.vibration_hz!r}')
            raise ConfigError(msg)
        if not (math.isfinite(self.vibration_m_s2) and 0.0 < self.vibration_m_s2 <= VIBRATION_AMPLITUDE_MAX_M_S2):
            msg = (f'the vibration amplitude must be in (0, {VIBRATION_AMPLITUDE_MAX_M_S2:g}] m/s^2, '
                   f'got {self.vibration_m_s2!r}')
            raise ConfigError(msg)
        if not (isinstance(self.bandwidth_points, int) and 4 <= self.bandwidth_points <= 100):
            msg = f'the sine-response test needs 4 to 100 frequencies, got {self.bandwidth_points!r}'
            raise ConfigError(msg)
        from ...physics.quantities import TEMPERATURE_RANGE_K

        t = config.temperature
        for temp in (t.reference_k - self.temperature_span_k, t.reference_k + self.temperature_span_k):
            if not TEMPERATURE_RANGE_K[0] <= temp <= TEMPERATURE_RANGE_K[1]:
                msg = (f'the temperature ramp (reference {t.reference_k:g} K +- {self.temperature_span_k:g} K) reaches '
                       f'{temp:g} K, outside the accepted {TEMPERATURE_RANGE_K[0]:g} to {TEMPERATURE_RANGE_K[1]:g} K')
                raise ConfigError(msg)
            try:
                dataclasses.replace(config, temperature=dataclasses.replace(t, k=float(temp))).validate()
            except ConfigError as exc:
                msg = (f'the temperature ramp (reference {t.reference_k:g} K +- {self.temperature_span_k:g} K) reaches '
                       f'{temp:g} K, where the sensor is refused: {exc}')
                raise ConfigError(msg) from None


@dataclasses.dataclass
class Row:
    """One line of the datasheet. ``measured`` / ``expected`` None: none (the note says why)."""

    quantity: str
    axis: str
    measured: float | None
    expected: float | None
    unit: str
    uncertainty: float | None = None
    note: str = ''


@dataclasses.dataclass
class TestResult:
    """One test: its title, the standard it follows, how it was run, its rows and its figure's data."""

    key: str
    title: str
    method: str
    rows: list
    figure: dict
    wall_s: float = 0.0


def prepared(config):
    """``config`` as the tests run it: the seed fixed (drawn if 0) and no configured vibration."""
    seed = noise_mod.resolve_seed(config.noise.seed)
    return dataclasses.replace(config, noise=dataclasses.replace(config.noise, seed=seed),
                               vibration=dataclasses.replace(config.vibration, sine_hz=(), sine_amplitude_m_s2=(),
                                                             random_psd_m2_s4_hz=(0.0, 0.0, 0.0)))


def triad(config, omega=(0.0, 0.0, 0.0), force=GRAVITY, seed=None):
    """The sensor's rings as one batch at ``omega`` [rad/s] and ``force`` [m/s^2], one interval a step: the
    tests difference runs of one seed at different inputs (a rate against rest, a temperature ramp against
    none), whose noise then cancels interval by interval (common random numbers; the envelope's spans would
    draw it span by span, and where spans are taken depends on the input)."""
    from ...physics.batch import RingBatch

    n = len(config.axes)
    return RingBatch([config] * n, list(config.axes), [seed or config.noise.seed] * n, omega, force_initial_m_s2=force,
                     spans=False)


def settle_s_of(batch) -> float:
    """The longest settling time of the batch's rings [s]."""
    return max(d.settle_time_s for d in batch.designs)


def check_ok(blocks, keep, what: str) -> None:
    from ...physics.samples import STATUS_NAMES, Status

    for block in blocks:
        bad = np.flatnonzero(keep & (block.status != Status.OK))
        if len(bad):
            k = bad[0]
            message = block.status_messages()[k]
            msg = (f'{what}: the {block.axis} ring reports {STATUS_NAMES[int(block.status[k])]} at t = '
                   f'{block.t_s[k]:.3f} s ({message}); the datasheet needs measurements')
            raise ConfigError(msg)


def window(config, omega, average_s, what, force=GRAVITY, settle_s=None):
    """Per ring: the output samples (n,) of a run held at ``omega`` and ``force`` over the averaging window
    after settling (all OK)."""
    batch = triad(config, omega, force)
    settle = settle_s_of(batch) if settle_s is None else settle_s
    times, blocks = batch.advance_blocks(settle + average_s, omega)
    keep = times > settle + 1e-12
    check_ok(blocks, keep, what)
    return np.array([b.estimated_rate_rad_s[keep] for b in blocks])


def bias_free(axis_config) -> str | None:
    """None when the model's physics gives this ring no bias at zero rate, whatever its acceleration or
    temperature (the ideal push-pull ring, or a sense mode that nulls the quadrature, without a damping
    split); otherwise why not (:meth:`.sense_modes.SenseMode.bias_reason`)."""
    if axis_config.imperfections.damping_split_per_s != 0.0:
        return ('a damping split biases the ring through the physics (docs/model.md section 10); its dependence '
                'on acceleration and temperature has no closed form here')
    return axis_config.loops.sense.bias_reason(axis_config)


def designs(config) -> dict:
    """Each ring's design, by axis (what its sense mode predicts is asked of it)."""
    from ...physics.design import design_ring

    return {ax: design_ring(config.for_axis(ax), ax) for ax in config.axes}


def seeds(seed: int, n: int) -> list:
    """``n`` independent seeds in the parameter's range, derived from ``seed``."""
    words = np.random.SeedSequence([seed, 15]).generate_state(n, np.uint32)
    return [int(w % (2**31 - 1)) + 1 for w in words]


def batch_standard_error(series, batches: int = SCALE_FACTOR_BATCHES) -> float:
    """The standard error of the mean of a time ``series`` (n,) by batch means: the scatter of the means of
    ``batches`` consecutive stretches (the last n mod batches samples left out) over sqrt(batches). NaN with
    fewer samples than two batches."""
    series = np.asarray(series, dtype=float)
    k = min(batches, len(series))
    if k < 2:
        return math.nan
    size = len(series) // k
    means = series[:k * size].reshape(k, size).mean(axis=1)
    return float(np.std(means, ddof=1) / math.sqrt(k))


def fit(x, y):
    """Least-squares y = X beta with standard errors: (beta, se)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    dof = len(y) - x.shape[1]
    resid = y - x @ beta
    if dof > 0:
        cov = np.linalg.pinv(x.T @ x) * float(resid @ resid) / dof
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    else:
        se = np.full(x.shape[1], math.nan)
    return beta, se


def adev_relative_error(duration_s: float, tau_s: float) -> float:
    """The approximate 1-sigma relative error of an Allan deviation at ``tau_s`` from a record of
    ``duration_s``: 1 / sqrt(2 (D / tau - 1)) (non-overlapping clusters; IEEE 952 Annex C)."""
    clusters = duration_s / tau_s
    return 1.0 / math.sqrt(2.0 * (clusters - 1.0)) if clusters > 1.0 else math.nan


def finite(x):
    """``x`` as a float, or None where it is None or not finite."""
    return float(x) if x is not None and math.isfinite(x) else None


def rel(value, relative):
    """|value| times a relative error, or None where either is not finite."""
    return abs(value) * relative if value is not None and math.isfinite(value) and math.isfinite(relative) else None


def layer_bias(axis_config, axis, force) -> float:
    """The IEEE 1431 layer's bias at a static specific force ``force`` (3,) [rad/s]."""
    g_row, g2_row = axis_config.acceleration.rows(axis)
    f = np.asarray(force, dtype=float)
    return float(g_row @ f + g2_row @ (f * f))


def dead_zone(axis_config, rate_rad_s: float | None = None) -> str | None:
    """Why ring ``axis_config``'s output does not follow the rate through a line at rates up to ``rate_rad_s``
    [rad/s] (None: at rest): its sense mode's pattern locks below the lock-in threshold (a free pattern with a
    damping split, docs/whole_angle.md section 4); None where it has no dead zone or the rate is above it."""
    from ..whole_angle import lock_in_threshold_rad_s

    lock = lock_in_threshold_rad_s(axis_config)
    if lock <= 0.0 or (rate_rad_s is not None and abs(rate_rad_s) > lock):
        return None
    where = 'at rest' if rate_rad_s is None else f'up to {abs(rate_rad_s):.4g} rad/s'
    return (f'{where} the pattern locks (the lock-in threshold {lock:.4g} rad/s of the damping split): its output '
            'there is the dead zone and the angle-dependent drift, not this figure (the free-pattern test gives '
            'both)')

