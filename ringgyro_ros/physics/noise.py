"""Noise from physics: thermomechanical (Brownian) force noise and pickoff (readout) noise.

Both are white and Gaussian, seeded, one stream per axis (docs/model.md section 9):

- **Thermomechanical.** Fluctuation-dissipation gives each mode a force noise of one-sided
  power spectral density S_F = 4 k_B T c [N^2/Hz], c the mode's damping coefficient. The
  carrier kernel applies it as one velocity impulse per step of standard deviation
  sqrt(2 k_B T c h) / m0 (an iid impulse train is white at every frequency; the linear
  response to it is propagated exactly). The envelope model receives its projection on the
  first harmonic: each component of da/dt is white with density sqrt(k_B T c) / (w m0)
  [m/sqrt(s)], integrated with the exact variance of the decaying envelope.
- **Pickoff.** The capacitive readout measures A and B with an added white displacement
  noise of one-sided density s_x [m/sqrt(Hz)]; after demodulation and averaging over an
  output interval T each component of the envelope carries s_x / sqrt(T).

The analytic consequences (the rate noise they produce) are here too, so tests and the Imu
covariance use the same formulas the documentation derives. No ROS imports.
"""
from __future__ import annotations

import math
import os

import numpy as np

from .frozen import frozen
from .model import ModalCoefficients

BOLTZMANN_J_K = 1.380649e-23
"""Boltzmann constant [J/K] (exact, SI 2019)."""

AXIS_STREAM = {'x': 0, 'y': 1, 'z': 2}
STREAM_THERMAL, STREAM_PICKOFF, STREAM_ELECTRONICS, STREAM_LOOP, STREAM_TURN_ON, STREAM_VIBRATION = 0, 1, 2, 3, 4, 5

FLICKER_BAND_HZ = (1e-5, 10.0)
"""The bias-instability (1/f) process is a sum of first-order Gauss-Markov processes with
corners log-spaced over this band [Hz] (capped at a quarter of the output rate): 1/f within
it, flat below (beyond 4 hours of correlation), so sigma(tau) shows the flicker floor from
about 0.1 s to 10^4 s."""
FLICKER_PER_DECADE = 2


@frozen
class NoiseConfig:
    """The noise sources of one sensor (parameters ``noise.*``).

    Attributes
    ----------
    enabled : bool
        Master switch: False makes the sensor deterministic.
    thermomechanical : bool
        Brownian force noise on both modes.
    temperature_k : float
        Temperature of the resonator's damping (the noise's bath) [K].
    pickoff_density_m_rthz : float
        One-sided displacement noise density of the readout of A and B [m/sqrt(Hz)]; 0 = off.
    seed : int
        0: a fresh seed from the operating system at start; > 0: this seed (a run repeats
        exactly). Each axis and each source draws its own stream from it.
    bias_instability_rad_s : float
        Electronics flicker (1/f) rate noise, as the IEEE Std 952 bias instability B: two-sided
        PSD B^2 / (2 pi f), Allan floor 0.664 B [rad/s]; 0 = off.
    rate_random_walk_rad_s2_rthz : float
        Electronics rate random walk K: the rate's white derivative, sigma(tau) = K sqrt(tau / 3)
        [rad/s/sqrt(s)]; 0 = off.
    """

    enabled: bool = True
    thermomechanical: bool = True
    temperature_k: float = 300.0
    pickoff_density_m_rthz: float = 1e-14
    seed: int = 0
    bias_instability_rad_s: float = 0.0
    rate_random_walk_rad_s2_rthz: float = 0.0

    @property
    def thermal_on(self) -> bool:
        return self.enabled and self.thermomechanical and self.temperature_k > 0.0

    @property
    def pickoff_on(self) -> bool:
        return self.enabled and self.pickoff_density_m_rthz > 0.0

    @property
    def electronics_on(self) -> bool:
        return self.enabled and (self.bias_instability_rad_s > 0.0 or self.rate_random_walk_rad_s2_rthz > 0.0)


def resolve_seed(seed: int) -> int:
    """The seed to use: ``seed`` itself, or a fresh one from the operating system for 0."""
    if seed:
        return int(seed)
    # within the parameter's range (a logged seed must be settable): 1 .. 2^31 - 1
    return int.from_bytes(os.urandom(8), 'little') % (2**31 - 1) + 1


def stream(seed: int, axis: str, source: int) -> np.random.SeedSequence:
    """The seed sequence of one axis' one noise source."""
    return np.random.SeedSequence([int(seed), AXIS_STREAM[axis], source])


