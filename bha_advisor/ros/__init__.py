"""Everything that imports rclpy: the node, message conversions, the QoS profiles and live
play/record (and, as it arrives, the WITS bridge node).

Layer rule: the only layer that imports rclpy or the generated ``bha_advisor_msgs``. Callbacks
stay thin: convert, call the pure ``twin``, publish. Nothing below imports from here.
"""
