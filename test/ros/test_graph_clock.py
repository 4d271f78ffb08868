"""Graph tests of the node's clock and process lifecycle: /clock with use_sim_time,
SIGINT. Separate from test_graph.py so that no other ring_gyro runs meanwhile."""
import pytest
from test_graph import RATE_HZ, Harness, start_node, stop


def test_use_sim_time_follows_clock():
    proc = start_node('-p', 'use_sim_time:=true')
    h = Harness('gyro_sim_time_driver')
    try:
        h.sim_time_ns = 1000 * 10**9
        h.command = (0.0, 0.0, 0.5)
        assert h.spin_until(lambda: len(h.imu) > 20, 20.0), 'no Imu under sim time'

        def caught_up():
            m = h.imu[-1][1]
            return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec >= h.sim_time_ns - 10**8

        # the node's first ticks build the rings (under load it lags the clock for a moment)
        assert h.spin_until(caught_up, 20.0), 'the node never caught up with /clock'
        h.imu.clear()
        sim0 = h.sim_time_ns
        h.spin_for(1.0)
        sim1 = h.sim_time_ns
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in h.imu]
        assert all(sim0 - 10**8 <= s <= sim1 + 10**8 for s in stamps)
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
        expected = (sim1 - sim0) * 1e-9 * RATE_HZ
        assert len(stamps) == pytest.approx(expected, rel=0.1)
    finally:
        h.close()
        assert stop(proc) == 0


def test_sigint_exits_zero():
    """SIGINT once the node is running (it publishes): a clean exit with code 0."""
    proc = start_node()
    h = Harness('gyro_sigint_watcher')
    try:
        assert h.spin_until(lambda: len(h.imu) > 0, 20.0), 'the node never published'
    finally:
        h.close()
    assert stop(proc) == 0
