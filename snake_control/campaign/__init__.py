"""Experiment campaigns: the paper's section 3.3 protocol, run and recorded (`snake-campaign`).

ROS-free: `config` (the protocol file and its checks), `results` (trials.csv, summary.csv),
`speed` (speed from stamped poses by snake_sim.metrics), `bag` (rosbag2 MCAP writer), `plot`
(campaign.png), `operator` (the prompts on the robot), `bookkeeping` (the output directory and
the progress). The run, with ROS imported only when a node is made: `main` (the command line),
`stack` (one stack), `recorder` (the campaign's node), `trial` (one trial), `pool` (the workers).
"""
