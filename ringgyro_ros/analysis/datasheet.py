"""The datasheet of a configured sensor: the standard tests of IEEE Std 952 (the single-axis
interferometric gyro's test procedures, whose Allan analysis every MEMS datasheet uses) and IEEE Std
1431 (Coriolis vibratory gyros: rate table, tumble, temperature, vibration), run on the simulated
sensor, every measured figure beside the one its configuration or the model's closed forms give
(docs/datasheet.md). Pure NumPy; no ROS.

Each test returns :class:`Row` objects (quantity, axis, measured, expected, unit, 1-sigma uncertainty,
note) and the data of its figure. What the tests share:

- one seed (``noise.seed``, or one drawn and reported) for every run of a test: the runs that a figure
  is a difference of (two rate-table levels, two tumble positions, vibration on and off) carry the same
  noise, which cancels in the difference (common random numbers: a separation a laboratory cannot
  make; the Allan and turn-on tests are the ones that measure the noise);
- every run starts on its steady orbit at its rate and specific force and discards the sensor's own
  settling time (transients decayed by 1e-4) before it averages;
- the configured vibration is an environment, not a property of the part: every test runs without it,
  the vibration test with its own sine;
- the vibration test runs the carrier fidelity (the issue's "integrated by the carrier at full
  rate"); the others the configured fidelity; the bandwidth test runs with the noise off (a transfer
  figure, as ``ringgyro_analyze bode``).
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..errors import ConfigError
from ..physics import noise as noise_mod
from ..physics.settings import (
    AXES,
    AXIS_INDEX,
    PLANE_AXES,
    STANDARD_GRAVITY_M_S2,
    VIBRATION_SUPPORT_FRACTION,
)

G = STANDARD_GRAVITY_M_S2
GRAVITY = (0.0, 0.0, STANDARD_GRAVITY_M_S2)
AXIS_NAMES = ('x', 'y', 'z')
RATE_TABLE_FRACTIONS = (0.01, 0.03, 0.1, 0.3, 0.6, 0.9)
"""Rate-table levels as fractions of the range, each with both signs (and zero)."""
QUICK_RATE_TABLE_FRACTIONS = (0.05, 0.3, 0.9)
SCALE_FACTOR_RATE_FRACTION = 0.25
"""The rate of the scale-factor runs of the vibration and temperature tests, as a fraction of the range
(about every axis at once)."""
BANDWIDTH_AMPLITUDE_RAD_S = 0.1
BANDWIDTH_LOW_HZ = 0.5
"""The lowest frequency of the sine-response test [Hz]: the DC gain and the group delay are read there."""
BANDWIDTH_BREAKPOINTS_PER_PERIOD = 256
"""The sine's breakpoints per period (both fidelities take them exactly; linear between them the sine's
fundamental is sinc^2(1/256) = 1 - 5e-5 of itself, with no phase error)."""
BANDWIDTH_BISECTIONS = 8
"""Further measured frequencies that bisect (geometrically) the interval where the output crosses -3 dB..."""
BANDWIDTH_RESOLUTION = 1.005
"""... until its ends are this close (a ratio): the crossing is then interpolated to about 0.1 %."""
SETTLE_TIME_CONSTANTS = 12.0
"""Each sine-response run discards this many sense time constants (as ``ringgyro_analyze bode``)."""
TEMPERATURE_BIN_S = 0.5
"""The temperature ramp is fitted on means over bins this long [s] (their noise is independent)."""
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
        from . import allan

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
        from ..physics.quantities import TEMPERATURE_RANGE_K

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


# ---- shared ---------------------------------------------------------------------------------------------

def prepared(config):
    """``config`` as the tests run it: the seed fixed (drawn if 0) and no configured vibration."""
    seed = noise_mod.resolve_seed(config.noise.seed)
    return dataclasses.replace(config, noise=dataclasses.replace(config.noise, seed=seed),
                               vibration=dataclasses.replace(config.vibration, sine_hz=(), sine_amplitude_m_s2=(),
                                                             random_psd_m2_s4_hz=(0.0, 0.0, 0.0)))


def _triad(config, omega=(0.0, 0.0, 0.0), force=GRAVITY, seed=None):
    from ..physics.batch import RingBatch

    n = len(config.axes)
    return RingBatch([config] * n, list(config.axes), [seed or config.noise.seed] * n, omega, force_initial_m_s2=force)


def _settle_s(batch) -> float:
    return max(d.settle_time_s for d in batch.designs)


def _check_ok(blocks, keep, what: str) -> None:
    from ..physics.samples import STATUS_NAMES, Status

    for block in blocks:
        bad = np.flatnonzero(keep & (block.status != Status.OK))
        if len(bad):
            k = bad[0]
            message = block.status_messages()[k]
            msg = (f'{what}: the {block.axis} ring reports {STATUS_NAMES[int(block.status[k])]} at t = '
                   f'{block.t_s[k]:.3f} s ({message}); the datasheet needs measurements')
            raise ConfigError(msg)


def _window(config, omega, average_s, what, force=GRAVITY, settle_s=None):
    """Per ring: the output samples (n,) of a run held at ``omega`` and ``force`` over the averaging window
    after settling (all OK)."""
    batch = _triad(config, omega, force)
    settle = _settle_s(batch) if settle_s is None else settle_s
    times, blocks = batch.advance_blocks(settle + average_s, omega)
    keep = times > settle + 1e-12
    _check_ok(blocks, keep, what)
    return np.array([b.estimated_rate_rad_s[keep] for b in blocks])


def bias_free(axis_config) -> str | None:
    """None when the model's physics gives this ring no bias at zero rate, whatever its acceleration or
    temperature (the ideal push-pull ring, or force-to-rebalance without a damping split); otherwise why not."""
    imp, t = axis_config.imperfections, axis_config.temperature
    if imp.damping_split_per_s != 0.0:
        return ('a damping split biases the ring through the physics (docs/model.md section 10); its dependence '
                'on acceleration and temperature has no closed form here')
    if axis_config.loops.sense_mode != 'force_rebalance' and (imp.frequency_split_hz or t.split_coefficient_hz_per_k):
        return ('open loop with a frequency split, quadrature turns into bias as the sense mode detunes '
                '(docs/model.md sections 10, 13); that share has no closed form here')
    return None


def _open_loop_matched(axis_config) -> str | None:
    """None when the open-loop scale factor follows the closed form c_ref / c(T) (matched modes)."""
    imp, t = axis_config.imperfections, axis_config.temperature
    if imp.frequency_split_hz or t.split_coefficient_hz_per_k or imp.damping_split_per_s:
        return 'open loop with a mode split: its scale factor over temperature has no closed form here'
    return None


def physical_scale_factor(axis_config, temperature_k) -> float | None:
    """The physics' share of the scale factor at die temperature ``temperature_k`` [K] (1 at the reference):
    force-to-rebalance reads the rebalance force, which equals the Coriolis force whatever the ring's
    frequency and damping (docs/model.md section 11): 1. Open loop, matched modes, the estimate scales as
    the design's damping coefficient over the ring's, c = 2 zeta omega0 m0: 1 / ((1 + d dT) sqrt(1 + a dT))
    with the modulus and damping tempcos a, d (section 10). None where neither applies."""
    if axis_config.loops.sense_mode == 'force_rebalance':
        return 1.0
    if _open_loop_matched(axis_config) is not None:
        return None
    t = axis_config.temperature
    dt = temperature_k - t.reference_k
    return 1.0 / ((1.0 + t.damping_coefficient_per_k * dt) * math.sqrt(1.0 + t.modulus_coefficient_per_k * dt))


def _seeds(seed: int, n: int) -> list:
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


def _fit(x, y):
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


# ---- static: Allan deviation (IEEE 952) ------------------------------------------------------------------

def flicker_processes(noise_config, output_rate_hz) -> tuple:
    """(corner frequencies [Hz], variance each [(rad/s)^2]) of the bias-instability model's Gauss-Markov
    sum as docs/model.md section 9 states it (two per decade over 1e-5 Hz .. min(10 Hz, f_out / 4), each
    of variance B^2 ln 10 / (pi d))."""
    b = noise_config.bias_instability_rad_s if noise_config.enabled else 0.0
    lo, hi = noise_mod.FLICKER_BAND_HZ
    hi = min(hi, 0.25 * output_rate_hz)
    if b <= 0.0 or hi <= lo:
        return np.zeros(0), 0.0
    decades = math.log10(hi / lo)
    count = max(2, int(round(decades * noise_mod.FLICKER_PER_DECADE)) + 1)
    per_decade = (count - 1) / decades
    return np.logspace(math.log10(lo), math.log10(hi), count), b * b * math.log(10.0) / (math.pi * per_decade)


def rebalance_white_avar(design, taus) -> np.ndarray:
    """The Allan variance of the white noise under force-to-rebalance [(rad/s)^2] at ``taus`` [s]:
    sigma^2 = 2 int S(f) sin^4(pi f tau) / (pi f tau)^2 df over the one-sided rate PSD, the Brownian N^2
    through the sampled loop (``loops.loop_response``, docs/model.md section 11) and the pickoff's N_p^2
    through (1 + j 2 pi f / lambda) times it (it enters on the measured error; white at low frequency)."""
    from ..physics import loops

    thermal, pickoff = design.angle_random_walk()
    tau = np.atleast_1d(np.asarray(taus, dtype=float))
    kp, ki = design.loop_gains['ftr']
    lam = design.decay_rate_per_s
    f = np.geomspace(1e-3 / tau.max(), 1.0 / design.interval_s, 6000)
    h2 = np.abs(loops.loop_response(f, lam, design.interval_s, kp, ki)) ** 2
    psd = 2.0 * h2 * (thermal ** 2 + pickoff ** 2 * (1.0 + (2.0 * math.pi * f / lam) ** 2 if lam > 0 else 1.0))
    out = np.empty(len(tau))
    for k, t in enumerate(tau):
        x = math.pi * f * t
        kernel = np.where(x < 20.0, np.sin(np.minimum(x, 20.0)) ** 4, 0.375) / x ** 2
        out[k] = 2.0 * np.trapezoid(psd * kernel, f)
    return out


def analytic_adev(design, axis_config, taus) -> np.ndarray:
    """The Allan deviation the configured noise gives [rad/s] at ``taus`` [s]: the white rate noise N seen
    through the open-loop sense pole (force-to-rebalance: through the loop, :func:`rebalance_white_avar`),
    the pickoff's white part, the flicker's Gauss-Markov sum (each v (2x - 3 + 4 e^-x - e^-2x) / x^2,
    x = lambda tau) and the rate random walk K^2 tau / 3."""
    from .allan import markov_white_adev

    tau = np.asarray(taus, dtype=float)
    thermal, pickoff = design.angle_random_walk()
    if axis_config.loops.sense_mode == 'force_rebalance':
        var = rebalance_white_avar(design, tau)
    else:
        pole = design.sense_pole()
        var = markov_white_adev(thermal, pole.real, tau, pole.imag) ** 2 + pickoff ** 2 / tau
    corners, v = flicker_processes(axis_config.noise, axis_config.output_rate_hz)
    for f in corners:
        x = 2.0 * math.pi * f * tau
        var = var + v * (2.0 * x - 3.0 + 4.0 * np.exp(-x) - np.exp(-2.0 * x)) / x ** 2
    k = axis_config.noise.rate_random_walk_rad_s2_rthz if axis_config.noise.enabled else 0.0
    return np.sqrt(var + k * k * tau / 3.0)


def adev_relative_error(duration_s: float, tau_s: float) -> float:
    """The approximate 1-sigma relative error of an Allan deviation at ``tau_s`` from a record of
    ``duration_s``: 1 / sqrt(2 (D / tau - 1)) (non-overlapping clusters; IEEE 952 Annex C)."""
    clusters = duration_s / tau_s
    return 1.0 / math.sqrt(2.0 * (clusters - 1.0)) if clusters > 1.0 else math.nan


def static_allan(config, d: Durations, progress=None) -> TestResult:
    from . import allan

    title = 'Static: Allan deviation'
    method = (f'{d.allan_s:g} s at rest in 1 g after 1 s of settling, {config.fidelity} fidelity, at the output '
              f'rate {config.output_rate_hz:g} Hz; overlapping Allan deviation, IEEE Std 952 slopes (N at 1 s of '
              'the -1/2 line, B from the floor / 0.664, K at 3 s of the +1/2 line), read where at least 10 '
              'clusters exist.')
    rows = []
    if not config.noise.enabled:
        for ax in config.axes:
            for q, unit in (('angle_random_walk', 'rad/s/sqrt(Hz)'), ('bias_instability', 'rad/s'),
                            ('rate_random_walk', 'rad/s/sqrt(s)')):
                rows.append(Row(q, ax, None, 0.0, unit, note='noise.enabled is false: a noise-free sensor has no '
                                'Allan deviation'))
        return TestResult('allan', title, method, rows, {})
    tau0, data, sensor = allan.simulate_static(config, d.allan_s, progress=progress)
    curves = {}
    for i, ax in enumerate(config.axes):
        cfg = config.for_axis(ax)
        design = sensor.designs[i]
        taus, sig, _ = allan.overlapping_adev(data[ax], tau0)
        fit = allan.fit_figures(taus, sig, duration_s=len(data[ax]) * tau0)
        thermal, pickoff = design.angle_random_walk()
        n_exp = math.hypot(thermal, pickoff)
        b_exp = cfg.noise.bias_instability_rad_s
        k_exp = cfg.noise.rate_random_walk_rad_s2_rthz
        curves[ax] = (taus, sig, analytic_adev(design, cfg, taus), fit)
        deg = math.degrees(1.0) * 60.0
        rows.append(Row('angle_random_walk', ax, _finite(fit.arw_rad_s_rthz), n_exp, 'rad/s/sqrt(Hz)',
                        _rel(fit.arw_rad_s_rthz, adev_relative_error(d.allan_s, 1.0)),
                        f'{fit.arw_rad_s_rthz * deg:.4g} deg/sqrt(h) (expected {n_exp * deg:.4g}): thermomechanical '
                        f'{thermal:.3g} and pickoff {pickoff:.3g} in quadrature (docs/model.md section 9)'))
        tau_b = fit.tau_min_s
        # what the slope method reads off the configured noise's own curve: its minimum over 0.664, where
        # it has one inside the record (flicker alone: about B; white and rate random walk alone: where they
        # meet, sqrt(2 N K / sqrt(3)))
        fine = np.geomspace(taus[0], d.allan_s / allan.MIN_CLUSTERS, 400)
        curve = analytic_adev(design, cfg, fine)
        k_min = int(np.argmin(curve))
        interior = 0 < k_min < len(fine) - 1
        if interior and (b_exp > 0.0 or k_exp > 0.0):
            b_read = float(curve[k_min]) / allan.BIAS_INSTABILITY_FACTOR
            how = (f'the configured noise\'s Allan minimum {curve[k_min]:.3g} rad/s at tau = {fine[k_min]:.3g} s over '
                   f'0.664 (configured B = {b_exp:.3g})')
        else:
            b_read, how = b_exp, 'the configured noise.bias_instability_rad_s'
        if math.isfinite(fit.bias_instability_rad_s):
            note = f'{fit.bias_instability_deg_h:.4g} deg/h, floor at tau = {tau_b:.3g} s; expected: {how}'
        elif b_exp > 0.0 and not interior:
            tau_star = (n_exp / (allan.BIAS_INSTABILITY_FACTOR * b_exp)) ** 2
            note = (f'no floor up to tau = {d.allan_s / allan.MIN_CLUSTERS:.3g} s: the white noise still dominates '
                    f'(it meets 0.664 B at tau* = {tau_star:.3g} s; record at least 10 tau*)')
        elif b_read > 0.0:
            note = f'no floor found in the record; expected: {how}'
        else:
            note = 'none configured (noise.bias_instability_rad_s 0) and no floor in the record'
        rows.append(Row('bias_instability', ax, _finite(fit.bias_instability_rad_s), b_read, 'rad/s',
                        _rel(fit.bias_instability_rad_s, adev_relative_error(d.allan_s, tau_b)), note))
        if math.isfinite(fit.rrw_rad_s2_rthz):
            note = f'{math.degrees(fit.rrw_rad_s2_rthz) * 3600 * 60:.4g} deg/h/sqrt(h) (expected ' \
                   f'{math.degrees(k_exp) * 3600 * 60:.4g})'
            u = _rel(fit.rrw_rad_s2_rthz, adev_relative_error(d.allan_s, d.allan_s / allan.MIN_CLUSTERS))
        else:
            note = ('none configured and no +1/2 slope in the record' if k_exp == 0.0 else
                    'no +1/2 slope within the record: it rises above the other terms later; record longer')
            u = None
        rows.append(Row('rate_random_walk', ax, _finite(fit.rrw_rad_s2_rthz), k_exp, 'rad/s/sqrt(s)', u, note))
    return TestResult('allan', title, method, rows, {'curves': curves, 'seed': sensor.seed})


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _rel(value, rel):
    return abs(value) * rel if value is not None and math.isfinite(value) and math.isfinite(rel) else None


# ---- turn-on bias (IEEE 1431 bias repeatability) --------------------------------------------------------

def mean_noise_variance(design, axis_config, settle_s: float, average_s: float) -> float:
    """The variance of a T-mean of the output at rest that the configured in-run noise gives [(rad/s)^2]:
    white N^2 / T (open loop: through the sense pole, N^2 / T (1 - (1 - e^-x) / x), x = lambda T), each
    stationary Gauss-Markov process of the flicker 2 v (x - 1 + e^-x) / x^2, and the rate random walk from 0,
    K^2 (t0 + T / 3) for a window starting at t0."""
    if not axis_config.noise.enabled:
        return 0.0
    thermal, pickoff = design.angle_random_walk()
    t = average_s
    if axis_config.loops.sense_mode == 'force_rebalance':
        var = (thermal ** 2 + pickoff ** 2) / t
    else:
        x = design.sense_pole().real * t
        var = thermal ** 2 / t * (1.0 - (1.0 - math.exp(-x)) / x) + pickoff ** 2 / t
    corners, v = flicker_processes(axis_config.noise, axis_config.output_rate_hz)
    for f in corners:
        x = 2.0 * math.pi * f * t
        var += 2.0 * v * (x - 1.0 + math.exp(-x)) / x ** 2
    k = axis_config.noise.rate_random_walk_rad_s2_rthz
    return var + k * k * (settle_s + t / 3.0)


def _layer_bias(axis_config, axis, force) -> float:
    """The IEEE 1431 layer's bias at a static specific force ``force`` (3,) [rad/s]."""
    g_row, g2_row = axis_config.acceleration.rows(axis)
    f = np.asarray(force, dtype=float)
    return float(g_row @ f + g2_row @ (f * f))


