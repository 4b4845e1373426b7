"""The bottom layer: what the gait, the simulation node, the bridge and the simulator share.

Its ROS-free modules import nothing of the project: `robot` (the robot's counts, names and
order), `contract` (topic names, frames, units, the checks every command passes), `command`
(the command and its freshness rule), `waveform` (the gait's valve pattern and edge times) and
`directions` (the direction names). `messages` is the one ROS adapter: it converts to and from
the standard ROS messages and holds the QoS profiles.
"""
