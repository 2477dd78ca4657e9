"""From the runs to the measured required accuracy: Wilson intervals, the largest box with the required success,
success against |e| per axis and against the lead time, the cell handover.

Nested boxes: the draws of a uniform set are uniform in every smaller box centred on 0 as well, so the runs whose
error lies within a box are a uniform sample of that box. For the x set the boxes are |e_x| <= a; for z, |e_z| <= a;
for the box set, max(|e_x| / A_x, |e_z| / A_z) <= s with A the drawn range. Over the boxes that hold at least
``accuracy.min_box_runs`` runs, :func:`largest_box` gives the largest whose success rate reaches
``accuracy.target_success`` (point estimate), the largest whose Wilson interval lies above it (surely enough), and the
largest whose interval still reaches it (plausibly enough): an interval on the box size. A box that holds every run
and still succeeds is *censored*: the accuracy needed is at most the range drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.stats import norm

from swingopt.stages.accuracy.messages import AccuracyRun, Bin, BoxSize, MethodAccuracy, Rate


def wilson(successes: int, runs: int, confidence: float) -> Rate:
    """The rate successes / runs with its Wilson score interval at ``confidence``."""
    if runs == 0:
        return Rate(0, 0, None, None, None)
    z = float(norm.ppf(0.5 + 0.5 * confidence))
    p = successes / runs
    denom = 1 + z * z / runs
    centre = (p + z * z / (2 * runs)) / denom
    half = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / denom
    return Rate(int(successes), int(runs), p, max(0.0, centre - half), min(1.0, centre + half))


def largest_box(sizes: np.ndarray, success: np.ndarray, target: float, confidence: float, min_runs: int) -> tuple[int | None, ...]:
    """Indices (into the sorted sizes) of the largest nested box by point estimate, surely and plausibly enough (module
    docstring); None where no box qualifies. Returns (point, low, high, n_sorted) with boxes given by sorted sizes."""
    order = np.argsort(sizes, kind="stable")
    ok = np.cumsum(np.asarray(success, bool)[order])
    point = low = high = None
    for k in range(min_runs, len(order) + 1):
        if k < len(order) and sizes[order[k]] == sizes[order[k - 1]]:
            continue  # a box includes every run of its size
        r = wilson(int(ok[k - 1]), k, confidence)
        assert r.rate is not None and r.low is not None and r.high is not None
        point = k if r.rate >= target else point
        low = k if r.low >= target else low
        high = k if r.high >= target else high
    return point, low, high


def _box(runs: list[AccuracyRun], axis: str, span: np.ndarray, paper_half: np.ndarray, ac) -> BoxSize:
    """The largest box of one set (``axis`` x, z or box)."""
    err = np.abs(np.array([r.error_m for r in runs], float).reshape(-1, 2))
    success = np.array([r.success for r in runs], bool)
    scale = {"x": np.array([1.0, 0.0]), "z": np.array([0.0, 1.0]), "box": span / span.max()}[axis]
    sizes = err[:, 0] if axis == "x" else err[:, 1] if axis == "z" else np.max(err / span, axis=1) * span.max()
    sorted_sizes = np.sort(sizes, kind="stable")
    point, low, high = largest_box(sizes, success, ac.target_success, ac.confidence, ac.min_box_runs)

    def half(k: int | None) -> list[float] | None:
        return None if k is None else (sorted_sizes[k - 1] * scale).tolist()

    inside = np.all(err <= paper_half + 1e-12, axis=1)
    return BoxSize(
        axis=axis,
        half_width_m=half(point),
        low_m=half(low),
        high_m=half(high),
        rate=None if point is None else wilson(int(success[np.argsort(sizes, kind="stable")][:point].sum()), point, ac.confidence),
        censored=point == len(sizes),
        paper_rate=wilson(int(success[inside].sum()), int(inside.sum()), ac.confidence),
    )


def versus(values: np.ndarray, success: np.ndarray, edges: Sequence[float], confidence: float) -> list[Bin]:
    """Success in the bins [edges[i], edges[i+1]) of ``values`` (the last bin closed)."""
    out = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        sel = (values >= lo) & ((values < hi) if i < len(edges) - 2 else (values <= hi))
        out.append(Bin(float(lo), float(hi), wilson(int(success[sel].sum()), int(sel.sum()), confidence)))
    return out


def _axis_bins(runs: list[AccuracyRun], axis: int, span: float, ac) -> list[Bin]:
    if not runs:
        return []
    e = np.abs(np.array([r.error_m[axis] for r in runs]))
    return versus(e, np.array([r.success for r in runs], bool), np.linspace(0.0, span, ac.bins + 1).tolist(), ac.confidence)


def handover(runs: list[AccuracyRun], paper_half: np.ndarray, ac) -> tuple[Rate, Rate]:
    """Success of truths near a cell border against near its centre, over the runs with errors within the paper's box."""
    pick = [r for r in runs if np.all(np.abs(r.error_m) <= paper_half + 1e-12)]
    u = np.abs(np.array([r.truth_in_cell for r in pick], float).reshape(-1, 2))
    s = np.array([r.success for r in pick], bool)
    border = np.max(u, axis=1) >= 0.5 - ac.border_cells if len(pick) else np.zeros(0, bool)
    centre = np.max(u, axis=1) <= ac.border_cells if len(pick) else np.zeros(0, bool)
    return (wilson(int(s[border].sum()), int(border.sum()), ac.confidence), wilson(int(s[centre].sum()), int(centre.sum()), ac.confidence))


