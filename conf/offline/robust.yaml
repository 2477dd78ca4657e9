# paper_cwc planned with margins for model error, delay and a lower floor friction (issue 12):
# Eq. 12's velocity rows at 95 % of the limits (a tracking overshoot of a few % stays inside the validator's
# 10 % tolerance), and the soles' contact wrench cone at mu 0.55 (holds on a floor of mu 0.6 and up).
# What the margins cost in speed at t_h (measured 2026-12-25, both together): paper_cwc 14.43 m/s, robust 13.13 m/s
# (-9 %), with robustness 8 -> 10 of 11 (mass x0.9 and mu 0.5 now pass; delay 10 ms fails both).
# Run: swingopt 'stages=[offline,validate]' offline=robust validate.robustness.enabled=true
defaults:
  - paper_cwc
  - _self_

preset: robust
velocity_limit_fraction: 0.95   # Eq. 12 at 0.95 x the velocity limits
contact_wrench_mu: 0.55         # the plan's friction needs stay below the lowest floor tested (mu 0.6)
refinements: 12                 # 8 ended 4.9 mm inside LARM_LINK7-RACKET (round 6 a restart: BODY-arm pairs crossed); 12: verified,
                                # 13.13 m/s at t_h 1.450 s, PyBullet success, robustness 10 of 11 (RUN/robust_k12, 2026-12-25)
