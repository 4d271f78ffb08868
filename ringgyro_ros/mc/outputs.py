"""``--keep-outputs``: each realisation's simulated Imu stream as a rosbag2 (mcap), for replay through a
user's own estimator.

One bag per realisation and workload item, ``DIR/outputs/r<realisation>[-w<item>]``, with topic
``/imu/data_raw`` exactly as ``ringgyro_bag convert`` writes it (:mod:`ringgyro_ros.formats.cdr`, the node's
REP-145 rules of :func:`ringgyro_ros.formats.messages.imu_rate_fields`): stamps at the sensor's sample times
(a recording's own timeline for a bag workload, from 0 for a profile; with a sensor clock the stamps of the
kept samples, from CLOCK_EPOCH_S for a profile, as ``ringgyro_sim --bag``), the angular velocity of the
realisation's rings, the covariance of its configured noise (or ``imu.angular_velocity_stddev_rad_s``),
and an Imu recording's linear acceleration passed through (``input.pass_linear_acceleration``). Written
by the process that collects the results (:class:`ringgyro_ros.bag.bagio.AtomicBagWriter`: whole or
absent), so it works for workers on other machines too.
"""
from __future__ import annotations

import pathlib

import numpy as np

from ..physics.timing import STAMP_OFFSET_MAX_S

CLOCK_EPOCH_S = STAMP_OFFSET_MAX_S
"""A profile's bag epoch [s] with a sensor clock: the largest stamp offset, so that no stamp is negative."""
NO_ACCEL_COV = [-1.0] + [0.0] * 8
ORIENTATION_COV = [-1.0] + [0.0] * 8


def bag_path(directory: pathlib.Path, realisation: int, item: int, items: int) -> pathlib.Path:
    suffix = f'-w{item}' if items > 1 else ''
    return directory / f'r{realisation:07d}{suffix}'


def write_imu_bag(path, item, axes, output, values: dict) -> None:
    """Write one realisation's ``output`` (a :class:`.simulate.Output`) over workload ``item`` to the bag
    ``path`` (replaced if it exists: a rerun of the same realisation)."""
    from ..bag import bagio
    from ..bag.convert import IMU_TOPIC
    from ..formats import cdr, messages

    times, est, status, variance = output.times_s, output.estimated_rad_s, output.status, output.variance
    epoch_ns = item.epoch_ns
    if output.stamps_s is not None:
        times = output.stamps_s
        if item.profile is not None:
            epoch_ns += round(CLOCK_EPOCH_S * 1e9)
    override = values['imu.angular_velocity_stddev_rad_s'] ** 2
    variance = override or variance
    frame = values['frame_id'].encode()
    index = list(range(len(times))) if output.sample_index is None else output.sample_index.tolist()
    accel = item.accel
    if accel is not None and index and len(accel[0]) <= index[-1]:
        accel = None            # a recording shorter than its samples' grid cannot happen; be safe
    writer = bagio.AtomicBagWriter(path, 'mcap', True, bagio.typestore())
    try:
        est_l, status_l = np.asarray(est).tolist(), np.asarray(status).tolist()
        for k, (t, i) in enumerate(zip(np.asarray(times).tolist(), index)):
            stamp = epoch_ns + round(t * 1e9)
            omega, cov = messages.imu_rate_fields(((axis, est_l[j][k], status_l[j][k]) for j, axis in enumerate(axes)),
                                                  variance)
            if accel is not None and accel[3][i] and values['input.pass_linear_acceleration']:
                a, a_cov = accel[1][i].tolist(), accel[2][i].tolist()
            else:
                a, a_cov = (0.0, 0.0, 0.0), NO_ACCEL_COV
            raw = cdr.imu(stamp, frame, ORIENTATION_COV, omega, cov, a, a_cov)
            writer.write(IMU_TOPIC, messages.IMU_TYPE, stamp, raw)
        writer.commit()
    except BaseException:
        writer.discard()
        raise
