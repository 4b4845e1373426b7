# Model parameters of the soft snake (docs: docs/model.md; paper Table 1).
# Every value is in SI units unless the comment says otherwise. Load with
# snake_sim.params.load_params("config/robot.yaml"); unknown keys are refused.
robot:
  model: prb         # -, prb (the paper's model) or axial (chambers stretch), docs/model.md
  m_b: 0.02          # kg, mass of one link
  a: 0.018           # m, link centroid to its rear end
  b: 0.018           # m, link centroid to its front end
  c: 0.018           # m, body axis to each actuator's line (half width)
  g: 9.81            # m/s^2
  mu_tf: 0.3         # -, tangential Coulomb friction moving head first (scales' easy way)
  mu_tb: 0.5         # -, tangential Coulomb friction moving tail first
  mu_n: 0.5          # -, normal Coulomb friction
  eta_t: 0.01        # N*s/m, tangential viscous friction
  eta_n: 0.05        # N*s/m, normal viscous friction
  v_s: 0.001         # m/s, velocity scale of the smooth sign tanh(v / v_s)
  c_k: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]                    # N*s/m, actuator dampers
  k_w: [0.6, 0.8, 0.0, 0.6, 0.8, 0.0, 0.6, 0.8]          # N*m/rad, joint springs
  zeta_w: [0.2, 0.2, 1000, 0.2, 0.2, 1000, 0.2, 0.2]     # N*m*s/rad, joint dampers
  period: 2.0        # s, gait period T
  shift_percent: 33  # %, lag of each segment behind the one ahead, in percent of T
  epsilon: 2.0       # -, smoothness of the tanh drive
  chamber_lag: 0.1   # s, chamber pneumatic lag tau (valve drive)
  regulator_lag: 0.2 # s, regulator first-order lag (valve drive)
  k_A: 40.0          # N/MPa, actuator force per unit gauge pressure (valve drive)
  # axial model only (model: axial); the prb model ignores them and has the robot's 3 segments
  segments: 3        # -, segments of the simulated chain, 1 to 9 (ROS node: 3)
  k_axial: 30000.0   # N/m, axial stiffness of each soft joint inside a segment
  zeta_axial: 30.0   # N*s/m, axial damping of each soft joint inside a segment
# Physical ranges: where the real robot's values plausibly lie. `snake-sim fit` keeps fitted values
# inside them, `snake-sim sensitivity` samples them; the simulation itself does not read them.
# [low, high] or [low, high, log] (log: sampled and scaled in log10). `<list>_scale` is one factor
# on all entries of a list parameter (c_k, k_w, zeta_w).
ranges:
  m_b: [0.015, 0.03]               # kg: the links weigh 15-30 g
  c: [0.010, 0.025]                # m: actuator line's distance from the axis
  mu_tf: [0.05, 1.0]               # -: Coulomb friction on sand
  mu_tb: [0.05, 1.0]
  mu_n: [0.05, 1.0]
  eta_t: [0.0, 0.1]                # N*s/m
  eta_n: [0.0, 0.5]                # N*s/m
  v_s: [1.0e-4, 1.0e-2, log]       # m/s: the smooth sign's scale, a numerical choice
  epsilon: [1.0, 10.0]             # -: tanh drive only
  chamber_lag: [0.02, 0.5]         # s
  regulator_lag: [0.05, 1.0]       # s
  k_A: [10.0, 120.0]               # N/MPa: effective chamber area 0.1-1.2 cm^2
  c_k_scale: [0.25, 4.0, log]      # factor on the actuator dampers
  k_w_scale: [0.25, 4.0, log]      # factor on the joint springs
  zeta_w_scale: [0.25, 4.0, log]   # factor on the joint dampers (the rigid joints' too)
  k_axial: [15000.0, 80000.0, log] # N/m: a segment's stroke of 10-2 % at 0.55 MPa (docs/model.md)
  zeta_axial: [3.0, 300.0, log]    # N*s/m: under- to overdamped stretch
