"""Pure physics and signal processing of the ring gyroscope (no ROS imports)."""
