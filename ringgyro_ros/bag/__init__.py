"""Rosbag2 pipeline: recorded body rates in, simulated gyro out (rosbags; no ROS graph)."""
