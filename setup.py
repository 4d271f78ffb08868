"""Build and install ringgyro_ros (ament_python) with its small C integration kernel."""
from glob import glob

from setuptools import Extension, find_packages, setup

PACKAGE = 'ringgyro_ros'
KERNEL_SOURCES = ('binding', 'rg_carrier', 'rg_envelope', 'rg_controller', 'rg_input', 'rg_csv')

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
            extra_compile_args=['-O3', '-std=c99'],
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
    entry_points={
        'console_scripts': [
            'ringgyro_sim = ringgyro_ros.cli.sim:main',
            'ringgyro_node = ringgyro_ros.ros.gyro_node:main',
            'ringgyro_profile = ringgyro_ros.ros.profile_node:main',
            'ringgyro_monitor = ringgyro_ros.ros.monitor_node:main',
            'ringgyro_bag = ringgyro_ros.cli.bag:main',
            'ringgyro_analyze = ringgyro_ros.cli.analyze:main',
            'ringgyro_mc = ringgyro_ros.cli.mc:main',
        ],
    },
)