def xoshiro_state(seq) -> np.ndarray:
    """Four uint64 words for the kernel's xoshiro256** generator, as float64 bit patterns, from a
    ``numpy.random.SeedSequence`` (or :class:`SeedWords`)."""
    words = seq.generate_state(4, np.uint64)
    if not words.any():
        words[0] = 1
    return words.view(np.float64)


def kernel_state(seed: int, axis: str, source: int) -> np.ndarray:
    """:func:`xoshiro_state` of :func:`stream` ``(seed, axis, source)``, without importing
    ``numpy.random`` (:class:`SeedWords`): the kernel's generators are seeded on every start, noise
    on or off, and ``numpy.random`` costs about 10 ms of a start."""
    return xoshiro_state(SeedWords([int(seed), AXIS_STREAM[axis], source]))


_MASK32 = 0xFFFFFFFF
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_MULT_L, _MIX_MULT_R = 0xCA01F9DD, 0x4973F715
_XSHIFT = 16
_POOL_SIZE = 4


class SeedWords:
    """The words ``numpy.random.SeedSequence(entropy).generate_state`` gives, computed in Python: the
    same hash (M. O'Neill's seed_seq mixing, as NumPy's ``bit_generator.pyx`` implements it) on a
    pool of four 32-bit words, for a list of non-negative integers without a spawn key.
    test/test_start_path.py holds it equal to NumPy's.

    Parameters
    ----------
    entropy : list of int
        Non-negative integers, each taken as its 32-bit words, least significant first.
    """

    def __init__(self, entropy):
        words = []
        for value in entropy:
            v = int(value)
            if v < 0:
                msg = f'SeedWords takes non-negative integers, got {value!r}'
                raise ValueError(msg)
            words.append(v & _MASK32)
            v >>= 32
            while v:
                words.append(v & _MASK32)
                v >>= 32
        hash_const = _INIT_A

        def hashmix(value):
            nonlocal hash_const
            value ^= hash_const
            hash_const = (hash_const * _MULT_A) & _MASK32
            value = (value * hash_const) & _MASK32
            return value ^ (value >> _XSHIFT)

        def mix(x, y):
            result = (_MIX_MULT_L * x - _MIX_MULT_R * y) & _MASK32
            return result ^ (result >> _XSHIFT)

        pool = [hashmix(words[i] if i < len(words) else 0) for i in range(_POOL_SIZE)]
        for i_src in range(_POOL_SIZE):
            for i_dst in range(_POOL_SIZE):
                if i_src != i_dst:
                    pool[i_dst] = mix(pool[i_dst], hashmix(pool[i_src]))
        for i_src in range(_POOL_SIZE, len(words)):
            for i_dst in range(_POOL_SIZE):
                pool[i_dst] = mix(pool[i_dst], hashmix(words[i_src]))
        self.pool = tuple(pool)
        """The mixed entropy pool (4 words), as ``SeedSequence.pool``."""

    def generate_state(self, n_words: int, dtype=np.uint32) -> np.ndarray:
        """``n_words`` words of ``dtype`` (uint32 or uint64), as ``SeedSequence.generate_state``."""
        wide = np.dtype(dtype) == np.dtype(np.uint64)
        if not wide and np.dtype(dtype) != np.dtype(np.uint32):
            msg = f'SeedWords.generate_state takes uint32 or uint64, got {dtype!r}'
            raise TypeError(msg)
        hash_const = _INIT_B
        out = []
        for i in range(n_words * (2 if wide else 1)):
            value = self.pool[i % _POOL_SIZE] ^ hash_const
            hash_const = (hash_const * _MULT_B) & _MASK32
            value = (value * hash_const) & _MASK32
            out.append(value ^ (value >> _XSHIFT))
        if wide:
            return np.array([lo | (hi << 32) for lo, hi in zip(out[::2], out[1::2])], dtype=np.uint64)
        return np.array(out, dtype=np.uint32)


def thermal_force_psd(coeffs: ModalCoefficients, temperature_k: float) -> float:
    """One-sided force noise PSD of each mode, 4 k_B T c = 8 k_B T m0 lambda [N^2/Hz] (lambda the modes'
    decay rate, :attr:`.model.ModalCoefficients.decay_rate_per_s`: every damping of the ring)."""
    return 8.0 * BOLTZMANN_J_K * temperature_k * coeffs.m0 * coeffs.decay_rate_per_s


