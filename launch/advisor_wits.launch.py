"""The advisor fed by a rig's WITS0 stream: ``ros2 launch bha_advisor advisor_wits.launch.py``.

Two nodes: ``bha_advisor_wits_bridge`` (WITS0 from a TCP server, the rig's EDR, to the WOB,
steering and survey topics) and ``bha_advisor_node``. Arguments: ``params_file`` (the
advisor's, default the shipped case study), ``wits_host`` and ``wits_port`` (default
127.0.0.1:5000, e.g. ``bha-advisor wits-serve``), ``wits_map_file`` (empty: the shipped
config/wits_map.yaml) and ``namespace``. The bridge turns a steering ratio into a force
with its own ``actuator.force_max_n`` (default: the advisor's default); a params file that
changes the advisor's gives the bridge's too, in a ``bha_advisor_wits_bridge:`` section (the
bridge reads the same file; the arguments here take precedence).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    """The WITS bridge and the advisor node, in one namespace."""
    params = os.path.join(get_package_share_directory("bha_advisor"), "config", "advisor_params.yaml")
    namespace = LaunchConfiguration("namespace")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=params,
                              description="the advisor's ROS parameters file (bha_advisor: ros__parameters)"),
        DeclareLaunchArgument("wits_host", default_value="127.0.0.1",
                              description="WITS0 TCP server (the rig's EDR) to connect to"),
        DeclareLaunchArgument("wits_port", default_value="5000", description="WITS0 TCP port"),
        DeclareLaunchArgument("wits_map_file", default_value="",
                              description="WITS code mapping YAML (empty: the shipped default)"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of both nodes"),
        Node(
            package="bha_advisor",
            executable="bha_advisor_wits_bridge",
            name="bha_advisor_wits_bridge",
            namespace=namespace,
            parameters=[LaunchConfiguration("params_file"), {
                "wits.source": "tcp",
                "wits.host": LaunchConfiguration("wits_host"),
                "wits.port": LaunchConfiguration("wits_port"),
                "wits.map_file": LaunchConfiguration("wits_map_file"),
            }],
            output="screen",
        ),
        Node(
            package="bha_advisor",
            executable="bha_advisor_node",
            name="bha_advisor",
            namespace=namespace,
            parameters=[LaunchConfiguration("params_file")],
            output="screen",
        ),
    ])
