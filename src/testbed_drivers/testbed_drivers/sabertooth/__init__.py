"""Sabertooth 2x32 pure core: protocol encoders/decoder, the node's parameter schema
(:mod:`.parameters`), configuration (:mod:`.config`) and driver core with the safety gate
(:mod:`.bus`).

Nothing in this sub-package imports rclpy; the ROS node is
:mod:`testbed_drivers.nodes.sabertooth_driver`.
"""
