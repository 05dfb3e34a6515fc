"""pytest set-up of sim_plant's tests: the run's own ROS 2 domain, localhost discovery."""
import testbed_common.testing.isolation  # noqa: F401 (before any test imports rclpy)
