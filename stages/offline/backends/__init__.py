"""NLP backends of the offline stage: one module per solver, one interface (:class:`~.common.Backend`).

Every backend is fed the problem's exact gradients and Jacobians (no finite differences) and
has the one signature ``backend.solve(problem, x0, options, warm=None) -> SolveResult``
(:class:`~.common.SolveOptions`: iteration cap, feasibility and optimality tolerances,
progress interval). A backend that can restart from a previous solve's primal-dual point
declares ``supports_warm_start = True``; the exchange loop then passes it the previous
result's :attr:`~.common.SolveResult.warm_start`.

================  =====================================================  ====================
name              solver                                                 module
================  =====================================================  ====================
``slsqp``         SciPy's SLSQP (dense SQP, BFGS)                        ``slsqp.py``
``snopt``         SNOPT through Drake (sparse SQP, quasi-Newton)         ``snopt_drake.py``
``ipopt``         IPOPT through Drake (interior point, L-BFGS)           ``ipopt_drake.py``
``casadi_ipopt``  IPOPT through CasADi (MUMPS, L-BFGS; warm start)       ``ipopt_casadi.py``
================  =====================================================  ====================

This module imports no solver (config validation lists the installed backends with
:func:`backend_names`); :func:`get_backend` imports one on demand. Measured choice:
docs/solver_choice.md (:data:`DEFAULT_BACKEND`). Adding a solver: docs/offline.md.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from swingopt.stages.offline.backends.common import Backend

BACKEND_MODULES: dict[str, tuple[str, str | None]] = {
    "slsqp": ("slsqp", None),
    "snopt": ("snopt_drake", "pydrake"),
    "ipopt": ("ipopt_drake", "pydrake"),
    "casadi_ipopt": ("ipopt_casadi", "casadi"),
}
"""Backend name -> (module in this package, the package it needs: None for SciPy's)."""

DEFAULT_BACKEND = "casadi_ipopt"
"""The backend chosen by measurement (docs/solver_choice.md, benchmarks/solver_choice.py)."""


def backend_names() -> list[str]:
    """Backends whose solver package is installed."""
    return [name for name, (_, needs) in BACKEND_MODULES.items() if needs is None or importlib.util.find_spec(needs) is not None]


def get_backend(name: str) -> Backend:
    """The backend ``name`` (its module's ``BACKEND``), imported now: solver packages load only when used."""
    module, _ = BACKEND_MODULES[name]
    return importlib.import_module(f"{__name__}.{module}").BACKEND
