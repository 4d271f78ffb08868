"""The sensor session the node and the bag converter both run, without a node or a graph: a clock jump's
restart, stale reports, the covariance rule, and diagnostics that follow the output fields."""
import dataclasses

import pytest
from geometry_msgs.msg import Vector3Stamped

from ringgyro_ros import parameters as cfg
from ringgyro_ros.physics import samples
from ringgyro_ros.session.sensor_session import SensorSession

T0_NS = 10**18
TICK_NS = 5_000_000


def session(**overrides):
    values = cfg.resolve({'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False, **overrides})
    return SensorSession(values)


def command(t_ns, rate_z):
    msg = Vector3Stamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10**9)
    msg.vector.z = rate_z
    return msg


def run(s, t0_ns, t1_ns):
    """Tick every TICK_NS from t0 to t1 (the clock reads each tick's time): (samples, events)."""
    out, events = [], []
    for t in range(t0_ns, t1_ns + 1, TICK_NS):
        got, ev = s.tick(t, TICK_NS * 1e-9, lambda t=t: t)
        out += got
        events += ev
    return out, events


def rates(sample_list):
    return [smp.rings[0].true_rate_rad_s for smp in sample_list]


def test_a_clock_jump_back_restarts_the_rings_and_the_newest_rate_holds_for_the_timeout():
    """The clock goes back 5 s (a bag looping): one error, the rings restart at the new time, the commands of
    the old timeline are forgotten, and the newest rate holds for input.timeout_s (0.5 s) on the new clock
    before the stale policy (zero) takes over, reported once."""
    s = session()
    assert s.receive('rate', command(T0_NS, 0.3), T0_NS) is None
    _, events = run(s, T0_NS, T0_NS + 200_000_000)
    assert s.epoch_ns == T0_NS and not [e for e in events if e.level != 'info']
    new_ns = T0_NS - 5 * 10**9
    got, events = s.tick(new_ns, TICK_NS * 1e-9, lambda: new_ns)
    assert got == [] and [e.level for e in events] == ['error'] and 'clock jumped by -5.2' in events[0].text
    assert s.epoch_ns == new_ns and s.sensor.t_s == 0.0 and s.stats['time_jumps'] == 1
    got, events = run(s, new_ns + TICK_NS, new_ns + 1_000_000_000)
    t_s = [smp.t_s for smp in got]
    held = [r for t, r in zip(t_s, rates(got)) if t <= 0.5]
    fallen = [r for t, r in zip(t_s, rates(got)) if t >= 0.51]
    assert held and all(r == pytest.approx(0.3, abs=1e-12) for r in held)
    assert fallen and all(r == pytest.approx(0.0, abs=1e-12) for r in fallen)
    assert [e.level for e in events] == ['warning'] and 'input stale, rate zero' in events[0].text
    assert s.stats['input_timeouts'] == 1


def test_a_clock_jump_forward_past_max_catchup_restarts_and_stale_stays_stale():
    """The input went stale (hold policy) and the clock jumps forward by more than max_catchup_s: restarted,
    still stale with the held rate, and not reported stale a second time."""
    s = session(**{'input.stale_policy': 'hold'})
    s.receive('rate', command(T0_NS, -0.2), T0_NS)
    _, events = run(s, T0_NS, T0_NS + 700_000_000)
    assert [e.text for e in events if e.level == 'warning'] == [
        'no command on angular_velocity_cmd for 0.5 s: input stale, rate held']
    new_ns = T0_NS + 700_000_000 + 3 * 10**9
    _, events = s.tick(new_ns, TICK_NS * 1e-9, lambda: new_ns)
    assert [e.level for e in events] == ['error'] and s.rate.state(new_ns) == 'stale'
    got, events = run(s, new_ns + TICK_NS, new_ns + 300_000_000)
    assert all(r == pytest.approx(-0.2, abs=1e-12) for r in rates(got)) and not events
    assert s.stats['input_timeouts'] == 1 and s.stats['time_jumps'] == 1


def test_the_specific_force_and_temperature_inputs_report_going_stale_once_each():
    s = session()
    t = T0_NS
    msg = Vector3Stamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 10**9)
    msg.vector.z = 9.7
    assert s.receive('force', msg, t, selector='vector3_stamped') is None
    s.receive('rate', command(t, 0.0), t)
    _, events = run(s, t, t + 1_000_000_000)
    texts = [e.text for e in events if e.level == 'warning']
    assert texts == ['no command on angular_velocity_cmd for 0.5 s: input stale, rate zero',
                     'no specific force on linear_acceleration_cmd for 0.5 s: input stale, gravity assumed (at rest)']


