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
collision_geometry: boxes     # with the soft box minimum (paper.yaml); on capsules the plan's racket met LARM_LINK5 in PyBullet
extra_collision_pairs:        # this swing's racket passes the held left forearm in the follow-through (PyBullet: RACKET /
  - [RACKET, LARM_LINK5]      # LARM_LINK5 at 1.596 s without these pairs); the paper presets do not come near it
  - [RACKET, LARM_LINK6]
  - [RACKET, LARM_LINK7]
# The screens of paper.yaml lose this preset's swing: with them exchange round 1 hit IPOPT's 300-iteration limit
# and the 1 kHz check failed by 0.47 m (ZMP), 94 mm (collision), 3 N m (torque). Without them 6 rounds pass
# (measured 2026-12-21: 12.29 m/s at t_h 1.451 s; five rounds left RACKET-LARM_LINK7 4.3 mm inside the margin).
collision_screen_m: null
zmp_screen_m: null
