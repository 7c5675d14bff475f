"""ROS messages <-> core values, CDR, input checks and diagnostics (no rclpy)."""
