"""Experiment campaigns: the paper's section 3.3 protocol, run and recorded (`snake-campaign`).

ROS-free: `config` (the protocol file and its checks), `results` (trials.csv, summary.csv),
`speed` (speed from stamped poses by snake_sim.metrics), `bag` (rosbag2 MCAP writer), `plot`
(campaign.png). ROS: `runner` (the stacks, the recorder node, the operator's prompts, main).
"""
