"""Names of the NLP backends, without importing the solvers (config validation uses this)."""

from __future__ import annotations

import importlib.util


def backend_names() -> list[str]:
    """Backends whose solver package is installed."""
    names = ["slsqp"]
    if importlib.util.find_spec("pydrake") is not None:
        names += ["snopt", "ipopt"]
    if importlib.util.find_spec("casadi") is not None:
        names.append("casadi_ipopt")
    return names
