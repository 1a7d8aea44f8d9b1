"""Everything that imports rclpy: the advisor node and its managed (lifecycle) form, message
conversions, the QoS profiles, DDS settings, live play/record and the WITS and OPC UA bridges.

Layer rule: the only layer that imports rclpy or the generated ``bha_advisor_msgs``; may import
every layer below it. Callbacks stay thin: convert, call the pure ``twin``, publish. Nothing
below imports from here.
"""
