"""Verification of a swing on a dense grid, independent of the optimisation grid.

After solving, the spline is evaluated at ``rate_hz`` (1 kHz by default) and every
constraint family is checked there. Each family reports its worst margin (>= 0 is
satisfied; for a band it is the band minus the worst drift), where and when it
happens, the tolerance of the check, and whether it is a hard constraint.

Tolerances (issue "Done when"): joint limits within 1e-6; sole drift <= 0.5 mm and
<= 1e-3 rad; ZMP margin >= epsilon_b - 1 mm; collision distance >= epsilon_c - 1 mm; beyond the
paper: :data:`EXTRA_TOL`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from swingopt.robots.rotations import rotation_log
from swingopt.robots.support import signed_distance

DT = torch.float64

JOINT_LIMIT_TOL = 1e-6
SOLE_DRIFT_M = 5e-4
SOLE_DRIFT_RAD = 1e-3
ZMP_TOL_M = 1e-3
COLLISION_TOL_M = 1e-3


EXTRA_UNITS = {
    "torque": ("N m", "torque limit minus |joint torque|"),
    "friction": ("N", "mu f_z minus |f_xy| of the sole"),
    "yaw_moment": ("N m", "mu f_z rho minus |yaw moment| of the sole"),
    "contact_wrench": ("M g", "soft-min margin of the ground wrench inside both soles' contact wrench cone, over the weight"),
}
EXTRA_TOL = {"torque": 0.5, "friction": 1.0, "yaw_moment": 0.05, "contact_wrench": 1e-3}
"""Dense-grid tolerances of the families beyond the paper [N m, N, N m]: below 0.5 % of their scales
(peak torques 100-400 N m, mu f_z ~ 275 N, mu f_z rho ~ 14 N m per sole), relatively tighter than
the ZMP's 1 mm of a 20 mm margin."""


@dataclass(frozen=True)
class FamilyMargin:
    """Worst margin of one constraint family on the dense grid.

    Attributes:
        name: family (``joint_position``, ``joint_velocity``, ``sole_position``, ...).
        quantity: what the margin measures.
        worst_margin: smallest margin (>= -tolerance passes).
        unit: unit of the margin.
        tolerance: allowed violation.
        where: joint, sole, edge or pair of the worst margin.
        time_s: time of the worst margin [s].
        ok: ``worst_margin >= -tolerance``.
        hard: a hard constraint (a failure makes the stage fail).
    """

    name: str
    quantity: str
    worst_margin: float
    unit: str
    tolerance: float
    where: str
    time_s: float | None
    ok: bool
    hard: bool = True

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class DenseSamples:
    """The swing on the dense grid: times (T,) and q, q', q'' (T, K)."""

    t: torch.Tensor
    q: torch.Tensor
    qd: torch.Tensor
    qdd: torch.Tensor


def dense_samples(problem, x, rate_hz: float = 1000.0) -> DenseSamples:
    """Evaluate the spline of x at ``rate_hz``."""
    p = problem.control_points(x)
    t = problem.spline.sample_times(rate_hz)
    return DenseSamples(t, *(problem.spline.evaluate(p, t, o) for o in range(3)))


def _margin(name, quantity, values, unit, tol, labels, times, hard=True) -> FamilyMargin:
    """values (T, r): the worst (smallest) entry."""
    v = np.asarray(values)
    i, j = np.unravel_index(int(np.argmin(v)), v.shape)
    worst = float(v[i, j])
    return FamilyMargin(name, quantity, worst, unit, tol, labels[j], float(times[i]), worst >= -tol, hard)


def _local_worst(t: np.ndarray, margin: np.ndarray, max_new: int) -> np.ndarray:
    """Times of the local minima of ``margin`` (T,) where it is negative, the ``max_new`` worst, sorted."""
    bad = margin < 0
    picks = [i for i in range(len(t)) if bad[i] and (i == 0 or margin[i] <= margin[i - 1]) and (i == len(t) - 1 or margin[i] <= margin[i + 1])]
    picks = sorted(picks, key=lambda i: margin[i])[:max_new]
    return t[sorted(picks)]


def violation_times(problem, x, rate_hz: float = 1000.0, zmp_fn=None, capsule_fn=None, max_new: int = 20,
                    max_sole_drift_m: float = SOLE_DRIFT_M, max_sole_drift_rad: float = SOLE_DRIFT_RAD,
                    trigger: float = 0.5) -> dict[str, np.ndarray]:
    """Per family, the times [s] of the local worst violations on a dense grid, for the exchange loop.

    A family triggers where its dense-grid margin uses more than ``trigger`` times its
    verification tolerance (ZMP and collision: 1 mm; sole: ``max_sole_drift_*``; the
    families beyond the paper: their tolerance), so that the exchange stops once the
    verification would pass with room to spare. At most ``max_new`` times per family.

    Returns:
        family name -> (n,) times to add to that family's grid (families without violations omitted).
    """
    s = dense_samples(problem, x, rate_hz)
    t = s.t.numpy()
    out: dict[str, np.ndarray] = {}
    with torch.no_grad():
        if problem.s.use_soles:
            poses = problem.km.link_poses(s.q, [sp.frame for sp in problem.soles.values()])
            worst = np.full(len(t), np.inf)
            for sp in problem.soles.values():
                tr = poses[sp.frame]
                dp = (tr[:, :3, 3] - torch.as_tensor(sp.position, dtype=DT)).norm(dim=1).numpy()
                dr = rotation_log(tr[:, :3, :3] @ torch.as_tensor(sp.rotation, dtype=DT).T).norm(dim=1).numpy()
                worst = np.minimum(worst, np.minimum((trigger * max_sole_drift_m - dp) / max_sole_drift_m,
                                                     (trigger * max_sole_drift_rad - dr) / max_sole_drift_rad))
            out["sole"] = _local_worst(t, worst, max_new)
        if zmp_fn is not None:
            z = zmp_fn(s.q, s.qd, s.qdd).numpy()
            d = np.array([signed_distance(problem.polygon.hull, p) for p in z]) - problem.s.zmp_margin
            out["zmp"] = _local_worst(t, d + trigger * ZMP_TOL_M, max_new)
        if capsule_fn is not None:
            d = capsule_fn(s.q).numpy().min(1) - problem.s.collision_margin
            out["collision"] = _local_worst(t, d + trigger * COLLISION_TOL_M, max_new)
        for name in getattr(problem, "extra_families", {}):
            fn, labels = problem.extra_rows(name)
            if labels:
                v = fn(s.q, s.qd, s.qdd).numpy().min(1)
                out[name] = _local_worst(t, v + trigger * EXTRA_TOL.get(name, 0.0), max_new)
    return {k: v for k, v in out.items() if len(v)}


