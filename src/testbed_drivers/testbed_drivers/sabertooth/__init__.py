"""Sabertooth 2x32 pure core: protocol encoders/decoder, configuration and driver core.

Nothing in this sub-package imports rclpy; the ROS node is
:mod:`testbed_drivers.nodes.sabertooth_driver`.
"""
