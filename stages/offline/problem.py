"""The offline swing NLP of Sec. III: Eq. 9 subject to Eqs. 10-15, with exact torch derivatives.

Decision variables (Eq. 1): the control points P (m, K) of all K = 6 + n_joints DoF
(root first, see :mod:`swingopt.robots.model`) and the hitting time t_h. Eq. 10's
start and end conditions are eliminated (:mod:`.boundary`): the optimiser sees
``x = [vec(Z), t_h]`` with ``P = P_part + N Z``.

Families of constraints (``c(x) >= 0`` for inequalities, ``c(x) = 0`` for equalities):

================  ==========================================================  ==========
family            meaning                                                     paper
================  ==========================================================  ==========
``hit_pose``      theta(t_h) = theta_h for all K DoF (equality)                Eq. 10
``joint_position``  lower <= p_{j,i} <= upper (convex hull, holds for all t)    Eq. 12
``joint_velocity``  |q_{j,i}| <= velocity limit, q = Eq. 8 difference points    Eq. 12
``sole``          each sole's position and rotation within a band of its       Eq. 11
                  fixed pose at every grid time
``zmp``           ZMP (full dynamics) at least zmp_margin inside every edge     Eqs. 14-15
                  of the support polygon at every grid time
``collision``     capsule distance of each pair >= collision_margin            Eq. 13
================  ==========================================================  ==========

Per-sample families depend on the state (q, q', q'') at one grid time only, so their
Jacobians come from one backward pass per output row over the whole grid (the
gradient of the sum of a row over the grid is the stack of per-sample gradients),
chained through the constant basis matrices: d c(t) / d Z = sum_o dc/dq^(o)(t) B_o(t) N.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.loader import SwingModel
from swingopt.robots.rotations import rotation_log
from swingopt.robots.support import SolePose, SupportPolygon
from swingopt.stages.offline.boundary import BoundaryElimination, eliminate_boundary
from swingopt.robots.bspline import UniformBSpline

DT = torch.float64

ROOT_SPEED_WITHOUT_SOLES = (0.5, 1.0)
"""Bounds on the root's control-point velocities [m/s, rad/s] when Eq. 11 is switched off (``use_soles=False``)."""


@dataclass(frozen=True)
class ProblemSettings:
    """Settings of the NLP (config ``offline``).

    Attributes:
        n_ctrl: m, control points per DoF.
        degree: n, spline degree.
        duration: t_f [s].
        weight: w of Eq. 9.
        grid_rate_hz: rate of the constraint grid for Eqs. 11, 13, 14 [Hz].
        sole_band_m: half-width of the band around each sole position [m].
        sole_band_rad: half-width of the band around each sole rotation [rad].
        zmp_margin: epsilon_b [m].
        collision_margin: epsilon_c [m].
        hit_time_bounds: allowed range of t_h [s].
        use_zmp, use_collision, use_soles: switch families on or off (soles: Eq. 11).
    """

    n_ctrl: int = 14
    degree: int = 5
    duration: float = 2.6
    weight: float = 0.999995
    grid_rate_hz: float = 40.0
    sole_band_m: float = 1e-4
    sole_band_rad: float = 2e-4
    zmp_margin: float = 0.02
    collision_margin: float = 0.03
    hit_time_bounds: tuple[float, float] = (0.6, 2.0)
    use_zmp: bool = True
    use_collision: bool = True
    use_soles: bool = True


@dataclass
class FamilyEval:
    """Values (>= 0 satisfied for inequalities) and Jacobian of one constraint family.

    Attributes:
        name: family name.
        values: (n,) constraint values.
        jac: (n, n_x) Jacobian w.r.t. x.
        times: (n,) grid time of each row [s] (nan for rows without a time).
        labels: (n,) what each row constrains (joint, sole axis, edge ...).
    """

    name: str
    values: np.ndarray
    jac: np.ndarray
    times: np.ndarray
    labels: list[str] = field(default_factory=list)


