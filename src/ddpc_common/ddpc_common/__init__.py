"""Shared by the ddpc nodes: topic contract, parameters, the rclpy node base and executor."""
