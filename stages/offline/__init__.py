"""Stage ``offline``: the optimal B-spline swing of Sec. III (Eq. 9 s.t. Eqs. 10-15), verified at 1 kHz (``offline.mcap``).

This module is the stage's declaration (what the registry loads at start-up: light imports only);
the work is in :mod:`.stage` (docs/offline.md).
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.stage import Stage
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
    work = "swingopt.stages.offline.stage"  # preflight(conf), run(ctx, out); imported when the stage checks or runs

    TYPICAL_S = {"paper": 330.0, "paper_cwc": 130.0}
    """Stage wall time per preset, one start, on 2 cores: paper 69 s (2026-12-21, quiet, the listed pairs only), 382 s
    (2026-12-24, every pair, two restarts and 8 rounds, beside the test suite);
    paper_cwc 275 s and 250 s (2026-12-22, Eq. 13 over every pair, beside one and two other solves; 112-144 s quiet on
    the listed pairs: docs/solver_choice.md, docs/offline.md), 358 s (2026-12-24, a restart after the arms crossed and
    7 exchange rounds, beside another process), 192 s (2026-12-24 (h), quiet, ``collision_screen_start: false``: no
    restart, 4 rounds), 129 s (2026-12-25, alone in the no-argument card: the 1 kHz checks through the capsule bound)."""

    def typical_s(self, conf: Any) -> float | None:
        off = conf.offline
        one = self.TYPICAL_S.get(off.preset)
        return None if one is None else one * -(-off.starts // off.start_jobs)
