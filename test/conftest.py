"""Shared pytest set-up.

Every test run gets its own ROS 2 domain (ROS_DOMAIN_ID in 1..101, derived from the process id)
and localhost-only discovery, set before any test imports rclpy, so nodes started here (in
process or as child processes, which inherit the environment) never see another run's graph.
"""
import os
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
sys.path.insert(0, str(REPO / 'test'))     # shared helpers (ros_helpers.py)

if 'TESTBED_KEEP_DOMAIN' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 101)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# participants announce themselves every 0.25 s (config/fastdds_discovery.xml), as in the main
# job: a node started by a test is found in well under a second, not at the next 3 s announcement
from testbed_bringup.dds_discovery import use_quick_discovery  # noqa: E402
use_quick_discovery()
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '1')
