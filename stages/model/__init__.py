"""Stage ``model``: the robot URDF assembled with its racket, mass properties and limits (``model.mcap``).

This module is the stage's declaration (what the registry loads at start-up: light imports only);
the work is in :mod:`.stage`.
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.stage import Stage, StageContext
from swingopt.robots.config import RobotConf
from swingopt.stages.model.messages import CHANNELS


class ModelStage(Stage):
    """Assemble the swing model (robot URDF + racket)."""

    name = "model"
    requires = ()
    config_group = "robot"
    config_schema = RobotConf
    config_keys = ("robot",)
    channels = CHANNELS
    report = "swingopt.stages.model.report:render_model"
    summary = "robot URDF + racket, mass properties"

    def preflight(self, conf: Any) -> None:
        from swingopt.stages.model import stage  # heavy (torch, pytorch-kinematics): the registry imports declarations only

        stage.preflight(conf)

    def run(self, ctx: StageContext, out: ArtefactWriter) -> None:
        from swingopt.stages.model import stage  # heavy: see preflight

        stage.run(ctx, out)
