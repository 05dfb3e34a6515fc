"""rclpy nodes of attitude_control (thin wrappers around the pure core)."""
