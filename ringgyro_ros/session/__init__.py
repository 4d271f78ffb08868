"""The sensor run on an input timeline, no rclpy: the input rules (:mod:`.commands`) and the sensor
session (:mod:`.sensor_session`) that the node and the bag converter both run."""