def method_accuracy(
    method: str, runs: list[AccuracyRun], cell_m: Sequence[float], paper_cell_m: Sequence[float], ac, wall_time_s: float
) -> MethodAccuracy:
    """Everything the summary says of one method's runs."""
    span = np.asarray(ac.error_range_cells, float) * np.asarray(cell_m, float)
    paper_half = 0.5 * np.asarray(paper_cell_m, float)
    by_set = {name: [r for r in runs if r.set == name] for name in ("x", "z", "box", "gaussian", "lead")}
    boxes = [_box(by_set[a], a, span, paper_half, ac) for a in ("x", "z", "box") if by_set[a]]
    per_axis = {b.axis: b for b in boxes}
    required = None
    if "x" in per_axis and "z" in per_axis and per_axis["x"].half_width_m and per_axis["z"].half_width_m:
        required = [2 * per_axis["x"].half_width_m[0], 2 * per_axis["z"].half_width_m[1]]
    leads = sorted({r.lead_time_s for r in by_set["lead"]})
    lead_bins = [
        Bin(
            t,
            t,
            wilson(
                sum(r.success for r in by_set["lead"] if r.lead_time_s == t),
                sum(1 for r in by_set["lead"] if r.lead_time_s == t),
                ac.confidence,
            ),
        )
        for t in leads
    ]
    g = by_set["gaussian"]
    border, centre = handover([r for r in runs if r.set in ("x", "z", "box", "lead")], paper_half, ac)
    causes: dict[str, int] = {}
    for r in runs:
        if not r.success:
            causes[f"{r.status}: {r.cause}"] = causes.get(f"{r.status}: {r.cause}", 0) + 1
    return MethodAccuracy(
        method=method,
        runs=len(runs),
        successes=sum(r.success for r in runs),
        boxes=boxes,
        required_accuracy_m=required,
        versus_x=_axis_bins(by_set["x"], 0, float(span[0]), ac),
        versus_z=_axis_bins(by_set["z"], 1, float(span[1]), ac),
        versus_lead=lead_bins,
        gaussian=wilson(sum(r.success for r in g), len(g), ac.confidence) if g else None,
        border=border,
        centre=centre,
        causes=dict(sorted(causes.items(), key=lambda kv: -kv[1])),
        wall_time_s=wall_time_s,
    )
