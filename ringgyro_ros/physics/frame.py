"""The sensor frame: the body axes, the plane of the ring on each, and the ring's quasi-static translation
on its support (docs/model.md section 13). A leaf of the physics: the settings, the design and the modes use
it. No ROS imports."""
from __future__ import annotations

AXES = {'x': (1.0, 0.0, 0.0), 'y': (0.0, 1.0, 0.0), 'z': (0.0, 0.0, 1.0)}
AXIS_INDEX = {'x': 0, 'y': 1, 'z': 2}
PLANE_AXES = {'x': ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), 'y': ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
              'z': ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))}
"""The plane of the ring on each body axis: its drive axis (the electrode at theta = 0) and the axis 90
degrees from it, right-handed about the ring's axis."""


def translation_params(config, axis: str) -> dict:
    """The ring's quasi-static translation on its support (docs/model.md section 13): per body specific
    force, d_k = -(e_k . f) / omega_k^2 along its plane's axes e_1 (the drive axis) and e_2, where
    omega_k^2 = k_t (1 +- m / 2) / mass; and the centre's offset (``off1``, ``off2`` [m]; ``tr<k><x|y|z>``
    [m per m/s^2]). Rigid support: no compliance. ``config``: a :class:`.settings.SensorConfig`."""
    ring, imp = config.ring, config.imperfections
    off1, off2 = imp.center_offset_xy_m
    out = {'off1': off1, 'off2': off2}
    for k, (sign, plane) in enumerate(zip((1.0, -1.0), PLANE_AXES[axis]), start=1):
        kt = ring.translation_stiffness_n_m * (1.0 + sign * 0.5 * imp.translation_stiffness_mismatch)
        compliance = ring.mass_kg / kt if kt > 0.0 else 0.0
        for name, component in zip('xyz', plane):
            out[f'tr{k}{name}'] = -compliance * component
    return out
