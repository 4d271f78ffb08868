"""What every operating mode of the electronics is: the base of the drive and the sense modes.

A mode (:class:`Mode`) is one class in :mod:`.drive_modes` or :mod:`.sense_modes` and one case in the
kernel (``drive_ops`` / ``sense_ops`` in kernel/rg_controller.c), matched by its ``name``, which the
kernel exports with its enum value (``kernel.DRIVE_MODES``, ``kernel.SENSE_MODES``). The registries
(:func:`registry`) are the one place the parameter values ``drive.mode`` and ``sense.mode`` meet the
classes; the tools ask a configured ring's mode (``design.drive``, ``design.sense``) or iterate over a
registry, and never test a mode's name. Units: SI.
"""
from __future__ import annotations

import math


class Mode:
    """The interface both families share (the base is also an open loop's defaults)."""

    name = ''
    summary = ''
    """What the mode does, in a few words: the parameter's description is made of its modes' summaries."""
    closed = False
    """A loop runs (the controller updates every control interval)."""
    keeps_lag = True
    """The envelope's own lag (1 / lambda) still shows in what the mode holds or reads."""

    def validate(self, config) -> None:
        """ConfigError with a one-line reason if ``config`` cannot run this mode (checked first)."""

    def validate_operating(self, config) -> None:
        """ConfigError if the ring as simulated cannot run this mode (checked after the pull-in limit)."""

    def mark_roles(self, table) -> None:
        """Set the role of the electrodes this mode drives (the kernel's apply sets their voltage)."""

    def configure(self, ctrl, i: int, design, config) -> None:
        """Fill ring ``i``'s controller fields of this mode's block (kernel/rg_fields.h) for ``design``."""

    def gains(self, config, lam: float, interval_s: float) -> dict:
        """This mode's loop gains by loop name, (kp [1/s], ki [1/s^2]) (:func:`.loops.design_pi`)."""
        return {}

    def decay_rates(self, design) -> list:
        """Decay rates of this mode's closed-loop transients [1/s] (none for an open loop)."""
        return []

    def settle_time_s(self, design, decades: float) -> float:
        """Time for this mode's own transients to decay by 10^-``decades`` [s]: at the envelope's decay
        rate where the mode keeps the lag, and at each of its loops' rates."""
        rates = ([design.zeta_eff * design.omega0_rad_s] if self.keeps_lag else []) + self.decay_rates(design)
        return decades * math.log(10.0) / min(rates) if rates else 0.0

    def describe(self, config) -> str:
        """The mode as a datasheet names it (its name, and the setting that characterises it)."""
        return self.name


def registry(modes, kernel_modes: dict, family: str) -> dict:
    """``{name: mode}`` of ``modes``; ImportError unless the names are the kernel's ``kernel_modes``
    (its exported enum, name -> value) exactly."""
    out = {mode.name: mode for mode in modes}
    if set(out) != set(kernel_modes):
        msg = f'{family} modes {sorted(out)} do not match the kernel\'s {sorted(kernel_modes)}'
        raise ImportError(msg)
    return out


def by_kernel_value(registry_: dict, kernel_modes: dict, value: float) -> Mode:
    """The mode whose kernel enum value is ``value`` (a controller's ``drive_mode`` / ``sense_mode``)."""
    names = {v: k for k, v in kernel_modes.items()}
    return registry_[names[int(value)]]


def choices_text(modes: dict) -> str:
    """The description of a mode parameter's choices, from the modes' own summaries (``registry`` order)."""
    return ' or '.join(f'{name} ({mode.summary})' for name, mode in modes.items())
