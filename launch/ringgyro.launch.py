"""Launch the virtual ring gyroscope (real ROS 2 Jazzy installs; launch_ros is not on PyPI).

    ros2 launch ringgyro_ros ringgyro.launch.py [params_file:=FILE] [input_topic:=TOPIC]
                                                 [use_sim_time:=true] [profile:=demo|const:W|...]

Starts ``ringgyro_node`` with ``config/ringgyro.yaml`` (or ``params_file``), its input
remapped from ``input_topic``; with ``profile`` set, also ``ringgyro_profile`` publishing
that body-rate profile on the input topic (for a self-contained demo or HIL test).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory('ringgyro_ros'), 'config', 'ringgyro.yaml')
    params_file = LaunchConfiguration('params_file')
    input_topic = LaunchConfiguration('input_topic')
    use_sim_time = LaunchConfiguration('use_sim_time')
    profile = LaunchConfiguration('profile')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS 2 parameters file of the node ring_gyro'),
        DeclareLaunchArgument('input_topic', default_value='angular_velocity_cmd',
                              description='topic carrying the true body rate (rad/s, sensor frame)'),
        DeclareLaunchArgument('use_sim_time', default_value='false', description='follow /clock'),
        DeclareLaunchArgument('profile', default_value='',
                              description='if set, also publish this body-rate profile (e.g. demo)'),
        Node(package='ringgyro_ros', executable='ringgyro_node', name='ring_gyro', output='screen',
             parameters=[params_file, {'use_sim_time': use_sim_time}],
             remappings=[('angular_velocity_cmd', input_topic)]),
        Node(package='ringgyro_ros', executable='ringgyro_profile', name='ringgyro_profile', output='screen',
             parameters=[{'profile': profile, 'use_sim_time': use_sim_time}],
             remappings=[('angular_velocity_cmd', input_topic)],
             condition=IfCondition(PythonExpression(["'", profile, "' != ''"]))),
    ])
