"""The fast reference update: exact joint targets and racket, first-order feed-forward and ZMP (``online.reference_update``).

The validate stage's exact build of a window of the plan (:meth:`ReferenceBuilder.build` with ``from_time``) costs
70-130 ms per call on this machine whatever the window's length (a cvxpy problem compiled per call for the cone
split, torch's per-call overhead for Newton-Euler, ZMP and COM), far above the 5 ms an update may take at 200 Hz.
:class:`FirstOrderReference` puts a modified plan's samples in at a few hundred microseconds:

* ``q``, ``qd``, ``qdd``: exact, the spline's basis at every control sample times the current control points;
* ``sweet_spot``, ``normal``, ``normal_speed``: exact for a method that changes only racket-arm joints (the arm
  chain's forward kinematics on the unmodified base link's pose and twist of each sample, batched);
* every other sample (``tau_ff``, ``zmp``, ``com``, ``com_velocity``, ``left_share``; ``root_z_axis`` and ``leg_map``
  are not moved by the arm) to first order around the offline plan::

      y(t) = y_0(t) + A(t) Delta q(t) + B(t) Delta qd(t) + C(t) Delta qdd(t)

  over the changed columns (Delta: the current plan minus the offline one), with A, B, C from finite differences of
  the exact builder at ``SENSITIVITY_STEP_S`` (three perturbed splines per column: theta + eps, + eps t, + eps t^2/2,
  which B-splines of degree >= 2 reproduce exactly), linearly interpolated to the control rate.

The sensitivities cost 3 exact builds at 100 Hz per column once per job (about 15 s for the 8 arm joints here).
:class:`RecentredReference` (the per-case object) starts each first-order step from the exact samples of a recent
plan instead of the offline one (a background build, used ``online.exact_latency_s`` after it starts).

Measured on the paper_cwc swing (benchmarks/online_update.py, tests/test_online_linear.py): joint targets and racket
agree with the exact rebuild to 1e-15; the feed-forward does not, because the cone split's QP changes its active set
along the modification. From the offline plan, the final plan of Delta r = -0.2 m/s in z is off by up to 227 N m in
RLEG_JOINT1 (more than the change itself, 168 N m) and 4.3 cm in the ZMP; re-centred, 108 N m and 2.9 cm (68 N m and
5.5 mm at -0.1 m/s). Whole runs agree at -0.1 m/s in z (success, hit errors 0.47 and 0.2 cm) but not in their
failure cause at -0.2. So ``exact`` is the default and the judge of every measurement; ``first_order`` is the fast
path (update p50 about 1 ms) that a faster exact feed-forward (a parametrised cone-split QP, batched dynamics) would
make faithful.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import torch

from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.model import RobotModel
from swingopt.stages.online.arm_chain import ArmChain
from swingopt.stages.online.physics import Reference, ReferenceBuilder
from swingopt.stages.online.plan import NORMAL_AXIS, SwingPlan

SENSITIVITY_STEP_S = 0.01
"""Sample step of the finite-difference builds (the cone split's QPs stay at 50 Hz) [s]."""
EPSILON = 1e-3
"""Finite-difference step [rad, rad s, rad s^2]."""
LINEARISED = ("tau_ff", "zmp", "com", "com_velocity", "left_share", "root_z_axis")
"""Samples the first-order model moves (those that do not move stay as planned, e.g. root_z_axis for the arm)."""
RACKET = ("sweet_spot", "normal", "normal_speed")


@dataclass(frozen=True, eq=False)
class Sensitivities:
    """d y / d (q, qd, qdd) of the changed columns at the coarse times (what workers receive, picklable).

    Attributes:
        columns: (n_c,) DoF columns covered.
        times_s: (T_c,) coarse swing times [s].
        values: name -> (T_c, 3 n_c, *shape of one sample): [d/dq, d/dqd, d/dqdd] per column, for the names of
            :data:`LINEARISED` that move.
    """

    columns: np.ndarray
    times_s: np.ndarray
    values: dict[str, np.ndarray]


def _polynomial_ctrl(spline: UniformBSpline, power: int) -> np.ndarray:
    """(n_ctrl,) control points of tau^power / power! on [0, t_f] (exact for power <= degree: least squares)."""
    t = torch.linspace(0.0, spline.duration, 20 * spline.n_ctrl, dtype=torch.float64)
    basis = spline.basis(t).numpy()
    y = t.numpy() ** power / float(np.prod(np.arange(1, power + 1)))
    return np.linalg.lstsq(basis, y, rcond=None)[0]


def sensitivities(plan: SwingPlan, builder: ReferenceBuilder, columns: Sequence[int]) -> Sensitivities:
    """Finite-difference sensitivities of the exact builder (see the module docstring), 1 + 3 len(columns) builds."""
    coarse = ReferenceBuilder(builder.sm, builder.soles, replace(builder.settings, time_step_s=SENSITIVITY_STEP_S))
    base = coarse.build(plan.message)
    s = plan.time_scale
    tau = base.t * s  # plan time of each coarse sample
    polys = [_polynomial_ctrl(plan.spline, p) for p in range(3)]
    out: dict[str, list[np.ndarray]] = {name: [] for name in LINEARISED}
    for col in columns:
        dy = []
        for p in range(3):
            ctrl = np.array(plan.ctrl)
            ctrl[:, col] += EPSILON * polys[p]
            ref = coarse.build(replace(plan.message, control_points=ctrl.tolist()))
            dy.append({name: (getattr(ref, name) - getattr(base, name)) / EPSILON for name in LINEARISED})
        for name in LINEARISED:
            shape = (-1,) + (1,) * (dy[0][name].ndim - 1)
            t1, t2 = tau.reshape(shape), (tau**2 / 2).reshape(shape)
            a = dy[0][name]
            b = (dy[1][name] - a * t1) / s
            c = (dy[2][name] - a * t2 - b * s * t1) / s**2
            out[name] += [a, b, c]
    values = {}
    for name, parts in out.items():
        arr = np.stack(parts, axis=1)  # (T_c, 3 n_c, ...): column-major over (column, order)
        order = np.arange(3 * len(columns)).reshape(len(columns), 3).T.reshape(-1)  # -> [q of all, qd of all, qdd of all]
        arr = arr[:, order]
        if np.any(arr != 0.0):
            values[name] = arr
    return Sensitivities(np.asarray(columns), base.t.copy(), values)


class ExactReference:
    """The validate stage's exact build of a window of the plan (``online.reference_update: exact``; 70-130 ms a call).

    Args:
        plan: the offline plan (its message is the template of the modified ones).
        builder: the run's reference builder.
    """

    def __init__(self, plan: SwingPlan, builder: ReferenceBuilder) -> None:
        self.plan, self.builder = plan, builder
        self.dt = builder.settings.time_step_s

    def window(self, ctrl: np.ndarray, first: int, stop: int) -> Reference:
        """The samples ``first`` .. ``stop - 1`` of the plan with control points ``ctrl`` (n_ctrl, n_dof)."""
        spline = replace(self.plan.message, control_points=np.asarray(ctrl).tolist())
        return self.builder.build(spline, from_time=first * self.dt, to_time=(stop - 1) * self.dt)

    def tick(self, k: int, ctrl: np.ndarray) -> bool:
        """Nothing runs in the background of the exact update (see :meth:`RecentredReference.tick`)."""
        return False


class FirstOrderReference:
    """Puts a modified plan's samples in fast (see the module docstring).

    Args:
        plan: the offline plan.
        whole: the exact reference of the offline plan (the run's, at the control rate).
        sens: the sensitivities of the changed columns.
    """

    def __init__(self, plan: SwingPlan, whole: Reference, sens: Sensitivities, kinematics: RobotModel) -> None:
        self.plan, self.whole, self.sens = plan, whole, sens
        s = plan.time_scale
        tp = torch.as_tensor(np.minimum(whole.t * s, plan.spline.duration), dtype=torch.float64)
        self._basis = [plan.spline.basis(tp, d).numpy() * s**d for d in range(3)]
        self.columns = np.asarray(sens.columns)
        self.exact_racket = set(self.columns.tolist()) <= set(plan.arm_columns.tolist())
        pos = np.searchsorted(sens.times_s, whole.t, side="right") - 1
        self._lo = np.clip(pos, 0, len(sens.times_s) - 2)
        self._w = np.clip((whole.t - sens.times_s[self._lo]) / np.diff(sens.times_s)[self._lo], 0.0, 1.0)
        self._sens = {name: np.moveaxis(v, 1, -1) for name, v in sens.values.items()}  # (T_c, *shape, 3 n_c)
        self._base = self._base_motion(kinematics) if self.exact_racket else None

    def _base_motion(self, km: RobotModel) -> tuple[np.ndarray, np.ndarray, ArmChain]:
        """Per sample of the whole plan: the arm base link's pose (N, 4, 4) and twist (N, 6) (the arm does not move
        them), and the arm chain in its base link's frame."""
        frame = self.plan.chain.base_frame
        with torch.no_grad():
            q = torch.as_tensor(self.whole.q)
            poses = km.link_poses(q, km.jacobian_frames([frame]))
            jac = km.jacobian(q, frame, poses=poses).numpy()
        twist = np.einsum("nij,nj->ni", jac, self.whole.qd)
        return poses[frame].numpy(), twist, self.plan.chain.rebased(np.eye(4))

    def window(self, ctrl: np.ndarray, first: int, stop: int, anchor: Reference | None = None) -> Reference:
        """The samples ``first`` .. ``stop - 1`` of the plan with control points ``ctrl`` (n_ctrl, n_dof).

        Args:
            anchor: exact samples of another plan (a recent one, :class:`RecentredReference`): where they cover the
                window, the first-order step starts from them instead of the offline plan's.
        """
        w = self.whole
        sl = slice(first - w.start, stop - w.start)
        q, qd, qdd = (b[sl] @ ctrl for b in self._basis)
        cols = self.columns
        base = {name: getattr(w, name)[sl].copy() for name in ("q", "qd", "qdd", *LINEARISED)}
        if anchor is not None and anchor.start < stop and first < anchor.stop:
            lo_, hi_ = max(first, anchor.start), min(stop, anchor.stop)
            for name, arr in base.items():
                arr[lo_ - first:hi_ - first] = getattr(anchor, name)[lo_ - anchor.start:hi_ - anchor.start]
        dx = np.concatenate([x[:, cols] - base[name][:, cols] for x, name in ((q, "q"), (qd, "qd"), (qdd, "qdd"))], 1)
        lo, wt = self._lo[sl], self._w[sl]
        arrays = {"t": w.t[sl].copy(), "q": q, "qd": qd, "qdd": qdd}
        for name in LINEARISED:
            sens = self._sens.get(name)
            if sens is None:
                arrays[name] = base[name]
                continue
            a, b = (np.einsum("k...c,kc->k...", sens[i], dx) for i in (lo, lo + 1))
            shape = (-1,) + (1,) * (base[name].ndim - 1)
            arrays[name] = base[name] + (1 - wt).reshape(shape) * a + wt.reshape(shape) * b
        arrays.update(self._racket(q, qd, sl) if self.exact_racket else {k: getattr(w, k)[sl].copy() for k in RACKET})
        return Reference(**arrays, leg_map={side: m[sl].copy() for side, m in w.leg_map.items()}, leg_joints=w.leg_joints,
                         hit_time_s=w.hit_time_s, duration_s=w.duration_s, time_scale=w.time_scale, soles=w.soles, start=first,
                         time_step_s=w.time_step_s)

    def _racket(self, q: np.ndarray, qd: np.ndarray, sl: slice) -> dict[str, np.ndarray]:
        """Sweet spot, normal and normal speed of the samples: the arm chain on each sample's base link."""
        assert self._base is not None
        poses, twist, local = self._base
        theta, theta_dot = q[:, self.plan.arm_columns], qd[:, self.plan.arm_columns]
        pos, rot, vel = local.forward_many(theta, theta_dot)
        base = poses[sl]
        p_w = np.einsum("nij,nj->ni", base[:, :3, :3], pos) + base[:, :3, 3]
        r_w = np.einsum("nij,njk->nik", base[:, :3, :3], rot)
        tw = twist[sl]
        v = np.einsum("nij,nj->ni", base[:, :3, :3], vel) + tw[:, :3] + np.cross(tw[:, 3:], p_w - base[:, :3, 3])
        n = r_w[:, :, NORMAL_AXIS]
        return {"sweet_spot": p_w, "normal": n, "normal_speed": np.einsum("ni,ni->n", n, v)}


@dataclass(frozen=True)
class ExactnessFigures:
    """How far the first-order samples are from the exact rebuild of the same plan (largest over the samples)."""

    tau_ff_max_nm: float
    tau_ff_rms_nm: float
    zmp_max_m: float
    com_max_m: float
    sweet_spot_max_m: float
    normal_speed_max_m_s: float
    joint_max_rad: float


def compare_with_exact(fast: FirstOrderReference, builder: ReferenceBuilder, plan: SwingPlan, ctrl: np.ndarray,
                       first: int, stop: int) -> ExactnessFigures:
    """The first-order samples ``first`` .. ``stop - 1`` of ``ctrl`` against the exact builder's."""
    dt = fast.whole.time_step_s
    exact = builder.build(replace(plan.message, control_points=np.asarray(ctrl).tolist()), from_time=first * dt,
                          to_time=(stop - 1) * dt)
    mine = fast.window(ctrl, exact.start, exact.stop)
    d_tau = mine.tau_ff - exact.tau_ff
    return ExactnessFigures(
        tau_ff_max_nm=float(np.abs(d_tau).max()), tau_ff_rms_nm=float(np.sqrt(np.mean(d_tau**2))),
        zmp_max_m=float(np.linalg.norm(mine.zmp - exact.zmp, axis=1).max()),
        com_max_m=float(np.linalg.norm(mine.com - exact.com, axis=1).max()),
        sweet_spot_max_m=float(np.linalg.norm(mine.sweet_spot - exact.sweet_spot, axis=1).max()),
        normal_speed_max_m_s=float(np.abs(mine.normal_speed - exact.normal_speed).max()),
        joint_max_rad=float(np.abs(mine.q - exact.q).max()),
    )


class RecentredReference:
    """``online.reference_update: first_order`` of one case: the first-order step from a recent plan's exact samples.

    A background builder (emulated deterministically) keeps exact samples of a recent plan: a build of the plan of
    control step k is requested when none is pending and used from step k + ``latency`` on (the latency a real
    builder thread needs: ``online.exact_latency_s``, above the exact build's measured wall time), covering
    ``horizon`` samples from there. Every update's window is then the first-order step from those exact samples
    (:meth:`FirstOrderReference.window` with the anchor), so the first-order error is that of the change since the
    anchored plan, not of the whole modification; where no anchor covers, from the offline plan.

    Args:
        model: the shared first-order model.
        exact: the exact window build.
        latency: steps between a build's request and its use.
        horizon: samples a build covers from its first use.
    """

    def __init__(self, model: FirstOrderReference, exact: ExactReference, latency: int, horizon: int) -> None:
        self.model, self.exact, self.latency, self.horizon = model, exact, latency, horizon
        self.n = len(model.whole.t)
        self.anchor: Reference | None = None
        self._anchor_ctrl: np.ndarray | None = None
        self._pending: tuple[int, Reference, np.ndarray] | None = None
        self.build_times_s: list[float] = []
        self.builds: list[tuple[int, int, int]] = []

    def window(self, ctrl: np.ndarray, first: int, stop: int) -> Reference:
        """The samples ``first`` .. ``stop - 1`` of ``ctrl``: first order from the anchor where it covers."""
        return self.model.window(ctrl, first, stop, self.anchor)

    def tick(self, k: int, ctrl: np.ndarray) -> bool:
        """At control step k with the current plan ``ctrl``: use a build that is due, request the next; True when a
        new anchor was installed (the caller then puts the samples it covers in again)."""
        installed = False
        if self._pending is not None and k >= self._pending[0]:
            _, self.anchor, self._anchor_ctrl = self._pending
            self._pending, installed = None, True
        ready = k + self.latency
        stale = self._anchor_ctrl is None or not np.array_equal(self._anchor_ctrl, ctrl)
        running_out = self.anchor is None or self.anchor.stop < min(ready + self.latency, self.n)
        if self._pending is None and ready < self.n and (stale or running_out):
            t0 = time.perf_counter()
            part = self.exact.window(ctrl, ready, min(ready + self.horizon, self.n))
            self.build_times_s.append(time.perf_counter() - t0)
            self.builds.append((k, part.start, part.stop))
            self._pending = (ready, part, np.array(ctrl))
        return installed