def turn_on(config, d: Durations, progress=None) -> TestResult:
    from .. import kernel
    from ..physics.batch import RingBatch

    title = 'Turn-on bias (repeatability)'
    method = (f'{d.starts} starts, each from its own seed (derived from the run\'s), at rest in 1 g; each start\'s '
              f'bias is the mean over {d.average_s:g} s after the sensor\'s settling time. Repeatability: the '
              'standard deviation over the starts (IEEE Std 1431). Expected: the configured 1-sigma '
              'triad.turn_on_bias_rad_s and, in quadrature, the scatter the in-run noise gives a '
              f'{d.average_s:g} s mean (white, flicker and rate random walk in closed form).')
    axes = list(config.axes)
    seeds = _seeds(config.noise.seed, d.starts)
    threads = max(1, min(kernel.MAX_THREADS, 4))
    batch = RingBatch([config] * (len(axes) * d.starts), axes * d.starts, [s for s in seeds for _ in axes],
                      threads=threads)
    settle = _settle_s(batch)
    times, blocks = batch.advance_blocks(settle + d.average_s, (0.0, 0.0, 0.0))
    keep = times > settle + 1e-12
    _check_ok(blocks, keep, 'turn-on test')
    means = np.array([b.estimated_rate_rad_s[keep].mean() for b in blocks]).reshape(d.starts, len(axes))
    rows = []
    for i, ax in enumerate(axes):
        cfg = config.for_axis(ax)
        design = batch.designs[i]
        sigma_to = cfg.triad.turn_on_sigma_rad_s(ax)
        run_var = mean_noise_variance(design, cfg, settle, d.average_s)
        expected = math.sqrt(sigma_to ** 2 + run_var)
        measured = float(np.std(means[:, i], ddof=1))
        rows.append(Row('turn_on_bias_repeatability', ax, measured, expected, 'rad/s',
                        measured / math.sqrt(2.0 * (d.starts - 1)),
                        f'configured {sigma_to:.3g} (1 sigma), in-run noise of the mean {math.sqrt(run_var):.3g}'))
        problem = bias_free(cfg)
        dt = cfg.temperature.delta_k
        expected_bias = (_layer_bias(cfg, ax, GRAVITY) + cfg.temperature.bias_coefficient_rad_s_per_k * dt
                         if problem is None else None)
        rows.append(Row('bias', ax, float(np.mean(means[:, i])), expected_bias, 'rad/s',
                        measured / math.sqrt(d.starts),
                        'mean over the starts, at rest in 1 g at temperature.k: the IEEE 1431 layer at (0, 0, g) and '
                        'the bias tempco; the physics of this ring gives none' if problem is None else problem))
    return TestResult('turn_on', title, method, rows, {'means': means, 'axes': axes})


