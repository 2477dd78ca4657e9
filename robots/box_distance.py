"""Self-collision distances of Eq. 13 between the links' URDF collision boxes, from PyBullet.

The validator (stages/validate/) collides the URDF collision boxes themselves. The
capsule model of :mod:`swingopt.robots.collision` sits *inside* each link's main box, so
a plan that keeps the capsules epsilon_c apart can still make the boxes touch (the box
corners stick out of the capsules by up to ~8 cm on CHEST_LINK2). This module measures
the geometry PyBullet uses: the signed distance between all collision boxes of the two
links of a pair (negative when they penetrate), from ``getClosestPoints`` on a private
DIRECT client with the robot loaded once.

The distance of two convex shapes is stationary in the closest points, so its
Jacobian follows in closed form:

    d d / d q = n^T (J_{p_A} - J_{p_B}),   J_p = J_v - [p - o]x J_omega,

with n the unit contact normal from B to A (PyBullet's ``contactNormalOnB``), p_A, p_B
the closest points (fixed in their links for the differentiation) and o the link origin.
For a link with several boxes the pair distance is the minimum over the box pairs (a
non-smooth min where two boxes are equally close, like any distance of non-convex sets),
or with ``softness_m`` = s > 0 the smooth lower bound d = -s log sum_i exp(-d_i / s), whose
Jacobian is the softmax-weighted sum of the box pairs' closed-form Jacobians. It lies below
the minimum by at most s log(number of box pairs), and by s log 2 where two are equally close.
"""

from __future__ import annotations

import contextlib
import os
import tempfile

import numpy as np
import pybullet as p
import torch
from scipy.spatial.transform import Rotation

from swingopt.robots.model import RobotModel
from swingopt.robots.rotations import skew

DT = torch.float64
_MOVABLE = (0, 1)  # pybullet.JOINT_REVOLUTE, pybullet.JOINT_PRISMATIC


