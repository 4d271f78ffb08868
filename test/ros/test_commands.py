"""Command buffering rules of the live node (pure; no graph)."""
import math

import numpy as np
import pytest

from ringgyro_ros.session.commands import (
    FORCE,
    REFUSED_FRAME,
    REFUSED_FUTURE,
    REFUSED_NONFINITE,
    REFUSED_OUT_OF_ORDER,
    STATE_NO_INPUT,
    STATE_OK,
    STATE_STALE,
    STEP_RAMP_NS,
    CommandBuffer,
    merged_breakpoints,
    temperature,
)

S = 1_000_000_000


def test_no_input_is_zero():
    buf = CommandBuffer()
    assert buf.rate_at(5 * S, 5 * S) == ((0.0, 0.0, 0.0), STATE_NO_INPUT)


def test_linear_interpolation_and_hold_past_newest():
    buf = CommandBuffer(timeout_s=2.0, interpolation='linear')
    buf.push(1 * S, (0, 0, 1.0), 1 * S)
    buf.push(2 * S, (0, 0, 3.0), 2 * S)
    assert buf.rate_at(int(1.5 * S), 2 * S)[0][2] == pytest.approx(2.0)
    assert buf.rate_at(3 * S, 2 * S)[0][2] == 3.0
    assert buf.rate_at(0, 2 * S)[0][2] == 0.0          # before the first command: zero (then a 1 ms ramp)


def test_hold_interpolation():
    buf = CommandBuffer(timeout_s=2.0, interpolation='hold')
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
    buf = CommandBuffer(timeout_s=3.0, interpolation='linear')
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
    buf = CommandBuffer(timeout_s=2.0)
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


def test_clear_forgets_the_receive_time_too():
    """After clear() the buffer is as new (issue 17: rate_at indexed an empty list)."""
    buf = CommandBuffer()
    buf.push(10 * S, (0.1, 0, 0), 10 * S)
    buf.clear()
    assert buf.rate_at(5 * S, 5 * S) == ((0.0, 0.0, 0.0), STATE_NO_INPUT)
    assert buf.rate_at(20 * S, 20 * S) == ((0.0, 0.0, 0.0), STATE_NO_INPUT)