def carrier_kick_std(coeffs: ModalCoefficients, temperature_k: float, step_s: float) -> float:
    """Standard deviation of the per-step velocity impulse, sqrt(2 k_B T c h) / m0 [m/s]."""
    return math.sqrt(0.5 * thermal_force_psd(coeffs, temperature_k) * step_s) / coeffs.m0


def envelope_density(coeffs: ModalCoefficients, temperature_k: float, drive_omega_rad_s: float) -> float:
    """Density of each component of the thermal envelope noise, sqrt(k_B T c) / (w m0) [m/sqrt(s)].

    da/dt gains -(i / (w m0)) F e^{-i phi}; F white with two-sided PSD S_F / 2 makes
    F e^{-i phi} complex white with S_F / 4 per component.
    """
    return math.sqrt(0.25 * thermal_force_psd(coeffs, temperature_k)) / (drive_omega_rad_s * coeffs.m0)


def thermal_arw_rad_s(coeffs: ModalCoefficients, temperature_k: float, drive_amplitude_m: float,
                      drive_omega_rad_s: float) -> float:
    """Thermomechanical angle random walk of the open-loop matched-mode sensor [rad/s/sqrt(Hz)].

    The Allan deviation at tau = 1 s, N = sigma(1 s) (IEEE Std 952: sigma(tau) = N / sqrt(tau)):
    N = (1 / (nu A0)) sqrt(k_B T c) / (m0 w), i.e. (1 / (2 nu A0)) sqrt(4 k_B T / (m0 w0 Q)) with
    c = m0 w0 / Q and nu = g1 / (2 m0) the Coriolis ratio (1/n for the radial ring; docs/model.md section 9
    derives it): 1 / (nu A0) times the envelope's noise density.
    """
    return (1.0 / coeffs.coriolis_ratio / drive_amplitude_m) * envelope_density(coeffs, temperature_k,
                                                                                  drive_omega_rad_s)


def pickoff_arw_rad_s(density_m_rthz: float, gain_s: float, drive_amplitude_m: float) -> float:
    """Angle random walk from the readout noise [rad/s/sqrt(Hz)]: s_x / (|G| A0)."""
    return density_m_rthz / (abs(gain_s) * drive_amplitude_m)


def sample_rate_variance(arw_thermal: float, arw_pickoff: float, decay_rad_s: float, interval_s: float,
                         detuning_rad_s: float = 0.0) -> float:
    """Variance of one output sample of the rate estimate [(rad/s)^2] (the Imu covariance).

    The thermal part is white rate noise N seen through the sense mode's first-order response,
    pole p = lambda + i Delta (lambda the envelope decay rate, Delta the sense mode's detuning
    from the drive; N itself does not depend on Delta): a complex Ornstein-Uhlenbeck process
    of which the estimator reads one component, averaged over the output interval T:
    var = N^2 |p|^2 / (2 lambda) Re[2 (x - 1 + e^{-x}) / x^2], x = p T. For matched modes
    (Delta = 0) that is N^2 lambda / 2 times the real boxcar factor. The pickoff part is white
    per sample: N_p^2 / T.
    """
    p = complex(decay_rad_s, detuning_rad_s)
    x = p * interval_s
    boxcar = (2.0 * (x - 1.0 + np.exp(-x)) / (x * x)).real if abs(x) > 1e-6 else 1.0 - (x / 3.0).real
    return arw_thermal**2 * abs(p) ** 2 / (2.0 * decay_rad_s) * boxcar + arw_pickoff**2 / interval_s


def _ar1(rho: float, z: np.ndarray, x0: float) -> np.ndarray:
    """x_k = rho x_{k-1} + z_k from x_0, vectorised: x_k = rho^k (x_0 + sum_j z_j rho^-j), in blocks
    short enough that rho^-j stays below 1e150 (no scipy: its import costs a second)."""
    n = len(z)
    out = np.empty(n)
    if rho <= 0.0:
        out[:] = z
        return out
    block = max(1, min(n, int(345.0 / max(-math.log(rho), 1e-300))))
    x = x0
    for start in range(0, n, block):
        zs = z[start:start + block]
        k = np.arange(1, len(zs) + 1)
        powers = rho ** k
        out[start:start + len(zs)] = powers * (x + np.cumsum(zs / powers))
        x = out[start + len(zs) - 1]
    return out


