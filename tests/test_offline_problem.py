"""The offline NLP: exact derivatives against finite differences, boundary elimination, feasibility checks, LP bound."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from configs import conf

from swingopt.pipeline.errors import InfeasibleError
from swingopt.robots.dynamics import zmp
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.families import FAMILIES
from swingopt.stages.offline.families.collision import Collision
from swingopt.stages.offline.families.contact import ContactWrench, Torque
from swingopt.stages.offline.families.sole import Sole
from swingopt.stages.offline.families.zmp import Zmp
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.speed_bound import speed_bound
from swingopt.stages.offline.stage import check_feasible
from swingopt.stages.offline.verify import missing_rows, verify, violation_times

LOG = logging.getLogger("test")


def family(prob, cls):
    """The family of class ``cls`` in ``prob``."""
    return next(f for f in prob.families if isinstance(f, cls))


@pytest.fixture(scope="module")
def setup(swing_model):
    kp = conf().keypose
    _, soles, solved = solve_key_poses(kp, swing_model)
    keys = np.stack([s.q for s in solved])
    off = conf("offline=paper", "offline.grid_rate_hz=5.0").offline
    prob = build_problem(swing_model, keys, soles, off)
    x = prob.start(1.6, LOG)
    return prob, family(prob, Collision).pairs, keys, soles, x


def test_registry_builds_the_families_the_config_switches_on(setup, swing_model):
    """Each family is built from its config keys: off keys give no family, the sole family stays as a soft check."""
    prob, _, keys, soles, _ = setup
    assert [f.name for f in prob.families] == ["joint_position", "joint_velocity", "hit_pose", "sole", "zmp", "collision"]
    assert len({cls.name for cls in FAMILIES}) == len(FAMILIES) == 11
    off = conf("offline=paper", "offline.grid_rate_hz=2.0", "offline.zmp=false", "offline.collision=false", "offline.soles=false",
               "offline.contact_wrench_mu=0.7").offline
    p2 = build_problem(swing_model, keys, soles, off)
    assert [f.name for f in p2.families] == ["joint_position", "joint_velocity", "hit_pose", "sole", "contact_wrench"]
    sole = family(p2, Sole)
    assert not sole.in_nlp and not sole.hard and p2.family_of(Sole) is None
    assert [f.name for f in p2.inequalities(p2.warm_start(1.6))] == ["joint_position", "joint_velocity", "contact_wrench"]
    # the root velocity rows of offline.soles=false join joint_velocity
    assert len(p2.linear(p2.warm_start(1.6))[1].values) == len(prob.linear(prob.warm_start(1.6))[1].values) * (33 + 6) // 33


def test_boundary_conditions_hold_for_any_coefficients(setup):
    prob, *_ = setup
    keys = prob.key_poses
    rng = np.random.default_rng(0)
    x = rng.normal(size=prob.n_x)
    p = prob.control_points(x)
    t = torch.tensor([0.0, prob.spline.duration], dtype=torch.float64)
    assert np.allclose(prob.spline.evaluate(p, t, 0).numpy(), keys[[0, 2]], atol=1e-10)
    for order in (1, 2):
        assert np.abs(prob.spline.evaluate(p, t, order).numpy()).max() < 1e-9


def test_warm_start_meets_the_hit_pose(setup):
    prob, *_ = setup
    x = prob.warm_start(1.5)
    assert np.abs(prob.equalities(x).values).max() < 1e-10


def _fd_check(fun, jac, x, cols, h=1e-6, rtol=1e-5, atol=1e-7):
    for c in cols:
        dx = np.zeros_like(x)
        dx[c] = h
        fd = (fun(x + dx) - fun(x - dx)) / (2 * h)
        np.testing.assert_allclose(jac[:, c], fd, rtol=rtol, atol=atol, err_msg=f"column {c}")


def test_objective_gradient_matches_finite_differences(setup):
    prob, *_, x = setup
    _, g = prob.objective(x)
    rng = np.random.default_rng(1)
    cols = list(rng.choice(prob.nz, 12, replace=False)) + [prob.n_x - 1]
    for c in cols:
        dx = np.zeros_like(x)
        dx[c] = 1e-6
        fd = (prob.objective(x + dx)[0] - prob.objective(x - dx)[0]) / 2e-6
        assert g[c] == pytest.approx(fd, rel=1e-5, abs=1e-7), c


def test_hit_pose_jacobian_matches_finite_differences(setup):
    prob, *_, x = setup
    rng = np.random.default_rng(2)
    _fd_check(lambda y: prob.equalities(y).values, prob.equalities(x).jac, x, list(rng.choice(prob.nz, 10, replace=False)) + [prob.n_x - 1])


@pytest.mark.parametrize("cls", [Sole, Zmp, Collision])
def test_per_sample_family_jacobians_match_finite_differences(setup, cls):
    """Each family's exact Jacobian against central differences of its own values-only path (the FD baseline's)."""
    prob, *_, x = setup
    f = family(prob, cls)
    fam = f.rows(x)
    np.testing.assert_array_equal(f.values(x), fam.values)  # the two paths are one formula
    fun = f.values
    rng = np.random.default_rng(3)
    # columns of the root, a leg, the racket arm
    names = prob.km.dof_names
    dofs = [0, 3, 5, names.index("RLEG_JOINT3"), names.index("RARM_JOINT2"), names.index("CHEST_JOINT2")]
    cols = [j * prob.K + k for k in dofs for j in rng.choice(prob.elim.n_free, 2, replace=False)]
    _fd_check(fun, fam.jac, x, cols, rtol=1e-4, atol=1e-6)
    assert np.abs(fam.jac).max() > 0


def test_linear_families_are_exact(setup):
    prob, *_, x = setup
    rng = np.random.default_rng(4)
    dx = rng.normal(size=prob.n_x) * 1e-2
    for a, b in zip(prob.linear(x), prob.linear(x + dx)):
        np.testing.assert_allclose(b.values, a.values + a.jac @ dx, atol=1e-10)
    # rows are the convex-hull conditions of Eq. 12: velocity control points (p_{i+1} - p_i) / h
    p = prob.control_points(x).numpy()
    vel = prob.linear(x)[1]
    h = prob.spline.spacing
    j = prob.km.joint_names.index("RARM_JOINT0")
    row = vel.labels.index("RARM_JOINT0[0] upper")
    assert vel.values[row] == pytest.approx(prob.km.limits.velocity[j] - (p[1, 6 + j] - p[0, 6 + j]) / h, abs=1e-12)


def test_infeasible_zmp_margin_names_the_family(setup, swing_model):
    prob, _, keys, soles, _ = setup
    with pytest.raises(InfeasibleError, match="'zmp'.*offline.zmp_margin_m.*inradius"):
        check_feasible(build_problem(swing_model, keys, soles, conf("offline=paper",
            "offline.grid_rate_hz=2.0", "offline.zmp_margin_m=0.5").offline))
    with pytest.raises(InfeasibleError, match="'zmp'.*offline.zmp_margin_m.*initial key pose is at rest"):
        check_feasible(build_problem(swing_model, keys, soles, conf("offline=paper",
            "offline.grid_rate_hz=2.0", "offline.zmp_margin_m=0.09").offline))
    with pytest.raises(InfeasibleError, match="'collision'.*offline.collision_margin_m"):
        check_feasible(build_problem(swing_model, keys, soles, conf("offline=paper",
            "offline.grid_rate_hz=2.0", "offline.collision_margin_m=0.5").offline))
    check_feasible(prob)  # the composed paper preset is feasible


def test_speed_bound_is_an_upper_bound(swing_model, setup):
    prob, _, keys, soles, _ = setup
    frames = [s.frame for s in soles.values()]
    b = speed_bound(swing_model, keys[1], frames)
    km = swing_model.kinematics
    j_sole = np.vstack([km.jacobian(keys[1], f)[0].numpy() for f in frames])
    assert np.abs(j_sole @ b.qd).max() < 1e-8
    assert np.all(np.abs(b.qd[6:]) <= km.limits.velocity + 1e-9)
    # any other admissible rate vector is slower: random directions in the sole null space, scaled into the limits
    null = np.linalg.svd(j_sole)[2][12:].T
    poses = km.link_poses(keys[1])
    jac = km.jacobian(keys[1], "RACKET_SWEET_SPOT", poses=poses)[0].numpy()
    n = poses["RACKET_SWEET_SPOT"][0, :3, 2].numpy()
    rng = np.random.default_rng(5)
    for _ in range(200):
        qd = null @ rng.normal(size=null.shape[1])
        qd /= np.max(np.abs(qd[6:]) / km.limits.velocity)
        assert n @ jac[:3] @ qd <= b.speed + 1e-9
    assert 10.0 < b.speed < 60.0


def test_verification_detects_sole_drift_of_the_raw_warm_start(setup):
    prob, *_ = setup
    raw = prob.warm_start(1.6)
    margins = {m.name: m for m in verify(prob.families, prob.dense_swing(raw, 200.0))}
    assert not margins["sole_position"].ok and margins["sole_position"].worst_margin < -1e-3
    assert margins["joint_velocity"].ok
    assert margins["hit_pose"].ok


def test_zmp_of_a_swing_with_fixed_soles_matches_pybullet(swing_model, setup, tmp_path):
    """The robot driven kinematically along a swing (soles held by Eq. 11): our ZMP vs PyBullet's inverse dynamics."""
    from test_dynamics import _BulletZmp

    prob, *_, x = setup
    s = prob.dense_swing(x, 50.0)
    ours = zmp(prob.tree, s.q, s.qd, s.qdd).numpy()
    bullet = _BulletZmp(swing_model, tmp_path)
    try:
        ref = np.array([bullet.wrench_and_zmp(s.q[k].numpy(), s.qd[k].numpy(), s.qdd[k].numpy())[2] for k in range(len(s.t))])
    finally:
        bullet.close()
    rms = float(np.sqrt(np.mean(np.sum((ours - ref) ** 2, axis=1))))
    assert rms < 0.01  # the bound; measured ~1e-11 m
    assert rms < 1e-6
    assert np.ptp(ours[:, 0]) > 0.02  # the swing moves the ZMP: the comparison is not trivial


