"""SCOPE shape planning for deformable linear objects, as ROS 2 nodes."""
