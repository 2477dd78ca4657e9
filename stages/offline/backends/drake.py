"""Drake's ``MathematicalProgram`` of the sparse NLP, shared by the SNOPT and IPOPT (Drake) backends.

The equality rows and the nonlinear inequality rows are two Python constraints on all of x, each
with its gradient sparsity pattern set; the linear rows one sparse ``LinearConstraint``; the
objective a Python cost; the bound on t_h a bounding box. Drake exposes no per-iteration
callback for SNOPT, so progress is logged every ``progress_every`` evaluations and the
iteration count is read from the solver's output file afterwards.
"""

from __future__ import annotations

import os
import re
import tempfile
import time
from abc import abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, SolverOptions

from swingopt.stages.offline.backends.common import Backend, SolveOptions, SolveResult, WarmStart
from swingopt.stages.offline.backends.sparse import SparseNLP, pattern
from swingopt.stages.offline.problem import SwingProblem


def _wrap(fn: Callable, n: int, scalar: bool = False) -> Callable:
    """A Drake evaluator of ``fn: x -> (values, Jacobian)`` for float and AutoDiff inputs."""
    eye = np.eye(n)

    def f(xa):
        if xa.dtype == object:
            xv = ExtractValue(xa).reshape(-1)  # type: ignore[arg-type]  # pydrake's stubs
            dx = ExtractGradient(xa)
            v, j = fn(xv)
            if not (dx.shape == eye.shape and np.array_equal(dx, eye)):
                j = j @ dx
            out = InitializeAutoDiff(v, j).reshape(-1)
            return out[0] if scalar else out
        v, _ = fn(np.asarray(xa, float))
        return v[0] if scalar else v

    return f


def drake_program(nlp: SparseNLP, x0: np.ndarray):
    """A Drake ``MathematicalProgram`` of ``nlp``: Python constraints with sparsity patterns; returns (program, x)."""
    n = nlp.problem.n_x
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, "x")
    prog.AddBoundingBoxConstraint(*nlp.t_bounds, x[-1])  # type: ignore[call-overload]  # pydrake's stubs
    prog.AddLinearConstraint(nlp.a_lin, nlp.lin_lo, nlp.lin_hi, x)
    k = nlp.eq_mask.shape[0]
    c_eq = prog.AddConstraint(_wrap(nlp.eq_values, n), np.zeros(k), np.zeros(k), x, "equalities")
    c_eq.evaluator().SetGradientSparsityPattern(pattern(nlp.eq_mask))
    if len(nlp.in_keep):
        c_in = prog.AddConstraint(_wrap(nlp.in_values, n), np.zeros(len(nlp.in_keep)), nlp.in_hi, x, "nonlinear_inequalities")  # type: ignore[arg-type]  # pydrake's stubs
        c_in.evaluator().SetGradientSparsityPattern(pattern(nlp.in_mask))
    prog.AddCost(_wrap(nlp.cost, n, scalar=True), x)
    prog.SetInitialGuess(x, np.asarray(x0, float))  # type: ignore[arg-type]  # pydrake's stubs
    return prog, x


class DrakeBackend(Backend):
    """A Drake solver on the sparse NLP; a subclass declares, in its class statement, the solver class, the
    option that takes the solver's output file, the pattern of the iteration count in that file and the
    optimality-tolerance option, and gives the solver's options and its status text.
    """

    solver_class: ClassVar[Any]
    output_option: ClassVar[str]
    iterations: ClassVar[str]
    optimality_option: ClassVar[str]

    def __init_subclass__(cls, name: str = "", solver_class: Any = None, output_option: str = "", iterations: str = "",
                          optimality_option: str = "", **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.name, cls.solver_class, cls.output_option = name, solver_class, output_option
        cls.iterations, cls.optimality_option = iterations, optimality_option

    @abstractmethod
    def options(self, problem: SwingProblem, options: SolveOptions) -> dict:
        """The solver's options for ``options`` (the optimality tolerance is set by :meth:`solve`)."""

    @abstractmethod
    def status(self, result) -> str:
        """The status text of a Drake ``MathematicalProgramResult``."""

    def solve(self, problem: SwingProblem, x0: np.ndarray, options: SolveOptions, warm: WarmStart | None = None) -> SolveResult:
        opts = self.options(problem, options)
        if options.optimality_tolerance is not None:
            opts[self.optimality_option] = float(options.optimality_tolerance)
        return solve_with_drake(self, problem, x0, opts, options.progress_every, options.on_progress)


def solve_with_drake(backend: DrakeBackend, problem: SwingProblem, x0: np.ndarray, options: dict, progress_every: int,
                     on_progress: Callable[[tuple[int, float, float, float]], None] | None = None) -> SolveResult:
    """Build the sparse program and solve it with ``backend``'s Drake solver and ``options``; the iteration count is
    read from the solver's output file (then removed)."""
    solver = backend.solver_class()
    t0 = time.perf_counter()
    nlp = SparseNLP(problem, x0, progress_every, on_progress)
    prog, xvar = drake_program(nlp, x0)
    opts = SolverOptions()
    fd, out_file = tempfile.mkstemp(suffix=".solver.txt")
    os.close(fd)
    sid = solver.solver_id()
    for key, val in {**options, backend.output_option: out_file}.items():
        opts.SetOption(sid, key, val)
    try:
        res = solver.Solve(prog, np.asarray(x0, float), opts)
        wall = time.perf_counter() - t0
        with open(out_file, errors="replace") as fh:
            text = fh.read()
    finally:
        os.unlink(out_file)
    x = np.asarray(res.GetSolution(xvar), float)
    nlp.report(x, "final")
    found = re.findall(backend.iterations, text)
    return SolveResult(backend.name, x, bool(res.is_success()), backend.status(res), int(found[-1]) if found else -1, wall,
                       nlp.n_fun, nlp.cache.n_jac, nlp.fun_time, nlp.cache.jac_time, nlp.history)
