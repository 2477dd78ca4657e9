"""Writing ``offline.mcap``: the typed messages of :mod:`.messages` from a verified swing."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.foxglove import add_foxglove_channels
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.dynamics import center_of_mass, zmp
from swingopt.robots.geometry import matrix_to_quat_xyzw
from swingopt.robots.rendering import Camera, RobotPose, render_strip
from swingopt.robots.rotations import rpy_to_matrix
from swingopt.robots.scene import scene_message, tf_message
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.offline import messages as msg
from swingopt.stages.offline.exchange import Solution
from swingopt.stages.offline.families.base import DenseSwing
from swingopt.stages.offline.families.collision import Collision
from swingopt.stages.offline.families.limits import JointVelocity
from swingopt.stages.offline.problem import SwingProblem
from swingopt.stages.offline.speed_bound import SpeedBound, speed_bound
from swingopt.stages.offline.starts import exchange_message, problem_state

PAPER = {"hit_time_s": 1.596, "peak_speed_m_s": 14.6, "speed_at_hit_m_s": 14.6}
"""The paper's reported figures (t_h [s], speeds [m/s]), written beside ours."""

ROOT_CONVENTION = ("root_x, root_y, root_z [m] of the root link frame; root_roll, root_pitch, root_yaw [rad] with "
                   "R = Rz(yaw) Ry(pitch) Rx(roll); uniform unclamped knots t_i = (i - degree) h, h = duration / (n_ctrl - degree), "
                   "domain [0, duration]")


@dataclass(frozen=True)
class SwingFigures:
    """The final swing on the dense sample grid and its figures.

    Attributes:
        dense: the samples (``offline.sample_rate_hz``).
        speed: (T,) racket normal speed [m/s]; sweet_spot, sweet_spot_velocity: (T, 3) [m, m/s];
        zmp: (T, 2) [m]; com: (T, 3) [m].
        hit_time_s, speed_at_hit_m_s: t_h [s] and the speed there [m/s].
        bound: the kinematic speed bound at theta_h.
        binding: constraints binding at t_h.
    """

    dense: DenseSwing
    speed: np.ndarray
    sweet_spot: np.ndarray
    sweet_spot_velocity: np.ndarray
    zmp: np.ndarray
    com: np.ndarray
    hit_time_s: float
    speed_at_hit_m_s: float
    bound: SpeedBound
    binding: list[str]

    @property
    def peak(self) -> int:
        """Index of the peak normal speed."""
        return int(np.argmax(self.speed))


def binding_at_hit(problem: SwingProblem, x: np.ndarray, t_h: float) -> list[str]:
    """Joints within 2 % of their velocity limit at t_h, and grid rows active (margin < 1e-4) within +-50 ms of t_h."""
    km = problem.km
    qd_hit = problem.spline.evaluate(problem.control_points(x), torch.tensor([t_h], dtype=torch.float64), 1)[0].numpy()
    vel = km.limits.velocity
    binding = [f"{JointVelocity.name} {km.joint_names[j]}" for j in range(km.n_joints) if abs(qd_hit[6 + j]) >= 0.98 * vel[j]]
    for fam in problem.inequalities(x):
        near = (np.abs(fam.times - t_h) <= 0.05) & (fam.values < 1e-4)
        binding += sorted({f"{fam.name} {fam.labels[i]}" for i in np.flatnonzero(near)})
    return binding


