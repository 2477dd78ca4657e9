# paper_cwc planned with margins for model error, delay and a lower floor friction (issue 12):
# Eq. 12's velocity rows at 95 % of the limits (a tracking overshoot of a few % stays inside the validator's
# 10 % tolerance), and the soles' contact wrench cone at mu 0.55 (holds on a floor of mu 0.6 and up).
# What each margin costs in speed at t_h: docs/artefacts.md (validate, robustness).
# Run: swingopt 'stages=[offline,validate]' offline=robust validate.robustness.enabled=true
defaults:
  - paper_cwc
  - _self_

preset: robust
velocity_limit_fraction: 0.95   # Eq. 12 at 0.95 x the velocity limits
contact_wrench_mu: 0.55         # the plan's friction needs stay below the lowest floor tested (mu 0.6)
