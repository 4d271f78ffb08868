# Raw diagnostics of the ringgyro virtual gyroscope: one entry per simulated ring.
# header.stamp is the sample time (the same instant as the matching sensor_msgs/Imu),
# header.frame_id the sensor frame.
std_msgs/Header header
RingSample[] rings
