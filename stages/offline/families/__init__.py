"""The constraint families of the offline NLP and their registry.

:data:`FAMILIES` lists the family classes in NLP and verification order; :func:`build_families`
builds those the ``offline`` config switches on (each class's
:meth:`~swingopt.stages.offline.families.base.Family.build` returns None when its config
switches it off). Adding a family: one class in one module (docs/offline.md, "Adding a
constraint family") and one entry here.
"""

from __future__ import annotations

from swingopt.stages.offline.families.base import BuildContext, DenseSwing, Family, FamilyEval
from swingopt.stages.offline.families.collision import Collision
from swingopt.stages.offline.families.contact import ContactWrench, Friction, Torque, YawMoment
from swingopt.stages.offline.families.floor import FloorClearance
from swingopt.stages.offline.families.hit_pose import HitPose
from swingopt.stages.offline.families.limits import JointPosition, JointVelocity
from swingopt.stages.offline.families.sole import Sole
from swingopt.stages.offline.families.zmp import Zmp

__all__ = ["FAMILIES", "BuildContext", "DenseSwing", "Family", "FamilyEval", "build_families"]

FAMILIES: tuple[type[Family], ...] = (
    JointPosition, JointVelocity, HitPose, Sole, Zmp, Collision, FloorClearance, Torque, Friction, YawMoment, ContactWrench,
)
"""Every family, in NLP row order (linear rows, then per-sample rows) and verification order."""


def build_families(ctx: BuildContext) -> list[Family]:
    """The families of :data:`FAMILIES` that the config in ``ctx`` switches on."""
    return [fam for cls in FAMILIES if (fam := cls.build(ctx)) is not None]

