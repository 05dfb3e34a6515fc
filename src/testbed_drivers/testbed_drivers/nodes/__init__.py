"""Thin rclpy node wrappers around the pure driver cores."""
