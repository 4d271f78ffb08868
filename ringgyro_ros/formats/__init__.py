"""Outside forms of the sensor's data, no rclpy: the ROS messages built from samples (:mod:`.messages`),
the CSV profile files (:mod:`.csv_profiles`) and the console lines (:mod:`.display`)."""
