"""After setup: the interface imports and every executable resolves like `ros2 run` does."""
import ast
import os
import pathlib
import xml.etree.ElementTree as ET

from ament_index_python.packages import get_package_prefix, get_package_share_directory

ROOT = pathlib.Path(__file__).resolve().parents[1]


def console_scripts() -> dict:
    """setup.py's CONSOLE_SCRIPTS: executable name -> 'module:function'."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'CONSOLE_SCRIPTS':
            return ast.literal_eval(node.value)
    raise AssertionError('setup.py has no CONSOLE_SCRIPTS')


def test_ring_state_message_imports_with_documented_fields():
    from ringgyro_msgs.msg import RingSample, RingState
    msg = RingState()
    msg.rings.append(RingSample(axis='z', a_m=1e-7, estimated_rate_rad_s=0.5, status=RingSample.STATUS_OK))
    assert msg.rings[0].estimated_rate_rad_s == 0.5
    fields = RingSample.get_fields_and_field_types()
    for name in ('a_m', 'a_dot_m_s', 'b_m', 'b_dot_m_s', 'drive_amplitude_m', 'drive_phase_rad',
                 'sense_in_phase_m', 'sense_quadrature_m', 'true_rate_rad_s', 'estimated_rate_rad_s',
                 'drive_frequency_hz', 'min_gap_m', 'status', 'status_message', 'sensitive_axis'):
        assert name in fields
    assert 'header' in RingState.get_fields_and_field_types()


def test_every_executable_resolves_through_the_ament_index():
    prefix = pathlib.Path(get_package_prefix('ringgyro_ros'))
    names = console_scripts()
    assert 'ringgyro_sim' in names
    for name, target in names.items():
        path = prefix / 'lib' / 'ringgyro_ros' / name
        assert path.is_file() and os.access(path, os.X_OK), path
        # a direct import of the entry point (setup.py's launchers), not setuptools' importlib.metadata lookup
        module, function = target.split(':')
        text = path.read_text()
        assert f'from {module} import {function}\n' in text and 'load_entry_point' not in text, path


def test_share_has_package_xml_and_config():
    share = pathlib.Path(get_package_share_directory('ringgyro_ros'))
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'ringgyro.yaml').is_file()


def test_package_xml_declares_runtime_dependencies():
    root = ET.parse(ROOT / 'package.xml').getroot()
    deps = {e.text for e in root if e.tag in ('depend', 'exec_depend')}
    for key in ('rclpy', 'sensor_msgs', 'geometry_msgs', 'std_msgs', 'diagnostic_msgs', 'rcl_interfaces',
                'nav_msgs', 'ringgyro_msgs', 'python3-numpy', 'python3-scipy', 'python3-yaml'):
        assert key in deps, key
    assert root.find('export/build_type').text == 'ament_python'


def test_launch_file_installed_and_names_real_executables():
    """launch_ros is not on PyPI, so the file is checked statically: it parses, is installed,
    and every executable and file it names exists."""
    import ast
    share = pathlib.Path(get_package_share_directory('ringgyro_ros'))
    path = share / 'launch' / 'ringgyro.launch.py'
    tree = ast.parse(path.read_text())
    names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in names
    executables = {kw.value.value for n in ast.walk(tree) if isinstance(n, ast.Call)
                   for kw in n.keywords if kw.arg == 'executable'}
    assert executables == {'ringgyro_node', 'ringgyro_profile'}
    for exe in executables:
        assert exe in console_scripts()
    assert "'config', 'ringgyro.yaml'" in path.read_text() and (share / 'config' / 'ringgyro.yaml').is_file()
