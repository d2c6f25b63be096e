"""
The simulation: cable models, the mock gripper's robot, open- and closed-loop execution, tasks.

No cvxpy and no rclpy: the mock gripper node and the benchmark build on it.
"""
