"""The QoS every ddpc endpoint uses, as plain constants (no middleware imported here).

Both runtimes build their QoS objects from these: RELIABLE, VOLATILE,
KEEP_LAST(QUEUE_DEPTH) writers as rclpy's default, KEEP_LAST(READER_DEPTH)
readers (a burst from another writer on the topic must not evict real
samples), KEEP_ALL readers for recorders.
"""

QUEUE_DEPTH = 10  # writers, as rclpy's default
READER_DEPTH = 100  # readers

# ROS 2 Jazzy type hashes (RIHS01), put in every endpoint's USER_DATA as rmw does
FLOAT64_MULTI_ARRAY_TYPEHASH = "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"
PARAMETER_EVENT_TYPEHASH = "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204"
DIAGNOSTIC_ARRAY_TYPEHASH = "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e"
PARTICIPANT_ENTITIES_INFO_TYPEHASH = "RIHS01_91a0593bacdcc50ea9bdcf849a938b128412cc1ea821245c663bcd26f83c295e"