# ---- rate table: scale factor, nonlinearity, asymmetry, cross-axis (IEEE 952 / 1431) ---------------------

def rate_table(config, d: Durations, progress=None) -> TestResult:
    title = 'Rate table: scale factor, nonlinearity, asymmetry, cross-axis'
    fs = config.range_rad_s
    levels = np.array(sorted({0.0, *(s * f * fs for f in d.rate_fractions for s in (1.0, -1.0))}))
    method = (f'{len(levels)} rates from -{max(d.rate_fractions):g} to +{max(d.rate_fractions):g} of the '
              f'{math.degrees(fs):.4g} deg/s range about each body axis in turn, at rest in 1 g, each a run from '
              f'the same seed started on its steady orbit, averaged over {d.average_s:g} s after settling. Per ring '
              'and input axis a least-squares line: its slope on the ring\'s own axis is the scale factor (error: '
              'slope - 1), on the others the cross-axis sensitivity (slope over the own slope); nonlinearity: '
              'the largest residual from the own-axis line over the full-scale output (IEEE Std 952); '
              'asymmetry: the slopes of lines through the positive and through the negative levels (zero '
              'included), their difference over the slope. The scale factor\'s 1σ: the scatter of the slopes '
              f'fitted on {SCALE_FACTOR_BATCHES} consecutive sub-windows, over sqrt({SCALE_FACTOR_BATCHES}) (batch '
              'means; it holds the noise the levels share, which the line\'s residuals do not show), and the '
              'line\'s standard error, in quadrature.')
    axes = list(config.axes)
    samples = []
    count = 0
    for inp in AXIS_NAMES:
        for r in levels:
            omega = np.array(AXES[inp]) * r
            samples.append(_window(config, omega, d.average_s, f'rate table at {r:.4g} rad/s about {inp}'))
            count += 1
            if progress is not None:
                progress(count, 3 * len(levels))
    n_samples = min(s.shape[1] for s in samples)
    series = np.array([s[:, :n_samples] for s in samples]).reshape(3, len(levels), len(axes), n_samples)
    series = series.transpose(2, 0, 1, 3)              # (ring, input axis, level, sample)
    out = series.mean(axis=3)
    centred = levels - levels.mean()
    slope_weights = centred / float(centred @ centred)  # the least-squares slope as a weighted sum of the levels
    rows, residuals = [], {}
    x = np.column_stack([levels, np.ones_like(levels)])
    for i, ax in enumerate(axes):
        cfg = config.for_axis(ax)
        j = AXIS_INDEX[ax]
        m = cfg.triad.misalignment
        slopes, ses = np.zeros(3), np.zeros(3)
        for jj in range(3):
            beta, se = _fit(x, out[i, jj])
            slopes[jj], ses[jj] = beta[0], se[0]
        own = slopes[j]
        beta, _ = _fit(x, out[i, j])
        resid = out[i, j] - x @ beta
        residuals[ax] = resid / (abs(own) * fs * max(d.rate_fractions))
        dt = cfg.temperature.delta_k
        phys = physical_scale_factor(cfg, cfg.temperature.k)
        m_ii = m[3 * j + j]
        kf = forcer_gain(cfg, ax, [GRAVITY])
        if phys is not None and kf is not None:
            phys /= float(kf[0])          # the forcers' gap in 1 g: the ring sags on its support
        expected_sf = (None if phys is None else
                       cfg.triad.scale_factor(ax) * (1.0 + m_ii) * (1.0 + cfg.temperature.scale_factor_coefficient_per_k
                                                                    * dt) * phys - 1.0)
        if cfg.loops.sense_mode == 'force_rebalance':
            share = (f'the physics: the forcers\' gain in 1 g, {phys - 1.0:+.3g} (docs/model.md section 13); the '
                     'model\'s own scale factor is exact to 3e-7 (section 11)') if phys is not None else ''
        else:
            share = (f'the physics: c_ref / c(T), {phys - 1.0:+.3g}; open loop the model\'s own scale factor is exact '
                     'to about 1e-5 (docs/model.md section 11)') if phys is not None else ''
        # the slope at every sample (linear in the outputs: its mean is the slope), its standard error by batch
        # means, with the line's own in quadrature
        se_batch = batch_standard_error(slope_weights @ series[i, j])
        se_sf = float(math.hypot(ses[j], se_batch)) if math.isfinite(se_batch) else float(ses[j])
        rows.append(Row('scale_factor_error', ax, float(own - 1.0), expected_sf, '-', se_sf,
                        '(1 + triad.scale_factor_error)(1 + M_ii)(1 + tempco dT) times the physics\' share, - 1; '
                        + share if phys is not None else _open_loop_matched(cfg)))
        nl = float(np.max(np.abs(residuals[ax])))
        rows.append(Row('scale_factor_nonlinearity', ax, nl, 0.0, 'of full scale', None,
                        'no nonlinear term is configured; under force-to-rebalance the model is linear to 1e-8, open '
                        'loop with gamma to about 4e-5 (docs/model.md section 11)'))
        pos, neg = levels >= 0.0, levels <= 0.0
        bp, _ = _fit(x[pos], out[i, j, pos])
        bn, _ = _fit(x[neg], out[i, j, neg])
        rows.append(Row('scale_factor_asymmetry', ax, float((bp[0] - bn[0]) / own), 0.0, '-', None,
                        'no term of the model is even in rate at the output'))
        for jj, inp in enumerate(AXIS_NAMES):
            if jj == j:
                continue
            expected = m[3 * j + jj] / (1.0 + m_ii)
            rows.append(Row('cross_axis_sensitivity', f'{ax}{inp}', float(slopes[jj] / own), expected, '-',
                            float(ses[jj] / abs(own)),
                            f'the {ax} ring\'s output per rate about {inp}, over its scale factor: '
                            f'M[{ax}][{inp}] / (1 + M[{ax}][{ax}]) (triad.misalignment)'))
    return TestResult('rate_table', title, method, rows,
                      {'levels': levels, 'residuals': residuals, 'full_scale': fs * max(d.rate_fractions)})