def test_closed_form_sole_jacobian_equals_autograd(setup):
    """The closed-form sole Jacobian (inverse left Jacobian of SO(3)) equals reverse-mode autograd."""
    from swingopt.stages.offline.families.base import per_sample_jacobian

    prob, *_, x = setup
    sole = family(prob, Sole)
    z, _ = prob.unpack(x)
    z = z + 0.01  # away from the restored point: non-trivial rotation residuals
    auto_val, auto_jac = per_sample_jacobian(prob, lambda q, qd, qdd: sole.residual(q), z, (0,), "sole")
    val, jac = sole.residual_and_jacobian(z, "sole")
    assert float(val[:, 3:6].abs().max()) > 1e-3
    assert torch.allclose(val, auto_val, atol=1e-14)
    assert torch.allclose(jac, auto_jac, atol=1e-12)


def test_closed_form_collision_jacobian_equals_autograd(swing_model, setup):
    """The capsule model (offline.collision_geometry=capsules): closed-form Jacobian = autograd of its distances."""
    from swingopt.robots.collision import PairDistances

    prob, *_, x = setup
    pairs = PairDistances(swing_model.kinematics, swing_model.urdf, list(swing_model.desc.collision_pairs))
    z, _ = prob.unpack(x)
    q = prob.grid_state(z)[0].detach()
    val, jac = pairs.distances_and_jacobian(q)
    qa = q.clone().requires_grad_(True)
    d = pairs(qa)
    assert torch.allclose(val, d.detach(), atol=1e-14)
    for j in range(d.shape[1]):
        (g,) = torch.autograd.grad(d[:, j].sum(), qa, retain_graph=True)
        assert torch.allclose(jac[:, j], g, atol=1e-10), pairs.names[j]


