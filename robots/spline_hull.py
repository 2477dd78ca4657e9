"""Tight linear bounds on a uniform B-spline and its derivatives: rows on the Bernstein coefficients of each piece.

Eq. 12 of the paper asks for a *sufficient* condition under which the joint positions and
velocities stay within their limits for all t. The convex hull of the control points
(:mod:`swingopt.robots.bspline`) is one, but on the unclamped uniform basis it is loose near
t = 0 and t_f: there the curve is a combination of control points that lie far outside the
range the curve itself visits (at a swing that meets the limits, its end control points can
be several radians beyond them). This module gives a tighter one that keeps the guarantee.

On knot interval s (``t = h (s + u)``, u in [0, 1]) a degree-n uniform B-spline is the
polynomial ``sum_r p_{s+r} sum_c M[r, c] u^c`` (M: :func:`~swingopt.robots.bspline.basis_matrix`).
Written in the Bernstein basis ``b_{k,n}(u) = C(n, k) u^k (1 - u)^(n-k)``, its coefficients
``beta_{s,k}`` (k = 0 .. n) are a linear map of the n + 1 active control points:

    beta_s = E_n M^T p_{s .. s+n},    E_n[k, c] = C(k, c) / C(n, c)  (c <= k),

E_n the power-to-Bernstein matrix. The Bernstein basis is non-negative and sums to one on
[0, 1], so ``min_k beta_{s,k} <= theta(t) <= max_k beta_{s,k}`` on the interval: bounds on every
beta bound theta for all t. The same holds for the k-th derivative, a degree n - k piece
``h^-k d^k/du^k`` of the same polynomial. The beta are the Bezier points of the segment, i.e.
convex combinations of its control points (Boehm knot insertion), so every spline that meets
the control-point rows meets these as well: the admitted set only grows. Splitting each
interval into ``subdivisions`` equal parts (de Casteljau) tightens the bound further; the gap
between the rows and the curve's true range shrinks as O(1 / subdivisions^2).

Rows are returned for ONE DoF: ``A p <= b`` with p (m,) that DoF's control points.
Adjacent pieces share their end coefficient (the curve's value at the junction, by
continuity): it is kept once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swingopt.robots.bspline import UniformBSpline, basis_matrix

__all__ = ["BernsteinRows", "LimitRows", "power_to_bernstein", "interval_bernstein_matrix", "bernstein_rows",
           "control_point_rows", "limit_rows"]


@dataclass(frozen=True)
class BernsteinRows:
    """Linear functionals of one DoF's control points that bound a derivative of the curve.

    Attributes:
        matrix: (R, m) row r maps the control points p (m,) to one coefficient ``matrix[r] @ p``
            [unit / s^derivative]; the curve's derivative lies in ``[min, max]`` of the coefficients
            whose ``interval`` covers t.
        times: (R,) where each coefficient sits: its Greville abscissa [s] (informative, for labels).
        interval: (R,) knot interval 0 .. m - n - 1 of each row (a junction coefficient: the earlier one).
        derivative: order k of the time derivative bounded.
    """

    matrix: np.ndarray
    times: np.ndarray
    interval: np.ndarray
    derivative: int


@dataclass(frozen=True)
class LimitRows:
    """``a @ p <= b`` for one DoF: ``lower <= coefficient <= upper`` for every row of :class:`BernsteinRows`.

    Attributes:
        a: (2 R, m) the upper rows (``+matrix``) then the lower rows (``-matrix``).
        b: (2 R,) ``upper`` then ``-lower``.
        rows: the coefficients bounded.
    """

    a: np.ndarray
    b: np.ndarray
    rows: BernsteinRows


def power_to_bernstein(degree: int) -> np.ndarray:
    """E (n + 1, n + 1) with ``beta = E @ a``: Bernstein coefficients of ``sum_c a_c u^c`` on [0, 1].

    Args:
        degree: polynomial degree n >= 0.
    """
    n = int(degree)
    e = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for c in range(k + 1):
            e[k, c] = math.comb(k, c) / math.comb(n, c)
    return e


def _reparametrise(degree: int, start: float, width: float) -> np.ndarray:
    """R (n + 1, n + 1) with ``a' = R @ a``: power coefficients in v of ``sum_c a_c u^c`` with ``u = start + width v``."""
    n = int(degree)
    r = np.zeros((n + 1, n + 1))
    for c in range(n + 1):  # u^c = sum_j C(c, j) start^(c - j) width^j v^j
        for j in range(c + 1):
            r[j, c] = math.comb(c, j) * start ** (c - j) * width**j
    return r