# ---- tumble in gravity: g- and g^2-sensitivity (IEEE 1431) -----------------------------------------------

def tumble(config, d: Durations, progress=None) -> TestResult:
    title = 'Tumble in gravity: g- and g^2-sensitivity'
    method = (f'At zero rate, the specific force +g and -g along each body axis in turn and, as a reference, 0 '
              f'(free fall, which a simulation can hold and a laboratory cannot); each position a run from the '
              f'same seed, averaged over {d.average_s:g} s after settling. g-sensitivity of ring i to axis j: '
              '(out(+g e_j) - out(-g e_j)) / 2g; g^2-sensitivity: ((out(+g e_j) + out(-g e_j)) / 2 - out(0)) / g^2 '
              '(IEEE Std 1431\'s acceleration-sensitive drift terms).')
    axes = list(config.axes)
    zero = _window(config, (0.0, 0.0, 0.0), d.average_s, 'tumble at 0 g', force=(0.0, 0.0, 0.0))
    plus, minus = {}, {}
    for j, inp in enumerate(AXIS_NAMES):
        e = np.array(AXES[inp]) * G
        plus[inp] = _window(config, (0.0, 0.0, 0.0), d.average_s, f'tumble at +g along {inp}', force=e)
        minus[inp] = _window(config, (0.0, 0.0, 0.0), d.average_s, f'tumble at -g along {inp}', force=-e)
        if progress is not None:
            progress(j + 1, 3)
    rows = []
    n = zero.shape[1]
    for i, ax in enumerate(axes):
        cfg = config.for_axis(ax)
        k = AXIS_INDEX[ax]
        problem = bias_free(cfg)
        ga = cfg.acceleration.g_sensitivity_rad_s_per_m_s2
        g2a = cfg.acceleration.g2_sensitivity_rad_s_per_m2_s4
        for j, inp in enumerate(AXIS_NAMES):
            diff = plus[inp][i] - minus[inp][i]
            summ = 0.5 * (plus[inp][i] + minus[inp][i]) - zero[i]
            note = ('acceleration.g_sensitivity_rad_s_per_m_s2 (the IEEE 1431 layer); the physics of this ring adds '
                    'none at zero rate (docs/model.md section 13)' if problem is None else problem)
            rows.append(Row('g_sensitivity', f'{ax}{inp}', float(diff.mean() / (2 * G)),
                            ga[3 * k + j] if problem is None else None, 'rad/s/(m/s^2)',
                            float(diff.std() / math.sqrt(n) / (2 * G)), note))
            note2 = ('acceleration.g2_sensitivity_rad_s_per_m2_s4; the push-pull pairs\' quadratic term reaches no '
                     'bias at zero rate' if problem is None else problem)
            rows.append(Row('g2_sensitivity', f'{ax}{inp}', float(summ.mean() / G ** 2),
                            g2a[3 * k + j] if problem is None else None, 'rad/s/(m/s^2)^2',
                            float(summ.std() / math.sqrt(n) / G ** 2), note2))
    return TestResult('tumble', title, method, rows, {})


# ---- vibration: rectification (IEEE 1431) -----------------------------------------------------------------

