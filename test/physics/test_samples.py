"""The output fields and status codes are declared once (physics/samples.py): the ROS interface, the
Python sample, the CSV columns and the writers all follow that table."""
import pathlib
import re

import numpy as np
import pytest

from ringgyro_ros.physics import samples
from ringgyro_ros.physics.samples import FIELDS, RingSample, Status

MSG = pathlib.Path(__file__).resolve().parents[2] / 'ringgyro_msgs' / 'msg' / 'RingSample.msg'


def msg_fields_and_constants():
    """(fields [(type, name)], constants {name: value}) of RingSample.msg, read as rosidl does."""
    fields, constants = [], {}
    for line in MSG.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r'(\S+)\s+(\w+)\s*=\s*(\S+)', line)
        if m:
            constants[m.group(2)] = int(m.group(3))
            continue
        kind, name = line.split()
        fields.append((kind, name))
    return fields, constants


def test_ring_sample_msg_is_the_field_table():
    fields, _ = msg_fields_and_constants()
    assert fields == [(f.msg_type, f.name) for f in FIELDS]


def msg_comments():
    """{field or constant name: its trailing comment} of RingSample.msg."""
    out = {}
    for line in MSG.read_text().splitlines():
        code, _, comment = line.partition('#')
        words = code.replace('=', ' ').split()
        if len(words) >= 2:
            out[words[1]] = comment.strip()
    return out


def test_ring_sample_msg_comments_say_what_samples_py_says():
    """Every field's and status constant's comment in RingSample.msg is its description in samples.py, word for
    word (they had come to disagree on min_gap_m and on what STATUS_SATURATED tests)."""
    comments = msg_comments()
    assert {f.name: comments.get(f.name) for f in FIELDS} == {f.name: f.doc for f in FIELDS}
    assert {s.name: comments.get(f'STATUS_{s.name}') for s in Status} == {s.name: s.doc for s in Status}


def test_ring_sample_msg_constants_are_the_status_table():
    _, constants = msg_fields_and_constants()
    assert constants == {f'STATUS_{s.name}': s.value for s in Status}


def test_the_python_sample_and_the_csv_columns_follow_the_table():
    names = [f.name for f in FIELDS if f.name != 'sensitive_axis']
    assert [f.name for f in RingSample.__dataclass_fields__.values()] == names
    columns = samples.csv_columns(['x', 'z'])
    assert columns[0] == 't_s' and len(columns) == 1 + 2 * len(samples.csv_fields())
    # the columns the README documents, in their documented order
    assert columns[1:13] == ['true_rate_x_rad_s', 'est_rate_x_rad_s', 'a_x_m', 'b_x_m', 'drive_amplitude_x_m',
                             'sense_i_x_m', 'sense_q_x_m', 'min_gap_x_m', 'quadrature_rate_x_rad_s',
                             'drive_v_ac_x_v', 'drive_frequency_x_hz', 'status_x']


def test_every_field_reads_from_a_block():
    n = 3
    z = np.zeros(n)
    block = samples.SampleBlock(
        axis='y', axis_vector=np.array([0.0, 1.0, 0.0]), t_s=np.arange(n) * 0.005, x=np.ones((n, 4)),
        drive_amplitude_m=z + 1e-7, drive_phase_rad=z, sense_in_phase_m=z, sense_quadrature_m=z,
        true_rate_rad_s=z + 0.5, estimated_rate_rad_s=z + 0.49, min_gap_m=z + 4e-6, status=np.array([0, 1, 3]),
        kind=np.array([0, samples.Message.DRIVE_OFF, samples.Message.STOPPED]), drive_frequency_hz=z + 38872.0,
        messages={samples.Message.DRIVE_OFF: 'amp {amp:.1g} m', samples.Message.STOPPED: 'stop'},
        quadrature_rate_rad_s=z, drive_v_ac_v=z + 0.1, drive_locked=np.array([True, False, True]),
        pattern_angle_rad=z + 0.1, pattern_energy_m2=z + 1e-14, pattern_quadrature_m2=z)
    for f in FIELDS:
        assert len(block.values(f.name)) == n, f.name
    rings = block.ring_samples()
    assert [r.status for r in rings] == [0, 1, 3]
    assert [r.status_message for r in rings] == ['', 'amp 1e-07 m', 'stop']
    assert rings[1].drive_locked is False and rings[0].axis == 'y'


def test_saturated_tests_the_estimate_not_the_true_rate():
    """STATUS_SATURATED (its description above): a true rate inside the range whose estimate, 20 % high by a
    scale-factor error, leaves the range is saturated and clipped to it; a true rate beyond the range that
    the estimate, 20 % low, keeps inside is a measurement."""
    from ringgyro_ros.parameters import resolve, sensor_config
    from ringgyro_ros.physics.sensor import GyroSensor

    for sf, rate, expected in ((0.2, 0.9, Status.SATURATED), (-0.2, 1.1, Status.OK)):
        config = sensor_config(resolve({'axes': ['z'], 'fidelity': 'envelope', 'noise.enabled': False,
                                        'sense.range_rad_s': 1.0, 'triad.scale_factor_error': [0.0, 0.0, sf]}))
        sensor = GyroSensor(config, (0.0, 0.0, rate))
        last = sensor.advance_to(1.0, (0.0, 0.0, rate))[-1].rings[0]
        assert last.true_rate_rad_s == rate and last.status == expected, (sf, last)
        assert last.estimated_rate_rad_s == (1.0 if expected == Status.SATURATED else
                                             pytest.approx((1.0 + sf) * rate, rel=1e-3))
