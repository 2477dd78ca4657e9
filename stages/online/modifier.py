"""The contract of an online modification method, and the registry of methods (``online.methods``).

A method is a class that keeps the current plan and changes it at each update (Sec. IV: the paper's racket-arm
IK + QP, :mod:`.paper`; the balance-aware QP of issue 9 item 5, ``stages/online/balance.py``, by another engineer).
It follows :class:`Modifier`; the online loop (:mod:`.hook`) calls, for one case::

    m = make_modifier("paper", ModifierContext(plan, sm, conf, soles))   # a fresh object per case
    m.prepare(update_times)                    # plan times [s] of every update, before the swing starts
    for t_c in update_times:                   # in the PyBullet run, at the control step of t_c
        res = m.update(t_c, Target(r(t_c), n_0))
        if res.applied:                        # the plan changed: m.ctrl is the new plan
            reference from t_c on <- m.ctrl

Contract of :meth:`Modifier.update`:

* ``current_time`` is in plan time (the spline's), ``current_time < plan.hit_time``;
* the plan ``ctrl`` changes only when ``status == "applied"``, and then only samples from ``current_time`` on
  matter (position and velocity continuous at t_c);
* a failure is a status, never an exception: ``"<part>_<status>"`` (``ik_out_of_reach``, ``qp_infeasible`` ...),
  the previous plan kept; ``"unchanged"`` when the plan already meets the target (nothing to do, not flagged);
* the result carries the planned racket at t_h after the update (:class:`~swingopt.stages.online.plan.HitState`)
  and the wall times of the parts [s].

To add a method: a class with this interface in ``stages/online/<name>.py``, its name in :data:`METHOD_CLASSES`
and in ``config.METHODS``; nothing else changes (the stage, the sweep, the artefact and the report loop over
``online.methods``).
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from swingopt.pipeline.errors import ConfigError
from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SolePose
from swingopt.stages.online.plan import HitState, SwingPlan

METHOD_CLASSES = {
    "paper": "swingopt.stages.online.paper:PaperModifier",
    "balance": "swingopt.stages.online.balance:BalanceModifier",
}
"""Method name -> ``module:class`` of its :class:`Modifier` (imported when a case is built)."""

APPLIED, UNCHANGED = "applied", "unchanged"
"""The update statuses that are not failures."""


@dataclass(frozen=True)
class Target:
    """What one update aims at: the sweet spot at ``position`` (3,) [m] at t_h, the face normal along ``normal`` (3,)."""

    position: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class UpdateResult:
    """One update of a method.

    Attributes:
        status: ``applied``, ``unchanged``, or ``<part>_<status>`` of the failing part (the plan kept).
        ik_status: the hitting-pose IK's status (or the method's first stage's), ``not_run`` if none ran.
        ik_iterations: its iterations.
        qp_status: the trajectory QP's status, ``not_run`` if none ran.
        delta_theta_h: (n_arm,) Delta theta_h = theta_h^ref - theta_h of the plan before the update [rad] (zeros
            when the IK failed).
        ik_time_s, qp_time_s: wall times of the two parts [s].
        acceleration_jump: largest |Delta theta''(t_c)| the applied change introduces [rad/s^2 plan time] (0 if none).
        planned: the plan's racket at t_h after the update.
    """

    status: str
    ik_status: str
    ik_iterations: int
    qp_status: str
    delta_theta_h: np.ndarray
    ik_time_s: float
    qp_time_s: float
    acceleration_jump: float
    planned: HitState

    @property
    def applied(self) -> bool:
        """The plan changed."""
        return self.status == APPLIED

    @property
    def flagged(self) -> bool:
        """The update failed and the previous plan was kept."""
        return self.status not in (APPLIED, UNCHANGED)


@dataclass(frozen=True)
class ModifierContext:
    """What a method is built from: the plan, the swing model, the whole config, the plan's fixed soles."""

    plan: SwingPlan
    sm: SwingModel
    conf: Any
    soles: dict[str, SolePose]


class Modifier(Protocol):
    """An online modification method (see the module docstring for the contract)."""

    name: str

    @staticmethod
    def columns(plan: SwingPlan) -> list[int]:
        """The DoF columns of ``plan.ctrl`` the method may change (the first-order reference model covers them)."""
        ...

    @property
    def ctrl(self) -> np.ndarray:
        """(n_ctrl, n_dof) the current plan's control points (read-only view)."""
        ...

    def prepare(self, update_times: Sequence[float]) -> None:
        """Set up everything the updates at ``update_times`` (plan time [s]) need, before the swing."""
        ...

    def update(self, current_time: float, target: Target) -> UpdateResult:
        """Modify the plan at ``current_time`` (plan time [s]) for ``target``."""
        ...


def modifier_class(name: str, key: str = "online.methods") -> type:
    """The class of method ``name``.

    Raises:
        ConfigError: naming ``key``: an unknown method, or one whose module is not there yet (the allowed values
            are then the methods that are).
    """
    if name not in METHOD_CLASSES:
        raise ConfigError(key, name, available_methods())
    module, _, cls = METHOD_CLASSES[name].partition(":")
    try:
        return getattr(importlib.import_module(module), cls)
    except ModuleNotFoundError as e:
        if e.name != module:
            raise
        raise ConfigError(key, name, available_methods(), f"the {name!r} method's module {module} is not installed yet") from None


def available_methods() -> list[str]:
    """The methods whose module can be found."""
    return [n for n, spec in METHOD_CLASSES.items() if importlib.util.find_spec(spec.partition(":")[0]) is not None]


def make_modifier(name: str, ctx: ModifierContext) -> Modifier:
    """A fresh method object for one case."""
    return modifier_class(name)(ctx)
