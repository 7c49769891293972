"""rosbag2 MCAP bags: writing, recording, reading back, and scoring a bag (report)."""
