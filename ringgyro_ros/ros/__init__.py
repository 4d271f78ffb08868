"""The thin ROS 2 layer: nodes that translate between the graph and the physics."""
