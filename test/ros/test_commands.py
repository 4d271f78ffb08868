"""Command buffering rules of the live node (pure; no graph)."""
import math

import pytest

from ringgyro_ros.ros.commands import (
    REFUSED_FUTURE,
    REFUSED_NONFINITE,
    REFUSED_OUT_OF_ORDER,
    STATE_NO_INPUT,
    STATE_OK,
    STATE_STALE,
    CommandBuffer,
)

S = 1_000_000_000


def test_no_input_is_zero():
    buf = CommandBuffer()
    assert buf.rate_at(5 * S, 5 * S) == ((0.0, 0.0, 0.0), STATE_NO_INPUT)


def test_linear_interpolation_and_hold_past_newest():
    buf = CommandBuffer(interpolation='linear')
    buf.push(1 * S, (0, 0, 1.0), 1 * S)
    buf.push(2 * S, (0, 0, 3.0), 2 * S)
    assert buf.rate_at(int(1.5 * S), 2 * S)[0][2] == pytest.approx(2.0)
    assert buf.rate_at(3 * S, 2 * S)[0][2] == 3.0
    assert buf.rate_at(0, 2 * S)[0][2] == 1.0


def test_hold_interpolation():
    buf = CommandBuffer(interpolation='hold')
    buf.push(1 * S, (0, 0, 1.0), 1 * S)
    buf.push(2 * S, (0, 0, 3.0), 2 * S)
    assert buf.rate_at(int(1.9 * S), 2 * S)[0][2] == 1.0


def test_nonfinite_and_out_of_order_refused():
    buf = CommandBuffer()
    assert buf.push(1 * S, (0, 0, math.nan), 1 * S) == REFUSED_NONFINITE
    assert buf.push(1 * S, (0, math.inf, 0), 1 * S) == REFUSED_NONFINITE
    assert buf.push(2 * S, (0, 0, 1.0), 2 * S) is None
    assert buf.push(1 * S, (0, 0, 5.0), 2 * S) == REFUSED_OUT_OF_ORDER
    assert buf.push(2 * S, (0, 0, 5.0), 2 * S) == REFUSED_OUT_OF_ORDER
    assert buf.rate_at(3 * S, 2 * S)[0][2] == 1.0
    assert (buf.refused_nonfinite, buf.refused_out_of_order, buf.accepted) == (2, 2, 1)


def test_zero_stamp_uses_receive_time():
    buf = CommandBuffer(interpolation='linear')
    buf.push(0, (0, 0, 1.0), 1 * S)
    buf.push(0, (0, 0, 3.0), 3 * S)
    assert buf.rate_at(2 * S, 3 * S)[0][2] == pytest.approx(2.0)


@pytest.mark.parametrize('policy, expected', [('zero', 0.0), ('hold', 2.0)])
def test_stale_policy(policy, expected):
    buf = CommandBuffer(timeout_s=0.5, stale_policy=policy)
    buf.push(1 * S, (0, 0, 2.0), 1 * S)
    assert buf.rate_at(int(1.4 * S), int(1.4 * S)) == ((0, 0, 2.0), STATE_OK)
    w, state = buf.rate_at(int(1.6 * S), int(1.6 * S))
    assert state == STATE_STALE and w[2] == expected


def test_prune_keeps_the_sample_in_force():
    buf = CommandBuffer()
    for k in range(10):
        buf.push(k * S, (0, 0, float(k)), k * S)
    buf.prune(int(5.5 * S))
    assert buf.rate_at(int(5.5 * S), 9 * S)[0][2] == pytest.approx(5.5)


def test_non_physical_rate_and_future_stamp_refused():
    buf = CommandBuffer(timeout_s=0.5)
    assert buf.push(1 * S, (0, 0, 1e308), 1 * S) == REFUSED_NONFINITE
    assert buf.push(1 * S, (0, 0, -1001.0), 1 * S) == REFUSED_NONFINITE
    assert buf.push(1 * S + 10**9 * 3600, (0, 0, 1.0), 1 * S) == REFUSED_FUTURE   # an hour ahead
    assert buf.push(int(1.2 * S), (0, 0, 1.0), 1 * S) is None                   # 0.2 s ahead: clock skew
    assert buf.push(2 * S, (0, 0, 2.0), 2 * S) is None                          # later commands still taken
    assert (buf.refused_nonfinite, buf.refused_future, buf.accepted) == (2, 1, 2)
