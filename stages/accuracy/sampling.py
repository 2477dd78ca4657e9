"""The Monte Carlo's draws: true targets, prediction errors and lead times, the same for every method.

Each error set has its own random stream (``accuracy.seed`` and the set's position in :data:`~.config.SETS`), so
its first N draws do not depend on the other sets or on N: a larger ``accuracy.runs`` extends the sample. Offsets are
[x, z] on the hitting plane from r_0 [m]; sizes in cells scale by ``patterns.cell_m`` per axis.

* truth: uniform in +- ``truth_region_cells`` / 2 cells around r_0 (1 cell: anywhere in the centre cell);
* ``x`` / ``z``: e uniform in +- ``error_range_cells`` cells along that axis, 0 along the other;
* ``box``: e uniform in the box +- ``error_range_cells`` cells (every smaller box centred on 0 is a uniform subsample);
* ``gaussian``: e normal with ``gaussian_sigma_cells`` cells per axis;
* ``lead``: one set per lead time of ``lead_times_s``, e uniform in +- ``lead_error_cells`` cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swingopt.stages.accuracy.config import SETS

LEAD_SET = "lead"
"""The lead-time sweep's set name (one stream per lead time)."""


@dataclass(frozen=True)
class Draw:
    """One Monte Carlo draw (method-independent).

    Attributes:
        set: ``x``, ``z``, ``box``, ``gaussian`` or ``lead``.
        number: its position in its set's stream.
        truth: (2,) the true target's [x, z] offset from r_0 [m].
        error: (2,) the prediction error e at t = 0 [m] (prediction = truth + e).
        lead_time_s: the error is 0 from t_h - lead_time_s on [s].
    """

    set: str
    number: int
    truth: np.ndarray
    error: np.ndarray
    lead_time_s: float


def _stream(seed: int, key: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(key)])


def _set_draws(ac, name: str, key: int, n: int, cell: np.ndarray, lead: float, half_box: np.ndarray) -> list[Draw]:
    rng = _stream(ac.seed, key)
    truth_half = 0.5 * np.asarray(ac.truth_region_cells, float) * cell
    out = []
    for k in range(n):
        truth = rng.uniform(-1.0, 1.0, 2) * truth_half
        if name == "gaussian":
            e = rng.normal(0.0, 1.0, 2) * np.asarray(ac.gaussian_sigma_cells, float) * cell
        else:
            e = rng.uniform(-1.0, 1.0, 2) * half_box
            if name in ("x", "z"):
                e[1 if name == "x" else 0] = 0.0
        out.append(Draw(name, k, truth, e, lead))
    return out


def draws(ac, cell_m: tuple[float, float]) -> list[Draw]:
    """Every draw of the ``accuracy`` config ``ac`` for a grid of cells ``cell_m`` (module docstring)."""
    cell = np.asarray(cell_m, float)
    span = np.asarray(ac.error_range_cells, float) * cell
    out: list[Draw] = []
    for name in ac.sets:
        out += _set_draws(ac, name, SETS.index(name), ac.runs, cell, float(ac.lead_time_s), span)
    for j, lead in enumerate(ac.lead_times_s):
        out += _set_draws(ac, LEAD_SET, len(SETS) + j, ac.lead_runs, cell, float(lead), np.asarray(ac.lead_error_cells, float) * cell)
    return out
