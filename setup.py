"""Build and install ringgyro_ros (ament_python) with its small C integration kernel."""
import os
from glob import glob

from setuptools import Extension, find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

PACKAGE = 'ringgyro_ros'
KERNEL_SOURCES = ('binding', 'rg_carrier', 'rg_envelope', 'rg_affine', 'rg_compose', 'rg_envelope_driver', 'rg_pool',
                  'rg_controller', 'rg_input', 'rg_csv', 'rg_rng')

CONSOLE_SCRIPTS = {
    'ringgyro_sim': 'ringgyro_ros.cli.sim:main',
    'ringgyro_node': 'ringgyro_ros.ros.gyro_node:main',
    'ringgyro_profile': 'ringgyro_ros.ros.profile_node:main',
    'ringgyro_monitor': 'ringgyro_ros.ros.monitor_node:main',
    'ringgyro_bag': 'ringgyro_ros.cli.bag:main',
    'ringgyro_analyze': 'ringgyro_ros.cli.analyze:main',
    'ringgyro_mc': 'ringgyro_ros.cli.mc:main',
}

LAUNCHER = """{shebang}
# {name}: {target} (a direct import: setuptools' generic wrapper looks the entry point up through
# importlib.metadata first, which costs about 50 ms of every start). While the modules load, SIGINT and
# SIGTERM have their default action (a Ctrl-C then ends the process quietly, not with an import's
# traceback); main() gets Python's KeyboardInterrupt for SIGINT.
import signal
import sys

signal.signal(signal.SIGINT, signal.SIG_DFL)
signal.signal(signal.SIGTERM, signal.SIG_DFL)

from {module} import {function}

if __name__ == '__main__':
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.exit({function}())
"""


def _direct_launchers(directory):
    """Rewrite the console scripts setuptools wrote in ``directory`` as direct imports (same interpreter)."""
    for name, target in CONSOLE_SCRIPTS.items():
        path = os.path.join(directory or '', name)
        if not os.path.isfile(path) or os.path.islink(path):
            continue
        with open(path, encoding='utf-8') as f:
            shebang = f.readline().rstrip('\n')
        if not shebang.startswith('#!'):
            continue
        module, function = target.split(':')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(LAUNCHER.format(shebang=shebang, name=name, target=target, module=module, function=function))


class InstallScripts(install_scripts):
    def run(self):
        super().run()
        _direct_launchers(self.install_dir)


class Develop(develop):
    def install_wrapper_scripts(self, dist):
        result = super().install_wrapper_scripts(dist)
        _direct_launchers(self.script_dir)
        return result


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    ext_modules=[
        # The C sources live inside the package folder so that colcon's
        # --symlink-install (which builds from the build directory) finds them.
        Extension(
            PACKAGE + '.kernel._ringkernel',
            sources=[f'{PACKAGE}/kernel/{name}.c' for name in KERNEL_SOURCES],
            depends=glob(PACKAGE + '/kernel/*.h'),
            extra_compile_args=['-O3', '-std=c99', '-pthread'],
            extra_link_args=['-pthread'],
        ),
    ],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/presets', glob('config/presets/*.yaml')),
        ('share/' + PACKAGE + '/config/mc', glob('config/mc/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='ringgyro maintainers',
    maintainer_email='maintainers@ringgyro.dev',
    description='Virtual ring-type MEMS vibratory gyroscope for ROS 2.',
    license='Apache-2.0',
    entry_points={'console_scripts': [f'{name} = {target}' for name, target in CONSOLE_SCRIPTS.items()]},
    cmdclass={'install_scripts': InstallScripts, 'develop': Develop},
)