@pytest.mark.parametrize('policy', ['zero', 'hold'])
@pytest.mark.parametrize('jump_s', [-5.0, 2.0])
def test_restart_after_a_clock_jump_carries_the_input_state(policy, jump_s):
    """A jump while commands flow: the newest rate holds, for input.timeout_s on the new clock, then the
    stale policy applies; no stamp of the old timeline blocks a new command."""
    buf = CommandBuffer(timeout_s=3.0, stale_policy=policy)
    buf.push(10 * S, (0, 0, 1.0), 10 * S)
    buf.push(int(10.1 * S), (0, 0, 2.0), int(10.1 * S))
    now = int((10.1 + jump_s) * S)
    buf.restart(now)
    assert buf.rate_at(now, now) == ((0, 0, 2.0), STATE_OK)
    assert buf.rate_at(now + 2 * S, now + 2 * S) == ((0, 0, 2.0), STATE_OK)
    later = now + 4 * S
    assert buf.rate_at(later, later) == ((0, 0, 2.0 if policy == 'hold' else 0.0), STATE_STALE)
    assert buf.push(now - S // 100, (0, 0, 3.0), now) is None      # stamped just before the restart
    assert buf.rate_at(now, now) == ((0, 0, 3.0), STATE_OK)


@pytest.mark.parametrize('policy, expected', [('zero', 0.0), ('hold', 2.0)])
def test_restart_while_stale_stays_stale(policy, expected):
    """issue 17: stale_policy hold and a forward jump while the input is stale raised IndexError."""
    buf = CommandBuffer(timeout_s=0.5, stale_policy=policy)
    buf.push(10 * S, (0, 0, 2.0), 10 * S)
    now = 13 * S                                  # stale since 10.5 s, then the clock jumped
    buf.restart(now)
    for t in (now, now + S, now - 5 * S):
        assert buf.rate_at(t, t) == ((0, 0, expected), STATE_STALE)
    buf.restart(now - 100 * S)                    # a second jump (backwards) keeps it so
    assert buf.rate_at(now - 100 * S, now - 100 * S) == ((0, 0, expected), STATE_STALE)


def test_restart_before_any_command_is_no_input():
    buf = CommandBuffer(stale_policy='hold')
    buf.restart(5 * S)
    assert buf.rate_at(5 * S, 5 * S) == ((0.0, 0.0, 0.0), STATE_NO_INPUT)


COV1 = (0.01,) + (0.0,) * 8
COV2 = (0.02,) + (0.0,) * 8


@pytest.mark.parametrize('interpolation', ['linear', 'hold'])
def test_acceleration_follows_the_rate_rules(interpolation):
    """issue 17: the node copied the last message's acceleration onto every sample. Pushed with the
    commands, it is interpolated (or held) at each instant as the rate is; its covariance is that
    of the command in force."""
    buf = CommandBuffer(timeout_s=1.5, interpolation=interpolation)
    buf.push(1 * S, (0, 0, 1.0), 1 * S, ((0.0, 1.0, 9.0), COV1))
    buf.push(2 * S, (0, 0, 3.0), 2 * S, ((2.0, 3.0, 10.0), COV2))
    mid = buf.accel_at(int(1.25 * S), 2 * S)
    assert mid == (((0.5, 1.5, 9.25), COV1) if interpolation == 'linear' else ((0.0, 1.0, 9.0), COV1))
    assert buf.rate_at(int(1.25 * S), 2 * S)[0][2] == (1.5 if interpolation == 'linear' else 1.0)
    assert buf.accel_at(2 * S, 2 * S) == ((2.0, 3.0, 10.0), COV2)
    assert buf.accel_at(int(2.2 * S), int(2.2 * S)) == ((2.0, 3.0, 10.0), COV2)      # past the newest: held


@pytest.mark.parametrize('policy, expected', [('zero', None), ('hold', ((2.0, 3.0, 10.0), COV2))])
def test_stale_acceleration_follows_the_stale_policy(policy, expected):
    """Stale: held with the rate (hold), or none (zero: a body assumed at rest has an unknown specific
    force; the node then publishes covariance -1)."""
    buf = CommandBuffer(timeout_s=0.5, stale_policy=policy)
    assert buf.accel_at(1 * S, 1 * S) is None                                         # no input yet
    buf.push(1 * S, (0, 0, 3.0), 1 * S, ((2.0, 3.0, 10.0), COV2))
    assert buf.accel_at(2 * S, 2 * S) == expected
    buf.restart(5 * S)
    assert buf.accel_at(5 * S, 5 * S) == expected


def test_no_or_non_finite_acceleration_is_none():
    buf = CommandBuffer()
    buf.push(1 * S, (0, 0, 1.0), 1 * S)
    assert buf.accel_at(1 * S, 1 * S) is None
    assert buf.push(2 * S, (0, 0, 1.0), 2 * S, ((math.nan, 0.0, 9.8), COV1)) is None  # the rate still counts
    assert buf.rate_at(2 * S, 2 * S) == ((0, 0, 1.0), STATE_OK)
    assert buf.accel_at(2 * S, 2 * S) is None


@pytest.mark.parametrize('policy', ['zero', 'hold'])
def test_a_gap_between_commands_falls_back_after_the_timeout(policy):
    """Commands 2 s apart with a 0.5 s timeout: the first rate holds 0.5 s, then the stale policy's rate
    (1 ms ramps) until the next command; the acceleration goes with it (none when zero)."""
    buf = CommandBuffer(timeout_s=0.5, stale_policy=policy)
    buf.push(1 * S, (0, 0, 2.0), 1 * S, ((1.0, 2.0, 9.8), COV1))
    buf.push(3 * S, (0, 0, 4.0), 3 * S, ((3.0, 2.0, 9.8), COV2))
    now = 3 * S
    fallback = 0.0 if policy == 'zero' else 2.0
    assert buf.rate_at(int(1.4 * S), now)[0][2] == 2.0
    assert buf.rate_at(2 * S, now)[0][2] == fallback
    assert buf.rate_at(3 * S - STEP_RAMP_NS, now)[0][2] == fallback
    assert buf.rate_at(3 * S - STEP_RAMP_NS // 2, now)[0][2] == pytest.approx(0.5 * (fallback + 4.0))
    assert buf.accel_at(2 * S, now) == (None if policy == 'zero' else ((1.0, 2.0, 9.8), COV1))
    times, rates = buf.breakpoints(1 * S, 3 * S, now)
    assert times.tolist() == [1 * S, int(1.5 * S), int(1.5 * S) + STEP_RAMP_NS, 3 * S - STEP_RAMP_NS, 3 * S]
    assert rates[:, 2].tolist() == [2.0, 2.0, fallback, fallback, 4.0]


def test_breakpoints_past_the_newest_command_follow_the_receive_clock():
    """The node's view: past the newest command the rate holds until none has been received for the
    timeout, then falls back (no stamp of the future needed)."""
    buf = CommandBuffer(timeout_s=0.5)
    buf.push(int(0.9 * S), (0, 0, 1.0), 1 * S)                # stamped 0.1 s before it arrived
    times, rates = buf.breakpoints(1 * S, int(1.2 * S), int(1.2 * S))
    assert times.tolist() == [1 * S, int(1.2 * S)] and rates[:, 2].tolist() == [1.0, 1.0]
    times, rates = buf.breakpoints(int(1.2 * S), 2 * S, 2 * S)
    assert times.tolist() == [int(1.2 * S), int(1.5 * S), int(1.5 * S) + STEP_RAMP_NS, 2 * S]
    assert rates[:, 2].tolist() == [1.0, 1.0, 0.0, 0.0]


G = 9.80665


@pytest.mark.parametrize('policy, fallback', [('zero', (0.0, 0.0, G)), ('hold', (1.0, -2.0, 9.0))])
def test_the_specific_force_follows_the_rate_rules_and_rests_at_gravity(policy, fallback):
    """issue 15: the specific force has the rate's rules; with no input, and as the zero policy's
    fall-back (a body at rest), it is gravity along +z."""
    buf = CommandBuffer(timeout_s=0.5, stale_policy=policy, quantity=FORCE)
    assert buf.value_at(1 * S, 1 * S) == ((0.0, 0.0, G), STATE_NO_INPUT)
    assert buf.push(1 * S, (0.0, 0.0, 10.0), 1 * S) is None
    assert buf.push(int(1.2 * S), (1.0, -2.0, 9.0), int(1.2 * S)) is None
    assert buf.value_at(int(1.1 * S), int(1.2 * S))[0] == pytest.approx((0.5, -1.0, 9.5))
    assert buf.value_at(int(1.6 * S), int(1.6 * S)) == ((1.0, -2.0, 9.0), STATE_OK)
    assert buf.value_at(int(1.8 * S), int(1.8 * S)) == (fallback, STATE_STALE)
    buf.restart(5 * S)                                  # a clock jump while stale: stays so
    assert buf.value_at(5 * S, 5 * S) == (fallback, STATE_STALE)
    for bad in ((math.nan, 0.0, 9.8), (0.0, 0.0, 2e5), (0.0, -math.inf, 0.0)):
        assert buf.push(6 * S, bad, 6 * S) == FORCE.refused
    assert FORCE.refused == 'non-finite specific force or beyond +-100000 m/s^2'
    assert buf.refused_nonfinite == 3 and buf.refused == 3


def test_a_temperature_buffer_holds_when_stale_and_rests_at_temperature_k():
    """The node's temperature buffer (stale_policy hold, linear): temperature.k before any message, linear
    between messages, held past the newest and across a gap longer than its timeout (then a 1 ms ramp to
    the next), the kelvin range of the physics refused."""
    buf = CommandBuffer(timeout_s=2.0, stale_policy='hold', interpolation='linear', quantity=temperature(300.0))
    assert buf.value_at(1 * S, 1 * S) == ((300.0,), STATE_NO_INPUT)
    buf.push(1 * S, (305.0,), 1 * S)
    buf.push(2 * S, (307.0,), 2 * S)
    assert buf.value_at(int(1.5 * S), 2 * S)[0][0] == pytest.approx(306.0)
    assert buf.value_at(10 * S, 10 * S) == ((307.0,), STATE_STALE)      # held
    buf.push(12 * S, (317.0,), 12 * S)                                     # 10 s after: a gap
    assert buf.value_at(6 * S, 12 * S)[0][0] == 307.0
    assert buf.value_at(12 * S - STEP_RAMP_NS, 12 * S)[0][0] == 307.0
    for bad in (0.5, 1500.0, math.nan):
        assert buf.push(13 * S, (bad,), 13 * S) == 'non-finite temperature or outside [1, 1000] K'
    times, values = buf.breakpoints(11 * S, 13 * S, 13 * S)
    assert values.shape == (len(times), 1) and values[-1, 0] == 317.0


def test_a_frame_other_than_input_frame_id_is_refused():
    buf = CommandBuffer(frame_id='imu_link')
    refused = buf.push(1 * S, (0.0, 0.0, 1.0), 1 * S, frame_id='base_link')
    assert refused.startswith(REFUSED_FRAME) and "'base_link'" in refused and buf.refused_frame == 1
    assert buf.push(1 * S, (0.0, 0.0, 1.0), 1 * S, frame_id='imu_link') is None
    anything = CommandBuffer()
    assert anything.push(1 * S, (0.0, 0.0, 1.0), 1 * S, frame_id='base_link') is None


def test_merged_breakpoints_carry_every_input_exactly_on_one_grid():
    """Rate, force and temperature commands at their own times: on the merged grid each input is linear
    between grid points and equals its own buffer's value at any instant (checked at 400 instants)."""
    rate = CommandBuffer(timeout_s=1.0)
    force = CommandBuffer(timeout_s=1.0, quantity=FORCE)
    temp = CommandBuffer(timeout_s=5.0, stale_policy='hold', quantity=temperature(300.0))
    for k, t in enumerate((1.0, 1.3, 1.9, 2.2, 4.0)):
        rate.push(int(t * S), (0.0, 0.1 * k, math.sin(k)), int(t * S))
    for k, t in enumerate((1.1, 1.15, 2.05, 2.6)):
        force.push(int(t * S), (k, -k, 9.0 + 0.1 * k * k), int(t * S))
    temp.push(int(1.4 * S), (301.0,), int(1.4 * S))
    temp.push(int(2.4 * S), (303.0,), int(2.4 * S))
    t0, t1, now = int(1.05 * S), int(4.5 * S), int(4.5 * S)
    times, (w, f, tk) = merged_breakpoints([rate, force, temp], t0, t1, now)
    assert times[0] == t0 and times[-1] == t1 and np.all(np.diff(times) > 0)
    for buf in (rate, force, temp):
        own, _ = buf.breakpoints(t0, t1, now)
        assert set(own.tolist()) <= set(times.tolist())
    probe = np.linspace(t0, t1, 400).astype(np.int64)
    for buf, values in ((rate, w), (force, f), (temp, tk)):
        interpolated = np.column_stack([np.interp(probe - t0, times - t0, values[:, k])
                                        for k in range(values.shape[1])])
        expected = np.array([buf.value_at(int(t), now)[0] for t in probe])
        np.testing.assert_allclose(interpolated, expected, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize('excess_ns', [1, 2, 500_000, 2 * STEP_RAMP_NS - 1, 2 * STEP_RAMP_NS + 7])
def test_a_gap_just_over_the_timeout_keeps_the_breakpoints_in_order(excess_ns):
    """Two commands the timeout plus less than two ramps apart (a 2 Hz publisher with jitter): the
    fall-back and its ramps fit in the part of the gap past the timeout, so the times never go back (the
    kernel refuses such an input), the earlier rate holds to the timeout and the later one is met at its
    stamp; on one grid with a force buffer of other times as well."""
    timeout = S // 2
    buf = CommandBuffer(timeout_s=0.5)
    force = CommandBuffer(timeout_s=0.5, quantity=FORCE)
    t1 = 1 * S + timeout + excess_ns
    for b, value in ((buf, 2.0), (force, 7.0)):
        b.push(1 * S, (0.0, 0.0, value), 1 * S)
    buf.push(t1, (0.0, 0.0, 4.0), t1)
    force.push(t1 + 3, (0.0, 0.0, 3.0), t1 + 3)
    now = t1 + 1000
    times, rates = buf.breakpoints(1 * S, now, now)
    assert np.all(np.diff(times) > 0), times
    assert rates[0, 2] == 2.0 and buf.rate_at(t1, now)[0][2] == 4.0 and rates[-1, 2] == 4.0
    if excess_ns >= 2:                     # (1 ns over the timeout leaves no room for a fall-back: linear)
        assert buf.rate_at(1 * S + timeout, now)[0][2] == 2.0
    if excess_ns >= 2 * STEP_RAMP_NS:
        assert buf.rate_at(1 * S + timeout + STEP_RAMP_NS, now)[0][2] == 0.0      # the zero policy's fall-back
    grid, (r, f) = merged_breakpoints([buf, force], 1 * S, now, now)
    assert np.all(np.diff(grid) > 0)
    for k, t in enumerate(grid):
        assert r[k, 2] == pytest.approx(buf.rate_at(int(t), now)[0][2], abs=1e-12)
        assert f[k, 2] == pytest.approx(force.value_at(int(t), now)[0][2], abs=1e-12)


def test_the_first_command_takes_over_from_the_rest_value_at_its_own_stamp():
    """A specific force and a temperature whose first messages come at 1.8 s: before them the input is
    what it was without them (gravity, temperature.k), then a 1 ms ramp to the message at its stamp (not
    the first message's value carried back to the start of the window); after a restart while stale the
    carried fall-back, likewise."""
    force = CommandBuffer(timeout_s=0.5, quantity=FORCE)
    temp = CommandBuffer(timeout_s=10.0, stale_policy='hold', quantity=temperature(300.0))
    t = int(1.8 * S)
    force.push(t, (0.0, 0.0, 0.0), t)
    temp.push(t, (400.0,), t)
    now = 3 * S
    for buf, rest, new in ((force, G, 0.0), (temp, 300.0, 400.0)):
        k = buf.quantity.width - 1
        assert buf.value_at(1 * S, now)[0][k] == rest
        assert buf.value_at(t - STEP_RAMP_NS, now)[0][k] == rest
        assert buf.value_at(t - STEP_RAMP_NS // 2, now)[0][k] == pytest.approx(0.5 * (rest + new))
        assert buf.value_at(t, now)[0][k] == new
        times, values = buf.breakpoints(1 * S, 2 * S, now)
        assert times.tolist() == [1 * S, t - STEP_RAMP_NS, t, 2 * S]
        assert values[:, k].tolist() == [rest, rest, new, new]
    # pruning the first command away leaves the held rules (the window no longer reaches before it)
    force.push(2 * S, (0.0, 0.0, 1.0), 2 * S)
    force.prune(int(2.5 * S))
    assert force.value_at(int(2.2 * S), int(2.2 * S))[0][2] == 1.0
    # a clock jump while stale, then a first command on the new clock: the fall-back until its ramp
    hold = CommandBuffer(timeout_s=0.5, stale_policy='hold', quantity=FORCE)
    hold.push(1 * S, (0.0, 0.0, 5.0), 1 * S)
    hold.restart(10 * S)
    hold.push(12 * S, (0.0, 0.0, 6.0), 12 * S)
    assert hold.value_at(11 * S, 12 * S)[0][2] == 5.0 and hold.value_at(12 * S, 12 * S)[0][2] == 6.0
