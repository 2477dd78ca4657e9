"""Tests for swingopt.robots.spline_hull: Bernstein rows that keep a uniform B-spline (and its velocity) within limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.optimize import linprog

from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.spline_hull import bernstein_rows, control_point_rows, interval_bernstein_matrix, limit_rows, power_to_bernstein

DURATION = 2.6  # [s]
SPLINE = UniformBSpline(14, 5, DURATION)  # the paper's m = 14, n = 5
DENSE = torch.linspace(0.0, DURATION, 26001, dtype=torch.float64)


DENSE_BASIS = {k: SPLINE.basis(DENSE, k).numpy() for k in range(3)}
"""The paper spline's basis (and its derivatives) on the 10 kHz grid, (26001, m) each."""


def _curve(spline: UniformBSpline, p: np.ndarray, derivative: int, times: torch.Tensor = DENSE) -> np.ndarray:
    if spline is SPLINE and times is DENSE:
        return DENSE_BASIS[derivative] @ np.asarray(p, float)
    return spline.evaluate(torch.as_tensor(p, dtype=torch.float64), times, derivative).numpy()


BOX = [(-50.0, 50.0)] * SPLINE.n_ctrl
"""Derivative rows leave a constant offset of the control points free: LPs also bound every |p_i| <= 50."""


def _extreme_points(rows, n_ctrl: int, count: int, seed: int) -> list[np.ndarray]:
    """Vertices of {p: rows.a p <= rows.b, |p_i| <= 50}: LP optima for random objectives (HiGHS)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        res = linprog(rng.normal(size=n_ctrl), A_ub=rows.a, b_ub=rows.b, bounds=BOX[:n_ctrl], method="highs")
        assert res.status == 0, res.message
        out.append(res.x)
    return out


@pytest.mark.parametrize("derivative,subdivisions", [(0, 1), (0, 3), (1, 1), (1, 2), (2, 1)])
def test_curves_meeting_the_rows_stay_within_the_limits_on_a_dense_grid(derivative, subdivisions):
    """(i) LP vertices of the feasible set (the most extreme admitted curves) and random curves scaled onto its
    boundary stay within the limits on a 10 kHz grid, and touch them (the bound is attained: not slack)."""
    lower, upper = -0.7, 1.3
    rows = limit_rows(SPLINE, lower, upper, derivative, subdivisions)
    rng = np.random.default_rng(derivative * 10 + subdivisions)
    candidates = _extreme_points(rows, SPLINE.n_ctrl, 12, seed=derivative + 7 * subdivisions)
    for _ in range(20):  # random control points, scaled and shifted until a row is active
        p = rng.normal(size=SPLINE.n_ctrl)
        beta = rows.rows.matrix @ p
        scale = (upper - lower) / (beta.max() - beta.min())
        shift = lower - scale * beta.min() if derivative == 0 else 0.0
        if derivative > 0:  # a derivative cannot be shifted by a control-point offset: scale into [lower, upper]
            scale = min(upper / beta.max(), lower / beta.min()) if beta.max() > 0 > beta.min() else 1.0
        candidates.append(scale * p + shift)
    worst = -np.inf
    for p in candidates:
        assert np.all(rows.a @ p <= rows.b + 1e-9)
        v = _curve(SPLINE, p, derivative)
        assert v.min() >= lower - 1e-9 and v.max() <= upper + 1e-9, (v.min(), v.max())
        worst = max(worst, v.max() - upper, lower - v.min())
    assert worst > -1e-6  # some admitted curve reaches a limit: the rows are a tight sufficient condition


@pytest.mark.parametrize("derivative", [0, 1])
def test_rows_admit_curves_that_the_plain_hull_rejects(derivative):
    """(ii) Every curve the control-point hull admits meets the Bernstein rows, and the Bernstein rows admit
    end control points far outside the limits (the end points of the unclamped basis, issue 10)."""
    lower, upper = -1.0, 1.0
    plain = limit_rows(SPLINE, lower, upper, derivative, plain_hull=True)
    tight = limit_rows(SPLINE, lower, upper, derivative, subdivisions=1)
    for p in _extreme_points(plain, SPLINE.n_ctrl, 15, seed=3 + derivative):
        assert np.all(tight.a @ p <= tight.b + 1e-9)
    for index in (0, SPLINE.n_ctrl - 1 - derivative):  # the end control / difference points
        c = np.zeros(SPLINE.n_ctrl)
        c -= plain.rows.matrix[index]  # maximise that control point of the derivative
        res = linprog(c, A_ub=tight.a, b_ub=tight.b, bounds=BOX, method="highs")
        assert res.status == 0
        assert plain.rows.matrix[index] @ res.x > upper + 1.0  # more than 1 unit beyond the limit of 1
        assert np.any(plain.a @ res.x > plain.b + 1.0)  # rejected by the plain hull
        v = _curve(SPLINE, res.x, derivative)
        assert v.max() <= upper + 1e-9 and v.min() >= lower - 1e-9


def test_single_bezier_piece_matches_the_closed_form():
    """(iii) One knot interval (m = n + 1): the Bernstein coefficients of the monomial u^j are C(k, j) / C(n, j)
    (closed form), the end coefficients are the end values, and b_1 - b_0 = theta'(0) h / n."""
    n = 5
    spline = UniformBSpline(n + 1, n, 0.8)
    h = spline.spacing
    samples = torch.linspace(0.0, spline.duration, n + 1, dtype=torch.float64)
    basis = spline.basis(samples).numpy()
    u = samples.numpy() / h
    for j in range(n + 1):
        p = np.linalg.solve(basis, u**j)  # control points of the curve u^j on the interval
        beta = bernstein_rows(spline).matrix @ p
        closed = np.array([math.comb(k, j) / math.comb(n, j) if k >= j else 0.0 for k in range(n + 1)])
        np.testing.assert_allclose(beta, closed, atol=1e-10)
    rng = np.random.default_rng(5)
    p = rng.normal(size=n + 1)
    beta = bernstein_rows(spline).matrix @ p
    ends = _curve(spline, p, 0, torch.tensor([0.0, spline.duration], dtype=torch.float64))
    np.testing.assert_allclose(beta[[0, -1]], ends, atol=1e-12)
    slope = _curve(spline, p, 1, torch.tensor([0.0], dtype=torch.float64))[0]
    assert beta[1] - beta[0] == pytest.approx(slope * h / n, abs=1e-12)
    vel = bernstein_rows(spline, 1).matrix @ p  # derivative coefficients n (b_{k+1} - b_k) / h
    np.testing.assert_allclose(vel, n * np.diff(beta) / h, atol=1e-10)


