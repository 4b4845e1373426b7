"""The simulation node's logic without ROS: `lockstep` (the clock that waits for the gait)."""
