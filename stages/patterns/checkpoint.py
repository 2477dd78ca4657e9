"""Finished cells on disk, so that a killed grid rerun into the same run dir redoes only the unfinished cells.

The runner's fingerprint skips a finished stage; within the stage, each cell's ``Pattern`` is written to
``<run dir>/patterns.cells/cell_<dx>_<dz>.json`` (atomically, with its key; dx, dz its place in cells from the centre)
as soon as the cell finishes, and a rerun takes a cell from there when its key matches. The key is a digest of what
the cell's result depends on: the config groups the stage reads (its ``config_keys``), the content digests of its
input artefacts, the cell's place and the place of the cell its warm start came from; not the grid's shape, so a
larger grid reuses a smaller one's cells (its inner cells have the same waves and starts). ``force=true`` ignores
them. They are removed once the grid is complete; the folder keeps each cell's log (``cell_<index>.log``: a joblib
worker's lines reach no console).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from swingopt.pipeline.atomic import atomic_write_text
from swingopt.pipeline.messages import from_json, to_json
from swingopt.stages.patterns.messages import Pattern

CELLS_DIR = "patterns.cells"
GROUPS = ("robot", "keypose", "offline", "validate", "patterns")
"""The config groups a cell depends on (the stage's ``config_keys``)."""
LAYOUT_KEYS = ("shape", "n_jobs", "progress")
"""``patterns`` keys a cell's result does not depend on."""


def cells_dir(run_dir: Path) -> Path:
    """``<run dir>/patterns.cells`` (made when missing)."""
    d = Path(run_dir) / CELLS_DIR
    d.mkdir(parents=True, exist_ok=True)
    return d


def cell_key(conf: Any, digests: dict[str, str], cell: tuple[int, int], start: tuple[int, int] | None) -> str:
    """The digest of everything a cell's pattern depends on (module docstring). Cells are named by their place in cells
    from the centre, (ix - n_x // 2, iz - n_z // 2), and the grid's shape, jobs and bar are left out: a 3 x 3 grid's
    cells are a 5 x 5 grid's inner ones (the same waves and starts), so a larger grid reuses them."""
    groups = {g: to_json(getattr(conf, g)) for g in GROUPS}
    groups["patterns"] = {k: v for k, v in groups["patterns"].items() if k not in LAYOUT_KEYS}
    payload = {
        "config": groups,
        "inputs": dict(sorted(digests.items())),
        "cell": list(cell),
        "start_from": None if start is None else list(start),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:24]


def _path(folder: Path, place: tuple[int, int]) -> Path:
    return folder / f"cell_{place[0]}_{place[1]}.json"


def load(folder: Path, place: tuple[int, int], key: str) -> Pattern | None:
    """The finished pattern at ``place`` under ``key`` (its indices are those of the grid that made it), or None
    (missing, another key, or unreadable: redone)."""
    path = _path(folder, place)
    try:
        data = json.loads(path.read_text())
        if data.get("key") != key:
            return None
        return from_json(Pattern, data["pattern"], str(path))
    except (OSError, ValueError, KeyError, TypeError):  # MessageDecodeError is a ValueError
        return None


def save(folder: Path, place: tuple[int, int], key: str, pattern: Pattern) -> None:
    """Write a finished pattern at ``place`` under ``key``."""
    atomic_write_text(_path(folder, place), json.dumps({"key": key, "pattern": to_json(pattern)}))


def remove(folder: Path) -> None:
    """The finished cells, once the grid is complete (the logs stay)."""
    for path in folder.glob("cell_*.json"):
        path.unlink(missing_ok=True)