def test_extended_families_jacobians_match_finite_differences(swing_model, setup):
    _, _, keys, soles, x = setup
    off = conf("offline=paper",
        "offline.grid_rate_hz=2.0", "offline.torque_limit_fraction=0.8", "offline.friction_mu=0.5", "offline.yaw_moment=true",
               "offline.contact_wrench_mu=0.7", "offline.torque_screen=null").offline
    prob = build_problem(swing_model, keys, soles, off)
    extra = [f for f in prob.families if f.name in ("torque", "friction", "yaw_moment", "contact_wrench")]
    assert [f.name for f in extra] == ["torque", "friction", "yaw_moment", "contact_wrench"]
    x = prob.start(1.6, LOG)
    tree = prob.tree
    names = prob.km.dof_names
    rng = np.random.default_rng(6)
    for fam in extra:
        jac = fam.rows(x).jac
        dofs = (2, 4, names.index("RLEG_JOINT5"), names.index("RARM_JOINT1"))
        cols = [j * prob.K + k for k in dofs for j in rng.choice(prob.elim.n_free, 1)]
        _fd_check(fam.values, jac, x, cols, h=1e-6, rtol=1e-4, atol=1e-4)
    # the cone row is a lower bound of the smallest face margin, within s log(n_faces)
    from swingopt.robots import contact
    from swingopt.robots.wrench_cone import SOFTNESS_N, ContactWrenchCone

    cone = ContactWrenchCone.of(soles, {side: swing_model.desc.soles[side] for side in soles}, 0.7)
    with torch.no_grad():
        exact = cone.margins(*contact.ground_wrench(tree, *prob.grid_state(prob.unpack(x)[0]))).min(1).values.numpy()
    soft = family(prob, ContactWrench).rows(x).values * float(tree.total_mass) * 9.80665
    assert np.all(soft <= exact + 1e-9) and np.all(soft >= exact - SOFTNESS_N * np.log(len(cone.faces)))


