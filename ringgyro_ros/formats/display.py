"""Console lines of true vs measured rate per ring (``ringgyro_sim --live``, ``ringgyro_monitor``).

Works on anything with ``axis``, ``true_rate_rad_s``, ``estimated_rate_rad_s`` and
``status`` per ring: the sensor's RingSample dataclass and the ringgyro_msgs message alike.
"""
from __future__ import annotations

from ..physics.samples import STATUS_NAMES


class Elapsed:
    """Seconds elapsed since the first stamp it was given: ``Elapsed()(stamp_ns) -> float`` [s] (0 at the
    first; a console reads this, not the stamps' epoch, e.g. 1.7e9 s of Unix time)."""

    def __init__(self):
        self.first_ns = None

    def __call__(self, stamp_ns: int) -> float:
        if self.first_ns is None:
            self.first_ns = int(stamp_ns)
        return (int(stamp_ns) - self.first_ns) * 1e-9


def rates_header(axes) -> str:
    return '  '.join(f'{ax}: true / measured [rad/s]' for ax in axes)


def rates_row(rings) -> str:
    return '  '.join(f'{r.true_rate_rad_s:+9.5f} / {r.estimated_rate_rad_s:+9.5f}'
                     f'{"" if r.status == 0 else " " + STATUS_NAMES.get(r.status, str(r.status)):<9}'
                     for r in rings)