class ElectronicsNoise:
    """Bias instability (flicker) and rate random walk added to one ring's rate output.

    The flicker is a sum of first-order Gauss-Markov processes, FLICKER_PER_DECADE per decade of
    FLICKER_BAND_HZ, each of variance v = B^2 ln(10) / (pi d) (d per decade): their one-sided
    PSDs sum to v d / (ln(10) f) = B^2 / (pi f), IEEE Std 952's flicker (two-sided B^2/(2 pi f))
    whose Allan floor is sqrt(2 ln 2 / pi) B = 0.664 B. Each is advanced exactly per sample,
    x <- rho x + sqrt(v (1 - rho^2)) z, and starts in its stationary distribution. The rate
    random walk integrates white noise: w <- w + K sqrt(T) z, from 0.

    Parameters
    ----------
    config : NoiseConfig
    sample_interval_s : float
        The output interval T the processes are advanced by, per sample [s].
    seq : numpy.random.SeedSequence
    """

    def __init__(self, config: NoiseConfig, sample_interval_s: float, seq: np.random.SeedSequence):
        self.rng = np.random.default_rng(seq)
        self.k = config.rate_random_walk_rad_s2_rthz
        self.walk = 0.0
        lo, hi = FLICKER_BAND_HZ
        hi = min(hi, 0.25 / sample_interval_s)
        b = config.bias_instability_rad_s
        if b > 0.0 and hi > lo:
            decades = math.log10(hi / lo)
            count = max(2, int(round(decades * FLICKER_PER_DECADE)) + 1)
            corners_hz = np.logspace(math.log10(lo), math.log10(hi), count)
            per_decade = (count - 1) / decades
            variance = b * b * math.log(10.0) / (math.pi * per_decade)
            self.corners_hz, self.variance = corners_hz, variance
            self.state = self.rng.standard_normal(count) * math.sqrt(variance)
        else:
            self.corners_hz, self.variance = np.zeros(0), 0.0
            self.state = np.zeros(0)
        self.retime(sample_interval_s)

    def retime(self, sample_interval_s: float) -> None:
        """A new sample interval [s] (the output rate changed): the processes go on from their
        state (the flicker corners stay where they were)."""
        self.interval_s = sample_interval_s
        self.rho = np.exp(-2.0 * math.pi * self.corners_hz * sample_interval_s)
        self.drive = np.sqrt(self.variance * (1.0 - self.rho**2))

    def next(self, n: int) -> np.ndarray:
        """The rate error of the next ``n`` samples [rad/s], shape (n,)."""
        out = np.zeros(n)
        if n == 0:
            return out
        if len(self.state):
            z = self.rng.standard_normal((n, len(self.state))).T * self.drive[:, None]   # sample by sample
            if n <= 4:
                for i in range(n):
                    self.state = self.rho * self.state + z[:, i]
                    out[i] += self.state.sum()
            else:
                for j in range(len(self.state)):
                    y = _ar1(self.rho[j], z[j], self.state[j])
                    out += y
                    self.state[j] = y[-1]
        if self.k > 0.0:
            steps = self.rng.standard_normal(n) * (self.k * math.sqrt(self.interval_s))
            path = self.walk + np.cumsum(steps)
            out += path
            self.walk = float(path[-1])
        return out


class OutputStage:
    """The digital output of a real part: a low-pass filter at the output rate, then quantisation.

    ``lowpass_hz`` > 0: a second-order Butterworth low-pass (bilinear transform, pre-warped to the
    corner; transposed direct form II, its state carried from call to call), run on every valid
    sample. ``lsb_rad_s`` > 0: the output is rounded to a multiple of it.
    """

    def __init__(self, lowpass_hz: float, lsb_rad_s: float, output_rate_hz: float):
        self.lsb = lsb_rad_s
        self.coefficients = None
        if lowpass_hz > 0.0:
            k = math.tan(math.pi * lowpass_hz / output_rate_hz)
            norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
            b0 = k * k * norm
            self.coefficients = (b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * norm,
                                 (1.0 - math.sqrt(2.0) * k + k * k) * norm)
        self.z1 = self.z2 = 0.0
        self.primed = False

    def apply(self, rate, valid) -> np.ndarray:
        """The output of the samples ``rate`` (n,) [rad/s]; invalid samples pass untouched."""
        out = np.array(rate, dtype=float)
        if self.coefficients is not None:
            b0, b1, b2, a1, a2 = self.coefficients
            for i in np.flatnonzero(valid):
                x = out[i]
                if not self.primed:         # start in steady state at the first value (no step transient)
                    self.z1 = x * (1.0 - b0)
                    self.z2 = x * (b2 - a2)
                    self.primed = True
                y = b0 * x + self.z1
                self.z1 = b1 * x - a1 * y + self.z2
                self.z2 = b2 * x - a2 * y
                out[i] = y
        if self.lsb > 0.0:
            out = np.where(valid, np.round(out / self.lsb) * self.lsb, out)
        return out


