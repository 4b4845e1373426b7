"""Measuring the robot from a camera: ArUco markers on the robot and on the bed. No ROS import."""
