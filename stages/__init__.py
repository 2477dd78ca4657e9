"""Pipeline stages, in data-flow order: conf -> stage -> artefact (``<stage>.mcap``) -> next stage.

=========  ===================================================  ==============
stage      what it computes                                     reads
=========  ===================================================  ==============
model      robot URDF + racket, mass properties                  -
keypose    Table I key poses with fixed flat feet (IK)           model
=========  ===================================================  ==============
"""

from swingopt.stages.base import Stage, StageContext
from swingopt.stages.keypose import KeyposeStage
from swingopt.stages.model import ModelStage

STAGES: dict[str, type[Stage]] = {cls.name: cls for cls in (ModelStage, KeyposeStage)}
"""Implemented stages by name."""

__all__ = ["STAGES", "Stage", "StageContext"]
