# The fastest swing that executes under its perturbations: robust.yaml's margins (contact wrench cone at mu 0.55) with
# the velocity rows at 0.85 of the limits, Eq. 12 on every piece's Bernstein coefficients (the tighter sufficient
# condition, docs/offline.md "A tighter hull") and Eq. 13 over every pair PyBullet collides (collision_scope: all).
# Measured 2026-12-25 (2 cores, beside another solve): verified at 1 kHz after 8 of the 12 exchange rounds, 284 s,
# 15.35 m/s at t_h 1.467 s; PyBullet nominal 15.36 m/s, stabiliser off and with the ball a success; robustness
# 10 of 11 with the validator's delay compensation and capped arm-inertia floor (conf/validate/default.yaml): only
# delay 10 ms fails (falls standing, as every plan does). Velocity fraction 0.95 (robust.yaml's): 16.47 m/s but 7 of
# 11 (mass x1.1: the sweet spot 8.3 cm off at t_h; mu 0.5: ZMP out; delay 5 ms: a sole turns 11.7 deg);
# 0.90: 15.71 m/s, 9 of 11 (mass x0.9: RARM_JOINT3 overspeeds).
# Run: swingopt 'stages=[offline,validate]' offline=robust_bernstein validate.robustness.enabled=true
defaults:
  - robust
  - _self_

preset: robust_bernstein
hull: bernstein
velocity_limit_fraction: 0.85   # 0.95 (robust.yaml's) and 0.90: faster, fewer perturbations survived (above)
