"""One ring's operating point and the sensor's design around it (docs/model.md sections 3, 4, 9, 11).

:func:`design_ring` works out, for a ring on one body axis, everything that does not change while it
runs: its modal coefficients as simulated (temperature, imperfections) and as designed (the perfect
ring at the reference temperature), the electrode table with the roles the modes give it, the drive's
operating point (harmonic balance), the rate scaling, the control interval and the loop gains. Both
steppers and the readout start from a :class:`RingDesign`; callers that want a ring's figures (gain,
angle random walk, the sense pole, the loops' bandwidths) read them here.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import linear, loops, noise
from .frame import AXES, translation_params
from .model import ModalCoefficients
from .settings import ElectrodeConfig, SensorConfig

SETTLE_DECADES = 4.0
"""A transient is over when it has decayed by 10^-4 (ln(1e4) amplitude time constants)."""


@dataclasses.dataclass
class RingDesign:
    """A ring's operating point and design (module docstring). SI units; rates in rad/s."""

    config: SensorConfig
    axis: str
    axis_vector: np.ndarray           # (3,) the rate it senses per body rate: e_axis + M[axis] [-]
    coeffs: ModalCoefficients         # as simulated: operating temperature, imperfections
    design_coeffs: ModalCoefficients  # as designed: the perfect ring at the reference temperature
    electrode_config: ElectrodeConfig  # the electrodes at the operating point (the AGC's V0 with pll_agc)
    table: np.ndarray                 # the kernel's electrode table, equivalent rows merged, roles set
    point: linear.OperatingPoint      # the drive by harmonic balance
    gain: complex                     # rate transfer G of the design [s/rad]: b / a = r0 + G Omega
    r0: complex                       # its zero-rate offset [-]
    amplitude_set_m: float            # the drive amplitude the loops hold (open loop: the operating point's)
    pll_start_hz: float               # where the PLL starts (0: at the computed resonance)
    cycles: int                       # drive cycles per control interval
    interval_s: float                 # the control interval [s]
    decay_rate_per_s: float           # the design's decay rate (ModalCoefficients.decay_rate_per_s) [1/s]
    loop_gains: dict                  # (kp, ki) per loop: 'pll', 'agc', 'ftr'
    omega0_rad_s: float               # the mechanical frequency as simulated
    zeta_eff: float                   # the damping ratio as simulated
    loop_noise_sd_m: float            # readout noise of each component of an interval's mean a, b [m]
    kc: float                         # g1 / (2 m0) of the design [-]
    translation: dict                 # the kernel's tr*, off* (rg_translation): the ring on its support

    def translation_at(self, force_m_s2) -> tuple:
        """The ring's translation (d1, d2) [m] at body specific force ``force_m_s2`` (3,) (rg_translation)."""
        t, f = self.translation, np.asarray(force_m_s2, dtype=float)
        return (t['off1'] + t['tr1x'] * f[0] + t['tr1y'] * f[1] + t['tr1z'] * f[2],
                t['off2'] + t['tr2x'] * f[0] + t['tr2y'] * f[1] + t['tr2z'] * f[2])

    @property
    def kernel_values(self) -> dict:
        """The ring's rg_params: its coefficients, sensitive axis and support."""
        return {**self.coeffs.kernel_values(self.axis_vector), **self.translation}

    @property
    def nominal_axis(self) -> np.ndarray:
        """The body axis the ring is meant to sense (3,): the reference its output is judged against (the
        true rate), whatever its misalignment."""
        return np.array(AXES[self.axis])

    @property
    def drive_omega_rad_s(self) -> float:
        """The drive frequency of the operating point [rad/s] (with pll_agc: the PLL's centre)."""
        return self.point.drive_omega_rad_s

    @property
    def carrier_step_s(self) -> float:
        """The carrier fidelity's step: 1 / steps_per_cycle of the drive period [s]."""
        return 2.0 * math.pi / (self.drive_omega_rad_s * self.config.steps_per_cycle)

    @property
    def drive(self):
        return self.config.loops.drive

    @property
    def sense(self):
        return self.config.loops.sense

    @property
    def settle_time_s(self) -> float:
        """Time for a transient to decay by 10^-SETTLE_DECADES [s]: the slower of the drive's and the sense's
        own settle times (:meth:`.modes.Mode.settle_time_s`)."""
        return max(self.drive.settle_time_s(self, SETTLE_DECADES), self.sense.settle_time_s(self, SETTLE_DECADES))

    def angle_random_walk(self) -> tuple:
        """(thermomechanical, pickoff) angle random walk of this ring from the configured noise, analytic
        (:mod:`.noise`) [rad/s/sqrt(Hz)]; 0 for a source that is off."""
        nc = self.config.noise
        amp = self.point.drive_amplitude_m
        thermal = (noise.thermal_arw_rad_s(self.coeffs, nc.temperature_k, amp, self.drive_omega_rad_s)
                   if nc.thermal_on else 0.0)
        pickoff = noise.pickoff_arw_rad_s(nc.pickoff_density_m_rthz, self.gain, amp) if nc.pickoff_on else 0.0
        return thermal, pickoff

    def sample_variance(self, interval_s: float) -> float:
        """Variance of one rate sample over an output interval [(rad/s)^2] (the Imu covariance)."""
        return self.sense.sample_variance(self, interval_s)

    def sense_pole(self) -> complex:
        """The sense envelope's pole p = lambda + i Delta [1/s]: -nu / G, G the rate transfer and nu = kc the
        Coriolis ratio (for matched modes lambda = zeta w0 and Delta = 0)."""
        p = -self.kc / self.gain
        return complex(abs(p.real), p.imag)


