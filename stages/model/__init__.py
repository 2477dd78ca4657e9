"""Stage ``model``: the robot URDF assembled with its racket, mass properties and limits (``model.mcap``).

This module is the stage's declaration (what the registry loads at start-up: light imports only);
the work is in :mod:`.stage`.
"""

from __future__ import annotations

from swingopt.pipeline.stage import Stage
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
    typical_wall_s = 0.5  # measured 2026-12-21, 2 cores
    work = "swingopt.stages.model.stage"  # preflight(conf), run(ctx, out); imported when the stage checks or runs
