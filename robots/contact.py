"""Contact wrenches, friction / yaw-moment margins and joint torques of a double-support swing.

The paper leaves torque limits, sole friction and yaw-moment compensation for future
work; this module gives them as smooth constraint functions of the swing state
``(q, qd, qdd)``. Everything is batched over T samples (torch float64, no Python loop
over time) and differentiable by autograd, so the functions can be NLP constraints
whose Jacobians come from backward passes. Conventions are those of
:mod:`swingopt.robots.dynamics`: world axes, gravity ``(0, 0, -gravity)``.

Chain of quantities::

    ground_wrench      f = dP/dt - M g,  n = dL/dt - c_M x M g      (about the world origin)
    foot_split         share a of the left foot from the ZMP (Kajita-style ratio, smooth clamp)
    foot_wrenches      left: a (f, n - c_L x f),  right: (1 - a) (f, n - c_R x f)  (about each sole centre)
    friction_margin    mu f_z - |f_xy|                       >= 0 : inside the friction cone
    yaw_margin         mu f_z rho - |n_z|                    >= 0 : the sole does not spin
    joint_torques      backward Newton-Euler pass with the foot wrenches as external loads
    torque_margin      fraction * effort - |tau|             >= 0 : within the torque limits

Typical use with the fixed soles ``soles`` (:class:`~swingopt.robots.support.SolePose`)::

    lm = tree.link_motion(q, qd, qdd)  # one forward pass, shared
    feet = foot_wrenches(tree, q, qd, qdd, soles, motion=lm)
    tau = joint_torques(tree, q, qd, qdd, feet, {s: p.frame for s, p in soles.items()},
                        centers={s: p.position for s, p in soles.items()}, motion=lm)
    rho = sole_torsion_radius(desc.soles["left"].x_range, desc.soles["left"].y_range)
    g = torch.cat([friction_margin(feet["left"][0], 0.5), yaw_margin(*feet["left"], 0.5, rho),
                   torque_margin(tau, model.limits.effort, 0.9).flatten()])

Smooth absolute values and norms (``sqrt(x^2 + eps^2)``) keep every margin twice
differentiable, also at zero velocity / zero tangential force, where ``|x|`` has no
derivative (autograd would return NaN for ``sqrt(0)``); they are conservative by at
most ``eps``.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping

import numpy as np
import torch
from torch import Tensor

from swingopt.robots.dynamics import STANDARD_GRAVITY, LinkMotion, RigidBodyTree
from swingopt.robots.model import DTYPE
from swingopt.robots.support import SolePose

SIDES = ("left", "right")
DEFAULT_SHARPNESS = 50.0
"""Default sharpness k of the smooth clamp of :func:`foot_split` (per segment length)."""


# ---------------------------------------------------------------------- helpers
def _gravity(gravity: float) -> Tensor:
    return torch.tensor([0.0, 0.0, -gravity], dtype=DTYPE)


def _smooth_abs(x: Tensor, eps: float) -> Tensor:
    """sqrt(x^2 + eps^2): >= |x|, smooth, derivative 0 at x = 0 (not NaN)."""
    return torch.sqrt(x * x + eps * eps)


def smooth_clamp01(s: Tensor, sharpness: float = DEFAULT_SHARPNESS) -> Tensor:
    """Smooth clamp of ``s`` to [0, 1], built from softplus.

    c(s) = [softplus(k s) - softplus(k (s - 1))] / k with softplus(x) = log(1 + e^x)
    (evaluated as ``logaddexp(0, x)``, stable for any x). It is the integral of the
    logistic sigmoid over [s - 1, s], hence strictly inside (0, 1), increasing, C-infinity,
    and symmetric: c(1 - s) = 1 - c(s) (so the two feet's shares add up to exactly 1).
    It tends to 0 for s << 0 and to 1 for s >> 1; the largest deviation from the hard
    clamp is log(2) / k, at s = 0 and s = 1 (0.014 for the default k = 50), and inside
    [0, 1] it is below (e^{-k s} + e^{-k (1 - s)}) / k.

    Args:
        s: values of any shape (dimensionless).
        sharpness: k > 0; larger is closer to the hard clamp (and stiffer).

    Returns:
        Tensor of the shape of ``s``, in (0, 1) (in floating point [0, 1]: 1 - 1e-67 rounds to 1).
    """
    k = float(sharpness)
    zero = torch.zeros_like(s)

    def lower_half(x: Tensor) -> Tensor:  # accurate where c(x) <= 1/2 (no cancellation against 1)
        return (torch.logaddexp(zero, k * x) - torch.logaddexp(zero, k * (x - 1.0))) / k

    # evaluate the upper half as 1 - c(1 - s): monotone in floating point up to 1, symmetric
    return torch.where(s <= 0.5, lower_half(s), 1.0 - lower_half(1.0 - s))


_SUBTREE_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _tree_tables(tree: RigidBodyTree) -> dict:
    """Constant tables of ``tree`` for the backward pass (cached per tree).

    ``subtree``: (L, L) with subtree[i, k] = 1 if link k is in the subtree rooted at
    link i (i included); ``joint_links``: (n_joints,) link moved by each joint, in
    model joint order; ``joint_parents``: their parent links.
    """
    tables = _SUBTREE_CACHE.get(tree)
    if tables is None:
        n = tree.n_links
        sub = np.zeros((n, n))
        for k in range(n):  # walk from each link up to the root
            i = k
            while i >= 0:
                sub[i, k] = 1.0
                i = tree.parent[i]
        by_dof = sorted((d, i) for i, d in enumerate(tree.dof) if d >= 0)
        joint_links = [i for _, i in by_dof]
        tables = {
            "subtree": torch.tensor(sub, dtype=DTYPE),
            "joint_links": torch.tensor(joint_links, dtype=torch.long),
            "joint_parents": torch.tensor([tree.parent[i] for i in joint_links], dtype=torch.long),
            "index": {name: i for i, name in enumerate(tree.link_names)},
        }
        _SUBTREE_CACHE[tree] = tables
    return tables


def _wrench_from_motion(tree: RigidBodyTree, lm: LinkMotion, gravity: float) -> tuple[Tensor, Tensor]:
    """Total ground wrench (f, n about the origin), each (T, 3), from a :class:`LinkMotion`."""
    dp, dl = tree.momentum_rates(None, None, None, motion=lm)
    mc = (tree.mass.unsqueeze(-1) * lm.com).sum(1)  # M c_M; massless links contribute 0
    g = _gravity(gravity)
    return dp - tree.total_mass * g, dl - torch.linalg.cross(mc, g.expand_as(mc), dim=-1)


# ---------------------------------------------------------------------- total wrench
def ground_wrench(
    tree: RigidBodyTree, q, qd, qdd, gravity: float = STANDARD_GRAVITY, motion: LinkMotion | None = None
) -> tuple[Tensor, Tensor]:
    """Total ground-reaction wrench the motion needs (Newton-Euler of the whole robot).

    f + M g = dP/dt and n + c_M x M g = dL/dt, with P, L the total linear momentum and
    the angular momentum about the world origin (as in :func:`~swingopt.robots.dynamics.zmp`)::

        f = dP/dt - M g,        n = dL/dt - c_M x M g

    Args:
        tree: the robot's :class:`RigidBodyTree`.
        q: (T, n_dof) configurations [m, rad].
        qd: (T, n_dof) their time derivatives.
        qdd: (T, n_dof) second time derivatives.
        gravity: magnitude of gravity [m/s^2].
        motion: the :meth:`RigidBodyTree.link_motion` of these samples, to reuse.

    Returns:
        f (T, 3) [N] and n (T, 3) [N m], moment about the world origin, world axes.
    """
    return _wrench_from_motion(tree, motion if motion is not None else tree.link_motion(q, qd, qdd), gravity)


def zmp_of_wrench(f: Tensor, n: Tensor, floor_z: float = 0.0) -> Tensor:
    """ZMP (T, 2) [m] on the plane z = floor_z of a ground wrench (f, n about the origin), each (T, 3).

    p_x = (z0 f_x - n_y) / f_z,  p_y = (z0 f_y + n_x) / f_z (derivation in
    :func:`swingopt.robots.dynamics.zmp`); undefined for f_z <= 0.
    """
    px = (floor_z * f[:, 0] - n[:, 1]) / f[:, 2]
    py = (floor_z * f[:, 1] + n[:, 0]) / f[:, 2]
    return torch.stack([px, py], -1)


# ---------------------------------------------------------------------- distribution
def foot_split(zmp_xy, left_center_xy, right_center_xy, sharpness: float = DEFAULT_SHARPNESS) -> Tensor:
    """Share of the left foot in the ground wrench, Kajita-style, in (0, 1).

    The ZMP p is projected on the line through the sole centres r (right) and l (left)::

        s = (p - r) . (l - r) / |l - r|^2         (0 at the right centre, 1 at the left one)

    and clamped to [0, 1] with the smooth softplus clamp :func:`smooth_clamp01`
    (c(s) = [softplus(k s) - softplus(k (s - 1))] / k, k = ``sharpness``): the ZMP over
    the left sole centre or beyond puts (nearly, up to log(2)/k) all the weight on the
    left foot, the ZMP midway splits it 50/50, and the ratio is C-infinity in the ZMP
    (an NLP needs a differentiable split; the hard clamp has kinks at 0 and 1). The
    right foot's share is 1 - ratio, exactly. Only the component along the segment
    counts; a ZMP off the segment is treated as its projection.

    Args:
        zmp_xy: (T, 2) ZMP [m].
        left_center_xy: (2,) or (T, 2) left sole centre [m].
        right_center_xy: (2,) or (T, 2) right sole centre [m].
        sharpness: k of the smooth clamp (dimensionless, per segment length).

    Returns:
        (T,) share of the left foot, in (0, 1) (floating point: [0, 1]).
    """
    p = torch.as_tensor(zmp_xy, dtype=DTYPE)
    left = torch.as_tensor(left_center_xy, dtype=DTYPE)[..., :2]
    right = torch.as_tensor(right_center_xy, dtype=DTYPE)[..., :2]
    d = left - right
    s = ((p - right) * d).sum(-1) / (d * d).sum(-1)
    return smooth_clamp01(s, sharpness)


def _center(pose) -> Tensor:
    """A sole centre (3,) or (T, 3) [m] as a float64 tensor, from a :class:`SolePose` or a point."""
    return torch.as_tensor(pose.position if isinstance(pose, SolePose) else pose, dtype=DTYPE)


def foot_wrenches(
    tree: RigidBodyTree,
    q,
    qd,
    qdd,
    soles: Mapping[str, SolePose],
    ratio: Tensor | float | None = None,
    sharpness: float = DEFAULT_SHARPNESS,
    gravity: float = STANDARD_GRAVITY,
    motion: LinkMotion | None = None,
) -> dict[str, tuple[Tensor, Tensor]]:
    """Per-foot contact wrenches of double support: the total ground wrench split between the soles.

    The ZMP p of the total wrench (f, n) is taken on the plane of the soles
    (z0 = mean of the two sole-centre heights) and the left share a = :func:`foot_split`
    of it (or ``ratio``), a_L = a, a_R = 1 - a. The forces are split by the shares,
    f_i = a_i f, with each foot's centre of pressure at its sole centre c_i; the part of
    the moment that these forces do not produce, the residual about the origin
    n_res = n - (a_L c_L + a_R c_R) x f, is split by the same shares::

        f_i = a_i f,        n_i = a_i n_res        (moment about c_i)

    The sum is exact: f_L + f_R = f and n_L + c_L x f_L + n_R + c_R x f_R = n. With the
    ZMP on the segment between the sole centres and a vertical force, n_res has no roll
    or pitch part (the two soles' vertical forces carry the whole tilting moment, as two
    flat feet do): the ankle roll / pitch moments are then only what the ZMP's offset
    from the segment and the horizontal forces need, and the yaw moment n_res,z is shared
    by the shares (no horizontal force couple between the feet is assumed, which is
    conservative for the yaw limit). The split of a double support is statically
    indeterminate; this is a modelling choice, documented in docs/offline.md.

    Args:
        tree: the robot's :class:`RigidBodyTree`.
        q: (T, n_dof) configurations; qd, qdd: (T, n_dof) their derivatives.
        soles: ``{"left": SolePose, "right": SolePose}``, the fixed sole poses (their
            positions are the sole centres).
        ratio: left share to use instead of :func:`foot_split` (float or (T,) tensor),
            e.g. 1.0 for all the weight on the left foot.
        sharpness: smooth-clamp sharpness of :func:`foot_split`.
        gravity: magnitude of gravity [m/s^2].
        motion: the :meth:`RigidBodyTree.link_motion` of these samples, to reuse.

    Returns:
        ``{"left": (f_L, n_L), "right": (f_R, n_R)}``: force (T, 3) [N] and moment
        about that sole centre (T, 3) [N m], world axes, applied by the floor on the foot.
    """
    f, n = ground_wrench(tree, q, qd, qdd, gravity, motion)
    centers = {side: _center(soles[side]) for side in SIDES}
    if ratio is None:
        z0 = float(0.5 * (centers["left"][2] + centers["right"][2]))
        a = foot_split(zmp_of_wrench(f, n, z0), centers["left"][:2], centers["right"][:2], sharpness)
    else:
        a = torch.as_tensor(ratio, dtype=DTYPE).expand(f.shape[0])
    a_l = a.unsqueeze(-1)
    c_bar = a_l * centers["left"].expand_as(f) + (1.0 - a_l) * centers["right"].expand_as(f)  # (T, 3)
    n_res = n - torch.linalg.cross(c_bar, f, dim=-1)
    return {"left": (a_l * f, a_l * n_res), "right": ((1.0 - a_l) * f, (1.0 - a_l) * n_res)}


# ---------------------------------------------------------------------- margins
def friction_margin(f: Tensor, mu: float, eps: float = 1e-3) -> Tensor:
    """Coulomb friction-cone margin of a contact force: mu f_z - |f_xy| (smooth norm).

    |f_xy| is taken as sqrt(f_x^2 + f_y^2 + eps^2) (>= |f_xy|, so the margin is
    conservative by at most ``eps``; smooth, with a finite gradient at f_xy = 0).
    Margin >= 0: the force is inside the cone of half-angle atan(mu) (and f_z > 0).

    Args:
        f: (T, 3) contact force, world axes (floor horizontal) [N].
        mu: static friction coefficient.
        eps: smoothing of the tangential norm [N].

    Returns:
        (T,) margin [N].
    """
    return mu * f[:, 2] - torch.sqrt(f[:, 0] ** 2 + f[:, 1] ** 2 + eps * eps)


def sole_torsion_radius(x_range, y_range, center=None) -> float:
    """Effective radius [m] of a rectangular sole for torsional (yaw) friction.

    With a uniform pressure f_z / A over the sole, the largest friction moment about a
    vertical axis through ``center`` is mu f_z rho with rho the mean distance of the
    sole's points from that axis, rho = (1/A) int_A |x - center| dA. Closed form: the
    rectangle is cut at ``center`` into (up to) four rectangles with a corner there;
    for one of sides a, b (d = sqrt(a^2 + b^2))::

        int_0^a int_0^b sqrt(x^2 + y^2) dy dx = [2 a b d + a^3 ln((b + d) / a) + b^3 ln((a + d) / b)] / 6

    (a square of side 2a about its centre: rho = a (sqrt 2 + ln(1 + sqrt 2)) / 3 = 0.765 a).

    Args:
        x_range: (min, max) of the rectangle along the sole x [m].
        y_range: (min, max) along y [m].
        center: (2,) point of the yaw axis in the sole frame [m]; default the
            rectangle's centre (the point of least mean distance for a rectangle).

    Returns:
        rho [m].
    """
    (x0, x1), (y0, y1) = (float(v) for v in x_range), (float(v) for v in y_range)
    cx, cy = ((x0 + x1) / 2, (y0 + y1) / 2) if center is None else (float(center[0]), float(center[1]))

    def corner(a: float, b: float) -> float:
        a, b = abs(a), abs(b)
        if a == 0.0 or b == 0.0:
            return 0.0
        d = math.hypot(a, b)
        return (2 * a * b * d + a**3 * math.log((b + d) / a) + b**3 * math.log((a + d) / b)) / 6

    def signed(a: float, b: float) -> float:  # int over [0, a] x [0, b] with signed extents
        return math.copysign(1.0, a) * math.copysign(1.0, b) * corner(a, b)

    # int over [x0, x1] x [y0, y1] = sum of signed corner rectangles at the centre
    total = signed(x1 - cx, y1 - cy) - signed(x0 - cx, y1 - cy) - signed(x1 - cx, y0 - cy) + signed(x0 - cx, y0 - cy)
    return total / ((x1 - x0) * (y1 - y0))


def yaw_margin(f: Tensor, n_about_center: Tensor, mu: float, radius: float, eps: float = 1e-4) -> Tensor:
    """Torsional-friction margin of a sole: mu f_z rho - |n_z| (smooth abs).

    The floor can resist a yaw moment up to mu f_z rho, rho an effective radius of the
    sole (default choice: :func:`sole_torsion_radius` of the sole rectangle, the mean
    distance of its points from its centre, exact for uniform pressure and pure spin).
    n_z is taken about the vertical through the sole centre the moment is given about
    (for :func:`foot_wrenches` the sole-frame origin; JAXON's rectangle centre lies
    1.5 cm ahead of and 1 cm inboard of it, and rho about the frame origin,
    ``sole_torsion_radius(..., center=(0, 0))``, is 0.0732 m against 0.0716 m about the
    rectangle centre); |n_z| is smoothed as sqrt(n_z^2 + eps^2). Margin >= 0: the foot
    does not spin about the vertical (for a pure spin under uniform pressure; combined
    sliding and spinning lowers both limits, which this per-component margin ignores).

    Args:
        f: (T, 3) contact force [N].
        n_about_center: (T, 3) contact moment about the sole centre [N m].
        mu: friction coefficient.
        radius: effective torsion radius rho [m].
        eps: smoothing of |n_z| [N m].

    Returns:
        (T,) margin [N m].
    """
    return mu * f[:, 2] * radius - _smooth_abs(n_about_center[:, 2], eps)


def torque_margin(tau: Tensor, effort, fraction: float, eps: float = 1e-3) -> Tensor:
    """Joint-torque margin: fraction * effort - |tau| (smooth abs sqrt(tau^2 + eps^2)).

    Args:
        tau: (T, n_joints) joint torques [N m] (:func:`joint_torques`).
        effort: (n_joints,) peak torques [N m] (``model.limits.effort``).
        fraction: usable share of the peak torque (e.g. 0.8).
        eps: smoothing of |tau| [N m].

    Returns:
        (T, n_joints) margin [N m], >= 0 within the limits.
    """
    limit = fraction * torch.as_tensor(np.asarray(effort, dtype=float), dtype=DTYPE)
    return limit - _smooth_abs(tau, eps)


# ---------------------------------------------------------------------- joint torques
def joint_torques(
    tree: RigidBodyTree,
    q,
    qd,
    qdd,
    foot: Mapping[str, tuple[Tensor, Tensor]],
    foot_links: Mapping[str, str],
    centers: Mapping[str, object] | None = None,
    gravity: float = STANDARD_GRAVITY,
    return_root_residual: bool = False,
    motion: LinkMotion | None = None,
) -> Tensor | tuple[Tensor, Tensor]:
    """Joint torques by the backward Newton-Euler pass, with contact wrenches on the feet.

    Forward pass: :meth:`RigidBodyTree.link_motion`. For every link i the wrench it
    needs (world axes, moment about the world origin)::

        F_i = m_i (a_ci - g),     N_i = c_i x F_i + I_i omega_dot_i + omega_i x I_i omega_i

    minus the external contact wrench on the foot links (force f_s, moment n_s about
    the point c_s: F -= f_s, N -= n_s + c_s x f_s). Summed over the subtree of each link
    (leaves to root, as one constant (L, L) subtree matrix, no loop over time) this is
    the wrench (F_sub, N_sub) the parent applies to the subtree through the joint; the
    torque of joint j, with world axis z_j and origin o_j::

        tau_j = z_j . (N_sub,j - o_j x F_sub,j)

    (the torque the actuator applies on its child link, the convention of PyBullet's
    ``calculateInverseDynamics``). Whatever the feet do not carry remains at the root:
    the root residual (F_sub, N_sub) of the root link, zero when the foot wrenches sum
    to :func:`ground_wrench` (e.g. from :func:`foot_wrenches` with ``centers`` their
    sole centres).

    Args:
        tree: the robot's :class:`RigidBodyTree`.
        q: (T, n_dof) configurations [m, rad]; qd, qdd: (T, n_dof) their derivatives.
        foot: ``{side: (force (T, 3) [N], moment (T, 3) [N m])}``, the floor's wrench on
            that foot, moment about ``centers[side]`` (e.g. :func:`foot_wrenches`).
        foot_links: ``{side: link name}``, the link each wrench acts on: the sole frame
            (e.g. ``LLEG_END_COORDS``; rigidly fixed to its parent foot link, so this is
            the same as loading the parent) or the foot link itself.
        centers: ``{side: point}`` (3,) or (T, 3) [m], or a :class:`SolePose`, about which
            ``foot`` moments are given; default the origin of the ``foot_links`` link at
            ``q`` (the sole centre when that link is the sole frame).
        gravity: magnitude of gravity [m/s^2].
        return_root_residual: also return the root residual.
        motion: the :meth:`RigidBodyTree.link_motion` of these samples, to reuse (e.g. the
            one :func:`foot_wrenches` was given).

    Returns:
        (T, n_joints) joint torques [N m] in model joint order; with
        ``return_root_residual`` also the (T, 6) root residual [force [N]; moment about
        the world origin [N m]], world axes.
    """
    tables = _tree_tables(tree)
    lm = motion if motion is not None else tree.link_motion(q, qd, qdd)
    force, moment, origin = _link_wrenches(tree, lm, gravity)
    sel, ext_f, ext_n = _foot_loads(foot, foot_links, centers, origin, tables["index"], tree.n_links)
    if sel is not None:
        force = force - torch.einsum("sl,tsc->tlc", sel, ext_f)
        moment = moment - torch.einsum("sl,tsc->tlc", sel, ext_n)

    sub = tables["subtree"]
    f_sub = torch.einsum("ik,tkc->tic", sub, force)
    n_sub = torch.einsum("ik,tkc->tic", sub, moment)
    jl, jp = tables["joint_links"], tables["joint_parents"]
    axis = torch.einsum("tjab,jb->tja", lm.rotation[:, jp], tree._axis_parent[jl])  # world joint axes
    o = origin[:, jl]
    n_joint = n_sub[:, jl] - torch.linalg.cross(o, f_sub[:, jl], dim=-1)
    tau = (axis * n_joint).sum(-1)
    if return_root_residual:
        return tau, torch.cat([f_sub[:, 0], n_sub[:, 0]], -1)
    return tau


def _link_wrenches(tree: RigidBodyTree, lm: LinkMotion, gravity: float) -> tuple[Tensor, Tensor, Tensor]:
    """The wrench each link needs for its motion, and the link frame origins (step of :func:`joint_torques`).

    Returns:
        force F_i = m_i (a_ci - g) (T, L, 3) [N]; moment N_i = c_i x F_i + I_i omega_dot_i + omega_i x I_i omega_i
        about the world origin (T, L, 3) [N m]; the link frame origins (T, L, 3) [m]; world axes.
    """
    m = tree.mass.unsqueeze(-1)
    g = _gravity(gravity)
    force = m * (lm.com_acc - g)  # (T, L, 3)
    inertia_w = torch.einsum("tlij,ljk,tlmk->tlim", lm.rotation, tree.inertia_local, lm.rotation)
    iw = torch.einsum("tlij,tlj->tli", inertia_w, lm.omega)
    moment = (torch.linalg.cross(lm.com, force, dim=-1) + torch.einsum("tlij,tlj->tli", inertia_w, lm.omega_dot)
              + torch.linalg.cross(lm.omega, iw, dim=-1))
    origin = lm.com - torch.einsum("tlij,lj->tli", lm.rotation, tree.com_local)  # link frame origins (T, L, 3)
    return force, moment, origin


def _foot_loads(
    foot: Mapping[str, tuple[Tensor, Tensor]],
    foot_links: Mapping[str, str],
    centers: Mapping[str, object] | None,
    origin: Tensor,
    index: Mapping[str, int],
    n_links: int,
) -> tuple[Tensor | None, Tensor, Tensor]:
    """The floor's wrenches on the feet as loads on links (step of :func:`joint_torques`).

    Args:
        foot, foot_links, centers: as in :func:`joint_torques`.
        origin: (T, L, 3) link frame origins [m]; index: link name -> link index; n_links: L.

    Returns:
        ``(sel, f, n)``: the (S, L) one-hot link of each of the S feet (None when there are none), their forces
        (T, S, 3) [N] and moments about the world origin n_s + c_s x f_s (T, S, 3) [N m].
    """
    ext_f, ext_n, onehot = [], [], []
    for side, (fs, ns) in foot.items():
        if side not in foot_links or foot_links[side] not in index:
            raise KeyError(f"foot {side!r}: foot_links must name one of the tree's links, got {foot_links.get(side)!r}")
        k = index[foot_links[side]]
        fs = torch.as_tensor(fs, dtype=DTYPE)
        ns = torch.as_tensor(ns, dtype=DTYPE)
        c = _center(centers[side]).expand_as(fs) if centers is not None and side in centers else origin[:, k]
        ext_f.append(fs)
        ext_n.append(ns + torch.linalg.cross(c, fs, dim=-1))
        e = torch.zeros(n_links, dtype=DTYPE)
        e[k] = 1.0
        onehot.append(e)
    if not ext_f:
        empty = origin.new_zeros((origin.shape[0], 0, 3))
        return None, empty, empty
    return torch.stack(onehot, 0), torch.stack(ext_f, 1), torch.stack(ext_n, 1)
