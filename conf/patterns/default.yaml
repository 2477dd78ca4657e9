# The grid of precomputed swings (stages/patterns/, paper Sec. V end, issue 13; docs/artefacts.md "patterns.mcap").
# Run: swingopt 'stages=[patterns]' offline=paper_cwc
# Cells on the hitting plane (world XZ through the base swing's sweet spot at t_h) around the base swing's hitting point;
# each: whole-body IK (feet fixed, sweet spot at the cell's centre, face normal kept), the offline optimisation
# (offline.*) warm-started from the nearest solved neighbour, validation in PyBullet (validate.*).
cell_m: [0.05, 0.17]        # [x, z] [m]: the paper's grid (2 x 0.02 m/s x 1.43 s, 2 x 0.06 m/s x 1.43 s)
shape: [5, 5]               # [n_x, n_z], odd
cell_from: null             # an online.mcap: cell = 2 x worst-case rate (min of +/-) x t_end per axis from its bisections
cell_from_method: paper     # whose sweep in cell_from gives the rates
warm_start: true            # start each cell from its nearest solved neighbour's swing (false: cold, minimum-jerk start)
warm_solver: casadi_ipopt   # backend of a warm-started main solve (measured 2026-12-21, a +5 cm neighbour of paper_cwc: IPOPT 137 s
                            # to 14.50 m/s, SNOPT 219 s to 14.47: its main solve hit the iteration limit; docs/solver_choice.md)
warm_collision_screen: true  # a warm cell screens its collision rows at its start (its neighbour's swing) too: measured on a +x
                            # neighbour of paper_cwc, 249 -> 180 s, the same optimum (stages/patterns/solve.py cell_settings)
warm_exchange: false        # true: a warm cell starts with the grid times, rows and pairs its neighbour's exchange loop added. Measured
                            # 2026-12-25: the +x neighbour alone 597 -> 414 iterations, 208 -> 154 s; but on a 3 x 3 grid (with
                            # stall_iterations 30) one cell 878 -> 427, one 595 -> 1228 (the racket through the left hand, a restart:
                            # 13.68 -> 12.81 m/s), one failed (8 rounds, 3.3 mm): not the default (stages/patterns/solve.py cell_exchange)
max_failed_rounds: 3        # a cell's exchange ends after 3 re-solves in a row at no success (the dense check decides): on the 5 x 5 grid
                            # of 2026-12-25 two failing cells ran 3 and 7 such rounds (1167 s, 1280 s); paper_cwc once came back after 2
stall_iterations: 30        # a cell's IPOPT solves end at their best feasible iterate once the objective stayed within
                            # offline.stall_tolerance (1e-4) over 30 iterations: cell (4,3) of the 2026-12-25 grid 1127 -> 517
                            # iterations (two re-solves dithered to the 300 limit); paper_cwc alone gains nothing (offline: null)
validate: true              # each solved pattern in PyBullet
ball: false                 # with the tennis ball coming to the cell's target at t_h
ik_tolerance: 1.0e-9        # hitting key pose IK [m, rad]
ik_max_iterations: 100
n_jobs: 2                   # joblib processes over the cells of a wave (the cells whose neighbour is solved)
progress: true              # tqdm bar over the patterns (stderr)
