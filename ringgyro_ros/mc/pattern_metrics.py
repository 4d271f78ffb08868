"""A realisation's free-pattern figures, where its sense mode reads the pattern angle (sense.mode whole_angle,
docs/whole_angle.md): per ring its angular gain k, its angle-dependent bias amplitude and its lock-in
threshold, as columns of realisations.csv beside :mod:`.metrics`' (and so in the summary's percentiles and
correlations with the draws, e.g. ``imperfection.damping_split_per_s`` and ``imperfection.damping_axis_deg``).

They are the mode's **closed forms** on the realisation's own drawn configuration (k = g1 / (2 m0 n);
|Delta(1/tau)| / (2 n k) for both the amplitude and the threshold), not measured on its run: the workload is
the user's motion (a profile or bags), over which the pattern turns through whole periods of the drift only by
chance (at rest it locks and none of the three shows); measuring them would add to every ring the runs the
datasheet's free-pattern test makes (two turns of the pattern and two slips, tens of seconds of simulated
time), many times a typical workload. The closed forms are held to the simulation by the analysis tests
(test/analysis/test_whole_angle_analysis.py, test_datasheet_pattern.py: the gain within 1e-4, the amplitude
within 2 %, the threshold within 5 %). Each figure is NaN for a refused realisation. No ROS imports.
"""
from __future__ import annotations

import math

from ..analysis.whole_angle import offers_pattern
from ..physics.sense_modes import SENSE_MODES

PATTERN_METRICS = (
    ('angular_gain', 'angular_gain_{axis}', 'angular gain k = g1 / (2 m0 n) of the free pattern [-] (closed form)'),
    ('drift_amplitude', 'drift_amplitude_{axis}_rad_s',
     'rate-equivalent amplitude of the angle-dependent drift, |Delta(1/tau)| / (2 n k) [rad/s] (closed form)'),
    ('lock_in_threshold', 'lock_in_threshold_{axis}_rad_s',
     'lock-in threshold |Delta(1/tau)| / (2 n k) [rad/s] (closed form)'),
)
"""Per ring: (key, realisations.csv column, meaning)."""


def applies(values) -> bool:
    """Whether the sensor of resolved parameters ``values`` runs a sense mode that reads a free pattern."""
    return offers_pattern(SENSE_MODES[values['sense.mode']])


def columns(values, axes) -> list:
    """The free-pattern columns of realisations.csv for the sensor of ``values`` on ``axes`` (none for a mode
    that holds the pattern still)."""
    if not applies(values):
        return []
    return [template.format(axis=axis) for axis in axes for _, template, _ in PATTERN_METRICS]


def present(names) -> list:
    """Those of the column ``names`` that are free-pattern columns (a results file's, for the summary)."""
    return [c for c in names for _, template, _ in PATTERN_METRICS
            if c.startswith(template.split('{axis}')[0]) and c.endswith(template.split('{axis}')[1])]


def values(configs, axes) -> list:
    """The free-pattern figures of one realisation's rings ``configs`` (one per axis of ``axes``; None:
    refused, NaN), in :func:`columns`' order."""
    out = []
    for k, axis in enumerate(axes):
        if configs is None:
            out += [math.nan] * len(PATTERN_METRICS)
            continue
        c = configs[k].for_axis(axis)
        mode = c.loops.sense
        out += [float(mode.angular_gain_of(c)), float(mode.drift_amplitude_rad_s(c)),
                float(mode.lock_in_threshold_rad_s(c))]
    return out
