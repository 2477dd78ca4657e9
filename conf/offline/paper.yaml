# The paper's offline optimisation (Sec. III-E): m = 14, n = 5, t_f = 2.6 s, w = 0.999995.
# Run: swingopt stages=[offline] offline=paper
preset: paper
n_ctrl: 14
degree: 5
duration_s: 2.6
weight: 0.999995
hit_time_init_s: 1.6
hit_time_bounds_s: [0.6, 2.0]
grid_rate_hz: 20.0
sole_band_m: 1.0e-4
sole_band_rad: 2.0e-4
band_schedule: [3.0e-3, 1.0e-3]
zmp_margin_m: 0.02
collision_margin_m: 0.03
soles: true               # Eq. 11 (false: the feet constraint removed)
zmp: true
collision: true
# beyond the paper (conf/offline/extended.yaml switches them on)
torque_limit_fraction: null
friction_mu: null
yaw_moment: false
solver: snopt             # chosen by measurement: docs/solver_choice.md
max_iterations: 300
refinements: 2
tolerance: 1.0e-6          # SNOPT major feasibility / optimality tolerance
verify_rate_hz: 1000.0
max_sole_drift_m: 5.0e-4
max_sole_drift_rad: 1.0e-3
sample_rate_hz: 500.0
render: true
