"""Stage ``offline``: the optimal swing of Sec. III, verified on a 1 kHz grid.

Reads ``keypose.mcap`` (theta_0, theta_h, theta_f and the fixed soles), builds the
NLP (:mod:`.problem`), solves it from a minimum-jerk warm start through a schedule of
sole bands (loose to the configured band), verifies every constraint family on a
dense grid (:mod:`.verify`), and writes ``offline.mcap`` (schema: docs/artefacts.md).
A hard constraint violated on the dense grid beyond its tolerance fails the stage
with the margin table; no artefact is written then.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import torch

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.errors import ConfigError, InfeasibleError, SolverError
from swingopt.pipeline.foxglove import add_foxglove_channels
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.box_distance import BoxPairDistances
from swingopt.robots.collision import PairDistances
from swingopt.robots.dynamics import STANDARD_GRAVITY, RigidBodyTree, center_of_mass, zmp
from swingopt.robots.loader import SwingModel, build_swing_model
from swingopt.robots.support import SolePose
from swingopt.pipeline.stage import Stage, StageContext
from swingopt.stages.offline.config import OfflineConf
from swingopt.stages.keypose.stage import SUPPORT_SCHEMA
from swingopt.stages.offline.problem import ProblemSettings, SwingProblem
from swingopt.stages.offline.solver import SolveResult
from swingopt.stages.offline.speed_bound import speed_bound
from swingopt.stages.offline.verify import FamilyMargin, dense_samples, verify, violated_rows, violation_times
from swingopt.robots.scene import scene_message, tf_message

PAPER = {"hit_time_s": 1.596, "peak_speed_m_s": 14.6, "speed_at_hit_m_s": 14.6}
_OBJ = {"type": "object"}


def problem_settings(off: OfflineConf, band: float | None = None) -> ProblemSettings:
    """ProblemSettings of the config (optionally with another sole band [m])."""
    b = off.sole_band_m if band is None else band
    ratio = off.sole_band_rad / off.sole_band_m
    return ProblemSettings(
        n_ctrl=off.n_ctrl, degree=off.degree, duration=off.duration_s, weight=off.weight, grid_rate_hz=off.grid_rate_hz,
        sole_band_m=b, sole_band_rad=b * ratio, zmp_margin=off.zmp_margin_m, collision_margin=off.collision_margin_m,
        hit_time_bounds=tuple(off.hit_time_bounds_s), use_zmp=off.zmp, use_collision=off.collision, use_soles=off.soles,
    )


def extended_families(sm: SwingModel, tree: RigidBodyTree, soles: dict[str, SolePose], off: OfflineConf) -> dict:
    """The families beyond the paper that ``off`` switches on: name -> (margin function, row labels).

    * ``torque``: fraction x peak torque - |tau_j| for every joint, tau from the backward
      Newton-Euler pass with the contact wrench split between the soles (robots/contact.py);
    * ``friction``: mu f_z - |f_xy| for each sole;
    * ``yaw_moment``: mu f_z rho - |n_z| for each sole, rho the sole's mean torsion radius;
    * ``contact_wrench``: the total ground wrench inside both soles' contact wrench cone, one row per
      time: the soft minimum of the faces' margins over the robot's weight
      (:meth:`~swingopt.robots.wrench_cone.ContactWrenchCone.smooth_margin`); it needs no split
      between the soles and counts the yaw couple of the two feet.
    """
    from swingopt.robots import contact

    fams = {}
    frames = {side: sp.frame for side, sp in soles.items()}
    if off.torque_limit_fraction is not None:
        effort = torch.as_tensor(sm.kinematics.limits.effort, dtype=torch.float64)

        def torque(q, qd, qdd):
            feet = contact.foot_wrenches(tree, q, qd, qdd, soles)
            tau = contact.joint_torques(tree, q, qd, qdd, feet, frames, centers=soles)
            return contact.torque_margin(tau, effort, off.torque_limit_fraction)

        fams["torque"] = (torque, list(sm.kinematics.joint_names))
    if off.friction_mu is not None:
        radius = {side: contact.sole_torsion_radius(sm.desc.soles[side].x_range, sm.desc.soles[side].y_range) for side in soles}

        def friction(q, qd, qdd):
            feet = contact.foot_wrenches(tree, q, qd, qdd, soles)
            return torch.stack([contact.friction_margin(feet[s][0], off.friction_mu) for s in ("left", "right")], 1)

        fams["friction"] = (friction, ["left", "right"])
        if off.yaw_moment:
            def yaw(q, qd, qdd):
                feet = contact.foot_wrenches(tree, q, qd, qdd, soles)
                return torch.stack([contact.yaw_margin(feet[s][0], feet[s][1], off.friction_mu, radius[s]) for s in ("left", "right")], 1)

            fams["yaw_moment"] = (yaw, ["left", "right"])
    if off.contact_wrench_mu is not None:
        from swingopt.robots.wrench_cone import ContactWrenchCone

        cone = ContactWrenchCone.of(soles, {side: sm.desc.soles[side] for side in soles}, off.contact_wrench_mu)

        weight = float(tree.total_mass) * STANDARD_GRAVITY

        def wrench(q, qd, qdd):  # (T, 1): the soft minimum over the cone's faces [N], over the weight M g
            return cone.smooth_margin(*contact.ground_wrench(tree, q, qd, qdd))[:, None] / weight

        fams["contact_wrench"] = (wrench, ["cone"])
    return fams


def collision_pairs(sm: SwingModel, off: OfflineConf) -> list[tuple[str, str]]:
    """Eq. 13's link pairs: robot.yaml ``collision_pairs`` plus ``offline.extra_collision_pairs`` (duplicates dropped).

    Raises:
        ConfigError: an extra pair names a link the robot does not have (the message lists the links).
    """
    links = set(sm.kinematics.link_names)
    out = [tuple(p) for p in sm.desc.collision_pairs]
    seen = {frozenset(p) for p in out}
    for a, b in off.extra_collision_pairs:
        for link in (a, b):
            if link not in links:
                raise ConfigError("offline.extra_collision_pairs", [a, b], sorted(links), f"unknown link {link!r}")
        if frozenset((a, b)) not in seen:
            seen.add(frozenset((a, b)))
            out.append((a, b))
    return out


def build_problem(sm: SwingModel, key_q: np.ndarray, soles: dict[str, SolePose], off: OfflineConf) -> tuple[SwingProblem, RigidBodyTree, PairDistances]:
    """The NLP with full-dynamics ZMP, pair distances (``off.collision_geometry``: capsules or PyBullet's URDF
    boxes) and the switched-on families beyond the paper."""
    tree = RigidBodyTree(sm.kinematics, sm.urdf)
    names = collision_pairs(sm, off)
    if off.collision_geometry == "boxes":
        pairs = BoxPairDistances(sm.kinematics, sm.urdf, names, softness_m=off.collision_softness_m)
    else:
        pairs = PairDistances(sm.kinematics, sm.urdf, names)
    prob = SwingProblem(sm, key_q, soles, problem_settings(off), zmp_fn=lambda q, qd, qdd: zmp(tree, q, qd, qdd),
                        capsule_fn=pairs, pair_names=pairs.names, extra_families=extended_families(sm, tree, soles, off))
    return prob, tree, pairs


def check_feasible(prob: SwingProblem, off: OfflineConf, pairs: PairDistances) -> None:
    """Reject settings no swing can meet, naming the family (before any solver time is spent).

    * zmp: epsilon_b must be smaller than the support polygon's inradius (the largest
      distance any point has from all its edges: the Chebyshev centre LP);
    * collision: the key poses themselves must keep epsilon_c (they are fixed by Eq. 10).

    Raises:
        InfeasibleError: naming the family, the config key, its value and the feasible range.
    """
    from scipy.optimize import linprog

    if off.zmp:
        normals = prob.edge_normals.numpy()
        offsets = prob.edge_offsets.numpy()
        # max r s.t. n_e . p - c_e >= r for every edge e
        res = linprog([0, 0, -1], A_ub=np.c_[-normals, np.ones(len(normals))], b_ub=-offsets, bounds=[(None, None)] * 2 + [(0, None)], method="highs")
        inradius = float(-res.fun)
        if off.zmp_margin_m >= inradius:
            raise InfeasibleError("zmp", "offline.zmp_margin_m", off.zmp_margin_m, f"< {inradius:.4f} m, the support polygon's inradius",
                                  "no point of the support polygon is that far from all its edges")
        # at t = 0 and t_f the robot is at rest (Eq. 10), so the ZMP is the COM's ground projection
        from swingopt.robots.support import signed_distance

        for k, name in ((0, "initial"), (2, "final")):
            com = prob.km.center_of_mass(prob.key_poses[k])[0, :2].numpy()
            d = signed_distance(prob.polygon.hull, com)
            if d < off.zmp_margin_m:
                raise InfeasibleError("zmp", "offline.zmp_margin_m", off.zmp_margin_m, f"<= {d:.4f} m",
                                      f"the {name} key pose is at rest and its COM projection is {d:.4f} m inside the support polygon")
    if off.collision:
        d = pairs(torch.as_tensor(prob.key_poses)).numpy()
        k, j = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[k, j] < off.collision_margin_m:
            raise InfeasibleError("collision", "offline.collision_margin_m", off.collision_margin_m, f"<= {d[k, j]:.4f} m",
                                  f"the {['initial', 'hitting', 'final'][k]} key pose already has {pairs.names[j]} at {d[k, j]:.4f} m "
                                  f"({off.collision_geometry} geometry)")


def solve_offline(prob: SwingProblem, off: OfflineConf, log, zmp_fn=None, capsule_fn=None) -> tuple[np.ndarray, list[SolveResult]]:
    """Warm start, restore the soles, solve each band of the schedule ending at the configured band, then
    refine: add the times where the dense grid shows a violation to the optimisation grid and re-solve
    (at most ``off.refinements`` times)."""
    from swingopt.stages.offline.backends import BACKENDS, IPOPT_WARM_START, optimality_options

    solve, refine = BACKENDS[off.solver], BACKENDS[off.refine_solver]
    refine_opts = optimality_options(off.refine_solver, off.refine_optimality_tolerance)
    x = prob.warm_start(off.hit_time_init_s)
    if off.soles:
        x = prob.restore_soles(x)
    if "torque" in prob.extra_families and off.torque_screen is not None:
        screen_torque_rows(prob, x, off, log)
    results = []
    bands = [b for b in off.band_schedule if b > off.sole_band_m] + [off.sole_band_m] if off.soles else [off.sole_band_m]
    for k, band in enumerate(bands, 1):
        prob.s = problem_settings(off, band)
        if off.soles:
            log.info("offline: band %d/%d: soles within %.1e m / %.1e rad (%s)", k, len(bands), band, prob.s.sole_band_rad, off.solver)
        else:
            log.warning("offline: the sole constraint (Eq. 11) is OFF (offline.soles=false): the feet may move (%s)", off.solver)
        res = solve(prob, x, max_iterations=off.max_iterations, tolerance=off.tolerance, progress_every=10,
                    **optimality_options(off.solver, off.optimality_tolerance))
        log.info("offline: band %d/%d: %s, %d iterations, %d evaluations, %.1f s", k, len(bands), res.status, res.iterations, res.n_jac, res.wall_time_s)
        results.append(res)
        x = res.x
    for r in range(off.refinements):
        found = violation_times(prob, x, off.verify_rate_hz, zmp_fn=zmp_fn if off.zmp else None, capsule_fn=capsule_fn if off.collision else None,
                                max_sole_drift_m=off.max_sole_drift_m, max_sole_drift_rad=off.max_sole_drift_rad, trigger=off.refine_trigger)
        rows = violated_rows(prob, x, off.verify_rate_hz, trigger=off.refine_trigger)
        if not found and not rows:
            break
        added = {fam: prob.refine_grid(times, fam) for fam, times in found.items()}
        for fam, new in rows.items():
            prob.active_rows[fam] = np.array(sorted(set(prob.active_rows[fam].tolist()) | set(new)), int)
            log.info("offline: refinement %d: %s rows added where the %.0f Hz check found violations: %s", r + 1, fam, off.verify_rate_hz,
                     ", ".join(prob.extra_families[fam][1][i] for i in new))
        log.info("offline: refinement %d: the %.0f Hz check found violations; grid times added per family: %s (%d distinct times now)",
                 r + 1, off.verify_rate_hz, ", ".join(f"{k} +{v}" for k, v in added.items()) or "none", prob.grid_size())
        kwargs = dict(refine_opts)
        if off.refine_solver == "casadi_ipopt" and results[-1].duals is not None:
            # interior point from the previous primal-dual point (rows new to the grid start at multiplier 0)
            kwargs = {"options": {**IPOPT_WARM_START, **refine_opts.get("options", {})}, "warm": results[-1].duals}
        # feasibility one decade tighter than the main solve: SNOPT's is relative to the row scale, and the 1 kHz check
        # holds the hit pose (Eq. 10) to 1e-6 absolute; optimality stays at refine_optimality_tolerance
        res = refine(prob, x, max_iterations=off.max_iterations, tolerance=0.1 * off.tolerance, progress_every=10, **kwargs)
        log.info("offline: refinement %d: %s, %d iterations, %d evaluations, %.1f s (%s)", r + 1, res.status, res.iterations, res.n_jac, res.wall_time_s, off.refine_solver)
        results.append(res)
        x = res.x
    return x, results


def screen_torque_rows(prob: SwingProblem, x: np.ndarray, off: OfflineConf, log) -> None:
    """Start the torque family with the joints whose |tau| on the grid at ``x`` exceeds ``off.torque_screen``
    of their limit (each row costs a backward pass per evaluation); the exchange loop adds the others
    where the dense-grid check finds them violated."""
    fn, labels = prob.extra_families["torque"]
    limit = off.torque_limit_fraction * np.asarray(prob.km.limits.effort, float)
    with torch.no_grad():
        margin = fn(*prob.grid_state(prob.unpack(x)[0])).numpy()  # (T, n_joints) limit - |tau|
    use = (limit - margin).max(0) / limit  # max |tau| / limit per joint
    rows = np.flatnonzero(use >= off.torque_screen)
    prob.active_rows["torque"] = rows
    log.info("offline: torque rows for %d of %d joints (|tau| >= %.2f of the limit at the warm start): %s", len(rows), len(labels),
             off.torque_screen, ", ".join(labels[i] for i in rows))


def margin_table(margins: list[FamilyMargin]) -> str:
    """Plain-text table of the verification margins."""
    lines = [f"{'family':16s} {'worst margin':>14s} {'tol':>8s}  ok   where (time)"]
    for m in margins:
        tt = "" if m.time_s is None else f" (t = {m.time_s:.3f} s)"
        lines.append(f"{m.name:16s} {m.worst_margin:14.3e} {m.tolerance:8.1e}  {'yes' if m.ok else 'NO '}  {m.where}{tt}")
    return "\n".join(lines)


class OfflineStage(Stage):
    """Optimise the swing (Eq. 9 s.t. Eqs. 10-15)."""

    name = "offline"
    requires = ("keypose",)
    config_group = "offline"
    config_schema = OfflineConf
    config_keys = ("robot", "keypose", "offline")
    report = "swingopt.stages.offline.report:render_offline"
    summary = "optimal B-spline swing, Eqs. 9-15, verified at 1 kHz"

    def preflight(self, conf) -> None:
        problem_settings(conf.offline)
        if conf.offline.extra_collision_pairs:  # unknown links fail before any stage runs
            collision_pairs(build_swing_model(conf.robot), conf.offline)

    def run(self, ctx: StageContext, out: ArtefactWriter) -> None:
        off = ctx.conf.offline
        kp = ctx.artefact("keypose")
        urdf = kp.attachments["robot.urdf"].decode()
        sm = build_swing_model(ctx.conf.robot, urdf=urdf)
        key_q = np.array([m["q"] for _, m in kp.messages("/keypose/poses")])
        sup = kp.first("/keypose/support")
        soles = {side: SolePose(side, sm.desc.soles[side].frame, np.array(sup[f"{side}_sole"]["xyz"]), sup[f"{side}_sole"]["yaw_rad"])
                 for side in ("left", "right")}
        prob, tree, pairs = build_problem(sm, key_q, soles, off)
        ctx.log.info("offline: %d variables, grid %d samples at %.0f Hz", prob.n_x, len(prob.grid), off.grid_rate_hz)
        check_feasible(prob, off, pairs)
        zmp_fn = (lambda q, qd, qdd: zmp(tree, q, qd, qdd)) if off.zmp else None
        x, results = solve_offline(prob, off, ctx.log, zmp_fn=zmp_fn, capsule_fn=pairs)
        margins = verify(prob, x, off.verify_rate_hz, zmp_fn=zmp_fn, capsule_fn=pairs if off.collision else None,
                         max_sole_drift_m=off.max_sole_drift_m, max_sole_drift_rad=off.max_sole_drift_rad, soles_hard=off.soles)
        ctx.log.info("offline: verification on a %.0f Hz grid\n%s", off.verify_rate_hz, margin_table(margins))
        failed = [m for m in margins if m.hard and not m.ok]
        if failed:
            worst = failed[0]
            raise SolverError(off.solver, results[-1].status,
                              f"hard constraint '{worst.name}' violated on the {off.verify_rate_hz:.0f} Hz grid: margin {worst.worst_margin:.3e} {worst.unit} "
                              f"at {worst.where}, t = {worst.time_s} s (tolerance {worst.tolerance:g})\n{margin_table(margins)}")
        self._write(ctx, out, sm, prob, tree, x, results, margins, sup, urdf)

    def _write(self, ctx, out, sm, prob, tree, x, results, margins, sup, urdf) -> None:
        off, km = ctx.conf.offline, sm.kinematics
        p = prob.control_points(x)
        _, t_h = prob.unpack(x)
        t_h = float(t_h)
        dense = dense_samples(prob, x, off.sample_rate_hz)
        with torch.no_grad():
            speed = prob.racket_normal_speed(p, dense.t).numpy()
            poses = km.link_poses(dense.q, km.jacobian_frames([SWEET_SPOT_FRAME]))
            ss = poses[SWEET_SPOT_FRAME][:, :3, 3].numpy()
            jac = km.jacobian(dense.q, SWEET_SPOT_FRAME, poses=poses)
            ss_vel = torch.einsum("bij,bj->bi", jac[:, :3], dense.qd).numpy()
            zmp_xy = zmp(tree, dense.q, dense.qd, dense.qdd).numpy()
            com = center_of_mass(tree, dense.q).numpy()
            speed_hit = float(prob.racket_normal_speed(p, torch.tensor([t_h], dtype=torch.float64))[0])
        peak = int(np.argmax(speed))
        bound = speed_bound(sm, prob.spline.evaluate(p, torch.tensor([t_h], dtype=torch.float64))[0].numpy(),
                            [s.frame for s in prob.soles.values()])
        qd_hit = prob.spline.evaluate(p, torch.tensor([t_h], dtype=torch.float64), 1)[0].numpy()
        # binding at t_h: joints within 2 % of their velocity limit, and grid constraints active (margin < 1e-4)
        # within +-50 ms of t_h
        binding = [f"joint_velocity {km.joint_names[j]}" for j in range(km.n_joints) if abs(qd_hit[6 + j]) >= 0.98 * km.limits.velocity[j]]
        for fam in prob.inequalities(x):
            near = (np.abs(fam.times - t_h) <= 0.05) & (fam.values < 1e-4)
            binding += sorted({f"{fam.name} {fam.labels[i]}" for i in np.flatnonzero(near)})
        ctx.log.info("offline: speed at t_h = %.3f s: %.2f m/s (peak %.2f m/s at %.3f s); kinematic bound %.2f m/s (%.0f %%)",
                     t_h, speed_hit, speed[peak], float(dense.t[peak]), bound.speed, 100 * speed_hit / bound.speed)

        for topic, schema in (("/offline/spline", "swingopt.BSpline"), ("/offline/samples", "swingopt.SwingSample"),
                              ("/offline/margins", "swingopt.ConstraintMargins"), ("/offline/solver", "swingopt.SolverLog"),
                              ("/offline/summary", "swingopt.OfflineSummary")):
            out.add_channel(topic, schema, {**_OBJ, "title": schema})
        out.add_channel("/offline/support", "swingopt.SupportPolygon", SUPPORT_SCHEMA)
        add_foxglove_channels(out)
        out.write("/offline/spline", {
            "dof_names": km.dof_names, "degree": prob.spline.degree, "n_ctrl": prob.spline.n_ctrl,
            "knots": prob.spline.knots, "control_points": p, "hit_time_s": t_h, "duration_s": prob.spline.duration,
            "root_convention": "root_x, root_y, root_z [m] of the root link frame; root_roll, root_pitch, root_yaw [rad] with R = Rz(yaw) Ry(pitch) Rx(roll); uniform unclamped knots t_i = (i - degree) h, h = duration / (n_ctrl - degree), domain [0, duration]",
            "velocity_limits_rad_s": km.limits.velocity, "lower_rad": km.limits.lower, "upper_rad": km.limits.upper,
        }, 0)
        for i, t in enumerate(dense.t.numpy()):
            out.write("/offline/samples", {
                "t": float(t), "q": dense.q[i], "qd": dense.qd[i], "qdd": dense.qdd[i], "sweet_spot": ss[i],
                "sweet_spot_velocity": ss_vel[i], "normal_speed": float(speed[i]), "zmp": zmp_xy[i], "com": com[i],
            }, int(round(t * 1e9)))
        out.write("/offline/margins", {"grid_rate_hz": off.verify_rate_hz, "families": [m.as_dict() for m in margins]}, 0)
        last = results[-1]
        out.write("/offline/solver", {
            "solver": off.solver, "status": last.status, "success": last.success,
            "iterations": sum(max(r.iterations, 0) for r in results), "wall_time_s": sum(r.wall_time_s for r in results),
            "n_fun": sum(r.n_fun for r in results), "n_jac": sum(r.n_jac for r in results),
            "fun_time_s": sum(r.fun_time_s for r in results), "jac_time_s": sum(r.jac_time_s for r in results),
            "history": [list(h) for r in results for h in r.history],
            "runs": [{"iterations": r.iterations, "status": r.status, "wall_time_s": r.wall_time_s} for r in results],
            "grid_size": prob.grid_size(), "refine_solver": off.refine_solver,
        }, 0)
        out.write("/offline/summary", {
            "preset": off.preset, "hit_time_s": t_h, "speed_at_hit_m_s": speed_hit, "peak_speed_m_s": float(speed[peak]),
            "peak_time_s": float(dense.t[peak]), "speed_bound_m_s": bound.speed, "speed_ratio_to_bound": speed_hit / bound.speed,
            "binding_at_hit": binding, "bound_saturated": bound.saturated, "paper": PAPER,
            "settings": {k: v for k, v in vars(off).items()},
        }, 0)
        out.write("/offline/support", sup, 0)
        out.write("/robot/scene", scene_message(urdf, 0), 0)
        step = max(1, int(round(off.sample_rate_hz / 50)))
        for i in range(0, len(dense.t), step):
            out.write("/tf", tf_message(km, dense.q[i].numpy(), int(round(float(dense.t[i]) * 1e9))), int(round(float(dense.t[i]) * 1e9)))
        out.attach("robot.urdf", urdf.encode(), "application/xml")
        if off.render:
            from swingopt.robots.rendering import Camera, RobotPose, render_strip
            from swingopt.robots.geometry import matrix_to_quat_xyzw
            from swingopt.robots.rotations import rpy_to_matrix

            times = torch.tensor(sorted(set(np.linspace(0, prob.spline.duration, 8).round(3)) | {round(t_h, 3)}), dtype=torch.float64)
            qs = prob.spline.evaluate(p, times).numpy()
            poses = [RobotPose(q[:3], matrix_to_quat_xyzw(rpy_to_matrix(torch.as_tensor(q[3:6])).numpy()), dict(zip(km.joint_names, q[6:]))) for q in qs]
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "robot.urdf"
                path.write_text(urdf)
                png = render_strip(path, poses, Camera(target=(0.1, 0.0, 0.8), distance=3.0, yaw_deg=50.0, pitch_deg=-12.0, width=240, height=320))
            out.attach("swing_strip.png", png, "image/png")
