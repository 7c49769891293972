"""Shared by the ddpc nodes: topic contract, parameters, ROS command line, and the
two runtimes (rclpy where it imports, Cyclone DDS otherwise)."""