def operating_coefficients(config: SensorConfig):
    """(as simulated, as designed) modal coefficients of the configured ring."""
    return config.operating_coefficients(), ModalCoefficients.from_ring(config.ring)


def design_ring(config: SensorConfig, axis: str, electrodes: ElectrodeConfig | None = None,
                drive_frequency_hz: float | None = None) -> RingDesign:
    """The design of a ring on body axis ``axis`` with ``electrodes`` at ``drive_frequency_hz`` [Hz]
    (default: the configuration's; 0 = resonance). ConfigError where the drive mode cannot hold it."""
    electrodes = config.electrodes if electrodes is None else electrodes
    drive_frequency_hz = config.drive_frequency_hz if drive_frequency_hz is None else drive_frequency_hz
    coeffs, design_coeffs = operating_coefficients(config)
    drive, sense = config.loops.drive, config.loops.sense
    electrodes, fixed_hz, amplitude_set, pll_start_hz = drive.operating_drive(config, coeffs, electrodes,
                                                                              drive_frequency_hz)
    table = config.electrode_table(electrodes)
    drive.mark_roles(table)
    sense.mark_roles(table)
    fixed = 2.0 * math.pi * fixed_hz if fixed_hz > 0.0 else None
    point = linear.operating_point(coeffs, table, fixed)
    # the rate scaling is the design's: the perfect ring at the reference temperature (imperfections show
    # as quadrature and bias, temperature as scale factor)
    design_point = linear.operating_point(design_coeffs, table, fixed)
    gain, r0 = linear.rate_transfer(design_coeffs, table, design_point.drive_omega_rad_s, design_point)
    cycles = loops.ticks_per_interval(point.drive_omega_rad_s)
    interval = cycles * 2.0 * math.pi / point.drive_omega_rad_s
    lam = design_coeffs.decay_rate_per_s
    gains = {**drive.gains(config, lam, interval), **sense.gains(config, lam, interval)}
    omega0 = config.temperature.ring(config.ring).omega0_rad_s
    nc = config.noise
    # the loops read the pickoffs with their readout noise (as the demodulator does)
    loop_noise = (nc.pickoff_density_m_rthz / math.sqrt(interval)
                  if nc.pickoff_on and (drive.closed or sense.closed) else 0.0)
    return RingDesign(
        config=config, axis=axis, axis_vector=config.triad.sensitive_axis(axis), coeffs=coeffs,
        design_coeffs=design_coeffs,
        electrode_config=electrodes, table=table, point=point, gain=complex(gain), r0=complex(r0),
        amplitude_set_m=amplitude_set if amplitude_set is not None else point.drive_amplitude_m,
        pll_start_hz=pll_start_hz, cycles=cycles, interval_s=interval, decay_rate_per_s=lam, loop_gains=gains,
        omega0_rad_s=omega0, zeta_eff=coeffs.decay_rate_per_s / omega0, loop_noise_sd_m=loop_noise,
        kc=design_coeffs.coriolis_ratio, translation=translation_params(config, axis))
