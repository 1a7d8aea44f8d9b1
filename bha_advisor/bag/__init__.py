"""ROS 2 bags in MCAP (profile ``ros2``) and their rosbag2 folders, without ROS: reading
(tolerant of damaged files), writing, and ``metadata.yaml``.

Layer rule: may import ``io``, ``msgs``, ``params``, ``model``, ``well`` and ``twin``; never
rclpy, never Rerun.
"""
