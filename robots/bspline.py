"""Uniform B-splines in torch (float64), differentiable w.r.t. control points and time.

Every joint trajectory and the 6-DoF root of the swing is one of these curves
(Terasawa et al., Eqs. 4-8). Convention, with the paper's symbols:

* ``m`` control points ``p_0 .. p_{m-1}`` (paper: m = 14), one row per point,
  one column per DoF, so a whole body is a ``(m, K)`` tensor;
* degree ``n`` (the paper's "order n = 5" gives a C^(n-1) curve, so ``n`` is
  the polynomial DEGREE, not the order n + 1);
* duration ``t_f`` [s]; uniform, unclamped knots

      t_i = (i - n) h,   i = 0 .. m + n,   knot spacing  h = t_f / (m - n),

  so the valid time domain is ``[t_n, t_m] = [0, t_f]`` and it holds
  ``m - n`` knot intervals (Eq. 4: ``theta(t) = sum_i p_i B_{i,n}(t)``).

Derivatives (Eqs. 7-8). With uniform knots the derivative is again a uniform
B-spline, of degree ``n - 1`` on the inner knots ``t_1 .. t_{m+n-1}``, with the
``m - 1`` control points

    q_i = (p_{i+1} - p_i) / h

exactly (the factor ``n`` of the general formula cancels against the knot
span ``t_{i+n+1} - t_{i+1} = n h``). The k-th derivative (k <= n) has ``m - k``
control points, the k-fold differences divided by ``h^k``
(:meth:`UniformBSpline.difference_matrix`).

Convex hull property (Eq. 5): on ``[0, t_f]`` the basis is non-negative and sums
to one, so ``min_i p_i <= theta(t) <= max_i p_i``, and likewise for the
difference points ``q_i`` and ``theta'(t)``. This is how joint position and
velocity limits on the control points hold for all ``t``.

Local property (Eq. 6): at time ``t`` in knot interval ``s = floor(t / h)``
only the ``n + 1`` basis functions ``B_s .. B_{s+n}`` are non-zero
(:meth:`UniformBSpline.active`).

Implementation: with the local parameter ``u = t / h - s`` in ``[0, 1]`` the
``n + 1`` non-zero basis values are ``M @ [1, u, .., u^n]``, where ``M`` is the
uniform B-spline basis matrix (polynomial coefficients of the pieces of the
cardinal B-spline, computed exactly once per degree in rational arithmetic);
the k-th time derivative is ``d^k/du^k / h^k``. Everything is vectorised over
the ``T`` query times and differentiable in ``t`` through ``u`` (the floor is
piecewise constant).
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cache

import numpy as np
import scipy.interpolate
import torch

__all__ = ["UniformBSpline", "basis_matrix"]

_DTYPE = torch.float64

_DOMAIN_RTOL = 1e-12
"""Times within ``_DOMAIN_RTOL * max(1, t_f)`` outside ``[0, t_f]`` are accepted
(rounding from ``t_f`` arithmetic) and evaluated with the nearest end interval."""


@cache
def _basis_matrix_exact(degree: int) -> tuple[tuple[Fraction, ...], ...]:
    """Exact uniform B-spline basis matrix, see :func:`basis_matrix`."""
    n = degree
    rows = []
    for r in range(n + 1):
        # B_{s+r}(u) = N(u + n - r): piece j = n - r of the cardinal B-spline N
        # (support [0, n + 1]), N(x) = 1/n! sum_{k<=j} (-1)^k C(n+1, k) (x - k)^n.
        j = n - r
        coeffs = [Fraction(0)] * (n + 1)
        for k in range(j + 1):
            a = Fraction((-1) ** k * math.comb(n + 1, k), math.factorial(n))
            shift = j - k  # (u + shift)^n = sum_c C(n, c) shift^(n-c) u^c
            for c in range(n + 1):
                coeffs[c] += a * math.comb(n, c) * shift ** (n - c)
        rows.append(tuple(coeffs))
    return tuple(rows)


def basis_matrix(degree: int, derivative: int = 0) -> torch.Tensor:
    """Uniform B-spline basis matrix for one knot interval.

    Args:
        degree: spline degree n (>= 0).
        derivative: order k of the derivative w.r.t. the local parameter u.

    Returns:
        ``(n + 1, n + 1)`` float64 matrix ``M_k`` with
        ``d^k/du^k B_{s+r}(u) = sum_c M_k[r, c] u^c`` for ``u`` in ``[0, 1]``,
        ``r = 0 .. n`` (basis ``s + r`` on knot interval ``s``). All zeros for
        ``k > n``.
    """
    exact = _basis_matrix_exact(degree)
    n = degree
    out = torch.zeros(n + 1, n + 1, dtype=_DTYPE)
    for r in range(n + 1):
        for c in range(n + 1 - derivative):
            # d^k/du^k u^(c+k) = (c+k)!/c! u^c
            factor = math.factorial(c + derivative) // math.factorial(c)
            out[r, c] = float(exact[r][c + derivative] * factor)
    return out


class UniformBSpline:
    """Uniform, unclamped B-spline of ``n_ctrl`` control points on ``[0, duration]``.

    Attributes:
        n_ctrl: number of control points m.
        degree: polynomial degree n (paper's "order n").
        duration: t_f [s].
        spacing: knot spacing h = t_f / (m - n) [s].
        knots: knots t_i = (i - n) h [s], ``(n_ctrl + degree + 1,)`` float64.
    """

    def __init__(self, n_ctrl: int, degree: int, duration: float):
        """Builds the knot vector.

        Args:
            n_ctrl: number of control points m, ``>= degree + 1``.
            degree: degree n, ``>= 1``.
            duration: t_f [s], finite and ``> 0``.

        Raises:
            ValueError: on arguments outside those ranges.
        """
        for name, value in (("n_ctrl", n_ctrl), ("degree", degree)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
        if degree < 1:
            raise ValueError(f"degree must be >= 1, got degree={degree}")
        if n_ctrl < degree + 1:
            raise ValueError(
                f"n_ctrl must be >= degree + 1 = {degree + 1}, got n_ctrl={n_ctrl} with degree={degree}"
            )
        try:
            duration_f = float(duration)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"duration must be a positive number [s], got {duration!r}") from exc
        if not math.isfinite(duration_f) or duration_f <= 0.0:
            raise ValueError(f"duration must be finite and > 0 [s], got duration={duration!r}")

        self.n_ctrl: int = int(n_ctrl)
        self.degree: int = int(degree)
        self.duration: float = duration_f
        self.n_intervals: int = self.n_ctrl - self.degree
        """Number of knot intervals in the domain, m - n."""
        self.spacing: float = self.duration / self.n_intervals
        self.knots: torch.Tensor = (
            torch.arange(self.n_ctrl + self.degree + 1, dtype=_DTYPE) - self.degree
        ) * self.spacing
        # Exact end knots of the domain (avoid rounding of m - n times h).
        self.knots[self.degree] = 0.0
        self.knots[self.n_ctrl] = self.duration
        self._mats = [basis_matrix(self.degree, k) for k in range(self.degree + 1)]

    def __repr__(self) -> str:
        return (
            f"UniformBSpline(n_ctrl={self.n_ctrl}, degree={self.degree}, "
            f"duration={self.duration!r}, spacing={self.spacing!r})"
        )

    # ------------------------------------------------------------------ helpers
    def _check_times(self, t: torch.Tensor | float) -> torch.Tensor:
        t = torch.as_tensor(t)
        if not t.is_floating_point():
            t = t.to(_DTYPE)
        t = t.to(_DTYPE)
        if t.dim() == 0:
            t = t.reshape(1)
        if t.dim() != 1:
            raise ValueError(f"t must be a 1-D tensor of times (T,), got shape {tuple(t.shape)}")
        tol = _DOMAIN_RTOL * max(1.0, self.duration)
        td = t.detach()
        bad = ~((td >= -tol) & (td <= self.duration + tol))  # also catches NaN
        if bool(bad.any()):
            first = td[bad][0].item()
            raise ValueError(
                f"time {first!r} s is outside the spline domain [0, {self.duration!r}] s "
                f"({int(bad.sum())} of {td.numel()} times outside)"
            )
        return t

    def _interval(self, t: torch.Tensor) -> torch.Tensor:
        """Knot interval index s in 0 .. m-n-1 of each time (t_f -> last interval)."""
        s = torch.floor(t.detach() / self.spacing).to(torch.long)
        return s.clamp_(0, self.n_intervals - 1)

    # --------------------------------------------------------------------- API
    def basis(self, t: torch.Tensor, derivative: int = 0) -> torch.Tensor:
        """Basis values, or their time derivatives, at times t.

        Args:
            t: times [s], ``(T,)`` (a scalar is treated as ``(1,)``), in ``[0, t_f]``.
                May require grad: ``d/dt basis(t, k) == basis(t, k + 1)``.
            derivative: order k >= 0 of the time derivative; ``k > n`` gives zeros.

        Returns:
            ``(T, n_ctrl)`` float64 matrix ``B[j, i] = d^k/dt^k B_{i,n}(t_j)``
            [1/s^k]; only the ``n + 1`` columns of :meth:`active` are non-zero.

        Raises:
            ValueError: if a time lies outside ``[0, t_f]`` or ``derivative < 0``.
        """
        if isinstance(derivative, bool) or not isinstance(derivative, (int, np.integer)) or derivative < 0:
            raise ValueError(f"derivative must be an integer >= 0, got {derivative!r}")
        t = self._check_times(t)
        n = self.degree
        n_times = t.shape[0]
        if derivative > n:
            return torch.zeros(n_times, self.n_ctrl, dtype=_DTYPE, device=t.device) * t[:, None]
        s = self._interval(t)
        u = t / self.spacing - s.to(_DTYPE)
        # Powers [1, u, .., u^n] by cumulative products (keeps grads finite at u = 0).
        powers = [torch.ones_like(u)]
        for _ in range(n):
            powers.append(powers[-1] * u)
        upow = torch.stack(powers, dim=1)  # (T, n+1)
        mat = self._mats[derivative].to(t.device)
        local = (upow @ mat.T) / self.spacing**derivative  # (T, n+1)
        idx = s[:, None] + torch.arange(n + 1, device=t.device)[None, :]
        out = torch.zeros(n_times, self.n_ctrl, dtype=_DTYPE, device=t.device)
        return out.scatter(1, idx, local)

    def evaluate(self, ctrl: torch.Tensor, t: torch.Tensor, derivative: int = 0) -> torch.Tensor:
        """Curve values (or time derivatives) of all DoF at once.

        Args:
            ctrl: control points, ``(n_ctrl, K)`` (or ``(n_ctrl,)`` for one DoF),
                in the DoF's unit (rad, m).
            t: times [s], ``(T,)`` in ``[0, t_f]``.
            derivative: order k of the time derivative.

        Returns:
            ``(T, K)`` (or ``(T,)``) values ``d^k theta / dt^k`` [unit/s^k];
            differentiable w.r.t. ``ctrl`` and ``t``.

        Raises:
            ValueError: on a wrong ``ctrl`` shape or times outside the domain.
        """
        ctrl = torch.as_tensor(ctrl)
        if ctrl.dim() not in (1, 2) or ctrl.shape[0] != self.n_ctrl:
            raise ValueError(
                f"ctrl must have shape (n_ctrl={self.n_ctrl}, K) or ({self.n_ctrl},), got {tuple(ctrl.shape)}"
            )
        return self.basis(t, derivative) @ ctrl.to(_DTYPE)

    def difference_matrix(self, order: int) -> torch.Tensor:
        """Maps control points to those of the order-th derivative (Eq. 8 applied `order` times).

        Args:
            order: derivative order k, ``0 <= k <= degree``.

        Returns:
            ``(n_ctrl - k, n_ctrl)`` matrix D [1/s^k]; ``D @ ctrl`` are the control
            points of ``d^k theta/dt^k``, a uniform B-spline of degree ``n - k`` on
            the knots ``knots[k : len(knots) - k]``. Row i of D for k = 1 is
            ``(e_{i+1} - e_i) / h``.

        Raises:
            ValueError: if ``order`` is outside ``0 .. degree``.
        """
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 0 <= order <= self.degree:
            raise ValueError(f"order must be an integer in 0 .. degree={self.degree}, got {order!r}")
        d = torch.eye(self.n_ctrl, dtype=_DTYPE)
        for _ in range(order):
            d = (d[1:] - d[:-1]) / self.spacing
        return d

    def jerk_gram(self) -> torch.Tensor:
        """Gram matrix of the third derivative (jerk cost).

        Exact for the piecewise-polynomial integrand: Gauss-Legendre quadrature with
        ``n - 2`` points on each knot interval (integrand degree ``2(n - 3)``).

        Returns:
            ``(n_ctrl, n_ctrl)`` symmetric PSD G [1/s^5] with
            ``integral_0^tf ||theta'''(t)||^2 dt == trace(ctrl.T @ G @ ctrl)``.

        Raises:
            ValueError: if ``degree < 3`` (the jerk would be zero or not square-integrable
                as a function).
        """
        if self.degree < 3:
            raise ValueError(f"jerk_gram requires degree >= 3, got degree={self.degree}")
        n_pts = max(1, math.ceil((2 * (self.degree - 3) + 1) / 2))
        x_np, w_np = np.polynomial.legendre.leggauss(n_pts)
        x = torch.as_tensor(x_np, dtype=_DTYPE)
        w = torch.as_tensor(w_np, dtype=_DTYPE)
        s = torch.arange(self.n_intervals, dtype=_DTYPE)
        times = ((s[:, None] + (x[None, :] + 1.0) / 2.0) * self.spacing).reshape(-1)
        weights = (w * self.spacing / 2.0).repeat(self.n_intervals)
        b3 = self.basis(times, 3)  # (T, m)
        gram = b3.T @ (weights[:, None] * b3)
        return 0.5 * (gram + gram.T)

    def active(self, t: float) -> range:
        """Indices of the n + 1 control points whose basis is non-zero at t (Eq. 6).

        Args:
            t: time [s] in ``[0, t_f]``; at a knot the interval to its right is used
                (at ``t_f`` the last one).

        Returns:
            ``range(s, s + n + 1)`` with ``s = floor(t / h)`` clamped to ``0 .. m - n - 1``.

        Raises:
            ValueError: if t lies outside ``[0, t_f]``.
        """
        tt = self._check_times(torch.as_tensor(float(t), dtype=_DTYPE))
        s = int(self._interval(tt)[0])
        return range(s, s + self.degree + 1)

    def to_scipy(self, ctrl: torch.Tensor | np.ndarray) -> scipy.interpolate.BSpline:
        """The same curve as a SciPy spline (for checks and plotting).

        Args:
            ctrl: control points, ``(n_ctrl, K)`` or ``(n_ctrl,)``.

        Returns:
            ``scipy.interpolate.BSpline(knots, ctrl, degree, extrapolate=False)``;
            its base interval is ``[0, t_f]``.
        """
        if isinstance(ctrl, torch.Tensor):
            ctrl = ctrl.detach().cpu().numpy()
        c = np.asarray(ctrl, dtype=np.float64)
        if c.shape[0] != self.n_ctrl:
            raise ValueError(f"ctrl must have {self.n_ctrl} rows, got shape {c.shape}")
        return scipy.interpolate.BSpline(self.knots.numpy().copy(), c, self.degree, extrapolate=False)

    def sample_times(self, rate_hz: float) -> torch.Tensor:
        """Uniform time grid on ``[0, t_f]`` including both ends.

        Args:
            rate_hz: sampling rate [Hz], > 0.

        Returns:
            ``(N,)`` times [s], ``N = ceil(t_f * rate_hz) + 1`` (so the step
            ``t_f / (N - 1)`` is at most ``1 / rate_hz``; exactly that when
            ``t_f * rate_hz`` is an integer), first 0, last exactly t_f.

        Raises:
            ValueError: if ``rate_hz`` is not finite and positive.
        """
        rate = float(rate_hz)
        if not math.isfinite(rate) or rate <= 0.0:
            raise ValueError(f"rate_hz must be finite and > 0, got {rate_hz!r}")
        steps = max(1, math.ceil(self.duration * rate - 1e-9))
        times = torch.linspace(0.0, self.duration, steps + 1, dtype=_DTYPE)
        times[0] = 0.0
        times[-1] = self.duration
        return times
