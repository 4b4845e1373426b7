# Parameters of the stack as `snake-bringup` / `ros2 run snake_control bringup` starts it.
# A ROS 2 parameter file keyed by node name; any node can also be given it on its own:
#   ros2 run snake_control gait --ros-args --params-file config/bringup.yaml
# Values given with `--ros-args -p name:=value` after it win.
gait:
  ros__parameters:
    pressure: 0.55          # MPa gauge, every regulator (topics carry pascals); > 0, <= max_pressure
    max_pressure: 0.65      # MPa, read-only at run time
    period: 2.0             # s
    shift_percent: 33       # % of period, lag of each segment behind the one ahead
    direction: forward      # forward | reverse (head and tail signals swapped)
    mode: undulation        # undulation | peristaltic (both chambers of a segment together)
    publish_rate_hz: 20     # Hz, commands repeated between edges (feeds the 0.5 s watchdog)
    autostart: true         # bringup itself starts the gait through ~/enable once all is up
sim:
  ros__parameters:          # all read at start only (read-only at run time)
    real_time_factor: 5.0   # simulated s per wall s; with use_sim_time the sim publishes /clock
    step_s: 0.005           # s of simulated time between commands and /clock ticks
    clock_rate_hz: 1000.0   # most ticks (and /clock messages) per wall second
    state_rate_hz: 50       # Hz of wall time: odom, link_poses, joint_states, applied/*
    marker_rate_hz: 10      # Hz of wall time: markers
    max_pressure: 0.65      # MPa, setpoints above are refused
    command_timeout_s: 0.5  # s of simulated time without commands before the chambers vent
    robot_params: ""        # robot YAML for snake_sim (empty: the installed config/robot.yaml)
    hardware_id: snake_sim
