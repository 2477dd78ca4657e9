"""Stage ``offline``: the optimal B-spline swing of Sec. III (Eq. 9 s.t. Eqs. 10-15), verified at 1 kHz (``offline.mcap``).

This module is the stage's declaration (what the registry loads at start-up: light imports only);
the work is in :mod:`.stage` (docs/offline.md).
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.stage import Stage, StageContext
from swingopt.stages.offline.config import OfflineConf
from swingopt.stages.offline.messages import CHANNELS


class OfflineStage(Stage):
    """Optimise the swing (Eq. 9 s.t. Eqs. 10-15)."""

    name = "offline"
    requires = ("keypose",)
    config_group = "offline"
    config_schema = OfflineConf
    config_keys = ("robot", "keypose", "offline")
    channels = CHANNELS
    report = "swingopt.stages.offline.report:render_offline"
    summary = "optimal B-spline swing, Eqs. 9-15, verified at 1 kHz"

    def preflight(self, conf: Any) -> None:
        from swingopt.stages.offline import stage  # heavy (torch, PyBullet, solvers): the registry imports declarations only

        stage.preflight(conf)

    def run(self, ctx: StageContext, out: ArtefactWriter) -> None:
        from swingopt.stages.offline import stage  # heavy: see preflight

        stage.run(ctx, out)
