"""The message contract between the gait, the simulation node and the hardware bridge.

`snake_msgs_py.contract` is plain Python (names, orders, units, checks); `snake_msgs_py.messages`
converts to and from the standard ROS messages and holds the QoS profiles.
"""
