"""Stage ``validate``: does the planned swing survive PyBullet physics with a ZMP stabiliser?

Modules, one concept each: :mod:`.config` (the config schema), :mod:`.settings` (the run's settings,
built from the config), :mod:`.reference` (the plan at 1 kHz, feed-forward torques; whole or from t_c on),
:mod:`.live` (a reference that changes while the run goes: the hook interface of the online stage),
:mod:`.simulation` (client, floor, robot, filters, motors), :mod:`.world` (one run's world: collision pairs,
ball), :mod:`.tracking` (joint PD), :mod:`.stabiliser` (Kajita-style ZMP stabiliser), :mod:`.measure`
(failure checks, verdict), :mod:`.ball` (tennis ball), :mod:`.control` (one control step), :mod:`.summary`
(a run's figures), :mod:`.run` (one run: :func:`~.run.simulate`), :mod:`.robustness` (perturbed re-runs),
:mod:`.friction` (the plan's friction certificate), :mod:`.pictures` (snapshot strip, GIF), :mod:`.messages`
(the artefact's message types), :mod:`.artefact` (what the stage writes), :mod:`.report` (its report section)
and :mod:`.stage` (the stage).
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.stage import Stage
from swingopt.stages.validate.config import ValidateConf
from swingopt.stages.validate.messages import CHANNELS


class ValidateStage(Stage):
    """Run the planned swing in PyBullet and judge it."""

    name = "validate"
    config_group = "validate"
    config_schema = ValidateConf
    report = "swingopt.stages.validate.report:render_validate"
    summary = "the swing in PyBullet with a ZMP stabiliser: verdict"
    requires = ("offline",)
    after = ("patterns",)  # the card's order: keypose -> offline -> patterns -> validate -> online (docs/architecture.md)
    config_keys = ("robot", "validate")
    channels = CHANNELS
    work = "swingopt.stages.validate.stage"  # preflight(conf), run(ctx, out); imported when the stage checks or runs
    typical_wall_s = 20.0  # paper_cwc's swing with the ball, measured 2026-12-21 (17 s), 2 cores

    def typical_s(self, conf: Any) -> float | None:
        return None if conf.validate.robustness.enabled else self.typical_wall_s  # the perturbed re-runs: not measured
