"""Stage ``patterns``: the grid of precomputed swings of Sec. V (``patterns.mcap``, issue 13).

One swing covers targets near its own hitting point only; the paper proposes a grid of swings, each covering a cell
of the hitting plane, chosen at t = 0 from the predicted ball position. This stage builds it: per cell the hitting
key pose by whole-body IK, the offline optimisation warm-started from the nearest solved neighbour, the validation in
PyBullet. This module is the stage's declaration (what the registry loads at start-up: light imports only); the work
is in :mod:`.stage`. Modules, one concept each:

=====================  ========================================================================================
:mod:`.config`         the ``patterns`` config group's schema
:mod:`.grid`           the targets, which cell holds a point, the solve order (waves from the centre)
:mod:`.cell_size`      the cell from the config or from an online sweep (2 x worst-case rate x t_end)
:mod:`.base`           the base swing of ``offline.mcap`` (the centre cell; r_0 and n_0)
:mod:`.hit_pose`       a cell's hitting key pose (whole-body IK, soles held, normal kept)
:mod:`.solve`          a cell's offline optimisation, cold or warm-started from a neighbour
:mod:`.validation`     a pattern's PyBullet run (the validate stage's machinery)
:mod:`.cell`           one cell start to end, as a joblib task: its ``Pattern`` message
:mod:`.library`        the patterns as the selection reads them (the accuracy stage)
:mod:`.rows`           the index table (Parquet attachment, aggregate rows)
:mod:`.messages`       the channels; :mod:`.stage` the stage's work; :mod:`.report` its section
=====================  ========================================================================================
"""

from __future__ import annotations

from swingopt.pipeline.stage import Stage
from swingopt.stages.patterns.config import PatternsConf
from swingopt.stages.patterns.messages import CHANNELS


class PatternsStage(Stage):
    """Build and validate the grid of precomputed swings."""

    name = "patterns"
    requires = ("keypose", "offline")
    config_group = "patterns"
    config_schema = PatternsConf
    config_keys = ("robot", "keypose", "offline", "validate", "patterns")
    channels = CHANNELS
    report = "swingopt.stages.patterns.report:render_patterns"
    summary = "the grid of precomputed swings (Sec. V): per cell IK, warm-started offline solve, PyBullet verdict"
    work = "swingopt.stages.patterns.stage"  # preflight(conf), run(ctx, out); imported when the stage checks or runs
    rows = "swingopt.stages.patterns.rows:table_rows"
