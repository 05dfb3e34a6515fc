"""ROS 2 nodes of the composition package (thin wrappers over testbed_bringup's pure modules)."""
