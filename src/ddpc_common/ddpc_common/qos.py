"""The QoS every ddpc endpoint uses, as plain constants (no middleware imported here).

ros.py builds rclpy's QoS profiles from these: RELIABLE, VOLATILE,
KEEP_LAST(QUEUE_DEPTH) writers as rclpy's default, KEEP_LAST(READER_DEPTH)
readers (a burst from another writer on the topic must not evict real
samples), KEEP_ALL readers for recorders.
"""

QUEUE_DEPTH = 10  # writers, as rclpy's default
READER_DEPTH = 100  # readers

# ROS 2 Jazzy type hashes (RIHS01) of the recorded types, in a bag's metadata as rosbag2 writes them
FLOAT64_MULTI_ARRAY_TYPEHASH = "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"
PARAMETER_EVENT_TYPEHASH = "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204"