@pytest.mark.parametrize("derivative,subdivisions", [(0, 1), (0, 2), (1, 1), (1, 3)])
def test_bernstein_coefficients_reproduce_the_curve(derivative, subdivisions):
    """sum_k beta_k C(d, k) v^k (1 - v)^(d - k) equals the curve's derivative (spline.evaluate) on every sub-piece."""
    rng = np.random.default_rng(11)
    p = rng.normal(size=SPLINE.n_ctrl)
    local = interval_bernstein_matrix(SPLINE.degree, derivative, subdivisions) / SPLINE.spacing**derivative
    d = SPLINE.degree - derivative
    v = np.linspace(0.0, 1.0, 7)
    bern = np.stack([math.comb(d, k) * v**k * (1 - v) ** (d - k) for k in range(d + 1)], 1)  # (7, d + 1)
    for s in range(SPLINE.n_intervals):
        for j in range(subdivisions):
            beta = local[j * (d + 1) : (j + 1) * (d + 1)] @ p[s : s + SPLINE.degree + 1]
            t = torch.as_tensor(SPLINE.spacing * (s + (j + v) / subdivisions), dtype=torch.float64).clamp(0.0, DURATION)
            np.testing.assert_allclose(bern @ beta, _curve(SPLINE, p, derivative, t), atol=1e-10)


def test_bernstein_coefficients_match_scipy_knot_insertion():
    """The Bezier points from Boehm knot insertion (scipy, every breakpoint raised to multiplicity n + 1) are the
    rows' coefficients, piece by piece."""
    rng = np.random.default_rng(2)
    p = rng.normal(size=SPLINE.n_ctrl)
    n = SPLINE.degree
    bs = SPLINE.to_scipy(p)
    for knot in SPLINE.knots.numpy()[n : SPLINE.n_ctrl + 1]:
        for _ in range(n):
            bs = bs.insert_knot(knot)
    rows = bernstein_rows(SPLINE)
    beta = rows.matrix @ p
    breaks = SPLINE.knots.numpy()[n : SPLINE.n_ctrl + 1]
    for s in range(SPLINE.n_intervals):
        idx = [i for i in range(len(bs.c)) if np.isclose(bs.t[i], breaks[s]) and np.isclose(bs.t[i + n + 1], breaks[s + 1])]
        assert len(idx) == n + 1
        mine = beta[rows.interval == s]
        expected = bs.c[idx] if s == 0 else bs.c[idx][1:]  # junction coefficient kept once (with the earlier piece)
        np.testing.assert_allclose(mine, expected, atol=1e-10)


def test_subdivision_converges_to_the_true_range_and_nests():
    """More sub-intervals never loosen the bound, and the gap to the true range falls about 4x per doubling."""
    rng = np.random.default_rng(4)
    p = rng.normal(size=SPLINE.n_ctrl)
    true_max = _curve(SPLINE, p, 1).max()
    gaps = [(bernstein_rows(SPLINE, 1, s).matrix @ p).max() - true_max for s in (1, 2, 4, 8, 16)]
    assert all(g >= -1e-9 for g in gaps)
    assert all(b <= a + 1e-12 for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] / gaps[-2] < 0.4
    plain = (control_point_rows(SPLINE, 1).matrix @ p).max() - true_max
    assert gaps[0] < plain


def test_power_to_bernstein_of_one_is_all_ones_and_argument_errors():
    np.testing.assert_allclose(power_to_bernstein(4) @ np.eye(5)[0], np.ones(5))  # 1 = sum_k b_{k,4}
    with pytest.raises(ValueError, match="lower must be <= upper"):
        limit_rows(SPLINE, 1.0, -1.0)
    with pytest.raises(ValueError, match="subdivisions"):
        interval_bernstein_matrix(5, 0, 0)
    with pytest.raises(ValueError, match="derivative"):
        interval_bernstein_matrix(5, 6)