def forcer_gain(axis_config, axis, force_m_s2) -> np.ndarray | None:
    """The rebalance forcers' first-harmonic gain at specific forces ``force_m_s2`` (n, 3), relative to the
    centred ring [-] (docs/model.md section 13): the pair at 45 and 225 deg in the ring's plane, each
    a_j / g_j^2 with the gap g_j = d - t . (cos theta_j, sin theta_j), the ring's quasi-static translation
    t = offset - (m / k) (e_k . f) along its plane axes (support stiffness k (1 +- m_k / 2)), the areas with
    their n = 1 tolerance. None unless force-to-rebalance on the push_pull layout (the forcers' geometry)."""
    if axis_config.loops.sense_mode != 'force_rebalance' or axis_config.electrodes.layout != 'push_pull':
        return None
    ring, imp, e = axis_config.ring, axis_config.imperfections, axis_config.electrodes
    f = np.atleast_2d(np.asarray(force_m_s2, dtype=float))
    off = (imp.center_offset_m * math.cos(math.radians(imp.center_offset_axis_deg)),
           imp.center_offset_m * math.sin(math.radians(imp.center_offset_axis_deg)))
    trans = []
    for k, (sign, plane) in enumerate(zip((1.0, -1.0), PLANE_AXES[axis])):
        kt = ring.translation_stiffness_n_m * (1.0 + sign * 0.5 * imp.translation_stiffness_mismatch)
        compliance = ring.mass_kg / kt if kt > 0.0 else 0.0
        trans.append(off[k] - compliance * (f @ np.asarray(plane)))
    gain = np.zeros(len(f))
    for theta_deg in (45.0, 225.0):
        th = math.radians(theta_deg)
        area = 1.0 + imp.electrode_area_mismatch * math.cos(th - math.radians(imp.electrode_area_axis_deg))
        gap = e.gap_m - (trans[0] * math.cos(th) + trans[1] * math.sin(th))
        gain += area / gap ** 2
    return gain / (2.0 / e.gap_m ** 2)


VIBRATION_PHASES = 720
"""Points per period of the closed form's average over the sine."""


def vibration_scale_factor_change(axis_config, axis, amplitude_m_s2, hz) -> float | None:
    """The force-to-rebalance scale factor's change under the sine ``amplitude_m_s2`` (3,) at ``hz`` in 1 g,
    against 1 g alone: above the loop's bandwidth the loop sees the mean forcer gain, kf(g) / <kf(g + a sin)>
    - 1; below it, it follows, <kf(g) / kf(g + a sin)> - 1 (the two agree to leading order, -3 <D^2> / gap^2)."""
    phase = np.linspace(0.0, 2.0 * math.pi, VIBRATION_PHASES, endpoint=False)
    forces = np.asarray(GRAVITY) + np.sin(phase)[:, None] * np.asarray(amplitude_m_s2)[None, :]
    kf = forcer_gain(axis_config, axis, forces)
    if kf is None:
        return None
    ref = forcer_gain(axis_config, axis, [GRAVITY])[0]
    if hz >= axis_config.loops.bandwidth_hz:
        return float(ref / np.mean(kf) - 1.0)
    return float(np.mean(ref / kf) - 1.0)


def vibration(config, d: Durations, progress=None) -> TestResult:
    title = 'Vibration: rectification'
    fs = config.range_rad_s
    w = SCALE_FACTOR_RATE_FRACTION * fs
    a = d.vibration_m_s2
    method = (f'Carrier fidelity. A sine of {a:g} m/s^2 ({a / G:.3g} g) at {d.vibration_hz:g} Hz added to 1 g along '
              f'each body axis in turn, at zero rate and at {w:.4g} rad/s about every axis, each against the same '
              f'run without vibration (the same seed), averaged over {d.average_s:g} s after settling. Rectification: '
              'the bias change over the vibration\'s mean square a^2 / 2 (rad/s per (m/s^2)^2, IEEE Std 1431\'s '
              'g^2 term under vibration); the scale factor\'s change: the change of (out(rate) - out(0)) / rate.')
    carrier = dataclasses.replace(config, fidelity='carrier')
    omega = np.array([w, w, w])

    def runs(vib):
        c = carrier if vib is None else dataclasses.replace(carrier, vibration=vib)
        zero = _window(c, (0.0, 0.0, 0.0), d.average_s, 'vibration test')
        rate = _window(c, omega, d.average_s, 'vibration test')
        return zero, rate

    ref0, refw = runs(None)
    rows, fig = [], {'bias': {}, 'sf': {}, 'bias_expected': {}, 'sf_expected': {}}
    axes = list(config.axes)
    for j, inp in enumerate(AXIS_NAMES):
        amp = np.array(AXES[inp]) * a
        vib = dataclasses.replace(carrier.vibration, sine_hz=(d.vibration_hz,), sine_amplitude_m_s2=tuple(amp),
                                  random_psd_m2_s4_hz=(0.0, 0.0, 0.0))
        z, r = runs(vib)
        if progress is not None:
            progress(j + 1, 3)
        for i, ax in enumerate(axes):
            cfg = config.for_axis(ax)
            k = AXIS_INDEX[ax]
            dbias = z[i] - ref0[i]
            dsf = ((r[i] - z[i]) - (refw[i] - ref0[i])) / (refw[i] - ref0[i]).mean()
            problem = bias_free(cfg)
            g2 = cfg.acceleration.g2_sensitivity_rad_s_per_m2_s4[3 * k + j]
            mean_square = 0.5 * a * a
            rect = float(dbias.mean() / mean_square)
            rows.append(Row('vibration_rectification', f'{ax}{inp}', rect, g2 if problem is None else None,
                            'rad/s/(m/s^2)^2', float(dbias.std() / math.sqrt(len(dbias)) / mean_square),
                            f'bias change {dbias.mean():.3g} rad/s; expected: acceleration.g2_sensitivity (the layer '
                            'takes the vibration\'s mean square), the physics none at zero rate' if problem is None
                            else problem))
            expected = vibration_scale_factor_change(cfg, ax, amp, d.vibration_hz)
            reason = ('the forcer pair\'s mean gain under the ring\'s translation, in closed form (docs/model.md '
                      'section 13)' if expected is not None else
                      'open loop: the sense detuning under vibration has no closed form here')
            rows.append(Row('vibration_scale_factor_change', f'{ax}{inp}', float(dsf.mean()), expected, '-',
                            float(dsf.std() / math.sqrt(len(dsf))), reason))
            fig['bias'][(ax, inp)] = float(dbias.mean())
            fig['bias_expected'][(ax, inp)] = None if problem is not None else g2 * mean_square
            fig['sf'][(ax, inp)] = float(dsf.mean())
            fig['sf_expected'][(ax, inp)] = expected
    fig.update({'axes': axes, 'hz': d.vibration_hz, 'amplitude': a})
    return TestResult('vibration', title, method, rows, fig)


# ---- temperature ramp: bias and scale factor over temperature (IEEE 1431) --------------------------------

def die_temperature(knots_s, ambient_k, initial_k, tau_s, times_s) -> tuple:
    """(die temperature [K], its rate [K/s]) at ``times_s`` behind the piecewise-linear ambient (knots
    ``knots_s``, ``ambient_k``), a first-order lag of time constant ``tau_s`` (0: the ambient) from
    ``initial_k``: on a piece with ambient a0 + R t, T = a0 + R t - R tau + (T0 - a0 + R tau) e^{-t / tau}."""
    t = np.asarray(times_s, dtype=float)
    die = np.empty(len(t))
    rate = np.empty(len(t))
    temp0 = initial_k
    for k in range(len(knots_s) - 1):
        a0, a1, ta, tb = ambient_k[k], ambient_k[k + 1], knots_s[k], knots_s[k + 1]
        slope = (a1 - a0) / (tb - ta) if tb > ta else 0.0
        sel = (t >= ta) & (t <= tb) if k == 0 else (t > ta) & (t <= tb)
        s = t[sel] - ta
        if tau_s > 0.0:
            c = temp0 - a0 + slope * tau_s
            die[sel] = a0 + slope * s - slope * tau_s + c * np.exp(-s / tau_s)
            rate[sel] = slope - c / tau_s * np.exp(-s / tau_s)
            temp0 = a1 - slope * tau_s + c * math.exp(-(tb - ta) / tau_s)
        else:
            die[sel] = a0 + slope * s
            rate[sel] = slope
            temp0 = a1
    return die, rate


