"""
The planner's decisions without ROS: from a target to its outcome.

``methods/`` (every planning method behind one signature, a registry), ``settings`` (the
parameters typed), ``requests`` (targets to jobs, refusals), ``observations`` (the current shape),
``reports`` (every status), ``worker`` (the jobs and the solver thread), ``stream`` (waypoints in
their slots), ``loop`` (the closed loop's state machine), ``actions`` (what it asks for), and
``simulation`` (the same loop offline, on a simulated clock). No rclpy, no message package: the
node in :mod:`scope_ros.ros` drives it.
"""
