"""The world of one run: a fresh PyBullet client with the floor and the robot, its self-collision pairs, the ball.

:func:`open_world` is the first step of :func:`~swingopt.stages.validate.run.simulate`: it opens the
:class:`~swingopt.stages.validate.simulation.Simulation`, chooses the self-collision pairs
(:func:`~swingopt.robots.link_pairs.candidate_pairs` or the plan's), leaves out the pairs whose boxes already touch in a key pose of
the plan, and adds the parked ball of a ball run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.link_pairs import candidate_pairs, urdf_parents
from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SupportPolygon
from swingopt.stages.validate.ball import Ball
from swingopt.stages.validate.reference import SIDES, Reference
from swingopt.stages.validate.settings import RunSpec
from swingopt.stages.validate.simulation import Simulation

COLLISION_SCOPES = ("all", "plan")
"""Which self-collision pairs PyBullet checks (``validate.collision_scope``)."""


def foot_links(sm: SwingModel) -> dict[str, str]:
    """The link of each foot (the parent of its sole frame): its floor contacts are sole contacts."""
    parent, _ = urdf_parents(sm.urdf)
    return {side: parent[sm.desc.soles[side].frame] for side in SIDES}


@dataclass
class World:
    """One run's PyBullet world (close it, or use it as a context manager).

    Attributes:
        sim: the simulation (client, floor, robot).
        feet: ``{side: foot link}``; sole_frames: ``{side: sole frame}``.
        corners: ``{side: (4, 2) sole rectangle corners in the sole frame [m]}``.
        polygon: the planned support polygon.
        excluded_pairs: candidate pairs touching in a key pose of the plan (not checked).
        kept_pairs: the self-collision pairs PyBullet checks.
        ball: the parked ball of a ball run, or None.
        sweet_spot_link: PyBullet link index of the sweet-spot frame.
    """

    sim: Simulation
    feet: dict[str, str]
    sole_frames: dict[str, str]
    corners: dict[str, np.ndarray]
    polygon: SupportPolygon
    excluded_pairs: list[list[str]]
    kept_pairs: list[list[str]]
    ball: Ball | None
    sweet_spot_link: int

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def touching_pairs(sim: Simulation, ref: Reference) -> list[tuple[str, str]]:
    """Robot link pairs whose boxes touch in a key pose of the plan (hitting, final, initial).

    The figures' bounding boxes over-approximate those links there and the real robot takes these poses, so
    they are not checked. Leaves the robot in the initial pose.
    """
    touching: set[tuple[str, str]] = set()
    for q_key in (ref.q[ref.index(ref.hit_time_s)], ref.q[-1], ref.q[0]):
        sim.reset(q_key)
        p.performCollisionDetection(physicsClientId=sim.cid)
        touching |= {(min(c.link, c.other), max(c.link, c.other)) for c in sim.contacts() if c.other not in ("floor", "ball")}
    return sorted(touching)


def open_world(sm: SwingModel, ref: Reference, spec: RunSpec) -> World:
    """Step 1 of a run: the world of ``spec`` with the robot in the plan's initial pose (at rest)."""
    km = sm.kinematics
    if spec.collision_scope not in COLLISION_SCOPES:
        raise ValueError(f"collision_scope {spec.collision_scope!r}: allowed {', '.join(map(repr, COLLISION_SCOPES))}")
    pairs = [(a, b) for a, b in sm.desc.collision_pairs] if spec.collision_scope == "plan" else candidate_pairs(sm)
    feet = foot_links(sm)
    sim = Simulation(sm.urdf, list(km.joint_names), km.root_link, feet, pairs, spec.sim)
    try:
        excluded = touching_pairs(sim, ref)
        for a, b in excluded:
            p.setCollisionFilterPair(sim.body, sim.body, sim.link_index[a], sim.link_index[b], 0, physicsClientId=sim.cid)
        kept = [list(x) for x in sim.kept_pairs if tuple(sorted(x)) not in set(excluded)]
        soles = {side: sm.desc.soles[side] for side in SIDES}
        return World(sim=sim, feet=feet, sole_frames={side: soles[side].frame for side in SIDES},
                     corners={side: np.array(soles[side].corners()) for side in SIDES},
                     polygon=SupportPolygon.of(ref.soles["left"], ref.soles["right"], soles["left"], soles["right"]),
                     excluded_pairs=[list(x) for x in excluded], kept_pairs=kept,
                     ball=Ball(sim, spec.ball) if spec.ball is not None else None,
                     sweet_spot_link=sim.link_index[SWEET_SPOT_FRAME])
    except BaseException:
        sim.close()
        raise
