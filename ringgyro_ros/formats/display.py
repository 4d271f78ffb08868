"""Console lines of true vs measured rate per ring (``ringgyro_sim --live``, ``ringgyro_monitor``).

Works on anything with ``axis``, ``true_rate_rad_s``, ``estimated_rate_rad_s`` and
``status`` per ring: the sensor's RingSample dataclass and the ringgyro_msgs message alike.
"""
from __future__ import annotations

from ..physics.samples import STATUS_NAMES


def rates_header(axes) -> str:
    return '  '.join(f'{ax}: true / measured [rad/s]' for ax in axes)


def rates_row(rings) -> str:
    return '  '.join(f'{r.true_rate_rad_s:+9.5f} / {r.estimated_rate_rad_s:+9.5f}'
                     f'{"" if r.status == 0 else " " + STATUS_NAMES.get(r.status, str(r.status)):<9}'
                     for r in rings)
