# The paper's section 3.3 protocol, as `snake-campaign` runs it by default.
# Every key is optional (missing: the value shown here); an unknown key is refused.
pressures_MPa: [0.40, 0.45, 0.50, 0.55, 0.60, 0.65]  # MPa gauge, every regulator; each <= max_pressure
directions: [forward, reverse]   # reverse: the head's and the tail's signals swapped
trials: 3                        # trials per condition (direction x pressure)
duration_s: 60.0                 # s per trial (simulated s on the simulation, wall s on the robot)
period: 2.0                      # s, the gait period T
shift_percent: 33                # %, lag of each segment behind the one ahead
max_pressure: 0.65               # MPa, the gait's (and the simulation's) max_pressure
real_time_factor: 100.0          # simulation only: most simulated s per wall s (lockstep keeps it exact)
robot_params: ""                 # simulation only: robot YAML for snake_sim (empty: Table 1)
tracker_topic: ""                # robot only: pose topic (PoseStamped or Odometry); empty: none