def _ramp_profile(config, d: Durations):
    t = config.temperature
    lo, hi = t.reference_k - d.temperature_span_k, t.reference_k + d.temperature_span_k
    hold0 = max(1.0, 2.0 * d.average_s)
    ramp = (hi - lo) / d.temperature_rate_k_s
    hold1 = d.temperature_hold_time_constants * t.time_constant_s
    knots = np.array([0.0, hold0, hold0 + ramp, hold0 + ramp + hold1])
    return knots, np.array([lo, lo, hi, hi])


def temperature_ramp(config, d: Durations, progress=None) -> TestResult:
    title = 'Temperature ramp: bias and scale factor over temperature'
    t = config.temperature
    knots, ambient = _ramp_profile(config, d)
    fs = config.range_rad_s
    w = SCALE_FACTOR_RATE_FRACTION * fs
    method = (f'The ambient held at {ambient[0]:g} K (the die there from the start) for {knots[1]:g} s, ramped at '
              f'{d.temperature_rate_k_s:g} K/s to {ambient[-1]:g} K and held {knots[3] - knots[2]:g} s '
              f'({d.temperature_hold_time_constants:g} die time constants of {t.time_constant_s:g} s): once at zero '
              f'rate, once at {w:.4g} rad/s about every axis, and once at zero rate with the ambient held at the '
              'start, all from the same seed. The die temperature is the exact first-order lag behind the ambient. '
              f'On {TEMPERATURE_BIN_S:g} s means: the zero-rate output less the held run\'s (the in-run noise the two '
              'share cancels; the thermomechanical stream parts once the ring retunes) fitted as b0 + b (T - T_ref) '
              '+ c dT/dt (the bias tempco and IEEE Std 1431\'s dT/dt term), the scale factor (out(rate) - out(0)) / '
              'rate as s0 (1 + s (T - T_ref)) (its tempco).')
    base = dataclasses.replace(config, temperature=dataclasses.replace(t, k=float(ambient[0])))
    omega = np.array([w, w, w])
    outputs = []
    edges = np.unique(np.concatenate([knots, np.arange(0.0, knots[-1], 1.0)]))
    runs = (((0.0, 0.0, 0.0), True), (omega, True), ((0.0, 0.0, 0.0), False))
    for n_run, (om, ramped) in enumerate(runs):
        batch = _triad(base, om)
        settle = _settle_s(batch)
        ts, os_ = [], []
        for tb in edges[1:]:
            temp = float(np.interp(tb, knots, ambient)) if ramped else None
            times, blocks = batch.advance_blocks(float(tb), om, temperature_k=temp)
            _check_ok(blocks, times > settle, 'temperature ramp')
            ts.append(times)
            os_.append(np.array([b.estimated_rate_rad_s for b in blocks]))
            if progress is not None:
                progress(n_run * knots[-1] + tb, len(runs) * knots[-1])
        outputs.append((np.concatenate(ts), np.concatenate(os_, axis=1)))
    times, zero = outputs[0]
    rated, still = outputs[1][1], outputs[2][1]
    keep = times > settle
    times, zero, rated, still = times[keep], zero[:, keep], rated[:, keep], still[:, keep]
    die, die_rate = die_temperature(knots, ambient, ambient[0], t.time_constant_s, times)
    n_bin = max(1, int(round(TEMPERATURE_BIN_S * config.output_rate_hz)))
    m = len(times) // n_bin

    def binned(v):
        return v[..., :m * n_bin].reshape(*v.shape[:-1], m, n_bin).mean(axis=-1)

    dT, rate_b = binned(die) - t.reference_k, binned(die_rate)
    sf = (rated - zero) / w
    rows, fig = [], {'die_k': dT + t.reference_k, 'bias': {}, 'sf': {}, 'bias_fit': {}, 'sf_fit': {},
                     'bias_expected': {}, 'sf_expected': {}}
    x_bias = np.column_stack([np.ones(m), dT, rate_b])
    x_sf = np.column_stack([np.ones(m), dT])
    for i, ax in enumerate(config.axes):
        cfg = config.for_axis(ax)
        tc = cfg.temperature
        yb = binned(zero[i] - still[i])        # the in-run noise common to both runs cancels
        beta, se = _fit(x_bias, yb)
        problem = bias_free(cfg)
        rows.append(Row('bias_tempco', ax, float(beta[1]), tc.bias_coefficient_rad_s_per_k if problem is None else None,
                        'rad/s/K', float(se[1]), 'temperature.bias_coefficient_rad_s_per_k; the physics of this ring '
                        'adds none' if problem is None else problem))
        rows.append(Row('bias_temperature_rate_coefficient', ax, float(beta[2]),
                        tc.bias_rate_coefficient_rad_s_per_k_s if problem is None else None, 'rad/s/(K/s)',
                        float(se[2]), 'temperature.bias_rate_coefficient_rad_s_per_k_s (IEEE 1431 dT/dt)'
                        if problem is None else problem))
        ys = binned(sf[i])
        bs, ses = _fit(x_sf, ys)
        phys = np.array([physical_scale_factor(cfg, tc.reference_k + v) or math.nan for v in dT])
        expected_curve = (1.0 + tc.scale_factor_coefficient_per_k * dT) * phys
        if np.all(np.isfinite(expected_curve)):
            be, _ = _fit(x_sf, expected_curve)
            expected_s = float(be[1] / be[0]) if np.ptp(expected_curve) > 0.0 else 0.0
            note = ('temperature.scale_factor_coefficient_per_k' + (
                    '; force-to-rebalance: the physics adds none' if cfg.loops.sense_mode == 'force_rebalance' else
                    ' and the open-loop physics, c_ref / c(T) (the modulus and damping tempcos), fitted alike'))
        else:
            expected_s, note = None, _open_loop_matched(cfg)
        rows.append(Row('scale_factor_tempco', ax, float(bs[1] / bs[0]), expected_s, '1/K',
                        float(ses[1] / abs(bs[0])), note))
        fig['bias'][ax] = yb
        fig['bias_fit'][ax] = beta
        fig['bias_expected'][ax] = (None if problem is not None else
                                    (tc.bias_coefficient_rad_s_per_k, tc.bias_rate_coefficient_rad_s_per_k_s))
        fig['sf'][ax] = ys / bs[0] - 1.0
        fig['sf_expected'][ax] = expected_s
    fig['die_rate'] = rate_b
    fig['reference_k'] = t.reference_k
    return TestResult('temperature', title, method, rows, fig)


# ---- bandwidth and group delay (sine response) -----------------------------------------------------------

def _output_filter(axis_config, freqs_hz) -> np.ndarray:
    """The part's digital low-pass (output.lowpass_hz: second-order Butterworth, bilinear, pre-warped) at
    ``freqs_hz``; 1 where off."""
    f = np.asarray(freqs_hz, dtype=float)
    lp = axis_config.output.lowpass_hz
    if lp <= 0.0:
        return np.ones(len(f), dtype=complex)
    from scipy import signal

    b, a = signal.butter(2, lp, fs=axis_config.output_rate_hz)
    _, h = signal.freqz(b, a, worN=f, fs=axis_config.output_rate_hz)
    return h


def analytic_output_response(axis_config, freqs_hz) -> np.ndarray:
    """The analytic response of the ring's output to rate: the sense mode's (``response.analytic_response``:
    the open-loop pole or the sampled rebalance loop, with the output decimator) and the digital low-pass."""
    from . import response

    c = dataclasses.replace(axis_config, axes=('z',))
    return response.analytic_response(c, freqs_hz) * _output_filter(axis_config, freqs_hz)


