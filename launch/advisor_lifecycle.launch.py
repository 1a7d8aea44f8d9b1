"""The advisor as a managed node: ``ros2 launch bha_advisor advisor_lifecycle.launch.py``.

Starts ``bha_advisor_lifecycle_node`` (named ``bha_advisor``, the params file's section),
requests ``configure`` and, once the node is inactive, ``activate``: the node advises from
then on. ``ros2 lifecycle set /bha_advisor deactivate`` (or ``cleanup``, ``shutdown``)
takes it back. Arguments: ``params_file`` (default: the shipped case study) and ``namespace``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, RegisterEventHandler
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    """The managed advisor node, configured and then activated."""
    params = os.path.join(get_package_share_directory("bha_advisor"), "config", "advisor_params.yaml")
    advisor = LifecycleNode(
        package="bha_advisor",
        executable="bha_advisor_lifecycle_node",
        name="bha_advisor",
        namespace=LaunchConfiguration("namespace"),
        parameters=[LaunchConfiguration("params_file")],
        output="screen",
    )
    activate_when_inactive = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=advisor,
        goal_state="inactive",
        entities=[
            LogInfo(msg="bha_advisor configured: activating"),
            EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(advisor),
                                        transition_id=Transition.TRANSITION_ACTIVATE)),
        ],
    ))
    configure = EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(advisor),
                                            transition_id=Transition.TRANSITION_CONFIGURE))
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=params,
                              description="the advisor's ROS parameters file (bha_advisor: ros__parameters)"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node"),
        activate_when_inactive,
        advisor,
        configure,
    ])
