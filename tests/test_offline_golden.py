"""Golden figures of the offline solve on the small test problem (issue 11: same results before and after a refactor).

A change of the NLP (rows, their order, the start, the solver options) moves these figures; a change that only
moves code must not. When a change moves them on purpose, say so in its commit and update the figures here.
Recorded after commit 1a3d47d with the Eq. 12 rows built column by column (IPOPT 3.14 via CasADi 3.8.2, SNOPT via drake 1.51.1).
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
from configs import conf

from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.stage import solve

SMALL = ("offline=paper",
    "offline.n_ctrl=11", "offline.grid_rate_hz=5", "offline.zmp=false", "offline.collision=false", "offline.sole_band_m=1e-3",
         "offline.sole_band_rad=2e-3", "offline.refinements=1", "offline.max_sole_drift_m=5e-3", "offline.max_sole_drift_rad=1e-2")
GOLDEN = {
    # offline.hull -> (objective of Eq. 9, t_h [s])
    "control_points": (-11.377202924924935, 1.3278808088964607),
    "bernstein": (-19.2011856820755, 1.4536531955885095),
}


@pytest.fixture(scope="module")
def keys(swing_model):
    _, soles, solved = solve_key_poses(conf().keypose, swing_model)
    return np.stack([s.q for s in solved]), soles


@pytest.mark.slow
@pytest.mark.parametrize("hull", sorted(GOLDEN))
def test_small_problem_reaches_its_golden_optimum(swing_model, keys, hull):
    key_q, soles = keys
    off = conf(*SMALL, f"offline.hull={hull}").offline
    problem = build_problem(swing_model, key_q, soles, off)
    x = solve(problem, off, logging.getLogger("golden")).x
    objective, hit_time = GOLDEN[hull]
    # 1e-4: the same code gives figures 1.4e-5 apart on two installs / machines (tests/test_offline_stage.py)
    assert problem.objective_value(x) == pytest.approx(objective, rel=1e-4)
    assert x[-1] == pytest.approx(hit_time, rel=1e-4)

