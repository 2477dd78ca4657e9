# The paper's problem (Eqs. 9-15) plus the one condition that makes its fixed soles physical:
# the ground wrench inside both soles' contact wrench cone (robots/wrench_cone.py, docs/offline.md).
# The pure paper optimum needs more friction than the validation floor's mu = 0.8 from 0.58 s (the
# validate stage's friction certificate) and slips in PyBullet; this one is planned at mu 0.7.
# Run: swingopt 'stages=[offline,validate]' offline=paper_cwc
defaults:
  - paper
  - _self_

preset: paper_cwc
contact_wrench_mu: 0.7   # below the validation floor's 0.8
collision_screen_start: false  # screened at the start swing, the main solve crossed the arms (355 s, 7 rounds); 210 s, 4 rounds
optimality_tolerance: 1e-4   # at 1e-6 IPOPT reached the optimum in ~130 iterations, then dithered to the 300-iteration limit (262 s)
