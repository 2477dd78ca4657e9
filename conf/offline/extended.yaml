# Beyond the paper: joint torque limits, sole friction and yaw moment (the paper's robot slipped).
# Run: swingopt stages=[offline] offline=extended
defaults:
  - paper
  - _self_

preset: extended
torque_limit_fraction: 0.8   # |tau_j| <= 0.8 x the figures' peak torque, from inverse dynamics
friction_mu: 0.5             # below the validation floor's 0.8
yaw_moment: true             # |n_z| <= mu f_z rho per sole
refine_solver: casadi_ipopt  # warm-started from the previous primal-dual point: SNOPT's QPs stalled on the dense torque / yaw rows
collision_geometry: capsules  # with boxes the exchange ended 0.44 mm beyond the 1 mm collision tolerance after 3 rounds
                              # (non-smooth box minimum + yaw rows); the validator still collides the URDF boxes
