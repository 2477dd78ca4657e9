"""The swing problem as a sparse NLP ``lb <= g(x) <= ub``, shared by the sparse backends (SNOPT, IPOPT).

* the linear families (Eq. 12) become one sparse linear block ``lin_lo <= A x <= lin_hi`` (the
  solvers never re-evaluate them);
* the equality rows (Eq. 10 at t_h) and the nonlinear inequality families are evaluated once per
  x (:class:`~.common.FamilyCache`), each with its *Jacobian sparsity pattern*, so that the solver
  stores and factorises only the structurally non-zero entries (a sole row touches the root and
  one leg, and only the spline coefficients whose basis is non-zero at its grid time; a hit row
  touches one DoF and t_h). The pattern is the union of the non-zeros at x0 and at two perturbed
  points and of the families' structural masks; an entry outside it at a later iterate is
  reported once in the log (it would be dropped);
* two-sided bands (the sole rows, the limit rows) are merged into one ranged row.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.sparse import csc_matrix

from swingopt.stages.offline.backends.common import FamilyCache, log, progress
from swingopt.stages.offline.problem import SwingProblem

CHECK_EVERY = 25
"""Check the Jacobian against its sparsity pattern at the first evaluations and then every this many."""


class SparseNLP:
    """The swing problem as ``lb <= g(x) <= ub`` with sparse Jacobian patterns (solver-independent).

    Rows: the equalities (K), the nonlinear inequality families (two-sided bands merged into one
    ranged row), and the linear rows ``lin_lo <= A x <= lin_hi``.
    """

    def __init__(self, problem: SwingProblem, x0: np.ndarray, progress_every: int,
                 on_progress: Callable[[tuple[int, float, float, float]], None] | None = None) -> None:
        self.problem, self.cache = problem, FamilyCache(problem)
        self.progress_every = max(1, int(progress_every))
        self.on_progress = on_progress
        self.n_fun, self.fun_time, self.n_eval = 0, 0.0, 0
        self._f_x: np.ndarray | None = None
        self._f: tuple[np.ndarray, np.ndarray] | None = None
        self.history: list[tuple[int, float, float, float]] = []
        self._warned, self._checks = False, 0
        self.t_bounds = problem.settings.hit_time_bounds_s
        x_check = np.asarray(x0, float)
        n_lin = self._linear_block(x_check)
        eq0, ineq0 = self._patterns(x_check)  # sets eq_mask, in_mask, in_keep, in_hi
        # row keys (family, grid time, label): map multipliers between re-solves whose grids differ
        in_keys = [(f.name, round(float(t), 9), lab) for f in ineq0 if not f.linear for t, lab in zip(f.times, f.labels)]
        self.row_keys = ([(eq0.name, float("nan"), lab) for lab in eq0.labels] + [in_keys[i] for i in self.in_keep]
                         + [("linear", float("nan"), str(i)) for i in range(n_lin)])
        self.nnz = int(self.eq_mask.sum() + self.in_mask.sum() + self.a_lin.nnz)
        self.n_rows = self.eq_mask.shape[0] + len(self.in_keep) + n_lin
        log.info("sparse NLP: %d variables, %d rows (%d hit, %d nonlinear, %d linear; %d screened out), %d Jacobian non-zeros (%.1f %%)",
                 problem.n_x, self.n_rows, self.eq_mask.shape[0], len(self.in_keep), n_lin, self.n_screened, self.nnz,
                 100.0 * self.nnz / (self.n_rows * problem.n_x))

    def _linear_block(self, x_check: np.ndarray) -> int:
        """Linear families: A x + b >= 0; a band pair becomes -b_i <= a_i x <= b_j. Returns the number of rows."""
        lin = self.problem.linear(np.zeros(self.problem.n_x))
        a = np.concatenate([f.jac for f in lin], 0)
        b = np.concatenate([f.values for f in lin])
        lin0 = np.concatenate([f.values for f in self.problem.linear(x_check)])
        assert np.allclose(a @ x_check + b, lin0, atol=1e-9), "joint limit families are not linear"
        keep, width = ranged_rows(a, [b])
        self.a_lin = csc_matrix(a[keep])
        self.lin_lo, self.lin_hi = -b[keep], -b[keep] + width
        return len(keep)

    def _patterns(self, x_check: np.ndarray):
        """Sparsity patterns of the nonlinear rows: union of the non-zeros at three points and the structural masks."""
        lo, hi = self.t_bounds
        rng = np.random.default_rng(0)
        points = [x_check]
        for _ in range(2):
            xp = x_check + 1e-2 * rng.standard_normal(self.problem.n_x)
            xp[-1] = np.clip(x_check[-1] + 0.05 * rng.standard_normal(), lo, hi)
            points.append(xp)
        eq_mask, in_mask, in_vals, jn0 = None, None, [], None
        eq0, ineq0 = FamilyCache(self.problem).get(x_check)
        for xp in points:
            eq, ineq = FamilyCache(self.problem).get(xp)
            vn, jn = nonlinear_rows(ineq)
            in_vals.append(vn)
            eq_mask = (eq.jac != 0) if eq_mask is None else eq_mask | (eq.jac != 0)
            in_mask = (jn != 0) if in_mask is None else in_mask | (jn != 0)
            jn0 = jn if jn0 is None else jn0
        if hasattr(self.problem, "structural_pattern") and in_mask is not None and in_mask.size:
            in_mask = in_mask | self.problem.structural_pattern(ineq0)  # rows that are zero at the sampled points (capped distances)
        # Two-sided bands: rows i, j with c_j = S - c_i (S constant) become one row 0 <= c_i <= S.
        assert eq_mask is not None and in_mask is not None and jn0 is not None
        keep, self.in_hi = ranged_rows(jn0, in_vals)
        near = in_vals[0][keep] <= self._screens(ineq0)[keep]  # rows far from their bound at x0 are screened out
        self.in_keep, self.in_hi = keep[near], self.in_hi[near]
        self.n_screened = int((~near).sum())
        if self.n_screened:  # the families may skip the screened rows from now on (their values are never read)
            self.cache.needed = needed_by_family(ineq0, self.in_keep)
        self.eq_mask: np.ndarray = eq_mask
        self.in_mask: np.ndarray = in_mask[self.in_keep]
        return eq0, ineq0

    def _screens(self, ineq) -> np.ndarray:
        """Per nonlinear row, the value above which the row is left out of this solve (its family's
        :attr:`~swingopt.stages.offline.families.base.Family.screen`; inf: never, and in a solve from the start swing
        for the families with ``screen_from_start`` False)."""
        by_name = {f.name: f for f in self.problem.families}
        cold = getattr(self.problem, "from_start", False)

        def screen(fam) -> float:
            return np.inf if fam.screen is None or (cold and not fam.screen_from_start) else fam.screen

        out = [np.full(len(f.values), screen(by_name[f.name])) for f in ineq if not f.linear]
        return np.concatenate(out) if out else np.zeros(0)

    # ------------------------------------------------------------------ evaluation
    def _families(self, x: np.ndarray):
        n_before = self.cache.n_jac
        eq, ineq = self.cache.get(x)
        if self.cache.n_jac != n_before:
            self.n_eval += 1
            if self.n_eval % self.progress_every == 0:
                self.report(x, f"eval {self.n_eval:4d}")
        return eq, ineq

    def _check(self, jac: np.ndarray, mask: np.ndarray, name: str) -> None:
        self._checks += 1
        if self._warned or (self._checks > 4 and self._checks % CHECK_EVERY):  # a full scan costs ~10 ms on 3000 x 313
            return
        if np.any(np.abs(jac[~mask]) > 1e-12):
            self._warned = True
            log.warning("%s: Jacobian entry outside the sparsity pattern (max %.2e); it is dropped",
                        name, float(np.abs(jac[~mask]).max()))

    def eq_values(self, x):
        """Equality values (K,) and dense Jacobian."""
        eq, _ = self._families(x)
        self._check(eq.jac, self.eq_mask, eq.name)
        return eq.values, eq.jac

    def in_values(self, x):
        """Kept nonlinear inequality rows (lower bound 0, upper bound ``in_hi``) and dense Jacobian."""
        v, j = nonlinear_rows(self._families(x)[1])
        v, j = v[self.in_keep], j[self.in_keep]
        self._check(j, self.in_mask, "inequalities")
        return v, j

    def cost(self, x):
        """Objective (1,) and gradient (1, n_x), cached per x."""
        x = np.asarray(x, float)
        if self._f_x is None or not np.array_equal(x, self._f_x):
            t0 = time.perf_counter()
            f, g = self.problem.objective(x)
            self.n_fun += 1
            self.fun_time += time.perf_counter() - t0
            self._f_x, self._f = np.array(x, copy=True), (np.array([f]), g.reshape(1, -1))
        assert self._f is not None
        return self._f

    def report(self, x: np.ndarray, tag: str) -> None:
        """Log and record the progress at x."""
        progress(self.problem, self.cache, x, self.n_eval, tag, self.history, notify=self.on_progress)


def nonlinear_rows(ineq) -> tuple[np.ndarray, np.ndarray]:
    """Values and Jacobian of the nonlinear inequality families, stacked."""
    fams = [f for f in ineq if not f.linear]
    if not fams:
        return np.zeros(0), np.zeros((0, 0))
    return np.concatenate([f.values for f in fams]), np.concatenate([f.jac for f in fams], 0)


def needed_by_family(ineq, keep: np.ndarray) -> dict[str, np.ndarray]:
    """Per nonlinear family of ``ineq``, (n_rows,) bool of its rows among ``keep`` (indices into :func:`nonlinear_rows`'
    stack; a two-sided band's kept row carries its partner's bound, so the partner is not needed)."""
    out, start = {}, 0
    for fam in (f for f in ineq if not f.linear):
        n = len(fam.values)
        mask = np.zeros(n, bool)
        mine = keep[(keep >= start) & (keep < start + n)]
        mask[mine - start] = True
        out[fam.name] = mask
        start += n
    return out


def pattern(mask: np.ndarray) -> list[tuple[int, int]]:
    """The (row, column) pairs of a boolean mask."""
    rows, cols = np.nonzero(mask)
    return list(zip(rows.tolist(), cols.tolist()))


def ranged_rows(jac: np.ndarray, values: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Pair rows i < j with jac_j = -jac_i and c_i + c_j the same at every sample (one band).

    Returns the rows to keep and, per kept row, the constant upper bound S = c_i + c_j of
    c_i (inf for unpaired rows), so that ``c_i >= 0, c_j >= 0`` is ``0 <= c_i <= S``.
    """
    first: dict[bytes, int] = {}
    partner = np.full(jac.shape[0], -1)
    for i, row in enumerate(jac + 0.0):  # + 0.0 maps -0.0 to 0.0
        key = row.tobytes()
        neg = (-row + 0.0).tobytes()
        if neg in first and partner[first[neg]] < 0 and np.any(row != 0):
            partner[first[neg]] = i
            partner[i] = first.pop(neg)
        else:
            first.setdefault(key, i)
    keep, width = [], []
    for i in range(jac.shape[0]):
        j = partner[i]
        if j >= 0 and j < i:
            continue
        if j >= 0:
            sums = [v[i] + v[j] for v in values]
            if max(sums) - min(sums) <= 1e-12 * max(1.0, abs(sums[0])) and sums[0] >= 0:
                keep.append(i)
                width.append(sums[0])
                continue
            keep.append(j)
            width.append(np.inf)
        keep.append(i)
        width.append(np.inf)
    order = np.argsort(keep)
    return np.asarray(keep)[order], np.asarray(width, float)[order]


def key_id(key: tuple) -> tuple:
    """A hashable row key with NaN times made comparable."""
    name, t, label = key
    return (name, None if t != t else t, label)
