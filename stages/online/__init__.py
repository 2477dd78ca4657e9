"""Stage ``online``: online swing modification (Terasawa et al., Sec. IV-V; issue 9), judged in PyBullet (``online.mcap``).

While the robot swings, the target ball position drifts on the hitting plane; every Delta t the swing is modified
so that the racket meets it at t_h, and the modified swing is what the simulated robot tracks from t_c on (the
validate stage's run, its reference spliced by a hook). This module is the stage's declaration (what the registry
loads at start-up: light imports only); the work is in :mod:`.stage`. Modules, one concept each:

=====================  ========================================================================================
:mod:`.arm_chain`      numpy FK and geometric Jacobian of the racket arm (base link fixed at theta_h)
:mod:`.hit_pose`       theta_h^ref by arm-only IK, Delta theta_h (Eq. 16), named statuses
:mod:`.arm_qp`         the per-joint QP of Eqs. 17-19 (Clarabel direct or cvxpy), :class:`OnlineArmModifier`
:mod:`.plan`           the offline plan as the online loop sees it (:class:`SwingPlan`, planned racket at t_h)
:mod:`.modifier`       the :class:`Modifier` contract of a method and the registry of methods
:mod:`.paper`          the paper's method (IK then QP), ``online.methods: [paper]``
:mod:`.schedule`       the target path r(t) = r_0 + Delta r t and the update times
:mod:`.physics`        the validate run as the online stage uses it (the one module importing its run)
:mod:`.linear`         the first-order reference update (precomputed sensitivities), checked against the exact one
:mod:`.hook`           the online loop inside the run: update, then splice the reference from t_c on
:mod:`.case`           one case: run and judge (validator verdict, hit within tolerance of r(t_end))
:mod:`.sweep`          bisection per direction and the success map, joblib over tasks, tqdm
:mod:`.artefact`       the messages of ``online.mcap``; :mod:`.stage` the stage's work; :mod:`.report` its section
=====================  ========================================================================================
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.stage import Stage
from swingopt.stages.online.config import OnlineConf
from swingopt.stages.online.messages import CHANNELS


class OnlineStage(Stage):
    """Modify the offline swing online for a drifting target and judge it in PyBullet."""

    name = "online"
    requires = ("offline",)
    after = ("validate",)  # the card's order: ... -> validate -> online (order only: validate is not pulled in)
    config_group = "online"
    config_schema = OnlineConf
    config_keys = ("robot", "validate", "online")
    channels = CHANNELS
    report = "swingopt.stages.online.report:render_online"
    summary = "online swing modification for a drifting target (Sec. IV-V) in PyBullet: success, rates, maps"
    work = "swingopt.stages.online.stage"  # preflight(conf), run(ctx, out); imported when the stage checks or runs
    typical_wall_s = 20.0  # one case, one method: a PyBullet run with its updates (2026-12-21, 2 cores: 3-20 s)

    def typical_s(self, conf: Any) -> float | None:
        on = conf.online
        return None if on.sweep.enabled else self.typical_wall_s * len(on.methods)  # a sweep: its own progress bar
    rows = "swingopt.stages.online.rows:table_rows"
