"""The rclpy nodes and tools: fusion node, integrity monitor, stack, play, record."""
