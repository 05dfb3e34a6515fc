"""pytest set-up of testbed_bringup's tests: the run's own ROS 2 domain, localhost discovery;
this folder on sys.path for the shared test messages (bag_messages.py).
"""
import os
import sys

import testbed_common.testing.isolation  # noqa: F401 (before any test imports rclpy)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))   # bag_messages, hil helpers
