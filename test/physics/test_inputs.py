"""Body-rate inputs as breakpoints (physics/inputs.py): adaptive sampling to a tolerance, declared jumps
taken exactly, piecewise-linear profiles at their knots."""
import numpy as np
import pytest

from ringgyro_ros.formats.csv_profiles import load_csv_profile
from ringgyro_ros.physics import inputs
from ringgyro_ros.physics.inputs import RateFunction, sample_adaptive
from ringgyro_ros.physics.profiles import parse_profile

TOL = 1e-7


def _departure(body, rate_fn, t0, t1, avoid=()):
    """Largest |breakpoint interpolation - rate_fn| on a fine grid [rad/s], away from the times ``avoid``."""
    t = np.linspace(t0, t1, 400_001)
    for tj in avoid:
        t = t[np.abs(t - tj) > 1e-7]
    return float(np.max(np.abs(body.at(t) - np.asarray(rate_fn(t)).reshape(3, -1).T)))


def _jumps_of(body):
    i = np.flatnonzero(np.diff(body.t_s) == 0.0)
    return body.t_s[i], body.w_rad_s[i], body.w_rad_s[i + 1]


@pytest.mark.parametrize('t0, t1', [(0.0, 10.0), (10.0, 20.0), (3.0, 4.0), (3.9995, 4.0005), (4.0, 8.0)])
def test_declared_jumps_are_exact_and_the_rest_within_tolerance(t0, t1):
    p = parse_profile('demo')              # y: +0.3 / -0.3 rad/s switching every 4 s; x, z: slow sines
    body = sample_adaptive(p.at, t0, t1, TOL)
    assert body.t_s[0] == t0 and body.t_s[-1] == t1 and np.all(np.diff(body.t_s) >= 0.0)
    expected = [4.0 * k for k in range(int(t0 // 4) + 1, int(t1 // 4) + 1)]
    times, before, after = _jumps_of(body)
    np.testing.assert_array_equal(times, expected)
    np.testing.assert_allclose(after[:, 1], -before[:, 1], atol=0)
    np.testing.assert_allclose(np.abs(before[:, 1]), 0.3, atol=0)
    np.testing.assert_array_equal(after, p.at(times).T)            # the value at a jump is the one after it
    assert _departure(body, p.at, t0, t1, avoid=expected) < TOL
    np.testing.assert_array_equal(body.w_rad_s[-1], p(t1))
    # no finer than the curvature needs: (2 ms)^2 / 8 * 0.3 (2 pi 0.1)^2 = 5.9e-8 < TOL at the base step
    assert np.min(np.diff(body.t_s)[np.diff(body.t_s) > 0]) > 0.4 * inputs.ADAPTIVE_BASE_STEP_S or t1 - t0 < 0.01


def test_undeclared_jump_is_found_by_halving():
    """A plain callable's jump is bracketed to ADAPTIVE_MIN_STEP_S and kept as its two sides."""
    def fn(t):
        return 0.0 * t, np.where(t >= 0.3, 1.0, 0.0), 0.05 * np.sin(40.0 * t)

    body = sample_adaptive(fn, 0.0, 1.0, TOL)
    k = int(np.argmax(np.abs(np.diff(body.w_rad_s[:, 1]))))
    assert body.t_s[k] < 0.3 <= body.t_s[k + 1] and body.t_s[k + 1] - body.t_s[k] <= inputs.ADAPTIVE_MIN_STEP_S
    assert _departure(body, fn, 0.0, 1.0, avoid=[0.3]) < TOL


def test_fast_curvature_is_refined_to_tolerance():
    """A 40 Hz sine of 0.2 rad/s needs breakpoints about 0.1 ms apart; the halving gets there."""
    rf = RateFunction(lambda t: (0.0 * t, 0.0 * t, 0.2 * np.sin(2 * np.pi * 40.0 * t)))
    body = sample_adaptive(rf, 0.0, 0.5, TOL)
    assert _departure(body, rf, 0.0, 0.5) < TOL            # measured 9.8e-8
    assert len(body.t_s) > 0.5 / 2e-4


def test_piecewise_linear_profile_is_taken_at_its_knots(tmp_path):
    path = tmp_path / 'p.csv'
    path.write_text('t,wx,wy,wz\n0,0,0,0\n0.013,0.5,0,-1\n0.5,0.5,0.2,-1\n0.7003,0,0,0.3\n2,0,0,0\n')
    p = load_csv_profile(path)
    body = sample_adaptive(p.at, 0.1, 1.0, TOL)
    np.testing.assert_array_equal(body.t_s, [0.1, 0.5, 0.7003, 1.0])
    np.testing.assert_allclose(body.w_rad_s, p.at(body.t_s).T, atol=0)
    assert _departure(body, p.at, 0.1, 1.0) < 1e-15


def test_a_plain_rate_function_of_seven_rows_still_gives_the_temperature():
    """A callable (not a RateFunction) returning rates, force and temperature rows: its seventh row is the
    ambient temperature, as before the ambient quantities were declared."""
    import numpy as np

    from ringgyro_ros.physics.inputs import RateFunction, sample_adaptive

    def fn(t):
        return [0.0 * t, 0.0 * t, 0.5 + 0.0 * t, 0.0 * t, 0.0 * t, 9.8 + 0.0 * t, 300.0 + t]

    body = sample_adaptive(fn, 0.0, 1.0, 1e-6)
    np.testing.assert_allclose(body.temp_k, 300.0 + body.t_s)
    with pytest.raises(ValueError, match='temperature given twice'):
        RateFunction(lambda t: [t, t, t], temperature=lambda t: t, ambient={'temps': lambda t: t})
