"""The carrier bank's propagators: a fast spin-up costs a bounded number of them (issue 17, item 3)."""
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
