"""Drive modes: how each ring's drive is held (parameter ``drive.mode``; docs/model.md section 11).

Every mode is one class here, and one case in the kernel (``drive_ops`` in kernel/rg_controller.c),
matched by its ``name`` (:mod:`.modes`). A mode says what it needs of the
configuration, where the drive's operating point is, how it fills and starts the controller, how fast
its transients decay, and how to read its lock:

- :class:`OpenLoopDrive` (``open_loop``): fixed V_ac and frequency, the paper's operation.
- :class:`PllAgcDrive` (``pll_agc``): a PLL holds the drive at resonance (the pickoff 90 degrees behind
  the drive force), an AGC holds the amplitude ``drive.amplitude_m``.

:data:`DRIVE_MODES` maps parameter values to instances. Units: SI, frequencies in rad/s unless a
name ends in ``_hz``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import kernel
from ..errors import ConfigError
from . import linear, loops
from .model import COL, ROLE_DRIVE
from .modes import Mode, registry
from .pull_in import pull_in_hint


def agc_voltage(coeffs, electrodes, mode_number: int, amplitude_m: float, v_ac_max_v: float):
    """(electrodes with the V_ac that holds ``amplitude_m`` at resonance, the set point [m]) for the AGC;
    amplitude 0: ``drive.v_ac``'s own amplitude. Harmonic balance, by rescaling (the amplitude is nearly
    proportional to V_ac). ConfigError when there is no drive to hold or the set point needs more than
    ``v_ac_max_v`` (the AGC could never reach it, so the loop would never lock)."""
    n = mode_number

    def amplitude(e):
        return linear.operating_point(coeffs, e.table(n), None).drive_amplitude_m

    probe = electrodes if amplitude_m <= 0.0 else dataclasses.replace(
        electrodes, v_ac_v=electrodes.v_ac_v if electrodes.v_ac_v > 0.0 else 0.1)
    a0 = amplitude(probe)
    if not (math.isfinite(a0) and a0 > 0.0):
        msg = ('drive.mode pll_agc needs a drive to hold: drive.v_dc > 0 and, with drive.amplitude_m 0, '
               'drive.v_ac > 0 (use drive.mode open_loop for a ring at rest)')
        raise ConfigError(msg)
    if amplitude_m <= 0.0:
        if not electrodes.v_ac_v <= v_ac_max_v:
            msg = (f'drive.v_ac = {electrodes.v_ac_v:.4g} V sets the AGC a drive amplitude it can never hold: '
                   f'it needs that voltage, beyond drive.v_ac_max_v = {v_ac_max_v:g} V')
            raise ConfigError(msg)
        return electrodes, a0
    v = probe.v_ac_v
    for _ in range(6):
        v *= amplitude_m / amplitude(dataclasses.replace(electrodes, v_ac_v=v))
    if not v <= v_ac_max_v:
        msg = (f'drive.amplitude_m = {amplitude_m:.4g} m needs V_ac = {v:.4g} V, beyond '
               f'drive.v_ac_max_v = {v_ac_max_v:g} V')
        raise ConfigError(msg)
    return dataclasses.replace(electrodes, v_ac_v=v), amplitude_m


class DriveMode(Mode):
    """The interface of a drive mode (the base is also the open loop's defaults)."""

    def operating_drive(self, config, coeffs, electrodes, drive_frequency_hz: float):
        """(electrodes at the operating point, fixed drive frequency [Hz] or 0 for resonance, the AGC's set
        point [m] or None, the frequency the drive starts from [Hz] or 0)."""
        return electrodes, drive_frequency_hz, None, 0.0

    def mark_roles(self, table: np.ndarray) -> None:
        """Set the role of the electrodes this mode drives (the kernel's apply sets their voltage)."""
        table[np.abs(table[:, COL['c']]) > 0.5, COL['role']] = ROLE_DRIVE

    def configure(self, ctrl, i: int, design, config) -> None:
        """Fill ring ``i``'s controller fields for ``design`` (gains, ranges, thresholds)."""
        ctrl.wc[i] = design.drive_omega_rad_s

    def start(self, ctrl, i: int, design, steady: bool) -> None:
        """Start ring ``i``'s drive loop at the operating point (``steady``: already on its orbit)."""
        ctrl.wd[i] = ctrl.wc[i] = design.drive_omega_rad_s
        ctrl.vac[i] = design.electrode_config.v_ac_v
        ctrl.locked[i] = 1.0
        ctrl.t_locked[i] = 0.0
        ctrl.pherr_f[i] = ctrl.amperr_f[i] = 0.0

    def rebase(self, ctrl, i: int, design) -> None:
        """A new operating point while running (a drive change): outputs continue without a jump."""
        ctrl.wc[i] = ctrl.wd[i] = design.drive_omega_rad_s
        ctrl.vac[i] = design.electrode_config.v_ac_v

    def lock_status(self, ctrl, i: int) -> tuple:
        """(locked, time to lock [s], nan while acquiring)."""
        return True, 0.0


class OpenLoopDrive(DriveMode):
    """Fixed V_ac (``drive.v_ac``) at a fixed frequency (``drive.frequency_hz``, 0: the resonance)."""

    name = 'open_loop'
    summary = "fixed drive voltage and frequency, the paper's operation"


class PllAgcDrive(DriveMode):
    """A PLL on the drive phase and an AGC on the drive amplitude (docs/model.md section 11)."""

    name = 'pll_agc'
    summary = 'a PLL keeps the drive at resonance, an AGC holds drive.amplitude_m'
    closed = True
    keeps_lag = False

    def validate(self, config) -> None:
        if config.ring.formulation == 'paper':
            msg = ('drive.mode pll_agc needs model.formulation consistent (the paper\'s force Vac^2 cos has no '
                   'linear drive)')
            raise ConfigError(msg)
        if config.electrodes.layout == 'custom':
            msg = 'drive.mode pll_agc needs electrodes.layout push_pull or drive_only (known drive electrodes)'
            raise ConfigError(msg)

    def validate_operating(self, config) -> None:
        # the AGC may apply up to v_ac_max_v: that must not pull the ring in either
        lc = config.loops
        at_limit = dataclasses.replace(config, electrodes=dataclasses.replace(
            config.electrodes, v_ac_v=max(config.electrodes.v_ac_v, lc.v_ac_max_v)))
        margin = at_limit.pull_in_margin()
        if margin <= 0.0:
            msg = (f'drive.v_ac_max_v = {lc.v_ac_max_v:g} V, which the AGC may apply, is beyond pull-in for gap '
                   f'{config.electrodes.gap_m:.3g} m (margin {margin:.3g}; {pull_in_hint(at_limit)})')
            raise ConfigError(msg)
        # and it can hold the drive of the ring as simulated
        agc_voltage(config.operating_coefficients(), config.electrodes, config.ring.mode_number, lc.amplitude_m,
                    lc.v_ac_max_v)

    def operating_drive(self, config, coeffs, electrodes, drive_frequency_hz: float):
        # the PLL runs at resonance (drive.frequency_hz is where it starts); the AGC holds the set point
        # with V0 (drive.v_ac when the set point is 0)
        lc = config.loops
        electrodes, amplitude = agc_voltage(coeffs, electrodes, config.ring.mode_number, lc.amplitude_m,
                                            lc.v_ac_max_v)
        return electrodes, 0.0, amplitude, drive_frequency_hz

    def configure(self, ctrl, i: int, design, config) -> None:
        lc = config.loops
        wd_point = design.drive_omega_rad_s
        ctrl.v0[i] = ctrl.vac_ref[i] = design.electrode_config.v_ac_v
        ctrl.wc[i] = wd_point
        ctrl.wrange[i] = loops.PLL_RANGE_FRACTION * wd_point
        ctrl.vac_max[i] = lc.v_ac_max_v
        force = linear.drive_force_phasor(design.coeffs, design.table)[0]
        ctrl.fc[i], ctrl.fs[i] = (force.real / abs(force), force.imag / abs(force)) if abs(force) > 0 else (1.0, 0.0)
        # the detector's thresholds stand LOCK_NOISE_MARGIN filtered standard deviations of the readout
        # noise above zero, and no lower than LOCK_PHASE_RAD, LOCK_AMPLITUDE_FRACTION
        kf = min(1.0, 4.0 * design.interval_s / loops.LOCK_HOLD_S)
        filtered = ctrl.noise_sd[i] / design.amplitude_set_m * math.sqrt(kf / (2.0 - kf))
        ctrl.lock_phase[i] = max(loops.LOCK_PHASE_RAD, loops.LOCK_NOISE_MARGIN * filtered)
        ctrl.lock_amp[i] = max(loops.LOCK_AMPLITUDE_FRACTION, loops.LOCK_NOISE_MARGIN * filtered)
        ctrl.lock_hold_s[i] = loops.LOCK_HOLD_S
        kp, ki = design.loop_gains['pll']
        ctrl.pll_kp[i], ctrl.pll_ki[i] = kp, ki
        kp, ki = design.loop_gains['agc']
        lam = design.decay_rate_per_s
        ctrl.agc_kp[i], ctrl.agc_ki[i] = kp / lam, ki / lam      # the AGC's plant gain is lam

    def start(self, ctrl, i: int, design, steady: bool) -> None:
        wd_point = design.drive_omega_rad_s
        wd = 2.0 * math.pi * design.pll_start_hz if design.pll_start_hz > 0.0 else wd_point
        ctrl.wc[i] = wd_point
        ctrl.wd[i] = wd
        ctrl.pll_i[i] = wd - wd_point
        ctrl.agc_i[i] = 1.0
        ctrl.vac[i] = design.electrode_config.v_ac_v
        steady = steady and design.pll_start_hz == 0.0
        ctrl.locked[i] = float(steady)
        ctrl.lock_time[i] = 0.0
        ctrl.t_locked[i] = 0.0 if steady else -1.0
        ctrl.t_lost[i] = 0.0
        ctrl.pherr_f[i], ctrl.amperr_f[i] = (0.0, 0.0) if steady else (math.pi, 1.0)

    def rebase(self, ctrl, i: int, design) -> None:
        # bumpless: the integrators take up the change of centre and of V0, within the PLL's range about
        # its new centre (a frequency beyond it starts at its edge)
        wd_point = design.drive_omega_rad_s
        ctrl.wc[i] = wd_point
        span = ctrl.wrange[i]
        ctrl.pll_i[i] = min(max(ctrl.wd[i] - wd_point, -span), span)
        ctrl.wd[i] = wd_point + ctrl.pll_i[i]
        ctrl.agc_i[i] = ctrl.vac[i] / design.electrode_config.v_ac_v

    def gains(self, config, lam: float, interval_s: float) -> dict:
        lc = config.loops
        return {'pll': loops.design_pi(lc.pll_bandwidth_hz, lam, interval_s, loops.DRIVE_LOOP_DAMPING),
                'agc': loops.design_pi(lc.agc_bandwidth_hz, lam, interval_s, loops.DRIVE_LOOP_DAMPING)}

    def decay_rates(self, design) -> list:
        rates = []
        for name in ('pll', 'agc'):
            kp, ki = design.loop_gains[name]
            poles = loops.closed_loop_poles(design.decay_rate_per_s, design.interval_s, kp, ki)
            rates.append(-math.log(float(np.max(np.abs(poles)))) / design.interval_s)
        return rates

    def lock_status(self, ctrl, i: int) -> tuple:
        locked, t_locked, t_lost = bool(ctrl.locked[i]), float(ctrl.t_locked[i]), float(ctrl.t_lost[i])
        return locked, (t_locked - t_lost) if locked and t_locked >= t_lost else math.nan


DRIVE_MODES = registry((OpenLoopDrive(), PllAgcDrive()), kernel.DRIVE_MODES, 'drive')
"""``drive.mode`` -> the mode; every name is also a case of the kernel's (kernel.DRIVE_MODES)."""
