"""The ``accuracy`` config group's schema (defaults: ``conf/accuracy/default.yaml``): the required prediction accuracy,
measured by a Monte Carlo over the prediction error (issue 13 items 2-3).

Every run: a true target on the hitting plane (uniform within ``truth_region_cells`` of the grid's centre), a
prediction error e drawn from one of ``sets``, the pattern whose cell holds truth + e chosen at t = 0, the prediction
converging linearly to the truth by ``lead_time_s`` before t_h, the online modification (each of ``methods``, the
``online.*`` settings) following it inside the PyBullet run, and the tennis ball coming to the true target. Sizes are
in cells (the grid's ``patterns.cell_m``) per axis [x, z].
"""

from __future__ import annotations

from dataclasses import dataclass

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.schema import choice, flag, integer, number, numbers

METHODS = ("paper", "balance")
"""Online modification methods (:mod:`swingopt.stages.online.modifier`)."""
SETS = ("x", "z", "box", "gaussian")
"""Error sets: uniform along x only, along z only, uniform in the box, Gaussian."""
CRITERIA = ("ball", "sweet_spot")
"""Success: the validator's success and the ball hit (``ball``); and the sweet spot within ``online.hit_tolerance_m`` of
the true target at t_h (``sweet_spot``)."""


@dataclass
class AccuracyConf:
    """The Monte Carlo of the required prediction accuracy (``accuracy``; stages/accuracy/)."""

    methods: list[str] = choice(*METHODS, many=True, doc="online methods, each on the same draws")
    runs: int = integer(ge=0, le=100000, doc="Monte Carlo runs per method and error set")
    sets: list[str] = choice(*SETS, many=True, doc="error sets: x, z (one axis, uniform), box (uniform), gaussian")
    error_range_cells: list[float] = numbers(length=2, gt=0.0, le=10.0, doc="x, z and box sets: |e| up to this [x, z] [cells]")
    gaussian_sigma_cells: list[float] = numbers(length=2, gt=0.0, le=10.0, doc="gaussian set: standard deviation [x, z] [cells]")
    truth_region_cells: list[float] = numbers(
        length=2, ge=0.0, le=10.0, doc="true target uniform in a box this wide around r_0 [x, z] [cells] (1: the centre cell)"
    )
    lead_time_s: float = number(gt=0.0, le=10.0, doc="the prediction error reaches 0 this long before t_h [s]; in (0, t_h)")
    lead_times_s: list[float] = numbers(gt=0.0, le=10.0, doc="the lead-time sweep [s], each in (0, t_h)")
    lead_runs: int = integer(ge=0, le=100000, doc="Monte Carlo runs per method and lead time of the sweep")
    lead_error_cells: list[float] = numbers(length=2, gt=0.0, le=10.0, doc="lead-time sweep: e uniform in +- this [x, z] [cells]")
    criterion: str = choice(*CRITERIA, doc="ball: validator success and a ball hit; sweet_spot: also the sweet spot at the truth")
    target_success: float = number(gt=0.0, lt=1.0, doc="the required success rate (0.95)")
    confidence: float = number(gt=0.0, lt=1.0, doc="confidence of the Wilson intervals (0.95)")
    min_box_runs: int = integer(ge=1, le=100000, doc="a box counts only with at least this many runs in it")
    bins: int = integer(ge=1, le=100, doc="bins of success against |e| per axis")
    border_cells: float = number(
        gt=0.0, lt=0.5, doc="handover: a truth within this of a cell border [cells] (centre: as far from the centre)"
    )
    after_hit_s: float | None = number(
        ge=0.0, le=5.0, nullable=True, doc="a run ends this long after t_h [s] (null: the whole swing and validate.hold_s)"
    )
    seed: int = integer(ge=0, doc="seed of the draws (the same draws for every method)")
    n_jobs: int = integer(ge=1, le=64, doc="joblib worker processes over the runs")
    chunk_runs: int = integer(ge=1, le=10000, doc="runs per joblib task (a task loads its pattern's world once)")
    progress: bool = flag("a tqdm progress bar over the runs (stderr)", display=True)

    def check(self, prefix: str) -> None:
        """At least one method, each once; sets distinct."""
        if not self.methods or len(set(self.methods)) != len(self.methods):
            raise ConfigError(f"{prefix}methods", list(self.methods), "a non-empty list of distinct methods of " + ", ".join(METHODS))
        if len(set(self.sets)) != len(self.sets):
            raise ConfigError(f"{prefix}sets", list(self.sets), "distinct sets of " + ", ".join(SETS))
