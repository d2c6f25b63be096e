"""
Launch the SCOPE planner and, unless told otherwise, the mock gripper.

``ros2 launch scope_ros scope_ros.launch.py`` starts both with the installed parameter files;
``use_mock:=false`` leaves the mock out (a real robot's driver publishes ``current_shape`` and
follows the waypoints); ``planner_params:=<file>`` and ``mock_params:=<file>`` take other
parameter files; ``rviz:=true`` also opens RViz with the installed view (config/scope_ros.rviz:
the current and target shapes, the planned shapes, both grippers' paths and waypoints).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Return the planner, the mock gripper if ``use_mock`` is true, RViz if ``rviz`` is."""
    config = os.path.join(get_package_share_directory('scope_ros'), 'config')
    return LaunchDescription([
        DeclareLaunchArgument(
            'planner_params', default_value=os.path.join(config, 'planner.yaml'),
            description="the planner's parameter file"),
        DeclareLaunchArgument(
            'mock_params', default_value=os.path.join(config, 'mock_gripper.yaml'),
            description="the mock gripper's parameter file"),
        DeclareLaunchArgument(
            'use_mock', default_value='true',
            description='start the mock gripper (a simulated two-gripper robot)'),
        DeclareLaunchArgument(
            'rviz', default_value='false',
            description="open RViz with scope_ros's view (rviz2 must be installed)"),
        Node(package='scope_ros', executable='planner', name='scope_planner', output='screen',
             parameters=[LaunchConfiguration('planner_params')]),
        Node(package='scope_ros', executable='mock_gripper', name='mock_gripper',
             output='screen', parameters=[LaunchConfiguration('mock_params')],
             condition=IfCondition(LaunchConfiguration('use_mock'))),
        Node(package='rviz2', executable='rviz2', name='rviz2', output='screen',
             arguments=['-d', os.path.join(config, 'scope_ros.rviz')],
             condition=IfCondition(LaunchConfiguration('rviz'))),
    ])
