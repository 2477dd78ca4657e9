"""Verification of a swing on a dense grid, independent of the optimisation grid.

After solving, the spline is evaluated at ``rate_hz`` (``offline.verify_rate_hz``, 1 kHz)
and every constraint family checks its own dense margin there
(:meth:`~swingopt.stages.offline.families.base.Family.margins`): the worst margin (>= 0 is
satisfied; for a band it is the band minus the worst drift), where and when it happens, the
tolerance of the check (each family module defines its own: joint limits and the hit pose
1e-6, sole drift ``offline.max_sole_drift_*`` with no tolerance beyond, ZMP and collision
1 mm, the families beyond the paper below 0.5 % of their scale), and whether it is a hard
constraint. The exchange loop asks the same families where to add grid times
(:func:`violation_times`), rows (:func:`missing_rows`) and constraints (:func:`discover`).
"""

from __future__ import annotations

import numpy as np
import torch

from swingopt.stages.offline.families.base import DenseSwing, Family, local_worst
from swingopt.stages.offline.messages import FamilyMargin


def verify(families: list[Family], swing: DenseSwing) -> list[FamilyMargin]:
    """Every family's worst dense-grid margin(s) on ``swing``, in family order."""
    with torch.no_grad():
        return [m for fam in families for m in fam.margins(swing)]


def violation_times(families: list[Family], swing: DenseSwing, trigger: float, max_new: int = 20) -> dict[str, np.ndarray]:
    """Per family, the times [s] of the local worst violations on the dense grid, for the exchange loop.

    A family triggers where its dense-grid margin uses more than ``trigger`` times its
    verification tolerance (:meth:`~swingopt.stages.offline.families.base.Family.exchange_margin`),
    so that the exchange stops once the verification would pass with room to spare. At most
    ``max_new`` times per family.

    Returns:
        family name -> (n,) times to add to that family's grid (families without violations omitted).
    """
    t = swing.t.numpy()
    out = {}
    with torch.no_grad():
        for fam in families:
            margin = fam.exchange_margin(swing, trigger) if fam.active else None
            if margin is not None:
                out[fam.name] = local_worst(t, margin, max_new)
    return {k: v for k, v in out.items() if len(v)}


def missing_rows(families: list[Family], swing: DenseSwing, trigger: float) -> dict[str, list[int]]:
    """Rows left out of the NLP but violated on the dense grid by more than ``trigger`` times their tolerance:
    family name -> row indices (into the family's labels)."""
    with torch.no_grad():
        found = {fam.name: fam.missing_rows(swing, trigger) for fam in families}
    return {k: v for k, v in found.items() if v}


def discover(families: list[Family], swing: DenseSwing, trigger: float) -> dict[str, list[str]]:
    """Constraints checked outside the NLP that the dense grid finds needed, added to their families
    (:meth:`~swingopt.stages.offline.families.base.Family.discover`): family name -> their labels."""
    with torch.no_grad():
        found = {fam.name: fam.discover(swing, trigger) for fam in families if fam.active}
    return {k: v for k, v in found.items() if v}


def margin_table(margins: list[FamilyMargin]) -> str:
    """Plain-text table of the verification margins."""
    lines = [f"{'family':16s} {'worst margin':>14s} {'tol':>8s}  ok   where (time)"]
    for m in margins:
        tt = "" if m.time_s is None else f" (t = {m.time_s:.3f} s)"
        lines.append(f"{m.name:16s} {m.worst_margin:14.3e} {m.tolerance:8.1e}  {'yes' if m.ok else 'NO '}  {m.where}{tt}")
    return "\n".join(lines)