def swing_figures(problem: SwingProblem, x: np.ndarray, sole_frames: list[str], rate_hz: float) -> SwingFigures:
    """The figures of the swing x sampled at ``rate_hz`` [Hz]."""
    km, tree = problem.km, problem.tree
    assert tree is not None, "build the problem with build_problem"
    p = problem.control_points(x)
    t_h = float(problem.unpack(x)[1])
    dense = problem.dense_swing(x, rate_hz)
    with torch.no_grad():
        speed = problem.racket_normal_speed(p, dense.t).numpy()
        poses = km.link_poses(dense.q, km.jacobian_frames([SWEET_SPOT_FRAME]))
        ss = poses[SWEET_SPOT_FRAME][:, :3, 3].numpy()
        jac = km.jacobian(dense.q, SWEET_SPOT_FRAME, poses=poses)
        ss_vel = torch.einsum("bij,bj->bi", jac[:, :3], dense.qd).numpy()
        zmp_xy = zmp(tree, dense.q, dense.qd, dense.qdd).numpy()
        com = center_of_mass(tree, dense.q).numpy()
        speed_hit = float(problem.racket_normal_speed(p, torch.tensor([t_h], dtype=torch.float64))[0])
    bound = speed_bound(problem.sm, problem.spline.evaluate(p, torch.tensor([t_h], dtype=torch.float64))[0].numpy(), sole_frames)
    return SwingFigures(dense, speed, ss, ss_vel, zmp_xy, com, t_h, speed_hit, bound, binding_at_hit(problem, x, t_h))


def solver_log(problem: SwingProblem, solution: Solution, off) -> msg.SolverLog:
    """The ``/offline/solver`` message of every solve."""
    rs = solution.results
    return msg.SolverLog(
        solver=off.solver, status=solution.last.status, success=all(r.success for r in rs),
        iterations=sum(max(r.iterations, 0) for r in rs), wall_time_s=sum(r.wall_time_s for r in rs),
        n_fun=sum(r.n_fun for r in rs), n_jac=sum(r.n_jac for r in rs),
        fun_time_s=sum(r.fun_time_s for r in rs), jac_time_s=sum(r.jac_time_s for r in rs),
        history=[list(h) for r in rs for h in r.history],
        runs=[msg.SolverRun(iterations=r.iterations, status=r.status, wall_time_s=r.wall_time_s, solver=r.solver, success=r.success)
              for r in rs],
        grid_size=problem.grid_size(), refine_solver=off.refine_solver, warnings=list(solution.warnings),
    )


def summary(figs: SwingFigures, off) -> msg.OfflineSummary:
    """The ``/offline/summary`` message."""
    k = figs.peak
    return msg.OfflineSummary(
        preset=off.preset, hit_time_s=figs.hit_time_s, speed_at_hit_m_s=figs.speed_at_hit_m_s, peak_speed_m_s=float(figs.speed[k]),
        peak_time_s=float(figs.dense.t[k]), speed_bound_m_s=figs.bound.speed, speed_ratio_to_bound=figs.speed_at_hit_m_s / figs.bound.speed,
        binding_at_hit=figs.binding, bound_saturated=figs.bound.saturated, paper=dict(PAPER), settings=dict(vars(off)),
    )


def single_start(problem: SwingProblem, solution: Solution, margins: list[msg.FamilyMargin], off) -> msg.StartsLog:
    """The ``/offline/starts`` message of one solve (no multi-start)."""
    x, wall = solution.x, sum(r.wall_time_s for r in solution.results)
    run = msg.StartRun(0, off.hit_time_init_s, problem.objective_value(x),
                       problem.speed_at_hit(x), float(problem.unpack(x)[1]), wall, all(m.ok for m in margins if m.hard),
                       f"{solution.last.solver}: {solution.last.status}")
    return msg.StartsLog(0, off.start_sigma, off.start_hit_time_spread_s, off.start_seed, 1, off.start_from, wall, [run])


def spline_message(problem: SwingProblem, x: np.ndarray) -> msg.BSplineMessage:
    """The ``/offline/spline`` message."""
    km, sp = problem.km, problem.spline
    return msg.BSplineMessage(dof_names=list(km.dof_names), degree=sp.degree, n_ctrl=sp.n_ctrl, knots=sp.knots,
                          control_points=problem.control_points(x), hit_time_s=float(problem.unpack(x)[1]), duration_s=sp.duration,
                          root_convention=ROOT_CONVENTION, velocity_limits_rad_s=km.limits.velocity, lower_rad=km.limits.lower,
                          upper_rad=km.limits.upper)


