"""rclpy side of testbed_common (the only modules here that import rclpy)."""