def sine_response(config, freqs_hz, progress=None) -> np.ndarray:
    """Each ring's measured response (rings, n) to a sine of BANDWIDTH_AMPLITUDE_RAD_S about every body axis
    at once (noise off; the first harmonic fitted over two whole periods after SETTLE_TIME_CONSTANTS)."""
    from ..physics.inputs import BodyInput

    quiet = dataclasses.replace(config, noise=dataclasses.replace(config.noise, enabled=False))
    out = np.zeros((len(config.axes), len(freqs_hz)), dtype=complex)
    for k, f in enumerate(freqs_hz):
        batch = _triad(quiet)
        settle = max(SETTLE_TIME_CONSTANTS / d.sense_pole().real for d in batch.designs)
        periods = 2.0 if f * settle > 1.0 else 1.0
        t_end = settle + periods / f
        n = int(math.ceil(t_end * f * BANDWIDTH_BREAKPOINTS_PER_PERIOD)) + 1
        tt = np.linspace(0.0, t_end, n)
        wave = BANDWIDTH_AMPLITUDE_RAD_S * np.sin(2.0 * math.pi * f * tt)
        body = BodyInput.points(tt, np.column_stack([wave, wave, wave]))
        times, blocks = batch.advance_blocks(t_end, body.at([t_end])[0], body=body)
        keep = times > settle
        _check_ok(blocks, keep, f'sine response at {f:.3g} Hz')
        tk = times[keep]
        basis = np.column_stack([np.sin(2 * math.pi * f * tk), np.cos(2 * math.pi * f * tk), np.ones_like(tk)])
        for i, b in enumerate(blocks):
            coef, *_ = np.linalg.lstsq(basis, b.estimated_rate_rad_s[keep], rcond=None)
            out[i, k] = complex(coef[0], coef[1]) / BANDWIDTH_AMPLITUDE_RAD_S
        if progress is not None:
            progress(k + 1, len(freqs_hz))
    return out


def bandwidth(config, d: Durations, progress=None) -> TestResult:
    from ..physics import loops
    from . import response

    title = 'Bandwidth and group delay'
    axes = list(config.axes)
    expected_bw, an_funcs = {}, {}
    for ax in axes:
        cfg = config.for_axis(ax)
        an_funcs[ax] = (lambda f, cfg=cfg: analytic_output_response(cfg, f))
        expected_bw[ax] = loops.minus_3db_hz(an_funcs[ax], 0.5 * config.output_rate_hz)
    finite = [v for v in expected_bw.values() if math.isfinite(v)]
    top = min(0.45 * config.output_rate_hz, 4.0 * max(finite) if finite else 0.45 * config.output_rate_hz)
    freqs = np.geomspace(BANDWIDTH_LOW_HZ, max(top, 4.0 * BANDWIDTH_LOW_HZ), d.bandwidth_points)
    method = (f'A sine of {BANDWIDTH_AMPLITUDE_RAD_S:g} rad/s about every body axis at once, {len(freqs)} frequencies '
              f'from {freqs[0]:.3g} to {freqs[-1]:.3g} Hz, noise off (a transfer figure), each run after '
              f'{SETTLE_TIME_CONSTANTS:g} sense time constants; the output\'s first harmonic, relative to its gain at '
              f'{freqs[0]:.3g} Hz (the analytic model\'s there is its DC gain\'s). Bandwidth: the -3 dB frequency of '
              'the output (decimator and digital low-pass included), bisected on further measured frequencies to '
              f'{BANDWIDTH_RESOLUTION - 1:.1%} and interpolated; group delay: -d(phase)/d(omega) between the two '
              'lowest frequencies. Expected: the analytic sense response (open-loop pole or the sampled rebalance '
              'loop, docs/model.md section 11) with the output decimator and low-pass.')
    points = dict(zip(freqs.tolist(), sine_response(config, freqs, progress).T))
    for i in range(len(axes)):
        # the -3 dB crossing of each ring's output, bisected on further measured frequencies
        for _ in range(BANDWIDTH_BISECTIONS):
            f = np.array(sorted(points))
            mags = np.abs([points[v][i] for v in f]) / abs(points[f[0]][i])
            below = np.flatnonzero(mags < 1.0 / math.sqrt(2.0))
            if not len(below) or below[0] == 0 or f[below[0]] / f[below[0] - 1] < BANDWIDTH_RESOLUTION:
                break
            mid = math.sqrt(f[below[0]] * f[below[0] - 1])
            points[mid] = sine_response(config, [mid])[:, 0]
    freqs = np.array(sorted(points))
    measured = np.array([points[f] for f in freqs]).T
    rows, fig = [], {'freqs': freqs, 'measured': {}, 'analytic': {}}
    w = 2.0 * math.pi * freqs[:2]
    for i, ax in enumerate(axes):
        an = an_funcs[ax](freqs)
        h = measured[i] * abs(an[0]) / abs(measured[i, 0])        # relative to the low-frequency gain
        bw = response.bandwidth_hz(freqs, h)
        note = (f'{config.for_axis(ax).loops.sense_mode}; '
                + ('not crossed within the frequencies tested' if not math.isfinite(bw) else
                   f'{20 * math.log10(abs(h[-1])):.1f} dB at {freqs[-1]:.3g} Hz'))
        rows.append(Row('bandwidth', ax, _finite(bw), _finite(expected_bw[ax]), 'Hz', None, note))
        gd = -float(np.diff(np.unwrap(np.angle(h[:2])))[0] / np.diff(w)[0])
        gd_an = -float(np.diff(np.unwrap(np.angle(an[:2])))[0] / np.diff(w)[0])
        rows.append(Row('group_delay', ax, gd, gd_an, 's', None,
                        f'between {freqs[0]:.3g} and {freqs[1]:.3g} Hz'))
        fig['measured'][ax] = h
        fig['analytic'][ax] = an
    return TestResult('bandwidth', title, method, rows, fig)


# ---- all of it --------------------------------------------------------------------------------------------

TESTS = (
    ('allan', static_allan),
    ('turn_on', turn_on),
    ('rate_table', rate_table),
    ('tumble', tumble),
    ('vibration', vibration),
    ('temperature', temperature_ramp),
    ('bandwidth', bandwidth),
)


def run(config, d: Durations, stage=None, progress=None) -> list:
    """Every test on ``config`` (:func:`prepared` first): a list of :class:`TestResult`.
    ``stage(k, n, name)`` is called as each test starts, ``progress(done, total)`` within some."""
    d.validate(config)
    results = []
    for k, (key, fn) in enumerate(TESTS, start=1):
        if stage is not None:
            stage(k, len(TESTS), key)
        t0 = time.perf_counter()

        def inner(done, total, *rest):
            if progress is not None:
                progress(done, total)

        result = fn(config, d, progress=inner)
        result.wall_s = time.perf_counter() - t0
        results.append(result)
    return results


# ---- output: datasheet.md, datasheet.csv, figures ------------------------------------------------------------

CSV_COLUMNS = ('quantity', 'axis', 'measured', 'expected', 'unit')
FIGURES = {
    'allan': 'datasheet_allan.png',
    'rate_table': 'datasheet_rate_table.png',
    'temperature': 'datasheet_temperature.png',
    'vibration': 'datasheet_vibration.png',
    'bandwidth': 'datasheet_bandwidth.png',
}


