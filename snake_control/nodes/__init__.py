"""The ROS 2 nodes (gait, simulation, bridge) and what they share: how a node runs, parameter
descriptors, the actuator status they publish, the simulation's markers."""
