"""Open loop (``open_loop``): the rate from the sense motion, the paper's operation (docs/model.md section 4)."""
from __future__ import annotations

from .base import SenseMode


class OpenLoopSense(SenseMode):
    """The rate from b / a (docs/model.md section 4): Re((b/a - r0) conj(G)) / |G|^2."""

    name = 'open_loop'
    summary = "rate from the sense motion, the paper's operation"
