"""The datasheet in a sense mode that reads a free pattern (sense.mode whole_angle): the free-pattern rows (the
angular gain, the angle-dependent bias amplitude, the lock-in threshold) against the closed forms worked out
here (docs/whole_angle.md sections 3 and 4: k = 1/n^2 radial, 2/(n^2 + 1) full; |Delta(1/tau)| / (2 n k) for
both the amplitude and the threshold), the rows that do not apply saying so, and the free-pattern test left
out of a mode that holds the pattern still."""
import pytest

from ringgyro_ros.analysis import datasheet
from ringgyro_ros.analysis.datasheet.report import summary_lines
from ringgyro_ros.parameters import resolve, sensor_config

N = 2
GAIN = {'radial': 1.0 / N ** 2, 'full': 2.0 / (N ** 2 + 1)}


def _config(**params):
    base = {'axes': ['z'], 'fidelity': 'envelope', 'sense.mode': 'whole_angle', 'noise.seed': 5}
    return datasheet.prepared(sensor_config(resolve({**base, **params})))


def _rows(result):
    return {(r.quantity, r.axis): r for r in result.rows}


@pytest.mark.parametrize('inertia, split, axis', [('radial', 1.0, 10.0), ('full', 2.0, -30.0)])
def test_free_pattern_rows_against_the_closed_forms(inertia, split, axis):
    config = _config(**{'model.inertia': inertia, 'imperfection.damping_split_per_s': split,
                        'imperfection.damping_axis_deg': axis})
    result = datasheet.pattern(config, datasheet.Durations.quick())
    rows = _rows(result)
    k = GAIN[inertia]
    gain = rows[('angular_gain', 'z')]
    assert gain.expected == pytest.approx(k, rel=1e-9)
    assert gain.measured == pytest.approx(k, abs=1e-4)
    bias = rows[('angle_dependent_bias_amplitude', 'z')]
    assert bias.expected == pytest.approx(split / (2 * N * k), rel=1e-9)
    assert bias.measured == pytest.approx(split / (2 * N * k), rel=0.02)
    fitted_axis = float(bias.note.split('its axis at ')[1].split(' deg')[0])
    assert abs(fitted_axis - axis % 90.0) < 0.5
    lock = rows[('lock_in_threshold', 'z')]
    assert lock.expected == pytest.approx(split / (2 * N * k), rel=1e-9)
    assert lock.measured == pytest.approx(split / (2 * N * k), rel=0.05)
    summary = '\n'.join(summary_lines(config, [result]))
    assert 'angular gain' in summary and 'lock in threshold' in summary


def test_rows_that_do_not_apply_say_so():
    """With a dead zone the rate table's line and the small sine are not transfer figures: no expected value,
    the note says why; without one the sine's -3 dB is the decimator's, and the note says that too."""
    config = _config(**{'imperfection.damping_split_per_s': 0.5})
    d = datasheet.Durations.quick()
    rows = _rows(datasheet.rate_table(config, d))
    for q in ('scale_factor_error', 'scale_factor_nonlinearity', 'scale_factor_asymmetry'):
        assert rows[(q, 'z')].expected is None and 'locks' in rows[(q, 'z')].note
    rows = _rows(datasheet.bandwidth(config, d))
    assert rows[('bandwidth', 'z')].measured is None and 'not measured' in rows[('bandwidth', 'z')].note
    rows = _rows(datasheet.bandwidth(_config(), d))
    bw = rows[('bandwidth', 'z')]
    assert 'no loop bandwidth' in bw.note
    assert bw.measured == pytest.approx(bw.expected, rel=0.02)


def test_left_out_where_the_pattern_is_held():
    config = datasheet.prepared(sensor_config(resolve({'axes': ['z'], 'fidelity': 'envelope'})))
    assert datasheet.pattern(config, datasheet.Durations.quick()) is None
    assert all(key != 'pattern' or fn(config, datasheet.Durations.quick()) is None for key, fn in datasheet.TESTS)
    assert 'angular gain' not in '\n'.join(summary_lines(config, []))