def csv_text(results) -> str:
    """The CSV: one line per row, floats written to round-trip exactly, empty where there is none."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(CSV_COLUMNS)
    for result in results:
        for row in result.rows:
            w.writerow([row.quantity, row.axis, '' if row.measured is None else repr(float(row.measured)),
                        '' if row.expected is None else repr(float(row.expected)), row.unit])
    return buf.getvalue()


def _fmt(v, digits: int = 4) -> str:
    if v is None or not math.isfinite(v):
        return '–'
    return '0' if v == 0.0 else f'{v:.{digits}g}'


DEG = math.degrees(1.0)
SUMMARY = (
    # quantity, datasheet unit, factor from the SI value, how a matrix quantity is summarised per ring
    ('angle_random_walk', 'deg/sqrt(h)', DEG * 60.0, None),
    ('bias_instability', 'deg/h', DEG * 3600.0, None),
    ('rate_random_walk', 'deg/h/sqrt(h)', DEG * 3600.0 * 60.0, None),
    ('turn_on_bias_repeatability', 'deg/h (1 sigma)', DEG * 3600.0, None),
    ('bias', 'deg/h', DEG * 3600.0, None),
    ('scale_factor_error', 'ppm', 1e6, None),
    ('scale_factor_nonlinearity', 'ppm of full scale', 1e6, None),
    ('scale_factor_asymmetry', 'ppm', 1e6, None),
    ('cross_axis_sensitivity', '% (largest)', 100.0, 'largest'),
    ('g_sensitivity', 'deg/h/g (largest)', DEG * 3600.0 * G, 'largest'),
    ('g2_sensitivity', 'deg/h/g^2 (largest)', DEG * 3600.0 * G * G, 'largest'),
    ('vibration_rectification', 'deg/h/g^2 (largest)', DEG * 3600.0 * G * G, 'largest'),
    ('vibration_scale_factor_change', 'ppm (largest)', 1e6, 'largest'),
    ('bias_tempco', 'deg/h/K', DEG * 3600.0, None),
    ('bias_temperature_rate_coefficient', 'deg/h per K/s', DEG * 3600.0, None),
    ('scale_factor_tempco', 'ppm/K', 1e6, None),
    ('bandwidth', 'Hz', 1.0, None),
    ('group_delay', 'ms', 1e3, None),
)
"""The summary table: each figure in a datasheet's usual unit; for a matrix (axis "ij"), ring i's entry of
largest magnitude (and the expected value of the same entry)."""


def summary_lines(config, results) -> list:
    rows = [r for result in results for r in result.rows]
    axes = list(config.axes)
    lines = ['| figure | unit | ' + ' | '.join(f'{ax}: measured (expected)' for ax in axes) + ' |',
             '|---|---|' + '---|' * len(axes)]
    for quantity, unit, factor, mode in SUMMARY:
        cells = []
        for ax in axes:
            mine = [r for r in rows if r.quantity == quantity and (r.axis == ax if mode is None else
                                                                    len(r.axis) == 2 and r.axis[0] == ax)]
            if not mine:
                cells.append('–')
                continue
            if mode == 'largest':
                measured = [r for r in mine if r.measured is not None]
                pick = max(measured, key=lambda r: abs(r.measured)) if measured else mine[0]
            else:
                pick = mine[0]
            m = None if pick.measured is None else pick.measured * factor
            e = None if pick.expected is None else pick.expected * factor
            where = f' [{pick.axis}]' if mode == 'largest' else ''
            cells.append(f'{_fmt(m, 3)} ({_fmt(e, 3)}){where}')
        lines.append(f'| {quantity.replace("_", " ")} | {unit} | ' + ' | '.join(cells) + ' |')
    return lines


def _sensor_lines(config, designs) -> list:
    ring = config.ring
    d0 = designs[0]
    loops = config.loops
    q = 0.5 / ring.damping_ratio if ring.damping_ratio > 0.0 else math.inf
    return [
        f'- rings on {", ".join(config.axes)}; {config.fidelity} fidelity (the vibration test: carrier); output '
        f'{config.output_rate_hz:g} Hz; range ±{math.degrees(config.range_rad_s):.4g} deg/s',
        f'- ring: r = {ring.radius_m * 1e6:.4g} µm, n = {ring.mode_number}, Q = {q:.4g}, '
        f'drive {d0.drive_omega_rad_s / (2.0 * math.pi):.6g} Hz at {d0.amplitude_set_m * 1e9:.3g} nm; support '
        f'{ring.translation_stiffness_n_m:g} N/m ({ring.support_frequency_hz / 1e3:.3g} kHz)',
        f'- loops: drive {loops.drive_mode}, sense {loops.sense_mode}'
        + (f' ({loops.bandwidth_hz:g} Hz)' if loops.sense_mode == 'force_rebalance' else ''),
        f'- temperature.k {config.temperature.k:g} K, reference {config.temperature.reference_k:g} K, die time '
        f'constant {config.temperature.time_constant_s:g} s',
        f'- noise {"on" if config.noise.enabled else "off"}, seed {config.noise.seed} (rerun with '
        f'`--param noise.seed:={config.noise.seed}` for the same datasheet)',
    ]


def markdown(config, results, d: Durations, command: str, designs) -> str:
    lines = [
        '# Datasheet of the simulated sensor',
        '',
        f'Produced by `{command}` (ringgyro; docs/datasheet.md says what each test does and where its expected '
        'value comes from).',
        '',
        *_sensor_lines(config, designs),
        '',
        'Every measured figure stands beside the expected one: the configured value, or the value the model\'s '
        'closed forms give for this configuration (docs/model.md). "–" where there is none; the note says why. '
        '1σ is the measurement\'s own uncertainty where it has one (the Allan estimate\'s scatter, the fit\'s '
        'standard error, the sampling of the starts; the scale factor\'s from its scatter over sub-windows). The '
        'runs a figure is a difference of share one seed, so their noise cancels in it (common random numbers); '
        'the Allan and turn-on tests measure the noise itself. Axis '
        '"ij" is ring i\'s output against an input along j.',
        '',
        '## Summary',
        '',
        *summary_lines(config, results),
        '',
        'The tests, each with its table in SI units (the CSV\'s), follow.',
        '',
    ]
    for result in results:
        lines += [f'## {result.title}', '', result.method + f' ({result.wall_s:.1f} s of computing.)', '',
                  '| quantity | axis | measured | expected | unit | measured − expected | 1σ | note |',
                  '|---|---|---|---|---|---|---|---|']
        for row in result.rows:
            diff = (row.measured - row.expected if row.measured is not None and row.expected is not None else None)
            note = row.note.replace('|', '/')
            lines.append(f'| {row.quantity} | {row.axis} | {_fmt(row.measured)} | {_fmt(row.expected)} | {row.unit} | '
                         f'{_fmt(diff, 2)} | {_fmt(row.uncertainty, 2)} | {note} |')
        lines.append('')
        name = FIGURES.get(result.key)
        if name and result.figure:
            lines += [f'![{result.title}]({name})', '']
    return '\n'.join(lines)


def write_figures(out, config, results) -> None:
    from . import figures

    for result in results:
        f = result.figure
        if not f:
            continue
        path = out / FIGURES[result.key] if result.key in FIGURES else None
        if result.key == 'allan':
            figures.datasheet_allan(path, f['curves'], f'Static Allan deviation, {config.fidelity} fidelity, seed '
                                    f'{f["seed"]}: simulated and the configured noise')
        elif result.key == 'rate_table':
            figures.datasheet_rate_table(path, f['levels'], f['residuals'], f['full_scale'],
                                         'Rate table: residuals from the least-squares line (nonlinearity)')
        elif result.key == 'temperature':
            figures.datasheet_temperature(path, f, 'Temperature ramp: bias and scale factor against the die '
                                          'temperature')
        elif result.key == 'vibration':
            figures.datasheet_vibration(path, f, f'Vibration {f["amplitude"]:g} m/s² at {f["hz"]:g} Hz along each '
                                        'axis: rectified bias and scale factor (carrier)')
        elif result.key == 'bandwidth':
            figures.datasheet_bandwidth(path, f, 'Sine response of each ring\'s output (noise off)')


def write(out, config, results, d: Durations, command: str) -> list:
    """datasheet.md, datasheet.csv and the figures into directory ``out``; returns the names written."""
    from ..physics.design import design_ring

    designs = [design_ring(config.for_axis(ax), ax) for ax in config.axes]
    write_figures(out, config, results)
    (out / 'datasheet.csv').write_text(csv_text(results))
    (out / 'datasheet.md').write_text(markdown(config, results, d, command, designs) + '\n')
    return sorted(p.name for p in out.iterdir())
