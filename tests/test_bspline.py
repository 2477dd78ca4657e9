"""Tests for swingopt.robots.bspline (uniform B-splines, paper Eqs. 4-8)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.interpolate import BSpline

from swingopt.robots.bspline import UniformBSpline

CASES = [(14, 5), (8, 3), (20, 7)]
DURATION = 1.3  # [s]
K = 3


def _reference_knots(m: int, n: int, tf: float) -> np.ndarray:
    """Knots t_i = (i - n) h, h = t_f / (m - n), straight from the documented formula."""
    h = tf / (m - n)
    return (np.arange(m + n + 1, dtype=np.float64) - n) * h


def _random_times(tf: float, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate([[0.0, tf], rng.uniform(0.0, tf, count - 2)])


@pytest.fixture(params=CASES, ids=[f"m{m}-n{n}" for m, n in CASES])
def case(request):
    m, n = request.param
    rng = np.random.default_rng(100 * m + n)
    ctrl = rng.normal(size=(m, K))
    return UniformBSpline(m, n, DURATION), ctrl


def _max_rel_err(got: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(got - ref)) / max(1.0, np.max(np.abs(ref))))


def test_values_and_derivatives_match_scipy(case):
    spl, ctrl = case
    m, n = spl.n_ctrl, spl.degree
    ref = BSpline(_reference_knots(m, n, DURATION), ctrl, n)
    t = _random_times(DURATION, 1000, seed=m)
    assert np.allclose(spl.knots.numpy(), _reference_knots(m, n, DURATION), rtol=0, atol=1e-14)
    for k in range(5):
        got = spl.evaluate(torch.from_numpy(ctrl), torch.from_numpy(t), derivative=k).numpy()
        want = ref(t, nu=k)
        assert got.shape == (1000, K)
        # 1e-10 relative to the curve's magnitude (the 4th derivative reaches ~1e5 for h = 0.1 s).
        assert _max_rel_err(got, want) < 1e-10, f"derivative {k}"


def test_to_scipy_matches_evaluate(case):
    spl, ctrl = case
    t = _random_times(DURATION, 200, seed=3)
    got = spl.evaluate(torch.from_numpy(ctrl), torch.from_numpy(t)).numpy()
    assert np.max(np.abs(spl.to_scipy(ctrl)(t) - got)) < 1e-12


def test_partition_of_unity(case):
    spl, _ = case
    t = torch.from_numpy(_random_times(DURATION, 1000, seed=7))
    b = spl.basis(t)
    assert torch.all(b >= -1e-15)
    assert torch.max(torch.abs(b.sum(dim=1) - 1.0)) < 1e-13
    for k in range(1, spl.degree + 2):
        scale = spl.spacing ** (-k)
        assert torch.max(torch.abs(spl.basis(t, k).sum(dim=1))) < 1e-11 * scale, f"derivative {k}"


def test_autograd_time_and_ctrl(case):
    spl, ctrl_np = case
    ctrl = torch.from_numpy(ctrl_np)
    t = torch.from_numpy(_random_times(DURATION, 300, seed=11)).requires_grad_(True)
    for k in range(3):
        vals = spl.evaluate(ctrl, t, k)
        for j in range(K):
            (dt,) = torch.autograd.grad(vals[:, j].sum(), t, retain_graph=True)
            want = spl.evaluate(ctrl, t.detach(), k + 1)[:, j]
            assert torch.max(torch.abs(dt - want)) < 1e-10 * max(1.0, want.abs().max().item())
    # d/dt basis(t, k) == basis(t, k + 1), column by column via a random projection.
    w = torch.randn(spl.n_ctrl, dtype=torch.float64)
    (db,) = torch.autograd.grad((spl.basis(t, 1) @ w).sum(), t)
    assert torch.allclose(db, spl.basis(t.detach(), 2) @ w, rtol=1e-12, atol=1e-9)

    c = ctrl.clone().requires_grad_(True)
    t0 = torch.tensor([0.37 * DURATION], dtype=torch.float64)
    (g,) = torch.autograd.grad(spl.evaluate(c, t0)[0, 1], c)
    row = spl.basis(t0)[0]
    assert torch.max(torch.abs(g[:, 1] - row)) < 1e-15
    assert torch.all(g[:, [0, 2]] == 0)


def test_difference_matrix_gives_derivative_curve(case):
    spl, ctrl = case
    m, n = spl.n_ctrl, spl.degree
    knots = _reference_knots(m, n, DURATION)
    ref = BSpline(knots, ctrl, n)
    t = _random_times(DURATION, 500, seed=5)
    for k in range(1, n + 1):
        d = spl.difference_matrix(k).numpy()
        assert d.shape == (m - k, m)
        q = d @ ctrl
        curve = BSpline(knots[k : len(knots) - k], q, n - k)
        deriv = ref.derivative(k)
        assert _max_rel_err(curve(t), deriv(t)) < 1e-10, f"order {k}"
        assert _max_rel_err(q, deriv.c[: m - k]) < 1e-10, f"order {k} coefficients"
    # Eq. 8 literally, no factor n.
    h = DURATION / (m - n)
    q1 = spl.difference_matrix(1).numpy() @ ctrl
    assert np.max(np.abs(q1 - (ctrl[1:] - ctrl[:-1]) / h)) < 1e-12
    assert np.array_equal(spl.difference_matrix(0).numpy(), np.eye(m))


def test_convex_hull_property(case):
    spl, ctrl_np = case
    ctrl = torch.from_numpy(ctrl_np)
    t = torch.from_numpy(np.random.default_rng(1).uniform(0.0, DURATION, 10_000))
    for k in (0, 1):
        pts = spl.difference_matrix(k) @ ctrl
        vals = spl.evaluate(ctrl, t, k)
        lo, hi = pts.min(dim=0).values, pts.max(dim=0).values
        tol = 1e-12 * max(1.0, pts.abs().max().item())
        assert torch.all(vals >= lo - tol) and torch.all(vals <= hi + tol), f"derivative {k}"
        # Not vacuous: the curve comes close to the hull somewhere but not beyond.
        assert torch.all(vals.max(dim=0).values > lo)


def test_local_property(case):
    spl, _ = case
    n = spl.degree
    rng = np.random.default_rng(9)
    times = rng.uniform(0.0, DURATION, 200)
    times = times[np.abs(times / spl.spacing - np.round(times / spl.spacing)) > 1e-6]
    b = spl.basis(torch.from_numpy(times))
    for row, t in zip(b, times):
        active = list(spl.active(float(t)))
        assert len(active) == n + 1 and active == list(range(active[0], active[0] + n + 1))
        outside = [i for i in range(spl.n_ctrl) if i not in active]
        assert torch.all(row[outside] == 0.0)  # exactly zero off the active window
        # Inside it, the monomial form may round a value of ~1e-19 (t within 1e-3 h of a knot) to 0, never below -1e-15.
        assert torch.all(row[active] > -1e-15) and abs(float(row.sum()) - 1.0) < 1e-12
    assert spl.active(0.0) == range(0, n + 1)
    assert spl.active(DURATION) == range(spl.n_ctrl - n - 1, spl.n_ctrl)


def _simpson(y: np.ndarray, dx: float) -> np.ndarray:
    return dx / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum(axis=0) + 2.0 * y[2:-1:2].sum(axis=0))


def test_jerk_gram(case):
    spl, ctrl = case
    m, n = spl.n_ctrl, spl.degree
    g = spl.jerk_gram()
    assert g.shape == (m, m)
    assert torch.equal(g, g.T)
    assert torch.linalg.eigvalsh(g).min() > -1e-9 * torch.linalg.eigvalsh(g).max()
    cost = torch.trace(torch.from_numpy(ctrl).T @ g @ torch.from_numpy(ctrl)).item()

    # Dense composite Simpson on each knot interval (the integrand is smooth inside one;
    # for n = 3 the jerk jumps at the knots, so the ends are pulled in by 1e-12 h).
    per_interval = 400
    knots = _reference_knots(m, n, DURATION)
    simpson = 0.0
    for a, b in zip(knots[n:m], knots[n + 1 : m + 1]):
        d = 1e-12 * (b - a)
        grid = np.linspace(a + d, b - d, per_interval + 1)
        jerk = spl.evaluate(torch.from_numpy(ctrl), torch.from_numpy(grid), 3).numpy()
        simpson += float(_simpson((jerk**2).sum(axis=1), grid[1] - grid[0]))
    assert abs(cost - simpson) < 1e-8 * simpson

    # SciPy's third derivative, integrated with 20-point Gauss-Legendre per knot interval.
    d3 = BSpline(knots, ctrl, n).derivative(3)
    x, w = np.polynomial.legendre.leggauss(20)
    total = 0.0
    for a, b in zip(knots[n:m], knots[n + 1 : m + 1]):
        tq = 0.5 * (b - a) * x + 0.5 * (a + b)
        total += 0.5 * (b - a) * float(w @ (d3(tq) ** 2).sum(axis=1))
    assert abs(cost - total) < 1e-10 * total


def test_jerk_gram_requires_degree_3():
    with pytest.raises(ValueError, match="degree >= 3"):
        UniformBSpline(6, 2, 1.0).jerk_gram()


def test_domain_ends_and_outside(case):
    spl, ctrl = case
    c = torch.from_numpy(ctrl)
    ends = torch.tensor([0.0, DURATION], dtype=torch.float64)
    for k in range(3):
        assert torch.isfinite(spl.evaluate(c, ends, k)).all()
    ref = BSpline(_reference_knots(spl.n_ctrl, spl.degree, DURATION), ctrl, spl.degree)
    assert np.max(np.abs(spl.evaluate(c, ends).numpy() - ref(ends.numpy()))) < 1e-12
    for bad in (-1e-6, DURATION + 1e-6, float("nan")):
        with pytest.raises(ValueError, match=r"outside the spline domain \[0, 1.3\]"):
            spl.evaluate(c, torch.tensor([0.5, bad], dtype=torch.float64))
    with pytest.raises(ValueError, match="outside"):
        spl.active(DURATION + 0.1)


@pytest.mark.parametrize(
    "args, match",
    [
        ((14, 0, 1.0), "degree must be >= 1"),
        ((5, 5, 1.0), "n_ctrl must be >= degree \\+ 1 = 6"),
        ((14, 5, 0.0), "duration must be finite and > 0"),
        ((14, 5, -1.0), "duration must be finite and > 0"),
        ((14, 5, float("inf")), "duration must be finite and > 0"),
        ((14.5, 5, 1.0), "n_ctrl must be an integer"),
    ],
)
def test_bad_constructor_args(args, match):
    with pytest.raises(ValueError, match=match):
        UniformBSpline(*args)


def test_bad_call_args():
    spl = UniformBSpline(14, 5, 1.0)
    with pytest.raises(ValueError, match="ctrl must have shape"):
        spl.evaluate(torch.zeros(13, 2, dtype=torch.float64), torch.tensor([0.1]))
    with pytest.raises(ValueError, match="order must be"):
        spl.difference_matrix(6)
    with pytest.raises(ValueError, match="derivative must be"):
        spl.basis(torch.tensor([0.1]), -1)


def test_golden_degree1_piecewise_linear():
    m, tf = 7, 1.2
    spl = UniformBSpline(m, 1, tf)
    h = tf / (m - 1)
    ctrl = np.array([0.0, 2.0, -1.0, 0.5, 0.5, 3.0, 1.0])
    knots_t = np.arange(m) * h
    at_knots = spl.evaluate(torch.from_numpy(ctrl), torch.from_numpy(knots_t)).numpy()
    assert np.max(np.abs(at_knots - ctrl)) < 1e-14
    t = np.random.default_rng(0).uniform(0.0, tf, 500)
    got = spl.evaluate(torch.from_numpy(ctrl), torch.from_numpy(t)).numpy()
    assert np.max(np.abs(got - np.interp(t, knots_t, ctrl))) < 1e-13


def test_golden_linear_reproduction_degree5():
    m, n, tf = 14, 5, 1.3
    spl = UniformBSpline(m, n, tf)
    h = tf / (m - n)
    ctrl = torch.arange(m, dtype=torch.float64) * h  # p_i = i h
    t = spl.sample_times(500.0)
    vel = spl.evaluate(ctrl, t, 1)
    assert torch.max(torch.abs(vel - 1.0)) < 1e-12
    # Greville abscissae: theta(t) = t + (n - 1) h / 2; acceleration 0.
    pos = spl.evaluate(ctrl, t)
    assert torch.max(torch.abs(pos - (t + 0.5 * (n - 1) * h))) < 1e-12
    assert torch.max(torch.abs(spl.evaluate(ctrl, t, 2))) < 1e-9


def test_sample_times():
    spl = UniformBSpline(14, 5, 1.3)
    t = spl.sample_times(100.0)
    assert t.shape == (131,)
    assert t[0].item() == 0.0 and t[-1].item() == 1.3
    assert torch.allclose(torch.diff(t), torch.full((130,), 0.01, dtype=torch.float64), atol=1e-14)
    t2 = spl.sample_times(7.0)  # 9.1 samples per duration -> 11 points, step <= 1/7
    assert t2.shape == (11,) and t2[-1].item() == 1.3 and torch.diff(t2).max() <= 1 / 7
    with pytest.raises(ValueError, match="rate_hz"):
        spl.sample_times(0.0)
