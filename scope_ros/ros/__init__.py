"""
The ROS layer: the nodes, message conversions, parameters, topic names and QoS, the runner.

The plan worker (:mod:`scope_ros.ros.worker`) is plain Python, so that the queue and the waypoint
streams are tested without ROS.
"""
