"""Bring up the BHA steering advisor: ``ros2 launch bha_advisor advisor.launch.py``.

Arguments: ``params_file`` (default: the shipped case study, share/bha_advisor/config/
advisor_params.yaml) and ``namespace``. The node is named ``bha_advisor``, the section the
params file gives it (the node refuses a file with no section for its name).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    """The advisor node with its parameters file."""
    params = os.path.join(get_package_share_directory("bha_advisor"), "config", "advisor_params.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=params,
                              description="the advisor's ROS parameters file (bha_advisor: ros__parameters)"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node"),
        Node(
            package="bha_advisor",
            executable="bha_advisor_node",
            name="bha_advisor",
            namespace=LaunchConfiguration("namespace"),
            parameters=[LaunchConfiguration("params_file")],
            output="screen",
        ),
    ])
