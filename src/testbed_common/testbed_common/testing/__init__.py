"""Test support shared by every package's tests (installed, so ``colcon test`` finds it).

* :mod:`.isolation`: a ROS 2 domain of the test run's own and localhost-only discovery, set
  when a test session's conftest imports it, before any test imports rclpy;
* :mod:`.paths`: the suite's configuration folder, in a source checkout or an install tree;
* :mod:`.ros_helpers`: node processes and an in-test probe node on a real ROS graph.
"""
