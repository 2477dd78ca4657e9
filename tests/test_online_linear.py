"""The first-order reference update (stages/online/linear.py) against the exact rebuild of the validate builder.

Joint targets and the racket are exact; the feed-forward and the ZMP are first order in the change, so their error
vanishes faster than the change itself (a sign or a missing term in the sensitivities would leave it linear), and
from an anchor that is the plan itself the window is the exact one.
"""

from __future__ import annotations

import numpy as np
import pytest
from configs import conf
from online_fixtures import write_gentle_offline

from swingopt.stages.online.case import load_world
from swingopt.stages.online.linear import ExactReference, FirstOrderReference, sensitivities

pytestmark = pytest.mark.slow
FIRST, STOP = 700, 1000
"""The window compared: around the gentle plan's t_h = 0.9 s, where the change acts."""


@pytest.fixture(scope="module")
def models(pipeline_run, swing_model, tmp_path_factory):
    path = write_gentle_offline(tmp_path_factory.mktemp("linear") / "offline.mcap", swing_model, pipeline_run / "keypose.mcap")
    world = load_world(conf(), path)
    sens = sensitivities(world.plan, world.physics.builder, world.plan.arm_columns.tolist())
    fast = FirstOrderReference(world.plan, world.physics.reference, sens, world.sm.kinematics)
    return world, fast, ExactReference(world.plan, world.physics.builder)


def _changed(world, scale: float) -> np.ndarray:
    """The plan with two arm joints' control points 4 .. 8 moved (``scale`` x 0.3 and -0.2 rad)."""
    ctrl = np.array(world.plan.ctrl)
    for j, amp in ((1, 0.3), (3, -0.2)):
        ctrl[4:9, world.plan.arm_columns[j]] += scale * amp
    return ctrl


def _errors(fast, exact, ctrl, anchor=None) -> dict[str, float]:
    mine, ref = fast.window(ctrl, FIRST, STOP, anchor), exact.window(ctrl, FIRST, STOP)
    return {name: float(np.abs(getattr(mine, name) - getattr(ref, name)).max())
            for name in ("q", "qd", "qdd", "sweet_spot", "normal", "normal_speed", "tau_ff", "zmp", "com", "left_share")}


def test_joint_targets_and_racket_are_exact_and_the_rest_first_order(models):
    world, fast, exact = models
    unchanged = _errors(fast, exact, np.array(world.plan.ctrl))
    assert max(unchanged.values()) < 1e-9, unchanged
    big, small = _errors(fast, exact, _changed(world, 1.0)), _errors(fast, exact, _changed(world, 0.1))
    for name in ("q", "qd", "qdd"):
        assert big[name] < 1e-10, (name, big[name])
    for name in ("sweet_spot", "normal", "normal_speed"):
        assert big[name] < 1e-9, (name, big[name])
    change = float(np.abs(exact.window(_changed(world, 1.0), FIRST, STOP).tau_ff - world.physics.reference.tau_ff[FIRST:STOP]).max())
    assert change > 1.0 and big["tau_ff"] < change  # the model moves the feed-forward the right way
    for name in ("tau_ff", "zmp"):
        assert small[name] < 0.05 * big[name], (name, small[name], big[name])  # faster than linear: first order is right


def test_from_an_anchor_of_the_same_plan_the_window_is_exact(models):
    world, fast, exact = models
    ctrl = _changed(world, 1.0)
    anchored = _errors(fast, exact, ctrl, anchor=exact.window(ctrl, FIRST - 50, STOP + 50))
    assert max(anchored.values()) < 1e-9, anchored
