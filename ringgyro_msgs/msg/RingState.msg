# Raw diagnostics of the ringgyro virtual gyroscope: one entry per simulated ring.
# header.stamp is the sample's stamp (the same as the matching sensor_msgs/Imu's; the sensor's clock,
# docs/timing.md), each ring's sample_time_s its true sampling instant; header.frame_id the sensor frame.
std_msgs/Header header
RingSample[] rings
