"""The parameters-file reader of the tools against rcl itself: the same files, read by
rcl_yaml_param_parser through rclpy on a private Context, give the same values and the same
refusals (README "Parameters files")."""
import math

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from ringgyro_ros import parameters as cfg
from ringgyro_ros.errors import ConfigError
from ringgyro_ros.parameters import paramfile

SCALARS = ['y', 'n', 'Y', 'yes', 'on', 'Off', 'TRUE', 'False', '010', '00', '0x10', '0X1A', '-0x10', '08', '+5', '-0',
           '1e4', '1e+2', '.5', '+.5', '5.', '1.e3', 'E5', '1_000', 'inf', 'Inf', 'infinity', '-.inf', '.nan', 'NaN',
           'nan(12)', '1e999', '1e-400', '1.5e-310', '0x1p3', '0x', '1e', 'null', '~', '9223372036854775808',
           '"5"', "'y'", '"true"', 'imu_link', 'a b']


def rcl_parameters(path, node_name='ring_gyro', namespace=None):
    """{name: value} that rclpy gives the node from the parameters file (every override declared)."""
    ctx = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=ctx)
    try:
        node = Node(node_name, namespace=namespace, context=ctx, automatically_declare_parameters_from_overrides=True)
        values = {name: p.value for name, p in node._parameters.items()
                  if name not in ('use_sim_time', 'start_type_description_service')}
        node.destroy_node()
        return values
    finally:
        rclpy.shutdown(context=ctx)


def rcl_refuses(path) -> bool:
    ctx = Context()
    try:
        rclpy.init(args=['--ros-args', '--params-file', str(path)], context=ctx)
    except Exception:                       # noqa: BLE001 - rclpy's RCLError (not importable by name)
        return True
    rclpy.shutdown(context=ctx)
    return False


def same(a, b):
    return type(a) is type(b) and (a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)))


def ours(path, fqn='/ring_gyro'):
    out = {}
    for section in paramfile.read_params_file(path):
        if section.applies_to(fqn):
            out.update(section.params)
    return out