# ---- what the configured noise predicts (the datasheet's and the tools' closed forms) ---------------------

def flicker_processes(bias_instability_rad_s: float, sample_interval_s: float) -> tuple:
    """(corner frequencies (m,) [Hz], variance of each [(rad/s)^2]) of the bias-instability model's
    Gauss-Markov sum for B = ``bias_instability_rad_s`` at the output interval ``sample_interval_s`` [s]
    (docs/model.md section 9; :class:`ElectronicsNoise`): FLICKER_PER_DECADE per decade over
    FLICKER_BAND_HZ, capped at a quarter of the output rate, each of variance B^2 ln 10 / (pi d);
    (empty, 0) without flicker."""
    b = bias_instability_rad_s
    lo, hi = FLICKER_BAND_HZ
    hi = min(hi, 0.25 / sample_interval_s)
    if b <= 0.0 or hi <= lo:
        return np.zeros(0), 0.0
    decades = math.log10(hi / lo)
    count = max(2, int(round(decades * FLICKER_PER_DECADE)) + 1)
    per_decade = (count - 1) / decades
    return np.logspace(math.log10(lo), math.log10(hi), count), b * b * math.log(10.0) / (math.pi * per_decade)


def electronics_avar(config: NoiseConfig, sample_interval_s: float, taus_s) -> np.ndarray:
    """The Allan variance of the electronics' noise [(rad/s)^2] at ``taus_s`` (n,) [s]: the flicker's
    Gauss-Markov sum (each v (2x - 3 + 4 e^-x - e^-2x) / x^2, x = 2 pi f_c tau) and the rate random walk
    K^2 tau / 3; zeros with the noise off."""
    tau = np.atleast_1d(np.asarray(taus_s, dtype=float))
    var = np.zeros(len(tau))
    if not config.enabled:
        return var
    corners, v = flicker_processes(config.bias_instability_rad_s, sample_interval_s)
    for f in corners:
        x = 2.0 * math.pi * f * tau
        var = var + v * (2.0 * x - 3.0 + 4.0 * np.exp(-x) - np.exp(-2.0 * x)) / x ** 2
    k = config.rate_random_walk_rad_s2_rthz
    return var + k * k * tau / 3.0


def electronics_mean_variance(config: NoiseConfig, sample_interval_s: float, start_s: float,
                              average_s: float) -> float:
    """The variance of a mean over ``average_s`` [s] starting at ``start_s`` [s] of the electronics' noise
    [(rad/s)^2]: each stationary Gauss-Markov process of the flicker 2 v (x - 1 + e^-x) / x^2 (x = 2 pi f_c
    T), and the rate random walk from 0 at t = 0, K^2 (t0 + T / 3); 0 with the noise off."""
    if not config.enabled:
        return 0.0
    t = average_s
    var = 0.0
    corners, v = flicker_processes(config.bias_instability_rad_s, sample_interval_s)
    for f in corners:
        x = 2.0 * math.pi * f * t
        var += 2.0 * v * (x - 1.0 + math.exp(-x)) / x ** 2
    k = config.rate_random_walk_rad_s2_rthz
    return var + k * k * (start_s + t / 3.0)


def pole_white_adev(arw_rad_s_rthz: float, decay_rad_s: float, taus_s, detuning_rad_s: float = 0.0) -> np.ndarray:
    """Analytic sigma(tau) [rad/s] of white rate noise N seen through a first-order pole p = decay + i detuning
    (the open-loop sense envelope's): Re{N^2 conj(p) / (decay tau) [1 - (3 - 4 e^{-p tau} + e^{-2 p tau}) /
    (2 p tau)]}; for p real (x = p tau) N^2 / tau [1 - (3 - 4 e^{-x} + e^{-2x}) / (2x)], the Allan variance
    of a first-order Gauss-Markov process."""
    tau = np.asarray(taus_s, dtype=float)
    p = complex(decay_rad_s, detuning_rad_s)
    x = p * tau
    var = (arw_rad_s_rthz**2 * p.conjugate() / (decay_rad_s * tau)
           * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))).real
    return np.sqrt(var)
