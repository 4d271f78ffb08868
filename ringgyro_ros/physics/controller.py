"""Filling the kernel's controller (:class:`ringgyro_ros.kernel.Controller`, rg_ctrl) from a ring's design.

The loops run in C (kernel/rg_controller.c, docs/model.md section 11); what they run on is set here,
by field name: the fields every mode shares, then the drive mode's and the sense mode's own
(:mod:`.drive_modes`, :mod:`.sense_modes`). Units: SI.
"""
from __future__ import annotations

import math

from .. import kernel
from . import noise
from .modes import by_kernel_value


def configure(ctrl: kernel.Controller, i: int, design, steps_per_cycle: int) -> None:
    """Ring ``i``'s controller for ``design`` (the loops' state is left as it is)."""
    drive, sense = design.drive, design.sense
    ctrl.drive_mode[i] = kernel.DRIVE_MODES[drive.name]
    ctrl.sense_mode[i] = kernel.SENSE_MODES[sense.name]
    ctrl.tick_s[i] = design.interval_s
    ctrl.tick_steps[i] = design.cycles * steps_per_cycle
    ctrl.noise_sd[i] = design.loop_noise_sd_m
    ctrl.a_set[i] = design.amplitude_set_m
    drive.configure(ctrl, i, design, design.config)
    sense.configure(ctrl, i, design, design.config)


def start(ctrl: kernel.Controller, i: int, design, omega_rad_s: float, phasor_a, steady: bool) -> None:
    """Start ring ``i``'s loops on the operating point at rate ``omega_rad_s`` [rad/s], drive phasor
    ``phasor_a`` [m] (``steady``: the ring starts on its orbit)."""
    for name in ('acc_ar', 'acc_ai', 'acc_br', 'acc_bi', 'acc_t', 'out_sense_re', 'out_sense_im', 'out_vac', 'out_wd',
                 'out_t', 'tick_pos', 'sat', 'lock_time', 'pherr', 'amperr'):
        getattr(ctrl, name)[i] = 0.0
    design.drive.start(ctrl, i, design, steady and abs(phasor_a) > 0.0)
    design.sense.start(ctrl, i, design, omega_rad_s, phasor_a)


def seed(ctrl: kernel.Controller, i: int, seed_value: int, axis: str) -> None:
    """Ring ``i``'s readout-noise generator (its own stream of the run's seed)."""
    ctrl.set_rng('rng0', i, noise.kernel_state(seed_value, axis, noise.STREAM_LOOP))


def restart_clock(ctrl: kernel.Controller, i: int, t_s: float) -> None:
    """A restart at ``t_s`` [s]: the acquisition (and a steady start's lock) dates from then."""
    ctrl.t_lost[i] = t_s
    if ctrl.t_locked[i] >= 0.0:
        ctrl.t_locked[i] = t_s


def schedule(ctrl: kernel.Controller, i: int, t_s: float) -> None:
    """The envelope's next control update after ``t_s`` [s] (none when no loop runs)."""
    from .drive_modes import DRIVE_MODES
    from .sense_modes import SENSE_MODES

    closed = (by_kernel_value(DRIVE_MODES, kernel.DRIVE_MODES, ctrl.drive_mode[i]).closed
              or by_kernel_value(SENSE_MODES, kernel.SENSE_MODES, ctrl.sense_mode[i]).closed)
    ctrl.t_next[i] = t_s + ctrl.tick_s[i] if closed else math.inf
