"""Stage ``accuracy``: pattern selection plus online modification end to end, and the required prediction accuracy
measured by a Monte Carlo over the prediction error (``accuracy.mcap``, issue 13 items 2-3).

A stage of its own, not a mode of ``patterns``: the Monte Carlo reads the pattern library and the online settings but
changes no pattern, so its fingerprint (``robot``, ``offline``, ``validate``, ``online``, ``accuracy`` and the library's
content) lets a new error set or lead time rerun the runs without the 25 offline solves, and a sweep can give it
another ``inputs.patterns``. This module is the stage's declaration (light imports only); the work is in :mod:`.stage`.

=====================  ========================================================================================
:mod:`.config`         the ``accuracy`` config group's schema
:mod:`.sampling`       the draws: truths, errors, lead times (the same for every method)
:mod:`.target`         the prediction converging to the truth (the online hook's target path)
:mod:`.world`          a pattern's online world (the online stage's pieces)
:mod:`.case`           one run: the modified swing in PyBullet with the ball at the truth, and its judgement
:mod:`.analysis`       Wilson intervals, the largest box, success against |e| and the lead time, the handover
:mod:`.messages`       the channels; :mod:`.stage` the work; :mod:`.rows` the aggregate rows; :mod:`.report` its section
=====================  ========================================================================================
"""

from __future__ import annotations

from swingopt.pipeline.stage import Stage
from swingopt.stages.accuracy.config import AccuracyConf
from swingopt.stages.accuracy.messages import CHANNELS


class AccuracyStage(Stage):
    """Select a pattern from a predicted target, modify it online as the prediction converges, judge it in PyBullet."""

    name = "accuracy"
    requires = ("patterns",)
    after = ("online",)  # the last measurement of the card (order only)
    config_group = "accuracy"
    config_schema = AccuracyConf
    config_keys = ("robot", "offline", "validate", "online", "accuracy")
    channels = CHANNELS
    report = "swingopt.stages.accuracy.report:render_accuracy_stage"
    summary = "the required prediction accuracy: pattern selection + online modification, Monte Carlo in PyBullet"
    work = "swingopt.stages.accuracy.stage"  # preflight(conf), run(ctx, out); imported when the stage checks or runs
    rows = "swingopt.stages.accuracy.rows:table_rows"
