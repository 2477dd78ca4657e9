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
band_schedule: []          # looser bands solved first (SNOPT needed [3e-3, 1e-3]; IPOPT goes straight to 1e-4)
zmp_margin_m: 0.02
collision_margin_m: 0.03
soles: true               # Eq. 11 (false: the feet constraint removed)
zmp: true
collision: true
hull: control_points      # Eq. 12's points: control_points (the paper) | bernstein (every piece's Bernstein coefficients: tighter, still for all t)
hull_subdivisions: 1       # bernstein: pieces per knot interval
velocity_limit_fraction: 1.0   # Eq. 12 at fraction x the velocity limits (1: the paper's; 0.95 leaves 5 % for model error and delay)
extra_collision_pairs: []   # Eq. 13 pairs beyond robot.yaml collision_pairs, e.g. [[RACKET, LARM_LINK6]]
collision_geometry: boxes     # Eq. 13 on the URDF boxes PyBullet collides | capsules (inside each link's main box): docs/offline.md
collision_scope: all          # listed: only the pairs above (the paper) | all: every other pair the validation collides joins Eq. 13 once the
                              # dense check finds it within epsilon_c (the 5 x 5 grid's cells met the left hand with the racket arm: docs/offline.md)
collision_softness_m: 0.005   # smooth minimum over a link pair's box pairs (robots/box_distance.py); 0: the exact, kinked minimum
collision_screen_m: 0.05      # rows farther than this beyond epsilon_c at a solve's start sit that solve out (the exchange finds them again); null: every row
collision_screen_start: true  # the screen applies to the solves from the start swing too (false: every collision row there:
                              # paper_cwc.yaml; here the start solve then ran into its 300 iterations: docs/offline.md)
zmp_screen_m: 0.03            # the same for the ZMP's edge rows (screens: 1194 of 2891 rows out of paper_cwc's KKT; docs/solver_choice.md)
# beyond the paper (conf/offline/extended.yaml switches them on)
torque_limit_fraction: null
torque_screen: 0.25       # torque rows start with the joints above 25 % of their limit; the exchange adds the others
friction_mu: null
yaw_moment: false
contact_wrench_mu: null   # conf/offline/paper_cwc.yaml: the soles' contact wrench cone
floor_clearance_m: null   # the floor_links' collision boxes this high above the floor [m] (the online balance rows use 0.01)
floor_links: [RACKET]
solver: casadi_ipopt      # chosen by measurement: docs/solver_choice.md
refine_solver: casadi_ipopt  # the exchange re-solves, warm-started from the previous primal-dual point (SNOPT's QPs stalled for minutes in some rounds): docs/solver_choice.md
max_iterations: 300
optimality_tolerance: null   # of the main solve (null: tolerance)
stall_iterations: null     # end an IPOPT solve whose objective stayed within stall_tolerance over this many iterations, at its
                           # best feasible iterate (stages/offline/backends/stall.py; null: never)
stall_tolerance: 1.0e-4    # relative band of the objective over stall_iterations
refinements: 8             # paper_cwc over every pair: 7 rounds (the arms crossed, a restart from the start swing; 5 left the ZMP 7.8 mm out)
max_failed_rounds: null    # end the exchange after this many re-solves in a row without success (null: every round; the
                           # pattern grid's cells use patterns.max_failed_rounds)
refine_optimality_tolerance: 1.0e-4  # re-solves near the optimum: feasibility stays 1e-6
refine_trigger: 0.5        # refine where a dense-grid violation exceeds half its tolerance
tolerance: 1.0e-6          # IPOPT tol / constr_viol_tol; SNOPT major feasibility / optimality tolerance
verify_rate_hz: 1000.0
max_sole_drift_m: 5.0e-4
max_sole_drift_rad: 1.0e-3
sample_rate_hz: 500.0
render: true
progress: true             # a tqdm bar (stderr) over each solve's evaluations (the log has the same figures every 10)
starts: 1                 # multi-start: solves from perturbed starts (t_h and joint coefficients); the best verified swing is written
start_sigma: 0.05         # joint coefficient noise of starts 1.., fraction of each joint's range
start_hit_time_spread_s: 0.15   # t_h of starts 1.. within +- this of hit_time_init_s (or of start_from's t_h)
start_seed: 0
start_jobs: 1             # starts solved in parallel (joblib processes; the machine has 2 cores)
start_from: null          # an offline.mcap whose swing is the first start (a neighbour of a solved swing); null: minimum jerk
