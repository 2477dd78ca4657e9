# The fastest swing that executes: robust.yaml's margins (velocity 0.95 of the limits, contact wrench cone at mu 0.55)
# with Eq. 12 on every piece's Bernstein coefficients (the tighter sufficient condition, docs/offline.md "A tighter
# hull") and Eq. 13 over every pair PyBullet collides (collision_scope: all, paper.yaml).
# Measured 2026-12-22 (2 cores, beside two other solves, 793 s): 16.19 m/s at t_h 1.439 s planned, verified at 1 kHz;
# PyBullet nominal 16.20 m/s (+0.1 %), with the ball a success; robustness 7 of 11 (mass x0.9 / x1.1 and delay 5 ms:
# velocity_limit on RARM_JOINT1 / LARM_JOINT1; delay 10 ms falls standing, as every plan does). 5 exchange rounds
# left it 1.1 mm outside the ZMP tolerance; 8 (paper.yaml's) converge.
# 2026-12-24, another host: 8 rounds end outside the 1 kHz check, with the exchange of before (ZMP 2.5 cm out) and with
# the restart after crossed pairs (the left hand through the right thigh, 16 cm): the pool's pairs join too late for a
# swing that explores this far (docs/offline.md, "Every pair PyBullet collides"). With the start solve unscreened
# (paper_cwc's collision_screen_start: false, inherited): restarts in rounds 3 and 4, 8 rounds, 16 min beside another
# run, the check 1.7 mm outside the contact wrench tolerance (cone at 1.04 s): still exit 2 there.
# 2026-12-25, that host, with robust.yaml's refinements 12 (inherited): restarts in rounds 3 and 4, verified after 9
# rounds, 16.47 m/s at t_h 1.472 s, PyBullet nominal 16.47 m/s (642 s alone; robustness not re-run).
# Run: swingopt 'stages=[offline,validate]' offline=robust_bernstein validate.robustness.enabled=true
defaults:
  - robust
  - _self_

preset: robust_bernstein
hull: bernstein
