# A fast swing planned with margins for its perturbations: robust.yaml's margins (contact wrench cone at mu 0.55) with
# the velocity rows at 0.85 of the limits, Eq. 12 on every piece's Bernstein coefficients (the tighter sufficient
# condition, docs/offline.md "A tighter hull") and Eq. 13 over every pair PyBullet collides (collision_scope: all).
# Measured 2026-12-25 (2 cores), from the model and key poses `swingopt 'stages=[model,keypose]'` writes:
# verified at 1 kHz after 9 exchange rounds of the 12 allowed (rounds 3 and 4 at their 300-iteration cap), 391-412 s,
# 15.55 m/s at t_h 1.177 s; PyBullet nominal 15.54 m/s, stabiliser off and with the ball a success; robustness 10 of
# 11 with the validator's defaults (the controller's model predicting the delay and sizing the PD,
# conf/validate/default.yaml): only mass x1.1 fails (the sweet spot 5.1 cm from the plan at t_h, limit 5); with
# the first-order prediction and the arms' floor capped at 1.5 x, 8 (mass x0.9: RARM_JOINT2 overspeeds; mass x1.1:
# 5.2 cm; delay 10 ms: falls standing). An earlier
# session's solve from its own model and key poses ended in another basin: 15.35 m/s at t_h 1.467 s. Velocity
# fraction 0.95 (robust.yaml's), on those inputs and the validator of then: 16.47 m/s, 7 of 11 (mass x1.1: the sweet
# spot 8.3 cm off at t_h; mu 0.5: ZMP out; delay 5 ms: a sole turns 11.7 deg); 0.90: 15.71 m/s, 9 of 11.
# Run: swingopt 'stages=[offline,validate]' offline=robust_bernstein validate.robustness.enabled=true
defaults:
  - robust
  - _self_

preset: robust_bernstein
hull: bernstein
velocity_limit_fraction: 0.85   # 0.95 (robust.yaml's), 0.90: faster, fewer runs survived (above, earlier inputs)