def interval_bernstein_matrix(degree: int, derivative: int = 0, subdivisions: int = 1) -> np.ndarray:
    """Local map from the n + 1 active control points of one knot interval to Bernstein coefficients.

    Args:
        degree: spline degree n >= 1.
        derivative: order k, 0 <= k <= n, of the derivative w.r.t. the local parameter u.
        subdivisions: S >= 1 equal sub-intervals of [0, 1].

    Returns:
        (S (n - k + 1), n + 1) matrix: rows j (n - k + 1) .. (j + 1)(n - k + 1) - 1 are the Bernstein
        coefficients of ``d^k theta / du^k`` (a degree n - k polynomial) on sub-interval
        ``[j / S, (j + 1) / S]``. Divide by h^k for the time derivative.

    Raises:
        ValueError: on k outside 0 .. n or S < 1.
    """
    n, k, s = int(degree), int(derivative), int(subdivisions)
    if not 0 <= k <= n:
        raise ValueError(f"derivative must be in 0 .. degree={n}, got {derivative!r}")
    if s < 1:
        raise ValueError(f"subdivisions must be >= 1, got {subdivisions!r}")
    power = basis_matrix(n, k).numpy()[:, : n - k + 1].T  # (n - k + 1, n + 1): power coefficients from control points
    e = power_to_bernstein(n - k)
    return np.concatenate([e @ _reparametrise(n - k, j / s, 1.0 / s) @ power for j in range(s)], 0)


def bernstein_rows(spline: UniformBSpline, derivative: int = 0, subdivisions: int = 1) -> BernsteinRows:
    """Bernstein coefficients of every (sub-)piece of the ``derivative``-th time derivative, as rows on p (m,).

    Args:
        spline: the uniform B-spline (its knot spacing h and interval count).
        derivative: order k, 0 <= k < n (k = n: piecewise constant, its coefficients are the values).
        subdivisions: S >= 1 sub-intervals per knot interval.

    Returns:
        :class:`BernsteinRows` with ``m - n`` intervals x S sub-pieces x (n - k) + 1 rows
        (junction coefficients once).
    """
    n, h = spline.degree, spline.spacing
    local = interval_bernstein_matrix(n, derivative, subdivisions) / h**derivative
    d = n - derivative  # piece degree
    per = d + 1
    rows, times, interval = [], [], []
    for s in range(spline.n_intervals):
        for j in range(subdivisions):
            first = 0 if (s == 0 and j == 0) or d == 0 else 1  # the first coefficient is the previous piece's last
            for c in range(first, per):
                row = np.zeros(spline.n_ctrl)
                row[s : s + n + 1] = local[j * per + c]
                rows.append(row)
                times.append(h * (s + (j + (c / d if d else 0.5)) / subdivisions))
                interval.append(s)
    return BernsteinRows(np.array(rows), np.array(times), np.array(interval, int), int(derivative))


def control_point_rows(spline: UniformBSpline, derivative: int = 0) -> BernsteinRows:
    """The plain convex-hull rows of Eq. 12: the control points of the k-th derivative (Eq. 8), as :class:`BernsteinRows`.

    Row i is supported on the intervals i - n + k .. i; ``interval`` gives the first one inside the domain.
    """
    mat = spline.difference_matrix(derivative).numpy()
    n, k = spline.degree, int(derivative)
    greville = np.array([spline.knots[i + 1 + k : i + n + 1].mean().item() for i in range(mat.shape[0])])
    return BernsteinRows(mat, greville, np.clip(np.arange(mat.shape[0]) - (n - k), 0, spline.n_intervals - 1), k)


def limit_rows(spline: UniformBSpline, lower: float, upper: float, derivative: int = 0, subdivisions: int = 1,
               plain_hull: bool = False) -> LimitRows:
    """``A p <= b`` that keeps ``lower <= d^k theta / dt^k (t) <= upper`` for all t in [0, t_f].

    Args:
        spline: the uniform B-spline.
        lower, upper: the limits [unit / s^k], ``lower <= upper``.
        derivative: order k (0: position, 1: velocity).
        subdivisions: S of :func:`bernstein_rows`.
        plain_hull: use the control points of the derivative (Eq. 12 as the paper writes it) instead.

    Returns:
        :class:`LimitRows` (``2 R`` rows: upper bounds first).
    """
    if not lower <= upper:
        raise ValueError(f"lower must be <= upper, got lower={lower!r}, upper={upper!r}")
    rows = control_point_rows(spline, derivative) if plain_hull else bernstein_rows(spline, derivative, subdivisions)
    r = rows.matrix.shape[0]
    return LimitRows(np.concatenate([rows.matrix, -rows.matrix], 0), np.r_[np.full(r, float(upper)), np.full(r, -float(lower))], rows)
