"""attitude_control: quaternion sliding-mode / adaptive-sliding attitude control.

Pure core (no rclpy): :mod:`.quaternion`, :mod:`.error_kinematics`, :mod:`.trajectories`,
:mod:`.laws`, :mod:`.estimation`, :mod:`.params`. ROS adapters live in :mod:`.nodes` only.
"""