class BoxPairDistances:
    """Box-box signed distances d(L_i, L_j) for the configured pairs, batched over configurations.

    Same interface as :class:`swingopt.robots.collision.PairDistances`. The PyBullet
    client is opened on first use, belongs to this object only (no module-level state:
    joblib workers are reused) and is closed by :meth:`close` or on garbage collection.

    Args:
        model: kinematics (q = [root xyz (3) [m], root rpy (3) [rad], joints (n_joints) [rad]]).
        urdf: the URDF text (the assembled swing model's, racket included).
        pairs: link-name pairs (A, B).
        query_distance_m: PyBullet's search distance [m]; a pair farther apart than this
            reports exactly this value (and a zero Jacobian row).
        softness_m: s of the soft minimum over a pair's box pairs [m] (0: the exact minimum).
    """

    def __init__(self, model: RobotModel, urdf: str, pairs: list[tuple[str, str]], query_distance_m: float = 1.0,
                 softness_m: float = 0.0) -> None:
        if softness_m < 0:
            raise ValueError(f"softness_m {softness_m}: must be >= 0")
        self.softness_m = float(softness_m)
        self.model, self.urdf = model, urdf
        self.pairs = [tuple(p) for p in pairs]
        self.names = [f"{a}-{b}" for a, b in self.pairs]
        self.query_distance_m = float(query_distance_m)
        self._cid: int | None = None

    # ------------------------------------------------------------------ client
    def _connect(self) -> None:
        self._p = p
        cid = p.connect(p.DIRECT)
        self._cid = cid
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="swingopt_boxdist_")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(self.urdf)
            self._body = p.loadURDF(path, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        finally:
            os.unlink(path)
        n = p.getNumJoints(self._body, physicsClientId=cid)
        link_index, parent, joint_of_link, joint_index = {}, {}, {}, {}
        for j in range(n):
            info = p.getJointInfo(self._body, j, physicsClientId=cid)
            link_index[info[12].decode()] = j
            parent[j] = info[16]
            if info[2] in _MOVABLE:
                joint_index[info[1].decode()] = j
                joint_of_link[j] = info[1].decode()
        root = [p.getBodyInfo(self._body, physicsClientId=cid)[0].decode()]
        for a, b in self.pairs:
            for link in (a, b):
                if link not in link_index and link not in root:
                    raise ValueError(f"collision pair link {link!r} is not a link of the URDF")
                if link in link_index and not p.getCollisionShapeData(self._body, link_index[link], physicsClientId=cid):
                    raise ValueError(f"collision pair link {link!r} has no collision shape")
        self._link = lambda name: link_index.get(name, -1)
        # only the joints on the paths from the root to the pair links move the pair links
        needed = set()
        for a, b in self.pairs:
            for name in (a, b):
                j = link_index.get(name, -1)
                while j >= 0:
                    if j in joint_of_link:
                        needed.add(j)
                    j = parent[j]
        name_to_q = {name: self.model.index(name) for name in joint_index}  # index in q (root DoF first)
        self._joints = sorted(needed)
        self._q_index = np.array([name_to_q[joint_of_link[j]] for j in self._joints], int)
        self._pair_links = [(self._link(a), self._link(b)) for a, b in self.pairs]
        dyn = p.getDynamicsInfo(self._body, -1, physicsClientId=cid)
        self._base_com = np.array(dyn[3])
        self._base_inertial = Rotation.from_quat(dyn[4])

    def close(self) -> None:
        """Disconnect the private PyBullet client (idempotent)."""
        if getattr(self, "_cid", None) is not None:
            with contextlib.suppress(Exception):  # at interpreter shutdown PyBullet may be gone already
                self._p.disconnect(physicsClientId=self._cid)
            self._cid = None

    def __del__(self) -> None:
        self.close()

    def __getstate__(self) -> dict:
        state = {k: v for k, v in self.__dict__.items() if k in ("model", "urdf", "pairs", "names", "query_distance_m")}
        state["_cid"] = None
        return state

    # ------------------------------------------------------------------ queries
    def _base_poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """PyBullet's base position (T, 3) [m] and orientation (T, 4) (xyzw) of its inertial frame at configurations q
        (T, n_dof) (URDF root frame at q[:, :6]), for all times in one batched rotation."""
        rot = Rotation.from_euler("ZYX", q[:, [5, 4, 3]])
        return q[:, :3] + rot.apply(self._base_com), (rot * self._base_inertial).as_quat()

    def _set(self, pos: np.ndarray, quat: np.ndarray, joints: np.ndarray) -> None:
        """Put the PyBullet robot at base ``pos`` (3,), ``quat`` (4,) (:meth:`_base_poses`) and the pair links' joint
        angles ``joints`` [rad] (q at their indices)."""
        p, c = self._p, self._cid
        p.resetBasePositionAndOrientation(self._body, pos.tolist(), quat.tolist(), physicsClientId=c)
        if self._joints:
            p.resetJointStatesMultiDof(self._body, self._joints, [[v] for v in joints.tolist()], physicsClientId=c)

    def _closest(self, q: np.ndarray, needed: np.ndarray | None = None) -> tuple[np.ndarray, dict[tuple[int, int], list]]:
        """Distances (T, P) [m] (capped; soft minimum when ``softness_m`` > 0) and, by (t, pair) where a box pair is
        within the cap, the contributing box pairs as (weight, distance, point on A, point on B, normal B -> A); only
        the (t, pair) with ``needed`` (T, P) bool are queried (None: all), the others read the cap with no box pair."""
        if self._cid is None:
            self._connect()
        p, c, body, cap, s = self._p, self._cid, self._body, self.query_distance_m, self.softness_m
        n_t, n_p = q.shape[0], len(self.pairs)
        dist = np.full((n_t, n_p), cap)
        parts: dict[tuple[int, int], list] = {}
        times = np.arange(n_t) if needed is None else np.flatnonzero(needed.any(1))
        if not len(times):
            return dist, parts
        pos, quat = self._base_poses(q[times])
        joints = q[times][:, self._q_index]
        every = np.arange(n_p)
        for n, t in enumerate(times.tolist()):
            self._set(pos[n], quat[n], joints[n])
            for k in (every if needed is None else np.flatnonzero(needed[t])).tolist():
                la, lb = self._pair_links[k]
                pts = [r for r in p.getClosestPoints(body, body, cap, la, lb, physicsClientId=c) if r[8] < cap]
                if not pts:
                    continue
                d = np.array([r[8] for r in pts])
                if s > 0 and len(pts) > 1:
                    z = -(d - d.min()) / s
                    w = np.exp(z)
                    total = w.sum()
                    dist[t, k] = d.min() - s * np.log(total)
                    w = w / total
                else:
                    i = int(np.argmin(d))
                    pts, w = [pts[i]], np.ones(1)
                    dist[t, k] = d[i]
                parts[t, k] = [(wi, r[8], r[5], r[6], r[7]) for wi, r in zip(w, pts) if wi > 1e-12]
        return dist, parts

    def __call__(self, q: torch.Tensor, needed: np.ndarray | None = None) -> torch.Tensor:
        """Signed box distances (T, n_pairs) [m] at configurations q (T, n_dof) (capped at ``query_distance_m``);
        only the entries with ``needed`` (T, n_pairs) bool are queried, the others read the cap (None: all)."""
        qn = np.asarray(torch.as_tensor(q, dtype=DT).detach().numpy(), float).reshape(-1, self.model.n_joints + 6)
        return torch.as_tensor(self._closest(qn, needed)[0], dtype=DT)

    def distances_and_jacobian(self, q: torch.Tensor, needed: np.ndarray | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Distances (T, n_pairs) [m] and their Jacobian (T, n_pairs, n_dof) [m/m, m/rad] in closed form.

        d d / d q = n^T (J_{p_A} - J_{p_B}) with n the unit normal from B to A and
        J_p = J_v - [p - o]x J_omega the Jacobian of the closest point held fixed in its link.

        Args:
            q: (T, n_dof) configurations.
            needed: (T, n_pairs) bool, the entries to compute (None: all); the others read the cap with a zero
                Jacobian row.
        """
        q = torch.as_tensor(q, dtype=DT).detach()
        if needed is not None:  # only the times with a needed pair go through the kinematics
            pick = np.flatnonzero(np.asarray(needed, bool).any(1))
            dist = torch.full((q.shape[0], len(self.pairs)), self.query_distance_m, dtype=DT)
            grad = torch.zeros(q.shape[0], len(self.pairs), q.shape[1], dtype=DT)
            if len(pick):
                dist[pick], grad[pick] = self._distances_and_jacobian(q[pick], np.asarray(needed, bool)[pick])
            return dist, grad
        return self._distances_and_jacobian(q, None)

    def _distances_and_jacobian(self, q: torch.Tensor, needed: np.ndarray | None) -> tuple[torch.Tensor, torch.Tensor]:
        dist, parts = self._closest(q.numpy(), needed)
        km = self.model
        links = sorted({l for pr in self.pairs for l in pr})
        poses = km.link_poses(q, km.jacobian_frames(links))
        jacs = {l: km.jacobian(q, l, poses=poses) for l in links}
        n_t, n_dof = q.shape[0], q.shape[1]
        grad = torch.zeros(n_t, len(self.pairs), n_dof, dtype=DT)
        by_pair: dict[int, list] = {}
        for (t, k), found in parts.items():  # in time order per pair
            by_pair.setdefault(k, []).extend((t, *part) for part in found)
        for k, (a, b) in enumerate(self.pairs):
            rows = by_pair.get(k)
            if not rows:
                continue
            ts = torch.as_tensor([r[0] for r in rows])
            w = torch.as_tensor([r[1] for r in rows], dtype=DT)
            pa, pb, nrm = (torch.as_tensor(np.array([r[i] for r in rows]), dtype=DT) for i in (3, 4, 5))
            ja = jacs[a][ts, :3] - skew(pa - poses[a][ts, :3, 3]) @ jacs[a][ts, 3:]
            jb = jacs[b][ts, :3] - skew(pb - poses[b][ts, :3, 3]) @ jacs[b][ts, 3:]
            grad[:, k].index_add_(0, ts, w[:, None] * torch.einsum("ri,rik->rk", nrm, ja - jb))
        return torch.as_tensor(dist, dtype=DT), grad
