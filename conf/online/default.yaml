# Online swing modification (stages/online/, paper Sec. IV-V, issue 9; docs/artefacts.md "online.mcap").
# Run: swingopt 'stages=[online]' offline=paper_cwc inputs.offline=/path/to/offline.mcap
# The target ball position drifts on the hitting plane (world XZ through the planned sweet spot at t_h):
# r(t) = r_0 + delta_r t; the swing is modified every update_period_s from t = 0 to t_end = t_h - stop_before_hit_s
# and executed in PyBullet with the ZMP stabiliser (the validate stage's run and its validate.* settings).
methods: [paper]            # paper: racket-arm IK (Eq. 16) + per-joint QP (Eqs. 17-19); balance: the balance-aware QP
delta_r_m_s: [0.0, -0.2]    # the single case's [delta r_x, delta r_z] [m/s] (the paper's Figs. 11, 13, 14)
update_period_s: 0.065      # delta t (paper: 0.065 s; 0.005 s is 200 Hz)
stop_before_hit_s: 0.166    # t_h - t_end (paper: 1.596 - 1.43 s); t_end must lie in (0, t_h)
ik_max_iterations: 50       # the paper method's IK iterations per update (every IK that succeeded in the paper_cwc sweep took
                            # <= 3 with the first-order warm start; a target out of reach with the normal kept is named
                            # ik_out_of_reach after its residual stalls, 18-50 iterations: 0.2-0.5 ms compiled)
qp_backend: daqp            # daqp (dense dual active set, ~0.03 ms a solve) | clarabel (direct, ~1.5 ms) | cvxpy (DPP + Clarabel)
qp_batching: block          # block (one block-diagonal QP for the 8 arm joints) | per_joint
reference_update: exact     # exact: the validate stage's build of each window (70-130 ms an update: the judge of every
                            # measurement) | first_order: exact joint targets and racket, first-order feed-forward / ZMP
                            # from a recent exact build (< 1 ms; not faithful for large changes: stages/online/linear.py)
exact_latency_s: 0.3        # first_order only: a background exact build of the latest plan is used 0.3 s after it starts
hit_tolerance_m: 0.02       # success: simulated sweet spot at t_h within 2 cm of r(t_end) ...
normal_tolerance_deg: 10.0  # ... and its face normal within 10 deg of the planned one
ball: false                 # a tennis ball comes to r(t_end) at t_h (validate.ball settings)
figure_window_s: [-0.426, 0.094]   # planned curves of Figs. 13 / 14 around t_h (paper: 1.17 .. 1.69 s with t_h 1.596 s)
figure_rate_hz: 100.0
sweep:
  enabled: false            # true: the bisections and the map below (each case a PyBullet run: 5-40 s wall here, balance the slower)
  directions: [+x, -x, +z, -z]
  max_rate_m_s: 0.64        # the bisection's upper end (0.01 m/s units: at most 7 halvings)
  resolution_m_s: 0.01      # bisection to 0.01 m/s
  map: true                 # the success map over (delta r_x, delta r_z)
  map_x_m_s: [-0.08, 0.16]  # around the paper method's feasible rates (paper_cwc from today's model, 2026-12-25: +x 0.06, -x 0.00,
  map_z_m_s: [-0.16, 0.16]  # +z 0.02, -z 0.14 m/s; balance: +x 0.28, -x 0.13, +z 0.53, -z 0.28: map it with wider ranges)
  map_points: [9, 9]        # the issue asks for at least 9 x 9
  n_jobs: 2                 # joblib processes (each opens its own PyBullet clients)
  progress: true            # tqdm bar over the cases (stderr)
