"""The constraint-family contract: one object per family holds everything about it.

A family (``zmp``, ``collision``, ...) is defined once, as a subclass of :class:`Family`:

* its NLP rows and their exact Jacobian (:meth:`Family.rows`), and the same values without
  derivatives (:meth:`Family.values`, for the finite-difference baseline);
* its dense (1 kHz) margin on a :class:`DenseSwing` (:meth:`Family.margins`), with the
  verification tolerance, unit and the label / time of the worst row;
* its exchange trigger (:meth:`Family.exchange_margin`: where a time should join its grid;
  :meth:`Family.missing_rows`: rows left out of the NLP but violated; :meth:`Family.discover`:
  constraints it checks but holds outside the NLP until the dense grid needs them);
* the checks it can make before solving (:meth:`Family.check_feasible`) and what it does to
  the warm start (:meth:`Family.start`).

The NLP (:class:`~swingopt.stages.offline.problem.SwingProblem`), the exchange loop
(:mod:`~swingopt.stages.offline.exchange`), the verification (:mod:`~swingopt.stages.offline.verify`)
and the finite-difference baseline (``benchmarks/offline_opt.py``) all call these methods;
none of them names a family. The registry (:mod:`swingopt.stages.offline.families`) builds
the families the ``offline`` config switches on.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import torch

from swingopt.stages.offline.messages import FamilyMargin

if TYPE_CHECKING:
    from swingopt.robots.dynamics import RigidBodyTree
    from swingopt.robots.loader import SwingModel
    from swingopt.robots.support import SolePose, SupportPolygon
    from swingopt.stages.offline.problem import SwingProblem

DT = torch.float64

EQUALITY, LINEAR, INEQUALITY = "equality", "linear", "inequality"
"""Kinds of family: ``c(x) = 0``; ``A x + b >= 0`` (constant rows); ``c(x) >= 0`` on a time grid."""


@dataclass
class FamilyEval:
    """Values (>= 0 satisfied for inequalities, = 0 for equalities) and Jacobian of one family's NLP rows.

    Attributes:
        name: family name.
        values: (n,) row values.
        jac: (n, n_x) Jacobian w.r.t. x.
        times: (n,) grid time of each row [s] (nan for rows without a time).
        labels: (n,) what each row constrains (joint, sole axis, edge ...).
        linear: the rows are linear in x (``jac`` is constant).
    """

    name: str
    values: np.ndarray
    jac: np.ndarray
    times: np.ndarray
    labels: list[str] = field(default_factory=list)
    linear: bool = False


@dataclass(frozen=True)
class DenseSwing:
    """A swing on a dense time grid, the input of every family's margin.

    Attributes:
        t: (T,) times [s].
        q, qd, qdd: (T, K) theta, theta', theta'' [m, rad, /s, /s^2].
        hit_time_s: t_h [s].
        q_hit: (K,) theta(t_h).
    """

    t: torch.Tensor
    q: torch.Tensor
    qd: torch.Tensor
    qdd: torch.Tensor
    hit_time_s: float
    q_hit: torch.Tensor


@dataclass(frozen=True)
class BuildContext:
    """What a family may be built from.

    Attributes:
        problem: the NLP (spline, elimination and grids; its families are added after).
        off: the ``offline`` config group.
        model: the swing model (kinematics, URDF, robot description).
        tree: the rigid-body tree (full dynamics).
        soles: the fixed sole poses by side (``left``, ``right``).
        polygon: the support polygon of the soles.
    """

    problem: SwingProblem
    off: Any
    model: SwingModel
    tree: RigidBodyTree
    soles: dict[str, SolePose]
    polygon: SupportPolygon


class Family(ABC):
    """One constraint family: NLP rows, dense margin, tolerance, exchange trigger.

    A family declares itself in its class statement, e.g.
    ``class Zmp(Family, name="zmp", unit="m", quantity="..."):``.

    Class attributes:
        name: the family's name (NLP rows, margins, grids and reports use it).
        kind: :data:`EQUALITY`, :data:`LINEAR` or :data:`INEQUALITY` (the default).
        unit: unit of the margin.
        quantity: what the margin measures.

    Attributes:
        problem: the NLP the family belongs to.
        tolerance: allowed violation of the dense margin (``worst >= -tolerance`` passes).
        in_nlp: the family has rows in the NLP (False: only checked, e.g. the soles with
            ``offline.soles=false``).
        hard: a failed dense check fails the stage.
    """

    name: ClassVar[str]
    screen: float | None = None
    """Rows whose value at a solve's start exceeds this [unit] are left out of that solve (None: never); the
    exchange loop finds them again on the dense grid if the solve then violates them."""
    screen_from_start: bool = True
    """:attr:`screen` applies to the solves from the start swing too (:attr:`SwingProblem.from_start`). False where a
    solve that far from its optimum moves the rows' values by more than the screen (the links by decimetres)."""
    crossed: bool = False
    """Set by :meth:`discover`: the swing it checked goes through a constraint it just added (two links overlapping),
    so a solve from that swing starts on the wrong side of it; the exchange then re-solves from the start swing."""
    kind: ClassVar[str] = INEQUALITY
    unit: ClassVar[str] = ""
    quantity: ClassVar[str] = ""

    def __init_subclass__(cls, name: str = "", kind: str = "", unit: str = "", quantity: str = "", **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for attr, value in (("name", name), ("kind", kind), ("unit", unit), ("quantity", quantity)):
            if value:
                setattr(cls, attr, value)

    def __init__(self, problem: SwingProblem, tolerance: float, in_nlp: bool = True, hard: bool = True) -> None:
        self.problem, self.tolerance, self.in_nlp, self.hard = problem, tolerance, in_nlp, hard

    @classmethod
    @abstractmethod
    def build(cls, ctx: BuildContext) -> Family | None:
        """The family as the config sets it up, or None when the config switches it off."""

    @property
    def active(self) -> bool:
        """The family contributes rows to the NLP now."""
        return self.in_nlp

    # ------------------------------------------------------------------ NLP
    @abstractmethod
    def rows(self, x: np.ndarray) -> FamilyEval:
        """The NLP rows at x and their exact Jacobian."""

    def needed_rows(self, x: np.ndarray, needed: np.ndarray) -> FamilyEval:
        """:meth:`rows` where only the rows with ``needed`` (n_rows,) bool must be exact: a solve whose screens left
        the others out (:attr:`screen`) asks for these alone. A family may skip the others; a skipped row reads
        +inf with a zero Jacobian row (it is not evaluated). The default evaluates every row."""
        return self.rows(x)

    @abstractmethod
    def values(self, x: np.ndarray) -> np.ndarray:
        """The values of :meth:`rows` (same order) without any derivative."""

    def structural_mask(self, evaluated: FamilyEval) -> np.ndarray | None:
        """(n_rows, n_x) Jacobian entries that can be non-zero although sampled Jacobians show zeros (None: none)."""
        return None

    # ------------------------------------------------------------------ dense check
    @abstractmethod
    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        """The worst dense-grid margin(s) of the family (one per checked quantity)."""

    def exchange_margin(self, swing: DenseSwing, trigger: float) -> np.ndarray | None:
        """(T,) margin of the exchange step: negative where the dense-grid margin uses more than ``trigger``
        times the tolerance, so that the time should join the family's grid (None: the family does not refine)."""
        return None

    def missing_rows(self, swing: DenseSwing, trigger: float) -> list[int]:
        """Rows left out of the NLP that the dense grid finds violated by more than ``trigger`` x tolerance."""
        return []

    def add_rows(self, rows: list[int]) -> list[str]:
        """Add rows (indices given by :meth:`missing_rows`) to the NLP; returns their labels."""
        raise NotImplementedError(f"family {self.name!r} has all its rows in the NLP")

    def discover(self, swing: DenseSwing, trigger: float) -> list[str]:
        """Add the constraints that the family checks but did not hold in the NLP yet (e.g. collision pairs beyond the
        listed ones) where the dense grid finds them using more than ``trigger`` x the tolerance; returns their labels."""
        return []

    # ------------------------------------------------------------------ before solving
    def check_feasible(self) -> None:  # noqa: B027 - optional hook
        """Raise :class:`~swingopt.pipeline.errors.InfeasibleError` when no swing can meet the family."""

    def start(self, x: np.ndarray, log: logging.Logger) -> np.ndarray:
        """Adjust the warm start (or the family's rows) before the first solve; returns the start."""
        return x

    def set_band(self, band_m: float) -> None:  # noqa: B027 - optional hook
        """Take one band of ``offline.band_schedule`` (only families with a band use it)."""


def worst_margin(family: Family, values: np.ndarray, labels: list[str], times: np.ndarray, *, name: str | None = None,
                 quantity: str | None = None, unit: str | None = None) -> FamilyMargin:
    """The smallest entry of ``values`` (T, r) as a :class:`FamilyMargin` with its row label and time
    (``name``, ``quantity``, ``unit``: for a family that reports several margins)."""
    v = np.asarray(values)
    i, j = np.unravel_index(int(np.argmin(v)), v.shape)
    worst = float(v[i, j])
    return FamilyMargin(name or family.name, quantity or family.quantity, worst, unit or family.unit, family.tolerance, labels[j],
                        float(times[i]), worst >= -family.tolerance, family.hard)


def local_worst(t: np.ndarray, margin: np.ndarray, max_new: int) -> np.ndarray:
    """Times of the local minima of ``margin`` (T,) where it is negative, the ``max_new`` worst, sorted."""
    bad = margin < 0
    last = len(t) - 1
    picks = [i for i in range(len(t)) if bad[i] and (i == 0 or margin[i] <= margin[i - 1]) and (i == last or margin[i] <= margin[i + 1])]
    picks = sorted(picks, key=lambda i: margin[i])[:max_new]
    return t[sorted(picks)]


def per_sample_jacobian(problem: SwingProblem, fn: Callable, z: torch.Tensor, orders: tuple[int, ...],
                        family: str | None = None, times: np.ndarray | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Values (T, r) and Jacobian (T, r, n_x) of a per-sample function of (q, q', q'') on a family's grid.

    A per-sample function depends on the state at one grid time only, so one backward pass over the
    whole grid gives every per-sample gradient of one output row; the r rows share one batched
    backward pass (``is_grads_batched``), chained through the constant basis matrices:
    d c(t) / d Z = sum_o dc/dq^(o)(t) B_o(t) N.

    Args:
        times: (T,) bool, the grid times to evaluate (None: all); the others read +inf with a zero Jacobian.
    """
    _, basis_n, _ = problem.family_grid(family)
    grid = problem.grid_state(z, family)
    n_t = grid[0].shape[0]
    pick = torch.arange(n_t) if times is None else torch.as_tensor(np.flatnonzero(times))
    states = [s[pick].detach().requires_grad_(o in orders) for o, s in enumerate(grid)]
    out = fn(*states)  # (T', r)
    t, r = out.shape
    inputs = [states[o] for o in orders]
    jac = torch.zeros(t, r, problem.elim.n_free, problem.K, dtype=DT)
    if t and r == 1:  # one row: a plain backward pass (the batched one costs more for a single seed)
        grads = tuple(g.unsqueeze(0) for g in torch.autograd.grad(out[:, 0].sum(), inputs))
    elif t:
        seeds = torch.zeros((r, t, r), dtype=out.dtype)
        seeds[torch.arange(r), :, torch.arange(r)] = 1.0
        grads = torch.autograd.grad(out, inputs, grad_outputs=seeds, is_grads_batched=True)  # per order (r, T', K)
    for o, g in zip(orders, grads if t else ()):
        jac += torch.einsum("jtk,ti->tjik", g, basis_n[o][pick])
    values = torch.full((n_t, r), torch.inf, dtype=DT)
    values[pick] = out.detach()
    full = torch.zeros(n_t, r, problem.n_x, dtype=DT)
    full[pick, :, : problem.nz] = jac.reshape(t, r, -1)
    return values, full


def needed_times(needed: np.ndarray, n_per_time: int) -> np.ndarray:
    """(T,) bool: the grid times with at least one needed row, of rows ordered (time, row) with ``n_per_time`` per time."""
    return np.asarray(needed, bool).reshape(-1, n_per_time).any(1)


def chain_configuration(problem: SwingProblem, gq: torch.Tensor, family: str | None) -> torch.Tensor:
    """Jacobian (T, r, n_x) w.r.t. x of per-sample rows whose Jacobian w.r.t. q on ``family``'s grid is ``gq`` (T, r, K)."""
    _, basis_n, _ = problem.family_grid(family)
    t_, r_ = gq.shape[:2]
    full = torch.zeros(t_, r_, problem.n_x, dtype=DT)
    full[:, :, : problem.nz] = torch.einsum("trk,ti->trik", gq, basis_n[0]).reshape(t_, r_, -1)
    return full


def grid_eval(family: Family, values: torch.Tensor, jac: torch.Tensor, labels: list[str]) -> FamilyEval:
    """A :class:`FamilyEval` of per-sample rows (T, r) on ``family``'s grid, row-major in (time, row)."""
    t = family.problem.family_grid(family.name)[0].numpy()
    return FamilyEval(family.name, values.reshape(-1).numpy(), jac.reshape(-1, family.problem.n_x).numpy(),
                      np.repeat(t, values.shape[1]), list(labels) * len(t))


def configuration_rows(family: Family, values: torch.Tensor, gq: torch.Tensor, labels: list[str]) -> FamilyEval:
    """:func:`grid_eval` of per-sample rows (T, r) of q alone, with Jacobian ``gq`` (T, r, K) w.r.t. q."""
    return grid_eval(family, values, chain_configuration(family.problem, gq, family.name), labels)
