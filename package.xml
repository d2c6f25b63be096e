<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scope_ros</name>
  <version>0.1.0</version>
  <description>
    SCOPE shape planning for deformable linear objects (cables, ropes, sutures) held by two
    grippers: one convex problem (cvxpy + Clarabel) from the cable's current shape to a target
    shape, a timed trajectory of shapes, streamed gripper waypoints and a mock gripper.
  </description>
  <maintainer email="maintainers@scope-ros.dev">scope_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <!-- No middleware is forced on ROS users: the PyPI set-up (requirements.txt) installs Fast DDS. -->
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-cvxpy-pip</exec_depend>
  <!-- Only for the launch file's rviz:=true. -->
  <exec_depend>rviz2</exec_depend>
  <!-- clarabel, qdldl, threadpoolctl, numba and mujoco have no rosdep keys checked here: pip
       installs them from requirements.txt (cvxpy also depends on clarabel and, through OSQP,
       on qdldl). -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
