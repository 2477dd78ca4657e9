"""The cell size: from the config, or from a measured online sweep (the paper's rule, Sec. V).

The paper sizes the grid from the worst-case feasible rates of the online modification: the smaller of the two
signs per axis (its +/- 0.02 m/s in x and +/- 0.06 m/s in z), times the time the updates run (t_end = 1.43 s), times
two (a target anywhere in the cell is at most half a cell from its centre):

    c_x = 2 min(r_+x, r_-x) t_end,    c_z = 2 min(r_+z, r_-z) t_end

(0.0572 x 0.1716 m, "about 0.05 x 0.17 m"). :func:`cell_from_online` applies it to the bisections of one method's
sweep in an ``online.mcap``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.errors import ArtefactError, ConfigError
from swingopt.stages.online.messages import SWEEP_TOPIC, OnlineSweep

PAPER_CELL_M = (0.05, 0.17)
"""The paper's grid [x, z] [m] (shared/paper/parameters.yaml required_prediction_accuracy_grid_m)."""
PAPER_WORST_RATES_M_S = (0.02, 0.06)
"""The paper's worst-case feasible rates [x, z] [m/s] that give it."""
AXES = (("+x", "-x"), ("+z", "-z"))


@dataclass(frozen=True)
class CellSource:
    """Where the cell size came from.

    Attributes:
        cell_m: (c_x, c_z) [m].
        source: ``config`` (``patterns.cell_m``) or ``online.mcap``.
        path: the online artefact (None for the config).
        content_sha256: its content digest (None for the config).
        method: the online method whose rates gave it.
        rates_m_s: the bisections' largest feasible rate per direction [m/s].
        last_update_s: t_end of that sweep [s].
    """

    cell_m: tuple[float, float]
    source: str
    path: str | None
    content_sha256: str | None
    method: str | None
    rates_m_s: dict[str, float] | None
    last_update_s: float | None


def cell_from_config(cell_m: list[float]) -> CellSource:
    """``patterns.cell_m`` as given."""
    return CellSource((float(cell_m[0]), float(cell_m[1])), "config", None, None, None, None, None)


def cell_from_online(path: str | Path, method: str) -> CellSource:
    """The paper's rule applied to ``method``'s sweep in the online artefact ``path`` (module docstring).

    Raises:
        ConfigError: naming ``patterns.cell_from``: the file is not a valid online artefact, has no sweep of ``method``
            or no bisection of a direction, or a worst-case rate is 0 (no cell).
    """
    key = "patterns.cell_from"
    try:
        art = read_artefact(Path(path), expected_stage="online")
    except ArtefactError as e:
        raise ConfigError(key, str(path), "the path of an online.mcap with a sweep (online.sweep.enabled=true)", e.problem) from None
    sweeps = [s for _, s in art.read(SWEEP_TOPIC, OnlineSweep)] if SWEEP_TOPIC in art.channels else []
    mine = [s for s in sweeps if s.method == method]
    if not mine:
        raise ConfigError(
            key,
            str(path),
            f"an online.mcap with a sweep of method {method!r} (patterns.cell_from_method)",
            f"its sweeps: {[s.method for s in sweeps] or 'none'}",
        )
    sweep = mine[0]
    rates = {b.direction: float(b.largest_success_m_s) for b in sweep.bisections}
    missing = [d for pair in AXES for d in pair if d not in rates]
    if missing:
        raise ConfigError(key, str(path), "a sweep with the bisections of +x, -x, +z and -z", f"missing {missing}")
    cell = tuple(2.0 * min(rates[a], rates[b]) * sweep.last_update_s for a, b in AXES)
    if min(cell) <= 0.0:
        raise ConfigError(
            key,
            str(path),
            "a sweep whose worst-case rate per axis is > 0 (a cell of positive size)",
            f"rates {rates} m/s give the cell {list(cell)} m",
        )
    return CellSource(
        (float(cell[0]), float(cell[1])),
        "online.mcap",
        str(Path(path).resolve()),
        art.provenance.content_sha256,
        method,
        rates,
        float(sweep.last_update_s),
    )
