"""ringgyro: a virtual ring-type MEMS vibratory gyroscope for ROS 2."""
