"""Pipeline stages, in data-flow order: conf -> stage -> artefact (``<stage>.mcap``) -> next stage.

=========  ===================================================  ==============
stage      what it computes                                     reads
=========  ===================================================  ==============
model      robot URDF + racket, mass properties                  -
keypose    Table I key poses with fixed flat feet (IK)           model
offline    optimal B-spline swing, Eqs. 9-15, verified at 1 kHz  keypose
validate   the swing in PyBullet with a ZMP stabiliser: verdict  offline
=========  ===================================================  ==============
"""

from swingopt.stages.base import Stage, StageContext
from swingopt.stages.keypose import KeyposeStage
from swingopt.stages.model import ModelStage
from swingopt.stages.offline.stage import OfflineStage
from swingopt.stages.validate.stage import ValidateStage

STAGES: dict[str, type[Stage]] = {cls.name: cls for cls in (ModelStage, KeyposeStage, OfflineStage, ValidateStage)}
"""Implemented stages by name."""

__all__ = ["STAGES", "Stage", "StageContext"]
