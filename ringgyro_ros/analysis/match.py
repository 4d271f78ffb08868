"""Choose the electronics noise so the simulated datasheet figures hit a target.

``ringgyro_analyze match --arw X --bias-instability Y [--rrw Z]`` (datasheet units: deg/sqrt(h),
deg/h, deg/h/sqrt(h)). The thermomechanical noise of the configured ring is a physical floor
no parameter of the electronics can lower: a target ARW below it is refused with the floor.

1. Angle random walk: the white rate noise adds in quadrature, N^2 = N_thermal^2 + N_pickoff^2,
   with N_pickoff = s_x / (|G| A0) (docs/model.md section 9), so
   s_x = |G| A0 sqrt(N_target^2 - N_thermal^2).
2. Bias instability and rate random walk: the flicker and walk processes are parametrised by
   B and K themselves (:class:`ringgyro_ros.physics.noise.ElectronicsNoise`), so they start at
   the targets.
3. Verification: static simulations (envelope fidelity) measured with the IEEE Std 952 fits of
   :mod:`.allan`: N from ARW_RUN_S at the configured output rate, B and K from a run of
   FLOOR_CLUSTERS tau* at VERIFY_RATE_HZ; each parameter is scaled by target / measured until
   all are within MATCH_TOLERANCE (the white noise lifts the measured floor where the two
   meet, and a finite record's flicker floor scatters, which the passes correct).
"""
from __future__ import annotations

import dataclasses
import math

from .. import parameters as cfg
from ..errors import ConfigError
from . import allan

DEG = math.pi / 180.0
MATCH_TOLERANCE = 0.05
"""The loop stops when every figure is within 5 % of its target (a margin inside the 10 % a match promises)."""
MAX_ITERATIONS = 5
VERIFY_RATE_HZ = 10.0
"""Output rate of the verification runs [Hz]: N, B and K do not depend on it (the noise
parameters are densities), and hours of simulated time stay cheap (2 million samples in 2 days)."""
ARW_RUN_S = 600.0
"""Length of the run that measures N, at the configured output rate [s]."""
FLOOR_CLUSTERS = 3000.0
"""The verification run lasts this many times tau* = (N / (0.664 B))^2, where the white noise
meets the floor (between MIN_VERIFY_S and MAX_VERIFY_S): the floor's estimate then scatters by a
few percent between seeds instead of 20 %."""
MIN_VERIFY_S = 3600.0
MAX_VERIFY_S = 48 * 3600.0
"""Longest verification run [s] (the tactical preset's: 1470 tau*)."""
MIN_FLOOR_CLUSTERS = 1000.0
"""Targets whose MAX_VERIFY_S holds fewer tau* than this are refused: so short a record cannot show the
floor (at --arw 5 --bias-instability 1, tau* = 2e5 s is longer than the record), and every pass would
simulate the whole MAX_VERIFY_S in vain."""


def arw_rad(deg_rt_h: float) -> float:
    """deg/sqrt(h) -> rad/s/sqrt(Hz)."""
    return deg_rt_h * DEG / 60.0


def bias_rad(deg_h: float) -> float:
    """deg/h -> rad/s."""
    return deg_h * DEG / 3600.0


def rrw_rad(deg_h_rt_h: float) -> float:
    """deg/h/sqrt(h) -> rad/s/sqrt(s)."""
    return deg_h_rt_h * DEG / 3600.0 / 60.0


def verify_rrw(k_rad_s2_rthz: float, seed: int) -> float:
    """K measured on the rate random walk process alone (the parameter is K by construction; its
    line rises above a flicker floor only after hours, so it is checked on its own): 10^6 samples
    at 1 s, K from the +1/2 line [rad/s/sqrt(s)]."""
    import numpy as np

    from ..physics.noise import ElectronicsNoise, NoiseConfig

    process = ElectronicsNoise(NoiseConfig(rate_random_walk_rad_s2_rthz=k_rad_s2_rthz), 1.0,
                               np.random.SeedSequence([seed, 99]))
    rate = process.next(1_000_000)
    taus, adev, _ = allan.overlapping_adev(rate, 1.0)
    return allan.fit_figures(taus, adev).rrw_rad_s2_rthz


@dataclasses.dataclass
class MatchResult:
    values: dict          # the noise.* parameters chosen
    measured: allan.NoiseFigures
    thermal_arw_rad_s_rthz: float
    duration_s: float
    iterations: int