class SwingProblem:
    """Objective, constraints and their exact derivatives for one swing.

    Args:
        sm: the swing model.
        key_poses: (3, K) theta_0, theta_h, theta_f.
        soles: fixed sole poses by side.
        settings: problem settings.
        zmp_fn: ``(q, qd, qdd) -> (T, 2)`` ZMP from full dynamics (None: no ZMP family).
        capsule_fn: ``q -> (T, n_pairs)`` pair distances (None: no collision family).
        pair_names: names of the pairs.
        extra_families: name -> (``(q, qd, qdd) -> (T, r)`` margins >= 0, row labels): the
            families beyond the paper (joint torques, sole friction, yaw moment).
    """

    def __init__(self, sm: SwingModel, key_poses: np.ndarray, soles: dict[str, SolePose], settings: ProblemSettings,
                 zmp_fn: Callable | None = None, capsule_fn: Callable | None = None, pair_names: list[str] | None = None,
                 extra_families: dict[str, tuple[Callable, list[str]]] | None = None) -> None:
        self.sm, self.km, self.s = sm, sm.kinematics, settings
        self.key_poses = np.asarray(key_poses, float)
        self.K = self.km.n_dof
        self.spline = UniformBSpline(settings.n_ctrl, settings.degree, settings.duration)
        self.elim: BoundaryElimination = eliminate_boundary(self.spline, self.key_poses[0], self.key_poses[2])
        self.nz = self.elim.n_free * self.K
        self.n_x = self.nz + 1
        self.soles = soles
        poly = SupportPolygon.of(soles["left"], soles["right"], sm.desc.soles["left"], sm.desc.soles["right"])
        self.polygon = poly
        hull = torch.as_tensor(poly.hull, dtype=DT)
        edge = torch.roll(hull, -1, 0) - hull
        self.edge_normals = torch.stack([-edge[:, 1], edge[:, 0]], 1) / edge.norm(dim=1, keepdim=True)  # inward
        self.edge_offsets = (self.edge_normals * hull).sum(1)
        self.zmp_fn, self.capsule_fn, self.pair_names = zmp_fn, capsule_fn, pair_names or []
        self.extra_families = dict(extra_families or {})
        self.active_rows: dict[str, np.ndarray] = {}  # family beyond the paper -> the rows (labels) constrained; absent: all

        n_grid = int(np.ceil(settings.duration * settings.grid_rate_hz)) + 1
        self.set_grid(torch.linspace(0.0, settings.duration, n_grid, dtype=DT))
        self.jerk_gram = self.spline.jerk_gram()
        self._linear = self._linear_constraints()

    def set_grid(self, times: torch.Tensor) -> None:
        """Use ``times`` (T,) [s] as the grid of every per-sample family (Eqs. 11, 13, 14); drops refinements."""
        self.grid = torch.unique(torch.as_tensor(times, dtype=DT))  # sorted
        self.basis_n = [self.spline.basis(self.grid, o) @ self.elim.null for o in range(3)]  # (T, m-6) each
        self.basis_part = [self.spline.basis(self.grid, o) @ self.elim.particular for o in range(3)]  # (T, K)
        self.refined: dict[str, torch.Tensor] = {}  # family -> times added by the exchange loop
        self._family_grids: dict[str, tuple] = {}

    def refine_grid(self, times, family: str | None = None) -> int:
        """Add ``times`` [s] to the grid of one family (or of all, ``family=None``): the exchange step of a
        semi-infinite program. Returns how many times were new."""
        new = torch.as_tensor(np.asarray(times, float), dtype=DT).reshape(-1)
        if family is None:
            before = len(self.grid)
            refined = self.refined
            self.set_grid(torch.cat([self.grid, new]))
            self.refined = refined
            return len(self.grid) - before
        before = len(self.family_grid(family)[0])
        self.refined[family] = torch.cat([self.refined.get(family, torch.zeros(0, dtype=DT)), new])
        self._family_grids.pop(family, None)
        return len(self.family_grid(family)[0]) - before

    def family_grid(self, family: str | None) -> tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor]]:
        """Times (T,) of one family's grid (the shared grid plus its refinements) and the basis
        matrices on it: null-space part (T, m-6) and particular part (T, K) for orders 0..2."""
        if family is None or family not in self.refined:
            return self.grid, self.basis_n, self.basis_part
        if family not in self._family_grids:
            t = torch.unique(torch.cat([self.grid, self.refined[family]]))
            self._family_grids[family] = (t, [self.spline.basis(t, o) @ self.elim.null for o in range(3)],
                                          [self.spline.basis(t, o) @ self.elim.particular for o in range(3)])
        return self._family_grids[family]

    def grid_size(self) -> int:
        """Number of distinct times over every family's grid."""
        return len(torch.unique(torch.cat([self.grid, *self.refined.values()])))

    # ------------------------------------------------------------------ variables
    def unpack(self, x) -> tuple[torch.Tensor, torch.Tensor]:
        """Z (m-6, K) and t_h (scalar tensor) from x (n_x,)."""
        x = torch.as_tensor(x, dtype=DT)
        return x[: self.nz].reshape(self.elim.n_free, self.K), x[self.nz]

    def control_points(self, x) -> torch.Tensor:
        z, _ = self.unpack(x)
        return self.elim.control_points(z)

    def pack(self, p: torch.Tensor, t_h: float) -> np.ndarray:
        return np.r_[self.elim.coordinates(torch.as_tensor(p, dtype=DT)).reshape(-1).numpy(), t_h]

    # ------------------------------------------------------------------ objective (Eq. 9)
    def racket_normal_speed(self, p: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """n^T J(theta(t)) theta'(t) [m/s] at times t (T,)."""
        q = self.spline.evaluate(p, t.reshape(-1))
        qd = self.spline.evaluate(p, t.reshape(-1), 1)
        poses = self.km.link_poses(q, self.km.jacobian_frames([SWEET_SPOT_FRAME]))
        jac = self.km.jacobian(q, SWEET_SPOT_FRAME, poses=poses)
        n = poses[SWEET_SPOT_FRAME][:, :3, 2]
        return torch.einsum("bi,bij,bj->b", n, jac[:, :3], qd)

    def objective(self, x) -> tuple[float, np.ndarray]:
        """f(x) of Eq. 9 and its gradient."""
        xt = torch.tensor(np.asarray(x, float), dtype=DT, requires_grad=True)
        z, t_h = self.unpack(xt)
        p = self.elim.control_points(z)
        speed = self.racket_normal_speed(p, t_h.reshape(1))[0]
        jerk = torch.einsum("ik,ij,jk->", p, self.jerk_gram, p)
        f = -self.s.weight * speed + (1 - self.s.weight) * jerk
        (g,) = torch.autograd.grad(f, xt)
        return float(f.detach()), g.numpy()

    # ------------------------------------------------------------------ equality (Eq. 10, hit)
    def hit_pose(self, x) -> FamilyEval:
        """theta(t_h) - theta_h (K,) and its Jacobian."""
        z, t_h = self.unpack(x)
        p = self.elim.control_points(z)
        t = t_h.reshape(1)
        b0 = self.spline.basis(t, 0)[0]
        val = (b0 @ p - torch.as_tensor(self.key_poses[1], dtype=DT)).numpy()
        jac = np.zeros((self.K, self.n_x))
        bn = (b0 @ self.elim.null).numpy()  # (m-6,)
        for k in range(self.K):
            jac[k, k : self.nz : self.K] = bn
        jac[:, -1] = (self.spline.basis(t, 1)[0] @ p).numpy()
        return FamilyEval("hit_pose", val, jac, np.full(self.K, float(t_h)), list(self.km.dof_names))

    # ------------------------------------------------------------------ linear inequalities (Eq. 12)
    def _linear_constraints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str], list[str]]:
        """Rows A x + b >= 0 for joint position and velocity limits on the control / difference points."""
        km, K = self.km, self.K
        null = self.elim.null.numpy()
        part = self.elim.particular.numpy()
        d1 = self.spline.difference_matrix(1).numpy()
        rows, offs, fams, labels = [], [], [], []
        for k in range(6, K):
            j = k - 6
            name = km.joint_names[j]
            lo, hi, v = km.limits.lower[j], km.limits.upper[j], km.limits.velocity[j]
            for mat, ppart, bounds, fam in ((null, part[:, k], (lo, hi), "joint_position"), (d1 @ null, d1 @ part[:, k], (-v, v), "joint_velocity")):
                for i in range(mat.shape[0]):
                    row = np.zeros(self.n_x)
                    row[k : self.nz : K] = mat[i]
                    rows += [row, -row]
                    offs += [ppart[i] - bounds[0], bounds[1] - ppart[i]]
                    fams += [fam, fam]
                    labels += [f"{name}[{i}] lower", f"{name}[{i}] upper"]
        if not self.s.use_soles:
            # without Eq. 11 nothing ties the (unactuated) root to the ground: bound its velocity instead
            for k in range(6):
                v = ROOT_SPEED_WITHOUT_SOLES[0 if k < 3 else 1]
                mat = d1 @ null
                for i in range(mat.shape[0]):
                    row = np.zeros(self.n_x)
                    row[k : self.nz : K] = mat[i]
                    rows += [row, -row]
                    offs += [(d1 @ part[:, k])[i] + v, v - (d1 @ part[:, k])[i]]
                    fams += ["joint_velocity", "joint_velocity"]
                    labels += [f"{km.dof_names[k]}[{i}] lower", f"{km.dof_names[k]}[{i}] upper"]
        return np.array(rows), np.array(offs), fams, labels

    def linear(self, x) -> list[FamilyEval]:
        a, b, fams, labels = self._linear
        val = a @ np.asarray(x, float) + b
        out = []
        for fam in ("joint_position", "joint_velocity"):
            idx = [i for i, f in enumerate(fams) if f == fam]
            out.append(FamilyEval(fam, val[idx], a[idx], np.full(len(idx), np.nan), [labels[i] for i in idx]))
        return out

    # ------------------------------------------------------------------ per-sample families
    def grid_state(self, z: torch.Tensor, family: str | None = None) -> list[torch.Tensor]:
        """q, q', q'' on the grid of ``family`` (None: the shared grid), each (T, K)."""
        _, bn, bp = self.family_grid(family)
        return [bp[o] + bn[o] @ z for o in range(3)]

    def _per_sample(self, fn: Callable, z: torch.Tensor, orders: tuple[int, ...], family: str | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Values (T, r) and Jacobian (T, r, n_x) of a per-sample function of (q, q', q'') on a family's grid."""
        _, basis_n, _ = self.family_grid(family)
        states = [s.detach().requires_grad_(o in orders) for o, s in enumerate(self.grid_state(z, family))]
        out = fn(*states)  # (T, r)
        t, r = out.shape
        jac = torch.zeros(t, r, self.elim.n_free, self.K, dtype=DT)
        inputs = [states[o] for o in orders]
        for j in range(r):
            grads = torch.autograd.grad(out[:, j].sum(), inputs, retain_graph=j < r - 1)
            for o, g in zip(orders, grads):
                jac[:, j] += torch.einsum("tk,ti->tik", g, basis_n[o])
        full = torch.zeros(t, r, self.n_x, dtype=DT)
        full[:, :, : self.nz] = jac.reshape(t, r, -1)
        return out.detach(), full

    def _sole_residual(self, q, qd, qdd) -> torch.Tensor:
        poses = self.km.link_poses(q, [self.soles["left"].frame, self.soles["right"].frame])
        res = []
        for side in ("left", "right"):
            sp = self.soles[side]
            t = poses[sp.frame]
            res.append(t[:, :3, 3] - torch.as_tensor(sp.position, dtype=DT))
            res.append(rotation_log(t[:, :3, :3] @ torch.as_tensor(sp.rotation, dtype=DT).T))
        return torch.cat(res, 1)  # (T, 12)

    def _sole_residual_and_jacobian(self, z: torch.Tensor, family: str | None = "sole") -> tuple[torch.Tensor, torch.Tensor]:
        """Sole residuals (T, 12) and their exact Jacobian (T, 12, n_x) in closed form.

        Position rows: d p / d q = J_v. Rotation rows: phi = log(R R_t^T) has
        d phi = J_l^{-1}(phi) omega, with the inverse left Jacobian of SO(3)
        J_l^{-1}(phi) = I - [phi]x / 2 + (1/th^2 - (1 + cos th) / (2 th sin th)) [phi]x^2.
        """
        from swingopt.robots.rotations import skew

        _, basis_n, _ = self.family_grid(family)
        q = self.grid_state(z, family)[0].detach()
        poses = self.km.link_poses(q, self.km.jacobian_frames([self.soles["left"].frame, self.soles["right"].frame]))
        vals, jq = [], []
        for side in ("left", "right"):
            sp = self.soles[side]
            t = poses[sp.frame]
            jac = self.km.jacobian(q, sp.frame, poses=poses)  # (T, 6, K)
            phi = rotation_log(t[:, :3, :3] @ torch.as_tensor(sp.rotation, dtype=DT).T)
            th = phi.norm(dim=1)
            small = th < 1e-6
            ths = torch.where(small, torch.ones_like(th), th)
            coef = torch.where(small, torch.full_like(th, 1.0 / 12.0), 1 / ths**2 - (1 + torch.cos(ths)) / (2 * ths * torch.sin(ths)))
            k = skew(phi)
            jl_inv = torch.eye(3, dtype=DT) - 0.5 * k + coef[:, None, None] * (k @ k)
            vals += [t[:, :3, 3] - torch.as_tensor(sp.position, dtype=DT), phi]
            jq += [jac[:, :3], jl_inv @ jac[:, 3:]]
        val = torch.cat(vals, 1)  # (T, 12)
        gq = torch.cat(jq, 1)  # (T, 12, K)
        full = torch.zeros(val.shape[0], 12, self.n_x, dtype=DT)
        full[:, :, : self.nz] = torch.einsum("trk,ti->trik", gq, basis_n[0]).reshape(val.shape[0], 12, -1)
        return val, full

    def sole(self, z: torch.Tensor) -> FamilyEval:
        """Band constraints of Eq. 11: band - |residual| >= 0 per component and grid time."""
        axes = [f"{side} {kind} {a}" for side in ("left", "right") for kind in ("pos", "rot") for a in "xyz"]
        with torch.no_grad():
            val, jac = self._sole_residual_and_jacobian(z)
        band = torch.tensor(([self.s.sole_band_m] * 3 + [self.s.sole_band_rad] * 3) * 2, dtype=DT)
        values = torch.cat([band - val, band + val], 1)
        jacs = torch.cat([-jac, jac], 1)
        t = self.family_grid("sole")[0].numpy()
        labels = [f"{a} upper" for a in axes] + [f"{a} lower" for a in axes]
        return FamilyEval("sole", values.reshape(-1).numpy(), jacs.reshape(-1, self.n_x).numpy(),
                          np.repeat(t, values.shape[1]), labels * len(t))

    def zmp(self, z: torch.Tensor) -> FamilyEval:
        """Eq. 14: inward distance of the ZMP to every support-polygon edge minus epsilon_b, >= 0."""
        val, jac = self._per_sample(self.zmp_fn, z, (0, 1, 2), "zmp")
        dist = val @ self.edge_normals.T - self.edge_offsets - self.s.zmp_margin  # (T, E)
        djac = torch.einsum("ek,tkx->tex", self.edge_normals, jac)
        t = self.family_grid("zmp")[0].numpy()
        labels = [f"edge {e}" for e in range(dist.shape[1])]
        return FamilyEval("zmp", dist.reshape(-1).numpy(), djac.reshape(-1, self.n_x).numpy(), np.repeat(t, dist.shape[1]), labels * len(t))

    def collision(self, z: torch.Tensor) -> FamilyEval:
        """Eq. 13: pair distance minus epsilon_c, >= 0 (closed-form Jacobian when the distance function has one)."""
        times, basis_n, _ = self.family_grid("collision")
        if hasattr(self.capsule_fn, "distances_and_jacobian"):
            with torch.no_grad():
                val, gq = self.capsule_fn.distances_and_jacobian(self.grid_state(z, "collision")[0])
            t_, r_ = val.shape
            jac = torch.zeros(t_, r_, self.n_x, dtype=DT)
            jac[:, :, : self.nz] = torch.einsum("trk,ti->trik", gq, basis_n[0]).reshape(t_, r_, -1)
        else:
            val, jac = self._per_sample(lambda q, qd, qdd: self.capsule_fn(q), z, (0,), "collision")
        dist = val - self.s.collision_margin
        t = times.numpy()
        return FamilyEval("collision", dist.reshape(-1).numpy(), jac.reshape(-1, self.n_x).numpy(), np.repeat(t, dist.shape[1]), self.pair_names * len(t))

    def extra_rows(self, name: str) -> tuple[Callable, list[str]]:
        """The margin function and labels of a family beyond the paper, restricted to its active rows.

        The exchange loop of the offline stage starts the wide families (joint torques: one
        row per joint and time, each a backward pass) with the rows that matter and adds
        the rows that the dense-grid check finds violated (:attr:`active_rows`)."""
        fn, labels = self.extra_families[name]
        rows = self.active_rows.get(name)
        if rows is None:
            return fn, list(labels)
        idx = torch.as_tensor(np.asarray(rows, int))
        return (lambda q, qd, qdd: fn(q, qd, qdd)[:, idx]), [labels[i] for i in rows]

    def extra(self, z: torch.Tensor, name: str) -> FamilyEval:
        """One of the families beyond the paper: margins (T, r) >= 0 at every grid time (its active rows)."""
        fn, labels = self.extra_rows(name)
        val, jac = self._per_sample(fn, z, (0, 1, 2), name)
        t = self.family_grid(name)[0].numpy()
        return FamilyEval(name, val.reshape(-1).numpy(), jac.reshape(-1, self.n_x).numpy(), np.repeat(t, val.shape[1]), list(labels) * len(t))

    def _pair_dofs(self) -> list[np.ndarray]:
        """Per collision pair, the DoFs its distance can depend on: the root and the joints on both links' chains."""
        if getattr(self, "_pair_dof_cache", None) is None:
            q = torch.as_tensor(self.key_poses[1:2], dtype=DT)
            out = []
            for a, b in getattr(self.capsule_fn, "pairs", []):
                poses = self.km.link_poses(q, self.km.jacobian_frames([a, b]))
                cols = set(range(6))
                for link in (a, b):
                    jac = self.km.jacobian(q, link, poses=poses)[0].numpy()
                    cols |= set(np.flatnonzero(np.abs(jac).sum(0) > 0).tolist())
                out.append(np.array(sorted(cols)))
            self._pair_dof_cache = out
        return self._pair_dof_cache

    def structural_pattern(self, fams: list[FamilyEval]) -> np.ndarray:
        """(n_rows, n_x) structural non-zeros of the nonlinear families in ``fams`` (linear ones skipped), as far
        as they are not seen in sampled Jacobians: a collision row can depend on every coefficient of its pair's
        DoFs whose basis function is non-zero at its time, even where the distance is capped (a zero row)."""
        blocks = []
        for fam in fams:
            if fam.name in ("joint_position", "joint_velocity"):
                continue
            mask = np.zeros((len(fam.values), self.n_x), bool)
            if fam.name == "collision" and self.capsule_fn is not None:
                times, basis_n, _ = self.family_grid("collision")
                dofs = self._pair_dofs()
                n_pairs = len(dofs)
                for r in range(len(fam.values)):
                    k, j = divmod(r, n_pairs)
                    coeffs = np.flatnonzero(np.abs(basis_n[0][k].numpy()) > 0)
                    mask[r, (coeffs[:, None] * self.K + dofs[j][None, :]).reshape(-1)] = True
            blocks.append(mask)
        return np.concatenate(blocks, 0) if blocks else np.zeros((0, self.n_x), bool)

    def inequalities(self, x) -> list[FamilyEval]:
        """Every inequality family at x."""
        z, _ = self.unpack(x)
        fams = self.linear(x) + ([self.sole(z)] if self.s.use_soles else [])
        if self.s.use_zmp and self.zmp_fn is not None:
            fams.append(self.zmp(z))
        if self.s.use_collision and self.capsule_fn is not None:
            fams.append(self.collision(z))
        fams += [self.extra(z, name) for name in self.extra_families if len(self.extra_rows(name)[1])]
        return fams

    def sole_residuals(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Raw sole residuals (T * 12,) and their Jacobian (T * 12, n_x) at x (for restoration)."""
        z, _ = self.unpack(x)
        with torch.no_grad():
            val, jac = self._sole_residual_and_jacobian(z, None)
        return val.reshape(-1).numpy(), jac.reshape(-1, self.n_x).numpy()

    def leg_columns(self) -> np.ndarray:
        """Indices in x of the root and leg DoF coefficients."""
        names = self.km.dof_names
        dofs = [k for k, n in enumerate(names) if k < 6 or n.startswith(("RLEG", "LLEG"))]
        return np.array(sorted(j * self.K + k for j in range(self.elim.n_free) for k in dofs))

    def restore_soles(self, x, iterations: int = 8) -> np.ndarray:
        """Gauss-Newton on the sole residuals over the root and leg coefficients, keeping theta(t_h) = theta_h.

        Brings a warm start close to Eq. 11 so that SLSQP's first linearisation is compatible.
        """
        x = np.array(x, float)
        cols = self.leg_columns()
        for _ in range(iterations):
            r, jac = self.sole_residuals(x)
            hit = self.hit_pose(x)
            a = np.vstack([jac[:, cols], 1e3 * hit.jac[:, cols]])
            b = -np.r_[r, 1e3 * hit.values]
            step, *_ = np.linalg.lstsq(a, b, rcond=None)
            x[cols] += step
            if np.max(np.abs(r)) < 1e-6:
                break
        return x

    def inequality_values(self, x) -> np.ndarray:
        """Values of :meth:`inequalities` (same order) without any derivative (for finite-difference baselines)."""
        z, _ = self.unpack(x)
        a, b, fams, _ = self._linear
        lin = a @ np.asarray(x, float) + b
        out = [lin[[i for i, f in enumerate(fams) if f == name]] for name in ("joint_position", "joint_velocity")]
        with torch.no_grad():
            if self.s.use_soles:
                r = self._sole_residual(*self.grid_state(z, "sole"))
                band = torch.tensor(([self.s.sole_band_m] * 3 + [self.s.sole_band_rad] * 3) * 2, dtype=DT)
                out.append(torch.cat([band - r, band + r], 1).reshape(-1).numpy())
            if self.s.use_zmp and self.zmp_fn is not None:
                p = self.zmp_fn(*self.grid_state(z, "zmp"))
                out.append((p @ self.edge_normals.T - self.edge_offsets - self.s.zmp_margin).reshape(-1).numpy())
            if self.s.use_collision and self.capsule_fn is not None:
                out.append((self.capsule_fn(self.grid_state(z, "collision")[0]) - self.s.collision_margin).reshape(-1).numpy())
            for name in self.extra_families:
                fn, labels = self.extra_rows(name)
                if labels:
                    out.append(fn(*self.grid_state(z, name)).reshape(-1).numpy())
        return np.concatenate(out)

    def objective_value(self, x) -> float:
        """f(x) of Eq. 9 without its gradient."""
        with torch.no_grad():
            z, t_h = self.unpack(x)
            p = self.elim.control_points(z)
            speed = self.racket_normal_speed(p, t_h.reshape(1))[0]
            jerk = torch.einsum("ik,ij,jk->", p, self.jerk_gram, p)
            return float(-self.s.weight * speed + (1 - self.s.weight) * jerk)

    # ------------------------------------------------------------------ warm start
    def warm_start(self, t_h: float) -> np.ndarray:
        """Minimum-jerk B-spline through the three key poses (hit at ``t_h``), as x."""
        null, part = self.elim.null, self.elim.particular
        g = null.T @ self.jerk_gram @ null  # (m-6, m-6)
        b = self.spline.basis(torch.tensor([t_h], dtype=DT), 0)[0] @ null  # (m-6,)
        kkt = torch.zeros(self.elim.n_free + 1, self.elim.n_free + 1, dtype=DT)
        kkt[:-1, :-1] = 2 * g
        kkt[:-1, -1] = b
        kkt[-1, :-1] = b
        z = torch.zeros(self.elim.n_free, self.K, dtype=DT)
        b0p = self.spline.basis(torch.tensor([t_h], dtype=DT), 0)[0] @ part  # (K,)
        for k in range(self.K):
            rhs = torch.zeros(self.elim.n_free + 1, dtype=DT)
            rhs[:-1] = -2 * (null.T @ self.jerk_gram @ part[:, k])
            rhs[-1] = self.key_poses[1, k] - b0p[k]
            z[:, k] = torch.linalg.solve(kkt, rhs)[:-1]
        return np.r_[z.reshape(-1).numpy(), t_h]
