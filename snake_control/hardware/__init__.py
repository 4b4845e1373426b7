"""The hardware link, free of ROS: the serial protocol, the serial link and the hardware profile."""
