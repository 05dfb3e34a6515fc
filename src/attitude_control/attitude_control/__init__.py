"""attitude_control: quaternion sliding-mode / adaptive-sliding attitude control.

Pure core (no rclpy): :mod:`.quaternion`, :mod:`.error_kinematics`, :mod:`.trajectories`,
:mod:`.laws`, :mod:`.estimation`, :mod:`.params`, :mod:`.validation`, :mod:`.input_checks`,
:mod:`.runtime`, :mod:`.controller_inputs`, :mod:`.controller_params`, and the serialized
hot-path messages :mod:`.cdr_encode` / :mod:`.cdr_fields`. ROS adapters live in :mod:`.nodes`
only.
"""
