"""The carrier bank: a fast spin-up costs a bounded number of propagators (issue 17, item 3); a piecewise-linear
profile is taken at its knots."""
import pytest

from ringgyro_ros.parameters import resolve, sensor_config
from ringgyro_ros.physics import etd
from ringgyro_ros.physics.samples import Status
from ringgyro_ros.physics.sensor import GyroSensor


@pytest.mark.parametrize('rate', [300.0, -999.0])
def test_a_spin_up_inside_one_tick_builds_a_bounded_number_of_propagators(monkeypatch, rate):
    """A step of the body rate from 0 to 300 rad/s inside one 5 ms tick needed one propagator per 2 rad/s
    of it (150 per ring, 1.1 to 1.7 s for three rings): now at most MAX_NEW_PROPAGATORS per ring and call,
    on a coarser grid, and the fine grid's keys around the rate once it has settled."""
    built = []
    real = etd.etd_matrices

    def counting(*args, **kw):
        built.append(1)
        return real(*args, **kw)

    sensor = GyroSensor(sensor_config(resolve({}, [('fidelity', 'carrier'), ('noise.enabled', False)])))
    t = 0.0
    for _ in range(4):
        t += 0.005
        sensor.advance_to(t, (0.0, 0.0, 0.0))
    monkeypatch.setattr(etd, 'etd_matrices', counting)
    t += 0.005
    samples = sensor.advance_to(t, (rate, rate, rate))
    assert len(built) <= 3 * 8                          # (MAX_NEW_PROPAGATORS and a key either side)
    built.clear()
    t += 0.005
    sensor.advance_to(t, (rate, rate, rate))            # settled at the new rate: the fine grid around it
    assert len(built) <= 3 * 3                          # (the keys either side, and one below if the ring lags)
    # the rings went on: no stop, no non-finite output
    assert all(r.status not in (Status.PULL_IN, Status.NONFINITE) for s in samples for r in s.rings)


def test_a_piecewise_linear_rate_function_is_taken_at_its_own_knots():
    """A CSV profile's rows 0.7 ms apart (off the carrier's 1 ms grid), with a 0.6 rad/s ramp inside one
    of them: the run given the profile as a rate function is the run given its rows directly as
    breakpoints (exact input) to 1e-12 rad/s. Sampled on the 1 ms grid instead, the ramp's corners were
    cut: up to 6.5e-3 rad/s off after it."""
    import numpy as np

    from ringgyro_ros.physics.inputs import BodyInput, RateFunction

    t_k = np.arange(0.0, 0.3 + 1e-9, 7e-4)
    w_k = np.column_stack([np.zeros_like(t_k), 0.05 * np.sin(20.0 * t_k), 0.1 + 0.3 * t_k])
    w_k[t_k > 0.2001, 2] -= 0.6                          # the ramp from 0.2003 to 0.2010 s

    def rate(ts):
        return [np.interp(ts, t_k, w_k[:, j]) for j in range(3)]

    profile = RateFunction(rate, knots=lambda t0, t1: t_k[(t_k > t0) & (t_k < t1)])
    config = sensor_config(resolve({}, [('fidelity', 'carrier'), ('noise.enabled', False), ('axes', ['y', 'z'])]))
    by_fn, given = GyroSensor(config, w_k[0]), GyroSensor(config, w_k[0])
    est = {}
    for name, sensor in (('fn', by_fn), ('rows', given)):
        out = []
        for t0, t1 in ((0.0, 0.15), (0.15, 0.3)):
            w1 = np.array(rate(t1))
            if name == 'fn':
                times, blocks = sensor.advance_blocks(t1, w1, None, profile)
            else:
                keep = (t_k > t0) & (t_k < t1)
                body = BodyInput.points(np.append(t_k[keep], t1), np.vstack([w_k[keep], w1]))
                times, blocks = sensor.advance_blocks(t1, w1, body=body)
            out.append(np.column_stack([b.estimated_rate_rad_s for b in blocks]))
        est[name] = np.concatenate(out)
    assert est['fn'].shape == (60, 2)
    np.testing.assert_allclose(est['fn'], est['rows'], rtol=0.0, atol=1e-12)