def test_refining_one_family_adds_rows_only_to_it_with_exact_jacobians(swing_model, setup):
    """The exchange step adds times to one family's grid: its rows grow, the others stay, FD still holds."""
    _, _, keys, soles, x = setup
    prob = build_problem(swing_model, keys, soles, conf("offline=paper", "offline.grid_rate_hz=5.0").offline)
    zf = family(prob, Zmp)
    before = {f.name: len(f.values) for f in prob.inequalities(x)}
    added = prob.refine_grid([0.33, 1.27, 1.27, 2.0], "zmp")  # 2.0 is on the 5 Hz grid already
    assert added == 2
    after = {f.name: len(f.values) for f in prob.inequalities(x)}
    n_edges = len(zf.offsets)
    assert after["zmp"] == before["zmp"] + 2 * n_edges
    assert {k: v for k, v in after.items() if k != "zmp"} == {k: v for k, v in before.items() if k != "zmp"}
    fam = zf.rows(x)
    assert set(np.round(fam.times, 6)) >= {0.33, 1.27}
    assert len(prob.inequality_values(x)) == sum(after.values())
    rng = np.random.default_rng(5)
    names = prob.km.dof_names
    cols = [j * prob.K + names.index(n) for n in ("RLEG_JOINT3", "RARM_JOINT2") for j in rng.choice(prob.elim.n_free, 2, replace=False)]
    _fd_check(zf.values, fam.jac, x, cols, rtol=1e-4, atol=1e-6)
    assert prob.grid_size() == len(prob.grid) + 2


def test_violation_times_name_the_family_and_the_worst_times(setup):
    """The raw warm start drifts the soles: the exchange step finds sole times, none outside [0, t_f]."""
    prob, *_ = setup
    found = violation_times(prob.families, prob.dense_swing(prob.warm_start(1.6), 200.0), 0.5, max_new=5)
    assert "sole" in found and 1 <= len(found["sole"]) <= 5
    assert all(0.0 <= t <= prob.spline.duration for v in found.values() for t in v)


def test_torque_rows_screened_at_the_warm_start_and_added_where_violated(swing_model, setup):
    """Torque rows start with the joints loaded at the warm start; the dense check names every other violated joint."""
    *_, keys, soles, _ = setup
    off = conf("offline=paper", "offline.grid_rate_hz=2.0", "offline.torque_limit_fraction=0.8", "offline.torque_screen=0.25").offline
    prob = build_problem(swing_model, keys, soles, off)
    torque = family(prob, Torque)
    x = prob.warm_start(1.6)
    x = family(prob, Sole).start(x, LOG)
    limit = 0.8 * np.asarray(prob.km.limits.effort, float)
    with torch.no_grad():
        use = ((limit - torque.margin(*prob.grid_state(prob.unpack(x)[0])).numpy()) / limit).max(0)
    assert torque.start(x, LOG) is x
    rows = torque.active_rows
    assert 0 < len(rows) < len(torque.labels)
    assert set(rows.tolist()) == set(np.flatnonzero(use >= 0.25).tolist())
    fam = torque.rows(x)
    assert len(fam.values) == len(rows) * len(prob.grid) and fam.labels[: len(rows)] == [torque.labels[i] for i in rows]
    # a limit of 2 % of the peak torque: every joint left out that exceeds it on the dense grid is named
    prob2 = build_problem(swing_model, keys, soles, conf("offline=paper",
        "offline.grid_rate_hz=2.0", "offline.torque_limit_fraction=0.02").offline)
    t2 = family(prob2, Torque)
    t2.active_rows = np.array([0])
    s = prob2.dense_swing(x, 100.0)
    with torch.no_grad():
        dense = t2.margin(s.q, s.qd, s.qdd).numpy().min(0)
    expected = sorted(set(np.flatnonzero(dense < -0.5 * t2.tolerance).tolist()) - {0})
    assert missing_rows(prob2.families, s, 0.5) == {"torque": expected} and len(expected) > 5
    assert t2.add_rows(expected[:2]) == [t2.labels[i] for i in expected[:2]]
    assert t2.active_rows.tolist() == [0, *expected[:2]]