def test_the_covariance_rule():
    """REP-145: the configured stddev squared where set, else the configured noise's per-sample variance at
    the output rate (0 without noise: "unknown")."""
    s = session(**{'noise.enabled': True})
    s.start(T0_NS)
    assert s.noise_variance > 0.0 and s.variance() == s.noise_variance
    assert s.noise_variance == s.sensor.rate_variance()
    s = session(**{'noise.enabled': True, 'imu.angular_velocity_stddev_rad_s': 0.01})
    s.start(T0_NS)
    assert s.variance() == pytest.approx(1e-4, rel=1e-15)
    s = session()
    s.start(T0_NS)
    assert s.variance() == 0.0


RING_KEYS = {'status', 'settling', 'saturated', 'estimated_rate_rad_s', 'true_rate_rad_s', 'drive_amplitude_m',
             'drive_frequency_hz', 'sense_quadrature_m', 'min_gap_m', 'drive_locked', 'drive_v_ac_v',
             'quadrature_rate_rad_s', 'drive_mode', 'sense_mode', 'time_to_lock_s', 'pattern_angle_rad',
             'pattern_energy_m2', 'pattern_quadrature_m2'}
"""The per-ring /diagnostics keys users have (README, docs): they must stay (the pattern's three since
whole-angle, issue 22: its E and Q are diagnostics; the sensor's pressure_* since the pressure input)."""
SENSOR_KEYS = {'input_state', 'commands_accepted', 'refused_nonfinite', 'refused_out_of_order', 'refused_future',
               'refused_frame', 'input_timeouts', 'acceleration_input_state', 'acceleration_accepted',
               'acceleration_refused', 'temperature_input_state', 'temperature_accepted', 'temperature_refused',
               'die_temperature_k', 'samples_published', 'samples_dropped', 'overruns', 'time_jumps',
               'real_time_factor', 'pull_in_margin', 'output_rate_hz', 'duplicate_node_name',
               'pressure_input_state', 'pressure_accepted', 'pressure_refused'}


def ran_session():
    s = session()
    s.receive('rate', command(T0_NS, 0.25), T0_NS)
    run(s, T0_NS, T0_NS + 100_000_000)
    return s


def test_diagnostics_carry_the_fields_marked_diagnostic_with_their_values():
    s = ran_session()
    sensor, ring = s.diagnostics(T0_NS + 100_000_000, 'ring_gyro')
    assert sensor.name == 'ring_gyro: sensor' and {kv.key for kv in sensor.values} == SENSOR_KEYS
    values = {kv.key: kv.value for kv in ring.values}
    assert ring.name == 'ring_gyro: z ring' and set(values) == RING_KEYS
    last = s.last_sample.rings[0]
    for f in samples.FIELDS:
        if f.diagnostic:
            v = getattr(last, f.name)
            assert values[f.name] == ('true' if v else 'false') if isinstance(v, bool) else float(values[f.name]) == (
                pytest.approx(v, rel=1e-5)), f.name
    assert values['true_rate_rad_s'] == '0.25' and values['status'] == samples.STATUS_NAMES[last.status]