def match(config, arw_deg_rt_h: float, bias_deg_h: float, rrw_deg_h_rt_h: float = 0.0, seed: int = 1,
          progress=None) -> MatchResult:
    """Electronics noise parameters for the targets on ``config``'s ring (module docstring)."""
    from ..physics.sensor import GyroSensor

    for name, value in (('--arw', arw_deg_rt_h), ('--bias-instability', bias_deg_h)):
        if not (math.isfinite(value) and value > 0.0):
            msg = f'{name} must be a positive number, got {value!r}'
            raise ConfigError(msg)
    if not (math.isfinite(rrw_deg_h_rt_h) and rrw_deg_h_rt_h >= 0.0):
        msg = f'--rrw must be a number >= 0, got {rrw_deg_h_rt_h!r}'
        raise ConfigError(msg)
    n_t, b_t, k_t = arw_rad(arw_deg_rt_h), bias_rad(bias_deg_h), rrw_rad(rrw_deg_h_rt_h)
    base = dataclasses.replace(config, axes=('z',), fidelity='envelope',
                               noise=dataclasses.replace(config.noise, enabled=True, thermomechanical=True, seed=seed))
    ring = GyroSensor(base).designs[0]
    thermal = float(ring.angle_random_walk()[0])
    if n_t <= thermal * 1.001:
        msg = (f'the target ARW {arw_deg_rt_h:g} deg/sqrt(h) is below this ring\'s thermomechanical limit '
               f'{thermal / DEG * 60.0:.4g} deg/sqrt(h) (Brownian noise at {config.noise.temperature_k:g} K, drive '
               f'{ring.point.drive_amplitude_m:.3g} m): a larger drive amplitude, mass or Q lowers it')
        raise ConfigError(msg)
    gain_amp = abs(ring.gain) * ring.point.drive_amplitude_m
    pickoff = gain_amp * math.sqrt(n_t - thermal) * math.sqrt(n_t + thermal)   # N^2 - N_thermal^2, no overflow
    for name, value, flag, target, unit in (
            ('noise.pickoff_density_m_rthz', pickoff, '--arw', arw_deg_rt_h, 'deg/sqrt(h)'),
            ('noise.bias_instability_rad_s', b_t, '--bias-instability', bias_deg_h, 'deg/h'),
            ('noise.rate_random_walk_rad_s2_rthz', k_t, '--rrw', rrw_deg_h_rt_h, 'deg/h/sqrt(h)')):
        high = cfg.SPECS[name].range[1]
        if not value <= high:
            msg = f'{flag} {target:g} {unit} needs {name} = {value:.3g}, above its largest value {high:g}'
            raise ConfigError(msg)
    b_param, k_param = b_t, k_t
    # long enough for the floor: where the white noise meets it, tau* = (N / (0.664 B))^2
    ratio = n_t / (allan.BIAS_INSTABILITY_FACTOR * b_t)
    tau_star = ratio * ratio                                 # inf, not OverflowError, for targets far apart
    if MIN_FLOOR_CLUSTERS * tau_star > MAX_VERIFY_S:
        msg = (f'--arw {arw_deg_rt_h:g} deg/sqrt(h) meets the floor of --bias-instability {bias_deg_h:g} deg/h only at '
               f'tau = {tau_star:.3g} s; verifying it takes at least {MIN_FLOOR_CLUSTERS:g} times that, more than the '
               f'{MAX_VERIFY_S / 3600.0:g} h allowed: raise --bias-instability or lower --arw')
        raise ConfigError(msg)
    duration = min(max(MIN_VERIFY_S, FLOOR_CLUSTERS * tau_star), MAX_VERIFY_S)
    measured = None
    for iteration in range(1, MAX_ITERATIONS + 1):
        noise = dataclasses.replace(base.noise, pickoff_density_m_rthz=pickoff, bias_instability_rad_s=b_param,
                                    rate_random_walk_rad_s2_rthz=k_param)
        trial = dataclasses.replace(base, noise=noise, output=dataclasses.replace(base.output, lowpass_hz=0.0,
                                                                                  lsb_rad_s=0.0))
        # N at the configured output rate (the rate's own bandwidth shapes the short-tau curve);
        # B and K from a long run at VERIFY_RATE_HZ (figures independent of the rate)
        tau0, data, _ = allan.simulate_static(trial, ARW_RUN_S)
        short = allan.record_curve(data['z'], tau0, ARW_RUN_S)[2]
        tau0, data, _ = allan.simulate_static(dataclasses.replace(trial, output_rate_hz=VERIFY_RATE_HZ), duration)
        long = allan.record_curve(data['z'], tau0, duration)[2]
        measured = dataclasses.replace(long, arw_rad_s_rthz=short.arw_rad_s_rthz)
        if progress:
            progress(iteration, measured)
        errors = [measured.arw_rad_s_rthz / n_t - 1.0, measured.bias_instability_rad_s / b_t - 1.0]
        if not all(math.isfinite(e) for e in errors):
            msg = ('the simulated Allan deviation shows no clear ' + ('floor' if not math.isfinite(errors[1]) else
                   'slope') + f' within {duration:g} s; targets this far apart cannot be verified')
            raise ConfigError(msg)
        if all(abs(e) <= MATCH_TOLERANCE for e in errors):
            break
        if iteration == MAX_ITERATIONS:
            msg = (f'match did not converge in {MAX_ITERATIONS} passes: last measured N = '
                   f'{measured.arw_deg_rt_h:.4g} deg/sqrt(h), B = {measured.bias_instability_deg_h:.4g} deg/h; '
                   'nothing written')
            raise ConfigError(msg)
        # white noise adds in quadrature: move the readout part by the measured shortfall
        n_e2 = (pickoff / gain_amp) ** 2 + n_t**2 - measured.arw_rad_s_rthz**2
        pickoff = gain_amp * math.sqrt(max(n_e2, 0.0))
        b_param *= b_t / measured.bias_instability_rad_s
    if k_t > 0.0:
        measured = dataclasses.replace(measured, rrw_rad_s2_rthz=verify_rrw(k_param, seed))
        if abs(measured.rrw_rad_s2_rthz / k_t - 1.0) > 2 * MATCH_TOLERANCE:
            msg = f'the rate random walk measured {measured.rrw_rad_s2_rthz:.4g}, not {k_t:.4g}; nothing written'
            raise ConfigError(msg)
    values = {'noise.enabled': True, 'noise.thermomechanical': True,
              'noise.pickoff_density_m_rthz': float(pickoff), 'noise.bias_instability_rad_s': float(b_param),
              'noise.rate_random_walk_rad_s2_rthz': float(k_param)}
    return MatchResult(values, measured, thermal, duration, iteration)
