"""Online modification, Sec. IV-B: the trajectory QP of Eqs. 17-19 (both backends, both batchings).

Every figure is checked on the modified spline itself (torch :class:`UniformBSpline` evaluation and
its difference matrix), not on the QP's own rows; optimality against the closed-form KKT solution
(no bound active) and against the KKT conditions with the active velocity bounds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

import swingopt.conf
from swingopt.robots.bspline import UniformBSpline
from swingopt.stages.online.arm_qp import QP_BACKENDS, QP_BATCHING, ArmTrajectoryQP, LocalBasis, OnlineArmModifier

HIT_TIME = 1.596
VARIANTS = [(b, m) for b in QP_BACKENDS for m in QP_BATCHING]
ARM = [f"RARM_JOINT{i}" for i in range(8)]
T = torch.float64


def _table1_deg() -> dict[str, list[float]]:
    """Table I key poses [deg] (initial, hitting, final) from the packaged keypose config."""
    return yaml.safe_load((Path(swingopt.conf.__file__).parent / "keypose" / "table1.yaml").read_text())["angles_deg"]


def _minimum_jerk(spline: UniformBSpline, key: np.ndarray, hit_time: float) -> np.ndarray:
    """(m, K) minimum-jerk control points through key (3, K), at rest at both ends."""
    g = spline.jerk_gram().numpy()
    rows = [spline.basis(torch.tensor([0.0], dtype=T), o).numpy() for o in range(3)]
    rows += [spline.basis(torch.tensor([hit_time], dtype=T), 0).numpy()]
    rows += [spline.basis(torch.tensor([spline.duration], dtype=T), o).numpy() for o in range(3)]
    a = np.vstack(rows)
    z = np.zeros_like(key[0])
    b = np.vstack([key[0], z, z, key[1], key[2], z, z])
    kkt = np.block([[2 * g, a.T], [a, np.zeros((7, 7))]])
    return np.linalg.solve(kkt, np.vstack([np.zeros((spline.n_ctrl, key.shape[1])), b]))[: spline.n_ctrl]


@pytest.fixture(scope="module")
def swing():
    """The arm part of the minimum-jerk swing through Table I, and velocity limits that bind."""
    spline = UniformBSpline(14, 5, 2.6)
    angles = _table1_deg()
    key = np.radians(np.array([angles[j] for j in ARM]).T)
    ctrl = _minimum_jerk(spline, key, HIT_TIME)
    q = spline.difference_matrix(1).numpy() @ ctrl
    tight = 1.02 * np.abs(q).max(axis=0)  # the plan's peaks sit 2 % under these limits
    return spline, ctrl, tight


@pytest.fixture(scope="module")
def qps(swing):
    spline, _, tight = swing
    out = {}
    for backend, batching in VARIANTS:
        out[(backend, batching, "tight")] = ArmTrajectoryQP(spline, tight, backend=backend, batching=batching)
        out[(backend, batching, "loose")] = ArmTrajectoryQP(spline, np.full(8, 40.0), backend=backend, batching=batching)
    return out


def _eval(spline, ctrl, t, order):
    return spline.evaluate(torch.tensor(np.array(ctrl)), torch.tensor([t], dtype=T), order).numpy()[0]


def _delta_theta(seed: int, scale: float = 0.02) -> np.ndarray:
    return np.random.default_rng(seed).normal(scale=scale, size=8)


DELTA_SCALE = {0.0: 0.2, 0.25: 0.2, 2 * 2.6 / 9: 0.3, 0.9: 0.2, 1.2: 0.05, 1.43: 0.01}
"""t_c [s] (one on the knot t = 2h) -> size [rad] of the random Delta theta_h there: large enough that
the velocity bounds bind except at 1.43 s (there 0.03 rad is already infeasible)."""
CURRENT_TIMES = list(DELTA_SCALE)


def _case(tc: float) -> np.ndarray:
    return _delta_theta(int(tc * 1000), DELTA_SCALE[tc])


def test_local_basis_matches_the_spline(swing):
    spline, _, _ = swing
    lb = LocalBasis(spline)
    times = np.r_[np.linspace(0, 2.6, 41), spline.knots.numpy()[5:15], 1e-13, 2.6 - 1e-13]
    for t in times:
        s = lb.interval(float(t), "t")
        assert spline.active(float(t)) == range(s, s + 6)
        for order in range(3):
            full = spline.basis(torch.tensor([t], dtype=T), order).numpy()[0]
            assert np.abs(lb.values(float(t), s, order) - full[s:s + 6]).max() < 1e-12
            assert np.abs(np.delete(full, range(s, s + 6))).max(initial=0.0) == 0.0


@pytest.mark.parametrize("backend,batching", VARIANTS)
@pytest.mark.parametrize("current_time", CURRENT_TIMES)
def test_eq18_and_eq19_hold_on_the_modified_spline(swing, qps, backend, batching, current_time):
    spline, ctrl, tight = swing
    qp = qps[(backend, batching, "tight")]
    delta = _case(current_time)
    res = qp.solve(ctrl, current_time, HIT_TIME, delta)
    assert res.status == "optimal" and res.ok, res.solver_status
    new = ctrl + res.delta_ctrl
    # Eq. 18 on the spline itself
    assert np.abs(_eval(spline, new, current_time, 0) - _eval(spline, ctrl, current_time, 0)).max() < 1e-9
    assert np.abs(_eval(spline, new, current_time, 1) - _eval(spline, ctrl, current_time, 1)).max() < 1e-9
    assert np.abs(_eval(spline, new, HIT_TIME, 0) - _eval(spline, ctrl, HIT_TIME, 0) - delta).max() < 1e-9
    # Eq. 19 on every difference control point of the modified spline
    q_new = spline.difference_matrix(1).numpy() @ new
    assert np.all(np.abs(q_new) <= tight + 1e-9)
    # only the points active at t_c or t_h move
    active = sorted(set(spline.active(current_time)) | set(spline.active(HIT_TIME)))
    assert list(res.active_indices) == active
    assert np.all(np.delete(res.delta_ctrl, active, axis=0) == 0.0)
    assert np.abs(res.delta_ctrl).max() > 1e-4
    # the reported acceleration step at t_c is the spline's
    jump = _eval(spline, new, current_time, 2) - _eval(spline, ctrl, current_time, 2)
    assert np.abs(res.acceleration_jump - jump).max() < 1e-9 * max(1.0, np.abs(jump).max())
    assert res.equality_residual < 1e-9 and res.bound_violation <= 1e-9


def test_velocity_bounds_bind_in_the_checked_cases(swing, qps):
    """The Eq. 19 test above is only a test if bounds are active: in all cases but t_c = 1.43 s."""
    spline, ctrl, tight = swing
    d1 = spline.difference_matrix(1).numpy()
    bound = 0
    for tc in CURRENT_TIMES:
        delta = _case(tc)
        loose = qps[("clarabel", "block", "loose")].solve(ctrl, tc, HIT_TIME, delta)
        tight_res = qps[("clarabel", "block", "tight")].solve(ctrl, tc, HIT_TIME, delta)
        if np.any(np.abs(d1 @ (ctrl + loose.delta_ctrl)) > tight):  # the unbounded optimum breaks Eq. 19 ...
            bound += 1
            q = d1 @ (ctrl + tight_res.delta_ctrl)  # ... the bounded one sits on the limit
            assert np.max(np.abs(q) / tight) == pytest.approx(1.0, abs=1e-8)
            assert np.abs(loose.delta_ctrl - tight_res.delta_ctrl).max() > 1e-4
    assert bound >= 5


@pytest.mark.parametrize("limits", ["tight", "loose"])
def test_backends_and_batchings_agree(swing, qps, limits):
    spline, ctrl, _ = swing
    for tc in (0.0, 0.9, 1.2, 1.43):
        delta = _case(tc)
        results = [qps[(b, m, limits)].solve(ctrl, tc, HIT_TIME, delta) for b, m in VARIANTS]
        assert all(r.ok for r in results)
        for r in results[1:]:
            assert np.abs(r.delta_ctrl - results[0].delta_ctrl).max() < 1e-7


def _rows(spline, tc, th, active):
    def b(t, o):
        return spline.basis(torch.tensor([t], dtype=T), o).numpy()[0][list(active)]

    return np.vstack([b(tc, 0), b(tc, 1), b(th, 0)])


@pytest.mark.parametrize("backend,batching", VARIANTS)
def test_without_active_bounds_the_solution_is_the_weighted_least_norm(swing, qps, backend, batching):
    """min dp^T W dp s.t. E dp = b has dp = W^-1 E^T (E W^-1 E^T)^-1 b, W = diag(1..k)."""
    spline, ctrl, _ = swing
    tc, delta = 0.9, _delta_theta(5)
    res = qps[(backend, batching, "loose")].solve(ctrl, tc, HIT_TIME, delta)
    e = _rows(spline, tc, HIT_TIME, res.active_indices)
    w_inv = 1.0 / np.arange(1.0, len(res.active_indices) + 1.0)
    rhs = np.vstack([np.zeros((2, 8)), delta])
    expected = (w_inv[:, None] * e.T) @ np.linalg.solve(e @ (w_inv[:, None] * e.T), rhs)
    assert np.abs(res.delta_ctrl[list(res.active_indices)] - expected).max() < 1e-9


@pytest.mark.parametrize("backend,batching", VARIANTS)
def test_with_active_bounds_the_kkt_conditions_hold(swing, qps, backend, batching):
    """Stationarity 2 W dp + E^T lam + D_a^T mu = 0 with mu >= 0 on upper and <= 0 on lower active rows."""
    spline, ctrl, tight = swing
    tc = 1.2
    res = qps[(backend, batching, "tight")].solve(ctrl, tc, HIT_TIME, _case(tc))
    act = list(res.active_indices)
    e = _rows(spline, tc, HIT_TIME, act)
    d1 = spline.difference_matrix(1).numpy()
    q_new = d1 @ (ctrl + res.delta_ctrl)
    w = np.arange(1.0, len(act) + 1.0)
    n_active = 0
    for j in range(8):
        upper = np.flatnonzero(q_new[:, j] >= tight[j] - 1e-7)
        lower = np.flatnonzero(q_new[:, j] <= -tight[j] + 1e-7)
        rows = np.vstack([e, d1[upper][:, act], d1[lower][:, act]])
        grad = 2 * w * res.delta_ctrl[act, j]
        mult, *_ = np.linalg.lstsq(rows.T, -grad, rcond=None)
        assert np.abs(rows.T @ mult + grad).max() < 1e-6 * max(1.0, np.abs(grad).max())
        mu_up, mu_low = mult[3:3 + len(upper)], mult[3 + len(upper):]
        assert np.all(mu_up >= -1e-6) and np.all(mu_low <= 1e-6)
        n_active += len(upper) + len(lower)
    assert n_active >= 1


@pytest.mark.parametrize("backend,batching", VARIANTS)
def test_zero_delta_leaves_the_swing_bit_identical(swing, backend, batching):
    spline, ctrl, tight = swing
    full = np.hstack([np.full((14, 2), 0.3), ctrl])  # two other DoF first: the arm's columns are 2..9
    mod = OnlineArmModifier(spline, full, range(2, 10), tight, backend=backend, batching=batching)
    before = np.array(mod.ctrl)
    for tc in (0.0, 0.6, 1.43):
        res = mod.update(tc, HIT_TIME, np.zeros(8))
        assert res.ok and np.array_equal(res.delta_ctrl, np.zeros((14, 8)))
    assert np.array_equal(mod.ctrl, before)
    # a joint with Delta theta_h = 0 keeps its control points exactly while others move
    delta = _delta_theta(3, 0.01)
    delta[4] = 0.0
    res = mod.update(0.6, HIT_TIME, delta)
    assert res.ok and np.all(res.delta_ctrl[:, 4] == 0.0) and np.abs(res.delta_ctrl).max() > 1e-4
    assert np.array_equal(mod.ctrl[:, 6], before[:, 6]) and np.array_equal(mod.ctrl[:, :2], before[:, :2])


@pytest.mark.parametrize("backend,batching", VARIANTS)
def test_infeasible_velocity_bounds_keep_the_previous_plan(swing, backend, batching):
    spline, ctrl, tight = swing
    mod = OnlineArmModifier(spline, ctrl, range(8), tight, backend=backend, batching=batching)
    before = np.array(mod.ctrl)
    delta = np.zeros(8)
    delta[1] = 0.3  # 17 degrees in the last 0.17 s before t_h: beyond the velocity limit
    res = mod.update(1.43, HIT_TIME, delta)
    assert res.status == "infeasible" and not res.ok
    assert "nfeasible" in res.solver_status
    assert np.array_equal(res.delta_ctrl, np.zeros((14, 8)))
    assert res.failed_joints == (1,)
    assert np.array_equal(mod.ctrl, before)
    assert mod.updates_rejected == 1 and mod.updates_applied == 0


def test_cumulative_updates_track_the_latest_hitting_pose(swing):
    spline, ctrl, tight = swing
    mod = OnlineArmModifier(spline, ctrl, range(8), tight)
    mod.prepare(HIT_TIME)
    theta_h0 = _eval(spline, ctrl, HIT_TIME, 0)
    rng = np.random.default_rng(11)
    target = theta_h0.copy()
    for tc in np.arange(0.0, 1.3, 0.065):
        before = np.array(mod.ctrl)
        target = target + rng.normal(scale=0.002, size=8)
        res = mod.update(tc, HIT_TIME, target - mod.arm_pose(HIT_TIME))
        assert res.ok
        assert np.abs(_eval(spline, mod.ctrl, HIT_TIME, 0) - target).max() < 1e-9
        for order in (0, 1):
            assert np.abs(_eval(spline, mod.ctrl, tc, order) - _eval(spline, before, tc, order)).max() < 1e-9
        assert np.abs(mod.arm_pose(tc, 1) - _eval(spline, mod.ctrl, tc, 1)).max() < 1e-12
    assert mod.updates_applied == 20


@pytest.mark.parametrize("backend,batching", VARIANTS)
def test_disjoint_active_sets(backend, batching):
    """With more control points t_c's and t_h's active points need not touch (a gap between them)."""
    spline = UniformBSpline(24, 5, 2.6)
    t = np.linspace(0.0, 1.0, 24)[:, None]
    ctrl = np.hstack([np.sin(3 * t + k) for k in range(8)])
    q = spline.difference_matrix(1).numpy() @ ctrl
    vmax = 1.05 * np.abs(q).max(axis=0)
    tc, th = 0.1, 2.0
    delta = _delta_theta(9, 0.02)
    res = ArmTrajectoryQP(spline, vmax, backend=backend, batching=batching).solve(ctrl, tc, th, delta)
    assert res.ok
    assert list(res.active_indices) == list(spline.active(tc)) + list(spline.active(th))
    assert res.active_indices[6] - res.active_indices[5] > 1  # the gap
    new = ctrl + res.delta_ctrl
    for order in (0, 1):
        assert np.abs(_eval(spline, new, tc, order) - _eval(spline, ctrl, tc, order)).max() < 1e-9
    assert np.abs(_eval(spline, new, th, 0) - _eval(spline, ctrl, th, 0) - delta).max() < 1e-9
    assert np.all(np.abs(spline.difference_matrix(1).numpy() @ new) <= vmax + 1e-9)


def test_bad_arguments_raise_value_error(swing):
    spline, ctrl, tight = swing
    qp = ArmTrajectoryQP(spline, tight)
    with pytest.raises(ValueError, match="before hit_time"):
        qp.solve(ctrl, HIT_TIME, HIT_TIME, np.zeros(8))
    with pytest.raises(ValueError, match="outside the spline domain"):
        qp.solve(ctrl, -0.1, HIT_TIME, np.zeros(8))
    with pytest.raises(ValueError, match="arm_ctrl"):
        qp.solve(ctrl[:, :7], 0.5, HIT_TIME, np.zeros(8))
    with pytest.raises(ValueError, match="delta_theta_h"):
        qp.solve(ctrl, 0.5, HIT_TIME, np.full(8, np.nan))
    with pytest.raises(ValueError, match="backend"):
        ArmTrajectoryQP(spline, tight, backend="osqp")
    with pytest.raises(ValueError, match="velocity_limits"):
        ArmTrajectoryQP(spline, -tight)
    with pytest.raises(ValueError, match="arm_joint_indices"):
        OnlineArmModifier(spline, ctrl, [0, 0, 1, 2, 3, 4, 5, 6], tight)
