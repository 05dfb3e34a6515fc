"""attitude_control: quaternion sliding-mode / adaptive-sliding attitude control.

Pure core (no rclpy): :mod:`.error_kinematics`, :mod:`.trajectories`, :mod:`.laws`,
:mod:`.estimation`, :mod:`.controller_schema` (the controller node's parameters),
:mod:`.controller_config` (their typed configuration), :mod:`.plausibility` (input checks),
:mod:`.input_handling` and :mod:`.controller_runtime` (what the node does with its inputs,
free of ROS). Quaternions, validation, the topic contract and the CDR codec are
testbed_common's. ROS adapters live in :mod:`.nodes` only.
"""
