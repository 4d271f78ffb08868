"""The datasheet of a configured sensor: the standard tests of IEEE Std 952 (the single-axis
interferometric gyro's test procedures, whose Allan analysis every MEMS datasheet uses) and IEEE Std
1431 (Coriolis vibratory gyros: rate table, tumble, temperature, vibration) and the sensor clock's timing
figures (docs/timing.md), run on the simulated
sensor, every measured figure beside the one its configuration or the model's closed forms give
(docs/datasheet.md). Pure NumPy; no ROS.

The package: :mod:`.harness` (the sizes, the rows, what the tests share), :mod:`.procedures` (one test per
module), :mod:`.report` (datasheet.md, datasheet.csv, the figures). What a sense mode predicts (its
response, noise, scale-factor physics) is asked of the mode (:mod:`ringgyro_ros.physics.sense_modes`).

Each test returns :class:`Row` objects (quantity, axis, measured, expected, unit, 1-sigma uncertainty,
note) and the data of its figure. What the tests share:

- one seed (``noise.seed``, or one drawn and reported) for every run of a test: the runs that a figure
  is a difference of (two rate-table levels, two tumble positions, vibration on and off) carry the same
  noise, which cancels in the difference (common random numbers: a separation a laboratory cannot
  make; the Allan and turn-on tests are the ones that measure the noise);
- every run starts on its steady orbit at its rate and specific force and discards the sensor's own
  settling time (transients decayed by 1e-4) before it averages;
- the configured vibration is an environment, not a property of the part: every test runs without it,
  the vibration test with its own sine;
- the vibration test runs the carrier fidelity (vibration is integrated at full rate only there); the
  others the configured fidelity; the bandwidth test runs with the noise off (a transfer
  figure, as ``ringgyro_analyze bode``).
"""
from __future__ import annotations

import time

from .harness import Durations, Row, TestResult, batch_standard_error, prepared
from .procedures.allan import static_allan
from .procedures.bandwidth import bandwidth
from .procedures.pattern import pattern
from .procedures.rate_table import rate_table
from .procedures.temperature import temperature_ramp
from .procedures.timing import timing
from .procedures.tumble import tumble
from .procedures.turn_on import turn_on
from .procedures.vibration import vibration
from .report import CSV_COLUMNS, FIGURES, csv_text, markdown, write

__all__ = ['CSV_COLUMNS', 'FIGURES', 'TESTS', 'Durations', 'Row', 'TestResult', 'bandwidth', 'batch_standard_error',
           'csv_text', 'markdown', 'pattern', 'prepared', 'rate_table', 'run', 'static_allan', 'temperature_ramp',
           'timing', 'tumble', 'turn_on', 'vibration', 'write']

TESTS = (
    ('allan', static_allan),
    ('turn_on', turn_on),
    ('rate_table', rate_table),
    ('tumble', tumble),
    ('vibration', vibration),
    ('temperature', temperature_ramp),
    ('bandwidth', bandwidth),
    ('pattern', pattern),
    ('timing', timing),
)
"""The tests in order; a test that does not apply to the configured sense mode returns None (the free pattern's
in a mode that holds the pattern still) and is left out."""


def run(config, d: Durations, stage=None, progress=None) -> list:
    """Every test on ``config`` (:func:`prepared` first): a list of :class:`TestResult`.
    ``stage(k, n, name)`` is called as each test starts, ``progress(done, total)`` within some."""
    d.validate(config)
    results = []
    for k, (key, fn) in enumerate(TESTS, start=1):
        if stage is not None:
            stage(k, len(TESTS), key)
        t0 = time.perf_counter()

        def inner(done, total, *rest):
            if progress is not None:
                progress(done, total)

        result = fn(config, d, progress=inner)
        if result is None:
            continue
        result.wall_s = time.perf_counter() - t0
        results.append(result)
    return results
