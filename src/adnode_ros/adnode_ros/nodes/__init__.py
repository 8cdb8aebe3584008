"""Thin rclpy nodes, one module per executable. Only this package imports rclpy."""