def test_structural_pattern_covers_every_collision_jacobian_entry(setup):
    """Capped (far) box pairs have zero Jacobian rows at a sample; the structural pattern still holds their
    entries, and every non-zero the Jacobian shows at perturbed points lies inside it."""
    prob, *_, x = setup
    fams = prob.inequalities(x)
    mask = prob.structural_pattern(fams)
    nonlinear = [f for f in fams if not f.linear]
    assert mask.shape == (sum(len(f.values) for f in nonlinear), prob.n_x)
    start = sum(len(f.values) for f in nonlinear[: [f.name for f in nonlinear].index("collision")])
    coll = next(f for f in nonlinear if f.name == "collision")
    rows = mask[start : start + len(coll.values)]
    assert rows.sum(1).min() > 0
    rng = np.random.default_rng(7)
    for _ in range(3):
        xp = x + 0.05 * rng.standard_normal(prob.n_x)
        xp[-1] = x[-1]
        jac = family(prob, Collision).rows(xp).jac
        assert not np.any((jac != 0) & ~rows)


def test_extra_collision_pairs_join_the_family(swing_model, setup):
    """offline.extra_collision_pairs adds pairs to robot.yaml's (a repeated pair, in either order, is kept once)."""
    _, _, keys, soles, x = setup
    prob = build_problem(swing_model, keys, soles, conf("offline=paper", "offline.grid_rate_hz=2.0",
                         "offline.extra_collision_pairs=[[RACKET,LARM_LINK6],[LARM_LINK6,RACKET],[RARM_LINK5,CHEST_LINK2]]").offline)
    pairs = family(prob, Collision).pairs
    base = [f"{a}-{b}" for a, b in swing_model.desc.collision_pairs]
    assert pairs.names == base + ["RACKET-LARM_LINK6"]
    fam = family(prob, Collision).rows(x)
    assert len(fam.values) == len(prob.family_grid("collision")[0]) * (len(base) + 1)


def test_screened_rows_are_skipped_and_the_needed_rows_stay_exact(swing_model, setup):
    """A solve whose screens left rows out evaluates only the rows it uses: those equal the full evaluation (values and
    Jacobian), every skipped row reads +inf with a zero Jacobian row, and the ZMP's needed rows still match finite
    differences (the batched backward pass of its two rows)."""
    from swingopt.stages.offline.backends.sparse import SparseNLP

    _, _, keys, soles, _ = setup
    off = conf("offline=paper", "offline.grid_rate_hz=5.0", "offline.contact_wrench_mu=0.7", "offline.collision_screen_m=0.05",
               "offline.zmp_screen_m=0.03").offline
    prob = build_problem(swing_model, keys, soles, off)
    x = prob.start(1.6, LOG)
    nlp = SparseNLP(prob, x, 10)
    needed = nlp.cache.needed
    assert needed is not None and nlp.n_screened > 0
    full = {f.name: f for f in prob.inequalities(x)}
    part = {f.name: f for f in prob.inequalities(x, needed)}
    skipped = 0
    for name in ("zmp", "collision", "contact_wrench"):
        keep = needed[name]
        a, b = full[name], part[name]
        assert len(b.values) == len(a.values) and keep.any()
        np.testing.assert_array_equal(b.values[keep], a.values[keep])
        np.testing.assert_allclose(b.jac[keep], a.jac[keep], rtol=0, atol=1e-12)
        if name == "collision":
            assert np.all(np.isposinf(b.values[~keep])) and not np.any(b.jac[~keep])
            skipped += int((~keep).sum())
        if name == "zmp":  # whole times are skipped where no edge row is needed
            times = keep.reshape(-1, 6).any(1)
            assert np.all(np.isposinf(b.values.reshape(-1, 6)[~times]))
            skipped += int((~times).sum()) * 6
    assert skipped > 0
    # the solver's rows: the kept ones of the stacked nonlinear rows are the needed ones, in order
    stacked = np.concatenate([f.values for f in part.values() if not f.linear])
    np.testing.assert_array_equal(nlp.in_values(x)[0], stacked[nlp.in_keep])
    zf = family(prob, Zmp)
    keep = needed["zmp"]
    jac = zf.needed_rows(x, keep).jac
    cols = [j * prob.K + k for k in (0, 2, 4, prob.km.dof_names.index("RLEG_JOINT3")) for j in (1, 4)]
    _fd_check(lambda xx: zf.values(xx)[keep], jac[keep], x, cols, h=1e-6, rtol=1e-4, atol=1e-5)
