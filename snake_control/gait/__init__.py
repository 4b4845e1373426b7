"""The gait scheduler: when each valve opens and what each regulator is set to (no ROS)."""
