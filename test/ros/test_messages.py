"""Message building: REP-145 fields of the raw Imu, RingState, diagnostics (no graph)."""
import pytest
from geometry_msgs.msg import Vector3

from ringgyro_ros.formats import messages
from ringgyro_ros.physics.samples import RingSample, SensorSample, Status


def ring(axis, rate):
    return RingSample(axis=axis, a_m=1e-8, a_dot_m_s=0.1, b_m=2e-10, b_dot_m_s=0.0, drive_amplitude_m=5e-8,
                      drive_phase_rad=0.1, sense_in_phase_m=1e-10, sense_quadrature_m=1e-17, true_rate_rad_s=rate,
                      estimated_rate_rad_s=rate * 0.999, drive_frequency_hz=38872.0, min_gap_m=4.95e-6,
                      quadrature_rate_rad_s=0.0, drive_v_ac_v=0.1, drive_locked=True, status=0, status_message='',
                      pattern_angle_rad=-0.2, pattern_energy_m2=2.5e-15, pattern_quadrature_m2=1e-19,
                      sample_time_s=0.005)


def sample(axes=('x', 'y', 'z')):
    return SensorSample(0.005, [ring(a, 0.1 * (i + 1)) for i, a in enumerate(axes)])


def test_imu_rep145_raw_gyro():
    msg = messages.imu_message(1_500_000_000_123, 'imu_link', sample(), 0.0)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1500, 123)
    assert msg.header.frame_id == 'imu_link'
    assert msg.orientation_covariance[0] == -1.0
    assert msg.linear_acceleration_covariance[0] == -1.0
    assert list(msg.angular_velocity_covariance) == [0.0] * 9          # unknown (no noise model yet)
    assert (msg.angular_velocity.x, msg.angular_velocity.z) == pytest.approx((0.1 * 0.999, 0.3 * 0.999), rel=1e-12)


def test_imu_covariance_override_and_unmeasured_axes():
    msg = messages.imu_message(0, 'f', sample(('z',)), 1e-6)
    cov = msg.angular_velocity_covariance
    assert cov[8] == 1e-6 and cov[0] == cov[4] == messages.UNMEASURED_VARIANCE
    assert msg.angular_velocity.x == 0.0


def test_imu_passes_linear_acceleration_through():
    accel = (Vector3(x=0.0, y=0.0, z=9.81), [0.01] + [0.0] * 7 + [0.01])
    msg = messages.imu_message(0, 'f', sample(), 0.0, accel)
    assert msg.linear_acceleration.z == 9.81 and msg.linear_acceleration_covariance[0] == 0.01
    assert msg.orientation_covariance[0] == -1.0


def test_ring_state_carries_every_ring():
    msg = messages.ring_state_message(42, 'imu_link', sample())
    assert [r.axis for r in msg.rings] == ['x', 'y', 'z']
    assert msg.rings[2].sensitive_axis.z == 1.0 and msg.rings[2].true_rate_rad_s == pytest.approx(0.3)
    assert msg.rings[1].estimated_rate_rad_s == pytest.approx(0.2 * 0.999)


def test_diagnostics_conventions():
    st = messages.diagnostic_status('ring_gyro: sensor', 'ringgyro', messages.WARN, 'input timeout',
                                    {'overruns': 3, 'real_time_factor': 2.5, 'settling': False})
    arr = messages.diagnostic_array(10, [st])
    kv = {v.key: v.value for v in arr.status[0].values}
    assert kv == {'overruns': '3', 'real_time_factor': '2.5', 'settling': 'false'}
    assert arr.status[0].hardware_id == 'ringgyro' and arr.status[0].level == messages.WARN


def test_stopped_ring_axis_is_unmeasured():
    smp = sample()
    smp.rings[2].status = Status.PULL_IN
    msg = messages.imu_message(0, 'f', smp, 1e-6)
    assert msg.angular_velocity.z == 0.0 and msg.angular_velocity_covariance[8] == messages.UNMEASURED_VARIANCE
    assert msg.angular_velocity_covariance[0] == 1e-6


def test_input_types_of_schema_and_messages_agree():
    from ringgyro_ros.parameters import INPUT_TYPES
    assert tuple(messages.INPUT_MESSAGES) == INPUT_TYPES


def test_temperature_messages_are_celsius_and_an_imu_without_accelerometer_gives_no_force():
    """sensor_msgs/Temperature's field is in degC (its definition): 0 degC is 273.15 K. An Imu with
    linear_acceleration_covariance[0] = -1 has no accelerometer (REP-145): no specific force."""
    from sensor_msgs.msg import Imu

    assert messages.kelvin(0.0) == 273.15 and messages.kelvin(-273.15) == 0.0
    assert messages.kelvin(36.85) == pytest.approx(310.0, abs=1e-12)
    imu = Imu()
    imu.linear_acceleration.x, imu.linear_acceleration.z = 0.5, 9.7
    assert messages.imu_specific_force(imu) == (0.5, 0.0, 9.7)
    imu.linear_acceleration_covariance[0] = -1.0
    assert messages.imu_specific_force(imu) is None
    assert messages.ACCELERATION_MESSAGES['accel_stamped'][0] == 'geometry_msgs/msg/AccelStamped'