def test_scalars_typed_as_rcl_types_them(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('ring_gyro:\n  ros__parameters:\n' + ''.join(f'    p{i}: {t}\n' for i, t in enumerate(SCALARS)))
    rcl, mine = rcl_parameters(path), ours(path)
    for i, text in enumerate(SCALARS):
        assert same(mine[f'p{i}'], rcl[f'p{i}']), (text, mine[f'p{i}'], rcl[f'p{i}'])


@pytest.mark.parametrize('text', [
    '/**:\n  ros__parameters:\n    a: 1\nring_gyro:\n  ros__parameters:\n    a: 2\n    b: [1, 2]\n',
    'ring_gyro:\n  ros__parameters:\n    a: 2\n/**:\n  ros__parameters:\n    a: 1\n    s: [x, "y"]\n',
    '/**:\n  ring_gyro:\n    ros__parameters:\n      a: {b: {c: 1.5}}\n',
    '/*:\n  ros__parameters:\n    a: true\n',
    'ns:\n  ring_gyro:\n    ros__parameters:\n      a: 1\n/ring_gyro:\n  ros__parameters:\n    b: 2\n',
    'other:\n  ros__parameters:\n    a: 1\n',
    '---\nring_gyro:\n  ros__parameters:\n    a: 1\n---\nring_gyro:\n  ros__parameters:\n    b: 2\n',
])
def test_sections_apply_as_rclpy_applies_them(tmp_path, text):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    rcl, mine = rcl_parameters(path), ours(path)
    assert mine.keys() == rcl.keys() and all(same(mine[k], rcl[k]) for k in rcl), (mine, rcl)


def test_sections_of_a_namespaced_node(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('ns:\n  ring_gyro:\n    ros__parameters:\n      a: 1\n/**:\n  ros__parameters:\n    b: 2\n'
                    'ring_gyro:\n  ros__parameters:\n    c: 3\n')
    assert ours(path, '/ns/ring_gyro') == rcl_parameters(path, namespace='/ns') == {'a': 1, 'b': 2}


@pytest.mark.parametrize('text, reason', [
    ('ring_gyro:\n  ros__parameters:\n    axes: [x, y]\n', 'quote it'),
    ('ring_gyro:\n  ros__parameters:\n    a: &v 1\n    b: *v\n', 'aliases'),
    ('ring_gyro:\n  ros__parameters:\n    a:\n', 'no value'),
    ('ring_gyro:\n  ros__parameters:\n    a: [1, 2.5]\n', 'one type'),
    ('ring_gyro:\n  value: 1\n', 'outside ros__parameters'),
    ('ros__parameters:\n  a: 1\n', 'without a node name'),
    ('ring gyro:\n  ros__parameters:\n    a: 1\n', 'not a valid node name'),
    ('ring_gyro:\n  ros__parameters:\n    a: [1, 2\n', 'not valid YAML'),
])
def test_refused_where_rcl_refuses(tmp_path, text, reason):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    assert rcl_refuses(path)
    with pytest.raises(ConfigError, match=reason):
        paramfile.read_params_file(path)


def test_overrides_read_as_rcl_reads_ros_args():
    assert cfg.parse_override('drive.v_dc:=1e4') == ('drive.v_dc', 1e4)
    assert cfg.parse_override('axes:=[z]') == ('axes', ['z'])
    assert cfg.parse_override('axes:=["x","y"]') == ('axes', ['x', 'y'])
    assert cfg.parse_override('model.nonlinear:=n') == ('model.nonlinear', False)
    for bad in ('axes:=[x, y]', 'drive.v_dc:=', 'a:={b: 1}'):
        with pytest.raises(ConfigError):
            cfg.parse_override(bad)


def test_one_verdict_on_unknown_keys(tmp_path):
    """Refused in the node's own section (with the line and a suggestion), ignored under a
    wildcard (other nodes' parameters), rclpy's own parameters accepted."""
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n    robot_description: "<robot/>"\n'
                    'ring_gyro:\n  ros__parameters:\n    use_sim_time: false\n    noise:\n      enabled: n\n')
    assert cfg.load_params_file(path) == {'noise.enabled': False}
    path.write_text('ring_gyro:\n  ros__parameters:\n    drive:\n      vdc: 3.0\n')
    with pytest.raises(ConfigError, match=r"line 4: 'drive.vdc' is not a parameter of /ring_gyro \(did you mean "
                                          r'drive.v_dc\?\)'):
        cfg.load_params_file(path)


def test_ros_params_files_from_argv():
    argv = ['ringgyro_node', '--params-file', 'not_ros.yaml', '--ros-args', '-p', 'a:=1', '--params-file', 'a.yaml',
            '-r', '__node:=x', '--', 'app', '--params-file', 'app.yaml', '--ros-args', '--params-file', 'b.yaml']
    assert paramfile.ros_params_files(argv) == ['a.yaml', 'b.yaml']


@pytest.mark.parametrize('make, reason', [
    (lambda p: p.write_bytes(bytes(range(256)) * 20), 'not UTF-8'),
    (lambda p: p.write_text('ring_gyro:\n  ros__parameters:\n    ' + 'a: {' * 3000 + 'b: 1' + '}' * 3000 + '\n'),
     'nested deeper than 64'),
    (lambda p: p.write_text('ring_gyro:\n  ros__parameters:\n    a: &a [x, x, x, x, x, x, x, x, x]\n'
                            + ''.join(f'    {k}: &{k} [{", ".join([f"*{j}"] * 9)}]\n'
                                      for j, k in zip('abcdefgh', 'bcdefghi'))), 'aliases'),
    (lambda p: p.write_text('x' * (paramfile.MAX_PARAMS_FILE_BYTES + 1)), 'larger than 4 MiB'),
])
def test_hostile_files_one_line(tmp_path, make, reason):
    path = tmp_path / 'p.yaml'
    make(path)
    with pytest.raises(ConfigError, match=reason):
        cfg.load_params_file(path)


def test_the_command_line_overrides_of_this_node_are_found():
    argv = ['ringgyro_node', '-p', 'not:=ros', '--ros-args', '-p', 'drive.vdc:=10.0', '--param', 'axes:=[z]',
            '-p', 'other_node:frame_id:=x', '-p', 'ring_gyro:noise.seed:=3', '-r', 'a:=b', '--', '-p', 'x:=1']
    assert paramfile.ros_param_overrides(argv, 'ring_gyro') == ['drive.vdc', 'axes', 'noise.seed']
