# The required prediction accuracy, measured (stages/accuracy/, paper Sec. V end, issue 13; docs/artefacts.md "accuracy.mcap").
# Run: swingopt 'stages=[accuracy]' offline=paper_cwc   (needs patterns; each run is one PyBullet run of the online loop)
# Each run: a true target, a prediction error e, the pattern whose cell holds truth + e chosen at t = 0, the prediction
# converging linearly to the truth by lead_time_s before t_h, the online modification (online.*) following it, the ball
# coming to the true target. Sizes in cells of patterns.cell_m, [x, z].
methods: [paper, balance]
runs: 100                   # per method and error set (issue 13: >= 500 per method in all, lead sweep included)
sets: [x, z, box, gaussian] # x, z: e along one axis, uniform in +- error_range; box: uniform in the box; gaussian
error_range_cells: [2.0, 2.0]       # |e| up to 2 cells per axis: nested boxes give the success of every smaller box
gaussian_sigma_cells: [0.5, 0.5]    # sigma = half a cell (the paper's grid is +- 1 sigma)
truth_region_cells: [1.0, 1.0]      # the truth uniform over the centre cell (predictions stay within a 5 x 5 grid)
lead_time_s: 0.166          # the error reaches 0 at t_h - 0.166 s: at the last update t_end (online.stop_before_hit_s; paper 1.43 s)
lead_times_s: [0.1, 0.166, 0.4, 0.8]   # 0.1: the last update still sees part of the error
lead_runs: 25               # per method and lead time
lead_error_cells: [0.5, 0.5]        # lead sweep: e uniform within the paper's grid (+- half a cell)
criterion: ball             # ball: validator success (no fall, slip, collision, overspeed ...) and the ball hit | sweet_spot: also within online.hit_tolerance_m
target_success: 0.95
confidence: 0.95            # Wilson score intervals
min_box_runs: 20            # a box needs at least 20 runs in it
bins: 8                     # success against |e| per axis
border_cells: 0.15          # handover: truths within 0.15 cell of a border against those within 0.15 cell of the centre
after_hit_s: 0.3            # each run ends at t_h + 0.3 s (the ball's hit and the balance after it: validate's POST_HIT_S)
seed: 13
n_jobs: 2                   # joblib processes (each opens its own PyBullet clients)
chunk_runs: 20              # runs per task (one pattern's world per task)
progress: true
