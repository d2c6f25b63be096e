"""
The ROS layer: the nodes, message conversions, parameters, topic names and QoS, the runner.

The nodes are thin: every decision is :mod:`scope_ros.planning`'s, plain Python tested without
ROS; here messages become its events and its actions become messages.
"""