def violated_rows(problem, x, rate_hz: float = 1000.0, trigger: float = 0.5) -> dict[str, list[int]]:
    """Rows of the families beyond the paper that are left out of the NLP (:attr:`SwingProblem.active_rows`)
    but violated on a dense grid by more than ``trigger`` times their tolerance: family -> row indices."""
    rows = getattr(problem, "active_rows", {})
    if not rows:
        return {}
    s = dense_samples(problem, x, rate_hz)
    out = {}
    with torch.no_grad():
        for name, active in rows.items():
            fn, _ = problem.extra_families[name]
            worst = fn(s.q, s.qd, s.qdd).numpy().min(0)  # (r,)
            bad = [int(i) for i in np.flatnonzero(worst < -trigger * EXTRA_TOL.get(name, 0.0)) if i not in set(active)]
            if bad:
                out[name] = bad
    return out


def verify(problem, x, rate_hz: float = 1000.0, zmp_fn=None, capsule_fn=None, max_sole_drift_m: float = SOLE_DRIFT_M,
           max_sole_drift_rad: float = SOLE_DRIFT_RAD, soles_hard: bool = True) -> list[FamilyMargin]:
    """Check every constraint family of ``problem`` at ``x`` on a grid of ``rate_hz``.

    Sole drift margins are ``max_sole_drift_* - drift`` (the issue's 0.5 mm and 1e-3 rad by default);
    with ``soles_hard=False`` (Eq. 11 switched off) they are reported but do not fail the stage.
    """
    s = dense_samples(problem, x, rate_hz)
    km = problem.km
    t = s.t.numpy()
    names = km.joint_names
    lo, hi, vel = km.limits.lower, km.limits.upper, km.limits.velocity
    qj, qdj = s.q[:, 6:].numpy(), s.qd[:, 6:].numpy()
    out = [
        _margin("joint_position", "distance to the nearest position limit", np.minimum(qj - lo, hi - qj), "rad", JOINT_LIMIT_TOL, names, t),
        _margin("joint_velocity", "velocity limit minus |velocity|", vel - np.abs(qdj), "rad/s", JOINT_LIMIT_TOL, names, t),
    ]
    z, t_h = problem.unpack(x)
    hit = problem.hit_pose(x)
    out.append(FamilyMargin("hit_pose", "-|theta(t_h) - theta_h|", -float(np.max(np.abs(hit.values))), "rad or m", 1e-6,
                            hit.labels[int(np.argmax(np.abs(hit.values)))], float(t_h), float(np.max(np.abs(hit.values))) <= 1e-6))
    with torch.no_grad():
        poses = km.link_poses(s.q, [sp.frame for sp in problem.soles.values()])
        drift_p, drift_r, sides = [], [], []
        for side, sp in problem.soles.items():
            tr = poses[sp.frame]
            drift_p.append((tr[:, :3, 3] - torch.as_tensor(sp.position, dtype=DT)).norm(dim=1).numpy())
            drift_r.append(rotation_log(tr[:, :3, :3] @ torch.as_tensor(sp.rotation, dtype=DT).T).norm(dim=1).numpy())
            sides.append(side)
        out.append(_margin("sole_position", f"{max_sole_drift_m:g} m minus sole position drift", max_sole_drift_m - np.stack(drift_p, 1), "m", 0.0, sides, t, soles_hard))
        out.append(_margin("sole_rotation", f"{max_sole_drift_rad:g} rad minus sole rotation drift", max_sole_drift_rad - np.stack(drift_r, 1), "rad", 0.0, sides, t, soles_hard))
        if zmp_fn is not None:
            zmp = zmp_fn(s.q, s.qd, s.qdd).numpy()
            hull = problem.polygon.hull
            d = np.array([[signed_distance(hull, p) - problem.s.zmp_margin] for p in zmp])
            out.append(_margin("zmp", "distance inside the support polygon minus epsilon_b", d, "m", ZMP_TOL_M, ["support polygon"], t))
        if capsule_fn is not None:
            dist = capsule_fn(s.q).numpy() - problem.s.collision_margin
            out.append(_margin("collision", "pair distance (boxes or capsules) minus epsilon_c", dist, "m", COLLISION_TOL_M, list(capsule_fn.names), t))
        for name, (fn, labels) in getattr(problem, "extra_families", {}).items():
            unit, quantity = EXTRA_UNITS.get(name, ("", name))
            out.append(_margin(name, quantity, fn(s.q, s.qd, s.qdd).numpy(), unit, EXTRA_TOL.get(name, 0.0), list(labels), t))
    return out