def write_samples(out: ArtefactWriter, figs: SwingFigures) -> None:
    """``/offline/samples``: one message per dense sample."""
    d = figs.dense
    for i, t in enumerate(d.t.numpy()):
        out.write(msg.SAMPLES_TOPIC, msg.SwingSample(t=float(t), q=d.q[i], qd=d.qd[i], qdd=d.qdd[i], sweet_spot=figs.sweet_spot[i],
                                             sweet_spot_velocity=figs.sweet_spot_velocity[i], normal_speed=float(figs.speed[i]),
                                             zmp=figs.zmp[i], com=figs.com[i]), int(round(t * 1e9)))


def collision_pairs_message(problem: SwingProblem, off) -> msg.CollisionPairs:
    """``/offline/collision_pairs``: Eq. 13's pairs at the end, each with its margin and how it joined."""
    fam = problem.family_of(Collision)
    if fam is None:
        return msg.CollisionPairs(off.collision_scope, [], 0)
    pairs = [msg.CollisionPair(n, float(m), src) for n, m, src in zip(fam.pairs.names, fam.margins_m, fam.sources)]
    return msg.CollisionPairs(off.collision_scope, pairs, 0 if fam.pool is None else len(fam.pool.pairs))


def write_offline(out: ArtefactWriter, off, problem: SwingProblem, solution: Solution, margins: list[msg.FamilyMargin], figs: SwingFigures,
                  support: SupportPolygon, urdf: str, starts: msg.StartsLog | None = None) -> None:
    """Every channel and attachment of ``offline.mcap`` (``starts``: the multi-start spread; None: one start, its solve's)."""
    for topic, cls in msg.CHANNELS.items():
        out.add_channel(topic, cls)
    add_foxglove_channels(out)
    out.write(msg.SPLINE_TOPIC, spline_message(problem, solution.x), 0)
    write_samples(out, figs)
    out.write(msg.MARGINS_TOPIC, msg.ConstraintMargins(off.verify_rate_hz, list(margins)), 0)
    out.write(msg.SOLVER_TOPIC, solver_log(problem, solution, off), 0)
    out.write(msg.SUMMARY_TOPIC, summary(figs, off), 0)
    out.write(msg.SUPPORT_TOPIC, support, 0)
    out.write(msg.STARTS_TOPIC, starts if starts is not None else single_start(problem, solution, margins, off), 0)
    out.write(msg.COLLISION_PAIRS_TOPIC, collision_pairs_message(problem, off), 0)
    out.write(msg.EXCHANGE_TOPIC, exchange_message(problem_state(problem)), 0)
    out.write("/robot/scene", scene_message(urdf, 0), 0)
    d, km = figs.dense, problem.km
    for i in range(0, len(d.t), max(1, int(round(off.sample_rate_hz / 50)))):
        t_ns = int(round(float(d.t[i]) * 1e9))
        out.write("/tf", tf_message(km, d.q[i].numpy(), t_ns), t_ns)
    out.attach("robot.urdf", urdf.encode(), "application/xml")
    if off.render:
        out.attach("swing_strip.png", swing_strip(problem, solution.x, urdf), "image/png")


def swing_strip(problem: SwingProblem, x: np.ndarray, urdf: str) -> bytes:
    """PNG of TinyRenderer snapshots at 8 times and t_h."""
    km, p = problem.km, problem.control_points(x)
    t_h = float(problem.unpack(x)[1])
    times = torch.tensor(sorted(set(np.linspace(0, problem.spline.duration, 8).round(3)) | {round(t_h, 3)}), dtype=torch.float64)
    qs = problem.spline.evaluate(p, times).numpy()
    poses = [RobotPose(q[:3], matrix_to_quat_xyzw(rpy_to_matrix(torch.as_tensor(q[3:6])).numpy()), dict(zip(km.joint_names, q[6:])))
             for q in qs]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(urdf)
        return render_strip(path, poses, Camera(target=(0.1, 0.0, 0.8), distance=3.0, yaw_deg=50.0, pitch_deg=-12.0, width=240, height=320))
