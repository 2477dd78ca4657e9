"""Stage ``keypose``: Table I's three key poses made consistent with fixed, flat feet (``keypose.mcap``).

This module is the stage's declaration (what the registry loads at start-up: light imports only);
the work is in :mod:`.stage`.
"""

from __future__ import annotations

from swingopt.pipeline.stage import Stage
from swingopt.stages.keypose.config import KeyposeConf
from swingopt.stages.keypose.messages import CHANNELS


class KeyposeStage(Stage):
    """Solve the key poses with fixed, flat feet."""

    name = "keypose"
    requires = ("model",)
    config_group = "keypose"
    config_schema = KeyposeConf
    config_keys = ("robot", "keypose")
    channels = CHANNELS
    report = "swingopt.stages.keypose.report:render_keypose"
    summary = "Table I key poses with fixed flat feet (IK)"
    typical_wall_s = 3.0  # measured 2026-12-21, 2 cores (with its snapshot)
    work = "swingopt.stages.keypose.stage"  # preflight(conf), run(ctx, out); imported when the stage checks or runs