def test_a_field_marked_diagnostic_is_in_the_diagnostics_with_no_other_change(monkeypatch):
    """A new diagnostics value is one edit: the field's ``diagnostic`` flag in samples.py."""
    fields = tuple(dataclasses.replace(f, diagnostic=True) if f.name == 'drive_phase_rad' else f
                   for f in samples.FIELDS)
    monkeypatch.setattr(samples, 'FIELDS', fields)
    s = ran_session()
    _, ring = s.diagnostics(T0_NS + 100_000_000, 'ring_gyro')
    assert {kv.key for kv in ring.values} == RING_KEYS | {'drive_phase_rad'}


def test_the_sensors_clock_stamps_the_samples_and_its_losses_are_counted_in_the_diagnostics():
    """Ticks of 5 ms for 20 s at 200 Hz with a clock that loses 30 % in bursts of 4 and stamps 2 ms late:
    the samples handed out are the kept ones (no two at one instant, none at a lost one), each stamped
    t_d after its true instant (no drift or jitter here), and the losses counted in the diagnostics."""
    import numpy as np

    s = session(**{'timing.drop_probability': 0.3, 'timing.drop_burst_mean': 4.0, 'timing.stamp_offset_s': 0.002,
                   'noise.seed': 9})
    s.receive('rate', command(T0_NS, 0.1), T0_NS)
    got, _ = run(s, T0_NS, T0_NS + 20 * 10**9)
    instants = np.array([smp.rings[0].sample_time_s for smp in got])
    stamps = np.array([smp.t_s for smp in got])
    np.testing.assert_allclose(stamps - instants, 0.002, rtol=0.0, atol=1e-12)
    k = np.round(instants * 200.0).astype(int)
    taken = s.sensor.clock.samples
    assert len(set(k.tolist())) == len(k) and taken == 20 * 200
    lost = taken - len(got)
    assert lost == len(np.setdiff1d(np.arange(1, taken + 1), k)) and 0.25 < lost / taken < 0.35
    assert s.stats['samples_dropped'] == lost
    sensor_status = s.diagnostics(T0_NS + 20 * 10**9, 'ring_gyro')[0]
    assert {kv.key: kv.value for kv in sensor_status.values}['samples_dropped'] == str(lost)


@pytest.mark.parametrize('overrides, expected', [
    ({}, [('angular_velocity_cmd', 'geometry_msgs/msg/Vector3Stamped'),
          ('linear_acceleration_cmd', 'geometry_msgs/msg/AccelStamped'),
          ('temperature_cmd', 'sensor_msgs/msg/Temperature')]),
    ({'input.type': 'imu', 'input.temperature_type': 'none'}, [('angular_velocity_cmd', 'sensor_msgs/msg/Imu')]),
    ({'input.type': 'odometry', 'input.acceleration_type': 'vector3_stamped'},
     [('angular_velocity_cmd', 'nav_msgs/msg/Odometry'),
      ('linear_acceleration_cmd', 'geometry_msgs/msg/Vector3Stamped'),
      ('temperature_cmd', 'sensor_msgs/msg/Temperature')]),
    ({'input.acceleration_type': 'none'}, [('angular_velocity_cmd', 'geometry_msgs/msg/Vector3Stamped'),
                                           ('temperature_cmd', 'sensor_msgs/msg/Temperature')]),
])
def test_the_subscriptions_follow_the_quantities_and_their_type_parameters(overrides, expected):
    """The node subscribes what the session lists: one topic per input quantity on its own topic, of the type
    its parameter selects (docs/inputs.md: an Imu carries the specific force; none is not subscribed)."""
    s = session(**overrides)
    assert [(topic, type_name) for _, topic, type_name in s.subscriptions()] == expected
    assert s.force_topic == ('angular_velocity_cmd' if overrides.get('input.type') == 'imu' else
                             None if overrides.get('input.acceleration_type') == 'none' else 'linear_acceleration_cmd')
